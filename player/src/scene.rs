//! Where the camera stands: the whole head framed, turned by the head
//! rotation of the pose (the camera turns the other way, so the tree's
//! bounding spheres need no rotation), or a close-up.

use glam::{Mat3, Vec3};
use lianpu_anim::cut::Camera;

pub const FOV_Y_DEG: f32 = 30.0;

/// The camera that frames a head of bounding sphere `bounds` at `zoom`
/// (1 = the whole head fills the height; 4 = a close-up of the centre),
/// with the head turned by `rotation` (X, Y, Z degrees).
pub fn framing(
    bounds: (Vec3, f32),
    rotation: [f32; 3],
    zoom: f32,
    width: u32,
    height: u32,
) -> Camera {
    let (centre, radius) = bounds;
    let distance = radius / (0.5 * FOV_Y_DEG.to_radians()).sin() * 1.05;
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
