//! The `lianpu-content` command line, run as staff would run it, with the
//! standard minisign tool on the other side of the signatures.

use crate::common;

use std::path::Path;
use std::process::{Command, Output};

use common::*;

fn lianpu(args: &[&str], dir: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_lianpu-content"))
        .args(args)
        .current_dir(dir)
        .output()
        .unwrap()
}

fn ok(out: Output) -> String {
    assert!(
        out.status.success(),
        "failed: {}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

fn minisign() -> Command {
    // CI installs Debian's minisign; without it the interop cannot be shown.
    assert!(
        Command::new("minisign").arg("-v").output().is_ok(),
        "the minisign tool is not installed (apt-get install minisign)"
    );
    Command::new("minisign")
}

#[test]
fn keygen_build_sign_verify_inspect() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let src = tiny_sources(d, &dome_obj(6));
    ok(lianpu(
        &["keygen", "--public", "k.pub", "--secret", "k.key"],
        d,
    ));
    let again = lianpu(&["keygen", "--public", "k.pub", "--secret", "k.key"], d);
    assert!(
        !again.status.success(),
        "keygen overwrote a key without --force"
    );
    ok(lianpu(&["build", src.to_str().unwrap(), "-o", "p.lpk"], d));
    let unsigned = lianpu(&["verify", "p.lpk", "--key", "k.pub"], d);
    assert_eq!(
        unsigned.status.code(),
        Some(1),
        "verify passed an unsigned pack"
    );
    assert!(String::from_utf8_lossy(&unsigned.stderr).contains("not signed"));
    ok(lianpu(&["sign", "p.lpk", "--key", "k.key"], d));
    let said = ok(lianpu(&["verify", "p.lpk", "--key", "k.pub"], d));
    assert!(said.contains("good") && said.contains("tiny"), "{said}");
    let json: serde_json::Value =
        serde_json::from_str(&ok(lianpu(&["--json", "inspect", "p.lpk"], d))).unwrap();
    assert_eq!(json["signed"], true);
    assert_eq!(json["characters"][0]["id"], "tiny");
    let human = ok(lianpu(&["inspect", "p.lpk"], d));
    assert!(
        human.contains("character tiny") && human.contains("bytes per node"),
        "{human}"
    );
    // Signing in place with the key built in gives the same bytes as building signed.
    ok(lianpu(
        &[
            "build",
            src.to_str().unwrap(),
            "-o",
            "q.lpk",
            "--key",
            "k.key",
        ],
        d,
    ));
    assert_eq!(
        std::fs::read(d.join("p.lpk")).unwrap(),
        std::fs::read(d.join("q.lpk")).unwrap()
    );
}

/// Staff sign `manifest.json` in `d` with the standard tool and
/// `staff.key`, carrying `comment` as the trusted comment.
fn staff_signs(d: &Path, comment: &str) {
    let s = minisign()
        .args([
            "-S",
            "-s",
            "staff.key",
            "-m",
            "manifest.json",
            "-t",
            comment,
        ])
        .current_dir(d)
        .output()
        .unwrap();
    assert!(s.status.success(), "{}", String::from_utf8_lossy(&s.stderr));
}

#[test]
fn minisign_verifies_our_signatures_and_we_accept_its() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let src = tiny_sources(d, &dome_obj(6));
    ok(lianpu(
        &["keygen", "--public", "k.pub", "--secret", "k.key"],
        d,
    ));
    ok(lianpu(
        &[
            "build",
            src.to_str().unwrap(),
            "-o",
            "p.lpk",
            "--key",
            "k.key",
        ],
        d,
    ));
    assert!(Command::new("tar")
        .args(["xf", "p.lpk", "manifest.json", "manifest.json.minisig"])
        .current_dir(d)
        .status()
        .unwrap()
        .success());
    let v = minisign()
        .args(["-V", "-p", "k.pub", "-m", "manifest.json"])
        .current_dir(d)
        .output()
        .unwrap();
    assert!(
        v.status.success(),
        "minisign rejects our signature: {}",
        String::from_utf8_lossy(&v.stderr)
    );
    // Staff sign with the standard tool (an unencrypted key made by minisign -W).
    let g = minisign()
        .args(["-G", "-W", "-p", "staff.pub", "-s", "staff.key"])
        .current_dir(d)
        .output()
        .unwrap();
    assert!(g.status.success(), "{}", String::from_utf8_lossy(&g.stderr));
    std::fs::remove_file(d.join("manifest.json.minisig")).unwrap();
    // The trusted comment names the pack, as the player checks.
    let manifest: lianpu_format::pack::Manifest =
        serde_json::from_slice(&std::fs::read(d.join("manifest.json")).unwrap()).unwrap();
    let trusted = lianpu_format::pack::trusted_comment(&manifest);
    // A signature whose trusted comment does not name the pack is refused
    // when it is put in, with the comment to sign with.
    staff_signs(d, "signed by staff");
    let bad = lianpu(
        &[
            "sign",
            "p.lpk",
            "--signature",
            "manifest.json.minisig",
            "-o",
            "bad.lpk",
        ],
        d,
    );
    assert!(!bad.status.success());
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(err.contains(&trusted), "{err}");
    std::fs::remove_file(d.join("manifest.json.minisig")).unwrap();
    staff_signs(d, &trusted);
    ok(lianpu(
        &[
            "sign",
            "p.lpk",
            "--signature",
            "manifest.json.minisig",
            "-o",
            "staff.lpk",
        ],
        d,
    ));
    ok(lianpu(&["verify", "staff.lpk", "--key", "staff.pub"], d));
    let wrong = lianpu(&["verify", "staff.lpk", "--key", "k.pub"], d);
    assert!(!wrong.status.success());
    // And our tool signs with a minisign-made secret key.
    ok(lianpu(
        &["sign", "p.lpk", "--key", "staff.key", "-o", "staff2.lpk"],
        d,
    ));
    ok(lianpu(&["verify", "staff2.lpk", "--key", "staff.pub"], d));
}

#[test]
fn preview_draws_a_face() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let built = build_with(&demo_sources(), 4000, None).unwrap();
    std::fs::write(d.join("demo.lpk"), &built.bytes).unwrap();
    ok(lianpu(
        &[
            "preview",
            "demo.lpk",
            "--character",
            "guan-yu",
            "--scheme",
            "classic",
            "--pose",
            "big_aah",
            "--size",
            "96",
            "-o",
            "gy.png",
        ],
        d,
    ));
    let png = std::fs::read(d.join("gy.png")).unwrap();
    let pix = resvg::tiny_skia::Pixmap::decode_png(&png).unwrap();
    // The red face covers a good part of the picture; the rest is background.
    let red = pix
        .pixels()
        .iter()
        .filter(|p| p.red() as u32 > 2 * p.green() as u32 && p.red() > 60)
        .count();
    assert!(red > 96 * 96 / 10, "only {red} red pixels");
    let missing = lianpu(
        &[
            "preview",
            "demo.lpk",
            "--character",
            "nobody",
            "--scheme",
            "classic",
            "-o",
            "x.png",
        ],
        d,
    );
    assert_eq!(
        missing.status.code(),
        Some(1),
        "preview of a missing character succeeded"
    );
    assert!(!d.join("x.png").exists());
    assert!(String::from_utf8_lossy(&missing.stderr).contains("no character \"nobody\""));
}

/// The PLY read back with a PLY parser: one Gaussian per sample, in tree
/// order, as a vector of the 17 3DGS properties.
fn read_ply(path: &Path) -> (Vec<String>, Vec<[f32; 17]>) {
    use ply_rs_bw::parser::Parser;
    use ply_rs_bw::ply::{DefaultElement, Property};
    let bytes = std::fs::read(path).unwrap();
    let ply = Parser::<DefaultElement>::new()
        .read_ply(&mut &bytes[..])
        .expect("the PLY parses");
    let def = &ply.header.elements["vertex"];
    let names: Vec<String> = def.properties.keys().cloned().collect();
    let rows = ply.payload["vertex"]
        .iter()
        .map(|e| {
            let mut row = [0f32; 17];
            for (k, name) in names.iter().enumerate().take(17) {
                match e[name] {
                    Property::Float(v) => row[k] = v,
                    ref other => panic!("{name} is {other:?}, not a float"),
                }
            }
            row
        })
        .collect();
    (names, rows)
}

#[test]
fn export_ply_writes_the_posed_samples_as_3dgs_gaussians() {
    use lianpu_format::colours::ColourColumn;
    use lianpu_format::pack::Pack;
    use lianpu_format::tree::NodeKind;

    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let built = build_with(&demo_sources(), 4000, None).unwrap();
    std::fs::write(d.join("demo.lpk"), &built.bytes).unwrap();
    let export = |extra: &[&str], out: &str| {
        let mut args = vec![
            "export-ply",
            "demo.lpk",
            "--character",
            "guan-yu",
            "--scheme",
            "classic",
            "-o",
            out,
        ];
        args.extend_from_slice(extra);
        ok(lianpu(&args, d))
    };
    let said = export(&[], "neutral.ply");
    let (names, rows) = read_ply(&d.join("neutral.ply"));
    assert_eq!(
        names,
        [
            "x", "y", "z", "nx", "ny", "nz", "f_dc_0", "f_dc_1", "f_dc_2", "opacity", "scale_0",
            "scale_1", "scale_2", "rot_0", "rot_1", "rot_2", "rot_3"
        ]
    );

    // Against the compiler's own samples and the pack's colour column.
    let pack = Pack::open(&built.bytes).unwrap();
    let at = pack
        .manifest
        .characters
        .iter()
        .position(|c| c.id == "guan-yu")
        .unwrap();
    let internals = &built.internals[at];
    let parts = pack.character("guan-yu").unwrap();
    let tree = &parts.tree;
    let scheme = parts
        .entry
        .schemes
        .iter()
        .find(|s| s.id == "classic")
        .unwrap();
    let colours = ColourColumn::parse(
        pack.file(&scheme.file).unwrap(),
        tree.header.tree_id,
        tree.node_count(),
    )
    .unwrap();
    let leaves: Vec<usize> = (0..tree.node_count())
        .filter(|&i| {
            let n = tree.node(i);
            n.kind == NodeKind::Sub && n.children == 0
        })
        .collect();
    assert_eq!(rows.len(), tree.header.sample_count as usize);
    assert_eq!(rows.len(), leaves.len());
    assert!(said.contains(&format!("{} splats", rows.len())), "{said}");
    let sh_c0 = 0.282_094_8f32;
    let mut worst = 0.0f32;
    for (row, &i) in rows.iter().zip(&leaves) {
        let s = &internals.samples[internals.tree.sample_of_node[i].unwrap() as usize];
        let p = glam::Vec3::new(row[0], row[1], row[2]);
        worst = worst.max(p.distance(s.position));
        let want = colours.get(i).unwrap();
        for k in 0..3 {
            let c = ((row[6 + k] * sh_c0 + 0.5) * 255.0).round();
            assert_eq!(c, want[k] as f32, "colour {k} of node {i}");
        }
        // Flat along the normal: +Z turned by the rotation is the normal,
        // and the third scale is the smallest.
        let q = glam::Quat::from_xyzw(row[14], row[15], row[16], row[13]);
        let n = glam::Vec3::new(row[3], row[4], row[5]);
        assert!(
            (q * glam::Vec3::Z).distance(n) < 1e-3,
            "node {i}: rotation misses the normal"
        );
        assert!((n.length() - 1.0).abs() < 1e-3);
        assert!(row[12] < row[10] - 2.0 && row[10] == row[11]);
        // The sigma of the player's Gaussian at the sample's radius.
        let sigma = tree.node(i).radius / 2.4f32.sqrt();
        assert!(
            (row[10].exp() / sigma - 1.0).abs() < 0.02,
            "node {i}: scale {}",
            row[10]
        );
        assert!(1.0 / (1.0 + (-row[9]).exp()) > 0.95, "opacity");
    }
    let (lo, hi) = rows
        .iter()
        .fold((glam::Vec3::MAX, glam::Vec3::MIN), |(lo, hi), r| {
            let p = glam::Vec3::new(r[0], r[1], r[2]);
            (lo.min(p), hi.max(p))
        });
    let extent = (hi - lo).length();
    // Within the quantisation of the tree.
    assert!(
        worst < 1e-3 * extent,
        "a sample is {worst} from where it was compiled (head {extent} across)"
    );

    // The head turned 90 degrees about Y: x becomes z, z becomes -x.
    export(&["--rotate", "0,90,0"], "turned.ply");
    let (_, turned) = read_ply(&d.join("turned.ply"));
    assert_eq!(turned.len(), rows.len());
    for (a, b) in rows.iter().zip(&turned) {
        assert!(
            (b[0] - a[2]).abs() < 1e-3 && (b[2] + a[0]).abs() < 1e-3 && (b[1] - a[1]).abs() < 1e-3
        );
    }

    // A pose moves samples (the jaw drops), and keeps every one.
    export(&["--pose", "big_aah"], "aah.ply");
    let (_, aah) = read_ply(&d.join("aah.ply"));
    assert_eq!(aah.len(), rows.len());
    let moved = rows
        .iter()
        .zip(&aah)
        .map(|(a, b)| glam::Vec3::new(a[0] - b[0], a[1] - b[1], a[2] - b[2]).length())
        .fold(0.0f32, f32::max);
    assert!(
        moved > 0.02 * extent,
        "big_aah moved no sample more than {moved} (head {extent} across)"
    );

    let missing = lianpu(
        &[
            "export-ply",
            "demo.lpk",
            "--character",
            "guan-yu",
            "--scheme",
            "nope",
            "-o",
            "x.ply",
        ],
        d,
    );
    assert_eq!(missing.status.code(), Some(1));
    assert!(!d.join("x.ply").exists());
    assert!(String::from_utf8_lossy(&missing.stderr).contains("no scheme \"nope\""));
}

#[test]
fn a_closed_pipe_ends_a_command_quietly() {
    // `lianpu-content inspect PACK | head` panicked: "failed printing to
    // stdout: Broken pipe".
    use std::os::unix::process::ExitStatusExt;
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let src = tiny_sources(d, &dome_obj(6));
    ok(lianpu(&["build", src.to_str().unwrap(), "-o", "p.lpk"], d));
    for args in [&["inspect", "p.lpk"][..], &["--json", "inspect", "p.lpk"]] {
        let mut child = Command::new(env!("CARGO_BIN_EXE_lianpu-content"))
            .args(args)
            .current_dir(d)
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        // The reader goes before the command has written a byte.
        drop(child.stdout.take());
        let out = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(err, "", "{args:?} into a closed pipe said");
        assert!(
            out.status.success() || out.status.signal() == Some(13),
            "{args:?}: {}",
            out.status
        );
    }
}

#[test]
fn a_failed_command_with_json_says_so_in_json() {
    // `--json build` printed nothing on stdout when it failed: a tool
    // reading stdout met silence.
    let d = tempfile::tempdir().unwrap();
    for args in [
        &["--json", "build", "nowhere", "-o", "p.lpk"][..],
        &["--json", "inspect", "missing.lpk"],
    ] {
        let out = lianpu(args, d.path());
        assert!(!out.status.success(), "{args:?} succeeded");
        let v: serde_json::Value = serde_json::from_slice(&out.stdout)
            .unwrap_or_else(|e| panic!("{args:?}: stdout is not JSON ({e}): {out:?}"));
        assert_eq!(v["ok"], false, "{v}");
        let error = v["error"].as_str().unwrap();
        assert!(
            error.contains("nowhere") || error.contains("missing.lpk"),
            "{error}"
        );
        assert!(String::from_utf8_lossy(&out.stderr).contains(error));
    }
}
