//! Text over the frame (captions, the staff screen), shaped by cosmic-text
//! and drawn by glyphon from a glyph atlas, in the one font the pack
//! carries: no system font is looked up, so a kiosk needs none installed
//! and every kiosk draws the same glyphs. A character the font lacks shows
//! as the font's placeholder box (glyph 0), never as nothing. Pictures
//! composed in memory (the contact sheet) get the same shaping and font
//! rasterised on the CPU ([`CpuText`]).

use glyphon::cosmic_text::Align;
use glyphon::{
    fontdb, Attrs, Buffer, Cache, Color, Family, FontSystem, Metrics, Resolution, Shaping,
    SwashCache, TextArea, TextAtlas, TextBounds, TextRenderer, Viewport, Wrap,
};

use crate::gpu::Gpu;

/// One paragraph: wrapped at `width` pixels, its top left at (`left`, `top`).
#[derive(Clone, Debug, PartialEq)]
pub struct TextBlock {
    pub text: String,
    /// The font's size (its em) in pixels.
    pub size_px: f32,
    pub rgb: [u8; 3],
    pub left: f32,
    pub top: f32,
    pub width: f32,
    pub centred: bool,
}

/// What shaping a block depends on: not where it goes, nor its colour.
#[derive(Clone, Debug, PartialEq)]
struct ShapeKey {
    text: String,
    size_px: u32,
    width: u32,
    centred: bool,
}

impl ShapeKey {
    fn of(b: &TextBlock) -> ShapeKey {
        ShapeKey {
            text: b.text.clone(),
            size_px: b.size_px.to_bits(),
            width: b.width.to_bits(),
            centred: b.centred,
        }
    }
}

pub struct TextLayer {
    font_system: FontSystem,
    swash: SwashCache,
    viewport: Viewport,
    atlas: TextAtlas,
    renderer: TextRenderer,
    buffers: Vec<(Buffer, TextBlock)>,
    /// Blocks shaped by `measure` since the last `set`, which takes them
    /// instead of shaping them again.
    measured: Vec<(ShapeKey, Buffer)>,
    shapings: u64,
    family: Option<String>,
}

/// Only `font` (an OpenType file's bytes): no system font is looked up.
fn font_system(font: Option<Vec<u8>>) -> (FontSystem, Option<String>) {
    let mut db = fontdb::Database::new();
    if let Some(bytes) = font {
        db.load_font_data(bytes);
    }
    let family = db
        .faces()
        .next()
        .and_then(|f| f.families.first().map(|(name, _)| name.clone()));
    (
        FontSystem::new_with_locale_and_db("zh-CN".into(), db),
        family,
    )
}

fn shape(font_system: &mut FontSystem, family: &Option<String>, block: &TextBlock) -> Buffer {
    let metrics = Metrics::new(block.size_px, block.size_px * 1.3);
    let mut buffer = Buffer::new(font_system, metrics);
    buffer.set_wrap(Wrap::WordOrGlyph);
    buffer.set_size(Some(block.width.max(1.0)), None);
    let attrs = match family {
        Some(f) => Attrs::new().family(Family::Name(f)),
        None => Attrs::new(),
    };
    buffer.set_text(
        &block.text,
        &attrs,
        Shaping::Advanced,
        block.centred.then_some(Align::Center),
    );
    buffer.shape_until_scroll(font_system, false);
    buffer
}

impl TextLayer {
    /// A layer drawing into `format` targets with the font `font` (an
    /// OpenType file's bytes); `None`: no text can be drawn.
    pub fn new(gpu: &Gpu, format: wgpu::TextureFormat, font: Option<Vec<u8>>) -> TextLayer {
        let (font_system, family) = font_system(font);
        let cache = Cache::new(&gpu.device);
        let viewport = Viewport::new(&gpu.device, &cache);
        let mut atlas = TextAtlas::new(&gpu.device, &gpu.queue, &cache, format);
        let renderer = TextRenderer::new(&mut atlas, &gpu.device, Default::default(), None);
        TextLayer {
            font_system,
            swash: SwashCache::new(),
            viewport,
            atlas,
            renderer,
            buffers: Vec::new(),
            measured: Vec::new(),
            shapings: 0,
            family,
        }
    }

    /// The font's family name, when the layer has a font.
    pub fn family(&self) -> Option<&str> {
        self.family.as_deref()
    }

    /// The block shaped: taken from what `measure` shaped, else shaped now.
    fn shaped(&mut self, block: &TextBlock) -> Buffer {
        let key = ShapeKey::of(block);
        match self.measured.iter().position(|(k, _)| *k == key) {
            Some(i) => self.measured.swap_remove(i).1,
            None => {
                self.shapings += 1;
                shape(&mut self.font_system, &self.family, block)
            }
        }
    }

    /// The lines `block` wraps into, its height and its widest line in
    /// pixels. The shaped block is kept for the next `set`.
    pub fn measure(&mut self, block: &TextBlock) -> (usize, f32, f32) {
        // Without a font there is nothing to shape (cosmic-text would fail
        // inside itself looking for one).
        if self.family.is_none() {
            return (0, 0.0, 0.0);
        }
        self.shapings += 1;
        let buffer = shape(&mut self.font_system, &self.family, block);
        let (lines, widest) = buffer
            .layout_runs()
            .fold((0, 0.0f32), |(n, w), run| (n + 1, w.max(run.line_w)));
        self.measured.push((ShapeKey::of(block), buffer));
        (lines, lines as f32 * block.size_px * 1.3, widest)
    }

    /// How many times a block was shaped so far.
    pub fn shapings(&self) -> u64 {
        self.shapings
    }

    /// Shows `blocks` from the next draw on, in a `size` frame.
    pub fn set(
        &mut self,
        gpu: &Gpu,
        blocks: &[TextBlock],
        size: (u32, u32),
    ) -> Result<(), glyphon::PrepareError> {
        if self.family.is_none() {
            self.buffers.clear();
            self.measured.clear();
            return Ok(());
        }
        self.buffers = blocks.iter().map(|b| (self.shaped(b), b.clone())).collect();
        // Measured and not shown: dropped, so nothing piles up.
        self.measured.clear();
        self.viewport.update(
            &gpu.queue,
            Resolution {
                width: size.0.max(1),
                height: size.1.max(1),
            },
        );
        let areas = self.buffers.iter().map(|(buffer, b)| TextArea {
            buffer,
            left: b.left,
            top: b.top,
            scale: 1.0,
            bounds: TextBounds {
                left: 0,
                top: 0,
                right: size.0 as i32,
                bottom: size.1 as i32,
            },
            default_color: Color::rgb(b.rgb[0], b.rgb[1], b.rgb[2]),
            custom_glyphs: &[],
        });
        let result = self.renderer.prepare(
            &gpu.device,
            &gpu.queue,
            &mut self.font_system,
            &mut self.atlas,
            &self.viewport,
            areas,
            &mut self.swash,
        );
        // Glyphs no longer shown leave the atlas, so it does not grow with
        // the texts of months.
        self.atlas.trim();
        result
    }

    /// Draws the text last set onto `colour`.
    pub fn draw(&self, gpu: &Gpu, colour: &wgpu::TextureView) {
        if self.buffers.is_empty() {
            return;
        }
        crate::over::draw_over(gpu, "text", colour, |pass| {
            if let Err(e) = self.renderer.render(&self.atlas, &self.viewport, pass) {
                tracing::warn!("text: {e}");
            }
        });
    }
}

/// The text layer's shaping and font, rasterised on the CPU by swash into
/// an sRGB RGBA picture: for pictures composed in memory.
pub struct CpuText {
    font_system: FontSystem,
    swash: SwashCache,
    family: Option<String>,
}

impl CpuText {
    /// With the font `font` (an OpenType file's bytes); `None`: nothing
    /// is drawn.
    pub fn new(font: Option<Vec<u8>>) -> CpuText {
        let (font_system, family) = font_system(font);
        CpuText {
            font_system,
            swash: SwashCache::new(),
            family,
        }
    }

    pub fn family(&self) -> Option<&str> {
        self.family.as_deref()
    }

    /// Blends `block` over `rgba` (`width` pixels a row), clipped to it.
    pub fn draw(&mut self, block: &TextBlock, rgba: &mut [u8], width: u32) {
        if self.family.is_none() {
            return;
        }
        let height = (rgba.len() / 4) as u32 / width.max(1);
        let mut buffer = shape(&mut self.font_system, &self.family, block);
        let [r, g, b] = block.rgb;
        let (left, top) = (block.left.round() as i32, block.top.round() as i32);
        buffer.draw(
            &mut self.font_system,
            &mut self.swash,
            Color::rgb(r, g, b),
            |x, y, w, h, c| {
                let a = c.a() as u32;
                if a == 0 {
                    return;
                }
                for py in (top + y)..(top + y + h as i32) {
                    for px in (left + x)..(left + x + w as i32) {
                        if px < 0 || py < 0 || px >= width as i32 || py >= height as i32 {
                            continue;
                        }
                        let i = ((py as u32 * width + px as u32) * 4) as usize;
                        for (k, v) in [c.r(), c.g(), c.b()].into_iter().enumerate() {
                            let under = rgba[i + k] as u32;
                            rgba[i + k] = ((v as u32 * a + under * (255 - a)) / 255) as u8;
                        }
                    }
                }
            },
        );
    }
}
