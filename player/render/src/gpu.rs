//! The device and queue, and what happens when they fail: uncaptured
//! errors are logged and counted instead of aborting, and a lost device is
//! flagged so the player can build a new one and go on.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;

use crate::error::RenderError;

#[derive(Default)]
struct Health {
    lost: AtomicBool,
    errors: AtomicU64,
}

pub struct Gpu {
    pub instance: wgpu::Instance,
    pub adapter: wgpu::Adapter,
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
    pub adapter_info: wgpu::AdapterInfo,
    health: Arc<Health>,
}

/// What the compute rasteriser's one-pass way needs (`SmallRaster`);
/// asked for where the adapter has it, never required.
pub const ATOMICS_64: wgpu::Features =
    wgpu::Features::SHADER_INT64.union(wgpu::Features::SHADER_INT64_ATOMIC_MIN_MAX);

/// Vulkan, Metal or DX12 (GL lacks what the cut needs and its probe only
/// logs errors); `WGPU_BACKEND` still overrides.
pub fn instance_descriptor(
    display: Option<Box<dyn wgpu::wgt::WgpuHasDisplayHandle>>,
) -> wgpu::InstanceDescriptor {
    let mut d = wgpu::InstanceDescriptor::new_without_display_handle();
    d.backends = wgpu::Backends::PRIMARY;
    if let Some(display) = display {
        d = d.with_display_handle(display);
    }
    d.with_env()
}

impl Gpu {
    /// A device for offscreen work (tests, tools, benchmarks).
    pub fn new() -> Result<Gpu, RenderError> {
        let instance = wgpu::Instance::new(instance_descriptor(None));
        Gpu::with_instance(instance, None)
    }

    /// A device on `instance` that can present to `surface` when given.
    pub fn with_instance(
        instance: wgpu::Instance,
        surface: Option<&wgpu::Surface<'_>>,
    ) -> Result<Gpu, RenderError> {
        Gpu::open(instance, surface, |limits| limits)
    }

    /// An offscreen device that binds at most `bytes` in one storage
    /// buffer, as a smaller GPU would (tests of what does not fit).
    pub fn with_binding_limit(bytes: u64) -> Result<Gpu, RenderError> {
        let instance = wgpu::Instance::new(instance_descriptor(None));
        Gpu::open(instance, None, |limits| wgpu::Limits {
            max_storage_buffer_binding_size: limits.max_storage_buffer_binding_size.min(bytes),
            ..limits
        })
    }

    fn open(
        instance: wgpu::Instance,
        surface: Option<&wgpu::Surface<'_>>,
        limits: impl FnOnce(wgpu::Limits) -> wgpu::Limits,
    ) -> Result<Gpu, RenderError> {
        let adapter = pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
            compatible_surface: surface,
            ..Default::default()
        }))
        .map_err(|e| RenderError::NoAdapter(e.to_string()))?;
        let info = adapter.get_info();
        let needed =
            wgpu::DownlevelFlags::COMPUTE_SHADERS | wgpu::DownlevelFlags::INDIRECT_EXECUTION;
        let has = adapter.get_downlevel_capabilities().flags;
        if !has.contains(needed) {
            return Err(RenderError::MissingFeature(format!(
                "{} lacks {:?}",
                info.name,
                needed - has
            )));
        }
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("lianpu"),
            // Timestamps for the bench's per-pass times, where the adapter has them.
            required_features: adapter.features() & (ATOMICS_64 | wgpu::Features::TIMESTAMP_QUERY),
            required_limits: limits(adapter.limits()),
            ..Default::default()
        }))
        .map_err(|e| RenderError::Device(e.to_string()))?;
        let health = Arc::new(Health::default());
        let h = health.clone();
        device.on_uncaptured_error(Arc::new(move |e: wgpu::Error| {
            h.errors.fetch_add(1, Ordering::Relaxed);
            tracing::error!("GPU error: {e}");
        }));
        let h = health.clone();
        device.set_device_lost_callback(move |reason, message| {
            h.lost.store(true, Ordering::Relaxed);
            tracing::error!("GPU device lost ({reason:?}): {message}");
        });
        Ok(Gpu {
            instance,
            adapter,
            device,
            queue,
            adapter_info: info,
            health,
        })
    }

    /// The device can keep depth and colour in one 64-bit atomic.
    pub fn has_atomics_64(&self) -> bool {
        self.device.features().contains(ATOMICS_64)
    }

    /// The device can time passes (`PassTimer`).
    pub fn has_timestamps(&self) -> bool {
        self.device
            .features()
            .contains(wgpu::Features::TIMESTAMP_QUERY)
    }

    /// The device is gone (driver reset, GPU removed): rebuild everything
    /// on a new `Gpu`.
    pub fn is_lost(&self) -> bool {
        self.health.lost.load(Ordering::Relaxed)
    }

    /// GPU validation or out-of-memory errors so far (each is logged).
    pub fn error_count(&self) -> u64 {
        self.health.errors.load(Ordering::Relaxed)
    }

    /// Waits for the GPU to finish all submitted work.
    pub fn wait(&self) -> Result<(), RenderError> {
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map(|_| ())
            .map_err(|e| RenderError::Readback(e.to_string()))
    }
}

/// `size` bytes of `src` from its start, read back (waits for the GPU).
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
