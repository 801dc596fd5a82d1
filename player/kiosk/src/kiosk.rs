//! The state machine. Attract: play the playlist's entries one after
//! another, each for its clip's length plus a pause. Visitor: any action
//! takes over, shows what was asked for and loops its clip; after
//! `idle_return_ms` without input the loop resumes where it left off.

use lianpu_panel_protocol::message::LedMode;

use crate::catalogue::Catalogue;
use crate::config::{Action, ButtonMap};

/// Between two clips, the face rests this long on the last key's pose.
pub const PAUSE_MS: u64 = 1500;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    Attract { entry: usize },
    Visitor { last_input_ms: u64 },
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Showing {
    pub character: usize,
    pub scheme: usize,
    pub clip: usize,
    /// When the clip (re)started, on the kiosk's clock.
    pub started_ms: u64,
}

/// What an action asks of the player beyond what is shown.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Request {
    NextShape,
    Staff,
}

#[derive(Clone, Debug)]
pub struct Kiosk {
    pub catalogue: Catalogue,
    idle_return_ms: u64,
    mode: Mode,
    showing: Showing,
    /// Attract entry to resume at.
    next_entry: usize,
    /// Characters that could not be shown (a tree the GPU would not
    /// take): skipped by the loop and by visitors until the pack changes.
    withdrawn: Vec<bool>,
}

impl Kiosk {
    pub fn new(catalogue: Catalogue, idle_return_ms: u64, now_ms: u64) -> Kiosk {
        let (character, scheme, clip) = catalogue.attract[0];
        Kiosk {
            next_entry: 1 % catalogue.attract.len(),
            withdrawn: vec![false; catalogue.characters.len()],
            catalogue,
            idle_return_ms,
            mode: Mode::Attract { entry: 0 },
            showing: Showing {
                character,
                scheme,
                clip,
                started_ms: now_ms,
            },
        }
    }

    pub fn mode(&self) -> Mode {
        self.mode
    }

    pub fn showing(&self) -> Showing {
        self.showing
    }

    /// Milliseconds into the current clip.
    pub fn clip_ms(&self, now_ms: u64) -> u64 {
        now_ms.saturating_sub(self.showing.started_ms)
    }

    fn clip_len(&self) -> u64 {
        let s = self.showing;
        self.catalogue.characters[s.character].clips[s.clip].duration_ms as u64
    }

    /// Advances the clock: the next attract entry when a clip (and its
    /// pause) ends, a clip looping for a visitor, the return to the loop.
    pub fn tick(&mut self, now_ms: u64) {
        if let Mode::Visitor { last_input_ms } = self.mode {
            if now_ms.saturating_sub(last_input_ms) >= self.idle_return_ms {
                self.start_entry(self.next_entry, now_ms);
                return;
            }
        }
        if self.clip_ms(now_ms) < self.clip_len() + PAUSE_MS {
            return;
        }
        match self.mode {
            Mode::Attract { entry } => {
                self.start_entry((entry + 1) % self.catalogue.attract.len(), now_ms)
            }
            Mode::Visitor { .. } => self.showing.started_ms = now_ms,
        }
    }

    /// `entry`, or the first after it whose character can be shown (all
    /// withdrawn: `entry` itself).
    fn playable_entry(&self, entry: usize) -> usize {
        let n = self.catalogue.attract.len();
        (0..n)
            .map(|k| (entry + k) % n)
            .find(|&e| !self.withdrawn[self.catalogue.attract[e].0])
            .unwrap_or(entry)
    }

    /// `character` cannot be shown: the loop and visitors' choices skip
    /// it from now on, and if it is what shows, the attract loop goes on
    /// with the next entry that can play (a failure is not a visitor, so
    /// no idle wait follows). Returns whether anything can still play.
    pub fn withdraw(&mut self, character: usize, now_ms: u64) -> bool {
        if let Some(w) = self.withdrawn.get_mut(character) {
            *w = true;
        }
        if self.showing.character == character {
            let from = match self.mode {
                Mode::Attract { entry } => entry + 1,
                Mode::Visitor { .. } => self.next_entry,
            };
            self.start_entry(from % self.catalogue.attract.len(), now_ms);
        }
        !self.withdrawn[self.showing.character]
    }

    /// Whether `character` was withdrawn.
    pub fn is_withdrawn(&self, character: usize) -> bool {
        self.withdrawn.get(character).copied().unwrap_or(false)
    }

    fn start_entry(&mut self, entry: usize, now_ms: u64) {
        let entry = self.playable_entry(entry);
        let (character, scheme, clip) = self.catalogue.attract[entry];
        self.mode = Mode::Attract { entry };
        self.next_entry = (entry + 1) % self.catalogue.attract.len();
        self.showing = Showing {
            character,
            scheme,
            clip,
            started_ms: now_ms,
        };
    }

    /// A visitor's (or a technician's) action. Unknown character ids do
    /// nothing but still count as presence.
    pub fn act(&mut self, action: &Action, now_ms: u64) -> Option<Request> {
        self.mode = Mode::Visitor {
            last_input_ms: now_ms,
        };
        let n = self.catalogue.characters.len();
        let withdrawn = &self.withdrawn;
        let s = &mut self.showing;
        let restart = |s: &mut Showing| s.started_ms = now_ms;
        match action {
            Action::Character(id) => {
                if let Some(c) = self.catalogue.find(id).filter(|&c| !withdrawn[c]) {
                    if c != s.character {
                        *s = Showing {
                            character: c,
                            scheme: 0,
                            clip: 0,
                            started_ms: now_ms,
                        };
                    } else {
                        restart(s);
                    }
                }
            }
            Action::NextCharacter | Action::PreviousCharacter => {
                let step = if *action == Action::NextCharacter {
                    1
                } else {
                    n - 1
                };
                // The next one that can be shown (all withdrawn: the next).
                let c = (1..=n)
                    .map(|k| (s.character + k * step) % n)
                    .find(|&c| !withdrawn[c])
                    .unwrap_or((s.character + step) % n);
                *s = Showing {
                    character: c,
                    scheme: 0,
                    clip: 0,
                    started_ms: now_ms,
                };
            }
            Action::NextScheme => {
                let k = self.catalogue.characters[s.character].schemes.len();
                s.scheme = (s.scheme + 1) % k;
            }
            Action::NextClip => {
                let k = self.catalogue.characters[s.character].clips.len();
                s.clip = (s.clip + 1) % k;
                restart(s);
            }
            Action::Replay => restart(s),
            Action::NextShape => return Some(Request::NextShape),
            Action::Staff => return Some(Request::Staff),
        }
        None
    }

    /// Each button's LED: in the attract loop the character buttons
    /// breathe (an invitation); for a visitor the chosen character's
    /// button is lit and the others dark; other mapped buttons are lit.
    pub fn leds(&self, map: &ButtonMap) -> Vec<(u8, LedMode)> {
        let chosen = &self.catalogue.characters[self.showing.character].id;
        map.press
            .iter()
            .enumerate()
            .filter_map(|(b, a)| {
                let mode = match (a.as_ref()?, self.mode) {
                    (Action::Character(_), Mode::Attract { .. }) => LedMode::Breathe,
                    (Action::Character(id), Mode::Visitor { .. }) if id == chosen => LedMode::On,
                    (Action::Character(_), Mode::Visitor { .. }) => LedMode::Off,
                    _ => LedMode::On,
                };
                Some((b as u8, mode))
            })
            .collect()
    }
}
