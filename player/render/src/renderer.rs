//! The pipelines (one compute cut, a draw per splat shape, the Gaussian's
//! three passes) for one colour format, and the encoding of a frame.

use glam::{Mat4, Vec3};
use lianpu_anim::cut::Camera;

use crate::face::{CutFlags, CutView, DrawUniforms, Face, FaceLayouts};
use crate::formats::{ACCUM_FORMAT, DEPTH_FORMAT};
use crate::gpu::Gpu;
use crate::shape::Shape;
use crate::target::{Attachments, TargetLayouts};
use crate::timing::PassTimer;

/// Which splats a frame draws.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Cut {
    /// The GPU's own cut: frustum culling and level of detail, splats
    /// smaller than this many pixels across.
    Lod(f32),
    /// The same cut, with the splats at most `small_px` pixels across
    /// drawn by the compute rasteriser and the rest by the raster draw
    /// (a Gaussian's small splats join the same normalised blend).
    Hybrid { threshold_px: f32, small_px: f32 },
    /// Every leaf, no culling (the benchmark's draw-everything path).
    Everything,
    /// What `Face::upload_splats` put there (the CPU reference path).
    Uploaded,
}

/// What one frame shows of a face.
#[derive(Clone, Copy, Debug)]
pub struct View<'a> {
    pub camera: &'a Camera,
    pub cut: Cut,
    /// No sample is drawn wider than this many times its region's
    /// spacing (FORMAT.md, "Reach"; a face whose plan has no spacings is
    /// never narrowed): a wider one is drawn at that width and counted
    /// (`Face::recent_counts`). `f32::INFINITY`: each as large as it is.
    pub leaf_reach: f32,
    pub shape: Shape,
    pub light: Lighting,
}

/// Light on the face, fixed to the viewer (a portrait's lights stay where
/// they are while the head turns): directions in view space, x right, y up,
/// z towards the viewer; each splat is shaded by its normal.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lighting {
    /// Towards the key light.
    pub key_direction: Vec3,
    pub key: f32,
    /// The fill comes from the key's other side, level with the eye.
    pub fill: f32,
    pub ambient: f32,
}

impl Lighting {
    /// The paint as it is, with no shading.
    pub const UNLIT: Lighting = Lighting {
        key_direction: Vec3::Z,
        key: 0.0,
        fill: 0.0,
        ambient: 1.0,
    };

    pub fn fill_direction(&self) -> Vec3 {
        let k = self.key_direction;
        Vec3::new(-k.x, 0.0, k.z.abs().max(0.3)).normalize()
    }
}

impl Default for Lighting {
    /// High on the viewer's left, a softer fill from the right, and ambient
    /// enough that a face turned from the key stays readable; a surface
    /// facing the viewer comes out at about its painted colour.
    fn default() -> Lighting {
        Lighting {
            key_direction: Vec3::new(-0.5, 0.55, 0.67).normalize(),
            key: 0.7,
            fill: 0.3,
            ambient: 0.3,
        }
    }
}

/// Linear-light background (a very dark blue-grey, as the exhibit's walls).
pub const BACKGROUND: [f64; 3] = [0.01, 0.01, 0.012];

/// The WGSL of each shader module made of parts, as its pipelines are
/// made from it (and the layout tests read it).
pub(crate) mod modules {
    const COMMON: &str = include_str!("splat_common.wgsl");
    const RASTER_COMMON: &str = include_str!("raster_common.wgsl");
    pub const SPLAT: [&str; 2] = [COMMON, include_str!("splat.wgsl")];
    pub const RASTER: [&str; 3] = [COMMON, RASTER_COMMON, include_str!("raster.wgsl")];
    pub const RASTER64: [&str; 3] = [COMMON, RASTER_COMMON, include_str!("raster64.wgsl")];
    pub const RASTER_GAUSS: [&str; 3] = [COMMON, RASTER_COMMON, include_str!("raster_gauss.wgsl")];
}

/// How the compute rasteriser keeps each pixel's nearest small splat
/// (raster_common.wgsl).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SmallRaster {
    /// One pass: a 64-bit atomic max of depth over colour, where the
    /// device has it (`Gpu::has_atomics_64`).
    Packed64,
    /// Two passes: a 32-bit atomic max of depth, then the colour where
    /// each splat's depth won. Every device has it.
    DepthThenColour,
}

/// The compute rasteriser's pipelines, one way or the other.
enum SmallPasses {
    Packed64 {
        raster: wgpu::ComputePipeline,
    },
    DepthThenColour {
        depth: wgpu::ComputePipeline,
        colour: wgpu::ComputePipeline,
    },
}

pub struct Renderer {
    pub colour_format: wgpu::TextureFormat,
    /// Every face's quads, one chunk's worth (`Face::draw_splats`).
    quad_indices: wgpu::Buffer,
    /// What every face's bind groups are made for.
    face_layouts: FaceLayouts,
    /// What every target's bind groups are made for.
    target_layouts: TargetLayouts,
    small: SmallPasses,
    resolve: wgpu::RenderPipeline,
    /// The Gaussian's small splats (raster_gauss.wgsl) and the passes that
    /// join them to the raster draw's.
    gauss_small_depth: wgpu::ComputePipeline,
    gauss_small_accum: wgpu::ComputePipeline,
    gauss_resolve_depth: wgpu::RenderPipeline,
    normalise_hybrid: wgpu::RenderPipeline,
    visit: wgpu::ComputePipeline,
    advance: wgpu::ComputePipeline,
    opaque: wgpu::RenderPipeline,
    sphere: wgpu::RenderPipeline,
    gauss_depth: wgpu::RenderPipeline,
    gauss_accum: wgpu::RenderPipeline,
    normalise: wgpu::RenderPipeline,
}

/// The draw's parameters for a frame of `camera` and `light` (the splat
/// draw's and the mesh reference's alike); the face fills in its own.
pub(crate) fn draw_uniforms(
    camera: &Camera,
    light: &Lighting,
    shape: Shape,
    attachments: &Attachments,
    small_px: f32,
) -> DrawUniforms {
    let inv: Mat4 = camera.view.inverse();
    let right = inv.transform_vector3(Vec3::X).normalize();
    let up = inv.transform_vector3(Vec3::Y).normalize();
    let toward = inv.transform_vector3(Vec3::Z).normalize();
    let key = inv.transform_vector3(light.key_direction).normalize();
    let fill = inv.transform_vector3(light.fill_direction()).normalize();
    let bg = BACKGROUND.map(|c| c as f32);
    DrawUniforms {
        view_proj: camera.view_proj.to_cols_array_2d(),
        right: right.extend(0.0).to_array(),
        up: up.extend(0.0).to_array(),
        toward: toward.extend(0.0).to_array(),
        key: key.extend(light.key).to_array(),
        fill: fill.extend(light.fill).to_array(),
        background: [bg[0], bg[1], bg[2], 1.0],
        shape: shape.code(),
        splat_capacity: 0,
        ambient: light.ambient,
        paint: 0,
        viewport: [
            attachments.width as f32,
            attachments.height as f32,
            camera.focal_px,
            small_px,
        ],
    }
}

fn depth(write: bool, compare: wgpu::CompareFunction) -> Option<wgpu::DepthStencilState> {
    Some(wgpu::DepthStencilState {
        format: DEPTH_FORMAT,
        depth_write_enabled: Some(write),
        depth_compare: Some(compare),
        stencil: Default::default(),
        bias: Default::default(),
    })
}

impl Renderer {
    /// The pipelines for `colour_format`, with the compute rasteriser's
    /// one-pass way where the device has it.
    pub fn new(gpu: &Gpu, colour_format: wgpu::TextureFormat) -> Renderer {
        Renderer::with_small_raster(gpu, colour_format, SmallRaster::Packed64)
    }

    /// As `new`, with the compute rasteriser's way chosen (`Packed64`
    /// falls back to `DepthThenColour` where the device lacks it; see
    /// `small_raster`).
    pub fn with_small_raster(
        gpu: &Gpu,
        colour_format: wgpu::TextureFormat,
        wanted: SmallRaster,
    ) -> Renderer {
        let device = &gpu.device;
        let face_layouts = FaceLayouts::new(device);
        let (cut_layout, draw_layout) = (&face_layouts.cut, &face_layouts.draw);
        let targets = TargetLayouts::new(device, colour_format);
        let (raster_layout, resolve_layout) = (&targets.raster, &targets.resolve);
        let (accum_layout, front_layout) = (&targets.accum, &targets.front);
        let layout = |groups: &[Option<&wgpu::BindGroupLayout>]| {
            device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                label: None,
                bind_group_layouts: groups,
                ..Default::default()
            })
        };
        // A compute pass of `module` at `entry`, binding `groups`.
        let compute = |module: &wgpu::ShaderModule,
                       entry: &str,
                       groups: &[Option<&wgpu::BindGroupLayout>]| {
            device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some(entry),
                layout: Some(&layout(groups)),
                module,
                entry_point: Some(entry),
                compilation_options: Default::default(),
                cache: None,
            })
        };
        let cut_module = device.create_shader_module(wgpu::include_wgsl!("cut.wgsl"));
        let visit = compute(
            &cut_module,
            "visit",
            &[Some(cut_layout), Some(&face_layouts.frontier)],
        );
        let advance = compute(
            &cut_module,
            "advance",
            &[Some(cut_layout), Some(&face_layouts.advance)],
        );
        let with_common = |label, parts: &[&str]| {
            device.create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some(label),
                source: wgpu::ShaderSource::Wgsl(parts.concat().into()),
            })
        };
        let module = with_common("splat", &modules::SPLAT);
        let raster_module = with_common("raster", &modules::RASTER);
        let raster_groups = [Some(draw_layout), Some(raster_layout)];
        let small = if wanted == SmallRaster::Packed64 && gpu.has_atomics_64() {
            let module = with_common("raster64", &modules::RASTER64);
            SmallPasses::Packed64 {
                raster: compute(&module, "raster_packed_pass", &raster_groups),
            }
        } else {
            SmallPasses::DepthThenColour {
                depth: compute(&raster_module, "raster_depth_pass", &raster_groups),
                colour: compute(&raster_module, "raster_colour_pass", &raster_groups),
            }
        };
        let gauss_module = with_common("raster_gauss", &modules::RASTER_GAUSS);
        let gauss_small_depth = compute(&gauss_module, "gauss_small_depth", &raster_groups);
        let gauss_small_accum = compute(
            &gauss_module,
            "gauss_small_accum",
            &[Some(draw_layout), Some(raster_layout), Some(front_layout)],
        );
        // A fullscreen pass of raster.wgsl's `entry` that reads the compute
        // rasteriser's buffers and writes depth (and `targets`).
        let fullscreen = |label: &str,
                          entry: &str,
                          compare: wgpu::CompareFunction,
                          targets: &[Option<wgpu::ColorTargetState>]| {
            device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some(label),
                layout: Some(&layout(&[Some(draw_layout), None, Some(resolve_layout)])),
                vertex: wgpu::VertexState {
                    module: &raster_module,
                    entry_point: Some("vs_full"),
                    compilation_options: Default::default(),
                    buffers: &[],
                },
                primitive: wgpu::PrimitiveState::default(),
                depth_stencil: depth(true, compare),
                multisample: Default::default(),
                fragment: Some(wgpu::FragmentState {
                    module: &raster_module,
                    entry_point: Some(entry),
                    compilation_options: Default::default(),
                    targets,
                }),
                multiview_mask: None,
                cache: None,
            })
        };
        let gauss_resolve_depth = fullscreen(
            "gauss_resolve_depth",
            "fs_resolve_gauss_depth",
            wgpu::CompareFunction::Less,
            &[],
        );
        let resolve_entry = match small {
            SmallPasses::Packed64 { .. } => "fs_resolve_packed",
            SmallPasses::DepthThenColour { .. } => "fs_resolve",
        };
        let resolve = fullscreen(
            "resolve",
            resolve_entry,
            wgpu::CompareFunction::Always,
            &[Some(colour_format.into())],
        );
        let splat_layout = layout(&[Some(draw_layout)]);
        let pipeline = |label: &str,
                        vs: &str,
                        fs: &str,
                        target: Option<wgpu::ColorTargetState>,
                        depth_stencil: Option<wgpu::DepthStencilState>,
                        layout: &wgpu::PipelineLayout| {
            device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some(label),
                layout: Some(layout),
                vertex: wgpu::VertexState {
                    module: &module,
                    entry_point: Some(vs),
                    compilation_options: Default::default(),
                    buffers: &[],
                },
                primitive: wgpu::PrimitiveState {
                    topology: wgpu::PrimitiveTopology::TriangleList,
                    ..Default::default()
                },
                depth_stencil,
                multisample: Default::default(),
                fragment: Some(wgpu::FragmentState {
                    module: &module,
                    entry_point: Some(fs),
                    compilation_options: Default::default(),
                    targets: &[target],
                }),
                multiview_mask: None,
                cache: None,
            })
        };
        use wgpu::CompareFunction::{Less, LessEqual};
        let opaque = pipeline(
            "opaque",
            "vs",
            "fs",
            Some(colour_format.into()),
            depth(true, Less),
            &splat_layout,
        );
        let sphere = pipeline(
            "sphere",
            "vs",
            "fs_sphere",
            Some(colour_format.into()),
            depth(true, Less),
            &splat_layout,
        );
        let gauss_depth = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("gauss_depth"),
            layout: Some(&splat_layout),
            vertex: wgpu::VertexState {
                module: &module,
                entry_point: Some("vs_gauss_depth"),
                compilation_options: Default::default(),
                buffers: &[],
            },
            primitive: wgpu::PrimitiveState::default(),
            depth_stencil: depth(true, Less),
            multisample: Default::default(),
            fragment: Some(wgpu::FragmentState {
                module: &module,
                entry_point: Some("fs_gauss_depth"),
                compilation_options: Default::default(),
                targets: &[],
            }),
            multiview_mask: None,
            cache: None,
        });
        let additive = wgpu::BlendComponent {
            src_factor: wgpu::BlendFactor::One,
            dst_factor: wgpu::BlendFactor::One,
            operation: wgpu::BlendOperation::Add,
        };
        let gauss_accum = pipeline(
            "gauss_accum",
            "vs_gauss",
            "fs_gauss",
            Some(wgpu::ColorTargetState {
                format: ACCUM_FORMAT,
                blend: Some(wgpu::BlendState {
                    color: additive,
                    alpha: additive,
                }),
                write_mask: wgpu::ColorWrites::ALL,
            }),
            depth(false, LessEqual),
            &splat_layout,
        );
        let normalise = pipeline(
            "normalise",
            "vs_full",
            "fs_normalise",
            Some(colour_format.into()),
            None,
            &layout(&[Some(draw_layout), Some(accum_layout)]),
        );
        let normalise_hybrid = pipeline(
            "normalise_hybrid",
            "vs_full",
            "fs_normalise_hybrid",
            Some(colour_format.into()),
            None,
            &layout(&[Some(draw_layout), Some(accum_layout), Some(resolve_layout)]),
        );
        let quad_indices = {
            use wgpu::util::DeviceExt;
            device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("quad_indices"),
                contents: bytemuck::cast_slice(&crate::face::records::quad_indices()),
                usage: wgpu::BufferUsages::INDEX,
            })
        };
        Renderer {
            colour_format,
            quad_indices,
            face_layouts,
            target_layouts: targets,
            small,
            resolve,
            gauss_small_depth,
            gauss_small_accum,
            gauss_resolve_depth,
            normalise_hybrid,
            visit,
            advance,
            opaque,
            sphere,
            gauss_depth,
            gauss_accum,
            normalise,
        }
    }

    /// The compute rasteriser's way on this device.
    pub fn small_raster(&self) -> SmallRaster {
        match self.small {
            SmallPasses::Packed64 { .. } => SmallRaster::Packed64,
            SmallPasses::DepthThenColour { .. } => SmallRaster::DepthThenColour,
        }
    }

    /// Fills `colour` with black (the exhibit closed).
    pub fn clear(&self, gpu: &Gpu, colour: &wgpu::TextureView) {
        let mut enc = gpu.device.create_command_encoder(&Default::default());
        enc.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("closed"),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view: colour,
                depth_slice: None,
                resolve_target: None,
                ops: wgpu::Operations {
                    load: wgpu::LoadOp::Clear(wgpu::Color::BLACK),
                    store: wgpu::StoreOp::Store,
                },
            })],
            ..Default::default()
        });
        gpu.queue.submit([enc.finish()]);
    }

    /// Encodes and submits one frame of `face` into `colour`: the cut
    /// (unless `cut` is `Uploaded`), then the draw of `shape`. Nothing is
    /// read back.
    pub fn render(
        &self,
        gpu: &Gpu,
        face: &Face,
        view: &View,
        colour: &wgpu::TextureView,
        attachments: &Attachments,
    ) {
        self.render_timed(gpu, face, view, colour, attachments, None);
    }

    /// `render`, each pass timed by `timer` where one is given (read it
    /// with `PassTimer::read` after the frame).
    pub fn render_timed(
        &self,
        gpu: &Gpu,
        face: &Face,
        view: &View,
        colour: &wgpu::TextureView,
        attachments: &Attachments,
        timer: Option<&PassTimer>,
    ) {
        let compute_times = |pass| timer.and_then(|t| t.compute(pass));
        let render_times = |pass| timer.and_then(|t| t.render(pass));
        let View {
            camera,
            cut,
            leaf_reach,
            shape,
            light,
        } = *view;
        let (threshold_px, flags, small_px) = match cut {
            Cut::Lod(t) => (t, 0, 0.0),
            Cut::Hybrid {
                threshold_px,
                small_px,
            } => (threshold_px, 0, small_px.max(0.0)),
            Cut::Everything | Cut::Uploaded => {
                (0.0, CutFlags::NO_CULLING | CutFlags::NO_DETAIL, 0.0)
            }
        };
        let small_px = if attachments.raster_fits && shape.drawn_in_compute() {
            small_px
        } else {
            0.0
        };
        let hybrid = small_px > 0.0;
        let gauss = shape == Shape::Gaussian;
        let cut_view = CutView {
            view_proj: camera.view_proj.to_cols_array_2d(),
            view: camera.view.to_cols_array_2d(),
            planes: camera.planes().map(|p| p.to_array()),
            focal_px: camera.focal_px,
            threshold_px,
            flags,
            small_px,
            leaf_reach,
        };
        let draw = draw_uniforms(camera, &light, shape, attachments, small_px);
        face.begin_frame(gpu, &cut_view, draw, cut != Cut::Uploaded);
        let mut enc = gpu
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("frame"),
            });
        if cut != Cut::Uploaded {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some("cut"),
                timestamp_writes: compute_times("cut"),
            });
            pass.push_debug_group("cut");
            pass.set_bind_group(0, &face.cut_bind, &[]);
            for level in 0..face.loaded_levels() {
                pass.set_pipeline(&self.visit);
                pass.set_bind_group(1, &face.frontier_binds[level % 2], &[]);
                pass.dispatch_workgroups_indirect(&face.visit_groups, 0);
                pass.set_pipeline(&self.advance);
                pass.set_bind_group(1, &face.advance_bind, &[]);
                pass.dispatch_workgroups(1, 1, 1);
            }
            pass.pop_debug_group();
        }
        if hybrid {
            let (first, second) = match &self.small {
                _ if gauss => {
                    enc.clear_buffer(&attachments.raster_depth, 0, None);
                    enc.clear_buffer(&attachments.raster_colour, 0, None);
                    (&self.gauss_small_depth, None)
                }
                SmallPasses::Packed64 { raster } => {
                    enc.clear_buffer(&attachments.raster_colour, 0, None);
                    (raster, None)
                }
                SmallPasses::DepthThenColour { depth, colour } => {
                    enc.clear_buffer(&attachments.raster_depth, 0, None);
                    (depth, Some(colour))
                }
            };
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some("raster"),
                timestamp_writes: compute_times("raster"),
            });
            pass.push_debug_group("raster small splats");
            pass.set_bind_group(0, &face.draw_bind, &[]);
            pass.set_bind_group(1, &attachments.raster_bind, &[]);
            for pipeline in std::iter::once(first).chain(second) {
                pass.set_pipeline(pipeline);
                // The cut's last `advance` sized it from the small splats.
                pass.dispatch_workgroups_indirect(&face.visit_groups, 12);
            }
            pass.pop_debug_group();
        }
        let clear = wgpu::Color {
            r: BACKGROUND[0],
            g: BACKGROUND[1],
            b: BACKGROUND[2],
            a: 1.0,
        };
        let colour_attachment = |view, load| {
            Some(wgpu::RenderPassColorAttachment {
                view,
                depth_slice: None,
                resolve_target: None,
                ops: wgpu::Operations {
                    load,
                    store: wgpu::StoreOp::Store,
                },
            })
        };
        let depth_attachment = |load, store| {
            Some(wgpu::RenderPassDepthStencilAttachment {
                view: &attachments.depth_view,
                depth_ops: Some(wgpu::Operations { load, store }),
                stencil_ops: None,
            })
        };
        if gauss {
            {
                let mut pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
                    label: Some("gauss_depth"),
                    color_attachments: &[],
                    depth_stencil_attachment: depth_attachment(
                        wgpu::LoadOp::Clear(1.0),
                        wgpu::StoreOp::Store,
                    ),
                    timestamp_writes: render_times("gauss_depth"),
                    ..Default::default()
                });
                if hybrid {
                    pass.push_debug_group("resolve small splats' depth");
                    pass.set_pipeline(&self.gauss_resolve_depth);
                    pass.set_bind_group(0, &face.draw_bind, &[]);
                    pass.set_bind_group(2, &attachments.resolve_bind, &[]);
                    pass.draw(0..3, 0..1);
                    pass.pop_debug_group();
                }
                pass.push_debug_group("large splats' depth");
                pass.set_pipeline(&self.gauss_depth);
                pass.set_bind_group(0, &face.draw_bind, &[]);
                face.draw_splats(&mut pass, &self.quad_indices);
                pass.pop_debug_group();
            }
            if hybrid {
                let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                    label: Some("gauss_small_accum"),
                    timestamp_writes: compute_times("gauss_small_accum"),
                });
                pass.push_debug_group("accumulate small splats");
                pass.set_pipeline(&self.gauss_small_accum);
                pass.set_bind_group(0, &face.draw_bind, &[]);
                pass.set_bind_group(1, &attachments.raster_bind, &[]);
                pass.set_bind_group(2, &attachments.front_bind, &[]);
                pass.dispatch_workgroups_indirect(&face.visit_groups, 12);
                pass.pop_debug_group();
            }
            {
                let mut pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
                    label: Some("gauss_accum"),
                    color_attachments: &[colour_attachment(
                        &attachments.accum_view,
                        wgpu::LoadOp::Clear(wgpu::Color::TRANSPARENT),
                    )],
                    depth_stencil_attachment: depth_attachment(
                        wgpu::LoadOp::Load,
                        wgpu::StoreOp::Discard,
                    ),
                    timestamp_writes: render_times("gauss_accum"),
                    ..Default::default()
                });
                pass.push_debug_group("accumulate large splats");
                pass.set_pipeline(&self.gauss_accum);
                pass.set_bind_group(0, &face.draw_bind, &[]);
                face.draw_splats(&mut pass, &self.quad_indices);
                pass.pop_debug_group();
            }
            let mut pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("normalise"),
                color_attachments: &[colour_attachment(colour, wgpu::LoadOp::Clear(clear))],
                timestamp_writes: render_times("normalise"),
                ..Default::default()
            });
            pass.push_debug_group("normalise");
            pass.set_pipeline(if hybrid {
                &self.normalise_hybrid
            } else {
                &self.normalise
            });
            pass.set_bind_group(0, &face.draw_bind, &[]);
            pass.set_bind_group(1, &attachments.accum_bind, &[]);
            if hybrid {
                pass.set_bind_group(2, &attachments.resolve_bind, &[]);
            }
            pass.draw(0..3, 0..1);
            pass.pop_debug_group();
        } else {
            let mut pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("draw"),
                color_attachments: &[colour_attachment(colour, wgpu::LoadOp::Clear(clear))],
                depth_stencil_attachment: depth_attachment(
                    wgpu::LoadOp::Clear(1.0),
                    wgpu::StoreOp::Discard,
                ),
                timestamp_writes: render_times("draw"),
                ..Default::default()
            });
            if hybrid {
                pass.push_debug_group("resolve small splats");
                pass.set_pipeline(&self.resolve);
                pass.set_bind_group(0, &face.draw_bind, &[]);
                pass.set_bind_group(2, &attachments.resolve_bind, &[]);
                pass.draw(0..3, 0..1);
                pass.pop_debug_group();
            }
            pass.push_debug_group("draw splats");
            pass.set_pipeline(if shape == Shape::Sphere {
                &self.sphere
            } else {
                &self.opaque
            });
            pass.set_bind_group(0, &face.draw_bind, &[]);
            face.draw_splats(&mut pass, &self.quad_indices);
            pass.pop_debug_group();
        }
        if let Some(t) = timer {
            t.resolve(&mut enc);
        }
        gpu.queue.submit([enc.finish()]);
    }

    pub(crate) fn face_layouts(&self) -> &FaceLayouts {
        &self.face_layouts
    }

    /// `render` into an offscreen target.
    pub fn render_to(&self, gpu: &Gpu, face: &Face, view: &View, target: &crate::target::Target) {
        self.render_to_timed(gpu, face, view, target, None);
    }

    /// `render_to`, each pass timed by `timer`.
    pub fn render_to_timed(
        &self,
        gpu: &Gpu,
        face: &Face,
        view: &View,
        target: &crate::target::Target,
        timer: Option<&PassTimer>,
    ) {
        self.render_timed(
            gpu,
            face,
            view,
            &target.colour_view,
            &target.attachments,
            timer,
        );
    }
}

impl AsRef<TargetLayouts> for Renderer {
    fn as_ref(&self) -> &TargetLayouts {
        &self.target_layouts
    }
}

impl AsRef<FaceLayouts> for Renderer {
    fn as_ref(&self) -> &FaceLayouts {
        &self.face_layouts
    }
}
