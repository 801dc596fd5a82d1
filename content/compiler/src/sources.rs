//! The source files an exhibit designer writes, parsed and checked before
//! any heavy work starts. Every error names the file, the line and the key.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;
use toml::Spanned;

use crate::error::{Result, SourceError};
use crate::rig::{LoadOptions, Role, Units};

#[derive(Deserialize, Clone, Debug)]
#[serde(deny_unknown_fields)]
pub struct NamesSrc {
    pub zh: String,
    pub en: String,
}

impl From<&NamesSrc> for lianpu_format::pack::Names {
    fn from(n: &NamesSrc) -> Self {
        lianpu_format::pack::Names {
            zh: n.zh.clone(),
            en: n.en.clone(),
        }
    }
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
pub struct PackSrc {
    pub name: String,
    pub version: String,
    pub sequence: u64,
    /// RFC 3339; fixed in the source so that builds are reproducible.
    pub created: String,
    pub characters: Vec<Spanned<String>>,
    #[serde(default)]
    pub attract: Vec<Spanned<AttractSrc>>,
    /// The captions' font, subset into the pack; without it the player
    /// shows no captions.
    pub captions: Option<CaptionsSrc>,
}

#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields)]
pub struct CaptionsSrc {
    /// A font file or collection (.otf, .ttf, .ttc), absolute or relative
    /// to pack.toml.
    pub font: Spanned<String>,
    /// The face's full or family name within the file; its first face
    /// when absent.
    #[serde(default)]
    pub face: String,
}

#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields)]
pub struct AttractSrc {
    pub character: String,
    pub scheme: String,
    pub clip: String,
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
pub struct CharacterSrc {
    pub id: String,
    pub name: NamesSrc,
    pub role: String,
    pub rig: Spanned<String>,
    /// The rig's unit when it is not the file format's own (metres):
    /// "m", "cm", "mm" or "in".
    pub units: Option<Spanned<String>>,
    /// Roles of the rig's parts by material, mesh or node name, before the
    /// default mapping: `"Material.003" = "teeth"`.
    #[serde(default)]
    pub parts: BTreeMap<String, Spanned<String>>,
    /// Optional for a rig without shapes (OBJ, PLY, a static glTF).
    pub poses: Option<Spanned<String>>,
    pub samples: Option<usize>,
    pub regions: Option<usize>,
    #[serde(default)]
    pub identity: BTreeMap<String, Spanned<f32>>,
    #[serde(rename = "scheme")]
    pub schemes: Vec<Spanned<SchemeSrc>>,
    #[serde(rename = "clip", default)]
    pub clips: Vec<Spanned<ClipRefSrc>>,
}

impl CharacterSrc {
    /// How this character says its rig is to be read.
    pub fn load_options(&self, text: &Text) -> Result<LoadOptions> {
        let units = match &self.units {
            None => None,
            Some(u) => Some(Units::parse(u.get_ref()).ok_or_else(|| {
                SourceError::at(
                    &text.path,
                    &text.text,
                    u.span().start,
                    "key units",
                    format!("unknown unit {:?}; use m, cm, mm or in", u.get_ref()),
                )
            })?),
        };
        let mut parts = std::collections::BTreeMap::new();
        for (name, role) in &self.parts {
            let r = Role::parse(role.get_ref()).ok_or_else(|| {
                SourceError::at(
                    &text.path,
                    &text.text,
                    role.span().start,
                    format!("parts.{name}"),
                    format!(
                        "unknown part {:?}; use {}",
                        role.get_ref(),
                        crate::rig::roles::ROLE_NAMES
                    ),
                )
            })?;
            parts.insert(name.clone(), r);
        }
        Ok(LoadOptions { units, parts })
    }
}

#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields)]
pub struct SchemeSrc {
    pub id: String,
    pub name: NamesSrc,
    /// SVG or PNG painted over the face's UV tile.
    pub face: Option<String>,
    /// Colours substituted into the SVG's classes, e.g. `base = "#b3171d"`.
    #[serde(default)]
    pub palette: BTreeMap<String, String>,
    /// A colour, or an SVG or PNG over the back of the head's UV tile.
    pub head: Option<String>,
    pub teeth: Option<String>,
    pub gums: Option<String>,
    pub sclera: Option<String>,
    pub iris: Option<String>,
    /// The pupil, painted at the iris's centre.
    pub pupil: Option<String>,
    /// A split face: `[left, right]`, the schemes of the subject's halves.
    pub split: Option<[String; 2]>,
}

#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields)]
pub struct ClipRefSrc {
    pub id: String,
    pub name: NamesSrc,
    pub script: String,
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
pub struct PosesSrc {
    #[serde(rename = "pose", default)]
    pub poses: Vec<Spanned<PoseSrc>>,
}

#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields)]
pub struct PoseSrc {
    pub name: String,
    pub category: String,
    #[serde(default)]
    pub shapes: BTreeMap<String, f32>,
    /// Eyeball rotation, degrees: [pitch (down is positive), yaw (subject's left is positive)].
    pub eyes: Option<[f32; 2]>,
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
pub struct ClipSrc {
    pub audio: Option<Spanned<String>>,
    #[serde(rename = "action", default)]
    pub actions: Vec<Spanned<ActionSrc>>,
    /// A performance-capture take (a Live Link Face or Face Cap CSV)
    /// instead of actions.
    pub take: Option<Spanned<String>>,
    /// The take's frame rate (default 60).
    pub fps: Option<f32>,
    /// Largest weight error the simplified take may have (default 0.02).
    pub tolerance: Option<f32>,
    /// Largest head-angle error, degrees (default 0.5).
    pub head_tolerance: Option<f32>,
    /// "radians" (Live Link Face, the default) or "degrees".
    pub head_units: Option<Spanned<String>>,
    /// A take's captions, each shown from `at` seconds on.
    #[serde(rename = "caption", default)]
    pub captions: Vec<Spanned<TakeCaptionSrc>>,
    /// Speech: lines synthesised and lip-synced, instead of actions.
    pub speech: Option<Spanned<SpeechSrc>>,
}

#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields)]
pub struct SpeechSrc {
    /// `cmn` (Mandarin: speaks each line's `zh`) or `en` (English: its
    /// `en`), with an optional espeak-ng variant: `cmn+m3`.
    pub voice: Spanned<String>,
    /// Words a minute (80-450; espeak-ng's default 175).
    pub rate: Option<Spanned<i64>>,
    /// 0-99 (espeak-ng's default 50).
    pub pitch: Option<Spanned<i64>>,
    /// Seconds of silence after each line (default 0.25).
    pub pause: Option<Spanned<f64>>,
    /// A recording of the lines (a WAV): the lines are its transcript,
    /// aligned to it, and it is the clip's sound.
    pub recording: Option<Spanned<String>>,
    #[serde(rename = "line", default)]
    pub lines: Vec<Spanned<SpeechLineSrc>>,
}

#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields)]
pub struct SpeechLineSrc {
    pub zh: String,
    pub en: String,
}

#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields)]
pub struct TakeCaptionSrc {
    pub at: f32,
    pub zh: String,
    pub en: String,
}

#[derive(Deserialize, Debug, Clone)]
#[serde(untagged)]
pub enum PoseRef {
    One(String),
    Blend(BTreeMap<String, f32>),
}

#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields)]
pub struct ActionSrc {
    pub pose: Option<Spanned<PoseRef>>,
    #[serde(default)]
    pub rotate: [f32; 3],
    pub time: f32,
    pub caption: Option<NamesSrc>,
    #[serde(default)]
    pub still: bool,
    pub easing: Option<Spanned<String>>,
}

/// A source file's text, kept to turn spans into line numbers.
pub struct Text {
    pub path: PathBuf,
    pub text: String,
}

impl Text {
    pub fn read(path: &Path) -> Result<Text> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| SourceError::new(path, "", format!("cannot read: {e}")))?;
        Ok(Text {
            path: path.to_owned(),
            text,
        })
    }

    pub fn parse<T: serde::de::DeserializeOwned>(&self) -> Result<T> {
        toml::from_str(&self.text).map_err(|e| {
            let line = e.span().map(|s| crate::error::line_of(&self.text, s.start));
            SourceError {
                file: self.path.clone(),
                line,
                item: String::new(),
                message: e.message().to_owned(),
            }
        })
    }

    pub fn err<T>(
        &self,
        span: std::ops::Range<usize>,
        item: impl Into<String>,
        message: impl Into<String>,
    ) -> Result<T> {
        Err(SourceError::at(
            &self.path, &self.text, span.start, item, message,
        ))
    }

    /// A path written in this file, relative to the file's folder.
    pub fn resolve(&self, rel: &str) -> PathBuf {
        self.path.parent().unwrap_or(Path::new(".")).join(rel)
    }
}

/// An id a pack's sources give (a character's, a scheme's, a clip's):
/// what the pack format and file names allow.
pub fn check_id(text: &Text, id: &str, key: &str) -> Result<()> {
    if id.is_empty()
        || id.len() > 40
        || !id
            .chars()
            .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '-')
    {
        return Err(SourceError::new(
            &text.path,
            format!("key {key}"),
            format!("{id:?} must be 1 to 40 lower-case letters, digits or hyphens"),
        ));
    }
    Ok(())
}
