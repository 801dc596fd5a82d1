//! Putting a character on the GPU, the one way every picture does it (the
//! show, `render`, the contact sheet, the bench): parse and plan it off the
//! GPU ([`Prepared`]), then upload it ([`Prepared::onto_gpu`]); and the
//! show's loader thread, which prepares the next character while the
//! current one keeps playing.

use std::sync::mpsc::{self, Receiver};
use std::sync::Arc;

use anyhow::Result;
use lianpu_format::tree::SplatTree;
use lianpu_render::{Face, FacePlan, Gpu, Renderer};

use super::paints::Paints;
use crate::library::{Character, LoadedPack};

/// `first_nodes` for a face uploaded whole at once (pictures, the bench).
pub const WHOLE: usize = usize::MAX;

/// A character made ready off the frame loop: parsed, its face planned,
/// its colours read; what is left is the GPU's part.
pub struct Prepared {
    pub character: Arc<Character>,
    plan: FacePlan,
    colours: Vec<u8>,
    scheme: String,
    paints: Paints,
}

/// A character whose face is on the GPU (or streaming onto it), with its
/// paint textures (those of the scheme it shows on the GPU already).
pub struct OnGpu {
    pub character: Arc<Character>,
    pub face: Face,
    pub paints: Paints,
}

impl Prepared {
    /// Character `id` of `pack` painted in `scheme`: a scheme id, or
    /// `LEFT/RIGHT` for a split face made at run time.
    pub fn new(pack: &LoadedPack, id: &str, scheme: &str) -> Result<Prepared> {
        let (character, tree) = Character::load_with_tree(pack, id)?;
        Prepared::planned(pack, character, &tree, scheme)
    }

    /// As `new`, with the character's scheme at `index` (its last when
    /// there are fewer); also gives the index used.
    pub fn with_scheme_index(
        pack: &LoadedPack,
        id: &str,
        index: usize,
    ) -> Result<(Prepared, usize)> {
        let (character, tree) = Character::load_with_tree(pack, id)?;
        let index = index.min(character.entry.schemes.len().saturating_sub(1));
        let scheme = character.entry.schemes[index].id.clone();
        Ok((Prepared::planned(pack, character, &tree, &scheme)?, index))
    }

    fn planned(
        pack: &LoadedPack,
        character: Character,
        tree: &SplatTree,
        scheme: &str,
    ) -> Result<Prepared> {
        let colours = character.colours(pack, scheme)?;
        let plan = FacePlan::in_source(tree, (*pack.bytes).as_ref())?
            .with_spacing(character.spacing.clone());
        let paints = Paints::decode(&character, pack)?;
        Ok(Prepared {
            character: Arc::new(character),
            plan,
            colours,
            scheme: scheme.to_string(),
            paints,
        })
    }

    /// Uploads the face, at least `first_nodes` nodes' worth of its coarse
    /// levels now ([`WHOLE`]: all of it) and the rest as it is streamed;
    /// `pack` must be the pack it was prepared from.
    pub fn onto_gpu(
        self,
        gpu: &Gpu,
        renderer: &Renderer,
        pack: &LoadedPack,
        first_nodes: usize,
    ) -> Result<OnGpu> {
        let mut face = Face::streaming(
            gpu,
            renderer,
            self.plan,
            &self.colours,
            pack.bytes.clone(),
            first_nodes,
        )?;
        let mut paints = self.paints;
        paints.frames_onto(gpu, &mut face)?;
        paints.upload_for(gpu, &self.character, &self.scheme);
        if first_nodes == WHOLE {
            while paints.upload_next(gpu) {}
        }
        face.set_paint(gpu, paints.paint_for(&self.character, &self.scheme));
        Ok(OnGpu {
            character: self.character,
            face,
            paints,
        })
    }
}

/// Character `id` of `pack` in `scheme`, on the GPU whole.
pub fn on_gpu(
    gpu: &Gpu,
    renderer: &Renderer,
    pack: &LoadedPack,
    id: &str,
    scheme: &str,
) -> Result<OnGpu> {
    Prepared::new(pack, id, scheme)?.onto_gpu(gpu, renderer, pack, WHOLE)
}

/// What the loader hands back: the character's index, and it prepared
/// with the scheme index it took.
type Ready = (usize, Result<(Prepared, usize)>);

/// One long-lived thread that prepares characters, newest request first:
/// a visitor pressing through every character starts no thread per press
/// (each thread's allocations stayed in its own malloc arena), and requests
/// overtaken by a newer one are skipped, never prepared.
pub struct Loader {
    requests: mpsc::Sender<(usize, String, usize)>,
    results: Receiver<Ready>,
    /// The character asked for last, until its result arrives.
    pending: Option<usize>,
}

impl Loader {
    pub fn new(pack: Arc<LoadedPack>) -> Loader {
        let (requests, inbox) = mpsc::channel::<(usize, String, usize)>();
        let (outbox, results) = mpsc::channel();
        std::thread::Builder::new()
            .name("lianpu-loader".into())
            .spawn(move || {
                while let Ok(mut request) = inbox.recv() {
                    while let Ok(newer) = inbox.try_recv() {
                        request = newer;
                    }
                    let (index, id, scheme) = request;
                    let prepared = Prepared::with_scheme_index(&pack, &id, scheme);
                    if outbox.send((index, prepared)).is_err() {
                        return;
                    }
                }
            })
            .expect("a thread for the loader");
        Loader {
            requests,
            results,
            pending: None,
        }
    }

    /// Asks for character `index` (`id`) in its scheme `scheme`, unless it
    /// is already on its way.
    pub fn want(&mut self, index: usize, id: &str, scheme: usize) {
        if self.pending != Some(index) {
            let _ = self.requests.send((index, id.to_owned(), scheme));
            self.pending = Some(index);
        }
    }

    /// The character last asked for, once prepared; older results are dropped.
    pub fn ready(&mut self) -> Option<Result<(Prepared, usize)>> {
        while let Ok((index, result)) = self.results.try_recv() {
            if Some(index) == self.pending {
                self.pending = None;
                return Some(result);
            }
        }
        None
    }
}
