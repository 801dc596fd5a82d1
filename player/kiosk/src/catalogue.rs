//! What a pack offers, as the kiosk needs it: characters with their scheme
//! and clip ids and clip lengths, and the attract playlist.

#[derive(Clone, Debug, PartialEq)]
pub struct ClipInfo {
    pub id: String,
    pub duration_ms: u32,
}

#[derive(Clone, Debug, PartialEq)]
pub struct CharacterInfo {
    pub id: String,
    pub schemes: Vec<String>,
    pub clips: Vec<ClipInfo>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Catalogue {
    pub characters: Vec<CharacterInfo>,
    /// (character, scheme, clip) indices, played in order, forever.
    pub attract: Vec<(usize, usize, usize)>,
}

impl Catalogue {
    /// Builds the catalogue from ids; attract entries naming nothing are
    /// dropped, and an empty playlist becomes every character's first
    /// scheme and clip in turn, so the loop always has something to show.
    pub fn new(
        characters: Vec<CharacterInfo>,
        attract: &[(String, String, String)],
    ) -> Option<Catalogue> {
        let usable = |c: &CharacterInfo| !c.schemes.is_empty() && !c.clips.is_empty();
        let characters: Vec<CharacterInfo> = characters.into_iter().filter(usable).collect();
        if characters.is_empty() {
            return None;
        }
        let mut playlist: Vec<(usize, usize, usize)> = attract
            .iter()
            .filter_map(|(c, s, k)| {
                let ci = characters.iter().position(|x| &x.id == c)?;
                let ch = &characters[ci];
                Some((
                    ci,
                    ch.schemes.iter().position(|x| x == s)?,
                    ch.clips.iter().position(|x| &x.id == k)?,
                ))
            })
            .collect();
        if playlist.is_empty() {
            playlist = (0..characters.len()).map(|c| (c, 0, 0)).collect();
        }
        Some(Catalogue {
            characters,
            attract: playlist,
        })
    }

    pub fn find(&self, id: &str) -> Option<usize> {
        self.characters.iter().position(|c| c.id == id)
    }
}
