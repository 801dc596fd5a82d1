//! `preview`: a plain CPU splat render of one character from the front, so
//! a designer can check a painting or a pose without the player.

use glam::{Mat3, Vec3};
use lianpu_format::colours::ColourColumn;
use lianpu_format::features::FeatureTable;
use lianpu_format::pack::{CharacterParts, Pack, PackError};
use lianpu_format::poses::PoseLibrary;
use lianpu_format::tree::NodeKind;
use resvg::tiny_skia::Pixmap;

use crate::binding::Frame;

pub struct View<'a> {
    pub character: &'a str,
    pub scheme: &'a str,
    pub pose: Option<&'a str>,
    /// Head rotation about X, Y, Z, degrees.
    pub rotate: [f32; 3],
    pub size: u32,
}

/// Region frames of a character with `weights` of its poses applied.
pub fn posed_frames(
    features: &FeatureTable,
    poses: &PoseLibrary,
    weights: &[(u16, f32)],
) -> Vec<Frame> {
    let neutral =
        lianpu_model::pose::frames(features, &lianpu_model::pose::points(features, poses, &[]));
    lianpu_model::pose::blended_frames(features, poses, &neutral, weights)
}

/// Model-space centre of a Sub node.
pub fn sub_centre(frames: &[Frame], n: &lianpu_format::tree::Node) -> Vec3 {
    frames[n.region as usize].to_model(Vec3::new(n.alpha, n.beta, n.d))
}

pub fn render(bytes: &[u8], view: &View) -> Result<Pixmap, PackError> {
    let pack = Pack::open(bytes)?;
    let bad = |m: String| PackError::Inconsistent(m);
    let CharacterParts {
        entry: c,
        tree,
        features,
        poses,
    } = pack.character(view.character)?;
    let s = c
        .schemes
        .iter()
        .find(|s| s.id == view.scheme)
        .ok_or_else(|| {
            bad(format!(
                "character {} has no scheme {:?}",
                c.id, view.scheme
            ))
        })?;
    let get = |p: &str| {
        pack.file(p)
            .ok_or_else(|| PackError::Missing { path: p.into() })
    };
    let fmt = |p: &str| {
        let path = p.to_owned();
        move |error| PackError::Format { path, error }
    };
    let colours = ColourColumn::parse(get(&s.file)?, tree.header.tree_id, tree.node_count())
        .map_err(fmt(&s.file))?;
    let weights = match view.pose {
        None => Vec::new(),
        Some(p) => vec![(
            poses
                .find(p)
                .map(|i| i as u16)
                .ok_or_else(|| bad(format!("character {} has no pose {p:?}", c.id)))?,
            1.0,
        )],
    };
    let frames = posed_frames(&features, &poses, &weights);
    let rot = Mat3::from_rotation_z(view.rotate[2].to_radians())
        * Mat3::from_rotation_y(view.rotate[1].to_radians())
        * Mat3::from_rotation_x(view.rotate[0].to_radians());

    let mut leaves = Vec::with_capacity(tree.header.sample_count as usize);
    let (mut lo, mut hi) = (Vec3::MAX, Vec3::MIN);
    for i in 0..tree.node_count() {
        let n = tree.node(i);
        if n.kind == NodeKind::Sub && n.children == 0 {
            let p = rot * sub_centre(&frames, &n);
            lo = lo.min(p);
            hi = hi.max(p);
            leaves.push((
                p,
                rot * Vec3::from(n.normal),
                n.radius,
                colours.get(i).unwrap_or([255, 0, 255, 255]),
            ));
        }
    }
    let size = view.size.max(16);
    let extent = (hi - lo).truncate().max_element().max(1e-6) * 1.08;
    let centre = 0.5 * (lo + hi);
    let scale = size as f32 / extent;
    let mut depth = vec![f32::MIN; (size * size) as usize];
    let mut rgba = vec![[24u8, 24, 28, 255]; (size * size) as usize];
    let light = Vec3::new(-0.3, 0.4, 1.0).normalize();
    for (p, n, r, col) in leaves {
        let sx = (p.x - centre.x) * scale + size as f32 * 0.5;
        let sy = (centre.y - p.y) * scale + size as f32 * 0.5;
        let sr = (r * scale * 0.9).max(0.7);
        let shade = 0.35 + 0.65 * n.dot(light).max(0.0);
        let (x0, x1) = (
            (sx - sr).floor().max(0.0) as i64,
            (sx + sr).ceil().min(size as f32 - 1.0) as i64,
        );
        let (y0, y1) = (
            (sy - sr).floor().max(0.0) as i64,
            (sy + sr).ceil().min(size as f32 - 1.0) as i64,
        );
        for y in y0..=y1 {
            for x in x0..=x1 {
                let (dx, dy) = (x as f32 + 0.5 - sx, y as f32 + 0.5 - sy);
                if dx * dx + dy * dy > sr * sr {
                    continue;
                }
                let k = (y as u32 * size + x as u32) as usize;
                if p.z > depth[k] {
                    depth[k] = p.z;
                    let lit = |c: u8| (c as f32 * shade).min(255.0) as u8;
                    rgba[k] = [lit(col[0]), lit(col[1]), lit(col[2]), 255];
                }
            }
        }
    }
    let mut pix =
        Pixmap::new(size, size).ok_or_else(|| bad("cannot allocate the picture".into()))?;
    for (dst, src) in pix.data_mut().chunks_exact_mut(4).zip(&rgba) {
        dst.copy_from_slice(src);
    }
    Ok(pix)
}
