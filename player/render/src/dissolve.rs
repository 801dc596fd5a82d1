//! A crossfade: every finished frame is copied, so at a switch (of
//! character, scheme or clip) the picture last shown, a fade under way
//! included, is kept and laid over the new one with falling opacity: a
//! switch never jumps, and never shows a blank or half-streamed frame. The picture is copied
//! on the GPU (no read-back); its opacity lives in a read-only storage
//! buffer, as every per-frame parameter does (see face.rs).

use crate::gpu::Gpu;

pub struct Dissolve {
    pipeline: wgpu::RenderPipeline,
    layout: wgpu::BindGroupLayout,
    opacity: wgpu::Buffer,
    /// The picture faded from, and the frame shown last.
    kept: Option<(wgpu::Texture, wgpu::BindGroup)>,
    last: Option<(wgpu::Texture, wgpu::BindGroup)>,
}

impl Dissolve {
    pub fn new(gpu: &Gpu, colour_format: wgpu::TextureFormat) -> Dissolve {
        let device = &gpu.device;
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("dissolve"),
            entries: &[
                wgpu::BindGroupLayoutEntry {
                    binding: 0,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Buffer {
                        ty: wgpu::BufferBindingType::Storage { read_only: true },
                        has_dynamic_offset: false,
                        min_binding_size: None,
                    },
                    count: None,
                },
                wgpu::BindGroupLayoutEntry {
                    binding: 1,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Texture {
                        sample_type: wgpu::TextureSampleType::Float { filterable: false },
                        view_dimension: wgpu::TextureViewDimension::D2,
                        multisampled: false,
                    },
                    count: None,
                },
            ],
        });
        let module = device.create_shader_module(wgpu::include_wgsl!("dissolve.wgsl"));
        let pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("dissolve"),
            layout: Some(
                &device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                    label: Some("dissolve"),
                    bind_group_layouts: &[Some(&layout)],
                    ..Default::default()
                }),
            ),
            vertex: wgpu::VertexState {
                module: &module,
                entry_point: Some("vs"),
                compilation_options: Default::default(),
                buffers: &[],
            },
            primitive: Default::default(),
            depth_stencil: None,
            multisample: Default::default(),
            fragment: Some(wgpu::FragmentState {
                module: &module,
                entry_point: Some("fs"),
                compilation_options: Default::default(),
                targets: &[Some(wgpu::ColorTargetState {
                    format: colour_format,
                    blend: Some(wgpu::BlendState::ALPHA_BLENDING),
                    write_mask: wgpu::ColorWrites::COLOR,
                })],
            }),
            multiview_mask: None,
            cache: None,
        });
        let opacity = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("dissolve"),
            size: 16,
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        Dissolve {
            pipeline,
            layout,
            opacity,
            kept: None,
            last: None,
        }
    }

    /// Remembers `picture` (a finished frame; it must allow COPY_SRC) as
    /// the frame shown last.
    pub fn remember(&mut self, gpu: &Gpu, picture: &wgpu::Texture) {
        let size = picture.size();
        let fits = self
            .last
            .as_ref()
            .is_some_and(|(t, _)| t.size() == size && t.format() == picture.format());
        if !fits {
            let texture = gpu.device.create_texture(&wgpu::TextureDescriptor {
                label: Some("dissolve"),
                size,
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format: picture.format(),
                usage: wgpu::TextureUsages::COPY_DST | wgpu::TextureUsages::TEXTURE_BINDING,
                view_formats: &[],
            });
            let view = texture.create_view(&Default::default());
            let bind = gpu.device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("dissolve"),
                layout: &self.layout,
                entries: &[
                    wgpu::BindGroupEntry {
                        binding: 0,
                        resource: self.opacity.as_entire_binding(),
                    },
                    wgpu::BindGroupEntry {
                        binding: 1,
                        resource: wgpu::BindingResource::TextureView(&view),
                    },
                ],
            });
            self.last = Some((texture, bind));
        }
        let (texture, _) = self.last.as_ref().expect("made above");
        let mut enc = gpu.device.create_command_encoder(&Default::default());
        enc.copy_texture_to_texture(picture.as_image_copy(), texture.as_image_copy(), size);
        gpu.queue.submit([enc.finish()]);
    }

    /// Starts a fade from the frame shown last; false when there is none.
    pub fn begin(&mut self) -> bool {
        if self.last.is_none() {
            return false;
        }
        std::mem::swap(&mut self.kept, &mut self.last);
        true
    }

    /// Lays the kept picture over `colour` at `opacity` (0 to 1).
    pub fn draw(&self, gpu: &Gpu, colour: &wgpu::TextureView, opacity: f32) {
        let Some((_, bind)) = &self.kept else {
            return;
        };
        gpu.queue.write_buffer(
            &self.opacity,
            0,
            bytemuck::cast_slice(&[opacity.clamp(0.0, 1.0), 0.0, 0.0, 0.0]),
        );
        let mut enc = gpu.device.create_command_encoder(&Default::default());
        {
            let mut pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("dissolve"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: colour,
                    depth_slice: None,
                    resolve_target: None,
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Load,
                        store: wgpu::StoreOp::Store,
                    },
                })],
                ..Default::default()
            });
            pass.set_pipeline(&self.pipeline);
            pass.set_bind_group(0, bind, &[]);
            pass.draw(0..3, 0..1);
        }
        gpu.queue.submit([enc.finish()]);
    }

    /// Bytes of the kept picture and the opacity on the GPU.
    pub fn gpu_bytes(&self) -> u64 {
        let bytes = |slot: &Option<(wgpu::Texture, wgpu::BindGroup)>| {
            slot.as_ref().map_or(0, |(t, _)| {
                let s = t.size();
                4 * s.width as u64 * s.height as u64
            })
        };
        bytes(&self.kept) + bytes(&self.last) + self.opacity.size()
    }
}
