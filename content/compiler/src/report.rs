//! The build report as a person reads it at the end of `build`: per
//! character its counts, each pose's errors, the blend check and each
//! capture take, then the caption font.

use std::fmt::Write;

use crate::build::BuildReport;

impl BuildReport {
    /// The report, one line per character, pose, blend check, take and font.
    pub fn text(&self) -> String {
        let mut out = String::new();
        // Writing to a String cannot fail.
        let mut line = |s: String| {
            let _ = writeln!(out, "{s}");
        };
        for c in &self.characters {
            line(format!(
                "{}: {} samples, {} nodes, {} levels, {} points, {} regions ({:.1} s)",
                c.id, c.samples, c.nodes, c.levels, c.points, c.regions, c.seconds
            ));
            for p in &c.poses {
                line(format!(
                    "    {:<16} affine error max {:>6.3} mm (skin {:>6.3}), rms {:.4} mm (skin {:.4}); {} residuals (max {:.3} mm after)",
                    p.name, p.max_error_mm, p.max_skin_error_mm, p.rms_error_mm, p.rms_skin_error_mm, p.residuals, p.max_error_with_residuals_mm
                ));
            }
            let b = &c.blends;
            line(format!(
                "    {} blends (clips, key pairs, random): max {:.3} mm (skin {:.3}), rms {:.4} mm; worst: {}",
                b.blends, b.max_error_mm, b.max_skin_error_mm, b.rms_error_mm, b.worst
            ));
            for t in &c.takes {
                line(format!(
                    "    take {}: {} frames ({:.1} s) -> {} keys, {} shapes driven{}; after simplifying: weights within {:.4}, head within {:.2} deg, positions within {:.2} mm",
                    t.clip,
                    t.frames,
                    t.seconds,
                    t.keys,
                    t.driven_shapes,
                    if t.unmapped.is_empty() {
                        String::new()
                    } else {
                        format!(" (no shape for {})", t.unmapped.join(", "))
                    },
                    t.max_weight_error,
                    t.max_head_error_deg,
                    t.max_position_error_mm
                ));
            }
            for t in &c.speech {
                line(format!(
                    "    speech {}: {:.1} s {} (espeak-ng {}), {} phonemes -> {} keys; visemes arrive {:+.1} frames after their phoneme (median, worst {:+.1}) at 60 fps; {} of {} closures (p b m) closed{}{}; {:.2} s to compile",
                    t.clip,
                    t.seconds,
                    match t.recording_fit {
                        Some(fit) => format!("recorded, aligned to a reading in {} (fit {fit:.2})", t.voice),
                        None => format!("in {}", t.voice),
                    },
                    t.espeak,
                    t.phonemes,
                    t.keys,
                    t.arrival_median_frames,
                    t.arrival_worst_frames,
                    t.closures_reached,
                    t.closures,
                    match (t.closures_shut, t.lip_gap_neutral_mm, t.lip_gap_closed_mm) {
                        (Some(n), Some(neutral), Some(closed)) => format!(
                            ", {n} with the lips within {} mm (lip gap {neutral:.1} mm neutral, {closed:.1} mm closed)",
                            crate::speech::CLOSED_MM
                        ),
                        _ => String::new(),
                    },
                    if t.unknown_phonemes.is_empty() {
                        String::new()
                    } else {
                        format!("; phonemes drawn as t/d: {}", t.unknown_phonemes.join(" "))
                    },
                    t.compile_seconds
                ));
            }
        }
        if let Some(f) = &self.caption_font {
            line(format!(
                "caption font {}: {} characters, {} glyphs, {} bytes (of {}){}",
                f.face,
                f.characters,
                f.glyphs,
                f.bytes,
                f.source_bytes,
                if f.missing.is_empty() {
                    String::new()
                } else {
                    format!("; no glyph for {:?} (shown as boxes)", f.missing)
                }
            ));
        }
        out
    }
}
