//! The clip's clock when a clip has sound: the sound card's position is
//! the master (lips must meet the voice), but it arrives in jumps of one
//! device period and runs at the card's own rate, so frames shown at its
//! raw value would be unevenly spaced. The clock reads the position where
//! it last jumped, carried forward on the display clock (between jumps the
//! reported value stands still while the sound goes on), follows the
//! display in whole intervals and slews towards that estimate by a small,
//! bounded amount per frame; a large gap (a clip start, a seek, a card
//! that stalled) is taken at once.

/// How much of the remaining gap a frame closes.
pub const GAIN: f64 = 0.05;
/// The most one frame may move the clock beyond its display interval, in
/// milliseconds: frames stay evenly spaced to within this.
pub const MAX_SLEW_MS: f64 = 0.5;
/// A gap at least this large is taken in one step.
pub const SNAP_MS: f64 = 200.0;

#[derive(Clone, Copy, Debug, Default)]
pub struct MediaClock {
    /// Audio position minus display clip time, as followed so far.
    offset_ms: f64,
    following: bool,
    /// The audio position last seen to change, and the display time then.
    anchor: Option<(f64, f64)>,
}

impl MediaClock {
    /// Starts over (a new clip): the next audio position is taken as is.
    pub fn reset(&mut self) {
        *self = MediaClock::default();
    }

    /// The clip's time for a frame whose display clip time is `display_ms`,
    /// given the position the sound reports (`None`: no sound, so the
    /// display clock rules).
    pub fn clip_ms(&mut self, display_ms: f64, audio_ms: Option<f64>) -> f64 {
        let Some(audio) = audio_ms else {
            self.reset();
            return display_ms;
        };
        let audio = match self.anchor {
            Some((seen, at)) if seen == audio => audio + (display_ms - at),
            _ => {
                self.anchor = Some((audio, display_ms));
                audio
            }
        };
        let gap = audio - (display_ms + self.offset_ms);
        if !self.following || gap.abs() >= SNAP_MS {
            self.offset_ms += gap;
            self.following = true;
        } else {
            self.offset_ms += (gap * GAIN).clamp(-MAX_SLEW_MS, MAX_SLEW_MS);
        }
        (display_ms + self.offset_ms).max(0.0)
    }
}

/// A sound card as the clock sees it: a sample clock of its own (off the
/// display's by `ppm` parts per million) whose position the mixer reports
/// in whole periods.
#[derive(Clone, Copy, Debug)]
pub struct SimulatedCard {
    pub sample_rate: f64,
    pub period_frames: u32,
    pub ppm: f64,
    /// Where the card starts within its first period (0..1).
    pub phase: f64,
}

impl SimulatedCard {
    /// The true position of the sound at display time `t_ms` since the
    /// clip started, in milliseconds.
    pub fn true_ms(&self, t_ms: f64) -> f64 {
        t_ms * (1.0 + self.ppm * 1e-6)
    }

    /// The position the mixer reports: the true one rounded down to the
    /// last period the card pulled.
    pub fn reported_ms(&self, t_ms: f64) -> f64 {
        let period_ms = self.period_frames as f64 / self.sample_rate * 1000.0;
        let periods = (self.true_ms(t_ms) / period_ms + self.phase).floor() - self.phase;
        (periods * period_ms).max(0.0)
    }
}

/// What following a card through a playlist of clips did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Drift {
    pub frames: u64,
    /// The largest gap between the clock and the true audio position,
    /// in milliseconds, after each clip's first `settle_ms`.
    pub max_ms: f64,
    pub rms_ms: f64,
    /// The largest gap in the first and in the last tenth of the run
    /// (growth shows as the second exceeding the first).
    pub first_tenth_max_ms: f64,
    pub last_tenth_max_ms: f64,
    /// The largest departure of a frame's step from the display interval.
    pub max_step_error_ms: f64,
}

/// Plays clips of `clip_ms` lengths one after another (with `pause_ms`
/// between them) at `fps` through `card`, as the show does, and measures
/// the clock against the true audio position.
pub fn simulate(
    card: SimulatedCard,
    fps: f64,
    clip_ms: &[f64],
    pause_ms: f64,
    total_ms: f64,
    settle_ms: f64,
) -> Drift {
    let interval = 1000.0 / fps;
    let mut clock = MediaClock::default();
    let mut drift = Drift::default();
    let mut sum_sq = 0.0;
    let mut counted = 0u64;
    let mut t = 0.0;
    let mut clip = 0usize;
    let mut start = 0.0;
    let mut last: Option<f64> = None;
    while t < total_ms && !clip_ms.is_empty() {
        let len = clip_ms[clip % clip_ms.len()];
        let into = t - start;
        if into >= len + pause_ms {
            clip += 1;
            start = t;
            clock.reset();
            last = None;
            continue;
        }
        let audio = (into < len).then(|| card.reported_ms(into));
        let shown = clock.clip_ms(into, audio);
        if let (Some(prev), true) = (last, audio.is_some()) {
            drift.max_step_error_ms = drift.max_step_error_ms.max((shown - prev - interval).abs());
        }
        last = audio.map(|_| shown);
        if audio.is_some() && into >= settle_ms {
            let gap = (shown - card.true_ms(into)).abs();
            drift.max_ms = drift.max_ms.max(gap);
            sum_sq += gap * gap;
            counted += 1;
            if t < total_ms * 0.1 {
                drift.first_tenth_max_ms = drift.first_tenth_max_ms.max(gap);
            }
            if t >= total_ms * 0.9 {
                drift.last_tenth_max_ms = drift.last_tenth_max_ms.max(gap);
            }
        }
        drift.frames += 1;
        t += interval;
    }
    drift.rms_ms = (sum_sq / counted.max(1) as f64).sqrt();
    drift
}

#[cfg(test)]
mod tests {
    use super::*;

    const CARD: SimulatedCard = SimulatedCard {
        sample_rate: 48_000.0,
        period_frames: 1024,
        ppm: 100.0,
        phase: 0.37,
    };

    #[test]
    fn no_sound_is_the_display_clock() {
        let mut c = MediaClock::default();
        assert_eq!(c.clip_ms(1234.0, None), 1234.0);
    }

    #[test]
    fn a_clip_start_takes_the_audio_position_at_once() {
        let mut c = MediaClock::default();
        assert_eq!(c.clip_ms(0.0, Some(40.0)), 40.0);
        // A seek later on is taken at once too.
        assert_eq!(c.clip_ms(16.7, Some(5000.0)), 5000.0);
    }

    #[test]
    fn steps_stay_even_while_the_card_jumps_by_periods() {
        let mut c = MediaClock::default();
        let interval = 1000.0 / 60.0;
        let mut prev = c.clip_ms(0.0, Some(CARD.reported_ms(0.0)));
        for i in 1..600 {
            let t = i as f64 * interval;
            let now = c.clip_ms(t, Some(CARD.reported_ms(t)));
            assert!(
                (now - prev - interval).abs() <= MAX_SLEW_MS + 1e-9,
                "frame {i}: step {} ms",
                now - prev
            );
            prev = now;
        }
    }

    #[test]
    fn ten_minutes_of_the_playlist_stay_within_a_frame_and_do_not_grow() {
        let clips = [4200.0, 3800.0, 5480.0, 6100.0, 2500.0];
        for ppm in [-300.0, 0.0, 100.0, 300.0] {
            let card = SimulatedCard { ppm, ..CARD };
            let d = simulate(card, 60.0, &clips, 1500.0, 600_000.0, 0.0);
            assert!(d.frames > 35_000, "{d:?}");
            assert!(d.max_ms < 1000.0 / 60.0, "ppm {ppm}: {d:?}");
            assert!(
                d.last_tenth_max_ms <= d.first_tenth_max_ms + 1.0,
                "ppm {ppm}: grows {d:?}"
            );
        }
    }

    #[test]
    fn long_clips_on_a_card_off_rate_follow_the_sound_not_the_display() {
        // The playlist above is short enough that the display clock alone
        // stays within a frame (6.1 s at 300 ppm: 1.8 ms). A two-minute
        // narration on a card 300 to 1,000 ppm off (cheap USB audio) is
        // not: the display alone would fall 36 to 120 ms behind.
        let frame = 1000.0 / 60.0;
        let clips = [120_000.0, 30_000.0];
        for ppm in [-1000.0, -300.0, 300.0, 1000.0] {
            let alone = clips[0] * f64::abs(ppm) * 1e-6;
            assert!(alone > 2.0 * frame, "ppm {ppm}: the case cannot fail");
            let card = SimulatedCard { ppm, ..CARD };
            let d = simulate(card, 60.0, &clips, 1500.0, 600_000.0, 0.0);
            assert!(
                d.max_ms < frame,
                "ppm {ppm}: {d:?} (the display alone: {alone:.0} ms)"
            );
            assert!(
                d.max_step_error_ms <= MAX_SLEW_MS + 1e-9,
                "ppm {ppm}: {d:?}"
            );
        }
    }

    #[test]
    fn a_card_far_off_rate_is_followed_not_lost() {
        // 5% fast: beyond what the slew can follow smoothly, so the clock
        // snaps now and then rather than drifting away without bound.
        let card = SimulatedCard {
            ppm: 50_000.0,
            ..CARD
        };
        let d = simulate(card, 60.0, &[600_000.0], 0.0, 600_000.0, 0.0);
        assert!(d.max_ms <= SNAP_MS + 25.0, "{d:?}");
    }
}
