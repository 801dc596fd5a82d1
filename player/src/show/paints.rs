//! A character's paint textures (FORMAT.md sections 9 and 10): decoded off
//! the frame loop with the rest of the character, then put on the GPU one
//! a frame, the scheme on show first, so that neither a character switch
//! nor a scheme switch stalls a frame. Until a scheme's texture is there
//! its face draws the colour column, as a pack without textures does.

use lianpu_format::paint_frames::PaintFrames;
use lianpu_format::texture::PaintTexture as TextureFile;
use lianpu_render::{Face, Gpu, Paint, PaintTexture};

use crate::library::{Character, LoadError, LoadedPack};

enum Slot {
    /// A split face, or a scheme of plain colours.
    None,
    Decoded {
        width: u32,
        height: u32,
        levels: Vec<Vec<u8>>,
    },
    OnGpu(PaintTexture),
}

/// One character's textures, a slot per scheme in the manifest's order,
/// and its paint frames.
pub struct Paints {
    frames: Option<Vec<u8>>,
    slots: Vec<Slot>,
}

impl Paints {
    /// Reads the paint frames and decodes every scheme's texture (the
    /// loader thread's part).
    pub fn decode(character: &Character, pack: &LoadedPack) -> Result<Paints, LoadError> {
        let entry = &character.entry;
        let format = |file: &str| {
            let file = file.to_string();
            move |error| LoadError::Format { file, error }
        };
        let Some(path) = &entry.paint_frames else {
            return Ok(Paints {
                frames: None,
                slots: entry.schemes.iter().map(|_| Slot::None).collect(),
            });
        };
        let frames = PaintFrames::parse(
            pack.file(path)?,
            character.tree_id(),
            character.node_count(),
        )
        .map_err(format(path))?;
        let slots = entry
            .schemes
            .iter()
            .map(|s| {
                let Some(path) = &s.paint else {
                    return Ok(Slot::None);
                };
                let file = TextureFile::parse(pack.file(path)?).map_err(format(path))?;
                Ok(Slot::Decoded {
                    width: file.width,
                    height: file.height,
                    levels: file.decode_all().map_err(format(path))?,
                })
            })
            .collect::<Result<Vec<_>, LoadError>>()?;
        Ok(Paints {
            frames: Some(frames.bytes().to_vec()),
            slots,
        })
    }

    /// Uploads the paint frames to `face` (once, with the face).
    pub fn frames_onto(
        &mut self,
        gpu: &Gpu,
        face: &mut Face,
    ) -> Result<(), lianpu_render::RenderError> {
        match self.frames.take() {
            Some(frames) => face.set_paint_frames(gpu, &frames),
            None => Ok(()),
        }
    }

    /// The schemes whose textures `scheme` draws: itself, or a split's
    /// halves (the subject's left, model x >= 0, first).
    fn needs(character: &Character, scheme: &str) -> Option<[usize; 2]> {
        let index = |id: &str| character.entry.schemes.iter().position(|s| s.id == id);
        // A split made at run time, LEFT/RIGHT on the viewer's: the
        // viewer's left is the subject's right.
        if let Some((viewer_left, viewer_right)) = scheme.split_once('/') {
            return Some([index(viewer_right)?, index(viewer_left)?]);
        }
        let s = &character.entry.schemes[index(scheme)?];
        match &s.split {
            Some([l, r]) => Some([index(l)?, index(r)?]),
            None => index(scheme).map(|i| [i, i]),
        }
    }

    /// Puts the textures `scheme` draws on the GPU now.
    pub fn upload_for(&mut self, gpu: &Gpu, character: &Character, scheme: &str) {
        for i in Self::needs(character, scheme).into_iter().flatten() {
            self.upload(gpu, i);
        }
    }

    /// Puts one more decoded texture on the GPU; false when none is left.
    pub fn upload_next(&mut self, gpu: &Gpu) -> bool {
        match self
            .slots
            .iter()
            .position(|s| matches!(s, Slot::Decoded { .. }))
        {
            Some(i) => {
                self.upload(gpu, i);
                true
            }
            None => false,
        }
    }

    fn upload(&mut self, gpu: &Gpu, i: usize) {
        let slot = std::mem::replace(&mut self.slots[i], Slot::None);
        self.slots[i] = match slot {
            Slot::Decoded {
                width,
                height,
                levels,
            } => Slot::OnGpu(PaintTexture::from_levels(gpu, width, height, &levels)),
            other => other,
        };
    }

    /// Where `scheme`'s paint comes from now: its textures where they are
    /// on the GPU, else its colours.
    pub fn paint_for(&self, character: &Character, scheme: &str) -> Paint<'_> {
        let texture = |i: usize| match &self.slots[i] {
            Slot::OnGpu(t) => Some(t),
            _ => None,
        };
        match Self::needs(character, scheme) {
            Some([l, r]) => match (texture(l), texture(r)) {
                (Some(l), Some(r)) if std::ptr::eq(l, r) => Paint::Texture(l),
                (Some(l), Some(r)) => Paint::Split(l, r),
                _ => Paint::Colours,
            },
            None => Paint::Colours,
        }
    }

    /// Bytes of texture on the GPU.
    pub fn gpu_bytes(&self) -> u64 {
        self.slots
            .iter()
            .map(|s| match s {
                Slot::OnGpu(t) => t.gpu_bytes(),
                _ => 0,
            })
            .sum()
    }
}
