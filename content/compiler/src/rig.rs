//! Loading a face rig (glTF 2.0 with morph targets) or a plain mesh (OBJ)
//! into one flat, checked triangle mesh.

use std::collections::HashMap;
use std::path::Path;

use glam::{Vec2, Vec3};
use lianpu_format::features::Part;

use crate::error::{suggest, Result, SourceError};

/// Where a vertex's colour comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Surface {
    /// Painted face, UV tile u in [0, 1].
    Face,
    /// Back of the head, ears and neck, UV tile u in [1, 2].
    Head,
    GumsTongue,
    Teeth,
    Sclera,
    Iris,
}

#[derive(Clone, Copy, Debug)]
pub struct Vertex {
    pub position: Vec3,
    pub normal: Vec3,
    /// UV within the surface's own tile, in [0, 1]^2, v downwards.
    pub uv: Vec2,
    pub surface: Surface,
    pub part: Part,
}

pub struct Rig {
    pub vertices: Vec<Vertex>,
    pub triangles: Vec<[u32; 3]>,
    /// Morph targets by name: a position delta per vertex.
    pub targets: Vec<(String, Vec<Vec3>)>,
    /// Indices into `vertices` of the 68 Multi-PIE facial landmarks, when the
    /// rig has them.
    pub landmarks: Vec<u32>,
    /// Model units per millimetre (the demo rig is in centimetres: 0.1).
    pub units_per_mm: f32,
    pub dropped_degenerate: usize,
}

impl Rig {
    pub fn load(path: &Path) -> Result<Rig> {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .unwrap_or("")
            .to_ascii_lowercase();
        let bytes = std::fs::read(path)
            .map_err(|e| SourceError::new(path, "", format!("cannot read the rig: {e}")))?;
        let mut rig = match ext.as_str() {
            "glb" | "gltf" => load_gltf(path, &bytes)?,
            "obj" => load_obj(path)?,
            "ply" => load_ply(path, &bytes)?,
            _ => return Err(SourceError::new(
                path,
                "",
                "unknown mesh type: use a glTF 2.0 rig (.glb, .gltf) or a plain .obj or .ply mesh",
            )),
        };
        rig.check(path)?;
        Ok(rig)
    }

    pub fn target(&self, name: &str) -> Option<&[Vec3]> {
        self.targets
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, d)| d.as_slice())
    }

    pub fn target_names(&self) -> impl Iterator<Item = &str> {
        self.targets.iter().map(|(n, _)| n.as_str())
    }

    /// Positions with `weights` of the morph targets added.
    pub fn morphed(
        &self,
        base: &[Vec3],
        weights: &[(String, f32)],
        file: &Path,
        what: &str,
    ) -> Result<Vec<Vec3>> {
        let mut out = base.to_vec();
        for (name, w) in weights {
            let delta = self.target(name).ok_or_else(|| {
                let hint = if self.targets.is_empty() {
                    " (this mesh has no morph targets: only the neutral pose and head rotation are available)".to_owned()
                } else {
                    suggest(name, self.target_names())
                };
                SourceError::new(file, what, format!("the rig has no shape {name:?}{hint}"))
            })?;
            for (p, d) in out.iter_mut().zip(delta) {
                *p += *d * *w;
            }
        }
        Ok(out)
    }

    pub fn positions(&self) -> Vec<Vec3> {
        self.vertices.iter().map(|v| v.position).collect()
    }

    fn check(&mut self, path: &Path) -> Result<()> {
        if self.triangles.is_empty() {
            return Err(SourceError::new(path, "mesh", "has no triangles"));
        }
        for (i, v) in self.vertices.iter().enumerate() {
            if !v.position.is_finite() || !v.normal.is_finite() || !v.uv.is_finite() {
                return Err(SourceError::new(
                    path,
                    format!("vertex {i}"),
                    "position, normal or UV is not a finite number",
                ));
            }
            if v.uv.min_element() < -1e-3 || v.uv.max_element() > 1.0 + 1e-3 {
                return Err(SourceError::new(
                    path,
                    format!("vertex {i} ({:?})", v.surface),
                    format!("UV {:?} lies outside its texture tile", v.uv.to_array()),
                ));
            }
        }
        for (name, d) in &self.targets {
            if let Some(i) = d.iter().position(|x| !x.is_finite()) {
                return Err(SourceError::new(
                    path,
                    format!("morph target {name:?}, vertex {i}"),
                    "delta is not a finite number",
                ));
            }
        }
        let before = self.triangles.len();
        let verts = &self.vertices;
        self.triangles.retain(|t| {
            let [a, b, c] = t.map(|i| verts[i as usize].position);
            (b - a).cross(c - a).length() > 1e-12
        });
        self.dropped_degenerate = before - self.triangles.len();
        if self.dropped_degenerate * 100 > before {
            return Err(SourceError::new(
                path,
                "mesh",
                format!(
                    "{} of {before} triangles have no area: the geometry is degenerate",
                    self.dropped_degenerate
                ),
            ));
        }
        Ok(())
    }
}

fn gltf_err(path: &Path, item: impl Into<String>, e: impl std::fmt::Display) -> SourceError {
    SourceError::new(path, item, format!("{e}"))
}

fn load_gltf(path: &Path, bytes: &[u8]) -> Result<Rig> {
    let (doc, buffers, _) = gltf::import_slice(bytes)
        .map_err(|e| gltf_err(path, "glTF", format!("not a valid glTF 2.0 file: {e}")))?;
    let mesh = doc
        .meshes()
        .next()
        .ok_or_else(|| gltf_err(path, "glTF", "holds no mesh"))?;
    let extras: serde_json::Value = mesh
        .extras()
        .as_ref()
        .and_then(|r| serde_json::from_str(r.get()).ok())
        .unwrap_or(serde_json::Value::Null);
    let names: Vec<String> = extras
        .get("targetNames")
        .and_then(|v| v.as_array())
        .map(|a| {
            a.iter()
                .filter_map(|s| s.as_str().map(str::to_owned))
                .collect()
        })
        .unwrap_or_default();
    let mut vertices = Vec::new();
    let mut triangles = Vec::new();
    let mut targets: Vec<(String, Vec<Vec3>)> =
        names.iter().map(|n| (n.clone(), Vec::new())).collect();
    let mut face_offset = None;
    for (pi, prim) in mesh.primitives().enumerate() {
        let material = prim.material().name().unwrap_or("").to_owned();
        let item = format!("primitive {pi} ({material})");
        if prim.mode() != gltf::mesh::Mode::Triangles {
            return Err(gltf_err(path, item, "is not a triangle list"));
        }
        let (surface, part, tile) = match material.as_str() {
            "Face" => (Surface::Face, Part::Skin, 0.0),
            "BackHead" => (Surface::Head, Part::Skin, 1.0),
            "GumsTongue" => (Surface::GumsTongue, Part::UpperGums, 2.0),
            "Teeth" => (Surface::Teeth, Part::UpperTeeth, 3.0),
            "ScleraLeft" => (Surface::Sclera, Part::EyeLeft, 0.0),
            "IrisLeft" => (Surface::Iris, Part::EyeLeft, 0.0),
            "ScleraRight" => (Surface::Sclera, Part::EyeRight, 0.0),
            "IrisRight" => (Surface::Iris, Part::EyeRight, 0.0),
            other => return Err(gltf_err(path, item, format!("unknown material {other:?}; expected Face, BackHead, GumsTongue, Teeth, ScleraLeft/Right or IrisLeft/Right"))),
        };
        if material == "Face" {
            face_offset = Some(vertices.len() as u32);
        }
        let reader = prim.reader(|b| buffers.get(b.index()).map(|d| &d.0[..]));
        let positions: Vec<Vec3> = reader
            .read_positions()
            .ok_or_else(|| gltf_err(path, &item, "has no POSITION"))?
            .map(Vec3::from)
            .collect();
        let normals: Vec<Vec3> = reader
            .read_normals()
            .ok_or_else(|| gltf_err(path, &item, "has no NORMAL"))?
            .map(Vec3::from)
            .collect();
        let uvs: Vec<Vec2> = reader
            .read_tex_coords(0)
            .ok_or_else(|| gltf_err(path, &item, "has no TEXCOORD_0"))?
            .into_f32()
            .map(Vec2::from)
            .collect();
        if normals.len() != positions.len() || uvs.len() != positions.len() {
            return Err(gltf_err(path, item, "attribute counts differ"));
        }
        let base = vertices.len() as u32;
        let indices: Vec<u32> = reader
            .read_indices()
            .ok_or_else(|| gltf_err(path, &item, "has no indices"))?
            .into_u32()
            .collect();
        if !indices.len().is_multiple_of(3) {
            return Err(gltf_err(path, item, "index count is not a multiple of 3"));
        }
        for t in indices.chunks_exact(3) {
            if t.iter().any(|&i| i as usize >= positions.len()) {
                return Err(gltf_err(path, item, "an index points past the vertices"));
            }
            triangles.push([t[0] + base, t[1] + base, t[2] + base]);
        }
        for i in 0..positions.len() {
            vertices.push(Vertex {
                position: positions[i],
                normal: normals[i].normalize_or_zero(),
                uv: Vec2::new(uvs[i].x - tile, uvs[i].y),
                surface,
                part,
            });
        }
        let morphs: Vec<_> = reader.read_morph_targets().collect();
        if morphs.len() != targets.len() {
            return Err(gltf_err(
                path,
                item,
                format!(
                    "has {} morph targets, mesh.extras.targetNames names {}",
                    morphs.len(),
                    targets.len()
                ),
            ));
        }
        for ((pos, _, _), (name, deltas)) in morphs.into_iter().zip(targets.iter_mut()) {
            match pos {
                Some(p) => {
                    let before = deltas.len();
                    deltas.extend(p.map(Vec3::from));
                    if deltas.len() - before != positions.len() {
                        return Err(gltf_err(
                            path,
                            format!("{item}, morph target {name:?}"),
                            "has the wrong number of deltas",
                        ));
                    }
                }
                None => deltas.extend(std::iter::repeat_n(Vec3::ZERO, positions.len())),
            }
        }
    }
    let landmarks = match (
        face_offset,
        extras
            .get("multiPie68FacePrimitiveVertexIndices")
            .and_then(|v| v.as_array()),
    ) {
        (Some(off), Some(list)) => {
            let mut out = Vec::new();
            for v in list {
                let i = v
                    .as_u64()
                    .filter(|&i| (off as u64 + i) < vertices.len() as u64)
                    .ok_or_else(|| gltf_err(path, "landmarks", "an index is not a Face vertex"))?;
                out.push(off + i as u32);
            }
            out
        }
        _ => Vec::new(),
    };
    let mut rig = Rig {
        vertices,
        triangles,
        targets,
        landmarks,
        units_per_mm: 0.1,
        dropped_degenerate: 0,
    };
    split_jaw(&mut rig);
    Ok(rig)
}

/// Moves the pieces of gums, tongue and teeth that ride on the lower jaw
/// (they follow `jawOpen`) into their lower parts, one connected piece at a
/// time, so no feature region spans both jaws.
fn split_jaw(rig: &mut Rig) {
    let Some(jaw) = rig.target("jawOpen").map(<[Vec3]>::to_vec) else {
        return;
    };
    let welded = weld(&rig.vertices);
    let mut parent: Vec<u32> = (0..rig.vertices.len() as u32).collect();
    fn find(p: &mut [u32], mut x: u32) -> u32 {
        while p[x as usize] != x {
            p[x as usize] = p[p[x as usize] as usize];
            x = p[x as usize];
        }
        x
    }
    for t in &rig.triangles {
        let [a, b, c] = t.map(|i| welded[i as usize]);
        for (x, y) in [(a, b), (b, c)] {
            let (rx, ry) = (find(&mut parent, x), find(&mut parent, y));
            parent[rx as usize] = ry;
        }
    }
    let mut motion: HashMap<u32, (f32, u32)> = HashMap::new();
    for i in 0..rig.vertices.len() {
        let root = find(&mut parent, welded[i]);
        let e = motion.entry(root).or_default();
        e.0 += jaw[i].length();
        e.1 += 1;
    }
    // A millimetre of mean travel at full jawOpen: the lower jaw moves
    // centimetres, the upper barely at all.
    let threshold = 1.0 * rig.units_per_mm;
    for i in 0..rig.vertices.len() {
        let v = &mut rig.vertices[i];
        if matches!(v.part, Part::UpperGums | Part::UpperTeeth) {
            let (sum, n) = motion[&find(&mut parent, welded[i])];
            if sum / n as f32 > threshold {
                v.part = v.part.lower();
            }
        }
    }
}

fn load_obj(path: &Path) -> Result<Rig> {
    let (models, _) = tobj::load_obj(
        path,
        &tobj::LoadOptions {
            triangulate: true,
            single_index: true,
            ..Default::default()
        },
    )
    .map_err(|e| SourceError::new(path, "OBJ", format!("cannot parse: {e}")))?;
    let (mut positions, mut uvs, mut triangles) = (Vec::new(), Vec::new(), Vec::new());
    for m in models {
        let mesh = m.mesh;
        let base = positions.len() as u32;
        let n = mesh.positions.len() / 3;
        positions.extend(
            mesh.positions
                .chunks_exact(3)
                .map(|p| Vec3::new(p[0], p[1], p[2])),
        );
        uvs.extend((0..n).map(|i| {
            if mesh.texcoords.len() >= 2 * n {
                Vec2::new(mesh.texcoords[2 * i], 1.0 - mesh.texcoords[2 * i + 1])
            } else {
                Vec2::ZERO
            }
        }));
        triangles.extend(
            mesh.indices
                .chunks_exact(3)
                .map(|t| [t[0] + base, t[1] + base, t[2] + base]),
        );
    }
    Ok(plain_mesh(positions, uvs, triangles))
}

fn load_ply(path: &Path, bytes: &[u8]) -> Result<Rig> {
    use ply_rs_bw::ply::Property;
    let bad = |m: String| SourceError::new(path, "PLY", m);
    let ply = ply_rs_bw::parser::Parser::<ply_rs_bw::ply::DefaultElement>::new()
        .read_ply(&mut std::io::Cursor::new(bytes))
        .map_err(|e| bad(format!("cannot parse: {e}")))?;
    let scalar = |p: Option<&Property>| -> Option<f32> {
        match p? {
            Property::Float(v) => Some(*v),
            Property::Double(v) => Some(*v as f32),
            _ => None,
        }
    };
    let vertices = ply
        .payload
        .get("vertex")
        .ok_or_else(|| bad("has no vertex element".into()))?;
    let mut positions = Vec::with_capacity(vertices.len());
    let mut uvs = Vec::with_capacity(vertices.len());
    for (i, v) in vertices.iter().enumerate() {
        let (x, y, z) = (scalar(v.get("x")), scalar(v.get("y")), scalar(v.get("z")));
        let (Some(x), Some(y), Some(z)) = (x, y, z) else {
            return Err(SourceError::new(
                path,
                format!("vertex {i}"),
                "has no float x, y and z",
            ));
        };
        positions.push(Vec3::new(x, y, z));
        let u = scalar(v.get("u"))
            .or(scalar(v.get("s")))
            .or(scalar(v.get("texture_u")));
        let w = scalar(v.get("v"))
            .or(scalar(v.get("t")))
            .or(scalar(v.get("texture_v")));
        uvs.push(match (u, w) {
            (Some(u), Some(w)) => Vec2::new(u, 1.0 - w),
            _ => Vec2::ZERO,
        });
    }
    let faces = ply
        .payload
        .get("face")
        .ok_or_else(|| bad("has no face element".into()))?;
    let mut triangles = Vec::new();
    for (i, f) in faces.iter().enumerate() {
        let list: Vec<i64> = match f.get("vertex_indices").or(f.get("vertex_index")) {
            Some(Property::ListInt(l)) => l.iter().map(|&x| x as i64).collect(),
            Some(Property::ListUInt(l)) => l.iter().map(|&x| x as i64).collect(),
            Some(Property::ListShort(l)) => l.iter().map(|&x| x as i64).collect(),
            Some(Property::ListUShort(l)) => l.iter().map(|&x| x as i64).collect(),
            Some(Property::ListUChar(l)) => l.iter().map(|&x| x as i64).collect(),
            _ => {
                return Err(SourceError::new(
                    path,
                    format!("face {i}"),
                    "has no integer vertex_indices list",
                ))
            }
        };
        if list.len() < 3 || list.iter().any(|&k| k < 0 || k as usize >= positions.len()) {
            return Err(SourceError::new(
                path,
                format!("face {i}"),
                "has fewer than 3 vertices or an index past the vertices",
            ));
        }
        // Polygons become triangle fans.
        for k in 1..list.len() - 1 {
            triangles.push([list[0] as u32, list[k] as u32, list[k + 1] as u32]);
        }
    }
    Ok(plain_mesh(positions, uvs, triangles))
}

/// A mesh without a rig: one skin part, normals from the faces, no morph
/// targets, no landmarks. It states no units; taken as centimetres like the
/// demo rig.
fn plain_mesh(positions: Vec<Vec3>, uvs: Vec<Vec2>, triangles: Vec<[u32; 3]>) -> Rig {
    let mut normals = vec![Vec3::ZERO; positions.len()];
    for t in &triangles {
        let [a, b, c] = t.map(|i| positions[i as usize]);
        let n = (b - a).cross(c - a);
        for &i in t {
            normals[i as usize] += n;
        }
    }
    let vertices = positions
        .iter()
        .zip(&uvs)
        .zip(&normals)
        .map(|((&position, &uv), n)| Vertex {
            position,
            normal: n.normalize_or_zero(),
            uv,
            surface: Surface::Face,
            part: Part::Skin,
        })
        .collect();
    Rig {
        vertices,
        triangles,
        targets: Vec::new(),
        landmarks: Vec::new(),
        units_per_mm: 0.1,
        dropped_degenerate: 0,
    }
}

/// Welds vertices with bit-identical positions (the rig splits vertices at
/// UV seams and between primitives); returns the weld key per vertex.
pub fn weld(vertices: &[Vertex]) -> Vec<u32> {
    let mut map: HashMap<(Part, [u32; 3]), u32> = HashMap::new();
    vertices
        .iter()
        .enumerate()
        .map(|(i, v)| {
            *map.entry((v.part, v.position.to_array().map(f32::to_bits)))
                .or_insert(i as u32)
        })
        .collect()
}
