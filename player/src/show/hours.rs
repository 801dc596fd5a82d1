//! Opening and quiet hours as the show follows them: the local time the
//! caller last gave, whether the exhibit is open, and the display command
//! run when that changes.

use lianpu_kiosk::{Civil, KioskConfig};

pub struct Opening {
    /// The local date and time, as the caller last gave it; `None`:
    /// always open, full volume.
    local_time: Option<Civil>,
    open: bool,
}

impl Default for Opening {
    fn default() -> Opening {
        Opening {
            local_time: None,
            open: true,
        }
    }
}

impl Opening {
    pub fn set_local_time(&mut self, at: Civil) {
        self.local_time = Some(at);
    }

    pub fn local_time(&self) -> Option<Civil> {
        self.local_time
    }

    pub fn is_open(&self) -> bool {
        self.open
    }

    /// Opens or closes on `config`'s hours at the local time; when that
    /// changes, says so in the log, runs the config's display command for
    /// it and returns whether the exhibit is now open, with why the
    /// command failed if it did.
    pub fn follow(&mut self, config: &KioskConfig) -> Option<(bool, Option<String>)> {
        let open = self.local_time.is_none_or(|at| config.hours.is_open(at));
        if open == self.open {
            return None;
        }
        self.open = open;
        let command = if open {
            tracing::info!("opening hours: open");
            &config.display_on
        } else {
            tracing::info!("opening hours: closed");
            &config.display_off
        };
        Some((open, run(command)))
    }
}

/// Runs a display command; why it failed, if it did.
fn run(command: &[String]) -> Option<String> {
    let (program, args) = command.split_first()?;
    match std::process::Command::new(program).args(args).status() {
        Ok(s) if s.success() => None,
        Ok(s) => Some(format!("{} exited with {s}", command.join(" "))),
        Err(e) => Some(format!("cannot run {program}: {e}")),
    }
}
