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

use super::paints::{decode_for, Decoded, Paints};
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
        let paints = Paints::decode(&character, pack, scheme)?;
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
        paints.frames_onto(gpu, &mut face, &self.character);
        face.set_paint(gpu, paints.show(gpu, &self.character, &self.scheme));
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

/// A scheme's textures decoded: for which character and scheme.
pub type PaintReady = (Arc<Character>, String, Result<Vec<Decoded>>);

enum Job {
    Character(usize, String, usize),
    Paint(Arc<Character>, String),
}

enum Done {
    Character(Box<Ready>),
    Paint(PaintReady),
}

/// One long-lived thread that prepares characters, newest request first:
/// a visitor pressing through every character starts no thread per press
/// (each thread's allocations stayed in its own malloc arena), and requests
/// overtaken by a newer one are skipped, never prepared.
pub struct Loader {
    requests: mpsc::Sender<Job>,
    results: Receiver<Done>,
    /// The character asked for last, until its result arrives.
    pending: Option<usize>,
    /// The scheme whose textures were asked for last (character, scheme).
    pending_paint: Option<(String, String)>,
    paint_results: Vec<PaintReady>,
    character_results: Vec<Ready>,
}

impl Loader {
    pub fn new(pack: Arc<LoadedPack>) -> Loader {
        let (requests, inbox) = mpsc::channel::<Job>();
        let (outbox, results) = mpsc::channel();
        std::thread::Builder::new()
            .name("lianpu-loader".into())
            .spawn(move || {
                while let Ok(first) = inbox.recv() {
                    // The newest of each kind: a character first (a switch
                    // waits on it), then a scheme's textures.
                    let (mut character, mut paint) = (None, None);
                    for job in std::iter::once(first).chain(inbox.try_iter()) {
                        match job {
                            Job::Character(..) => character = Some(job),
                            Job::Paint(..) => paint = Some(job),
                        }
                    }
                    for job in [character, paint].into_iter().flatten() {
                        let done = match job {
                            Job::Character(index, id, scheme) => Done::Character(Box::new((
                                index,
                                Prepared::with_scheme_index(&pack, &id, scheme),
                            ))),
                            Job::Paint(character, scheme) => {
                                let decoded = decode_for(&character, &pack, &scheme)
                                    .map_err(anyhow::Error::from);
                                Done::Paint((character, scheme, decoded))
                            }
                        };
                        if outbox.send(done).is_err() {
                            return;
                        }
                    }
                }
            })
            .expect("a thread for the loader");
        Loader {
            requests,
            results,
            pending: None,
            pending_paint: None,
            paint_results: Vec::new(),
            character_results: Vec::new(),
        }
    }

    fn collect(&mut self) {
        while let Ok(done) = self.results.try_recv() {
            match done {
                Done::Character(r) => self.character_results.push(*r),
                Done::Paint(r) => self.paint_results.push(r),
            }
        }
    }

    /// Asks for the textures `character`'s `scheme` draws, unless they are
    /// already on their way.
    pub fn want_paint(&mut self, character: &Arc<Character>, scheme: &str) {
        let key = (character.entry.id.clone(), scheme.to_string());
        if self.pending_paint.as_ref() != Some(&key) {
            let _ = self
                .requests
                .send(Job::Paint(character.clone(), scheme.to_string()));
            self.pending_paint = Some(key);
        }
    }

    /// The textures asked for last, once decoded; older ones are dropped.
    pub fn paint_ready(&mut self) -> Option<PaintReady> {
        self.collect();
        let mut found = None;
        for r in self.paint_results.drain(..) {
            if self.pending_paint.as_ref() == Some(&(r.0.entry.id.clone(), r.1.clone())) {
                found = Some(r);
            }
        }
        if found.is_some() {
            self.pending_paint = None;
        }
        found
    }

    /// Asks for character `index` (`id`) in its scheme `scheme`, unless it
    /// is already on its way.
    pub fn want(&mut self, index: usize, id: &str, scheme: usize) {
        if self.pending != Some(index) {
            let _ = self
                .requests
                .send(Job::Character(index, id.to_owned(), scheme));
            self.pending = Some(index);
        }
    }

    /// The character last asked for, once prepared; older results are dropped.
    pub fn ready(&mut self) -> Option<Result<(Prepared, usize)>> {
        self.collect();
        let mut found = None;
        for (index, result) in self.character_results.drain(..) {
            if found.is_none() && Some(index) == self.pending {
                found = Some(result);
            }
        }
        if found.is_some() {
            self.pending = None;
        }
        found
    }
}
