//! How far a tree's splats may reach: each sub node's radius against its
//! own subtree's samples, so that a pack signed by a careless exporter
//! cannot fill the screen with splats many times larger than the samples'
//! spacing (the region's sphere alone allows every sample to be as large
//! as its region). FORMAT.md, section 3, "Reach", documents the rule.

use crate::features::FeatureTable;
use crate::tree::{NodeKind, SplatTree};

/// An inner sub node's radius may exceed the sphere that bounds its
/// children (as decoded) by this factor: the compiler writes that sphere
/// rounded up to the next radius step (2^(1/16), 4.4%).
pub const INNER_REACH: f32 = 1.25;

/// A sample's radius may be this many times its region's spacing: the
/// region's extent over the square root of its sample count. The demo
/// characters need at most 9.3 (median 1.1): a sample's radius is its
/// patch's circumradius, and patches vary in size and shape.
pub const LEAF_REACH: f32 = 24.0;

/// The squared radii of a region's samples may add up to this many times
/// its extent squared: their splats together cover at most this many discs
/// of the region's size. The demo characters need at most 22 (median
/// 0.8; folded surfaces such as the teeth need the most); the region's
/// sphere alone allowed about four times its sample count.
pub const AREA_REACH: f32 = 64.0;

/// The largest ratios a tree holds: sample radius over its region's
/// spacing, a region's squared sample radii over its extent squared, and
/// inner sub radius over its children's bounding sphere.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Reach {
    pub leaf: f32,
    pub area: f32,
    pub inner: f32,
}

impl Reach {
    /// Beyond what the compiler's own trees reach with a third to spare
    /// (the demo characters: 9.3 and 22): samples an exporter made too
    /// large, though within the rules.
    pub fn wider_than_made(&self) -> bool {
        self.leaf > 12.0 || self.area > 30.0
    }
}

/// Why a tree's radii were refused.
#[derive(Clone, Debug, PartialEq)]
pub struct ReachError {
    pub node: usize,
    pub reason: String,
}

type V = [f32; 3];

fn sub(a: V, b: V) -> V {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn dot(a: V, b: V) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn len(a: V) -> f32 {
    dot(a, a).sqrt()
}

fn cross(a: V, b: V) -> V {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// A region's triangle: its corners and unit normal.
struct Triangle {
    a: V,
    b: V,
    c: V,
    n: V,
}

impl Triangle {
    fn at(&self, alpha: f32, beta: f32, d: f32) -> V {
        let g = 1.0 - alpha - beta;
        std::array::from_fn(|k| {
            alpha * self.a[k] + beta * self.b[k] + g * self.c[k] + d * self.n[k]
        })
    }

    /// The radius of the smallest sphere about the centroid holding the
    /// corners: a size for a region whose samples are too few to measure.
    fn size(&self) -> f32 {
        let m: V = std::array::from_fn(|k| (self.a[k] + self.b[k] + self.c[k]) / 3.0);
        len(sub(self.a, m))
            .max(len(sub(self.b, m)))
            .max(len(sub(self.c, m)))
    }
}

/// Where a tree's sub nodes sit (decoded, at the neutral pose), and each
/// region's samples: what the reach of a radius is measured against.
pub struct Geometry {
    /// Each node's centre (zero for cluster and region nodes).
    pub centre: Vec<[f32; 3]>,
    /// Each node's first child (`SplatTree::first_children`).
    pub first_child: Vec<u32>,
    /// Per region: its sample count, and its extent (the RMS distance of
    /// its samples from their mean, or its triangle's size where that is
    /// larger: a region of one sample has no spread of its own).
    pub samples: Vec<u32>,
    pub extent: Vec<f32>,
}

impl Geometry {
    /// `features` must be the tree's own (its region count checked by the
    /// caller, its point indices by its parser).
    pub fn of(tree: &SplatTree, features: &FeatureTable) -> Result<Geometry, ReachError> {
        let triangles: Vec<Triangle> = features
            .regions
            .iter()
            .map(|r| {
                let p = r.points.map(|i| features.points[i as usize].position);
                let n = cross(sub(p[0], p[2]), sub(p[1], p[2]));
                let l = len(n);
                let n = if l > 0.0 { n.map(|v| v / l) } else { [0.0; 3] };
                Triangle {
                    a: p[0],
                    b: p[1],
                    c: p[2],
                    n,
                }
            })
            .collect();
        let count = tree.node_count();
        let mut centre = vec![[0.0f32; 3]; count];
        // Per region: sample count, sum of centres, sum of squared lengths.
        let mut sums = vec![(0u32, [0.0f64; 3], 0.0f64); triangles.len()];
        for (i, c) in centre.iter_mut().enumerate() {
            let n = tree.node(i);
            if n.kind != NodeKind::Sub {
                continue;
            }
            let Some(t) = triangles.get(n.region as usize) else {
                return Err(ReachError {
                    node: i,
                    reason: format!("region {} is not in the feature table", n.region),
                });
            };
            let p = t.at(n.alpha, n.beta, n.d);
            *c = p;
            if n.children == 0 {
                let r = &mut sums[n.region as usize];
                r.0 += 1;
                for (sum, v) in r.1.iter_mut().zip(p) {
                    *sum += v as f64;
                }
                r.2 += dot(p, p) as f64;
            }
        }
        let extent = sums
            .iter()
            .zip(&triangles)
            .map(|(&(n, sum, sq), t)| {
                if n == 0 {
                    return 0.0;
                }
                let n = n as f64;
                let mean = sum.map(|s| s / n);
                let var = (sq / n - mean.iter().map(|m| m * m).sum::<f64>()).max(0.0);
                (var.sqrt() as f32).max(t.size())
            })
            .collect();
        Ok(Geometry {
            centre,
            first_child: tree.first_children(),
            samples: sums.iter().map(|s| s.0).collect(),
            extent,
        })
    }

    /// Region `r`'s sample spacing: its extent over the square root of its
    /// sample count.
    pub fn spacing(&self, r: usize) -> f32 {
        self.extent[r] / (self.samples[r].max(1) as f32).sqrt()
    }

    /// Every region's spacing, in region order.
    pub fn spacings(&self) -> Vec<f32> {
        (0..self.samples.len()).map(|r| self.spacing(r)).collect()
    }

    /// The sphere about node `i`'s centre that holds its `children`
    /// children, each of the radius `radius` gives it.
    pub fn children_sphere(&self, i: usize, children: u8, radius: impl Fn(usize) -> f32) -> f32 {
        let first = self.first_child[i] as usize;
        (first..first + children as usize)
            .map(|c| len(sub(self.centre[c], self.centre[i])) + radius(c))
            .fold(0.0f32, f32::max)
    }
}

/// Measures every sub node of `tree` against its samples (at the neutral
/// pose, as decoded), and refuses the first whose radius exceeds
/// [`INNER_REACH`] or [`LEAF_REACH`], or the first region beyond
/// [`AREA_REACH`]. `features` must be the tree's own.
pub fn check(tree: &SplatTree, features: &FeatureTable) -> Result<Reach, ReachError> {
    check_with(tree, &Geometry::of(tree, features)?)
}

/// [`check`], with the tree's geometry already measured.
pub fn check_with(tree: &SplatTree, g: &Geometry) -> Result<Reach, ReachError> {
    let regions = g.samples.len();
    let mut area = vec![0.0f64; regions];
    let mut last_leaf = vec![0usize; regions];
    let mut reach = Reach::default();
    for i in 0..tree.node_count() {
        let n = tree.node(i);
        if n.kind != NodeKind::Sub {
            continue;
        }
        if n.children == 0 {
            let r = n.region as usize;
            let s = g.spacing(r);
            area[r] += (n.radius as f64).powi(2);
            last_leaf[r] = i;
            let ratio = n.radius / s;
            if ratio.is_nan() || ratio > LEAF_REACH {
                return Err(ReachError {
                    node: i,
                    reason: format!(
                        "sample radius {} is {ratio:.1} times its region's spacing ({s}); at most {LEAF_REACH}",
                        n.radius
                    ),
                });
            }
            reach.leaf = reach.leaf.max(ratio);
        } else {
            let tight = g.children_sphere(i, n.children, |c| tree.node(c).radius);
            let ratio = n.radius / tight;
            if ratio.is_nan() || ratio > INNER_REACH {
                return Err(ReachError {
                    node: i,
                    reason: format!(
                        "radius {} is {ratio:.2} times the sphere that holds its children ({tight}); at most {INNER_REACH}",
                        n.radius
                    ),
                });
            }
            reach.inner = reach.inner.max(ratio);
        }
    }
    for (r, &a) in area.iter().enumerate() {
        if g.samples[r] == 0 {
            continue;
        }
        let ratio = (a / (g.extent[r] as f64).powi(2)) as f32;
        if ratio.is_nan() || ratio > AREA_REACH {
            return Err(ReachError {
                node: last_leaf[r],
                reason: format!(
                    "region {r}'s {} samples cover {ratio:.0} discs of its extent ({}); at most {AREA_REACH}",
                    g.samples[r], g.extent[r]
                ),
            });
        }
        reach.area = reach.area.max(ratio);
    }
    Ok(reach)
}
