//! Key poses compiled for the pack: each pose's feature-point displacements,
//! the action units it moves, its error against the rig's true morph, and
//! residuals for the samples the affine map misses.

use glam::Vec3;
use lianpu_format::features::Part;
use lianpu_format::poses::{Displacement, Pose, PoseLibrary, Residual};
use lianpu_format::quant;
use serde::Serialize;

use crate::binding::Binding;
use crate::fap::PoseDef;
use crate::hierarchy::BuiltTree;
use crate::posed::PosedShape;
use crate::regions::Regions;
use crate::rig::Rig;
use crate::samples::{self, Sample};

#[allow(clippy::too_many_arguments)]
pub fn compile_poses(
    rig: &Rig,
    regions: &Regions,
    units: &[u8],
    samples: &[Sample],
    bindings: &[Binding],
    tree: &BuiltTree,
    defs: &[PoseDef],
    shapes: &[PosedShape],
    residual_threshold_mm: f32,
) -> (PoseLibrary, Vec<PoseReport>) {
    let mm = 1.0 / crate::rig::UNITS_PER_MM;
    // A unit counts as moved where a region corner moves half a millimetre.
    let moved_units_threshold = 0.5 * crate::rig::UNITS_PER_MM;
    struct Raw {
        disp: Vec<Displacement>,
        mask: u32,
        res: Vec<(u32, Vec3)>,
        report: PoseReport,
    }
    let mut raws = Vec::new();
    for (def, shape) in defs.iter().zip(shapes) {
        let posed = &shape.positions;
        let d = &shape.displacement;
        let disp: Vec<Displacement> = regions
            .points
            .iter()
            .enumerate()
            .filter_map(|(i, &v)| {
                let x = d[v as usize];
                (x.length() > 1e-6).then(|| Displacement {
                    point: i as u32,
                    delta: x.to_array(),
                })
            })
            .collect();
        let mut mask = 0u32;
        for (r, (t, _)) in regions.regions.iter().enumerate() {
            if t.iter()
                .any(|&p| d[regions.points[p as usize] as usize].length() > moved_units_threshold)
            {
                mask |= 1 << units[r];
            }
        }
        let posed_frames = &shape.frames;
        let (mut max, mut max_skin, mut sum2) = (0.0f32, 0.0f32, 0.0f64);
        let (mut skin2, mut skin_n) = (0.0f64, 0usize);
        let mut res = Vec::new();
        for (si, (s, b)) in samples.iter().zip(bindings).enumerate() {
            let truth = samples::position_on(rig, posed, s);
            let f = &posed_frames[b.region as usize];
            let err = f.to_model(b.local).distance(truth) * mm;
            max = max.max(err);
            if rig.vertices[rig.triangles[s.triangle as usize][0] as usize].part == Part::Skin {
                max_skin = max_skin.max(err);
                skin2 += (err as f64).powi(2);
                skin_n += 1;
            }
            sum2 += (err as f64).powi(2);
            if err > residual_threshold_mm {
                let node = tree.node_of_sample[si];
                res.push((node, f.to_local(truth) - b.local));
            }
        }
        raws.push(Raw {
            disp,
            mask,
            res,
            report: PoseReport {
                name: def.name.clone(),
                category: def.category.name(),
                moves: lianpu_format::action_units::names_in_mask(mask),
                max_error_mm: max,
                max_skin_error_mm: max_skin,
                rms_error_mm: (sum2 / samples.len().max(1) as f64).sqrt() as f32,
                rms_skin_error_mm: (skin2 / skin_n.max(1) as f64).sqrt() as f32,
                residuals: 0,
                max_error_with_residuals_mm: max,
            },
        });
    }
    let d_max = raws
        .iter()
        .flat_map(|r| r.res.iter().map(|x| x.1.z.abs()))
        .fold(0.0f32, f32::max);
    let ab_max = raws
        .iter()
        .flat_map(|r| r.res.iter().map(|x| x.1.x.abs().max(x.1.y.abs())))
        .fold(0.0f32, f32::max);
    let residual_d_scale = quant::residual_scale(d_max);
    let residual_ab_scale = quant::residual_scale(ab_max);
    let scales = [residual_ab_scale, residual_d_scale];
    let mut poses = Vec::new();
    let mut reports = Vec::new();
    for ((raw, def), shape) in raws.into_iter().zip(defs).zip(shapes) {
        let mut residuals: Vec<Residual> = raw
            .res
            .iter()
            .map(|&(node, delta)| Residual::encode(node, delta.to_array(), scales))
            .collect();
        residuals.sort_by_key(|r| r.node);
        let mut report = raw.report;
        report.residuals = residuals.len();
        if !residuals.is_empty() {
            report.max_error_with_residuals_mm =
                residual_error(rig, samples, bindings, tree, shape, &residuals, scales);
        }
        reports.push(report);
        poses.push(Pose {
            name: def.name.clone(),
            category: def.category,
            action_units: raw.mask,
            displacements: raw.disp,
            residuals,
        });
    }
    let library = PoseLibrary {
        point_count: regions.points.len() as u32,
        node_count: tree.data.nodes.len() as u32,
        residual_ab_scale,
        residual_d_scale,
        poses,
    };
    (library, reports)
}

/// The largest remaining error (mm) once quantised residuals are applied.
#[allow(clippy::too_many_arguments)]
fn residual_error(
    rig: &Rig,
    samples: &[Sample],
    bindings: &[Binding],
    tree: &BuiltTree,
    shape: &PosedShape,
    residuals: &[Residual],
    scales: [f32; 2],
) -> f32 {
    let mut max = 0.0f32;
    for r in residuals {
        let Some(s) = tree.sample_of_node[r.node as usize] else {
            continue;
        };
        let (sample, b) = (&samples[s as usize], &bindings[s as usize]);
        let f = &shape.frames[b.region as usize];
        let local = b.local + Vec3::from(r.delta(scales));
        max = max.max(
            f.to_model(local)
                .distance(samples::position_on(rig, &shape.positions, sample))
                / crate::rig::UNITS_PER_MM,
        );
    }
    max
}

#[derive(Serialize, Clone, Debug)]
pub struct PoseReport {
    pub name: String,
    pub category: &'static str,
    pub moves: Vec<&'static str>,
    pub max_error_mm: f32,
    /// The largest error on the visible skin alone.
    pub max_skin_error_mm: f32,
    pub rms_error_mm: f32,
    /// RMS over the visible skin alone (the face and the back of the head).
    pub rms_skin_error_mm: f32,
    pub residuals: usize,
    pub max_error_with_residuals_mm: f32,
}
