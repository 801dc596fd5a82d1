//! The splat renderer. Per frame the CPU computes the feature level (region
//! frames, stretch, the few thousand upper spheres, `lianpu_anim`); one
//! compute pass over every node deforms, culls and selects the level-of-
//! detail cut, appending survivors; one indirect draw renders them. Nothing
//! is read back inside a frame. The same code draws into a window or, as
//! here, into an offscreen texture.

use bytemuck::{Pod, Zeroable};
use glam::{Mat4, Vec3};
use lianpu_anim::cut::Camera;
use lianpu_anim::frame::Frame;
use lianpu_anim::pose::Deformed;
use lianpu_format::colours::ColourColumn;
use lianpu_format::tree::SplatTree;
use wgpu::util::DeviceExt;

#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    #[error("no GPU adapter (on Debian, apt-get install mesa-vulkan-drivers libvulkan1 gives a software one): {0}")]
    NoAdapter(String),
    #[error("the GPU refused a device: {0}")]
    Device(String),
    #[error("reading back from the GPU failed: {0}")]
    Readback(String),
}

pub struct Gpu {
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
    pub adapter_info: wgpu::AdapterInfo,
}

impl Gpu {
    pub fn new() -> Result<Gpu, RenderError> {
        let instance =
            wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
        let adapter =
            pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions::default()))
                .map_err(|e| RenderError::NoAdapter(e.to_string()))?;
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("lianpu"),
            required_limits: adapter.limits(),
            ..Default::default()
        }))
        .map_err(|e| RenderError::Device(e.to_string()))?;
        Ok(Gpu {
            device,
            queue,
            adapter_info: adapter.get_info(),
        })
    }
}

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct CutUniforms {
    view_proj: [[f32; 4]; 4],
    view: [[f32; 4]; 4],
    planes: [[f32; 4]; 6],
    focal_px: f32,
    threshold_px: f32,
    d_scale: f32,
    radius_min: f32,
    node_count: u32,
    splat_capacity: u32,
    _pad: [u32; 2],
}

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct DrawUniforms {
    view_proj: [[f32; 4]; 4],
    right: [f32; 4],
    up: [f32; 4],
    light: [f32; 4],
}

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
pub struct RegionGpu {
    a: [f32; 4],
    b: [f32; 4],
    c: [f32; 4],
    n: [f32; 4],
}

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
pub struct UpperGpu {
    sphere: [f32; 4],
    normal: [f32; 4],
}

const SPLAT_BYTES: u64 = 48;
const DRAW_ARGS: [u32; 4] = [6, 0, 0, 0];

/// One character's tree and one colour scheme on the GPU.
pub struct Face {
    node_count: u32,
    d_scale: f32,
    radius_min: f32,
    splat_capacity: u32,
    upper_normals: Vec<[f32; 3]>,
    upper_tree: lianpu_anim::pose::UpperTree,
    cut_uniforms: wgpu::Buffer,
    draw_uniforms: wgpu::Buffer,
    regions: wgpu::Buffer,
    upper: wgpu::Buffer,
    splats: wgpu::Buffer,
    draw_args: wgpu::Buffer,
    cut_pipeline: wgpu::ComputePipeline,
    cut_bind: wgpu::BindGroup,
    draw_pipeline: wgpu::RenderPipeline,
    draw_bind: wgpu::BindGroup,
}

pub const COLOUR_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8UnormSrgb;
const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;

fn storage(device: &wgpu::Device, label: &str, bytes: &[u8]) -> wgpu::Buffer {
    device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some(label),
        contents: bytes,
        usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
    })
}

fn entry(
    binding: u32,
    visibility: wgpu::ShaderStages,
    ty: wgpu::BufferBindingType,
) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility,
        ty: wgpu::BindingType::Buffer {
            ty,
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        count: None,
    }
}

impl Face {
    pub fn new(gpu: &Gpu, tree: &SplatTree, colours: &ColourColumn) -> Face {
        let device = &gpu.device;
        let n = tree.node_count();
        let first = tree.first_children();
        let mut parents = vec![0u32; n];
        for i in 0..n {
            for k in 0..tree.node(i).children as u32 {
                parents[(first[i] + k) as usize] = i as u32;
            }
        }
        let upper_normals: Vec<[f32; 3]> = (0..tree.header.upper_count)
            .map(|i| tree.upper(i).map(|u| u.normal).unwrap_or([0.0, 0.0, 1.0]))
            .collect();
        // Per-sample buffers must fit one storage binding (128 MiB on lavapipe, less elsewhere).
        let max_binding = device.limits().max_storage_buffer_binding_size;
        let splat_capacity = (n as u64).min(max_binding / SPLAT_BYTES) as u32;
        let nodes = storage(device, "cut_nodes", tree.node_bytes());
        let parents = storage(device, "cut_parents", bytemuck::cast_slice(&parents));
        let colour_words: Vec<u32> = colours
            .bytes()
            .chunks_exact(4)
            .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect();
        let colours = storage(device, "cut_colours", bytemuck::cast_slice(&colour_words));
        let regions = storage(
            device,
            "cut_regions",
            &vec![
                0u8;
                (tree.header.region_count.max(1) as usize) * std::mem::size_of::<RegionGpu>()
            ],
        );
        let upper = storage(
            device,
            "cut_upper",
            &vec![0u8; (tree.header.upper_count as usize) * std::mem::size_of::<UpperGpu>()],
        );
        let splats = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("cut_splats"),
            size: splat_capacity as u64 * SPLAT_BYTES,
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
            mapped_at_creation: false,
        });
        let draw_args = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("cut_draw"),
            contents: bytemuck::cast_slice(&DRAW_ARGS),
            usage: wgpu::BufferUsages::STORAGE
                | wgpu::BufferUsages::INDIRECT
                | wgpu::BufferUsages::COPY_DST
                | wgpu::BufferUsages::COPY_SRC,
        });
        let uniform = |label: &str, size: usize| {
            device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: size as u64,
                usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            })
        };
        let cut_uniforms = uniform("cut_uniforms", std::mem::size_of::<CutUniforms>());
        let draw_uniforms = uniform("draw_uniforms", std::mem::size_of::<DrawUniforms>());

        use wgpu::BufferBindingType::{Storage, Uniform};
        let c = wgpu::ShaderStages::COMPUTE;
        let cut_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("cut"),
            entries: &[
                entry(0, c, Uniform),
                entry(1, c, Storage { read_only: true }),
                entry(2, c, Storage { read_only: true }),
                entry(3, c, Storage { read_only: true }),
                entry(4, c, Storage { read_only: true }),
                entry(5, c, Storage { read_only: true }),
                entry(6, c, Storage { read_only: false }),
                entry(7, c, Storage { read_only: false }),
            ],
        });
        let cut_bind = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("cut"),
            layout: &cut_layout,
            entries: &[
                &cut_uniforms,
                &nodes,
                &parents,
                &regions,
                &upper,
                &colours,
                &splats,
                &draw_args,
            ]
            .iter()
            .enumerate()
            .map(|(i, b)| wgpu::BindGroupEntry {
                binding: i as u32,
                resource: b.as_entire_binding(),
            })
            .collect::<Vec<_>>(),
        });
        let cut_module = device.create_shader_module(wgpu::include_wgsl!("cut.wgsl"));
        let cut_pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some("cut"),
            layout: Some(
                &device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                    label: Some("cut"),
                    bind_group_layouts: &[Some(&cut_layout)],
                    ..Default::default()
                }),
            ),
            module: &cut_module,
            entry_point: Some("cut"),
            compilation_options: Default::default(),
            cache: None,
        });

        let v = wgpu::ShaderStages::VERTEX;
        let draw_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("draw"),
            entries: &[
                entry(0, v, Uniform),
                entry(1, v, Storage { read_only: true }),
            ],
        });
        let draw_bind = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("draw"),
            layout: &draw_layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: draw_uniforms.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: splats.as_entire_binding(),
                },
            ],
        });
        let draw_module = device.create_shader_module(wgpu::include_wgsl!("splat.wgsl"));
        let draw_pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("draw"),
            layout: Some(
                &device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                    label: Some("draw"),
                    bind_group_layouts: &[Some(&draw_layout)],
                    ..Default::default()
                }),
            ),
            vertex: wgpu::VertexState {
                module: &draw_module,
                entry_point: Some("vs"),
                compilation_options: Default::default(),
                buffers: &[],
            },
            primitive: wgpu::PrimitiveState::default(),
            depth_stencil: Some(wgpu::DepthStencilState {
                format: DEPTH_FORMAT,
                depth_write_enabled: Some(true),
                depth_compare: Some(wgpu::CompareFunction::Less),
                stencil: Default::default(),
                bias: Default::default(),
            }),
            multisample: Default::default(),
            fragment: Some(wgpu::FragmentState {
                module: &draw_module,
                entry_point: Some("fs"),
                compilation_options: Default::default(),
                targets: &[Some(COLOUR_FORMAT.into())],
            }),
            multiview_mask: None,
            cache: None,
        });
        Face {
            node_count: n as u32,
            d_scale: tree.header.d_scale,
            radius_min: tree.header.radius_min,
            splat_capacity,
            upper_normals,
            upper_tree: lianpu_anim::pose::UpperTree::new(tree),
            cut_uniforms,
            draw_uniforms,
            regions,
            upper,
            splats,
            draw_args,
            cut_pipeline,
            cut_bind,
            draw_pipeline,
            draw_bind,
        }
    }

    /// Uploads this frame's feature level: region frames with stretch and
    /// residual reach, and the upper spheres.
    pub fn set_pose(&self, gpu: &Gpu, def: &Deformed, neutral: &[Frame]) {
        let regions: Vec<RegionGpu> = def
            .frames
            .iter()
            .enumerate()
            .map(|(r, f)| RegionGpu {
                a: f.a.extend(def.stretch[r]).to_array(),
                b: f.b.extend(def.residual_reach[r]).to_array(),
                c: f.c.extend(0.0).to_array(),
                n: f.n.extend(0.0).to_array(),
            })
            .collect();
        let upper: Vec<UpperGpu> = lianpu_anim::pose::upper_spheres(&self.upper_tree, def, neutral)
            .iter()
            .zip(&self.upper_normals)
            .map(|(&(c, r), n)| UpperGpu {
                sphere: c.extend(r).to_array(),
                normal: [n[0], n[1], n[2], 0.0],
            })
            .collect();
        gpu.queue
            .write_buffer(&self.regions, 0, bytemuck::cast_slice(&regions));
        gpu.queue
            .write_buffer(&self.upper, 0, bytemuck::cast_slice(&upper));
    }

    /// Encodes one frame: the cut, then the draw, into `target`.
    pub fn render(&self, gpu: &Gpu, camera: &Camera, threshold_px: f32, target: &Target) {
        let planes = camera.planes().map(|p| p.to_array());
        gpu.queue.write_buffer(
            &self.cut_uniforms,
            0,
            bytemuck::bytes_of(&CutUniforms {
                view_proj: camera.view_proj.to_cols_array_2d(),
                view: camera.view.to_cols_array_2d(),
                planes,
                focal_px: camera.focal_px,
                threshold_px,
                d_scale: self.d_scale,
                radius_min: self.radius_min,
                node_count: self.node_count,
                splat_capacity: self.splat_capacity,
                _pad: [0; 2],
            }),
        );
        let inv: Mat4 = camera.view.inverse();
        let right = inv.transform_vector3(Vec3::X).normalize();
        let up = inv.transform_vector3(Vec3::Y).normalize();
        let light = inv.transform_vector3(Vec3::new(-0.3, 0.4, 1.0)).normalize();
        gpu.queue.write_buffer(
            &self.draw_uniforms,
            0,
            bytemuck::bytes_of(&DrawUniforms {
                view_proj: camera.view_proj.to_cols_array_2d(),
                right: right.extend(0.0).to_array(),
                up: up.extend(0.0).to_array(),
                light: light.extend(0.0).to_array(),
            }),
        );
        gpu.queue
            .write_buffer(&self.draw_args, 0, bytemuck::cast_slice(&DRAW_ARGS));
        let mut enc = gpu
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("frame"),
            });
        {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some("cut"),
                timestamp_writes: None,
            });
            pass.set_pipeline(&self.cut_pipeline);
            pass.set_bind_group(0, &self.cut_bind, &[]);
            let groups = self.node_count.div_ceil(64);
            pass.dispatch_workgroups(groups.min(65535), groups.div_ceil(65535), 1);
        }
        {
            let mut pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("draw"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: &target.colour_view,
                    depth_slice: None,
                    resolve_target: None,
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(wgpu::Color {
                            r: 0.01,
                            g: 0.01,
                            b: 0.012,
                            a: 1.0,
                        }),
                        store: wgpu::StoreOp::Store,
                    },
                })],
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view: &target.depth_view,
                    depth_ops: Some(wgpu::Operations {
                        load: wgpu::LoadOp::Clear(1.0),
                        store: wgpu::StoreOp::Discard,
                    }),
                    stencil_ops: None,
                }),
                ..Default::default()
            });
            pass.set_pipeline(&self.draw_pipeline);
            pass.set_bind_group(0, &self.draw_bind, &[]);
            pass.draw_indirect(&self.draw_args, 0);
        }
        gpu.queue.submit([enc.finish()]);
    }

    /// The nodes the last frame drew (for tests and tools: a read-back).
    pub fn read_cut(&self, gpu: &Gpu) -> Result<Vec<u32>, RenderError> {
        let args = read_buffer(gpu, &self.draw_args, 16)?;
        let count =
            u32::from_le_bytes(args[4..8].try_into().expect("4 bytes")).min(self.splat_capacity);
        if count == 0 {
            return Ok(Vec::new());
        }
        let splats = read_buffer(gpu, &self.splats, count as u64 * SPLAT_BYTES)?;
        Ok(splats
            .chunks_exact(SPLAT_BYTES as usize)
            .map(|s| u32::from_le_bytes(s[32..36].try_into().expect("4 bytes")))
            .collect())
    }
}

fn read_buffer(gpu: &Gpu, src: &wgpu::Buffer, size: u64) -> Result<Vec<u8>, RenderError> {
    let staging = gpu.device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("readback"),
        size,
        usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    let mut enc = gpu.device.create_command_encoder(&Default::default());
    enc.copy_buffer_to_buffer(src, 0, &staging, 0, size);
    gpu.queue.submit([enc.finish()]);
    map_read(gpu, &staging)
}

fn map_read(gpu: &Gpu, buf: &wgpu::Buffer) -> Result<Vec<u8>, RenderError> {
    let slice = buf.slice(..);
    let (tx, rx) = std::sync::mpsc::channel();
    slice.map_async(wgpu::MapMode::Read, move |r| {
        let _ = tx.send(r);
    });
    gpu.device
        .poll(wgpu::PollType::wait_indefinitely())
        .map_err(|e| RenderError::Readback(e.to_string()))?;
    rx.recv()
        .map_err(|e| RenderError::Readback(e.to_string()))?
        .map_err(|e| RenderError::Readback(e.to_string()))?;
    let out = slice
        .get_mapped_range()
        .map_err(|e| RenderError::Readback(e.to_string()))?
        .to_vec();
    buf.unmap();
    Ok(out)
}

/// An offscreen colour and depth target.
pub struct Target {
    pub width: u32,
    pub height: u32,
    colour: wgpu::Texture,
    colour_view: wgpu::TextureView,
    depth_view: wgpu::TextureView,
}

impl Target {
    pub fn new(gpu: &Gpu, width: u32, height: u32) -> Target {
        let texture = |format, usage| {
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
        };
        let colour = texture(
            COLOUR_FORMAT,
            wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
        );
        let depth = texture(DEPTH_FORMAT, wgpu::TextureUsages::RENDER_ATTACHMENT);
        Target {
            width,
            height,
            colour_view: colour.create_view(&Default::default()),
            depth_view: depth.create_view(&Default::default()),
            colour,
        }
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
        let raw = map_read(gpu, &staging)?;
        Ok(raw
            .chunks_exact(row as usize)
            .flat_map(|r| r[..(self.width * 4) as usize].to_vec())
            .collect())
    }
}
