//! The portrait's framing from the face, not from how its tree was built:
//! the demo rig written out again with every primitive's vertices in the
//! opposite order (as another exporter may lay them out: the compiler then
//! picks other feature points and builds another tree over the same
//! samples) frames the same head to within a pixel at the kiosk's 1080p.

use std::path::Path;

use glam::{Vec2, Vec3, Vec4};
use lianpu_content::build::build;
use lianpu_content::character::Options;
use lianpu_content::Progress;
use lianpu_player::library::{Character, LoadedPack};
use lianpu_player::scene;

/// `glb` with each primitive's vertices in reverse order (every
/// per-vertex accessor of it, morph targets included, reversed in place;
/// its indices renumbered and its triangles listed backwards).
fn reversed_vertices(glb: &[u8]) -> Vec<u8> {
    let json_len = u32::from_le_bytes(glb[12..16].try_into().unwrap()) as usize;
    let json: serde_json::Value = serde_json::from_slice(&glb[20..20 + json_len]).unwrap();
    let bin_start = 20 + json_len + 8;
    let mut out = glb.to_vec();
    let components = |a: &serde_json::Value| match a["type"].as_str().unwrap() {
        "SCALAR" => 1,
        "VEC2" => 2,
        "VEC3" => 3,
        "VEC4" => 4,
        t => panic!("accessor type {t}"),
    };
    let size = |component_type: &serde_json::Value| match component_type.as_u64().unwrap() {
        5126 | 5125 => 4,
        5123 => 2,
        5121 => 1,
        c => panic!("component type {c}"),
    };
    // Where a view (and an offset into it) starts in the file, and its stride.
    let view_at = |view: &serde_json::Value, offset: &serde_json::Value| {
        let v = &json["bufferViews"][view.as_u64().unwrap() as usize];
        let start = bin_start
            + v["byteOffset"].as_u64().unwrap_or(0) as usize
            + offset.as_u64().unwrap_or(0) as usize;
        (start, v["byteStride"].as_u64().map(|s| s as usize))
    };
    let read_index = |bytes: &[u8]| match bytes.len() {
        4 => u32::from_le_bytes(bytes.try_into().unwrap()) as usize,
        2 => u16::from_le_bytes(bytes.try_into().unwrap()) as usize,
        _ => bytes[0] as usize,
    };
    let write_index = |bytes: &mut [u8], i: usize| match bytes.len() {
        4 => bytes.copy_from_slice(&(i as u32).to_le_bytes()),
        2 => bytes.copy_from_slice(&(i as u16).to_le_bytes()),
        _ => bytes[0] = i as u8,
    };
    // Reverses the elements of a per-vertex accessor in place: its dense
    // data, or its sparse entries (renumbered, kept ascending).
    let reverse = |out: &mut Vec<u8>, i: u64| -> usize {
        let a = &json["accessors"][i as usize];
        let count = a["count"].as_u64().unwrap() as usize;
        let elem = components(a) * size(&a["componentType"]);
        if !a["bufferView"].is_null() {
            let (start, stride) = view_at(&a["bufferView"], &a["byteOffset"]);
            let at = |k: usize| start + k * stride.unwrap_or(elem);
            let elems: Vec<Vec<u8>> = (0..count)
                .map(|k| out[at(k)..at(k) + elem].to_vec())
                .collect();
            for (k, e) in elems.iter().rev().enumerate() {
                out[at(k)..at(k) + elem].copy_from_slice(e);
            }
        }
        if let Some(sparse) = a.get("sparse") {
            let n = sparse["count"].as_u64().unwrap() as usize;
            let isize = size(&sparse["indices"]["componentType"]);
            let (istart, _) = view_at(
                &sparse["indices"]["bufferView"],
                &sparse["indices"]["byteOffset"],
            );
            let (vstart, _) = view_at(
                &sparse["values"]["bufferView"],
                &sparse["values"]["byteOffset"],
            );
            let idx: Vec<usize> = (0..n)
                .map(|k| read_index(&out[istart + k * isize..istart + (k + 1) * isize]))
                .collect();
            let vals: Vec<Vec<u8>> = (0..n)
                .map(|k| out[vstart + k * elem..vstart + (k + 1) * elem].to_vec())
                .collect();
            for k in 0..n {
                let from = n - 1 - k;
                write_index(
                    &mut out[istart + k * isize..istart + (k + 1) * isize],
                    count - 1 - idx[from],
                );
                out[vstart + k * elem..vstart + (k + 1) * elem].copy_from_slice(&vals[from]);
            }
        }
        count
    };
    for mesh in json["meshes"].as_array().unwrap() {
        for prim in mesh["primitives"].as_array().unwrap() {
            let mut per_vertex: Vec<u64> = prim["attributes"]
                .as_object()
                .unwrap()
                .values()
                .map(|v| v.as_u64().unwrap())
                .collect();
            for t in prim["targets"].as_array().into_iter().flatten() {
                per_vertex.extend(t.as_object().unwrap().values().map(|v| v.as_u64().unwrap()));
            }
            let mut vertices = 0;
            for a in per_vertex {
                vertices = reverse(&mut out, a);
            }
            let ia = &json["accessors"][prim["indices"].as_u64().unwrap() as usize];
            let (start, _) = view_at(&ia["bufferView"], &ia["byteOffset"]);
            let (count, isize) = (
                ia["count"].as_u64().unwrap() as usize,
                size(&ia["componentType"]),
            );
            let data = &mut out[start..start + count * isize];
            let mut indices: Vec<usize> = data.chunks(isize).map(read_index).collect();
            // Triangles backwards, each keeping its winding.
            indices = indices
                .chunks(3)
                .rev()
                .flatten()
                .map(|&i| vertices - 1 - i)
                .collect();
            for (c, i) in data.chunks_mut(isize).zip(indices) {
                write_index(c, i);
            }
        }
    }
    out
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let target = to.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_dir(&e.path(), &target);
        } else {
            std::fs::copy(e.path(), target).unwrap();
        }
    }
}

/// Guan Yu alone, built from the demo sources with `rig` as the rig's bytes.
fn guan_yu_from(rig: &[u8]) -> Character {
    let demo = Path::new(env!("CARGO_MANIFEST_DIR")).join("../content/sources");
    let dir = tempfile::tempdir().unwrap();
    copy_dir(
        &demo.join("characters/guan-yu"),
        &dir.path().join("characters/guan-yu"),
    );
    copy_dir(&demo.join("poses"), &dir.path().join("poses"));
    copy_dir(&demo.join("audio"), &dir.path().join("audio"));
    let rigs = dir.path().join("rigs/ict-face-light");
    std::fs::create_dir_all(&rigs).unwrap();
    std::fs::write(rigs.join("ict_face_light.glb"), rig).unwrap();
    std::fs::write(
        dir.path().join("pack.toml"),
        "name = \"framing\"\nversion = \"1\"\nsequence = 1\ncreated = \"2026-12-13T00:00:00Z\"\n\
         characters = [\"characters/guan-yu/character.toml\"]\n\n[[attract]]\n\
         character = \"guan-yu\"\nscheme = \"classic\"\nclip = \"ref-15\"\n",
    )
    .unwrap();
    let opts = Options {
        samples: Some(20_000),
        ..Options::default()
    };
    let built = build(dir.path(), &opts, None, &Progress::hidden()).unwrap();
    let pack = LoadedPack::from_bytes(std::sync::Arc::new(built.bytes), "framing", None).unwrap();
    Character::load(&pack, "guan-yu").unwrap()
}

/// Where each of `points` lands in `ch`'s 1920x1080 portrait, in pixels.
fn in_portrait(ch: &Character, points: &[Vec3]) -> Vec<Vec2> {
    let (w, h) = (1920, 1080);
    let camera = scene::framing(ch.head, [0.0; 3], 1.0, w, h);
    points
        .iter()
        .map(|p| {
            let c = camera.view_proj * Vec4::new(p.x, p.y, p.z, 1.0);
            let n = c.truncate() / c.w;
            Vec2::new((n.x * 0.5 + 0.5) * w as f32, (0.5 - n.y * 0.5) * h as f32)
        })
        .collect()
}

#[test]
fn a_face_exported_in_another_vertex_order_frames_the_same() {
    let demo = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../content/sources/rigs/ict-face-light/ict_face_light.glb");
    let glb = std::fs::read(demo).unwrap();
    let reversed = reversed_vertices(&glb);
    assert_ne!(glb, reversed);
    let (a, b) = (guan_yu_from(&glb), guan_yu_from(&reversed));
    // Another tree over the same face: the framing cannot lean on it.
    assert_ne!(a.bounds.0, b.bounds.0, "the two builds made the same tree");
    // The head's box (its centre, crown, chin and sides, one face's
    // points in model space) in each build's portrait.
    let (c, half) = (a.head.centre, a.head.half_height);
    let corners = [
        c,
        c + Vec3::Y * half,
        c - Vec3::Y * half,
        c + Vec3::X * 0.75 * half,
        c - Vec3::X * 0.75 * half,
    ];
    let moved = in_portrait(&a, &corners)
        .iter()
        .zip(in_portrait(&b, &corners))
        .map(|(p, q)| p.distance(q))
        .fold(0.0f32, f32::max);
    eprintln!("the head's box moved {moved:.2} px at 1080p between the two exports");
    assert!(moved <= 1.0, "the head's box moved {moved:.2} px at 1080p");
}
