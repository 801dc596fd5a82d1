//! One character's tree on the GPU: node records, parents, colours, the
//! per-frame region frames and upper spheres, and the splat list the cut
//! appends to. A face can be uploaded whole, or streamed: the coarse levels
//! first (a picture at once), the rest a slice per frame from the pack's
//! memory map, so switching character never stalls a frame.

use std::ops::Range;
use std::sync::Arc;

use bytemuck::{Pod, Zeroable};
use lianpu_anim::frame::Frame;
use lianpu_anim::pose::{Deformed, UpperTree};
use lianpu_format::tree::SplatTree;
use wgpu::util::DeviceExt;

use crate::gpu::Gpu;
use crate::renderer::Renderer;
use crate::RenderError;

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
pub(crate) struct CutUniforms {
    pub view_proj: [[f32; 4]; 4],
    pub view: [[f32; 4]; 4],
    pub planes: [[f32; 4]; 6],
    pub focal_px: f32,
    pub threshold_px: f32,
    pub d_scale: f32,
    pub radius_min: f32,
    pub node_count: u32,
    pub splat_capacity: u32,
    pub leaf_from: u32,
    pub flags: u32,
    pub residual_count: u32,
    pub small_px: f32,
    pub _pad: [u32; 2],
}

/// `CutUniforms::flags`, as cut.wgsl's `FLAG_` constants.
pub(crate) struct CutFlags;

impl CutFlags {
    /// No frustum or back-face culling.
    pub const NO_CULLING: u32 = 1;
    /// No level of detail: every leaf (the benchmark's draw-everything).
    pub const NO_DETAIL: u32 = 2;
}

// The WGSL structs these mirror have these sizes (std430 layout).
const _: () = assert!(std::mem::size_of::<CutUniforms>() == 272);

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct RegionGpu {
    a: [f32; 4],
    b: [f32; 4],
    c: [f32; 4],
    n: [f32; 4],
}

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct UpperGpu {
    sphere: [f32; 4],
    normal: [f32; 4],
}

/// One drawn splat as the cut writes it (and as the CPU reference path
/// uploads it): 32 bytes, so 4 M of them fit a 128 MiB binding.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub struct Splat {
    pub sphere: [f32; 4],
    /// Normal as four signed 8-bit components (WGSL `pack4x8snorm`).
    pub normal: u32,
    /// sRGB colour and alpha, as the colour column stores it.
    pub colour: u32,
    pub node: u32,
    pub _pad: u32,
}

pub(crate) const SPLAT_BYTES: u64 = std::mem::size_of::<Splat>() as u64;
/// Draw arguments (vertex count, instance count, first vertex, first
/// instance) then the cut's splat count, as cut.wgsl's `DrawArgs`.
pub(crate) const DRAW_ARGS: [u32; 8] = [0, 1, 0, 0, 0, 0, 0, 0];
pub(crate) const VERTICES_PER_SPLAT: u32 = 6;

/// The CPU's share of putting a tree on the GPU (O(nodes): child
/// offsets, the upper tree, level ranges), done once per character and
/// off the frame loop (it is `Send`), so a switch never stalls a frame.
pub struct FacePlan {
    header: lianpu_format::tree::TreeHeader,
    node_bytes: usize,
    levels: Vec<Range<usize>>,
    upper_normals: Vec<[f32; 3]>,
    upper_tree: UpperTree,
    first_children: Vec<u32>,
    /// Where the node records lie in the bytes the face streams from.
    source_range: Option<Range<usize>>,
}

impl FacePlan {
    pub fn new(tree: &SplatTree) -> FacePlan {
        FacePlan {
            header: tree.header,
            node_bytes: tree.node_bytes().len(),
            levels: (0..tree.level_count())
                .map(|l| tree.level_range(l))
                .collect(),
            upper_normals: (0..tree.header.upper_count)
                .map(|i| tree.upper(i).map(|u| u.normal).unwrap_or([0.0, 0.0, 1.0]))
                .collect(),
            upper_tree: UpperTree::new(tree),
            first_children: tree.first_children(),
            source_range: None,
        }
    }

    /// A plan for streaming from `source`, which must hold `tree`'s bytes.
    pub fn in_source(tree: &SplatTree, source: &[u8]) -> Result<FacePlan, RenderError> {
        let range = range_in(source, tree.node_bytes()).ok_or_else(|| {
            RenderError::Stream("the tree does not lie in the bytes given to stream it from".into())
        })?;
        Ok(FacePlan {
            source_range: Some(range),
            ..FacePlan::new(tree)
        })
    }
}

/// Bytes of a pack kept alive while its face streams from them.
pub type Source = Arc<dyn AsRef<[u8]> + Send + Sync>;

struct Pending {
    source: Source,
    /// Where the node records lie in `source`.
    nodes: Range<usize>,
    next_level: usize,
}

/// The frontier state the cut's dispatches share (see cut.wgsl).
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
pub(crate) struct FrontierState {
    pub count: u32,
    pub next_count: u32,
    pub capacity: u32,
    pub _pad: u32,
}

/// Reads the splat count back without waiting: a copy of the draw
/// arguments is mapped asynchronously and read a frame or more later.
struct CountReader {
    staging: wgpu::Buffer,
    /// 0 idle, 1 copy submitted and mapping, 2 mapped (ready to read).
    state: Arc<std::sync::atomic::AtomicU8>,
    last: Option<u32>,
}

pub struct Face {
    count_reader: CountReader,
    /// Bytes of the buffers this face holds on the GPU.
    gpu_bytes: u64,
    pub(crate) node_count: u32,
    pub(crate) d_scale: f32,
    pub(crate) radius_min: f32,
    pub(crate) splat_capacity: u32,
    /// Nodes on the GPU so far, and where their last level starts.
    pub(crate) loaded: u32,
    pub(crate) leaf_from: u32,
    pub(crate) levels: Vec<Range<usize>>,
    pending: Option<Pending>,
    pub(crate) frontier_capacity: u32,
    upper_normals: Vec<[f32; 3]>,
    upper_tree: UpperTree,
    first_children: Vec<u32>,
    nodes: wgpu::Buffer,
    first_child: wgpu::Buffer,
    colours: wgpu::Buffer,
    pub(crate) frontier_state: wgpu::Buffer,
    pub(crate) frontier_a: wgpu::Buffer,
    /// Frontier bind groups: A to B, and B to A.
    pub(crate) frontier_binds: [wgpu::BindGroup; 2],
    pub(crate) visit_groups: wgpu::Buffer,
    pub(crate) advance_bind: wgpu::BindGroup,
    pub(crate) cut_uniforms: wgpu::Buffer,
    pub(crate) draw_uniforms: wgpu::Buffer,
    regions: wgpu::Buffer,
    upper: wgpu::Buffer,
    pub(crate) splats: wgpu::Buffer,
    pub(crate) draw_args: wgpu::Buffer,
    pub(crate) cut_bind: wgpu::BindGroup,
    cut_layout: wgpu::BindGroupLayout,
    cut_buffers: Vec<wgpu::Buffer>,
    residuals: wgpu::Buffer,
    residual_capacity: usize,
    pub(crate) residual_count: u32,
    pub(crate) draw_bind: wgpu::BindGroup,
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

/// A bind group of whole buffers at bindings 0, 1, 2, ...
fn bind_buffers<'b>(
    device: &wgpu::Device,
    layout: &wgpu::BindGroupLayout,
    label: &str,
    buffers: impl IntoIterator<Item = &'b wgpu::Buffer>,
) -> wgpu::BindGroup {
    let entries: Vec<wgpu::BindGroupEntry> = buffers
        .into_iter()
        .enumerate()
        .map(|(i, b)| wgpu::BindGroupEntry {
            binding: i as u32,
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
    buffers: &[wgpu::Buffer],
    residuals: &wgpu::Buffer,
) -> wgpu::BindGroup {
    bind_buffers(device, layout, "cut", buffers.iter().chain([residuals]))
}

/// The range `inner` occupies inside `outer`, when it lies there.
fn range_in(outer: &[u8], inner: &[u8]) -> Option<Range<usize>> {
    let start = (inner.as_ptr() as usize).checked_sub(outer.as_ptr() as usize)?;
    (start + inner.len() <= outer.len()).then_some(start..start + inner.len())
}

impl Face {
    /// Uploads the whole tree now.
    pub fn new(gpu: &Gpu, renderer: &Renderer, tree: &SplatTree, colours: &[u8]) -> Face {
        let mut face = Face::create(gpu, renderer, FacePlan::new(tree), colours);
        face.upload(gpu, tree.node_bytes(), face.levels.len());
        face
    }

    /// Uploads the coarse levels (at least `first_nodes` nodes' worth, in
    /// whole levels) now and keeps `source`, which must hold `tree`'s
    /// bytes, to stream the rest with [`Face::stream`].
    pub fn streaming(
        gpu: &Gpu,
        renderer: &Renderer,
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
        let mut face = Face::create(gpu, renderer, plan, colours);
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
        self.gpu_bytes
    }

    pub fn is_complete(&self) -> bool {
        self.pending.is_none()
    }

    /// Nodes on the GPU so far, of the whole tree.
    pub fn loaded(&self) -> (u32, u32) {
        (self.loaded, self.node_count)
    }

    fn create(gpu: &Gpu, renderer: &Renderer, plan: FacePlan, colours: &[u8]) -> Face {
        let device = &gpu.device;
        let n = plan.header.node_count as usize;
        // Per-sample buffers must fit one storage binding (128 MiB on lavapipe, less elsewhere).
        let max_binding = device.limits().max_storage_buffer_binding_size;
        let splat_capacity = (n as u64).min(max_binding / SPLAT_BYTES) as u32;
        let storage = wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST;
        let nodes = buffer(device, "cut_nodes", plan.node_bytes as u64, storage);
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
            "cut_visit_groups",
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
            "cut_splats",
            splat_capacity as u64 * SPLAT_BYTES,
            storage | wgpu::BufferUsages::COPY_SRC,
        );
        let draw_args = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("cut_draw"),
            contents: bytemuck::cast_slice(&DRAW_ARGS),
            usage: wgpu::BufferUsages::STORAGE
                | wgpu::BufferUsages::INDIRECT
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
            std::mem::size_of::<crate::renderer::DrawUniforms>() as u64,
            storage,
        );
        let bind = |layout, label, buffers: &[&wgpu::Buffer]| {
            bind_buffers(device, layout, label, buffers.iter().copied())
        };
        let residual_capacity = 1024;
        let residuals = buffer(
            device,
            "cut_residuals",
            16 * residual_capacity as u64,
            storage,
        );
        let cut_buffers = vec![
            cut_uniforms.clone(),
            nodes.clone(),
            first_child.clone(),
            regions.clone(),
            upper.clone(),
            colour_buf.clone(),
            splats.clone(),
            draw_args.clone(),
            frontier_state.clone(),
        ];
        let cut_bind = cut_bind_group(device, &renderer.cut_layout, &cut_buffers, &residuals);
        let frontier_binds = [
            bind(
                &renderer.frontier_layout,
                "frontier_ab",
                &[&frontier_a, &frontier_b],
            ),
            bind(
                &renderer.frontier_layout,
                "frontier_ba",
                &[&frontier_b, &frontier_a],
            ),
        ];
        let advance_bind = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("advance"),
            layout: &renderer.advance_layout,
            entries: &[wgpu::BindGroupEntry {
                binding: 2,
                resource: visit_groups.as_entire_binding(),
            }],
        });
        let draw_bind = bind(
            &renderer.draw_layout,
            "draw",
            &[&draw_uniforms, &splats, &draw_args],
        );
        let count_reader = CountReader {
            staging: device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("splat_count"),
                size: 16,
                usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            }),
            state: Arc::new(std::sync::atomic::AtomicU8::new(0)),
            last: None,
        };
        let gpu_bytes = [
            &nodes,
            &first_child,
            &colour_buf,
            &frontier_state,
            &frontier_a,
            &frontier_b,
            &visit_groups,
            &cut_uniforms,
            &draw_uniforms,
            &regions,
            &upper,
            &splats,
            &draw_args,
            &residuals,
            &count_reader.staging,
        ]
        .iter()
        .map(|b| b.size())
        .sum();
        let face = Face {
            count_reader,
            gpu_bytes,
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
            first_children: plan.first_children,
            nodes,
            first_child,
            colours: colour_buf,
            frontier_state,
            frontier_a,
            frontier_binds,
            visit_groups,
            advance_bind,
            cut_uniforms,
            draw_uniforms,
            regions,
            upper,
            splats,
            draw_args,
            cut_bind,
            cut_layout: renderer.cut_layout.clone(),
            cut_buffers,
            residuals,
            residual_capacity,
            residual_count: 0,
            draw_bind,
        };
        face.set_colours(gpu, colours);
        face
    }

    /// Uploads levels from the first not yet loaded up to `end_level`.
    fn upload(&mut self, gpu: &Gpu, node_bytes: &[u8], end_level: usize) {
        let from = self.loaded as usize;
        let to = self.levels[end_level - 1].end;
        gpu.queue.write_buffer(
            &self.nodes,
            (from * 12) as u64,
            &node_bytes[from * 12..to * 12],
        );
        gpu.queue.write_buffer(
            &self.first_child,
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

    /// Replaces the colour column (4 bytes per node): a scheme switch, or
    /// a split face made with `lianpu_anim::split`. Takes effect next frame.
    pub fn set_colours(&self, gpu: &Gpu, colours: &[u8]) {
        let n = (self.node_count as usize * 4).min(colours.len());
        gpu.queue.write_buffer(&self.colours, 0, &colours[..n]);
    }

    /// Uploads this frame's feature level: region frames with stretch and
    /// residual reach, and the upper spheres.
    pub fn set_pose(&mut self, gpu: &Gpu, def: &Deformed, neutral: &[Frame]) {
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
        let list: Vec<[f32; 4]> = def
            .residual_list()
            .iter()
            .map(|&(n, d)| [f32::from_bits(n), d.x, d.y, d.z])
            .collect();
        if list.len() > self.residual_capacity {
            // Rare (a pose combination with more residual samples than
            // before): a larger buffer and a new bind group.
            self.residual_capacity = list.len().next_power_of_two();
            self.gpu_bytes -= self.residuals.size();
            self.residuals = buffer(
                &gpu.device,
                "cut_residuals",
                16 * self.residual_capacity as u64,
                wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
            );
            self.gpu_bytes += self.residuals.size();
            self.cut_bind = cut_bind_group(
                &gpu.device,
                &self.cut_layout,
                &self.cut_buffers,
                &self.residuals,
            );
        }
        if !list.is_empty() {
            gpu.queue
                .write_buffer(&self.residuals, 0, bytemuck::cast_slice(&list));
        }
        self.residual_count = list.len() as u32;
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
            bytemuck::cast_slice(&[VERTICES_PER_SPLAT * n as u32, 1, 0, 0, n as u32, 0, 0, 0]),
        );
    }

    /// The splat count of a recent frame, without stalling: call once per
    /// frame after `render`; it starts a read of this frame's count when
    /// none is in flight and returns the latest that has arrived.
    pub fn recent_splat_count(&mut self, gpu: &Gpu) -> Option<u32> {
        use std::sync::atomic::Ordering;
        let capacity = self.splat_capacity;
        let r = &mut self.count_reader;
        match r.state.load(Ordering::Acquire) {
            0 => {
                let mut enc = gpu.device.create_command_encoder(&Default::default());
                enc.copy_buffer_to_buffer(&self.draw_args, 16, &r.staging, 0, 16);
                gpu.queue.submit([enc.finish()]);
                r.state.store(1, Ordering::Release);
                let state = r.state.clone();
                r.staging
                    .slice(..)
                    .map_async(wgpu::MapMode::Read, move |res| {
                        state.store(if res.is_ok() { 2 } else { 0 }, Ordering::Release);
                    });
            }
            2 => {
                if let Ok(view) = r.staging.slice(..).get_mapped_range() {
                    let word = |k: usize| {
                        u32::from_le_bytes(view[4 * k..4 * k + 4].try_into().expect("4 bytes"))
                    };
                    r.last = Some(clamp_counts(capacity, word(0), word(1)).iter().sum());
                }
                r.staging.unmap();
                r.state.store(0, Ordering::Release);
            }
            _ => {}
        }
        let _ = gpu.device.poll(wgpu::PollType::Poll);
        r.last
    }

    /// The nodes the last frame drew (for tests and tools: a read-back).
    pub fn read_cut(&self, gpu: &Gpu) -> Result<Vec<u32>, RenderError> {
        Ok(self.read_splats(gpu)?.iter().map(|s| s.node).collect())
    }

    /// How many splats the last frame drew by the raster draw and by the
    /// compute rasteriser (a read-back, outside any frame).
    pub fn read_counts(&self, gpu: &Gpu) -> Result<[u32; 2], RenderError> {
        let args = crate::read_buffer(gpu, &self.draw_args, 32)?;
        let word = |k: usize| u32::from_le_bytes(args[4 * k..4 * k + 4].try_into().expect("4"));
        Ok(clamp_counts(self.splat_capacity, word(4), word(5)))
    }

    /// The splats the last frame drew (a read-back, outside any frame):
    /// the large ones, then the small ones the compute rasteriser drew.
    pub fn read_splats(&self, gpu: &Gpu) -> Result<Vec<Splat>, RenderError> {
        let [large, small] = self.read_counts(gpu)?;
        let mut out = Vec::with_capacity((large + small) as usize);
        if large > 0 {
            let bytes = crate::read_buffer(gpu, &self.splats, large as u64 * SPLAT_BYTES)?;
            out.extend(bytemuck::pod_collect_to_vec::<u8, Splat>(&bytes));
        }
        if small > 0 {
            // The small list ends at the buffer's end: the last slot is
            // the first small splat.
            let from = (self.splat_capacity - small) as u64 * SPLAT_BYTES;
            let bytes =
                crate::read_buffer_from(gpu, &self.splats, from, small as u64 * SPLAT_BYTES)?;
            out.extend(
                bytemuck::pod_collect_to_vec::<u8, Splat>(&bytes)
                    .into_iter()
                    .rev(),
            );
        }
        Ok(out)
    }
}

/// The two ends of a splat list of `capacity` meet past the budget: the
/// large splats keep theirs, the small ones what is left.
fn clamp_counts(capacity: u32, large: u32, small: u32) -> [u32; 2] {
    let large = large.min(capacity);
    [large, small.min(capacity - large)]
}

/// What the CPU reference path uploads for node `i` at `sphere`.
pub fn splat_for(tree: &SplatTree, i: u32, sphere: (glam::Vec3, f32), colours: &[u8]) -> Splat {
    let normal = lianpu_anim::cut::node_normal(tree, &tree.node(i as usize));
    let snorm = |x: f32| ((x.clamp(-1.0, 1.0) * 127.0).round() as i8) as u8 as u32;
    let c = 4 * i as usize;
    Splat {
        sphere: sphere.0.extend(sphere.1).to_array(),
        normal: snorm(normal.x) | snorm(normal.y) << 8 | snorm(normal.z) << 16,
        colour: u32::from_le_bytes(colours[c..c + 4].try_into().expect("4 bytes")),
        node: i,
        _pad: 0,
    }
}
