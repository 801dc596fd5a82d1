//! Speech figures (#26): forced alignment of recordings to their
//! transcripts. Each "recording" is the transcript spoken by espeak-ng in
//! another voice, rate and pitch, with noise at a given SNR and a little
//! reverberation; its true phoneme times are espeak-ng's own for it. The
//! reference is the transcript in the compiler's voice, aligned onto the
//! recording. Prints the boundary errors (median, 95th percentile), the
//! alignment's cost share, and the same for the wrong transcript (another
//! line) and a transcript with a line more than the recording says,
//! which must be refused.
//!
//! `cargo run --release -p lianpu-content --example speech_bench`
//!
//! `... --example speech_bench -- --write-recording OUT.wav LINE` writes one
//! such recording (cmn-latn-pinyin+m3, 140 wpm, pitch 35, 20 dB, echoes):
//! the demo's "recorded" narration was made so.

use lianpu_content::speech::{self, align, espeak, visemes};

const LINES: [&str; 4] = [
    "我乃开封府包拯，铁面无私，为民申冤",
    "明镜高悬，秉公执法，不畏权贵",
    "宁教我负天下人，休教天下人负我",
    "俺老孙来也，看我火眼金睛",
];

fn phonemes(s: &espeak::Spoken) -> Vec<(f64, String)> {
    s.marks
        .iter()
        .filter_map(|(at, m)| match m {
            espeak::Mark::Phoneme(p) if visemes::of_phoneme(p) != Some(vec![visemes::SILENCE]) => {
                Some((*at as f64 / s.sample_rate as f64, p.clone()))
            }
            _ => None,
        })
        .collect()
}

/// The recording: noise at `snr_db` (none when infinite) and two echoes.
fn degrade(s: &espeak::Spoken, snr_db: f64, seed: u32) -> Vec<f32> {
    let x: Vec<f32> = s.samples.iter().map(|&v| v as f32 / 32768.0).collect();
    let rate = s.sample_rate as usize;
    let (d1, d2) = (rate * 37 / 1000, rate * 83 / 1000);
    let mut y: Vec<f32> = (0..x.len())
        .map(|i| {
            x[i] + if i >= d1 { 0.35 * x[i - d1] } else { 0.0 }
                + if i >= d2 { 0.15 * x[i - d2] } else { 0.0 }
        })
        .collect();
    if snr_db.is_finite() {
        let power = y.iter().map(|v| v * v).sum::<f32>() / y.len() as f32;
        let sd = (power / 10f32.powf(snr_db as f32 / 10.0)).sqrt();
        let mut state = seed;
        let mut gauss = move || {
            let mut u = || {
                state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                ((state >> 8) as f32 + 0.5) / (1u32 << 24) as f32
            };
            let (a, b) = (u(), u());
            (-2.0 * a.ln()).sqrt() * (2.0 * std::f32::consts::PI * b).cos()
        };
        for v in y.iter_mut() {
            *v += sd * gauss();
        }
    }
    y
}

fn quantile(v: &mut [f64], q: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if let [flag, out, line] = args.as_slice() {
        anyhow::ensure!(
            flag == "--write-recording",
            "usage: speech_bench [--write-recording OUT.wav LINE]"
        );
        let heard = espeak::speak(line, "cmn-latn-pinyin+m3", 140, 35)?;
        let spec = hound::WavSpec {
            channels: 1,
            sample_rate: heard.sample_rate,
            bits_per_sample: 16,
            sample_format: hound::SampleFormat::Int,
        };
        let mut w = hound::WavWriter::create(out, spec)?;
        for v in degrade(&heard, 20.0, 1) {
            w.write_sample((v * 32768.0).round().clamp(-32768.0, 32767.0) as i16)?;
        }
        w.finalize()?;
        return Ok(());
    }
    let started = std::time::Instant::now();
    let voices = [
        ("cmn-latn-pinyin+m3", 140, 35),
        ("cmn-latn-pinyin+f2", 200, 70),
    ];
    println!("| recording | SNR | boundaries | median ms | p95 ms | fit | worst second | another line: fit | a line more: fit, worst second |");
    println!("|---|---|---|---|---|---|---|---|---|");
    let mut refused = (0, 0, 0, 0);
    for (voice, rate, pitch) in voices {
        for snr in [f64::INFINITY, 20.0, 10.0] {
            let mut errors = Vec::new();
            let (mut right, mut wrong, mut missing) = (Vec::new(), Vec::new(), Vec::new());
            for (k, line) in LINES.iter().enumerate() {
                let reference = espeak::speak(line, "cmn-latn-pinyin", 175, 50)?;
                let heard = espeak::speak(line, voice, rate, pitch)?;
                let recording = degrade(&heard, snr, k as u32 + 7);
                let ref_f: Vec<f32> = reference
                    .samples
                    .iter()
                    .map(|&v| v as f32 / 32768.0)
                    .collect();
                let rec_mfcc = align::mfcc(&recording, heard.sample_rate);
                let (a, fit) = align::fit(&align::mfcc(&ref_f, reference.sample_rate), &rec_mfcc);
                right.push((fit, a.worst_second));
                let (ours, truth) = (phonemes(&reference), phonemes(&heard));
                if ours.len() == truth.len() {
                    for ((t, _), (want, _)) in ours.iter().zip(&truth) {
                        errors.push((a.time(*t) - want).abs() * 1000.0);
                    }
                }
                // Another line's transcript against this recording.
                let other = LINES[(k + 1) % LINES.len()];
                let o = espeak::speak(other, "cmn-latn-pinyin", 175, 50)?;
                let o_f: Vec<f32> = o.samples.iter().map(|&v| v as f32 / 32768.0).collect();
                let (oa, of) = align::fit(&align::mfcc(&o_f, o.sample_rate), &rec_mfcc);
                wrong.push((of, oa.worst_second));
                // This line and the next, against a recording of this
                // one only: a line the recording does not say.
                let both = espeak::speak(&format!("{line}，{other}"), "cmn-latn-pinyin", 175, 50)?;
                let b_f: Vec<f32> = both.samples.iter().map(|&v| v as f32 / 32768.0).collect();
                let (mb, mf) = align::fit(&align::mfcc(&b_f, both.sample_rate), &rec_mfcc);
                missing.push((mf, mb.worst_second));
            }
            let n = errors.len();
            let lo = |v: &[(f64, f64)], k: usize| {
                v.iter()
                    .map(|p| if k == 0 { p.0 } else { p.1 })
                    .fold(f64::INFINITY, f64::min)
            };
            let hi = |v: &[(f64, f64)], k: usize| {
                v.iter()
                    .map(|p| if k == 0 { p.0 } else { p.1 })
                    .fold(0.0, f64::max)
            };
            println!(
                "| {voice} at {rate} wpm, pitch {pitch} | {} | {n} | {:.0} | {:.0} | {:.2}-{:.2} | {:.2}-{:.2} | {:.2}-{:.2} | {:.2}-{:.2}, {:.2}-{:.2} |",
                if snr.is_finite() { format!("{snr} dB") } else { "clean".into() },
                quantile(&mut errors, 0.5),
                quantile(&mut errors, 0.95),
                lo(&right, 0),
                hi(&right, 0),
                lo(&right, 1),
                hi(&right, 1),
                lo(&wrong, 0),
                hi(&wrong, 0),
                lo(&missing, 0),
                hi(&missing, 0),
                lo(&missing, 1),
                hi(&missing, 1),
            );
            let no = |v: &[(f64, f64)]| v.iter().filter(|(f, w)| !speech::fits(*f, *w)).count();
            refused.0 += no(&right);
            refused.1 += no(&wrong);
            refused.2 += no(&missing);
            refused.3 += right.len();
        }
    }
    println!(
        "refused (fit over {} or a second over {}): {} of {} right transcripts, {} of {} another line's, {} of {} with a line more; {:.1} s",
        speech::MAX_FIT,
        speech::MAX_WORST_SECOND,
        refused.0,
        refused.3,
        refused.1,
        refused.3,
        refused.2,
        refused.3,
        started.elapsed().as_secs_f64()
    );
    Ok(())
}
