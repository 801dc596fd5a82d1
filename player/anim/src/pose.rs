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

/// Deformed bounding spheres of every node, as the GPU path computes them:
/// a sub node's centre follows its region's frame (plus its residual) and
/// its radius grows by the region's stretch (the largest singular value of
/// the affine map keeps an affine image of a child sphere inside the image
/// of its parent) plus, for inner nodes, the reach of the region's
/// residuals; region and cluster nodes are refitted from their children on
/// the CPU (a few thousand a frame).
pub fn spheres(tree: &SplatTree, def: &Deformed) -> Vec<(Vec3, f32)> {
    let n = tree.node_count();
    let first = tree.first_children();
    let mut out = vec![(Vec3::ZERO, 0.0f32); n];
    for i in (0..n).rev() {
        let node = tree.node(i);
        out[i] = match node.kind {
            NodeKind::Sub => {
                let (c, r) = def.sub_sphere(i as u32, &node);
                let reach = if node.children > 0 {
                    def.residual_reach[node.region as usize]
                } else {
                    0.0
                };
                (c, r + reach)
            }
            _ => {
                let kids = first[i] as usize..first[i] as usize + node.children as usize;
                let (lo, hi) = kids.clone().fold((Vec3::MAX, Vec3::MIN), |(lo, hi), k| {
                    (lo.min(out[k].0 - out[k].1), hi.max(out[k].0 + out[k].1))
                });
                let centre = 0.5 * (lo + hi);
                let radius = kids
                    .map(|k| centre.distance(out[k].0) + out[k].1)
                    .fold(0.0, f32::max);
                (centre, radius * (1.0 + 1e-6))
            }
        };
    }
    out
}
