//! `preview`: a plain CPU splat render of one character from the front, so
//! a designer can check a painting or a pose without the player.

use glam::{Mat3, Vec3};
use lianpu_format::colours::ColourColumn;
use lianpu_format::features::FeatureTable;
use lianpu_format::pack::{CharacterParts, Pack, PackError};
use lianpu_format::poses::PoseLibrary;
use lianpu_format::tree::NodeKind;
use lianpu_model::pose::{self, Deformed};
use resvg::tiny_skia::Pixmap;

use crate::binding::Frame;

/// Which character, in which scheme and pose, turned how: what a preview
/// draws and an export writes.
pub struct Posing<'a> {
    pub character: &'a str,
    pub scheme: &'a str,
    pub pose: Option<&'a str>,
    /// Head rotation about X, Y, Z, degrees.
    pub rotate: [f32; 3],
}

pub struct View<'a> {
    pub posing: Posing<'a>,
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

/// One sample as the player draws it at full detail.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PosedSample {
    /// The tree node it is.
    pub node: u32,
    pub position: Vec3,
    /// Unit normal (stored neutral, turned with the head).
    pub normal: Vec3,
    /// The radius it is drawn at.
    pub radius: f32,
    /// sRGB, as the colour column holds it.
    pub colour: [u8; 4],
}

/// Every sample of a character posed as the player poses it (blended
/// frames, residuals, the drawn radius with its stretch cap), turned by
/// the head rotation, in tree order.
pub fn posed_samples(pack: &Pack, posing: &Posing) -> Result<Vec<PosedSample>, PackError> {
    let bad = |m: String| PackError::Inconsistent(m);
    let CharacterParts {
        entry: c,
        tree,
        features,
        poses,
    } = pack.character(posing.character)?;
    let s = c
        .schemes
        .iter()
        .find(|s| s.id == posing.scheme)
        .ok_or_else(|| {
            bad(format!(
                "character {} has no scheme {:?}",
                c.id, posing.scheme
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
    let weights = match posing.pose {
        None => Vec::new(),
        Some(p) => vec![(
            poses
                .find(p)
                .map(|i| i as u16)
                .ok_or_else(|| bad(format!("character {} has no pose {p:?}", c.id)))?,
            1.0,
        )],
    };
    let neutral = pose::frames(&features, &pose::points(&features, &poses, &[]));
    let def = Deformed::new(&features, &poses, &neutral, &weights)
        .with_residuals_from_tree(&tree, &poses);
    let rot = Mat3::from_rotation_z(posing.rotate[2].to_radians())
        * Mat3::from_rotation_y(posing.rotate[1].to_radians())
        * Mat3::from_rotation_x(posing.rotate[0].to_radians());
    let mut out = Vec::with_capacity(tree.header.sample_count as usize);
    for i in 0..tree.node_count() {
        let n = tree.node(i);
        if n.kind == NodeKind::Sub && n.children == 0 {
            let (centre, radius) = def.sub_sphere(i as u32, &n);
            out.push(PosedSample {
                node: i as u32,
                position: rot * centre,
                normal: (rot * Vec3::from(n.normal)).normalize_or_zero(),
                radius: def.drawn_radius(&n, radius),
                colour: colours.get(i).unwrap_or([255, 0, 255, 255]),
            });
        }
    }
    Ok(out)
}

pub fn render(bytes: &[u8], view: &View) -> Result<Pixmap, PackError> {
    let pack = Pack::open(bytes)?;
    let bad = |m: String| PackError::Inconsistent(m);
    let leaves = posed_samples(&pack, &view.posing)?;
    let (lo, hi) = leaves.iter().fold((Vec3::MAX, Vec3::MIN), |(lo, hi), s| {
        (lo.min(s.position), hi.max(s.position))
    });
    let size = view.size.max(16);
    let extent = (hi - lo).truncate().max_element().max(1e-6) * 1.08;
    let centre = 0.5 * (lo + hi);
    let scale = size as f32 / extent;
    let mut depth = vec![f32::MIN; (size * size) as usize];
    let mut rgba = vec![[24u8, 24, 28, 255]; (size * size) as usize];
    let light = Vec3::new(-0.3, 0.4, 1.0).normalize();
    for PosedSample {
        position: p,
        normal: n,
        radius: r,
        colour: col,
        ..
    } in leaves
    {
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
