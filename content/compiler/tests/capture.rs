//! Performance capture: Live Link Face CSV takes compiled to tracks, round
//! trip against a known performance, and bad takes with line and column.

use crate::common;

use std::path::Path;

use common::*;
use lianpu_content::capture::{self, TakeOptions, ARKIT};
use lianpu_format::pack::Pack;
use lianpu_format::poses::PoseLibrary;
use lianpu_format::track::Track;

/// The known performance: weights and head angles (radians) at `t` s.
fn performance(t: f64) -> ([f32; 52], [f32; 3]) {
    let mut w = [0.0f32; 52];
    let idx = |n: &str| ARKIT.iter().position(|a| *a == n).unwrap();
    w[idx("JawOpen")] = (0.3 - 0.3 * (t * std::f64::consts::PI).cos()) as f32;
    w[idx("EyeBlinkLeft")] = (1.0 - ((t - 1.0) * 8.0).powi(2)).max(0.0) as f32;
    w[idx("BrowInnerUp")] = (0.5 * (t / 3.0)) as f32;
    w[idx("MouthSmileRight")] = if t > 1.5 { 0.6 } else { 0.0 };
    let head = [
        (0.05 * (t * 2.0).sin()) as f32,
        (0.2 * (t * 1.5).sin()) as f32,
        0.0,
    ];
    (w, head)
}

/// A take in Live Link Face's layout: `HeadYaw, HeadPitch, HeadRoll` and
/// eye angles after the 52 coefficients; `frames` at `fps`.
fn take_csv(frames: usize, fps: u32) -> String {
    let mut s = String::from("Timecode,BlendShapeCount");
    for n in ARKIT {
        s += &format!(",{n}");
    }
    s += ",HeadYaw,HeadPitch,HeadRoll,LeftEyeYaw,LeftEyePitch,LeftEyeRoll,RightEyeYaw,RightEyePitch,RightEyeRoll\n";
    for f in 0..frames {
        let t = f as f64 / fps as f64;
        let (w, [pitch, yaw, roll]) = performance(t);
        let total = 3600 * 9 * fps as usize + f;
        let ff = total % fps as usize;
        let sec = total / fps as usize;
        s += &format!(
            "{:02}:{:02}:{:02}:{:02}.000,61",
            sec / 3600,
            sec / 60 % 60,
            sec % 60,
            ff
        );
        for v in w {
            s += &format!(",{v:.6}");
        }
        s += &format!(",{yaw:.6},{pitch:.6},{roll:.6},0,0,0,0,0,0\n");
    }
    s
}

fn read(text: &str) -> Result<capture::Take, String> {
    capture::read(Path::new("take.csv"), text, &TakeOptions::default()).map_err(|e| e.to_string())
}

#[test]
fn a_take_compiles_back_to_its_performance() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write(d, "take.csv", &take_csv(180, 60));
    write(
        d,
        "character.toml",
        &format!(
            r##"id = "cap"
name = {{ zh = "捕", en = "Capture" }}
role = "test"
rig = {:?}
units = "cm"
samples = 3000
regions = 1500

[[scheme]]
id = "plain"
name = {{ zh = "素", en = "Plain" }}
palette = {{ skin = "#b3171d" }}

[[clip]]
id = "take"
name = {{ zh = "演", en = "Take" }}
script = "take.toml"
"##,
            rig_path().to_str().unwrap()
        ),
    );
    write(
        d,
        "take.toml",
        "take = \"take.csv\"\nfps = 60\n\n[[caption]]\nat = 1.0\nzh = \"看\"\nen = \"Look\"\n",
    );
    let src = one_character_pack(d, "cap");
    let built = build_with(&src, 3000, None).unwrap();
    let report = &built.report.characters[0].takes[0];
    assert_eq!(report.frames, 180);
    assert!(
        report.keys * 3 <= report.frames,
        "{} keys for {} frames: the curves were not simplified",
        report.keys,
        report.frames
    );
    assert!(
        report.unmapped.contains(&"TongueOut"),
        "{:?}",
        report.unmapped
    );
    let pack = Pack::open(&built.bytes).unwrap();
    let c = &pack.manifest.characters[0];
    let lib = PoseLibrary::parse(pack.file(&c.poses).unwrap()).unwrap();
    let track = Track::parse(pack.file(&c.clips[0].track).unwrap()).unwrap();
    // Every recorded frame, as the player samples the track, against the
    // performance that made it.
    let opts = TakeOptions::default();
    let shape_of = |pose: u16| {
        lib.poses[pose as usize]
            .name
            .strip_prefix("shape_")
            .unwrap()
            .to_owned()
    };
    // The demo rig's names for what the performance moves (ARKit's
    // BrowInnerUp drives both brows).
    let column_of = |shape: &str| -> usize {
        let arkit = match shape {
            "jawOpen" => "JawOpen",
            "eyeBlink_L" => "EyeBlinkLeft",
            "browInnerUp_L" | "browInnerUp_R" => "BrowInnerUp",
            "mouthSmile_R" => "MouthSmileRight",
            other => panic!("the take moved {other}, which the performance never does"),
        };
        ARKIT.iter().position(|a| *a == arkit).unwrap()
    };
    let (mut worst_w, mut worst_head) = (0.0f32, 0.0f32);
    for f in 0..180 {
        let t = f as f64 / 60.0;
        let (want, head) = performance(t);
        let got = lianpu_model::clip::sample(&track, t * 1000.0);
        let mut seen = [0.0f32; 52];
        for &(pose, w) in &got.state.weights {
            seen[column_of(&shape_of(pose))] = w;
        }
        for (s, w) in seen.iter().zip(want) {
            worst_w = worst_w.max((s - w).abs());
        }
        for (r, h) in got.state.rotation.iter().zip(head) {
            worst_head = worst_head.max((r - h.to_degrees()).abs());
        }
        // From its time to the end of the take (past the last key the
        // clip has ended).
        if t >= 1.0 && f < 179 {
            assert_eq!(got.caption, Some(("看", "Look")), "at {t} s");
        }
    }
    // Within the tolerance (plus the CSV's six decimals and the
    // millisecond rounding of key times).
    assert!(worst_w <= opts.tolerance + 0.01, "weights off by {worst_w}");
    assert!(
        worst_head <= opts.head_tolerance_deg + 0.1,
        "head off by {worst_head} deg"
    );
    assert!(report.max_weight_error <= opts.tolerance + 1e-4);
    // The shapes the take moves are poses measured against the true morph.
    let pose = built.report.characters[0]
        .poses
        .iter()
        .find(|p| p.name == "shape_jawOpen")
        .expect("jawOpen is a pose");
    assert!(pose.max_error_with_residuals_mm < 0.2, "{pose:?}");
}

#[test]
fn bad_takes_name_the_line_and_the_column() {
    let good = take_csv(200, 60);
    assert!(read(&good).is_ok());
    let jaw_col = 2 + ARKIT.iter().position(|a| *a == "JawOpen").unwrap();

    let missing = good.replacen("JawOpen", "JawOpened", 1);
    let e = read(&missing).unwrap_err();
    assert!(
        e.contains("take.csv:1") && e.contains("no JawOpen column"),
        "{e}"
    );

    let mut lines: Vec<String> = good.lines().map(str::to_owned).collect();
    let mut cells: Vec<String> = lines[5].split(',').map(str::to_owned).collect();
    cells[jaw_col] = "abc".into();
    lines[5] = cells.join(",");
    let e = read(&(lines.join("\n") + "\n")).unwrap_err();
    assert!(
        e.contains("take.csv:6")
            && e.contains(&format!("column {} (JawOpen)", jaw_col + 1))
            && e.contains("\"abc\" is not a number"),
        "{e}"
    );

    let mut lines: Vec<String> = good.lines().map(str::to_owned).collect();
    lines.swap(10, 11);
    let e = read(&(lines.join("\n") + "\n")).unwrap_err();
    assert!(
        e.contains("take.csv:12") && e.contains("goes backwards"),
        "{e}"
    );

    // Frames numbered up to 59 in a take said to be 30 fps.
    let e = capture::read(
        Path::new("take.csv"),
        &good,
        &TakeOptions {
            fps: 30.0,
            ..TakeOptions::default()
        },
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("frame 30") && e.contains("frame rate"), "{e}");
    // A 30 fps take said to be 60 fps.
    let e = read(&take_csv(200, 30)).unwrap_err();
    assert!(e.contains("30 fps take, not 60 fps"), "{e}");
}
