//! The exhibit as it runs, frame by frame, independent of where frames go
//! (a window's surface, or a texture in tests and benchmarks). `Show`
//! holds the kiosk state machine, which chooses what to show, and the
//! parts that carry it out: the character drawn ([`current`]) and the
//! loader preparing the next ([`loader`]), a pack on its way in
//! ([`incoming`]), the hours ([`hours`]), the clip's clock and sound
//! ([`clip_clock`]), the frame rate held by the LOD controller
//! ([`pacing`]), what staff are told ([`staff`]) and what is drawn over
//! the face ([`layers`]). Each frame flows one way: the kiosk's choice,
//! the clip's time, the face, then the layers over it.

pub mod clip_clock;
pub mod current;
pub mod hours;
pub mod incoming;
pub mod layers;
pub mod loader;
pub mod pacing;
pub mod paints;
pub mod staff;

use std::sync::Arc;
use std::time::Instant;

use anyhow::{Context, Result};
use lianpu_anim::lod::FrameStats;
use lianpu_kiosk::kiosk::Request;
use lianpu_kiosk::{Action, Civil, Kiosk, KioskConfig, Showing};
use lianpu_render::{Attachments, Gpu, Renderer, Shape};

use crate::audio::{ClipKey, SoundCard};
use crate::control::Control;
use crate::library::LoadedPack;
use crate::metrics::Metrics;
use crate::scene;
use clip_clock::ClipClock;
use current::Current;
use hours::Opening;
use incoming::Incoming;
use layers::Layers;
use loader::{Loader, Prepared};
use pacing::Pacing;
use staff::Staff;

#[derive(Clone, Copy, Debug)]
pub struct ShowOptions {
    pub shape: Shape,
    pub splat_budget: u32,
    pub start_threshold_px: f32,
    pub captions: bool,
}

impl Default for ShowOptions {
    fn default() -> ShowOptions {
        ShowOptions {
            shape: Shape::Round,
            splat_budget: 4_000_000,
            start_threshold_px: 1.0,
            captions: true,
        }
    }
}

/// What a frame did, for the caller's records.
#[derive(Clone, Debug, Default)]
pub struct FrameInfo {
    pub showing: Option<Showing>,
    /// The clip's time this frame was posed at, in milliseconds: the
    /// sound's position while the clip's sound plays, else the display
    /// clock's.
    pub clip_ms: f64,
    /// In the face's render pixels (see `scale`).
    pub threshold_px: f32,
    /// The face's render resolution as a share of the frame's (below 1
    /// where frames were slow: drawn smaller and upscaled).
    pub scale: f32,
    /// How wide a sample may be drawn, in its region's spacings: below
    /// the format's limit where frames were slow at the coarsest
    /// threshold.
    pub leaf_reach: f32,
    pub splats: Option<u32>,
    /// How many splats the current face's list holds, where a cut can
    /// outgrow it.
    pub splat_room: Option<u32>,
    /// Nodes of the current face on the GPU, of its total.
    pub loaded: (u32, u32),
    /// The character drawn (the previous one while the next loads).
    pub drawn_character: usize,
    /// Its paint came from its scheme's texture (false: its colour
    /// column, while a texture is on its way, where there is none, or at
    /// the narrowest samples of a slow GPU).
    pub textured: bool,
    /// The caption shown: Chinese, English.
    pub caption: Option<(String, String)>,
}

/// What a frame shows, to tell a switch: character drawn, scheme, clip,
/// its start, open.
type Look = (usize, usize, usize, u64, bool);

pub struct Show {
    pack: Arc<LoadedPack>,
    pub config: KioskConfig,
    pub kiosk: Kiosk,
    options: ShowOptions,
    current: Current,
    loader: Loader,
    pacing: Pacing,
    layers: Layers,
    look: Option<Look>,
    colour_format: wgpu::TextureFormat,
    adapter: String,
    clip_clock: ClipClock,
    opening: Opening,
    staff: Staff,
    /// A pack installed while playing, being prepared; it replaces the
    /// playing one when a clip ends.
    incoming: Option<Incoming>,
    /// Packs switched to while playing.
    pub pack_switches: u64,
    metrics: Option<Arc<Metrics>>,
}

impl Show {
    pub fn new(
        gpu: &Gpu,
        renderer: &Renderer,
        pack: Arc<LoadedPack>,
        config: KioskConfig,
        options: ShowOptions,
        now_ms: u64,
    ) -> Result<Show> {
        let cat = incoming::catalogue(&pack)
            .context("the pack has no character with a scheme and a clip")?;
        let mut kiosk = Kiosk::new(cat, config.idle_return_ms, now_ms);
        // A character that cannot be shown here (a tree too large for this
        // GPU) is left out and the loop starts with the next; only when
        // none can be shown does the show fail.
        let mut left_out = Vec::new();
        let current = loop {
            let showing = kiosk.showing();
            let id = kiosk.catalogue.characters[showing.character].id.clone();
            let made = Prepared::with_scheme_index(&pack, &id, showing.scheme)
                .and_then(|p| Current::upload(gpu, renderer, &pack, showing.character, p));
            match made {
                Ok(current) => break current,
                Err(e) if kiosk.withdraw(showing.character, now_ms) => {
                    tracing::warn!("cannot show {id}: {e:#}");
                    left_out.push(format!(
                        "cannot show {id}: {e:#}; it is left out until the pack changes"
                    ));
                }
                Err(e) => {
                    return Err(e.context(format!("cannot show {id}, nor any other character")))
                }
            }
        };
        let pacing = Pacing::new(&config, options.splat_budget, options.start_threshold_px);
        let mut show = Show {
            loader: Loader::new(pack.clone()),
            layers: Layers::new(gpu, renderer, &pack),
            pack,
            config,
            kiosk,
            options,
            current,
            pacing,
            look: None,
            colour_format: renderer.colour_format,
            adapter: gpu.adapter_info.name.clone(),
            clip_clock: ClipClock::default(),
            opening: Opening::default(),
            staff: Staff::default(),
            incoming: None,
            pack_switches: 0,
            metrics: None,
        };
        let font = show.layers.font_problem(&show.pack);
        for m in left_out
            .into_iter()
            .chain(show.missing_characters())
            .chain(font)
        {
            show.message(now_ms, m);
        }
        Ok(show)
    }

    /// Rebuilds everything on the GPU (after a lost device) on `gpu`.
    pub fn rebuild(&mut self, gpu: &Gpu, renderer: &Renderer) -> Result<()> {
        let id = self.current.character.entry.id.clone();
        let prepared = Prepared::with_scheme_index(&self.pack, &id, self.current.scheme)?;
        self.current = Current::upload(gpu, renderer, &self.pack, self.current.index, prepared)?;
        self.layers = Layers::new(gpu, renderer, &self.pack);
        self.colour_format = renderer.colour_format;
        self.adapter = gpu.adapter_info.name.clone();
        Ok(())
    }

    /// The presented frames' times so far.
    pub fn stats(&self) -> &FrameStats {
        &self.pacing.stats
    }

    /// Bytes of the GPU buffers and textures the show holds (the face and
    /// the overlay; the target belongs to the caller).
    pub fn gpu_bytes(&self) -> u64 {
        self.current.face.gpu_bytes() + self.layers.gpu_bytes()
    }

    /// Says where the pack came from on the staff screen.
    pub fn set_pack_source(&mut self, source: String) {
        if let Some(m) = &self.metrics {
            m.set_pack(&self.pack.manifest, &source);
        }
        self.staff.pack_source = source;
    }

    pub fn set_trust_warning(&mut self, warning: Option<String>) {
        self.staff.trust_warning = warning;
    }

    /// Keeps `metrics` up to date from now on.
    pub fn set_metrics(&mut self, metrics: Arc<Metrics>) {
        metrics.set_pack(&self.pack.manifest, &self.staff.pack_source);
        self.metrics = Some(metrics);
    }

    /// The panel's connection, as its thread last saw it.
    pub fn panel_state(&self, connected: bool, garbled: u64) {
        if let Some(m) = &self.metrics {
            m.panel_connected.set(connected as i64);
            m.panel_garbled.set(garbled as i64);
        }
    }

    /// A line for staff while something is under way; `None` clears it.
    pub fn set_notice(&mut self, notice: Option<String>) {
        self.staff.notice = notice;
    }

    /// Input from outside the frame loop, taken at `now_ms`.
    pub fn apply(&mut self, control: Control, now_ms: u64) {
        match control {
            Control::Act(a) => self.act(&a, now_ms),
            Control::Message(m) => self.message(now_ms, m),
            Control::Notice(n) => self.set_notice(n),
            Control::Pack(p) => self.offer_pack(p, now_ms),
            Control::Panel { connected, garbled } => self.panel_state(connected, garbled),
        }
    }

    /// A pack to play from the end of the current clip (its first
    /// character is prepared meanwhile, off the frame loop).
    pub fn offer_pack(&mut self, pack: Arc<LoadedPack>, now_ms: u64) {
        match Incoming::new(pack, self.config.idle_return_ms, now_ms) {
            Ok(incoming) => self.incoming = Some(incoming),
            Err(why) => self.message(now_ms, why),
        }
    }

    /// Whether a pack offered while playing is still being prepared.
    pub fn pack_arriving(&self) -> bool {
        self.incoming.is_some()
    }

    /// Switches to the incoming pack once it is prepared and a clip has
    /// just begun (or the exhibit is closed).
    fn follow_incoming(&mut self, gpu: &Gpu, renderer: &Renderer, now_ms: u64) {
        let Some(inc) = self.incoming.as_mut() else {
            return;
        };
        match inc.poll() {
            Ok(true) => {}
            Ok(false) => return,
            Err(why) => {
                self.incoming = None;
                self.message(now_ms, why);
                return;
            }
        }
        let showing = self.kiosk.showing();
        let clip_began = self.look.is_some_and(|l| l.3 != showing.started_ms);
        if self.opening.is_open() && !clip_began {
            return;
        }
        let Some((inc, prepared)) = self.incoming.take().and_then(Incoming::arrived) else {
            return;
        };
        match Current::upload(gpu, renderer, &inc.pack, inc.first, prepared) {
            Ok(current) => self.switch_pack(gpu, renderer, inc, current, now_ms),
            Err(e) => self.message(
                now_ms,
                format!("the new pack cannot be shown: {e:#}; playing on"),
            ),
        }
    }

    fn switch_pack(
        &mut self,
        gpu: &Gpu,
        renderer: &Renderer,
        inc: Incoming,
        current: Current,
        now_ms: u64,
    ) {
        self.current = current;
        self.kiosk = Kiosk::new(inc.catalogue, self.config.idle_return_ms, now_ms);
        self.loader = inc.loader;
        self.layers.set_font(gpu, renderer, &inc.pack);
        let m = &inc.pack.manifest;
        let line = format!(
            "now playing {} {} (sequence {})",
            m.name, m.version, m.sequence
        );
        tracing::info!("{line}");
        let source = format!("installed while playing: {} {}", m.name, m.version);
        self.pack = inc.pack;
        self.set_pack_source(source);
        self.pack_switches += 1;
        let font = self.layers.font_problem(&self.pack);
        for m in self.missing_characters().into_iter().chain(font) {
            self.message(now_ms, m);
        }
    }

    /// Plays the clips' sound from now on (the window does; headless runs
    /// on a simulated clock, faster than sound could follow).
    pub fn enable_audio(&mut self, now_ms: u64) {
        if let Some(m) = self.clip_clock.enable_audio(self.config.sound.volume) {
            self.message(now_ms, m);
        }
    }

    /// Plays the clips' sound on `card` (a test's own, whose rate it
    /// knows) from now on.
    pub fn use_sound_card(&mut self, card: Box<dyn SoundCard>) {
        self.clip_clock.use_card(card);
    }

    pub fn audio(&self) -> Option<&dyn SoundCard> {
        self.clip_clock.audio()
    }

    /// The local date and time for opening and quiet hours.
    pub fn set_local_time(&mut self, at: Civil) {
        self.opening.set_local_time(at);
    }

    /// Whether the exhibit is within its opening hours.
    pub fn is_open(&self) -> bool {
        self.opening.is_open()
    }

    /// Opens or closes on the hours: closed, the screen is black and the
    /// sound silent; at opening the attract loop starts from its top.
    fn follow_hours(&mut self, now_ms: u64) {
        let Some((open, failed)) = self.opening.follow(&self.config) else {
            return;
        };
        if open {
            self.kiosk = Kiosk::new(
                self.kiosk.catalogue.clone(),
                self.config.idle_return_ms,
                now_ms,
            );
        }
        if let Some(m) = failed {
            self.message(now_ms, m);
        }
    }

    /// The clip's time: the sound's position while the clip has sound,
    /// else the display clock; starts and stops the clip's sound.
    fn clip_time(&mut self, showing: &Showing, now_ms: u64) -> f64 {
        let display_ms = self.kiosk.clip_ms(now_ms) as f64;
        let volume = self
            .opening
            .local_time()
            .map(|at| self.config.sound.volume_at(at.minute));
        // Sound starts once the clip's own face is drawn.
        let ready = self.opening.is_open() && showing.character == self.current.index;
        let key = ready.then_some(ClipKey {
            character: showing.character,
            clip: showing.clip,
            started_ms: showing.started_ms,
        });
        let (tracks, pack) = (&self.current.character.tracks, &self.pack);
        let wav = || {
            tracks
                .get(showing.clip)
                .map(|(_, t)| t.audio.as_str())
                .filter(|a| !a.is_empty())
                .and_then(|a| pack.file(a).ok())
        };
        let (clip_ms, said) = self.clip_clock.clip_ms(display_ms, volume, key, wav);
        if let Some(m) = said {
            self.message(now_ms, m);
        }
        clip_ms
    }

    /// Messages for staff so far.
    pub fn messages_shown(&self) -> u64 {
        self.staff.messages_shown()
    }

    /// Every distinct message said so far (the first 64), for reports.
    pub fn messages_said(&self) -> &[String] {
        self.staff.messages_said()
    }

    pub fn message(&mut self, now_ms: u64, text: String) {
        if let Some(m) = &self.metrics {
            m.staff_messages.inc();
        }
        self.staff.message(now_ms, text);
    }

    fn missing_characters(&self) -> Vec<String> {
        staff::missing_characters(&self.config.buttons, &self.kiosk.catalogue)
    }

    /// A visitor's or technician's action.
    pub fn act(&mut self, action: &Action, now_ms: u64) {
        if let Action::Character(id) = action {
            if self.kiosk.catalogue.find(id).is_none() {
                let text = format!(
                    "a button asks for character {id:?}, which this pack does not have (it has {})",
                    staff::character_ids(&self.kiosk.catalogue)
                );
                // Once on screen is enough while it is still up.
                if !self.staff.is_up(&text) {
                    self.message(now_ms, text);
                }
                return;
            }
        }
        match self.kiosk.act(action, now_ms) {
            Some(Request::NextShape) => {
                self.options.shape = self.options.shape.next();
                tracing::info!("splat shape: {}", self.options.shape);
            }
            Some(Request::Staff) => self.staff.open_screen(now_ms),
            None => {}
        }
    }

    /// A character that cannot be shown: said once, and left out of the
    /// loop and of visitors' choices until the pack changes (so it is not
    /// loaded again every frame), while what plays goes on.
    fn withdraw(&mut self, character: usize, why: &str, now_ms: u64) {
        let id = self.kiosk.catalogue.characters[character].id.clone();
        self.kiosk.withdraw(character, now_ms);
        self.message(
            now_ms,
            format!("cannot show {id}: {why}; it is left out until the pack changes"),
        );
    }

    fn follow_kiosk(&mut self, gpu: &Gpu, renderer: &Renderer, now_ms: u64) {
        let wanted = self.kiosk.showing();
        // Withdrawn and nothing else to go to: the face shown stays.
        if wanted.character != self.current.index && !self.kiosk.is_withdrawn(wanted.character) {
            let id = &self.kiosk.catalogue.characters[wanted.character].id;
            self.loader.want(wanted.character, id, wanted.scheme);
            let made = match self.loader.ready() {
                Some(Ok(prepared)) => Some(
                    Current::upload(gpu, renderer, &self.pack, wanted.character, prepared)
                        .map_err(|e| format!("{e:#}")),
                ),
                Some(Err(e)) => Some(Err(format!("{e:#}"))),
                None => None,
            };
            match made {
                Some(Ok(c)) => self.current = c,
                Some(Err(why)) => self.withdraw(wanted.character, &why, now_ms),
                None => {}
            }
        }
        let wanted = self.kiosk.showing();
        if wanted.character == self.current.index {
            if let Err(why) = self.current.follow_scheme(gpu, &self.pack, wanted.scheme) {
                self.message(now_ms, why);
            }
        }
        if let Some(scheme) = self.current.paint_wanted() {
            let scheme = scheme.to_string();
            self.loader.want_paint(&self.current.character, &scheme);
        }
        if let Some(ready) = self.loader.paint_ready() {
            self.current.paint_arrived(gpu, ready);
        }
        self.current.stream(gpu);
    }

    /// Records the time from the previous frame's presentation to this
    /// one's: a frame later than one and a half intervals missed its
    /// display refresh.
    pub fn record_present(&mut self, seconds: f32) {
        let (late, splats) = self.pacing.presented(seconds);
        if let Some(m) = &self.metrics {
            m.frame(seconds, late, splats);
            m.audio_open
                .set(self.audio().is_some_and(|a| a.has_device()) as i64);
            let face = &self.current.face;
            let paint = face.memory().paint;
            m.gpu_memory(face.gpu_bytes() - paint, paint, self.layers.gpu_bytes());
            // RSS moves slowly and costs a read of /proc: once in 60 frames
            // (the first among them), not in every frame.
            if m.frames.get() % 60 == 1 {
                m.resident_bytes
                    .set(crate::headless::resident_bytes()[0] as i64);
            }
        }
    }

    /// The show goes on to `now_ms` without a picture, while no display
    /// shows one (unplugged, switched off, hidden): the hours, the loop,
    /// a pack arriving and the sound keep time as if frames were drawn,
    /// so the face that comes back is the one the sound is at.
    pub fn keep_time(&mut self, gpu: &Gpu, renderer: &Renderer, now_ms: u64) {
        self.advance(gpu, renderer, now_ms);
    }

    /// Moves every clock-driven part of the show to `now_ms`: what is
    /// showing and the clip's time.
    fn advance(&mut self, gpu: &Gpu, renderer: &Renderer, now_ms: u64) -> (Showing, f64) {
        self.follow_hours(now_ms);
        self.kiosk.tick(now_ms);
        self.follow_incoming(gpu, renderer, now_ms);
        self.follow_kiosk(gpu, renderer, now_ms);
        let showing = self.kiosk.showing();
        let clip_ms = self.clip_time(&showing, now_ms);
        (showing, clip_ms)
    }

    /// Draws the frame at `now_ms` (animation time, advanced by whole
    /// display intervals) into `picture` (a crossfade needs it to allow
    /// COPY_SRC; without, switches cut).
    pub fn frame(
        &mut self,
        gpu: &Gpu,
        renderer: &Renderer,
        picture: &wgpu::Texture,
        attachments: &Attachments,
        now_ms: u64,
    ) -> FrameInfo {
        let started = Instant::now();
        let view = picture.create_view(&Default::default());
        let colour = &view;
        self.pacing.begin(&self.current.face);
        let (showing, clip_ms) = self.advance(gpu, renderer, now_ms);
        // The last step of grace on a slow GPU: at the narrowest samples,
        // the colour column instead of the textures' lookups.
        let narrowest = self.pacing.leaf_reach() <= lianpu_anim::lod::MIN_LEAF_REACH * 1.001;
        self.current.set_strained(gpu, narrowest);
        let caption = if self.opening.is_open() {
            let settings = current::DrawSettings {
                threshold_px: self.pacing.threshold_px(),
                leaf_reach: self.pacing.leaf_reach(),
                small_px: self.config.compute_splats_px,
                shape: self.options.shape,
                light: scene::lighting(&self.config.light),
            };
            let at = (showing.character == self.current.index).then_some((showing.clip, clip_ms));
            let scale = self.pacing.scale();
            let size = (attachments.width, attachments.height);
            let smaller = scale < 1.0;
            let (view, drawn_attachments) = if smaller {
                let small = self.layers.upscale.target(gpu, renderer, size, scale);
                (&small.colour_view, &small.attachments)
            } else {
                self.layers.upscale.release();
                (colour, attachments)
            };
            let caption = self
                .current
                .draw(gpu, renderer, view, drawn_attachments, &settings, at);
            if smaller {
                self.layers.upscale.draw(gpu, colour, size);
            }
            caption
        } else {
            renderer.clear(gpu, colour);
            None
        };
        let switched = self.switched(&showing);
        self.layers.crossfade(
            gpu,
            picture,
            colour,
            switched,
            self.config.crossfade_ms,
            now_ms,
        );
        self.pacing.submitted(gpu, started);
        let shown = caption
            .clone()
            .filter(|_| self.options.captions)
            .filter(|(zh, en)| !zh.trim().is_empty() || !en.trim().is_empty());
        let size = (attachments.width, attachments.height);
        let lines = self.staff_lines(now_ms);
        self.layers.set_text(gpu, lines, shown, size);
        let attention = self.config.staff_indicator && self.staff.wants_attention(now_ms);
        self.layers.set_indicator(gpu, attention, size);
        self.layers.draw_text(gpu, colour);
        let wide = self.current.character.reach.wider_than_made();
        if let Some(news) = self.pacing.end(gpu, &mut self.current.face, wide) {
            self.message(now_ms, news);
        }
        FrameInfo {
            showing: Some(showing),
            clip_ms,
            threshold_px: self.pacing.threshold_px(),
            scale: self.pacing.scale(),
            leaf_reach: self.pacing.leaf_reach(),
            splats: self.pacing.splats(),
            splat_room: self.current.face.splat_room(),
            loaded: self.current.face.loaded(),
            drawn_character: self.current.index,
            textured: self.current.face.is_textured(),
            caption,
        }
    }

    /// Whether what this frame shows differs from the last frame's (a
    /// switch, which the crossfade fades across).
    fn switched(&mut self, showing: &Showing) -> bool {
        let look = (
            self.current.index,
            self.current.scheme,
            showing.clip,
            showing.started_ms,
            self.opening.is_open(),
        );
        let switched = self.look.is_some_and(|l| l != look);
        self.look = Some(look);
        switched
    }

    fn staff_lines(&mut self, now_ms: u64) -> Vec<(String, bool)> {
        let (character, splats) = (&self.current.character.entry.id, self.pacing.splats());
        let figures = staff::Figures {
            manifest: &self.pack.manifest,
            adapter: &self.adapter,
            colour_format: self.colour_format,
            frames_per_second: self.config.frames_per_second,
            stats: &self.pacing.stats,
            character,
            splats: splats.unwrap_or(0),
            threshold_px: self.pacing.threshold_px(),
            scale: self.pacing.scale(),
            narrowing: self.pacing.narrowing(),
            loaded: self.current.face.loaded(),
            shape: self.options.shape,
        };
        self.staff.lines(now_ms, &figures)
    }
}
