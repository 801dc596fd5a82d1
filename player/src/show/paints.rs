//! A character's paint textures (FORMAT.md sections 9 and 10) on the GPU:
//! only those the scheme on show draws (one, or a split face's two), so a
//! kiosk's memory does not grow with the schemes a pack offers. A texture
//! is decoded off the frame loop (the loader thread: with its character,
//! or on a scheme switch) and uploaded when it arrives; until then the
//! face draws its colour column, as a pack without textures does.

use lianpu_format::paint_frames::PaintFrames;
use lianpu_format::texture::PaintTexture as TextureFile;
use lianpu_render::{Face, Gpu, Paint, PaintTexture, Source};

use crate::library::{Character, LoadError, LoadedPack};

/// A texture decoded off the frame loop, for scheme slot `slot`.
pub struct Decoded {
    slot: usize,
    width: u32,
    height: u32,
    levels: Vec<Vec<u8>>,
}

enum Slot {
    /// A split face, or a scheme of plain colours.
    None,
    /// It has a texture, not decoded or not wanted now.
    Absent,
    Decoded(Decoded),
    OnGpu(PaintTexture),
}

/// One character's textures, a slot per scheme in the manifest's order,
/// and where its paint frames lie in the pack until they go to the face
/// (uploaded from the pack's memory map, not copied first).
pub struct Paints {
    frames: Option<(Source, std::ops::Range<usize>)>,
    slots: Vec<Slot>,
}

fn format_error(file: &str) -> impl FnOnce(lianpu_format::FormatError) -> LoadError {
    let file = file.to_string();
    move |error| LoadError::Format { file, error }
}

/// The scheme slots whose textures `scheme` draws: itself, or a split's
/// halves (the subject's left, model x >= 0, first).
fn needs(character: &Character, scheme: &str) -> Option<[usize; 2]> {
    let index = |id: &str| character.entry.schemes.iter().position(|s| s.id == id);
    // A split made at run time, LEFT/RIGHT on the viewer's: the viewer's
    // left is the subject's right.
    if let Some((viewer_left, viewer_right)) = scheme.split_once('/') {
        return Some([index(viewer_right)?, index(viewer_left)?]);
    }
    let i = index(scheme)?;
    match &character.entry.schemes[i].split {
        Some([l, r]) => Some([index(l)?, index(r)?]),
        None => Some([i, i]),
    }
}

/// Decodes the textures `scheme` draws (the loader thread's part of a
/// scheme switch).
pub fn decode_for(
    character: &Character,
    pack: &LoadedPack,
    scheme: &str,
) -> Result<Vec<Decoded>, LoadError> {
    let mut out: Vec<Decoded> = Vec::new();
    for slot in needs(character, scheme).into_iter().flatten() {
        let Some(path) = &character.entry.schemes[slot].paint else {
            continue;
        };
        if out.iter().any(|d| d.slot == slot) {
            continue;
        }
        let file = TextureFile::parse(pack.file(path)?).map_err(format_error(path))?;
        out.push(Decoded {
            slot,
            width: file.width,
            height: file.height,
            levels: file.decode_all().map_err(format_error(path))?,
        });
    }
    Ok(out)
}

impl Paints {
    /// Reads the paint frames and decodes the textures `scheme` draws
    /// (the loader thread's part of a character switch).
    pub fn decode(
        character: &Character,
        pack: &LoadedPack,
        scheme: &str,
    ) -> Result<Paints, LoadError> {
        let entry = &character.entry;
        let absent = |s: &lianpu_format::pack::SchemeEntry| {
            if s.paint.is_some() {
                Slot::Absent
            } else {
                Slot::None
            }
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
        .map_err(format_error(path))?;
        let (file, records) = (pack.file_range(path)?, frames.bytes_range());
        let mut paints = Paints {
            frames: Some((
                pack.bytes.clone(),
                file.start + records.start..file.start + records.end,
            )),
            slots: entry.schemes.iter().map(absent).collect(),
        };
        paints.accept(decode_for(character, pack, scheme)?);
        Ok(paints)
    }

    /// Uploads the paint frames to `face` (once, with the face). A GPU too
    /// small for them leaves the face in its colours, said in the log.
    pub fn frames_onto(&mut self, gpu: &Gpu, face: &mut Face, character: &Character) {
        if let Some((source, range)) = self.frames.take() {
            if let Err(e) = face.set_paint_frames(gpu, &(*source).as_ref()[range]) {
                tracing::warn!(
                    "{}: drawn in its colours, without paint textures: {e}",
                    character.entry.id
                );
                self.slots = self.slots.iter().map(|_| Slot::None).collect();
            }
        }
    }

    /// Takes textures decoded for this character.
    pub fn accept(&mut self, decoded: Vec<Decoded>) {
        for d in decoded {
            if let Some(slot) = self.slots.get_mut(d.slot) {
                if matches!(slot, Slot::Absent) {
                    *slot = Slot::Decoded(d);
                }
            }
        }
    }

    /// Whether `scheme` draws a texture that is neither on the GPU nor
    /// decoded: the loader should decode it.
    pub fn missing(&self, character: &Character, scheme: &str) -> bool {
        needs(character, scheme)
            .into_iter()
            .flatten()
            .any(|i| matches!(self.slots[i], Slot::Absent))
    }

    /// A texture `scheme` draws could not be read: it is drawn in its
    /// colours from now on, not asked for again.
    pub fn give_up(&mut self, character: &Character, scheme: &str) {
        for i in needs(character, scheme).into_iter().flatten() {
            if matches!(self.slots[i], Slot::Absent) {
                self.slots[i] = Slot::None;
            }
        }
    }

    /// Puts the textures `scheme` draws on the GPU, and lets go of every
    /// other; returns where its paint comes from now.
    pub fn show(&mut self, gpu: &Gpu, character: &Character, scheme: &str) -> Paint<'_> {
        let wanted = needs(character, scheme).unwrap_or([usize::MAX; 2]);
        for (i, slot) in self.slots.iter_mut().enumerate() {
            let taken = std::mem::replace(slot, Slot::None);
            *slot = match taken {
                Slot::None => Slot::None,
                _ if !wanted.contains(&i) => Slot::Absent,
                Slot::Decoded(d) => {
                    Slot::OnGpu(PaintTexture::from_levels(gpu, d.width, d.height, &d.levels))
                }
                other => other,
            };
        }
        self.paint_for(character, scheme)
    }

    /// Where `scheme`'s paint comes from now: its textures where they are
    /// on the GPU, else its colours.
    pub fn paint_for(&self, character: &Character, scheme: &str) -> Paint<'_> {
        let texture = |i: usize| match &self.slots[i] {
            Slot::OnGpu(t) => Some(t),
            _ => None,
        };
        match needs(character, scheme) {
            Some([l, r]) => match (texture(l), texture(r)) {
                (Some(t), Some(_)) if l == r => Paint::Texture(t),
                (Some(l), Some(r)) => Paint::Split(l, r),
                _ => Paint::Colours,
            },
            None => Paint::Colours,
        }
    }
}
