//! Colour schemes: painted faces (SVG or PNG in the rig's UV space) and
//! plain colours, baked to one colour per sample.

use std::path::Path;

use glam::{Vec2, Vec3};
use resvg::tiny_skia::{Color, Pixmap, Transform};

use crate::error::{Result, SourceError};
use crate::rig::Surface;
use crate::sources::{SchemeSrc, Text};

const RASTER: u32 = 1024;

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

/// One base (not split) scheme, ready to colour samples.
pub struct Painter {
    face: Source,
    head: Source,
    teeth: Rgb,
    gums: Rgb,
    sclera: Rgb,
    iris: Rgb,
}

impl Painter {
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
                    "the mesh has no UVs, so it cannot carry a painting",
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
