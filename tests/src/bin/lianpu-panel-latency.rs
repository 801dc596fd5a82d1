//! Figures: press on the simulated panel to the frame that shows it.
//! The simulated panel writes a press of the scheme button on a real pty;
//! the player's panel thread reads it through `serialport` and hands the
//! action to the show loop, which runs at the kiosk's rate (60 frames a
//! second, paced as Fifo paces it) into an offscreen target on the real
//! pipeline; a frame counts as presented when the GPU has finished it.
//! Prints the median and p99 over the presses, and the transport time
//! (press written to action received) alone.

use std::path::PathBuf;
use std::sync::mpsc;
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use clap::Parser;
use lianpu_kiosk::{Action, KioskConfig};
use lianpu_player::control::Control;
use lianpu_player::library::LoadedPack;
use lianpu_player::panel::{self, PanelSource};
use lianpu_player::show::{Show, ShowOptions};
use lianpu_render::{Gpu, Renderer, Target, OFFSCREEN_FORMAT};
use lianpu_tests::SimPanel;

#[derive(Parser)]
struct Cli {
    #[arg(long)]
    pack: PathBuf,
    #[arg(long, default_value_t = 1000)]
    presses: usize,
    #[arg(long, default_value = "320x180")]
    size: String,
    /// JSON figures here as well.
    #[arg(long)]
    json: Option<PathBuf>,
}

fn quantile(v: &mut [f64], q: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

fn main() -> Result<()> {
    let cli = Cli::parse();
    let (w, h) = cli.size.split_once('x').context("--size WxH")?;
    let (w, h): (u32, u32) = (w.parse()?, h.parse()?);
    let pack = Arc::new(LoadedPack::open(&cli.pack, None)?);
    let gpu = Gpu::new()?;
    let renderer = Renderer::new(&gpu, OFFSCREEN_FORMAT);
    let target = Target::new(&gpu, &renderer, w, h);
    let config = KioskConfig::default();
    let interval = Duration::from_secs_f64(1.0 / config.frames_per_second as f64);
    let link = std::env::temp_dir().join(format!("lianpu-latency-{}", std::process::id()));
    let mut sim = SimPanel::start(&link)?;
    let (tx, panel_events) = mpsc::channel::<Control>();
    let (_leds, leds_rx) = mpsc::channel();
    // Stamps each event as the panel thread delivers it (transport ends
    // there), then hands it to the show loop.
    let (stamped_tx, events) = mpsc::channel();
    std::thread::spawn(move || {
        while let Ok(c) = panel_events.recv() {
            if stamped_tx.send((Instant::now(), c)).is_err() {
                return;
            }
        }
    });
    panel::spawn(
        PanelSource {
            serial: Some(link.clone()),
            hid: false,
        },
        config.buttons.clone(),
        tx,
        leds_rx,
    );
    let mut show = Show::new(&gpu, &renderer, pack, config, ShowOptions::default(), 0)?;
    let start = Instant::now();
    let now_ms = |t: Instant| (t - start).as_millis() as u64;
    let scheme_button = 4u8;
    let mut pressed_at: Vec<Instant> = Vec::new();
    let mut acted_at: Vec<Instant> = Vec::new();
    let mut shown_at: Vec<Instant> = Vec::new();
    let mut frame_ms = Vec::new();
    let mut next_press = start + Duration::from_millis(500);
    let mut down = false;
    let mut frame_no = 0u64;
    while shown_at.len() < cli.presses {
        let frame_start = Instant::now();
        // Press, then release a few frames later; a press every 100 ms.
        if frame_start >= next_press {
            if down {
                sim.release(scheme_button);
                next_press = frame_start + Duration::from_millis(60);
            } else {
                sim.press(scheme_button);
                next_press = frame_start + Duration::from_millis(40);
            }
            down = !down;
        }
        let mut acted = false;
        while let Ok((at, c)) = events.try_recv() {
            if let Control::Act(a) = c {
                if a == Action::NextScheme {
                    acted_at.push(at);
                    acted = true;
                }
                show.act(&a, now_ms(frame_start));
            }
        }
        show.frame(
            &gpu,
            &renderer,
            target.colour(),
            &target.attachments,
            now_ms(frame_start),
        );
        gpu.wait()?;
        let done = Instant::now();
        if acted {
            shown_at.push(done);
        }
        frame_ms.push((done - frame_start).as_secs_f64() * 1000.0);
        frame_no += 1;
        if let Some(rest) =
            (start + interval * frame_no as u32).checked_duration_since(Instant::now())
        {
            std::thread::sleep(rest);
        }
        if start.elapsed() > Duration::from_secs(600) {
            break;
        }
    }
    // The instants at which the panel wrote each press (bitmap with the button).
    let sent: Vec<(u8, Instant)> = sim.seen.lock().unwrap().sent.clone();
    // Presses and releases alternate: the even messages are the presses.
    pressed_at.extend(sent.iter().step_by(2).map(|&(_, t)| t));
    let n = shown_at.len().min(pressed_at.len()).min(acted_at.len());
    let mut total: Vec<f64> = (0..n)
        .map(|i| (shown_at[i] - pressed_at[i]).as_secs_f64() * 1000.0)
        .collect();
    let mut transport: Vec<f64> = (0..n)
        .map(|i| (acted_at[i] - pressed_at[i]).as_secs_f64() * 1000.0)
        .collect();
    let interval_ms = interval.as_secs_f64() * 1000.0;
    let (t50, t99) = (quantile(&mut total, 0.5), quantile(&mut total, 0.99));
    let (x50, x99) = (
        quantile(&mut transport, 0.5),
        quantile(&mut transport, 0.99),
    );
    let (f50, f99) = (quantile(&mut frame_ms, 0.5), quantile(&mut frame_ms, 0.99));
    println!(
        "{n} presses at {w}x{h} on {}: press to shown frame median {t50:.1} ms, p99 {t99:.1} ms (target {:.1} ms: two {interval_ms:.1} ms intervals + 2 ms); transport median {x50:.2} ms, p99 {x99:.2} ms; frame work median {f50:.1} ms, p99 {f99:.1} ms",
        gpu.adapter_info.name,
        2.0 * interval_ms + 2.0
    );
    if let Some(path) = cli.json {
        std::fs::write(
            &path,
            serde_json::to_string_pretty(&serde_json::json!({
                "adapter": gpu.adapter_info.name, "presses": n, "size": [w, h],
                "interval_ms": interval_ms, "press_to_shown_ms": {"median": t50, "p99": t99},
                "transport_ms": {"median": x50, "p99": x99}, "frame_work_ms": {"median": f50, "p99": f99},
            }))?,
        )?;
    }
    Ok(())
}
