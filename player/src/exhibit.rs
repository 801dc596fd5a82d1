//! `play`, wired: the checked config (or the defaults, said on screen, when
//! it does not parse), the pack, then either the show offscreen on a
//! simulated clock (headless) or the kiosk in its window with the panel's
//! thread and sound; the figures printed and written as JSON at the end.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::{Context, Result};
use lianpu_kiosk::KioskConfig;
use lianpu_render::{Gpu, Renderer, OFFSCREEN_FORMAT};

use crate::headless::{self, HeadlessOptions};
use crate::library::LoadedPack;
use crate::panel::{self, PanelSource};
use crate::show::ShowOptions;
use crate::window::{self, Controls, PlayOptions};

/// A config as read: its value, or why it could not be read.
pub type ConfigRead = Result<KioskConfig, String>;

/// Reads and checks `path` (no devices, windows or sound are touched).
pub fn load_config(path: &Path) -> ConfigRead {
    let text = crate::library::read_small_text(path, 1 << 20).map_err(|e| e.to_string())?;
    KioskConfig::parse(&text).map_err(|e| format!("{}:{}: {}", path.display(), e.line, e.message))
}

pub struct Headless {
    pub size: (u32, u32),
    pub actions_every: u64,
    pub sample_every: u64,
}

pub struct Exhibit {
    pub pack: Arc<LoadedPack>,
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
    pub headless: Option<Headless>,
}

fn write_report(path: &Option<PathBuf>, report: &impl serde::Serialize) -> Result<()> {
    if let Some(path) = path {
        std::fs::write(path, serde_json::to_string_pretty(report)?)
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    Ok(())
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
        if let Some(h) = self.headless {
            let gpu = Gpu::new()?;
            let renderer = Renderer::new(&gpu, OFFSCREEN_FORMAT);
            let r = headless::run(
                &gpu,
                &renderer,
                HeadlessOptions {
                    pack: self.pack,
                    config,
                    show: self.show,
                    size: h.size,
                    frames: self.frames.unwrap_or(0),
                    action_every: h.actions_every,
                    seed: 0x5eed,
                    sample_every: h.sample_every,
                },
            )?;
            for line in r.lines() {
                println!("{line}");
            }
            return write_report(&self.report, &r);
        }
        let (events_tx, events) = std::sync::mpsc::channel();
        let (leds, leds_rx) = std::sync::mpsc::channel();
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
            pack: self.pack,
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
            notes,
        })?;
        println!(
            "{} frames at {}x{} on {} ({}): median {:.1} ms, p99 {:.1} ms, {} missed, {} splats, threshold {:.2} px",
            r.frames, r.width, r.height, r.adapter, r.present_mode, r.median_ms, r.p99_ms,
            r.deadline_misses, r.splats, r.threshold_px
        );
        write_report(&self.report, &r)
    }
}
