//! From pose weights to the deformed face: feature-point positions, region
//! frames, per-region stretch, and the deformed spheres of the tree.

use glam::Vec3;
use lianpu_format::features::FeatureTable;
use lianpu_format::poses::PoseLibrary;
use lianpu_format::tree::{Node, NodeKind, SplatTree};

use crate::frame::Frame;

/// (pose index, weight) pairs; the empty list is the neutral pose.
pub type Weights = [(u16, f32)];

/// Feature-point positions: neutral plus the weighted sum of each pose's
/// displacements. Poses that move disjoint points combine exactly.
pub fn points(features: &FeatureTable, poses: &PoseLibrary, weights: &Weights) -> Vec<Vec3> {
    let mut pts: Vec<Vec3> = features
        .points
        .iter()
        .map(|p| Vec3::from(p.position))
        .collect();
    for &(pose, w) in weights {
        let Some(p) = poses.poses.get(pose as usize) else {
            continue;
        };
        for d in &p.displacements {
            if let Some(x) = pts.get_mut(d.point as usize) {
                *x += Vec3::from(d.delta) * w;
            }
        }
    }
    pts
}

pub fn frames(features: &FeatureTable, points: &[Vec3]) -> Vec<Frame> {
    features
        .regions
        .iter()
        .map(|r| {
            let [a, b, c] = r.points.map(|p| points[p as usize]);
            Frame::new(a, b, c)
        })
        .collect()
}

/// Region frames at `weights`, with each region's normal blended from the
/// normals the region has in each pose alone: `normalize(n0 + sum of
/// w (n_pose - n0))`. A blend's own triangle can nearly collapse where no
/// single pose's does (the teeth when a jaw opens under an expression), and
/// its cross-product normal then turns at random, throwing every sample
/// offset along it off the face; the blended normal turns smoothly. A
/// single pose at full weight gets exactly its own triangle's normal, which
/// is what the compiler binds and computes residuals against.
pub fn blended_frames(
    features: &FeatureTable,
    poses: &PoseLibrary,
    neutral: &[Frame],
    weights: &Weights,
) -> Vec<Frame> {
    blend(features, poses, neutral, weights).0
}

/// One pose of a blend: its weight and the region frames it has alone, at
/// full weight (where its residuals were measured).
struct Alone {
    pose: u16,
    weight: f32,
    frames: Vec<Frame>,
}

fn blend(
    features: &FeatureTable,
    poses: &PoseLibrary,
    neutral: &[Frame],
    weights: &Weights,
) -> (Vec<Frame>, Vec<Alone>) {
    let pts = points(features, poses, weights);
    if neutral.len() != features.regions.len() {
        return (frames(features, &pts), Vec::new());
    }
    let mut normals: Vec<Vec3> = neutral.iter().map(|f| f.n).collect();
    let mut alone_poses = Vec::new();
    for &(pose, w) in weights {
        if w == 0.0 || poses.poses.get(pose as usize).is_none() {
            continue;
        }
        let alone = frames(features, &points(features, poses, &[(pose, 1.0)]));
        for (r, f) in alone.iter().enumerate() {
            normals[r] += (f.n - neutral[r].n) * w;
        }
        alone_poses.push(Alone {
            pose,
            weight: w,
            frames: alone,
        });
    }
    let blended = features
        .regions
        .iter()
        .zip(normals)
        .map(|(r, n)| {
            let [a, b, c] = r.points.map(|p| pts[p as usize]);
            let mut f = Frame::new(a, b, c);
            if let Some(n) = n.try_normalize() {
                f.n = n;
            }
            f
        })
        .collect();
    (blended, alone_poses)
}

/// Everything a frame of animation needs from the feature level, computed
/// on the CPU (about 10^3 points and regions).
///
/// Residuals are applied in model space: each pose's (alpha, beta, d)
/// correction is evaluated on the triangle that pose gives the region
/// alone (where the compiler measured it), and the offsets add with the
/// poses' weights. A correction applied to a blend's own triangle instead
/// is multiplied by edges it was not made for: a tooth bound to a region
/// that shrinks in one pose then flew 200 mm in a blend.
pub struct Deformed {
    pub frames: Vec<Frame>,
    /// Per region: largest singular value of its map from the neutral pose.
    pub stretch: Vec<f32>,
    /// Per region: how far residuals may move a sample beyond the affine
    /// map, in model units, at these weights.
    pub residual_reach: Vec<f32>,
    alone: Vec<Alone>,
    /// The model-space offsets of the samples with residuals, sorted by
    /// node (filled by `with_residuals` or `with_residuals_from_tree`;
    /// without one of them, no residual is applied).
    offsets: Vec<(u32, Vec3)>,
}

impl Deformed {
    pub fn new(
        features: &FeatureTable,
        poses: &PoseLibrary,
        neutral: &[Frame],
        weights: &Weights,
    ) -> Deformed {
        let (frames, alone) = blend(features, poses, neutral, weights);
        let stretch = neutral
            .iter()
            .zip(&frames)
            .map(|(n, f)| n.stretch_to(f))
            .collect();
        Deformed {
            frames,
            stretch,
            residual_reach: vec![0.0; features.regions.len()],
            alone,
            offsets: Vec::new(),
        }
    }

    /// Drops the residuals (a renderer that does not apply them).
    pub fn without_residuals(mut self) -> Deformed {
        self.alone.clear();
        self.offsets.clear();
        self.residual_reach.iter_mut().for_each(|r| *r = 0.0);
        self
    }

    /// Applies the residuals of samples placed by `place` (node to its
    /// region and neutral local coordinates), and fills `residual_reach`
    /// so that region spheres still bound the samples they move.
    fn apply_residuals(
        self,
        poses: &PoseLibrary,
        place: impl Fn(u32) -> Option<(u16, Vec3)>,
    ) -> Deformed {
        self.sum_residuals(|a| {
            std::borrow::Cow::Owned(pose_offsets(poses, a.pose, &a.frames, &place))
        })
    }

    /// Sums each active pose's offsets at full weight (`at_one`) times its
    /// weight, and the reach they give each region.
    fn sum_residuals<'a>(
        mut self,
        at_one: impl Fn(&Alone) -> std::borrow::Cow<'a, [(u32, u16, Vec3)]>,
    ) -> Deformed {
        let mut sum: Vec<(u32, u16, Vec3)> = Vec::new();
        for a in &self.alone {
            sum = merge_offsets(&sum, &at_one(a), a.weight);
        }
        for &(_, region, offset) in &sum {
            if let Some(reach) = self.residual_reach.get_mut(region as usize) {
                *reach = reach.max(offset.length());
            }
        }
        self.offsets = sum.into_iter().map(|(n, _, o)| (n, o)).collect();
        self
    }

    /// Applies residuals, placing samples by walking the tree.
    pub fn with_residuals_from_tree(self, tree: &SplatTree, poses: &PoseLibrary) -> Deformed {
        self.apply_residuals(poses, |node| {
            ((node as usize) < tree.node_count()).then(|| {
                let n = tree.node(node as usize);
                (n.region, Vec3::new(n.alpha, n.beta, n.d))
            })
        })
    }

    /// Applies residuals, placing samples from their places gathered once
    /// per character, without the tree. With each pose's offsets made
    /// once (`ResidualNodes::new`), a frame only sums the active poses'
    /// sorted lists: at 4 M samples the per-pose evaluation of every
    /// residual took 60 ms a frame.
    pub fn with_residuals(self, nodes: &ResidualNodes, poses: &PoseLibrary) -> Deformed {
        if nodes.per_pose.is_empty() {
            return self.apply_residuals(poses, |node| nodes.places.get(&node).copied());
        }
        self.sum_residuals(|a| {
            std::borrow::Cow::Borrowed(nodes.per_pose.get(a.pose as usize).map_or(&[][..], |l| l))
        })
    }

    /// The model-space offset residuals give node `node` (zero for most).
    pub fn residual_offset(&self, node: u32) -> Vec3 {
        self.offsets
            .binary_search_by_key(&node, |&(n, _)| n)
            .map_or(Vec3::ZERO, |k| self.offsets[k].1)
    }

    /// This frame's residual offsets, (node, model-space offset), sorted by
    /// node: what the GPU looks samples up in.
    pub fn residual_list(&self) -> &[(u32, Vec3)] {
        &self.offsets
    }

    /// Deformed centre and radius of a sub node (a sample or inner node
    /// below a region).
    pub fn sub_sphere(&self, index: u32, n: &Node) -> (Vec3, f32) {
        let r = n.region as usize;
        let centre =
            self.frames[r].to_model(Vec3::new(n.alpha, n.beta, n.d)) + self.residual_offset(index);
        (centre, n.radius * self.stretch[r])
    }
}

/// A drawn sample grows with its region's stretch at most this much: where
/// a region nearly tears (the teeth as the jaw drops), its stretch is
/// large and a sample drawn at its bounding radius became a disc across
/// the mouth. Bounding spheres keep the full stretch (culling and the cut
/// stay conservative); only what is drawn is capped.
pub const MAX_DRAW_STRETCH: f32 = 2.0;

impl Deformed {
    /// The radius to draw node `n` at, given its bounding sphere's radius.
    pub fn drawn_radius(&self, n: &Node, sphere_radius: f32) -> f32 {
        match n.kind {
            NodeKind::Sub => n.radius * self.stretch[n.region as usize].min(MAX_DRAW_STRETCH),
            _ => sphere_radius,
        }
    }
}

/// A pose's residual offsets at full weight, in model space, on the
/// triangles the pose gives the regions alone: (node, region, offset),
/// sorted by node.
fn pose_offsets(
    poses: &PoseLibrary,
    pose: u16,
    frames: &[Frame],
    place: &impl Fn(u32) -> Option<(u16, Vec3)>,
) -> Vec<(u32, u16, Vec3)> {
    let scales = poses.residual_scales();
    let Some(p) = poses.poses.get(pose as usize) else {
        return Vec::new();
    };
    let mut out: Vec<(u32, u16, Vec3)> = p
        .residuals
        .iter()
        .filter_map(|r| {
            let (region, local) = place(r.node)?;
            let f = frames.get(region as usize)?;
            let delta = Vec3::from(r.delta(scales));
            Some((
                r.node,
                region,
                f.to_model(local + delta) - f.to_model(local),
            ))
        })
        .collect();
    out.sort_by_key(|&(n, _, _)| n);
    // A node listed twice moves by both.
    out.dedup_by(|later, kept| {
        let same = later.0 == kept.0;
        if same {
            kept.2 += later.2;
        }
        same
    });
    out
}

/// `sum` plus `weight` times `add`, both sorted by node: offsets of a node
/// in both add.
fn merge_offsets(
    sum: &[(u32, u16, Vec3)],
    add: &[(u32, u16, Vec3)],
    weight: f32,
) -> Vec<(u32, u16, Vec3)> {
    use std::cmp::Ordering;
    let mut out = Vec::with_capacity(sum.len() + add.len());
    let (mut i, mut j) = (0, 0);
    loop {
        let order = match (sum.get(i), add.get(j)) {
            (None, None) => return out,
            (Some(_), None) => Ordering::Less,
            (None, Some(_)) => Ordering::Greater,
            (Some(s), Some(a)) => s.0.cmp(&a.0),
        };
        match order {
            Ordering::Less => {
                out.push(sum[i]);
                i += 1;
            }
            Ordering::Greater => {
                let (n, r, o) = add[j];
                out.push((n, r, o * weight));
                j += 1;
            }
            Ordering::Equal => {
                let (n, r, o) = sum[i];
                out.push((n, r, o + add[j].2 * weight));
                i += 1;
                j += 1;
            }
        }
    }
}

/// Where each node that any pose has a residual for sits: its region and
/// neutral local coordinates, and (from `new`) each pose's offsets at full
/// weight. Gathered once per character, so a frame can apply and bound
/// residual motion without walking the tree or evaluating every residual.
#[derive(Clone, Debug, Default)]
pub struct ResidualNodes {
    places: std::collections::HashMap<u32, (u16, Vec3)>,
    /// Per pose: `pose_offsets` at full weight.
    per_pose: Vec<Vec<(u32, u16, Vec3)>>,
}

impl ResidualNodes {
    /// From (node, region, neutral local coordinates) triples.
    pub fn from_places(places: impl IntoIterator<Item = (u32, u16, Vec3)>) -> ResidualNodes {
        ResidualNodes {
            places: places.into_iter().map(|(n, r, l)| (n, (r, l))).collect(),
            per_pose: Vec::new(),
        }
    }

    pub fn new(tree: &SplatTree, features: &FeatureTable, poses: &PoseLibrary) -> ResidualNodes {
        let mut places = std::collections::HashMap::new();
        for p in &poses.poses {
            for r in &p.residuals {
                if (r.node as usize) < tree.node_count() {
                    let n = tree.node(r.node as usize);
                    places.insert(r.node, (n.region, Vec3::new(n.alpha, n.beta, n.d)));
                }
            }
        }
        let place = |node: u32| places.get(&node).copied();
        let per_pose = (0..poses.poses.len())
            .map(|k| {
                let alone = frames(features, &points(features, poses, &[(k as u16, 1.0)]));
                pose_offsets(poses, k as u16, &alone, &place)
            })
            .collect();
        ResidualNodes { places, per_pose }
    }
}

/// The upper nodes (clusters and regions) alone, gathered once per tree so
/// that a frame touches only them, not every node.
pub struct UpperTree {
    entries: Vec<UpperEntry>,
    /// Upper-table indices of the clusters' children, in order.
    children: Vec<u32>,
}

enum UpperEntry {
    Region {
        region: usize,
        centre: Vec3,
        radius: f32,
    },
    Cluster {
        children: std::ops::Range<usize>,
    },
}

impl UpperTree {
    pub fn new(tree: &SplatTree) -> UpperTree {
        let first = tree.first_children();
        let mut entries = Vec::with_capacity(tree.header.upper_count as usize);
        let mut children = Vec::new();
        for (i, &first_child) in first.iter().enumerate() {
            let node = tree.node(i);
            match node.kind {
                NodeKind::Sub => {}
                NodeKind::Region => {
                    let u = tree.upper(node.upper).expect("validated at parse");
                    entries.push(UpperEntry::Region {
                        region: node.region as usize,
                        centre: Vec3::from(u.centre),
                        radius: u.radius,
                    });
                }
                NodeKind::Cluster => {
                    let start = children.len();
                    children.extend(
                        (first_child..first_child + node.children as u32)
                            .map(|k| tree.node(k as usize).upper),
                    );
                    entries.push(UpperEntry::Cluster {
                        children: start..children.len(),
                    });
                }
            }
        }
        UpperTree { entries, children }
    }
}

/// Deformed spheres of the upper nodes (indexed like the upper table): a
/// region's neutral sphere carried by its affine map, radius times stretch
/// plus residual reach (it bounds every sample below, whatever the
/// subdivision); clusters refitted from their children. This is the CPU's
/// share of every frame on both the CPU and the GPU path.
pub fn upper_spheres(upper: &UpperTree, def: &Deformed, neutral: &[Frame]) -> Vec<(Vec3, f32)> {
    let mut out = vec![(Vec3::ZERO, 0.0f32); upper.entries.len()];
    // Upper indices follow breadth-first order, so a cluster's children
    // have larger indices: walking backwards fits each cluster after them.
    for (i, entry) in upper.entries.iter().enumerate().rev() {
        out[i] = match entry {
            &UpperEntry::Region {
                region: r,
                centre,
                radius,
            } => {
                let (from, to) = (&neutral[r], &def.frames[r]);
                (
                    to.to_model(from.to_local(centre)),
                    radius * def.stretch[r] + def.residual_reach[r],
                )
            }
            UpperEntry::Cluster { children } => {
                let kids = || {
                    upper.children[children.clone()]
                        .iter()
                        .map(|&k| out[k as usize])
                };
                let (lo, hi) = kids().fold((Vec3::MAX, Vec3::MIN), |(lo, hi), (c, r)| {
                    (lo.min(c - r), hi.max(c + r))
                });
                let centre = 0.5 * (lo + hi);
                let radius = kids()
                    .map(|(c, r)| centre.distance(c) + r)
                    .fold(0.0, f32::max);
                (centre, radius * (1.0 + 1e-6))
            }
        };
    }
    out
}

/// Deformed bounding spheres of every node, as the GPU path computes them:
/// a sub node's centre follows its region's frame (plus its residual) and
/// its radius grows by the region's stretch (the largest singular value of
/// the affine map keeps an affine image of a child sphere inside the image
/// of its parent) plus, for inner nodes, the reach of the region's
/// residuals; region and cluster nodes as `upper_spheres`.
pub fn spheres(tree: &SplatTree, def: &Deformed, neutral: &[Frame]) -> Vec<(Vec3, f32)> {
    let upper = upper_spheres(&UpperTree::new(tree), def, neutral);
    (0..tree.node_count())
        .map(|i| {
            let node = tree.node(i);
            match node.kind {
                NodeKind::Sub => {
                    let (c, r) = def.sub_sphere(i as u32, &node);
                    let reach = if node.children > 0 {
                        def.residual_reach[node.region as usize]
                    } else {
                        0.0
                    };
                    (c, r + reach)
                }
                _ => upper[node.upper as usize],
            }
        })
        .collect()
}

/// The radius each node is drawn at (`Deformed::drawn_radius`), given the
/// bounding spheres `spheres` of `spheres()`: what the cut measures.
pub fn drawn_radii(tree: &SplatTree, def: &Deformed, spheres: &[(Vec3, f32)]) -> Vec<f32> {
    spheres
        .iter()
        .enumerate()
        .map(|(i, &(_, r))| def.drawn_radius(&tree.node(i), r))
        .collect()
}
