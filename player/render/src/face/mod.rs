//! One character's tree on the GPU: node records, parents, colours, the
//! per-frame region frames and upper spheres, and the splat list the cut
//! appends to. A face can be uploaded whole, or streamed: the coarse levels
//! first (a picture at once), the rest a slice per frame from the pack's
//! memory map, so switching character never stalls a frame.

mod count_reader;
mod layouts;
mod paint;
mod plan;
mod readback;
pub(crate) mod records;

use std::ops::Range;

use lianpu_anim::frame::Frame;
use lianpu_anim::pose::{Deformed, UpperTree};
use lianpu_format::tree::SplatTree;
use wgpu::util::DeviceExt;

use count_reader::CountReader;
#[cfg(test)]
pub(crate) use layouts::binding as binding_names;
pub(crate) use layouts::binding;
pub(crate) use layouts::storage_entry;
pub use layouts::FaceLayouts;
pub use paint::{Paint, PaintTexture};
use plan::Pending;
pub use plan::{FacePlan, Source};
pub use readback::Drawn;
pub use records::{splat_for, Splat};
pub(crate) use records::{CutFlags, CutView, DrawUniforms};
use records::{CutUniforms, FaceScales, FrontierState, RegionGpu, UpperGpu};
pub(crate) use records::{DRAW_ARGS, SPLAT_BYTES};

use crate::error::RenderError;
use crate::gpu::Gpu;

const NODE_LEN: u64 = lianpu_format::tree::NODE_LEN as u64;
/// The most buffers a tree's node records are split across, where one
/// binding cannot hold them (a 16 M-sample tree is 274 MiB; lavapipe binds
/// 128 MiB). As cut.wgsl's `cut_nodes` bindings.
pub(crate) const NODE_CHUNKS: usize = 4;

pub struct Face {
    count_reader: CountReader,
    /// What the last `set_pose` spent on the CPU (the bench's breakdown).
    pose_times: PoseTimes,
    /// The buffers this face holds on the GPU, by what sizes them.
    memory: FaceMemory,
    node_count: u32,
    d_scale: f32,
    radius_min: f32,
    splat_capacity: u32,
    /// Nodes on the GPU so far, and where their last level starts.
    loaded: u32,
    leaf_from: u32,
    levels: Vec<Range<usize>>,
    pending: Option<Pending>,
    frontier_capacity: u32,
    upper_normals: Vec<[f32; 3]>,
    upper_tree: UpperTree,
    /// Each region's sample spacing (empty: unknown, never narrowed).
    spacing: Vec<f32>,
    first_children: Vec<u32>,
    /// The node records, `chunk_nodes` whole nodes a buffer.
    cut_nodes: Vec<wgpu::Buffer>,
    chunk_nodes: usize,
    cut_first_child: wgpu::Buffer,
    cut_colours: wgpu::Buffer,
    cut_frontier: wgpu::Buffer,
    frontier_a: wgpu::Buffer,
    /// Frontier bind groups: A to B, and B to A.
    pub(crate) frontier_binds: [wgpu::BindGroup; 2],
    pub(crate) visit_groups: wgpu::Buffer,
    pub(crate) advance_bind: wgpu::BindGroup,
    /// The draw's chunks (`records::chunk_args`), written by `advance`.
    draw_chunks: wgpu::Buffer,
    chunks: u32,
    cut_uniforms: wgpu::Buffer,
    draw_uniforms: wgpu::Buffer,
    cut_regions: wgpu::Buffer,
    cut_upper: wgpu::Buffer,
    splats: wgpu::Buffer,
    pub(crate) draw_args: wgpu::Buffer,
    pub(crate) cut_bind: wgpu::BindGroup,
    cut_layout: wgpu::BindGroupLayout,
    /// The cut's bind group but for the residuals, which may grow.
    cut_buffers: Vec<(u32, wgpu::Buffer)>,
    cut_residuals: wgpu::Buffer,
    residual_capacity: usize,
    residual_count: u32,
    pub(crate) draw_bind: wgpu::BindGroup,
    /// What the draw binds besides its paint, to bind another paint.
    draw_parts: DrawParts,
    /// Each node's paint frame (16 bytes; 16 in all until frames come).
    paint_frames: wgpu::Buffer,
    paint_mode: u32,
}

/// The draw's bind group but for its paint (a face's, and the mesh
/// reference's, whose splat buffers stand unused).
pub(crate) struct DrawParts {
    layout: wgpu::BindGroupLayout,
    uniforms: wgpu::Buffer,
    splats: wgpu::Buffer,
    draw_args: wgpu::Buffer,
    none: wgpu::TextureView,
    sampler: wgpu::Sampler,
}

impl DrawParts {
    pub(crate) fn new(
        layouts: &FaceLayouts,
        uniforms: &wgpu::Buffer,
        splats: &wgpu::Buffer,
        draw_args: &wgpu::Buffer,
    ) -> DrawParts {
        DrawParts {
            layout: layouts.draw.clone(),
            uniforms: uniforms.clone(),
            splats: splats.clone(),
            draw_args: draw_args.clone(),
            none: layouts.paint.none.clone(),
            sampler: layouts.paint.sampler.clone(),
        }
    }

    /// The texture bound where there is no paint.
    pub(crate) fn none(&self) -> &wgpu::TextureView {
        &self.none
    }

    pub(crate) fn bind(
        &self,
        device: &wgpu::Device,
        frames: &wgpu::Buffer,
        [left, right]: [&wgpu::TextureView; 2],
    ) -> wgpu::BindGroup {
        use binding::*;
        fn buffer(binding: u32, b: &wgpu::Buffer) -> wgpu::BindGroupEntry<'_> {
            wgpu::BindGroupEntry {
                binding,
                resource: b.as_entire_binding(),
            }
        }
        device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("draw"),
            layout: &self.layout,
            entries: &[
                buffer(DRAW_UNIFORMS, &self.uniforms),
                buffer(DRAW_SPLATS, &self.splats),
                buffer(DRAW_ARGS_IN_DRAW, &self.draw_args),
                buffer(DRAW_PAINT_FRAMES, frames),
                wgpu::BindGroupEntry {
                    binding: DRAW_PAINT_LEFT,
                    resource: wgpu::BindingResource::TextureView(left),
                },
                wgpu::BindGroupEntry {
                    binding: DRAW_PAINT_RIGHT,
                    resource: wgpu::BindingResource::TextureView(right),
                },
                wgpu::BindGroupEntry {
                    binding: DRAW_PAINT_SAMPLER,
                    resource: wgpu::BindingResource::Sampler(&self.sampler),
                },
            ],
        })
    }
}

fn buffer(
    device: &wgpu::Device,
    label: &str,
    size: u64,
    usage: wgpu::BufferUsages,
) -> wgpu::Buffer {
    device.create_buffer(&wgpu::BufferDescriptor {
        label: Some(label),
        size: size.max(16),
        usage,
        mapped_at_creation: false,
    })
}

/// A bind group of whole buffers, each at its binding.
fn bind_buffers<'b>(
    device: &wgpu::Device,
    layout: &wgpu::BindGroupLayout,
    label: &str,
    buffers: impl IntoIterator<Item = (u32, &'b wgpu::Buffer)>,
) -> wgpu::BindGroup {
    let entries: Vec<wgpu::BindGroupEntry> = buffers
        .into_iter()
        .map(|(binding, b)| wgpu::BindGroupEntry {
            binding,
            resource: b.as_entire_binding(),
        })
        .collect();
    device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some(label),
        layout,
        entries: &entries,
    })
}

/// The cut's bind group: its fixed buffers, then the residual list.
fn cut_bind_group(
    device: &wgpu::Device,
    layout: &wgpu::BindGroupLayout,
    buffers: &[(u32, wgpu::Buffer)],
    residuals: &wgpu::Buffer,
) -> wgpu::BindGroup {
    let fixed = buffers.iter().map(|(binding, b)| (*binding, b));
    bind_buffers(
        device,
        layout,
        "cut",
        fixed.chain([(binding::CUT_RESIDUALS, residuals)]),
    )
}

/// The CPU's share of `Face::set_pose`.
#[derive(Clone, Copy, Debug, Default)]
pub struct PoseTimes {
    /// The upper tree's bounding spheres, from the posed regions.
    pub upper_spheres: std::time::Duration,
    /// The region records and residuals packed, and every write queued.
    pub uploads: std::time::Duration,
}

/// A face's GPU buffers by what sizes them.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FaceMemory {
    /// The tree: node records, child offsets, colours, regions, upper nodes.
    pub tree: u64,
    /// The splat list: one entry per node, up to what one binding holds.
    pub splat_list: u64,
    /// The cut's two frontiers: the largest level, up to one binding.
    pub frontiers: u64,
    /// Uniforms, counts, residuals, read-back staging.
    pub other: u64,
    /// The paint textures its draw binds (a split face's two), every mip
    /// level: about 21 MB a 2048² painting. The bind group keeps them
    /// alive while it is the face's.
    pub paint: u64,
}

impl Face {
    /// Uploads the whole tree now.
    pub fn new(
        gpu: &Gpu,
        layouts: &impl AsRef<FaceLayouts>,
        tree: &SplatTree,
        colours: &[u8],
    ) -> Result<Face, RenderError> {
        Face::with_plan(gpu, layouts, tree, FacePlan::new(tree), colours)
    }

    /// Uploads the whole tree now, from `plan` (made from `tree`).
    pub fn with_plan(
        gpu: &Gpu,
        layouts: &impl AsRef<FaceLayouts>,
        tree: &SplatTree,
        plan: FacePlan,
        colours: &[u8],
    ) -> Result<Face, RenderError> {
        let mut face = Face::create(gpu, layouts.as_ref(), plan, colours)?;
        face.upload(gpu, tree.node_bytes(), face.levels.len());
        Ok(face)
    }

    /// Uploads the coarse levels (at least `first_nodes` nodes' worth, in
    /// whole levels) now and keeps `source`, which must hold `tree`'s
    /// bytes, to stream the rest with [`Face::stream`].
    pub fn streaming(
        gpu: &Gpu,
        layouts: &impl AsRef<FaceLayouts>,
        plan: FacePlan,
        colours: &[u8],
        source: Source,
        first_nodes: usize,
    ) -> Result<Face, RenderError> {
        let nodes = plan
            .source_range
            .clone()
            .filter(|r| r.end <= (*source).as_ref().len())
            .ok_or_else(|| RenderError::Stream("the plan was not made for these bytes".into()))?;
        let mut face = Face::create(gpu, layouts.as_ref(), plan, colours)?;
        face.pending = Some(Pending {
            source,
            nodes,
            next_level: 0,
        });
        face.stream(gpu, first_nodes);
        Ok(face)
    }

    /// Uploads whole levels until about `max_nodes` more nodes are on the
    /// GPU (always at least one level). Returns true when the tree is
    /// complete.
    pub fn stream(&mut self, gpu: &Gpu, max_nodes: usize) -> bool {
        let Some(p) = self.pending.take() else {
            return true;
        };
        let start = p.next_level;
        let mut end = start;
        let first = self.levels.get(start).map_or(0, |r| r.start);
        while end < self.levels.len() && (end == start || self.levels[end].end - first <= max_nodes)
        {
            end += 1;
        }
        let bytes = &(*p.source).as_ref()[p.nodes.clone()];
        self.upload(gpu, bytes, end);
        if end < self.levels.len() {
            self.pending = Some(Pending {
                next_level: end,
                ..p
            });
            false
        } else {
            true
        }
    }

    /// Bytes of the GPU buffers this face holds.
    pub fn gpu_bytes(&self) -> u64 {
        let m = self.memory;
        m.tree + m.splat_list + m.frontiers + m.other + m.paint
    }

    /// What those bytes are for.
    pub fn memory(&self) -> FaceMemory {
        self.memory
    }

    /// How many splats one frame's list holds where a cut can outgrow it
    /// (one binding holds fewer than the tree's nodes); a cut past it
    /// draws only those the GPU's atomics put first. None where the list
    /// holds every node.
    pub fn splat_room(&self) -> Option<u32> {
        (self.splat_capacity < self.node_count).then_some(self.splat_capacity)
    }

    pub fn is_complete(&self) -> bool {
        self.pending.is_none()
    }

    /// Nodes on the GPU so far, of the whole tree.
    pub fn loaded(&self) -> (u32, u32) {
        (self.loaded, self.node_count)
    }

    fn create(
        gpu: &Gpu,
        layouts: &FaceLayouts,
        plan: FacePlan,
        colours: &[u8],
    ) -> Result<Face, RenderError> {
        let device = &gpu.device;
        let n = plan.header.node_count as usize;
        // Per-node buffers must fit one storage binding (128 MiB on
        // lavapipe); a tree that does not is refused before anything is
        // made, so the show can say why and keep what it has.
        let max_binding = device.limits().max_storage_buffer_binding_size;
        let limit = max_binding.min(device.limits().max_buffer_size);
        // The node records, the largest, may lie in up to NODE_CHUNKS
        // buffers of whole nodes each (cut.wgsl's `node_words`).
        let chunk_nodes = n.min((limit / NODE_LEN) as usize).max(1);
        let chunks = n.div_ceil(chunk_nodes).max(1);
        for (what, needed, limit) in [
            (
                "node records",
                plan.node_bytes as u64,
                limit.min(chunk_nodes as u64 * NODE_LEN) * NODE_CHUNKS as u64,
            ),
            ("child offsets", 4 * n as u64, limit),
            ("colours", 4 * n as u64, limit),
            (
                "upper nodes",
                (plan.header.upper_count as usize * std::mem::size_of::<UpperGpu>()) as u64,
                limit,
            ),
        ] {
            if needed > limit {
                return Err(RenderError::TooLarge {
                    what,
                    needed,
                    limit,
                    adapter: gpu.adapter_info.name.clone(),
                });
            }
        }
        let splat_capacity = (n as u64).min(max_binding / SPLAT_BYTES) as u32;
        let storage = wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST;
        // Unused chunks bind the first again.
        let node_chunks: Vec<wgpu::Buffer> = (0..chunks)
            .map(|c| {
                let label = ["cut_nodes", "cut_nodes_1", "cut_nodes_2", "cut_nodes_3"][c];
                let bytes = (n - c * chunk_nodes).min(chunk_nodes) as u64 * NODE_LEN;
                buffer(device, label, bytes, storage)
            })
            .collect();
        let chunk = |c: usize| node_chunks.get(c).unwrap_or(&node_chunks[0]).clone();
        let first_child = buffer(device, "cut_first_child", 4 * n as u64, storage);
        let levels = plan.levels;
        // A frontier holds part of one level, and the splat list at most
        // what a binding holds.
        let frontier_capacity = levels
            .iter()
            .map(|l| l.len() as u64)
            .max()
            .unwrap_or(1)
            .min(max_binding / 4) as u32;
        let frontier_state = buffer(
            device,
            "cut_frontier",
            std::mem::size_of::<FrontierState>() as u64,
            storage,
        );
        // The cut's next dispatch, then the compute rasteriser's.
        let visit_groups = buffer(
            device,
            "visit_groups",
            24,
            storage | wgpu::BufferUsages::INDIRECT,
        );
        let frontier_a = buffer(device, "frontier_a", 4 * frontier_capacity as u64, storage);
        let frontier_b = buffer(device, "frontier_b", 4 * frontier_capacity as u64, storage);
        let colour_buf = buffer(device, "cut_colours", 4 * n as u64, storage);
        let regions = buffer(
            device,
            "cut_regions",
            (plan.header.region_count.max(1) as usize * std::mem::size_of::<RegionGpu>()) as u64,
            storage,
        );
        let upper = buffer(
            device,
            "cut_upper",
            (plan.header.upper_count as usize * std::mem::size_of::<UpperGpu>()) as u64,
            storage,
        );
        let splats = buffer(
            device,
            "splats",
            splat_capacity as u64 * SPLAT_BYTES,
            storage | wgpu::BufferUsages::COPY_SRC,
        );
        let draw_args = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("draw_args"),
            contents: bytemuck::cast_slice(&DRAW_ARGS),
            usage: wgpu::BufferUsages::STORAGE
                | wgpu::BufferUsages::COPY_DST
                | wgpu::BufferUsages::COPY_SRC,
        });
        // The per-frame parameters are read-only storage, not uniform
        // buffers: lavapipe specialises a shader on the uniform values its
        // branches read and compiles a new variant whenever they change,
        // keeping every one until the device goes (about 300 KB a frame
        // here, the growth issue 8 measured). Storage reads are not inlined.
        let cut_uniforms = buffer(
            device,
            "cut_uniforms",
            std::mem::size_of::<CutUniforms>() as u64,
            storage,
        );
        let draw_uniforms = buffer(
            device,
            "draw_uniforms",
            std::mem::size_of::<DrawUniforms>() as u64,
            storage,
        );
        let bind = |layout, label, buffers: &[(u32, &wgpu::Buffer)]| {
            bind_buffers(device, layout, label, buffers.iter().copied())
        };
        let residual_capacity = 1024;
        let residuals = buffer(
            device,
            "cut_residuals",
            16 * residual_capacity as u64,
            storage,
        );
        use binding::*;
        let cut_buffers = vec![
            (CUT_UNIFORMS, cut_uniforms.clone()),
            (CUT_NODES, chunk(0)),
            (CUT_NODES_1, chunk(1)),
            (CUT_NODES_2, chunk(2)),
            (CUT_NODES_3, chunk(3)),
            (CUT_FIRST_CHILD, first_child.clone()),
            (CUT_REGIONS, regions.clone()),
            (CUT_UPPER, upper.clone()),
            (CUT_COLOURS, colour_buf.clone()),
            (CUT_SPLATS, splats.clone()),
            (CUT_DRAW_ARGS, draw_args.clone()),
            (CUT_FRONTIER, frontier_state.clone()),
        ];
        let cut_bind = cut_bind_group(device, &layouts.cut, &cut_buffers, &residuals);
        let frontier_binds = [
            bind(
                &layouts.frontier,
                "frontier_ab",
                &[(FRONTIER_IN, &frontier_a), (FRONTIER_OUT, &frontier_b)],
            ),
            bind(
                &layouts.frontier,
                "frontier_ba",
                &[(FRONTIER_IN, &frontier_b), (FRONTIER_OUT, &frontier_a)],
            ),
        ];
        let chunks = splat_capacity.div_ceil(records::SPLATS_PER_CHUNK).max(1);
        let draw_chunks = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("draw_chunks"),
            contents: bytemuck::cast_slice(&records::chunk_args(0, chunks)),
            usage: wgpu::BufferUsages::STORAGE
                | wgpu::BufferUsages::INDIRECT
                | wgpu::BufferUsages::COPY_DST,
        });
        let advance_bind = bind(
            &layouts.advance,
            "advance",
            &[(VISIT_GROUPS, &visit_groups), (DRAW_CHUNKS, &draw_chunks)],
        );
        let draw_parts = DrawParts::new(layouts, &draw_uniforms, &splats, &draw_args);
        let paint_frames = buffer(device, "paint_frames", 16, storage);
        let draw_bind = draw_parts.bind(device, &paint_frames, [&draw_parts.none; 2]);
        let count_reader = CountReader::new(device);
        let bytes = |buffers: &[&wgpu::Buffer]| buffers.iter().map(|b| b.size()).sum::<u64>();
        let memory = FaceMemory {
            tree: bytes(&[&first_child, &colour_buf, &regions, &upper])
                + node_chunks.iter().map(|b| b.size()).sum::<u64>(),
            splat_list: splats.size(),
            frontiers: bytes(&[&frontier_a, &frontier_b]),
            other: bytes(&[
                &frontier_state,
                &visit_groups,
                &cut_uniforms,
                &draw_uniforms,
                &draw_args,
                &draw_chunks,
                &residuals,
                &count_reader.staging,
            ]),
            paint: 0,
        };
        let face = Face {
            count_reader,
            pose_times: PoseTimes::default(),
            memory,
            node_count: n as u32,
            d_scale: plan.header.d_scale,
            radius_min: plan.header.radius_min,
            splat_capacity,
            loaded: 0,
            leaf_from: 0,
            levels,
            pending: None,
            frontier_capacity,
            upper_normals: plan.upper_normals,
            upper_tree: plan.upper_tree,
            spacing: plan.spacing,
            first_children: plan.first_children,
            cut_nodes: node_chunks,
            chunk_nodes,
            cut_first_child: first_child,
            cut_colours: colour_buf,
            cut_frontier: frontier_state,
            frontier_a,
            frontier_binds,
            visit_groups,
            advance_bind,
            draw_chunks,
            chunks,
            cut_uniforms,
            draw_uniforms,
            cut_regions: regions,
            cut_upper: upper,
            splats,
            draw_args,
            cut_bind,
            cut_layout: layouts.cut.clone(),
            cut_buffers,
            cut_residuals: residuals,
            residual_capacity,
            residual_count: 0,
            draw_bind,
            draw_parts,
            paint_frames,
            paint_mode: 0,
        };
        face.set_colours(gpu, colours);
        Ok(face)
    }

    /// Uploads levels from the first not yet loaded up to `end_level`.
    fn upload(&mut self, gpu: &Gpu, node_bytes: &[u8], end_level: usize) {
        let from = self.loaded as usize;
        let to = self.levels[end_level - 1].end;
        let len = NODE_LEN as usize;
        for (c, buffer) in self.cut_nodes.iter().enumerate() {
            let (lo, hi) = (c * self.chunk_nodes, (c + 1) * self.chunk_nodes);
            let (a, b) = (from.max(lo), to.min(hi));
            if a < b {
                gpu.queue.write_buffer(
                    buffer,
                    ((a - lo) * len) as u64,
                    &node_bytes[a * len..b * len],
                );
            }
        }
        gpu.queue.write_buffer(
            &self.cut_first_child,
            (from * 4) as u64,
            bytemuck::cast_slice(&self.first_children[from..to]),
        );
        self.loaded = to as u32;
        self.leaf_from = if end_level == self.levels.len() {
            u32::MAX
        } else {
            self.levels[end_level - 1].start as u32
        };
    }

    /// Writes this frame's parameters into the face's own buffers (the
    /// face adds its scales, counts and capacities to `cut` and `draw`),
    /// and unless the splats were uploaded, starts the cut at the root
    /// with an empty splat list.
    pub(crate) fn begin_frame(
        &self,
        gpu: &Gpu,
        cut: &CutView,
        mut draw: DrawUniforms,
        run_cut: bool,
    ) {
        let cut = cut.to_raw(&FaceScales {
            d_scale: self.d_scale,
            radius_min: self.radius_min,
            loaded: self.loaded,
            splat_capacity: self.splat_capacity,
            leaf_from: self.leaf_from,
            residual_count: self.residual_count,
            chunk_nodes: self.chunk_nodes as u32,
        });
        gpu.queue
            .write_buffer(&self.cut_uniforms, 0, bytemuck::bytes_of(&cut));
        draw.splat_capacity = self.splat_capacity;
        draw.paint = self.paint_mode;
        gpu.queue
            .write_buffer(&self.draw_uniforms, 0, bytemuck::bytes_of(&draw));
        if !run_cut {
            return;
        }
        let q = &gpu.queue;
        q.write_buffer(&self.draw_args, 0, bytemuck::cast_slice(&DRAW_ARGS));
        q.write_buffer(&self.frontier_a, 0, bytemuck::bytes_of(&0u32));
        q.write_buffer(
            &self.cut_frontier,
            0,
            bytemuck::bytes_of(&FrontierState {
                count: 1,
                next_count: 0,
                capacity: self.frontier_capacity,
                _pad: 0,
            }),
        );
        q.write_buffer(&self.visit_groups, 0, bytemuck::cast_slice(&[1u32, 1, 1]));
    }

    /// The levels of the tree on the GPU so far (one visit each).
    pub(crate) fn loaded_levels(&self) -> usize {
        self.levels
            .iter()
            .take_while(|l| l.start < self.loaded as usize)
            .count()
    }

    /// Replaces the colour column (4 bytes per node): a scheme switch, or
    /// a split face made with `lianpu_anim::split`. Takes effect next frame.
    pub fn set_colours(&self, gpu: &Gpu, colours: &[u8]) {
        let n = (self.node_count as usize * 4).min(colours.len());
        gpu.queue.write_buffer(&self.cut_colours, 0, &colours[..n]);
    }

    /// Uploads the tree's paint frames (16 bytes a node, FORMAT.md section
    /// 9, as `lianpu_format::paint_frames::PaintFrames::bytes` gives them),
    /// so that `set_paint` can bind a texture. A face streams its tree, not
    /// these: they come whole, before any texture.
    pub fn set_paint_frames(&mut self, gpu: &Gpu, frames: &[u8]) -> Result<(), RenderError> {
        let needed = 16 * self.node_count as u64;
        let limit = gpu.device.limits().max_storage_buffer_binding_size;
        if frames.len() as u64 != needed {
            return Err(RenderError::Paint(format!(
                "{} bytes of paint frames for {} nodes",
                frames.len(),
                self.node_count
            )));
        }
        if needed > limit {
            return Err(RenderError::TooLarge {
                what: "paint frames",
                needed,
                limit,
                adapter: gpu.adapter_info.name.clone(),
            });
        }
        let buffer = buffer(
            &gpu.device,
            "paint_frames",
            needed,
            wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
        );
        gpu.queue.write_buffer(&buffer, 0, frames);
        self.memory.tree += buffer.size() - self.paint_frames.size();
        self.paint_frames = buffer;
        self.set_paint(gpu, Paint::Colours);
        Ok(())
    }

    /// Where the paint comes from from the next frame on: a scheme switch
    /// binds another texture. A texture needs the paint frames
    /// (`set_paint_frames`); without them the face keeps its colours.
    pub fn set_paint(&mut self, gpu: &Gpu, paint: Paint) {
        let framed = self.paint_frames.size() >= 16 * self.node_count as u64;
        let paint = if framed { paint } else { Paint::Colours };
        let none = &self.draw_parts.none;
        let views = match paint {
            Paint::Colours => [none, none],
            Paint::Texture(t) => [&t.view, &t.view],
            Paint::Split(l, r) => [&l.view, &r.view],
        };
        self.draw_bind = self.draw_parts.bind(&gpu.device, &self.paint_frames, views);
        self.paint_mode = paint::mode(&paint);
        self.memory.paint = paint::bytes(&paint);
    }

    /// Whether its paint comes from a texture (`set_paint`).
    pub fn is_textured(&self) -> bool {
        self.paint_mode != 0
    }

    /// Uploads this frame's feature level: region frames with stretch and
    /// residual reach, and the upper spheres.
    pub fn set_pose(&mut self, gpu: &Gpu, def: &Deformed, neutral: &[Frame]) {
        let started = std::time::Instant::now();
        let spheres = lianpu_anim::pose::upper_spheres(&self.upper_tree, def, neutral);
        let upper_spheres = started.elapsed();
        let regions: Vec<RegionGpu> = def
            .frames
            .iter()
            .enumerate()
            .map(|(r, f)| RegionGpu {
                a: f.a.extend(def.stretch[r]).to_array(),
                b: f.b.extend(def.residual_reach[r]).to_array(),
                // Without a spacing (a plan that has none): never narrowed.
                c: f.c
                    .extend(self.spacing.get(r).copied().unwrap_or(f32::INFINITY))
                    .to_array(),
                n: f.n.extend(0.0).to_array(),
            })
            .collect();
        let upper: Vec<UpperGpu> = spheres
            .iter()
            .zip(&self.upper_normals)
            .map(|(&(c, r), n)| UpperGpu {
                sphere: c.extend(r).to_array(),
                normal: [n[0], n[1], n[2], 0.0],
            })
            .collect();
        gpu.queue
            .write_buffer(&self.cut_regions, 0, bytemuck::cast_slice(&regions));
        gpu.queue
            .write_buffer(&self.cut_upper, 0, bytemuck::cast_slice(&upper));
        let list: Vec<[f32; 4]> = def
            .residual_list()
            .iter()
            .map(|&(n, d)| [f32::from_bits(n), d.x, d.y, d.z])
            .collect();
        if list.len() > self.residual_capacity {
            // Rare (a pose combination with more residual samples than
            // before): a larger buffer and a new bind group.
            self.residual_capacity = list.len().next_power_of_two();
            self.memory.other -= self.cut_residuals.size();
            self.cut_residuals = buffer(
                &gpu.device,
                "cut_residuals",
                16 * self.residual_capacity as u64,
                wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
            );
            self.memory.other += self.cut_residuals.size();
            self.cut_bind = cut_bind_group(
                &gpu.device,
                &self.cut_layout,
                &self.cut_buffers,
                &self.cut_residuals,
            );
        }
        if !list.is_empty() {
            gpu.queue
                .write_buffer(&self.cut_residuals, 0, bytemuck::cast_slice(&list));
        }
        self.residual_count = list.len() as u32;
        self.pose_times = PoseTimes {
            upper_spheres,
            uploads: started.elapsed() - upper_spheres,
        };
    }

    /// What the last `set_pose` spent on the CPU.
    pub fn pose_times(&self) -> PoseTimes {
        self.pose_times
    }

    /// The CPU reference path's splats, drawn by the next
    /// `Cut::Uploaded` frame instead of the GPU's own cut.
    pub fn upload_splats(&self, gpu: &Gpu, splats: &[Splat]) {
        let n = splats.len().min(self.splat_capacity as usize);
        gpu.queue
            .write_buffer(&self.splats, 0, bytemuck::cast_slice(&splats[..n]));
        gpu.queue.write_buffer(
            &self.draw_args,
            0,
            bytemuck::cast_slice(&[0, 0, 0, 0, n as u32, 0, 0, 0]),
        );
        gpu.queue.write_buffer(
            &self.draw_chunks,
            0,
            bytemuck::cast_slice(&records::chunk_args(n as u32, self.chunks)),
        );
    }

    /// Draws the splat list's large splats in `pass` (its pipeline and
    /// groups set), chunk by chunk, with the renderer's quad indices.
    pub(crate) fn draw_splats(&self, pass: &mut wgpu::RenderPass<'_>, quad_indices: &wgpu::Buffer) {
        pass.set_index_buffer(quad_indices.slice(..), wgpu::IndexFormat::Uint16);
        for k in 0..self.chunks as u64 {
            pass.draw_indexed_indirect(&self.draw_chunks, k * records::CHUNK_ARGS_BYTES);
        }
    }
}
