//! Importing a pack into the library, in the order that lets nothing
//! unauthenticated be parsed and nothing incomplete be installed:
//!
//! 1. the first two tar members (the manifest and its signature, both
//!    capped) are read and the signature checked against the trusted keys:
//!    an unsigned or forged pack is refused before anything else is read;
//! 2. the manifest is held to this kiosk: its exhibit, a sequence above the
//!    installed one (unless forced), and room on the library's disk;
//! 3. the rest is streamed into `staging/`, every member's size and SHA-256
//!    checked against the manifest as it passes (memory stays flat, however
//!    large the pack);
//! 4. the staged file is synced and then checked whole, as the player will
//!    read it: container, signature, hashes, and every member parsed;
//! 5. only then is it moved into the library and made current.
//!
//! Any failure removes the staged file; what was installed is untouched.

use std::collections::HashMap;
use std::fs::File;
use std::io::{self, BufReader, Read, Write};
use std::path::{Path, PathBuf};

use lianpu_format::pack::{
    authenticate, hex_digest, hex_sha256, Manifest, Pack, PackError, MANIFEST, MAX_MANIFEST_BYTES,
    MAX_SIGNATURE_BYTES, SIGNATURE,
};
use sha2::{Digest, Sha256};

use crate::files::{free_bytes, open_regular, FileError};
use crate::store::{Library, Record, StoreError};

const BLOCK: u64 = 512;
/// Room kept free on the library's disk beyond the pack itself.
pub const SPARE_BYTES: u64 = 4 << 20;
const PROGRESS_EVERY: u64 = 4 << 20;

/// A public key packs may be signed with, and the name staff know it by.
#[derive(Clone, Debug)]
pub struct TrustedKey {
    pub name: String,
    pub text: String,
}

/// What a kiosk accepts.
#[derive(Clone, Debug, Default)]
pub struct Policy {
    /// The manifest name packs must carry (`[packs] exhibit`); `None`:
    /// any, with the sequence compared only against a pack of the same name.
    pub exhibit: Option<String>,
    pub keys: Vec<TrustedKey>,
}

impl Policy {
    /// The trusted keys' texts, in order (a signer's index is into these).
    pub fn key_texts(&self) -> Vec<&str> {
        self.keys.iter().map(|k| k.text.as_str()).collect()
    }
}

/// A pack as its manifest describes it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Summary {
    pub name: String,
    pub version: String,
    pub sequence: u64,
    pub created: String,
    pub characters: usize,
    /// The trusted key that signed it.
    pub signer: String,
    pub bytes: u64,
    /// The file it was read from.
    pub file: String,
    /// The SHA-256 of its manifest, in hex: two packs that share a name
    /// and sequence (a replay, or a rebuild) differ here or nowhere.
    pub manifest_digest: String,
}

impl Summary {
    fn of(m: &Manifest, head: &Head, signer: &str, bytes: u64, file: &str) -> Summary {
        Summary {
            name: m.name.clone(),
            version: m.version.clone(),
            sequence: m.sequence,
            created: m.created.clone(),
            characters: m.characters.len(),
            signer: signer.to_string(),
            bytes,
            file: file.to_string(),
            manifest_digest: head.manifest_digest.clone(),
        }
    }

    /// What tells this pack from another of its name and sequence: its
    /// file, when it was made and its manifest's digest.
    pub fn identity(&self) -> String {
        format!(
            "{}, created {}, manifest {}",
            self.file,
            self.created,
            &self.manifest_digest[..self.manifest_digest.len().min(12)]
        )
    }
}

impl std::fmt::Display for Summary {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        write!(
            f,
            "{} version {} (sequence {}, {} characters, {:.1} MB, signed by {})",
            self.name,
            self.version,
            self.sequence,
            self.characters,
            self.bytes as f64 / 1e6,
            self.signer
        )
    }
}

#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Outcome {
    /// Installed and made current.
    Installed { summary: Summary, path: PathBuf },
    /// The very same pack is already current: nothing changed.
    AlreadyCurrent { summary: Summary },
}

/// How far a copy is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Progress {
    pub done: u64,
    pub total: u64,
}

#[derive(Debug, thiserror::Error)]
pub enum ImportError {
    #[error(transparent)]
    File(#[from] FileError),
    #[error("cannot read {path}: {error} (was the stick pulled out?)")]
    Read { path: String, error: io::Error },
    #[error("{path} ended after {read} of its {size} bytes (the stick was pulled out, or the file is still being copied)")]
    Truncated { path: String, read: u64, size: u64 },
    #[error("{path} is not a pack: {reason}")]
    NotAPack { path: String, reason: String },
    #[error("{path}: {error}")]
    Pack { path: String, error: PackError },
    #[error("the pack is for the exhibit {found:?}; this kiosk shows {expected:?}")]
    OtherExhibit { found: String, expected: String },
    #[error("the pack is for the exhibit {found:?}; this library holds {installed:?}'s packs and no exhibit is configured: refused (name the exhibit in kiosk.toml's [packs] exhibit, or with --exhibit {found:?}, to change it)")]
    OtherExhibitInstalled { found: String, installed: String },
    #[error("{found} ({}) is not newer than the installed {installed}: refused (staff can force it)", found.identity())]
    Stale {
        found: Box<Summary>,
        /// The installed pack, described.
        installed: String,
    },
    #[error("the pack needs {need} bytes and the library's disk has {free} free")]
    NoSpace { need: u64, free: u64 },
    #[error("cannot write the pack into the library at {path}: {error}")]
    Write { path: String, error: io::Error },
    #[error(transparent)]
    Store(#[from] StoreError),
}

impl ImportError {
    /// A pack refused only for being older: staff may force it.
    pub fn is_stale(&self) -> bool {
        matches!(self, ImportError::Stale { .. })
    }
}

/// The first member's or second member's header and content.
struct Member {
    path: String,
    size: u64,
}

/// Reads a tar stream member by member, counting bytes and copying them
/// to `copy` once it is set.
struct Stream<R> {
    inner: R,
    read: u64,
    size: u64,
    path: String,
    copy: Option<File>,
    copy_path: PathBuf,
    /// Bytes read before there was a copy to write them to (the head).
    recorded: Vec<u8>,
    progress_at: u64,
}

impl Stream<BufReader<File>> {
    /// `path` opened to be read as a stream (a regular file only),
    /// through a buffer of `buffer` bytes.
    fn open(path: &Path, buffer: usize) -> Result<Self, ImportError> {
        let file = open_regular(path)?;
        let size = file
            .metadata()
            .map_err(|error| ImportError::Read {
                path: path.display().to_string(),
                error,
            })?
            .len();
        Ok(Stream {
            inner: BufReader::with_capacity(buffer, file),
            read: 0,
            size,
            path: path.display().to_string(),
            copy: None,
            copy_path: PathBuf::new(),
            recorded: Vec::new(),
            progress_at: 0,
        })
    }
}

impl<R: Read> Stream<R> {
    fn read_exact(&mut self, buf: &mut [u8]) -> Result<(), ImportError> {
        let mut at = 0;
        while at < buf.len() {
            match self.inner.read(&mut buf[at..]) {
                Ok(0) => {
                    return Err(ImportError::Truncated {
                        path: self.path.clone(),
                        read: self.read + at as u64,
                        size: self.size,
                    })
                }
                Ok(n) => at += n,
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                Err(error) => {
                    return Err(ImportError::Read {
                        path: self.path.clone(),
                        error,
                    })
                }
            }
        }
        self.read += buf.len() as u64;
        match &mut self.copy {
            Some(out) => out.write_all(buf).map_err(|error| ImportError::Write {
                path: self.copy_path.display().to_string(),
                error,
            })?,
            None => self.recorded.extend_from_slice(buf),
        }
        Ok(())
    }

    /// The next member's header; `None` at the archive's end marker.
    fn header(&mut self) -> Result<Option<Member>, ImportError> {
        let mut block = [0u8; BLOCK as usize];
        self.read_exact(&mut block)?;
        if block.iter().all(|&b| b == 0) {
            return Ok(None);
        }
        let bad = |reason: String| ImportError::NotAPack {
            path: self.path.clone(),
            reason,
        };
        let h = tar::Header::from_byte_slice(&block);
        let sum = h.cksum().map_err(|_| {
            bad(format!(
                "a damaged tar header at byte {}",
                self.read - BLOCK
            ))
        })?;
        let computed: u32 = block[..148].iter().map(|&b| u32::from(b)).sum::<u32>()
            + 8 * u32::from(b' ')
            + block[156..].iter().map(|&b| u32::from(b)).sum::<u32>();
        if sum != computed {
            return Err(bad(format!(
                "the tar header at byte {} fails its checksum",
                self.read - BLOCK
            )));
        }
        if h.entry_type() != tar::EntryType::Regular {
            return Err(bad(format!(
                "the member at byte {} is not a regular file (packs hold only files, with no extended headers)",
                self.read - BLOCK
            )));
        }
        let path = String::from_utf8(h.path_bytes().into_owned())
            .map_err(|_| bad("a member's name is not UTF-8".into()))?;
        let size = h
            .size()
            .map_err(|_| bad(format!("{path}: its size is not a number")))?;
        if size > self.size {
            return Err(bad(format!(
                "{path}: {size} bytes, more than the whole file"
            )));
        }
        Ok(Some(Member { path, size }))
    }

    /// A member's content and its padding, to `sink` in pieces.
    fn content(
        &mut self,
        size: u64,
        mut sink: impl FnMut(&[u8]),
        progress: &mut dyn FnMut(Progress),
    ) -> Result<(), ImportError> {
        let mut buf = vec![0u8; 1 << 16];
        let mut left = size;
        while left > 0 {
            let n = left.min(buf.len() as u64) as usize;
            self.read_exact(&mut buf[..n])?;
            sink(&buf[..n]);
            left -= n as u64;
            if self.read >= self.progress_at {
                self.progress_at = self.read + PROGRESS_EVERY;
                progress(Progress {
                    done: self.read,
                    total: self.size,
                });
            }
        }
        let pad = (BLOCK - size % BLOCK) % BLOCK;
        let mut padding = [0u8; BLOCK as usize];
        self.read_exact(&mut padding[..pad as usize])
    }

    /// A small member whole (the manifest, the signature), within `cap`;
    /// `too_big` says what is wrong with a larger one.
    fn small(
        &mut self,
        m: &Member,
        cap: usize,
        too_big: fn(String) -> PackError,
    ) -> Result<Vec<u8>, ImportError> {
        if m.size > cap as u64 {
            return Err(ImportError::Pack {
                path: self.path.clone(),
                error: too_big(format!(
                    "{} is {} bytes, over the {cap} it may have",
                    m.path, m.size
                )),
            });
        }
        let mut v = Vec::with_capacity(m.size as usize);
        self.content(m.size, |b| v.extend_from_slice(b), &mut |_| {})?;
        Ok(v)
    }
}

/// The manifest of a pack file, read from its head and authenticated
/// (nothing past the signature is read).
pub fn read_head(path: &Path, policy: &Policy) -> Result<(Manifest, Summary), ImportError> {
    let mut s = Stream::open(path, 1 << 16)?;
    let size = s.size;
    let (manifest, h) = head(&mut s, policy)?;
    let summary = Summary::of(&manifest, &h, &policy.keys[h.signer].name, size, &s.path);
    Ok((manifest, summary))
}

/// What the head of a pack gives besides its manifest.
struct Head {
    /// The trusted key's index.
    signer: usize,
    manifest_digest: String,
}

/// Reads and authenticates the manifest: returns it, its signer and its
/// digest.
fn head<R: Read>(s: &mut Stream<R>, policy: &Policy) -> Result<(Manifest, Head), ImportError> {
    let pack_err = |path: &str, error| ImportError::Pack {
        path: path.to_string(),
        error,
    };
    let first = s.header()?.ok_or_else(|| ImportError::NotAPack {
        path: s.path.clone(),
        reason: "it is an empty tar archive".into(),
    })?;
    if first.path != MANIFEST {
        return Err(pack_err(&s.path, PackError::NoManifest));
    }
    let manifest = s.small(&first, MAX_MANIFEST_BYTES, PackError::Manifest)?;
    let signature = match s.header()? {
        Some(m) if m.path == SIGNATURE => {
            Some(s.small(&m, MAX_SIGNATURE_BYTES, PackError::Signature)?)
        }
        _ => None,
    };
    let manifest_digest = hex_sha256(&manifest);
    let (m, signer) = authenticate(&manifest, signature.as_deref(), &policy.key_texts())
        .map_err(|e| pack_err(&s.path, e))?;
    Ok((
        m,
        Head {
            signer,
            manifest_digest,
        },
    ))
}

/// A file name for the library: the pack's name made plain, its sequence,
/// and a digest of its manifest (two different packs never share one).
fn library_name(m: &Manifest, manifest_digest: &str) -> String {
    let plain: String = m
        .name
        .chars()
        .take(48)
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect();
    format!("{plain}-{}-{}.lpk", m.sequence, &manifest_digest[..12])
}

/// Imports the pack at `source` into `library` (see the module's notes
/// for the order). `force` installs a pack that is not newer.
pub fn import(
    library: &Library,
    source: &Path,
    policy: &Policy,
    force: bool,
    progress: &mut dyn FnMut(Progress),
) -> Result<Outcome, ImportError> {
    let mut s = Stream::open(source, 1 << 20)?;
    let size = s.size;
    let (manifest, h) = head(&mut s, policy)?;
    let summary = Summary::of(&manifest, &h, &policy.keys[h.signer].name, size, &s.path);
    if let Some(expected) = &policy.exhibit {
        if &manifest.name != expected {
            return Err(ImportError::OtherExhibit {
                found: manifest.name,
                expected: expected.clone(),
            });
        }
    }

    let lock = library.lock()?;
    // What an import killed earlier left behind goes first: its space
    // counts towards this one.
    library.collect_garbage(&lock)?;
    let state = library.state()?;
    let mut current_verifies = true;
    if let Some(record) = &state.current {
        let head = read_head(&library.path_of(record), policy);
        current_verifies = head.is_ok();
        if let Ok((installed, _)) = &head {
            if *installed == manifest {
                return Ok(Outcome::AlreadyCurrent { summary });
            }
        }
        // The name and sequence recorded at install, so that a current
        // pack damaged since cannot lift the check; a library from before
        // the state file has only the pack's own.
        let recorded = match (&record.name, record.sequence, &head) {
            (Some(name), Some(sequence), _) => Some((name.clone(), sequence)),
            (_, _, Ok((m, _))) => Some((m.name.clone(), m.sequence)),
            _ => None,
        };
        if let Some((name, sequence)) = recorded {
            // With no exhibit configured, the library's own is the one it
            // holds: a pack for another is not an update of it.
            if policy.exhibit.is_none() && name != manifest.name {
                return Err(ImportError::OtherExhibitInstalled {
                    found: manifest.name,
                    installed: name,
                });
            }
            if name == manifest.name && manifest.sequence <= sequence && !force {
                let installed = match &head {
                    Ok((_, installed)) => format!("{installed} ({})", installed.identity()),
                    Err(e) => {
                        format!("{name} (sequence {sequence}, whose file no longer verifies: {e})")
                    }
                };
                return Err(ImportError::Stale {
                    found: Box::new(summary),
                    installed,
                });
            }
        }
    }
    let free = free_bytes(&library.staging_dir()).map_err(|error| ImportError::Write {
        path: library.root().display().to_string(),
        error,
    })?;
    if size + SPARE_BYTES > free {
        return Err(ImportError::NoSpace {
            need: size + SPARE_BYTES,
            free,
        });
    }

    let staged = library
        .staging_dir()
        .join(format!("import-{}.partial", std::process::id()));
    let result = stage(&mut s, &staged, &manifest, progress)
        .and_then(|streamed| check_staged(&staged, policy, &manifest, &streamed))
        .and_then(|digest| {
            let record = Record {
                file: library_name(&manifest, &digest),
                name: Some(manifest.name.clone()),
                sequence: Some(manifest.sequence),
            };
            Ok(library.commit(&lock, &staged, record, current_verifies)?)
        });
    match result {
        Ok(path) => Ok(Outcome::Installed { summary, path }),
        Err(e) => {
            let _ = std::fs::remove_file(&staged);
            Err(e)
        }
    }
}

/// Each member's byte range in the staged file and the SHA-256 of the
/// bytes written there, hashed as they streamed past.
type Streamed = HashMap<String, (std::ops::Range<usize>, String)>;

/// Copies the whole pack into `staged`, checking each member against the
/// manifest as it streams past, and syncs it.
fn stage<R: Read>(
    s: &mut Stream<R>,
    staged: &Path,
    manifest: &Manifest,
    progress: &mut dyn FnMut(Progress),
) -> Result<Streamed, ImportError> {
    let write_err = |error| ImportError::Write {
        path: staged.display().to_string(),
        error,
    };
    let mut out = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(staged)
        .map_err(write_err)?;
    out.write_all(&std::mem::take(&mut s.recorded))
        .map_err(write_err)?;
    s.copy = Some(out);
    s.copy_path = staged.to_path_buf();
    let listed: HashMap<&str, (u64, &str)> = manifest
        .files
        .iter()
        .map(|f| (f.path.as_str(), (f.size, f.sha256.as_str())))
        .collect();
    let mut streamed = Streamed::new();
    let bad = |path: &str, error| ImportError::Pack {
        path: path.to_string(),
        error,
    };
    while let Some(m) = s.header()? {
        let Some(&(size, sha)) = listed.get(m.path.as_str()) else {
            return Err(bad(&s.path, PackError::Unlisted { path: m.path }));
        };
        if size != m.size {
            return Err(bad(
                &s.path,
                PackError::Size {
                    path: m.path,
                    expected: size,
                    actual: m.size,
                },
            ));
        }
        // A name seen before is refused before its content is read.
        if streamed.contains_key(&m.path) {
            return Err(ImportError::NotAPack {
                path: s.path.clone(),
                reason: format!("{} appears twice", m.path),
            });
        }
        let start = s.read as usize;
        let mut hasher = Sha256::new();
        s.content(m.size, |b| hasher.update(b), progress)?;
        let digest = hex_digest(&hasher.finalize());
        if digest != sha {
            return Err(bad(&s.path, PackError::Digest { path: m.path }));
        }
        let range = start..start + m.size as usize;
        streamed.insert(m.path, (range, digest));
    }
    if let Some(f) = manifest
        .files
        .iter()
        .find(|f| !streamed.contains_key(&f.path))
    {
        return Err(bad(
            &s.path,
            PackError::Missing {
                path: f.path.clone(),
            },
        ));
    }
    // The end marker's second block and any padding after it.
    let mut rest = [0u8; BLOCK as usize];
    while s.read < s.size {
        let n = (s.size - s.read).min(BLOCK) as usize;
        s.read_exact(&mut rest[..n])?;
    }
    let mut extra = [0u8; 1];
    if s.inner
        .read(&mut extra)
        .map_err(|error| ImportError::Read {
            path: s.path.clone(),
            error,
        })?
        != 0
    {
        return Err(ImportError::NotAPack {
            path: s.path.clone(),
            reason: "it grew while it was read".into(),
        });
    }
    let out = s.copy.take().expect("set above");
    out.sync_all().map_err(write_err)?;
    progress(Progress {
        done: s.read,
        total: s.size,
    });
    Ok(streamed)
}

/// Checks the staged file whole, as the player will open it (its tar
/// structure, the signature, every member parsed); returns the manifest's
/// digest. A member found where it was written is not hashed again: its
/// bytes are those hashed while streaming, synced.
fn check_staged(
    staged: &Path,
    policy: &Policy,
    manifest: &Manifest,
    streamed: &Streamed,
) -> Result<String, ImportError> {
    let file = File::open(staged).map_err(|error| ImportError::Write {
        path: staged.display().to_string(),
        error,
    })?;
    // SAFETY: the staged file is ours alone (a private name under the
    // library's lock) and nothing writes it any more.
    let map = unsafe { memmap2::Mmap::map(&file) }.map_err(|error| ImportError::Write {
        path: staged.display().to_string(),
        error,
    })?;
    let err = |error| ImportError::Pack {
        path: staged.display().to_string(),
        error,
    };
    let mut digest =
        |path: &str, range: std::ops::Range<usize>, bytes: &[u8]| match streamed.get(path) {
            Some((r, d)) if *r == range => d.clone(),
            _ => hex_sha256(bytes),
        };
    let (pack, _) = Pack::open_signed_with(&map, &policy.key_texts(), &mut digest).map_err(err)?;
    if &pack.manifest != manifest {
        return Err(err(PackError::Inconsistent(
            "the manifest changed while the pack was copied".into(),
        )));
    }
    pack.validate_contents().map_err(err)?;
    // No sync of staging/ here: the commit renames the file into packs/
    // and syncs that directory.
    Ok(hex_sha256(pack.manifest_bytes()))
}
