//! Debouncing at the 1 kHz scan: the first edge of a button passes at once
//! (no added latency), then that button is locked out for a while (5 ms by
//! default) so its contact bounce is ignored. A static discharge flips many
//! lines in the same scan; a scan where that many change at once is
//! dropped as interference.

#[derive(Clone, Copy, Debug)]
pub struct DebounceConfig {
    pub lockout_ms: u32,
    /// A scan in which at least this many buttons change is interference.
    pub glitch_buttons: u32,
}

impl Default for DebounceConfig {
    fn default() -> Self {
        DebounceConfig {
            lockout_ms: 5,
            glitch_buttons: 6,
        }
    }
}

#[derive(Clone, Debug)]
pub struct Debouncer {
    pub config: DebounceConfig,
    stable: u16,
    last_edge_ms: [u32; 16],
    locked: u16,
    pub glitches: u32,
}

impl Debouncer {
    pub fn new(config: DebounceConfig) -> Debouncer {
        Debouncer {
            config,
            stable: 0,
            last_edge_ms: [0; 16],
            locked: 0,
            glitches: 0,
        }
    }

    pub fn state(&self) -> u16 {
        self.stable
    }

    /// One scan of the raw lines (bit set = pressed) at `now_ms` (wrapping
    /// milliseconds). Returns the debounced state.
    pub fn scan(&mut self, raw: u16, now_ms: u32) -> u16 {
        for i in 0..16 {
            if self.locked & (1 << i) != 0
                && now_ms.wrapping_sub(self.last_edge_ms[i]) >= self.config.lockout_ms
            {
                self.locked &= !(1 << i);
            }
        }
        let changed = (raw ^ self.stable) & !self.locked;
        if changed.count_ones() >= self.config.glitch_buttons {
            self.glitches += 1;
            return self.stable;
        }
        for i in 0..16 {
            if changed & (1 << i) != 0 {
                self.stable ^= 1 << i;
                self.last_edge_ms[i] = now_ms;
                self.locked |= 1 << i;
            }
        }
        self.stable
    }
}
