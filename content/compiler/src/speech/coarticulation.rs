//! Coarticulation: Cohen and Massaro's dominance model. Each phoneme's
//! viseme pulls the mouth towards its pose with a dominance that is its
//! magnitude inside the phoneme's own time and falls off exponentially
//! outside it; the mouth at any moment is the dominance-weighted mean of
//! the poses. A closure (p, b, m) dominates its neighbours sixty to one,
//! so its lips close fully on time however short it is, while the
//! tongue's consonants (t, n, k) leave the lips to the vowels around
//! them, as speakers do.

use super::visemes::{Viseme, POSES};

/// A viseme over a stretch of the audio, in seconds.
#[derive(Clone, Copy, Debug)]
pub struct Segment {
    pub start: f64,
    pub end: f64,
    pub viseme: Viseme,
}

/// No viseme leads its sound by more.
const LONGEST_LEAD_S: f64 = 1.0 / 30.0;

/// Beyond this many of its fall-offs a segment's pull is under 1e-5 of
/// its own; no viseme falls off slower than this.
const REACH: f64 = 12.0;
const SLOWEST_FALLOFF_S: f64 = super::visemes::FALLOFF_S as f64;

/// The weight of every pose in [`POSES`] at each of `times` (seconds).
/// `segments` are in time order.
pub fn curves(segments: &[Segment], times: &[f64]) -> Vec<[f32; POSES.len()]> {
    let reach = REACH * SLOWEST_FALLOFF_S;
    let mut first = 0;
    times
        .iter()
        .map(|&t| {
            while first < segments.len() && segments[first].end + reach < t {
                first += 1;
            }
            let mut num = [0f64; POSES.len()];
            let mut den = 0f64;
            for s in segments[first..]
                .iter()
                .take_while(|s| s.start - LONGEST_LEAD_S - reach <= t)
            {
                let lead = s.viseme.lead_s as f64;
                let (start, end) = (s.start - lead, s.end - lead);
                let falloff = if t < start {
                    (start - t) / s.viseme.falloff_s as f64
                } else {
                    (t - end).max(0.0) / s.viseme.release_s as f64
                };
                let d = s.viseme.dominance as f64 * (-falloff).exp();
                den += d;
                if let Some(p) = s
                    .viseme
                    .pose
                    .and_then(|p| POSES.iter().position(|q| *q == p))
                {
                    num[p] += d;
                }
            }
            let mut w = [0f32; POSES.len()];
            if den > 0.0 {
                for (w, n) in w.iter_mut().zip(num) {
                    *w = (n / den) as f32;
                }
            }
            w
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::super::visemes::{AA, NL, PBM, SILENCE};
    use super::*;

    fn pose(name: &str) -> usize {
        POSES.iter().position(|p| *p == name).unwrap()
    }

    #[test]
    fn a_short_closure_between_open_vowels_closes_fully_on_time() {
        // "ama" with a 40 ms m.
        let s = [
            Segment {
                start: 0.0,
                end: 0.2,
                viseme: AA,
            },
            Segment {
                start: 0.2,
                end: 0.24,
                viseme: PBM,
            },
            Segment {
                start: 0.24,
                end: 0.44,
                viseme: AA,
            },
        ];
        let times: Vec<f64> = (0..45).map(|i| i as f64 * 0.01).collect();
        let w = curves(&s, &times);
        let (m, a) = (pose("b_m_p"), pose("aah"));
        assert!(w[20][m] > 0.97 && w[22][m] > 0.98, "{:?}", &w[18..26]);
        assert!(w[22][a] < 0.02);
        assert!(w[10][a] > 0.98 && w[10][m] < 0.02, "{:?}", w[10]);
        // Four frames before, the lips are still mostly open.
        assert!(w[13][m] < 0.35, "{:?}", w[13]);
    }

    #[test]
    fn a_tongue_consonant_leaves_the_lips_to_its_vowels() {
        let s = [
            Segment {
                start: 0.0,
                end: 0.2,
                viseme: AA,
            },
            Segment {
                start: 0.2,
                end: 0.26,
                viseme: NL,
            },
            Segment {
                start: 0.26,
                end: 0.46,
                viseme: AA,
            },
            Segment {
                start: 0.46,
                end: 0.7,
                viseme: SILENCE,
            },
        ];
        let w = curves(&s, &[0.23, 0.65]);
        assert!(w[0][pose("aah")] > 0.4, "{:?}", w[0]);
        assert!(
            w[1].iter().all(|&x| x < 0.01),
            "silence is the neutral face"
        );
    }
}
