//! Where the camera stands: the head framed as a portrait (crown to chin
//! over 80% of the picture's height), turned by the head rotation of the
//! pose (the camera turns the other way, so the tree's bounding spheres
//! need no rotation), or a close-up.

use glam::{Mat3, Vec3};
use lianpu_anim::cut::Camera;

pub const FOV_Y_DEG: f32 = 30.0;
/// How much of the picture's height the head fills at zoom 1.
pub const HEAD_FILL: f32 = 0.8;

/// A head as the camera frames it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Head {
    pub centre: Vec3,
    /// Half the height from chin to crown.
    pub half_height: f32,
    /// How far the face stands out in front of the centre (towards +z):
    /// the portrait is sized at the face, not at the centre behind it.
    pub front: f32,
}

/// The camera that frames `head` at `zoom` (1 = the head fills 80% of the height,
/// or of the width on a picture taller than wide; 4 = a close-up of the
/// centre), with the head turned by `rotation` (X, Y, Z degrees).
pub fn framing(head: Head, rotation: [f32; 3], zoom: f32, width: u32, height: u32) -> Camera {
    let (centre, half) = (head.centre, head.half_height);
    let aspect = width.max(1) as f32 / height.max(1) as f32;
    // A head is about three quarters as wide as it is tall.
    let half = half * (0.75 / aspect).max(1.0);
    let distance = half / (HEAD_FILL * (0.5 * FOV_Y_DEG.to_radians()).tan()) + head.front;
    let turn = (Mat3::from_rotation_z(rotation[2].to_radians())
        * Mat3::from_rotation_y(rotation[1].to_radians())
        * Mat3::from_rotation_x(rotation[0].to_radians()))
    .transpose();
    // A close-up narrows the field of view rather than moving the eye, so
    // the perspective (and the cut's size measure) stays that of the kiosk.
    let fov = 2.0 * ((0.5 * FOV_Y_DEG.to_radians()).tan() / zoom.max(0.1)).atan();
    let eye = centre + turn * Vec3::new(0.0, 0.0, distance);
    Camera::looking_at(
        eye,
        centre,
        fov.to_degrees(),
        width,
        height,
        distance * 0.05,
        distance * 4.0,
    )
}

/// The head argument that keeps a bounding sphere whole in the picture
/// (the benchmark's scenes, framed so since their first figures).
pub fn whole_sphere(bounds: (Vec3, f32)) -> Head {
    let half_fov = 0.5 * FOV_Y_DEG.to_radians();
    Head {
        centre: bounds.0,
        half_height: bounds.1 * 1.05 * HEAD_FILL * half_fov.tan() / half_fov.sin(),
        front: 0.0,
    }
}

/// The renderer's lights from the config's.
pub fn lighting(light: &lianpu_kiosk::Light) -> lianpu_render::Lighting {
    use lianpu_render::Lighting;
    if !light.lit {
        return Lighting::UNLIT;
    }
    Lighting {
        key_direction: glam::Vec3::from(light.key_direction),
        key: light.key,
        fill: light.fill,
        ambient: light.ambient,
    }
}
