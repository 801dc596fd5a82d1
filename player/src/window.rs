//! The kiosk's window: fullscreen (or a window for development), a wgpu
//! surface presenting with Fifo (one frame per display refresh, never
//! torn), the show drawn into it each refresh, keyboard and panel input,
//! and recovery from a resized, lost or outdated surface and a lost GPU.
//! When no frame can be shown for a while (no output, a display switched
//! off or unplugged, the window hidden: the compositor stops asking for
//! frames), the show keeps time without drawing and systemd's watchdog
//! stays fed, until frames are asked for again.

use std::sync::mpsc::{Receiver, Sender};
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::{anyhow, Context, Result};
use lianpu_kiosk::{Action, Civil, KioskConfig};
use lianpu_panel_protocol::message::LedMode;
use lianpu_render::{instance_descriptor, Attachments, Gpu, Renderer};
use serde::Serialize;
use winit::application::ApplicationHandler;
use winit::event::{ElementState, StartCause, WindowEvent};
use winit::event_loop::{ActiveEventLoop, ControlFlow, EventLoop, OwnedDisplayHandle};
use winit::keyboard::{Key, NamedKey};
use winit::window::{Fullscreen, Window, WindowId};

use crate::audio::AudioFigures;
use crate::control::Control;
use crate::library::LoadedPack;
use crate::show::{Show, ShowOptions};
use crate::systemd::{Liveness, Systemd};

/// No frame shown for this long means no display shows them. Well under
/// the kiosk unit's WatchdogSec (10 s), and longer than any frame takes.
const DISPLAY_AWAY_AFTER: Duration = Duration::from_secs(1);

/// How often the show keeps time while no display shows it.
const AWAY_TICK: Duration = Duration::from_millis(100);

pub struct Controls {
    pub events: Receiver<Control>,
    /// LED states to send to the panel when they change.
    pub leds: Option<Sender<Vec<(u8, LedMode)>>>,
}

pub struct PlayOptions {
    pub pack: Arc<LoadedPack>,
    pub config: KioskConfig,
    pub show: ShowOptions,
    /// A window of this size instead of fullscreen.
    pub windowed: Option<(u32, u32)>,
    /// Stop after this many frames (tests, measurements).
    pub frames: Option<u64>,
    /// Escape quits (development); a kiosk ignores it.
    pub allow_quit: bool,
    pub controls: Option<Controls>,
    /// Play the clips' sound (through the default ALSA device).
    pub sound: bool,
    /// Fault injection for the watchdog test: the frame loop stops (hangs)
    /// after this many frames.
    pub hang_after: Option<u64>,
    /// Fault injection for the recovery test: the GPU device is destroyed
    /// once, after this many frames.
    pub lose_gpu_after: Option<u64>,
    /// Said on the staff screen at start (a config that did not parse).
    pub notes: Vec<String>,
    /// Where the pack came from, for the staff screen.
    pub pack_source: String,
    /// A standing warning about whom packs are trusted from.
    pub trust_warning: Option<String>,
    /// The import thread: a staff long press installs a pack it refused
    /// as not newer.
    pub imports: Option<Arc<lianpu_packs::watch::Service>>,
    pub metrics: Option<Arc<crate::metrics::Metrics>>,
}

#[derive(Debug, Default, Serialize)]
pub struct PlayReport {
    pub adapter: String,
    pub present_mode: String,
    pub width: u32,
    pub height: u32,
    pub frames: u64,
    pub median_ms: f32,
    pub p99_ms: f32,
    pub deadline_misses: usize,
    pub splats: u32,
    pub threshold_px: f32,
    /// The face's render resolution at the end, as a share of the frame's.
    pub scale: f32,
    pub surface_recoveries: u32,
    pub device_recoveries: u32,
    /// Times no frame could be shown for a while (and frames came back,
    /// or the run ended).
    pub display_absences: u32,
    pub audio: Option<AudioFigures>,
    pub messages: Vec<String>,
}

/// The local date and time, for opening and quiet hours.
pub fn local_time() -> Civil {
    let now = jiff::ZonedDateTime::now();
    Civil {
        year: now.year(),
        month: now.month() as u8,
        day: now.day() as u8,
        weekday: now.weekday().to_monday_zero_offset() as u8,
        minute: now.hour() as u16 * 60 + now.minute() as u16,
    }
}

struct Gfx {
    window: Arc<Window>,
    surface: wgpu::Surface<'static>,
    gpu: Gpu,
    renderer: Renderer,
    config: wgpu::SurfaceConfiguration,
    attachments: Attachments,
}

impl Gfx {
    fn new(window: Arc<Window>, display: OwnedDisplayHandle) -> Result<Gfx> {
        let instance = wgpu::Instance::new(instance_descriptor(Some(Box::new(display))));
        let surface = instance
            .create_surface(window.clone())
            .map_err(|e| anyhow!("cannot draw into the window: {e}"))?;
        let gpu = Gpu::with_instance(instance, Some(&surface))?;
        let size = window.inner_size();
        let caps = surface.get_capabilities(&gpu.adapter);
        let format = caps
            .formats
            .iter()
            .copied()
            .find(|f| f.is_srgb())
            .or_else(|| caps.formats.first().copied())
            .context("the surface offers no format")?;
        // Fifo is the one mode every surface must offer: frames wait for
        // the display, so the frame rate is the display's and never tears.
        // Copies of the frame feed the crossfade, where the surface allows.
        let usage =
            wgpu::TextureUsages::RENDER_ATTACHMENT | (caps.usages & wgpu::TextureUsages::COPY_SRC);
        let config = wgpu::SurfaceConfiguration {
            usage,
            format,
            color_space: wgpu::SurfaceColorSpace::Auto,
            width: size.width.max(1),
            height: size.height.max(1),
            present_mode: wgpu::PresentMode::Fifo,
            desired_maximum_frame_latency: 2,
            alpha_mode: caps.alpha_modes[0],
            view_formats: vec![],
        };
        surface.configure(&gpu.device, &config);
        let renderer = Renderer::new(&gpu, format);
        let attachments = Attachments::new(&gpu, &renderer, config.width, config.height);
        tracing::info!(
            "drawing {}x{} {format:?} on {} ({:?}), Fifo",
            config.width,
            config.height,
            gpu.adapter_info.name,
            gpu.adapter_info.backend
        );
        Ok(Gfx {
            window,
            surface,
            gpu,
            renderer,
            config,
            attachments,
        })
    }

    fn resize(&mut self, width: u32, height: u32) {
        self.config.width = width.max(1);
        self.config.height = height.max(1);
        self.surface.configure(&self.gpu.device, &self.config);
        self.attachments = Attachments::new(
            &self.gpu,
            &self.renderer,
            self.config.width,
            self.config.height,
        );
    }
}

struct App {
    opts: PlayOptions,
    gfx: Option<Gfx>,
    show: Option<Show>,
    start: Instant,
    last_present: Option<Instant>,
    /// When a frame was last shown (or the loop began).
    last_shown: Instant,
    /// Since when no display has shown a frame.
    away: Option<Instant>,
    /// The local time and when it was read.
    clock: Option<(Instant, Civil)>,
    report: PlayReport,
    error: Option<anyhow::Error>,
    last_leds: Vec<(u8, LedMode)>,
    systemd: Systemd,
}

impl App {
    fn fail(&mut self, el: &ActiveEventLoop, e: anyhow::Error) {
        self.error = Some(e);
        el.exit();
    }

    /// Milliseconds of animation time: the monotonic clock, in whole
    /// display intervals, so every presented frame advances by one
    /// interval (or by several after a missed deadline).
    fn now_ms(&self) -> u64 {
        let interval = 1.0 / self.opts.config.frames_per_second as f64;
        let ticks = (self.start.elapsed().as_secs_f64() / interval).round();
        (ticks * interval * 1000.0) as u64
    }

    fn start_gfx(&mut self, el: &ActiveEventLoop) -> Result<()> {
        let mut attrs = Window::default_attributes().with_title("Lianpu");
        attrs = match self.opts.windowed {
            Some((w, h)) => attrs.with_inner_size(winit::dpi::PhysicalSize::new(w, h)),
            // No decorations: under cage, winit's client-side title bar
            // (35 px) was drawn above the face even when fullscreen.
            None => attrs
                .with_fullscreen(Some(Fullscreen::Borderless(None)))
                .with_decorations(false),
        };
        let window = Arc::new(el.create_window(attrs).context("cannot open a window")?);
        if self.opts.windowed.is_none() {
            window.set_cursor_visible(false);
        }
        let gfx = Gfx::new(window, el.owned_display_handle())?;
        match &mut self.show {
            Some(show) => show.rebuild(&gfx.gpu, &gfx.renderer)?,
            None => {
                let mut show = Show::new(
                    &gfx.gpu,
                    &gfx.renderer,
                    self.opts.pack.clone(),
                    self.opts.config.clone(),
                    self.opts.show,
                    self.now_ms(),
                )?;
                if self.opts.sound {
                    show.enable_audio(self.now_ms());
                }
                for note in &self.opts.notes {
                    show.message(self.now_ms(), note.clone());
                }
                if let Some(m) = &self.opts.metrics {
                    show.set_metrics(m.clone());
                }
                show.set_pack_source(self.opts.pack_source.clone());
                show.set_trust_warning(self.opts.trust_warning.clone());
                self.show = Some(show);
            }
        }
        self.gfx = Some(gfx);
        // Building the show took a while; the display has had no chance.
        self.last_shown = Instant::now();
        Ok(())
    }

    /// While no display asks for frames: says so once, keeps the show's
    /// time, takes the panel's input and feeds the watchdog.
    fn keep_time_without_display(&mut self) {
        let now = self.now_ms();
        let (Some(gfx), Some(show)) = (self.gfx.as_ref(), self.show.as_mut()) else {
            return;
        };
        if self.last_shown.elapsed() < DISPLAY_AWAY_AFTER {
            return;
        }
        if self.away.is_none() {
            self.away = Some(self.last_shown);
            self.report.display_absences += 1;
            // The first frame back is not a frame that took the absence.
            self.last_present = None;
            tracing::warn!(
                "no frame has been shown for {:.1} s: no display is showing them (none attached, \
                 switched off or unplugged, or the window hidden); the show keeps time and \
                 draws again when the compositor asks for frames",
                self.last_shown.elapsed().as_secs_f64()
            );
        }
        take_controls(&self.opts, show, now);
        follow_local_time(&mut self.clock, show);
        show.keep_time(&gfx.gpu, &gfx.renderer, now);
        self.systemd.alive(Instant::now(), Liveness::NoDisplay);
    }

    fn key(&mut self, el: &ActiveEventLoop, key: &Key) {
        let action = match key.as_ref() {
            Key::Named(NamedKey::Escape) if self.opts.allow_quit => {
                el.exit();
                return;
            }
            Key::Named(NamedKey::ArrowRight) => Some(Action::NextCharacter),
            Key::Named(NamedKey::ArrowLeft) => Some(Action::PreviousCharacter),
            Key::Character(c) => match c {
                "s" => Some(Action::NextScheme),
                "c" => Some(Action::NextClip),
                "r" => Some(Action::Replay),
                "h" => Some(Action::NextShape),
                "t" => Some(Action::Staff),
                d => d.parse::<usize>().ok().and_then(|n| {
                    let show = self.show.as_ref()?;
                    let id = &show.kiosk.catalogue.characters.get(n.checked_sub(1)?)?.id;
                    Some(Action::Character(id.clone()))
                }),
            },
            _ => None,
        };
        let now = self.now_ms();
        if let (Some(a), Some(show)) = (action, self.show.as_mut()) {
            show.act(&a, now);
        }
    }

    fn draw(&mut self, el: &ActiveEventLoop) {
        let now = self.now_ms();
        if self.gfx.as_ref().is_some_and(|g| g.gpu.is_lost()) {
            tracing::error!("the GPU was lost; starting again on a new device");
            self.report.device_recoveries += 1;
            self.gfx = None;
            if let Err(e) = self.start_gfx(el) {
                return self.fail(el, e.context("recovering from a lost GPU"));
            }
        }
        let (Some(gfx), Some(show)) = (self.gfx.as_mut(), self.show.as_mut()) else {
            return;
        };
        take_controls(&self.opts, show, now);
        let frame = match gfx.surface.get_current_texture() {
            wgpu::CurrentSurfaceTexture::Success(t) => t,
            wgpu::CurrentSurfaceTexture::Suboptimal(t) => {
                self.report.surface_recoveries += 1;
                t
            }
            wgpu::CurrentSurfaceTexture::Timeout | wgpu::CurrentSurfaceTexture::Occluded => return,
            wgpu::CurrentSurfaceTexture::Outdated => {
                self.report.surface_recoveries += 1;
                let s = gfx.window.inner_size();
                gfx.resize(s.width, s.height);
                return;
            }
            wgpu::CurrentSurfaceTexture::Lost => {
                self.report.surface_recoveries += 1;
                tracing::warn!("the surface was lost; making a new one");
                match gfx.gpu.instance.create_surface(gfx.window.clone()) {
                    Ok(s) => {
                        gfx.surface = s;
                        let size = gfx.window.inner_size();
                        gfx.resize(size.width, size.height);
                    }
                    Err(e) => tracing::error!("cannot make a new surface: {e}"),
                }
                return;
            }
            wgpu::CurrentSurfaceTexture::Validation => {
                tracing::error!("the surface refused a frame (validation error)");
                // A destroyed or lost device refuses every frame, and its
                // loss is reported only when the device is polled: a late
                // frame skips the pacing's poll, and without this one the
                // loop spun on refusals for ever.
                let _ = gfx.gpu.device.poll(wgpu::PollType::Poll);
                return;
            }
        };
        follow_local_time(&mut self.clock, show);
        let info = show.frame(
            &gfx.gpu,
            &gfx.renderer,
            &frame.texture,
            &gfx.attachments,
            now,
        );
        gfx.window.pre_present_notify();
        gfx.gpu.queue.present(frame);
        let presented = Instant::now();
        if let Some(last) = self.last_present {
            show.record_present((presented - last).as_secs_f32());
        }
        self.last_present = Some(presented);
        self.last_shown = presented;
        let (width, height) = (gfx.config.width, gfx.config.height);
        if let Some(since) = self.away.take() {
            let line = format!(
                "frames are shown again, at {width}x{height}, after {:.0} s with no display",
                since.elapsed().as_secs_f64()
            );
            tracing::info!("{line}");
            show.message(now, line);
        }
        self.systemd
            .alive(presented, Liveness::Playing { width, height });
        if self
            .opts
            .hang_after
            .is_some_and(|n| self.report.frames >= n)
        {
            tracing::error!("hanging the frame loop, as --test-hang-after asks");
            loop {
                std::thread::sleep(std::time::Duration::from_secs(3600));
            }
        }
        if self.opts.lose_gpu_after == Some(self.report.frames)
            && self.report.device_recoveries == 0
        {
            tracing::error!("destroying the GPU device, as --test-lose-gpu-after asks");
            gfx.gpu.device.destroy();
        }
        // Fifo holds the rate on a real display; where presentation does
        // not wait (a virtual display, a faster monitor), wait here for the
        // next interval of the configured rate, polling the GPU meanwhile
        // so the frame's completion time is seen when it happens.
        let interval = 1.0 / self.opts.config.frames_per_second as f64;
        let next = ((self.start.elapsed().as_secs_f64() / interval).floor() + 1.0) * interval;
        let ahead = next - self.start.elapsed().as_secs_f64();
        if ahead > 0.0005 {
            let until = Instant::now() + std::time::Duration::from_secs_f64(ahead);
            let _ = gfx.gpu.device.poll(wgpu::PollType::Wait {
                submission_index: None,
                timeout: Some(std::time::Duration::from_secs_f64(ahead)),
            });
            let left = until.saturating_duration_since(Instant::now());
            std::thread::sleep(left);
        }
        self.report.frames += 1;
        if let Some(c) = &self.opts.controls {
            if let Some(tx) = &c.leds {
                let leds = show.kiosk.leds(&show.config.buttons);
                if leds != self.last_leds {
                    let _ = tx.send(leds.clone());
                    self.last_leds = leds;
                }
            }
        }
        self.report.splats = info.splats.unwrap_or(0);
        self.report.threshold_px = info.threshold_px;
        self.report.scale = info.scale;
        if self.opts.frames.is_some_and(|n| self.report.frames >= n) {
            el.exit();
        }
    }
}

/// Gives the show the local time, for its hours. The schedule works in
/// minutes: the zone is read once a second.
fn follow_local_time(clock: &mut Option<(Instant, Civil)>, show: &mut Show) {
    if clock.is_none_or(|(read, _)| read.elapsed() >= Duration::from_secs(1)) {
        *clock = Some((Instant::now(), local_time()));
    }
    if let Some((_, civil)) = *clock {
        show.set_local_time(civil);
    }
}

/// Hands the panel's and the importer's input to the show.
fn take_controls(opts: &PlayOptions, show: &mut Show, now_ms: u64) {
    if let Some(c) = &opts.controls {
        while let Ok(event) = c.events.try_recv() {
            if matches!(event, Control::Act(Action::Staff)) {
                if let Some(i) = &opts.imports {
                    i.force();
                }
            }
            show.apply(event, now_ms);
        }
    }
}

impl ApplicationHandler for App {
    fn new_events(&mut self, _: &ActiveEventLoop, cause: StartCause) {
        if matches!(cause, StartCause::ResumeTimeReached { .. }) {
            self.keep_time_without_display();
        }
    }

    fn resumed(&mut self, el: &ActiveEventLoop) {
        if self.gfx.is_none() {
            if let Err(e) = self.start_gfx(el) {
                self.fail(el, e);
            }
        }
    }

    fn window_event(&mut self, el: &ActiveEventLoop, _: WindowId, event: WindowEvent) {
        match event {
            WindowEvent::CloseRequested if self.opts.allow_quit => el.exit(),
            WindowEvent::Resized(size) => {
                if let Some(g) = self.gfx.as_mut() {
                    g.resize(size.width, size.height);
                }
            }
            WindowEvent::KeyboardInput { event, .. } if event.state == ElementState::Pressed => {
                self.key(el, &event.logical_key)
            }
            WindowEvent::RedrawRequested => self.draw(el),
            _ => {}
        }
    }

    fn about_to_wait(&mut self, el: &ActiveEventLoop) {
        if let Some(g) = &self.gfx {
            g.window.request_redraw();
        }
        // Where the compositor throttles redraws to what it shows
        // (Wayland), a display that shows nothing asks for no frame: wake
        // anyway, to find that out and keep the show's time.
        let wake = match self.away {
            Some(_) => Instant::now() + AWAY_TICK,
            None => (self.last_shown + DISPLAY_AWAY_AFTER).max(Instant::now() + AWAY_TICK),
        };
        el.set_control_flow(ControlFlow::WaitUntil(wake));
    }
}

/// Runs the kiosk in a window until it is closed (or `frames` are shown).
pub fn play(opts: PlayOptions) -> Result<PlayReport> {
    let event_loop = EventLoop::new().map_err(|e| {
        anyhow!(
            "no display ({e}): the player needs X11 or Wayland; set DISPLAY or WAYLAND_DISPLAY, or run it under xvfb-run on a machine without one"
        )
    })?;
    let mut app = App {
        opts,
        gfx: None,
        show: None,
        start: Instant::now(),
        last_present: None,
        last_shown: Instant::now(),
        away: None,
        clock: None,
        report: PlayReport::default(),
        error: None,
        last_leds: Vec::new(),
        systemd: Systemd::from_env(),
    };
    event_loop
        .run_app(&mut app)
        .context("the window's event loop")?;
    if let Some(e) = app.error {
        return Err(e);
    }
    let mut r = app.report;
    if let Some(show) = &app.show {
        r.median_ms = show.stats().frame_quantile(0.5).unwrap_or(0.0) * 1000.0;
        r.p99_ms = show.stats().frame_quantile(0.99).unwrap_or(0.0) * 1000.0;
        r.deadline_misses = show.stats().deadline_misses();
        r.audio = show.audio().map(|a| a.figures());
        r.messages = show.messages_said().to_vec();
    }
    if let Some(g) = &app.gfx {
        r.adapter = g.gpu.adapter_info.name.clone();
        r.present_mode = format!("{:?}", g.config.present_mode);
        r.width = g.config.width;
        r.height = g.config.height;
    }
    Ok(r)
}
