//! Opening what a stick or a config names without trusting it: only
//! regular files, looked at after opening so the check cannot race the path.

use std::fs::File;
use std::io;
use std::path::Path;

#[derive(Debug, thiserror::Error)]
pub enum FileError {
    #[error("cannot read {path}: {error}")]
    Io { path: String, error: io::Error },
    #[error("{path} is {kind}, not a file")]
    NotAFile { path: String, kind: &'static str },
}

pub fn kind_of(t: std::fs::FileType) -> &'static str {
    use std::os::unix::fs::FileTypeExt;
    if t.is_dir() {
        "a directory"
    } else if t.is_fifo() {
        "a FIFO"
    } else if t.is_socket() {
        "a socket"
    } else if t.is_block_device() || t.is_char_device() {
        "a device"
    } else if t.is_symlink() {
        "a symbolic link"
    } else {
        "a regular file"
    }
}

/// Opens `path` for reading only if it is a regular file: a FIFO would
/// block forever and a device (`/dev/zero`) never ends.
pub fn open_regular(path: &Path) -> Result<File, FileError> {
    let io = |error| FileError::Io {
        path: path.display().to_string(),
        error,
    };
    let not_a_file = |t: std::fs::FileType| FileError::NotAFile {
        path: path.display().to_string(),
        kind: kind_of(t),
    };
    // O_NONBLOCK: opening a FIFO does not wait for a writer, so what was
    // opened can be looked at (fstat) and refused.
    use std::os::unix::fs::OpenOptionsExt;
    let file = match std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(rustix::fs::OFlags::NONBLOCK.bits() as i32)
        .open(path)
    {
        Ok(file) => file,
        // A socket cannot be opened: say what it is rather than why not.
        Err(e) => {
            return Err(match std::fs::metadata(path) {
                Ok(meta) if !meta.is_file() => not_a_file(meta.file_type()),
                _ => io(e),
            })
        }
    };
    let kind = file.metadata().map_err(io)?.file_type();
    if !kind.is_file() {
        return Err(not_a_file(kind));
    }
    Ok(file)
}

/// Flushes a directory's entries (a rename or a new name in it) to disk.
pub fn sync_dir(dir: &Path) -> io::Result<()> {
    File::open(dir)?.sync_all()
}

/// Bytes free to an unprivileged writer on the filesystem holding `path`.
pub fn free_bytes(path: &Path) -> io::Result<u64> {
    let s = rustix::fs::statvfs(path)?;
    Ok(s.f_bavail.saturating_mul(s.f_frsize))
}
