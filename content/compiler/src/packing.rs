//! Writing a pack: a deterministic tar, written to a temporary file beside
//! the target and renamed into place, so a failed build leaves nothing.

use std::io::Write;
use std::path::Path;

use lianpu_format::pack::{Manifest, Pack, PackError};

use crate::signing::SecretKey;

// The writer is the format's, beside its reader.
pub use lianpu_format::pack::{file_entries, manifest_json, tar_bytes, trusted_comment};

/// Where a character's files live inside the pack (FORMAT.md, "Layout").
pub struct Layout {
    dir: String,
}

impl Layout {
    pub fn of(character: &str) -> Layout {
        Layout {
            dir: format!("characters/{character}"),
        }
    }

    pub fn tree(&self) -> String {
        format!("{}/tree.lpst", self.dir)
    }

    pub fn features(&self) -> String {
        format!("{}/features.lpft", self.dir)
    }

    pub fn poses(&self) -> String {
        format!("{}/poses.lppl", self.dir)
    }

    pub fn scheme(&self, id: &str) -> String {
        format!("{}/schemes/{id}.lpcs", self.dir)
    }

    pub fn paint(&self, scheme: &str) -> String {
        format!("{}/paint/{scheme}.lptx", self.dir)
    }

    pub fn paint_frames(&self) -> String {
        format!("{}/paint-frames.lpuv", self.dir)
    }

    pub fn clip(&self, id: &str) -> String {
        format!("{}/clips/{id}.lptk", self.dir)
    }

    pub fn audio(&self, clip: &str) -> String {
        format!("{}/audio/{clip}.wav", self.dir)
    }
}

/// Where the captions' font lives in a pack.
pub const CAPTION_FONT: &str = "fonts/captions.otf";

/// `pack` written again after `edit` changes its manifest and files (its
/// file list is recomputed from the files), signed by `key` or unsigned:
/// what a tool that rewrites a pack, or a holder of the key, produces.
pub fn repacked(
    pack: &[u8],
    key: Option<&SecretKey>,
    edit: impl FnOnce(&mut Manifest, &mut Vec<(String, Vec<u8>)>) -> Result<(), String>,
) -> Result<Vec<u8>, String> {
    let pack = Pack::open(pack).map_err(|e| e.to_string())?;
    let mut manifest = pack.manifest.clone();
    let mut files = manifest
        .files
        .iter()
        .map(|f| {
            pack.file(&f.path)
                .map(|b| (f.path.clone(), b.to_vec()))
                .ok_or_else(|| format!("the pack lists {} but does not hold it", f.path))
        })
        .collect::<Result<Vec<_>, _>>()?;
    edit(&mut manifest, &mut files)?;
    manifest.files = file_entries(&files);
    assemble(&manifest, &files, key, 0).map_err(|e| e.to_string())
}

pub fn assemble(
    manifest: &Manifest,
    files: &[(String, Vec<u8>)],
    key: Option<&SecretKey>,
    mtime: u64,
) -> std::io::Result<Vec<u8>> {
    let json = manifest_json(manifest);
    let sig = key.map(|k| k.sign(&json, &trusted_comment(manifest)));
    tar_bytes(&json, sig.as_deref(), files, mtime)
}

/// Writes `bytes` to `out` atomically.
pub fn write_atomic(out: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let dir = out
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir)?;
    let mut tmp = tempfile::Builder::new()
        .prefix(".lianpu-pack-")
        .tempfile_in(dir)?;
    tmp.write_all(bytes)?;
    tmp.as_file().sync_all()?;
    // Temporary files are private; a pack is for others to read.
    #[cfg(unix)]
    std::fs::set_permissions(
        tmp.path(),
        std::os::unix::fs::PermissionsExt::from_mode(0o644),
    )?;
    tmp.persist(out).map_err(|e| e.error)?;
    Ok(())
}

#[derive(Debug, thiserror::Error)]
pub enum ResignError {
    #[error(transparent)]
    Pack(#[from] PackError),
    #[error("cannot write the pack: {0}")]
    Io(#[from] std::io::Error),
}

/// `pack` (a pack's bytes) with `signature` (a signature file's text) in
/// place of any it had: the same manifest and files, re-tarred.
pub fn with_signature(pack: &[u8], signature: &str) -> Result<Vec<u8>, ResignError> {
    resign(&Pack::open(pack)?, signature)
}

/// An opened pack re-tarred with `signature` in place of any it had.
pub fn resign(p: &Pack, signature: &str) -> Result<Vec<u8>, ResignError> {
    let files: Vec<(String, Vec<u8>)> = p
        .manifest
        .files
        .iter()
        .map(|f| (f.path.clone(), p.file(&f.path).unwrap_or_default().to_vec()))
        .collect();
    let mtime = humantime::parse_rfc3339(&p.manifest.created)
        .ok()
        .and_then(|t| t.duration_since(std::time::UNIX_EPOCH).ok())
        .map_or(0, |d| d.as_secs());
    Ok(tar_bytes(
        p.manifest_bytes(),
        Some(signature),
        &files,
        mtime,
    )?)
}

/// `pack` signed with `key` (its trusted comment naming the pack).
pub fn sign_pack(pack: &[u8], key: &SecretKey) -> Result<Vec<u8>, ResignError> {
    let p = Pack::open(pack)?;
    let sig = key.sign(p.manifest_bytes(), &trusted_comment(&p.manifest));
    resign(&p, &sig)
}
