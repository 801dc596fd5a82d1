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
use crate::paint_frames::PaintFrames;
use crate::poses::PoseLibrary;
use crate::texture::PaintTexture;
use crate::track::Track;
use crate::tree::SplatTree;
use crate::FormatError;

pub const MANIFEST: &str = "manifest.json";
pub const SIGNATURE: &str = "manifest.json.minisig";
pub const FORMAT_NAME: &str = "lianpu-pack";
pub const FORMAT_VERSION: u32 = 1;
const BLOCK: usize = 512;
/// Caps on what is read before the signature is checked: a manifest of
/// thousands of characters is well under a megabyte.
pub const MAX_MANIFEST_BYTES: usize = 4 << 20;
pub const MAX_SIGNATURE_BYTES: usize = 1024;
/// A minisign public key file is two short lines.
pub const MAX_PUBLIC_KEY_BYTES: usize = 1024;

/// The trusted comment a pack's signature carries: it names the pack, so a
/// signature lifted from one pack says which one it was made for.
pub fn trusted_comment(m: &Manifest) -> String {
    format!(
        "lianpu pack {} version {} sequence {}",
        m.name, m.version, m.sequence
    )
}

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
    /// The captions' font (OpenType, subset to the pack's text); a pack
    /// without one shows no captions.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub caption_font: Option<String>,
    pub files: Vec<FileEntry>,
}

/// The most a caption font may weigh: a subset for a pack's captions is a
/// few hundred kilobytes; a whole CJK font is about 16 MB.
pub const MAX_CAPTION_FONT_BYTES: usize = 24 << 20;

/// Whether `bytes` begin as an OpenType or TrueType font (not a collection).
pub fn check_font(bytes: &[u8]) -> Result<(), String> {
    if bytes.len() > MAX_CAPTION_FONT_BYTES {
        return Err(format!(
            "{} bytes, more than the {MAX_CAPTION_FONT_BYTES} a caption font may have",
            bytes.len()
        ));
    }
    match bytes.get(..4) {
        Some(b"OTTO") | Some([0, 1, 0, 0]) | Some(b"true") if bytes.len() >= 12 => Ok(()),
        _ => Err("it does not begin as an OpenType font (OTTO, 0x00010000 or true)".into()),
    }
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
    /// The tree's paint frames (FORMAT.md section 9), where a scheme has a
    /// paint texture.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub paint_frames: Option<String>,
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
    /// The scheme's paint texture (FORMAT.md section 10); absent: the
    /// colour column alone. A split names none: its halves' are drawn.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub paint: Option<String>,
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
    #[error("{path}: {error}")]
    Format { path: String, error: FormatError },
    #[error("{0}")]
    Inconsistent(String),
    #[error("no character {id:?} in this pack; it has {has}")]
    NoCharacter { id: String, has: String },
}

/// One character's parts parsed from a pack: its entry, its tree (borrowing
/// the pack's bytes), its feature table and its pose library. Every reader
/// of a character starts here.
pub struct CharacterParts<'a, 'm> {
    pub entry: &'m CharacterEntry,
    pub tree: SplatTree<'a>,
    pub features: FeatureTable,
    pub poses: PoseLibrary,
}

impl<'a, 'm> CharacterParts<'a, 'm> {
    /// Parses `entry`'s parts from the members `file` finds by path.
    pub fn parse(
        entry: &'m CharacterEntry,
        file: impl Fn(&str) -> Option<&'a [u8]>,
    ) -> Result<CharacterParts<'a, 'm>, PackError> {
        let get = |path: &str| file(path).ok_or_else(|| PackError::Missing { path: path.into() });
        let fmt = |path: &str| {
            let path = path.to_owned();
            move |error| PackError::Format { path, error }
        };
        Ok(CharacterParts {
            entry,
            tree: SplatTree::parse(get(&entry.tree)?).map_err(fmt(&entry.tree))?,
            features: FeatureTable::parse(get(&entry.features)?).map_err(fmt(&entry.features))?,
            poses: PoseLibrary::parse(get(&entry.poses)?).map_err(fmt(&entry.poses))?,
        })
    }
}

impl Manifest {
    /// Character `id`'s entry.
    pub fn character(&self, id: &str) -> Result<&CharacterEntry, PackError> {
        self.characters
            .iter()
            .find(|c| c.id == id)
            .ok_or_else(|| PackError::NoCharacter {
                id: id.into(),
                has: self
                    .characters
                    .iter()
                    .map(|c| c.id.as_str())
                    .collect::<Vec<_>>()
                    .join(", "),
            })
    }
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
    /// Opens a pack without authenticating it (for `inspect` and tools):
    /// the container, the manifest, and every file's size and digest.
    /// Whatever reads a pack for use opens it with [`Pack::open_signed`].
    pub fn open(data: &'a [u8]) -> Result<Self, PackError> {
        let entries = read_container(data)?;
        let manifest = parse_manifest(manifest_in(data, &entries)?)?;
        let pack = Pack {
            manifest,
            data,
            entries,
        };
        pack.check_files()?;
        Ok(pack)
    }

    /// Opens a pack for use, authenticating before parsing: the tar
    /// headers are read to find the manifest and its signature (both
    /// capped in size), the signature is checked against each trusted key
    /// in turn, and only then is the manifest parsed, its trusted comment
    /// matched, and every file hashed. Returns the pack and the index of
    /// the key that signed it. Contents are parsed afterwards, by
    /// [`Pack::validate_contents`] or by whoever reads a file.
    pub fn open_signed(data: &'a [u8], trusted_keys: &[&str]) -> Result<(Self, usize), PackError> {
        Pack::open_signed_with(data, trusted_keys, &mut |_, _, bytes| hex_sha256(bytes))
    }

    /// [`Pack::open_signed`], with each member's SHA-256 (hex) asked of
    /// `digest(path, its byte range in data, its bytes)`. For whoever has
    /// already hashed exactly those bytes: an import that hashed each
    /// member as it wrote it, a test flipping bits outside a member. It
    /// must return the digest of the bytes it is given.
    pub fn open_signed_with(
        data: &'a [u8],
        trusted_keys: &[&str],
        digest: &mut MemberDigest,
    ) -> Result<(Self, usize), PackError> {
        let entries = read_container(data)?;
        let manifest_bytes = manifest_in(data, &entries)?;
        let sig = capped(data, &entries, SIGNATURE, MAX_SIGNATURE_BYTES)
            .map(|s| s.map_err(signature_too_long))
            .transpose()?;
        let (manifest, signer) = authenticate(manifest_bytes, sig, trusted_keys)?;
        let pack = Pack {
            manifest,
            data,
            entries,
        };
        pack.check_files_with(digest)?;
        Ok((pack, signer))
    }

    fn check_files(&self) -> Result<(), PackError> {
        self.check_files_with(&mut |_, _, bytes| hex_sha256(bytes))
    }

    fn check_files_with(&self, digest: &mut MemberDigest) -> Result<(), PackError> {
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
            let range = self
                .entries
                .get(path)
                .cloned()
                .ok_or_else(|| PackError::Missing { path: path.into() })?;
            let bytes = &self.data[range.clone()];
            if bytes.len() as u64 != f.size {
                return Err(PackError::Size {
                    path: path.into(),
                    expected: f.size,
                    actual: bytes.len() as u64,
                });
            }
            if digest(path, range, bytes) != f.sha256 {
                return Err(PackError::Digest { path: path.into() });
            }
        }
        Ok(())
    }

    pub fn file(&self, path: &str) -> Option<&'a [u8]> {
        self.entries.get(path).map(|r| &self.data[r.clone()])
    }

    /// Character `id`, its parts parsed.
    pub fn character(&self, id: &str) -> Result<CharacterParts<'a, '_>, PackError> {
        CharacterParts::parse(self.manifest.character(id)?, |p| self.file(p))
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
    /// key given as a minisign public key file's text or its base64 line,
    /// and that its trusted comment names this pack.
    pub fn verify_signature(&self, public_key: &str) -> Result<(), PackError> {
        let sig = self.signature_text().ok_or(PackError::Unsigned)?;
        let comment = verify_manifest(self.manifest_bytes(), sig, public_key)?;
        check_trusted_comment(&comment, &self.manifest)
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
            move |error| PackError::Format { path, error }
        };
        if self.manifest.characters.is_empty() {
            return Err(PackError::Inconsistent("the pack has no characters".into()));
        }
        let mut ids = std::collections::BTreeSet::new();
        for c in &self.manifest.characters {
            if !ids.insert(c.id.as_str()) {
                return Err(PackError::Inconsistent(format!(
                    "character {} appears twice",
                    c.id
                )));
            }
            let CharacterParts {
                tree,
                features,
                poses,
                ..
            } = CharacterParts::parse(c, |p| self.file(p))?;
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
            if let Err(e) = crate::reach::check(&tree, &features) {
                return inconsistent(format!(
                    "{}: node {}: {} (FORMAT.md, \"Reach\")",
                    c.tree, e.node, e.reason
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
            if let Some(path) = &c.paint_frames {
                PaintFrames::parse(get(path)?, h.tree_id, tree.node_count()).map_err(fmt(path))?;
            }
            for s in &c.schemes {
                ColourColumn::parse(get(&s.file)?, h.tree_id, tree.node_count())
                    .map_err(fmt(&s.file))?;
                if let Some(path) = &s.paint {
                    if s.split.is_some() || c.paint_frames.is_none() {
                        return inconsistent(format!(
                            "scheme {} has a paint texture, but {}",
                            s.id,
                            if s.split.is_some() {
                                "a split face draws its halves' textures"
                            } else {
                                "the character has no paint frames"
                            }
                        ));
                    }
                    PaintTexture::parse(get(path)?)
                        .and_then(|t| t.decode_all())
                        .map_err(fmt(path))?;
                }
                if let Some(halves) = &s.split {
                    if let Some(h) = halves
                        .iter()
                        .find(|h| !c.schemes.iter().any(|o| &o.id == *h && o.split.is_none()))
                    {
                        return inconsistent(format!(
                            "split scheme {} names {h:?}, which is not one of its plain schemes",
                            s.id
                        ));
                    }
                }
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
                if t.audio != clip.audio {
                    return inconsistent(format!(
                        "clip {}: its track plays audio {:?}, the manifest says {:?}",
                        clip.id, t.audio, clip.audio
                    ));
                }
                if !t.audio.is_empty() {
                    check_wav(get(&t.audio)?).map_err(|reason| {
                        PackError::Inconsistent(format!(
                            "clip {}: {} is not a PCM WAV file: {reason}",
                            clip.id, t.audio
                        ))
                    })?;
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
        if let Some(font) = &self.manifest.caption_font {
            check_font(get(font)?).map_err(|reason| {
                PackError::Inconsistent(format!("the caption font {font}: {reason}"))
            })?;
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

fn signature_too_long(len: usize) -> PackError {
    PackError::Signature(format!(
        "{SIGNATURE} is {len} bytes; a minisign signature is under {MAX_SIGNATURE_BYTES}"
    ))
}

/// Authenticates a pack from its first two members alone (the manifest's
/// bytes and its signature file's, both within their caps), as a reader
/// streaming a pack from a stick does before it copies anything: the
/// signature is checked against each trusted key in turn, and only then
/// is the manifest parsed and its trusted comment matched. Returns the
/// manifest and the index of the key that signed it.
pub fn authenticate(
    manifest: &[u8],
    signature: Option<&[u8]>,
    trusted_keys: &[&str],
) -> Result<(Manifest, usize), PackError> {
    if manifest.len() > MAX_MANIFEST_BYTES {
        return Err(PackError::Manifest(format!(
            "{} bytes, over the {MAX_MANIFEST_BYTES} a manifest may have",
            manifest.len()
        )));
    }
    let sig = signature.ok_or(PackError::Unsigned)?;
    if sig.len() > MAX_SIGNATURE_BYTES {
        return Err(signature_too_long(sig.len()));
    }
    if trusted_keys.is_empty() {
        return Err(PackError::Signature("no trusted key is configured".into()));
    }
    let mut last_error = None;
    let mut signer = None;
    for (i, key) in trusted_keys.iter().enumerate() {
        match verify_manifest(manifest, sig, key) {
            Ok(comment) => {
                signer = Some((i, comment));
                break;
            }
            Err(e) => last_error = Some(e),
        }
    }
    let Some((signer, comment)) = signer else {
        return Err(match last_error {
            Some(e) if trusted_keys.len() == 1 => e,
            _ => PackError::Signature(format!(
                "signed by none of the {} trusted keys",
                trusted_keys.len()
            )),
        });
    };
    let manifest = parse_manifest(manifest)?;
    check_trusted_comment(&comment, &manifest)?;
    Ok((manifest, signer))
}

// Writing a pack (the compiler signs and writes the file).

/// The manifest's file list for `files` (path, bytes).
pub fn file_entries(files: &[(String, Vec<u8>)]) -> Vec<FileEntry> {
    files
        .iter()
        .map(|(p, b)| FileEntry {
            path: p.clone(),
            size: b.len() as u64,
            sha256: hex_sha256(b),
        })
        .collect()
}

/// Gives a member's SHA-256 (lower-case hex) from its path, its byte
/// range in the pack and its bytes (see [`Pack::open_signed_with`]).
pub type MemberDigest<'d> = dyn FnMut(&str, Range<usize>, &[u8]) -> String + 'd;

/// The one header a pack has for a member: ustar, mode 0644, owner 0,
/// the pack's time; the reader accepts no other encoding of it.
fn member_header(path: &str, size: u64, mtime: u64) -> std::io::Result<tar::Header> {
    let mut h = tar::Header::new_ustar();
    h.set_path(path)?;
    h.set_size(size);
    h.set_mode(0o644);
    h.set_uid(0);
    h.set_gid(0);
    h.set_mtime(mtime);
    h.set_entry_type(tar::EntryType::Regular);
    h.set_cksum();
    Ok(h)
}

/// The pack bytes: manifest, signature (if a key is given), then the files
/// in path order, each with fixed owner, mode and time.
pub fn tar_bytes(
    manifest_json: &[u8],
    signature: Option<&str>,
    files: &[(String, Vec<u8>)],
    mtime: u64,
) -> std::io::Result<Vec<u8>> {
    let mut b = tar::Builder::new(Vec::new());
    let mut add = |path: &str, data: &[u8]| -> std::io::Result<()> {
        b.append(&member_header(path, data.len() as u64, mtime)?, data)
    };
    add(MANIFEST, manifest_json)?;
    if let Some(s) = signature {
        add(SIGNATURE, s.as_bytes())?;
    }
    let mut sorted: Vec<&(String, Vec<u8>)> = files.iter().collect();
    sorted.sort_by(|a, b| a.0.cmp(&b.0));
    for (p, d) in sorted {
        add(p, d)?;
    }
    b.into_inner()
}

/// The manifest as a pack stores it: pretty JSON and a final newline.
pub fn manifest_json(m: &Manifest) -> Vec<u8> {
    let mut v = serde_json::to_vec_pretty(m).expect("a manifest always serialises");
    v.push(b'\n');
    v
}

fn check_trusted_comment(comment: &str, manifest: &Manifest) -> Result<(), PackError> {
    let expected = trusted_comment(manifest);
    if comment != expected {
        return Err(PackError::Signature(format!(
            "the signature's trusted comment is {comment:?}, the manifest needs {expected:?} (a signature made for another pack, or signed without -t)"
        )));
    }
    Ok(())
}

/// A WAV header that a player can decode: PCM or float samples.
fn check_wav(bytes: &[u8]) -> Result<(), String> {
    let reader = hound::WavReader::new(Cursor::new(bytes)).map_err(|e| e.to_string())?;
    let spec = reader.spec();
    if spec.channels == 0 || spec.sample_rate == 0 {
        return Err(format!(
            "{} channels at {} Hz",
            spec.channels, spec.sample_rate
        ));
    }
    Ok(())
}

/// Member `name`'s bytes when it is there: `Err(its length)` when over `max`.
fn capped<'a>(
    data: &'a [u8],
    entries: &BTreeMap<String, Range<usize>>,
    name: &str,
    max: usize,
) -> Option<Result<&'a [u8], usize>> {
    let r = entries.get(name)?;
    Some(if r.len() > max {
        Err(r.len())
    } else {
        Ok(&data[r.clone()])
    })
}

fn manifest_in<'a>(
    data: &'a [u8],
    entries: &BTreeMap<String, Range<usize>>,
) -> Result<&'a [u8], PackError> {
    capped(data, entries, MANIFEST, MAX_MANIFEST_BYTES)
        .ok_or(PackError::NoManifest)?
        .map_err(|len| {
            PackError::Manifest(format!(
                "{len} bytes, over the {MAX_MANIFEST_BYTES} a manifest may have"
            ))
        })
}

fn parse_manifest(bytes: &[u8]) -> Result<Manifest, PackError> {
    let manifest: Manifest =
        serde_json::from_slice(bytes).map_err(|e| PackError::Manifest(e.to_string()))?;
    if manifest.format != FORMAT_NAME || manifest.format_version != FORMAT_VERSION {
        return Err(PackError::Manifest(format!(
            "format {} version {}, this reader knows {FORMAT_NAME} version {FORMAT_VERSION}",
            manifest.format, manifest.format_version
        )));
    }
    Ok(manifest)
}

/// Checks `sig` (a signature file's bytes) over `manifest` with
/// `public_key`; returns the trusted comment it signs.
fn verify_manifest(manifest: &[u8], sig: &[u8], public_key: &str) -> Result<String, PackError> {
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
    minisign::verify(&pk, &sig, Cursor::new(manifest), true, false, false)
        .map_err(|e| PackError::Signature(e.to_string()))?;
    sig.trusted_comment()
        .map_err(|e| PackError::Signature(e.to_string()))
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
    hex_digest(&Sha256::digest(bytes))
}

/// A digest as the manifest writes it: lower-case hex (for a reader that
/// hashes a member in pieces).
pub fn hex_digest(digest: &[u8]) -> String {
    digest.iter().map(|b| format!("{b:02x}")).collect()
}

/// Accepts a minisign public key file (comment line plus key line) or the
/// bare base64 key line, and nothing more: a key file with other lines is
/// damaged or not a key file, and is refused (line ends may be CRLF, and
/// blank lines may follow).
pub fn parse_public_key(text: &str) -> Result<minisign::PublicKey, String> {
    use base64::Engine;
    if text.len() > MAX_PUBLIC_KEY_BYTES {
        return Err(format!(
            "the public key is {} bytes; a minisign key file is two short lines",
            text.len()
        ));
    }
    let mut lines: Vec<&str> = text.lines().map(str::trim_end).collect();
    while lines.last() == Some(&"") {
        lines.pop();
    }
    let line = match lines.as_slice() {
        [] => return Err("the public key is empty".into()),
        [key] => key.trim_start(),
        [comment, key] if comment.starts_with("untrusted comment:") => key.trim_start(),
        [comment, ..] if !comment.starts_with("untrusted comment:") => {
            return Err(format!(
                "not a minisign public key file: of its {} lines the first is not an 'untrusted comment:' line",
                lines.len()
            ))
        }
        _ => {
            return Err(format!(
                "not a minisign public key file: it has {} lines, where a key file has two (the comment, then the key)",
                lines.len()
            ))
        }
    };
    // minisign's parser takes any two algorithm bytes; Ed25519 keys say "Ed".
    match base64::engine::general_purpose::STANDARD.decode(line) {
        Ok(raw) if raw.len() == 42 && raw.starts_with(b"Ed") => {}
        Ok(raw) if raw.len() == 42 => {
            return Err(format!(
                "not a minisign Ed25519 public key (algorithm bytes {:?}, not \"Ed\")",
                String::from_utf8_lossy(&raw[..2])
            ))
        }
        _ => {
            return Err("not a minisign public key: its key line is not 42 bytes of base64".into())
        }
    }
    minisign::PublicKey::from_base64(line).map_err(|e| format!("not a minisign public key: {e}"))
}

fn entry_kind(t: tar::EntryType) -> &'static str {
    match t {
        tar::EntryType::Link => "a hard link",
        tar::EntryType::Symlink => "a symbolic link",
        tar::EntryType::Char | tar::EntryType::Block => "a device file",
        tar::EntryType::Directory => "a directory",
        tar::EntryType::Fifo => "a FIFO",
        _ => "an entry type packs do not use",
    }
}

/// The documented order: the manifest, its signature when there is one,
/// then the files in byte order of their paths.
fn check_order(order: &[String]) -> Result<(), String> {
    let mut rest = order;
    match rest.first() {
        Some(first) if first == MANIFEST => rest = &rest[1..],
        Some(first) => return Err(format!("the first entry is {first}, not {MANIFEST}")),
        None => return Ok(()),
    }
    if rest.first().is_some_and(|p| p == SIGNATURE) {
        rest = &rest[1..];
    }
    if let Some(p) = rest.iter().find(|p| *p == MANIFEST || *p == SIGNATURE) {
        return Err(format!("{p} is out of place (it must come first)"));
    }
    if let Some(w) = rest.windows(2).find(|w| w[0].as_bytes() >= w[1].as_bytes()) {
        return Err(format!(
            "{} comes after {}: files must be in byte order of their paths",
            w[1], w[0]
        ));
    }
    Ok(())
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
    let mut order: Vec<String> = Vec::new();
    let mut headers = Vec::new();
    // Raw entries: pax and GNU long-name headers come as entries of their
    // own, so they are refused by name instead of being applied. With seek,
    // the reader steps over each member's bytes where plain entries() read
    // them into a scratch buffer: every open copied the whole pack (72% of
    // the bit-flip test's time).
    let iter = archive
        .entries_with_seek()
        .map_err(|e| bad(e.to_string()))?
        .raw(true);
    for entry in iter {
        let entry = entry.map_err(|e| bad(e.to_string()))?;
        let header_at = entry.raw_header_position() as usize;
        let data_at = entry.raw_file_position() as usize;
        let size = entry.size() as usize;
        match entry.header().entry_type() {
            tar::EntryType::Regular => {}
            tar::EntryType::XHeader
            | tar::EntryType::XGlobalHeader
            | tar::EntryType::GNULongName
            | tar::EntryType::GNULongLink => {
                return Err(bad(format!(
                    "entry at byte {header_at}: extended tar headers (pax or GNU long names) are not allowed"
                )))
            }
            t => {
                return Err(bad(format!(
                    "entry at byte {header_at} is not a regular file ({})",
                    entry_kind(t)
                )))
            }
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
        let mtime = entry
            .header()
            .mtime()
            .map_err(|e| bad(format!("{path}: its header's time: {e}")))?;
        headers.push((path.clone(), header_at, size as u64, mtime));
        covered.push(header_at..data_at);
        covered.push(data_at..end);
        if entries.insert(path.clone(), data_at..end).is_some() {
            return Err(bad(format!("{path} appears twice")));
        }
        order.push(path);
    }
    check_order(&order).map_err(bad)?;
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
    // Every field as the writer sets it, so that no byte of a header can
    // change (another spelling of the same checksum, a mode, an owner
    // name) while the pack still reads.
    for (path, at, size, mtime) in headers {
        let canonical =
            member_header(&path, size, mtime).map_err(|e| bad(format!("{path}: {e}")))?;
        if let Some(i) = canonical
            .as_bytes()
            .iter()
            .zip(&data[at..at + BLOCK])
            .position(|(a, b)| a != b)
        {
            return Err(bad(format!(
                "{path}: its tar header differs at byte {} from the one packs have (ustar, mode 0644, owner 0, checksum as seven octal digits and NUL)",
                at + i
            )));
        }
    }
    Ok(entries)
}
