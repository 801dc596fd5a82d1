//! Textured splats' GPU data: a scheme's paint texture, and where the face's
//! paint comes from this frame (its colour column, one texture, or a split
//! face's two). The paint frames themselves are a per-node buffer of the
//! face, like its colours.

use lianpu_format::texture::PaintTexture as TextureFile;

use crate::error::RenderError;
use crate::gpu::Gpu;

/// One scheme's painting on the GPU, every mip level.
pub struct PaintTexture {
    pub(crate) view: wgpu::TextureView,
    bytes: u64,
}

impl PaintTexture {
    /// Decodes every level of `file` and uploads them.
    pub fn new(gpu: &Gpu, file: &TextureFile) -> Result<PaintTexture, RenderError> {
        let levels = file
            .decode_all()
            .map_err(|e| RenderError::Paint(e.to_string()))?;
        Ok(PaintTexture::from_levels(
            gpu,
            file.width,
            file.height,
            &levels,
        ))
    }

    /// Uploads `levels` (8-bit sRGB RGBA, level 0 `width` x `height`, each
    /// level half the one before, down to one pixel).
    pub fn from_levels(gpu: &Gpu, width: u32, height: u32, levels: &[Vec<u8>]) -> PaintTexture {
        let texture = gpu.device.create_texture(&wgpu::TextureDescriptor {
            label: Some("paint"),
            size: wgpu::Extent3d {
                width,
                height,
                depth_or_array_layers: 1,
            },
            mip_level_count: levels.len().max(1) as u32,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: wgpu::TextureFormat::Rgba8UnormSrgb,
            usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
            view_formats: &[],
        });
        let mut bytes = 0;
        for (i, rgba) in levels.iter().enumerate() {
            let (w, h) = ((width >> i).max(1), (height >> i).max(1));
            gpu.queue.write_texture(
                wgpu::TexelCopyTextureInfo {
                    texture: &texture,
                    mip_level: i as u32,
                    origin: wgpu::Origin3d::ZERO,
                    aspect: wgpu::TextureAspect::All,
                },
                rgba,
                wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(4 * w),
                    rows_per_image: Some(h),
                },
                wgpu::Extent3d {
                    width: w,
                    height: h,
                    depth_or_array_layers: 1,
                },
            );
            bytes += rgba.len() as u64;
        }
        PaintTexture {
            view: texture.create_view(&Default::default()),
            bytes,
        }
    }

    /// Bytes on the GPU.
    pub fn gpu_bytes(&self) -> u64 {
        self.bytes
    }
}

/// Where a face's paint comes from.
#[derive(Clone, Copy)]
pub enum Paint<'a> {
    /// Each splat its colour column's colour.
    Colours,
    /// The scheme's texture where a node has a paint frame.
    Texture(&'a PaintTexture),
    /// A split face: the subject's left half (model x >= 0) from the first,
    /// the right from the second, chosen per pixel.
    Split(&'a PaintTexture, &'a PaintTexture),
}

/// As splat_common.wgsl's PAINT_* constants.
/// Bytes of the textures `paint` binds.
pub(crate) fn bytes(paint: &Paint) -> u64 {
    match paint {
        Paint::Colours => 0,
        Paint::Texture(t) => t.bytes,
        Paint::Split(l, r) => l.bytes + r.bytes,
    }
}

pub(crate) fn mode(paint: &Paint) -> u32 {
    match paint {
        Paint::Colours => 0,
        Paint::Texture(_) => 1,
        Paint::Split(..) => 2,
    }
}

/// What a face binds where it has no texture, and the sampler of all:
/// trilinear, clamped (a painting does not repeat).
pub(crate) struct PaintDefaults {
    pub(crate) none: wgpu::TextureView,
    pub(crate) sampler: wgpu::Sampler,
}

impl PaintDefaults {
    pub(crate) fn new(device: &wgpu::Device) -> PaintDefaults {
        let none = device.create_texture(&wgpu::TextureDescriptor {
            label: Some("no paint"),
            size: wgpu::Extent3d {
                width: 1,
                height: 1,
                depth_or_array_layers: 1,
            },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: wgpu::TextureFormat::Rgba8UnormSrgb,
            usage: wgpu::TextureUsages::TEXTURE_BINDING,
            view_formats: &[],
        });
        let sampler = device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("paint"),
            address_mode_u: wgpu::AddressMode::ClampToEdge,
            address_mode_v: wgpu::AddressMode::ClampToEdge,
            mag_filter: wgpu::FilterMode::Linear,
            min_filter: wgpu::FilterMode::Linear,
            mipmap_filter: wgpu::MipmapFilterMode::Linear,
            ..Default::default()
        });
        PaintDefaults {
            none: none.create_view(&Default::default()),
            sampler,
        }
    }
}
