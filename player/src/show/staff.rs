//! What the show tells staff: messages (said in the log too), a notice
//! while something is under way, where the pack came from with any
//! standing trust warning, and the figures of the frame loop. All of it is
//! on the staff screen (the staff key or a long press), none of it over
//! the exhibit: visitors see at most the indicator, a small mark while
//! staff have something unread or an import is under way.

use lianpu_anim::lod::FrameStats;
use lianpu_format::pack::Manifest;
use lianpu_kiosk::{Action, ButtonMap, Catalogue};
use lianpu_render::Shape;

/// How long the staff screen stays up.
const STAFF_MS: u64 = 20_000;
/// Messages on the staff screen at once; older ones give way.
const MESSAGES_SHOWN: usize = 4;
/// Distinct messages kept for reports.
const MESSAGES_KEPT: usize = 64;

#[derive(Default)]
pub struct Staff {
    screen_until: u64,
    messages: Vec<(u64, String)>,
    messages_shown: u64,
    /// `messages_shown` when the staff screen last closed: later ones are
    /// unread.
    messages_read: u64,
    said: Vec<String>,
    /// A line while something is under way (an import).
    pub notice: Option<String>,
    /// Where the pack came from, for the staff screen.
    pub pack_source: String,
    /// Said beside the pack on the staff screen whatever pack plays (the
    /// demo key trusted).
    pub trust_warning: Option<String>,
}

/// What the staff screen shows of the frame loop and the face drawn.
pub struct Figures<'a> {
    pub manifest: &'a Manifest,
    pub adapter: &'a str,
    pub colour_format: wgpu::TextureFormat,
    pub frames_per_second: f32,
    pub stats: &'a FrameStats,
    pub character: &'a str,
    pub splats: u32,
    pub threshold_px: f32,
    /// The face's render resolution, as a share of the frame's.
    pub scale: f32,
    /// The samples' reach (in spacings) and how many were drawn narrower
    /// than their spheres, where frames were slow enough to narrow them.
    pub narrowing: Option<(f32, u32)>,
    /// Nodes on the GPU, of the tree's.
    pub loaded: (u32, u32),
    pub shape: Shape,
}

impl Staff {
    /// Says `text` in the log and on the staff screen.
    pub fn message(&mut self, now_ms: u64, text: String) {
        tracing::warn!("{text}");
        self.messages_shown += 1;
        if self.said.len() < MESSAGES_KEPT && !self.said.contains(&text) {
            self.said.push(text.clone());
        }
        self.messages.push((now_ms, text));
        if self.messages.len() > MESSAGES_SHOWN {
            self.messages.remove(0);
        }
    }

    /// Whether `text` is among the latest messages.
    pub fn is_up(&self, text: &str) -> bool {
        self.messages.iter().any(|(_, m)| m == text)
    }

    pub fn open_screen(&mut self, now_ms: u64) {
        self.screen_until = now_ms + STAFF_MS;
    }

    pub fn is_screen_open(&self, now_ms: u64) -> bool {
        now_ms < self.screen_until
    }

    /// Whether the indicator shows at `now_ms`: a message staff have not
    /// had the screen open for, or a notice under way.
    pub fn wants_attention(&self, now_ms: u64) -> bool {
        !self.is_screen_open(now_ms)
            && (self.messages_shown > self.messages_read || self.notice.is_some())
    }

    pub fn messages_shown(&self) -> u64 {
        self.messages_shown
    }

    pub fn messages_said(&self) -> &[String] {
        &self.said
    }

    /// The lines on screen at `now_ms` (a warning or not): none unless the
    /// staff screen is open; then its figures, the notice and the latest
    /// messages with their age.
    pub fn lines(&mut self, now_ms: u64, figures: &Figures) -> Vec<(String, bool)> {
        if !self.is_screen_open(now_ms) {
            return Vec::new();
        }
        self.messages_read = self.messages_shown;
        let mut lines: Vec<String> = Vec::new();
        self.screen(figures, &mut lines);
        lines.extend(self.notice.iter().cloned());
        lines.extend(
            self.messages
                .iter()
                .rev()
                .map(|(t, m)| format!("! {m} ({})", age(now_ms.saturating_sub(*t)))),
        );
        lines
            .into_iter()
            .map(|l| {
                let warning = l.starts_with("! ");
                (l, warning)
            })
            .collect()
    }

    fn screen(&self, f: &Figures, lines: &mut Vec<String>) {
        let m = f.manifest;
        lines.push(format!(
            "LIANPU STAFF - {} {} (sequence {})",
            m.name, m.version, m.sequence
        ));
        if !self.pack_source.is_empty() {
            let warning = self.trust_warning.as_deref().unwrap_or_default();
            let dash = if warning.is_empty() { "" } else { " - " };
            lines.push(format!("pack: {}{dash}{warning}", self.pack_source));
        }
        lines.push(format!("GPU {} - {:?}", f.adapter, f.colour_format));
        let stats = f.stats;
        let frames = stats.frames();
        lines.push(format!(
            "{} fps target - frames {frames} - median {:.1} ms, p99 {:.1} ms (last {}) - missed {} ({:.1}%)",
            f.frames_per_second,
            stats.frame_quantile(0.5).unwrap_or(0.0) * 1000.0,
            stats.frame_quantile(0.99).unwrap_or(0.0) * 1000.0,
            stats.window_len(),
            stats.deadline_misses(),
            100.0 * stats.deadline_misses() as f64 / frames.max(1) as f64
        ));
        let (loaded, total) = f.loaded;
        let narrowing = f.narrowing.map_or(String::new(), |(reach, n)| {
            format!(" - samples at most {reach:.1}x spacing ({n} narrowed)")
        });
        lines.push(format!(
            "{} - {} splats - threshold {:.2} px - scale {:.0}%{narrowing} - {loaded}/{total} nodes - {}",
            f.character,
            f.splats,
            f.threshold_px,
            f.scale * 100.0,
            f.shape
        ));
    }
}

/// How long ago, in words that change once a minute (the text is laid out
/// again only when it changes).
fn age(ms: u64) -> String {
    match ms / 60_000 {
        0 => "just now".into(),
        m if m < 120 => format!("{m} min ago"),
        m => format!("{} h ago", m / 60),
    }
}

/// What staff should hear about the config against this pack: buttons
/// that name characters the pack does not have.
pub fn missing_characters(buttons: &ButtonMap, catalogue: &Catalogue) -> Vec<String> {
    buttons
        .press
        .iter()
        .chain(&buttons.long_press)
        .enumerate()
        .filter_map(|(i, a)| match a {
            Some(Action::Character(id)) if catalogue.find(id).is_none() => {
                let button = i % buttons.press.len().max(1);
                Some(format!(
                    "button {button} asks for character {id:?}, which this pack does not have (it has {})",
                    character_ids(catalogue)
                ))
            }
            _ => None,
        })
        .collect()
}

/// The pack's character ids, for a message.
pub fn character_ids(catalogue: &Catalogue) -> String {
    catalogue
        .characters
        .iter()
        .map(|c| c.id.as_str())
        .collect::<Vec<_>>()
        .join(", ")
}
