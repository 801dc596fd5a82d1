//! `lianpu-packs`: the kiosk's pack library on disk. Packs arrive on a USB
//! stick or in a folder a sync tool fills (the import directory); each is
//! authenticated before anything else in it is read, streamed and checked
//! into a staging file, checked whole, then switched in by one rename of the
//! library's state, with the previous pack kept for rollback. No GPU, window or sound: the player
//! runs [`watch::Service`] beside its frame loop.

pub mod files;
pub mod import;
pub mod stick;
pub mod store;
pub mod watch;

pub use import::{import, read_head, ImportError, Outcome, Policy, Progress, Summary, TrustedKey};
pub use store::{Library, Record, State, StoreError};
