//! The exhibit designer's knobs (`kiosk.toml`): what each panel button
//! does, and the timings of the attract loop.

use serde::Deserialize;

use crate::schedule::{parse_date, parse_day, parse_time, Hours, Quiet, Sound, WEEKDAYS};

/// What a button (or key) asks for.
#[derive(Clone, Debug, PartialEq)]
pub enum Action {
    /// Show this character (by id).
    Character(String),
    NextCharacter,
    PreviousCharacter,
    NextScheme,
    NextClip,
    /// Play the current clip again from its start.
    Replay,
    /// Cycle the splat shape (a curiosity for visitors, a tool for staff).
    NextShape,
    /// Staff: show the status screen (a long press, by default).
    Staff,
}

impl std::str::FromStr for Action {
    type Err = String;
    fn from_str(s: &str) -> Result<Action, String> {
        Ok(match s {
            "next-character" => Action::NextCharacter,
            "previous-character" => Action::PreviousCharacter,
            "next-scheme" => Action::NextScheme,
            "next-clip" => Action::NextClip,
            "replay" => Action::Replay,
            "next-shape" => Action::NextShape,
            "staff" => Action::Staff,
            _ => match s.strip_prefix("character:") {
                Some(id) if !id.is_empty() => Action::Character(id.into()),
                _ => {
                    return Err(format!(
                        "unknown action {s:?}: use character:ID, next-character, previous-character, next-scheme, next-clip, replay, next-shape or staff"
                    ))
                }
            },
        })
    }
}

/// A mistake in `kiosk.toml`, with the line it is on (1-based; 0 when
/// the file as a whole is at fault).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("line {line}: {message}")]
pub struct ConfigError {
    pub line: usize,
    pub message: String,
}

type S<T> = toml::Spanned<T>;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawConfig {
    buttons: Option<S<Vec<S<String>>>>,
    long_press: Option<S<Vec<S<String>>>>,
    idle_return_s: Option<S<f32>>,
    frames_per_second: Option<S<f32>>,
    compute_splats_px: Option<S<f32>>,
    min_render_scale: Option<S<f32>>,
    max_splat_px: Option<S<f32>>,
    crossfade_s: Option<S<f32>>,
    staff_indicator: Option<bool>,
    sound: Option<RawSound>,
    hours: Option<RawHours>,
    light: Option<RawLight>,
    packs: Option<RawPacks>,
    metrics: Option<RawMetrics>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawMetrics {
    listen: Option<S<String>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawPacks {
    exhibit: Option<S<String>>,
    library: Option<S<String>>,
    import: Option<S<String>>,
    #[serde(default)]
    keys: Vec<S<String>>,
    builtin: Option<S<String>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSound {
    volume: Option<S<f32>>,
    #[serde(default)]
    quiet: Vec<S<RawQuiet>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawQuiet {
    from: S<String>,
    to: S<String>,
    volume: S<f32>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawHours {
    monday: Option<S<String>>,
    tuesday: Option<S<String>>,
    wednesday: Option<S<String>>,
    thursday: Option<S<String>>,
    friday: Option<S<String>>,
    saturday: Option<S<String>>,
    sunday: Option<S<String>>,
    #[serde(default)]
    closed: Vec<S<String>>,
    #[serde(default)]
    display_off: Vec<String>,
    #[serde(default)]
    display_on: Vec<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawLight {
    lit: Option<bool>,
    key_direction: Option<S<[f32; 3]>>,
    key: Option<S<f32>>,
    fill: Option<S<f32>>,
    ambient: Option<S<f32>>,
}

/// Button index to action, for presses and for long presses.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ButtonMap {
    pub press: Vec<Option<Action>>,
    pub long_press: Vec<Option<Action>>,
}

impl ButtonMap {
    pub fn on_press(&self, button: u8) -> Option<&Action> {
        self.press.get(button as usize)?.as_ref()
    }
    pub fn on_long_press(&self, button: u8) -> Option<&Action> {
        self.long_press.get(button as usize)?.as_ref()
    }
    /// The button that selects character `id`, if one does.
    pub fn button_of(&self, id: &str) -> Option<u8> {
        self.press
            .iter()
            .position(|a| matches!(a, Some(Action::Character(c)) if c == id))
            .map(|b| b as u8)
    }
}

/// How the face is lit (directions in view space: x right, y up, z
/// towards the viewer).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Light {
    pub lit: bool,
    pub key_direction: [f32; 3],
    pub key: f32,
    pub fill: f32,
    pub ambient: f32,
}

impl Default for Light {
    /// A portrait's key light high on the viewer's left, a weaker fill
    /// from the right, and enough ambient that the paint stays readable.
    fn default() -> Light {
        Light {
            lit: true,
            key_direction: [-0.5, 0.55, 0.67],
            key: 0.75,
            fill: 0.25,
            ambient: 0.35,
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct KioskConfig {
    pub buttons: ButtonMap,
    /// No input for this long: back to the attract loop.
    pub idle_return_ms: u64,
    pub frames_per_second: f32,
    /// Splats at most this many pixels across are drawn by the compute
    /// rasteriser, the rest by the raster draw (0: all by the raster draw).
    pub compute_splats_px: f32,
    /// Where frames are slow the face is drawn at a lower resolution and
    /// upscaled, down to this share of the picture's width and height
    /// (1: never), before its splats grow...
    pub min_render_scale: f32,
    /// ...and then never past this many pixels across on screen (unless
    /// the splat budget needs more).
    pub max_splat_px: f32,
    /// A switch of character, scheme or clip blends the old picture into
    /// the new over this long (0: a cut).
    pub crossfade_ms: u64,
    /// A small mark in a corner of the exhibit while staff have an unread
    /// message or an import is under way (`staff_indicator`); false:
    /// nothing for staff is ever drawn over the exhibit unless the staff
    /// screen is open.
    pub staff_indicator: bool,
    pub sound: Sound,
    pub hours: Hours,
    /// Commands run when the exhibit closes and opens (DPMS, say
    /// `["wlopm", "--off", "*"]`); empty: the screen only goes black.
    pub display_off: Vec<String>,
    pub display_on: Vec<String>,
    pub light: Light,
    pub packs: Packs,
    /// Where the Prometheus metrics are served (`[metrics] listen`,
    /// `HOST:PORT`); `None`: not served.
    pub metrics_listen: Option<String>,
    /// The line of each button's press and long-press entry (for
    /// messages about them).
    pub lines: ButtonLines,
}

/// Where content comes from and whom it must come from (`[packs]`).
#[derive(Clone, Debug, PartialEq)]
pub struct Packs {
    /// The pack name this kiosk shows; packs named otherwise are refused.
    /// `None`: any name (the sequence is compared within a name).
    pub exhibit: Option<String>,
    /// The installed packs (current, previous), on the kiosk's disk.
    pub library: String,
    /// The directory watched for packs: where sticks are mounted, or a
    /// folder a sync tool fills. `None`: no imports while playing.
    pub import: Option<String>,
    /// Public key files (minisign) whose packs are accepted.
    pub keys: Vec<String>,
    /// The pack the package installs, played when nothing installed
    /// verifies.
    pub builtin: Option<String>,
}

impl Default for Packs {
    fn default() -> Packs {
        Packs {
            exhibit: None,
            library: "/var/lib/lianpu/library".into(),
            import: None,
            keys: Vec::new(),
            builtin: Some("/usr/share/lianpu/demo.lpk".into()),
        }
    }
}

#[derive(Clone, Debug, Default, PartialEq)]
pub struct ButtonLines {
    pub press: Vec<usize>,
    pub long_press: Vec<usize>,
}

impl Default for KioskConfig {
    /// The demo panel: four character buttons, then scheme, clip and
    /// shape; a long press on any of the last three opens the staff screen.
    fn default() -> KioskConfig {
        KioskConfig::parse(DEFAULT_TOML).expect("the built-in config parses")
    }
}

pub const DEFAULT_TOML: &str = r#"
buttons = [
    "character:guan-yu", "character:bao-zheng", "character:cao-cao", "character:sun-wukong",
    "next-scheme", "next-clip", "next-shape",
]
long_press = ["", "", "", "", "staff", "staff", "staff"]
idle_return_s = 45
frames_per_second = 60
"#;

/// The 1-based line of byte `offset` in `text`.
fn line_of(text: &str, offset: usize) -> usize {
    text.as_bytes()[..offset.min(text.len())]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
        + 1
}

struct Checker<'t> {
    text: &'t str,
}

impl Checker<'_> {
    fn at<T>(&self, value: &S<T>, message: impl Into<String>) -> ConfigError {
        ConfigError {
            line: line_of(self.text, value.span().start),
            message: message.into(),
        }
    }

    fn number(
        &self,
        value: &Option<S<f32>>,
        name: &str,
        default: f32,
        range: std::ops::RangeInclusive<f32>,
        unit: &str,
    ) -> Result<f32, ConfigError> {
        let Some(v) = value else {
            return Ok(default);
        };
        let x = *v.get_ref();
        if !range.contains(&x) {
            return Err(self.at(
                v,
                format!(
                    "{name} = {x}: must be {} to {}{unit}",
                    range.start(),
                    range.end()
                ),
            ));
        }
        Ok(x)
    }

    fn actions(
        &self,
        list: &Option<S<Vec<S<String>>>>,
    ) -> Result<Vec<Option<Action>>, ConfigError> {
        let Some(list) = list else {
            return Ok(Vec::new());
        };
        if list.get_ref().len() > lianpu_panel_protocol::MAX_BUTTONS {
            return Err(self.at(
                list,
                format!(
                    "{} buttons; a panel has at most {}",
                    list.get_ref().len(),
                    lianpu_panel_protocol::MAX_BUTTONS
                ),
            ));
        }
        list.get_ref()
            .iter()
            .enumerate()
            .map(|(button, s)| {
                if s.get_ref().is_empty() {
                    return Ok(None);
                }
                s.get_ref()
                    .parse()
                    .map(Some)
                    .map_err(|m: String| self.at(s, format!("button {button}: {m}")))
            })
            .collect()
    }

    fn sound(&self, raw: Option<RawSound>) -> Result<Sound, ConfigError> {
        let Some(raw) = raw else {
            return Ok(Sound::default());
        };
        let volume = self.number(
            &raw.volume,
            "volume",
            Sound::default().volume,
            0.0..=1.0,
            "",
        )?;
        let quiet = raw
            .quiet
            .iter()
            .map(|q| {
                let q = q.get_ref();
                let time = |t: &S<String>| parse_time(t.get_ref()).map_err(|m| self.at(t, m));
                Ok(Quiet {
                    span: (time(&q.from)?, time(&q.to)?),
                    volume: self.number(&Some(q.volume.clone()), "volume", 0.0, 0.0..=1.0, "")?,
                })
            })
            .collect::<Result<_, ConfigError>>()?;
        Ok(Sound { volume, quiet })
    }

    fn hours(&self, raw: &Option<RawHours>) -> Result<Hours, ConfigError> {
        let Some(raw) = raw else {
            return Ok(Hours::always());
        };
        let days = [
            &raw.monday,
            &raw.tuesday,
            &raw.wednesday,
            &raw.thursday,
            &raw.friday,
            &raw.saturday,
            &raw.sunday,
        ];
        let mut hours = Hours {
            days: Default::default(),
            closed: Vec::new(),
        };
        for (i, day) in days.iter().enumerate() {
            // A weekday left out of [hours] is closed.
            if let Some(d) = day {
                hours.days[i] = parse_day(d.get_ref())
                    .map_err(|m| self.at(d, format!("{}: {m}", WEEKDAYS[i])))?;
            }
        }
        for c in &raw.closed {
            hours
                .closed
                .push(parse_date(c.get_ref()).map_err(|m| self.at(c, format!("closed: {m}")))?);
        }
        Ok(hours)
    }

    fn packs(&self, raw: &Option<RawPacks>) -> Result<Packs, ConfigError> {
        let d = Packs::default();
        let Some(raw) = raw else {
            return Ok(d);
        };
        let path = |v: &S<String>, key: &str| -> Result<String, ConfigError> {
            let p = v.get_ref();
            if !p.starts_with('/') || p.contains('\0') {
                return Err(self.at(v, format!("{key} = {p:?}: give an absolute path")));
            }
            Ok(p.clone())
        };
        let exhibit = match &raw.exhibit {
            Some(e) if e.get_ref().trim().is_empty() => {
                return Err(self.at(e, "exhibit is empty: give the pack name this kiosk shows"))
            }
            Some(e) => Some(e.get_ref().clone()),
            None => None,
        };
        Ok(Packs {
            exhibit,
            library: match &raw.library {
                Some(l) => path(l, "library")?,
                None => d.library,
            },
            import: raw.import.as_ref().map(|i| path(i, "import")).transpose()?,
            keys: raw
                .keys
                .iter()
                .map(|k| path(k, "keys"))
                .collect::<Result<_, _>>()?,
            builtin: match &raw.builtin {
                Some(b) if b.get_ref().is_empty() => None,
                Some(b) => Some(path(b, "builtin")?),
                None => d.builtin,
            },
        })
    }

    fn light(&self, raw: &Option<RawLight>) -> Result<Light, ConfigError> {
        let d = Light::default();
        let Some(raw) = raw else {
            return Ok(d);
        };
        let key_direction = match &raw.key_direction {
            Some(v) => {
                let [x, y, z] = *v.get_ref();
                let len = (x * x + y * y + z * z).sqrt();
                if !(len > 1e-3 && len.is_finite()) {
                    return Err(self.at(v, "key_direction must be a direction, not [0, 0, 0]"));
                }
                [x / len, y / len, z / len]
            }
            None => d.key_direction,
        };
        Ok(Light {
            lit: raw.lit.unwrap_or(d.lit),
            key_direction,
            key: self.number(&raw.key, "key", d.key, 0.0..=4.0, "")?,
            fill: self.number(&raw.fill, "fill", d.fill, 0.0..=4.0, "")?,
            ambient: self.number(&raw.ambient, "ambient", d.ambient, 0.0..=4.0, "")?,
        })
    }
}

impl KioskConfig {
    /// Reads `kiosk.toml`'s text: every value checked, every mistake with
    /// its line. No I/O.
    pub fn parse(text: &str) -> Result<KioskConfig, ConfigError> {
        let raw: RawConfig = toml::from_str(text).map_err(|e| ConfigError {
            line: e.span().map_or(0, |s| line_of(text, s.start)),
            message: e.message().trim().to_string(),
        })?;
        let c = Checker { text };
        let idle = c.number(
            &raw.idle_return_s,
            "idle_return_s",
            45.0,
            1.0..=86_400.0,
            " seconds",
        )?;
        let fps = c.number(
            &raw.frames_per_second,
            "frames_per_second",
            60.0,
            1.0..=240.0,
            "",
        )?;
        let compute_splats_px = c.number(
            &raw.compute_splats_px,
            "compute_splats_px",
            0.0,
            0.0..=8.0,
            " pixels",
        )?;
        let min_render_scale = c.number(
            &raw.min_render_scale,
            "min_render_scale",
            0.5,
            0.25..=1.0,
            "",
        )?;
        let max_splat_px = c.number(
            &raw.max_splat_px,
            "max_splat_px",
            3.0,
            1.0..=64.0,
            " pixels",
        )?;
        let crossfade = c.number(&raw.crossfade_s, "crossfade_s", 0.4, 0.0..=5.0, " seconds")?;
        let hours = c.hours(&raw.hours)?;
        let (display_off, display_on) = raw
            .hours
            .as_ref()
            .map(|h| (h.display_off.clone(), h.display_on.clone()))
            .unwrap_or_default();
        let lines = |list: &Option<S<Vec<S<String>>>>| -> Vec<usize> {
            list.iter()
                .flat_map(|l| l.get_ref())
                .map(|b| line_of(text, b.span().start))
                .collect()
        };
        Ok(KioskConfig {
            lines: ButtonLines {
                press: lines(&raw.buttons),
                long_press: lines(&raw.long_press),
            },
            buttons: ButtonMap {
                press: c.actions(&raw.buttons)?,
                long_press: c.actions(&raw.long_press)?,
            },
            idle_return_ms: (idle * 1000.0) as u64,
            frames_per_second: fps,
            compute_splats_px,
            min_render_scale,
            max_splat_px,
            crossfade_ms: (crossfade * 1000.0) as u64,
            staff_indicator: raw.staff_indicator.unwrap_or(true),
            light: c.light(&raw.light)?,
            packs: c.packs(&raw.packs)?,
            metrics_listen: match raw.metrics.and_then(|m| m.listen) {
                Some(l) if l.get_ref().is_empty() => None,
                Some(l) => match l.get_ref().parse::<std::net::SocketAddr>() {
                    Ok(_) => Some(l.get_ref().clone()),
                    Err(_) => {
                        return Err(c.at(
                            &l,
                            format!(
                                "listen = {:?}: give an address and port, e.g. \"127.0.0.1:9477\"",
                                l.get_ref()
                            ),
                        ))
                    }
                },
                None => None,
            },
            sound: c.sound(raw.sound)?,
            hours,
            display_off,
            display_on,
        })
    }
}

impl KioskConfig {
    /// What the config asks of a pack that has the characters `ids`: a
    /// button naming a character it lacks, with the button's line.
    pub fn check_against(&self, ids: &[&str]) -> Vec<ConfigError> {
        let mut found = Vec::new();
        for (list, lines, kind) in [
            (&self.buttons.press, &self.lines.press, "button"),
            (
                &self.buttons.long_press,
                &self.lines.long_press,
                "long press of button",
            ),
        ] {
            for (i, action) in list.iter().enumerate() {
                if let Some(Action::Character(id)) = action {
                    if !ids.contains(&id.as_str()) {
                        found.push(ConfigError {
                            line: lines.get(i).copied().unwrap_or(0),
                            message: format!(
                                "{kind} {i} asks for character {id:?}, which the pack does not have (it has {})",
                                ids.join(", ")
                            ),
                        });
                    }
                }
            }
        }
        found
    }
}
