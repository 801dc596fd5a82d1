//! Text and pictures over the frame: captions for visitors, the status
//! screen and error messages for staff. The CPU draws the picture (it
//! changes a few times per clip, not per frame); the GPU blends it.

use bytemuck::{Pod, Zeroable};

use crate::gpu::Gpu;
use crate::over;

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct OverlayUniforms {
    rect: [f32; 4],
    size: [f32; 2],
    _pad: [f32; 2],
}

pub struct Overlay {
    pipeline: wgpu::RenderPipeline,
    layout: wgpu::BindGroupLayout,
    uniforms: wgpu::Buffer,
    picture: Option<(wgpu::Texture, wgpu::BindGroup)>,
}

impl Overlay {
    pub fn new(gpu: &Gpu, colour_format: wgpu::TextureFormat) -> Overlay {
        let layout = over::picture_layout(gpu, "overlay");
        let module = gpu
            .device
            .create_shader_module(wgpu::include_wgsl!("overlay.wgsl"));
        let pipeline = over::blended_pipeline(
            gpu,
            "overlay",
            &layout,
            &module,
            wgpu::PrimitiveTopology::TriangleStrip,
            colour_format,
            wgpu::ColorWrites::ALL,
        );
        let uniforms = gpu.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("overlay"),
            size: std::mem::size_of::<OverlayUniforms>() as u64,
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        Overlay {
            pipeline,
            layout,
            uniforms,
            picture: None,
        }
    }

    /// Shows `rgba` (sRGB, straight alpha; `width` x `height`) with its top
    /// left corner at pixel (`x`, `y`) of a `target` sized frame; `None`
    /// hides the overlay.
    pub fn set(
        &mut self,
        gpu: &Gpu,
        picture: Option<(&[u8], u32, u32)>,
        (x, y): (i32, i32),
        (target_w, target_h): (u32, u32),
    ) {
        let Some((rgba, width, height)) = picture else {
            self.picture = None;
            return;
        };
        self.place(
            gpu,
            rgba,
            (width, height),
            (x, y, width, height),
            (target_w, target_h),
        );
    }

    /// Shows a rectangle of one colour (sRGB, straight alpha): the box
    /// behind text. One texel stretched over (`x`, `y`, `w`, `h`), so a box
    /// redrawn with the staff screen's every frame uploads four bytes.
    pub fn fill(
        &mut self,
        gpu: &Gpu,
        rgba: [u8; 4],
        (x, y, w, h): (i32, i32, u32, u32),
        target: (u32, u32),
    ) {
        self.place(gpu, &rgba, (1, 1), (x, y, w, h), target);
    }

    /// `rgba` (`width` x `height` texels) over the rectangle
    /// (`x`, `y`, `rect_w`, `rect_h`) of a `target` sized frame.
    fn place(
        &mut self,
        gpu: &Gpu,
        rgba: &[u8],
        (width, height): (u32, u32),
        (x, y, rect_w, rect_h): (i32, i32, u32, u32),
        (target_w, target_h): (u32, u32),
    ) {
        let size = wgpu::Extent3d {
            width: width.max(1),
            height: height.max(1),
            depth_or_array_layers: 1,
        };
        // The staff screen changes every frame: keep the texture while its
        // size holds, and only rewrite its texels.
        let reuse = self.picture.as_ref().is_some_and(|(t, _)| t.size() == size);
        if !reuse {
            let texture = gpu.device.create_texture(&wgpu::TextureDescriptor {
                label: Some("overlay"),
                size,
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format: wgpu::TextureFormat::Rgba8UnormSrgb,
                usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
                view_formats: &[],
            });
            let view = texture.create_view(&Default::default());
            let bind = over::picture_bind(gpu, "overlay", &self.layout, &self.uniforms, &view);
            self.picture = Some((texture, bind));
        }
        let texture = &self.picture.as_ref().expect("made above").0;
        gpu.queue.write_texture(
            texture.as_image_copy(),
            rgba,
            wgpu::TexelCopyBufferLayout {
                offset: 0,
                bytes_per_row: Some(4 * width),
                rows_per_image: Some(height),
            },
            size,
        );
        let (tw, th) = (target_w.max(1) as f32, target_h.max(1) as f32);
        let ndc_x = |px: f32| px / tw * 2.0 - 1.0;
        let ndc_y = |px: f32| 1.0 - px / th * 2.0;
        gpu.queue.write_buffer(
            &self.uniforms,
            0,
            bytemuck::bytes_of(&OverlayUniforms {
                // The picture's first row is its top: texel row 0 goes at
                // the rectangle's top edge (uv.y = 0 in the shader).
                rect: [
                    ndc_x(x as f32),
                    ndc_y(y as f32),
                    ndc_x(x as f32 + rect_w as f32),
                    ndc_y(y as f32 + rect_h as f32),
                ],
                size: [width as f32, height as f32],
                _pad: [0.0; 2],
            }),
        );
    }

    /// Bytes of the texture and uniforms the overlay holds on the GPU.
    pub fn gpu_bytes(&self) -> u64 {
        let texture = self.picture.as_ref().map_or(0, |(t, _)| {
            let s = t.size();
            4 * s.width as u64 * s.height as u64
        });
        texture + self.uniforms.size()
    }

    /// Blends the overlay onto `colour` (after the frame's draw).
    pub fn draw(&self, gpu: &Gpu, colour: &wgpu::TextureView) {
        let Some((_, bind)) = &self.picture else {
            return;
        };
        over::draw_over(gpu, "overlay", colour, |pass| {
            pass.set_pipeline(&self.pipeline);
            pass.set_bind_group(0, bind, &[]);
            pass.draw(0..4, 0..1);
        });
    }
}
