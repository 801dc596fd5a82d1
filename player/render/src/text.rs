//! Text over the frame (captions, the staff screen), shaped by cosmic-text
//! and drawn by glyphon from a glyph atlas, in the one font the pack
//! carries: no system font is looked up, so a kiosk needs none installed
//! and every kiosk draws the same glyphs. A character the font lacks shows
//! as the font's placeholder box (glyph 0), never as nothing.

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

pub struct TextLayer {
    font_system: FontSystem,
    swash: SwashCache,
    viewport: Viewport,
    atlas: TextAtlas,
    renderer: TextRenderer,
    buffers: Vec<(Buffer, TextBlock)>,
    family: Option<String>,
}

impl TextLayer {
    /// A layer drawing into `format` targets with the font `font` (an
    /// OpenType file's bytes); `None`: no text can be drawn.
    pub fn new(gpu: &Gpu, format: wgpu::TextureFormat, font: Option<Vec<u8>>) -> TextLayer {
        let mut db = fontdb::Database::new();
        if let Some(bytes) = font {
            db.load_font_data(bytes);
        }
        let family = db
            .faces()
            .next()
            .and_then(|f| f.families.first().map(|(name, _)| name.clone()));
        let font_system = FontSystem::new_with_locale_and_db("zh-CN".into(), db);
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
            family,
        }
    }

    /// The font's family name, when the layer has a font.
    pub fn family(&self) -> Option<&str> {
        self.family.as_deref()
    }

    fn shaped(&mut self, block: &TextBlock) -> Buffer {
        let metrics = Metrics::new(block.size_px, block.size_px * 1.3);
        let mut buffer = Buffer::new(&mut self.font_system, metrics);
        buffer.set_wrap(Wrap::WordOrGlyph);
        buffer.set_size(Some(block.width.max(1.0)), None);
        let attrs = match &self.family {
            Some(f) => Attrs::new().family(Family::Name(f)),
            None => Attrs::new(),
        };
        buffer.set_text(
            &block.text,
            &attrs,
            Shaping::Advanced,
            block.centred.then_some(Align::Center),
        );
        buffer.shape_until_scroll(&mut self.font_system, false);
        buffer
    }

    /// The lines `block` wraps into, its height and its widest line in pixels.
    pub fn measure(&mut self, block: &TextBlock) -> (usize, f32, f32) {
        let buffer = self.shaped(block);
        let (lines, widest) = buffer
            .layout_runs()
            .fold((0, 0.0f32), |(n, w), run| (n + 1, w.max(run.line_w)));
        (lines, lines as f32 * block.size_px * 1.3, widest)
    }

    /// Shows `blocks` from the next draw on, in a `size` frame.
    pub fn set(
        &mut self,
        gpu: &Gpu,
        blocks: &[TextBlock],
        size: (u32, u32),
    ) -> Result<(), glyphon::PrepareError> {
        self.buffers = blocks.iter().map(|b| (self.shaped(b), b.clone())).collect();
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
