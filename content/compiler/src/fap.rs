//! Key poses: authored as weighted sums of the rig's shapes (plus eyeball
//! turns), compiled to sparse feature-point displacements.

use glam::{Mat3, Vec3};
use lianpu_format::features::Part;
use lianpu_format::poses::PoseCategory;

use crate::error::Result;
use crate::eyes;
use crate::rig::Rig;
use crate::sources::{PosesSrc, Text};

#[derive(Clone, Debug)]
pub struct PoseDef {
    pub name: String,
    pub category: PoseCategory,
    pub shapes: Vec<(String, f32)>,
    pub eyes: Option<[f32; 2]>,
}

/// Poses a rig without shapes cannot make: (pose, the first shape it lacks).
pub type Unavailable = Vec<(String, String)>;

/// The poses of a poses file. On a rig with shapes, a shape it lacks is an
/// error (a typo); on a rig without any (OBJ, PLY, a static glTF) the poses
/// that need shapes are set aside, and a clip that uses one is the error.
pub fn load(text: &Text, rig: &Rig) -> Result<(Vec<PoseDef>, Unavailable)> {
    let src: PosesSrc = text.parse()?;
    let mut out: Vec<PoseDef> = Vec::new();
    let mut unavailable = Vec::new();
    for p in &src.poses {
        let span = p.span();
        let p = p.get_ref();
        let item = format!("pose {:?}", p.name);
        let category = match p.category.as_str() {
            "expression" => PoseCategory::Expression,
            "modifier" => PoseCategory::Modifier,
            "phoneme" => PoseCategory::Phoneme,
            "other" => PoseCategory::Other,
            c => {
                return text.err(
                    span,
                    item,
                    format!("unknown category {c:?}; use expression, modifier, phoneme or other"),
                )
            }
        };
        if p.name.is_empty()
            || p.name.len() >= lianpu_format::poses::NAME_LEN
            || !p
                .name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_')
        {
            return text.err(
                span,
                item,
                "a pose name is 1 to 23 letters, digits or underscores",
            );
        }
        if out.iter().any(|o| o.name == p.name) || unavailable.iter().any(|(o, _)| *o == p.name) {
            return text.err(span, item, "this name is used twice");
        }
        if rig.targets.is_empty() {
            if let Some(shape) = p.shapes.keys().next() {
                unavailable.push((p.name.clone(), shape.clone()));
                continue;
            }
        }
        for (shape, w) in &p.shapes {
            if rig.target(shape).is_none() {
                return text.err(
                    span,
                    format!("{item}, shape {shape}"),
                    format!(
                        "the rig has no shape {shape:?}{}",
                        rig.missing_shape_hint(shape)
                    ),
                );
            }
            if !w.is_finite() || w.abs() > 2.0 {
                return text.err(
                    span,
                    format!("{item}, shape {shape}"),
                    format!("weight {w} is not between -2 and 2"),
                );
            }
        }
        if let Some(e) = p.eyes {
            if e.iter().any(|a| !a.is_finite() || a.abs() > 60.0) {
                return text.err(
                    span,
                    format!("{item}, key eyes"),
                    "eye turns are degrees between -60 and 60",
                );
            }
        }
        out.push(PoseDef {
            name: p.name.clone(),
            category,
            shapes: p.shapes.iter().map(|(k, v)| (k.clone(), *v)).collect(),
            eyes: p.eyes,
        });
    }
    Ok((out, unavailable))
}

/// The eye turns a full weight of an ARKit-style eye-look shape stands for,
/// in degrees: sideways, and up or down (the demo poses' `eyes`).
const LOOK_SIDEWAYS_DEG: f32 = 25.0;
const LOOK_UP_DOWN_DEG: f32 = 20.0;

/// Per-vertex displacement of a pose on the neutral positions `pos`.
pub fn displacement(rig: &Rig, pos: &[Vec3], def: &PoseDef) -> Vec<Vec3> {
    let mut d = vec![Vec3::ZERO; pos.len()];
    for (name, w) in &def.shapes {
        if let Some(t) = rig.target(name) {
            for (x, y) in d.iter_mut().zip(t) {
                *x += *y * *w;
            }
        }
    }
    for eye in eyes::find(rig, pos) {
        let Some([pitch, yaw]) = def.eyes.or_else(|| look_shapes_turn(rig, def, eye.part)) else {
            continue;
        };
        if pitch == 0.0 && yaw == 0.0 {
            continue;
        }
        let r = Mat3::from_rotation_y(yaw.to_radians()) * Mat3::from_rotation_x(pitch.to_radians());
        for (i, v) in rig.vertices.iter().enumerate() {
            if v.part == eye.part {
                let p = pos[i] + d[i];
                d[i] = eye.centre + r * (p - eye.centre) - pos[i];
            }
        }
    }
    d
}

/// The turn (`[pitch, yaw]`, degrees) of the eye `part` from the pose's
/// eye-look shapes (`eyeLookOut_L`, `eyeLookDownRight`...), where the rig's
/// shapes move the lids but not the eyeball (ICT's, ARKit's own): a
/// capture take's gaze and a pose's then turn the eye. `None` when no such
/// shape is in the pose.
fn look_shapes_turn(rig: &Rig, def: &PoseDef, part: Part) -> Option<[f32; 2]> {
    let (mut pitch, mut yaw, mut any) = (0.0, 0.0, false);
    for (name, w) in &def.shapes {
        let Some((direction, side)) = eye_look(name) else {
            continue;
        };
        if side != part {
            continue;
        }
        let moves_eyeball = rig.target(name).is_some_and(|t| {
            rig.vertices
                .iter()
                .zip(t)
                .any(|(v, d)| v.part == part && d.length() > 1e-4)
        });
        if moves_eyeball {
            continue;
        }
        any = true;
        // Yaw is towards the subject's left: out for the left eye, in for
        // the right one. Pitch is down.
        let outward = if part == Part::EyeLeft { 1.0 } else { -1.0 };
        match direction {
            Look::Up => pitch -= w * LOOK_UP_DOWN_DEG,
            Look::Down => pitch += w * LOOK_UP_DOWN_DEG,
            Look::Out => yaw += w * LOOK_SIDEWAYS_DEG * outward,
            Look::In => yaw -= w * LOOK_SIDEWAYS_DEG * outward,
        }
    }
    any.then_some([pitch, yaw])
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Look {
    Up,
    Down,
    In,
    Out,
}

/// An eye-look shape's direction and eye, by the usual names:
/// `eyeLookUp_L`, `eyeLookUpLeft`, `EyeLookUpL`, `eye_look_up_l`.
fn eye_look(name: &str) -> Option<(Look, Part)> {
    let n: String = name
        .chars()
        .filter(|c| c.is_ascii_alphanumeric())
        .flat_map(|c| c.to_lowercase())
        .collect();
    let rest = n.strip_prefix("eyelook")?;
    let (direction, side) = [
        ("up", Look::Up),
        ("down", Look::Down),
        ("in", Look::In),
        ("out", Look::Out),
    ]
    .into_iter()
    .find_map(|(w, l)| rest.strip_prefix(w).map(|s| (l, s)))?;
    let part = match side {
        "l" | "left" => Part::EyeLeft,
        "r" | "right" => Part::EyeRight,
        _ => return None,
    };
    Some((direction, part))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eye_look_shapes_are_read_by_their_usual_names() {
        assert_eq!(eye_look("eyeLookOut_L"), Some((Look::Out, Part::EyeLeft)));
        assert_eq!(
            eye_look("eyeLookDownRight"),
            Some((Look::Down, Part::EyeRight))
        );
        assert_eq!(eye_look("EyeLookInL"), Some((Look::In, Part::EyeLeft)));
        assert_eq!(eye_look("eye_look_up_r"), Some((Look::Up, Part::EyeRight)));
        assert_eq!(eye_look("eyeBlink_L"), None);
        assert_eq!(eye_look("eyeLookOut"), None);
    }
}
