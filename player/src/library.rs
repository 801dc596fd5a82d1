//! Packs as the player holds them: memory-mapped (so a character's coarse
//! levels reach the GPU before the rest of its tree is paged in), checked
//! once when opened (structure, hashes, signature), then shared.

use std::collections::HashMap;
use std::ops::Range;
use std::path::Path;
use std::sync::Arc;

use glam::Vec3;
use lianpu_anim::frame::Frame;
use lianpu_anim::pose::{self, Deformed};
use lianpu_format::colours::ColourColumn;
use lianpu_format::features::FeatureTable;
use lianpu_format::pack::{CharacterEntry, CharacterParts, Manifest, Pack, PackError};
use lianpu_format::poses::PoseLibrary;
use lianpu_format::track::Track;
use lianpu_format::tree::SplatTree;
use lianpu_format::FormatError;
use lianpu_render::Source;

#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    #[error("cannot read {path}: {error}")]
    Io { path: String, error: std::io::Error },
    #[error("{path}: {reason}")]
    NotAFile { path: String, reason: String },
    #[error("{path}: {error}")]
    Pack { path: String, error: PackError },
    #[error("no character {0:?} in this pack; it has {1}")]
    NoCharacter(String, String),
    #[error("character {0} has no scheme {1:?}; it has {2}")]
    NoScheme(String, String, String),
    #[error("character {0} has no clip {1:?}; it has {2}")]
    NoClip(String, String, String),
    #[error("the pack lists {0} but does not hold it")]
    MissingFile(String),
    #[error("{file}: {error}")]
    Format { file: String, error: FormatError },
    #[error(transparent)]
    Part(#[from] PackError),
}

pub struct LoadedPack {
    pub bytes: Source,
    pub manifest: Manifest,
    files: HashMap<String, Range<usize>>,
}

impl LoadedPack {
    /// Maps `path` (a regular file: never a FIFO, a device or a
    /// directory) and checks it: with a key, its signature first, then
    /// every file's hash, then the contents; without one, the same but the
    /// signature.
    pub fn open(path: &Path, public_key: Option<&str>) -> Result<LoadedPack, LoadError> {
        let name = path.display().to_string();
        let bytes = map(path)?;
        match public_key {
            Some(key) => Ok(LoadedPack::from_bytes_signed(bytes, &name, &[key])?.0),
            None => {
                LoadedPack::checked(bytes, &name, |data| Ok((Pack::open(data)?, 0))).map(|p| p.0)
            }
        }
    }

    /// Maps and checks `path` as [`LoadedPack::open`] does, accepting a
    /// signature by any of `trusted_keys`; returns the pack and the index
    /// of the key that signed it.
    pub fn open_signed(
        path: &Path,
        trusted_keys: &[&str],
    ) -> Result<(LoadedPack, usize), LoadError> {
        LoadedPack::from_bytes_signed(map(path)?, &path.display().to_string(), trusted_keys)
    }

    pub fn from_bytes(
        bytes: Source,
        name: &str,
        public_key: Option<&str>,
    ) -> Result<LoadedPack, LoadError> {
        match public_key {
            Some(key) => Ok(LoadedPack::from_bytes_signed(bytes, name, &[key])?.0),
            None => {
                LoadedPack::checked(bytes, name, |data| Ok((Pack::open(data)?, 0))).map(|p| p.0)
            }
        }
    }

    pub fn from_bytes_signed(
        bytes: Source,
        name: &str,
        trusted_keys: &[&str],
    ) -> Result<(LoadedPack, usize), LoadError> {
        // Authenticate before parsing: a forged pack is refused before any
        // of its contents is read.
        LoadedPack::checked(bytes, name, |data| Pack::open_signed(data, trusted_keys))
    }

    fn checked(
        bytes: Source,
        name: &str,
        open: impl for<'d> FnOnce(&'d [u8]) -> Result<(Pack<'d>, usize), PackError>,
    ) -> Result<(LoadedPack, usize), LoadError> {
        let err = |error| LoadError::Pack {
            path: name.to_string(),
            error,
        };
        let data: &[u8] = (*bytes).as_ref();
        let (pack, signer) = open(data).map_err(err)?;
        pack.validate_contents().map_err(err)?;
        let files = pack
            .manifest
            .files
            .iter()
            .filter_map(|f| Some((f.path.clone(), pack.file_range(&f.path)?)))
            .collect();
        let manifest = pack.manifest.clone();
        Ok((
            LoadedPack {
                bytes,
                manifest,
                files,
            },
            signer,
        ))
    }

    /// The pack's caption font (an OpenType file), if it carries one.
    pub fn caption_font(&self) -> Option<Vec<u8>> {
        let path = self.manifest.caption_font.as_ref()?;
        self.file(path).ok().map(<[u8]>::to_vec)
    }

    pub fn file(&self, path: &str) -> Result<&[u8], LoadError> {
        Ok(&(*self.bytes).as_ref()[self.file_range(path)?])
    }

    /// Where member `path` lies in `bytes`.
    pub fn file_range(&self, path: &str) -> Result<Range<usize>, LoadError> {
        self.files
            .get(path)
            .cloned()
            .ok_or_else(|| LoadError::MissingFile(path.into()))
    }

    pub fn entry(&self, id: &str) -> Result<&CharacterEntry, LoadError> {
        self.manifest
            .characters
            .iter()
            .find(|c| c.id == id)
            .ok_or_else(|| {
                LoadError::NoCharacter(
                    id.into(),
                    list(self.manifest.characters.iter().map(|c| c.id.as_str())),
                )
            })
    }

    pub fn tree(&self, entry: &CharacterEntry) -> Result<SplatTree<'_>, LoadError> {
        SplatTree::parse(self.file(&entry.tree)?).map_err(|error| LoadError::Format {
            file: entry.tree.clone(),
            error,
        })
    }
}

/// Maps a pack file for reading (a regular file, not empty).
fn map(path: &Path) -> Result<Source, LoadError> {
    let io = |error| LoadError::Io {
        path: path.display().to_string(),
        error,
    };
    let file = open_regular(path)?;
    if file.metadata().map_err(io)?.len() == 0 {
        return Err(LoadError::NotAFile {
            path: path.display().to_string(),
            reason: "the file is empty".into(),
        });
    }
    // SAFETY: installed packs are written once and replaced by rename,
    // never modified in place, so the mapped bytes do not change under us.
    let map = unsafe { memmap2::Mmap::map(&file) }.map_err(io)?;
    Ok(Arc::new(map))
}

/// Opens `path` for reading only if it is a regular file: a FIFO would
/// block forever and a device (`/dev/zero`) never ends.
pub fn open_regular(path: &Path) -> Result<std::fs::File, LoadError> {
    use lianpu_packs::files::FileError;
    lianpu_packs::files::open_regular(path).map_err(|e| match e {
        FileError::Io { path, error } => LoadError::Io { path, error },
        FileError::NotAFile { path, kind } => LoadError::NotAFile {
            path,
            reason: match kind {
                "a directory" => "is a directory; give a file".into(),
                other => format!("is not a regular file ({other}); give a file"),
            },
        },
    })
}

/// Reads a small text file (a public key), refusing anything but a
/// regular file and anything over `max` bytes before reading it.
pub fn read_small_text(path: &Path, max: usize) -> Result<String, LoadError> {
    use std::io::Read;
    let file = open_regular(path)?;
    let mut text = String::new();
    file.take(max as u64 + 1)
        .read_to_string(&mut text)
        .map_err(|error| LoadError::Io {
            path: path.display().to_string(),
            error,
        })?;
    if text.len() > max {
        return Err(LoadError::NotAFile {
            path: path.display().to_string(),
            reason: format!("over {max} bytes; a minisign public key file is two short lines"),
        });
    }
    Ok(text)
}

fn list<'a>(names: impl Iterator<Item = &'a str>) -> String {
    names.collect::<Vec<_>>().join(", ")
}

/// One character's feature level and clips, parsed and checked, ready to
/// animate; its tree stays in the pack's bytes.
pub struct Character {
    pub entry: CharacterEntry,
    pub features: FeatureTable,
    pub poses: PoseLibrary,
    pub neutral: Vec<Frame>,
    pub tracks: Vec<(String, Track)>,
    /// The whole head's neutral bounding sphere.
    pub bounds: (Vec3, f32),
    /// The head as a portrait frames it: its centre at the eyes, and half
    /// its height (crown to eye line; the chin is as far below).
    pub head: crate::scene::Head,
    /// Per node: on the viewer's left of the midline (for split faces).
    viewer_left: Vec<bool>,
    tree_id: u64,
    node_count: usize,
    /// Where the samples with residuals sit (to bound their motion).
    pub residual_nodes: pose::ResidualNodes,
    /// How large its samples are for their spacing (FORMAT.md, "Reach"):
    /// whether narrowing them on a slow GPU is the pack's doing.
    pub reach: lianpu_format::reach::Reach,
    /// Each region's sample spacing at the neutral pose: what a sample
    /// is narrowed against when frames are slow.
    pub spacing: Vec<f32>,
}

/// What a portrait is framed from: the samples (the tree's leaves), not
/// the tree built over them, so that the same face exported another way
/// (split meshes, another vertex order, quantised) frames the same.
#[derive(Clone, Copy, Debug)]
struct Landmarks {
    /// The highest sample.
    crown: f32,
    /// The samples' extent in depth (min, max).
    depth: (f32, f32),
    /// The eyes' samples: their mean (between the eyes, on the eye line).
    eyes: Option<Vec3>,
}

fn landmarks(tree: &SplatTree, features: &FeatureTable, spheres: &[(Vec3, f32)]) -> Landmarks {
    use lianpu_format::features::Part;
    let mut crown = f32::MIN;
    let mut depth = (f32::MAX, f32::MIN);
    let (mut eye_sum, mut eyes) = (Vec3::ZERO, 0usize);
    for i in (0..tree.node_count()).filter(|&i| tree.node(i).children == 0) {
        let c = spheres[i].0;
        crown = crown.max(c.y);
        depth = (depth.0.min(c.z), depth.1.max(c.z));
        let part = features
            .regions
            .get(tree.node(i).region as usize)
            .map(|r| r.part);
        if matches!(part, Some(Part::EyeLeft | Part::EyeRight)) {
            eye_sum += c;
            eyes += 1;
        }
    }
    Landmarks {
        crown,
        depth,
        eyes: (eyes > 0).then(|| eye_sum / eyes as f32),
    }
}

/// Where a portrait puts the head: centred between the eyes on the eye
/// line, with the crown as far above it as the chin is below (the classic
/// proportion); the bounding sphere when the rig has no eyes.
fn portrait_head(marks: Landmarks, bounds: (Vec3, f32)) -> crate::scene::Head {
    let whole = crate::scene::whole_sphere(bounds);
    let Some(eyes) = marks.eyes else {
        return whole;
    };
    let half = marks.crown - eyes.y;
    if !(half > bounds.1 * 0.1 && half < bounds.1 * 2.0) {
        return whole;
    }
    // The head's middle in depth, from the samples' extent.
    let middle = 0.5 * (marks.depth.0 + marks.depth.1);
    crate::scene::Head {
        centre: Vec3::new(eyes.x, eyes.y, middle),
        half_height: half,
        // The cheeks and brow, not the nose tip: half the way out.
        front: 0.5 * (marks.depth.1 - middle).clamp(0.0, bounds.1),
    }
}

impl Character {
    pub fn load(pack: &LoadedPack, id: &str) -> Result<Character, LoadError> {
        Character::load_with_tree(pack, id).map(|(c, _)| c)
    }

    /// `load`, also handing back the tree it parsed and checked (for a
    /// caller that needs it next, so it is not parsed twice).
    pub fn load_with_tree<'p>(
        pack: &'p LoadedPack,
        id: &str,
    ) -> Result<(Character, SplatTree<'p>), LoadError> {
        let format = |file: &str| {
            let file = file.to_string();
            move |error| LoadError::Format { file, error }
        };
        let parts = CharacterParts::parse(pack.entry(id)?, |p| pack.file(p).ok())?;
        let entry = parts.entry.clone();
        let (tree, features, poses) = (parts.tree, parts.features, parts.poses);
        let tracks = entry
            .clips
            .iter()
            .map(|c| {
                Track::parse(pack.file(&c.track)?)
                    .map(|t| (c.id.clone(), t))
                    .map_err(format(&c.track))
            })
            .collect::<Result<Vec<_>, _>>()?;
        let neutral = pose::frames(&features, &pose::points(&features, &poses, &[]));
        let rest = Deformed::new(&features, &poses, &neutral, &[]).without_residuals();
        let spheres = pose::spheres(&tree, &rest, &neutral);
        let bounds = spheres[0];
        let head = portrait_head(landmarks(&tree, &features, &spheres), bounds);
        // The subject's midline is model x = 0, where the compiler's splits
        // and a textured split's pixels divide (not the root sphere's x,
        // which the hair or the neck moves off it).
        let viewer_left = lianpu_anim::split::viewer_left(&spheres, 0.0);
        let residual_nodes = pose::ResidualNodes::new(&tree, &features, &poses);
        // Validated with the pack; measured again here for its figures.
        let geometry = lianpu_format::reach::Geometry::of(&tree, &features)
            .map_err(|e| PackError::Inconsistent(format!("{id}: node {}: {}", e.node, e.reason)))?;
        let reach = lianpu_format::reach::check_with(&tree, &geometry).unwrap_or_default();
        let spacing = geometry.spacings();
        let character = Character {
            entry,
            features,
            poses,
            neutral,
            tracks,
            bounds,
            head,
            viewer_left,
            tree_id: tree.header.tree_id,
            node_count: tree.node_count(),
            residual_nodes,
            reach,
            spacing,
        };
        Ok((character, tree))
    }

    /// The deformed face at `weights`, residuals included.
    pub fn deformed(&self, weights: &[(u16, f32)]) -> Deformed {
        Deformed::new(&self.features, &self.poses, &self.neutral, weights)
            .with_residuals(&self.residual_nodes, &self.poses)
    }

    pub fn track(&self, clip: &str) -> Result<&Track, LoadError> {
        self.tracks
            .iter()
            .find(|(id, _)| id == clip)
            .map(|(_, t)| t)
            .ok_or_else(|| {
                LoadError::NoClip(
                    self.entry.id.clone(),
                    clip.into(),
                    list(self.tracks.iter().map(|(id, _)| id.as_str())),
                )
            })
    }

    /// The colour column of `scheme`, or of a split made at run time when
    /// `scheme` is `LEFT/RIGHT` (two scheme ids).
    /// The id of the tree its columns and frames are made for.
    pub fn tree_id(&self) -> u64 {
        self.tree_id
    }

    pub fn node_count(&self) -> usize {
        self.node_count
    }

    pub fn colours(&self, pack: &LoadedPack, scheme: &str) -> Result<Vec<u8>, LoadError> {
        if let Some((l, r)) = scheme.split_once('/') {
            let (l, r) = (self.colours(pack, l)?, self.colours(pack, r)?);
            return Ok(lianpu_anim::split::split_colours(&l, &r, &self.viewer_left));
        }
        let s = self
            .entry
            .schemes
            .iter()
            .find(|s| s.id == scheme)
            .ok_or_else(|| {
                LoadError::NoScheme(
                    self.entry.id.clone(),
                    scheme.into(),
                    list(self.entry.schemes.iter().map(|s| s.id.as_str())),
                )
            })?;
        let column = ColourColumn::parse(pack.file(&s.file)?, self.tree_id, self.node_count)
            .map_err(|error| LoadError::Format {
                file: s.file.clone(),
                error,
            })?;
        Ok(column.bytes().to_vec())
    }

    /// Pose weights from `name=weight,...` (a bare name weighs 1).
    pub fn parse_pose(&self, text: &str) -> Result<Vec<(u16, f32)>, String> {
        text.split(',')
            .filter(|p| !p.trim().is_empty())
            .map(|part| {
                let (name, w) = match part.split_once('=') {
                    Some((n, w)) => (
                        n.trim(),
                        w.trim()
                            .parse::<f32>()
                            .map_err(|e| format!("weight of {n}: {e}"))?,
                    ),
                    None => (part.trim(), 1.0),
                };
                let i = self.poses.find(name).ok_or_else(|| {
                    format!(
                        "no pose {name:?}; the poses are {}",
                        list(self.poses.poses.iter().map(|p| p.name.as_str()))
                    )
                })?;
                Ok((i as u16, w))
            })
            .collect()
    }
}
