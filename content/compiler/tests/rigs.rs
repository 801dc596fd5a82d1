//! Rigs exported differently from the demo rig: the same face written the
//! ways other exporters lay out glTF 2.0 must compile to the same pack, and
//! broken rigs must say what is wrong with figures.

use crate::common;

use std::path::Path;

use common::gltf_writer::{self, Container, Placement, Variant};
use common::*;
use lianpu_content::build::Built;

/// The demo rig's shapes these tests keep (jawOpen also splits the jaws).
const SHAPES: &[&str] = &[
    "jawOpen",
    "mouthSmile_L",
    "mouthSmile_R",
    "eyeBlink_L",
    "eyeBlink_R",
    "browInnerUp_L",
];

/// A one-character pack around `rig` (a file in `dir`).
fn sources(dir: &Path, rig: &Path, units: Option<&str>) -> std::path::PathBuf {
    let units = units.map_or(String::new(), |u| format!("units = \"{u}\"\n"));
    write(
        dir,
        "character.toml",
        &format!(
            r##"id = "face"
name = {{ zh = "脸", en = "Face" }}
role = "test"
rig = "{}"
{units}poses = "poses.toml"
samples = 4000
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
            rig.file_name().unwrap().to_str().unwrap()
        ),
    );
    write(
        dir,
        "poses.toml",
        r#"[[pose]]
name = "open"
category = "phoneme"
shapes = { jawOpen = 0.8 }

[[pose]]
name = "smile"
category = "expression"
shapes = { mouthSmile_L = 1.0, mouthSmile_R = 1.0, jawOpen = 0.1 }

[[pose]]
name = "blink"
category = "modifier"
shapes = { eyeBlink_L = 1.0, eyeBlink_R = 1.0, browInnerUp_L = 0.5 }

[[pose]]
name = "look"
category = "modifier"
eyes = [10.0, 20.0]
"#,
    );
    write(
        dir,
        "talk.toml",
        r#"[[action]]
pose = "open"
time = 0.4

[[action]]
pose = { smile = 0.6, blink = 0.4 }
time = 0.5
rotate = [5.0, 10.0, 0.0]
"#,
    );
    one_character_pack(dir, "rigs")
}

fn build_variant(v: Variant, units: Option<&str>) -> Result<Built, String> {
    let dir = tempfile::tempdir().unwrap();
    let rig = gltf_writer::write(gltf_writer::demo(SHAPES), v, dir.path());
    let src = sources(dir.path(), &rig, units);
    build_with(&src, 4000, None).map_err(|e| e.to_string())
}

fn reference() -> &'static Built {
    static R: std::sync::OnceLock<Built> = std::sync::OnceLock::new();
    R.get_or_init(|| build_variant(Variant::REFERENCE, Some("cm")).expect("the reference builds"))
}

/// Same samples as the demo rig's (within 0.01 mm, normals within 1°,
/// texture coordinates within 1e-4, for all but a few at subdivision
/// thresholds or at the clear cornea's edge). Matched by place, not by
/// index: a sample more or less early on must not shift the rest.
fn assert_same_samples(name: &str, got: &Built) {
    assert_samples_within(name, got, 1e-3, 1.0, 1e-4);
}

/// Each of the demo rig's samples has one in `got` within `distance`
/// (model units: cm) with its normal within `degrees` and its texture
/// coordinates within `uv`, for 99% of them.
fn assert_samples_within(name: &str, got: &Built, distance: f32, degrees: f32, uv: f32) {
    let cos = degrees.to_radians().cos();
    let want = reference();
    let (a, b) = (&want.internals[0].samples, &got.internals[0].samples);
    assert!(
        a.len().abs_diff(b.len()) * 200 <= a.len(),
        "{name}: {} samples, the demo rig gives {}",
        b.len(),
        a.len()
    );
    let cell = |p: glam::Vec3| (p / distance).floor().as_ivec3();
    let mut grid: std::collections::HashMap<glam::IVec3, Vec<usize>> = Default::default();
    for (i, y) in b.iter().enumerate() {
        grid.entry(cell(y.position)).or_default().push(i);
    }
    let close = a
        .iter()
        .filter(|x| {
            let c = cell(x.position);
            (-1..=1).any(|dx| {
                (-1..=1).any(|dy| {
                    (-1..=1).any(|dz| {
                        grid.get(&(c + glam::IVec3::new(dx, dy, dz)))
                            .into_iter()
                            .flatten()
                            .any(|&j| {
                                let y = &b[j];
                                x.position.distance(y.position) < distance
                                    && x.normal.dot(y.normal) > cos
                                    && x.uv.distance(y.uv) < uv
                            })
                    })
                })
            })
        })
        .count();
    assert!(
        close * 100 >= a.len() * 99,
        "{name}: only {close} of {} samples lie where the demo rig puts them",
        a.len()
    );
}

/// Same samples, and the same pose errors: rms within 0.05 mm, the largest
/// within 0.1 mm (one sample's: where its two best regions fit within
/// rounding of each other it may bind to either; 0.065 mm apart for blink
/// under a transformed node since the cornea's samples left the eyes).
fn assert_same_face(name: &str, got: &Built) {
    assert_same_samples(name, got);
    assert_same_pose_errors(name, got, 0.1);
}

/// The pose errors the build reports: the largest within `max_mm` of the
/// demo rig's, the rms within 0.05 mm.
fn assert_same_pose_errors(name: &str, got: &Built, max_mm: f32) {
    assert_pose_errors_within(name, got, |_| (max_mm, 0.05));
}

/// As `assert_same_pose_errors`, with the (largest, rms) allowance per
/// pose name.
fn assert_pose_errors_within(name: &str, got: &Built, allowed: impl Fn(&str) -> (f32, f32)) {
    let (pa, pb) = (
        &reference().report.characters[0].poses,
        &got.report.characters[0].poses,
    );
    assert_eq!(pa.len(), pb.len(), "{name}: pose count");
    for (x, y) in pa.iter().zip(pb) {
        assert_eq!(x.name, y.name);
        let (max_mm, rms_mm) = allowed(&x.name);
        assert!(
            (x.max_error_mm - y.max_error_mm).abs() < max_mm
                && (x.rms_error_mm - y.rms_error_mm).abs() < rms_mm,
            "{name}: pose {}: error {} mm (rms {}), the demo rig gives {} (rms {})",
            x.name,
            y.max_error_mm,
            y.rms_error_mm,
            x.max_error_mm,
            x.rms_error_mm
        );
    }
}

#[test]
fn the_reference_writing_is_the_demo_rig() {
    // The writer itself, checked against the committed rig: same face.
    let dir = tempfile::tempdir().unwrap();
    let src = sources(dir.path(), &rig_path(), Some("cm"));
    // The committed rig lives elsewhere: point at it by absolute path.
    let text = std::fs::read_to_string(dir.path().join("character.toml"))
        .unwrap()
        .replace(
            "rig = \"ict_face_light.glb\"",
            &format!("rig = {:?}", rig_path().to_str().unwrap()),
        );
    std::fs::write(dir.path().join("character.toml"), text).unwrap();
    let demo = build_with(&src, 4000, None).unwrap();
    assert_same_face("the committed demo rig", &demo);
}

#[test]
fn layouts_that_change_no_number_give_the_same_pack() {
    let cases = [
        (
            "one mesh per part, one node each",
            Variant {
                split: true,
                ..Variant::REFERENCE
            },
        ),
        (
            "an external .bin buffer",
            Variant {
                container: Container::External,
                ..Variant::REFERENCE
            },
        ),
        (
            "a data-URI buffer",
            Variant {
                container: Container::DataUri,
                ..Variant::REFERENCE
            },
        ),
        (
            "sparse morph targets",
            Variant {
                sparse: true,
                ..Variant::REFERENCE
            },
        ),
        (
            "targets named by accessor, in reverse order",
            Variant {
                accessor_names_reversed: true,
                ..Variant::REFERENCE
            },
        ),
    ];
    for (name, v) in cases {
        let built = build_variant(v, Some("cm")).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert!(
            built.bytes == reference().bytes,
            "{name}: the pack differs from the demo rig's"
        );
    }
}

#[test]
fn node_transforms_and_units_are_applied() {
    let cases = [
        (
            "a node with translation, rotation and scale",
            Variant {
                placement: Placement::Trs,
                ..Variant::REFERENCE
            },
            Some("cm"),
        ),
        (
            "a matrix under a parent node, one mesh per part",
            Variant {
                placement: Placement::MatrixUnderParent,
                split: true,
                ..Variant::REFERENCE
            },
            Some("cm"),
        ),
        (
            "a mirroring node",
            Variant {
                placement: Placement::Mirrored,
                ..Variant::REFERENCE
            },
            Some("cm"),
        ),
        (
            "KHR_mesh_quantization: 16-bit positions the node scales, byte normals, plain SHORT deltas (gltfpack's)",
            Variant {
                quantized: true,
                ..Variant::REFERENCE
            },
            Some("cm"),
        ),
        (
            "a base colour texture on TEXCOORD_1 through KHR_texture_transform",
            Variant {
                texture_transform: true,
                ..Variant::REFERENCE
            },
            Some("cm"),
        ),
        (
            "a skinned mesh placed by two joints, its node's transform ignored",
            Variant {
                skinned: true,
                ..Variant::REFERENCE
            },
            Some("cm"),
        ),
        (
            "metres, glTF's own unit",
            Variant {
                metres: true,
                ..Variant::REFERENCE
            },
            None,
        ),
        (
            "metres, said in character.toml",
            Variant {
                metres: true,
                ..Variant::REFERENCE
            },
            Some("m"),
        ),
    ];
    for (name, v, units) in cases {
        let built = build_variant(v, units).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_same_face(name, &built);
    }
}

#[test]
fn a_wrong_unit_is_named_with_the_line_to_add() {
    let e = build_variant(Variant::REFERENCE, None)
        .err()
        .expect("a cm rig read as metres built");
    // The demo rig's largest extent, as the error must say it.
    let (lo, hi) = gltf_writer::demo(SHAPES)
        .prims
        .iter()
        .flat_map(|p| &p.positions)
        .fold(
            (glam::Vec3::INFINITY, glam::Vec3::NEG_INFINITY),
            |(lo, hi), p| (lo.min(*p), hi.max(*p)),
        );
    let size = format!("{:.1} m in metres", (hi - lo).max_element());
    assert!(
        e.contains(&size) && e.contains("units = \"cm\""),
        "a centimetre rig read as metres: {e} (wanted {size})"
    );
    let e = build_variant(
        Variant {
            metres: true,
            ..Variant::REFERENCE
        },
        Some("cm"),
    )
    .err()
    .expect("a metre rig read as centimetres built");
    assert!(
        e.contains("2.9 mm") || e.contains("0.29 cm") || e.contains("mm"),
        "{e}"
    );
    assert!(
        e.contains("units = \"m\""),
        "a metre rig said to be centimetres: {e}"
    );
}

/// A one-character pack in `dir` around a GLB of `v`, its JSON and BIN
/// edited before writing; returns the pack's sources.
fn edited_sources(
    dir: &Path,
    v: Variant,
    edit: impl FnOnce(&mut serde_json::Value, &mut Vec<u8>),
) -> std::path::PathBuf {
    let path = gltf_writer::write(gltf_writer::demo(SHAPES), v, dir);
    let bytes = std::fs::read(&path).unwrap();
    let jlen = u32::from_le_bytes(bytes[12..16].try_into().unwrap()) as usize;
    let mut doc: serde_json::Value = serde_json::from_slice(&bytes[20..20 + jlen]).unwrap();
    let mut bin = bytes[20 + jlen + 8..].to_vec();
    edit(&mut doc, &mut bin);
    std::fs::write(&path, gltf_writer::glb(&doc, &bin)).unwrap();
    sources(dir, &path, Some("cm"))
}

/// `lianpu-content build` of `src` into `out`, as staff run it.
fn build_cli(src: &Path, out: &Path, samples: usize) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_lianpu-content"))
        .args(["build", "--samples", &samples.to_string()])
        .arg(src)
        .arg("-o")
        .arg(out)
        .output()
        .unwrap()
}

/// The reference rig edited as JSON and BIN: what its build says.
fn broken(edit: impl FnOnce(&mut serde_json::Value, &mut Vec<u8>)) -> String {
    let dir = tempfile::tempdir().unwrap();
    let src = edited_sources(dir.path(), Variant::REFERENCE, edit);
    let out = dir.path().join("out.lpk");
    let run = build_cli(&src, &out, 500);
    assert!(!run.status.success(), "a broken rig built");
    assert!(!out.exists(), "a failed build wrote a pack");
    String::from_utf8_lossy(&run.stderr).into_owned()
}

#[test]
fn broken_rigs_are_refused_with_figures() {
    let e = broken(|doc, _| {
        // The face's first morph target loses its last delta.
        let a = doc["meshes"][0]["primitives"][0]["targets"][0]["POSITION"]
            .as_u64()
            .unwrap() as usize;
        doc["accessors"][a]["count"] = serde_json::json!(9408);
    });
    assert!(
        e.contains("morph target jawOpen: 9,408 deltas for 9,409 vertices"),
        "{e}"
    );
    let e = broken(|doc, bin| {
        let a = doc["meshes"][0]["primitives"][0]["indices"]
            .as_u64()
            .unwrap() as usize;
        let view =
            &doc["bufferViews"][doc["accessors"][a]["bufferView"].as_u64().unwrap() as usize];
        let at = view["byteOffset"].as_u64().unwrap() as usize + 4 * 3000;
        bin[at..at + 4].copy_from_slice(&9409u32.to_le_bytes());
    });
    assert!(
        e.contains("index 9,409 at position 3,000 is past the last vertex (9,408)"),
        "{e}"
    );
    // No ANSI colour codes when stderr is not a terminal.
    assert!(!e.contains('\u{1b}'), "{e:?}");
    // A NaN position: which part, which attribute.
    let e = broken(|doc, bin| {
        let a = doc["meshes"][0]["primitives"][0]["attributes"]["POSITION"]
            .as_u64()
            .unwrap() as usize;
        let acc = &doc["accessors"][a];
        let view = &doc["bufferViews"][acc["bufferView"].as_u64().unwrap() as usize];
        let at = view["byteOffset"].as_u64().unwrap_or(0) as usize
            + acc["byteOffset"].as_u64().unwrap_or(0) as usize;
        bin[at..at + 4].copy_from_slice(&f32::NAN.to_le_bytes());
    });
    assert!(
        e.contains("(Face)") && e.contains("its position is not a finite number"),
        "{e}"
    );
    // Morph targets with no names at all: said so, not "no shape browDown_L".
    let e = broken(|doc, _| {
        for m in doc["meshes"].as_array_mut().unwrap() {
            if let Some(x) = m.get_mut("extras").and_then(|x| x.as_object_mut()) {
                x.remove("targetNames");
            }
        }
        for a in doc["accessors"].as_array_mut().unwrap() {
            a.as_object_mut().unwrap().remove("name");
        }
    });
    assert!(e.contains("morph targets have no names"), "{e}");
}

#[test]
fn a_truncated_glb_says_how_much_is_missing() {
    let dir = tempfile::tempdir().unwrap();
    let path = gltf_writer::write(gltf_writer::demo(SHAPES), Variant::REFERENCE, dir.path());
    let bytes = std::fs::read(&path).unwrap();
    let cut = bytes.len() * 3 / 5;
    std::fs::write(&path, &bytes[..cut]).unwrap();
    let src = sources(dir.path(), &path, Some("cm"));
    let e = build_with(&src, 500, None).err().unwrap().to_string();
    let said = format!(
        "truncated GLB: the header says {} bytes, the file has {}",
        thousands(bytes.len()),
        thousands(cut)
    );
    assert!(e.contains(&said), "{e}\nwanted: {said}");
}

#[test]
fn a_missing_external_buffer_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let path = gltf_writer::write(
        gltf_writer::demo(SHAPES),
        Variant {
            container: Container::External,
            ..Variant::REFERENCE
        },
        dir.path(),
    );
    std::fs::remove_file(dir.path().join("rig.bin")).unwrap();
    let src = sources(dir.path(), &path, Some("cm"));
    let e = build_with(&src, 500, None).err().unwrap().to_string();
    assert!(e.contains("rig.gltf") && e.contains("\"rig.bin\""), "{e}");
}

#[test]
fn a_part_no_rule_knows_is_named_not_dropped_silently() {
    // Rename the teeth's material: the default mapping no longer knows it.
    let dir = tempfile::tempdir().unwrap();
    let src = edited_sources(dir.path(), Variant::REFERENCE, |doc, _| {
        doc["materials"][3]["name"] = serde_json::json!("Material.003");
    });
    let run = build_cli(&src, &dir.path().join("a.lpk"), 500);
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "{stderr}");
    assert!(
        stderr.contains("Material.003") && stderr.contains("left out"),
        "{stderr}"
    );
    // Named in character.toml, the part is back as teeth.
    let text = std::fs::read_to_string(dir.path().join("character.toml")).unwrap();
    std::fs::write(
        dir.path().join("character.toml"),
        format!("{text}\n[parts]\n\"Material.003\" = \"teeth\"\n"),
    )
    .unwrap();
    let with = build_with(&src, 4000, None).unwrap();
    assert!(
        with.bytes == reference().bytes,
        "the named part does not restore the pack"
    );
}

/// `v` written, its JSON edited, built at 4,000 samples.
fn build_edited(v: Variant, edit: impl FnOnce(&mut serde_json::Value)) -> Result<Built, String> {
    let dir = tempfile::tempdir().unwrap();
    let src = edited_sources(dir.path(), v, |doc, _| edit(doc));
    build_with(&src, 4000, None).map_err(|e| e.to_string())
}

#[test]
fn required_extensions_are_read_ignored_or_named() {
    // One that changes only what the compiler does not take from a rig.
    let unlit = build_edited(Variant::REFERENCE, |doc| {
        doc["extensionsUsed"] = serde_json::json!(["KHR_materials_unlit"]);
        doc["extensionsRequired"] = serde_json::json!(["KHR_materials_unlit"]);
        doc["materials"][0]["extensions"] = serde_json::json!({"KHR_materials_unlit": {}});
    })
    .unwrap();
    assert!(
        unlit.bytes == reference().bytes,
        "an unlit material changed the pack"
    );
    // Compressed geometry: the extension is named, with what to do.
    let e = build_edited(Variant::REFERENCE, |doc| {
        doc["extensionsUsed"] = serde_json::json!(["KHR_draco_mesh_compression"]);
        doc["extensionsRequired"] = serde_json::json!(["KHR_draco_mesh_compression"]);
    })
    .err()
    .expect("a Draco rig built");
    assert!(
        e.contains("requires the glTF extension KHR_draco_mesh_compression")
            && e.contains("without Draco"),
        "{e}"
    );
    // Integer positions in a file that does not require quantization are
    // not glTF 2.0: said, not read as floats.
    let e = build_edited(
        Variant {
            quantized: true,
            ..Variant::REFERENCE
        },
        |doc| {
            let o = doc.as_object_mut().unwrap();
            o.remove("extensionsRequired");
            o.remove("extensionsUsed");
        },
    )
    .err()
    .expect("integer positions without KHR_mesh_quantization built");
    assert!(
        e.contains("POSITION is UNSIGNED_SHORT Vec3")
            && e.contains("FLOAT")
            && e.contains("KHR_mesh_quantization"),
        "{e}"
    );
}

#[test]
fn a_rig_posed_by_default_weights_is_said_and_built_from_its_base() {
    let dir = tempfile::tempdir().unwrap();
    let src = edited_sources(dir.path(), Variant::REFERENCE, |doc, _| {
        // The mesh says jawOpen 0.3; the node overrides it with 0.5 and a
        // blink.
        let mut weights = vec![0.0; SHAPES.len()];
        weights[0] = 0.3;
        doc["meshes"][0]["weights"] = serde_json::json!(weights);
        weights[0] = 0.5;
        weights[3] = -0.25;
        doc["nodes"][0]["weights"] = serde_json::json!(weights);
    });
    let run = build_cli(&src, &dir.path().join("a.lpk"), 4000);
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "{stderr}");
    assert!(
        stderr.contains("default morph weights are not zero (jawOpen 0.50, eyeBlink_L -0.25)"),
        "{stderr}"
    );
    // The face is the base mesh's: the pack is the reference's.
    let built = build_with(&src, 4000, None).unwrap();
    assert!(
        built.bytes == reference().bytes,
        "the default weights changed the pack"
    );
}

#[test]
fn copies_of_a_vertex_a_rounding_error_apart_are_one_vertex() {
    // Bit-identical welding left such a rig's seams open: its build
    // stopped with "sample ... has no feature region near enough".
    let built = build_variant(
        Variant {
            seams_apart: true,
            ..Variant::REFERENCE
        },
        Some("cm"),
    )
    .unwrap();
    assert_same_samples("seams a rounding error apart", &built);
    // Samples that lie as near one lip as the other may bind to either,
    // which moves the error before residuals; after them it is the same.
    let (pa, pb) = (
        &reference().report.characters[0].poses,
        &built.report.characters[0].poses,
    );
    for (x, y) in pa.iter().zip(pb) {
        assert!(
            y.max_error_with_residuals_mm <= x.max_error_with_residuals_mm + 0.05,
            "pose {}: {} mm after residuals, the demo rig gives {}",
            x.name,
            y.max_error_with_residuals_mm,
            x.max_error_with_residuals_mm
        );
    }
}

fn thousands(v: usize) -> String {
    let s = v.to_string();
    let mut out = String::new();
    for (i, c) in s.chars().enumerate() {
        if i > 0 && (s.len() - i).is_multiple_of(3) {
            out.push(',');
        }
        out.push(c);
    }
    out
}

/// The demo rig's eyeballs have a cornea bulge over an inner iris ball
/// (ICT's): each is found with its centre inside the sclera, looking
/// forward, the cornea clear inside a limbus of about 28 degrees, a pupil
/// at the centre of the iris and the inside of the eyeball dark.
#[test]
fn the_demo_rigs_eyes_are_found_with_a_clear_cornea() {
    use lianpu_content::eyes::{self, Zone};
    use lianpu_content::rig::{LoadOptions, Rig, Surface, Units};
    let opts = LoadOptions {
        units: Some(Units::Centimetres),
        ..LoadOptions::default()
    };
    let rig = Rig::load(&rig_path(), &opts).unwrap();
    let pos = rig.positions();
    let found = eyes::find(&rig, &pos);
    assert_eq!(found.len(), 2, "{found:?}");
    for eye in &found {
        // A human eyeball is about 24 mm across.
        assert!((1.0..1.8).contains(&eye.radius), "{eye:?}");
        assert!(eye.axis.z > 0.95, "looks forward: {eye:?}");
        let limbus = eye.limbus_degrees();
        assert!((20.0..35.0).contains(&limbus), "limbus at {limbus} degrees");
        // On the cornea's bulge (11% of the radius out, in front).
        let front = eye.centre + eye.axis * eye.radius * 1.08;
        assert!(eye.is_cornea(Surface::Sclera, front));
        assert_eq!(eye.zone(Surface::Iris, front), Zone::Pupil);
        let at = |deg: f32| {
            let side = eye.axis.cross(glam::Vec3::Y).normalize();
            let d = eye.axis * deg.to_radians().cos() + side * deg.to_radians().sin();
            eye.centre + d * eye.radius
        };
        assert_eq!(eye.zone(Surface::Iris, at(0.7 * limbus)), Zone::Iris);
        assert_eq!(eye.zone(Surface::Iris, at(limbus + 5.0)), Zone::White);
        assert!(!eye.is_cornea(Surface::Sclera, at(limbus + 5.0)));
        assert_eq!(eye.zone(Surface::Sclera, at(limbus + 5.0)), Zone::White);
        assert_eq!(eye.zone(Surface::Sclera, at(170.0)), Zone::Pupil);
        assert!(!eye.is_cornea(Surface::Iris, front));
    }
}

#[test]
fn primitives_that_share_a_material_are_said_and_told_apart_by_index() {
    // gltf-transform dedup gives the scalp and the whites of the eyes the
    // face's material (they look alike): each was painted as face, and
    // the build said nothing.
    let dir = tempfile::tempdir().unwrap();
    let src = edited_sources(dir.path(), Variant::REFERENCE, |doc, _| {
        let face = doc["materials"]
            .as_array()
            .unwrap()
            .iter()
            .position(|m| m["name"] == "Face")
            .unwrap();
        for p in doc["meshes"][0]["primitives"].as_array_mut().unwrap() {
            let m = p["material"].as_u64().unwrap() as usize;
            if [1, 4, 6].contains(&m) {
                p["material"] = serde_json::json!(face);
            }
        }
    });
    let run = build_cli(&src, &dir.path().join("a.lpk"), 500);
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "{stderr}");
    assert!(
        stderr.contains("share material \"Face\"")
            // The writer's one mesh is "Head".
            && ["\"Head#0\"", "\"Head#1\"", "\"Head#4\"", "\"Head#6\""]
                .iter()
                .all(|k| stderr.contains(k))
            && stderr.contains("[parts]"),
        "{stderr}"
    );
    // Named by primitive in character.toml, the parts are what they were.
    let text = std::fs::read_to_string(dir.path().join("character.toml")).unwrap();
    std::fs::write(
        dir.path().join("character.toml"),
        format!(
            "{text}\n[parts]\n\"Head#1\" = \"head\"\n\"Head#4\" = \"sclera-left\"\n\"Head#6\" = \"sclera-right\"\n"
        ),
    )
    .unwrap();
    let with = build_with(&src, 4000, None).unwrap();
    assert!(
        with.bytes == reference().bytes,
        "the parts named by primitive do not restore the pack"
    );
}

#[test]
fn landmarks_that_no_longer_sit_on_the_face_are_left_out_and_said() {
    // gltf-transform reorder renumbers the vertices but keeps the
    // landmark list as it was: each index then names another vertex, and
    // the brows' motion went to wherever those are, without a word. The
    // same list turned by 20 places does to the loader what that does.
    let dir = tempfile::tempdir().unwrap();
    let src = edited_sources(dir.path(), Variant::REFERENCE, |doc, _| {
        let key = "multiPie68FacePrimitiveVertexIndices";
        let mesh = doc["meshes"]
            .as_array_mut()
            .unwrap()
            .iter_mut()
            .find(|m| m["extras"].get(key).is_some())
            .expect("the reference rig carries its landmarks");
        let list = mesh["extras"][key].as_array_mut().unwrap();
        list.rotate_left(20);
        // Without the source indices, which would find them again.
        mesh["extras"]
            .as_object_mut()
            .unwrap()
            .remove("multiPie68SourceIndices");
    });
    let run = build_cli(&src, &dir.path().join("a.lpk"), 500);
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "{stderr}");
    assert!(
        stderr.contains("face landmarks") && stderr.contains("left out"),
        "{stderr}"
    );
    // The reference's own landmarks pass.
    let run = build_cli(
        &sources(
            dir.path(),
            &gltf_writer::write(gltf_writer::demo(SHAPES), Variant::REFERENCE, dir.path()),
            Some("cm"),
        ),
        &dir.path().join("b.lpk"),
        500,
    );
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "{stderr}");
    assert!(!stderr.contains("face landmarks"), "{stderr}");
}

#[test]
fn a_face_whose_uvs_span_a_corner_of_its_painting_is_said() {
    // gltfpack -vpf on a rig without textures: the face's UVs come out in
    // 0-0.062 (their transform is dropped), and 4.5% of the samples lost
    // their paint without a word.
    let e = {
        let dir = tempfile::tempdir().unwrap();
        let src = edited_sources(dir.path(), Variant::REFERENCE, |doc, bin| {
            let a = doc["meshes"][0]["primitives"][0]["attributes"]["TEXCOORD_0"]
                .as_u64()
                .unwrap() as usize;
            let acc = &doc["accessors"][a];
            assert_eq!(acc["componentType"], 5126);
            let view = &doc["bufferViews"][acc["bufferView"].as_u64().unwrap() as usize];
            let at = view["byteOffset"].as_u64().unwrap_or(0) as usize
                + acc["byteOffset"].as_u64().unwrap_or(0) as usize;
            let stride = view["byteStride"].as_u64().unwrap_or(8) as usize;
            for k in 0..acc["count"].as_u64().unwrap() as usize {
                for c in 0..2 {
                    let o = at + k * stride + 4 * c;
                    let v = f32::from_le_bytes(bin[o..o + 4].try_into().unwrap());
                    bin[o..o + 4].copy_from_slice(&(v * 0.0625).to_le_bytes());
                }
            }
        });
        let run = build_cli(&src, &dir.path().join("a.lpk"), 500);
        String::from_utf8_lossy(&run.stderr).into_owned()
    };
    assert!(
        e.contains("the face's texture coordinates span only") && e.contains("-vtf"),
        "{e}"
    );
}

/// Gives the one scheme of the character in `dir` a painting, `svg`.
fn paint_the_face(dir: &Path, svg: &str) {
    write(dir, "face.svg", svg);
    let toml = std::fs::read_to_string(dir.join("character.toml")).unwrap();
    let toml = toml.replacen("palette = {", "face = \"face.svg\"\npalette = {", 1);
    std::fs::write(dir.join("character.toml"), toml).unwrap();
}

/// Runs `script` (under tests/tools, its packages installed by
/// tests/run.sh) in node with `args`.
fn node_tool(script: &str, args: &[&std::ffi::OsStr]) {
    let tools = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/tools");
    let cli = tools.join(script);
    assert!(
        tools.join("node_modules").exists() && cli.exists(),
        "{script} is missing: (cd content/compiler/tests/tools && npm ci) (tests/run.sh does)"
    );
    let run = std::process::Command::new("node")
        .arg(&cli)
        .args(args)
        .output()
        .expect("node is missing: apt-get install nodejs npm (tests/run.sh does)");
    assert!(
        run.status.success(),
        "{script} {args:?}: {}",
        String::from_utf8_lossy(&run.stderr)
    );
}

/// Runs npm's gltfpack on `input`.
fn gltfpack(input: &Path, output: &Path, flags: &[&str]) {
    let mut args: Vec<&std::ffi::OsStr> = flags.iter().map(|f| f.as_ref()).collect();
    args.extend([
        "-i".as_ref(),
        input.as_os_str(),
        "-o".as_ref(),
        output.as_os_str(),
    ]);
    node_tool("node_modules/gltfpack/cli.js", &args);
}

/// Runs gltf-transform's functions, `steps` in order, on `input`.
fn gltf_transform(input: &Path, output: &Path, steps: &[&str]) {
    let mut args = vec![input.as_os_str(), output.as_os_str()];
    args.extend(steps.iter().map(std::ffi::OsStr::new));
    node_tool("gltf-transform.mjs", &args);
}

/// The demo rig as the real gltfpack 1.3 rewrites it, with a painted
/// scheme. Its default output (no UVs where no texture needs them) is
/// refused naming `-kv`; with `-kv` alone the UVs are quantised into a
/// transform it drops, which is said naming `-vtf`; without `-km` the parts
/// are merged into one primitive, refused naming `-km`; with the materials,
/// float UVs and the extras (the target names) kept, it builds the demo
/// face: samples within 0.1 mm of the demo rig's (14-bit positions),
/// normals within 3° (8-bit), paint coordinates within two texels.
#[test]
fn rigs_the_real_gltfpack_wrote_build_the_demo_face_or_name_its_flag() {
    let dir = tempfile::tempdir().unwrap();
    let rig = gltf_writer::write(gltf_writer::demo(SHAPES), Variant::REFERENCE, dir.path());
    let prepare = |flags: &[&str]| {
        let d = dir.path().join(format!("gltfpack{}", flags.join("")));
        std::fs::create_dir_all(&d).unwrap();
        let out = d.join("rig.glb");
        gltfpack(&rig, &out, flags);
        let src = sources(&d, &out, Some("cm"));
        paint_the_face(
            &d,
            r##"<svg xmlns="http://www.w3.org/2000/svg" width="64" height="64"><rect width="64" height="64" fill="#b3171d"/><rect width="32" height="64" fill="#121214"/></svg>"##,
        );
        (d, src)
    };
    let (_, src) = prepare(&[]);
    let e = build_with(&src, 4000, None)
        .err()
        .expect("a painted scheme on gltfpack's default output (no UVs) is refused")
        .to_string();
    assert!(e.contains("no UVs") && e.contains("-kv"), "{e}");

    let (d, src) = prepare(&["-kv"]);
    let run = build_cli(&src, &d.join("a.lpk"), 500);
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(
        stderr.contains("texture coordinates span only") && stderr.contains("-vtf"),
        "gltfpack -kv: {stderr}"
    );

    // Without -km it merges the face, the back of the head and the eyes
    // into one primitive, whose UVs span two tiles.
    let (_, src) = prepare(&["-kv", "-vtf"]);
    let e = build_with(&src, 4000, None)
        .err()
        .expect("parts merged into one primitive are refused")
        .to_string();
    assert!(
        e.contains("outside its texture tile") && e.contains("-km"),
        "{e}"
    );

    let flags = ["-km", "-kv", "-vtf", "-ke"];
    let (_, src) = prepare(&flags);
    let kept = build_with(&src, 4000, None).unwrap_or_else(|e| panic!("gltfpack {flags:?}: {e}"));
    // Paint coordinates within 1e-3 (two texels of 2,048): a sample's
    // place moves with the quantised positions, and its UV with it.
    let name = format!("gltfpack {flags:?}");
    assert_samples_within(&name, &kept, 1e-2, 3.0, 1e-3);
    // The largest pose error within 0.25 mm: the eyes' turn ("look") moves
    // a quantised eyeball's worst sample by 0.11 mm.
    assert_same_pose_errors(&name, &kept, 0.25);
}

/// The demo rig as gltf-transform 4.5 rewrites it, one command at a time
/// (its functions with the CLI's defaults). Each builds the demo face, or
/// is said or refused naming the option to change.
#[test]
fn rigs_gltf_transform_wrote_build_the_demo_face_or_name_its_option() {
    let dir = tempfile::tempdir().unwrap();
    let rig = gltf_writer::write(gltf_writer::demo(SHAPES), Variant::REFERENCE, dir.path());
    let prepare = |commands: &[&str]| {
        let d = dir.path().join(commands.join("-"));
        std::fs::create_dir_all(&d).unwrap();
        let out = d.join("rig.glb");
        gltf_transform(&rig, &out, commands);
        let src = sources(&d, &out, Some("cm"));
        (d, src)
    };
    let said = |d: &Path, src: &Path| {
        let run = build_cli(src, &d.join("a.lpk"), 500);
        let stderr = String::from_utf8_lossy(&run.stderr).into_owned();
        assert!(run.status.success(), "{stderr}");
        stderr
    };
    // Nothing a face needs changes: the same pack.
    for commands in [&["sparse"][..], &["flatten"]] {
        let (_, src) = prepare(commands);
        let got = build_with(&src, 4000, None).unwrap();
        assert!(
            got.bytes == reference().bytes,
            "gltf-transform {commands:?}: not the demo rig's pack"
        );
    }
    // Vertices renumbered: the same face, and the landmarks found again
    // by their source index.
    for commands in [&["weld"][..], &["unweld"], &["reorder"]] {
        let (d, src) = prepare(commands);
        let stderr = said(&d, &src);
        assert!(
            !stderr.contains("face landmarks"),
            "gltf-transform {commands:?}: {stderr}"
        );
        let got = build_with(&src, 4000, None).unwrap();
        let name = format!("gltf-transform {commands:?}");
        assert_same_samples(&name, &got);
        // reorder sorts the triangles too: a sample whose two best regions
        // fit alike may bind to the other (0.11 mm more on "look").
        assert_same_pose_errors(&name, &got, 0.15);
    }
    // KHR_mesh_quantization: 16-bit positions, 8-bit normals, 12-bit UVs.
    let (_, src) = prepare(&["quantize"]);
    let got = build_with(&src, 4000, None).unwrap();
    assert_samples_within("gltf-transform quantize", &got, 1e-2, 3.0, 1e-3);
    // The eyes' turn ("look") comes out 0.49 mm worse at its worst sample
    // (6.76 against 6.26 mm, rms 0.91 against 0.86), where gltfpack's
    // 14-bit positions stay within 0.25: measured, not understood.
    assert_pose_errors_within("gltf-transform quantize", &got, |pose| {
        if pose == "look" {
            (0.6, 0.06)
        } else {
            (0.25, 0.05)
        }
    });
    // Look-alike materials merged (join runs dedup first): said with the
    // primitives to name, and named they give the same pack.
    for commands in [&["dedup"][..], &["join"]] {
        let (d, src) = prepare(commands);
        let stderr = said(&d, &src);
        assert!(
            stderr.contains("share material") && stderr.contains("[parts]"),
            "gltf-transform {commands:?}: {stderr}"
        );
    }
    // prune removes the UVs no texture reads: a plain face builds and says
    // nothing of UVs; a painted one is refused naming --keep-attributes.
    let (d, src) = prepare(&["prune"]);
    let stderr = said(&d, &src);
    assert!(
        !stderr.contains("texture coordinates"),
        "gltf-transform prune: {stderr}"
    );
    let got = build_with(&src, 4000, None).unwrap();
    assert_samples_within("gltf-transform prune", &got, 1e-3, 1.0, f32::INFINITY);
    paint_the_face(
        &d,
        r##"<svg xmlns="http://www.w3.org/2000/svg" width="64" height="64"><rect width="64" height="64" fill="#b3171d"/></svg>"##,
    );
    let e = build_with(&src, 4000, None)
        .err()
        .expect("a painted scheme on a pruned rig (no UVs) is refused")
        .to_string();
    assert!(
        e.contains("no UVs") && e.contains("--keep-attributes"),
        "{e}"
    );
}
