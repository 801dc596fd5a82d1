//! The captions' font: one face of a font file or collection (Noto Sans
//! CJK SC from Debian's `fonts-noto-cjk`, say), cut down to the glyphs the
//! pack's text uses, so that the pack carries its own font (a few hundred
//! kilobytes instead of 20 MB) and a kiosk needs none installed.

use std::collections::BTreeSet;
use std::path::Path;

use allsorts::binary::read::ReadScope;
use allsorts::font::MatchingPresentation;
use allsorts::font_data::FontData;
use allsorts::subset::{subset, CmapTarget, SubsetProfile};
use allsorts::tables::{FontTableProvider, NameTable};
use allsorts::tag;

/// Always in the font, whatever the captions say: the staff screen and
/// messages are printable ASCII, and captions use these marks.
pub const ALWAYS: &str = " !\"#$%&'()*+,-./0123456789:;<=>?@ABCDEFGHIJKLMNOPQRSTUVWXYZ[\\]^_`abcdefghijklmnopqrstuvwxyz{|}~°·–—‘’“”…、。「」『』《》〈〉！（），：；？～";

#[derive(Debug, thiserror::Error)]
pub enum FontError {
    #[error(
        "cannot read the caption font {path}: {error} (on Debian: apt-get install fonts-noto-cjk)"
    )]
    Read { path: String, error: std::io::Error },
    #[error("{path} is not a font file allsorts can read: {reason}")]
    Parse { path: String, reason: String },
    #[error("{path} has no face named {face:?}; it has {have}")]
    NoFace {
        path: String,
        face: String,
        have: String,
    },
    #[error("{path}, face {face:?}: cannot subset it: {reason}")]
    Subset {
        path: String,
        face: String,
        reason: String,
    },
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct FontReport {
    pub face: String,
    pub characters: usize,
    pub glyphs: usize,
    /// Characters of the text the face has no glyph for (they show as
    /// the placeholder box).
    pub missing: String,
    pub bytes: usize,
    pub source_bytes: usize,
}

fn names(provider: &impl FontTableProvider) -> Vec<String> {
    let Ok(data) = provider.read_table_data(tag::NAME) else {
        return Vec::new();
    };
    let Ok(table) = ReadScope::new(&data).read::<NameTable<'_>>() else {
        return Vec::new();
    };
    [
        NameTable::FULL_FONT_NAME,
        NameTable::TYPOGRAPHIC_FAMILY_NAME,
        NameTable::FONT_FAMILY_NAME,
    ]
    .iter()
    .filter_map(|&id| table.string_for_id(id))
    .collect()
}

/// `face` of the font at `path`, subset to `text`'s characters and
/// [`ALWAYS`]. An empty `face` takes the file's first.
pub fn subset_for(
    path: &Path,
    face: &str,
    text: &BTreeSet<char>,
) -> Result<(Vec<u8>, FontReport), FontError> {
    let shown = path.display().to_string();
    let data = std::fs::read(path).map_err(|error| FontError::Read {
        path: shown.clone(),
        error,
    })?;
    let parse = |reason: String| FontError::Parse {
        path: shown.clone(),
        reason,
    };
    let font_data = ReadScope::new(&data)
        .read::<FontData<'_>>()
        .map_err(|e| parse(e.to_string()))?;
    let count = match &font_data {
        FontData::OpenType(f) => match &f.data {
            allsorts::tables::OpenTypeData::Collection(ttc) => ttc.offset_tables.len(),
            allsorts::tables::OpenTypeData::Single(_) => 1,
        },
        _ => 1,
    };
    let mut have = Vec::new();
    let mut chosen = None;
    for index in 0..count {
        let provider = font_data
            .table_provider(index)
            .map_err(|e| parse(e.to_string()))?;
        let n = names(&provider);
        if face.is_empty() || n.iter().any(|name| name == face) {
            chosen = Some((index, n.first().cloned().unwrap_or_default()));
            break;
        }
        have.extend(n.into_iter().take(1));
    }
    let Some((index, face_name)) = chosen else {
        return Err(FontError::NoFace {
            path: shown,
            face: face.into(),
            have: have.join(", "),
        });
    };
    let provider = font_data
        .table_provider(index)
        .map_err(|e| parse(e.to_string()))?;
    let mut font = allsorts::Font::new(provider).map_err(|e| parse(e.to_string()))?;
    let mut wanted: BTreeSet<char> = text.iter().copied().filter(|c| !c.is_control()).collect();
    wanted.extend(ALWAYS.chars());
    let mut glyphs = BTreeSet::from([0u16]);
    let mut missing = String::new();
    for &ch in &wanted {
        let (glyph, _) = font.lookup_glyph_index(ch, MatchingPresentation::NotRequired, None);
        if glyph == 0 {
            missing.push(ch);
        } else {
            glyphs.insert(glyph);
        }
    }
    let glyphs: Vec<u16> = glyphs.into_iter().collect();
    let provider = font_data
        .table_provider(index)
        .map_err(|e| parse(e.to_string()))?;
    let bytes = subset(
        &provider,
        &glyphs,
        &SubsetProfile::Minimal,
        CmapTarget::Unicode,
    )
    .map_err(|e| FontError::Subset {
        path: shown,
        face: face_name.clone(),
        reason: e.to_string(),
    })?;
    let report = FontReport {
        face: face_name,
        characters: wanted.len(),
        glyphs: glyphs.len(),
        missing,
        bytes: bytes.len(),
        source_bytes: data.len(),
    };
    Ok((bytes, report))
}
