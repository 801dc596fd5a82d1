//! The exhibit as it runs, frame by frame, independent of where frames go
//! (a window's surface, or a texture in tests and benchmarks): the kiosk
//! state machine chooses what to show, a loader thread prepares the next
//! character while the current one keeps playing, the face streams onto
//! the GPU coarse levels first, the clip sampler gives the pose, the LOD
//! controller holds the frame rate, and captions and staff messages are
//! drawn over the face.

use std::sync::mpsc::{self, Receiver};
use std::sync::{Arc, Mutex};
use std::time::Instant;

use crate::metrics::Metrics;
use anyhow::{Context, Result};
use lianpu_anim::clip;
use lianpu_anim::lod::{FrameStats, LodConfig, LodController};
use lianpu_anim::media_clock::MediaClock;
use lianpu_kiosk::kiosk::Request;
use lianpu_kiosk::{
    Action, Catalogue, CharacterInfo, Civil, ClipInfo, Kiosk, KioskConfig, Light, Showing,
};
use lianpu_render::{
    Attachments, Cut, Dissolve, Face, FacePlan, Gpu, Lighting, Overlay, Renderer, Shape, TextLayer,
    View,
};

use crate::audio::{Audio, ClipKey};
use crate::library::{Character, LoadedPack};
use crate::scene;
use crate::text;

/// Nodes uploaded before a new face is first drawn, and per frame after.
const FIRST_NODES: usize = 32_768;
const NODES_PER_FRAME: usize = 262_144;
/// How long the staff screen and an error message stay up.
const STAFF_MS: u64 = 20_000;
const MESSAGE_MS: u64 = 30_000;
const WARM_UP_FRAMES: u64 = 5;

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

/// A character made ready off the frame loop: parsed, its face planned,
/// its colours read; what is left is the GPU's part.
struct Prepared {
    character: Arc<Character>,
    plan: FacePlan,
    colours: Vec<u8>,
    scheme: usize,
}

fn prepare(pack: &LoadedPack, id: &str, scheme: usize) -> Result<Prepared> {
    let (character, tree) = Character::load_with_tree(pack, id)?;
    let scheme = scheme.min(character.entry.schemes.len().saturating_sub(1));
    let colours = character.colours(pack, &character.entry.schemes[scheme].id)?;
    let plan = FacePlan::in_source(&tree, (*pack.bytes).as_ref())?;
    Ok(Prepared {
        character: Arc::new(character),
        plan,
        colours,
        scheme,
    })
}

/// One long-lived thread that prepares characters, newest request first:
/// a visitor pressing through every character starts no thread per press
/// (each thread's allocations stayed in its own malloc arena), and requests
/// overtaken by a newer one are skipped, never prepared.
struct Loader {
    requests: mpsc::Sender<(usize, String, usize)>,
    results: Receiver<(usize, Result<Prepared>)>,
    /// The character asked for last, until its result arrives.
    pending: Option<usize>,
}

impl Loader {
    fn new(pack: Arc<LoadedPack>) -> Loader {
        let (requests, inbox) = mpsc::channel::<(usize, String, usize)>();
        let (outbox, results) = mpsc::channel();
        std::thread::Builder::new()
            .name("lianpu-loader".into())
            .spawn(move || {
                while let Ok(mut request) = inbox.recv() {
                    while let Ok(newer) = inbox.try_recv() {
                        request = newer;
                    }
                    let (index, id, scheme) = request;
                    if outbox.send((index, prepare(&pack, &id, scheme))).is_err() {
                        return;
                    }
                }
            })
            .expect("a thread for the loader");
        Loader {
            requests,
            results,
            pending: None,
        }
    }

    /// Asks for character `index` unless it is already on its way.
    fn want(&mut self, index: usize, id: &str, scheme: usize) {
        if self.pending != Some(index) {
            let _ = self.requests.send((index, id.to_owned(), scheme));
            self.pending = Some(index);
        }
    }

    /// The character last asked for, once prepared; older results are dropped.
    fn ready(&mut self) -> Option<Result<Prepared>> {
        while let Ok((index, result)) = self.results.try_recv() {
            if Some(index) == self.pending {
                self.pending = None;
                return Some(result);
            }
        }
        None
    }
}

struct Current {
    index: usize,
    character: Arc<Character>,
    face: Face,
    scheme: usize,
}

/// Staff lines (warning or not), the caption (Chinese, English), the frame size.
type TextShown = (Vec<(String, bool)>, Option<(String, String)>, (u32, u32));

/// When a frame started, and how long it took once the GPU finished it.
type FrameWork = (Instant, Option<f32>);

/// What a frame did, for the caller's records.
#[derive(Clone, Debug, Default)]
pub struct FrameInfo {
    pub showing: Option<Showing>,
    pub threshold_px: f32,
    pub splats: Option<u32>,
    /// How many splats the current face's list holds, where a cut can
    /// outgrow it.
    pub splat_room: Option<u32>,
    /// Nodes of the current face on the GPU, of its total.
    pub loaded: (u32, u32),
    /// The character drawn (the previous one while the next loads).
    pub drawn_character: usize,
    /// The caption shown: Chinese, English.
    pub caption: Option<(String, String)>,
}

pub struct Show {
    pack: Arc<LoadedPack>,
    pub config: KioskConfig,
    pub kiosk: Kiosk,
    options: ShowOptions,
    current: Current,
    loader: Loader,
    lod: LodController,
    /// Seconds from a frame's start to the GPU finishing it (the LOD
    /// controller's input), written by the GPU's completion callback.
    work: Arc<Mutex<Option<FrameWork>>>,
    pub stats: FrameStats,
    layers: Layers,
    /// What the text layer shows now (staff lines, caption, frame size).
    text_shown: TextShown,
    /// When the running crossfade began.
    fade_from: Option<u64>,
    /// What the last frame showed: character drawn, scheme, clip, its
    /// start, open.
    look: Option<(usize, usize, usize, u64, bool)>,
    staff_until: u64,
    messages: Vec<(u64, String)>,
    splats: Option<u32>,
    colour_format: wgpu::TextureFormat,
    adapter: String,
    frames_seen: u64,
    messages_shown: u64,
    audio: Option<Audio>,
    clock: MediaClock,
    /// The local date and time, as the caller last gave it (opening and
    /// quiet hours); `None`: always open, full volume.
    local_time: Option<Civil>,
    open: bool,
    said: Vec<String>,
    /// A pack installed while playing, being prepared; it replaces the
    /// playing one when a clip ends.
    incoming: Option<Incoming>,
    /// A line for staff while something is under way (an import).
    notice: Option<String>,
    /// Where the pack came from, for the staff screen.
    pack_source: String,
    /// Said beside the pack on the staff screen whatever pack plays (the
    /// demo key trusted).
    trust_warning: Option<String>,
    /// Packs switched to while playing.
    pub pack_switches: u64,
    metrics: Option<Arc<Metrics>>,
}

/// A new pack with its first character on the way.
struct Incoming {
    pack: Arc<LoadedPack>,
    catalogue: Catalogue,
    loader: Loader,
    first: usize,
    prepared: Option<Prepared>,
}

/// What is drawn over the face: captions and staff text with their boxes,
/// and the crossfade's pictures; made again on a new device.
struct Layers {
    text: TextLayer,
    caption_box: Overlay,
    staff_box: Overlay,
    dissolve: Dissolve,
}

impl Layers {
    fn new(gpu: &Gpu, renderer: &Renderer, pack: &LoadedPack) -> Layers {
        Layers {
            text: text_layer(gpu, renderer, pack),
            caption_box: Overlay::new(gpu, renderer.colour_format),
            staff_box: Overlay::new(gpu, renderer.colour_format),
            dissolve: Dissolve::new(gpu, renderer.colour_format),
        }
    }

    fn gpu_bytes(&self) -> u64 {
        self.caption_box.gpu_bytes() + self.staff_box.gpu_bytes() + self.dissolve.gpu_bytes()
    }
}

/// The renderer's lights from the config's.
pub fn lighting(light: &Light) -> Lighting {
    if !light.lit {
        return Lighting::UNLIT;
    }
    Lighting {
        key_direction: glam::Vec3::from(light.key_direction),
        key: light.key,
        fill: light.fill,
        ambient: light.ambient,
    }
}

fn catalogue(pack: &LoadedPack) -> Option<Catalogue> {
    let characters = pack
        .manifest
        .characters
        .iter()
        .map(|c| CharacterInfo {
            id: c.id.clone(),
            schemes: c.schemes.iter().map(|s| s.id.clone()).collect(),
            clips: c
                .clips
                .iter()
                .map(|k| ClipInfo {
                    id: k.id.clone(),
                    duration_ms: k.duration_ms,
                })
                .collect(),
        })
        .collect();
    let attract: Vec<(String, String, String)> = pack
        .manifest
        .attract
        .iter()
        .map(|a| (a.character.clone(), a.scheme.clone(), a.clip.clone()))
        .collect();
    Catalogue::new(characters, &attract)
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
        let cat = catalogue(&pack).context("the pack has no character with a scheme and a clip")?;
        let mut kiosk = Kiosk::new(cat, config.idle_return_ms, now_ms);
        // A character that cannot be shown here (a tree too large for this
        // GPU) is left out and the loop starts with the next; only when
        // none can be shown does the show fail.
        let mut left_out = Vec::new();
        let current = loop {
            let showing = kiosk.showing();
            let id = kiosk.catalogue.characters[showing.character].id.clone();
            let made = prepare(&pack, &id, showing.scheme).and_then(|prepared| {
                Show::make_current(gpu, renderer, &pack, showing.character, prepared)
            });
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
        let lod = LodController::new(
            LodConfig::for_rate(config.frames_per_second, options.splat_budget),
            options.start_threshold_px,
        );
        let pack_for_loader = pack.clone();
        let layers = Layers::new(gpu, renderer, &pack);
        let mut show = Show {
            pack,
            config,
            kiosk,
            options,
            current,
            loader: Loader::new(pack_for_loader),
            lod,
            work: Arc::new(Mutex::new(None)),
            stats: FrameStats::default(),
            layers,
            text_shown: Default::default(),
            fade_from: None,
            look: None,
            staff_until: 0,
            messages: Vec::new(),
            splats: None,
            colour_format: renderer.colour_format,
            adapter: gpu.adapter_info.name.clone(),
            frames_seen: 0,
            messages_shown: 0,
            audio: None,
            clock: MediaClock::default(),
            local_time: None,
            open: true,
            said: Vec::new(),
            incoming: None,
            notice: None,
            pack_source: String::new(),
            trust_warning: None,
            pack_switches: 0,
            metrics: None,
        };
        for m in left_out.into_iter().chain(show.missing_characters()) {
            show.message(now_ms, m);
        }
        Ok(show)
    }

    fn make_current(
        gpu: &Gpu,
        renderer: &Renderer,
        pack: &LoadedPack,
        index: usize,
        prepared: Prepared,
    ) -> Result<Current> {
        let face = Face::streaming(
            gpu,
            renderer,
            prepared.plan,
            &prepared.colours,
            pack.bytes.clone(),
            FIRST_NODES,
        )?;
        Ok(Current {
            index,
            character: prepared.character,
            face,
            scheme: prepared.scheme,
        })
    }

    /// Rebuilds everything on the GPU (after a lost device) on `gpu`.
    pub fn rebuild(&mut self, gpu: &Gpu, renderer: &Renderer) -> Result<()> {
        let id = self.current.character.entry.id.clone();
        let prepared = prepare(&self.pack, &id, self.current.scheme)?;
        self.current = Show::make_current(gpu, renderer, &self.pack, self.current.index, prepared)?;
        self.layers = Layers::new(gpu, renderer, &self.pack);
        self.text_shown = Default::default();
        self.fade_from = None;
        self.colour_format = renderer.colour_format;
        self.adapter = gpu.adapter_info.name.clone();
        Ok(())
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
        self.pack_source = source;
    }

    pub fn set_trust_warning(&mut self, warning: Option<String>) {
        self.trust_warning = warning;
    }

    /// Keeps `metrics` up to date from now on.
    pub fn set_metrics(&mut self, metrics: Arc<Metrics>) {
        metrics.set_pack(&self.pack.manifest, &self.pack_source);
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
        self.notice = notice;
    }

    /// A pack to play from the end of the current clip (its first
    /// character is prepared meanwhile, off the frame loop).
    pub fn offer_pack(&mut self, pack: Arc<LoadedPack>, now_ms: u64) {
        let Some(catalogue) = catalogue(&pack) else {
            self.message(
                now_ms,
                "the new pack has no character with a scheme and a clip: not played".into(),
            );
            return;
        };
        let first = Kiosk::new(catalogue.clone(), self.config.idle_return_ms, now_ms).showing();
        let mut loader = Loader::new(pack.clone());
        loader.want(
            first.character,
            &catalogue.characters[first.character].id,
            first.scheme,
        );
        self.incoming = Some(Incoming {
            pack,
            catalogue,
            loader,
            first: first.character,
            prepared: None,
        });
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
        if inc.prepared.is_none() {
            match inc.loader.ready() {
                Some(Ok(p)) => inc.prepared = Some(p),
                Some(Err(e)) => {
                    self.incoming = None;
                    self.message(
                        now_ms,
                        format!("the new pack cannot be shown: {e:#}; playing on"),
                    );
                    return;
                }
                None => return,
            }
        }
        let showing = self.kiosk.showing();
        let clip_began = self.look.is_some_and(|l| l.3 != showing.started_ms);
        if self.open && !clip_began {
            return;
        }
        let inc = self.incoming.take().expect("checked above");
        let prepared = inc.prepared.expect("checked above");
        match Show::make_current(gpu, renderer, &inc.pack, inc.first, prepared) {
            Ok(current) => {
                self.current = current;
                self.kiosk = Kiosk::new(inc.catalogue, self.config.idle_return_ms, now_ms);
                self.loader = inc.loader;
                self.layers.text = text_layer(gpu, renderer, &inc.pack);
                self.text_shown = Default::default();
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
                for m in self.missing_characters() {
                    self.message(now_ms, m);
                }
            }
            Err(e) => self.message(
                now_ms,
                format!("the new pack cannot be shown: {e:#}; playing on"),
            ),
        }
    }

    /// Plays the clips' sound from now on (the window does; headless runs
    /// on a simulated clock, faster than sound could follow).
    pub fn enable_audio(&mut self, now_ms: u64) {
        let (audio, said) = Audio::new(self.config.sound.volume);
        if let Some(m) = said {
            self.message(now_ms, m);
        }
        self.audio = Some(audio);
    }

    pub fn audio(&self) -> Option<&Audio> {
        self.audio.as_ref()
    }

    /// The local date and time for opening and quiet hours.
    pub fn set_local_time(&mut self, at: Civil) {
        self.local_time = Some(at);
    }

    /// Whether the exhibit is within its opening hours.
    pub fn is_open(&self) -> bool {
        self.open
    }

    /// Opens or closes on the hours: closed, the screen is black and the
    /// sound silent; at opening the attract loop starts from its top.
    fn follow_hours(&mut self, now_ms: u64) {
        let open = self
            .local_time
            .is_none_or(|at| self.config.hours.is_open(at));
        if open == self.open {
            return;
        }
        self.open = open;
        let command = if open {
            tracing::info!("opening hours: open");
            self.kiosk = Kiosk::new(
                self.kiosk.catalogue.clone(),
                self.config.idle_return_ms,
                now_ms,
            );
            self.config.display_on.clone()
        } else {
            tracing::info!("opening hours: closed");
            self.config.display_off.clone()
        };
        if let Some((program, args)) = command.split_first() {
            match std::process::Command::new(program).args(args).status() {
                Ok(s) if s.success() => {}
                Ok(s) => self.message(now_ms, format!("{} exited with {s}", command.join(" "))),
                Err(e) => self.message(now_ms, format!("cannot run {program}: {e}")),
            }
        }
    }

    /// The clip's time: the sound's position while the clip has sound,
    /// else the display clock; starts and stops the clip's sound.
    fn clip_time(&mut self, showing: &Showing, now_ms: u64) -> f64 {
        let display_ms = self.kiosk.clip_ms(now_ms) as f64;
        let Some(audio) = self.audio.as_mut() else {
            return display_ms;
        };
        let mut said = audio.poll();
        if let Some(at) = self.local_time {
            audio.set_volume(self.config.sound.volume_at(at.minute));
        }
        // Sound starts once the clip's own face is drawn.
        let ready = self.open && showing.character == self.current.index;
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
        if let Some(m) = audio.follow(key, wav, display_ms) {
            said.get_or_insert(m);
        }
        let position = key.and_then(|k| audio.position_ms(k));
        if let Some(m) = said {
            self.message(now_ms, m);
        }
        if position.is_none() {
            self.clock.reset();
        }
        self.clock.clip_ms(display_ms, position)
    }

    /// Messages put on screen for staff so far.
    pub fn messages_shown(&self) -> u64 {
        self.messages_shown
    }

    /// Every distinct message said so far (the first 64), for reports.
    pub fn messages_said(&self) -> &[String] {
        &self.said
    }

    pub fn message(&mut self, now_ms: u64, text: String) {
        tracing::warn!("{text}");
        self.messages_shown += 1;
        if self.said.len() < 64 && !self.said.contains(&text) {
            self.said.push(text.clone());
        }
        self.messages.push((now_ms, text));
        if self.messages.len() > 4 {
            self.messages.remove(0);
        }
    }

    /// What staff should hear about the config against this pack: buttons
    /// that name characters the pack does not have.
    fn missing_characters(&self) -> Vec<String> {
        let buttons = &self.config.buttons;
        buttons
            .press
            .iter()
            .chain(&buttons.long_press)
            .enumerate()
            .filter_map(|(i, a)| match a {
                Some(Action::Character(id)) if self.kiosk.catalogue.find(id).is_none() => {
                    let button = i % buttons.press.len().max(1);
                    Some(format!(
                        "button {button} asks for character {id:?}, which this pack does not have (it has {})",
                        self.character_ids()
                    ))
                }
                _ => None,
            })
            .collect()
    }

    fn character_ids(&self) -> String {
        self.kiosk
            .catalogue
            .characters
            .iter()
            .map(|c| c.id.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    }

    /// A visitor's or technician's action; returns a new shape when the
    /// action asked for one.
    pub fn act(&mut self, action: &Action, now_ms: u64) {
        if let Action::Character(id) = action {
            if self.kiosk.catalogue.find(id).is_none() {
                let text = format!(
                    "a button asks for character {id:?}, which this pack does not have (it has {})",
                    self.character_ids()
                );
                // Once on screen is enough while it is still up.
                if !self.messages.iter().any(|(_, m)| *m == text) {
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
            Some(Request::Staff) => self.staff_until = now_ms + STAFF_MS,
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
                    Show::make_current(gpu, renderer, &self.pack, wanted.character, prepared)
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
        if wanted.character == self.current.index && wanted.scheme != self.current.scheme {
            let scheme = self.current.character.entry.schemes[wanted.scheme]
                .id
                .clone();
            match self.current.character.colours(&self.pack, &scheme) {
                Ok(c) => {
                    self.current.face.set_colours(gpu, &c);
                    self.current.scheme = wanted.scheme;
                }
                Err(e) => self.message(now_ms, format!("cannot switch to {scheme}: {e}")),
            }
        }
        if !self.current.face.is_complete() {
            self.current.face.stream(gpu, NODES_PER_FRAME);
        }
    }

    /// Records the time from the previous frame's presentation to this
    /// one's: a frame later than one and a half intervals missed its
    /// display refresh.
    pub fn record_present(&mut self, seconds: f32) {
        let late = self.lod.config.interval * 1.5;
        let splats = self.splats.unwrap_or(0);
        self.stats.record(seconds, splats, late);
        if let Some(m) = &self.metrics {
            m.frame(seconds, seconds > late, splats);
            m.audio_open
                .set(self.audio.as_ref().is_some_and(|a| a.has_device()) as i64);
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
        // Feed back the last frame the GPU finished.
        let finished = self
            .work
            .lock()
            .ok()
            .and_then(|mut w| w.as_mut().and_then(|w| w.1.take()));
        // The first frames compile pipelines and upload the tree: their
        // time says nothing about the load.
        if let Some(work) = finished.filter(|_| self.frames_seen > WARM_UP_FRAMES) {
            tracing::trace!("frame work {:.1} ms", work * 1000.0);
            let room = self.current.face.splat_room().unwrap_or(u32::MAX);
            self.lod.update_within(work, self.splats.unwrap_or(0), room);
        }
        self.frames_seen += 1;
        let (showing, clip_ms) = self.advance(gpu, renderer, now_ms);
        let ch = self.current.character.clone();
        let (weights, rotation, caption) = match ch.tracks.get(showing.clip) {
            Some((_, track)) if self.open && showing.character == self.current.index => {
                let s = clip::sample(track, clip_ms);
                (
                    s.state.weights,
                    s.state.rotation,
                    s.caption.map(|(zh, en)| (zh.to_string(), en.to_string())),
                )
            }
            _ => (Vec::new(), [0.0; 3], None),
        };
        if self.open {
            let def = ch.deformed(&weights);
            self.current.face.set_pose(gpu, &def, &ch.neutral);
            let camera = scene::framing(
                ch.head,
                rotation,
                1.0,
                attachments.width,
                attachments.height,
            );
            let view = View {
                camera: &camera,
                cut: Cut::Hybrid {
                    threshold_px: self.lod.threshold_px(),
                    small_px: self.config.compute_splats_px,
                },
                shape: self.options.shape,
                light: lighting(&self.config.light),
            };
            renderer.render(gpu, &self.current.face, &view, colour, attachments);
        } else {
            renderer.clear(gpu, colour);
        }
        self.crossfade(gpu, picture, colour, &showing, now_ms);
        let work = self.work.clone();
        *work.lock().expect("not poisoned") = Some((started, None));
        gpu.queue.on_submitted_work_done(move || {
            if let Ok(mut w) = work.lock() {
                if let Some((t0, done)) = w.as_mut() {
                    *done = Some(t0.elapsed().as_secs_f32());
                }
            }
        });
        self.update_overlay(
            gpu,
            now_ms,
            caption.clone(),
            (attachments.width, attachments.height),
        );
        self.layers.caption_box.draw(gpu, colour);
        self.layers.staff_box.draw(gpu, colour);
        self.layers.text.draw(gpu, colour);
        self.splats = self.current.face.recent_splat_count(gpu).or(self.splats);
        FrameInfo {
            showing: Some(showing),
            threshold_px: self.lod.threshold_px(),
            splats: self.splats,
            splat_room: self.current.face.splat_room(),
            loaded: self.current.face.loaded(),
            drawn_character: self.current.index,
            caption,
        }
    }

    /// After a switch (of the character drawn, its scheme, the clip or its
    /// start, or the hours), lays the picture shown last over the new one,
    /// fading out over `crossfade_ms`; every frame (before captions and
    /// staff text) is remembered as the picture a switch would fade from.
    fn crossfade(
        &mut self,
        gpu: &Gpu,
        picture: &wgpu::Texture,
        colour: &wgpu::TextureView,
        showing: &Showing,
        now_ms: u64,
    ) {
        let fade_ms = self.config.crossfade_ms;
        let look = (
            self.current.index,
            self.current.scheme,
            showing.clip,
            showing.started_ms,
            self.open,
        );
        let switched = self.look.is_some_and(|l| l != look);
        self.look = Some(look);
        if fade_ms == 0 {
            return;
        }
        if switched && self.layers.dissolve.begin() {
            self.fade_from = Some(now_ms);
        }
        if let Some(t0) = self.fade_from {
            if now_ms < t0 + fade_ms {
                let opacity = 1.0 - (now_ms - t0) as f32 / fade_ms as f32;
                self.layers.dissolve.draw(gpu, colour, opacity);
            } else {
                self.fade_from = None;
            }
        }
        if picture.usage().contains(wgpu::TextureUsages::COPY_SRC) {
            self.layers.dissolve.remember(gpu, picture);
        }
    }

    fn update_overlay(
        &mut self,
        gpu: &Gpu,
        now_ms: u64,
        caption: Option<(String, String)>,
        size: (u32, u32),
    ) {
        self.messages.retain(|(t, _)| now_ms < t + MESSAGE_MS);
        let mut lines: Vec<String> = Vec::new();
        if now_ms < self.staff_until {
            let m = &self.pack.manifest;
            lines.push(format!(
                "LIANPU STAFF - {} {} (sequence {})",
                m.name, m.version, m.sequence
            ));
            if !self.pack_source.is_empty() {
                let warning = self.trust_warning.as_deref().unwrap_or_default();
                let dash = if warning.is_empty() { "" } else { " - " };
                lines.push(format!("pack: {}{dash}{warning}", self.pack_source));
            }
            lines.push(format!("GPU {} - {:?}", self.adapter, self.colour_format));
            let frames = self.stats.frames();
            lines.push(format!(
                "{} fps target - frames {frames} - median {:.1} ms, p99 {:.1} ms (last {}) - missed {} ({:.1}%)",
                self.config.frames_per_second,
                self.stats.frame_quantile(0.5).unwrap_or(0.0) * 1000.0,
                self.stats.frame_quantile(0.99).unwrap_or(0.0) * 1000.0,
                self.stats.window_len(),
                self.stats.deadline_misses(),
                100.0 * self.stats.deadline_misses() as f64 / frames.max(1) as f64
            ));
            let (loaded, total) = self.current.face.loaded();
            lines.push(format!(
                "{} - {} splats - threshold {:.2} px - {loaded}/{total} nodes - {}",
                self.current.character.entry.id,
                self.splats.unwrap_or(0),
                self.lod.threshold_px(),
                self.options.shape
            ));
        }
        lines.extend(self.notice.iter().cloned());
        lines.extend(self.messages.iter().map(|(_, m)| format!("! {m}")));
        let lines: Vec<(String, bool)> = lines
            .into_iter()
            .map(|l| {
                let warning = l.starts_with("! ");
                (l, warning)
            })
            .collect();
        let caption = caption
            .filter(|_| self.options.captions)
            .filter(|(zh, en)| !zh.trim().is_empty() || !en.trim().is_empty());
        let shown = (lines, caption, size);
        if shown == self.text_shown {
            return;
        }
        let caption_panel = shown
            .1
            .as_ref()
            .and_then(|(zh, en)| text::caption_bar(&mut self.layers.text, zh, en, size));
        let staff_panel = text::staff_panel(&mut self.layers.text, &shown.0, size);
        let mut blocks = Vec::new();
        for (panel, overlay) in [
            (&caption_panel, &mut self.layers.caption_box),
            (&staff_panel, &mut self.layers.staff_box),
        ] {
            match panel {
                Some(p) => {
                    let (x, y, w, h) = p.rect;
                    let (w, h) = (w.clamp(1, size.0), h.clamp(1, size.1));
                    // A translucent box keeps the text readable over paint.
                    overlay.fill(gpu, [0, 0, 0, 170], (x, y, w, h), size);
                    blocks.extend(p.blocks.iter().cloned());
                }
                None => overlay.set(gpu, None, (0, 0), size),
            }
        }
        if let Err(e) = self.layers.text.set(gpu, &blocks, size) {
            tracing::warn!("text: {e}");
        }
        self.text_shown = shown;
    }
}

/// The text layer in the pack's own caption font.
fn text_layer(gpu: &Gpu, renderer: &Renderer, pack: &LoadedPack) -> TextLayer {
    let font = pack.caption_font();
    if font.is_none() {
        tracing::warn!("this pack carries no caption font: no captions or staff text");
    }
    TextLayer::new(gpu, renderer.colour_format, font)
}
