//! The clip's time: the sound's own position while the clip has sound
//! playing, else the display clock; and the sound that follows the clip.

use lianpu_anim::media_clock::MediaClock;

use crate::audio::{Audio, ClipKey, SoundCard};

#[derive(Default)]
pub struct ClipClock {
    audio: Option<Box<dyn SoundCard>>,
    clock: MediaClock,
}

impl ClipClock {
    /// Plays the clips' sound from now on at `volume`; what to tell staff
    /// (no sound card, say).
    pub fn enable_audio(&mut self, volume: f32) -> Option<String> {
        let (audio, said) = Audio::new(volume);
        self.audio = Some(Box::new(audio));
        said
    }

    /// Plays the clips' sound on `card` from now on.
    pub fn use_card(&mut self, card: Box<dyn SoundCard>) {
        self.audio = Some(card);
        self.clock.reset();
    }

    pub fn audio(&self) -> Option<&dyn SoundCard> {
        self.audio.as_deref()
    }

    /// The clip's time at `display_ms` on the display clock, with `key`'s
    /// sound (read from `wav` when it starts) playing at `volume`, or none
    /// (`key` is `None`); also what to tell staff about the sound.
    pub fn clip_ms<'w>(
        &mut self,
        display_ms: f64,
        volume: Option<f32>,
        key: Option<ClipKey>,
        mut wav: impl FnMut() -> Option<&'w [u8]>,
    ) -> (f64, Option<String>) {
        let Some(audio) = self.audio.as_mut() else {
            return (display_ms, None);
        };
        let mut said = audio.poll();
        if let Some(v) = volume {
            audio.set_volume(v);
        }
        if let Some(m) = audio.follow(key, &mut wav, display_ms) {
            said.get_or_insert(m);
        }
        let position = key.and_then(|k| audio.position_ms(k));
        if position.is_none() {
            self.clock.reset();
        }
        (self.clock.clip_ms(display_ms, position), said)
    }
}
