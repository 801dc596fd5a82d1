//! How well the compiled face follows the rig in blends, not only in
//! single key poses: the true morph of a blend is the same weighted sum of
//! the rig's shapes (morphs are linear), and the player's deformation is
//! what `lianpu_model` computes from the compiled pose library, residuals
//! included. Measured at every sample over the blends the clips play (a
//! dense sampling of each track), every pose pair they pass through, and
//! random pairs and triples.

use std::collections::{BTreeSet, HashSet};

use glam::Vec3;
use lianpu_format::features::{FeatureTable, Part};
use lianpu_format::poses::PoseLibrary;
use lianpu_format::track::Track;
use lianpu_model::frame::Frame;
use lianpu_model::pose::{Deformed, ResidualNodes};
use serde::Serialize;

use crate::binding::Binding;
use crate::hierarchy::BuiltTree;
use crate::posed::PosedShape;
use crate::rig::Rig;
use crate::samples::{self, Sample};

/// Pose weights: (pose index, weight).
pub type Blend = Vec<(u16, f32)>;

#[derive(Serialize, Clone, Debug, Default)]
pub struct BlendReport {
    pub blends: usize,
    /// Largest error on the skin, mm, residuals applied.
    pub max_skin_error_mm: f32,
    /// Largest error anywhere (the inner mouth and eyes included), mm.
    pub max_error_mm: f32,
    pub rms_error_mm: f32,
    /// Where the largest error is: the blend's poses and weights, the part.
    pub worst: String,
}

/// Blends worth measuring: each track sampled every `step_ms`, the pose
/// pairs its keys pass between, and `random` random pairs and triples
/// (weights in [0, 1], a fixed seed).
pub fn blends_to_measure(
    tracks: &[Track],
    pose_count: usize,
    step_ms: u32,
    random: usize,
) -> Vec<Blend> {
    let mut seen: BTreeSet<Vec<(u16, u32)>> = BTreeSet::new();
    let mut out = Vec::new();
    let mut add = |b: Blend| {
        let mut b: Blend = b.into_iter().filter(|&(_, w)| w.abs() > 1e-3).collect();
        b.sort_by_key(|&(p, _)| p);
        // Weights to the nearest 1/1000 count as the same blend.
        let key: Vec<(u16, u32)> = b
            .iter()
            .map(|&(p, w)| (p, (w * 1000.0).round() as i32 as u32))
            .collect();
        if b.len() > 1 && seen.insert(key) {
            out.push(b);
        }
    };
    for t in tracks {
        let end = t.duration_ms();
        let mut ms = 0;
        while ms <= end {
            add(lianpu_model::clip::sample(t, ms as f64).state.weights);
            ms += step_ms;
        }
        for pair in t.keys.windows(2) {
            for &(a, _) in &pair[0].weights {
                for &(b, _) in &pair[1].weights {
                    if a != b {
                        add(vec![(a, 0.5), (b, 0.5)]);
                    }
                }
            }
        }
    }
    if pose_count >= 2 {
        let mut seed = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            seed
        };
        for i in 0..random {
            let n = if i % 2 == 0 { 2 } else { 3 };
            let mut b = Vec::new();
            while b.len() < n.min(pose_count) {
                let p = (next() % pose_count as u64) as u16;
                if b.iter().all(|&(q, _)| q != p) {
                    b.push((p, (next() % 1001) as f32 / 1000.0));
                }
            }
            add(b);
        }
    }
    out
}

/// Measures `blends` at every sample.
#[allow(clippy::too_many_arguments)]
pub fn measure(
    rig: &Rig,
    neutral: &[Vec3],
    features: &FeatureTable,
    library: &PoseLibrary,
    shapes: &[PosedShape],
    samples: &[Sample],
    bindings: &[Binding],
    tree: &BuiltTree,
    blends: &[Blend],
) -> BlendReport {
    let neutral_frames: Vec<Frame> = lianpu_model::pose::frames(
        features,
        &lianpu_model::pose::points(features, library, &[]),
    );
    let with_residuals: HashSet<u32> = library
        .poses
        .iter()
        .flat_map(|p| p.residuals.iter().map(|r| r.node))
        .collect();
    let places = ResidualNodes::from_places(
        bindings
            .iter()
            .enumerate()
            .map(|(si, b)| (tree.node_of_sample[si], b.region as u16, b.local))
            .filter(|(node, _, _)| with_residuals.contains(node)),
    );
    let mm = 1.0 / crate::rig::UNITS_PER_MM;
    let skin: Vec<bool> = samples
        .iter()
        .map(|s| rig.vertices[rig.triangles[s.triangle as usize][0] as usize].part == Part::Skin)
        .collect();
    let mut report = BlendReport {
        blends: blends.len(),
        ..BlendReport::default()
    };
    let (mut sum2, mut count) = (0.0f64, 0usize);
    let mut worst = (0.0f32, String::new());
    for blend in blends {
        let def = Deformed::new(features, library, &neutral_frames, blend)
            .with_residuals(&places, library);
        // The true blend: the rig's vertices moved by the same weighted
        // sum of the poses' displacements.
        let mut truth_pos = neutral.to_vec();
        for &(p, w) in blend {
            for (x, d) in truth_pos.iter_mut().zip(&shapes[p as usize].displacement) {
                *x += *d * w;
            }
        }
        for (si, (s, b)) in samples.iter().zip(bindings).enumerate() {
            let node = tree.node_of_sample[si];
            let model = def.frames[b.region as usize].to_model(b.local) + def.residual_offset(node);
            let err = model.distance(samples::position_on(rig, &truth_pos, s)) * mm;
            let err = if err.is_finite() { err } else { f32::INFINITY };
            sum2 += (err as f64).powi(2);
            count += 1;
            report.max_error_mm = report.max_error_mm.max(err);
            if skin[si] {
                report.max_skin_error_mm = report.max_skin_error_mm.max(err);
            }
            if err > worst.0 {
                let part = rig.vertices[rig.triangles[s.triangle as usize][0] as usize].part;
                let poses: Vec<String> = blend
                    .iter()
                    .map(|&(p, w)| format!("{}={w:.2}", library.poses[p as usize].name))
                    .collect();
                worst = (
                    err,
                    format!("{} on the {} (sample {si})", poses.join(","), part.name()),
                );
            }
        }
    }
    report.rms_error_mm = (sum2 / count.max(1) as f64).sqrt() as f32;
    report.worst = worst.1;
    report
}
