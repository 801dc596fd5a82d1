//! From debounced states to what a visitor or a technician meant: presses,
//! releases, long presses (staff) and combinations (several buttons down
//! within a short window).

use heapless::Vec;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Gesture {
    Press(u8),
    Release {
        button: u8,
        held_ms: u32,
    },
    /// Held at least the long-press time; fires once per hold.
    LongPress(u8),
    /// Every button in the mask went down within the combination window.
    Combo(u16),
}

#[derive(Clone, Copy, Debug)]
pub struct GestureConfig {
    pub long_press_ms: u32,
    pub combo_window_ms: u32,
}

impl Default for GestureConfig {
    fn default() -> Self {
        GestureConfig {
            long_press_ms: 1500,
            combo_window_ms: 150,
        }
    }
}

#[derive(Clone, Debug)]
pub struct Gestures {
    pub config: GestureConfig,
    state: u16,
    down_ms: [u32; 16],
    long_fired: u16,
    combo_fired: u16,
}

/// At most: 16 presses or releases, 16 long presses, one combination.
pub type Events = Vec<Gesture, 33>;

impl Gestures {
    pub fn new(config: GestureConfig) -> Gestures {
        Gestures {
            config,
            state: 0,
            down_ms: [0; 16],
            long_fired: 0,
            combo_fired: 0,
        }
    }

    pub fn update(&mut self, debounced: u16, now_ms: u32) -> Events {
        let mut out = Events::new();
        let (pressed, released) = (debounced & !self.state, self.state & !debounced);
        for i in 0..16u8 {
            let bit = 1u16 << i;
            if released & bit != 0 {
                let _ = out.push(Gesture::Release {
                    button: i,
                    held_ms: now_ms.wrapping_sub(self.down_ms[i as usize]),
                });
                self.long_fired &= !bit;
                self.combo_fired &= !bit;
            }
            if pressed & bit != 0 {
                self.down_ms[i as usize] = now_ms;
                let _ = out.push(Gesture::Press(i));
            }
        }
        self.state = debounced;
        if pressed != 0 {
            let recent = (0..16)
                .filter(|&i| {
                    debounced & (1 << i) != 0
                        && now_ms.wrapping_sub(self.down_ms[i]) <= self.config.combo_window_ms
                })
                .fold(0u16, |m, i| m | 1 << i);
            if recent.count_ones() >= 2 && recent & !self.combo_fired != 0 {
                self.combo_fired |= recent;
                let _ = out.push(Gesture::Combo(recent));
            }
        }
        for i in 0..16u8 {
            let bit = 1u16 << i;
            if debounced & bit != 0
                && self.long_fired & bit == 0
                && now_ms.wrapping_sub(self.down_ms[i as usize]) >= self.config.long_press_ms
            {
                self.long_fired |= bit;
                let _ = out.push(Gesture::LongPress(i));
            }
        }
        out
    }
}
