//! Holding the frame rate (QSplat's controller): after every frame, coarsen
//! the level-of-detail threshold fast when the frame was late, refine it
//! slowly when there was time to spare, and never draw more splats than a
//! hard budget. Animation time is never slowed to catch up.
//!
//! The kiosk's controller is graceful (`LodConfig::graceful`): when frames
//! are slow it first draws the face at a lower resolution (upscaled with a
//! good filter), down to half, and only then coarsens the threshold, never
//! past splats of about 3 px on screen; when time is spare, detail comes
//! back first, then resolution. A face drawn smaller stays a face; splats
//! of 20 px are blobs.
//!
//! The threshold cannot shrink a sample: a pack whose samples are large
//! for their spacing (within the format's reach, FORMAT.md) fills the same
//! area at any threshold. So at the coarsest threshold the controller
//! narrows the samples (`leaf_reach`: none drawn wider than that many
//! times its region's spacing), down to `min_leaf_reach`, where a
//! well-made face's samples are all but untouched (theirs are about 1.1
//! times, a few up to 9); what a frame may fill is then bounded by the
//! face's own area whatever the pack holds. It is the first thing given
//! back when time is spare.

#[derive(Clone, Copy, Debug)]
pub struct LodConfig {
    /// The frame interval to hold, seconds (1/60 for 60 frames per second).
    pub interval: f32,
    /// Threshold bounds in pixels: finest and coarsest allowed.
    pub min_px: f32,
    pub max_px: f32,
    /// Refine when a frame took less than this share of the interval.
    pub refine_below: f32,
    /// Per-frame refinement step (threshold divided by it).
    pub refine_step: f32,
    pub splat_budget: u32,
    /// The lowest render resolution, as a share of the picture's width and
    /// height (1: never lowered).
    pub min_scale: f32,
    /// The largest splat on screen, in the picture's pixels: the threshold
    /// in the render's pixels is at most this times the scale (unless the
    /// hard splat budget needs more).
    pub max_screen_px: f32,
    /// No sample is drawn wider than this many times its region's spacing
    /// while frames are on time (the format's own limit: no narrowing of
    /// a valid pack)...
    pub leaf_reach: f32,
    /// ...and when frames are slow at the coarsest threshold it comes down
    /// as far as this.
    pub min_leaf_reach: f32,
}

impl LodConfig {
    /// The samples' reach while frames are on time (never below the
    /// narrowest).
    fn widest_reach(&self) -> f32 {
        self.leaf_reach.max(self.min_leaf_reach)
    }

    pub fn for_rate(frames_per_second: f32, splat_budget: u32) -> LodConfig {
        LodConfig {
            interval: 1.0 / frames_per_second,
            min_px: 0.5,
            max_px: 64.0,
            refine_below: 0.6,
            refine_step: 1.02,
            splat_budget,
            min_scale: 1.0,
            max_screen_px: 64.0,
            leaf_reach: lianpu_format::reach::LEAF_REACH,
            min_leaf_reach: MIN_LEAF_REACH,
        }
    }

    /// The kiosk's: resolution first (down to `min_scale`; 0.5 by
    /// default), splats no larger than `max_screen_px` (3) on screen.
    pub fn graceful(
        frames_per_second: f32,
        splat_budget: u32,
        min_scale: f32,
        max_screen_px: f32,
    ) -> LodConfig {
        LodConfig {
            min_scale,
            max_screen_px,
            ..LodConfig::for_rate(frames_per_second, splat_budget)
        }
    }
}

/// Render scales are steps of this (so that a changing scale does not make
/// a new render target every frame).
pub const SCALE_STEP: f32 = 1.0 / 16.0;
/// Per-frame step of the scale when time is spare.
const SCALE_UP: f32 = 1.01;
/// Per-frame step of the samples' reach when time is spare: an area 10%
/// larger a frame, so a pack that needs the limit meets it again after a
/// few frames of slack rather than at once.
const REACH_UP: f32 = 1.05;
/// The narrowest reach: three times the spacing. A sample of a well-made
/// face is about 1.1 times its region's spacing (99% under 4.3); drawn
/// narrower than about 1.5 the surface shows holes.
pub const MIN_LEAF_REACH: f32 = 3.0;

/// Splats below this size cost by their number, not their area.
const FILL_BOUND_PX: f32 = 4.0;
/// The learned cap loosens by this factor per frame.
const CAP_RELAX: f32 = 1.002;
/// The share of the splat list a cut may fill. Each refining step adds
/// about 4% more splats, a pose can add more, and the count read back is
/// a frame or two old: this leaves room for all three.
const ROOM_SHARE: f32 = 0.8;

#[derive(Clone, Debug)]
pub struct LodController {
    pub config: LodConfig,
    threshold_px: f32,
    /// The last coarsening step for lateness: (threshold before, frame
    /// seconds before). Where filling pixels dominates (a software
    /// rasteriser), larger splats can cost more than they save; when a
    /// step made frames slower, the threshold before it becomes the cap.
    last_coarsening: Option<(f32, f32)>,
    /// The learned cap (at most `config.max_px`).
    cap_px: f32,
    /// The render resolution's share of the picture's.
    scale: f32,
    /// How wide a sample may be drawn, in its region's spacings.
    leaf_reach: f32,
}

impl LodController {
    pub fn new(config: LodConfig, start_px: f32) -> LodController {
        LodController {
            threshold_px: start_px.clamp(config.min_px, config.max_px),
            last_coarsening: None,
            cap_px: config.max_px,
            scale: 1.0,
            leaf_reach: config.widest_reach(),
            config,
        }
    }

    /// The render resolution as a share of the picture's, in steps of
    /// `SCALE_STEP`.
    pub fn scale(&self) -> f32 {
        ((self.scale / SCALE_STEP).round() * SCALE_STEP).clamp(SCALE_STEP, 1.0)
    }

    /// The threshold's largest value: splats of `max_screen_px` on screen.
    fn screen_cap(&self) -> f32 {
        self.config.max_screen_px * self.scale()
    }

    pub fn threshold_px(&self) -> f32 {
        self.threshold_px
    }

    /// How wide a sample may be drawn, in its region's spacings.
    pub fn leaf_reach(&self) -> f32 {
        self.leaf_reach
    }

    /// Whether samples are narrowed below the configured reach: frames
    /// were slow at the coarsest threshold.
    pub fn narrows(&self) -> bool {
        self.leaf_reach < self.config.widest_reach()
    }

    /// The coarsest threshold worth using, as learned so far.
    pub fn cap_px(&self) -> f32 {
        self.cap_px
    }

    /// Feeds back one frame: how long it took to render, and how many
    /// splats it drew. Returns the threshold for the next frame.
    pub fn update(&mut self, frame_seconds: f32, splats: u32) -> f32 {
        self.update_within(frame_seconds, splats, u32::MAX)
    }

    /// As `update`, for a renderer whose splat list holds `room` splats.
    /// A cut that fills the list keeps whichever splats the GPU's atomics
    /// put first, a different set each frame (a face that flickers), so
    /// the budget stays a margin under the room.
    pub fn update_within(&mut self, frame_seconds: f32, splats: u32, room: u32) -> f32 {
        let c = self.config;
        let before_px = self.threshold_px;
        let budget = c.splat_budget.min((room as f32 * ROOM_SHARE) as u32);
        let load = frame_seconds / c.interval;
        if let Some((from_px, from_s)) = self.last_coarsening.take() {
            // Only splats of several pixels can cost more by their size;
            // below that a slower frame is noise or a busier pose.
            if frame_seconds > from_s * 1.1
                && from_px >= FILL_BOUND_PX
                && from_px < self.threshold_px
            {
                self.cap_px = from_px;
                self.threshold_px = from_px;
            }
        }
        // A cap learned from one scene must not bind forever.
        self.cap_px = (self.cap_px * CAP_RELAX).min(c.max_px);
        if splats > budget {
            // Splat count grows about as 1 / threshold^2. The budget is
            // hard: it overrides the learned cap.
            self.threshold_px *= (splats as f32 / budget.max(1) as f32).sqrt().max(1.05);
            return self.clamp(c.max_px);
        }
        if load > 1.0 {
            if self.scale > c.min_scale {
                // Fewer pixels first: the pixel count falls as the scale
                // squared, so a frame `load` times too slow asks for the
                // scale over its square root.
                self.scale = (self.scale / load.sqrt().clamp(1.02, 1.25)).max(c.min_scale);
            } else if self.threshold_px < self.cap_px.min(self.screen_cap()) * 0.999 {
                let from = self.threshold_px;
                self.threshold_px *= load.sqrt().clamp(1.05, 2.0);
                if self.threshold_px.min(self.cap_px) > from {
                    self.last_coarsening = Some((from, frame_seconds));
                }
            } else {
                // Coarsest already: what is left is the samples' own size.
                // The area falls as the width squared.
                self.leaf_reach =
                    (self.leaf_reach / load.sqrt().clamp(1.05, 4.0)).max(c.min_leaf_reach);
            }
        } else if load < c.refine_below {
            if self.narrows() {
                self.leaf_reach = (self.leaf_reach * REACH_UP).min(c.widest_reach());
            } else if self.threshold_px > c.min_px * c.refine_step || self.scale >= 1.0 {
                self.threshold_px /= c.refine_step;
            } else {
                self.scale = (self.scale * SCALE_UP).min(1.0);
            }
        }
        // A threshold the splat budget raised past the screen's cap comes
        // down as a refinement does, not at once: the next frame would be
        // over the budget again (a cut that jumps every frame).
        let screen_cap = self.screen_cap().max(before_px / c.refine_step);
        self.clamp(self.cap_px.min(screen_cap))
    }

    fn clamp(&mut self, max_px: f32) -> f32 {
        self.threshold_px = self.threshold_px.clamp(self.config.min_px, max_px);
        self.threshold_px
    }
}

/// Frame-time figures over a run: what the player records and reports.
/// Totals count every frame; quantiles are taken over a rolling window of
/// the latest frames, so nothing here grows with uptime (a kiosk runs for
/// months: a record per frame would be gigabytes).
#[derive(Clone, Debug)]
pub struct FrameStats {
    /// The latest frames (seconds, splats), oldest overwritten first.
    window: Vec<(f32, u32)>,
    capacity: usize,
    frames: u64,
    misses: u64,
}

/// A minute at 60 frames per second.
pub const DEFAULT_WINDOW: usize = 3600;

impl Default for FrameStats {
    fn default() -> FrameStats {
        FrameStats::with_window(DEFAULT_WINDOW)
    }
}

impl FrameStats {
    /// Quantiles over the latest `capacity` frames (at least one).
    pub fn with_window(capacity: usize) -> FrameStats {
        let capacity = capacity.max(1);
        FrameStats {
            window: Vec::with_capacity(capacity),
            capacity,
            frames: 0,
            misses: 0,
        }
    }

    /// A frame that took longer than `interval` missed its deadline.
    pub fn record(&mut self, frame_seconds: f32, splats: u32, interval: f32) {
        if self.window.len() < self.capacity {
            self.window.push((frame_seconds, splats));
        } else {
            let oldest = (self.frames % self.capacity as u64) as usize;
            self.window[oldest] = (frame_seconds, splats);
        }
        self.frames += 1;
        if frame_seconds > interval {
            self.misses += 1;
        }
    }

    /// Frames recorded since the start.
    pub fn frames(&self) -> usize {
        self.frames as usize
    }

    /// Deadline misses since the start.
    pub fn deadline_misses(&self) -> usize {
        self.misses as usize
    }

    /// Frames the quantiles are taken over (at most the window).
    pub fn window_len(&self) -> usize {
        self.window.len()
    }

    /// The q-quantile (0.5 median, 0.99 p99) of the window's frame times, seconds.
    pub fn frame_quantile(&self, q: f64) -> Option<f32> {
        let v: Vec<f32> = self.window.iter().map(|w| w.0).collect();
        quantile(&v, q)
    }

    pub fn splat_quantile(&self, q: f64) -> Option<u32> {
        let v: Vec<f32> = self.window.iter().map(|w| w.1 as f32).collect();
        quantile(&v, q).map(|x| x as u32)
    }
}

/// The `q` quantile of `v` (the nearest rank), None when it is empty.
pub fn quantile(v: &[f32], q: f64) -> Option<f32> {
    if v.is_empty() {
        return None;
    }
    let mut s = v.to_vec();
    s.sort_by(f32::total_cmp);
    let i = ((s.len() - 1) as f64 * q.clamp(0.0, 1.0)).round() as usize;
    Some(s[i])
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A renderer whose frame time is fill-bound: splats ~ k / threshold^2,
    /// each costing `cost` seconds.
    fn frame(threshold: f32, k: f32, cost: f32) -> (f32, u32) {
        let splats = (k / (threshold * threshold)).min(4.0e6);
        (splats * cost, splats as u32)
    }

    fn run(ctl: &mut LodController, stats: &mut FrameStats, frames: usize, k: f32, cost: f32) {
        for _ in 0..frames {
            let (t, s) = frame(ctl.threshold_px(), k, cost);
            stats.record(t, s, ctl.config.interval);
            ctl.update(t, s);
        }
    }

    #[test]
    fn holds_the_rate_then_refines_when_the_load_drops() {
        let mut ctl = LodController::new(LodConfig::for_rate(20.0, 2_000_000), 0.5);
        // 1 M splats at 1 px cost 0.2 s: five times too slow at the start.
        let mut settle = FrameStats::default();
        run(&mut ctl, &mut settle, 40, 1.0e6, 2.0e-7);
        let mut held = FrameStats::default();
        run(&mut ctl, &mut held, 400, 1.0e6, 2.0e-7);
        assert!(
            held.deadline_misses() * 100 < held.frames() * 5,
            "{} misses in {} frames",
            held.deadline_misses(),
            held.frames()
        );
        assert!(
            held.frame_quantile(0.5).unwrap() > 0.5 * ctl.config.interval,
            "the controller gave away too much detail"
        );
        let coarse = ctl.threshold_px();
        // The load drops (a lighter scene): detail comes back.
        run(&mut ctl, &mut FrameStats::default(), 400, 1.0e5, 2.0e-7);
        assert!(
            ctl.threshold_px() < coarse * 0.5,
            "threshold stayed at {} (was {coarse})",
            ctl.threshold_px()
        );
    }

    #[test]
    fn coarsening_stops_where_it_no_longer_helps() {
        // A fill-bound renderer: below 8 px the splat count costs, above
        // it the size of the splats does.
        let cost = |t: f32| 0.02 + 0.2 / (t * t) + 0.002 * t * t;
        let mut ctl = LodController::new(LodConfig::for_rate(20.0, 4_000_000), 1.0);
        for _ in 0..200 {
            let t = ctl.threshold_px();
            ctl.update(cost(t), 1000);
        }
        let t = ctl.threshold_px();
        assert!(ctl.cap_px() < 64.0, "learned no cap");
        assert!(
            cost(t) < 2.0 * cost(3.2),
            "settled at {t} px costing {} s; the best is {} s",
            cost(t),
            cost(3.2)
        );
    }

    #[test]
    fn the_splat_budget_is_hard() {
        let mut ctl = LodController::new(LodConfig::for_rate(60.0, 100_000), 0.5);
        let mut stats = FrameStats::default();
        // Cheap splats (never late), but far too many of them.
        run(&mut ctl, &mut stats, 200, 1.0e6, 1.0e-12);
        let (_, s) = frame(ctl.threshold_px(), 1.0e6, 1.0e-12);
        assert!(s <= 110_000, "{s} splats over a budget of 100,000");
    }

    #[test]
    fn a_cut_never_fills_the_splat_list() {
        // The budget is far above what the list holds; splats are cheap.
        let mut ctl = LodController::new(LodConfig::for_rate(60.0, 4_000_000), 0.5);
        let room = 50_000;
        let wanted = |t: f32, pose: f32| (1.0e6 * pose / (t * t)) as u32;
        // The count arrives two frames late, as a GPU read-back does.
        let mut counts = std::collections::VecDeque::from([0, 0]);
        let mut full = 0;
        for f in 0..600 {
            // A mouth opening and closing: 10% more splats and back.
            let pose = 1.0 + 0.1 * (f as f32 * 0.05).sin().abs();
            let want = wanted(ctl.threshold_px(), pose);
            if f >= 100 && want >= room {
                full += 1;
            }
            counts.push_back(want.min(room));
            ctl.update_within(1.0e-3, counts.pop_front().unwrap(), room);
        }
        assert_eq!(full, 0, "{full} of 500 frames filled the list");
        assert!(
            wanted(ctl.threshold_px(), 1.0) > room / 2,
            "the controller gave away too much detail: {} px",
            ctl.threshold_px()
        );
    }

    #[test]
    fn a_slow_device_lowers_the_resolution_before_the_detail() {
        let mut ctl = LodController::new(LodConfig::graceful(60.0, 4_000_000, 0.5, 3.0), 1.0);
        // Far too slow whatever is done (a loaded software rasteriser).
        for _ in 0..40 {
            ctl.update(0.1, 50_000);
            let cap = ctl.config.max_screen_px * ctl.scale();
            assert!(
                ctl.threshold_px() <= cap + 1e-6,
                "{} px past {cap}",
                ctl.threshold_px()
            );
            if ctl.scale() > ctl.config.min_scale {
                assert!(ctl.threshold_px() <= 1.0, "coarsened before the scale fell");
            }
        }
        assert_eq!(ctl.scale(), 0.5);
        // On screen the largest splat is 3 px: 1.5 px of a half-size render.
        assert!(
            (ctl.threshold_px() - 1.5).abs() < 1e-4,
            "{}",
            ctl.threshold_px()
        );
        // Time to spare: detail comes back first, then the resolution.
        let mut scale_rose_at = None;
        for f in 0..2000 {
            ctl.update(0.001, 50_000);
            if scale_rose_at.is_none() && ctl.scale() > 0.5 {
                scale_rose_at = Some(f);
                assert!(
                    ctl.threshold_px() <= 0.51,
                    "the scale rose at {} px",
                    ctl.threshold_px()
                );
            }
        }
        assert!(scale_rose_at.is_some());
        assert_eq!(ctl.scale(), 1.0);
    }

    /// A frame of 20,000 samples each `reach` times their spacing of
    /// 4 px in the picture (larger than any threshold, so the cut does not
    /// shrink them) over a cut of 2e4 / threshold^2 splats: seconds.
    fn wide_samples(ctl: &LodController, reach: f32) -> f32 {
        let t = ctl.threshold_px();
        let drawn = 4.0 * reach.min(ctl.leaf_reach()) * ctl.scale();
        2.0e4 / (t * t) * 1e-6 + 2.0e4 * drawn * drawn * 2e-8
    }

    #[test]
    fn samples_wider_than_the_coarsest_threshold_are_narrowed_until_the_rate_holds() {
        let config = LodConfig::graceful(30.0, 4_000_000, 0.5, 3.0);
        let run = |config: LodConfig| {
            let mut ctl = LodController::new(config, 1.0);
            for _ in 0..60 {
                let t = wide_samples(&ctl, 8.0);
                ctl.update(t, 20_000);
            }
            ctl
        };
        let ctl = run(config);
        let t = wide_samples(&ctl, 8.0);
        assert!(
            t <= config.interval,
            "{:.0} ms a frame after 60 frames",
            t * 1e3
        );
        assert!(ctl.narrows());
        assert!(ctl.leaf_reach() >= MIN_LEAF_REACH);
        // Without narrowing, the coarsest threshold and half the
        // resolution still leave the samples 16 px wide.
        let unbounded = run(LodConfig {
            leaf_reach: f32::INFINITY,
            ..config
        });
        assert!(wide_samples(&unbounded, 8.0) > 2.0 * config.interval);
        // When time is spare the width comes back before the detail does.
        let mut ctl = ctl;
        let (threshold, reach) = (ctl.threshold_px(), ctl.leaf_reach());
        for _ in 0..5 {
            ctl.update(0.1 * config.interval, 20_000);
        }
        assert!(ctl.leaf_reach() > reach * 1.2);
        assert_eq!(ctl.threshold_px(), threshold);
    }

    #[test]
    fn a_long_run_keeps_a_bounded_window() {
        let mut s = FrameStats::with_window(100);
        // 10,000 slow frames, then 100 fast ones: the window holds only the
        // fast ones, the totals hold all.
        for _ in 0..10_000 {
            s.record(0.1, 5, 0.05);
        }
        for _ in 0..100 {
            s.record(0.01, 7, 0.05);
        }
        assert_eq!(s.frames(), 10_100);
        assert_eq!(s.deadline_misses(), 10_000);
        assert_eq!(s.window_len(), 100);
        assert_eq!(s.frame_quantile(1.0), Some(0.01));
        assert_eq!(s.splat_quantile(0.0), Some(7));
        assert!(s.window.capacity() <= 100, "the window outgrew its size");
    }

    #[test]
    fn quantiles() {
        let mut s = FrameStats::default();
        for i in 1..=100 {
            s.record(i as f32 / 1000.0, i, 0.05);
        }
        assert_eq!(s.frame_quantile(0.5), Some(0.051));
        assert_eq!(s.frame_quantile(0.99), Some(0.099));
        assert_eq!(s.deadline_misses(), 50);
        assert_eq!(s.splat_quantile(1.0), Some(100));
    }
}
