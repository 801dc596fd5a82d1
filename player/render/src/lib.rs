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
pub use face::{splat_for, Face, FacePlan, Source, Splat};
pub use gpu::{instance_descriptor, Gpu};
pub use overlay::Overlay;
pub use renderer::{Cut, Lighting, Renderer, View, BACKGROUND, OFFSCREEN_FORMAT};
pub use shape::Shape;
pub use target::{Attachments, Target};
pub use text::{TextBlock, TextLayer};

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
