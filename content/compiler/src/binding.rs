//! Binding samples to feature regions as (alpha, beta, d):
//! `P = alpha*A + beta*B + (1 - alpha - beta)*C + d*N`.

use std::collections::HashMap;

use glam::Vec3;
use lianpu_format::features::Part;
use rstar::{PointDistance, RTree, RTreeObject, AABB};

use crate::posed::PosedShape;
use crate::progress::Progress;
use crate::regions::Regions;
use crate::rig::Rig;
use crate::samples::{self, Sample};

pub use lianpu_model::frame::Frame;

struct RegionTri {
    region: u32,
    frame: Frame,
}

impl RTreeObject for RegionTri {
    type Envelope = AABB<[f32; 3]>;
    fn envelope(&self) -> Self::Envelope {
        let f = &self.frame;
        AABB::from_corners(
            f.a.min(f.b).min(f.c).to_array(),
            f.a.max(f.b).max(f.c).to_array(),
        )
    }
}

impl PointDistance for RegionTri {
    fn distance_2(&self, p: &[f32; 3]) -> f32 {
        let p = Vec3::from(*p);
        closest_on_triangle(p, self.frame.a, self.frame.b, self.frame.c).distance_squared(p)
    }
}

/// Closest point of triangle abc to p (Ericson, Real-Time Collision Detection 5.1.5).
fn closest_on_triangle(p: Vec3, a: Vec3, b: Vec3, c: Vec3) -> Vec3 {
    let (ab, ac, ap) = (b - a, c - a, p - a);
    let (d1, d2) = (ab.dot(ap), ac.dot(ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return a;
    }
    let bp = p - b;
    let (d3, d4) = (ab.dot(bp), ac.dot(bp));
    if d3 >= 0.0 && d4 <= d3 {
        return b;
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        return a + ab * (d1 / (d1 - d3));
    }
    let cp = p - c;
    let (d5, d6) = (ab.dot(cp), ac.dot(cp));
    if d6 >= 0.0 && d5 <= d6 {
        return c;
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        return a + ac * (d2 / (d2 - d6));
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
    }
    let denom = 1.0 / (va + vb + vc);
    a + ab * (vb * denom) + ac * (vc * denom)
}

pub struct Binder {
    tree: RTree<RegionTri>,
}

#[derive(Clone, Copy, Debug)]
pub struct Binding {
    pub region: u32,
    pub local: Vec3,
}

impl Binder {
    pub fn new(frames: impl IntoIterator<Item = (u32, Frame)>) -> Binder {
        Binder {
            tree: RTree::bulk_load(
                frames
                    .into_iter()
                    .map(|(region, frame)| RegionTri { region, frame })
                    .collect(),
            ),
        }
    }

    /// Candidate regions for a point: up to `max` nearest whose affine
    /// coordinates stay within the stored range, no further than the
    /// nearest plus `slack`. The design's rule (nearest region onto which
    /// the point projects inside) comes first when it applies.
    pub fn candidates(&self, p: Vec3, max: usize, slack: f32) -> Vec<Binding> {
        let near = self.candidates_within(p, max, Some(slack), 4 * max);
        if !near.is_empty() {
            return near;
        }
        // Every region near enough projects the sample out of the
        // quantisable range (slivers at a crease): look further out rather
        // than fail the build.
        self.candidates_within(p, max, None, 64 * max)
    }

    fn candidates_within(
        &self,
        p: Vec3,
        max: usize,
        slack: Option<f32>,
        look: usize,
    ) -> Vec<Binding> {
        let mut out: Vec<(bool, f32, Binding)> = Vec::new();
        let mut nearest = None;
        for (k, (t, d2)) in self
            .tree
            .nearest_neighbor_iter_with_distance_2(&p.to_array())
            .enumerate()
        {
            let dist = d2.sqrt();
            let first = *nearest.get_or_insert(dist);
            if slack.is_some_and(|s| dist > first + s) || k >= look {
                break;
            }
            let local = t.frame.to_local(p);
            let in_range = |v: f32| (-0.95..=1.95).contains(&v);
            if !local.is_finite()
                || !in_range(local.x)
                || !in_range(local.y)
                || !in_range(1.0 - local.x - local.y)
            {
                continue;
            }
            let inside = local.x >= -1e-4 && local.y >= -1e-4 && local.x + local.y <= 1.0 + 1e-4;
            out.push((
                inside,
                dist,
                Binding {
                    region: t.region,
                    local,
                },
            ));
        }
        // Inside projections first, each group nearest first.
        out.sort_by(|a, b| b.0.cmp(&a.0).then(a.1.total_cmp(&b.1)));
        out.truncate(max);
        out.into_iter().map(|(_, _, b)| b).collect()
    }
}

/// Binds each sample to a region of its own part. Of the nearby candidate
/// regions it takes the one whose affine map best follows the sample's true
/// motion over all key poses (squared error summed); without poses, the
/// design's rule: the nearest region the sample projects inside. Returns the
/// bindings and how many samples project outside their region.
pub fn bind(
    rig: &Rig,
    regions: &Regions,
    frames: &[Frame],
    samples: &[Sample],
    posed: &[PosedShape],
    progress: &Progress,
) -> std::result::Result<(Vec<Binding>, usize), String> {
    let mut binders: HashMap<Part, Binder> = HashMap::new();
    for part in Part::ALL {
        let list: Vec<(u32, Frame)> = regions
            .regions
            .iter()
            .enumerate()
            .filter(|(_, r)| r.1 == part)
            .map(|(i, _)| (i as u32, frames[i]))
            .collect();
        if !list.is_empty() {
            binders.insert(part, Binder::new(list));
        }
    }
    let slack = 5.0 * crate::rig::UNITS_PER_MM;
    let mut out = Vec::with_capacity(samples.len());
    let mut outside = 0;
    for (i, s) in samples.iter().enumerate() {
        if i % 4096 == 4095 {
            progress.advance(4096);
        }
        let part = rig.vertices[rig.triangles[s.triangle as usize][0] as usize].part;
        let candidates = binders
            .get(&part)
            .map(|b| b.candidates(s.position, 8, slack))
            .unwrap_or_default();
        let score = |b: &Binding| -> f32 {
            posed
                .iter()
                .map(|p| {
                    p.frames[b.region as usize]
                        .to_model(b.local)
                        .distance_squared(samples::position_on(rig, &p.positions, s))
                })
                .sum()
        };
        let best = candidates
            .iter()
            .map(|b| (score(b), b))
            .min_by(|a, b| a.0.total_cmp(&b.0))
            .map(|(_, b)| *b)
            .ok_or_else(|| {
                format!(
                    "sample {i} on {} has no feature region near enough to bind to",
                    part.name()
                )
            })?;
        let l = best.local;
        if l.x < -1e-4 || l.y < -1e-4 || l.x + l.y > 1.0 + 1e-4 {
            outside += 1;
        }
        out.push(best);
    }
    Ok((out, outside))
}
