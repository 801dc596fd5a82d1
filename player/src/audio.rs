//! The clips' sound, through rodio on the default ALSA device. One player
//! per clip: a switch fades the old clip out (a ramp on its samples, so no
//! click) while the new one starts. The position of the clip playing is
//! the animation's master clock (see `lianpu_anim::media_clock`). A missing
//! sound card, or one that goes away, leaves the show silent: it is said
//! once, and the card is looked for again every few seconds.

use std::io::Cursor;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use rodio::{Decoder, DeviceSinkBuilder, MixerDeviceSink, Player, Source};

/// How long a clip's sound takes to fade out when another takes over.
pub const FADE_MS: u64 = 60;
/// How often a missing sound card is looked for again.
const RETRY: Duration = Duration::from_secs(5);

/// Which clip is meant: a clip restarted (same ids, a later start) is a new one.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ClipKey {
    pub character: usize,
    pub clip: usize,
    pub started_ms: u64,
}

/// What the staff screen and the report say about sound.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct AudioFigures {
    pub device: bool,
    pub clips_started: u64,
    pub clips_silent: u64,
    pub fades: u64,
    /// Furthest position any clip's sound reached, in milliseconds.
    pub furthest_ms: f64,
}

/// What the show's clip clock asks of a sound card: the real one is
/// [`Audio`] (rodio on ALSA); a test may give its own, a card whose rate
/// it knows.
pub trait SoundCard: Send {
    /// Looks again for a lost or missing card; what to tell staff.
    fn poll(&mut self) -> Option<String>;
    fn set_volume(&mut self, volume: f32);
    /// Makes `key`'s sound the one playing (its WAV asked of `wav` only
    /// when it starts) at `clip_ms`; `None` stops the sound. Returns what
    /// to tell staff when the sound cannot be played.
    fn follow<'w>(
        &mut self,
        key: Option<ClipKey>,
        wav: &mut dyn FnMut() -> Option<&'w [u8]>,
        clip_ms: f64,
    ) -> Option<String>;
    /// Where `key`'s sound is, in milliseconds; `None` when it does not
    /// play.
    fn position_ms(&mut self, key: ClipKey) -> Option<f64>;
    fn has_device(&self) -> bool;
    fn figures(&self) -> AudioFigures;
}

/// A source that ramps to silence and ends once `stop` is set: a linear
/// ramp over `fade` from whatever gain it has, sample by sample.
pub struct Fade<S> {
    inner: S,
    stop: Arc<AtomicBool>,
    gain: f32,
    step: f32,
}

impl<S: Source> Fade<S> {
    pub fn new(inner: S, stop: Arc<AtomicBool>, fade: Duration) -> Fade<S> {
        let samples =
            fade.as_secs_f32() * inner.sample_rate().get() as f32 * inner.channels().get() as f32;
        Fade {
            inner,
            stop,
            gain: 1.0,
            step: 1.0 / samples.max(1.0),
        }
    }
}

impl<S: Source> Iterator for Fade<S> {
    type Item = rodio::Sample;

    fn next(&mut self) -> Option<rodio::Sample> {
        if self.stop.load(Ordering::Relaxed) {
            if self.gain <= 0.0 {
                return None;
            }
            self.gain = (self.gain - self.step).max(0.0);
        }
        self.inner.next().map(|s| s * self.gain)
    }
}

impl<S: Source> Source for Fade<S> {
    fn current_span_len(&self) -> Option<usize> {
        self.inner.current_span_len()
    }
    fn channels(&self) -> rodio::ChannelCount {
        self.inner.channels()
    }
    fn sample_rate(&self) -> rodio::SampleRate {
        self.inner.sample_rate()
    }
    fn total_duration(&self) -> Option<Duration> {
        self.inner.total_duration()
    }
}

/// A clip's WAV, ready to play; an error says why it cannot be.
pub fn decode(wav: &[u8]) -> Result<Decoder<Cursor<Vec<u8>>>, String> {
    Decoder::new(Cursor::new(wav.to_vec()))
        .map_err(|e| format!("a clip's sound does not decode ({e}): it plays silently"))
}

struct Playing {
    key: ClipKey,
    player: Player,
    stop: Arc<AtomicBool>,
}

pub struct Audio {
    volume: f32,
    device: Option<MixerDeviceSink>,
    /// Set by the stream's error callback when the card goes away.
    lost: Arc<AtomicBool>,
    next_try: Instant,
    said_missing: bool,
    current: Option<Playing>,
    /// Clips fading out, dropped once they have ended.
    fading: Vec<Playing>,
    /// The clip last asked for (started even when it has no sound).
    asked: Option<ClipKey>,
    figures: AudioFigures,
}

impl Audio {
    /// Opens the default sound card, or notes that there is none (the
    /// message says so, for staff); the show goes on either way.
    pub fn new(volume: f32) -> (Audio, Option<String>) {
        let mut audio = Audio {
            volume,
            device: None,
            lost: Arc::new(AtomicBool::new(false)),
            next_try: Instant::now(),
            said_missing: false,
            current: None,
            fading: Vec::new(),
            asked: None,
            figures: AudioFigures::default(),
        };
        let said = audio.open();
        (audio, said)
    }

    fn open(&mut self) -> Option<String> {
        crate::alsa_log::to_log_on_this_thread();
        self.next_try = Instant::now() + RETRY;
        let lost = Arc::new(AtomicBool::new(false));
        let flag = lost.clone();
        let opened = DeviceSinkBuilder::from_default_device().and_then(|b| {
            b.with_error_callback(move |e| {
                tracing::debug!("sound card: {e}");
                flag.store(true, Ordering::Relaxed);
            })
            .open_stream()
        });
        match opened {
            Ok(mut device) => {
                device.log_on_drop(false);
                tracing::info!(
                    "sound: {} Hz, {} channels",
                    device.config().sample_rate(),
                    device.config().channel_count()
                );
                self.device = Some(device);
                self.lost = lost;
                // The clip under way was asked for while there was no
                // card: ask again, so its sound joins at the clip's time
                // (`follow` seeks) instead of waiting for the next clip.
                self.asked = None;
                let back = self.said_missing;
                self.said_missing = false;
                back.then(|| "the sound card is back: sound plays again".to_string())
            }
            Err(e) => {
                if self.said_missing {
                    return None;
                }
                self.said_missing = true;
                Some(format!(
                    "no sound card ({e}): the show plays silently (looking for one every {} s)",
                    RETRY.as_secs()
                ))
            }
        }
    }
}

/// The kiosk's sound card: rodio on ALSA's default device.
impl SoundCard for Audio {
    /// Looks after the card: notices one lost, looks for a missing one.
    /// Returns what staff should be told.
    fn poll(&mut self) -> Option<String> {
        if self.device.is_some() && self.lost.load(Ordering::Relaxed) {
            self.current = None;
            self.fading.clear();
            self.device = None;
            self.said_missing = true;
            self.next_try = Instant::now() + RETRY;
            return Some("the sound card went away: the show plays silently".into());
        }
        self.fading.retain(|p| !p.player.empty());
        if self.device.is_none() && Instant::now() >= self.next_try {
            return self.open();
        }
        None
    }

    fn set_volume(&mut self, volume: f32) {
        if volume != self.volume {
            self.volume = volume;
            if let Some(p) = &self.current {
                p.player.set_volume(volume);
            }
        }
    }

    fn figures(&self) -> AudioFigures {
        AudioFigures {
            device: self.has_device(),
            ..self.figures.clone()
        }
    }

    fn has_device(&self) -> bool {
        self.device.is_some()
    }

    /// Makes `key`'s sound the one playing, starting the clip's WAV (asked
    /// of `wav` only then) at `clip_ms` when the clip is a new one; `None`
    /// stops the sound. Returns an error message when the sound cannot be
    /// decoded (the clip then plays silently).
    fn follow<'w>(
        &mut self,
        key: Option<ClipKey>,
        wav: &mut dyn FnMut() -> Option<&'w [u8]>,
        clip_ms: f64,
    ) -> Option<String> {
        if key == self.asked {
            return None;
        }
        self.asked = key;
        if let Some(old) = self.current.take() {
            old.stop.store(true, Ordering::Relaxed);
            self.figures.fades += 1;
            self.fading.push(old);
        }
        let key = key?;
        let wav = wav()?;
        let decoder = match decode(wav) {
            Ok(d) => d,
            Err(e) => {
                self.figures.clips_silent += 1;
                return Some(e);
            }
        };
        let device = self.device.as_ref()?;
        let stop = Arc::new(AtomicBool::new(false));
        let player = Player::connect_new(device.mixer());
        player.set_volume(self.volume);
        player.append(Fade::new(
            decoder,
            stop.clone(),
            Duration::from_millis(FADE_MS),
        ));
        if clip_ms > 20.0 {
            // Joining a clip already under way (a card that came back).
            let _ = player.try_seek(Duration::from_secs_f64(clip_ms / 1000.0));
        }
        self.figures.clips_started += 1;
        self.current = Some(Playing { key, player, stop });
        None
    }

    /// Where the current clip's sound is, in milliseconds; `None` when
    /// nothing plays (no sound, no card, or its sound has ended).
    fn position_ms(&mut self, key: ClipKey) -> Option<f64> {
        let p = self.current.as_ref().filter(|p| p.key == key)?;
        if p.player.empty() {
            return None;
        }
        let ms = p.player.get_pos().as_secs_f64() * 1000.0;
        self.figures.furthest_ms = self.figures.furthest_ms.max(ms);
        Some(ms)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rodio::source::SineWave;

    #[test]
    fn a_wav_decodes_and_garbage_does_not() {
        // 10 ms of 16-bit mono at 8 kHz.
        let mut wav = Vec::new();
        let data: Vec<u8> = (0..80i16).flat_map(|i| (i * 300).to_le_bytes()).collect();
        wav.extend(b"RIFF");
        wav.extend((36 + data.len() as u32).to_le_bytes());
        wav.extend(b"WAVEfmt ");
        wav.extend(16u32.to_le_bytes());
        wav.extend(1u16.to_le_bytes());
        wav.extend(1u16.to_le_bytes());
        wav.extend(8000u32.to_le_bytes());
        wav.extend(16000u32.to_le_bytes());
        wav.extend(2u16.to_le_bytes());
        wav.extend(16u16.to_le_bytes());
        wav.extend(b"data");
        wav.extend((data.len() as u32).to_le_bytes());
        wav.extend(&data);
        let d = decode(&wav).unwrap();
        assert_eq!(d.sample_rate().get(), 8000);
        assert_eq!(d.count(), 80);
        let e = decode(b"RIFF\0\0\0\0WAVEnot a wav at all").err().unwrap();
        assert!(e.contains("plays silently"), "{e}");
    }

    #[test]
    fn a_fade_ramps_to_silence_without_a_step_and_ends() {
        let stop = Arc::new(AtomicBool::new(false));
        let sine = SineWave::new(440.0).amplify(0.8);
        let rate = sine.sample_rate().get() as f32;
        let mut fade = Fade::new(sine, stop.clone(), Duration::from_millis(FADE_MS));
        let before: Vec<f32> = fade.by_ref().take(4800).collect();
        let largest_step = |s: &[f32]| {
            s.windows(2)
                .map(|w| (w[1] - w[0]).abs())
                .fold(0.0, f32::max)
        };
        let natural = largest_step(&before);
        stop.store(true, Ordering::Relaxed);
        let mut after = vec![*before.last().unwrap()];
        after.extend(fade.by_ref());
        let len_ms = (after.len() - 1) as f32 / rate * 1000.0;
        assert!(
            (len_ms - FADE_MS as f32).abs() < 2.0,
            "ended after {len_ms} ms"
        );
        assert!(largest_step(&after) <= natural * 1.01, "a click");
        let tail = &after[after.len() - 48..];
        assert!(tail.iter().all(|s| s.abs() < 0.02), "{tail:?}");
        assert!(fade.next().is_none());
    }
}
