//! The Lianpu content compiler: face rig and exhibit sources in, signed
//! content pack out. `main.rs` is only the command line over this library.

pub mod binding;
pub mod blends;
pub mod build;
pub mod capture;
pub mod character;
pub mod cli;
pub mod clips;
pub mod error;
pub mod eyes;
pub mod fap;
pub mod font;
pub mod hierarchy;
pub mod inspect;
pub mod packing;
pub mod paint;
pub mod ply;
pub mod posed;
pub mod poses;
pub mod preview;
pub mod progress;
pub mod reference;
pub mod regions;
pub mod report;
pub mod rig;
pub mod samples;
pub mod signing;
pub mod sources;
pub mod speech;
pub mod stress;

pub use progress::Progress;
