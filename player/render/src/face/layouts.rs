//! The bind group layouts of a face's buffers: what the cut, its frontier
//! steps and the draw bind. The renderer builds its pipelines on them and
//! each face its bind groups, so one set serves every face.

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

pub struct FaceLayouts {
    /// cut.wgsl's group 0: the uniforms, the tree, the pose, the splat
    /// list, the draw arguments, the frontier state, the residuals.
    pub(crate) cut: wgpu::BindGroupLayout,
    /// cut.wgsl's `visit` group 1: the frontier read and the one written.
    pub(crate) frontier: wgpu::BindGroupLayout,
    /// cut.wgsl's `advance` group 1: the next dispatch's size.
    pub(crate) advance: wgpu::BindGroupLayout,
    /// splat_common.wgsl's group 0: the uniforms, the splat list and its
    /// counts, for the draw and the compute rasteriser alike.
    pub(crate) draw: wgpu::BindGroupLayout,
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
        let e = storage_entry;
        let vf = wgpu::ShaderStages::VERTEX_FRAGMENT;
        let v = wgpu::ShaderStages::VERTEX;
        FaceLayouts {
            cut: layout(
                "cut",
                &[
                    e(0, c, ro),
                    e(1, c, ro),
                    e(2, c, ro),
                    e(3, c, ro),
                    e(4, c, ro),
                    e(5, c, ro),
                    e(6, c, rw),
                    e(7, c, rw),
                    e(8, c, rw),
                    e(9, c, ro),
                ],
            ),
            frontier: layout("frontier", &[e(0, c, ro), e(1, c, rw)]),
            advance: layout("advance", &[e(2, c, rw)]),
            draw: layout("draw", &[e(0, vf | c, ro), e(1, v | c, ro), e(2, c, ro)]),
        }
    }
}
