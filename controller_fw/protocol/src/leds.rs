//! LED patterns: brightness (0 to 255) of a button's LED at a time.

use crate::message::LedMode;

pub fn level(mode: LedMode, period_ms: u16, now_ms: u32) -> u8 {
    let period = period_ms.max(2) as u32;
    let phase = now_ms % period;
    match mode {
        LedMode::Off => 0,
        LedMode::On => 255,
        LedMode::Blink => {
            if phase < period / 2 {
                255
            } else {
                0
            }
        }
        // A triangle wave: up for half the period, down for the other half.
        LedMode::Breathe => {
            let half = period / 2;
            let up = if phase < half { phase } else { period - phase };
            (up * 255 / half.max(1)).min(255) as u8
        }
    }
}
