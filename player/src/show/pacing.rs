//! Holding the frame rate: each frame's GPU time, measured from its start
//! to the GPU finishing it, feeds the LOD controller, which sets the
//! threshold the cut draws at; the splats drawn come back a frame or two
//! late, and every presented frame's time goes into the statistics. A slow
//! GPU first gets a smaller face to draw (the render scale), then a
//! coarser one, and at the coarsest narrower samples (a pack whose
//! samples are large for their spacing); the show says so once.

use std::sync::{Arc, Mutex};
use std::time::Instant;

use lianpu_anim::lod::{FrameStats, LodConfig, LodController};
use lianpu_kiosk::KioskConfig;
use lianpu_render::{Drawn, Face, Gpu};

/// The first frames compile pipelines and upload the tree: their time
/// says nothing about the load.
const WARM_UP_FRAMES: u64 = 5;

/// When a frame started, and how long it took once the GPU finished it.
type FrameWork = (Instant, Option<f32>);

pub struct Pacing {
    lod: LodController,
    /// Seconds from a frame's start to the GPU finishing it (the LOD
    /// controller's input), written by the GPU's completion callback.
    work: Arc<Mutex<Option<FrameWork>>>,
    frames_seen: u64,
    /// What the GPU last said it drew.
    drawn: Option<Drawn>,
    /// Whether the show has been told that splats are drawn narrower.
    said_narrowing: bool,
    pub stats: FrameStats,
}

impl Pacing {
    pub fn new(config: &KioskConfig, splat_budget: u32, start_threshold_px: f32) -> Pacing {
        let lod = LodConfig::graceful(
            config.frames_per_second,
            splat_budget,
            config.min_render_scale,
            config.max_splat_px,
        );
        Pacing {
            lod: LodController::new(lod, start_threshold_px),
            work: Arc::new(Mutex::new(None)),
            frames_seen: 0,
            drawn: None,
            said_narrowing: false,
            stats: FrameStats::default(),
        }
    }

    pub fn threshold_px(&self) -> f32 {
        self.lod.threshold_px()
    }

    /// The face's render resolution as a share of the frame's.
    pub fn scale(&self) -> f32 {
        self.lod.scale()
    }

    pub fn splats(&self) -> Option<u32> {
        self.drawn.map(|d| d.splats)
    }

    /// How wide a sample may be drawn, in its region's spacings.
    pub fn leaf_reach(&self) -> f32 {
        self.lod.leaf_reach()
    }

    /// The samples' reach where frames were slow enough to narrow them,
    /// and how many a recent frame drew narrower than their spheres.
    pub fn narrowing(&self) -> Option<(f32, u32)> {
        self.lod
            .narrows()
            .then(|| (self.lod.leaf_reach(), self.drawn.map_or(0, |d| d.narrowed)))
    }

    /// At a frame's start: feeds the controller the last frame the GPU
    /// finished, keeping the cut within `face`'s splat list.
    pub fn begin(&mut self, face: &Face) {
        let finished = self
            .work
            .lock()
            .ok()
            .and_then(|mut w| w.as_mut().and_then(|w| w.1.take()));
        if let Some(work) = finished.filter(|_| self.frames_seen > WARM_UP_FRAMES) {
            tracing::trace!("frame work {:.1} ms", work * 1000.0);
            let room = face.splat_room().unwrap_or(u32::MAX);
            self.lod
                .update_within(work, self.splats().unwrap_or(0), room);
        }
        self.frames_seen += 1;
    }

    /// Once the frame begun at `started` is submitted: times it to when
    /// the GPU finishes it.
    pub fn submitted(&self, gpu: &Gpu, started: Instant) {
        let work = self.work.clone();
        *work.lock().expect("not poisoned") = Some((started, None));
        gpu.queue.on_submitted_work_done(move || {
            if let Ok(mut w) = work.lock() {
                if let Some((t0, done)) = w.as_mut() {
                    *done = Some(t0.elapsed().as_secs_f32());
                }
            }
        });
    }

    /// At a frame's end: what `face` last said it drew. Returns what the
    /// show should tell staff, the first time splats were drawn narrower
    /// where the character's samples are `wide` for their spacing (a GPU
    /// too slow for a well-made pack narrows some samples too: the log
    /// says so, at info).
    pub fn end(&mut self, gpu: &Gpu, face: &mut Face, wide: bool) -> Option<String> {
        self.drawn = face.recent_counts(gpu).or(self.drawn);
        let (reach, narrowed) = self.narrowing()?;
        if self.said_narrowing || narrowed == 0 {
            return None;
        }
        self.said_narrowing = true;
        let line = format!(
            "frames were slow at the coarsest detail, so no sample is drawn wider than {reach:.1} \
             times its spacing ({narrowed} of {} splats were wider)",
            self.splats().unwrap_or(0)
        );
        if !wide {
            tracing::info!("{line}");
            return None;
        }
        Some(format!(
            "{line}: this pack's samples are large for their spacing; its export should be checked"
        ))
    }

    /// Records the time from the previous frame's presentation to this
    /// one's; whether it was late (missed its display refresh: later than
    /// one and a half intervals), and the splats it drew.
    pub fn presented(&mut self, seconds: f32) -> (bool, u32) {
        let late = self.lod.config.interval * 1.5;
        let splats = self.splats().unwrap_or(0);
        self.stats.record(seconds, splats, late);
        (seconds > late, splats)
    }
}
