//! Bad sources: each is a clear error naming the file and the item, and a
//! failed build leaves nothing behind.

use crate::common;

use std::path::Path;
use std::process::Command;

use common::*;

fn build_err(src: &Path) -> String {
    match build_with(src, 60, None) {
        Ok(_) => panic!("{} built, but should not have", src.display()),
        Err(e) => e.to_string(),
    }
}

/// A copy of one demo character as a one-character pack, with `edit`
/// applied to its files, in `dir`.
fn demo_copy(dir: &Path, edit: impl FnOnce(&Path)) -> std::path::PathBuf {
    let src = demo_sources();
    let opts = fs_extra_copy(&src, dir);
    edit(dir);
    opts
}

fn fs_extra_copy(from: &Path, to: &Path) -> std::path::PathBuf {
    let status = Command::new("cp")
        .arg("-r")
        .arg(format!("{}/.", from.display()))
        .arg(to)
        .status()
        .unwrap();
    assert!(status.success());
    let pack = to.join("pack.toml");
    let text = std::fs::read_to_string(&pack).unwrap();
    let one: String = text
        .lines()
        .filter(|l| {
            !l.contains("bao-zheng/") && !l.contains("cao-cao/") && !l.contains("sun-wukong/")
        })
        .collect::<Vec<_>>()
        .join("\n");
    let one = one.split("[[attract]]").next().unwrap().to_owned();
    std::fs::write(&pack, one).unwrap();
    pack
}

fn edit_file(path: &Path, from: &str, to: &str) {
    let text = std::fs::read_to_string(path).unwrap();
    assert!(
        text.contains(from),
        "{} does not contain {from:?}",
        path.display()
    );
    std::fs::write(path, text.replacen(from, to, 1)).unwrap();
}

#[test]
fn malformed_gltf_names_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let pack = demo_copy(dir.path(), |d| {
        std::fs::write(
            d.join("rigs/ict-face-light/ict_face_light.glb"),
            b"glTF\x02\0\0\0garbage",
        )
        .unwrap();
    });
    let e = build_err(&pack);
    assert!(
        e.contains("ict_face_light.glb") && e.contains("not a valid glTF"),
        "{e}"
    );
}

#[test]
fn misnamed_morph_target_names_pose_line_and_suggests() {
    let dir = tempfile::tempdir().unwrap();
    let pack = demo_copy(dir.path(), |d| {
        edit_file(
            &d.join("poses/ict-face-light.toml"),
            "eyeBlink_L = 1.0 }",
            "eyeBlnk_L = 1.0 }",
        )
    });
    let e = build_err(&pack);
    assert!(
        e.contains("ict-face-light.toml:")
            && e.contains("pose \"blink_left\"")
            && e.contains("eyeBlnk_L"),
        "{e}"
    );
    assert!(e.contains("did you mean \"eyeBlink_L\""), "{e}");
}

#[test]
fn unknown_pose_in_a_clip_names_file_line_and_key() {
    let dir = tempfile::tempdir().unwrap();
    let pack = demo_copy(dir.path(), |d| {
        edit_file(
            &d.join("characters/guan-yu/clips/ref-5.toml"),
            "pose = \"b_m_p\"",
            "pose = \"b_n_p\"",
        )
    });
    let e = build_err(&pack);
    assert!(
        e.contains("ref-5.toml:16")
            && e.contains("action 3, key pose")
            && e.contains("unknown pose \"b_n_p\""),
        "{e}"
    );
}

#[test]
fn missing_audio_names_the_clip_and_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let pack = demo_copy(dir.path(), |d| {
        std::fs::remove_file(d.join("audio/guan-yu-ref-10.wav")).unwrap()
    });
    let e = build_err(&pack);
    assert!(
        e.contains("ref-10.toml:2") && e.contains("key audio") && e.contains("guan-yu-ref-10.wav"),
        "{e}"
    );
}

#[test]
fn audio_that_is_not_a_wav_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let pack = demo_copy(dir.path(), |d| {
        std::fs::write(d.join("audio/guan-yu-ref-5.wav"), b"RIFF1234nonsense").unwrap()
    });
    let e = build_err(&pack);
    assert!(e.contains("not a readable WAV"), "{e}");
}

#[test]
fn bad_toml_and_unknown_keys_give_a_line() {
    let dir = tempfile::tempdir().unwrap();
    let pack = demo_copy(dir.path(), |d| {
        edit_file(
            &d.join("characters/guan-yu/character.toml"),
            "role =",
            "rolle =",
        )
    });
    let e = build_err(&pack);
    assert!(e.contains("character.toml:4") && e.contains("rolle"), "{e}");
}

#[test]
fn split_scheme_must_name_real_schemes() {
    let dir = tempfile::tempdir().unwrap();
    let pack = demo_copy(dir.path(), |d| {
        edit_file(
            &d.join("characters/guan-yu/character.toml"),
            "split = [\"classic\", \"gold\"]",
            "split = [\"classic\", \"golden\"]",
        )
    });
    let e = build_err(&pack);
    assert!(e.contains("scheme \"split\", key split"), "{e}");
}

#[test]
fn nan_geometry_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let obj = dome_obj(4).replacen("v -5 -5", "v NaN -5", 1);
    let src = tiny_sources(dir.path(), &obj);
    let e = build_err(&src);
    assert!(
        e.contains("mesh.obj") && e.contains("vertex 0") && e.contains("not a finite number"),
        "{e}"
    );
}

#[test]
fn degenerate_geometry_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    // Every vertex on one line: no triangle has area.
    let mut obj = String::new();
    for i in 0..30 {
        obj += &format!("v {i} {i} 0\nvt 0.5 0.5\n");
    }
    for i in 1..28 {
        obj += &format!("f {i}/{i} {}/{} {}/{}\n", i + 1, i + 1, i + 2, i + 2);
    }
    let src = tiny_sources(dir.path(), &obj);
    let e = build_err(&src);
    assert!(e.contains("mesh.obj") && e.contains("degenerate"), "{e}");
}

#[test]
fn uv_outside_the_texture_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let obj = dome_obj(4).replacen("vt 0 1", "vt 1.7 1", 1);
    let src = tiny_sources(dir.path(), &obj);
    let e = build_err(&src);
    assert!(
        e.contains("mesh.obj") && e.contains("outside its texture tile"),
        "{e}"
    );
}

#[test]
fn a_plain_mesh_takes_the_demo_poses_file() {
    let dir = tempfile::tempdir().unwrap();
    let src = tiny_sources(dir.path(), &dome_obj(6));
    let poses = std::fs::read_to_string(demo_sources().join("poses/ict-face-light.toml")).unwrap();
    write(dir.path(), "poses.toml", &poses);
    // The clip turns the head only: it compiles against the demo poses.
    let built = build_with(&src, 60, None).unwrap();
    let pack = lianpu_format::pack::Pack::open(&built.bytes).unwrap();
    let lib = lianpu_format::poses::PoseLibrary::parse(
        pack.file(&pack.manifest.characters[0].poses).unwrap(),
    )
    .unwrap();
    assert!(
        lib.poses.len() < 37,
        "poses needing shapes were kept: {}",
        lib.poses.len()
    );
    // A clip that needs a shape: the clip's line, the pose and the shape.
    write(
        dir.path(),
        "still.toml",
        "[[action]]\ntime = 0.5\n\n[[action]]\ntime = 0.5\npose = \"anger\"\n",
    );
    let e = build_err(&src);
    assert!(
        e.contains("still.toml:6")
            && e.contains("\"anger\"")
            && e.contains("\"browDown_L\"")
            && e.contains("lacks"),
        "{e}"
    );
    // Without a poses file at all, the head still turns.
    edit_file(
        &dir.path().join("character.toml"),
        "poses = \"poses.toml\"\n",
        "",
    );
    write(
        dir.path(),
        "still.toml",
        "[[action]]\ntime = 0.5\nrotate = [0.0, 10.0, 0.0]\n",
    );
    build_with(&src, 60, None).unwrap();
}

#[test]
fn failed_build_leaves_no_partial_pack() {
    let dir = tempfile::tempdir().unwrap();
    let out_dir = tempfile::tempdir().unwrap();
    let pack = demo_copy(dir.path(), |d| {
        std::fs::remove_file(d.join("audio/guan-yu-ref-15.wav")).unwrap()
    });
    let out = out_dir.path().join("demo.lpk");
    let run = Command::new(env!("CARGO_BIN_EXE_lianpu-content"))
        .args(["build", "--samples", "500"])
        .arg(&pack)
        .arg("-o")
        .arg(&out)
        .output()
        .unwrap();
    assert!(!run.status.success());
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(stderr.contains("guan-yu-ref-15.wav"), "{stderr}");
    let left: Vec<_> = std::fs::read_dir(out_dir.path()).unwrap().collect();
    assert!(left.is_empty(), "the failed build left {left:?}");
    // An existing pack at the output path stays as it was.
    std::fs::write(&out, b"the pack from last week").unwrap();
    let run = Command::new(env!("CARGO_BIN_EXE_lianpu-content"))
        .args(["build", "--samples", "500"])
        .arg(&pack)
        .arg("-o")
        .arg(&out)
        .output()
        .unwrap();
    assert!(!run.status.success());
    assert_eq!(std::fs::read(&out).unwrap(), b"the pack from last week");
    assert_eq!(std::fs::read_dir(out_dir.path()).unwrap().count(), 1);
}

#[test]
fn a_ply_mesh_builds_like_the_obj() {
    let dir = tempfile::tempdir().unwrap();
    let n = 6;
    let mut ply = String::new();
    let (mut verts, mut faces) = (Vec::new(), Vec::new());
    for j in 0..=n {
        for i in 0..=n {
            let (u, v) = (i as f32 / n as f32, j as f32 / n as f32);
            let (x, y) = (u * 10.0 - 5.0, v * 10.0 - 5.0);
            // PLY's v runs up like OBJ's: the OBJ writes 1 - v.
            let z = 2.0 - 0.05 * (x * x + y * y);
            verts.push(format!("{x} {y} {z} {u} {}", 1.0 - v));
        }
    }
    for j in 0..n {
        for i in 0..n {
            let a = j * (n + 1) + i;
            faces.push(format!("4 {a} {} {} {}", a + 1, a + n + 2, a + n + 1));
        }
    }
    ply += &format!("ply\nformat ascii 1.0\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z\nproperty float u\nproperty float v\n", verts.len());
    ply += &format!(
        "element face {}\nproperty list uchar int vertex_indices\nend_header\n{}\n{}\n",
        faces.len(),
        verts.join("\n"),
        faces.join("\n")
    );
    let src = tiny_sources(dir.path(), "");
    write(dir.path(), "mesh.ply", &ply);
    edit_file(
        &dir.path().join("character.toml"),
        "rig = \"mesh.obj\"",
        "rig = \"mesh.ply\"",
    );
    let built = build_with(&src, 200, None).unwrap();
    let obj_dir = tempfile::tempdir().unwrap();
    let obj = build_with(&tiny_sources(obj_dir.path(), &dome_obj(n)), 200, None).unwrap();
    // tobj numbers vertices in face order, so the feature regions may be
    // chosen differently; the surface and its samples are the same.
    let (a, b) = (&built.internals[0].samples, &obj.internals[0].samples);
    assert_eq!(a.len(), b.len(), "PLY and OBJ sample counts");
    for (x, y) in a.iter().zip(b) {
        assert!(
            x.position.distance(y.position) < 1e-5 && (x.uv - y.uv).length() < 1e-5,
            "the PLY's surface differs from the OBJ's: {x:?} against {y:?}"
        );
    }
    write(
        dir.path(),
        "mesh.ply",
        "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nend_header\n1\n",
    );
    let e = build_err(&src);
    assert!(
        e.contains("mesh.ply") && (e.contains("PLY") || e.contains("vertex 0")),
        "{e}"
    );
}
