//! Binding samples to feature regions as (alpha, beta, d):
//! `P = alpha*A + beta*B + (1 - alpha - beta)*C + d*N`.

use glam::Vec3;
use rstar::{PointDistance, RTree, RTreeObject, AABB};

/// One region's triangle in some pose, with its affine frame.
#[derive(Clone, Copy, Debug)]
pub struct Frame {
    pub a: Vec3,
    pub b: Vec3,
    pub c: Vec3,
    pub n: Vec3,
}

impl Frame {
    pub fn new(a: Vec3, b: Vec3, c: Vec3) -> Frame {
        Frame {
            a,
            b,
            c,
            n: (a - c).cross(b - c).normalize_or_zero(),
        }
    }

    /// In f64: thin regions make the 2x2 solve ill-conditioned, and the
    /// stored coordinates must map back onto the sample.
    pub fn to_local(&self, p: Vec3) -> Vec3 {
        let (p, a, b, c, n) = (
            p.as_dvec3(),
            self.a.as_dvec3(),
            self.b.as_dvec3(),
            self.c.as_dvec3(),
            self.n.as_dvec3(),
        );
        let d = (p - c).dot(n);
        let q = p - d * n - c;
        let (e1, e2) = (a - c, b - c);
        let (g11, g12, g22) = (e1.dot(e1), e1.dot(e2), e2.dot(e2));
        let det = g11 * g22 - g12 * g12;
        let (r1, r2) = (q.dot(e1), q.dot(e2));
        let alpha = (g22 * r1 - g12 * r2) / det;
        let beta = (g11 * r2 - g12 * r1) / det;
        Vec3::new(alpha as f32, beta as f32, d as f32)
    }

    pub fn to_model(&self, l: Vec3) -> Vec3 {
        l.x * self.a + l.y * self.b + (1.0 - l.x - l.y) * self.c + l.z * self.n
    }

    /// Largest singular value of the linear part of the map from `self` to
    /// `other`: how much a sphere may grow under the deformation.
    pub fn stretch_to(&self, other: &Frame) -> f32 {
        let m_from = glam::Mat3::from_cols(self.a - self.c, self.b - self.c, self.n);
        let m_to = glam::Mat3::from_cols(other.a - other.c, other.b - other.c, other.n);
        let l = m_to * m_from.inverse();
        let ata = l.transpose() * l;
        // Power iteration is plenty for a 3x3 symmetric matrix.
        let mut v = Vec3::ONE.normalize();
        for _ in 0..32 {
            v = (ata * v).normalize_or_zero();
        }
        (ata * v).length().sqrt()
    }
}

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
        let mut out: Vec<(bool, f32, Binding)> = Vec::new();
        let mut nearest = None;
        for (k, (t, d2)) in self
            .tree
            .nearest_neighbor_iter_with_distance_2(&p.to_array())
            .enumerate()
        {
            let dist = d2.sqrt();
            let first = *nearest.get_or_insert(dist);
            if dist > first + slack || k >= 4 * max {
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
