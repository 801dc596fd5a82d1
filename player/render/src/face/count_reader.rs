//! The staging buffer and state of the splat counts read back without
//! stalling the frame (see `Face::recent_counts`).

use std::sync::Arc;

/// Reads the splat count back without waiting: a copy of the draw
/// arguments is mapped asynchronously and read a frame or more later.
pub(super) struct CountReader {
    pub staging: wgpu::Buffer,
    /// 0 idle, 1 copy submitted and mapping, 2 mapped (ready to read).
    pub state: Arc<std::sync::atomic::AtomicU8>,
    pub last: Option<super::readback::Drawn>,
}

impl CountReader {
    pub fn new(device: &wgpu::Device) -> CountReader {
        CountReader {
            staging: device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("splat_count"),
                size: 16,
                usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            }),
            state: Arc::new(std::sync::atomic::AtomicU8::new(0)),
            last: None,
        }
    }
}
