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

/// Everything a frame of animation needs from the feature level, computed
/// on the CPU (about 10^3 points and regions).
pub struct Deformed {
    pub frames: Vec<Frame>,
    /// Per region: largest singular value of its map from the neutral pose.
    pub stretch: Vec<f32>,
    /// Per region: how far residuals may move a sample beyond the affine
    /// map, in model units, at these weights.
    pub residual_reach: Vec<f32>,
    /// Per tree node: (alpha, beta, d) corrections of samples with residuals.
    residual: std::collections::HashMap<u32, Vec3>,
}

impl Deformed {
    pub fn new(
        features: &FeatureTable,
        poses: &PoseLibrary,
        neutral: &[Frame],
        weights: &Weights,
    ) -> Deformed {
        let frames = frames(features, &points(features, poses, weights));
        let stretch = neutral
            .iter()
            .zip(&frames)
            .map(|(n, f)| n.stretch_to(f))
            .collect();
        let mut residual: std::collections::HashMap<u32, Vec3> = std::collections::HashMap::new();
        for &(pose, w) in weights {
            let Some(p) = poses.poses.get(pose as usize) else {
                continue;
            };
            for r in &p.residuals {
                let delta = Vec3::new(
                    r.d_alpha as f32 * poses.residual_ab_scale,
                    r.d_beta as f32 * poses.residual_ab_scale,
                    r.d_d as f32 * poses.residual_d_scale,
                ) * w;
                *residual.entry(r.node).or_default() += delta;
            }
        }
        Deformed {
            frames,
            stretch,
            residual_reach: vec![0.0; features.regions.len()],
            residual,
        }
    }

    /// Drops the residuals (a renderer that does not apply them).
    pub fn without_residuals(mut self) -> Deformed {
        self.residual.clear();
        self.residual_reach.iter_mut().for_each(|r| *r = 0.0);
        self
    }

    /// Fills `residual_reach` from the tree, so region spheres can still
    /// bound samples that residuals move.
    pub fn with_residual_reach(mut self, tree: &SplatTree) -> Deformed {
        for (&node, delta) in &self.residual {
            let n = tree.node(node as usize);
            let f = &self.frames[n.region as usize];
            let moved = f
                .to_model(Vec3::new(n.alpha, n.beta, n.d) + *delta)
                .distance(f.to_model(Vec3::new(n.alpha, n.beta, n.d)));
            let reach = &mut self.residual_reach[n.region as usize];
            *reach = reach.max(moved);
        }
        self
    }

    /// Fills `residual_reach` from the residual nodes' places (gathered
    /// once per character), without the tree.
    pub fn with_reach(mut self, nodes: &ResidualNodes) -> Deformed {
        for (&node, delta) in &self.residual {
            let Some(&(region, local)) = nodes.places.get(&node) else {
                continue;
            };
            let f = &self.frames[region as usize];
            let moved = f.to_model(local + *delta).distance(f.to_model(local));
            let reach = &mut self.residual_reach[region as usize];
            *reach = reach.max(moved);
        }
        self
    }

    /// This frame's residuals, (node, (alpha, beta, d) correction), sorted
    /// by node: what the GPU looks samples up in.
    pub fn residual_list(&self) -> Vec<(u32, Vec3)> {
        let mut v: Vec<(u32, Vec3)> = self.residual.iter().map(|(&n, &d)| (n, d)).collect();
        v.sort_unstable_by_key(|&(n, _)| n);
        v
    }

    /// Deformed centre and radius of a sub node (a sample or inner node
    /// below a region).
    pub fn sub_sphere(&self, index: u32, n: &Node) -> (Vec3, f32) {
        let mut l = Vec3::new(n.alpha, n.beta, n.d);
        if let Some(d) = self.residual.get(&index) {
            l += *d;
        }
        let r = n.region as usize;
        (self.frames[r].to_model(l), n.radius * self.stretch[r])
    }
}

/// Where each node that any pose has a residual for sits: its region and
/// neutral local coordinates. Gathered once per character, so a frame can
/// bound residual motion without walking the tree.
#[derive(Clone, Debug, Default)]
pub struct ResidualNodes {
    places: std::collections::HashMap<u32, (u16, Vec3)>,
}

impl ResidualNodes {
    pub fn new(tree: &SplatTree, poses: &PoseLibrary) -> ResidualNodes {
        let mut places = std::collections::HashMap::new();
        for p in &poses.poses {
            for r in &p.residuals {
                if (r.node as usize) < tree.node_count() {
                    let n = tree.node(r.node as usize);
                    places.insert(r.node, (n.region, Vec3::new(n.alpha, n.beta, n.d)));
                }
            }
        }
        ResidualNodes { places }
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
