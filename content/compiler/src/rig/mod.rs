//! Loading a face rig (glTF 2.0 with morph targets) or a plain mesh (OBJ,
//! PLY) into one flat, checked triangle mesh, in centimetres.

mod accessor;
mod gltf_scene;
mod plain;
pub mod roles;

use std::collections::HashMap;
use std::path::Path;

use glam::{Vec2, Vec3};
use lianpu_format::features::Part;

pub use roles::{LoadOptions, Role, Units};

use crate::error::{suggest, Result, SourceError};

/// Where a vertex's colour comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Surface {
    /// Painted face: the face scheme's picture over the part's UV tile.
    Face,
    /// Back of the head, ears and neck.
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

/// Model units per millimetre: the loader converts every rig to
/// centimetres.
pub const UNITS_PER_MM: f32 = 0.1;

pub struct Rig {
    pub vertices: Vec<Vertex>,
    pub triangles: Vec<[u32; 3]>,
    /// Morph targets by name: a position delta per vertex.
    pub targets: Vec<(String, Vec<Vec3>)>,
    /// Indices into `vertices` of the 68 Multi-PIE facial landmarks, when the
    /// rig has them.
    pub landmarks: Vec<u32>,
    pub dropped_degenerate: usize,
    /// Parts taken by a guess or left out, in plain words, for the log.
    pub warnings: Vec<String>,
}

impl Rig {
    pub fn load(path: &Path, opts: &LoadOptions) -> Result<Rig> {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .unwrap_or("")
            .to_ascii_lowercase();
        let bytes = std::fs::read(path)
            .map_err(|e| SourceError::new(path, "", format!("cannot read the rig: {e}")))?;
        let mut rig = match ext.as_str() {
            "glb" | "gltf" => gltf_scene::load(path, &bytes, opts)?,
            "obj" => plain::load_obj(path)?,
            "ply" => plain::load_ply(path, &bytes)?,
            _ => return Err(SourceError::new(
                path,
                "",
                "unknown mesh type: use a glTF 2.0 rig (.glb, .gltf) or a plain .obj or .ply mesh",
            )),
        };
        rig.scale_to_centimetres(path, opts.units)?;
        rig.check(path)?;
        if let Some(w) = squeezed_face_uvs(&rig) {
            rig.warnings.push(w);
        }
        if let Err(why) = landmarks_sit_on_a_face(&rig) {
            // Indices recorded for another vertex order (a tool that
            // reorders vertices keeps the list as it was): they would put
            // the brows' motion on the mouth. Without them the regions'
            // action units come from the face's shape, as for an OBJ.
            rig.warnings.push(format!(
                "its 68 face landmarks (multiPie68FacePrimitiveVertexIndices) are left out: \
                 {why}, so they name other vertices than they were recorded for (tools that \
                 renumber vertices, such as gltf-transform reorder or weld, keep the list as it \
                 was; a rig that carries _SOURCE_INDEX and multiPie68SourceIndices keeps them \
                 found)"
            ));
            rig.landmarks.clear();
        }
        split_jaw(&mut rig);
        Ok(rig)
    }

    /// Scales the rig from its unit (glTF's metres unless the character says
    /// otherwise) to centimetres, after checking that the head is a head's
    /// size in that unit.
    fn scale_to_centimetres(&mut self, path: &Path, units: Option<Units>) -> Result<()> {
        let (lo, hi) = self.vertices.iter().fold(
            (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
            |(lo, hi), v| (lo.min(v.position), hi.max(v.position)),
        );
        let size = (hi - lo).max_element();
        let unit = units.unwrap_or(Units::Metres);
        let cm = size * unit.in_cm();
        // From a head alone (about 15 cm wide) to a bust; anything else is a
        // unit mistake, not a face.
        if size.is_finite() && !(5.0..=250.0).contains(&cm) {
            // Every unit that makes it a head's size (a 15 cm head is both
            // 15 cm and 38 cm in inches), else the nearest.
            let off = |u: Units| (size * u.in_cm() / 25.0).ln().abs();
            let mut fitting: Vec<Units> = Units::ALL
                .into_iter()
                .filter(|u| (15.0..=40.0).contains(&(size * u.in_cm())))
                .collect();
            fitting.sort_by(|a, b| off(*a).total_cmp(&off(*b)));
            if fitting.is_empty() {
                fitting.extend(
                    Units::ALL
                        .into_iter()
                        .min_by(|a, b| off(*a).total_cmp(&off(*b))),
                );
            }
            let words: Vec<&str> = fitting.iter().map(|u| u.word()).collect();
            let lines: Vec<String> = fitting
                .iter()
                .map(|u| format!("units = \"{}\"", u.name()))
                .collect();
            let given = match units {
                Some(u) => format!("in {} as character.toml says", u.name()),
                None => "in metres, glTF's unit".to_owned(),
            };
            return Err(SourceError::new(
                path,
                "units",
                format!(
                    "the rig is {size} units across, which is {} {given}; a head is 15 to 40 cm. \
                     It is probably in {}: add {} to character.toml",
                    human_length(cm),
                    words.join(" or "),
                    lines.join(" or ")
                ),
            ));
        }
        let k = unit.in_cm();
        if k != 1.0 {
            for v in &mut self.vertices {
                v.position *= k;
            }
            for (_, d) in &mut self.targets {
                for x in d {
                    *x *= k;
                }
            }
        }
        Ok(())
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

    /// What to add to "the rig has no shape NAME": that it has no morph
    /// targets, that none of them is named (the loader calls them
    /// `target0`, `target1`...), or the nearest name it has.
    pub fn missing_shape_hint(&self, name: &str) -> String {
        let unnamed = |n: &str| {
            n.strip_prefix("target")
                .is_some_and(|d| !d.is_empty() && d.bytes().all(|b| b.is_ascii_digit()))
        };
        if self.targets.is_empty() {
            " (this mesh has no morph targets: only the neutral pose and head rotation are available)".to_owned()
        } else if self.target_names().all(unnamed) {
            format!(
                " (its {} morph targets have no names: neither mesh.extras.targetNames nor their \
                 accessors name them; export the rig with its shape names)",
                self.targets.len()
            )
        } else {
            suggest(name, self.target_names())
        }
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
                let hint = self.missing_shape_hint(name);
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
            let bad = [
                ("position", v.position.is_finite()),
                ("normal", v.normal.is_finite()),
                ("texture coordinate", v.uv.is_finite()),
            ]
            .into_iter()
            .find(|(_, ok)| !ok);
            if let Some((attribute, _)) = bad {
                return Err(SourceError::new(
                    path,
                    format!("vertex {i} ({:?})", v.surface),
                    format!("its {attribute} is not a finite number"),
                ));
            }
            if v.uv.min_element() < -1e-3 || v.uv.max_element() > 1.0 + 1e-3 {
                return Err(SourceError::new(
                    path,
                    format!("vertex {i} ({:?})", v.surface),
                    format!(
                        "UV {:?} lies outside its texture tile (each part's UVs lie in one UDIM \
                         tile; a tool that merges primitives with their materials puts several \
                         parts in one: gltfpack keeps them apart with -km)",
                        v.uv.to_array()
                    ),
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
    let threshold = 1.0 * UNITS_PER_MM;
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

fn human_length(cm: f32) -> String {
    if cm >= 100.0 {
        format!("{:.1} m", cm / 100.0)
    } else if cm >= 1.0 {
        format!("{cm:.1} cm")
    } else {
        format!("{:.2} mm", cm * 10.0)
    }
}

/// A count with thousands separators, as error messages print figures.
pub(crate) fn n(v: usize) -> String {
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

/// How close two copies of a vertex of one part must lie to be welded: a
/// micrometre, so that copies placed by different float arithmetic (a
/// skin's weights, a node's transform, an exporter's rounding) still meet,
/// and nothing a face shows apart is joined.
const WELD_DISTANCE: f32 = 1e-3 * UNITS_PER_MM;

/// Welds the copies of a vertex (the rig splits vertices at UV seams and
/// between primitives): each vertex's key is the lowest key among earlier
/// vertices of its part within `WELD_DISTANCE`, else its own index.
pub fn weld(vertices: &[Vertex]) -> Vec<u32> {
    // 64-bit cells: a rig far from its origin does not overflow them.
    let cell = |p: Vec3| (p / WELD_DISTANCE).floor().as_i64vec3();
    let mut grid: HashMap<(Part, glam::I64Vec3), Vec<u32>> = HashMap::new();
    let mut keys = Vec::with_capacity(vertices.len());
    for (i, v) in vertices.iter().enumerate() {
        let c = cell(v.position);
        let mut key = i as u32;
        for dz in -1..=1 {
            for dy in -1..=1 {
                for dx in -1..=1 {
                    let at = c.saturating_add(glam::I64Vec3::new(dx, dy, dz));
                    let Some(near) = grid.get(&(v.part, at)) else {
                        continue;
                    };
                    for &j in near {
                        if vertices[j as usize].position.distance(v.position) <= WELD_DISTANCE {
                            key = key.min(keys[j as usize]);
                        }
                    }
                }
            }
        }
        keys.push(key);
        grid.entry((v.part, c)).or_default().push(i as u32);
    }
    keys
}

/// A face whose texture coordinates span a small corner of its tile: the
/// painting would be drawn from that corner alone. gltfpack's quantised
/// UVs keep the true range only in a texture transform, which it leaves
/// out where the material has no texture (with `-vpf`: u and v in
/// 0-0.062 for the demo rig; `-vtf` keeps them as floats).
fn squeezed_face_uvs(rig: &Rig) -> Option<String> {
    let (lo, hi) = rig
        .vertices
        .iter()
        .filter(|v| v.surface == Surface::Face)
        .fold(
            (Vec2::splat(f32::INFINITY), Vec2::splat(f32::NEG_INFINITY)),
            |(lo, hi), v| (lo.min(v.uv), hi.max(v.uv)),
        );
    let span = hi - lo;
    // All zeros: the rig has no UVs, which a painting refuses by itself.
    let none = lo == Vec2::ZERO && hi == Vec2::ZERO;
    (span.is_finite() && span.min_element() < 0.25 && !none).then(|| {
        format!(
            "the face's texture coordinates span only u {:.3}-{:.3}, v {:.3}-{:.3} of its \
             painting, so the painting is drawn from that part alone; a tool that quantises \
             UVs into a texture transform drops the transform where the material has no \
             texture (gltfpack: add -vtf to keep them as floats)",
            lo.x, hi.x, lo.y, hi.y
        )
    })
}

/// Whether the 68 Multi-PIE landmarks sit as a face's do (glTF's axes:
/// +Y up, +Z forward): brows over eyes over the nose tip over the mouth
/// over the chin, the eyes either side of the nose, the nose tip in front
/// of the eyes. Err names the first that does not hold.
fn landmarks_sit_on_a_face(rig: &Rig) -> std::result::Result<(), String> {
    if rig.landmarks.is_empty() {
        return Ok(());
    }
    if rig.landmarks.len() != 68 {
        return Err(format!("there are {}, not 68", rig.landmarks.len()));
    }
    let l = |i: usize| rig.vertices[rig.landmarks[i] as usize].position;
    let mean = |r: std::ops::Range<usize>| r.clone().map(l).sum::<Vec3>() / r.len() as f32;
    let (brows, eyes, mouth) = (mean(17..27), mean(36..48), mean(48..68));
    let (eye_a, eye_b) = (mean(36..42), mean(42..48));
    let (nose, chin) = (l(30), l(8));
    let order = [
        ("the brows are not above the eyes", brows.y > eyes.y),
        ("the eyes are not above the nose tip", eyes.y > nose.y),
        ("the nose tip is not above the mouth", nose.y > mouth.y),
        ("the mouth is not above the chin", mouth.y > chin.y),
        (
            "the eyes are not either side of the nose",
            (eye_a.x - nose.x) * (eye_b.x - nose.x) < 0.0,
        ),
        ("the nose tip is not in front of the eyes", nose.z > eyes.z),
    ];
    match order.iter().find(|(_, ok)| !ok) {
        Some((why, _)) => Err((*why).to_owned()),
        None => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(x: f32, part: Part) -> Vertex {
        Vertex {
            position: Vec3::new(x, 2.0, -3.0),
            normal: Vec3::Z,
            uv: Vec2::ZERO,
            surface: Surface::Face,
            part,
        }
    }

    #[test]
    fn copies_within_a_micrometre_of_one_part_weld() {
        let mm = UNITS_PER_MM;
        let v = [
            at(1.0, Part::Skin),
            at(1.0 + 0.0005 * mm, Part::Skin),
            at(1.0 + 0.005 * mm, Part::Skin),
            at(1.0, Part::UpperTeeth),
            at(1.0 + 0.0009 * mm, Part::Skin),
        ];
        assert_eq!(weld(&v), vec![0, 0, 2, 3, 0]);
        // Far from the origin: no cell overflows.
        let far = [
            at(1e12, Part::Skin),
            at(1e12, Part::Skin),
            at(f32::MAX, Part::Skin),
        ];
        assert_eq!(weld(&far), vec![0, 0, 2]);
    }

    #[test]
    fn a_head_that_fits_two_units_is_offered_both() {
        // 15.3 units across: 15.3 cm or 38.9 cm in inches, both a head's
        // size. The advice offered only inches.
        let mut rig = Rig {
            vertices: vec![at(0.0, Part::Skin), at(15.3, Part::Skin)],
            triangles: Vec::new(),
            targets: Vec::new(),
            landmarks: Vec::new(),
            dropped_degenerate: 0,
            warnings: Vec::new(),
        };
        let e = rig
            .scale_to_centimetres(Path::new("head.obj"), None)
            .unwrap_err()
            .to_string();
        assert!(
            ["centimetres", "inches", "units = \"cm\"", "units = \"in\""]
                .iter()
                .all(|w| e.contains(w)),
            "{e}"
        );
    }
}
