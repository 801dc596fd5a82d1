//! Errors that name the file, the line and the item at fault.

use std::fmt;
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub struct SourceError {
    pub file: PathBuf,
    pub line: Option<usize>,
    pub item: String,
    pub message: String,
}

impl fmt::Display for SourceError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file.display())?;
        if let Some(line) = self.line {
            write!(f, ":{line}")?;
        }
        if !self.item.is_empty() {
            write!(f, ": {}", self.item)?;
        }
        write!(f, ": {}", self.message)
    }
}

impl SourceError {
    pub fn new(file: &Path, item: impl Into<String>, message: impl Into<String>) -> Self {
        SourceError {
            file: file.to_owned(),
            line: None,
            item: item.into(),
            message: message.into(),
        }
    }

    pub fn at(
        file: &Path,
        text: &str,
        offset: usize,
        item: impl Into<String>,
        message: impl Into<String>,
    ) -> Self {
        SourceError {
            file: file.to_owned(),
            line: Some(line_of(text, offset)),
            item: item.into(),
            message: message.into(),
        }
    }
}

pub fn line_of(text: &str, offset: usize) -> usize {
    text.as_bytes()[..offset.min(text.len())]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
        + 1
}

/// "did you mean" for a misspelt name.
pub fn suggest<'a>(name: &str, known: impl IntoIterator<Item = &'a str>) -> String {
    let best = known
        .into_iter()
        .map(|k| (strsim::jaro_winkler(name, k), k))
        .filter(|(s, _)| *s > 0.8)
        .max_by(|a, b| a.0.total_cmp(&b.0));
    match best {
        Some((_, k)) => format!(" (did you mean {k:?}?)"),
        None => String::new(),
    }
}

pub type Result<T, E = SourceError> = std::result::Result<T, E>;
