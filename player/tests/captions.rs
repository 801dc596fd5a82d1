//! Captions as the kiosk draws them: the pack's own font (a subset of Noto
//! Sans CJK SC the compiler cut), laid out by `text.rs`, drawn by glyphon
//! over a translucent box through the real pipeline, read back.

use crate::common;

use common::*;
use lianpu_player::text;
use lianpu_render::{Overlay, Target, TextLayer, OFFSCREEN_FORMAT};

/// The caption bar for `zh`/`en` on black at `size`; the picture and the
/// bar's rectangle.
fn caption(rig: &Rig, zh: &str, en: &str, size: (u32, u32)) -> (Vec<u8>, (i32, i32, u32, u32)) {
    let font = rig
        .pack
        .manifest
        .caption_font
        .as_ref()
        .map(|f| rig.pack.file(f).unwrap().to_vec())
        .expect("the demo pack carries its caption font");
    let mut layer = TextLayer::new(&rig.gpu, OFFSCREEN_FORMAT, Some(font));
    assert_eq!(layer.family(), Some("Noto Sans CJK SC"));
    let panel = text::caption_bar(&mut layer, zh, en, size).unwrap();
    // The layout shaped each line to measure it; showing them shapes
    // nothing again.
    let measured = layer.shapings();
    assert!(measured >= panel.blocks.len() as u64);
    let target = Target::new(&rig.gpu, &rig.renderer, size.0, size.1);
    rig.renderer.clear(&rig.gpu, &target.colour_view);
    let mut bar = Overlay::new(&rig.gpu, OFFSCREEN_FORMAT);
    bar.fill(&rig.gpu, [40, 40, 40, 255], panel.rect, size);
    bar.draw(&rig.gpu, &target.colour_view);
    layer.set(&rig.gpu, &panel.blocks, size).unwrap();
    assert_eq!(layer.shapings(), measured, "a block was shaped twice");
    layer.draw(&rig.gpu, &target.colour_view);
    (target.read_rgba(&rig.gpu).unwrap(), panel.rect)
}

fn bright(p: &[u8]) -> bool {
    p[0] as u32 + p[1] as u32 + p[2] as u32 > 300
}

/// Rows (top, bottom) of bright pixels between rows `from` and `to`.
fn ink_rows(rgba: &[u8], width: u32, from: i32, to: i32) -> Option<(u32, u32)> {
    let rows: Vec<u32> = (from.max(0) as u32..to as u32)
        .filter(|&y| (0..width).any(|x| bright(&rgba[4 * (y * width + x) as usize..][..4])))
        .collect();
    Some((*rows.first()?, *rows.last()?))
}

#[test]
fn a_caption_in_both_scripts_matches_its_golden() {
    let rig = rig();
    let size = (480, 270);
    let (rgba, _) = caption(&rig, "开封府包拯在此", "Bao Zheng of Kaifeng is here", size);
    // Scored over the glyphs: the black frame would hide a lost line.
    assert_golden("caption-bao-zheng", size.0, size.1, &rgba, bright);
}

#[test]
fn chinese_glyphs_stand_at_least_40_px_at_1080p_inside_the_margins() {
    let rig = rig();
    let size = (1920, 1080);
    let (rgba, rect) = caption(&rig, "包拯", "", size);
    let (top, bottom) = ink_rows(&rgba, size.0, rect.1, rect.1 + rect.3 as i32).unwrap();
    let tall = bottom - top + 1;
    assert!(tall >= 40, "the ideographs stand {tall} px");
    // The bar sits inside the safe area: 5% above the bottom, 6% from the sides.
    assert!(
        rect.1 + rect.3 as i32 <= (1080.0 * 0.95) as i32 + 1,
        "{rect:?}"
    );
    assert!(rect.0 >= (1920.0 * 0.06) as i32 - 1, "{rect:?}");
}

#[test]
fn a_long_english_line_wraps_within_the_bar() {
    let rig = rig();
    let size = (320, 180);
    let long = "Bao Zheng, the upright judge of Kaifeng, hears every case without fear or favour";
    let (rgba, rect) = caption(&rig, "", long, size);
    assert!(rect.3 > 30, "{rect:?}: wrapped onto several lines");
    let (x0, x1) = (rect.0.max(0) as u32, rect.0 as u32 + rect.2);
    for y in 0..size.1 {
        for x in (0..size.0).filter(|x| *x < x0 || *x >= x1) {
            assert!(
                !bright(&rgba[4 * (y * size.0 + x) as usize..][..4]),
                "ink outside the bar at {x},{y}"
            );
        }
    }
}

#[test]
fn a_character_the_font_lacks_shows_as_a_box_not_as_nothing() {
    let rig = rig();
    let size = (320, 180);
    // 龍 is in no caption of the demo pack, so not in its font.
    let (rgba, rect) = caption(&rig, "龍", "", size);
    let ink = ink_rows(&rgba, size.0, rect.1, rect.1 + rect.3 as i32);
    assert!(ink.is_some(), "nothing drawn for a missing glyph");
}
