//! Telling systemd how the player is: READY once the show runs (its first
//! frame is on screen, or it plays on with no display to show it), then
//! WATCHDOG pings from the frame loop itself (a loop that hangs stops
//! pinging, and systemd restarts the player after WatchdogSec), and a
//! STATUS line whenever what the loop does changes. Outside systemd (no
//! NOTIFY_SOCKET) it does nothing.

use std::time::{Duration, Instant};

use sd_notify::NotifyState;

/// What the frame loop is doing, for `systemctl status`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Liveness {
    /// Frames reach a display of this size.
    Playing { width: u32, height: u32 },
    /// No frames are being shown (no output, a display switched off or
    /// unplugged, the window hidden); the show keeps time.
    NoDisplay,
    /// No pack verifies; the import directory and the library are watched.
    WaitingForPack,
}

impl Liveness {
    pub fn status(self) -> String {
        match self {
            Liveness::Playing { width, height } => format!("playing at {width}x{height}"),
            Liveness::NoDisplay => {
                "no display is showing the frames (none attached, switched off or unplugged): \
                 the show keeps time and waits for one"
                    .to_string()
            }
            Liveness::WaitingForPack => "waiting for a pack: none verifies".to_string(),
        }
    }
}

pub struct Systemd {
    /// Ping at least this often (half the watchdog's period).
    every: Option<Duration>,
    last: Option<Instant>,
    /// What STATUS said last; none yet means READY is still to be sent.
    said: Option<Liveness>,
    failed: bool,
}

impl Systemd {
    pub fn from_env() -> Systemd {
        Systemd {
            every: sd_notify::watchdog_enabled().map(|d| d / 2),
            last: None,
            said: None,
            failed: false,
        }
    }

    fn send(&mut self, state: &[NotifyState]) {
        if let Err(e) = sd_notify::notify(state) {
            if !self.failed {
                tracing::warn!("cannot notify systemd: {e}");
                self.failed = true;
            }
        }
    }

    /// The frame loop went round at `now`, doing `what`.
    pub fn alive(&mut self, now: Instant, what: Liveness) {
        if self.said != Some(what) {
            let first = self.said.replace(what).is_none();
            let status = what.status();
            let mut state = vec![NotifyState::Status(&status)];
            if first {
                state.insert(0, NotifyState::Ready);
            } else if self.every.is_some() {
                state.push(NotifyState::Watchdog);
            }
            self.send(&state);
            self.last = Some(now);
            return;
        }
        let Some(every) = self.every else {
            return;
        };
        if self.last.is_none_or(|t| now.duration_since(t) >= every) {
            self.last = Some(now);
            self.send(&[NotifyState::Watchdog]);
        }
    }
}
