//! A paint texture: one scheme's painting in the face's UV space, every
//! mip level down to one pixel, each level a PNG (8-bit sRGB RGB), so that
//! a splat samples the painting at the size it covers on screen.

use std::io::Cursor;

use crate::bytes::{slice_at, Bytes, Put};
use crate::FormatError;

pub const MAGIC: [u8; 4] = *b"LPTX";
pub const VERSION: u16 = 1;
pub const HEADER_LEN: usize = 32;
/// The largest side: 4096 gives about a pixel of paint per screen pixel
/// even in a close-up at 1080p; more is memory without detail.
pub const MAX_SIDE: u32 = 4096;

/// The number of levels of a full chain for a `width` x `height` level 0.
pub fn level_count(width: u32, height: u32) -> u32 {
    32 - width.max(height).max(1).leading_zeros()
}

fn level_size(width: u32, height: u32, level: u32) -> (u32, u32) {
    ((width >> level).max(1), (height >> level).max(1))
}

fn srgb_to_linear(c: u8) -> f32 {
    let c = c as f32 / 255.0;
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

fn linear_to_srgb(l: f32) -> u8 {
    let l = l.clamp(0.0, 1.0);
    let c = if l <= 0.003_130_8 {
        l * 12.92
    } else {
        1.055 * l.powf(1.0 / 2.4) - 0.055
    };
    (c * 255.0).round() as u8
}

/// The next level down: each pixel the mean of up to four, in linear light
/// (an sRGB mean darkens fine ink lines at a distance).
fn halve(rgb: &[u8], w: u32, h: u32, lut: &[f32; 256]) -> Vec<u8> {
    let (nw, nh) = ((w / 2).max(1), (h / 2).max(1));
    let mut out = Vec::with_capacity((nw * nh * 3) as usize);
    for y in 0..nh {
        for x in 0..nw {
            for ch in 0..3 {
                let mut sum = 0.0;
                let mut n = 0.0;
                for (dx, dy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                    let (sx, sy) = ((2 * x + dx).min(w - 1), (2 * y + dy).min(h - 1));
                    sum += lut[rgb[((sy * w + sx) * 3 + ch) as usize] as usize];
                    n += 1.0;
                }
                out.push(linear_to_srgb(sum / n));
            }
        }
    }
    out
}

fn png(rgb: &[u8], w: u32, h: u32) -> Vec<u8> {
    let mut out = Vec::new();
    {
        let mut e = png::Encoder::new(&mut out, w, h);
        e.set_color(png::ColorType::Rgb);
        e.set_depth(png::BitDepth::Eight);
        e.set_compression(png::Compression::Fast);
        let mut writer = e.write_header().expect("PNG header to memory");
        writer.write_image_data(rgb).expect("PNG data to memory");
    }
    out
}

/// Encodes level 0 (`width` x `height`, 8-bit sRGB RGB, rows top down) and
/// the levels below it.
pub fn encode(rgb: &[u8], width: u32, height: u32) -> Vec<u8> {
    assert_eq!(rgb.len(), (width * height * 3) as usize);
    let lut: [f32; 256] = std::array::from_fn(|i| srgb_to_linear(i as u8));
    let levels = level_count(width, height);
    let mut images = vec![png(rgb, width, height)];
    let mut level = rgb.to_vec();
    let (mut w, mut h) = (width, height);
    for _ in 1..levels {
        level = halve(&level, w, h, &lut);
        (w, h) = ((w / 2).max(1), (h / 2).max(1));
        images.push(png(&level, w, h));
    }
    let mut out = Vec::new();
    out.extend_from_slice(&MAGIC);
    out.put_u16(VERSION);
    out.put_u16(HEADER_LEN as u16);
    out.put_u32(width);
    out.put_u32(height);
    out.put_u32(levels);
    out.resize(HEADER_LEN, 0);
    let mut at = HEADER_LEN + 8 * images.len();
    for im in &images {
        out.put_u32(at as u32);
        out.put_u32(im.len() as u32);
        at += im.len();
    }
    for im in &images {
        out.extend_from_slice(im);
    }
    out
}

/// A texture's header and level table, checked; levels decode on demand.
pub struct PaintTexture<'a> {
    pub width: u32,
    pub height: u32,
    /// Each level's offset in the file and its PNG.
    levels: Vec<(usize, &'a [u8])>,
}

impl<'a> PaintTexture<'a> {
    /// Checks the header and that the level table covers the rest of the
    /// file exactly, level after level. The PNGs are checked by `decode`.
    pub fn parse(data: &'a [u8]) -> Result<Self, FormatError> {
        let mut b = Bytes::new(data);
        b.file_header(MAGIC, VERSION, HEADER_LEN, "paint texture")?;
        let width = b.u32("texture width")?;
        let height = b.u32("texture height")?;
        let levels = b.u32("texture level count")?;
        b.reserved(HEADER_LEN - 20, "texture reserved")?;
        for (what, v, at) in [("texture width", width, 8), ("texture height", height, 12)] {
            if !v.is_power_of_two() || v > MAX_SIDE {
                return Err(FormatError::invalid(
                    what,
                    at,
                    format!("{v}: a side is a power of two up to {MAX_SIDE}"),
                ));
            }
        }
        if levels != level_count(width, height) {
            return Err(FormatError::invalid(
                "texture level count",
                16,
                format!(
                    "{levels} levels; a {width}x{height} texture has {}, down to one pixel",
                    level_count(width, height)
                ),
            ));
        }
        let mut expected = HEADER_LEN + 8 * levels as usize;
        let mut out = Vec::with_capacity(levels as usize);
        for i in 0..levels {
            let offset = b.u32("texture level offset")?;
            let len = b.u32("texture level length")?;
            if offset as usize != expected {
                return Err(FormatError::invalid(
                    "texture level offset",
                    HEADER_LEN + 8 * i as usize,
                    format!(
                        "level {i} starts at {offset}, not at {expected} where the one before ends"
                    ),
                ));
            }
            out.push((
                offset as usize,
                slice_at(data, offset, len as usize, "texture level")?.rest(),
            ));
            expected += len as usize;
        }
        if expected != data.len() {
            return Err(FormatError::invalid(
                "texture length",
                expected,
                format!("{} bytes after the last level", data.len() - expected),
            ));
        }
        Ok(PaintTexture {
            width,
            height,
            levels: out,
        })
    }

    pub fn level_count(&self) -> usize {
        self.levels.len()
    }

    /// Level `i`'s size in pixels.
    pub fn level_size(&self, i: usize) -> (u32, u32) {
        level_size(self.width, self.height, i as u32)
    }

    /// Level `i` as 8-bit sRGB RGBA (alpha 255), rows top down. A level
    /// must be a PNG of 8-bit RGB at exactly its size.
    pub fn decode(&self, i: usize) -> Result<Vec<u8>, FormatError> {
        let (w, h) = self.level_size(i);
        let (at, bytes) = self.levels[i];
        let bad = |reason: String| FormatError::invalid("texture level", at, reason);
        let limits = png::Limits {
            bytes: (w as usize * h as usize * 4).max(1 << 16),
        };
        let decoder = png::Decoder::new_with_limits(Cursor::new(bytes), limits);
        let mut reader = decoder
            .read_info()
            .map_err(|e| bad(format!("level {i} is not a PNG: {e}")))?;
        let info = reader.info();
        if (info.width, info.height) != (w, h)
            || info.color_type != png::ColorType::Rgb
            || info.bit_depth != png::BitDepth::Eight
        {
            return Err(bad(format!(
                "level {i} is a {}x{} {:?} {:?}-bit PNG, not {w}x{h} 8-bit RGB",
                info.width, info.height, info.color_type, info.bit_depth as u8
            )));
        }
        let mut rgb = vec![0; reader.output_buffer_size()];
        reader
            .next_frame(&mut rgb)
            .map_err(|e| bad(format!("level {i}: {e}")))?;
        let mut rgba = Vec::with_capacity((w * h * 4) as usize);
        for p in rgb.chunks_exact(3).take((w * h) as usize) {
            rgba.extend_from_slice(&[p[0], p[1], p[2], 255]);
        }
        Ok(rgba)
    }

    /// Every level, from level 0 down.
    pub fn decode_all(&self) -> Result<Vec<Vec<u8>>, FormatError> {
        (0..self.levels.len()).map(|i| self.decode(i)).collect()
    }
}
