//! The player's integration tests, one binary (each module was a binary of
//! its own; together they link the player and wgpu once and build the demo
//! pack once).

mod cage;
mod captions;
mod common;
mod config;
mod display;
mod eyes;
mod framing;
mod library;
mod metrics;
mod packs;
mod paint;
mod pictures;
mod screen;
mod sheet;
mod show;
mod soak;
mod sound;
mod watchdog;
mod window;
