//! Performance capture: a take recorded by Apple's Live Link Face app or by
//! Face Cap (a CSV: `Timecode`, `BlendShapeCount`, the 52 ARKit
//! coefficients by name, `HeadYaw`, `HeadPitch`, `HeadRoll`, the eye angles)
//! compiled to a FAP track.
//!
//! Each coefficient drives the rig's shape of the same name (ARKit's
//! `EyeBlinkLeft` is the rig's `eyeBlinkLeft` or `eyeBlink_L`; one without a
//! side, like `BrowInnerUp`, drives `browInnerUp` or both `browInnerUp_L`
//! and `browInnerUp_R`). Every driven shape becomes a pose of its own in
//! the character's pose library (`shape_<name>`), so a frame is the exact
//! weighted sum of the rig's shapes; the pose report measures each against
//! the true morph. The per-frame curves are simplified together
//! (Ramer–Douglas–Peucker with the largest deviation over all channels) so
//! that a 60 fps take does not store 60 keys a second.

use std::path::Path;

use lianpu_format::track::{Easing, Key, Track};
use serde::Serialize;

use crate::error::{Result, SourceError};
use crate::rig::Rig;
use crate::sources::{ClipSrc, Text};

/// The 52 ARKit blend-shape coefficients, as Live Link Face names its columns.
pub const ARKIT: [&str; 52] = [
    "EyeBlinkLeft",
    "EyeLookDownLeft",
    "EyeLookInLeft",
    "EyeLookOutLeft",
    "EyeLookUpLeft",
    "EyeSquintLeft",
    "EyeWideLeft",
    "EyeBlinkRight",
    "EyeLookDownRight",
    "EyeLookInRight",
    "EyeLookOutRight",
    "EyeLookUpRight",
    "EyeSquintRight",
    "EyeWideRight",
    "JawForward",
    "JawRight",
    "JawLeft",
    "JawOpen",
    "MouthClose",
    "MouthFunnel",
    "MouthPucker",
    "MouthRight",
    "MouthLeft",
    "MouthSmileLeft",
    "MouthSmileRight",
    "MouthFrownLeft",
    "MouthFrownRight",
    "MouthDimpleLeft",
    "MouthDimpleRight",
    "MouthStretchLeft",
    "MouthStretchRight",
    "MouthRollLower",
    "MouthRollUpper",
    "MouthShrugLower",
    "MouthShrugUpper",
    "MouthPressLeft",
    "MouthPressRight",
    "MouthLowerDownLeft",
    "MouthLowerDownRight",
    "MouthUpperUpLeft",
    "MouthUpperUpRight",
    "BrowDownLeft",
    "BrowDownRight",
    "BrowInnerUp",
    "BrowOuterUpLeft",
    "BrowOuterUpRight",
    "CheekPuff",
    "CheekSquintLeft",
    "CheekSquintRight",
    "NoseSneerLeft",
    "NoseSneerRight",
    "TongueOut",
];

/// Head rotation columns, in the order of the track's rotation axes (about
/// X, Y, Z): pitch, yaw, roll.
pub const HEAD: [&str; 3] = ["HeadPitch", "HeadYaw", "HeadRoll"];

#[derive(Clone, Copy, Debug)]
pub struct TakeOptions {
    /// The take's frame rate: the `FF` of its timecodes counts these.
    pub fps: f32,
    /// Largest weight deviation the simplified curves may have.
    pub tolerance: f32,
    /// Largest head-angle deviation, degrees.
    pub head_tolerance_deg: f32,
    /// Head columns in degrees (Face Cap) rather than radians (Live Link Face).
    pub head_in_degrees: bool,
}

impl Default for TakeOptions {
    fn default() -> Self {
        TakeOptions {
            fps: 60.0,
            tolerance: 0.02,
            head_tolerance_deg: 0.5,
            head_in_degrees: false,
        }
    }
}

/// A take as recorded: per frame, seconds from the first frame, the 52
/// coefficients in [`ARKIT`] order and the head angles in degrees.
#[derive(Clone, Debug)]
pub struct Take {
    pub times: Vec<f64>,
    pub coefficients: Vec<[f32; 52]>,
    pub head: Vec<[f32; 3]>,
}

fn at(path: &Path, line: u64, column: usize, name: &str, message: String) -> SourceError {
    SourceError {
        file: path.to_owned(),
        line: Some(line as usize),
        item: format!("column {} ({name})", column + 1),
        message,
    }
}

/// Seconds of a `HH:MM:SS:FF.mmm` timecode (the `.mmm` is a fraction of a
/// frame); `None` when it is not one.
fn timecode(s: &str, fps: f32) -> Option<(f64, f64)> {
    let p: Vec<&str> = s.trim().split(':').collect();
    if p.len() != 4 {
        return None;
    }
    let h: u32 = p[0].parse().ok()?;
    let m: u32 = p[1].parse().ok()?;
    let sec: u32 = p[2].parse().ok()?;
    let ff: f64 = p[3].parse().ok()?;
    if m >= 60 || sec >= 60 || !ff.is_finite() || ff < 0.0 {
        return None;
    }
    Some(((h * 3600 + m * 60 + sec) as f64 + ff / fps as f64, ff))
}

pub fn read(path: &Path, text: &str, opts: &TakeOptions) -> Result<Take> {
    let mut reader = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_reader(text.as_bytes());
    let headers = reader
        .headers()
        .map_err(|e| SourceError::new(path, "header", format!("not a CSV take: {e}")))?
        .clone();
    let column = |name: &str| -> Result<usize> {
        headers
            .iter()
            .position(|h| h.eq_ignore_ascii_case(name))
            .ok_or_else(|| SourceError {
                file: path.to_owned(),
                line: Some(1),
                item: "header".into(),
                message: format!(
                    "the take has no {name} column (a Live Link Face or Face Cap CSV has \
                     Timecode, BlendShapeCount, the 52 ARKit coefficients and HeadYaw, HeadPitch, HeadRoll)"
                ),
            })
    };
    let tc = column("Timecode")?;
    column("BlendShapeCount")?;
    let shape_cols: Vec<usize> = ARKIT.iter().map(|n| column(n)).collect::<Result<_>>()?;
    let head_cols: Vec<usize> = HEAD.iter().map(|n| column(n)).collect::<Result<_>>()?;
    let head_scale = if opts.head_in_degrees {
        1.0
    } else {
        180.0 / std::f32::consts::PI
    };
    let mut take = Take {
        times: Vec::new(),
        coefficients: Vec::new(),
        head: Vec::new(),
    };
    let (mut first, mut last_code, mut max_ff) = (None::<f64>, String::new(), 0.0f64);
    for record in reader.records() {
        let record = record.map_err(|e| {
            let line = e.position().map_or(0, |p| p.line());
            SourceError {
                file: path.to_owned(),
                line: Some(line as usize),
                item: "row".into(),
                message: format!("not a CSV row: {e}"),
            }
        })?;
        let line = record.position().map_or(0, |p| p.line());
        let number = |c: usize, name: &str| -> Result<f32> {
            let s = record.get(c).unwrap_or("");
            s.parse::<f32>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| at(path, line, c, name, format!("{s:?} is not a number")))
        };
        let code = record.get(tc).unwrap_or("");
        let (t, ff) = timecode(code, opts.fps).ok_or_else(|| {
            at(
                path,
                line,
                tc,
                "Timecode",
                format!("{code:?} is not a timecode like 00:01:02:03.000 (HH:MM:SS:FF.fraction)"),
            )
        })?;
        if ff >= opts.fps as f64 {
            return Err(at(
                path,
                line,
                tc,
                "Timecode",
                format!(
                    "frame {} in a take said to be {} fps: the take's frame rate is higher; \
                     set fps in the clip",
                    ff.floor(),
                    opts.fps
                ),
            ));
        }
        max_ff = max_ff.max(ff);
        let base = *first.get_or_insert(t);
        let t = t - base;
        if let Some(&prev) = take.times.last() {
            if t < prev {
                return Err(at(
                    path,
                    line,
                    tc,
                    "Timecode",
                    format!("the timecode goes backwards: {code} after {last_code}"),
                ));
            }
            if t == prev {
                // A repeated frame adds nothing.
                continue;
            }
        }
        let mut w = [0.0f32; 52];
        for (k, &c) in shape_cols.iter().enumerate() {
            w[k] = number(c, ARKIT[k])?;
            if !(-0.01..=1.5).contains(&w[k]) {
                return Err(at(
                    path,
                    line,
                    c,
                    ARKIT[k],
                    format!("coefficient {} is outside 0 to 1", w[k]),
                ));
            }
        }
        let mut head = [0.0f32; 3];
        for (k, &c) in head_cols.iter().enumerate() {
            head[k] = number(c, HEAD[k])? * head_scale;
            if head[k].abs() > 90.0 {
                return Err(at(
                    path,
                    line,
                    c,
                    HEAD[k],
                    format!(
                        "{:.1}° is not a head angle (between -90° and 90°): are the head columns {}?",
                        head[k],
                        if opts.head_in_degrees { "radians" } else { "degrees (say head_units = \"degrees\")" }
                    ),
                ));
            }
        }
        take.times.push(t);
        take.coefficients.push(w);
        take.head.push(head);
        last_code = code.to_owned();
    }
    if take.times.len() < 2 {
        return Err(SourceError::new(
            path,
            "rows",
            "a take needs at least two frames",
        ));
    }
    // Frames numbered 0..29 in a take said to be 60 fps: the times would
    // jump at every second.
    let span = take.times.last().copied().unwrap_or(0.0);
    if span > 1.5 && max_ff + 1.5 < opts.fps as f64 * 0.9 {
        return Err(SourceError::new(
            path,
            "column 1 (Timecode)",
            format!(
                "the frames count only 0 to {} each second: this is a {} fps take, not {} fps; set fps in the clip",
                max_ff.floor(),
                (max_ff.floor() + 1.0),
                opts.fps
            ),
        ));
    }
    Ok(take)
}

/// Which rig shapes each coefficient drives.
pub struct Mapping {
    /// (coefficient index in [`ARKIT`], the rig's shapes it drives).
    pub driven: Vec<(usize, Vec<String>)>,
    pub unmapped: Vec<&'static str>,
}

fn lower_first(s: &str) -> String {
    let mut c = s.chars();
    c.next()
        .map(|f| f.to_lowercase().chain(c).collect())
        .unwrap_or_default()
}

pub fn map_to_rig(rig: &Rig) -> Mapping {
    let has = |n: &str| rig.target(n).is_some();
    let mut driven = Vec::new();
    let mut unmapped = Vec::new();
    for (k, name) in ARKIT.iter().enumerate() {
        let exact = lower_first(name);
        let side = name
            .strip_suffix("Left")
            .map(|b| (b, "_L", "L"))
            .or_else(|| name.strip_suffix("Right").map(|b| (b, "_R", "R")));
        let shapes: Vec<String> = if has(&exact) {
            vec![exact]
        } else if has(name) {
            vec![name.to_string()]
        } else if let Some((base, suffix, short)) = side {
            let base = lower_first(base);
            [format!("{base}{suffix}"), format!("{base}{short}")]
                .into_iter()
                .find(|c| has(c))
                .into_iter()
                .collect()
        } else {
            let pair = [format!("{exact}_L"), format!("{exact}_R")];
            if pair.iter().all(|c| has(c)) {
                pair.to_vec()
            } else {
                Vec::new()
            }
        };
        if shapes.is_empty() {
            unmapped.push(*name);
        } else {
            driven.push((k, shapes));
        }
    }
    Mapping { driven, unmapped }
}

/// The name of the pose a rig shape becomes.
pub fn shape_pose_name(shape: &str, index: usize) -> String {
    let n = format!("shape_{shape}");
    if n.len() < lianpu_format::poses::NAME_LEN
        && n.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
    {
        n
    } else {
        format!("shape{index}")
    }
}

/// Frames kept by Ramer–Douglas–Peucker over all channels at once: a frame
/// is dropped when every channel, linearly interpolated between the kept
/// frames around it, stays within its tolerance (channels are given
/// already divided by their tolerance, so the bound is 1).
pub fn simplify(times: &[f64], channels: &[Vec<f32>]) -> Vec<usize> {
    let n = times.len();
    if n <= 2 {
        return (0..n).collect();
    }
    let mut keep = vec![false; n];
    keep[0] = true;
    keep[n - 1] = true;
    let mut stack = vec![(0usize, n - 1)];
    while let Some((a, b)) = stack.pop() {
        if b <= a + 1 {
            continue;
        }
        let (mut worst, mut at) = (0.0f32, a);
        for i in a + 1..b {
            let u = ((times[i] - times[a]) / (times[b] - times[a])) as f32;
            let dev = channels
                .iter()
                .map(|c| (c[a] + (c[b] - c[a]) * u - c[i]).abs())
                .fold(0.0f32, f32::max);
            if dev > worst {
                worst = dev;
                at = i;
            }
        }
        if worst > 1.0 {
            keep[at] = true;
            stack.push((a, at));
            stack.push((at, b));
        }
    }
    (0..n).filter(|&i| keep[i]).collect()
}

#[derive(Serialize, Clone, Debug)]
pub struct TakeReport {
    pub clip: String,
    pub frames: usize,
    pub seconds: f64,
    pub keys: usize,
    /// The rig's shapes this take moves.
    pub driven_shapes: usize,
    /// Coefficients the rig has no shape for.
    pub unmapped: Vec<&'static str>,
    /// After simplification, against the recorded curves.
    pub max_weight_error: f32,
    pub max_head_error_deg: f32,
    /// An upper bound over every vertex and frame: the weight errors times
    /// the largest move of each shape.
    pub max_position_error_mm: f32,
}

/// A caption shown from `at_ms` on.
pub struct TimedCaption {
    pub at_ms: u32,
    pub zh: String,
    pub en: String,
}

/// The take as a track whose keys move linearly between the kept frames.
/// `pose_of_shape` gives the pose index of each rig shape.
#[allow(clippy::too_many_arguments)]
pub fn compile(
    clip: &str,
    take: &Take,
    mapping: &Mapping,
    rig: &Rig,
    pose_of_shape: &dyn Fn(&str) -> u16,
    pose_count: u32,
    opts: &TakeOptions,
    captions: &[TimedCaption],
    audio: &str,
) -> (Track, TakeReport) {
    let mut channels: Vec<Vec<f32>> = mapping
        .driven
        .iter()
        .map(|(k, _)| {
            take.coefficients
                .iter()
                .map(|w| w[*k] / opts.tolerance)
                .collect()
        })
        .collect();
    for a in 0..3 {
        channels.push(
            take.head
                .iter()
                .map(|h| h[a] / opts.head_tolerance_deg)
                .collect(),
        );
    }
    let kept = simplify(&take.times, &channels);

    // What the simplified track plays at every recorded frame, against the
    // recording.
    let shape_reach_mm: Vec<f32> = mapping
        .driven
        .iter()
        .map(|(_, shapes)| {
            shapes
                .iter()
                .filter_map(|s| rig.target(s))
                .map(|d| d.iter().map(|v| v.length()).fold(0.0f32, f32::max))
                .sum::<f32>()
                / crate::rig::UNITS_PER_MM
        })
        .collect();
    let (mut max_w, mut max_h, mut max_mm) = (0.0f32, 0.0f32, 0.0f32);
    for pair in kept.windows(2) {
        let (a, b) = (pair[0], pair[1]);
        for i in a + 1..b {
            let u = ((take.times[i] - take.times[a]) / (take.times[b] - take.times[a])) as f32;
            let mut mm = 0.0;
            for (c, (k, _)) in mapping.driven.iter().enumerate() {
                let (wa, wb, wi) = (
                    take.coefficients[a][*k],
                    take.coefficients[b][*k],
                    take.coefficients[i][*k],
                );
                let e = (wa + (wb - wa) * u - wi).abs();
                max_w = max_w.max(e);
                mm += e * shape_reach_mm[c];
            }
            max_mm = max_mm.max(mm);
            for h in 0..3 {
                let (ha, hb, hi) = (take.head[a][h], take.head[b][h], take.head[i][h]);
                max_h = max_h.max((ha + (hb - ha) * u - hi).abs());
            }
        }
    }

    let weights_at = |i: usize| -> Vec<(u16, f32)> {
        let mut w: Vec<(u16, f32)> = Vec::new();
        for (k, shapes) in &mapping.driven {
            let v = take.coefficients[i][*k];
            if v.abs() < 1e-4 {
                continue;
            }
            for s in shapes {
                let p = pose_of_shape(s);
                match w.iter_mut().find(|(q, _)| *q == p) {
                    Some(e) => e.1 += v,
                    None => w.push((p, v)),
                }
            }
        }
        w.sort_by_key(|&(p, _)| p);
        w
    };
    let caption_at = |t: u32| {
        captions
            .iter()
            .rev()
            .find(|c| c.at_ms <= t)
            .map_or((String::new(), String::new()), |c| {
                (c.zh.clone(), c.en.clone())
            })
    };
    let track = linear_track(
        &take.times,
        &kept,
        pose_count,
        audio,
        |i| (weights_at(i), take.head[i]),
        caption_at,
    );
    let report = TakeReport {
        clip: clip.to_owned(),
        frames: take.times.len(),
        seconds: take.times.last().copied().unwrap_or(0.0),
        keys: track.keys.len(),
        driven_shapes: mapping
            .driven
            .iter()
            .filter(|(k, _)| take.coefficients.iter().any(|w| w[*k].abs() >= 1e-4))
            .map(|(_, s)| s.len())
            .sum(),
        unmapped: mapping.unmapped.clone(),
        max_weight_error: max_w,
        max_head_error_deg: max_h,
        max_position_error_mm: max_mm,
    };
    (track, report)
}

/// The frames `kept` of a recording at `times` (seconds) as a track: the
/// first shows at once, and each later one is reached linearly from the
/// one before. `frame` gives a frame's weights and head rotation,
/// `caption_at` the caption from a millisecond on.
pub fn linear_track(
    times: &[f64],
    kept: &[usize],
    pose_count: u32,
    audio: &str,
    frame: impl Fn(usize) -> (Vec<(u16, f32)>, [f32; 3]),
    caption_at: impl Fn(u32) -> (String, String),
) -> Track {
    let ms = |t: f64| (t * 1000.0).round() as u32;
    let key = |at: usize, start_ms: u32, duration_ms: u32, still: bool| {
        let (weights, rotation) = frame(at);
        let (caption_zh, caption_en) = caption_at(start_ms);
        Key {
            start_ms,
            duration_ms,
            rotation,
            still,
            easing: Easing::Linear,
            weights,
            caption_zh,
            caption_en,
        }
    };
    let mut keys = Vec::with_capacity(kept.len());
    keys.push(key(kept.first().copied().unwrap_or(0), 0, 0, true));
    for pair in kept.windows(2) {
        let (a, b) = (pair[0], pair[1]);
        let start = ms(times[a]);
        keys.push(key(b, start, ms(times[b]) - start, false));
    }
    Track {
        pose_count,
        audio: audio.to_owned(),
        keys,
    }
}

/// A clip's take, read and checked, when the clip is one.
pub fn from_clip(script: &Text, clip: &ClipSrc) -> Result<Option<(Take, TakeOptions)>> {
    let Some(t) = &clip.take else {
        return Ok(None);
    };
    if !clip.actions.is_empty() {
        return script.err(
            t.span(),
            "key take",
            "a clip has either [[action]]s or a take, not both",
        );
    }
    let defaults = TakeOptions::default();
    let positive = |v: Option<f32>, key: &str, default: f32| -> Result<f32> {
        match v {
            None => Ok(default),
            Some(x) if x.is_finite() && x > 0.0 => Ok(x),
            Some(x) => script.err(
                t.span(),
                format!("key {key}"),
                format!("{x} is not a positive number"),
            ),
        }
    };
    let opts = TakeOptions {
        fps: positive(clip.fps, "fps", defaults.fps)?,
        tolerance: positive(clip.tolerance, "tolerance", defaults.tolerance)?,
        head_tolerance_deg: positive(
            clip.head_tolerance,
            "head_tolerance",
            defaults.head_tolerance_deg,
        )?,
        head_in_degrees: match clip
            .head_units
            .as_ref()
            .map(|u| (u.get_ref().as_str(), u.span()))
        {
            None | Some(("radians", _)) => false,
            Some(("degrees", _)) => true,
            Some((other, span)) => {
                return script.err(
                    span,
                    "key head_units",
                    format!("unknown unit {other:?}; use radians or degrees"),
                )
            }
        },
    };
    let path = script.resolve(t.get_ref());
    let text = std::fs::read_to_string(&path).map_err(|e| {
        SourceError::at(
            &script.path,
            &script.text,
            t.span().start,
            "key take",
            format!("{}: {e}", path.display()),
        )
    })?;
    Ok(Some((read(&path, &text, &opts)?, opts)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn simplify_keeps_corners_and_drops_straight_runs() {
        let times: Vec<f64> = (0..11).map(|i| i as f64).collect();
        // A tent: up for 5 frames, down for 5; tolerance 1.
        let c: Vec<f32> = (0..11)
            .map(|i| 10.0 - (i as f32 - 5.0).abs() * 2.0)
            .collect();
        assert_eq!(simplify(&times, &[c]), vec![0, 5, 10]);
        let flat = vec![3.0f32; 11];
        assert_eq!(simplify(&times, &[flat]), vec![0, 10]);
    }

    #[test]
    fn timecodes_count_frames_at_the_take_rate() {
        let (t, ff) = timecode("01:02:03:30.500", 60.0).unwrap();
        assert_eq!(ff, 30.5);
        assert!((t - (3723.0 + 30.5 / 60.0)).abs() < 1e-9);
        assert!(timecode("1:2:3", 60.0).is_none());
        assert!(timecode("00:61:00:00", 60.0).is_none());
    }
}
