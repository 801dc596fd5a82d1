//! Grace on a slow GPU: the face drawn into a smaller target (its
//! resolution lowered before its detail: see `lianpu_anim::lod`) and
//! brought up to the frame's size with a Catmull-Rom filter, before the
//! crossfade, captions and staff text, which stay at the frame's
//! resolution.

use crate::gpu::Gpu;
use crate::over;
use crate::target::{Target, TargetLayouts};

pub struct Upscale {
    pipeline: wgpu::RenderPipeline,
    layout: wgpu::BindGroupLayout,
    sampler: wgpu::Sampler,
    params: wgpu::Buffer,
    /// The smaller target and its bind group, kept while its size holds.
    source: Option<(Target, wgpu::BindGroup)>,
}

impl Upscale {
    pub fn new(gpu: &Gpu, layouts: &impl AsRef<TargetLayouts>) -> Upscale {
        let device = &gpu.device;
        let fragment = wgpu::ShaderStages::FRAGMENT;
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("upscale"),
            entries: &[
                over::params_entry(),
                wgpu::BindGroupLayoutEntry {
                    binding: 1,
                    visibility: fragment,
                    ty: wgpu::BindingType::Texture {
                        sample_type: wgpu::TextureSampleType::Float { filterable: true },
                        view_dimension: wgpu::TextureViewDimension::D2,
                        multisampled: false,
                    },
                    count: None,
                },
                wgpu::BindGroupLayoutEntry {
                    binding: 2,
                    visibility: fragment,
                    ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Filtering),
                    count: None,
                },
            ],
        });
        let module = device.create_shader_module(wgpu::include_wgsl!("upscale.wgsl"));
        let pipeline = over::blended_pipeline(
            gpu,
            "upscale",
            &layout,
            &module,
            wgpu::PrimitiveTopology::TriangleList,
            layouts.as_ref().colour_format,
            wgpu::ColorWrites::ALL,
        );
        let sampler = device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("upscale"),
            mag_filter: wgpu::FilterMode::Linear,
            min_filter: wgpu::FilterMode::Linear,
            ..Default::default()
        });
        let params = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("upscale"),
            size: 16,
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        Upscale {
            pipeline,
            layout,
            sampler,
            params,
            source: None,
        }
    }

    /// The size of a `width` x `height` frame drawn at `scale` (at least a
    /// pixel each way).
    pub fn scaled_size(width: u32, height: u32, scale: f32) -> (u32, u32) {
        let side = |n: u32| ((n as f32 * scale).round() as u32).clamp(1, n);
        (side(width), side(height))
    }

    /// The target a `width` x `height` frame at `scale` is drawn into: made
    /// again only when its size changes.
    pub fn target(
        &mut self,
        gpu: &Gpu,
        layouts: &impl AsRef<TargetLayouts>,
        (width, height): (u32, u32),
        scale: f32,
    ) -> &Target {
        let (w, h) = Self::scaled_size(width, height, scale);
        let fits = self
            .source
            .as_ref()
            .is_some_and(|(t, _)| (t.width, t.height) == (w, h));
        if !fits {
            // The old target goes first: at 1080p its attachments are tens
            // of megabytes.
            self.source = None;
            let target = Target::new(gpu, layouts, w, h);
            let bind = gpu.device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("upscale"),
                layout: &self.layout,
                entries: &[
                    wgpu::BindGroupEntry {
                        binding: 0,
                        resource: self.params.as_entire_binding(),
                    },
                    wgpu::BindGroupEntry {
                        binding: 1,
                        resource: wgpu::BindingResource::TextureView(&target.colour_view),
                    },
                    wgpu::BindGroupEntry {
                        binding: 2,
                        resource: wgpu::BindingResource::Sampler(&self.sampler),
                    },
                ],
            });
            self.source = Some((target, bind));
        }
        &self.source.as_ref().expect("made above").0
    }

    /// Draws the target last handed out over all of `colour`, a
    /// `width` x `height` frame.
    pub fn draw(&self, gpu: &Gpu, colour: &wgpu::TextureView, (width, height): (u32, u32)) {
        let Some((source, bind)) = &self.source else {
            return;
        };
        let params = [
            width as f32,
            height as f32,
            source.width as f32,
            source.height as f32,
        ];
        gpu.queue
            .write_buffer(&self.params, 0, bytemuck::cast_slice(&params));
        over::draw_over(gpu, "upscale", colour, |pass| {
            pass.set_pipeline(&self.pipeline);
            pass.set_bind_group(0, bind, &[]);
            pass.draw(0..3, 0..1);
        });
    }

    /// Lets the smaller target go (the face is drawn at full size again).
    pub fn release(&mut self) {
        self.source = None;
    }

    /// Bytes of the smaller target's colour on the GPU.
    pub fn gpu_bytes(&self) -> u64 {
        self.source.as_ref().map_or(0, |(t, _)| {
            4 * t.width as u64 * t.height as u64 + t.attachments.gpu_bytes
        }) + self.params.size()
    }
}
