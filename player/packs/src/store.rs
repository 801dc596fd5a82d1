//! The installed packs on the kiosk's disk:
//!
//! ```text
//! LIBRARY/packs/NAME-SEQUENCE-DIGEST.lpk   verified, never changed once here
//! LIBRARY/state                            which pack is current and which
//!                                          previous, with their names and
//!                                          sequences (TOML)
//! LIBRARY/staging/                         imports in progress
//! LIBRARY/lock                             one writer at a time (flock)
//! ```
//!
//! A pack reaches `packs/` only complete, synced and verified. The state is
//! one file, written whole to `.state.new`, synced and renamed over the
//! old one, so `current` and `previous` change together: a kiosk killed
//! or cut off at any instant finds the state before the change or after
//! it, never a mix (two links re-pointed one after the other lost the
//! rollback pack between them). A pack no durable state names is removed
//! by the next writer, only after the new state is on disk. The installed
//! sequence is kept in the state, apart from the pack file, so a damaged
//! current pack cannot open a downgrade.
//!
//! Libraries written before the state file have `current` and `previous`
//! symbolic links; they are read until the first change writes the state,
//! and removed after it.

use std::fs::File;
use std::io::{self, Write};
use std::path::{Path, PathBuf};

use crate::files::sync_dir;

const STATE: &str = "state";
const STATE_NEW: &str = ".state.new";
const STATE_FORMAT: u32 = 1;
const LEGACY_CURRENT: &str = "current";
const LEGACY_PREVIOUS: &str = "previous";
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
    #[error("the pack library's state file is damaged: {reason} (while it is, nothing is installed or removed; to start the library afresh, remove its state file and import a pack again)")]
    BadState { reason: String },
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

    /// The state as recorded: the state file, else (a library from before
    /// it) the two links, whose packs' names and sequences are not known
    /// here.
    pub fn state(&self) -> Result<State, StoreError> {
        match std::fs::read_to_string(self.root.join(STATE)) {
            Ok(text) => {
                let state: State = toml::from_str(&text).map_err(|e| StoreError::BadState {
                    reason: e.message().to_string(),
                })?;
                if state.format != STATE_FORMAT {
                    return Err(StoreError::BadState {
                        reason: format!(
                            "format {}, where this player writes {STATE_FORMAT}",
                            state.format
                        ),
                    });
                }
                for record in [&state.current, &state.previous].into_iter().flatten() {
                    check_file_name(&record.file)?;
                }
                Ok(state)
            }
            Err(e) if e.kind() == io::ErrorKind::NotFound => Ok(State {
                format: STATE_FORMAT,
                current: self.legacy_link(LEGACY_CURRENT)?.map(Record::file),
                previous: self.legacy_link(LEGACY_PREVIOUS)?.map(Record::file),
            }),
            Err(e) => Err(self.io("read its state", e)),
        }
    }

    /// Writes `state` so that it replaces the old one in one step, durably,
    /// then removes the links of a library from before the state file.
    fn write_state(&self, state: &State) -> Result<(), StoreError> {
        let text = format!(
            "# The pack library's state, written by lianpu-player: do not edit.\n{}",
            toml::to_string(state).expect("the state serialises")
        );
        let new = self.root.join(STATE_NEW);
        let written = (|| {
            let mut f = std::fs::File::create(&new)?;
            f.write_all(text.as_bytes())?;
            f.sync_all()
        })();
        written.map_err(|e| self.io("write its state", e))?;
        std::fs::rename(&new, self.root.join(STATE))
            .map_err(|e| self.io("replace its state", e))?;
        sync_dir(&self.root).map_err(|e| self.io("sync its state", e))?;
        let mut removed = false;
        for link in [LEGACY_CURRENT, LEGACY_PREVIOUS] {
            match std::fs::remove_file(self.root.join(link)) {
                Ok(()) => removed = true,
                Err(e) if e.kind() == io::ErrorKind::NotFound => {}
                Err(e) => return Err(self.io("remove an old link", e)),
            }
        }
        if removed {
            sync_dir(&self.root).map_err(|e| self.io("sync its state", e))?;
        }
        Ok(())
    }

    /// The pack a link of a library from before the state file names, if
    /// the link is there.
    fn legacy_link(&self, link: &'static str) -> Result<Option<String>, StoreError> {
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
        match (parts.next(), parts.next(), parts.next()) {
            (
                Some(std::path::Component::Normal(p)),
                Some(std::path::Component::Normal(n)),
                None,
            ) if p == PACKS => Ok(Some(n.to_string_lossy().into_owned())),
            _ => Err(StoreError::BadLink {
                link,
                reason: format!("it points to {}, not into {PACKS}/", target.display()),
            }),
        }
    }

    /// The path of a recorded pack.
    pub fn path_of(&self, record: &Record) -> PathBuf {
        self.packs_dir().join(&record.file)
    }

    /// The pack that plays.
    pub fn current(&self) -> Result<Option<PathBuf>, StoreError> {
        Ok(self.state()?.current.map(|r| self.path_of(&r)))
    }

    /// The pack played before the current one.
    pub fn previous(&self) -> Result<Option<PathBuf>, StoreError> {
        Ok(self.state()?.previous.map(|r| self.path_of(&r)))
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

    /// Moves a staged, synced and verified pack into the library as
    /// `installed.file` and makes it current; the pack that was current
    /// becomes the previous one, in the same state. Returns the installed
    /// file.
    /// A current pack that no longer verifies (`current_verifies` false)
    /// is not made the rollback target: the previous one stays it.
    pub(crate) fn commit(
        &self,
        lock: &Lock,
        staged: &Path,
        installed: Record,
        current_verifies: bool,
    ) -> Result<PathBuf, StoreError> {
        check_file_name(&installed.file)?;
        let path = self.path_of(&installed);
        let old = self.state()?;
        std::fs::rename(staged, &path).map_err(|e| self.io("move a pack into place", e))?;
        sync_dir(&self.packs_dir()).map_err(|e| self.io("sync its packs", e))?;
        let previous = match old.current {
            Some(c) if c.file != installed.file && current_verifies => Some(c),
            _ => old.previous,
        }
        .filter(|p| p.file != installed.file);
        self.write_state(&State {
            format: STATE_FORMAT,
            current: Some(installed),
            previous,
        })?;
        self.collect_garbage(lock)?;
        Ok(path)
    }

    /// Swaps the current and previous packs. Returns the pack now current.
    pub fn rollback(&self, lock: &Lock) -> Result<PathBuf, StoreError> {
        let state = self.state()?;
        let previous = state.previous.ok_or(StoreError::NoPrevious)?;
        let path = self.path_of(&previous);
        if !path.is_file() {
            return Err(StoreError::BadLink {
                link: "previous",
                reason: format!("{} is not there", path.display()),
            });
        }
        self.write_state(&State {
            format: STATE_FORMAT,
            current: Some(previous),
            previous: state.current,
        })?;
        self.collect_garbage(lock)?;
        Ok(path)
    }

    /// Removes what an interrupted import left in `staging/` and every
    /// pack the state does not name. Returns the files removed.
    pub fn collect_garbage(&self, _lock: &Lock) -> Result<Vec<PathBuf>, StoreError> {
        let state = self.state()?;
        let mut keep: Vec<PathBuf> = [state.current, state.previous]
            .into_iter()
            .flatten()
            .map(|r| self.path_of(&r))
            .collect();
        // Links a change left behind (killed before it removed them) may
        // still be what a reader falls back to: their packs stay too.
        for link in [LEGACY_CURRENT, LEGACY_PREVIOUS] {
            if let Ok(Some(file)) = self.legacy_link(link) {
                keep.push(self.packs_dir().join(file));
            }
        }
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

/// A pack the state names: its file in `packs/` and, from its verified
/// manifest at install, its name and sequence (unknown for a pack a
/// library from before the state file names).
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Record {
    pub file: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sequence: Option<u64>,
}

impl Record {
    fn file(file: String) -> Record {
        Record {
            file,
            name: None,
            sequence: None,
        }
    }
}

/// Which pack plays and which `rollback` returns to.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct State {
    /// Always 1: required, so that an empty or cut-short file (a disk
    /// that lost it) reads as damaged, never as a library with no packs,
    /// whose next writer would remove them all.
    pub format: u32,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub current: Option<Record>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub previous: Option<Record>,
}

/// A state naming anything but a file directly in `packs/` is refused.
fn check_file_name(file: &str) -> Result<(), StoreError> {
    let mut parts = Path::new(file).components();
    let plain = matches!(
        (parts.next(), parts.next()),
        (Some(std::path::Component::Normal(_)), None)
    );
    if plain && file.ends_with(".lpk") {
        Ok(())
    } else {
        Err(StoreError::BadState {
            reason: format!("it names {file:?}, not a pack file in {PACKS}/"),
        })
    }
}
