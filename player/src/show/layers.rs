//! What is drawn over the face: the face itself upscaled where it was
//! drawn smaller, the crossfade from the picture shown last, captions, the
//! staff screen's text with its box and the staff indicator; made again on
//! a new device, and the text's font again with a new pack.

use lianpu_render::{Dissolve, Gpu, Overlay, Renderer, TextLayer, Upscale};

use crate::library::LoadedPack;
use crate::text;

/// The staff indicator's colour: amber, as a panel's warning lamp.
pub const INDICATOR_RGBA: [u8; 4] = [255, 176, 0, 255];

/// Staff lines (warning or not), the caption (Chinese, English), the frame size.
type TextShown = (Vec<(String, bool)>, Option<(String, String)>, (u32, u32));

pub struct Layers {
    text: TextLayer,
    caption_box: Overlay,
    staff_box: Overlay,
    indicator: Overlay,
    /// The frame size the indicator is placed for, while it shows.
    indicator_shown: Option<(u32, u32)>,
    dissolve: Dissolve,
    /// The smaller face's target, where the frames are slow.
    pub upscale: Upscale,
    /// What the text layer shows now.
    text_shown: TextShown,
    /// When the running crossfade began.
    fade_from: Option<u64>,
}

impl Layers {
    pub fn new(gpu: &Gpu, renderer: &Renderer, pack: &LoadedPack) -> Layers {
        Layers {
            text: text_layer(gpu, renderer, pack),
            caption_box: Overlay::new(gpu, renderer.colour_format),
            staff_box: Overlay::new(gpu, renderer.colour_format),
            indicator: Overlay::new(gpu, renderer.colour_format),
            indicator_shown: None,
            dissolve: Dissolve::new(gpu, renderer.colour_format),
            upscale: Upscale::new(gpu, renderer),
            text_shown: Default::default(),
            fade_from: None,
        }
    }

    /// What is wrong with the caption font of `pack` (the pack the text
    /// layer was made for), in words for staff: none carried, or none that
    /// reads as a font; `None` when the layer has a font to draw with.
    pub fn font_problem(&self, pack: &LoadedPack) -> Option<String> {
        if self.text.family().is_some() {
            return None;
        }
        let what = match &pack.manifest.caption_font {
            None => "this pack carries no caption font".to_string(),
            Some(path) => format!("this pack's caption font {path} cannot be read as a font"),
        };
        Some(format!(
            "{what}: the exhibit plays without captions, and the staff screen has no text (its messages are in the log)"
        ))
    }

    pub fn gpu_bytes(&self) -> u64 {
        self.caption_box.gpu_bytes()
            + self.staff_box.gpu_bytes()
            + self.indicator.gpu_bytes()
            + self.dissolve.gpu_bytes()
            + self.upscale.gpu_bytes()
    }

    /// The text in `pack`'s font from now on.
    pub fn set_font(&mut self, gpu: &Gpu, renderer: &Renderer, pack: &LoadedPack) {
        self.text = text_layer(gpu, renderer, pack);
        self.text_shown = Default::default();
    }

    /// After a switch (`switched`), lays the picture shown last over the
    /// new one in `colour`, fading out over `fade_ms`; every frame (before
    /// captions and staff text) is remembered as the picture a switch
    /// would fade from, where `picture` can be copied.
    pub fn crossfade(
        &mut self,
        gpu: &Gpu,
        picture: &wgpu::Texture,
        colour: &wgpu::TextureView,
        switched: bool,
        fade_ms: u64,
        now_ms: u64,
    ) {
        if fade_ms == 0 {
            return;
        }
        if switched && self.dissolve.begin() {
            self.fade_from = Some(now_ms);
        }
        if let Some(t0) = self.fade_from {
            if now_ms < t0 + fade_ms {
                let opacity = 1.0 - (now_ms - t0) as f32 / fade_ms as f32;
                self.dissolve.draw(gpu, colour, opacity);
            } else {
                self.fade_from = None;
            }
        }
        if picture.usage().contains(wgpu::TextureUsages::COPY_SRC) {
            self.dissolve.remember(gpu, picture);
        }
    }

    /// Lays out `lines` for staff and `caption` over a frame of `size`,
    /// when they differ from what is laid out already.
    pub fn set_text(
        &mut self,
        gpu: &Gpu,
        lines: Vec<(String, bool)>,
        caption: Option<(String, String)>,
        size: (u32, u32),
    ) {
        let shown = (lines, caption, size);
        if shown == self.text_shown {
            return;
        }
        let caption_panel = shown
            .1
            .as_ref()
            .and_then(|(zh, en)| text::caption_bar(&mut self.text, zh, en, size));
        let staff_panel = text::staff_panel(&mut self.text, &shown.0, size);
        let mut blocks = Vec::new();
        for (panel, overlay) in [
            (&caption_panel, &mut self.caption_box),
            (&staff_panel, &mut self.staff_box),
        ] {
            match panel {
                Some(p) => {
                    let (x, y, w, h) = p.rect;
                    let (w, h) = (w.clamp(1, size.0), h.clamp(1, size.1));
                    // A translucent box keeps the text readable over paint.
                    overlay.fill(gpu, [0, 0, 0, 170], (x, y, w, h), size);
                    blocks.extend(p.blocks.iter().cloned());
                }
                None => overlay.set(gpu, None, (0, 0), size),
            }
        }
        if let Err(e) = self.text.set(gpu, &blocks, size) {
            tracing::warn!("text: {e}");
        }
        self.text_shown = shown;
    }

    /// Shows the staff indicator (`on`) in a frame of `size`: a small amber
    /// square in the bottom right corner, about 0.6% of the frame's height
    /// (6 px at 1080p), where a visitor's eye is not.
    pub fn set_indicator(&mut self, gpu: &Gpu, on: bool, size: (u32, u32)) {
        let wanted = on.then_some(size);
        if wanted == self.indicator_shown {
            return;
        }
        match wanted {
            Some((w, h)) => {
                let side = (h / 160).max(2);
                let margin = (h / 90).max(1);
                let x = w.saturating_sub(side + margin) as i32;
                let y = h.saturating_sub(side + margin) as i32;
                self.indicator
                    .fill(gpu, INDICATOR_RGBA, (x, y, side, side), size);
            }
            None => self.indicator.set(gpu, None, (0, 0), size),
        }
        self.indicator_shown = wanted;
    }

    /// Draws the caption's and staff text's boxes, then the text and the
    /// indicator, over `colour`.
    pub fn draw_text(&self, gpu: &Gpu, colour: &wgpu::TextureView) {
        self.caption_box.draw(gpu, colour);
        self.staff_box.draw(gpu, colour);
        self.text.draw(gpu, colour);
        self.indicator.draw(gpu, colour);
    }
}

/// The text layer in the pack's own caption font.
fn text_layer(gpu: &Gpu, renderer: &Renderer, pack: &LoadedPack) -> TextLayer {
    TextLayer::new(gpu, renderer.colour_format, pack.caption_font())
}
