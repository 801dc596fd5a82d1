//! Pictures without a window, through the same renderer the kiosk uses:
//! one character to a PNG, and the contact sheet a curator approves a pack
//! from (every character by scheme and a few poses, labelled).

use std::path::Path;

use anyhow::{Context, Result};
use lianpu_render::{CpuText, Cut, Face, Gpu, Lighting, Renderer, Shape, Target, TextBlock, View};

use crate::library::{Character, LoadedPack};
use crate::scene;

/// What one picture shows.
#[derive(Clone, Debug)]
pub struct Shot {
    pub weights: Vec<(u16, f32)>,
    pub rotation: [f32; 3],
    pub zoom: f32,
    pub shape: Shape,
    pub threshold_px: f32,
    /// Splats at most this many pixels across are drawn by the compute
    /// rasteriser (0: every splat by the raster draw).
    pub small_px: f32,
    pub light: Lighting,
}

impl Default for Shot {
    fn default() -> Shot {
        Shot {
            weights: Vec::new(),
            rotation: [0.0; 3],
            zoom: 1.0,
            shape: Shape::Round,
            threshold_px: 1.0,
            small_px: 0.0,
            light: Lighting::default(),
        }
    }
}

/// Draws `shot` of `character` (its face already on the GPU) into `target`
/// and reads it back; returns the picture and the splats drawn.
pub fn render(
    gpu: &Gpu,
    renderer: &Renderer,
    face: &mut Face,
    character: &Character,
    shot: &Shot,
    target: &Target,
) -> Result<(Vec<u8>, usize)> {
    let def = character.deformed(&shot.weights);
    face.set_pose(gpu, &def, &character.neutral);
    let camera = scene::framing(
        character.head,
        shot.rotation,
        shot.zoom,
        target.width,
        target.height,
    );
    let view = View {
        camera: &camera,
        cut: if shot.small_px > 0.0 {
            Cut::Hybrid {
                threshold_px: shot.threshold_px,
                small_px: shot.small_px,
            }
        } else {
            Cut::Lod(shot.threshold_px)
        },
        shape: shot.shape,
        light: shot.light,
    };
    renderer.render_to(gpu, face, &view, target);
    let rgba = target.read_rgba(gpu)?;
    let drawn = face.read_cut(gpu)?.len();
    Ok((rgba, drawn))
}

/// The background as an sRGB offscreen picture stores it.
pub fn background_rgba() -> [u8; 3] {
    lianpu_render::BACKGROUND.map(|c| {
        let s = if c <= 0.003_130_8 {
            12.92 * c
        } else {
            1.055 * c.powf(1.0 / 2.4) - 0.055
        };
        (s * 255.0).round() as u8
    })
}

pub fn write_png(path: &Path, width: u32, height: u32, rgba: &[u8]) -> Result<()> {
    let file =
        std::fs::File::create(path).with_context(|| format!("cannot write {}", path.display()))?;
    let mut enc = png::Encoder::new(std::io::BufWriter::new(file), width, height);
    enc.set_color(png::ColorType::Rgba);
    enc.write_header()?.write_image_data(rgba)?;
    Ok(())
}

/// An RGBA canvas (sRGB) with text in the pack's caption font, shaped
/// and drawn as the kiosk's text is (cosmic-text; rasterised here on the
/// CPU): enough for labels a curator reads, in both scripts.
pub struct Canvas {
    pub width: u32,
    pub height: u32,
    pub rgba: Vec<u8>,
}

impl Canvas {
    pub fn new(width: u32, height: u32, rgb: [u8; 3]) -> Canvas {
        Canvas {
            width,
            height,
            rgba: [rgb[0], rgb[1], rgb[2], 255].repeat((width * height) as usize),
        }
    }

    pub fn blit(&mut self, x: u32, y: u32, w: u32, h: u32, rgba: &[u8]) {
        for row in 0..h.min(self.height.saturating_sub(y)) {
            let n = w.min(self.width.saturating_sub(x)) as usize * 4;
            let dst = (((y + row) * self.width + x) * 4) as usize;
            let src = (row * w * 4) as usize;
            self.rgba[dst..dst + n].copy_from_slice(&rgba[src..src + n]);
        }
    }

    /// One line of `text`, its em `size_px`, its top left at (x, y),
    /// clipped at the canvas's right edge.
    pub fn text(
        &mut self,
        fonts: &mut CpuText,
        x: u32,
        y: u32,
        size_px: f32,
        rgb: [u8; 3],
        text: &str,
    ) {
        let block = TextBlock {
            text: text.to_string(),
            size_px,
            rgb,
            left: x as f32,
            top: y as f32,
            // Wide enough never to wrap: a label is one line.
            width: 1.0e6,
            centred: false,
        };
        fonts.draw(&block, &mut self.rgba, self.width);
    }
}

/// The poses a contact sheet shows, those of them the character has.
pub const SHEET_POSES: [&str; 4] = ["neutral", "smile_open", "big_aah", "look_left"];

pub struct SheetFigures {
    pub characters: usize,
    pub pictures: usize,
    pub width: u32,
    pub height: u32,
}

/// Every character by scheme (rows) and pose (columns), `cell` pixels a
/// picture, with a label over each row and each picture.
pub fn contact_sheet(
    gpu: &Gpu,
    renderer: &Renderer,
    pack: &LoadedPack,
    cell: u32,
) -> Result<(Canvas, SheetFigures)> {
    let font = pack.caption_font();
    if font.is_none() {
        tracing::warn!("this pack carries no caption font: the contact sheet has no labels");
    }
    let mut fonts = CpuText::new(font);
    let label_h = 22;
    let header_h = 34;
    let height = header_h
        + pack
            .manifest
            .characters
            .iter()
            .map(|c| label_h + c.schemes.len() as u32 * cell)
            .sum::<u32>();
    let width = cell * SHEET_POSES.len() as u32;
    let mut canvas = Canvas::new(width, height, [24, 24, 28]);
    canvas.text(
        &mut fonts,
        8,
        6,
        18.0,
        [240, 240, 240],
        &format!("{} {}", pack.manifest.name, pack.manifest.version),
    );
    let target = Target::new(gpu, renderer, cell, cell);
    let mut y = header_h;
    let mut pictures = 0;
    for entry in &pack.manifest.characters {
        let character = Character::load(pack, &entry.id)?;
        canvas.text(
            &mut fonts,
            8,
            y + 3,
            13.0,
            [255, 214, 120],
            &format!(
                "{} {} ({}) - {} samples, {} levels",
                entry.name.zh, entry.name.en, entry.id, entry.samples, entry.levels
            ),
        );
        y += label_h;
        let tree = pack.tree(&character.entry)?;
        let mut face = Face::new(
            gpu,
            renderer,
            &tree,
            &character.colours(pack, &entry.schemes[0].id)?,
        )?;
        for scheme in &entry.schemes {
            face.set_colours(gpu, &character.colours(pack, &scheme.id)?);
            for (col, pose) in SHEET_POSES.iter().enumerate() {
                let weights = if *pose == "neutral" {
                    Vec::new()
                } else {
                    match character.poses.find(pose) {
                        Some(i) => vec![(i as u16, 1.0)],
                        None => continue,
                    }
                };
                let shot = Shot {
                    weights,
                    ..Shot::default()
                };
                let (rgba, _) = render(gpu, renderer, &mut face, &character, &shot, &target)?;
                let x = col as u32 * cell;
                canvas.blit(x, y, cell, cell, &rgba);
                canvas.text(
                    &mut fonts,
                    x + 4,
                    y + 3,
                    11.0,
                    [230, 230, 230],
                    &format!("{} / {pose}", scheme.id),
                );
                pictures += 1;
            }
            y += cell;
        }
    }
    let figures = SheetFigures {
        characters: pack.manifest.characters.len(),
        pictures,
        width,
        height,
    };
    Ok((canvas, figures))
}
