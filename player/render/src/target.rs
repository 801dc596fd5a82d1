//! Where a frame is drawn: the per-size attachments every frame needs
//! (depth, and the Gaussian's accumulation), and an offscreen colour
//! texture that can be read back for tests, tools and benchmarks.

use crate::error::RenderError;
use crate::face::storage_entry;
use crate::formats::{ACCUM_FORMAT, DEPTH_FORMAT};
use crate::gpu::Gpu;

/// Where each per-size buffer and texture sits in the modules that bind
/// them (`renderer::modules`), named as the WGSL variable that does; the
/// crate's layout tests check each against the shaders.
pub(crate) mod binding {
    // The compute rasteriser's passes, group 1: `raster_depth` and
    // `raster_colour`, written.
    pub const RASTER_DEPTH: u32 = 0;
    pub const RASTER_COLOUR: u32 = 1;
    // The resolves and the hybrid Gaussian's normalise, group 2: the same
    // two buffers, read (`resolve_depth`, `resolve_colour`).
    pub const RESOLVE_DEPTH: u32 = 0;
    pub const RESOLVE_COLOUR: u32 = 1;
    // The Gaussian's normalise, group 1: the accumulation texture.
    pub const ACCUM: u32 = 0;
    // The Gaussian's compute accumulation, group 2: the depth target.
    pub const GAUSS_FRONT: u32 = 0;

    /// (group, binding, WGSL variable) in each module besides the face's.
    #[cfg(test)]
    pub const IN_SPLAT: [(u32, u32, &str); 2] =
        [(1, ACCUM, "accum"), (2, RESOLVE_COLOUR, "resolve_colour")];
    #[cfg(test)]
    pub const IN_RASTER: [(u32, u32, &str); 4] = [
        (1, RASTER_DEPTH, "raster_depth"),
        (1, RASTER_COLOUR, "raster_colour"),
        (2, RESOLVE_DEPTH, "resolve_depth"),
        (2, RESOLVE_COLOUR, "resolve_colour"),
    ];
    #[cfg(test)]
    pub const IN_RASTER64: [(u32, u32, &str); 1] = [(1, RASTER_COLOUR, "raster_colour")];
    #[cfg(test)]
    pub const IN_RASTER_GAUSS: [(u32, u32, &str); 3] = [
        (1, RASTER_DEPTH, "raster_depth"),
        (1, RASTER_COLOUR, "raster_colour"),
        (2, GAUSS_FRONT, "gauss_front"),
    ];
}

/// The bind group layouts of a target's buffers and textures, and its
/// colour format: made once by the renderer, whose pipelines use them.
pub struct TargetLayouts {
    pub(crate) colour_format: wgpu::TextureFormat,
    pub(crate) raster: wgpu::BindGroupLayout,
    pub(crate) resolve: wgpu::BindGroupLayout,
    pub(crate) accum: wgpu::BindGroupLayout,
    pub(crate) front: wgpu::BindGroupLayout,
}

impl TargetLayouts {
    pub(crate) fn new(device: &wgpu::Device, colour_format: wgpu::TextureFormat) -> TargetLayouts {
        use binding::*;
        use wgpu::BufferBindingType::Storage;
        let (c, f) = (wgpu::ShaderStages::COMPUTE, wgpu::ShaderStages::FRAGMENT);
        let (ro, rw) = (Storage { read_only: true }, Storage { read_only: false });
        let entry = storage_entry;
        let raster_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("raster"),
            entries: &[entry(RASTER_DEPTH, c, rw), entry(RASTER_COLOUR, c, rw)],
        });
        let resolve_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("resolve"),
            entries: &[entry(RESOLVE_DEPTH, f, ro), entry(RESOLVE_COLOUR, f, ro)],
        });
        let accum_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("accum"),
            entries: &[wgpu::BindGroupLayoutEntry {
                binding: ACCUM,
                visibility: wgpu::ShaderStages::FRAGMENT,
                ty: wgpu::BindingType::Texture {
                    sample_type: wgpu::TextureSampleType::Float { filterable: false },
                    view_dimension: wgpu::TextureViewDimension::D2,
                    multisampled: false,
                },
                count: None,
            }],
        });
        let front_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("gauss_front"),
            entries: &[wgpu::BindGroupLayoutEntry {
                binding: GAUSS_FRONT,
                visibility: c,
                ty: wgpu::BindingType::Texture {
                    sample_type: wgpu::TextureSampleType::Depth,
                    view_dimension: wgpu::TextureViewDimension::D2,
                    multisampled: false,
                },
                count: None,
            }],
        });
        TargetLayouts {
            colour_format,
            raster: raster_layout,
            resolve: resolve_layout,
            accum: accum_layout,
            front: front_layout,
        }
    }
}

/// Depth and accumulation textures of one size, shared by every shape.
pub struct Attachments {
    pub width: u32,
    pub height: u32,
    /// Bytes of its textures and buffers.
    pub gpu_bytes: u64,
    /// The compute rasteriser's buffers are there (they fit one binding).
    pub raster_fits: bool,
    pub(crate) depth_view: wgpu::TextureView,
    pub(crate) accum_view: wgpu::TextureView,
    pub(crate) accum_bind: wgpu::BindGroup,
    /// The compute rasteriser's per-pixel depth (inverted bits, 0 empty).
    pub(crate) raster_depth: wgpu::Buffer,
    /// Per pixel: the winner's colour (32-bit way), depth and colour in
    /// one word (64-bit way), or the Gaussian's sums.
    pub(crate) raster_colour: wgpu::Buffer,
    /// It and the colour buffer, written by the rasteriser, read by the
    /// resolve.
    pub(crate) raster_bind: wgpu::BindGroup,
    pub(crate) resolve_bind: wgpu::BindGroup,
    /// The depth target, for the Gaussian's small splats.
    pub(crate) front_bind: wgpu::BindGroup,
}

fn texture(
    gpu: &Gpu,
    width: u32,
    height: u32,
    format: wgpu::TextureFormat,
    usage: wgpu::TextureUsages,
) -> wgpu::Texture {
    gpu.device.create_texture(&wgpu::TextureDescriptor {
        label: Some("target"),
        size: wgpu::Extent3d {
            width,
            height,
            depth_or_array_layers: 1,
        },
        mip_level_count: 1,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        format,
        usage,
        view_formats: &[],
    })
}

impl Attachments {
    pub fn new(
        gpu: &Gpu,
        layouts: &impl AsRef<TargetLayouts>,
        width: u32,
        height: u32,
    ) -> Attachments {
        let layouts = layouts.as_ref();
        // Also read in compute: the Gaussian's small splats are tested
        // against the front surface.
        let depth = texture(
            gpu,
            width,
            height,
            DEPTH_FORMAT,
            wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::TEXTURE_BINDING,
        );
        let depth_view = depth.create_view(&Default::default());
        let front_bind = gpu.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("gauss_front"),
            layout: &layouts.front,
            entries: &[wgpu::BindGroupEntry {
                binding: binding::GAUSS_FRONT,
                resource: wgpu::BindingResource::TextureView(&depth_view),
            }],
        });
        let accum = texture(
            gpu,
            width,
            height,
            ACCUM_FORMAT,
            wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::TEXTURE_BINDING,
        );
        let accum_view = accum.create_view(&Default::default());
        let accum_bind = gpu.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("accum"),
            layout: &layouts.accum,
            entries: &[wgpu::BindGroupEntry {
                binding: binding::ACCUM,
                resource: wgpu::BindingResource::TextureView(&accum_view),
            }],
        });
        let pixels = width as u64 * height as u64;
        // The compute rasteriser's buffers must each fit one binding (16
        // bytes a pixel at 3840x2160 is 127 MiB, lavapipe binds 128);
        // where they do not, this size draws every splat by the raster draw.
        let limits = gpu.device.limits();
        let raster_fits = pixels * 16
            <= limits
                .max_storage_buffer_binding_size
                .min(limits.max_buffer_size);
        if !raster_fits {
            tracing::warn!(
                "at {width}x{height} the compute rasteriser's buffers do not fit one binding on {}: every splat is drawn by the raster draw",
                gpu.adapter_info.name
            );
        }
        let raster = |label, bytes_per_pixel: u64| {
            gpu.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: if raster_fits {
                    pixels * bytes_per_pixel
                } else {
                    0
                }
                .max(16),
                usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            })
        };
        // The colour buffer holds the Gaussian's four sums a pixel.
        let (raster_depth, raster_colour) =
            (raster("raster_depth", 4), raster("raster_colour", 16));
        // One pair of buffers, bound for writing by the passes and for
        // reading by the resolves.
        let bind = |label, layout, (depth_at, colour_at)| {
            gpu.device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some(label),
                layout,
                entries: &[
                    wgpu::BindGroupEntry {
                        binding: depth_at,
                        resource: raster_depth.as_entire_binding(),
                    },
                    wgpu::BindGroupEntry {
                        binding: colour_at,
                        resource: raster_colour.as_entire_binding(),
                    },
                ],
            })
        };
        // Depth 4 and accumulation 8 bytes a pixel, and the two buffers.
        let gpu_bytes = pixels * 12 + raster_depth.size() + raster_colour.size();
        Attachments {
            width,
            height,
            gpu_bytes,
            raster_fits,
            depth_view,
            front_bind,
            accum_view,
            accum_bind,
            raster_bind: bind(
                "raster",
                &layouts.raster,
                (binding::RASTER_DEPTH, binding::RASTER_COLOUR),
            ),
            resolve_bind: bind(
                "resolve",
                &layouts.resolve,
                (binding::RESOLVE_DEPTH, binding::RESOLVE_COLOUR),
            ),
            raster_depth,
            raster_colour,
        }
    }
}

/// An offscreen picture: colour in the renderer's format plus attachments.
pub struct Target {
    pub width: u32,
    pub height: u32,
    colour: wgpu::Texture,
    pub colour_view: wgpu::TextureView,
    pub attachments: Attachments,
}

impl AsRef<TargetLayouts> for TargetLayouts {
    fn as_ref(&self) -> &TargetLayouts {
        self
    }
}

impl Target {
    pub fn new(gpu: &Gpu, layouts: &impl AsRef<TargetLayouts>, width: u32, height: u32) -> Target {
        let layouts = layouts.as_ref();
        let colour = texture(
            gpu,
            width,
            height,
            layouts.colour_format,
            // Bound as a texture when a smaller face is upscaled from it.
            wgpu::TextureUsages::RENDER_ATTACHMENT
                | wgpu::TextureUsages::COPY_SRC
                | wgpu::TextureUsages::TEXTURE_BINDING,
        );
        Target {
            width,
            height,
            colour_view: colour.create_view(&Default::default()),
            colour,
            attachments: Attachments::new(gpu, layouts, width, height),
        }
    }

    /// The colour texture (what a frame is drawn into).
    pub fn colour(&self) -> &wgpu::Texture {
        &self.colour
    }

    /// The picture as tightly packed RGBA8 rows.
    pub fn read_rgba(&self, gpu: &Gpu) -> Result<Vec<u8>, RenderError> {
        let row = (self.width * 4).next_multiple_of(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT);
        let staging = gpu.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("picture"),
            size: (row * self.height) as u64,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let mut enc = gpu.device.create_command_encoder(&Default::default());
        enc.copy_texture_to_buffer(
            wgpu::TexelCopyTextureInfo {
                texture: &self.colour,
                mip_level: 0,
                origin: wgpu::Origin3d::ZERO,
                aspect: wgpu::TextureAspect::All,
            },
            wgpu::TexelCopyBufferInfo {
                buffer: &staging,
                layout: wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(row),
                    rows_per_image: Some(self.height),
                },
            },
            wgpu::Extent3d {
                width: self.width,
                height: self.height,
                depth_or_array_layers: 1,
            },
        );
        gpu.queue.submit([enc.finish()]);
        let raw = crate::gpu::map_read(gpu, &staging)?;
        let bgra = matches!(
            self.colour.format(),
            wgpu::TextureFormat::Bgra8Unorm | wgpu::TextureFormat::Bgra8UnormSrgb
        );
        Ok(raw
            .chunks_exact(row as usize)
            .flat_map(|r| r[..(self.width * 4) as usize].to_vec())
            .collect::<Vec<u8>>()
            .chunks_exact(4)
            .flat_map(|p| {
                if bgra {
                    [p[2], p[1], p[0], p[3]]
                } else {
                    [p[0], p[1], p[2], p[3]]
                }
            })
            .collect())
    }
}
