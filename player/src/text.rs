//! Where text goes on the kiosk's screen, and how big: the caption bar
//! (the clip's Chinese line over its English one, bottom centre, inside
//! the safe margins, CJK glyphs at least 40 px tall at 1080p) and the staff
//! screen (status lines and messages, top left). Glyphs are drawn by the
//! renderer's text layer; boxes behind them by an overlay each.

use lianpu_render::{TextBlock, TextLayer};

/// A box of text: its rectangle (left, top, width, height in pixels) and
/// the text in it.
#[derive(Clone, Debug, PartialEq)]
pub struct Panel {
    pub rect: (i32, i32, u32, u32),
    pub blocks: Vec<TextBlock>,
}

pub const CAPTION_RGB: [u8; 3] = [246, 240, 224];
pub const WARNING_RGB: [u8; 3] = [255, 150, 128];

/// The Chinese line's em in pixels for a picture `height` tall: 4.8% of
/// the height (52 px at 1080p, where Noto Sans CJK's ideographs stand about
/// 46 px), never below 14.
pub fn caption_px(height: u32) -> f32 {
    (height as f32 * 0.048).max(14.0)
}

/// Safe margins: 6% of the width at each side, 5% of the height below.
fn margins(size: (u32, u32)) -> (f32, f32) {
    (size.0 as f32 * 0.06, size.1 as f32 * 0.05)
}

/// The caption bar for a clip's lines (either may be empty).
pub fn caption_bar(layer: &mut TextLayer, zh: &str, en: &str, size: (u32, u32)) -> Option<Panel> {
    // No font, no text: an empty box would only cover the face.
    if layer.family().is_none() || zh.trim().is_empty() && en.trim().is_empty() {
        return None;
    }
    let (side, bottom) = margins(size);
    let zh_px = caption_px(size.1);
    let en_px = zh_px * 0.72;
    let pad = zh_px * 0.35;
    let width = size.0 as f32 - 2.0 * side;
    let text_width = width - 2.0 * pad;
    let mut blocks = Vec::new();
    let mut y = 0.0;
    for (text, px) in [(zh, zh_px), (en, en_px)] {
        if text.trim().is_empty() {
            continue;
        }
        let mut block = TextBlock {
            text: text.trim().to_string(),
            size_px: px,
            rgb: CAPTION_RGB,
            left: side + pad,
            top: 0.0,
            width: text_width,
            centred: true,
        };
        let (_, h, _) = layer.measure(&block);
        block.top = y;
        y += h;
        blocks.push(block);
    }
    let height = y + 2.0 * pad;
    let top = size.1 as f32 - bottom - height;
    for b in &mut blocks {
        b.top += top + pad;
    }
    Some(Panel {
        rect: (side as i32, top as i32, width as u32, height.ceil() as u32),
        blocks,
    })
}

/// The staff screen: `lines` (a warning is drawn in its own colour) from
/// the top left.
pub fn staff_panel(
    layer: &mut TextLayer,
    lines: &[(String, bool)],
    size: (u32, u32),
) -> Option<Panel> {
    if layer.family().is_none() || lines.is_empty() {
        return None;
    }
    let px = (size.1 as f32 / 40.0).max(11.0);
    let margin = size.0.min(size.1) as f32 * 0.03;
    let pad = px * 0.4;
    let width = size.0 as f32 - 2.0 * margin;
    let mut blocks = Vec::new();
    let mut y = margin + pad;
    let mut widest = 0.0f32;
    for (text, warning) in lines {
        let block = TextBlock {
            text: text.clone(),
            size_px: px,
            rgb: if *warning { WARNING_RGB } else { CAPTION_RGB },
            left: margin + pad,
            top: y,
            width: width - 2.0 * pad,
            centred: false,
        };
        let (_, h, w) = layer.measure(&block);
        widest = widest.max(w);
        y += h;
        blocks.push(block);
    }
    let box_width = (widest + 2.0 * pad).min(width);
    Some(Panel {
        rect: (
            margin as i32,
            margin as i32,
            box_width.ceil() as u32,
            (y + pad - margin).ceil() as u32,
        ),
        blocks,
    })
}
