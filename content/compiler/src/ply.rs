//! `export-ply`: a character's posed samples as a standard 3D Gaussian
//! Splatting PLY (the layout of Kerbl et al.'s reference code, spherical
//! harmonics of degree 0), so that a curator can open a face in SuperSplat
//! or any 3DGS viewer, and other splat renderers can be measured on the
//! splats the player draws.
//!
//! Each sample becomes one Gaussian: its centre; a disc flat along its
//! normal whose standard deviation is the player's Gaussian splat's (the
//! weight at the drawn radius is `exp(-GAUSS_K)`); a rotation taking +Z
//! onto the normal; its scheme's colour as the DC term; nearly opaque.
//! Positions stay in the pack's model space (Y up, +Z out of the face);
//! colours are unlit, as 3DGS colours are.

use std::io::Write;

use glam::{Quat, Vec3};
use lianpu_format::pack::{Pack, PackError};
use ply_rs_bw::ply::{
    Addable, ElementDef, Encoding, Header, PropertyAccess, PropertyDef, PropertyType, ScalarType,
};
use ply_rs_bw::writer::Writer;

use crate::preview::{posed_samples, PosedSample, Posing};

/// The player's Gaussian splat: weight `exp(-GAUSS_K)` at the drawn
/// radius (`splat.wgsl`), so sigma = radius / sqrt(2 GAUSS_K).
const GAUSS_K: f32 = 1.2;
/// The thickness of a disc along its normal, as a share of its width.
const FLAT: f32 = 0.01;
/// Stored as a logit; opaque splats stay just short of 1.
const OPACITY: f32 = 0.99;
/// The degree-0 spherical-harmonic basis constant, 1 / (2 sqrt(pi)).
const SH_C0: f32 = 0.282_094_8;

/// Property names in the order 3DGS tools write them.
const PROPERTIES: [&str; 17] = [
    "x", "y", "z", "nx", "ny", "nz", "f_dc_0", "f_dc_1", "f_dc_2", "opacity", "scale_0", "scale_1",
    "scale_2", "rot_0", "rot_1", "rot_2", "rot_3",
];

/// One Gaussian, its properties in `PROPERTIES` order.
struct Gaussian([f32; 17]);

impl Gaussian {
    fn of(s: &PosedSample) -> Gaussian {
        let sigma = s.radius / (2.0 * GAUSS_K).sqrt();
        let normal = if s.normal.length_squared() > 0.0 {
            s.normal
        } else {
            Vec3::Z
        };
        let rot = Quat::from_rotation_arc(Vec3::Z, normal).normalize();
        let dc = |c: u8| (c as f32 / 255.0 - 0.5) / SH_C0;
        let (p, n) = (s.position, normal);
        Gaussian([
            p.x,
            p.y,
            p.z,
            n.x,
            n.y,
            n.z,
            dc(s.colour[0]),
            dc(s.colour[1]),
            dc(s.colour[2]),
            (OPACITY / (1.0 - OPACITY)).ln(),
            sigma.ln(),
            sigma.ln(),
            (sigma * FLAT).ln(),
            rot.w,
            rot.x,
            rot.y,
            rot.z,
        ])
    }
}

impl PropertyAccess for Gaussian {
    fn new() -> Self {
        Gaussian([0.0; 17])
    }
    fn get_float(&self, name: &str) -> Option<f32> {
        PROPERTIES
            .iter()
            .position(|&p| p == name)
            .map(|k| self.0[k])
    }
}

/// What was written.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Exported {
    pub splats: usize,
    pub bytes: usize,
}

/// Writes the posed samples of `posing` in pack `bytes` to `out` as a
/// binary little-endian 3DGS PLY.
pub fn export(bytes: &[u8], posing: &Posing, out: &mut impl Write) -> Result<Exported, PackError> {
    let pack = Pack::open(bytes)?;
    let samples = posed_samples(&pack, posing)?;
    let io = |e: std::io::Error| PackError::Inconsistent(format!("cannot write the PLY: {e}"));
    let mut header = Header::new();
    header.encoding = Encoding::BinaryLittleEndian;
    header.comments.push(format!(
        "lianpu export-ply: {} in {} ({}), {} samples",
        posing.character,
        posing.scheme,
        posing.pose.unwrap_or("neutral"),
        samples.len()
    ));
    let mut vertex = ElementDef::new("vertex".into());
    vertex.count = samples.len();
    for p in PROPERTIES {
        vertex.properties.add(PropertyDef::new(
            p.into(),
            PropertyType::Scalar(ScalarType::Float),
        ));
    }
    header.elements.add(vertex.clone());
    let writer = Writer::<Gaussian>::new();
    let mut written = writer.write_header(out, &header).map_err(io)?;
    for s in &samples {
        written += writer
            .write_little_endian_element(out, &Gaussian::of(s), &vertex)
            .map_err(io)?;
    }
    Ok(Exported {
        splats: samples.len(),
        bytes: written,
    })
}
