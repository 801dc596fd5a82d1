//! Figures (#23): how close the splats come to the mesh reference, the
//! rig's own triangles drawn with the same camera, lights and paint
//! texture, with textured splats and with one colour a splat, and what
//! each costs. For every character of the sources, in its first scheme, at
//! the neutral face and three poses, per shape and threshold: SSIM of the
//! luma over the face's box (8x8 windows, `image-compare`), the width of
//! the ink edges (10% to 90% across, the median over the mesh picture's
//! sharp steps along rows inside the face) and the frame's time on this
//! machine's GPU (cut and draw, waited for; the median of 3 frames).
//!
//! `lianpu-paint-bench [--sources content/sources] [--samples 100000]
//! [--size 1920x1080] [--thresholds 1,2,4] [--pictures DIR]`

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result};
use clap::Parser;
use image::{GenericImageView, GrayImage, RgbImage};
use lianpu_player::offscreen::{self, Shot};
use lianpu_player::show::loader::{Prepared, WHOLE};
use lianpu_render::{mesh_vertices, Lighting, MeshReference, Paint, PaintTexture, Shape, Target};

#[derive(Parser)]
struct Args {
    #[arg(long, default_value = "content/sources")]
    sources: PathBuf,
    #[arg(long, default_value_t = 100_000)]
    samples: usize,
    #[arg(long, default_value = "1920x1080")]
    size: String,
    #[arg(long, value_delimiter = ',', default_values_t = [1.0, 2.0, 4.0])]
    thresholds: Vec<f32>,
    #[arg(long, value_delimiter = ',', default_values_t = ["neutral".to_string(), "smile_open".into(), "big_aah".into(), "anger".into()])]
    poses: Vec<String>,
    /// Writes each character's neutral mesh, textured and one-colour
    /// pictures (round, the first threshold) here.
    #[arg(long)]
    pictures: Option<PathBuf>,
}

fn rgb(w: u32, h: u32, rgba: &[u8]) -> RgbImage {
    RgbImage::from_raw(
        w,
        h,
        rgba.chunks_exact(4)
            .flat_map(|p| [p[0], p[1], p[2]])
            .collect(),
    )
    .expect("a whole picture")
}

fn luma(p: &RgbImage) -> GrayImage {
    image::DynamicImage::ImageRgb8(p.clone()).to_luma8()
}

/// The box of the reference's pixels unlike its corner, 8 px wider.
fn face_box(reference: &RgbImage) -> (u32, u32, u32, u32) {
    let bg = *reference.get_pixel(0, 0);
    let (mut x0, mut y0, mut x1, mut y1) = (u32::MAX, u32::MAX, 0, 0);
    for (x, y, p) in reference.enumerate_pixels() {
        if (0..3).any(|i| p[i].abs_diff(bg[i]) > 8) {
            (x0, y0, x1, y1) = (x0.min(x), y0.min(y), x1.max(x), y1.max(y));
        }
    }
    let (x0, y0) = (x0.saturating_sub(8), y0.saturating_sub(8));
    let (x1, y1) = (
        (x1 + 8).min(reference.width() - 1),
        (y1 + 8).min(reference.height() - 1),
    );
    (x0, y0, x1 - x0 + 1, y1 - y0 + 1)
}

/// SSIM's map averaged over the painted face (`painted` white, 8 px in
/// from its edges): the paint alone, without the silhouette, eyes and
/// mouth, whose differences are the geometry's.
fn paint_ssim(reference: &RgbImage, other: &RgbImage, painted: &GrayImage) -> f64 {
    let Ok(s) = image_compare::gray_similarity_structure(
        &image_compare::Algorithm::MSSIMSimple,
        &luma(reference),
        &luma(other),
    ) else {
        return f64::NAN;
    };
    // The crate hands its map out as a picture: SSIM clamped to 0..1.
    let map = s.image.to_color_map().to_luma8();
    let (w, h) = painted.dimensions();
    let painted_at = |x: u32, y: u32| painted.get_pixel(x, y)[0] > 128;
    let inside = |x: u32, y: u32| {
        x >= 8
            && y >= 8
            && x + 8 < w
            && y + 8 < h
            && [(0, 0), (16, 0), (0, 16), (16, 16), (8, 8)]
                .iter()
                .all(|&(dx, dy)| painted_at(x + dx - 8, y + dy - 8))
    };
    let (mut sum, mut n) = (0.0, 0usize);
    for (x, y, v) in map.enumerate_pixels() {
        if inside(x, y) {
            sum += v[0] as f64 / 255.0;
            n += 1;
        }
    }
    sum / n.max(1) as f64
}

fn ssim(reference: &RgbImage, other: &RgbImage) -> f64 {
    let (x, y, w, h) = face_box(reference);
    let crop = |p: &RgbImage| luma(&p.view(x, y, w, h).to_image());
    image_compare::gray_similarity_structure(
        &image_compare::Algorithm::MSSIMSimple,
        &crop(reference),
        &crop(other),
    )
    .map(|s| s.score)
    .unwrap_or(f64::NAN)
}

/// The ink edges: steps along rows in the unlit reference where the luma changes
/// by at least 30 within one pixel and is flat (within 12) for 4 pixels on
/// each side, away from the background. Returns (row, x of the step).
fn ink_edges(reference: &GrayImage, painted: &GrayImage) -> Vec<(u32, u32)> {
    let mut out = Vec::new();
    let (w, h) = reference.dimensions();
    for y in 0..h {
        for x in 5..w.saturating_sub(6) {
            let l = |dx: i32| reference.get_pixel((x as i32 + dx) as u32, y)[0] as i32;
            if (l(0) - l(1)).abs() < 30 {
                continue;
            }
            let flat = |from: i32, to: i32| {
                let v: Vec<i32> = (from..=to).map(l).collect();
                v.iter().max().unwrap() - v.iter().min().unwrap() <= 12
            };
            // On the painted face only: not the eyes, lips' inside or
            // silhouette, whose edges are the geometry's.
            let on_paint = (-5..=6).all(|d| painted.get_pixel((x as i32 + d) as u32, y)[0] > 128);
            if flat(-4, 0) && flat(1, 5) && on_paint {
                out.push((y, x));
            }
        }
    }
    out
}

/// 10%-90% width (px) of the step at (row, x) in `picture`, between its
/// own levels 4 px either side (its shading is not the mesh's). None where
/// the step there is less than half the reference's: the edge is lost or
/// smeared past the window.
fn edge_width(picture: &GrayImage, reference: &GrayImage, (y, x): (u32, u32)) -> Option<f32> {
    let at = |p: &GrayImage, dx: i32| p.get_pixel((x as i32 + dx) as u32, y)[0] as f32;
    let (lo, hi) = (at(picture, -4), at(picture, 5));
    let step = at(reference, 5) - at(reference, -4);
    if (hi - lo) * step.signum() < 0.5 * step.abs() {
        return None;
    }
    let profile: Vec<f32> = (-4..=5)
        .map(|d| (at(picture, d) - lo) / (hi - lo))
        .collect();
    let crossing = |level: f32| {
        profile.windows(2).enumerate().find_map(|(i, w)| {
            (w[0] < level && w[1] >= level).then(|| i as f32 + (level - w[0]) / (w[1] - w[0]))
        })
    };
    Some(crossing(0.9)? - crossing(0.1)?)
}

fn median(mut v: Vec<f32>) -> f32 {
    if v.is_empty() {
        return f32::NAN;
    }
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

fn main() -> Result<()> {
    let args = Args::parse();
    let (w, h) = lianpu_player::args::parse_size(&args.size)?;
    let opts = lianpu_content::character::Options {
        samples: Some(args.samples),
        reference_mesh: true,
        ..Default::default()
    };
    let started = Instant::now();
    let built = lianpu_content::build::build(
        &args.sources,
        &opts,
        None,
        &lianpu_content::Progress::hidden(),
    )
    .map_err(|e| anyhow::anyhow!("{e}"))?;
    eprintln!(
        "built {} samples a face in {:.1} s",
        args.samples,
        started.elapsed().as_secs_f64()
    );
    let pack = std::sync::Arc::new(lianpu_player::library::LoadedPack::from_bytes(
        std::sync::Arc::new(built.bytes.leak() as &[u8]),
        "bench pack",
        None,
    )?);
    let (gpu, renderer) = lianpu_player::offscreen::offscreen_gpu()?;
    let reference = MeshReference::new(&gpu, &renderer);
    let target = Target::new(&gpu, &renderer, w, h);
    println!(
        "# {} samples a face, {w}x{h}, on {}",
        args.samples, gpu.adapter_info.name
    );
    println!("character pose shape threshold paint SSIM SSIM_paint edge_px(measured/edges) frame_ms splats");
    for (entry, internals) in pack
        .manifest
        .characters
        .clone()
        .iter()
        .zip(&built.internals)
    {
        let mesh = internals
            .reference
            .as_ref()
            .expect("the build was asked for the mesh reference");
        let scheme = &entry.schemes[0];
        let mut on =
            Prepared::new(&pack, &entry.id, &scheme.id)?.onto_gpu(&gpu, &renderer, &pack, WHOLE)?;
        let ch = on.character.clone();
        let texture = match &scheme.paint {
            Some(p) => Some(PaintTexture::new(
                &gpu,
                &lianpu_format::texture::PaintTexture::parse(pack.file(p)?)?,
            )?),
            None => None,
        };
        let colours = mesh.colours_of(&scheme.id).context("scheme colours")?;
        for pose in &args.poses {
            let (weights, name) = if pose == "neutral" {
                (vec![], None)
            } else {
                let Some(i) = ch.poses.find(pose) else {
                    continue;
                };
                (vec![(i as u16, 1.0)], Some(pose.as_str()))
            };
            let (positions, normals) = mesh.posed(name).context("pose")?;
            let camera = lianpu_player::scene::framing(ch.head, [0.0; 3], 1.0, w, h);
            let vertices = mesh_vertices(
                &mesh.triangles,
                positions,
                normals,
                &mesh.uvs,
                colours,
                &mesh.painted,
            );
            reference.render(
                &gpu,
                &vertices,
                texture.as_ref(),
                &camera,
                Lighting::default(),
                &target,
            );
            let mesh_picture = rgb(w, h, &target.read_rgba(&gpu)?);
            let mesh_luma = luma(&mesh_picture);
            // Where the mesh is painted from the texture: white, unlit.
            let mask: Vec<_> = vertices
                .iter()
                .map(|v| lianpu_render::MeshVertex {
                    colour: if v.colour[3] == 255 { [255; 4] } else { [0; 4] },
                    ..*v
                })
                .collect();
            reference.render(&gpu, &mask, None, &camera, Lighting::UNLIT, &target);
            let painted = luma(&rgb(w, h, &target.read_rgba(&gpu)?));
            // The ink edges are the painting's: found on the mesh unlit,
            // so that no edge of light and shade counts as one.
            reference.render(
                &gpu,
                &vertices,
                texture.as_ref(),
                &camera,
                Lighting::UNLIT,
                &target,
            );
            let unlit = luma(&rgb(w, h, &target.read_rgba(&gpu)?));
            let edges = ink_edges(&unlit, &painted);
            let name = format!("{}-{pose}", entry.id);
            if pose == "neutral" {
                if let Some(dir) = &args.pictures {
                    std::fs::create_dir_all(dir)?;
                    mesh_picture.save(dir.join(format!("{name}-mesh.png")))?;
                }
            }
            for shape in [Shape::Round, Shape::Gaussian] {
                for &threshold in &args.thresholds {
                    for textured in [true, false] {
                        let paint = if textured {
                            on.paints.paint_for(&ch, &scheme.id)
                        } else {
                            Paint::Colours
                        };
                        on.face.set_paint(&gpu, paint);
                        let shot = Shot {
                            weights: weights.clone(),
                            rotation: [0.0; 3],
                            zoom: 1.0,
                            shape,
                            threshold_px: threshold,
                            small_px: 0.0,
                            light: Lighting::default(),
                        };
                        let mut times = Vec::new();
                        let mut last = None;
                        for _ in 0..3 {
                            let t = Instant::now();
                            let out = offscreen::render(
                                &gpu,
                                &renderer,
                                &mut on.face,
                                &ch,
                                &shot,
                                &target,
                            )?;
                            times.push(t.elapsed().as_secs_f32() * 1000.0);
                            last = Some(out);
                        }
                        let (rgba, drawn) = last.expect("three frames");
                        let picture = rgb(w, h, &rgba);
                        let widths: Vec<f32> = edges
                            .iter()
                            .filter_map(|&e| edge_width(&luma(&picture), &mesh_luma, e))
                            .collect();
                        let measured = widths.len();
                        let width = if measured * 2 < edges.len() {
                            ">5".to_string()
                        } else {
                            format!("{:.2}", median(widths))
                        };
                        println!(
                            "{} {pose} {shape} {threshold} {} {:.4} {:.4} {width}({measured}/{}) {:.1} {drawn}",
                            entry.id,
                            if textured { "textured" } else { "colours" },
                            ssim(&mesh_picture, &picture),
                            paint_ssim(&mesh_picture, &picture, &painted),
                            edges.len(),
                            median(times),
                        );
                        if pose == "neutral"
                            && shape == Shape::Round
                            && threshold == args.thresholds[0]
                        {
                            if let Some(dir) = &args.pictures {
                                let paint = if textured { "textured" } else { "colours" };
                                picture.save(dir.join(format!("{name}-{paint}.png")))?;
                            }
                        }
                    }
                }
            }
        }
    }
    Ok(())
}
