//! The QSplat traversal on the CPU: the reference the GPU cut is tested
//! against, and the baseline of the benchmark. Start at the root; drop a
//! node whose sphere is outside the view frustum; draw a node that is a leaf
//! or whose projected size is below the threshold; otherwise recurse.
//! Every root-to-leaf path that is not culled is drawn exactly once.

use glam::{Mat4, Vec3, Vec4};
use lianpu_format::tree::{NodeKind, SplatTree, CONE_DEGREES};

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
    /// (`z - r`), infinite when the eye is inside.
    pub fn projected_px(&self, centre: Vec3, radius: f32) -> f32 {
        self.splat_px(centre, radius, radius)
    }

    /// The diameter in pixels of a splat of radius `drawn` at the centre
    /// of a bounding sphere of radius `bound`, measured at the sphere's
    /// nearest depth: what the cut compares with its threshold. The drawn
    /// radius never grows from parent to child (a child's bounding sphere
    /// lies inside its parent's and the two share a region's stretch), nor
    /// does a child's sphere come nearer, so this size never grows either:
    /// a per-node test "small enough, and my parent was not" gives the
    /// recursion's cut.
    pub fn splat_px(&self, centre: Vec3, bound: f32, drawn: f32) -> f32 {
        let z = -self.view.transform_point3(centre).z;
        if z <= bound {
            return f32::INFINITY;
        }
        2.0 * drawn * self.focal_px / (z - bound)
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

impl Camera {
    /// Every normal within `cone` radians of `normal`, seen from anywhere
    /// in the sphere (`centre`, `radius`), faces away from the eye by more
    /// than the leaves' margin (`BACK_FACING_COS`): the whole subtree is
    /// hidden behind the front surface. The cone widens by the angle the
    /// sphere subtends, since its points see the eye from other directions.
    pub fn cone_faces_away(&self, centre: Vec3, radius: f32, normal: Vec3, cone: f32) -> bool {
        let p = self.view.transform_point3(centre);
        let dist = p.length();
        if dist <= radius {
            return false;
        }
        let total = BACK_FACING_MARGIN + cone + (radius / dist).asin();
        if total >= std::f32::consts::FRAC_PI_2 {
            return false;
        }
        let n = self.view.transform_vector3(normal);
        n.dot(-p) < -total.sin() * dist
    }
}

/// The angle past edge-on that `BACK_FACING_COS` allows, asin(0.25).
const BACK_FACING_MARGIN: f32 = 0.252_680_26;

/// The half-angle, in radians, of normal-cone class `class` (infinite for
/// class 0: no bound).
pub fn cone_radians(class: u8) -> f32 {
    CONE_DEGREES[(class & 7) as usize].to_radians()
}

/// A node's normal: a sub node's own, or its upper-table entry's.
pub fn node_normal(tree: &SplatTree, node: &lianpu_format::tree::Node) -> Vec3 {
    match node.kind {
        NodeKind::Sub => Vec3::from(node.normal),
        _ => tree
            .upper(node.upper)
            .map_or(Vec3::Z, |u| Vec3::from(u.normal)),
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

/// The cut for spheres `spheres` (deformed bounding spheres, one per
/// node) seen by `camera`, drawing nodes whose splats (of radius `drawn`,
/// one per node) are smaller than `threshold_px` pixels across.
pub fn cut(
    tree: &SplatTree,
    first_children: &[u32],
    spheres: &[(Vec3, f32)],
    drawn: &[f32],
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
        if n.children > 0
            && camera.cone_faces_away(c, r, node_normal(tree, &n), cone_radians(n.cone))
        {
            out.culled += 1;
            continue;
        }
        if n.children == 0 || camera.splat_px(c, r, drawn[i as usize]) < threshold_px {
            out.nodes.push(i);
            continue;
        }
        let first = first_children[i as usize];
        stack.extend((first..first + n.children as u32).rev());
    }
    out
}
