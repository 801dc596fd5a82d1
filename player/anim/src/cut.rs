//! The QSplat traversal on the CPU: the reference the GPU cut is tested
//! against, and the baseline of the benchmark. Start at the root; drop a
//! node whose sphere is outside the view frustum; draw a node that is a leaf
//! or whose projected size is below the threshold; otherwise recurse.
//! Every root-to-leaf path that is not culled is drawn exactly once.

use glam::{Mat4, Vec3, Vec4};
use lianpu_format::tree::SplatTree;

#[derive(Clone, Copy, Debug)]
pub struct Camera {
    pub view: Mat4,
    pub view_proj: Mat4,
    /// Pixels per unit of view-space x or y at distance 1.
    pub focal_px: f32,
}

impl Camera {
    /// A right-handed, Y-up camera with wgpu's depth range [0, 1].
    pub fn looking_at(
        eye: Vec3,
        target: Vec3,
        fov_y_deg: f32,
        width_px: u32,
        height_px: u32,
        near: f32,
        far: f32,
    ) -> Camera {
        let view = glam::camera::rh::view::look_at_mat4(eye, target, Vec3::Y);
        let fov = fov_y_deg.to_radians();
        let proj = glam::camera::rh::proj::directx::perspective(
            fov,
            width_px as f32 / height_px.max(1) as f32,
            near,
            far,
        );
        Camera {
            view,
            view_proj: proj * view,
            focal_px: height_px as f32 / (2.0 * (0.5 * fov).tan()),
        }
    }

    /// The six frustum planes (Gribb and Hartmann), normalised, inside >= 0.
    pub fn planes(&self) -> [Vec4; 6] {
        let m = self.view_proj;
        let (r0, r1, r2, r3) = (m.row(0), m.row(1), m.row(2), m.row(3));
        [r3 + r0, r3 - r0, r3 + r1, r3 - r1, r2, r3 - r2].map(|p| p / p.truncate().length())
    }

    /// Projected diameter in pixels, measured at the sphere's nearest depth
    /// (`z - r`), infinite when the eye is inside. A child sphere inside its
    /// parent is never nearer nor larger, so this size never grows from
    /// parent to child: a per-node test "small enough, and my parent was
    /// not" then gives a proper cut, as the recursion does.
    pub fn projected_px(&self, centre: Vec3, radius: f32) -> f32 {
        let z = -self.view.transform_point3(centre).z;
        if z <= radius {
            return f32::INFINITY;
        }
        2.0 * radius * self.focal_px / (z - radius)
    }
}

/// Samples facing away from the eye by more than this (the cosine of the
/// angle past edge-on) are hidden behind the front surface. The margin
/// covers normals that deformation turns (they are stored neutral).
pub const BACK_FACING_COS: f32 = -0.25;

impl Camera {
    /// A sample at `centre` with `normal` (unit) faces away from the eye.
    pub fn faces_away(&self, centre: Vec3, normal: Vec3) -> bool {
        let p = self.view.transform_point3(centre);
        let n = self.view.transform_vector3(normal);
        n.dot(-p) < BACK_FACING_COS * p.length()
    }
}

pub fn sphere_outside(planes: &[Vec4; 6], centre: Vec3, radius: f32) -> bool {
    planes
        .iter()
        .any(|p| p.truncate().dot(centre) + p.w < -radius)
}

#[derive(Clone, Debug, Default, PartialEq)]
pub struct Cut {
    /// Nodes drawn, in traversal order.
    pub nodes: Vec<u32>,
    pub visited: usize,
    pub culled: usize,
}

/// The cut for spheres `spheres` (deformed, one per node) seen by `camera`,
/// drawing nodes smaller than `threshold_px` pixels across.
pub fn cut(
    tree: &SplatTree,
    first_children: &[u32],
    spheres: &[(Vec3, f32)],
    camera: &Camera,
    threshold_px: f32,
) -> Cut {
    let planes = camera.planes();
    let mut out = Cut::default();
    let mut stack = vec![0u32];
    while let Some(i) = stack.pop() {
        out.visited += 1;
        let (c, r) = spheres[i as usize];
        if sphere_outside(&planes, c, r) {
            out.culled += 1;
            continue;
        }
        let n = tree.node(i as usize);
        if n.children == 0 && camera.faces_away(c, Vec3::from(n.normal)) {
            out.culled += 1;
            continue;
        }
        if n.children == 0 || camera.projected_px(c, r) < threshold_px {
            out.nodes.push(i);
            continue;
        }
        let first = first_children[i as usize];
        stack.extend((first..first + n.children as u32).rev());
    }
    out
}
