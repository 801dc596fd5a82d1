//! The compiler's integration tests, one binary (the rig and the demo
//! pack are built once for all of them).

mod bad_input;
mod capture;
mod cli;
mod common;
mod font;
mod pack;
mod rigs;
mod speech;
