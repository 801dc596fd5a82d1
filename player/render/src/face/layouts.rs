//! The bind group layouts of a face's buffers: what the cut, its frontier
//! steps and the draw bind. The renderer builds its pipelines on them and
//! each face its bind groups, so one set serves every face.

/// Where each buffer a face binds sits, named as the WGSL variable that
/// reads it (the Rust field and the GPU label carry the same name). The
/// crate's layout tests check each against the shaders.
pub(crate) mod binding {
    // cut.wgsl, group 0, for both entry points.
    pub const CUT_UNIFORMS: u32 = 0;
    pub const CUT_NODES: u32 = 1;
    pub const CUT_FIRST_CHILD: u32 = 2;
    pub const CUT_REGIONS: u32 = 3;
    pub const CUT_UPPER: u32 = 4;
    pub const CUT_COLOURS: u32 = 5;
    pub const CUT_SPLATS: u32 = 6;
    pub const CUT_DRAW_ARGS: u32 = 7;
    pub const CUT_FRONTIER: u32 = 8;
    pub const CUT_RESIDUALS: u32 = 9;
    // The node records' further chunks (`cut_nodes` is the first).
    pub const CUT_NODES_1: u32 = 10;
    pub const CUT_NODES_2: u32 = 11;
    pub const CUT_NODES_3: u32 = 12;
    // cut.wgsl, group 1: `visit` reads one frontier and writes the other
    // (the face's `frontier_a` and `frontier_b` by turns); `advance` sizes
    // the next dispatch.
    pub const FRONTIER_IN: u32 = 0;
    pub const FRONTIER_OUT: u32 = 1;
    pub const VISIT_GROUPS: u32 = 2;
    pub const DRAW_CHUNKS: u32 = 3;
    // splat_common.wgsl and raster.wgsl, group 0: the same splat list and
    // counts the cut wrote, read by the draw and the compute rasteriser.
    pub const DRAW_UNIFORMS: u32 = 0;
    pub const DRAW_SPLATS: u32 = 1;
    pub const DRAW_ARGS_IN_DRAW: u32 = 2;
    pub const DRAW_PAINT_FRAMES: u32 = 3;
    pub const DRAW_PAINT_LEFT: u32 = 4;
    pub const DRAW_PAINT_RIGHT: u32 = 5;
    pub const DRAW_PAINT_SAMPLER: u32 = 6;

    /// (group, binding, WGSL variable) in cut.wgsl.
    #[cfg(test)]
    pub const IN_CUT: [(u32, u32, &str); 17] = [
        (0, CUT_UNIFORMS, "cut_uniforms"),
        (0, CUT_NODES, "cut_nodes"),
        (0, CUT_FIRST_CHILD, "cut_first_child"),
        (0, CUT_REGIONS, "cut_regions"),
        (0, CUT_UPPER, "cut_upper"),
        (0, CUT_COLOURS, "cut_colours"),
        (0, CUT_SPLATS, "splats"),
        (0, CUT_DRAW_ARGS, "draw_args"),
        (0, CUT_FRONTIER, "cut_frontier"),
        (0, CUT_RESIDUALS, "cut_residuals"),
        (0, CUT_NODES_1, "cut_nodes_1"),
        (0, CUT_NODES_2, "cut_nodes_2"),
        (0, CUT_NODES_3, "cut_nodes_3"),
        (1, FRONTIER_IN, "frontier_in"),
        (1, FRONTIER_OUT, "frontier_out"),
        (1, VISIT_GROUPS, "visit_groups"),
        (1, DRAW_CHUNKS, "draw_chunks"),
    ];
    /// (group, binding, WGSL variable) of the face's own buffers in
    /// splat_common.wgsl with raster.wgsl.
    #[cfg(test)]
    pub const IN_DRAW: [(u32, u32, &str); 7] = [
        (0, DRAW_UNIFORMS, "draw_uniforms"),
        (0, DRAW_SPLATS, "splats"),
        (0, DRAW_ARGS_IN_DRAW, "draw_args"),
        (0, DRAW_PAINT_FRAMES, "paint_frames"),
        (0, DRAW_PAINT_LEFT, "paint_left"),
        (0, DRAW_PAINT_RIGHT, "paint_right"),
        (0, DRAW_PAINT_SAMPLER, "paint_sampler"),
    ];
}

/// A storage buffer at `binding`, seen by `visibility`.
pub(crate) fn storage_entry(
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

fn texture_entry(binding: u32, visibility: wgpu::ShaderStages) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility,
        ty: wgpu::BindingType::Texture {
            sample_type: wgpu::TextureSampleType::Float { filterable: true },
            view_dimension: wgpu::TextureViewDimension::D2,
            multisampled: false,
        },
        count: None,
    }
}

pub struct FaceLayouts {
    /// cut.wgsl's group 0: the uniforms, the tree, the pose, the splat
    /// list, the draw arguments, the frontier state, the residuals.
    pub(crate) cut: wgpu::BindGroupLayout,
    /// cut.wgsl's `visit` group 1: the frontier read and the one written.
    pub(crate) frontier: wgpu::BindGroupLayout,
    /// cut.wgsl's `advance` group 1: the next dispatch's size and the
    /// draw's chunks.
    pub(crate) advance: wgpu::BindGroupLayout,
    /// splat_common.wgsl's group 0: the uniforms, the splat list and its
    /// counts, the paint frames and textures, for the draw and the compute
    /// rasteriser alike.
    pub(crate) draw: wgpu::BindGroupLayout,
    /// The texture a face without paint binds, and the paint sampler.
    pub(crate) paint: super::paint::PaintDefaults,
}

impl FaceLayouts {
    pub(crate) fn new(device: &wgpu::Device) -> FaceLayouts {
        use wgpu::BufferBindingType::Storage;
        let c = wgpu::ShaderStages::COMPUTE;
        let ro = Storage { read_only: true };
        let rw = Storage { read_only: false };
        let layout = |label, entries: &[wgpu::BindGroupLayoutEntry]| {
            device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                label: Some(label),
                entries,
            })
        };
        use binding::*;
        let e = storage_entry;
        let vf = wgpu::ShaderStages::VERTEX_FRAGMENT;
        let v = wgpu::ShaderStages::VERTEX;
        let f = wgpu::ShaderStages::FRAGMENT;
        FaceLayouts {
            cut: layout(
                "cut",
                &[
                    e(CUT_UNIFORMS, c, ro),
                    e(CUT_NODES, c, ro),
                    e(CUT_FIRST_CHILD, c, ro),
                    e(CUT_REGIONS, c, ro),
                    e(CUT_UPPER, c, ro),
                    e(CUT_COLOURS, c, ro),
                    e(CUT_SPLATS, c, rw),
                    e(CUT_DRAW_ARGS, c, rw),
                    e(CUT_FRONTIER, c, rw),
                    e(CUT_RESIDUALS, c, ro),
                    e(CUT_NODES_1, c, ro),
                    e(CUT_NODES_2, c, ro),
                    e(CUT_NODES_3, c, ro),
                ],
            ),
            frontier: layout("frontier", &[e(FRONTIER_IN, c, ro), e(FRONTIER_OUT, c, rw)]),
            advance: layout("advance", &[e(VISIT_GROUPS, c, rw), e(DRAW_CHUNKS, c, rw)]),
            draw: layout(
                "draw",
                &[
                    e(DRAW_UNIFORMS, vf | c, ro),
                    e(DRAW_SPLATS, v | c, ro),
                    e(DRAW_ARGS_IN_DRAW, c, ro),
                    e(DRAW_PAINT_FRAMES, v | c, ro),
                    texture_entry(DRAW_PAINT_LEFT, f | c),
                    texture_entry(DRAW_PAINT_RIGHT, f | c),
                    wgpu::BindGroupLayoutEntry {
                        binding: DRAW_PAINT_SAMPLER,
                        visibility: f | c,
                        ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Filtering),
                        count: None,
                    },
                ],
            ),
            paint: super::paint::PaintDefaults::new(device),
        }
    }
}
