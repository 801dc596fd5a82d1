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
use lianpu_format::pack::{CharacterEntry, Manifest, Pack, PackError};
use lianpu_format::poses::PoseLibrary;
use lianpu_format::track::Track;
use lianpu_format::tree::SplatTree;
use lianpu_format::FormatError;
use lianpu_render::Source;

#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    #[error("cannot read {path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
    #[error("{path}: {source}")]
    Pack { path: String, source: PackError },
    #[error("no character {0:?} in this pack; it has {1}")]
    NoCharacter(String, String),
    #[error("character {0} has no scheme {1:?}; it has {2}")]
    NoScheme(String, String, String),
    #[error("character {0} has no clip {1:?}; it has {2}")]
    NoClip(String, String, String),
    #[error("the pack lists {0} but does not hold it")]
    MissingFile(String),
    #[error("{file}: {source}")]
    Format { file: String, source: FormatError },
}

pub struct LoadedPack {
    pub bytes: Source,
    pub manifest: Manifest,
    files: HashMap<String, Range<usize>>,
}

impl LoadedPack {
    /// Maps `path`, checks its structure and every file's hash, and, with
    /// a key, its signature.
    pub fn open(path: &Path, public_key: Option<&str>) -> Result<LoadedPack, LoadError> {
        let io = |source| LoadError::Io {
            path: path.display().to_string(),
            source,
        };
        let file = std::fs::File::open(path).map_err(io)?;
        // SAFETY: installed packs are written once and replaced by rename,
        // never modified in place, so the mapped bytes do not change under us.
        let map = unsafe { memmap2::Mmap::map(&file) }.map_err(io)?;
        LoadedPack::from_bytes(Arc::new(map), &path.display().to_string(), public_key)
    }

    pub fn from_bytes(
        bytes: Source,
        name: &str,
        public_key: Option<&str>,
    ) -> Result<LoadedPack, LoadError> {
        let err = |source| LoadError::Pack {
            path: name.to_string(),
            source,
        };
        let data: &[u8] = (*bytes).as_ref();
        let pack = Pack::open(data).map_err(err)?;
        pack.validate_contents().map_err(err)?;
        if let Some(key) = public_key {
            pack.verify_signature(key).map_err(err)?;
        }
        let files = pack
            .manifest
            .files
            .iter()
            .filter_map(|f| Some((f.path.clone(), pack.file_range(&f.path)?)))
            .collect();
        let manifest = pack.manifest.clone();
        Ok(LoadedPack {
            bytes,
            manifest,
            files,
        })
    }

    pub fn file(&self, path: &str) -> Result<&[u8], LoadError> {
        let r = self
            .files
            .get(path)
            .ok_or_else(|| LoadError::MissingFile(path.into()))?;
        Ok(&(*self.bytes).as_ref()[r.clone()])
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
        SplatTree::parse(self.file(&entry.tree)?).map_err(|source| LoadError::Format {
            file: entry.tree.clone(),
            source,
        })
    }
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
    /// The whole head's neutral bounding sphere (for framing).
    pub bounds: (Vec3, f32),
    /// Per node: on the viewer's left of the midline (for split faces).
    viewer_left: Vec<bool>,
    tree_id: u64,
    node_count: usize,
    /// Where the samples with residuals sit (to bound their motion).
    pub residual_nodes: pose::ResidualNodes,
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
        let entry = pack.entry(id)?.clone();
        let format = |file: &str| {
            let file = file.to_string();
            move |source| LoadError::Format { file, source }
        };
        let tree = pack.tree(&entry)?;
        let features =
            FeatureTable::parse(pack.file(&entry.features)?).map_err(format(&entry.features))?;
        let poses = PoseLibrary::parse(pack.file(&entry.poses)?).map_err(format(&entry.poses))?;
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
        let viewer_left = lianpu_anim::split::viewer_left(&spheres, bounds.0.x);
        let residual_nodes = pose::ResidualNodes::new(&tree, &poses);
        let character = Character {
            entry,
            features,
            poses,
            neutral,
            tracks,
            bounds,
            viewer_left,
            tree_id: tree.header.tree_id,
            node_count: tree.node_count(),
            residual_nodes,
        };
        Ok((character, tree))
    }

    /// The deformed face at `weights`, residuals included.
    pub fn deformed(&self, weights: &[(u16, f32)]) -> Deformed {
        Deformed::new(&self.features, &self.poses, &self.neutral, weights)
            .with_reach(&self.residual_nodes)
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
            .map_err(|source| LoadError::Format {
                file: s.file.clone(),
                source,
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
