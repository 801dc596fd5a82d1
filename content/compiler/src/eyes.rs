//! The eyes of a rig, found from its geometry: each eyeball's centre (a
//! sphere fitted to its sclera), where it looks (the cornea's apex, else
//! the rig's front, +Z), and the limbus (where the cornea's bulge meets the
//! eyeball). A mesh viewer draws the cornea transparent; here its samples
//! are left out where an iris lies behind them, so the iris shows. The
//! iris is painted inside the limbus, with a pupil at its centre (few rigs
//! model one), and the iris mesh's part outside the limbus (under the
//! white) in the sclera's colour so that it cannot show through as dark
//! specks; the eyeball's back, seen only through the pupil, is dark. An eye turn rotates the eyeball about the fitted centre.

use glam::{DMat4, DVec4, Vec3};
use lianpu_format::features::Part;

use crate::rig::{Rig, Surface};

/// A cornea stands out of the eyeball by more than this share of its
/// radius (the ICT rig's: 11%; the limbus is where it falls under 1.5%).
const BULGE: f32 = 0.015;
/// The pupil's radius over the iris's (about 4.5 mm of 11.5 mm, as in a
/// lit gallery).
const PUPIL_SHARE: f32 = 0.4;
/// Beyond this angle from where the eye looks (about 100 degrees) the
/// eyeball is inside the head.
const INSIDE_COS: f32 = -0.17;
/// The iris's angular radius where the geometry does not tell it (an
/// eyeball without a cornea bulge and without an iris mesh): a 12 mm iris
/// on a 24 mm eyeball.
const DEFAULT_LIMBUS_DEG: f32 = 30.0;

/// One eyeball.
#[derive(Clone, Copy, Debug)]
pub struct Eye {
    pub part: Part,
    pub centre: Vec3,
    pub radius: f32,
    /// Where the eye looks, unit length.
    pub axis: Vec3,
    /// Cosine of the limbus's angle from the axis.
    limbus_cos: f32,
    pupil_cos: f32,
    /// The sclera has a cornea bulge and an iris lies behind it: the
    /// radius beyond which the sclera is the cornea, left out.
    cornea_from: Option<f32>,
    /// The rig has an iris mesh for this eye (else the iris and pupil are
    /// painted on the sclera).
    has_iris: bool,
}

/// What the paint of an eye sample is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Zone {
    Pupil,
    Iris,
    White,
}

/// Both eyes of `rig` posed at `pos` (an eye without sclera vertices is
/// not found).
pub fn find(rig: &Rig, pos: &[Vec3]) -> Vec<Eye> {
    [Part::EyeLeft, Part::EyeRight]
        .into_iter()
        .filter_map(|part| find_one(rig, pos, part))
        .collect()
}

fn find_one(rig: &Rig, pos: &[Vec3], part: Part) -> Option<Eye> {
    let of = |surface: Surface| -> Vec<Vec3> {
        rig.vertices
            .iter()
            .zip(pos)
            .filter(|(v, _)| v.part == part && v.surface == surface)
            .map(|(_, p)| *p)
            .collect()
    };
    let sclera = of(Surface::Sclera);
    let iris = of(Surface::Iris);
    let (centre, fitted) = fit_sphere(&sclera)?;
    let r = |p: &Vec3| p.distance(centre);
    let forward = Vec3::Z;
    let apex = sclera
        .iter()
        .copied()
        .max_by(|a, b| r(a).total_cmp(&r(b)))?;
    let apex_dir = (apex - centre).normalize_or_zero();
    // The eyeball's own radius, from its sides: clear of the cornea in
    // front and of the socket's irregular back.
    let side_radius = |axis: Vec3| {
        let mut side: Vec<f32> = sclera
            .iter()
            .filter(|p| {
                let c = (**p - centre).normalize_or_zero().dot(axis);
                (0.0..=40f32.to_radians().cos()).contains(&c)
            })
            .map(r)
            .collect();
        side.sort_by(f32::total_cmp);
        side.get(side.len() / 2).copied().unwrap_or(fitted)
    };
    let bulged = apex_dir.dot(forward) > 0.5 && r(&apex) > side_radius(apex_dir) * (1.0 + BULGE);
    let edge = side_radius(apex_dir) * (1.0 + BULGE);
    let (axis, limbus_cos) = if bulged {
        // Where the eye looks: the middle of the raised cap (not its one
        // highest vertex, which a flat top leaves to rounding).
        let raised =
            |p: &&Vec3| r(p) > edge && (**p - centre).normalize_or_zero().dot(apex_dir) > 0.5;
        let axis = sclera
            .iter()
            .filter(raised)
            .map(|p| (*p - centre).normalize_or_zero())
            .sum::<Vec3>()
            .normalize_or(apex_dir);
        // The limbus: the nearest sclera vertex to the axis (in angle) that
        // is no longer raised.
        let cos = sclera
            .iter()
            .filter(|p| r(p) <= edge)
            .map(|p| (*p - centre).normalize_or_zero().dot(axis))
            .fold(-1.0f32, f32::max);
        (axis, cos.clamp(0.5, 0.9996))
    } else if !iris.is_empty() {
        // No cornea: the iris mesh says where the eye looks and how wide
        // the iris is (most of it, as a disk in front of the centre).
        let mean = iris.iter().sum::<Vec3>() / iris.len() as f32;
        let axis = if mean.distance(centre) > 0.3 * fitted {
            (mean - centre).normalize()
        } else {
            forward
        };
        let mut cos: Vec<f32> = iris
            .iter()
            .map(|p| (*p - centre).normalize_or_zero().dot(axis))
            .collect();
        cos.sort_by(f32::total_cmp);
        let c = cos[cos.len() / 20].max(40f32.to_radians().cos());
        (axis, c.min(0.9996))
    } else {
        (forward, DEFAULT_LIMBUS_DEG.to_radians().cos())
    };
    let limbus_sin = (1.0 - limbus_cos * limbus_cos).max(0.0).sqrt();
    let pupil_sin = PUPIL_SHARE * limbus_sin;
    Some(Eye {
        part,
        centre,
        radius: side_radius(axis),
        axis,
        limbus_cos,
        pupil_cos: (1.0 - pupil_sin * pupil_sin).sqrt(),
        cornea_from: (bulged && !iris.is_empty()).then_some(edge),
        has_iris: !iris.is_empty(),
    })
}

impl Eye {
    fn cos_from_axis(&self, p: Vec3) -> f32 {
        (p - self.centre).normalize_or_zero().dot(self.axis)
    }

    /// Whether a vertex of `surface` at `p` is on the clear cornea: raised
    /// off the eyeball, in front. A triangle all of whose corners are is
    /// left out: decided by vertex, clear of the limbus by the bulge's
    /// height (0.3 mm on the ICT rig), so that rounding in another export
    /// of the rig does not move a sample across.
    pub fn is_cornea(&self, surface: Surface, p: Vec3) -> bool {
        self.cornea_from.is_some_and(|edge| {
            surface == Surface::Sclera
                && p.distance(self.centre) > edge
                && self.cos_from_axis(p) > 0.5
        })
    }

    /// The paint of a sample of `surface` at `p` on this eye: the iris mesh
    /// (or, without one, the sclera) is pupil, iris or white by its angle
    /// from where the eye looks.
    pub fn zone(&self, surface: Surface, p: Vec3) -> Zone {
        // The eyeball's back is never seen from outside the head, only
        // through a pupil (the ICT iris has a hole there): the dark inside
        // of an eye.
        let eyeball = matches!(surface, Surface::Sclera | Surface::Iris);
        if eyeball && self.cos_from_axis(p) < INSIDE_COS {
            return Zone::Pupil;
        }
        let painted = match surface {
            Surface::Iris => true,
            Surface::Sclera => !self.has_iris,
            _ => false,
        };
        if !painted {
            return Zone::White;
        }
        let c = self.cos_from_axis(p);
        if c > self.pupil_cos {
            Zone::Pupil
        } else if c > self.limbus_cos {
            Zone::Iris
        } else {
            Zone::White
        }
    }

    /// The iris's angular radius in degrees.
    pub fn limbus_degrees(&self) -> f32 {
        self.limbus_cos.acos().to_degrees()
    }
}

/// The eye of `part` among `eyes`.
pub fn of(eyes: &[Eye], part: Part) -> Option<&Eye> {
    eyes.iter().find(|e| e.part == part)
}

/// The least-squares sphere through `points` (|p|² = 2 c·p + k, solved for
/// c and k): its centre and radius. `None` for fewer than 4 points or a
/// flat set.
pub fn fit_sphere(points: &[Vec3]) -> Option<(Vec3, f32)> {
    if points.len() < 4 {
        return None;
    }
    // Centred first, so that the normal equations stay well conditioned
    // whatever the rig's origin.
    let mean = points.iter().sum::<Vec3>() / points.len() as f32;
    let mut ata = DMat4::ZERO;
    let mut atb = DVec4::ZERO;
    for p in points {
        let q = (*p - mean).as_dvec3();
        let row = DVec4::new(2.0 * q.x, 2.0 * q.y, 2.0 * q.z, 1.0);
        let b = q.length_squared();
        for i in 0..4 {
            *ata.col_mut(i) += row * row[i];
        }
        atb += row * b;
    }
    if ata.determinant().abs() < 1e-12 {
        return None;
    }
    let x = ata.inverse() * atb;
    let c = x.truncate();
    let r2 = x.w + c.length_squared();
    (r2 > 0.0).then(|| (mean + c.as_vec3(), r2.sqrt() as f32))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_sphere_is_fitted_to_points_on_it() {
        let centre = Vec3::new(3.0, -2.0, 8.0);
        let points: Vec<Vec3> = (0..200)
            .map(|i| {
                let (a, b) = (i as f32 * 0.37, i as f32 * 0.113);
                centre + 1.2 * Vec3::new(a.cos() * b.sin(), a.sin() * b.sin(), b.cos())
            })
            .collect();
        let (c, r) = fit_sphere(&points).unwrap();
        assert!(c.distance(centre) < 1e-3, "{c}");
        assert!((r - 1.2).abs() < 1e-3, "{r}");
        assert!(fit_sphere(&points[..3]).is_none());
    }
}
