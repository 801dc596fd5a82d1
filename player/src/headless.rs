//! The show without a window: the same `Show`, drawn into an offscreen
//! target on a simulated clock (each frame advances one display interval,
//! however long it took), for soak runs, CI and machines with no display.
//! It samples the process's resident memory, open descriptors and the GPU
//! bytes the show holds, so growth over a long run shows as figures.

use std::sync::Arc;
use std::time::Instant;

use anyhow::Result;
use lianpu_kiosk::{Action, KioskConfig};
use lianpu_render::{Gpu, Renderer, Target};
use serde::Serialize;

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
    pub open_fds: u64,
    /// Bytes of the GPU buffers and textures the show holds.
    pub gpu_bytes: u64,
}

/// Resident set size (`VmRSS`) of this process, bytes; 0 where `/proc` has none.
pub fn rss_bytes() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmRSS:"))
                .and_then(|l| l.split_whitespace().nth(1)?.parse::<u64>().ok())
        })
        .map_or(0, |kib| kib * 1024)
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
    pub controls: Option<std::sync::mpsc::Receiver<crate::window::Control>>,
    pub pack_source: String,
    /// A standing warning about whom packs are trusted from.
    pub trust_warning: Option<String>,
    pub metrics: Option<std::sync::Arc<crate::metrics::Metrics>>,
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
    pub samples: Vec<Resources>,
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
        ..HeadlessReport::default()
    };
    let started = Instant::now();
    let sample = |show: &Show, frame: u64| Resources {
        frame,
        show_seconds: frame as f64 * interval_ms / 1000.0,
        rss_bytes: rss_bytes(),
        open_fds: open_fds(),
        gpu_bytes: show.gpu_bytes(),
    };
    report.samples.push(sample(&show, 0));
    let mut last_drawn = None;
    let mut last_frame = Instant::now();
    for frame in 0..opts.frames {
        let now_ms = (frame as f64 * interval_ms) as u64;
        if let Some(c) = &opts.controls {
            while let Ok(event) = c.try_recv() {
                event.apply(&mut show, now_ms);
            }
        }
        if opts.action_every > 0 && frame > 0 && frame % opts.action_every == 0 {
            show.act(&visitors.action(&characters), now_ms);
            report.actions += 1;
        }
        let info = show.frame(gpu, renderer, target.colour(), &target.attachments, now_ms);
        if last_drawn.is_some_and(|c| c != info.drawn_character) {
            report.character_switches += 1;
        }
        last_drawn = Some(info.drawn_character);
        // Offscreen nothing waits for a display: the frame is done when
        // the GPU is, which is what the soak's deadline figure measures.
        gpu.wait()?;
        let t = Instant::now();
        show.record_present((t - last_frame).as_secs_f32());
        last_frame = t;
        if opts.sample_every > 0 && (frame + 1) % opts.sample_every == 0 {
            report.samples.push(sample(&show, frame + 1));
        }
    }
    if opts.sample_every == 0 || !opts.frames.is_multiple_of(opts.sample_every) {
        report.samples.push(sample(&show, opts.frames));
    }
    report.frames = opts.frames;
    report.show_seconds = opts.frames as f64 * interval_ms / 1000.0;
    report.wall_seconds = started.elapsed().as_secs_f64();
    report.median_ms = show.stats.frame_quantile(0.5).unwrap_or(0.0) * 1000.0;
    report.p99_ms = show.stats.frame_quantile(0.99).unwrap_or(0.0) * 1000.0;
    report.deadline_misses = show.stats.deadline_misses() as u64;
    report.gpu_errors = gpu.error_count();
    report.messages = show.messages_shown();
    report.pack_switches = show.pack_switches;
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
        for s in &self.samples {
            out.push(format!(
                "  frame {:>8} ({:>7.0} s): RSS {:>8.1} MiB, {:>3} fds, GPU {:>7.1} MiB",
                s.frame,
                s.show_seconds,
                mib(s.rss_bytes),
                s.open_fds,
                mib(s.gpu_bytes)
            ));
        }
        out
    }
}
