//! Each key pose applied to the whole rig, once per character: vertex
//! displacements and positions, and the region frames they give (what
//! binding, pose compilation and the blend check all read).

use glam::Vec3;
use lianpu_model::frame::Frame;

use crate::fap::{self, PoseDef};
use crate::regions::Regions;
use crate::rig::Rig;

/// A key pose applied to the whole rig: vertex positions and region frames.
pub struct PosedShape {
    pub displacement: Vec<Vec3>,
    pub positions: Vec<Vec3>,
    pub frames: Vec<Frame>,
}

pub fn pose_shapes(
    rig: &Rig,
    neutral: &[Vec3],
    regions: &Regions,
    defs: &[PoseDef],
) -> Vec<PosedShape> {
    defs.iter()
        .map(|def| {
            let d = fap::displacement(rig, neutral, def);
            let positions: Vec<Vec3> = neutral.iter().zip(&d).map(|(p, q)| *p + *q).collect();
            let frames = regions
                .regions
                .iter()
                .map(|(t, _)| {
                    let [a, b, c] = t.map(|p| positions[regions.points[p as usize] as usize]);
                    Frame::new(a, b, c)
                })
                .collect();
            PosedShape {
                displacement: d,
                positions,
                frames,
            }
        })
        .collect()
}
