//! Where a frame's GPU time goes: a timestamp at the start and end of each
//! pass the frame encodes (WebGPU's pass timestamp writes), resolved in
//! the frame's own encoder and read back after it. For the bench; the
//! kiosk's frames carry none.

use std::cell::RefCell;

use crate::error::RenderError;
use crate::gpu::Gpu;

/// The most passes one frame encodes (cut, raster, two Gaussian draws, a
/// compute accumulation, the normalise), with room to spare.
const MAX_PASSES: u32 = 12;

/// One pass's GPU time in a frame.
#[derive(Clone, Debug, PartialEq)]
pub struct PassTime {
    pub pass: &'static str,
    pub ms: f64,
}

/// Timestamp queries for one frame at a time.
pub struct PassTimer {
    set: wgpu::QuerySet,
    resolved: wgpu::Buffer,
    staging: wgpu::Buffer,
    /// The passes of the frame being encoded, in order: pass i wrote
    /// queries 2i and 2i + 1.
    passes: RefCell<Vec<&'static str>>,
    ns_per_tick: f64,
}

impl PassTimer {
    /// None where the device has no timestamp queries.
    pub fn new(gpu: &Gpu) -> Option<PassTimer> {
        if !gpu.has_timestamps() {
            return None;
        }
        let bytes = 8 * 2 * MAX_PASSES as u64;
        let buffer = |label, usage| {
            gpu.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: bytes,
                usage,
                mapped_at_creation: false,
            })
        };
        Some(PassTimer {
            set: gpu.device.create_query_set(&wgpu::QuerySetDescriptor {
                label: Some("pass timestamps"),
                ty: wgpu::QueryType::Timestamp,
                count: 2 * MAX_PASSES,
            }),
            resolved: buffer(
                "pass timestamps resolved",
                wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC,
            ),
            staging: buffer(
                "pass timestamps read",
                wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            ),
            passes: RefCell::new(Vec::new()),
            ns_per_tick: gpu.queue.get_timestamp_period() as f64,
        })
    }

    /// The next pass's pair of queries, or None when the frame has used
    /// them all (that pass goes untimed).
    fn next(&self, pass: &'static str) -> Option<(u32, u32)> {
        let mut passes = self.passes.borrow_mut();
        let i = passes.len() as u32;
        (i < MAX_PASSES).then(|| {
            passes.push(pass);
            (2 * i, 2 * i + 1)
        })
    }

    pub(crate) fn compute(
        &self,
        pass: &'static str,
    ) -> Option<wgpu::ComputePassTimestampWrites<'_>> {
        self.next(pass)
            .map(|(a, b)| wgpu::ComputePassTimestampWrites {
                query_set: &self.set,
                beginning_of_pass_write_index: Some(a),
                end_of_pass_write_index: Some(b),
            })
    }

    pub(crate) fn render(&self, pass: &'static str) -> Option<wgpu::RenderPassTimestampWrites<'_>> {
        self.next(pass)
            .map(|(a, b)| wgpu::RenderPassTimestampWrites {
                query_set: &self.set,
                beginning_of_pass_write_index: Some(a),
                end_of_pass_write_index: Some(b),
            })
    }

    /// Resolves the frame's queries into the staging buffer, at the end of
    /// the frame's encoder.
    pub(crate) fn resolve(&self, enc: &mut wgpu::CommandEncoder) {
        let n = 2 * self.passes.borrow().len() as u32;
        if n == 0 {
            return;
        }
        enc.resolve_query_set(&self.set, 0..n, &self.resolved, 0);
        enc.copy_buffer_to_buffer(&self.resolved, 0, &self.staging, 0, 8 * n as u64);
    }

    /// The last frame's passes and their times (waits for the GPU), and
    /// the span from the first pass's start to the last one's end, which
    /// also holds the clears and copies between passes. Ready for the
    /// next frame after this.
    pub fn read(&self, gpu: &Gpu) -> Result<(Vec<PassTime>, f64), RenderError> {
        let passes = std::mem::take(&mut *self.passes.borrow_mut());
        if passes.is_empty() {
            return Ok((Vec::new(), 0.0));
        }
        let n = 2 * passes.len();
        let ticks: Vec<u64> = crate::gpu::map_read(gpu, &self.staging)?
            .chunks_exact(8)
            .map(|c| u64::from_le_bytes(c.try_into().expect("8 bytes")))
            .collect();
        let ms = |a: u64, b: u64| b.saturating_sub(a) as f64 * self.ns_per_tick / 1e6;
        let times = passes
            .iter()
            .enumerate()
            .map(|(i, &pass)| PassTime {
                pass,
                ms: ms(ticks[2 * i], ticks[2 * i + 1]),
            })
            .collect();
        Ok((times, ms(ticks[0], ticks[n - 1])))
    }
}
