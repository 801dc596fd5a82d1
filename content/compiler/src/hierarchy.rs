//! The bounding-sphere hierarchy: root, one balanced subtree per action
//! unit down to the region spheres, then each region's samples split into
//! balanced quarters in model space down to single samples, laid out
//! breadth-first.

use std::collections::VecDeque;

use glam::Vec3;
use lianpu_format::quant;
use lianpu_format::tree::{cone_class, NodeKind, NodeRecord, TreeData, UpperNode, NO_REGION};

use crate::binding::Binding;
use crate::samples::Sample;
use lianpu_model::frame::Frame;

pub const NO_UNIT: u8 = 0xFF;

struct ANode {
    kind: NodeKind,
    region: u16,
    unit: u8,
    children: Vec<u32>,
    sample: Option<u32>,
    centre: Vec3,
    radius: f32,
    normal: Vec3,
    leaves: u32,
    /// Quantised (alpha, beta, d) and radius of a Sub node.
    q: (u16, u16, i16, u8),
}

pub struct BuiltTree {
    pub data: TreeData,
    /// Breadth-first index of each node's parent (the root's is itself).
    pub parent: Vec<u32>,
    /// The sample each breadth-first node stands for, where it is a leaf.
    pub sample_of_node: Vec<Option<u32>>,
    /// Breadth-first node of each sample.
    pub node_of_sample: Vec<u32>,
    /// Leaves under each breadth-first node.
    pub leaves: Vec<u32>,
    /// Decoded sphere of every node (model space, neutral pose), for checks.
    pub spheres: Vec<(Vec3, f32)>,
}

struct Builder<'a> {
    nodes: Vec<ANode>,
    samples: &'a [Sample],
    bindings: &'a [Binding],
}

impl Builder<'_> {
    fn push(
        &mut self,
        kind: NodeKind,
        region: u16,
        unit: u8,
        children: Vec<u32>,
        sample: Option<u32>,
    ) -> u32 {
        self.nodes.push(ANode {
            kind,
            region,
            unit,
            children,
            sample,
            centre: Vec3::ZERO,
            radius: 0.0,
            normal: Vec3::ZERO,
            leaves: 0,
            q: (0, 0, 0, 0),
        });
        self.nodes.len() as u32 - 1
    }

    fn leaf(&mut self, region: u16, s: u32) -> u32 {
        self.push(NodeKind::Sub, region, NO_UNIT, Vec::new(), Some(s))
    }

    /// Children of a node over samples `ids` of a region: the samples
    /// halved twice in model space, each time across the longest side of
    /// their bounds, into at most four balanced groups, down to single
    /// samples. Not by subdividing the region's triangle in its (alpha,
    /// beta) plane, as the thesis did: samples on two sheets of a curved
    /// surface (the front and back of an ear, lips, eyelids) share those
    /// coordinates, and a node holding both was a sphere around both; at
    /// 1 M samples an 8 px cut drew 114 k splats that way and 53 k this way
    /// (`lianpu-player bench --threshold 8`).
    fn split(&mut self, region: u16, ids: &[u32]) -> Vec<u32> {
        if ids.len() <= 4 {
            return ids.iter().map(|&s| self.leaf(region, s)).collect();
        }
        let groups: Vec<Vec<u32>> = self
            .halve_samples(ids.to_vec())
            .into_iter()
            .flat_map(|half| self.halve_samples(half))
            .filter(|g| !g.is_empty())
            .collect();
        groups
            .into_iter()
            .map(|g| {
                if g.len() == 1 {
                    self.leaf(region, g[0])
                } else {
                    let children = self.split(region, &g);
                    self.push(NodeKind::Sub, region, NO_UNIT, children, None)
                }
            })
            .collect()
    }

    /// A balanced cluster over `ids`: split along the longest axis twice
    /// into four equal groups until at most four remain.
    fn cluster(&mut self, ids: Vec<u32>, unit: u8, wrap_single: bool) -> u32 {
        if ids.len() == 1 && !wrap_single {
            return ids[0];
        }
        if ids.len() <= 4 {
            return self.push(NodeKind::Cluster, NO_REGION, unit, ids, None);
        }
        let mut groups = vec![ids];
        for _ in 0..2 {
            groups = groups.into_iter().flat_map(|g| self.halve(g)).collect();
        }
        let children = groups
            .into_iter()
            .filter(|g| !g.is_empty())
            .map(|g| self.cluster(g, unit, false))
            .collect();
        self.push(NodeKind::Cluster, NO_REGION, unit, children, None)
    }

    /// Samples `ids` halved across the longest side of their bounds.
    fn halve_samples(&self, ids: Vec<u32>) -> [Vec<u32>; 2] {
        halve_by(ids, |s| self.samples[s as usize].position)
    }

    /// Nodes `ids` halved across the longest side of their centres' bounds.
    fn halve(&self, ids: Vec<u32>) -> [Vec<u32>; 2] {
        halve_by(ids, |i| self.nodes[i as usize].centre)
    }

    /// Float spheres, leaf counts and normals, children before parents.
    fn fit(&mut self, i: u32) {
        let children = self.nodes[i as usize].children.clone();
        for &c in &children {
            self.fit(c);
        }
        let n = &self.nodes[i as usize];
        let (centre, radius, normal, leaves) = if let Some(s) = n.sample {
            let s = &self.samples[s as usize];
            (s.position, s.radius, s.normal, 1)
        } else {
            let (lo, hi) = children
                .iter()
                .fold((Vec3::MAX, Vec3::MIN), |(lo, hi), &c| {
                    let c = &self.nodes[c as usize];
                    (lo.min(c.centre - c.radius), hi.max(c.centre + c.radius))
                });
            let centre = 0.5 * (lo + hi);
            let radius = children
                .iter()
                .map(|&c| {
                    centre.distance(self.nodes[c as usize].centre) + self.nodes[c as usize].radius
                })
                .fold(0.0, f32::max);
            let leaves = children
                .iter()
                .map(|&c| self.nodes[c as usize].leaves)
                .sum();
            let normal = children
                .iter()
                .map(|&c| self.nodes[c as usize].normal * self.nodes[c as usize].leaves as f32)
                .sum::<Vec3>()
                .normalize_or_zero();
            (centre, radius, normal, leaves)
        };
        let n = &mut self.nodes[i as usize];
        (n.centre, n.radius, n.normal, n.leaves) = (centre, radius, normal, leaves);
    }

    /// Replaces Sub spheres by their quantised values, and grows every
    /// parent so that it bounds its children as decoded. Children first.
    fn quantise(
        &mut self,
        i: u32,
        frames: &[Frame],
        d_scale: f32,
        radius_min: f32,
    ) -> Result<(), String> {
        let children = self.nodes[i as usize].children.clone();
        for &c in &children {
            self.quantise(c, frames, d_scale, radius_min)?;
        }
        let n = &self.nodes[i as usize];
        let centre = match n.kind {
            NodeKind::Sub => {
                let frame = &frames[n.region as usize];
                // An inner sphere's centre may move anywhere (its radius
                // is refitted below), so clamp it into range; a sample may not.
                let local = match n.sample {
                    Some(s) => self.bindings[s as usize].local,
                    None => {
                        let l = frame.to_local(n.centre);
                        let ab = |v: f32| v.clamp(quant::AB_MIN, quant::AB_MIN + quant::AB_RANGE);
                        Vec3::new(
                            ab(l.x),
                            ab(l.y),
                            l.z.clamp(-32767.0 * d_scale, 32767.0 * d_scale),
                        )
                    }
                };
                let (Some(a), Some(b), Some(d)) = (
                    quant::encode_ab(local.x),
                    quant::encode_ab(local.y),
                    quant::encode_d(local.z, d_scale),
                ) else {
                    return Err(format!("node in region {} has coordinates {local:?} outside the quantisation range", n.region));
                };
                let decoded = Vec3::new(
                    quant::decode_ab(a),
                    quant::decode_ab(b),
                    quant::decode_d(d, d_scale),
                );
                let centre = frame.to_model(decoded);
                let need = if n.sample.is_some() {
                    n.radius
                } else {
                    self.bound(centre, &children)
                };
                let rq = quant::encode_radius(need, radius_min)
                    .ok_or_else(|| format!("radius {need} beyond the quantisation range"))?;
                let n = &mut self.nodes[i as usize];
                n.q = (a, b, d, rq);
                n.radius = quant::decode_radius(rq, radius_min);
                centre
            }
            _ => {
                let r = self.bound(n.centre, &children);
                let n = &mut self.nodes[i as usize];
                // f32 rounding in a reader's own distance sum must not
                // leave a child poking out of its parent.
                n.radius = r * (1.0 + 1e-5) + 1e-6;
                n.centre
            }
        };
        self.nodes[i as usize].centre = centre;
        Ok(())
    }

    fn bound(&self, centre: Vec3, children: &[u32]) -> f32 {
        children
            .iter()
            .map(|&c| {
                centre.distance(self.nodes[c as usize].centre) + self.nodes[c as usize].radius
            })
            .fold(0.0, f32::max)
    }
}

pub fn build(
    frames: &[Frame],
    units: &[u8],
    samples: &[Sample],
    bindings: &[Binding],
) -> Result<BuiltTree, String> {
    let mut by_region: Vec<Vec<u32>> = vec![Vec::new(); frames.len()];
    for (i, b) in bindings.iter().enumerate() {
        by_region[b.region as usize].push(i as u32);
    }
    let mut bld = Builder {
        nodes: Vec::new(),
        samples,
        bindings,
    };
    let mut by_unit: Vec<Vec<u32>> =
        vec![Vec::new(); lianpu_format::action_units::ACTION_UNITS.len()];
    for (r, ids) in by_region.iter().enumerate() {
        if ids.is_empty() {
            continue;
        }
        let children = bld.split(r as u16, ids);
        let node = bld.push(NodeKind::Region, r as u16, units[r], children, None);
        bld.fit(node);
        by_unit[units[r] as usize].push(node);
    }
    let mut unit_roots = Vec::new();
    for (u, regions) in by_unit.into_iter().enumerate() {
        if !regions.is_empty() {
            let root = bld.cluster(regions, u as u8, true);
            bld.fit(root);
            unit_roots.push(root);
        }
    }
    if unit_roots.is_empty() {
        return Err("no sample is bound to any region".into());
    }
    let root = bld.cluster(unit_roots, NO_UNIT, true);
    bld.fit(root);

    let d_max = bld
        .nodes
        .iter()
        .filter(|n| n.kind == NodeKind::Sub)
        .map(|n| match n.sample {
            Some(s) => bindings[s as usize].local.z.abs(),
            None => frames[n.region as usize].to_local(n.centre).z.abs(),
        })
        .fold(0.0, f32::max);
    let d_scale = (d_max * 1.05).max(1e-6) / 32767.0;
    let (r_lo, r_hi) = bld
        .nodes
        .iter()
        .filter(|n| n.kind == NodeKind::Sub)
        .fold((f32::MAX, 0.0f32), |(lo, hi), n| {
            (lo.min(n.radius), hi.max(n.radius))
        });
    // Leave headroom for parents growing to bound quantised children.
    let radius_min = r_lo
        .max(r_hi * 4.0 / 2f32.powf(255.0 / quant::RADIUS_STEPS_PER_OCTAVE))
        .max(1e-7);
    bld.quantise(root, frames, d_scale, radius_min)?;

    // Breadth-first layout.
    let mut order = Vec::with_capacity(bld.nodes.len());
    let mut parent = Vec::with_capacity(bld.nodes.len());
    let mut depth_of = Vec::with_capacity(bld.nodes.len());
    let mut queue = VecDeque::from([(root, 0u32, 0u32)]);
    while let Some((n, p, depth)) = queue.pop_front() {
        let me = order.len() as u32;
        order.push(n);
        parent.push(p);
        depth_of.push(depth);
        for &c in &bld.nodes[n as usize].children {
            queue.push_back((c, me, depth + 1));
        }
    }
    let mut level_starts = Vec::new();
    for (i, &d) in depth_of.iter().enumerate() {
        if d as usize == level_starts.len() {
            level_starts.push(i as u32);
        }
    }
    let mut upper = Vec::new();
    let mut records = Vec::with_capacity(order.len());
    let mut sample_of_node = Vec::with_capacity(order.len());
    let mut node_of_sample = vec![u32::MAX; samples.len()];
    let mut leaves = Vec::with_capacity(order.len());
    let mut spheres = Vec::with_capacity(order.len());
    for (bfs, &n) in order.iter().enumerate() {
        let a = &bld.nodes[n as usize];
        let children = a.children.len() as u8;
        records.push(match a.kind {
            NodeKind::Sub => NodeRecord::Sub {
                alpha: a.q.0,
                beta: a.q.1,
                d: a.q.2,
                normal: quant::encode_normal(a.normal.to_array()),
                radius: a.q.3,
                region: a.region,
                children,
                cone: 0,
            },
            kind => {
                upper.push(UpperNode {
                    centre: a.centre.to_array(),
                    radius: a.radius,
                    normal: a.normal.to_array(),
                    action_unit: a.unit,
                    region: a.region,
                });
                NodeRecord::Upper {
                    kind,
                    upper: upper.len() as u32 - 1,
                    region: a.region,
                    children,
                    cone: 0,
                }
            }
        });
        sample_of_node.push(a.sample);
        if let Some(s) = a.sample {
            node_of_sample[s as usize] = bfs as u32;
        }
        leaves.push(a.leaves);
        spheres.push((a.centre, a.radius));
    }
    set_cones(&mut records, &upper, &parent);
    let mut data = TreeData {
        tree_id: 0,
        region_count: frames.len() as u32,
        d_scale,
        radius_min,
        level_starts,
        upper,
        nodes: records,
    };
    data.tree_id = u64::from_le_bytes(sha2_prefix(&data.encode()));
    Ok(BuiltTree {
        data,
        parent,
        sample_of_node,
        node_of_sample,
        leaves,
        spheres,
    })
}

/// `ids` halved across the longest side of the bounds of their positions
/// `at` (ties broken by id, so builds are deterministic).
fn halve_by(mut ids: Vec<u32>, at: impl Fn(u32) -> Vec3) -> [Vec<u32>; 2] {
    let (lo, hi) = ids.iter().fold((Vec3::MAX, Vec3::MIN), |(lo, hi), &i| {
        (lo.min(at(i)), hi.max(at(i)))
    });
    let axis = (hi - lo).max_position();
    ids.sort_by(|&a, &b| at(a)[axis].total_cmp(&at(b)[axis]).then(a.cmp(&b)));
    let back = ids.split_off(ids.len() / 2);
    [ids, back]
}

/// Each node's normal-cone class: the largest angle between its normal and
/// the normal of any sample below it, as a reader decodes both, so that the
/// cut may drop a whole subtree that faces away from the eye.
fn set_cones(records: &mut [NodeRecord], upper: &[UpperNode], parent: &[u32]) {
    let normal = |r: &NodeRecord| -> Vec3 {
        match *r {
            NodeRecord::Sub { normal, .. } => Vec3::from(quant::decode_normal(normal)),
            NodeRecord::Upper { upper: u, .. } => Vec3::from(upper[u as usize].normal),
        }
    };
    let normals: Vec<Vec3> = records.iter().map(normal).collect();
    let mut worst = vec![0.0f32; records.len()];
    for (leaf, r) in records.iter().enumerate() {
        if !matches!(r, NodeRecord::Sub { children: 0, .. }) {
            continue;
        }
        let n = normals[leaf];
        let mut at = leaf;
        loop {
            // A hundredth of a degree for a reader's own rounding.
            let deg = n.dot(normals[at]).clamp(-1.0, 1.0).acos().to_degrees() + 0.01;
            worst[at] = worst[at].max(deg);
            if at == 0 {
                break;
            }
            at = parent[at] as usize;
        }
    }
    for (r, &w) in records.iter_mut().zip(&worst) {
        let class = cone_class(w);
        match r {
            NodeRecord::Sub { cone, .. } | NodeRecord::Upper { cone, .. } => *cone = class,
        }
    }
}

fn sha2_prefix(bytes: &[u8]) -> [u8; 8] {
    use sha2::Digest;
    let d = sha2::Sha256::digest(bytes);
    let mut out = [0u8; 8];
    out.copy_from_slice(&d[..8]);
    out
}
