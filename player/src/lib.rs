//! The Lianpu kiosk player's library: packs as the player holds them,
//! camera framing, offscreen pictures and the benchmark. The binary
//! (`main.rs`) is the thin edge: arguments, logging, exit codes.

pub mod alsa_log;
pub mod args;
pub mod audio;
pub mod bench;
pub mod config;
pub mod control;
pub mod exhibit;
pub mod headless;
pub mod installed;
pub mod library;
pub mod memory;
pub mod metrics;
pub mod offscreen;
pub mod panel;
pub mod scene;
pub mod sheet;
pub mod show;
pub mod systemd;
pub mod text;
pub mod window;
