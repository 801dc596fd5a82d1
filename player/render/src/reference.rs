//! The mesh reference: the rig's triangles drawn with the splat draw's own
//! camera, lights, uniforms and paint texture. It is the visual oracle of
//! the splats (tests and benchmarks compare against it), as the CPU cut is
//! the GPU cut's; the kiosk never draws it.

use bytemuck::{Pod, Zeroable};
use glam::Vec3;
use lianpu_anim::cut::Camera;
use wgpu::util::DeviceExt;

use crate::face::{DrawParts, PaintTexture};
use crate::gpu::Gpu;
use crate::renderer::{draw_uniforms, Lighting, Renderer, BACKGROUND};
use crate::shape::Shape;
use crate::target::Target;

/// One corner of a triangle (the mesh is drawn unindexed, so that each
/// triangle carries its own paint flag).
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub struct MeshVertex {
    pub position: [f32; 3],
    pub normal: [f32; 3],
    pub uv: [f32; 2],
    /// sRGB colour where the triangle is not painted from the texture;
    /// alpha 255: painted from it.
    pub colour: [u8; 4],
}

pub struct MeshReference {
    pipeline: wgpu::RenderPipeline,
    uniforms: wgpu::Buffer,
    /// A stand-in for the splat draw's buffers the mesh does not read.
    unused: wgpu::Buffer,
    /// The splat draw's bind group, over the uniforms and the stand-in.
    parts: DrawParts,
}

impl MeshReference {
    pub fn new(gpu: &Gpu, renderer: &Renderer) -> MeshReference {
        let device = &gpu.device;
        let layouts = renderer.face_layouts();
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("reference"),
            source: wgpu::ShaderSource::Wgsl(
                [
                    include_str!("splat_common.wgsl"),
                    include_str!("reference.wgsl"),
                ]
                .concat()
                .into(),
            ),
        });
        let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("reference"),
            bind_group_layouts: &[Some(&layouts.draw)],
            ..Default::default()
        });
        let pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("reference"),
            layout: Some(&layout),
            vertex: wgpu::VertexState {
                module: &module,
                entry_point: Some("vs_mesh"),
                compilation_options: Default::default(),
                buffers: &[Some(wgpu::VertexBufferLayout {
                    array_stride: std::mem::size_of::<MeshVertex>() as u64,
                    step_mode: wgpu::VertexStepMode::Vertex,
                    attributes: &wgpu::vertex_attr_array![
                        0 => Float32x3, 1 => Float32x3, 2 => Float32x2, 3 => Unorm8x4
                    ],
                })],
            },
            primitive: wgpu::PrimitiveState::default(),
            depth_stencil: Some(wgpu::DepthStencilState {
                format: crate::formats::DEPTH_FORMAT,
                depth_write_enabled: Some(true),
                depth_compare: Some(wgpu::CompareFunction::Less),
                stencil: Default::default(),
                bias: Default::default(),
            }),
            multisample: Default::default(),
            fragment: Some(wgpu::FragmentState {
                module: &module,
                entry_point: Some("fs_mesh"),
                compilation_options: Default::default(),
                targets: &[Some(renderer.colour_format.into())],
            }),
            multiview_mask: None,
            cache: None,
        });
        let storage = |label, size| {
            device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size,
                usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            })
        };
        let uniforms = storage(
            "reference_uniforms",
            std::mem::size_of::<crate::face::DrawUniforms>() as u64,
        );
        let unused = storage("reference_unused", 64);
        let parts = DrawParts::new(layouts, &uniforms, &unused, &unused);
        MeshReference {
            pipeline,
            uniforms,
            unused,
            parts,
        }
    }

    /// Draws `triangles` (three vertices each) into `target` as the splat
    /// draw would frame and light them, painted from `paint` where a
    /// vertex says so (None: every vertex its colour).
    pub fn render(
        &self,
        gpu: &Gpu,
        triangles: &[MeshVertex],
        paint: Option<&PaintTexture>,
        camera: &Camera,
        light: Lighting,
        target: &Target,
    ) {
        let device = &gpu.device;
        let mut uniforms = draw_uniforms(camera, &light, Shape::Round, &target.attachments, 0.0);
        uniforms.paint = u32::from(paint.is_some());
        gpu.queue
            .write_buffer(&self.uniforms, 0, bytemuck::bytes_of(&uniforms));
        let vertices = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("reference_vertices"),
            contents: bytemuck::cast_slice(triangles),
            usage: wgpu::BufferUsages::VERTEX,
        });
        let view = paint.map_or(self.parts.none(), |p| &p.view);
        let bind = self.parts.bind(device, &self.unused, [view, view]);
        let mut enc = device.create_command_encoder(&Default::default());
        {
            let mut pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("reference"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: &target.colour_view,
                    depth_slice: None,
                    resolve_target: None,
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(wgpu::Color {
                            r: BACKGROUND[0],
                            g: BACKGROUND[1],
                            b: BACKGROUND[2],
                            a: 1.0,
                        }),
                        store: wgpu::StoreOp::Store,
                    },
                })],
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view: &target.attachments.depth_view,
                    depth_ops: Some(wgpu::Operations {
                        load: wgpu::LoadOp::Clear(1.0),
                        store: wgpu::StoreOp::Discard,
                    }),
                    stencil_ops: None,
                }),
                ..Default::default()
            });
            pass.set_pipeline(&self.pipeline);
            pass.set_bind_group(0, &bind, &[]);
            pass.set_vertex_buffer(0, vertices.slice(..));
            pass.draw(0..triangles.len() as u32, 0..1);
        }
        gpu.queue.submit([enc.finish()]);
    }
}

/// Unindexed corners of `triangles` over `positions` and `normals`: the
/// mesh the reference draws. `colour[v]` is vertex v's sRGB colour, and a
/// triangle whose `painted` holds takes the texture instead.
pub fn mesh_vertices(
    triangles: &[[u32; 3]],
    positions: &[Vec3],
    normals: &[Vec3],
    uvs: &[glam::Vec2],
    colours: &[[u8; 3]],
    painted: &[bool],
) -> Vec<MeshVertex> {
    triangles
        .iter()
        .zip(painted)
        .flat_map(|(t, &p)| {
            t.map(|i| {
                let i = i as usize;
                let c = colours[i];
                MeshVertex {
                    position: positions[i].to_array(),
                    normal: normals[i].to_array(),
                    uv: uvs[i].to_array(),
                    colour: [c[0], c[1], c[2], if p { 255 } else { 0 }],
                }
            })
        })
        .collect()
}
