//! The character the show draws: its face on the GPU (streaming in after
//! a switch), its scheme, and the frame's face posed from its clip.

use std::sync::Arc;

use anyhow::Result;
use lianpu_anim::clip;
use lianpu_render::{Attachments, Cut, Face, Gpu, Lighting, Renderer, Shape, View};

use super::loader::{PaintReady, Prepared};
use super::paints::Paints;
use crate::library::{Character, LoadedPack};
use crate::scene;

/// Nodes uploaded before a new face is first drawn, and per frame after.
const FIRST_NODES: usize = 32_768;
const NODES_PER_FRAME: usize = 262_144;

/// How the face is drawn this frame.
pub struct DrawSettings {
    pub threshold_px: f32,
    /// No sample wider than this many times its region's spacing.
    pub leaf_reach: f32,
    pub small_px: f32,
    pub shape: Shape,
    pub light: Lighting,
}

/// The character drawn: its place in the kiosk's catalogue, and its
/// scheme's.
pub struct Current {
    pub index: usize,
    pub character: Arc<Character>,
    pub face: Face,
    pub scheme: usize,
    paints: Paints,
    /// Frames are slow even with the samples at their narrowest: the
    /// paint comes from the colour column, which costs no texture
    /// lookups, until they widen again.
    strained: bool,
}

impl Current {
    /// `prepared` (with the scheme index it took) on the GPU, its coarse
    /// levels first.
    pub fn upload(
        gpu: &Gpu,
        renderer: &Renderer,
        pack: &LoadedPack,
        index: usize,
        (prepared, scheme): (Prepared, usize),
    ) -> Result<Current> {
        let on = prepared.onto_gpu(gpu, renderer, pack, FIRST_NODES)?;
        Ok(Current {
            index,
            character: on.character,
            face: on.face,
            scheme,
            paints: on.paints,
            strained: false,
        })
    }

    /// Paints the face in the character's scheme `scheme` when it is
    /// another; why not, when its colours cannot be read.
    pub fn follow_scheme(
        &mut self,
        gpu: &Gpu,
        pack: &LoadedPack,
        scheme: usize,
    ) -> Result<(), String> {
        if scheme == self.scheme {
            return Ok(());
        }
        let id = &self.character.entry.schemes[scheme].id;
        let colours = self
            .character
            .colours(pack, id)
            .map_err(|e| format!("cannot switch to {id}: {e}"))?;
        self.face.set_colours(gpu, &colours);
        self.scheme = scheme;
        self.bind_paint(gpu);
        Ok(())
    }

    /// Binds the paint the scheme on show draws now (its colours while
    /// strained).
    fn bind_paint(&mut self, gpu: &Gpu) {
        let id = self.character.entry.schemes[self.scheme].id.clone();
        let paint = self.paints.show(gpu, &self.character, &id);
        let paint = if self.strained {
            lianpu_render::Paint::Colours
        } else {
            paint
        };
        self.face.set_paint(gpu, paint);
    }

    /// Whether frames are slow with the samples at their narrowest (the
    /// last step of grace on a slow GPU: textures off).
    pub fn set_strained(&mut self, gpu: &Gpu, strained: bool) {
        if strained != self.strained {
            self.strained = strained;
            self.bind_paint(gpu);
        }
    }

    /// The scheme on show, where its textures are still to be decoded.
    pub fn paint_wanted(&self) -> Option<&str> {
        let id = &self.character.entry.schemes[self.scheme].id;
        self.paints
            .missing(&self.character, id)
            .then_some(id.as_str())
    }

    /// Textures the loader decoded: shown if they are this character's and
    /// the scheme's on show.
    pub fn paint_arrived(&mut self, gpu: &Gpu, (character, scheme, decoded): PaintReady) {
        let id = &self.character.entry.schemes[self.scheme].id;
        if !Arc::ptr_eq(&character, &self.character) || *id != scheme {
            return;
        }
        match decoded {
            Ok(d) => self.paints.accept(d),
            Err(e) => {
                tracing::warn!(
                    "{}: {scheme} drawn in its colours: {e:#}",
                    character.entry.id
                );
                self.paints.give_up(&self.character, &scheme);
                return;
            }
        }
        self.bind_paint(gpu);
    }

    /// Uploads a frame's worth more of a face still streaming in.
    pub fn stream(&mut self, gpu: &Gpu) {
        if !self.face.is_complete() {
            self.face.stream(gpu, NODES_PER_FRAME);
        }
    }

    /// Draws the face into `colour`, posed by its clip `at` (clip, time in
    /// ms; `None`, or a clip it lacks: the neutral face); the clip's
    /// caption there.
    pub fn draw(
        &mut self,
        gpu: &Gpu,
        renderer: &Renderer,
        colour: &wgpu::TextureView,
        attachments: &Attachments,
        settings: &DrawSettings,
        at: Option<(usize, f64)>,
    ) -> Option<(String, String)> {
        let ch = self.character.clone();
        let (weights, rotation, caption) =
            match at.and_then(|(c, ms)| Some((ch.tracks.get(c)?, ms))) {
                Some(((_, track), clip_ms)) => {
                    let s = clip::sample(track, clip_ms);
                    (
                        s.state.weights,
                        s.state.rotation,
                        s.caption.map(|(zh, en)| (zh.to_string(), en.to_string())),
                    )
                }
                None => (Vec::new(), [0.0; 3], None),
            };
        let def = ch.deformed(&weights);
        self.face.set_pose(gpu, &def, &ch.neutral);
        let camera = scene::framing(
            ch.head,
            rotation,
            1.0,
            attachments.width,
            attachments.height,
        );
        let view = View {
            camera: &camera,
            cut: Cut::Hybrid {
                threshold_px: settings.threshold_px,
                small_px: settings.small_px,
            },
            leaf_reach: settings.leaf_reach,
            shape: settings.shape,
            light: settings.light,
        };
        renderer.render(gpu, &self.face, &view, colour, attachments);
        caption
    }
}
