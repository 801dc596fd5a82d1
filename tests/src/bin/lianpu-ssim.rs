//! Figures: how alike two pictures of a face are, as benchmarks report
//! it: SSIM (8x8 windows, `image-compare`) of the luma over the face's
//! box in the reference picture (its pixels unlike the corner's
//! background, with a margin of 8 px), and the largest difference there.
//!
//! `lianpu-ssim REFERENCE.png OTHER.png [OTHER.png ...]`, one line each.

use anyhow::{bail, Context, Result};
use image::{GenericImageView, RgbImage};

fn open(path: &str) -> Result<RgbImage> {
    Ok(image::open(path)
        .with_context(|| format!("reading {path}"))?
        .to_rgb8())
}

/// The box (x, y, w, h) of `picture`'s pixels unlike its top-left one.
fn face_box(picture: &RgbImage) -> Option<(u32, u32, u32, u32)> {
    let background = *picture.get_pixel(0, 0);
    let unlike = |p: &image::Rgb<u8>| (0..3).any(|i| p[i].abs_diff(background[i]) > 8);
    let (mut x0, mut y0, mut x1, mut y1) = (u32::MAX, u32::MAX, 0, 0);
    for (x, y, p) in picture.enumerate_pixels() {
        if unlike(p) {
            (x0, y0, x1, y1) = (x0.min(x), y0.min(y), x1.max(x), y1.max(y));
        }
    }
    (x0 <= x1).then(|| {
        let (x0, y0) = (x0.saturating_sub(8), y0.saturating_sub(8));
        let (x1, y1) = (
            (x1 + 8).min(picture.width() - 1),
            (y1 + 8).min(picture.height() - 1),
        );
        (x0, y0, x1 - x0 + 1, y1 - y0 + 1)
    })
}

fn main() -> Result<()> {
    let paths: Vec<String> = std::env::args().skip(1).collect();
    let Some((reference_path, others)) = paths.split_first().filter(|(_, o)| !o.is_empty()) else {
        bail!("usage: lianpu-ssim REFERENCE.png OTHER.png [OTHER.png ...]");
    };
    let reference = open(reference_path)?;
    let (x, y, w, h) =
        face_box(&reference).context("the reference shows nothing but background")?;
    let luma =
        |p: &RgbImage| image::DynamicImage::ImageRgb8(p.view(x, y, w, h).to_image()).to_luma8();
    let reference_luma = luma(&reference);
    for path in others {
        let other = open(path)?;
        if other.dimensions() != reference.dimensions() {
            bail!(
                "{path} is {:?}, the reference {:?}",
                other.dimensions(),
                reference.dimensions()
            );
        }
        let other_luma = luma(&other);
        let ssim = image_compare::gray_similarity_structure(
            &image_compare::Algorithm::MSSIMSimple,
            &reference_luma,
            &other_luma,
        )?
        .score;
        let largest = reference_luma
            .pixels()
            .zip(other_luma.pixels())
            .map(|(a, b)| a[0].abs_diff(b[0]))
            .max()
            .unwrap_or(0);
        println!(
            "{path}: SSIM {ssim:.4} over the face's {w}x{h} box, largest luma difference {largest}"
        );
    }
    Ok(())
}
