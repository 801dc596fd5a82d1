//! A FAP track: one compiled clip. Timed keys (pose weights, head rotation,
//! duration, still or interpolate, easing), captions and an audio reference.

use crate::bytes::{slice_at, table_len, Bytes, Put};
use crate::FormatError;

pub const MAGIC: [u8; 4] = *b"LPTK";
pub const VERSION: u16 = 1;
pub const HEADER_LEN: usize = 40;
pub const KEY_LEN: usize = 48;
pub const WEIGHT_LEN: usize = 8;
pub const FLAG_STILL: u8 = 1;
/// Longest clip a track may describe: one hour.
pub const MAX_DURATION_MS: u32 = 3_600_000;
/// The most keys a track may hold: an hour's capture take at 60 frames a
/// second is 216,000.
pub const MAX_KEYS: u32 = 262_144;
/// The most weights a track may hold (128 MiB of them): the take above
/// with 52 coefficients a key is 11.2 million.
pub const MAX_WEIGHTS: u32 = 16 << 20;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Easing {
    Linear = 0,
    /// Cosine ease in and out, the thesis's "eased" interpolation.
    Cosine = 1,
    EaseIn = 2,
    EaseOut = 3,
}

impl Easing {
    pub const ALL: [Easing; 4] = [
        Easing::Linear,
        Easing::Cosine,
        Easing::EaseIn,
        Easing::EaseOut,
    ];

    pub fn from_u8(v: u8) -> Option<Self> {
        Self::ALL.get(v as usize).copied()
    }

    pub fn name(self) -> &'static str {
        match self {
            Easing::Linear => "linear",
            Easing::Cosine => "cosine",
            Easing::EaseIn => "ease-in",
            Easing::EaseOut => "ease-out",
        }
    }

    pub fn from_name(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|e| e.name() == s)
    }

    /// Maps linear progress t in [0, 1] to eased progress in [0, 1].
    pub fn apply(self, t: f32) -> f32 {
        let t = t.clamp(0.0, 1.0);
        match self {
            Easing::Linear => t,
            Easing::Cosine => 0.5 - 0.5 * (std::f32::consts::PI * t).cos(),
            Easing::EaseIn => t * t,
            Easing::EaseOut => 1.0 - (1.0 - t) * (1.0 - t),
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct Key {
    pub start_ms: u32,
    pub duration_ms: u32,
    /// Head rotation about X, Y, Z in degrees.
    pub rotation: [f32; 3],
    /// Hold the previous pose for the play time, then jump (true), or
    /// interpolate towards this key's pose over the play time (false).
    pub still: bool,
    pub easing: Easing,
    /// (pose index, weight) pairs; an empty list is the neutral pose.
    pub weights: Vec<(u16, f32)>,
    pub caption_zh: String,
    pub caption_en: String,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Track {
    pub pose_count: u32,
    pub audio: String,
    pub keys: Vec<Key>,
}

impl Track {
    pub fn duration_ms(&self) -> u32 {
        self.keys.last().map_or(0, |k| k.start_ms + k.duration_ms)
    }

    pub fn encode(&self) -> Vec<u8> {
        let mut strings = Vec::new();
        let mut string = |s: &str| {
            let off = strings.len() as u32;
            strings.extend_from_slice(s.as_bytes());
            (off, s.len() as u32)
        };
        let audio = string(&self.audio);
        let captions: Vec<_> = self
            .keys
            .iter()
            .map(|k| (string(&k.caption_zh), string(&k.caption_en)))
            .collect();
        let weight_count: usize = self.keys.iter().map(|k| k.weights.len()).sum();
        let keys_off = HEADER_LEN;
        let weights_off = keys_off + self.keys.len() * KEY_LEN;
        let strings_off = weights_off + weight_count * WEIGHT_LEN;
        let mut out = Vec::new();
        out.extend_from_slice(&MAGIC);
        out.put_u16(VERSION);
        out.put_u16(HEADER_LEN as u16);
        out.put_u32(self.keys.len() as u32);
        out.put_u32(weight_count as u32);
        out.put_u32(strings.len() as u32);
        out.put_u32(self.pose_count);
        out.put_u32(self.duration_ms());
        out.put_u32(audio.0);
        out.put_u32(audio.1);
        out.pad_to(HEADER_LEN);
        let mut first_weight = 0u32;
        for (k, (zh, en)) in self.keys.iter().zip(&captions) {
            out.put_u32(k.start_ms);
            out.put_u32(k.duration_ms);
            out.put_vec3(k.rotation);
            out.put_u8(if k.still { FLAG_STILL } else { 0 });
            out.put_u8(k.easing as u8);
            out.put_u16(0);
            out.put_u32(first_weight);
            out.put_u32(k.weights.len() as u32);
            first_weight += k.weights.len() as u32;
            out.put_u32(zh.0);
            out.put_u32(zh.1);
            out.put_u32(en.0);
            out.put_u32(en.1);
        }
        for k in &self.keys {
            for &(p, w) in &k.weights {
                out.put_u16(p);
                out.put_u16(0);
                out.put_f32(w);
            }
        }
        debug_assert_eq!(out.len(), strings_off);
        out.extend_from_slice(&strings);
        out
    }

    pub fn parse(data: &[u8]) -> Result<Self, FormatError> {
        let mut b = Bytes::new(data);
        b.file_header(MAGIC, VERSION, HEADER_LEN, "FAP track")?;
        let key_count = b.u32("key count")?;
        let weight_count = b.u32("weight count")?;
        let string_len = b.u32("string bytes")?;
        let pose_count = b.u32("track pose count")?;
        let duration = b.u32("track duration")?;
        let audio_ref = (b.u32("audio offset")?, b.u32("audio length")?);
        b.reserved(HEADER_LEN - 36, "track header reserved")?;
        if duration > MAX_DURATION_MS {
            return Err(FormatError::invalid(
                "track duration",
                24,
                format!("{duration} ms is over an hour"),
            ));
        }
        for (what, at, count, most) in [
            ("key count", 8, key_count, MAX_KEYS),
            ("weight count", 12, weight_count, MAX_WEIGHTS),
            ("track pose count", 20, pose_count, crate::poses::MAX_POSES),
        ] {
            if count > most {
                return Err(FormatError::invalid(
                    what,
                    at,
                    format!("{count}: a track holds at most {most}"),
                ));
            }
        }
        let mut keys_b = b.take(table_len(key_count, KEY_LEN, "keys")?, "keys")?;
        let weights_b = b.take(table_len(weight_count, WEIGHT_LEN, "weights")?, "weights")?;
        let strings = b.take(string_len as usize, "strings")?;
        if !b.is_empty() {
            return Err(FormatError::invalid(
                "track length",
                b.offset(),
                format!("{} bytes after the strings", b.len()),
            ));
        }
        // Strings are laid out in the order they are referenced, none shared
        // or overlapping: what a track decodes never outgrows the file.
        let next_string = std::cell::Cell::new(0u32);
        let text = |(off, len): (u32, u32), what: &'static str| -> Result<String, FormatError> {
            if off != next_string.get() {
                return Err(FormatError::invalid(
                    what,
                    strings.offset() + off as usize,
                    format!(
                        "string at {off}, the previous one ends at {} (strings must follow one another)",
                        next_string.get()
                    ),
                ));
            }
            let s = slice_at(strings.rest(), off, len as usize, what)?;
            next_string.set(off + len);
            std::str::from_utf8(s.rest())
                .map(str::to_owned)
                .map_err(|_| {
                    FormatError::invalid(what, strings.offset() + off as usize, "not UTF-8".into())
                })
        };
        let audio = text(audio_ref, "audio reference")?;
        let mut keys = Vec::with_capacity(key_count as usize);
        let mut clock = 0u64;
        let mut next_weight = 0u32;
        for i in 0..key_count {
            let at = keys_b.offset();
            let start_ms = keys_b.u32("key start")?;
            let duration_ms = keys_b.u32("key duration")?;
            let rotation = keys_b.vec3("key rotation")?;
            let flags = keys_b.u8("key flags")?;
            let easing_raw = keys_b.u8("key easing")?;
            keys_b.reserved(2, "key reserved")?;
            let wfirst = keys_b.u32("key first weight")?;
            let wcount = keys_b.u32("key weight count")?;
            let zh = text(
                (keys_b.u32("caption")?, keys_b.u32("caption")?),
                "Chinese caption",
            )?;
            let en = text(
                (keys_b.u32("caption")?, keys_b.u32("caption")?),
                "English caption",
            )?;
            let bad = |reason: String| {
                Err(FormatError::invalid(
                    "track key",
                    at,
                    format!("key {i}: {reason}"),
                ))
            };
            if start_ms as u64 != clock {
                return bad(format!(
                    "starts at {start_ms} ms, the previous key ends at {clock} ms"
                ));
            }
            clock += duration_ms as u64;
            if flags & !FLAG_STILL != 0 {
                return bad(format!("unknown flags {flags:#x}"));
            }
            let Some(easing) = Easing::from_u8(easing_raw) else {
                return bad(format!("unknown easing {easing_raw}"));
            };
            if rotation.iter().any(|r| r.abs() > 180.0) {
                return bad(format!("head rotation {rotation:?} beyond 180 degrees"));
            }
            if wfirst != next_weight || wcount > weight_count - wfirst.min(weight_count) {
                return bad(format!(
                    "weights {wfirst}..+{wcount} do not follow on from the previous key"
                ));
            }
            next_weight += wcount;
            let mut wb = slice_at(
                weights_b.rest(),
                wfirst * WEIGHT_LEN as u32,
                wcount as usize * WEIGHT_LEN,
                "weights",
            )?;
            let mut weights = Vec::with_capacity(wcount as usize);
            for _ in 0..wcount {
                let pose = wb.u16("weight pose")?;
                wb.reserved(2, "weight reserved")?;
                let w = wb.f32("weight")?;
                if pose as u32 >= pose_count || !(-2.0..=2.0).contains(&w) {
                    return bad(format!("weight {w} for pose {pose} (of {pose_count})"));
                }
                weights.push((pose, w));
            }
            keys.push(Key {
                start_ms,
                duration_ms,
                rotation,
                still: flags & FLAG_STILL != 0,
                easing,
                weights,
                caption_zh: zh,
                caption_en: en,
            });
        }
        if next_string.get() != string_len {
            return Err(FormatError::invalid(
                "track strings",
                strings.offset(),
                format!(
                    "the strings use {} of {string_len} bytes",
                    next_string.get()
                ),
            ));
        }
        if next_weight != weight_count || clock != duration as u64 {
            return Err(FormatError::invalid("track totals", 8, format!("keys use {next_weight} of {weight_count} weights and last {clock} ms of {duration}")));
        }
        Ok(Track {
            pose_count,
            audio,
            keys,
        })
    }
}
