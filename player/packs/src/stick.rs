//! What is on a stick (or in a folder a sync tool fills): the one pack
//! file at its top level, or why there is not exactly one that can be
//! read safely.

use std::path::{Path, PathBuf};

use crate::files::kind_of;

/// The report written back to a writable stick.
pub const REPORT: &str = "lianpu-import-report.txt";

#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum StickError {
    #[error("cannot list {dir}: {error}")]
    List { dir: String, error: String },
    #[error("the stick holds no pack (a file ending in .lpk at its top level)")]
    NoPack,
    #[error("the stick holds {} packs ({}); it must hold one", .0.len(), .0.join(", "))]
    Several(Vec<String>),
    #[error("{name:?}: a pack's file name may hold only letters, digits, '.', '-' and '_'")]
    OddName { name: String },
    #[error("{name} is {kind}, not a pack file")]
    NotAFile { name: String, kind: &'static str },
    #[error("{name} is a link to {target}, outside the stick")]
    LinkOutside { name: String, target: String },
}

/// A stick's pack, or `None` where the folder is empty of packs and not a
/// stick of its own (a sync folder waiting for its first pack).
pub fn find_pack(dir: &Path) -> Result<Option<PathBuf>, StickError> {
    let list = |e: std::io::Error| StickError::List {
        dir: dir.display().to_string(),
        error: e.to_string(),
    };
    let mut found = Vec::new();
    for entry in std::fs::read_dir(dir).map_err(list)? {
        let entry = entry.map_err(list)?;
        let raw = entry.file_name();
        let lossy = raw.to_string_lossy().into_owned();
        // Hidden files are the OS's own (.Trashes, .fseventsd, ._x).
        if lossy.starts_with('.') || !lossy.to_ascii_lowercase().ends_with(".lpk") {
            continue;
        }
        let plain = raw.to_str().is_some_and(|n| {
            n.chars()
                .all(|c| c.is_ascii_alphanumeric() || matches!(c, '.' | '-' | '_'))
        });
        if !plain {
            return Err(StickError::OddName { name: lossy });
        }
        let path = entry.path();
        let meta = std::fs::symlink_metadata(&path).map_err(list)?;
        if meta.file_type().is_symlink() {
            let target = std::fs::canonicalize(&path).map_err(list)?;
            let root = std::fs::canonicalize(dir).map_err(list)?;
            if !target.starts_with(&root) {
                return Err(StickError::LinkOutside {
                    name: lossy,
                    target: target.display().to_string(),
                });
            }
            let kind = std::fs::metadata(&target).map_err(list)?.file_type();
            if !kind.is_file() {
                return Err(StickError::NotAFile {
                    name: lossy,
                    kind: kind_of(kind),
                });
            }
        } else if !meta.is_file() {
            return Err(StickError::NotAFile {
                name: lossy,
                kind: kind_of(meta.file_type()),
            });
        }
        found.push((lossy, path));
    }
    found.sort();
    match found.len() {
        0 if is_mount_point(dir) => Err(StickError::NoPack),
        0 => Ok(None),
        1 => Ok(found.pop().map(|(_, p)| p)),
        _ => Err(StickError::Several(
            found.into_iter().map(|(n, _)| n).collect(),
        )),
    }
}

/// Whether `dir` is the root of a filesystem of its own (a mounted stick).
pub fn is_mount_point(dir: &Path) -> bool {
    use std::os::unix::fs::MetadataExt;
    let (Ok(here), Ok(up)) = (std::fs::metadata(dir), std::fs::metadata(dir.join(".."))) else {
        return false;
    };
    here.dev() != up.dev() || here.ino() == up.ino()
}

/// Writes `text` as the stick's report, when the stick takes writes; says
/// why not otherwise (a read-only mount is the normal case).
pub fn write_report(dir: &Path, text: &str) -> std::io::Result<()> {
    let tmp = dir.join(format!(".{REPORT}.new"));
    std::fs::write(&tmp, text)?;
    std::fs::rename(&tmp, dir.join(REPORT))
}
