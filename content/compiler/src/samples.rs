//! Samples: the full-resolution surface subdivided 1-to-4 recursively, one
//! sample at the centroid of each final sub-triangle.

use glam::{Vec2, Vec3};

use crate::rig::Rig;

#[derive(Clone, Copy, Debug)]
pub struct Sample {
    pub triangle: u32,
    /// Barycentric weights of the triangle's three vertices.
    pub bary: Vec3,
    pub position: Vec3,
    pub normal: Vec3,
    pub radius: f32,
    pub uv: Vec2,
}

/// Subdivision level per triangle so that sub-triangles are no larger
/// than `target_area`.
fn levels(areas: &[f32], target_area: f32) -> impl Iterator<Item = u32> + '_ {
    areas.iter().map(move |&a| {
        if a <= target_area {
            0
        } else {
            ((a / target_area).log2() / 2.0).ceil().min(12.0) as u32
        }
    })
}

fn count(areas: &[f32], target_area: f32) -> u64 {
    levels(areas, target_area).map(|l| 4u64.pow(l)).sum()
}

pub fn generate(rig: &Rig, pos: &[Vec3], normals: &[Vec3], target: usize) -> Vec<Sample> {
    let areas: Vec<f32> = rig
        .triangles
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| pos[i as usize]);
            0.5 * (b - a).cross(c - a).length()
        })
        .collect();
    // Bisect (in log space) for the sub-triangle area that gives the target
    // count; the count only grows as the area shrinks.
    let total: f32 = areas.iter().sum();
    let (mut lo, mut hi) = ((total / target as f32 / 1e4).ln(), (total * 4.0).ln());
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if count(&areas, mid.exp()) > target as u64 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let target_area = hi.exp();
    if count(&areas, target_area) as f64 > 1.5 * target as f64 {
        tracing::warn!(
            "{} samples asked for, but every one of the rig's {} triangles gets at least one",
            target,
            areas.len()
        );
    }
    let mut out = Vec::with_capacity(count(&areas, target_area) as usize);
    for (ti, level) in levels(&areas, target_area).enumerate() {
        let corners = [Vec3::X, Vec3::Y, Vec3::Z];
        subdivide(rig, pos, normals, ti as u32, corners, level, &mut out);
    }
    out
}

fn subdivide(
    rig: &Rig,
    pos: &[Vec3],
    normals: &[Vec3],
    tri: u32,
    c: [Vec3; 3],
    level: u32,
    out: &mut Vec<Sample>,
) {
    if level == 0 {
        let t = rig.triangles[tri as usize];
        let at = |b: Vec3| {
            b.x * pos[t[0] as usize] + b.y * pos[t[1] as usize] + b.z * pos[t[2] as usize]
        };
        let bary = (c[0] + c[1] + c[2]) / 3.0;
        let position = at(bary);
        let radius = c
            .iter()
            .map(|&k| at(k).distance(position))
            .fold(0.0, f32::max);
        let v = t.map(|i| rig.vertices[i as usize]);
        let normal = (bary.x * normals[t[0] as usize]
            + bary.y * normals[t[1] as usize]
            + bary.z * normals[t[2] as usize])
            .normalize_or_zero();
        let uv = bary.x * v[0].uv + bary.y * v[1].uv + bary.z * v[2].uv;
        out.push(Sample {
            triangle: tri,
            bary,
            position,
            normal,
            radius,
            uv,
        });
        return;
    }
    let m01 = 0.5 * (c[0] + c[1]);
    let m12 = 0.5 * (c[1] + c[2]);
    let m20 = 0.5 * (c[2] + c[0]);
    for sub in [
        [c[0], m01, m20],
        [m01, c[1], m12],
        [m20, m12, c[2]],
        [m01, m12, m20],
    ] {
        subdivide(rig, pos, normals, tri, sub, level - 1, out);
    }
}

/// A sample's position on the surface with per-vertex positions `pos`.
pub fn position_on(rig: &Rig, pos: &[Vec3], s: &Sample) -> Vec3 {
    let t = rig.triangles[s.triangle as usize];
    s.bary.x * pos[t[0] as usize] + s.bary.y * pos[t[1] as usize] + s.bary.z * pos[t[2] as usize]
}
