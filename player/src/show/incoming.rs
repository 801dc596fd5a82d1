//! A pack installed while playing, on its way in: the kiosk's catalogue
//! of it, and its first character prepared by a loader of its own while
//! the playing pack goes on; the show switches to it when a clip ends.

use std::sync::Arc;

use lianpu_kiosk::{Catalogue, CharacterInfo, ClipInfo, Kiosk};

use super::loader::{Loader, Prepared};
use crate::library::LoadedPack;

/// A new pack with its first character on the way.
pub struct Incoming {
    pub pack: Arc<LoadedPack>,
    pub catalogue: Catalogue,
    /// Its loader, which goes on to serve the pack once it plays.
    pub loader: Loader,
    /// The character its loop starts with.
    pub first: usize,
    prepared: Option<(Prepared, usize)>,
}

/// Ready to switch to: the pack, its first character prepared with the
/// scheme index it took.
pub type Arrived = (Incoming, (Prepared, usize));

impl Incoming {
    /// `pack`, its first character asked for; why not, when the pack has
    /// nothing to play.
    pub fn new(
        pack: Arc<LoadedPack>,
        idle_return_ms: u64,
        now_ms: u64,
    ) -> Result<Incoming, String> {
        let catalogue = catalogue(&pack).ok_or_else(|| {
            "the new pack has no character with a scheme and a clip: not played".to_string()
        })?;
        let first = Kiosk::new(catalogue.clone(), idle_return_ms, now_ms).showing();
        let mut loader = Loader::new(pack.clone());
        loader.want(
            first.character,
            &catalogue.characters[first.character].id,
            first.scheme,
        );
        Ok(Incoming {
            pack,
            catalogue,
            loader,
            first: first.character,
            prepared: None,
        })
    }

    /// Whether the first character is prepared (false: not yet); why the
    /// pack cannot be shown, when it cannot.
    pub fn poll(&mut self) -> Result<bool, String> {
        if self.prepared.is_none() {
            match self.loader.ready() {
                Some(Ok(p)) => self.prepared = Some(p),
                Some(Err(e)) => {
                    return Err(format!("the new pack cannot be shown: {e:#}; playing on"))
                }
                None => return Ok(false),
            }
        }
        Ok(true)
    }

    /// The pack and its first character, once [`Incoming::poll`] said it is
    /// prepared.
    pub fn arrived(mut self) -> Option<Arrived> {
        let prepared = self.prepared.take()?;
        Some((self, prepared))
    }
}

/// The kiosk's view of `pack`: its characters with their schemes and
/// clips, and its attract loop; `None` when it has nothing to play.
pub fn catalogue(pack: &LoadedPack) -> Option<Catalogue> {
    let characters = pack
        .manifest
        .characters
        .iter()
        .map(|c| CharacterInfo {
            id: c.id.clone(),
            schemes: c.schemes.iter().map(|s| s.id.clone()).collect(),
            clips: c
                .clips
                .iter()
                .map(|k| ClipInfo {
                    id: k.id.clone(),
                    duration_ms: k.duration_ms,
                })
                .collect(),
        })
        .collect();
    let attract: Vec<(String, String, String)> = pack
        .manifest
        .attract
        .iter()
        .map(|a| (a.character.clone(), a.scheme.clone(), a.clip.clone()))
        .collect();
    Catalogue::new(characters, &attract)
}
