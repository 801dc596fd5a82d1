//! The content pack: an uncompressed tar (so `tar tvf` lists it and the
//! player can memory-map files in place) holding `manifest.json`, its
//! minisign signature `manifest.json.minisig`, and the files the manifest
//! lists with their sizes and SHA-256 digests.

use std::collections::BTreeMap;
use std::io::Cursor;
use std::ops::Range;

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use crate::colours::ColourColumn;
use crate::features::FeatureTable;
use crate::poses::PoseLibrary;
use crate::track::Track;
use crate::tree::SplatTree;
use crate::FormatError;

pub const MANIFEST: &str = "manifest.json";
pub const SIGNATURE: &str = "manifest.json.minisig";
pub const FORMAT_NAME: &str = "lianpu-pack";
pub const FORMAT_VERSION: u32 = 1;
const BLOCK: usize = 512;

#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Names {
    pub zh: String,
    pub en: String,
}

#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    pub format: String,
    pub format_version: u32,
    pub name: String,
    pub version: String,
    /// Grows with every release of a pack name; the player refuses a pack
    /// whose sequence is not above the installed one (a stale stick).
    pub sequence: u64,
    pub created: String,
    pub compiler: String,
    pub characters: Vec<CharacterEntry>,
    pub attract: Vec<AttractEntry>,
    pub files: Vec<FileEntry>,
}

#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CharacterEntry {
    pub id: String,
    pub name: Names,
    pub role: String,
    pub tree: String,
    pub features: String,
    pub poses: String,
    pub nodes: u32,
    pub samples: u32,
    pub levels: u32,
    pub schemes: Vec<SchemeEntry>,
    pub clips: Vec<ClipEntry>,
}

#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SchemeEntry {
    pub id: String,
    pub name: Names,
    pub file: String,
    /// For a split face: the schemes of the subject's left and right halves.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub split: Option<[String; 2]>,
}

#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClipEntry {
    pub id: String,
    pub name: Names,
    pub track: String,
    pub audio: String,
    pub duration_ms: u32,
    pub audio_ms: u32,
}

#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AttractEntry {
    pub character: String,
    pub scheme: String,
    pub clip: String,
}

#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FileEntry {
    pub path: String,
    pub size: u64,
    pub sha256: String,
}

#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PackError {
    #[error("not a valid pack container: {0}")]
    Container(String),
    #[error("the pack has no {MANIFEST}")]
    NoManifest,
    #[error("{MANIFEST} is not valid: {0}")]
    Manifest(String),
    #[error("{path}: listed in the manifest but missing from the pack")]
    Missing { path: String },
    #[error("{path}: in the pack but not listed in the manifest")]
    Unlisted { path: String },
    #[error("{path}: {actual} bytes, the manifest says {expected}")]
    Size {
        path: String,
        expected: u64,
        actual: u64,
    },
    #[error("{path}: content does not match its SHA-256 in the manifest (corrupt or altered)")]
    Digest { path: String },
    #[error("the pack is not signed (no {SIGNATURE})")]
    Unsigned,
    #[error("the signature is not valid for this key: {0}")]
    Signature(String),
    #[error("{path}: {source}")]
    Format { path: String, source: FormatError },
    #[error("{0}")]
    Inconsistent(String),
}

/// A pack opened over its bytes. `open` checks the container, the manifest
/// and every file's size and digest; `verify_signature` and
/// `validate_contents` check the rest.
pub struct Pack<'a> {
    pub manifest: Manifest,
    data: &'a [u8],
    entries: BTreeMap<String, Range<usize>>,
}

impl<'a> Pack<'a> {
    pub fn open(data: &'a [u8]) -> Result<Self, PackError> {
        let entries = read_container(data)?;
        let manifest_bytes = entries
            .get(MANIFEST)
            .map(|r| &data[r.clone()])
            .ok_or(PackError::NoManifest)?;
        let manifest: Manifest = serde_json::from_slice(manifest_bytes)
            .map_err(|e| PackError::Manifest(e.to_string()))?;
        if manifest.format != FORMAT_NAME || manifest.format_version != FORMAT_VERSION {
            return Err(PackError::Manifest(format!(
                "format {} version {}, this reader knows {FORMAT_NAME} version {FORMAT_VERSION}",
                manifest.format, manifest.format_version
            )));
        }
        let pack = Pack {
            manifest,
            data,
            entries,
        };
        pack.check_files()?;
        Ok(pack)
    }

    fn check_files(&self) -> Result<(), PackError> {
        let mut listed = BTreeMap::new();
        for f in &self.manifest.files {
            if f.path == MANIFEST
                || f.path == SIGNATURE
                || listed.insert(f.path.as_str(), f).is_some()
            {
                return Err(PackError::Manifest(format!(
                    "file {} is listed twice or reserved",
                    f.path
                )));
            }
        }
        for path in self.entries.keys() {
            if path != MANIFEST && path != SIGNATURE && !listed.contains_key(path.as_str()) {
                return Err(PackError::Unlisted { path: path.clone() });
            }
        }
        for (path, f) in listed {
            let bytes = self
                .file(path)
                .ok_or_else(|| PackError::Missing { path: path.into() })?;
            if bytes.len() as u64 != f.size {
                return Err(PackError::Size {
                    path: path.into(),
                    expected: f.size,
                    actual: bytes.len() as u64,
                });
            }
            if hex_sha256(bytes) != f.sha256 {
                return Err(PackError::Digest { path: path.into() });
            }
        }
        Ok(())
    }

    pub fn file(&self, path: &str) -> Option<&'a [u8]> {
        self.entries.get(path).map(|r| &self.data[r.clone()])
    }

    /// Byte range of a file inside the pack, for memory-mapping in place.
    pub fn file_range(&self, path: &str) -> Option<Range<usize>> {
        self.entries.get(path).cloned()
    }

    pub fn manifest_bytes(&self) -> &'a [u8] {
        self.file(MANIFEST).unwrap_or_default()
    }

    pub fn signature_text(&self) -> Option<&'a [u8]> {
        self.file(SIGNATURE)
    }

    /// Checks the minisign signature over `manifest.json` against a public
    /// key given as a minisign public key file's text or its base64 line.
    pub fn verify_signature(&self, public_key: &str) -> Result<(), PackError> {
        let sig = self.signature_text().ok_or(PackError::Unsigned)?;
        let pk = parse_public_key(public_key).map_err(PackError::Signature)?;
        // minisign leaves the first ("untrusted") comment unsigned; holding
        // the file to plain ASCII still catches a damaged byte there.
        if !sig.is_ascii() {
            return Err(PackError::Signature(format!(
                "{SIGNATURE} is not plain text (damaged)"
            )));
        }
        let sig = std::str::from_utf8(sig)
            .map_err(|_| PackError::Signature("signature file is not text".into()))?;
        check_signature_layout(sig)?;
        let sig = minisign::SignatureBox::from_string(sig)
            .map_err(|e| PackError::Signature(e.to_string()))?;
        minisign::verify(
            &pk,
            &sig,
            Cursor::new(self.manifest_bytes()),
            true,
            false,
            false,
        )
        .map_err(|e| PackError::Signature(e.to_string()))
    }

    /// Parses every file with its reader and checks that the pieces of each
    /// character fit together (counts, tree ids, pose indices).
    pub fn validate_contents(&self) -> Result<(), PackError> {
        let get = |path: &str| {
            self.file(path)
                .ok_or_else(|| PackError::Missing { path: path.into() })
        };
        let fmt = |path: &str| {
            let path = path.to_owned();
            move |source| PackError::Format { path, source }
        };
        let mut ids = std::collections::BTreeSet::new();
        for c in &self.manifest.characters {
            if !ids.insert(c.id.as_str()) {
                return Err(PackError::Inconsistent(format!(
                    "character {} appears twice",
                    c.id
                )));
            }
            let tree = SplatTree::parse(get(&c.tree)?).map_err(fmt(&c.tree))?;
            let features = FeatureTable::parse(get(&c.features)?).map_err(fmt(&c.features))?;
            let poses = PoseLibrary::parse(get(&c.poses)?).map_err(fmt(&c.poses))?;
            let h = tree.header;
            let inconsistent = |what: String| {
                Err(PackError::Inconsistent(format!(
                    "character {}: {what}",
                    c.id
                )))
            };
            if h.region_count as usize != features.regions.len() {
                return inconsistent(format!(
                    "tree has {} regions, feature table {}",
                    h.region_count,
                    features.regions.len()
                ));
            }
            if poses.point_count as usize != features.points.len()
                || poses.node_count != h.node_count
            {
                return inconsistent(
                    "pose library does not match the feature table or tree".into(),
                );
            }
            for p in &poses.poses {
                if let Some(r) = p
                    .residuals
                    .iter()
                    .find(|r| tree.node(r.node as usize).children != 0)
                {
                    return inconsistent(format!(
                        "pose {} has a residual on node {}, which is not a sample",
                        p.name, r.node
                    ));
                }
            }
            if (c.nodes, c.samples, c.levels) != (h.node_count, h.sample_count, h.level_count) {
                return inconsistent("manifest counts differ from the tree".into());
            }
            if c.schemes.is_empty() {
                return inconsistent("no colour scheme".into());
            }
            for s in &c.schemes {
                ColourColumn::parse(get(&s.file)?, h.tree_id, tree.node_count())
                    .map_err(fmt(&s.file))?;
            }
            for clip in &c.clips {
                let t = Track::parse(get(&clip.track)?).map_err(fmt(&clip.track))?;
                if t.pose_count as usize != poses.poses.len() {
                    return inconsistent(format!(
                        "clip {} was compiled against {} poses, the library has {}",
                        clip.id,
                        t.pose_count,
                        poses.poses.len()
                    ));
                }
                if t.audio != clip.audio || (!t.audio.is_empty() && self.file(&t.audio).is_none()) {
                    return inconsistent(format!(
                        "clip {} refers to audio {:?} that the pack lacks",
                        clip.id, t.audio
                    ));
                }
                if t.duration_ms() != clip.duration_ms {
                    return inconsistent(format!(
                        "clip {} lasts {} ms, the manifest says {}",
                        clip.id,
                        t.duration_ms(),
                        clip.duration_ms
                    ));
                }
            }
        }
        for a in &self.manifest.attract {
            let found = self.manifest.characters.iter().any(|c| {
                c.id == a.character
                    && c.schemes.iter().any(|s| s.id == a.scheme)
                    && c.clips.iter().any(|k| k.id == a.clip)
            });
            if !found {
                return Err(PackError::Inconsistent(format!(
                    "attract entry {}/{}/{} names something the pack lacks",
                    a.character, a.scheme, a.clip
                )));
            }
        }
        Ok(())
    }
}

/// minisign's own parser forgives stray whitespace and base64 padding
/// bits; a pack's signature file must be exactly its four lines, so that a
/// damaged byte anywhere in it is noticed.
fn check_signature_layout(sig: &str) -> Result<(), PackError> {
    use base64::Engine;
    let bad = |m: &str| Err(PackError::Signature(format!("{SIGNATURE} is damaged: {m}")));
    let Some(body) = sig.strip_suffix('\n') else {
        return bad("it does not end with a newline");
    };
    let lines: Vec<&str> = body.split('\n').collect();
    if lines.len() != 4
        || !lines[0].starts_with("untrusted comment: ")
        || !lines[2].starts_with("trusted comment: ")
    {
        return bad("it is not the four lines of a minisign signature");
    }
    for (line, len) in [(lines[1], 74), (lines[3], 64)] {
        match base64::engine::general_purpose::STANDARD.decode(line) {
            Ok(raw) if raw.len() == len => {}
            _ => return bad("a signature line is not canonical base64"),
        }
    }
    Ok(())
}

pub fn hex_sha256(bytes: &[u8]) -> String {
    let d = Sha256::digest(bytes);
    d.iter().map(|b| format!("{b:02x}")).collect()
}

/// Accepts a minisign public key file (comment line plus key line) or the
/// bare base64 key line.
pub fn parse_public_key(text: &str) -> Result<minisign::PublicKey, String> {
    let line = text
        .lines()
        .map(str::trim)
        .find(|l| !l.is_empty() && !l.starts_with("untrusted comment:"))
        .ok_or("the public key is empty")?;
    minisign::PublicKey::from_base64(line).map_err(|e| format!("not a minisign public key: {e}"))
}

/// Reads the tar container strictly: regular files with plain relative
/// names only, and every byte that is neither a header nor file content
/// must be zero, so that no flipped byte anywhere goes unnoticed.
fn read_container(data: &[u8]) -> Result<BTreeMap<String, Range<usize>>, PackError> {
    let bad = |m: String| PackError::Container(m);
    if data.len() < 2 * BLOCK || !data.len().is_multiple_of(BLOCK) {
        return Err(bad(format!(
            "{} bytes is not a whole number of 512-byte tar blocks",
            data.len()
        )));
    }
    let mut archive = tar::Archive::new(Cursor::new(data));
    let mut entries = BTreeMap::new();
    let mut covered: Vec<Range<usize>> = Vec::new();
    let iter = archive.entries().map_err(|e| bad(e.to_string()))?;
    for entry in iter {
        let entry = entry.map_err(|e| bad(e.to_string()))?;
        let header_at = entry.raw_header_position() as usize;
        let data_at = entry.raw_file_position() as usize;
        let size = entry.size() as usize;
        if entry.header().entry_type() != tar::EntryType::Regular {
            return Err(bad(format!(
                "entry at byte {header_at} is not a regular file"
            )));
        }
        let path = entry.path_bytes();
        let path = std::str::from_utf8(&path)
            .map_err(|_| {
                bad(format!(
                    "entry at byte {header_at} has a name that is not UTF-8"
                ))
            })?
            .to_owned();
        if path.is_empty()
            || path.starts_with('/')
            || path
                .split('/')
                .any(|p| p.is_empty() || p == "." || p == "..")
        {
            return Err(bad(format!(
                "entry name {path:?} is not a plain relative path"
            )));
        }
        let end = data_at
            .checked_add(size)
            .filter(|&e| e <= data.len())
            .ok_or_else(|| bad(format!("{path}: content runs past the end")))?;
        if header_at + BLOCK != data_at {
            return Err(bad(format!("{path}: extended headers are not allowed")));
        }
        covered.push(header_at..data_at);
        covered.push(data_at..end);
        if entries.insert(path.clone(), data_at..end).is_some() {
            return Err(bad(format!("{path} appears twice")));
        }
    }
    let mut at = 0;
    for r in covered {
        if r.start < at {
            return Err(bad("entries overlap".into()));
        }
        if let Some(i) = data[at..r.start].iter().position(|&b| b != 0) {
            return Err(bad(format!(
                "unexpected non-zero byte at {} between entries",
                at + i
            )));
        }
        at = r.end;
    }
    if let Some(i) = data[at..].iter().position(|&b| b != 0) {
        return Err(bad(format!(
            "unexpected non-zero byte at {} after the last entry",
            at + i
        )));
    }
    if data.len() - at.next_multiple_of(BLOCK) < 2 * BLOCK {
        return Err(bad(
            "the archive's end marker is missing (truncated?)".into()
        ));
    }
    Ok(entries)
}
