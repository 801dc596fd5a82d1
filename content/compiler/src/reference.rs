//! The rig's own triangles, painted and posed as the pack's samples are:
//! what the player's mesh reference draws (the visual oracle of its splats,
//! as the CPU cut is the GPU cut's). Kept with a build's internals, never
//! written to a pack.

use glam::{Vec2, Vec3};

use crate::eyes::{self, Eye};
use crate::paint::{FaceGeometry, Schemes};
use crate::posed::PosedShape;
use crate::rig::Rig;

pub struct ReferenceMesh {
    /// Triangles as the samples cover them: the clear cornea's left out.
    pub triangles: Vec<[u32; 3]>,
    pub uvs: Vec<Vec2>,
    /// Per triangle: painted from the scheme's texture (the face, not the
    /// eyes, teeth, gums or head), as its samples are.
    pub painted: Vec<bool>,
    /// Per base scheme: each vertex's colour, as a sample there gets it.
    pub colours: Vec<(String, Vec<[u8; 3]>)>,
    /// The neutral face: positions and normals.
    pub neutral: (Vec<Vec3>, Vec<Vec3>),
    /// Each key pose at full weight: positions and normals.
    pub poses: Vec<(String, Vec<Vec3>, Vec<Vec3>)>,
}

impl ReferenceMesh {
    /// Positions and normals at `pose` (None: the neutral face), where the
    /// build has that pose.
    pub fn posed(&self, pose: Option<&str>) -> Option<(&[Vec3], &[Vec3])> {
        match pose {
            None => Some((&self.neutral.0, &self.neutral.1)),
            Some(p) => self
                .poses
                .iter()
                .find(|(name, ..)| name == p)
                .map(|(_, pos, n)| (pos.as_slice(), n.as_slice())),
        }
    }

    /// Each vertex's colour in base scheme `scheme`.
    pub fn colours_of(&self, scheme: &str) -> Option<&[[u8; 3]]> {
        self.colours
            .iter()
            .find(|(id, _)| id == scheme)
            .map(|(_, c)| c.as_slice())
    }
}

pub fn build(
    rig: &Rig,
    neutral: &[Vec3],
    eyes: &[Eye],
    schemes: &Schemes,
    posed: &[PosedShape],
    pose_names: &[String],
) -> ReferenceMesh {
    let face = FaceGeometry { rig, neutral, eyes };
    let triangles: Vec<[u32; 3]> = rig
        .triangles
        .iter()
        .copied()
        .filter(|t| {
            let v = rig.vertices[t[0] as usize];
            !eyes::of(eyes, v.part).is_some_and(|e| {
                t.iter()
                    .all(|&i| e.is_cornea(v.surface, neutral[i as usize]))
            })
        })
        .collect();
    let painted = triangles
        .iter()
        .map(|t| {
            let v = rig.vertices[t[0] as usize];
            v.surface == crate::rig::Surface::Face && eyes::of(eyes, v.part).is_none()
        })
        .collect();
    let normals = |p: &[Vec3]| crate::character::vertex_normals(rig, p);
    ReferenceMesh {
        uvs: rig.vertices.iter().map(|v| v.uv).collect(),
        painted,
        colours: schemes.vertex_colours(&face),
        neutral: (neutral.to_vec(), normals(neutral)),
        poses: posed
            .iter()
            .zip(pose_names)
            .map(|(p, name)| (name.clone(), p.positions.clone(), normals(&p.positions)))
            .collect(),
        triangles,
    }
}
