//! Forced alignment: where a recording says what a synthesised reading of
//! its transcript says, by dynamic time warping of their MFCCs (the method
//! aeneas uses). The reference's phoneme times, known from espeak-ng, are
//! carried through the warping path into the recording.

use std::sync::Arc;

use rustfft::num_complex::Complex32;
use rustfft::{Fft, FftPlanner};

/// Seconds between feature frames.
pub const HOP_S: f64 = 0.01;
const WINDOW_S: f64 = 0.025;
const MEL_BANDS: usize = 26;
const CEPSTRA: usize = 13;
/// The warping path may stray this far from the diagonal (a share of the
/// longer recording, plus a second).
const BAND_SHARE: f64 = 0.25;

/// Cepstra and their deltas.
pub type Frame = [f32; 2 * CEPSTRA];
const VARIANCE_NORM: bool = true;

/// Mel-frequency cepstra of mono samples (any scale), every [`HOP_S`]:
/// 13 coefficients (the first is the log energy's) and their deltas, each normalised to
/// zero mean and unit variance over the utterance, so that loudness and
/// the channel do not count.
pub fn mfcc(samples: &[f32], rate: u32) -> Vec<Frame> {
    let rate_f = rate as f64;
    let window = (WINDOW_S * rate_f).round() as usize;
    let hop = (HOP_S * rate_f).round() as usize;
    let size = window.next_power_of_two();
    let fft: Arc<dyn Fft<f32>> = FftPlanner::new().plan_fft_forward(size);
    let hamming: Vec<f32> = (0..window)
        .map(|i| 0.54 - 0.46 * (2.0 * std::f32::consts::PI * i as f32 / (window - 1) as f32).cos())
        .collect();
    let mel = |f: f64| 2595.0 * (1.0 + f / 700.0).log10();
    let hz = |m: f64| 700.0 * (10f64.powf(m / 2595.0) - 1.0);
    let (lo, hi) = (mel(80.0), mel((rate_f / 2.0).min(7600.0)));
    let edges: Vec<f64> = (0..MEL_BANDS + 2)
        .map(|i| hz(lo + (hi - lo) * i as f64 / (MEL_BANDS + 1) as f64) * size as f64 / rate_f)
        .collect();
    let mut frames: Vec<[f32; CEPSTRA]> = Vec::new();
    let mut buf = vec![Complex32::new(0.0, 0.0); size];
    let mut start = 0;
    while start + window <= samples.len() {
        for (i, b) in buf.iter_mut().enumerate() {
            *b = if i < window {
                let s = samples[start + i];
                let prev = if start + i > 0 {
                    samples[start + i - 1]
                } else {
                    0.0
                };
                Complex32::new((s - 0.97 * prev) * hamming[i], 0.0)
            } else {
                Complex32::new(0.0, 0.0)
            };
        }
        fft.process(&mut buf);
        let power: Vec<f64> = buf[..size / 2 + 1]
            .iter()
            .map(|c| c.norm_sqr() as f64)
            .collect();
        let mut bands = [0f64; MEL_BANDS];
        for (m, band) in bands.iter_mut().enumerate() {
            let (a, c, b) = (edges[m], edges[m + 1], edges[m + 2]);
            for (k, p) in power.iter().enumerate() {
                let k = k as f64;
                let w = if k > a && k <= c {
                    (k - a) / (c - a)
                } else if k > c && k < b {
                    (b - k) / (b - c)
                } else {
                    0.0
                };
                *band += w * p;
            }
            *band = (*band + 1e-10).ln();
        }
        let mut f = [0f32; CEPSTRA];
        for (n, v) in f.iter_mut().enumerate() {
            *v = bands
                .iter()
                .enumerate()
                .map(|(m, b)| {
                    b * (std::f64::consts::PI * n as f64 * (m as f64 + 0.5) / MEL_BANDS as f64)
                        .cos()
                })
                .sum::<f64>() as f32;
        }
        frames.push(f);
        start += hop;
    }
    // Deltas over two frames either side: how the spectrum moves, which
    // tells speech from speech better than where it is.
    let n = frames.len();
    let mut out: Vec<Frame> = Vec::with_capacity(n);
    for t in 0..n {
        let c = |k: isize| frames[(t as isize + k).clamp(0, n as isize - 1) as usize];
        let mut f = [0f32; 2 * CEPSTRA];
        for i in 0..CEPSTRA {
            f[i] = frames[t][i];
            f[CEPSTRA + i] = (c(2)[i] - c(-2)[i] + 2.0 * (c(1)[i] - c(-1)[i])) / 10.0;
        }
        out.push(f);
    }
    normalise(&mut out);
    out
}

fn normalise(frames: &mut [Frame]) {
    if frames.is_empty() {
        return;
    }
    let n = frames.len() as f32;
    for c in 0..2 * CEPSTRA {
        let mean = frames.iter().map(|f| f[c]).sum::<f32>() / n;
        let var = frames.iter().map(|f| (f[c] - mean).powi(2)).sum::<f32>() / n;
        let sd = if VARIANCE_NORM {
            var.sqrt().max(1e-6)
        } else {
            1.0
        };
        for f in frames.iter_mut() {
            f[c] = (f[c] - mean) / sd;
        }
    }
}

fn distance(a: &Frame, b: &Frame) -> f32 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).powi(2))
        .sum::<f32>()
        .sqrt()
}

/// A warping of a reference onto a recording.
#[derive(Clone, Debug)]
pub struct Alignment {
    /// For each reference frame, the recording frame it falls on (the
    /// mean of those the path pairs it with).
    pub onto: Vec<f64>,
    /// The path's mean frame distance as a share of the mean distance of
    /// unrelated frames of the two: near 1, the two do not say the same.
    pub cost_share: f64,
    /// The same share over each second of the reference (every half
    /// second), worst first: a line the recording does not say shows here.
    pub worst_second: f64,
}

impl Alignment {
    /// A reference time (seconds) in the recording.
    pub fn time(&self, reference_s: f64) -> f64 {
        if self.onto.is_empty() {
            return reference_s;
        }
        let x = (reference_s / HOP_S).max(0.0);
        let i = (x.floor() as usize).min(self.onto.len() - 1);
        let j = (i + 1).min(self.onto.len() - 1);
        let u = (x - i as f64).clamp(0.0, 1.0);
        (self.onto[i] + (self.onto[j] - self.onto[i]) * u) * HOP_S
    }
}

/// Warps `reference` onto `recording` (both from [`mfcc`]).
pub fn align(reference: &[Frame], recording: &[Frame]) -> Alignment {
    let (n, m) = (reference.len(), recording.len());
    if n == 0 || m == 0 {
        return Alignment {
            onto: vec![0.0; n],
            cost_share: 1.0,
            worst_second: 1.0,
        };
    }
    let band = ((n.max(m) as f64 * BAND_SHARE) as usize + 100).max(n.abs_diff(m) + 10);
    let diagonal = |i: usize| (i as f64 * (m - 1) as f64 / (n - 1).max(1) as f64) as usize;
    let lo = |i: usize| diagonal(i).saturating_sub(band);
    let hi = |i: usize| (diagonal(i) + band).min(m - 1);
    // Accumulated cost, row by row within the band; steps (1,0), (0,1)
    // and (1,1), the diagonal weighted as two so that no path is cheap
    // for being short.
    let width = 2 * band + 1;
    let mut acc = vec![f32::INFINITY; n * width];
    let mut from = vec![0u8; n * width];
    let at = |acc: &[f32], i: usize, j: usize| -> f32 {
        if j < lo(i) || j > hi(i) {
            f32::INFINITY
        } else {
            acc[i * width + (j + band - diagonal(i))]
        }
    };
    for (i, r) in reference.iter().enumerate() {
        for (j, h) in recording.iter().enumerate().take(hi(i) + 1).skip(lo(i)) {
            let d = distance(r, h);
            let k = i * width + (j + band - diagonal(i));
            if i == 0 && j == 0 {
                acc[k] = d;
                continue;
            }
            let mut best = (f32::INFINITY, 0u8);
            if i > 0 && j > 0 {
                best = (at(&acc, i - 1, j - 1) + 2.0 * d, 0);
            }
            if i > 0 {
                let c = at(&acc, i - 1, j) + d;
                if c < best.0 {
                    best = (c, 1);
                }
            }
            if j > 0 {
                let c = at(&acc, i, j - 1) + d;
                if c < best.0 {
                    best = (c, 2);
                }
            }
            acc[k] = best.0;
            from[k] = best.1;
        }
    }
    // Back from the ends.
    let (mut i, mut j) = (n - 1, m - 1);
    let mut sums = vec![(0f64, 0usize); n];
    let mut frame_cost = vec![(0f64, 0usize); n];
    let (mut cost, mut steps) = (0f64, 0usize);
    loop {
        sums[i].0 += j as f64;
        sums[i].1 += 1;
        let d = distance(&reference[i], &recording[j]) as f64;
        cost += d;
        steps += 1;
        frame_cost[i].0 += d;
        frame_cost[i].1 += 1;
        if i == 0 && j == 0 {
            break;
        }
        let k = i * width + (j + band - diagonal(i));
        match (from[k], i, j) {
            (_, 0, _) => j -= 1,
            (_, _, 0) => i -= 1,
            (0, _, _) => {
                i -= 1;
                j -= 1;
            }
            (1, _, _) => i -= 1,
            _ => j -= 1,
        }
    }
    let onto = sums.iter().map(|(s, c)| s / (*c).max(1) as f64).collect();
    // Unrelated frames: each reference frame against recording frames
    // spread evenly, none near its own place.
    let chance: Vec<f64> = reference
        .iter()
        .enumerate()
        .map(|(i, r)| {
            (0..8)
                .map(|k| distance(r, &recording[(diagonal(i) + m / 3 + k * m / 8) % m]) as f64)
                .sum::<f64>()
                / 8.0
        })
        .collect();
    let per_frame: Vec<f64> = frame_cost
        .iter()
        .map(|(c, k)| c / (*k).max(1) as f64)
        .collect();
    let window = (1.0 / HOP_S) as usize;
    let worst_second = (0..n.saturating_sub(window / 2).max(1))
        .step_by(window / 2)
        .map(|start| {
            let end = (start + window).min(n);
            per_frame[start..end].iter().sum::<f64>()
                / chance[start..end].iter().sum::<f64>().max(1e-9)
        })
        .fold(0.0f64, f64::max);
    Alignment {
        onto,
        cost_share: (cost / steps as f64) / (chance.iter().sum::<f64>() / n as f64).max(1e-9),
        worst_second,
    }
}

pub fn fit(reading: &[Frame], heard: &[Frame]) -> (Alignment, f64) {
    let a = align(reading, heard);
    let mut reversed = reading.to_vec();
    reversed.reverse();
    let null = align(&reversed, heard).cost_share.max(1e-9);
    let share = a.cost_share;
    (a, share / null)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A sweep from 200 to 2000 Hz over `len_s` after `lead_s` of faint
    /// noise: every moment of it has a frequency of its own.
    fn sweep(rate: u32, lead_s: f64, len_s: f64) -> Vec<f32> {
        let mut seed = 1u32;
        let mut noise = move || {
            seed = seed.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            (seed >> 8) as f32 / (1u32 << 24) as f32 - 0.5
        };
        let n = ((lead_s + len_s) * rate as f64) as usize;
        let mut phase = 0.0f64;
        (0..n)
            .map(|i| {
                let t = i as f64 / rate as f64 - lead_s;
                let s = if t < 0.0 {
                    0.0
                } else {
                    let f = 200.0 + 1800.0 * t / len_s;
                    phase += 2.0 * std::f64::consts::PI * f / rate as f64;
                    0.3 * phase.sin()
                };
                s as f32 + 0.001 * noise()
            })
            .collect()
    }

    #[test]
    fn a_moment_is_found_where_the_recording_has_it() {
        let reference = mfcc(&sweep(16000, 0.1, 1.0), 16000);
        // The same sweep later, slower and at another sample rate.
        let recording = mfcc(&sweep(22050, 0.3, 1.4), 22050);
        let a = align(&reference, &recording);
        for (r, want) in [
            (0.35, 0.3 + 0.25 * 1.4),
            (0.6, 0.3 + 0.5 * 1.4),
            (0.95, 0.3 + 0.85 * 1.4),
        ] {
            let t = a.time(r);
            assert!(
                (t - want).abs() < 0.03,
                "{r} s maps to {t:.3} s, not {want:.3}"
            );
        }
        assert!(a.cost_share < 0.5, "{}", a.cost_share);
    }
}
