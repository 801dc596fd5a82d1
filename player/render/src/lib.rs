//! The splat renderer. Per frame the CPU computes the feature level (region
//! frames, stretch, the few thousand upper spheres, `lianpu_anim`); one
//! compute pass over every node deforms, culls and selects the level-of-
//! detail cut, appending survivors; one indirect draw renders them in the
//! chosen shape. Nothing is read back inside a frame. The same code draws
//! into a window's surface or into an offscreen texture.

mod dissolve;
mod face;
mod gpu;
mod over;
mod overlay;
mod renderer;
mod shape;
mod target;
mod text;

pub use dissolve::Dissolve;
pub use face::{splat_for, Face, FaceLayouts, FaceMemory, FacePlan, Source, Splat};
pub use gpu::{instance_descriptor, Gpu};
pub use overlay::Overlay;
pub use renderer::{Cut, Lighting, Renderer, SmallRaster, View, BACKGROUND, OFFSCREEN_FORMAT};
pub use shape::Shape;
pub use target::{Attachments, Target};
pub use text::{CpuText, TextBlock, TextLayer};

#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    #[error("no GPU adapter (on Debian, apt-get install mesa-vulkan-drivers libvulkan1 gives a software one): {0}")]
    NoAdapter(String),
    #[error("the GPU lacks a feature the renderer needs: {0}")]
    MissingFeature(String),
    #[error("the GPU refused a device: {0}")]
    Device(String),
    #[error("reading back from the GPU failed: {0}")]
    Readback(String),
    #[error("streaming a tree: {0}")]
    Stream(String),
    #[error(
        "the tree is too large for this GPU: its {what} need {} MiB, and {adapter} can bind {} MiB of them",
        mib(*needed),
        mib(*limit)
    )]
    TooLarge {
        what: &'static str,
        needed: u64,
        limit: u64,
        adapter: String,
    },
}

fn mib(bytes: u64) -> String {
    format!("{:.1}", bytes as f64 / (1024.0 * 1024.0))
}

pub(crate) fn read_buffer(
    gpu: &Gpu,
    src: &wgpu::Buffer,
    size: u64,
) -> Result<Vec<u8>, RenderError> {
    read_buffer_from(gpu, src, 0, size)
}

/// `size` bytes of `src` from byte `from`.
pub(crate) fn read_buffer_from(
    gpu: &Gpu,
    src: &wgpu::Buffer,
    from: u64,
    size: u64,
) -> Result<Vec<u8>, RenderError> {
    let staging = gpu.device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("readback"),
        size,
        usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    let mut enc = gpu.device.create_command_encoder(&Default::default());
    enc.copy_buffer_to_buffer(src, from, &staging, 0, size);
    gpu.queue.submit([enc.finish()]);
    map_read(gpu, &staging)
}

pub(crate) fn map_read(gpu: &Gpu, buf: &wgpu::Buffer) -> Result<Vec<u8>, RenderError> {
    let slice = buf.slice(..);
    let (tx, rx) = std::sync::mpsc::channel();
    slice.map_async(wgpu::MapMode::Read, move |r| {
        let _ = tx.send(r);
    });
    gpu.wait()?;
    rx.recv()
        .map_err(|e| RenderError::Readback(e.to_string()))?
        .map_err(|e| RenderError::Readback(e.to_string()))?;
    let out = slice
        .get_mapped_range()
        .map_err(|e| RenderError::Readback(e.to_string()))?
        .to_vec();
    buf.unmap();
    Ok(out)
}

#[cfg(test)]
mod layout_tests {
    //! The Rust structs uploaded to the GPU have the sizes naga gives the
    //! WGSL structs they mirror (the const assertions beside them pin the
    //! same numbers at compile time).
    use wgpu::naga;

    fn struct_sizes(source: &str) -> std::collections::HashMap<String, u32> {
        let module = naga::front::wgsl::parse_str(source).expect("the shader parses");
        let mut layouter = naga::proc::Layouter::default();
        layouter
            .update(module.to_ctx())
            .expect("the layout is computed");
        module
            .types
            .iter()
            .filter_map(|(h, t)| t.name.clone().map(|n| (n, layouter[h].size)))
            .collect()
    }

    #[test]
    fn uploaded_structs_match_their_wgsl() {
        use std::mem::size_of;
        let cut = struct_sizes(include_str!("cut.wgsl"));
        assert_eq!(
            cut["Uniforms"] as usize,
            size_of::<crate::face::records::CutUniforms>()
        );
        assert_eq!(cut["Splat"] as usize, size_of::<crate::face::Splat>());
        assert_eq!(
            cut["Frontier"] as usize,
            size_of::<crate::face::records::FrontierState>()
        );
        assert_eq!(cut["DrawArgs"] as usize, 4 * crate::face::DRAW_ARGS.len());
        let draw = struct_sizes(&crate::renderer::modules::SPLAT.concat());
        assert_eq!(
            draw["Uniforms"] as usize,
            size_of::<crate::face::DrawUniforms>()
        );
        assert_eq!(draw["Splat"] as usize, size_of::<crate::face::Splat>());
        let raster = struct_sizes(&crate::renderer::modules::RASTER.concat());
        assert_eq!(raster["Counts"] as usize, 4 * crate::face::DRAW_ARGS.len());
    }

    /// Each bound variable of `source`: name to (group, binding).
    fn bindings(source: &str) -> std::collections::HashMap<String, (u32, u32)> {
        let module = naga::front::wgsl::parse_str(source).expect("the shader parses");
        module
            .global_variables
            .iter()
            .filter_map(|(_, g)| Some((g.name.clone()?, g.binding.as_ref()?)))
            .map(|(name, b)| (name, (b.group, b.binding)))
            .collect()
    }

    #[test]
    fn named_bindings_are_where_the_shaders_bind_them() {
        use crate::face::binding_names::{IN_CUT, IN_DRAW};
        let cut = bindings(include_str!("cut.wgsl"));
        for (group, binding, name) in IN_CUT {
            assert_eq!(cut.get(name), Some(&(group, binding)), "cut.wgsl {name}");
        }
        assert_eq!(cut.len(), IN_CUT.len(), "cut.wgsl binds {cut:?}");
        use crate::renderer::modules;
        use crate::target::binding::*;
        for (module, parts, own) in [
            ("splat", &modules::SPLAT[..], &IN_SPLAT[..]),
            ("raster", &modules::RASTER, &IN_RASTER),
            ("raster64", &modules::RASTER64, &IN_RASTER64),
            ("raster_gauss", &modules::RASTER_GAUSS, &IN_RASTER_GAUSS),
        ] {
            let found = bindings(&parts.concat());
            let face = if module == "splat" {
                &IN_DRAW[..2]
            } else {
                &IN_DRAW[..]
            };
            for &(group, binding, name) in face.iter().chain(own) {
                assert_eq!(found.get(name), Some(&(group, binding)), "{module}: {name}");
            }
            assert_eq!(
                found.len(),
                face.len() + own.len(),
                "{module} binds {found:?}"
            );
        }
    }
}
