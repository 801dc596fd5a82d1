//! `play`, wired: the checked config (or the defaults, said on screen, when
//! it does not parse), the pack (a file given, or the library's first pack
//! that verifies, with the import directory watched), then either the show
//! offscreen on a simulated clock (headless) or the kiosk in its window
//! with the panel's thread and sound; the figures printed and written as
//! JSON at the end.

use std::path::PathBuf;
use std::sync::mpsc::{Receiver, Sender};
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use lianpu_kiosk::KioskConfig;
use lianpu_render::{Gpu, Renderer, Shape, OFFSCREEN_FORMAT};

use crate::args;
use crate::config::ConfigRead;
use crate::control::Control;
use crate::headless::{self, HeadlessOptions};
use crate::installed::{self, PackSettings};
use crate::library::LoadedPack;
use crate::metrics::Metrics;
use crate::panel::{self, PanelSource};
use crate::show::ShowOptions;
use crate::systemd::{Liveness, Systemd};
use crate::window::{self, Controls, PlayOptions};

const DEMO_WARNING: &str = "the DEMO key is trusted";

pub struct Headless {
    pub size: (u32, u32),
    pub actions_every: u64,
    pub sample_every: u64,
    pub picture: Option<PathBuf>,
}

/// What `play` plays.
pub enum Packs {
    /// One pack file, already opened (development, tests).
    File(Arc<LoadedPack>),
    /// The kiosk's library and import directory, from the config's
    /// `[packs]` with the command line's changes.
    Library(installed::Overrides),
}

pub struct Exhibit {
    pub packs: Packs,
    /// `None`: the built-in config.
    pub config: Option<ConfigRead>,
    pub windowed: Option<(u32, u32)>,
    pub frames: Option<u64>,
    pub show: ShowOptions,
    pub report: Option<PathBuf>,
    pub panel: PathBuf,
    pub hid: bool,
    pub sound: bool,
    pub hang_after: Option<u64>,
    pub lose_gpu_after: Option<u64>,
    pub headless: Option<Headless>,
}

fn write_report(path: &Option<PathBuf>, report: &impl serde::Serialize) -> Result<()> {
    if let Some(path) = path {
        std::fs::write(path, serde_json::to_string_pretty(report)?)
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    Ok(())
}

/// No pack verifies: rather than exit (and be restarted every few
/// seconds with nothing on screen), tell systemd the player is up, keep
/// its watchdog fed, and wait for a pack in the import directory or one
/// a technician installs.
fn wait_for_content(
    s: &PackSettings,
    current: Option<PathBuf>,
    why: &[String],
) -> Result<Arc<LoadedPack>> {
    let (tx, rx): (Sender<Control>, Receiver<Control>) = std::sync::mpsc::channel();
    let _service = installed::spawn_imports(s, current, tx, None);
    tracing::error!(
        "no pack to play ({}); waiting for one in {}{}",
        why.join("; "),
        s.import_dir
            .as_deref()
            .map(|d| format!("{} or ", d.display()))
            .unwrap_or_default(),
        s.library.display()
    );
    let mut systemd = Systemd::from_env();
    loop {
        systemd.alive(Instant::now(), Liveness::WaitingForPack);
        match rx.recv_timeout(Duration::from_secs(1)) {
            Ok(Control::Pack(p)) => return Ok(p),
            Ok(Control::Message(m)) => tracing::warn!("{m}"),
            Ok(_) | Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {}
            Err(e) => anyhow::bail!("the import thread stopped: {e}"),
        }
    }
}

/// `play`: the exhibit, from the command line.
#[derive(clap::Args, Debug)]
pub struct PlayArgs {
    /// Play this pack file instead of the library's (development).
    #[arg(long)]
    pack: Option<PathBuf>,
    /// With --pack: the minisign public key it must be signed with.
    #[arg(long, requires = "pack")]
    key: Option<PathBuf>,
    #[command(flatten)]
    library: installed::Overrides,
    /// Kiosk config (buttons, hours, packs); the built-in one when absent.
    #[arg(long)]
    config: Option<PathBuf>,
    /// A window of WIDTHxHEIGHT instead of fullscreen (Escape quits).
    #[arg(long)]
    windowed: Option<String>,
    /// Stop after this many frames.
    #[arg(long)]
    frames: Option<u64>,
    /// square, round, quad, triangle, gaussian or sphere.
    #[arg(long, default_value = "round")]
    shape: Shape,
    /// Hard cap on splats per frame.
    #[arg(long, default_value_t = 4_000_000)]
    splat_budget: u32,
    /// Write the frame-time figures here as JSON when the player stops.
    #[arg(long)]
    report: Option<PathBuf>,
    /// The panel's serial port or udev symlink.
    #[arg(long, default_value = "/dev/lianpu-panel")]
    panel: PathBuf,
    /// Do not look for the panel's HID interface.
    #[arg(long)]
    no_hid: bool,
    /// No sound, even where there is a sound card.
    #[arg(long)]
    no_sound: bool,
    /// Tests only: the frame loop hangs after this many frames (the
    /// systemd watchdog test).
    #[arg(long, hide = true)]
    test_hang_after: Option<u64>,
    /// Tests only: the GPU device is destroyed after this many frames,
    /// as a driver reset would lose it (the recovery test).
    #[arg(long, hide = true)]
    test_lose_gpu_after: Option<u64>,
    /// No window, no panel: the same show offscreen on a simulated
    /// clock (one display interval per frame), printing the process's
    /// memory, descriptors and GPU bytes (soak runs, CI). Needs --frames.
    #[arg(long, requires = "frames")]
    headless: bool,
    /// The headless picture's size.
    #[arg(long, default_value = "320x180")]
    size: String,
    /// Headless: a random visitor's action every this many frames (0: none).
    #[arg(long, default_value_t = 0)]
    actions_every: u64,
    /// Headless: sample memory every this many frames.
    #[arg(long, default_value_t = 1000)]
    sample_every: u64,
    /// Headless: the last frame, written as a PNG.
    #[arg(long, requires = "headless")]
    picture: Option<PathBuf>,
}

impl PlayArgs {
    /// The exhibit these arguments ask for, played.
    pub fn run(self) -> Result<()> {
        let config = self.config.as_deref().map(crate::config::load_config);
        let packs = match &self.pack {
            Some(p) => Packs::File(Arc::new(args::open_pack(p, self.key.as_deref())?)),
            None => Packs::Library(self.library.clone()),
        };
        let windowed = self.windowed.as_deref().map(args::parse_size).transpose()?;
        let headless = match self.headless {
            true => Some(Headless {
                size: args::parse_size(&self.size)?,
                actions_every: self.actions_every,
                sample_every: self.sample_every,
                picture: self.picture,
            }),
            false => None,
        };
        let exhibit = Exhibit {
            packs,
            config,
            windowed,
            frames: self.frames,
            show: ShowOptions {
                shape: self.shape,
                splat_budget: self.splat_budget,
                ..ShowOptions::default()
            },
            report: self.report,
            panel: self.panel,
            hid: !self.no_hid,
            sound: !self.no_sound,
            hang_after: self.test_hang_after,
            lose_gpu_after: self.test_lose_gpu_after,
            headless,
        };
        exhibit.run()
    }
}

impl Exhibit {
    pub fn run(self) -> Result<()> {
        // A broken config never stops the exhibit: it plays with the
        // built-in defaults and says why, on screen and in the log.
        let mut notes = Vec::new();
        let config = match self.config {
            Some(Ok(c)) => c,
            Some(Err(e)) => {
                let note = format!("{e}; playing with the built-in defaults");
                tracing::error!("{note}");
                notes.push(note);
                KioskConfig::default()
            }
            None => KioskConfig::default(),
        };
        // What the library's current pack was as the exhibit chose: a
        // technician's change after this is one the import thread says.
        let mut library_current = None;
        let (pack, pack_source, settings) = match self.packs {
            Packs::File(p) => (p, "the pack given with --pack".to_string(), None),
            Packs::Library(overrides) => {
                let s = overrides.settings(&config.packs);
                notes.extend(s.problems.iter().cloned());
                if s.demo_trusted {
                    notes.push(format!(
                        "{DEMO_WARNING}: anyone can sign a pack this kiosk installs"
                    ));
                }
                library_current = installed::library_current(&s);
                match installed::choose_start(&s) {
                    Ok(start) => {
                        notes.extend(start.notes);
                        (start.pack, start.source, Some(s))
                    }
                    Err(why) => {
                        if self.headless.is_some() {
                            anyhow::bail!("no pack to play: {}", why.join("; "));
                        }
                        let pack = wait_for_content(&s, library_current.clone(), &why)?;
                        // What it waited for is current now, and plays.
                        library_current = installed::library_current(&s);
                        notes.extend(why);
                        (pack, "imported while waiting for content".into(), Some(s))
                    }
                }
            }
        };
        // On the staff screen for as long as it is true, whatever pack plays.
        let trust_warning = settings
            .as_ref()
            .filter(|s| s.demo_trusted)
            .map(|_| DEMO_WARNING.to_string());
        let metrics = config.metrics_listen.as_ref().and_then(|listen| {
            let m = Arc::new(Metrics::new());
            match crate::metrics::serve(listen, m.clone()) {
                Ok(addr) => {
                    println!("metrics: http://{addr}/metrics");
                    Some(m)
                }
                Err(e) => {
                    notes.push(e);
                    None
                }
            }
        });
        println!("pack: {pack_source}");
        for n in &notes {
            tracing::warn!("{n}");
            println!("note: {n}");
        }
        if let Some(h) = self.headless {
            let gpu = Gpu::new()?;
            let renderer = Renderer::new(&gpu, OFFSCREEN_FORMAT);
            let (tx, rx) = std::sync::mpsc::channel();
            let _imports = settings
                .as_ref()
                .map(|s| installed::spawn_imports(s, library_current.clone(), tx, metrics.clone()));
            let r = headless::run(
                &gpu,
                &renderer,
                HeadlessOptions {
                    pack,
                    config,
                    show: self.show,
                    size: h.size,
                    frames: self.frames.unwrap_or(0),
                    action_every: h.actions_every,
                    seed: 0x5eed,
                    sample_every: h.sample_every,
                    controls: Some(rx),
                    pack_source,
                    trust_warning,
                    metrics,
                    picture: h.picture,
                },
            )?;
            for line in r.lines() {
                println!("{line}");
            }
            return write_report(&self.report, &r);
        }
        let (events_tx, events) = std::sync::mpsc::channel();
        let (leds, leds_rx) = std::sync::mpsc::channel();
        let imports = settings.as_ref().map(|s| {
            installed::spawn_imports(
                s,
                library_current.clone(),
                events_tx.clone(),
                metrics.clone(),
            )
        });
        panel::spawn(
            PanelSource {
                serial: Some(self.panel),
                hid: self.hid,
            },
            config.buttons.clone(),
            events_tx,
            leds_rx,
        );
        let r = window::play(PlayOptions {
            pack,
            config,
            show: self.show,
            allow_quit: self.windowed.is_some(),
            windowed: self.windowed,
            frames: self.frames,
            controls: Some(Controls {
                events,
                leds: Some(leds),
            }),
            sound: self.sound,
            hang_after: self.hang_after,
            lose_gpu_after: self.lose_gpu_after,
            notes,
            pack_source,
            trust_warning,
            imports,
            metrics,
        })?;
        println!(
            "{} frames at {}x{} on {} ({}): median {:.1} ms, p99 {:.1} ms, {} missed, {} splats, threshold {:.2} px at scale {:.0}%",
            r.frames, r.width, r.height, r.adapter, r.present_mode, r.median_ms, r.p99_ms,
            r.deadline_misses, r.splats, r.threshold_px, r.scale * 100.0
        );
        write_report(&self.report, &r)
    }
}
