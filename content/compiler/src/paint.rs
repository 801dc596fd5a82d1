//! Colour schemes: painted faces (SVG or PNG in the rig's UV space) and
//! plain colours, baked to one colour per sample.

use std::collections::{BTreeSet, HashMap};
use std::path::Path;

use glam::{DMat3, DVec2, DVec3, Vec2, Vec3};
use lianpu_format::pack::{Names, SchemeEntry};
use lianpu_format::paint_frames::PaintFrame;
use resvg::tiny_skia::{Color, Pixmap, Transform};

use crate::error::{Result, SourceError};
use crate::eyes::{self, Eye, Zone};
use crate::hierarchy::BuiltTree;
use crate::packing::Layout;
use crate::rig::{Rig, Surface};
use crate::samples::{self, Sample};
use crate::sources::{check_id, CharacterSrc, SchemeSrc, Text};

/// The side of a painting as rasterised, and of its paint texture: about
/// a pixel of paint per screen pixel for a face at 1080p.
pub const RASTER: u32 = 2048;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rgb(pub [u8; 3]);

impl Rgb {
    pub fn parse(s: &str) -> Option<Rgb> {
        let h = s.strip_prefix('#')?;
        if h.len() != 6 || !h.chars().all(|c| c.is_ascii_hexdigit()) {
            return None;
        }
        let v = u32::from_str_radix(h, 16).ok()?;
        Some(Rgb([(v >> 16) as u8, (v >> 8) as u8, v as u8]))
    }
}

enum Source {
    Colour(Rgb),
    Image(Pixmap),
}

impl Source {
    fn at(&self, uv: Vec2) -> [u8; 3] {
        match self {
            Source::Colour(c) => c.0,
            Source::Image(p) => bilinear(p, uv),
        }
    }
}

/// Where the samples lie: the rig, its neutral positions and its eyes.
#[derive(Clone, Copy)]
pub struct FaceGeometry<'a> {
    pub rig: &'a Rig,
    pub neutral: &'a [Vec3],
    pub eyes: &'a [Eye],
}

/// One base (not split) scheme, ready to colour samples.
pub struct Painter {
    face: Source,
    head: Source,
    teeth: Rgb,
    gums: Rgb,
    sclera: Rgb,
    iris: Rgb,
    pupil: Rgb,
}

impl Painter {
    /// The face's painting as 8-bit sRGB RGB rows, where it is a picture
    /// (a plain colour needs no texture).
    pub fn face_picture(&self) -> Option<Vec<u8>> {
        let Source::Image(p) = &self.face else {
            return None;
        };
        Some(
            p.pixels()
                .iter()
                .flat_map(|c| {
                    let c = c.demultiply();
                    [c.red(), c.green(), c.blue()]
                })
                .collect(),
        )
    }

    pub fn colour(&self, surface: Surface, uv: Vec2) -> [u8; 3] {
        match surface {
            Surface::Face => self.face.at(uv),
            Surface::Head => self.head.at(uv),
            Surface::Teeth => self.teeth.0,
            Surface::GumsTongue => self.gums.0,
            Surface::Sclera => self.sclera.0,
            Surface::Iris => self.iris.0,
        }
    }

    /// The colour at `position` (neutral) and `uv` of a triangle whose first
    /// vertex is `v`: a sample's, or a rig vertex's for the mesh reference.
    pub fn colour_on(
        &self,
        eyes: &[Eye],
        v: &crate::rig::Vertex,
        position: Vec3,
        uv: Vec2,
    ) -> [u8; 3] {
        match eyes::of(eyes, v.part) {
            Some(eye) => self.eye_colour(eye.zone(v.surface, position)),
            None => self.colour(v.surface, uv),
        }
    }

    /// The colour of a sample on an eye, by its zone there.
    pub fn eye_colour(&self, zone: Zone) -> [u8; 3] {
        match zone {
            Zone::Pupil => self.pupil.0,
            Zone::Iris => self.iris.0,
            Zone::White => self.sclera.0,
        }
    }

    pub fn new(
        src: &SchemeSrc,
        file: &Text,
        span: std::ops::Range<usize>,
        rig_has_uv: bool,
    ) -> Result<Painter> {
        let item = format!("scheme {:?}", src.id);
        let colour = |key: &str, v: &Option<String>, default: &str| -> Result<Rgb> {
            let s = v.as_deref().unwrap_or(default);
            Rgb::parse(s).ok_or_else(|| {
                SourceError::at(
                    &file.path,
                    &file.text,
                    span.start,
                    format!("{item}, key {key}"),
                    format!("{s:?} is not a colour like \"#a01010\""),
                )
            })
        };
        let skin = colour("palette.skin", &src.palette.get("skin").cloned(), "#e3b9a0")?;
        for (k, v) in &src.palette {
            if Rgb::parse(v).is_none()
                || !k
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
            {
                return file.err(
                    span,
                    format!("{item}, palette key {k}"),
                    format!(
                        "{v:?} is not a colour like \"#a01010\" (or the key is not a plain name)"
                    ),
                );
            }
        }
        let image = |key: &str, rel: &str| -> Result<Source> {
            if !rig_has_uv {
                return file.err(
                    span.clone(),
                    format!("{item}, key {key}"),
                    "the mesh has no UVs, so it cannot carry a painting: export the rig with its \
                     texture coordinates (gltfpack drops them from a mesh without a texture unless \
                     given -kv; gltf-transform prune unless given --keep-attributes true)",
                );
            }
            let path = file.resolve(rel);
            load_image(&path, &src.palette, skin)
                .map(Source::Image)
                .map_err(|m| {
                    SourceError::at(
                        &file.path,
                        &file.text,
                        span.start,
                        format!("{item}, key {key}"),
                        format!("{}: {m}", path.display()),
                    )
                })
        };
        let face = match &src.face {
            Some(f) => image("face", f)?,
            None => Source::Colour(skin),
        };
        let head = match &src.head {
            Some(h) if h.starts_with('#') => Source::Colour(colour("head", &src.head, "")?),
            Some(h) => image("head", h)?,
            None => Source::Colour(Rgb([0x1c, 0x1a, 0x1a])),
        };
        Ok(Painter {
            face,
            head,
            teeth: colour("teeth", &src.teeth, "#ece4d2")?,
            gums: colour("gums", &src.gums, "#a8434d")?,
            sclera: colour("sclera", &src.sclera, "#f2eee6")?,
            iris: colour("iris", &src.iris, "#2b1b12")?,
            pupil: colour("pupil", &src.pupil, "#050404")?,
        })
    }
}

fn load_image(
    path: &Path,
    palette: &std::collections::BTreeMap<String, String>,
    under: Rgb,
) -> std::result::Result<Pixmap, String> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    let mut pix = Pixmap::new(RASTER, RASTER).ok_or("cannot allocate the raster")?;
    pix.fill(Color::from_rgba8(under.0[0], under.0[1], under.0[2], 255));
    match ext.as_str() {
        "svg" => {
            let text = std::fs::read_to_string(path).map_err(|e| format!("cannot read: {e}"))?;
            let css: String = palette
                .iter()
                .map(|(k, v)| format!(".{k}{{fill:{v}}} .{k}-line{{stroke:{v}}}\n"))
                .collect();
            let opts = resvg::usvg::Options {
                style_sheet: Some(css),
                ..Default::default()
            };
            let tree = resvg::usvg::Tree::from_str(&text, &opts)
                .map_err(|e| format!("not a valid SVG: {e}"))?;
            let size = tree.size();
            let t =
                Transform::from_scale(RASTER as f32 / size.width(), RASTER as f32 / size.height());
            resvg::render(&tree, t, &mut pix.as_mut());
        }
        "png" => {
            let img = Pixmap::load_png(path).map_err(|e| format!("not a valid PNG: {e}"))?;
            let t = Transform::from_scale(
                RASTER as f32 / img.width() as f32,
                RASTER as f32 / img.height() as f32,
            );
            pix.draw_pixmap(
                0,
                0,
                img.as_ref(),
                &resvg::tiny_skia::PixmapPaint {
                    quality: resvg::tiny_skia::FilterQuality::Bilinear,
                    ..Default::default()
                },
                t,
                None,
            );
        }
        _ => return Err("a painting must be .svg or .png".into()),
    }
    Ok(pix)
}

fn bilinear(p: &Pixmap, uv: Vec2) -> [u8; 3] {
    let (w, h) = (p.width() as f32, p.height() as f32);
    let x = (uv.x.clamp(0.0, 1.0) * w - 0.5).clamp(0.0, w - 1.0);
    let y = (uv.y.clamp(0.0, 1.0) * h - 0.5).clamp(0.0, h - 1.0);
    let (x0, y0) = (x.floor() as u32, y.floor() as u32);
    let (x1, y1) = ((x0 + 1).min(p.width() - 1), (y0 + 1).min(p.height() - 1));
    let (fx, fy) = (x - x0 as f32, y - y0 as f32);
    let px = |x: u32, y: u32| {
        let c = p
            .pixel(x, y)
            .map(|c| c.demultiply())
            .unwrap_or_else(|| resvg::tiny_skia::ColorU8::from_rgba(0, 0, 0, 255));
        Vec3::new(c.red() as f32, c.green() as f32, c.blue() as f32)
    };
    let top = px(x0, y0).lerp(px(x1, y0), fx);
    let bottom = px(x0, y1).lerp(px(x1, y1), fx);
    let c = top.lerp(bottom, fy);
    [c.x.round() as u8, c.y.round() as u8, c.z.round() as u8]
}

enum Plan {
    Base(Painter),
    Split([String; 2]),
}

/// A character's schemes, checked and ready to paint: base schemes first
/// (a split names two of them), each with its place in the author's order.
pub struct Schemes {
    plans: Vec<(usize, String, Names, Plan)>,
}

impl Schemes {
    pub fn ids(&self) -> impl Iterator<Item = &str> {
        self.plans.iter().map(|p| p.1.as_str())
    }

    /// Reads every picture and colour, so that a mistake is reported before
    /// any sampling.
    pub fn check(text: &Text, src: &CharacterSrc, rig_has_uv: bool) -> Result<Schemes> {
        if src.schemes.is_empty() {
            return Err(SourceError::new(
                &text.path,
                "scheme",
                "a character needs at least one [[scheme]]",
            ));
        }
        let mut plans: Vec<(usize, String, Names, Plan)> = Vec::new();
        for pass in [false, true] {
            for (order, s) in src.schemes.iter().enumerate() {
                let span = s.span();
                let sc = s.get_ref();
                if sc.split.is_some() != pass {
                    continue;
                }
                check_id(text, &sc.id, "scheme id")?;
                if plans.iter().any(|p| p.1 == sc.id) {
                    return text.err(span, format!("scheme {:?}", sc.id), "this id is used twice");
                }
                let plan = match &sc.split {
                    None => Plan::Base(Painter::new(sc, text, span, rig_has_uv)?),
                    Some(halves) => {
                        let base = |id: &str| {
                            plans
                                .iter()
                                .any(|p| p.1 == id && matches!(p.3, Plan::Base(_)))
                        };
                        if !halves.iter().all(|h| base(h)) {
                            let have: BTreeSet<&str> = plans.iter().map(|p| p.1.as_str()).collect();
                            return text.err(
                                span,
                                format!("scheme {:?}, key split", sc.id),
                                format!("both halves must name schemes of this character without a split of their own; have {have:?}"),
                            );
                        }
                        Plan::Split(halves.clone())
                    }
                };
                plans.push((order, sc.id.clone(), (&sc.name).into(), plan));
            }
        }
        Ok(Schemes { plans })
    }

    /// Each base scheme's colour at every rig vertex, as a sample there
    /// gets it (the mesh reference's paint where there is no texture).
    pub fn vertex_colours(&self, face: &FaceGeometry) -> Vec<(String, Vec<[u8; 3]>)> {
        let FaceGeometry { rig, neutral, eyes } = *face;
        self.plans
            .iter()
            .filter_map(|(_, id, _, plan)| match plan {
                Plan::Base(painter) => Some((
                    id.clone(),
                    rig.vertices
                        .iter()
                        .zip(neutral)
                        .map(|(v, &p)| painter.colour_on(eyes, v, p, v.uv))
                        .collect(),
                )),
                Plan::Split(_) => None,
            })
            .collect()
    }

    /// Bakes each scheme to a colour per tree node; returns the manifest
    /// entries in the author's order.
    pub fn paint(
        &self,
        face: &FaceGeometry,
        samples: &[Sample],
        tree: &BuiltTree,
        layout: &Layout,
        files: &mut Vec<(String, Vec<u8>)>,
    ) -> (Vec<SchemeEntry>, Option<String>) {
        let FaceGeometry { rig, neutral, eyes } = *face;
        let mut base: HashMap<&str, Vec<[u8; 3]>> = HashMap::new();
        let mut entries = Vec::new();
        let mut textured = false;
        for (order, id, name, plan) in &self.plans {
            let colours: Vec<[u8; 3]> = match plan {
                Plan::Base(painter) => samples
                    .iter()
                    .map(|s| {
                        let v = rig.vertices[rig.triangles[s.triangle as usize][0] as usize];
                        painter.colour_on(eyes, &v, s.position, s.uv)
                    })
                    .collect(),
                Plan::Split([l, r]) => {
                    let (left, right) = (&base[l.as_str()], &base[r.as_str()]);
                    samples
                        .iter()
                        .enumerate()
                        .map(|(i, s)| {
                            if samples::position_on(rig, neutral, s).x >= 0.0 {
                                left[i]
                            } else {
                                right[i]
                            }
                        })
                        .collect()
                }
            };
            let column = node_colours(tree, &colours);
            let paint = match plan {
                Plan::Base(painter) => painter.face_picture().map(|rgb| {
                    let path = layout.paint(id);
                    files.push((
                        path.clone(),
                        lianpu_format::texture::encode(&rgb, RASTER, RASTER),
                    ));
                    textured = true;
                    path
                }),
                Plan::Split(_) => None,
            };
            let file = layout.scheme(id);
            files.push((
                file.clone(),
                lianpu_format::colours::encode(tree.data.tree_id, &column),
            ));
            entries.push((
                *order,
                SchemeEntry {
                    id: id.clone(),
                    name: name.clone(),
                    file,
                    split: match plan {
                        Plan::Split(h) => Some(h.clone()),
                        Plan::Base(_) => None,
                    },
                    paint,
                },
            ));
            base.insert(id, colours);
        }
        entries.sort_by_key(|e| e.0);
        let frames = textured.then(|| {
            let path = layout.paint_frames();
            let frames = paint_frames(face, samples, tree);
            files.push((
                path.clone(),
                lianpu_format::paint_frames::encode(tree.data.tree_id, &frames),
            ));
            path
        });
        (entries.into_iter().map(|e| e.1).collect(), frames)
    }
}

/// Leaf colours from the samples; inner nodes the mean of their leaves.
fn node_colours(tree: &BuiltTree, sample_colours: &[[u8; 3]]) -> Vec<[u8; 4]> {
    let n = tree.parent.len();
    let mut sum = vec![[0u64; 3]; n];
    for i in (0..n).rev() {
        if let Some(s) = tree.sample_of_node[i] {
            let c = sample_colours[s as usize];
            sum[i] = [c[0] as u64, c[1] as u64, c[2] as u64];
        }
        if i > 0 {
            let (p, child) = (tree.parent[i] as usize, sum[i]);
            for (acc, c) in sum[p].iter_mut().zip(child) {
                *acc += c;
            }
        }
    }
    (0..n)
        .map(|i| {
            let l = tree.leaves[i].max(1) as u64;
            [
                (sum[i][0] / l) as u8,
                (sum[i][1] / l) as u8,
                (sum[i][2] / l) as u8,
                255,
            ]
        })
        .collect()
}

/// A node's leaves, summed for the least-squares frame of an inner node.
#[derive(Clone, Copy, Default)]
struct Moments {
    n: f64,
    /// Leaves off the painted face: the node is not textured.
    unpainted: bool,
    p: DVec3,
    pp: DMat3,
    uv: DVec2,
    uu: f64,
    up: [DVec3; 2],
    grad: [DVec3; 2],
}

impl Moments {
    fn leaf(p: Vec3, uv: Vec2, grad: [Vec3; 2]) -> Moments {
        let p = p.as_dvec3();
        let uv = uv.as_dvec2();
        Moments {
            n: 1.0,
            unpainted: false,
            p,
            pp: outer(p, p),
            uv,
            uu: uv.length_squared(),
            up: [p * uv.x, p * uv.y],
            grad: grad.map(|g| g.as_dvec3()),
        }
    }

    fn add(&mut self, o: &Moments) {
        self.n += o.n;
        self.unpainted |= o.unpainted;
        self.p += o.p;
        self.pp += o.pp;
        self.uv += o.uv;
        self.uu += o.uu;
        for k in 0..2 {
            self.up[k] += o.up[k];
            self.grad[k] += o.grad[k];
        }
    }

    /// The frame at `centre`: the leaves' mean gradients, through their
    /// mean. None where that plane misses the leaves' own UVs by more than
    /// a tenth of their spread and a texel (a node across a UV seam, whose
    /// halves lie far apart in the painting).
    fn frame(&self, centre: Vec3) -> Option<PaintFrame> {
        if self.unpainted || self.n == 0.0 {
            return None;
        }
        let n = self.n;
        let (m, uv) = (self.p / n, self.uv / n);
        let grad = self.grad.map(|g| g / n);
        let cov = self.pp - outer(m, m) * n;
        let spread = self.uu - uv.length_squared() * n;
        let mut miss = 0.0;
        for k in 0..2 {
            let cross = self.up[k] - m * (uv[k] * n);
            let g = grad[k];
            miss += -2.0 * g.dot(cross) + g.dot(cov * g);
        }
        let miss = ((spread + miss).max(0.0) / n).sqrt();
        let spread = (spread.max(0.0) / n).sqrt();
        if miss > 0.1 * spread + 1.0 / RASTER as f64 {
            return None;
        }
        let at = uv
            + DVec2::new(
                grad[0].dot(centre.as_dvec3() - m),
                grad[1].dot(centre.as_dvec3() - m),
            );
        Some(PaintFrame {
            uv: [at.x as f32, at.y as f32],
            du: grad[0].as_vec3().to_array(),
            dv: grad[1].as_vec3().to_array(),
        })
    }
}

fn outer(a: DVec3, b: DVec3) -> DMat3 {
    DMat3::from_cols(a * b.x, a * b.y, a * b.z)
}

/// The UV gradients across a sample's rig triangle at the neutral pose: G
/// with G·e1 = Δuv1, G·e2 = Δuv2 along its edges and G·n = 0. None off the
/// painted face (eyes, teeth, the head) or on a triangle with no area in
/// space.
fn sample_gradients(face: &FaceGeometry, s: &Sample) -> Option<[Vec3; 2]> {
    let FaceGeometry { rig, neutral, eyes } = *face;
    let t = rig.triangles[s.triangle as usize];
    let v = rig.vertices[t[0] as usize];
    if v.surface != Surface::Face || eyes::of(eyes, v.part).is_some() {
        return None;
    }
    let [p0, p1, p2] = t.map(|i| neutral[i as usize]);
    let [t0, t1, t2] = t.map(|i| rig.vertices[i as usize].uv);
    let (e1, e2) = (p1 - p0, p2 - p0);
    let (d1, d2) = (t1 - t0, t2 - t0);
    let (a, b, c) = (e1.dot(e1), e1.dot(e2), e2.dot(e2));
    let det = a * c - b * b;
    // Also false for NaN: a triangle with a non-finite corner.
    if det.partial_cmp(&(1e-6 * a * c)) != Some(std::cmp::Ordering::Greater) {
        return None;
    }
    // The dual basis of the edges in their plane: f_i · e_j = δ_ij.
    let f1 = (e1 * c - e2 * b) / det;
    let f2 = (e2 * a - e1 * b) / det;
    let g = [f1 * d1.x + f2 * d2.x, f1 * d1.y + f2 * d2.y];
    g.iter().all(|g| g.is_finite()).then_some(g)
}

/// Every node's place in the painting (FORMAT.md section 9): a sample's
/// own UV and its triangle's gradients; an inner node the least-squares
/// frame of its leaves, where one plane holds them.
pub fn paint_frames(
    face: &FaceGeometry,
    samples: &[Sample],
    tree: &BuiltTree,
) -> Vec<Option<PaintFrame>> {
    let n = tree.parent.len();
    let mut moments = vec![Moments::default(); n];
    let mut frames = vec![None; n];
    for i in (0..n).rev() {
        if let Some(s) = tree.sample_of_node[i] {
            let s = &samples[s as usize];
            let centre = tree.spheres[i].0;
            match sample_gradients(face, s) {
                Some(g) => {
                    let uv = s.uv
                        + Vec2::new(g[0].dot(centre - s.position), g[1].dot(centre - s.position));
                    frames[i] = Some(PaintFrame {
                        uv: uv.to_array(),
                        du: g[0].to_array(),
                        dv: g[1].to_array(),
                    });
                    moments[i] = Moments::leaf(s.position, s.uv, g);
                }
                None => {
                    moments[i].unpainted = true;
                }
            }
        } else {
            frames[i] = moments[i].frame(tree.spheres[i].0);
        }
        if i > 0 {
            let m = moments[i];
            moments[tree.parent[i] as usize].add(&m);
        }
    }
    frames
}
