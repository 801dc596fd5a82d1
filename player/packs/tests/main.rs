//! The pack library's integration tests, one binary.

mod common;
mod faults;
mod import;
mod stick;
mod watch;
