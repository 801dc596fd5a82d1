//! The pack formats' integration tests, one binary.

mod hostile;
mod paint;
mod readers;
