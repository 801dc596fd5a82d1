//! The contact sheet a curator approves a pack from: every character by
//! scheme and a few poses, drawn through the kiosk's renderer and
//! labelled in the pack's own caption font.

use std::path::PathBuf;

use anyhow::{bail, Result};
use lianpu_render::{CpuText, Gpu, Renderer, Target, TextBlock};

use crate::args::PackArgs;
use crate::library::LoadedPack;
use crate::offscreen::{self, Shot};
use crate::show::loader::{self, OnGpu};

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
        let OnGpu {
            character,
            mut face,
            mut paints,
        } = loader::on_gpu(gpu, renderer, pack, &entry.id, &entry.schemes[0].id)?;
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
        for scheme in &entry.schemes {
            face.set_colours(gpu, &character.colours(pack, &scheme.id)?);
            paints.accept(crate::show::paints::decode_for(
                &character, pack, &scheme.id,
            )?);
            face.set_paint(gpu, paints.show(gpu, &character, &scheme.id));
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
                let (rgba, _) =
                    offscreen::render(gpu, renderer, &mut face, &character, &shot, &target)?;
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

/// `contact-sheet`: every character by scheme and pose into one PNG.
#[derive(clap::Args, Debug)]
pub struct SheetArgs {
    #[command(flatten)]
    pack: PackArgs,
    /// Pixels per picture (square).
    #[arg(long, default_value_t = 240)]
    cell: u32,
    #[arg(short, long)]
    output: PathBuf,
}

impl SheetArgs {
    pub fn run(self) -> Result<()> {
        let cell = self.cell;
        if !(64..=1024).contains(&cell) {
            bail!("--cell {cell}: must be 64 to 1024 pixels");
        }
        let loaded = self.pack.open()?;
        let (gpu, renderer) = offscreen::offscreen_gpu()?;
        let (canvas, fig) = contact_sheet(&gpu, &renderer, &loaded, cell)?;
        offscreen::write_png(&self.output, canvas.width, canvas.height, &canvas.rgba)?;
        println!(
            "wrote {} ({}x{}, {} characters, {} pictures)",
            self.output.display(),
            fig.width,
            fig.height,
            fig.characters,
            fig.pictures
        );
        Ok(())
    }
}
