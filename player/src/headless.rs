//! The show without a window: the same `Show`, drawn into an offscreen
//! target on a simulated clock (each frame advances one display interval,
//! however long it took), for soak runs, CI and machines with no display.
//! It samples the process's resident memory, open descriptors and the GPU
//! bytes the show holds, so growth over a long run shows as figures.

use std::sync::Arc;
use std::time::Instant;

use anyhow::Result;
use lianpu_anim::lod::FrameStats;
use lianpu_kiosk::{Action, KioskConfig};
use lianpu_render::{Gpu, Renderer, Target};
use serde::Serialize;

use crate::control::Control;
use crate::library::LoadedPack;
use crate::show::{Show, ShowOptions};

/// What the process holds at one moment.
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct Resources {
    /// Frames shown so far.
    pub frame: u64,
    /// Show time, seconds.
    pub show_seconds: f64,
    pub rss_bytes: u64,
    /// Of the RSS: heap and stacks (`RssAnon`), and mapped files such as
    /// the pack (`RssFile`: clean pages the kernel may drop).
    pub rss_anon_bytes: u64,
    pub rss_file_bytes: u64,
    /// What malloc counts, over all its arenas: bytes handed out and
    /// not yet freed, and freed bytes it keeps rather than returning. A
    /// leak grows the first; fragmentation or a new arena the second.
    pub malloc_in_use_bytes: u64,
    pub malloc_free_bytes: u64,
    pub threads: u64,
    pub open_fds: u64,
    /// Bytes of the GPU buffers and textures the show holds.
    pub gpu_bytes: u64,
}

/// This process's resident memory, from one read of `/proc/self/status`:
/// `VmRSS`, `RssAnon` and `RssFile` in bytes; 0 where `/proc` has none.
pub fn resident_bytes() -> [u64; 3] {
    let [rss, anon, file, _] = resident_bytes_and_threads();
    [rss, anon, file]
}

/// As `resident_bytes`, and this process's threads (each new one may
/// bring a malloc arena), from the same read.
pub fn resident_bytes_and_threads() -> [u64; 4] {
    let [rss, anon, file, threads] = status_fields(["VmRSS:", "RssAnon:", "RssFile:", "Threads:"]);
    [rss * 1024, anon * 1024, file * 1024, threads]
}

fn status_fields<const N: usize>(fields: [&str; N]) -> [u64; N] {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    fields.map(|field| {
        status
            .lines()
            .find(|l| l.starts_with(field))
            .and_then(|l| l.split_whitespace().nth(1)?.parse::<u64>().ok())
            .unwrap_or(0)
    })
}

/// malloc's bytes in use and freed-but-kept, `[0, 0]` where the C
/// library is not glibc.
pub fn malloc_bytes() -> [u64; 2] {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        // SAFETY: mallinfo2 only reads glibc's counters (taking each
        // arena's lock) and returns them by value.
        let info = unsafe { libc::mallinfo2() };
        [(info.uordblks + info.hblkhd) as u64, info.fordblks as u64]
    }
    #[cfg(not(all(target_os = "linux", target_env = "gnu")))]
    {
        [0, 0]
    }
}

/// Open file descriptors of this process; 0 where `/proc` has none.
pub fn open_fds() -> u64 {
    std::fs::read_dir("/proc/self/fd").map_or(0, |d| d.count() as u64)
}

pub struct HeadlessOptions {
    pub pack: Arc<LoadedPack>,
    pub config: KioskConfig,
    pub show: ShowOptions,
    pub size: (u32, u32),
    pub frames: u64,
    /// A visitor's action every this many frames (0: none), drawn from
    /// the actions a panel can send, with a fixed seed.
    pub action_every: u64,
    pub seed: u64,
    /// Sample resources every this many frames (0: only start and end).
    pub sample_every: u64,
    /// Packs imported while playing, and the import's notices.
    pub controls: Option<std::sync::mpsc::Receiver<Control>>,
    pub pack_source: String,
    /// A standing warning about whom packs are trusted from.
    pub trust_warning: Option<String>,
    pub metrics: Option<std::sync::Arc<crate::metrics::Metrics>>,
    /// Where the last frame is written as a PNG.
    pub picture: Option<std::path::PathBuf>,
}

#[derive(Debug, Default, Serialize)]
pub struct HeadlessReport {
    pub adapter: String,
    pub width: u32,
    pub height: u32,
    pub frames: u64,
    pub show_seconds: f64,
    pub wall_seconds: f64,
    pub actions: u64,
    pub character_switches: u64,
    pub median_ms: f32,
    pub p99_ms: f32,
    pub deadline_misses: u64,
    pub gpu_errors: u64,
    pub messages: u64,
    pub pack_switches: u64,
    /// The face's render resolution at the end and its lowest after the
    /// first second, as shares of the picture's.
    pub scale: f32,
    pub lowest_scale: f32,
    /// The LOD threshold at the end, in the face's render pixels, and the
    /// largest splat drawn on screen after the first second (the threshold
    /// over the scale), in the picture's.
    pub threshold_px: f32,
    pub largest_splat_px: f32,
    /// The narrowest the samples were drawn after the first second, in
    /// their regions' spacings (narrowed where frames were slow at the
    /// coarsest threshold).
    pub leaf_reach: f32,
    /// Frames drawn while a pack arrived (imported, then opened and
    /// verified, then its first character prepared), and the others.
    pub arriving: Phase,
    pub settled: Phase,
    pub samples: Vec<Resources>,
}

/// Wall-clock frame times over part of a run.
#[derive(Debug, Default, Serialize)]
pub struct Phase {
    pub frames: u64,
    /// Wall time of those frames.
    pub seconds: f64,
    pub median_ms: f32,
    pub p99_ms: f32,
    pub max_ms: f32,
    pub deadline_misses: u64,
}

impl Phase {
    fn of(stats: &FrameStats, seconds: f64) -> Phase {
        let ms = |q| stats.frame_quantile(q).unwrap_or(0.0) * 1000.0;
        Phase {
            frames: stats.frames() as u64,
            seconds,
            median_ms: ms(0.5),
            p99_ms: ms(0.99),
            max_ms: ms(1.0),
            deadline_misses: stats.deadline_misses() as u64,
        }
    }

    fn line(&self) -> String {
        format!(
            "{} frames in {:.1} s, median {:.1} ms, p99 {:.1} ms, max {:.1} ms, {} over the interval",
            self.frames, self.seconds, self.median_ms, self.p99_ms, self.max_ms, self.deadline_misses
        )
    }
}

/// How far a pack offered by the import thread has come, as its controls
/// tell: the import's notice, then (notice cleared) the whole pack opened
/// and verified until its message, then the show preparing it.
#[derive(Clone, Copy, PartialEq)]
enum Arrival {
    Quiet,
    Importing,
    Opening,
}

/// A small deterministic generator (xorshift64*): the soak's visitors.
struct Visitors(u64);

impl Visitors {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }

    fn action(&mut self, characters: &[String]) -> Action {
        match self.next() % 8 {
            0..=2 if !characters.is_empty() => Action::Character(
                characters[(self.next() % characters.len() as u64) as usize].clone(),
            ),
            3 => Action::NextCharacter,
            4 => Action::NextScheme,
            5 => Action::NextClip,
            6 => Action::Replay,
            _ => Action::PreviousCharacter,
        }
    }
}

/// Runs the show for `frames` frames offscreen.
pub fn run(gpu: &Gpu, renderer: &Renderer, opts: HeadlessOptions) -> Result<HeadlessReport> {
    let (width, height) = opts.size;
    let target = Target::new(gpu, renderer, width, height);
    let mut show = Show::new(
        gpu,
        renderer,
        opts.pack.clone(),
        opts.config.clone(),
        opts.show,
        0,
    )?;
    if let Some(m) = &opts.metrics {
        show.set_metrics(m.clone());
    }
    show.set_pack_source(opts.pack_source.clone());
    show.set_trust_warning(opts.trust_warning.clone());
    let interval_ms = 1000.0 / opts.config.frames_per_second as f64;
    let characters: Vec<String> = show
        .kiosk
        .catalogue
        .characters
        .iter()
        .map(|c| c.id.clone())
        .collect();
    let mut visitors = Visitors(opts.seed | 1);
    let mut report = HeadlessReport {
        adapter: gpu.adapter_info.name.clone(),
        width,
        height,
        lowest_scale: 1.0,
        leaf_reach: f32::INFINITY,
        ..HeadlessReport::default()
    };
    let started = Instant::now();
    let sample = |show: &Show, frame: u64| {
        let [rss_bytes, rss_anon_bytes, rss_file_bytes, threads] = resident_bytes_and_threads();
        let [malloc_in_use_bytes, malloc_free_bytes] = malloc_bytes();
        Resources {
            frame,
            show_seconds: frame as f64 * interval_ms / 1000.0,
            rss_bytes,
            rss_anon_bytes,
            rss_file_bytes,
            malloc_in_use_bytes,
            malloc_free_bytes,
            threads,
            open_fds: open_fds(),
            gpu_bytes: show.gpu_bytes(),
        }
    };
    report.samples.push(sample(&show, 0));
    let mut last_drawn = None;
    let mut last_frame = Instant::now();
    // Bounded: the quantiles of a long run are over its latest frames.
    let window = opts.frames.clamp(1, 100_000) as usize;
    let (mut arriving, mut settled) = (
        FrameStats::with_window(window),
        FrameStats::with_window(window),
    );
    let mut arrival = Arrival::Quiet;
    let mut arriving_seconds = 0.0;
    for frame in 0..opts.frames {
        let now_ms = (frame as f64 * interval_ms) as u64;
        if let Some(c) = &opts.controls {
            while let Ok(event) = c.try_recv() {
                arrival = match (&event, arrival) {
                    (Control::Notice(Some(_)), _) => Arrival::Importing,
                    (Control::Notice(None), _) => Arrival::Opening,
                    (Control::Message(_), Arrival::Opening) => Arrival::Quiet,
                    (_, a) => a,
                };
                show.apply(event, now_ms);
            }
        }
        let busy = arrival != Arrival::Quiet || show.pack_arriving();
        if opts.action_every > 0 && frame > 0 && frame % opts.action_every == 0 {
            show.act(&visitors.action(&characters), now_ms);
            report.actions += 1;
        }
        let info = show.frame(gpu, renderer, target.colour(), &target.attachments, now_ms);
        if now_ms >= 1000 {
            report.lowest_scale = report.lowest_scale.min(info.scale);
            report.largest_splat_px = report.largest_splat_px.max(info.threshold_px / info.scale);
            report.leaf_reach = report.leaf_reach.min(info.leaf_reach);
        }
        (report.scale, report.threshold_px) = (info.scale, info.threshold_px);
        if last_drawn.is_some_and(|c| c != info.drawn_character) {
            report.character_switches += 1;
        }
        last_drawn = Some(info.drawn_character);
        // Offscreen nothing waits for a display: the frame is done when
        // the GPU is, which is what the soak's deadline figure measures.
        gpu.wait()?;
        let t = Instant::now();
        let took = (t - last_frame).as_secs_f32();
        show.record_present(took);
        let phase = if busy {
            arriving_seconds += took as f64;
            &mut arriving
        } else {
            &mut settled
        };
        phase.record(took, 0, (interval_ms / 1000.0) as f32);
        last_frame = t;
        if opts.sample_every > 0 && (frame + 1) % opts.sample_every == 0 {
            report.samples.push(sample(&show, frame + 1));
        }
    }
    if opts.sample_every == 0 || !opts.frames.is_multiple_of(opts.sample_every) {
        report.samples.push(sample(&show, opts.frames));
    }
    if let Some(path) = &opts.picture {
        let rgba = target.read_rgba(gpu)?;
        crate::offscreen::write_png(path, width, height, &rgba)?;
    }
    report.frames = opts.frames;
    report.show_seconds = opts.frames as f64 * interval_ms / 1000.0;
    report.wall_seconds = started.elapsed().as_secs_f64();
    report.median_ms = show.stats().frame_quantile(0.5).unwrap_or(0.0) * 1000.0;
    report.p99_ms = show.stats().frame_quantile(0.99).unwrap_or(0.0) * 1000.0;
    report.deadline_misses = show.stats().deadline_misses() as u64;
    report.gpu_errors = gpu.error_count();
    report.messages = show.messages_shown();
    report.pack_switches = show.pack_switches;
    report.arriving = Phase::of(&arriving, arriving_seconds);
    report.settled = Phase::of(&settled, report.wall_seconds - arriving_seconds);
    Ok(report)
}

fn mib(bytes: u64) -> f64 {
    bytes as f64 / (1024.0 * 1024.0)
}

impl HeadlessReport {
    /// The report as the player prints it.
    pub fn lines(&self) -> Vec<String> {
        let mut out = vec![format!(
            "headless: {} frames ({:.0} s of show) at {}x{} on {} in {:.1} s: median {:.1} ms, p99 {:.1} ms, {} over the interval; {} actions, {} character switches, {} pack switches, {} GPU errors, {} messages",
            self.frames, self.show_seconds, self.width, self.height, self.adapter, self.wall_seconds,
            self.median_ms, self.p99_ms, self.deadline_misses, self.actions, self.character_switches,
            self.pack_switches, self.gpu_errors, self.messages
        )];
        out.push(format!(
            "  face: scale {:.0}% at the end, {:.0}% at the lowest; threshold {:.2} px; largest splat on screen {:.2} px; {} (after the first second)",
            self.scale * 100.0,
            self.lowest_scale * 100.0,
            self.threshold_px,
            self.largest_splat_px,
            if self.leaf_reach < lianpu_format::reach::LEAF_REACH {
                format!(
                    "samples narrowed to {:.1} times their spacing",
                    self.leaf_reach
                )
            } else {
                "samples as wide as they are".into()
            }
        ));
        if self.arriving.frames > 0 {
            out.push(format!(
                "  while a pack arrived: {}; other frames: {}",
                self.arriving.line(),
                self.settled.line()
            ));
        }
        for s in &self.samples {
            out.push(format!(
                "  frame {:>8} ({:>7.0} s): RSS {:>8.1} MiB (heap {:.1}, files {:.1}; malloc in use {:.1}, free kept {:.1}), {:>2} threads, {:>3} fds, GPU {:>7.1} MiB",
                s.frame,
                s.show_seconds,
                mib(s.rss_bytes),
                mib(s.rss_anon_bytes),
                mib(s.rss_file_bytes),
                mib(s.malloc_in_use_bytes),
                mib(s.malloc_free_bytes),
                s.threads,
                s.open_fds,
                mib(s.gpu_bytes)
            ));
        }
        out
    }
}
