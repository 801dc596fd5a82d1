//! Speech: a clip written as lines, spoken by espeak-ng, its mouth moved
//! by the visemes of the phonemes espeak-ng says it spoke, where it spoke
//! them, and its captions shown line by line as each is spoken.
//!
//! A speech clip's track holds only the viseme poses of the character's
//! pose library ([`visemes::POSES`]); the audio is made at build time,
//! 16-bit mono at espeak-ng's rate, and goes into the pack as any clip's
//! WAV does.

pub mod align;
pub mod coarticulation;
pub mod espeak;
pub mod visemes;

use std::path::PathBuf;

use lianpu_format::track::Track;
use serde::Serialize;

use crate::error::{Result, SourceError};
use crate::sources::{ClipSrc, SpeechSrc, Text};
use coarticulation::Segment;
use visemes::POSES;

/// The track's sampling before simplification: 10 ms.
const STEP_S: f64 = 0.01;
/// Largest weight error the simplified track may have.
const TOLERANCE: f32 = 0.02;
/// Largest head-angle error, degrees (as takes).
const HEAD_TOLERANCE_DEG: f32 = 0.5;
/// The rate the report's timings are counted at (the kiosk's).
const REPORT_FPS: f64 = 60.0;

/// Which line of a speech clip a voice speaks.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum Language {
    Mandarin,
    English,
}

/// A speech block's settings, checked.
#[derive(Clone, Debug)]
pub struct Speech {
    pub language: Language,
    /// espeak-ng's voice name.
    pub espeak_voice: String,
    pub rate: u32,
    pub pitch: u32,
    pub pause_s: f64,
    /// (Chinese, English) of each line.
    pub lines: Vec<(String, String)>,
    /// The recording the lines are aligned to, and where its key is.
    pub recording: Option<(PathBuf, usize)>,
    /// Where the block starts in its file, for errors found later.
    pub at: usize,
}

/// What a speech clip's build measured.
#[derive(Serialize, Clone, Debug, Default)]
pub struct SpeechReport {
    pub clip: String,
    pub voice: String,
    pub espeak: String,
    pub seconds: f64,
    pub phonemes: usize,
    pub keys: usize,
    /// espeak-ng mnemonics the viseme table does not know (drawn as t/d).
    pub unknown_phonemes: Vec<String>,
    /// From each phoneme's start to the first frame at 60 fps where its
    /// viseme's pose reaches 90% of its peak in the phoneme: median and
    /// worst, in frames (negative: early; vowels lead their sound by a
    /// frame, [`visemes::Viseme::lead_s`]). A phoneme drawn with the pose before
    /// it is not counted.
    pub arrival_median_frames: f64,
    pub arrival_worst_frames: f64,
    /// p, b and m phonemes, and those whose frames reach the closed pose
    /// (its weight at least 0.95) within a frame of their start.
    pub closures: usize,
    pub closures_reached: usize,
    /// Of those, the ones whose lips come within [`CLOSED_MM`] of each
    /// other within a frame of their start (the height of the rig's upper
    /// inner lip middle over the lower, landmarks 62 and 66 of the 68),
    /// where the rig has landmarks.
    pub closures_shut: Option<usize>,
    /// The lip gap of the neutral face and of the closed pose alone, mm.
    pub lip_gap_neutral_mm: Option<f32>,
    pub lip_gap_closed_mm: Option<f32>,
    /// Each line's start and end in the audio, seconds.
    pub lines: Vec<(f64, f64)>,
    /// Wall time of the synthesis and track, seconds.
    pub compile_seconds: f64,
    /// For a recording: how well the lines fit it, the path's cost
    /// against the reading's own reversed (1: no better than chance;
    /// refused over [`MAX_FIT`]).
    pub recording_fit: Option<f64>,
}

/// A recording whose transcript aligns no better than this (its path's
/// cost over that of the transcript's reading reversed) is refused: on
/// the bench's recordings right transcripts gave at most 0.88 and another
/// line's at least 0.91 (`cargo run --release -p lianpu-content --example
/// speech_bench`).
pub const MAX_FIT: f64 = 0.9;
/// Nor may any second of the reading align worse than this against
/// unrelated frames (the path's cost over theirs): a transcript with a
/// line the recording does not say gave at least 0.78 there on the bench,
/// right ones at most 0.74.
pub const MAX_WORST_SECOND: f64 = 0.76;

/// Whether an alignment fits well enough to use.
pub fn fits(fit: f64, worst_second: f64) -> bool {
    fit <= MAX_FIT && worst_second <= MAX_WORST_SECOND
}

/// A speech clip, compiled.
pub struct SpokenClip {
    pub track: Track,
    pub audio: (PathBuf, Vec<u8>, u32),
    pub report: SpeechReport,
    /// The phonemes spoken: (start s, end s, espeak-ng mnemonic).
    pub phonemes: Vec<(f64, f64, String)>,
    /// The words espeak-ng spoke (a syllable each in Mandarin): start and
    /// end, seconds, and the first character's index in its line's spoken
    /// text.
    pub words: Vec<(f64, f64, usize)>,
    /// The captions as they change: from when (seconds), Chinese, English.
    pub captions: Vec<(f64, String, String)>,
}

/// The speech block of a clip, checked (none where the clip has none).
pub fn check(script: &Text, clip: &ClipSrc) -> Result<Option<Speech>> {
    let Some(s) = &clip.speech else {
        return Ok(None);
    };
    let at = s.span();
    let src: &SpeechSrc = s.get_ref();
    if clip.take.is_some() || clip.audio.is_some() {
        return script.err(
            at,
            "speech",
            "a speech clip makes its own audio and mouth: it has no take or audio \
             (a recording of its lines is its speech block's `recording`)",
        );
    }
    if let Some((i, a)) = clip
        .actions
        .iter()
        .enumerate()
        .find(|(_, a)| a.get_ref().caption.is_some())
    {
        return script.err(
            a.span(),
            format!("action {}, key caption", i + 1),
            "a speech clip's captions are its lines; its actions move the face only",
        );
    }
    let voice = src.voice.get_ref().trim();
    let (base, variant) = match voice.split_once('+') {
        Some((b, v)) => (b, Some(v)),
        None => (voice, None),
    };
    // Debian's espeak-ng 1.51 `cmn` reads Chinese characters as the
    // English spelling of their pinyin; `cmn-latn-pinyin` speaks them.
    let (language, espeak_base) = match base {
        "cmn" | "zh" | "cmn-latn-pinyin" => (Language::Mandarin, "cmn-latn-pinyin"),
        "en" | "en-gb" | "en-us" => (Language::English, base),
        other => {
            return script.err(
                src.voice.span(),
                "speech, key voice",
                format!(
                    "unknown voice {other:?}: speech speaks Mandarin (cmn) or English (en, en-gb, en-us), \
                     with an espeak-ng variant after a + (cmn+m3)"
                ),
            )
        }
    };
    let espeak_voice = match variant {
        Some(v) if !v.is_empty() && v.chars().all(|c| c.is_ascii_alphanumeric()) => {
            format!("{espeak_base}+{v}")
        }
        Some(v) => {
            return script.err(
                src.voice.span(),
                "speech, key voice",
                format!("{v:?} is not an espeak-ng variant (letters and digits: m3, f2)"),
            )
        }
        None => espeak_base.to_owned(),
    };
    let int = |v: &Option<toml::Spanned<i64>>, key: &str, lo: i64, hi: i64, default: i64| match v {
        None => Ok(default as u32),
        Some(x) if (lo..=hi).contains(x.get_ref()) => Ok(*x.get_ref() as u32),
        Some(x) => script.err(
            x.span(),
            format!("speech, key {key}"),
            format!("{} is not between {lo} and {hi}", x.get_ref()),
        ),
    };
    let rate = int(&src.rate, "rate", 80, 450, 175)?;
    let pitch = int(&src.pitch, "pitch", 0, 99, 50)?;
    let pause_s = match &src.pause {
        None => 0.25,
        Some(p) if p.get_ref().is_finite() && (0.0..=5.0).contains(p.get_ref()) => *p.get_ref(),
        Some(p) => {
            return script.err(
                p.span(),
                "speech, key pause",
                format!("{} s is not between 0 and 5 seconds", p.get_ref()),
            )
        }
    };
    if src.lines.is_empty() {
        return script.err(
            at,
            "speech",
            "a speech clip needs at least one [[speech.line]]",
        );
    }
    let mut lines = Vec::new();
    for (i, l) in src.lines.iter().enumerate() {
        let (zh, en) = (l.get_ref().zh.trim(), l.get_ref().en.trim());
        let spoken = match language {
            Language::Mandarin => zh,
            Language::English => en,
        };
        if spoken.chars().all(|c| !c.is_alphanumeric()) {
            return script.err(
                l.span(),
                format!("speech, line {}", i + 1),
                format!(
                    "the line has no words to speak in its {} text",
                    match language {
                        Language::Mandarin => "zh",
                        Language::English => "en",
                    }
                ),
            );
        }
        if zh.is_empty() || en.is_empty() {
            return script.err(
                l.span(),
                format!("speech, line {}", i + 1),
                "each line needs both zh and en, for the captions",
            );
        }
        lines.push((zh.to_owned(), en.to_owned()));
    }
    Ok(Some(Speech {
        language,
        espeak_voice,
        rate,
        pitch,
        pause_s,
        lines,
        recording: src
            .recording
            .as_ref()
            .map(|r| (script.resolve(r.get_ref()), r.span().start)),
        at: at.start,
    }))
}

/// Whether a rig shape is speech's: the mouth's, the jaw's, the lips' and
/// the tongue's (ARKit's names, which the compiler's rigs follow).
pub fn speaks_with(shape: &str) -> bool {
    let s = shape.to_ascii_lowercase();
    ["mouth", "jaw", "lip", "tongue"]
        .iter()
        .any(|p| s.starts_with(p))
}

/// The name of the upper face of the library's pose `index`, `pose`:
/// `anger_upper`, or `upper7` where that is longer than a pose name may be.
pub fn upper_name(pose: &str, index: usize) -> String {
    let n = format!("{pose}_upper");
    if n.len() < lianpu_format::poses::NAME_LEN {
        n
    } else {
        format!("upper{index}")
    }
}

/// What a speech clip's keys play of the library's pose `index` where it
/// moves the mouth: its other shapes, as a pose of their own, its upper
/// face ([`upper_name`]). `None` where the pose moves no mouth (it plays
/// as it is) or only the mouth (it does not play).
pub fn above_mouth(pose: &crate::fap::PoseDef, index: usize) -> Option<crate::fap::PoseDef> {
    let (mouth, rest): (Vec<_>, Vec<_>) = pose.shapes.iter().partition(|(s, _)| speaks_with(s));
    if mouth.is_empty() || rest.is_empty() {
        return None;
    }
    Some(crate::fap::PoseDef {
        name: upper_name(&pose.name, index),
        category: pose.category,
        shapes: rest.into_iter().cloned().collect(),
        eyes: pose.eyes,
    })
}

/// A speech clip's keys at a moment: weights (poses as they play) and the
/// head's rotation.
type Moment = (Vec<(u16, f32)>, [f32; 3]);

/// A speech clip's own keys (brows, blinks, head), with each pose that
/// moves the mouth played by its part above the mouth.
pub struct Expression {
    track: Track,
    /// For each pose of the library: the pose its keys play (None: not at
    /// all, as it moves only the mouth).
    plays: Vec<Option<u16>>,
}

impl Expression {
    pub fn of(track: Track, poses: &[crate::fap::PoseDef]) -> Expression {
        let plays = poses
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let above = upper_name(&p.name, i);
                if let Some(i) = poses.iter().position(|q| q.name == above) {
                    Some(i as u16)
                } else if p.shapes.iter().all(|(s, _)| speaks_with(s)) && !p.shapes.is_empty() {
                    None
                } else {
                    poses
                        .iter()
                        .position(|q| q.name == p.name)
                        .map(|i| i as u16)
                }
            })
            .collect();
        Expression { track, plays }
    }

    /// Its weights (poses as they play) and head rotation at `t` seconds.
    fn at(&self, t: f64) -> Moment {
        let s = lianpu_model::clip::sample(&self.track, t * 1000.0).state;
        let plays: Vec<(u16, f32)> = s
            .weights
            .iter()
            .filter_map(|&(p, v)| Some((self.plays.get(p as usize).copied().flatten()?, v)))
            .collect();
        // lerp with nothing sums each pose's weights, as blend does.
        (lianpu_model::blend::lerp(&plays, &[], 0.0), s.rotation)
    }

    fn seconds(&self) -> f64 {
        self.track.duration_ms() as f64 / 1000.0
    }
}

/// Pose indices of the visemes' poses in the character's library.
pub fn viseme_poses(
    script: &Text,
    speech: &Speech,
    pose_names: &[String],
) -> Result<[u16; POSES.len()]> {
    let mut out = [0u16; POSES.len()];
    for (o, name) in out.iter_mut().zip(POSES) {
        *o = pose_names.iter().position(|p| p == name).ok_or_else(|| {
            SourceError::at(
                &script.path,
                &script.text,
                speech.at,
                "speech",
                format!(
                    "the character's pose library has no pose {name:?}: speech draws its \
                         visemes with the poses {}",
                    POSES.join(", ")
                ),
            )
        })? as u16;
    }
    Ok(out)
}

/// The gap between the lips, mm, of a pose state (weights by pose index).
pub type LipGap<'a> = dyn Fn(&[(u16, f32)]) -> f32 + 'a;

/// What a speech clip needs of the character's pose library.
pub struct Library<'a> {
    /// Each viseme pose's index ([`viseme_poses`]).
    pub visemes: [u16; POSES.len()],
    /// How many poses the library has.
    pub count: u32,
    /// The gap between the lips, mm, in a pose state (weights by pose
    /// index), where the rig says where its lips are.
    pub lip_gap_mm: Option<&'a LipGap<'a>>,
}

/// The lips' closure a closure reaches: under this gap, mm.
pub const CLOSED_MM: f32 = 1.0;

/// The lines as espeak-ng read them, end to end with their pauses; every
/// position is a sample of `samples`.
struct Reading {
    samples: Vec<i16>,
    rate: u32,
    /// Where each phoneme starts (pauses as `_`).
    phonemes: Vec<(usize, String)>,
    /// (start, end, first character's index in its line's spoken text).
    words: Vec<(usize, usize, usize)>,
    /// Caption changes: (start, Chinese, English).
    captions: Vec<(usize, String, String)>,
    /// Each line's first sound and end.
    lines: Vec<(usize, usize)>,
    version: String,
}

/// Reads the lines with espeak-ng.
fn read(speech: &Speech) -> std::result::Result<Reading, String> {
    let mut version = String::new();
    let mut samples: Vec<i16> = Vec::new();
    let mut rate = 0;
    let mut phonemes: Vec<(usize, String)> = Vec::new();
    let mut line_spans = Vec::new();
    let mut words: Vec<(usize, usize, usize)> = Vec::new();
    let mut caption_starts: Vec<(usize, String, String)> = Vec::new();
    for (zh, en) in &speech.lines {
        let text = match speech.language {
            Language::Mandarin => zh,
            Language::English => en,
        };
        let spoken = espeak::speak(text, &speech.espeak_voice, speech.rate, speech.pitch)
            .map_err(|e| format!("line {text:?}: {e}"))?;
        version.clone_from(&spoken.version);
        rate = spoken.sample_rate;
        let offset = samples.len();
        let first_sound = spoken
            .marks
            .iter()
            .find_map(|(at, m)| match m {
                espeak::Mark::Phoneme(p)
                    if visemes::of_phoneme(p) != Some(vec![visemes::SILENCE]) =>
                {
                    Some(*at)
                }
                _ => None,
            })
            .unwrap_or(0);
        let line_words = words.len();
        // Before its first sound a line is silent.
        phonemes.push((offset, "_".into()));
        for (at, m) in &spoken.marks {
            let at = offset + (*at).min(spoken.samples.len());
            match m {
                espeak::Mark::Phoneme(p) => phonemes.push((at, p.clone())),
                espeak::Mark::Word { char_index, .. } => {
                    if let Some(last) = words[line_words..].last_mut() {
                        last.1 = at;
                    }
                    words.push((at, at, *char_index));
                }
            }
        }
        // A line's last word ends where its last sound does.
        if let Some(last) = words[line_words..].last_mut() {
            last.1 = phonemes
                .iter()
                .rev()
                .find(|(_, p)| visemes::of_phoneme(p) != Some(vec![visemes::SILENCE]))
                .and_then(|(at, _)| phonemes.iter().find(|(b, _)| b > at).map(|(b, _)| *b))
                .unwrap_or(offset + spoken.samples.len())
                .max(last.0);
        }
        // The line's captions: its phrases, each from its first word.
        for (k, (zh_part, en_part, from_char)) in
            phrases(zh, en, speech.language).into_iter().enumerate()
        {
            let at = if k == 0 {
                offset + first_sound
            } else {
                words[line_words..]
                    .iter()
                    .find(|w| w.2 >= from_char)
                    .map_or(offset + first_sound, |w| w.0)
            };
            caption_starts.push((at, zh_part, en_part));
        }
        samples.extend_from_slice(&spoken.samples);
        line_spans.push((offset + first_sound, samples.len()));
        let gap = (speech.pause_s * rate as f64).round() as usize;
        phonemes.push((samples.len(), "_".into()));
        samples.resize(samples.len() + gap, 0);
    }
    if samples.is_empty() || rate == 0 {
        return Err("espeak-ng spoke nothing".into());
    }
    Ok(Reading {
        samples,
        rate,
        phonemes,
        words,
        captions: caption_starts,
        lines: line_spans,
        version,
    })
}

impl Reading {
    /// Moves every time to where `heard` (at `heard_rate`) says it, and
    /// makes `heard` the sound: the alignment's fit, or why the lines do
    /// not fit it.
    fn onto(&mut self, path: &std::path::Path) -> std::result::Result<f64, String> {
        let (heard, heard_rate) = read_mono(path)?;
        let reading: Vec<f32> = self.samples.iter().map(|&x| x as f32 / 32768.0).collect();
        let heard_f = align::mfcc(&heard, heard_rate);
        let (a, fit) = align::fit(&align::mfcc(&reading, self.rate), &heard_f);
        if !fits(fit, a.worst_second) {
            return Err(format!(
                "{}: the lines do not fit the recording (alignment {fit:.2} of chance, at most \
                 {MAX_FIT} fits; its worst second {:.2}, at most {MAX_WORST_SECOND}): a wrong \
                 file, or a line it does not say?",
                path.display(),
                a.worst_second
            ));
        }
        let rate = self.rate;
        let onto = |at: usize| -> usize {
            let t = a.time(at as f64 / rate as f64);
            ((t * heard_rate as f64).round().max(0.0) as usize).min(heard.len())
        };
        for p in self.phonemes.iter_mut() {
            p.0 = onto(p.0);
        }
        for w in self.words.iter_mut() {
            *w = (onto(w.0), onto(w.1), w.2);
        }
        for c in self.captions.iter_mut() {
            c.0 = onto(c.0);
        }
        for l in self.lines.iter_mut() {
            *l = (onto(l.0), onto(l.1));
        }
        // A recording that goes on past its last line keeps its pause.
        self.phonemes.push((onto(self.samples.len()), "_".into()));
        self.samples = heard
            .iter()
            .map(|&v| (v * 32768.0).round().clamp(-32768.0, 32767.0) as i16)
            .collect();
        self.rate = heard_rate;
        Ok(fit)
    }
}

/// Speaks the lines and builds the clip: audio, viseme track, captions.
pub fn compile(
    clip: &str,
    script: &Text,
    speech: &Speech,
    library: &Library,
    keys: Option<&Expression>,
    audio_in_pack: &str,
) -> Result<SpokenClip> {
    let pose_of = &library.visemes;
    let pose_count = library.count;
    let started = std::time::Instant::now();
    let fail = |m: String| SourceError::at(&script.path, &script.text, speech.at, "speech", m);
    let mut reading = read(speech).map_err(fail)?;
    let recording_fit = match &speech.recording {
        Some((path, key)) => Some(reading.onto(path).map_err(|m| {
            SourceError::at(&script.path, &script.text, *key, "speech, key recording", m)
        })?),
        None => None,
    };
    let Reading {
        mut samples,
        rate,
        phonemes,
        words,
        captions: caption_starts,
        lines: line_spans,
        version,
    } = reading;
    let seconds = |s: usize| s as f64 / rate as f64;
    // The clip lasts while it speaks and while its keys play.
    if let Some(k) = keys {
        let until = (k.seconds() * rate as f64).ceil() as usize;
        if until > samples.len() {
            samples.resize(until, 0);
        }
    }
    let total = seconds(samples.len());

    // Each phoneme lasts until the next starts.
    let mut segments = Vec::new();
    let mut spoken_phonemes = Vec::new();
    let mut unknown = Vec::new();
    for (i, (at, p)) in phonemes.iter().enumerate() {
        let end = phonemes.get(i + 1).map_or(samples.len(), |n| n.0);
        if end <= *at {
            continue;
        }
        let (start, end) = (seconds(*at), seconds(end));
        let vs = visemes::of_phoneme(p).unwrap_or_else(|| {
            if !unknown.contains(p) {
                unknown.push(p.clone());
            }
            vec![visemes::TD]
        });
        if vs != [visemes::SILENCE] {
            spoken_phonemes.push((start, end, p.clone()));
        }
        let part = (end - start) / vs.len() as f64;
        for (k, v) in vs.into_iter().enumerate() {
            segments.push(Segment {
                start: start + part * k as f64,
                end: start + part * (k + 1) as f64,
                viseme: v,
            });
        }
    }
    let steps = (total / STEP_S).ceil() as usize + 1;
    let times: Vec<f64> = (0..steps).map(|i| (i as f64 * STEP_S).min(total)).collect();
    let curves = coarticulation::curves(&segments, &times);
    let expression: Vec<Moment> = match keys {
        Some(k) => times.iter().map(|&t| k.at(t)).collect(),
        None => vec![(Vec::new(), [0.0; 3]); times.len()],
    };
    let mut channels: Vec<Vec<f32>> = (0..POSES.len())
        .map(|p| curves.iter().map(|w| w[p] / TOLERANCE).collect())
        .collect();
    let mut expression_poses: Vec<u16> = expression
        .iter()
        .flat_map(|(w, _)| w.iter().map(|(p, _)| *p))
        .collect();
    expression_poses.sort_unstable();
    expression_poses.dedup();
    for p in &expression_poses {
        channels.push(
            expression
                .iter()
                .map(|(w, _)| {
                    w.iter()
                        .filter(|(q, _)| q == p)
                        .map(|(_, v)| v)
                        .sum::<f32>()
                        / TOLERANCE
                })
                .collect(),
        );
    }
    for axis in 0..3 {
        channels.push(
            expression
                .iter()
                .map(|(_, r)| r[axis] / HEAD_TOLERANCE_DEG)
                .collect(),
        );
    }
    let mut kept = crate::capture::simplify(&times, &channels);
    // A caption changes at a key's start: each caption's start is one,
    // at the step nearest its sample.
    let captions: Vec<(usize, &str, &str)> = caption_starts
        .iter()
        .map(|(start, zh, en)| {
            let step = ((seconds(*start) / STEP_S).round() as usize).min(steps - 1);
            (step, zh.as_str(), en.as_str())
        })
        .collect();
    for (step, ..) in &captions {
        if let Err(at) = kept.binary_search(step) {
            kept.insert(at, *step);
        }
    }
    let captions: Vec<(u32, &str, &str)> = captions
        .into_iter()
        .map(|(step, zh, en)| (ms(times[step]), zh, en))
        .collect();
    let caption_at = |t: u32| {
        captions
            .iter()
            .rev()
            .find(|(at, ..)| *at <= t)
            .map_or((String::new(), String::new()), |(_, zh, en)| {
                ((*zh).to_owned(), (*en).to_owned())
            })
    };
    let weights_at = |i: usize| -> Vec<(u16, f32)> {
        let spoken = curves[i].iter().enumerate().map(|(p, &v)| (pose_of[p], v));
        let all: Vec<(u16, f32)> = spoken
            .chain(expression[i].0.iter().copied())
            .filter(|(_, v)| v.abs() >= 1e-3)
            .collect();
        lianpu_model::blend::lerp(&all, &[], 0.0)
    };
    let track = crate::capture::linear_track(
        &times,
        &kept,
        pose_count,
        audio_in_pack,
        |i| (weights_at(i), expression[i].1),
        caption_at,
    );

    let mut wav = std::io::Cursor::new(Vec::new());
    {
        let spec = hound::WavSpec {
            channels: 1,
            sample_rate: rate,
            bits_per_sample: 16,
            sample_format: hound::SampleFormat::Int,
        };
        let mut w = hound::WavWriter::new(&mut wav, spec).map_err(|e| fail(e.to_string()))?;
        for s in &samples {
            w.write_sample(*s).map_err(|e| fail(e.to_string()))?;
        }
        w.finalize().map_err(|e| fail(e.to_string()))?;
    }
    let audio = (
        script.path.with_extension("wav"),
        wav.into_inner(),
        ms(total),
    );

    let measured = measure(&track, &spoken_phonemes, pose_of, library.lip_gap_mm);
    let closed_pose = pose_of[POSES.iter().position(|p| *p == "b_m_p").expect("listed")];
    let report = SpeechReport {
        clip: clip.to_owned(),
        voice: speech.espeak_voice.clone(),
        espeak: version,
        seconds: total,
        phonemes: spoken_phonemes.len(),
        keys: track.keys.len(),
        unknown_phonemes: unknown,
        arrival_median_frames: measured.arrival_median,
        arrival_worst_frames: measured.arrival_worst,
        closures: measured.closures,
        closures_reached: measured.reached,
        closures_shut: measured.shut,
        lip_gap_neutral_mm: library.lip_gap_mm.map(|gap| gap(&[])),
        lip_gap_closed_mm: library.lip_gap_mm.map(|gap| gap(&[(closed_pose, 1.0)])),
        lines: line_spans
            .iter()
            .map(|&(a, b)| (seconds(a), seconds(b)))
            .collect(),
        compile_seconds: started.elapsed().as_secs_f64(),
        recording_fit,
    };
    if !report.unknown_phonemes.is_empty() {
        tracing::warn!(
            "{}: the viseme table does not know espeak-ng's phonemes {}; they are drawn as t/d",
            script.path.display(),
            report.unknown_phonemes.join(" ")
        );
    }
    Ok(SpokenClip {
        track,
        audio,
        report,
        phonemes: spoken_phonemes,
        words: words
            .iter()
            .filter(|(a, b, _)| b > a)
            .map(|&(a, b, c)| (seconds(a), seconds(b), c))
            .collect(),
        captions: caption_starts
            .iter()
            .map(|(at, zh, en)| (seconds(*at), zh.clone(), en.clone()))
            .collect(),
    })
}

/// A WAV as mono samples in [-1, 1] and its rate.
fn read_mono(path: &std::path::Path) -> std::result::Result<(Vec<f32>, u32), String> {
    let mut r = hound::WavReader::open(path)
        .map_err(|e| format!("{}: not a readable WAV file: {e}", path.display()))?;
    let spec = r.spec();
    let bad = |e: hound::Error| format!("{}: {e}", path.display());
    let all: Vec<f32> = match spec.sample_format {
        hound::SampleFormat::Float => r.samples::<f32>().collect::<Result<_, _>>().map_err(bad)?,
        hound::SampleFormat::Int => {
            let scale = (1i64 << (spec.bits_per_sample.max(1) - 1)) as f32;
            r.samples::<i32>()
                .map(|s| s.map(|v| v as f32 / scale))
                .collect::<Result<_, _>>()
                .map_err(bad)?
        }
    };
    let ch = spec.channels.max(1) as usize;
    let mono: Vec<f32> = all
        .chunks(ch)
        .map(|c| c.iter().sum::<f32>() / ch as f32)
        .collect();
    if mono.is_empty() || spec.sample_rate == 0 {
        return Err(format!("{}: holds no sound", path.display()));
    }
    Ok((mono, spec.sample_rate))
}

/// A caption holds this many characters of Chinese, or of English.
pub const CAPTION_ZH_CHARS: usize = 12;
pub const CAPTION_EN_CHARS: usize = 42;

/// A line's captions: the line whole where it fits a caption, else its
/// phrases (split after the spoken language's punctuation, ，。！？；：、 or
/// , ; : . ! ?), each with the other language's phrase where it has as
/// many, else the other language whole. Each comes with the index of its
/// first character in the spoken text.
pub fn phrases(zh: &str, en: &str, language: Language) -> Vec<(String, String, usize)> {
    fn split(text: &str, breaks: &[char]) -> Vec<(String, usize)> {
        let mut out = Vec::new();
        let (mut part, mut from) = (String::new(), 0);
        for (i, c) in text.chars().enumerate() {
            if part.is_empty() && c.is_whitespace() {
                from = i + 1;
                continue;
            }
            part.push(c);
            if breaks.contains(&c) {
                out.push((part.trim().to_owned(), from));
                part.clear();
                from = i + 1;
            }
        }
        if !part.trim().is_empty() {
            out.push((part.trim().to_owned(), from));
        }
        out
    }
    const ZH: &[char] = &['，', '。', '！', '？', '；', '：', '、'];
    const EN: &[char] = &[',', ';', ':', '.', '!', '?'];
    let fits = zh.chars().count() <= CAPTION_ZH_CHARS && en.chars().count() <= CAPTION_EN_CHARS;
    let (zh_parts, en_parts) = (split(zh, ZH), split(en, EN));
    let spoken_parts = match language {
        Language::Mandarin => &zh_parts,
        Language::English => &en_parts,
    };
    if fits || spoken_parts.len() < 2 {
        return vec![(zh.to_owned(), en.to_owned(), 0)];
    }
    let paired = zh_parts.len() == en_parts.len();
    spoken_parts
        .iter()
        .enumerate()
        .map(|(k, (_, from))| {
            let (z, e) = if paired {
                (zh_parts[k].0.clone(), en_parts[k].0.clone())
            } else {
                match language {
                    Language::Mandarin => (zh_parts[k].0.clone(), en.to_owned()),
                    Language::English => (zh.to_owned(), en_parts[k].0.clone()),
                }
            };
            (z, e, *from)
        })
        .collect()
}

fn ms(s: f64) -> u32 {
    (s * 1000.0).round() as u32
}

/// The weight of `pose` in the track at `t` seconds, as the player samples it.
pub fn pose_weight(track: &Track, pose: u16, t: f64) -> f32 {
    weight_of(
        &lianpu_model::clip::sample(track, t * 1000.0).state.weights,
        pose,
    )
}

fn weight_of(weights: &[(u16, f32)], pose: u16) -> f32 {
    weights
        .iter()
        .filter(|(p, _)| *p == pose)
        .map(|(_, w)| w)
        .sum()
}

/// What `measure` finds, for the report.
struct Measured {
    /// Arrival median and worst, frames at 60 fps.
    arrival_median: f64,
    arrival_worst: f64,
    closures: usize,
    reached: usize,
    shut: Option<usize>,
}

/// Arrivals, closures and closures reached and shut, sampling the track
/// as the player does.
fn measure(
    track: &Track,
    phonemes: &[(f64, f64, String)],
    pose_of: &[u16; POSES.len()],
    lip_gap_mm: Option<&LipGap<'_>>,
) -> Measured {
    let frame = 1.0 / REPORT_FPS;
    let mut arrivals = Vec::new();
    let (mut closures, mut reached) = (0, 0);
    let mut shut = lip_gap_mm.map(|_| 0);
    let mut previous: Option<&'static str> = None;
    for (i, (start, end, p)) in phonemes.iter().enumerate() {
        let vs = visemes::of_phoneme(p).unwrap_or_default();
        let Some(&v) = vs.first() else { continue };
        // A viseme that follows its own pose (t then s) has no arrival to
        // see; one after a pause does.
        let follows = i > 0 && (phonemes[i - 1].1 - start).abs() < 1e-6;
        let same = follows && previous == v.pose;
        previous = vs.last().and_then(|l| l.pose);
        let Some(name) = v.pose else { continue };
        let pose = pose_of[POSES.iter().position(|q| *q == name).expect("listed")];
        // Frames from two before the phoneme to its end.
        let first = ((start / frame).floor() as i64 - 2).max(0);
        let last = (end / frame).ceil() as i64;
        // Each frame's pose state, sampled once: its weight of the pose,
        // and for a closure its lip gap.
        let states: Vec<(f64, Vec<(u16, f32)>)> = (first..=last)
            .map(|f| {
                let t = f as f64 * frame;
                (
                    t,
                    lianpu_model::clip::sample(track, t * 1000.0).state.weights,
                )
            })
            .collect();
        let samples: Vec<(f64, f32)> = states
            .iter()
            .map(|(t, w)| (*t, weight_of(w, pose)))
            .collect();
        let peak = samples
            .iter()
            .filter(|(t, _)| *t >= *start - frame && *t <= *end)
            .map(|s| s.1)
            .fold(0.0f32, f32::max);
        if v == visemes::PBM {
            closures += 1;
            // Within a frame of its start.
            let near = |t: f64| (t - start).abs() <= frame + 1e-9;
            if samples.iter().any(|(t, w)| near(*t) && *w >= 0.95) {
                reached += 1;
            }
            if let (Some(n), Some(gap)) = (shut.as_mut(), lip_gap_mm) {
                let closest = states
                    .iter()
                    .filter(|(t, _)| near(*t))
                    .map(|(_, w)| gap(w))
                    .fold(f32::INFINITY, f32::min);
                if closest < CLOSED_MM {
                    *n += 1;
                }
            }
        }
        if peak < 0.05 || same {
            continue;
        }
        if let Some((t, _)) = samples.iter().find(|(_, w)| *w >= 0.9 * peak) {
            arrivals.push((t - start) / frame);
        }
    }
    arrivals.sort_by(f64::total_cmp);
    Measured {
        arrival_median: arrivals.get(arrivals.len() / 2).copied().unwrap_or(0.0),
        arrival_worst: arrivals
            .iter()
            .copied()
            .fold(0.0f64, |a, b| if b.abs() > a.abs() { b } else { a }),
        closures,
        reached,
        shut,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_line_that_fits_is_one_caption_and_a_long_one_its_phrases() {
        assert_eq!(
            phrases("铁面无私", "Iron-faced", Language::Mandarin),
            vec![("铁面无私".into(), "Iron-faced".into(), 0)]
        );
        // English phrases fewer than the Chinese: the English stays whole.
        let p = phrases(
            "宁教我负天下人，休教天下人负我",
            "Better that I wrong the world than the world wrong me",
            Language::Mandarin,
        );
        assert_eq!(p.len(), 2);
        assert_eq!((p[1].0.as_str(), p[1].2), ("休教天下人负我", 8));
        assert_eq!(p[0].1, p[1].1);
        // Spoken English splits at its own commas.
        let p = phrases(
            "铁面无私",
            "Iron-faced and impartial, he rights the people's wrongs, and fears no one",
            Language::English,
        );
        assert_eq!(p.len(), 3);
        assert_eq!((p[2].1.as_str(), p[2].2), ("and fears no one", 57));
    }
}
