//! Lianpu content formats.
//!
//! Pure readers and writers over byte slices: no files, no GPU. Every reader
//! checks each count, offset and length before use and returns a
//! [`FormatError`] naming what was wrong and where; none panics on any input.
//! `content/FORMAT.md` documents every byte.

pub mod action_units;
pub mod bytes;
pub mod colours;
pub mod features;
pub mod pack;
pub mod paint_frames;
pub mod poses;
pub mod quant;
pub mod reach;
pub mod texture;
pub mod track;
pub mod tree;

#[derive(Debug, thiserror::Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum FormatError {
    #[error("{what}: file ends early at byte {offset} (needs {needed} bytes, {available} left)")]
    Truncated {
        what: &'static str,
        offset: usize,
        needed: usize,
        available: usize,
    },
    #[error("{what}: wrong magic {found:?}; this is not a Lianpu {what} file")]
    BadMagic { what: &'static str, found: [u8; 4] },
    #[error("{what}: format version {found}, this reader supports version {supported}")]
    Version {
        what: &'static str,
        found: u16,
        supported: u16,
    },
    #[error("{what} at byte {offset}: not a finite number")]
    NotFinite { what: &'static str, offset: usize },
    #[error("{what}: {count} entries is more than this machine can address")]
    TooLarge { what: &'static str, count: u64 },
    #[error("{what} at byte {offset}: {reason}")]
    Invalid {
        what: &'static str,
        offset: usize,
        reason: String,
    },
}

impl FormatError {
    pub fn invalid(what: &'static str, offset: usize, reason: String) -> Self {
        FormatError::Invalid {
            what,
            offset,
            reason,
        }
    }
}
