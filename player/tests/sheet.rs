//! The contact sheet's labels: in the pack's caption font (both scripts),
//! shaped as the kiosk's text is and drawn where the layout puts them.

use crate::common;

use lianpu_player::sheet::{contact_sheet, Canvas};
use lianpu_render::{CpuText, Gpu, Renderer, OFFSCREEN_FORMAT};

/// Pixels of `rgba` (`width` a row) in the box within 40 levels of `rgb`.
fn ink(rgba: &[u8], width: u32, (x0, y0, x1, y1): (u32, u32, u32, u32), rgb: [u8; 3]) -> usize {
    (y0..y1)
        .flat_map(|y| (x0..x1).map(move |x| ((y * width + x) * 4) as usize))
        .filter(|&i| (0..3).all(|k| (rgba[i + k] as i32 - rgb[k] as i32).abs() <= 40))
        .count()
}

fn caption_font() -> Vec<u8> {
    let pack = common::demo_pack();
    let path = pack
        .manifest
        .caption_font
        .clone()
        .expect("the demo pack has a font");
    pack.file(&path).unwrap().to_vec()
}

#[test]
fn the_contact_sheet_is_labelled_where_its_layout_says() {
    let pack = common::demo_pack();
    let gpu = Gpu::new().unwrap();
    let renderer = Renderer::new(&gpu, OFFSCREEN_FORMAT);
    let (canvas, fig) = contact_sheet(&gpu, &renderer, &pack, 64).unwrap();
    common::keep_picture("contact-sheet", canvas.width, canvas.height, &canvas.rgba);
    let w = canvas.width;
    // The pack's name and version in the header, in near-white.
    let header = ink(&canvas.rgba, w, (0, 0, w, 34), [240, 240, 240]);
    assert!(header > 150, "{header} header pixels");
    // Each character's row label, in amber, above its pictures.
    let mut y = 34;
    for entry in &pack.manifest.characters {
        let label = ink(&canvas.rgba, w, (0, y, w, y + 22), [255, 214, 120]);
        assert!(label > 150, "{}: {label} label pixels", entry.id);
        y += 22 + entry.schemes.len() as u32 * 64;
    }
    assert_eq!(y, fig.height);
}

#[test]
fn labels_are_the_fonts_glyphs_in_both_scripts() {
    let mut fonts = CpuText::new(Some(caption_font()));
    assert!(fonts.family().is_some());
    let draw = |fonts: &mut CpuText, text: &str| {
        let mut c = Canvas::new(96, 32, [0, 0, 0]);
        c.text(fonts, 4, 4, 20.0, [255, 255, 255], text);
        c.rgba
    };
    let guan = draw(&mut fonts, "关");
    let yu = draw(&mut fonts, "羽");
    let latin = draw(&mut fonts, "Guan Yu");
    for (name, px) in [("关", &guan), ("羽", &yu), ("Guan Yu", &latin)] {
        let n = ink(px, 96, (0, 0, 96, 32), [255, 255, 255]);
        assert!(n > 20, "{name}: {n} pixels of ink");
        // Nothing outside where the line can reach (20 px em from (4, 4)).
        assert_eq!(ink(px, 96, (0, 30, 96, 32), [255, 255, 255]), 0, "{name}");
    }
    // Two ideographs are two different glyphs, not one placeholder.
    assert_ne!(guan, yu);
    // Without a font nothing is drawn (and nothing fails).
    let mut none = CpuText::new(None);
    assert_eq!(
        draw(&mut none, "关羽 Guan Yu"),
        Canvas::new(96, 32, [0, 0, 0]).rgba
    );
}
