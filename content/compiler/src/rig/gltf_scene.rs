//! A glTF 2.0 rig as the specification has it: every mesh primitive of the
//! default scene, in world space, with morph targets mapped by name.

use std::collections::HashMap;
use std::path::Path;

use glam::{Affine2, Mat3, Mat4, Vec2, Vec3};
use gltf::mesh::Mode;

use super::accessor::{self, Attribute, Unreadable};
use super::roles::{LoadOptions, Role};
use super::{n, Rig, Surface, Vertex};
use crate::error::{Result, SourceError};

fn err(path: &Path, item: impl Into<String>, msg: impl Into<String>) -> SourceError {
    SourceError::new(path, item, msg)
}

/// A GLB whose header or chunks promise more bytes than the file has.
fn check_glb_lengths(path: &Path, bytes: &[u8]) -> Result<()> {
    if bytes.len() < 12 || &bytes[..4] != b"glTF" {
        return Ok(());
    }
    let u32_at = |o: usize| {
        bytes
            .get(o..o + 4)
            .map(|b| u32::from_le_bytes(b.try_into().unwrap()) as usize)
    };
    let total = u32_at(8).unwrap_or(0);
    if total > bytes.len() {
        return Err(err(
            path,
            "GLB",
            format!(
                "not a valid glTF 2.0 file: truncated GLB: the header says {} bytes, the file has {}",
                n(total),
                n(bytes.len())
            ),
        ));
    }
    let mut at = 12;
    while at + 8 <= total {
        let len = u32_at(at).unwrap_or(0);
        let kind = if bytes[at + 4..at + 8] == *b"JSON" {
            "JSON"
        } else {
            "BIN"
        };
        if at + 8 + len > total {
            return Err(err(
                path,
                "GLB",
                format!(
                    "not a valid glTF 2.0 file: truncated GLB: the {kind} chunk at byte {} says {} bytes, {} remain",
                    n(at),
                    n(len),
                    n(total - at - 8)
                ),
            ));
        }
        at += 8 + len;
    }
    Ok(())
}

/// A primitive taken into the rig, before the targets are merged by name.
struct Piece {
    first_vertex: usize,
    vertex_count: usize,
    /// Per target name: deltas in world space.
    targets: Vec<(String, Vec<Vec3>)>,
}

/// The file's buffers, and whether it requires KHR_mesh_quantization (its
/// attributes may then be integers).
struct Buffers {
    data: Vec<gltf::buffer::Data>,
    quantized: bool,
}

pub fn load(path: &Path, bytes: &[u8], opts: &LoadOptions) -> Result<Rig> {
    check_glb_lengths(path, bytes)?;
    let gltf = gltf::Gltf::from_slice_without_validation(bytes)
        .map_err(|e| err(path, "glTF", format!("not a valid glTF 2.0 file: {e}")))?;
    let base = path.parent().unwrap_or(Path::new("."));
    let mut blob = gltf.blob.clone();
    let doc = validated(path, gltf.document)?;
    let quantized = doc
        .extensions_required()
        .any(|e| e == "KHR_mesh_quantization");
    let mut buffers = Vec::new();
    for b in doc.buffers() {
        let what = match b.source() {
            gltf::buffer::Source::Bin => "the GLB's BIN chunk".to_owned(),
            gltf::buffer::Source::Uri(u) if u.starts_with("data:") => "a data URI".to_owned(),
            gltf::buffer::Source::Uri(u) => format!("{u:?}"),
        };
        let item = format!("buffer {} ({what})", b.index());
        let data = gltf::buffer::Data::from_source_and_blob(b.source(), Some(base), &mut blob)
            .map_err(|e| err(path, &item, format!("cannot be read: {e}")))?;
        if data.len() < b.length() {
            return Err(err(
                path,
                item,
                format!(
                    "holds {} bytes, the file says {}",
                    n(data.len()),
                    n(b.length())
                ),
            ));
        }
        buffers.push(data);
    }
    let buffers = Buffers {
        data: buffers,
        quantized,
    };

    // The default scene, else the first; a file with no scene at all is a
    // library of meshes: take every root node.
    let roots: Vec<gltf::Node> = match doc.default_scene().or_else(|| doc.scenes().next()) {
        Some(s) => s.nodes().collect(),
        None => {
            let children: std::collections::HashSet<usize> = doc
                .nodes()
                .flat_map(|n| n.children().map(|c| c.index()))
                .collect();
            doc.nodes()
                .filter(|n| !children.contains(&n.index()))
                .collect()
        }
    };
    let worlds = world_matrices(path, &doc)?;
    let mut instances = Vec::new();
    let mut seen = std::collections::HashSet::new();
    let mut stack: Vec<gltf::Node> = roots;
    while let Some(node) = stack.pop() {
        if !seen.insert(node.index()) {
            continue;
        }
        if let Some(mesh) = node.mesh() {
            let place = match node.skin() {
                // A skinned mesh ignores its node's transform (3.7.3.3): its
                // joints place it, here at the pose the file holds them in.
                Some(skin) => Place::Skinned(joint_matrices(path, &skin, &worlds, &buffers)?),
                None => Place::Rigid(worlds[node.index()]),
            };
            instances.push((node.clone(), mesh, place));
        }
        stack.extend(node.children());
    }
    instances.sort_by_key(|(node, _, _)| node.index());
    if instances.is_empty() {
        return Err(err(path, "glTF", "its scene holds no mesh"));
    }

    let mut vertices = Vec::new();
    let mut triangles = Vec::new();
    let mut pieces = Vec::new();
    let mut warnings = Vec::new();
    let mut landmarks = Vec::new();
    #[allow(clippy::type_complexity)]
    let mut unrecognised: Vec<(String, String, Vec<Vertex>, Vec<[u32; 3]>, Piece)> = Vec::new();
    let mut have_face = false;
    // Per material: the primitives that took their role from its name.
    let mut by_material: std::collections::BTreeMap<String, Vec<(String, Role)>> =
        Default::default();
    for (node, mesh, place) in &instances {
        let mesh_name = mesh.name().unwrap_or("");
        let node_name = node.name().unwrap_or("");
        let extras = extras_of(mesh.extras());
        let names = target_names(mesh, &extras);
        if let Some(posed) = posed_by_default(node, mesh, &names) {
            warnings.push(format!(
                "mesh {mesh_name:?} (node {node_name:?}): its default morph weights are not \
                 zero ({posed}), so glTF viewers show it posed; the neutral face here is its \
                 base mesh, every weight 0, and each pose's weights are its own"
            ));
        }
        let mut face_range: Option<(usize, usize)> = None;
        let mut face_sources: Option<Vec<u32>> = None;
        for prim in mesh.primitives() {
            let material = prim.material().name().unwrap_or("");
            let item = format!(
                "mesh {:?} (node {:?}) primitive {} (material {:?})",
                mesh_name,
                node_name,
                prim.index(),
                material
            );
            // `[parts]` may name one primitive as MESH#INDEX. The mesh's
            // and node's names say what a primitive is only when it is the
            // mesh's one primitive; among several, the material tells them
            // apart.
            let key = format!("{mesh_name}#{}", prim.index());
            let role = if let Some(&r) = opts.parts.get(&key) {
                Some(r)
            } else {
                let role = if mesh.primitives().len() == 1 {
                    opts.role(&[material, mesh_name, node_name])
                } else {
                    opts.role(&[material])
                };
                if let Some(r) = role.filter(|_| !material.is_empty()) {
                    by_material
                        .entry(material.to_owned())
                        .or_default()
                        .push((key, r));
                }
                role
            };
            if role == Some(Role::Ignore) {
                continue;
            }
            let mode = prim.mode();
            if matches!(
                mode,
                Mode::Points | Mode::Lines | Mode::LineLoop | Mode::LineStrip
            ) {
                warnings.push(format!(
                    "{item}: left out, it draws {mode:?}, not triangles"
                ));
                continue;
            }
            let (mut vs, mut ts, piece) =
                read_primitive(path, &item, &prim, &buffers, &names, place, role)?;
            let first = vertices.len();
            match role {
                Some(r) => {
                    if r == Role::Face {
                        have_face = true;
                        if face_range.is_none() {
                            face_range = Some((first, vs.len()));
                            face_sources = source_indices(&prim, &buffers);
                        }
                    }
                    shift(&mut ts, first);
                    vertices.append(&mut vs);
                    triangles.append(&mut ts);
                    pieces.push(Piece {
                        first_vertex: first,
                        ..piece
                    });
                }
                None => {
                    let key = [material, mesh_name, node_name]
                        .into_iter()
                        .find(|s| !s.is_empty())
                        .unwrap_or("")
                        .to_owned();
                    unrecognised.push((item, key, vs, ts, piece))
                }
            }
        }
        if let Some((start, len)) = face_range {
            let listed = |key: &str| extras.get(key).and_then(|v| v.as_array());
            // By source index first: tools that renumber vertices
            // (gltf-transform weld, unweld, reorder) keep a custom
            // attribute with its vertex, but not the primitive's indices.
            let found = match (listed("multiPie68SourceIndices"), &face_sources) {
                (Some(list), Some(sources)) => by_source(list, sources),
                _ => None,
            };
            if let Some(found) = found {
                landmarks.extend(found.into_iter().map(|i| (start + i) as u32));
            } else if let Some(list) = listed("multiPie68FacePrimitiveVertexIndices") {
                for (k, v) in list.iter().enumerate() {
                    let i = v.as_u64().unwrap_or(u64::MAX);
                    if i >= len as u64 {
                        return Err(err(
                            path,
                            format!("mesh {mesh_name:?}, landmark {k}"),
                            format!("vertex {i} is not a vertex of the face primitive"),
                        ));
                    }
                    landmarks.push((start as u64 + i) as u32);
                }
            }
        }
    }
    // A rig that names no part as the face: its largest unrecognised part is
    // the face. Every other unrecognised part is left out, by name.
    if !have_face {
        if let Some(k) = (0..unrecognised.len()).max_by_key(|&k| unrecognised[k].3.len()) {
            let (item, key, mut vs, mut ts, piece) = unrecognised.swap_remove(k);
            warnings.push(format!(
                "{item}: no rule says what part of the face it is; taken as the face, \
                 the largest such part (to say so: [parts] {key:?} = \"face\" in character.toml)"
            ));
            for v in &mut vs {
                v.surface = Surface::Face;
                v.part = lianpu_format::features::Part::Skin;
            }
            let first = vertices.len();
            shift(&mut ts, first);
            vertices.append(&mut vs);
            triangles.append(&mut ts);
            pieces.push(Piece {
                first_vertex: first,
                ..piece
            });
        }
    }
    for (item, key, ..) in &unrecognised {
        warnings.push(format!(
            "{item}: left out, no rule says what part of the face it is; to keep it, \
             add [parts] {key:?} = \"head\" to character.toml (or one of {})",
            super::roles::ROLE_NAMES
        ));
    }
    // Tools that merge look-alike materials (gltf-transform dedup, join)
    // give the scalp and the whites of the eyes the face's material: each
    // is then painted as face. Said, with the keys that tell them apart.
    for (material, prims) in &by_material {
        if prims.len() > 1 && prims.iter().any(|(_, r)| *r != Role::Ignore) {
            let keys: Vec<String> = prims.iter().map(|(k, _)| format!("{k:?}")).collect();
            warnings.push(format!(
                "primitives {} share material {material:?}, so each is taken as the same part \
                 ({:?}); if they are different parts (tools that merge look-alike materials, \
                 such as gltf-transform dedup or join, do this), name each in character.toml's \
                 [parts], e.g. {} = \"head\" (one of {})",
                keys.join(", "),
                prims[0].1,
                keys[prims.len() - 1],
                super::roles::ROLE_NAMES
            ));
        }
    }
    if vertices.is_empty() {
        return Err(err(path, "glTF", "its scene holds no triangles"));
    }

    let mut order: Vec<String> = Vec::new();
    for p in &pieces {
        for (name, _) in &p.targets {
            if !order.contains(name) {
                order.push(name.clone());
            }
        }
    }
    let index: HashMap<&str, usize> = order
        .iter()
        .enumerate()
        .map(|(i, s)| (s.as_str(), i))
        .collect();
    let mut targets: Vec<(String, Vec<Vec3>)> = order
        .iter()
        .map(|s| (s.clone(), vec![Vec3::ZERO; vertices.len()]))
        .collect();
    for p in pieces {
        for (name, deltas) in p.targets {
            let t = &mut targets[index[name.as_str()]].1;
            t[p.first_vertex..p.first_vertex + p.vertex_count].copy_from_slice(&deltas);
        }
    }
    Ok(Rig {
        vertices,
        triangles,
        targets,
        landmarks,
        dropped_degenerate: 0,
        warnings,
    })
}

/// What to do about a required extension this compiler cannot read; None
/// for one it reads (KHR_mesh_quantization, and KHR_texture_transform
/// among the texture ones) or one that changes only what it does not take
/// from a rig (materials, textures, lights).
fn unreadable_extension(name: &str) -> Option<&'static str> {
    const NOTHING_WE_READ: &[&str] = &[
        "KHR_materials_",
        "KHR_texture_",
        "EXT_texture_",
        "MSFT_texture_",
        "KHR_lights_",
        "KHR_xmp",
    ];
    if name == "KHR_mesh_quantization" || NOTHING_WE_READ.iter().any(|p| name.starts_with(p)) {
        return None;
    }
    Some(match name {
        "KHR_draco_mesh_compression" => {
            "export the rig again without Draco mesh compression (Blender's glTF exporter: \
             Compression off)"
        }
        "EXT_meshopt_compression" | "KHR_meshopt_compression" => {
            "export the rig again without meshopt compression (gltfpack: leave out -c and -cc)"
        }
        "EXT_mesh_gpu_instancing" => "export the rig again with its instances as nodes",
        _ => "export the rig again without it",
    })
}

/// The `gltf` crate's validation, less one rule glTF 2.0 does not have: an
/// accessor with neither a buffer view nor sparse values is all zeros
/// (3.6.2.1), as exporters write morph targets that leave a part still.
fn validated(path: &Path, doc: gltf::Document) -> Result<gltf::Document> {
    use gltf::json::validation::{Error, Validate};
    let root = doc.into_json();
    for ext in &root.extensions_required {
        if let Some(advice) = unreadable_extension(ext) {
            return Err(err(
                path,
                "glTF",
                format!(
                    "requires the glTF extension {ext}, which lianpu-content cannot read: {advice}"
                ),
            ));
        }
    }
    let mut errors = Vec::new();
    root.validate(&root, gltf::json::Path::new, &mut |p, e| {
        errors.push((p(), e))
    });
    errors.retain(|(p, e)| {
        let zeros = matches!(e, Error::Missing)
            && p.as_str().starts_with("accessors[")
            && p.as_str().ends_with("].bufferView");
        // Read here, or nothing this compiler takes from the file.
        let required =
            matches!(e, Error::Unsupported) && p.as_str().starts_with("extensionsRequired[");
        !zeros && !required
    });
    if !errors.is_empty() {
        let list: Vec<String> = errors.iter().map(|(p, e)| format!("{p}: {e}")).collect();
        return Err(err(
            path,
            "glTF",
            format!(
                "not a valid glTF 2.0 file: invalid glTF: {}",
                list.join("; ")
            ),
        ));
    }
    Ok(gltf::Document::from_json_without_validation(root))
}

fn shift(ts: &mut [[u32; 3]], by: usize) {
    for t in ts {
        for i in t {
            *i += by as u32;
        }
    }
}

fn extras_of(e: &gltf::json::Extras) -> serde_json::Value {
    e.as_ref()
        .and_then(|r| serde_json::from_str(r.get()).ok())
        .unwrap_or(serde_json::Value::Null)
}

/// Morph target names: `mesh.extras.targetNames` (the convention Blender
/// and three.js use), else each target's POSITION accessor name (the part
/// after the last '/'), else `target0`, `target1`...
/// The non-zero default weights of `node`'s mesh (the node's own weights
/// override the mesh's, 3.7.2.3), named, largest first; None when all are 0.
fn posed_by_default(node: &gltf::Node, mesh: &gltf::Mesh, names: &[String]) -> Option<String> {
    let weights = node.weights().or(mesh.weights())?;
    let mut posed: Vec<(f32, String)> = weights
        .iter()
        .zip(names)
        .filter(|(w, _)| **w != 0.0)
        .map(|(w, n)| (*w, n.clone()))
        .collect();
    if posed.is_empty() {
        return None;
    }
    posed.sort_by(|a, b| b.0.abs().total_cmp(&a.0.abs()));
    let shown: Vec<String> = posed
        .iter()
        .take(4)
        .map(|(w, n)| format!("{n} {w:.2}"))
        .collect();
    let more = posed.len().saturating_sub(4);
    Some(if more > 0 {
        format!("{} and {more} more", shown.join(", "))
    } else {
        shown.join(", ")
    })
}

fn target_names(mesh: &gltf::Mesh, extras: &serde_json::Value) -> Vec<String> {
    if let Some(list) = extras.get("targetNames").and_then(|v| v.as_array()) {
        return list
            .iter()
            .enumerate()
            .map(|(i, s)| {
                s.as_str()
                    .map_or_else(|| format!("target{i}"), str::to_owned)
            })
            .collect();
    }
    let Some(prim) = mesh.primitives().next() else {
        return Vec::new();
    };
    prim.morph_targets()
        .enumerate()
        .map(|(i, t)| {
            t.positions()
                .and_then(|a| a.name().map(str::to_owned))
                .map(|s| s.rsplit('/').next().unwrap_or(&s).to_owned())
                .filter(|s| !s.is_empty())
                .unwrap_or_else(|| format!("target{i}"))
        })
        .collect()
}

/// How a mesh instance's vertices reach the scene.
enum Place {
    /// By its node's world transform.
    Rigid(Mat4),
    /// By its skin's joint matrices (joint world transform times inverse
    /// bind matrix), blended per vertex.
    Skinned(Vec<Mat4>),
}

/// One vertex's transform, with what its normals and deltas need.
struct Placed {
    world: Mat4,
    linear: Mat3,
    normal: Mat3,
    mirrors: bool,
}

impl Placed {
    fn new(world: Mat4) -> Placed {
        let linear = Mat3::from_mat4(world);
        Placed {
            world,
            linear,
            normal: linear.inverse().transpose(),
            mirrors: linear.determinant() < 0.0,
        }
    }
}

enum Vertices {
    One(Placed),
    Each(Vec<Placed>),
}

/// Every node's world transform, the parents' applied down to it.
fn world_matrices(path: &Path, doc: &gltf::Document) -> Result<Vec<Mat4>> {
    let mut parent = vec![None; doc.nodes().len()];
    for n in doc.nodes() {
        for c in n.children() {
            parent[c.index()] = Some(n.index());
        }
    }
    let local: Vec<Mat4> = doc
        .nodes()
        .map(|n| Mat4::from_cols_array_2d(&n.transform().matrix()))
        .collect();
    (0..local.len())
        .map(|i| {
            let (mut m, mut at) = (local[i], parent[i]);
            for _ in 0..=256 {
                let Some(p) = at else {
                    return Ok(m);
                };
                m = local[p] * m;
                at = parent[p];
            }
            Err(err(
                path,
                format!("node {i}"),
                "the node hierarchy is more than 256 deep (a cycle?)",
            ))
        })
        .collect()
}

/// A skin's joint matrices at the pose the file holds its joints in.
fn joint_matrices(
    path: &Path,
    skin: &gltf::Skin,
    worlds: &[Mat4],
    buffers: &Buffers,
) -> Result<Vec<Mat4>> {
    let item = format!("skin {}", skin.index());
    let reader = skin.reader(|b| buffers.data.get(b.index()).map(|d| &d.0[..]));
    let joints: Vec<usize> = skin.joints().map(|j| j.index()).collect();
    let inverse_bind: Vec<Mat4> =
        match (
            skin.inverse_bind_matrices(),
            reader.read_inverse_bind_matrices(),
        ) {
            (None, _) => vec![Mat4::IDENTITY; joints.len()],
            (Some(_), Some(m)) => m.map(|c| Mat4::from_cols_array_2d(&c)).collect(),
            (Some(_), None) => return Err(err(
                path,
                item,
                "its inverse bind matrices cannot be read: their accessor lies outside its buffer",
            )),
        };
    if inverse_bind.len() != joints.len() {
        return Err(err(
            path,
            item,
            format!(
                "{} inverse bind matrices for {} joints",
                n(inverse_bind.len()),
                n(joints.len())
            ),
        ));
    }
    Ok(joints
        .iter()
        .zip(inverse_bind)
        .map(|(&j, ibm)| worlds[j] * ibm)
        .collect())
}

/// Each vertex's transform: its joints' matrices by their weights (every
/// JOINTS_n/WEIGHTS_n pair, 3.7.3.3).
fn skinned<'a, 's, F>(
    path: &Path,
    item: &str,
    reader: &gltf::mesh::Reader<'a, 's, F>,
    joints: &[Mat4],
    count: usize,
) -> Result<Vec<Placed>>
where
    F: Clone + Fn(gltf::Buffer<'a>) -> Option<&'s [u8]>,
{
    let mut blend = vec![Mat4::ZERO; count];
    let mut set = 0;
    while let (Some(js), Some(ws)) = (reader.read_joints(set), reader.read_weights(set)) {
        let (js, ws): (Vec<[u16; 4]>, Vec<[f32; 4]>) =
            (js.into_u16().collect(), ws.into_f32().collect());
        if js.len() != count || ws.len() != count {
            return Err(err(
                path,
                item,
                format!(
                    "JOINTS_{set} and WEIGHTS_{set}: {} and {} values for {} vertices",
                    n(js.len()),
                    n(ws.len()),
                    n(count)
                ),
            ));
        }
        for (v, (j, w)) in js.iter().zip(&ws).enumerate() {
            for k in 0..4 {
                if w[k] == 0.0 {
                    continue;
                }
                let Some(m) = joints.get(j[k] as usize) else {
                    return Err(err(
                        path,
                        item,
                        format!(
                            "vertex {} names joint {} of a skin of {}",
                            n(v),
                            j[k],
                            n(joints.len())
                        ),
                    ));
                };
                blend[v] += *m * w[k];
            }
        }
        set += 1;
    }
    if set == 0 {
        return Err(err(
            path,
            item,
            "its node has a skin, but it has no JOINTS_0 and WEIGHTS_0 to place it by",
        ));
    }
    Ok(blend.into_iter().map(Placed::new).collect())
}

/// The face primitive's `_SOURCE_INDEX`: each vertex's index in the mesh
/// the rig was converted from (the demo rig's NOTICE.md).
fn source_indices(prim: &gltf::Primitive, buffers: &Buffers) -> Option<Vec<u32>> {
    let a = prim.get(&gltf::Semantic::Extras("SOURCE_INDEX".into()))?;
    let get = |b: gltf::Buffer| buffers.data.get(b.index()).map(|d| &d.0[..]);
    accessor::whole_numbers(&a, &get)
}

/// Each landmark's vertex in the face primitive, found by its source index
/// (the first vertex that carries it: a vertex split at a UV seam has
/// copies). None when one is not found.
fn by_source(list: &[serde_json::Value], sources: &[u32]) -> Option<Vec<usize>> {
    let mut first = HashMap::new();
    for (i, &s) in sources.iter().enumerate() {
        first.entry(s).or_insert(i);
    }
    list.iter()
        .map(|v| {
            let s = u32::try_from(v.as_u64()?).ok()?;
            first.get(&s).copied()
        })
        .collect()
}

fn read_primitive(
    path: &Path,
    item: &str,
    prim: &gltf::Primitive,
    buffers: &Buffers,
    names: &[String],
    place: &Place,
    role: Option<Role>,
) -> Result<(Vec<Vertex>, Vec<[u32; 3]>, Piece)> {
    let unreadable = |what: &str| {
        err(
            path,
            item,
            format!("{what} cannot be read: its accessor lies outside its buffer"),
        )
    };
    let count_err = |what: &str, got: usize, want: usize| {
        err(
            path,
            item,
            format!("{what}: {} values for {} vertices", n(got), n(want)),
        )
    };
    let get = |b: gltf::Buffer| buffers.data.get(b.index()).map(|d| &d.0[..]);
    let reader = prim.reader(get);
    let refused = |what: &str, e: Unreadable| match e {
        Unreadable::Type(t) => err(path, item, format!("{what} {t}")),
        Unreadable::OutOfBuffer => unreadable(what),
    };
    let read = |what: &str, a: &gltf::Accessor, attribute: Attribute| {
        accessor::vec3(a, attribute, buffers.quantized, &get).map_err(|e| refused(what, e))
    };
    let Some(a) = prim.get(&gltf::Semantic::Positions) else {
        return Err(err(path, item, "has no POSITION"));
    };
    let local = read("POSITION", &a, Attribute::Position)?;
    let count = local.len();
    let per_vertex = match place {
        Place::Rigid(m) => Vertices::One(Placed::new(*m)),
        Place::Skinned(joints) => Vertices::Each(skinned(path, item, &reader, joints, count)?),
    };
    let at = |i: usize| match &per_vertex {
        Vertices::One(p) => p,
        Vertices::Each(ps) => &ps[i],
    };
    let positions: Vec<Vec3> = local
        .iter()
        .enumerate()
        .map(|(i, p)| at(i).world.transform_point3(Vec3::from(*p)))
        .collect();
    let normals: Option<Vec<Vec3>> = match prim.get(&gltf::Semantic::Normals) {
        None => None,
        Some(a) => Some(
            read("NORMAL", &a, Attribute::Normal)?
                .into_iter()
                .enumerate()
                .map(|(i, v)| (at(i).normal * Vec3::from(v)).normalize_or_zero())
                .collect(),
        ),
    };
    if let Some(nm) = &normals {
        if nm.len() != count {
            return Err(count_err("NORMAL", nm.len(), count));
        }
    }
    // The paint lies where the base colour texture does: on its set of
    // texture coordinates, through its KHR_texture_transform.
    let (set, to_texture) = texture_space(prim);
    let name = format!("TEXCOORD_{set}");
    let uvs: Vec<Vec2> = match prim.get(&gltf::Semantic::TexCoords(set)) {
        None => vec![Vec2::ZERO; count],
        Some(a) => accessor::vec2(&a, Attribute::TexCoord, buffers.quantized, &get)
            .map_err(|e| refused(&name, e))?
            .into_iter()
            .map(|uv| to_texture.transform_point2(Vec2::from(uv)))
            .collect(),
    };
    if uvs.len() != count {
        return Err(count_err(&name, uvs.len(), count));
    }
    let indices: Vec<u32> = match prim.indices() {
        None => (0..count as u32).collect(),
        Some(_) => reader
            .read_indices()
            .ok_or_else(|| unreadable("the indices"))?
            .into_u32()
            .collect(),
    };
    if let Some((at, &i)) = indices
        .iter()
        .enumerate()
        .find(|(_, &i)| i as usize >= count)
    {
        return Err(err(
            path,
            item,
            format!(
                "index {} at position {} is past the last vertex ({})",
                n(i as usize),
                n(at),
                n(count.saturating_sub(1))
            ),
        ));
    }
    let mut tris: Vec<[u32; 3]> = match prim.mode() {
        Mode::Triangles => {
            if !indices.len().is_multiple_of(3) {
                return Err(err(
                    path,
                    item,
                    format!(
                        "{} indices is not a whole number of triangles",
                        n(indices.len())
                    ),
                ));
            }
            indices
                .chunks_exact(3)
                .map(|t| [t[0], t[1], t[2]])
                .collect()
        }
        Mode::TriangleStrip => (0..indices.len().saturating_sub(2))
            .map(|k| {
                let t = [indices[k], indices[k + 1], indices[k + 2]];
                if k % 2 == 1 {
                    [t[1], t[0], t[2]]
                } else {
                    t
                }
            })
            .collect(),
        Mode::TriangleFan => (1..indices.len().saturating_sub(1))
            .map(|k| [indices[0], indices[k], indices[k + 1]])
            .collect(),
        _ => Vec::new(),
    };
    // A mirroring transform turns front faces into back faces (3.7.4).
    for t in &mut tris {
        if at(t[0] as usize).mirrors {
            t.swap(1, 2);
        }
    }
    let normals = normals.unwrap_or_else(|| face_normals(&positions, &tris));

    // Each part's UVs lie in one UDIM tile; colour lookups use the tile's
    // own [0, 1] square.
    let tile = uvs
        .iter()
        .fold(Vec2::splat(f32::INFINITY), |a, &b| a.min(b))
        .floor();
    let tile = if tile.is_finite() { tile } else { Vec2::ZERO };
    let vertices = (0..count)
        .map(|i| {
            let (surface, part) = role
                .unwrap_or(Role::Face)
                .surface_part(positions[i].x)
                .unwrap_or((Surface::Face, lianpu_format::features::Part::Skin));
            Vertex {
                position: positions[i],
                normal: normals[i],
                uv: uvs[i] - tile,
                surface,
                part,
            }
        })
        .collect();

    let morphs: Vec<_> = prim.morph_targets().collect();
    if morphs.len() != names.len() {
        return Err(err(
            path,
            item,
            format!(
                "has {} morph targets, the mesh names {} (mesh.extras.targetNames)",
                n(morphs.len()),
                n(names.len())
            ),
        ));
    }
    let mut targets = Vec::new();
    for (target, name) in morphs.into_iter().zip(names) {
        let deltas: Vec<Vec3> = match target.positions() {
            Some(a) => read(
                &format!("morph target {name}"),
                &a,
                Attribute::TargetPosition,
            )?
            .into_iter()
            .enumerate()
            .map(|(i, d)| at(i).linear * Vec3::from(d))
            .collect(),
            None => vec![Vec3::ZERO; count],
        };
        if deltas.len() != count {
            return Err(err(
                path,
                item,
                format!(
                    "morph target {name}: {} deltas for {} vertices",
                    n(deltas.len()),
                    n(count)
                ),
            ));
        }
        if targets.iter().any(|(t, _): &(String, _)| t == name) {
            return Err(err(
                path,
                item,
                format!("two morph targets are called {name:?}"),
            ));
        }
        targets.push((name.clone(), deltas));
    }
    Ok((
        vertices,
        tris,
        Piece {
            first_vertex: 0,
            vertex_count: count,
            targets,
        },
    ))
}

/// The set of texture coordinates the primitive's base colour texture
/// reads (0 without one), and the KHR_texture_transform it applies to them
/// (offset, then rotation, then scale, as the extension composes them).
fn texture_space(prim: &gltf::Primitive) -> (u32, Affine2) {
    let Some(info) = prim
        .material()
        .pbr_metallic_roughness()
        .base_color_texture()
    else {
        return (0, Affine2::IDENTITY);
    };
    match info.texture_transform() {
        None => (info.tex_coord(), Affine2::IDENTITY),
        Some(t) => {
            let set = t.tex_coord().unwrap_or(info.tex_coord());
            // As the extension's sample model and its implementations
            // have it (u' = cos u + sin v; glTF issue 1563: the listing in
            // its text has the other sign): the opposite of glam's angle.
            let m = Affine2::from_translation(Vec2::from(t.offset()))
                * Affine2::from_angle(-t.rotation())
                * Affine2::from_scale(Vec2::from(t.scale()));
            (set, m)
        }
    }
}

/// Area-weighted normals, for a primitive that gives none (3.7.2.1).
pub fn face_normals(positions: &[Vec3], triangles: &[[u32; 3]]) -> Vec<Vec3> {
    let mut normals = vec![Vec3::ZERO; positions.len()];
    for t in triangles {
        let [a, b, c] = t.map(|i| positions[i as usize]);
        let nrm = (b - a).cross(c - a);
        for &i in t {
            normals[i as usize] += nrm;
        }
    }
    normals.iter().map(|v| v.normalize_or_zero()).collect()
}
