//! The installed packs on the kiosk's disk:
//!
//! ```text
//! LIBRARY/packs/NAME-SEQUENCE-DIGEST.lpk   verified, never changed once here
//! LIBRARY/current  -> packs/...            what plays
//! LIBRARY/previous -> packs/...            what `rollback` returns to
//! LIBRARY/staging/                         imports in progress
//! LIBRARY/lock                             one writer at a time (flock)
//! ```
//!
//! A pack reaches `packs/` only complete, synced and verified; `current`
//! and `previous` are symbolic links replaced by rename, so a kiosk killed
//! at any instant finds `current` naming a whole pack, old or new. Files
//! no link names are removed by the next writer.

use std::fs::File;
use std::io;
use std::path::{Path, PathBuf};

use crate::files::sync_dir;

pub const CURRENT: &str = "current";
pub const PREVIOUS: &str = "previous";
const PACKS: &str = "packs";
const STAGING: &str = "staging";
const LOCK: &str = "lock";

#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    #[error("the pack library {path}: cannot {what}: {error}")]
    Io {
        path: String,
        what: &'static str,
        error: io::Error,
    },
    #[error("the pack library's {link} link is damaged: {reason}")]
    BadLink { link: &'static str, reason: String },
    #[error("there is no previous pack to roll back to")]
    NoPrevious,
}

/// The library at a directory.
#[derive(Clone, Debug)]
pub struct Library {
    root: PathBuf,
}

/// Held while a writer changes the library; released when dropped, or by
/// the kernel when the process dies.
pub struct Lock {
    _file: File,
}

impl Library {
    /// The library at `root`, made if it is not there.
    pub fn open(root: &Path) -> Result<Library, StoreError> {
        let lib = Library {
            root: root.to_path_buf(),
        };
        for dir in [lib.root.clone(), lib.packs_dir(), lib.staging_dir()] {
            std::fs::create_dir_all(&dir).map_err(|e| lib.io("make its directories", e))?;
        }
        Ok(lib)
    }

    /// The library at `root` as it is, made nowhere (for readers such as
    /// the player at start, which may lack write access).
    pub fn at(root: &Path) -> Library {
        Library {
            root: root.to_path_buf(),
        }
    }

    pub fn root(&self) -> &Path {
        &self.root
    }

    fn io(&self, what: &'static str, error: io::Error) -> StoreError {
        StoreError::Io {
            path: self.root.display().to_string(),
            what,
            error,
        }
    }

    fn packs_dir(&self) -> PathBuf {
        self.root.join(PACKS)
    }

    pub(crate) fn staging_dir(&self) -> PathBuf {
        self.root.join(STAGING)
    }

    /// Waits for any other writer, then holds the library.
    pub fn lock(&self) -> Result<Lock, StoreError> {
        let file = std::fs::OpenOptions::new()
            .create(true)
            .truncate(false)
            .write(true)
            .open(self.root.join(LOCK))
            .map_err(|e| self.io("open its lock", e))?;
        rustix::fs::flock(&file, rustix::fs::FlockOperation::LockExclusive)
            .map_err(|e| self.io("lock it", e.into()))?;
        Ok(Lock { _file: file })
    }

    /// The pack a link names, if the link is there.
    fn link(&self, link: &'static str) -> Result<Option<PathBuf>, StoreError> {
        let target = match std::fs::read_link(self.root.join(link)) {
            Ok(t) => t,
            Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(None),
            Err(e) => {
                return Err(StoreError::BadLink {
                    link,
                    reason: e.to_string(),
                })
            }
        };
        // Only ever `packs/NAME`: a link edited by hand to point anywhere
        // else is not followed.
        let mut parts = target.components();
        let name = match (parts.next(), parts.next(), parts.next()) {
            (
                Some(std::path::Component::Normal(p)),
                Some(std::path::Component::Normal(n)),
                None,
            ) if p == PACKS => n.to_owned(),
            _ => {
                return Err(StoreError::BadLink {
                    link,
                    reason: format!("it points to {}, not into {PACKS}/", target.display()),
                })
            }
        };
        Ok(Some(self.packs_dir().join(name)))
    }

    /// The pack that plays.
    pub fn current(&self) -> Result<Option<PathBuf>, StoreError> {
        self.link(CURRENT)
    }

    /// The pack played before the current one.
    pub fn previous(&self) -> Result<Option<PathBuf>, StoreError> {
        self.link(PREVIOUS)
    }

    /// Every pack file in the library, in name order.
    pub fn installed(&self) -> Result<Vec<PathBuf>, StoreError> {
        let mut v: Vec<PathBuf> = match std::fs::read_dir(self.packs_dir()) {
            Ok(dir) => dir
                .filter_map(|e| e.ok())
                .map(|e| e.path())
                .filter(|p| p.extension().is_some_and(|x| x == "lpk"))
                .collect(),
            Err(e) if e.kind() == io::ErrorKind::NotFound => Vec::new(),
            Err(e) => return Err(self.io("list its packs", e)),
        };
        v.sort();
        Ok(v)
    }

    /// Points `link` at `packs/name`, atomically (a new link renamed over
    /// the old one).
    fn point(&self, link: &'static str, name: &str) -> Result<(), StoreError> {
        let tmp = self.root.join(format!(".{link}.new"));
        match std::fs::remove_file(&tmp) {
            Err(e) if e.kind() != io::ErrorKind::NotFound => {
                return Err(self.io("replace a link", e))
            }
            _ => {}
        }
        std::os::unix::fs::symlink(Path::new(PACKS).join(name), &tmp)
            .map_err(|e| self.io("make a link", e))?;
        std::fs::rename(&tmp, self.root.join(link)).map_err(|e| self.io("replace a link", e))
    }

    /// Moves a staged, synced and verified pack into the library as
    /// `name` and makes it current; the pack that was current becomes the
    /// previous one. Returns the installed file.
    pub(crate) fn commit(
        &self,
        _lock: &Lock,
        staged: &Path,
        name: &str,
    ) -> Result<PathBuf, StoreError> {
        let installed = self.packs_dir().join(name);
        std::fs::rename(staged, &installed).map_err(|e| self.io("move a pack into place", e))?;
        sync_dir(&self.packs_dir()).map_err(|e| self.io("sync its packs", e))?;
        let old = self.current()?;
        if let Some(old) = old.filter(|o| *o != installed) {
            let old_name = file_name(&old);
            self.point(PREVIOUS, &old_name)?;
        }
        self.point(CURRENT, name)?;
        sync_dir(&self.root).map_err(|e| self.io("sync its links", e))?;
        self.collect_garbage(_lock)?;
        Ok(installed)
    }

    /// Swaps the current and previous packs. Returns the pack now current.
    pub fn rollback(&self, lock: &Lock) -> Result<PathBuf, StoreError> {
        let previous = self.previous()?.ok_or(StoreError::NoPrevious)?;
        if !previous.is_file() {
            return Err(StoreError::BadLink {
                link: PREVIOUS,
                reason: format!("{} is not there", previous.display()),
            });
        }
        let current = self.current()?;
        self.point(CURRENT, &file_name(&previous))?;
        if let Some(c) = current {
            self.point(PREVIOUS, &file_name(&c))?;
        }
        sync_dir(&self.root).map_err(|e| self.io("sync its links", e))?;
        self.collect_garbage(lock)?;
        Ok(previous)
    }

    /// Removes what an interrupted import left in `staging/` and every
    /// pack neither link names. Returns the files removed.
    pub fn collect_garbage(&self, _lock: &Lock) -> Result<Vec<PathBuf>, StoreError> {
        let keep: Vec<PathBuf> = [self.current(), self.previous()]
            .into_iter()
            .filter_map(|l| l.ok().flatten())
            .collect();
        let mut removed = Vec::new();
        for p in self.installed()? {
            if !keep.contains(&p) {
                std::fs::remove_file(&p).map_err(|e| self.io("remove an old pack", e))?;
                removed.push(p);
            }
        }
        if let Ok(dir) = std::fs::read_dir(self.staging_dir()) {
            for e in dir.filter_map(|e| e.ok()) {
                std::fs::remove_file(e.path()).map_err(|e| self.io("clear its staging", e))?;
                removed.push(e.path());
            }
        }
        if !removed.is_empty() {
            sync_dir(&self.packs_dir()).map_err(|e| self.io("sync its packs", e))?;
        }
        Ok(removed)
    }
}

fn file_name(p: &Path) -> String {
    p.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default()
}
