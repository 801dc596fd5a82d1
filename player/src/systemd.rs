//! Telling systemd how the player is: READY once the first frame is on
//! screen, then WATCHDOG pings from the frame loop itself (a loop that
//! hangs stops pinging, and systemd restarts the player after WatchdogSec),
//! and a STATUS line. Outside systemd (no NOTIFY_SOCKET) it does nothing.

use std::time::{Duration, Instant};

use sd_notify::NotifyState;

pub struct Systemd {
    ready: bool,
    /// Ping at least this often (half the watchdog's period).
    every: Option<Duration>,
    last: Option<Instant>,
    failed: bool,
}

impl Systemd {
    pub fn from_env() -> Systemd {
        Systemd {
            ready: false,
            every: sd_notify::watchdog_enabled().map(|d| d / 2),
            last: None,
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

    /// A frame was presented at `now`.
    pub fn presented(&mut self, now: Instant, status: impl FnOnce() -> String) {
        if !self.ready {
            self.ready = true;
            let status = status();
            self.send(&[NotifyState::Ready, NotifyState::Status(&status)]);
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
