//! The caption font: one face of Debian's Noto Sans CJK collection (CI
//! installs fonts-noto-cjk), cut down to a pack's text.

use std::collections::BTreeSet;
use std::path::Path;

use allsorts::binary::read::ReadScope;
use allsorts::font::MatchingPresentation;
use allsorts::font_data::FontData;
use lianpu_content::font::{subset_for, FontError};

const NOTO: &str = "/usr/share/fonts/opentype/noto/NotoSansCJK-Regular.ttc";

fn glyph(font: &[u8], ch: char) -> u16 {
    let data = ReadScope::new(font).read::<FontData<'_>>().unwrap();
    let mut f = allsorts::Font::new(data.table_provider(0).unwrap()).unwrap();
    f.lookup_glyph_index(ch, MatchingPresentation::NotRequired, None)
        .0
}

#[test]
fn a_face_is_cut_down_to_the_text_and_keeps_its_characters() {
    let text: BTreeSet<char> = "开封府包拯在此 铡！Bao Zheng".chars().collect();
    let (font, report) = subset_for(Path::new(NOTO), "Noto Sans CJK SC", &text).unwrap();
    assert_eq!(report.face, "Noto Sans CJK SC");
    assert!(report.missing.is_empty(), "{report:?}");
    assert!(font.len() < 200_000, "{} bytes", font.len());
    assert!(report.source_bytes > 10_000_000, "{report:?}");
    lianpu_format::pack::check_font(&font).unwrap();
    for ch in "铡包拯Z!".chars() {
        assert_ne!(glyph(&font, ch), 0, "{ch} lost");
    }
    // A character the text does not use is not carried.
    assert_eq!(glyph(&font, '龙'), 0);
}

#[test]
fn a_missing_face_or_file_is_named() {
    let text = BTreeSet::from(['a']);
    match subset_for(Path::new(NOTO), "Comic Sans", &text) {
        Err(e @ FontError::NoFace { .. }) => {
            let m = e.to_string();
            assert!(
                m.contains("Comic Sans") && m.contains("Noto Sans CJK"),
                "{m}"
            );
        }
        other => panic!("{:?}", other.map(|r| r.1)),
    }
    let e = subset_for(Path::new("/nonexistent/font.otf"), "", &text).unwrap_err();
    assert!(e.to_string().contains("fonts-noto-cjk"), "{e}");
}

#[test]
fn a_file_that_is_not_a_font_is_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let text = BTreeSet::from(['a', '包']);
    let not_a_font = [b"OTTO".as_slice(), &[0u8; 60]].concat();
    for (name, bytes) in [
        ("otto.otf", not_a_font),
        ("words.otf", b"this is not a font\n".to_vec()),
        ("empty.otf", Vec::new()),
    ] {
        let path = dir.path().join(name);
        std::fs::write(&path, bytes).unwrap();
        let e = subset_for(&path, "", &text).expect_err(name);
        assert!(e.to_string().contains(name), "{name}: {e}");
    }
}
