//! Speech clips: lines spoken by espeak-ng, lips that close where it said
//! p, b and m, every syllable seen, captions that follow the lines, and bad
//! speech blocks refused with file:line.

use crate::common;

use std::path::Path;

use common::*;
use lianpu_content::sources::{ClipSrc, Text};
use lianpu_content::speech::{self, visemes, SpokenClip};

/// Distinct pose indices for the visemes' poses, as a library gives them.
fn poses() -> [u16; visemes::POSES.len()] {
    std::array::from_fn(|i| i as u16 + 3)
}

fn library() -> speech::Library<'static> {
    speech::Library {
        visemes: poses(),
        count: 20,
        lip_gap_mm: None,
    }
}

fn pose(name: &str) -> u16 {
    poses()[visemes::POSES.iter().position(|p| *p == name).unwrap()]
}

fn script(dir: &Path, text: &str) -> Text {
    let path = write(dir, "clip.toml", text);
    Text::read(&path).unwrap()
}

fn spoken(text: &str) -> SpokenClip {
    let dir = tempfile::tempdir().unwrap();
    let script = script(dir.path(), text);
    let clip: ClipSrc = script.parse().unwrap();
    let checked = speech::check(&script, &clip)
        .unwrap()
        .expect("a speech clip");
    speech::compile(
        "test",
        &script,
        &checked,
        &library(),
        None,
        "audio/test.wav",
    )
    .unwrap()
}

const FRAME: f64 = 1.0 / 60.0;

/// What espeak-ng itself says it spoke, asked directly: (start, end,
/// phoneme) in seconds, for a single line (which starts the audio).
fn said(text: &str, voice: &str, rate: u32) -> Vec<(f64, f64, String)> {
    let spoken = speech::espeak::speak(text, voice, rate, 50).unwrap();
    let sr = spoken.sample_rate as f64;
    let marks: Vec<(usize, String)> = spoken
        .marks
        .iter()
        .filter_map(|(at, m)| match m {
            speech::espeak::Mark::Phoneme(p) => Some((*at, p.clone())),
            _ => None,
        })
        .collect();
    marks
        .iter()
        .enumerate()
        .map(|(i, (at, p))| {
            let end = marks.get(i + 1).map_or(spoken.samples.len(), |n| n.0);
            (*at as f64 / sr, end as f64 / sr, p.clone())
        })
        .filter(|(s, e, p)| e > s && visemes::of_phoneme(p) != Some(vec![visemes::SILENCE]))
        .collect()
}

/// At the frame a bilabial starts (within one frame after), the lips are
/// closed; three frames before, after a vowel, they were not.
fn check_closures(clip: &SpokenClip, said: &[(f64, f64, String)], want: usize) {
    assert_eq!(
        said.len(),
        clip.phonemes.len(),
        "{said:?} against {:?}",
        clip.phonemes
    );
    let closed = pose("b_m_p");
    let (mut seen, mut checked_open) = (0, 0);
    for (start, end, p) in said {
        if visemes::of_phoneme(p) != Some(vec![visemes::PBM]) {
            continue;
        }
        seen += 1;
        // The frames within one frame of its start.
        let frames =
            ((start - FRAME) / FRAME).ceil() as i64..=((start + FRAME) / FRAME).floor() as i64;
        let w = frames
            .clone()
            .map(|f| speech::pose_weight(&clip.track, closed, f as f64 * FRAME))
            .fold(0.0f32, f32::max);
        assert!(
            w >= 0.95,
            "{p} at {start:.3}-{end:.3} s: the lips are at most {w:.2} closed in frames {frames:?}, within a frame of its start"
        );
        // Four frames into a vowel before it, the lips were open.
        let vowel_before = said.iter().find(|(s, e, q)| {
            (e - start).abs() < 1e-6
                && e - s >= 5.0 * FRAME
                && visemes::of_phoneme(q).is_some_and(|v| v[0].mpeg4 >= 10)
        });
        if vowel_before.is_some() {
            let before = speech::pose_weight(&clip.track, closed, start - 4.0 * FRAME);
            assert!(
                before < 0.5,
                "{p} at {start:.3} s: the lips were already {before:.2} closed four frames before it"
            );
            checked_open += 1;
        }
    }
    assert!(
        checked_open > 0,
        "no bilabial after a long vowel in {said:?}"
    );
    assert_eq!(seen, want, "bilabials among {said:?}");
    assert_eq!(clip.report.closures, want);
    assert_eq!(clip.report.closures_reached, want);
}

#[test]
fn mandarin_bilabials_close_the_lips_at_their_frame() {
    let clip = spoken(
        "[speech]\nvoice = \"cmn\"\n[[speech.line]]\nzh = \"爸爸妈妈\"\nen = \"Father, mother\"\n",
    );
    eprintln!("{:?}", clip.report);
    check_closures(&clip, &said("爸爸妈妈", "cmn-latn-pinyin", 175), 4);
    // A vowel after a closure arrives a frame or two after the burst, as a
    // jaw opening does; the bench prints these figures against the
    // target of one frame. Here they guard against a shift.
    assert!(
        clip.report.arrival_median_frames.abs() <= 1.5
            && clip.report.arrival_worst_frames.abs() <= 3.0,
        "{:?}",
        clip.report
    );
}

#[test]
fn english_bilabials_close_the_lips_at_their_frame() {
    let clip = spoken(
        "[speech]\nvoice = \"en\"\nrate = 220\n[[speech.line]]\nzh = \"我妈妈\"\nen = \"Bob made a map\"\n",
    );
    eprintln!("{:?}", clip.report);
    check_closures(&clip, &said("Bob made a map", "en", 220), 5);
}

/// Each word espeak-ng spoke moves the mouth somewhere in its time: no
/// silent stretch over voiced audio.
fn every_word_moves_the_mouth(clip: &SpokenClip, words: usize) {
    assert_eq!(clip.words.len(), words, "{:?}", clip.words);
    for &(s, e, _) in &clip.words {
        let moved = (0..)
            .map(|f| s + f as f64 * FRAME)
            .take_while(|t| *t <= e)
            .map(|t| {
                visemes::POSES
                    .iter()
                    .map(|p| speech::pose_weight(&clip.track, pose(p), t))
                    .sum::<f32>()
            })
            .fold(0.0f32, f32::max);
        assert!(
            moved > 0.5,
            "nothing moves the mouth over the word at {s:.3}-{e:.3} s"
        );
    }
}

#[test]
fn a_mandarin_line_and_an_english_line_move_the_mouth_over_every_syllable() {
    let zh = spoken(
        "[speech]\nvoice = \"cmn\"\n[[speech.line]]\nzh = \"铁面无私，明镜高悬\"\nen = \"Iron-faced, impartial\"\n",
    );
    // Eight syllables, each its own word to espeak-ng's Mandarin.
    every_word_moves_the_mouth(&zh, 8);
    let en = spoken(
        "[speech]\nvoice = \"en\"\n[[speech.line]]\nzh = \"铁面无私\"\nen = \"Iron faced and impartial, the judge sits.\"\n",
    );
    every_word_moves_the_mouth(&en, 7);
    assert!(zh.report.unknown_phonemes.is_empty(), "{:?}", zh.report);
    assert!(en.report.unknown_phonemes.is_empty(), "{:?}", en.report);
}

#[test]
fn a_long_line_is_captioned_phrase_by_phrase_as_it_is_spoken() {
    let clip = spoken(
        "[speech]\nvoice = \"cmn\"\n[[speech.line]]\nzh = \"我乃开封府包拯，铁面无私，为民申冤\"\nen = \"I am Bao Zheng of Kaifeng, iron-faced and impartial, I right wrongs\"\n",
    );
    let want = [
        ("我乃开封府包拯，", "I am Bao Zheng of Kaifeng,", 0),
        ("铁面无私，", "iron-faced and impartial,", 8),
        ("为民申冤", "I right wrongs", 13),
    ];
    assert_eq!(clip.captions.len(), 3, "{:?}", clip.captions);
    for ((at, zh, en), (wz, we, from)) in clip.captions.iter().zip(want) {
        assert_eq!((zh.as_str(), en.as_str()), (wz, we));
        // Shown from its first word's start, within a frame, and no sooner.
        let first = clip
            .words
            .iter()
            .find(|w| w.2 >= from)
            .unwrap_or_else(|| panic!("no word at character {from}: {:?}", clip.words));
        assert!(
            (at - first.0).abs() <= FRAME,
            "{zh} shown at {at:.3} s, its first word at {:.3} s",
            first.0
        );
        let shown = |t: f64| {
            lianpu_model::clip::sample(&clip.track, t * 1000.0)
                .caption
                .map(|(z, _)| z.to_owned())
        };
        assert_eq!(shown(at + 0.03).as_deref(), Some(wz), "at {at:.3} s");
        if from > 0 {
            assert_ne!(
                shown(first.0 - 0.05).as_deref(),
                Some(wz),
                "{wz} shown before it is spoken"
            );
        }
    }
}

#[test]
fn a_line_is_spoken_the_same_whatever_was_spoken_before() {
    // espeak-ng keeps state between utterances in one process; a build
    // must not depend on the order its clips were spoken in.
    let line = "铁面无私，明镜高悬";
    let first = speech::espeak::speak(line, "cmn-latn-pinyin", 175, 50).unwrap();
    speech::espeak::speak("Bob made a map", "en", 220, 50).unwrap();
    let again = speech::espeak::speak(line, "cmn-latn-pinyin", 175, 50).unwrap();
    assert_eq!(first.samples.len(), again.samples.len());
    assert!(
        first.samples == again.samples,
        "the same line came out differently"
    );
    assert_eq!(first.marks, again.marks);
}

#[test]
fn captions_follow_the_lines_as_they_are_spoken() {
    let clip = spoken(
        "[speech]\nvoice = \"cmn\"\npause = 0.5\n[[speech.line]]\nzh = \"铁面无私\"\nen = \"Iron-faced\"\n[[speech.line]]\nzh = \"明镜高悬\"\nen = \"The mirror hangs high\"\n",
    );
    let lines = &clip.report.lines;
    assert_eq!(lines.len(), 2);
    assert!(lines[1].0 > lines[0].1 + 0.4, "{lines:?}");
    let caption = |t: f64| {
        lianpu_model::clip::sample(&clip.track, t * 1000.0)
            .caption
            .map(|(zh, en)| (zh.to_owned(), en.to_owned()))
    };
    let first = caption(lines[0].0 + 0.05).expect("a caption while line 1 is spoken");
    assert_eq!(first.0, "铁面无私");
    assert_eq!(
        caption(lines[1].0 - 0.05).unwrap().1,
        "Iron-faced",
        "line 2's caption shows before it is spoken"
    );
    assert_eq!(caption(lines[1].0 + 0.02).unwrap().0, "明镜高悬");
    // The audio is the lines spoken, as long as the track.
    let (_, wav, ms) = &clip.audio;
    let r = hound::WavReader::new(std::io::Cursor::new(wav)).unwrap();
    assert_eq!(r.spec().channels, 1);
    assert!((*ms as f64 / 1000.0 - clip.report.seconds).abs() < 0.01);
    assert!(clip.track.duration_ms().abs_diff(*ms) <= 20);
}

#[test]
fn bad_speech_blocks_are_refused_with_their_line() {
    let dir = tempfile::tempdir().unwrap();
    for (text, line, says) in [
        (
            "# a clip\n[speech]\nvoice = \"klingon\"\n[[speech.line]]\nzh = \"你好\"\nen = \"Hello\"\n",
            3,
            "unknown voice \"klingon\"",
        ),
        (
            "[speech]\nvoice = \"cmn\"\n[[speech.line]]\nzh = \"\"\nen = \"Hello\"\n",
            3,
            "no words to speak in its zh text",
        ),
        (
            "[speech]\nvoice = \"en\"\n[[speech.line]]\nzh = \"你好\"\nen = \"\"\n",
            3,
            "no words to speak in its en text",
        ),
        (
            "[speech]\nvoice = \"en\"\nrate = 9000\n[[speech.line]]\nzh = \"你好\"\nen = \"Hi\"\n",
            3,
            "9000 is not between 80 and 450",
        ),
        ("[speech]\nvoice = \"en\"\n", 1, "at least one [[speech.line]]"),
        (
            "audio = \"x.wav\"\n[speech]\nvoice = \"en\"\n[[speech.line]]\nzh = \"你好\"\nen = \"Hi\"\n",
            2,
            "no take or audio",
        ),
        (
            "[speech]\nvoice = \"en\"\n[[speech.line]]\nzh = \"你好\"\nen = \"Hi\"\n\n[[action]]\ntime = 1.0\ncaption = { zh = \"看\", en = \"Look\" }\n",
            7,
            "captions are its lines",
        ),
        (
            "[speech]\nvoice = \"en+???\"\n[[speech.line]]\nzh = \"你好\"\nen = \"Hi\"\n",
            2,
            "not an espeak-ng variant",
        ),
    ] {
        let script = script(dir.path(), text);
        let clip: ClipSrc = script.parse().unwrap();
        let e = speech::check(&script, &clip).err().unwrap_or_else(|| panic!("{text:?} was accepted")).to_string();
        assert!(e.contains(&format!("clip.toml:{line}:")) && e.contains(says), "{text:?}: {e}");
    }
    // A variant espeak-ng lacks is found when it speaks, at the block.
    let script = script(
        dir.path(),
        "[speech]\nvoice = \"en+nosuchvariant9\"\n[[speech.line]]\nzh = \"你好\"\nen = \"Hi\"\n",
    );
    let clip: ClipSrc = script.parse().unwrap();
    let checked = speech::check(&script, &clip).unwrap().unwrap();
    let e = speech::compile("x", &script, &checked, &library(), None, "a.wav")
        .err()
        .expect("refused")
        .to_string();
    assert!(
        e.contains("clip.toml:1:") && e.contains("has no voice"),
        "{e}"
    );
}

#[test]
fn a_pack_whose_poses_lack_a_viseme_is_refused_and_not_written() {
    let dir = tempfile::tempdir().unwrap();
    let src = tiny_sources(dir.path(), &dome_obj(6));
    write(
        dir.path(),
        "still.toml",
        "[speech]\nvoice = \"en\"\n[[speech.line]]\nzh = \"你好\"\nen = \"Hello\"\n",
    );
    let out = dir.path().join("out.lpk");
    let status = std::process::Command::new(env!("CARGO_BIN_EXE_lianpu-content"))
        .arg("build")
        .arg(&src)
        .arg("-o")
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&status.stderr);
    assert!(!status.status.success(), "{err}");
    assert!(
        err.contains("still.toml:1") && err.contains("no pose \"b_m_p\""),
        "{err}"
    );
    assert!(!out.exists());
}

#[test]
fn a_speech_clip_s_own_keys_move_the_face_above_the_mouth() {
    // Anger frowns and presses the lips as it lowers the brows: in a
    // speech clip its keys play only the brows, cheeks, eyes and nose,
    // and the head turns as they say, while the lips still close on m.
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let poses = demo_sources().join("poses/ict-face-light.toml");
    write(
        d,
        "character.toml",
        &format!(
            r##"id = "talk"
name = {{ zh = "说", en = "Talk" }}
role = "test"
rig = {:?}
units = "cm"
poses = {:?}
samples = 3000
regions = 1500

[[scheme]]
id = "plain"
name = {{ zh = "素", en = "Plain" }}
palette = {{ skin = "#b3171d" }}

[[clip]]
id = "talk"
name = {{ zh = "说", en = "Talk" }}
script = "talk.toml"
"##,
            rig_path().to_str().unwrap(),
            poses.to_str().unwrap()
        ),
    );
    write(
        d,
        "talk.toml",
        "[speech]\nvoice = \"cmn\"\n[[speech.line]]\nzh = \"妈妈\"\nen = \"Mother\"\n\n[[action]]\npose = \"anger\"\nrotate = [0.0, 12.0, 0.0]\ntime = 0.4\n\n[[action]]\npose = \"anger\"\nrotate = [0.0, 12.0, 0.0]\ntime = 2.0\n",
    );
    let src = one_character_pack(d, "talk");
    let built = build_with(&src, 3000, None).unwrap();
    // On the rig's own lips (its landmarks): each m shuts them within 1 mm
    // within a frame, and the closed pose shuts them tighter than rest.
    let report = &built.report.characters[0].speech[0];
    eprintln!("{report:?}");
    assert_eq!(report.closures, 2);
    assert_eq!(report.closures_shut, Some(2), "{report:?}");
    assert!(
        report.lip_gap_closed_mm.unwrap() < report.lip_gap_neutral_mm.unwrap(),
        "{report:?}"
    );
    let pack = lianpu_format::pack::Pack::open(&built.bytes).unwrap();
    let c = &pack.manifest.characters[0];
    let lib = lianpu_format::poses::PoseLibrary::parse(pack.file(&c.poses).unwrap()).unwrap();
    let track = lianpu_format::track::Track::parse(pack.file(&c.clips[0].track).unwrap()).unwrap();
    let index = |name: &str| {
        lib.poses
            .iter()
            .position(|p| p.name == name)
            .unwrap_or_else(|| panic!("no pose {name}")) as u16
    };
    let (anger, above, closed) = (index("anger"), index("anger_upper"), index("b_m_p"));
    assert!(
        track
            .keys
            .iter()
            .all(|k| k.weights.iter().all(|(p, _)| *p != anger)),
        "the whole anger pose plays in a speech clip"
    );
    let at = |t: f64| lianpu_model::clip::sample(&track, t * 1000.0).state;
    let mid = at(1.0);
    let w = |s: &lianpu_model::clip::PoseState, p: u16| {
        s.weights
            .iter()
            .filter(|(q, _)| *q == p)
            .map(|(_, v)| v)
            .sum::<f32>()
    };
    assert!((w(&mid, above) - 1.0).abs() < 0.03, "{:?}", mid.weights);
    assert!((mid.rotation[1] - 12.0).abs() < 0.6, "{:?}", mid.rotation);
    // The lips still close on each m.
    let said = said("妈妈", "cmn-latn-pinyin", 175);
    for (start, _, p) in said.iter().filter(|(_, _, p)| p == "m") {
        let best = (-1..=1)
            .map(|f| w(&at(((start / FRAME).round() + f as f64) * FRAME), closed))
            .fold(0.0f32, f32::max);
        assert!(best >= 0.95, "{p} at {start:.3}: lips {best:.2} closed");
    }
    // The keys outlast the speech: the clip lasts as long as they do.
    assert!(track.duration_ms() >= 2390, "{}", track.duration_ms());
}

/// A "recording" of `line`: espeak-ng in another voice, rate and pitch,
/// with noise at 20 dB, written as a WAV; and its true phoneme starts.
fn recording(dir: &Path, line: &str) -> (std::path::PathBuf, Vec<(f64, String)>) {
    let heard = speech::espeak::speak(line, "cmn-latn-pinyin+m3", 140, 35).unwrap();
    let power = heard
        .samples
        .iter()
        .map(|&v| (v as f64).powi(2))
        .sum::<f64>()
        / heard.samples.len() as f64;
    let sd = (power / 100.0).sqrt();
    let mut state = 12345u32;
    let mut noise = move || {
        // The sum of four uniforms: near enough Gaussian.
        (0..4)
            .map(|_| {
                state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                (state >> 8) as f64 / (1u32 << 24) as f64 - 0.5
            })
            .sum::<f64>()
            * (3.0f64).sqrt()
    };
    let path = dir.join("rec.wav");
    let spec = hound::WavSpec {
        channels: 1,
        sample_rate: heard.sample_rate,
        bits_per_sample: 16,
        sample_format: hound::SampleFormat::Int,
    };
    let mut w = hound::WavWriter::create(&path, spec).unwrap();
    for &v in &heard.samples {
        w.write_sample((v as f64 + sd * noise()).clamp(-32768.0, 32767.0) as i16)
            .unwrap();
    }
    w.finalize().unwrap();
    let truth = heard
        .marks
        .iter()
        .filter_map(|(at, m)| match m {
            speech::espeak::Mark::Phoneme(p)
                if visemes::of_phoneme(p) != Some(vec![visemes::SILENCE]) =>
            {
                Some((*at as f64 / heard.sample_rate as f64, p.clone()))
            }
            _ => None,
        })
        .collect();
    (path, truth)
}

#[test]
fn a_recording_is_aligned_to_its_transcript_and_a_wrong_one_refused() {
    let dir = tempfile::tempdir().unwrap();
    let line = "我乃开封府包拯，铁面无私";
    let (_, truth) = recording(dir.path(), line);
    let clip = |zh: &str| {
        let script = script(
            dir.path(),
            &format!("[speech]\nvoice = \"cmn\"\nrecording = \"rec.wav\"\n[[speech.line]]\nzh = \"{zh}\"\nen = \"Words\"\n"),
        );
        let src: ClipSrc = script.parse().unwrap();
        let checked = speech::check(&script, &src).unwrap().unwrap();
        speech::compile("rec", &script, &checked, &library(), None, "a.wav")
    };
    let aligned = clip(line).unwrap();
    assert_eq!(
        aligned.phonemes.len(),
        truth.len(),
        "{:?}",
        aligned.phonemes
    );
    let mut errors: Vec<f64> = aligned
        .phonemes
        .iter()
        .zip(&truth)
        .map(|((s, _, p), (t, q))| {
            assert_eq!(p, q);
            (s - t).abs() * 1000.0
        })
        .collect();
    errors.sort_by(f64::total_cmp);
    let (median, p95) = (
        errors[errors.len() / 2],
        errors[(errors.len() * 95 / 100).min(errors.len() - 1)],
    );
    eprintln!(
        "{} boundaries: median {median:.0} ms, p95 {p95:.0} ms; fit {:?}",
        errors.len(),
        aligned.report.recording_fit
    );
    assert!(
        median <= 40.0 && p95 <= 100.0,
        "median {median:.0} ms, p95 {p95:.0} ms"
    );
    // The clip's sound is the recording, as long as it is.
    let heard = hound::WavReader::open(dir.path().join("rec.wav")).unwrap();
    let heard_ms = heard.duration() as f64 * 1000.0 / heard.spec().sample_rate as f64;
    assert!((aligned.audio.2 as f64 - heard_ms).abs() < 2.0);
    // Another clip's transcript, and one with a line the recording does
    // not say, are refused at the recording's line.
    for wrong in [
        "明镜高悬，秉公执法，不畏权贵",
        "我乃开封府包拯，铁面无私，明镜高悬，秉公执法",
    ] {
        let e = clip(wrong)
            .err()
            .unwrap_or_else(|| panic!("{wrong} was aligned"))
            .to_string();
        assert!(
            e.contains("clip.toml:3:") && e.contains("do not fit the recording"),
            "{e}"
        );
    }
    // A recording that does not decode, and one that is not there.
    std::fs::write(dir.path().join("rec.wav"), b"RIFF\x10\0\0\0WAVEjunk").unwrap();
    let e = clip(line).err().expect("a broken recording").to_string();
    assert!(
        e.contains("clip.toml:3:") && e.contains("not a readable WAV"),
        "{e}"
    );
    std::fs::remove_file(dir.path().join("rec.wav")).unwrap();
    let e = clip(line).err().expect("no recording").to_string();
    assert!(e.contains("clip.toml:3:") && e.contains("rec.wav"), "{e}");
}
