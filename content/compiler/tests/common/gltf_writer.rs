//! A small glTF 2.0 writer for the rig-variant tests: the demo rig's data,
//! read with the `gltf` crate, written back the ways other exporters lay it
//! out (nodes with TRS or matrices, one mesh per part, external or data-URI
//! buffers, sparse targets, targets named by accessor, other units).
//! Only the specification decides what these files mean.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use base64::Engine as _;
use glam::{Mat3, Mat4, Quat, Vec3};
use serde_json::{json, Value};

/// One primitive of the demo rig, in its file's (world) space.
pub struct Prim {
    pub material: String,
    pub positions: Vec<Vec3>,
    pub normals: Vec<Vec3>,
    pub uvs: Vec<[f32; 2]>,
    pub indices: Vec<u32>,
    /// Per kept target, in `Demo::targets` order.
    pub deltas: Vec<Vec<Vec3>>,
    /// `_SOURCE_INDEX`: each vertex's index in the OBJ it came from.
    pub sources: Vec<u16>,
}

pub struct Demo {
    pub prims: Vec<Prim>,
    pub targets: Vec<String>,
    pub landmarks: Value,
    /// The landmarks as source indices (`multiPie68SourceIndices`).
    pub source_landmarks: Value,
}

/// The demo rig with only the shapes `keep` (in that order), read once.
pub fn demo(keep: &[&str]) -> &'static Demo {
    static DEMO: OnceLock<Demo> = OnceLock::new();
    let d = DEMO.get_or_init(|| {
        let (doc, buffers, _) = gltf::import(super::rig_path()).expect("the demo rig opens");
        let mesh = doc.meshes().next().unwrap();
        let extras: Value = serde_json::from_str(mesh.extras().as_ref().unwrap().get()).unwrap();
        let names: Vec<String> = extras["targetNames"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_str().unwrap().to_owned())
            .collect();
        let wanted: Vec<usize> = keep
            .iter()
            .map(|k| names.iter().position(|n| n == k).expect("demo shape"))
            .collect();
        let prims = mesh
            .primitives()
            .map(|p| {
                let r = p.reader(|b| Some(&buffers[b.index()].0[..]));
                let morphs: Vec<Vec<Vec3>> = r
                    .read_morph_targets()
                    .map(|(pos, _, _)| pos.unwrap().map(Vec3::from).collect())
                    .collect();
                Prim {
                    material: p.material().name().unwrap().to_owned(),
                    positions: r.read_positions().unwrap().map(Vec3::from).collect(),
                    normals: r.read_normals().unwrap().map(Vec3::from).collect(),
                    uvs: r.read_tex_coords(0).unwrap().into_f32().collect(),
                    indices: r.read_indices().unwrap().into_u32().collect(),
                    deltas: wanted.iter().map(|&w| morphs[w].clone()).collect(),
                    sources: {
                        let a = p
                            .get(&gltf::Semantic::Extras("SOURCE_INDEX".into()))
                            .expect("the demo rig's _SOURCE_INDEX");
                        gltf::accessor::Iter::<u16>::new(a, |b| Some(&buffers[b.index()].0[..]))
                            .unwrap()
                            .collect()
                    },
                }
            })
            .collect();
        Demo {
            prims,
            targets: keep.iter().map(|s| s.to_string()).collect(),
            landmarks: extras["multiPie68FacePrimitiveVertexIndices"].clone(),
            source_landmarks: extras["multiPie68SourceIndices"].clone(),
        }
    });
    assert_eq!(d.targets, keep, "one set of shapes per test process");
    d
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Container {
    Glb,
    /// `.gltf` with the buffer in `rig.bin` beside it.
    External,
    /// `.gltf` with the buffer as a base64 data URI.
    DataUri,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Placement {
    /// One root node, no transform.
    Plain,
    /// A node with translation, rotation and non-uniform scale.
    Trs,
    /// A parent with TRS holding a child with a matrix.
    MatrixUnderParent,
    /// Mirrored in x (a negative determinant: winding is clockwise).
    Mirrored,
}

#[derive(Clone, Copy, Debug)]
pub struct Variant {
    pub container: Container,
    pub placement: Placement,
    /// One mesh (and node) per primitive, named by its material, as Blender
    /// and Maya export a rig.
    pub split: bool,
    /// Morph targets as sparse accessors (only the moving vertices stored).
    pub sparse: bool,
    /// Targets named by their accessors instead of `mesh.extras.targetNames`,
    /// in reverse order.
    pub accessor_names_reversed: bool,
    /// Lengths in metres (glTF's unit) instead of the demo's centimetres.
    pub metres: bool,
    /// KHR_mesh_quantization as gltfpack writes it: positions as 16-bit
    /// integers with their scale and offset in the node, normals as
    /// normalised bytes, texture coordinates as normalised 16-bit integers,
    /// morph deltas as plain 16-bit integers in the positions' units (only
    /// with `Placement::Plain`).
    pub quantized: bool,
    /// Each material's base colour texture reads TEXCOORD_1 through a
    /// KHR_texture_transform (TEXCOORD_0 is all zeros), as an atlas does.
    pub texture_transform: bool,
    /// A skinned mesh: its node's own transform (which glTF ignores) is
    /// wrong, and two joints in a hierarchy, weighted per vertex, place it
    /// by their world transforms and inverse bind matrices (only with
    /// `Placement::Plain`).
    pub skinned: bool,
    /// The copies of a vertex at a UV seam lie a rounding error apart (a
    /// few hundredths of a micrometre), as an exporter's arithmetic leaves
    /// them.
    pub seams_apart: bool,
}

/// The transform `Variant::texture_transform` writes: (offset, rotation,
/// scale), and the same as the map from the stored coordinates.
pub const TEXTURE_TRANSFORM: ([f32; 2], f32, [f32; 2]) = ([0.125, -0.25], 0.3, [0.5, 2.0]);

fn texture_transform() -> glam::Affine2 {
    let (offset, rotation, scale) = TEXTURE_TRANSFORM;
    glam::Affine2::from_translation(offset.into())
        * glam::Affine2::from_angle(-rotation)
        * glam::Affine2::from_scale(scale.into())
}

impl Variant {
    pub const REFERENCE: Variant = Variant {
        container: Container::Glb,
        placement: Placement::Plain,
        split: false,
        sparse: false,
        accessor_names_reversed: false,
        metres: false,
        quantized: false,
        texture_transform: false,
        skinned: false,
        seams_apart: false,
    };
}

fn local_and_parent(p: Placement) -> (Option<Value>, Value, Mat4) {
    match p {
        Placement::Plain => (None, json!({}), Mat4::IDENTITY),
        Placement::Trs => {
            let (t, r, s) = (
                Vec3::new(3.0, -20.0, 7.5),
                Quat::from_euler(glam::EulerRot::YXZ, 2.4, -0.7, 0.3),
                Vec3::new(0.5, 2.0, 1.25),
            );
            (
                None,
                json!({"translation": t.to_array(), "rotation": r.to_array(), "scale": s.to_array()}),
                Mat4::from_scale_rotation_translation(s, r, t),
            )
        }
        Placement::MatrixUnderParent => {
            let parent = Mat4::from_rotation_translation(
                Quat::from_rotation_z(1.1),
                Vec3::new(-4.0, 0.0, 12.0),
            );
            let child = Mat4::from_cols_array(&[
                0.0, 0.0, -3.0, 0.0, //
                0.0, 1.5, 0.0, 0.0, //
                2.0, 0.0, 0.0, 0.0, //
                1.0, 2.0, 3.0, 1.0,
            ]);
            let r = Quat::from_rotation_z(1.1);
            (
                Some(json!({"translation": [-4.0, 0.0, 12.0], "rotation": r.to_array()})),
                json!({"matrix": child.to_cols_array()}),
                parent * child,
            )
        }
        Placement::Mirrored => (
            None,
            json!({"scale": [-1.0, 1.0, 1.0]}),
            Mat4::from_scale(Vec3::new(-1.0, 1.0, 1.0)),
        ),
    }
}

struct Bin {
    bytes: Vec<u8>,
    views: Vec<Value>,
    accessors: Vec<Value>,
}

impl Bin {
    fn view(&mut self, data: &[u8]) -> usize {
        while !self.bytes.len().is_multiple_of(4) {
            self.bytes.push(0);
        }
        self.views
            .push(json!({"buffer": 0, "byteOffset": self.bytes.len(), "byteLength": data.len()}));
        self.bytes.extend_from_slice(data);
        self.views.len() - 1
    }

    fn floats(&mut self, items: &[f32], ty: &str, count: usize, extra: Value) -> usize {
        let bytes: Vec<u8> = items.iter().flat_map(|f| f.to_le_bytes()).collect();
        let view = self.view(&bytes);
        let mut a = json!({"bufferView": view, "componentType": 5126, "count": count, "type": ty});
        merge(&mut a, extra);
        self.accessors.push(a);
        self.accessors.len() - 1
    }

    fn vec3(&mut self, v: &[Vec3], extra: Value) -> usize {
        let flat: Vec<f32> = v.iter().flat_map(|p| p.to_array()).collect();
        self.floats(&flat, "VEC3", v.len(), extra)
    }

    fn positions(&mut self, v: &[Vec3]) -> usize {
        let (lo, hi) = v.iter().fold(
            (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
            |(lo, hi), p| (lo.min(*p), hi.max(*p)),
        );
        self.vec3(v, json!({"min": lo.to_array(), "max": hi.to_array()}))
    }

    /// Integer rows (`component` a glTF component type code), each padded
    /// to the 4-byte alignment vertex attributes need (3.6.2.4).
    fn integers(&mut self, rows: &[Vec<i64>], component: u32, ty: &str, extra: Value) -> usize {
        let size = match component {
            5120 | 5121 => 1,
            _ => 2,
        };
        let width = rows.first().map_or(0, |r| r.len()) * size;
        let stride = width.div_ceil(4) * 4;
        let mut bytes = Vec::new();
        for r in rows {
            for &c in r {
                bytes.extend_from_slice(&c.to_le_bytes()[..size]);
            }
            bytes.resize(bytes.len() + stride - width, 0);
        }
        let view = self.view(&bytes);
        self.views[view]["byteStride"] = json!(stride);
        let mut a = json!({"bufferView": view, "componentType": component, "count": rows.len(), "type": ty});
        merge(&mut a, extra);
        self.accessors.push(a);
        self.accessors.len() - 1
    }

    fn indices(&mut self, idx: &[u32]) -> usize {
        let bytes: Vec<u8> = idx.iter().flat_map(|i| i.to_le_bytes()).collect();
        let view = self.view(&bytes);
        self.accessors.push(
            json!({"bufferView": view, "componentType": 5125, "count": idx.len(), "type": "SCALAR"}),
        );
        self.accessors.len() - 1
    }

    /// A sparse VEC3 accessor with no base view: zeros except where stored.
    fn sparse_vec3(&mut self, v: &[Vec3], extra: Value) -> usize {
        let moved: Vec<u32> = (0..v.len() as u32)
            .filter(|&i| v[i as usize] != Vec3::ZERO)
            .collect();
        if moved.is_empty() {
            let mut a = json!({"componentType": 5126, "count": v.len(), "type": "VEC3"});
            merge(&mut a, extra);
            self.accessors.push(a);
            return self.accessors.len() - 1;
        }
        let idx: Vec<u8> = moved.iter().flat_map(|i| i.to_le_bytes()).collect();
        let vals: Vec<u8> = moved
            .iter()
            .flat_map(|&i| v[i as usize].to_array())
            .flat_map(|f| f.to_le_bytes())
            .collect();
        let iv = self.view(&idx);
        let vv = self.view(&vals);
        let mut a = json!({
            "componentType": 5126, "count": v.len(), "type": "VEC3",
            "sparse": {"count": moved.len(),
                       "indices": {"bufferView": iv, "componentType": 5125},
                       "values": {"bufferView": vv}}
        });
        merge(&mut a, extra);
        self.accessors.push(a);
        self.accessors.len() - 1
    }
}

fn merge(a: &mut Value, extra: Value) {
    if let (Some(a), Value::Object(e)) = (a.as_object_mut(), extra) {
        a.extend(e);
    }
}

/// Writes the demo rig as `variant` into `dir`; returns the file to name in
/// `character.toml`.
pub fn write(demo: &Demo, v: Variant, dir: &Path) -> PathBuf {
    let (parent, mut local, mut world) = local_and_parent(v.placement);
    let unit = if v.metres { 0.01 } else { 1.0 };
    // The joints' local transforms and the matrix they place the mesh by.
    let joints = [
        Mat4::from_scale_rotation_translation(
            Vec3::new(1.5, 0.5, 1.0),
            Quat::from_rotation_y(0.8),
            Vec3::new(-4.0, 9.0, 2.0),
        ),
        Mat4::from_rotation_translation(Quat::from_rotation_x(-1.1), Vec3::new(0.0, 12.0, -3.0)),
    ];
    if v.skinned {
        assert_eq!(v.placement, Placement::Plain);
        world = local_and_parent(Placement::Trs).2;
        local = json!({"translation": [100.0, 0.0, 0.0], "skin": 0});
    }
    if v.quantized {
        // The node maps 0..65535 on each axis onto the rig's box.
        assert_eq!(v.placement, Placement::Plain);
        let (lo, hi) = demo.prims.iter().flat_map(|p| &p.positions).fold(
            (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
            |(lo, hi), p| (lo.min(*p * unit), hi.max(*p * unit)),
        );
        let scale = (hi - lo) / 65535.0;
        local = json!({"translation": lo.to_array(), "scale": scale.to_array()});
        world = Mat4::from_scale_rotation_translation(scale, Quat::IDENTITY, lo);
    }
    // Written so that the node's transform puts every vertex back where the
    // demo rig has it.
    let inv = world.inverse();
    let inv_linear = Mat3::from_mat4(inv);
    let mirrored = world.determinant() < 0.0;
    let mut bin = Bin {
        bytes: Vec::new(),
        views: Vec::new(),
        accessors: Vec::new(),
    };
    let order: Vec<usize> = if v.accessor_names_reversed {
        (0..demo.targets.len()).rev().collect()
    } else {
        (0..demo.targets.len()).collect()
    };
    let mut materials = Vec::new();
    let mut prims_json = Vec::new();
    for (pi, p) in demo.prims.iter().enumerate() {
        let pos: Vec<Vec3> = p
            .positions
            .iter()
            .enumerate()
            .map(|(i, &x)| {
                let apart = if v.seams_apart {
                    Vec3::splat(((i % 3) as f32 - 1.0) * 3e-6)
                } else {
                    Vec3::ZERO
                };
                inv.transform_point3(x * unit + apart)
            })
            .collect();
        let nrm: Vec<Vec3> = p
            .normals
            .iter()
            .map(|&n| (Mat3::from_mat4(world).transpose() * n).normalize())
            .collect();
        let mut idx = p.indices.clone();
        if mirrored {
            for t in idx.chunks_exact_mut(3) {
                t.swap(1, 2);
            }
        }
        let uv: Vec<f32> = p.uvs.iter().flatten().copied().collect();
        let (a_pos, a_nrm, a_uv) = if v.quantized {
            let q: Vec<Vec<i64>> = pos
                .iter()
                .map(|p| {
                    p.to_array()
                        .map(|c| c.round().clamp(0.0, 65535.0) as i64)
                        .to_vec()
                })
                .collect();
            let (lo, hi) = q
                .iter()
                .fold(([i64::MAX; 3], [i64::MIN; 3]), |(lo, hi), r| {
                    (
                        [0, 1, 2].map(|k| lo[k].min(r[k])),
                        [0, 1, 2].map(|k| hi[k].max(r[k])),
                    )
                });
            let a_pos = bin.integers(&q, 5123, "VEC3", json!({"min": lo, "max": hi}));
            let n: Vec<Vec<i64>> = nrm
                .iter()
                .map(|n| n.to_array().map(|c| (c * 127.0).round() as i64).to_vec())
                .collect();
            let a_nrm = bin.integers(&n, 5120, "VEC3", json!({"normalized": true}));
            let a_uv = if uv.iter().all(|c| (0.0..=1.0).contains(c)) {
                let t: Vec<Vec<i64>> = p
                    .uvs
                    .iter()
                    .map(|t| t.map(|c| (c * 65535.0).round() as i64).to_vec())
                    .collect();
                bin.integers(&t, 5123, "VEC2", json!({"normalized": true}))
            } else {
                bin.floats(&uv, "VEC2", p.uvs.len(), json!({}))
            };
            (a_pos, a_nrm, a_uv)
        } else {
            (
                bin.positions(&pos),
                bin.vec3(&nrm, json!({})),
                bin.floats(&uv, "VEC2", p.uvs.len(), json!({})),
            )
        };
        let a_idx = bin.indices(&idx);
        let targets: Vec<Value> = order
            .iter()
            .map(|&k| {
                let d: Vec<Vec3> = p.deltas[k]
                    .iter()
                    .map(|&d| inv_linear * (d * unit))
                    .collect();
                let name = json!({"name": format!("{}/{}", p.material, demo.targets[k])});
                let a = if v.sparse {
                    bin.sparse_vec3(&d, name)
                } else if v.quantized {
                    // As gltfpack writes them: plain SHORT, in the units of
                    // the quantised positions (KHR_mesh_quantization).
                    let q: Vec<Vec<i64>> = d
                        .iter()
                        .map(|d| {
                            d.to_array()
                                .map(|c| {
                                    assert!(c.abs() < 32767.0, "a delta of {c} units");
                                    c.round() as i64
                                })
                                .to_vec()
                        })
                        .collect();
                    bin.integers(&q, 5122, "VEC3", name)
                } else {
                    bin.vec3(&d, name)
                };
                json!({"POSITION": a})
            })
            .collect();
        let a_src = {
            let s: Vec<Vec<i64>> = p.sources.iter().map(|&s| vec![s as i64]).collect();
            bin.integers(&s, 5123, "SCALAR", json!({}))
        };
        let mut attributes = json!({
            "POSITION": a_pos, "NORMAL": a_nrm, "TEXCOORD_0": a_uv, "_SOURCE_INDEX": a_src
        });
        if v.skinned {
            let n = p.positions.len();
            let js: Vec<Vec<i64>> = (0..n).map(|_| vec![0, 1, 0, 0]).collect();
            attributes["JOINTS_0"] = json!(bin.integers(&js, 5121, "VEC4", json!({})));
            // By position, as a painted weight map gives them: the copies
            // of a vertex at a UV seam weigh alike.
            let ws: Vec<f32> = p
                .positions
                .iter()
                .flat_map(|q| {
                    let w = (q.x * 2.0).floor().rem_euclid(11.0) / 10.0;
                    [w, 1.0 - w, 0.0, 0.0]
                })
                .collect();
            attributes["WEIGHTS_0"] = json!(bin.floats(&ws, "VEC4", n, json!({})));
        }
        let mut material = json!({"name": p.material});
        if v.texture_transform {
            let from = texture_transform().inverse();
            let stored: Vec<f32> = p
                .uvs
                .iter()
                .flat_map(|&t| from.transform_point2(t.into()).to_array())
                .collect();
            attributes["TEXCOORD_0"] =
                json!(bin.floats(&vec![0.0; stored.len()], "VEC2", p.uvs.len(), json!({})));
            attributes["TEXCOORD_1"] = json!(bin.floats(&stored, "VEC2", p.uvs.len(), json!({})));
            let (offset, rotation, scale) = TEXTURE_TRANSFORM;
            material["pbrMetallicRoughness"] = json!({"baseColorTexture": {
                "index": 0, "texCoord": 1,
                "extensions": {"KHR_texture_transform": {"offset": offset, "rotation": rotation, "scale": scale}}
            }});
        }
        materials.push(material);
        prims_json.push(json!({
            "attributes": attributes,
            "indices": a_idx, "material": pi, "targets": targets,
        }));
    }
    let names: Vec<&str> = order.iter().map(|&k| demo.targets[k].as_str()).collect();
    let extras = |with_landmarks: bool| {
        let mut e = json!({});
        if !v.accessor_names_reversed {
            e["targetNames"] = json!(names);
        }
        if with_landmarks {
            e["multiPie68FacePrimitiveVertexIndices"] = demo.landmarks.clone();
            e["multiPie68SourceIndices"] = demo.source_landmarks.clone();
        }
        e
    };
    let meshes: Vec<Value> = if v.split {
        prims_json
            .into_iter()
            .zip(&demo.prims)
            .map(|(p, d)| json!({"name": d.material, "primitives": [p], "extras": extras(d.material == "Face")}))
            .collect()
    } else {
        vec![json!({"name": "Head", "primitives": prims_json, "extras": extras(true)})]
    };
    let mut nodes: Vec<Value> = Vec::new();
    let mut roots = Vec::new();
    let parent_index = parent.map(|p| {
        nodes.push(p);
        roots.push(0);
        0usize
    });
    let mut children = Vec::new();
    for (m, mesh) in meshes.iter().enumerate() {
        let mut n = local.clone();
        n["mesh"] = json!(m);
        n["name"] = mesh["name"].clone();
        nodes.push(n);
        children.push(nodes.len() - 1);
    }
    match parent_index {
        Some(pi) => nodes[pi]["children"] = json!(children),
        None => roots = children,
    }
    let mut skins = Vec::new();
    if v.skinned {
        let first = nodes.len();
        let [a, b] = joints.map(|m| {
            let (scale, rotation, translation) = m.to_scale_rotation_translation();
            json!({"scale": scale.to_array(), "rotation": rotation.to_array(), "translation": translation.to_array()})
        });
        nodes.push(a);
        nodes.push(b);
        nodes[first]["children"] = json!([first + 1]);
        roots.push(first);
        // Each joint's world transform times its inverse bind matrix is
        // the mesh's placement.
        let ibm: Vec<f32> = [joints[0], joints[0] * joints[1]]
            .iter()
            .flat_map(|g| (g.inverse() * world).to_cols_array())
            .collect();
        let a = bin.floats(&ibm, "MAT4", 2, json!({}));
        skins.push(json!({"joints": [first, first + 1], "inverseBindMatrices": a}));
    }
    let mut doc = json!({
        "asset": {"version": "2.0", "generator": "lianpu tests gltf_writer"},
        "scene": 0,
        "scenes": [{"nodes": roots}],
        "nodes": nodes,
        "meshes": meshes,
        "materials": materials,
        "accessors": bin.accessors,
        "bufferViews": bin.views,
        "buffers": [{"byteLength": bin.bytes.len()}],
    });
    if !skins.is_empty() {
        doc["skins"] = json!(skins);
    }
    if v.texture_transform {
        doc["extensionsUsed"] = json!(["KHR_texture_transform"]);
        doc["textures"] = json!([{"source": 0}]);
        doc["images"] = json!([{"uri": "paint.png"}]);
    }
    if v.quantized {
        doc["extensionsUsed"] = json!(["KHR_mesh_quantization"]);
        doc["extensionsRequired"] = json!(["KHR_mesh_quantization"]);
    }
    std::fs::create_dir_all(dir).unwrap();
    match v.container {
        Container::Glb => {
            let path = dir.join("rig.glb");
            std::fs::write(&path, glb(&doc, &bin.bytes)).unwrap();
            path
        }
        Container::External => {
            std::fs::write(dir.join("rig.bin"), &bin.bytes).unwrap();
            doc["buffers"][0]["uri"] = json!("rig.bin");
            let path = dir.join("rig.gltf");
            std::fs::write(&path, serde_json::to_vec(&doc).unwrap()).unwrap();
            path
        }
        Container::DataUri => {
            let b64 = base64::engine::general_purpose::STANDARD.encode(&bin.bytes);
            doc["buffers"][0]["uri"] = json!(format!("data:application/octet-stream;base64,{b64}"));
            let path = dir.join("rig.gltf");
            std::fs::write(&path, serde_json::to_vec(&doc).unwrap()).unwrap();
            path
        }
    }
}

/// A binary glTF: header, JSON chunk (space-padded), BIN chunk.
pub fn glb(doc: &Value, bin: &[u8]) -> Vec<u8> {
    let mut json = serde_json::to_vec(doc).unwrap();
    while !json.len().is_multiple_of(4) {
        json.push(b' ');
    }
    let mut bin = bin.to_vec();
    while !bin.len().is_multiple_of(4) {
        bin.push(0);
    }
    let total = 12 + 8 + json.len() + 8 + bin.len();
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(total as u32).to_le_bytes());
    out.extend_from_slice(&(json.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&json);
    out.extend_from_slice(&(bin.len() as u32).to_le_bytes());
    out.extend_from_slice(b"BIN\0");
    out.extend_from_slice(&bin);
    out
}
