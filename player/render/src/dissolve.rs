//! A crossfade: every finished frame is copied, so at a switch (of
//! character, scheme or clip) the picture last shown, a fade under way
//! included, is kept and laid over the new one with falling opacity: a
//! switch never jumps, and never shows a blank or half-streamed frame.
//! Pictures are copied on the GPU (no read-back).

use crate::gpu::Gpu;
use crate::over;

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
        let layout = over::picture_layout(gpu, "dissolve");
        let module = gpu
            .device
            .create_shader_module(wgpu::include_wgsl!("dissolve.wgsl"));
        let pipeline = over::blended_pipeline(
            gpu,
            "dissolve",
            &layout,
            &module,
            wgpu::PrimitiveTopology::TriangleList,
            colour_format,
            wgpu::ColorWrites::COLOR,
        );
        let opacity = gpu.device.create_buffer(&wgpu::BufferDescriptor {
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
            let bind = over::picture_bind(gpu, "dissolve", &self.layout, &self.opacity, &view);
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
        over::draw_over(gpu, "dissolve", colour, |pass| {
            pass.set_pipeline(&self.pipeline);
            pass.set_bind_group(0, bind, &[]);
            pass.draw(0..3, 0..1);
        });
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
