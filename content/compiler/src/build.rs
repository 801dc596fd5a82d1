//! `build`: every character of a pack source, then the manifest, then the
//! signed tar, all in memory until the single atomic write.

use std::path::Path;

use lianpu_format::pack::{AttractEntry, Manifest, FORMAT_NAME, FORMAT_VERSION};
use serde::Serialize;

use crate::character::{self, CharacterReport, Options, RigCache};
use crate::error::{Result, SourceError};
use crate::packing;
use crate::progress::Progress;
use crate::signing::SecretKey;
use crate::sources::{PackSrc, Text};

#[derive(Serialize, Debug)]
pub struct BuildReport {
    pub pack_bytes: usize,
    pub characters: Vec<CharacterReport>,
    pub caption_font: Option<crate::font::FontReport>,
    pub seconds: f64,
}

pub struct Built {
    pub bytes: Vec<u8>,
    pub manifest: Manifest,
    pub report: BuildReport,
    /// Per character, in manifest order.
    pub internals: Vec<character::Internals>,
}

pub fn compiler_version() -> String {
    format!("lianpu-content {}", env!("CARGO_PKG_VERSION"))
}

/// `sources` is a pack.toml or a folder holding one.
pub fn build(
    sources: &Path,
    opts: &Options,
    key: Option<&SecretKey>,
    progress: &Progress,
) -> Result<Built> {
    let started = std::time::Instant::now();
    let pack_toml = if sources.is_dir() {
        sources.join("pack.toml")
    } else {
        sources.to_owned()
    };
    let text = Text::read(&pack_toml)?;
    let src: PackSrc = text.parse()?;
    let mtime = humantime::parse_rfc3339(&src.created)
        .map_err(|e| {
            SourceError::new(
                &text.path,
                "key created",
                format!(
                    "{:?} is not an RFC 3339 time like 2026-12-13T00:00:00Z: {e}",
                    src.created
                ),
            )
        })?
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    if src.characters.is_empty() {
        return Err(SourceError::new(
            &text.path,
            "key characters",
            "a pack needs at least one character",
        ));
    }
    // Every source is read and checked before the heavy work, so that a
    // typo in the last clip is reported in a second, not after minutes.
    let mut cache = RigCache::default();
    let mut prepared: Vec<character::Prepared> = Vec::new();
    for c in &src.characters {
        let path = text.resolve(c.get_ref());
        if !path.is_file() {
            return text.err(
                c.span(),
                "key characters",
                format!("{} does not exist", path.display()),
            );
        }
        progress.step(&format!("checking {}", path.display()));
        let p = character::prepare(&path, &mut cache)?;
        if prepared.iter().any(|q| q.id() == p.id()) {
            return text.err(
                c.span(),
                "key characters",
                format!("character id {:?} appears twice", p.id()),
            );
        }
        prepared.push(p);
    }
    let mut attract = Vec::new();
    for a in &src.attract {
        let span = a.span();
        let a = a.get_ref();
        let ok = prepared
            .iter()
            .any(|c| c.id() == a.character && c.has_scheme(&a.scheme) && c.has_clip(&a.clip));
        if !ok {
            return text.err(
                span,
                "attract",
                format!(
                    "{}/{}/{} does not name a character, scheme and clip of this pack",
                    a.character, a.scheme, a.clip
                ),
            );
        }
        attract.push(AttractEntry {
            character: a.character.clone(),
            scheme: a.scheme.clone(),
            clip: a.clip.clone(),
        });
    }
    let mut entries = Vec::new();
    let mut files = Vec::new();
    let mut reports = Vec::new();
    let mut internals = Vec::new();
    let mut font_report = None;
    for p in prepared {
        let compiled = character::compile(p, opts, &mut cache, progress)?;
        entries.push(compiled.entry);
        files.extend(compiled.files);
        reports.push(compiled.report);
        internals.push(compiled.internals);
    }
    let caption_font = match &src.captions {
        Some(c) => {
            progress.step("subsetting the caption font");
            let text_used = pack_text(&entries, &files);
            let path = text.resolve(c.font.get_ref());
            let (font, report) = crate::font::subset_for(&path, &c.face, &text_used)
                .map_err(|e| SourceError::new(&text.path, "captions", e.to_string()))?;
            if !report.missing.is_empty() {
                tracing::warn!(
                    "the caption font {} has no glyph for {:?}: they will show as boxes",
                    report.face,
                    report.missing
                );
            }
            files.push((packing::CAPTION_FONT.to_string(), font));
            font_report = Some(report);
            Some(packing::CAPTION_FONT.to_string())
        }
        None => None,
    };
    let manifest = Manifest {
        format: FORMAT_NAME.into(),
        format_version: FORMAT_VERSION,
        name: src.name.clone(),
        version: src.version.clone(),
        sequence: src.sequence,
        created: src.created.clone(),
        compiler: compiler_version(),
        characters: entries,
        attract,
        caption_font,
        files: packing::file_entries(&files),
    };
    progress.step("writing the pack");
    let bytes = packing::assemble(&manifest, &files, key, mtime)
        .map_err(|e| SourceError::new(&text.path, "pack", e.to_string()))?;
    let report = BuildReport {
        pack_bytes: bytes.len(),
        characters: reports,
        caption_font: font_report,
        seconds: started.elapsed().as_secs_f64(),
    };
    Ok(Built {
        bytes,
        manifest,
        report,
        internals,
    })
}

/// Every character the pack can put on screen: captions, and the names
/// of characters, schemes and clips.
fn pack_text(
    entries: &[lianpu_format::pack::CharacterEntry],
    files: &[(String, Vec<u8>)],
) -> std::collections::BTreeSet<char> {
    let mut text = std::collections::BTreeSet::new();
    let mut add = |s: &str| text.extend(s.chars());
    for c in entries {
        add(&c.name.zh);
        add(&c.name.en);
        for s in &c.schemes {
            add(&s.name.zh);
            add(&s.name.en);
        }
        for clip in &c.clips {
            add(&clip.name.zh);
            add(&clip.name.en);
            let track = files
                .iter()
                .find(|(p, _)| *p == clip.track)
                .and_then(|(_, b)| lianpu_format::track::Track::parse(b).ok());
            for k in track.iter().flat_map(|t| &t.keys) {
                add(&k.caption_zh);
                add(&k.caption_en);
            }
        }
    }
    text
}

/// The built-in demo pack (`content/sources`) at the smallest sample count,
/// unsigned, built once per process: the real face the player's tests draw
/// and animate, quickly. Panics if the demo sources do not build (a test
/// fixture: that is a failure of the sources themselves).
pub fn demo_pack_for_tests() -> &'static [u8] {
    static PACK: std::sync::OnceLock<Vec<u8>> = std::sync::OnceLock::new();
    PACK.get_or_init(|| {
        let sources = Path::new(env!("CARGO_MANIFEST_DIR")).join("../sources");
        let opts = Options {
            samples: Some(20_000),
            ..Options::default()
        };
        build(&sources, &opts, None, &Progress::hidden())
            .unwrap_or_else(|e| panic!("the demo sources do not build: {e}"))
            .bytes
    })
}
