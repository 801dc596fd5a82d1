//! What the exhibit shows and why, as a pure state machine: the attract
//! loop while nobody is there, a visitor's choices (character, colour
//! scheme, clip), the return to the loop after they leave, and the panel
//! LEDs that say what is chosen. Time comes in as milliseconds of a
//! monotonic clock; nothing here reads a clock, a device or a file.

pub mod catalogue;
pub mod config;
pub mod kiosk;
pub mod schedule;

pub use catalogue::{Catalogue, CharacterInfo, ClipInfo};
pub use config::{Action, ButtonMap, ConfigError, KioskConfig, Light, Packs};
pub use kiosk::{Kiosk, Mode, Showing};
pub use schedule::{Civil, Hours, Sound};
