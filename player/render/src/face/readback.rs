//! Reading back what the cut drew: the splat counts of a recent frame
//! without stalling (for the level-of-detail controller and the staff
//! screen), and the whole splat list outside a frame (tests, tools).

use super::records::{Splat, SPLAT_BYTES};
use super::Face;
use crate::error::RenderError;
use crate::gpu::Gpu;

/// What a frame drew: its splats, and how many of them were drawn
/// narrower than their spheres (`View::leaf_reach`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Drawn {
    pub splats: u32,
    pub narrowed: u32,
}

impl Face {
    /// What a recent frame drew, without stalling: call once per frame
    /// after `render`; it starts a read of this frame's counts when none
    /// is in flight and returns the latest that have arrived.
    pub fn recent_counts(&mut self, gpu: &Gpu) -> Option<Drawn> {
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
                    r.last = Some(Drawn {
                        splats: clamp_counts(capacity, word(0), word(1)).iter().sum(),
                        narrowed: word(2),
                    });
                }
                r.staging.unmap();
                r.state.store(0, Ordering::Release);
            }
            _ => {}
        }
        let _ = gpu.device.poll(wgpu::PollType::Poll);
        r.last
    }

    /// How many splats the last frame drew narrower than their spheres,
    /// for `View::leaf_reach` (a read-back, outside any frame).
    pub fn read_narrowed(&self, gpu: &Gpu) -> Result<u32, RenderError> {
        let args = crate::gpu::read_buffer(gpu, &self.draw_args, 32)?;
        Ok(u32::from_le_bytes(args[24..28].try_into().expect("4")))
    }

    /// The nodes the last frame drew (for tests and tools: a read-back).
    pub fn read_cut(&self, gpu: &Gpu) -> Result<Vec<u32>, RenderError> {
        Ok(self.read_splats(gpu)?.iter().map(|s| s.node).collect())
    }

    /// How many splats the last frame drew by the raster draw and by the
    /// compute rasteriser (a read-back, outside any frame).
    pub fn read_counts(&self, gpu: &Gpu) -> Result<[u32; 2], RenderError> {
        let args = crate::gpu::read_buffer(gpu, &self.draw_args, 32)?;
        let word = |k: usize| u32::from_le_bytes(args[4 * k..4 * k + 4].try_into().expect("4"));
        Ok(clamp_counts(self.splat_capacity, word(4), word(5)))
    }

    /// The splats the last frame drew (a read-back, outside any frame):
    /// the large ones, then the small ones the compute rasteriser drew.
    pub fn read_splats(&self, gpu: &Gpu) -> Result<Vec<Splat>, RenderError> {
        let [large, small] = self.read_counts(gpu)?;
        let mut out = Vec::with_capacity((large + small) as usize);
        if large > 0 {
            let bytes = crate::gpu::read_buffer(gpu, &self.splats, large as u64 * SPLAT_BYTES)?;
            out.extend(bytemuck::pod_collect_to_vec::<u8, Splat>(&bytes));
        }
        if small > 0 {
            // The small list ends at the buffer's end: the last slot is
            // the first small splat.
            let from = (self.splat_capacity - small) as u64 * SPLAT_BYTES;
            let bytes =
                crate::gpu::read_buffer_from(gpu, &self.splats, from, small as u64 * SPLAT_BYTES)?;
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
