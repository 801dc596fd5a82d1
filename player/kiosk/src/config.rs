//! The exhibit designer's knobs (`kiosk.toml`): what each panel button
//! does, and the timings of the attract loop.

use serde::Deserialize;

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

#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("kiosk config: {0}")]
    Toml(#[from] toml::de::Error),
    #[error("kiosk config, button {button}: {message}")]
    Button { button: usize, message: String },
    #[error("kiosk config: {0}")]
    Value(String),
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawConfig {
    #[serde(default)]
    buttons: Vec<String>,
    #[serde(default)]
    long_press: Vec<String>,
    #[serde(default = "default_idle")]
    idle_return_s: f32,
    #[serde(default = "default_fps")]
    frames_per_second: f32,
}

fn default_idle() -> f32 {
    45.0
}
fn default_fps() -> f32 {
    60.0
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

#[derive(Clone, Debug, PartialEq)]
pub struct KioskConfig {
    pub buttons: ButtonMap,
    /// No input for this long: back to the attract loop.
    pub idle_return_ms: u64,
    pub frames_per_second: f32,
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

impl KioskConfig {
    pub fn parse(text: &str) -> Result<KioskConfig, ConfigError> {
        let raw: RawConfig = toml::from_str(text)?;
        let parse_list = |list: &[String]| -> Result<Vec<Option<Action>>, ConfigError> {
            if list.len() > lianpu_panel_protocol::MAX_BUTTONS {
                return Err(ConfigError::Value(format!(
                    "{} buttons; a panel has at most {}",
                    list.len(),
                    lianpu_panel_protocol::MAX_BUTTONS
                )));
            }
            list.iter()
                .enumerate()
                .map(|(button, s)| {
                    if s.is_empty() {
                        return Ok(None);
                    }
                    s.parse()
                        .map(Some)
                        .map_err(|message| ConfigError::Button { button, message })
                })
                .collect()
        };
        if !(raw.idle_return_s > 0.0 && raw.idle_return_s < 86_400.0) {
            return Err(ConfigError::Value(format!(
                "idle_return_s = {}: must be between 0 and a day",
                raw.idle_return_s
            )));
        }
        if !(1.0..=240.0).contains(&raw.frames_per_second) {
            return Err(ConfigError::Value(format!(
                "frames_per_second = {}: must be 1 to 240",
                raw.frames_per_second
            )));
        }
        Ok(KioskConfig {
            buttons: ButtonMap {
                press: parse_list(&raw.buttons)?,
                long_press: parse_list(&raw.long_press)?,
            },
            idle_return_ms: (raw.idle_return_s * 1000.0) as u64,
            frames_per_second: raw.frames_per_second,
        })
    }
}
