//! A display that goes away, comes back or changes mode, seen through
//! systemd's eyes: a notify socket of the test's own, as the kiosk unit's
//! `Type=notify` and `WatchdogSec` give one. A Wayland compositor asks a
//! client for frames only while it shows the client, so with no display
//! the frame loop hears nothing; the player must keep its show's time and
//! its watchdog fed rather than be killed and restarted in a loop.
//!
//! - cage (the kiosk's compositor) started with no output, as after the
//!   monitor was unplugged: cage 0.1.4 exits when its last output goes,
//!   and systemd restarts it into exactly this state.
//! - sway, whose IPC can hide the player (another workspace: no frames
//!   are asked for, as with a display switched off), show it again, and
//!   change the output's mode.
//!
//! Both run wlroots' headless backend with the pixman renderer, as `nobody`
//! when the test runs as root (neither compositor runs as root).

use crate::common;

use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use common::{compositor_log, installed, CompositorScratch, Notify};

const NO_DISPLAY: &str = "STATUS=no display is showing the frames";
/// A 2 s watchdog: the player pings at least every second.
const WATCHDOG_USEC: &str = "2000000";

fn play_args(scratch: &CompositorScratch) -> Vec<std::ffi::OsString> {
    let play = [
        "play",
        "--no-hid",
        "--no-sound",
        "--panel",
        "/nonexistent",
        "--pack",
    ];
    let mut args: Vec<std::ffi::OsString> = play.iter().map(Into::into).collect();
    args.push(scratch.pack.clone().into());
    args
}

/// systemd's environment for the player, and its log on stderr.
fn as_a_unit(c: &mut Command, notify: &Path) {
    c.env("NOTIFY_SOCKET", notify)
        .env("WATCHDOG_USEC", WATCHDOG_USEC)
        .env("LIANPU_LOG", "info")
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
}

/// Stops the child and returns what it wrote to stderr.
fn stop(mut child: Child) -> String {
    let _ = child.kill();
    compositor_log(&child.wait_with_output().unwrap().stderr)
}

#[test]
fn under_cage_with_no_output_the_player_stays_up_and_feeds_the_watchdog() {
    assert!(
        installed("cage"),
        "cage is missing: apt-get install cage (tests/run.sh does)"
    );
    let scratch = CompositorScratch::new("display-cage");
    let notify_path = scratch.dir.join("notify.sock");
    let mut notify = Notify::bind(&notify_path);
    let mut cmd = scratch.command(Path::new("cage"));
    cmd.env("WLR_HEADLESS_OUTPUTS", "0")
        .arg("--")
        .arg(&scratch.player)
        .args(play_args(&scratch));
    as_a_unit(&mut cmd, &notify_path);
    let started = Instant::now();
    let child = cmd.spawn().unwrap();
    let away = notify.wait_for(NO_DISPLAY, started, Duration::from_secs(90));
    // A watchdog of 2 s: over 6 s a fed one hears at least 4 pings.
    notify.receive_for(Duration::from_secs(6));
    let end = Instant::now();
    let err = stop(child);
    let _ = Command::new("pkill")
        .arg("-f")
        .arg(scratch.player.as_os_str())
        .status();
    let away = away.unwrap_or_else(|| {
        panic!(
            "never said it has no display: {:?}\n{err}",
            notify.statuses()
        )
    });
    assert!(
        notify.said.iter().any(|(_, m)| m.contains("READY=1")),
        "{:?}",
        notify.said
    );
    let pings = notify.pings_between(away, end);
    assert!(
        pings >= 4,
        "{pings} pings in {:.1} s with no display: {:?}\n{err}",
        (end - away).as_secs_f64(),
        notify.said
    );
    assert!(err.contains("no display is showing them"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
}

/// sway, headless, one 1280x720 output, and its IPC socket. The player's
/// window always goes to the workspace `kiosk`; showing another hides it.
struct Sway {
    child: Child,
    socket: PathBuf,
}

impl Sway {
    // The child is waited for when the Sway holding it drops.
    #[allow(clippy::zombie_processes)]
    fn start(scratch: &CompositorScratch) -> Sway {
        let config = scratch.dir.join("sway.conf");
        std::fs::write(
            &config,
            "output HEADLESS-1 mode 1280x720\ndefault_border none\n\
             assign [title=\"^Lianpu$\"] workspace kiosk\n",
        )
        .unwrap();
        std::fs::set_permissions(&config, std::fs::Permissions::from_mode(0o644)).unwrap();
        let mut child = scratch
            .command(Path::new("sway"))
            .arg("-c")
            .arg(&config)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let until = Instant::now() + Duration::from_secs(30);
        loop {
            let socket = std::fs::read_dir(&scratch.runtime).ok().and_then(|d| {
                d.flatten()
                    .map(|e| e.path())
                    .find(|p| p.to_string_lossy().ends_with(".sock"))
            });
            if let (Some(socket), true) = (socket, scratch.runtime.join("wayland-1").exists()) {
                return Sway { child, socket };
            }
            if Instant::now() >= until {
                let _ = child.kill();
                let _ = child.wait();
                panic!("sway did not start");
            }
            std::thread::sleep(Duration::from_millis(100));
        }
    }

    /// The player as sway's client, told what systemd would tell it.
    fn play(&self, scratch: &CompositorScratch, notify: &Path, extra: &[&str]) -> Child {
        let mut cmd = scratch.command(&scratch.player);
        cmd.args(play_args(scratch))
            .args(extra)
            .env("WAYLAND_DISPLAY", "wayland-1")
            .env("SWAYSOCK", &self.socket);
        as_a_unit(&mut cmd, notify);
        cmd.spawn().unwrap()
    }

    fn ask(&self, scratch: &CompositorScratch, command: &str) {
        let out = Command::new("swaymsg")
            .env("SWAYSOCK", &self.socket)
            .env("XDG_RUNTIME_DIR", &scratch.runtime)
            .arg(command)
            .output()
            .unwrap();
        let said = String::from_utf8_lossy(&out.stdout);
        assert!(
            out.status.success() && said.contains("\"success\": true"),
            "swaymsg {command}: {said}"
        );
    }
}

impl Drop for Sway {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

#[test]
fn under_sway_a_hidden_window_is_waited_out_and_a_new_mode_is_filled() {
    assert!(
        installed("sway") && installed("grim"),
        "sway or grim is missing: apt-get install sway grim (tests/run.sh does)"
    );
    let scratch = CompositorScratch::new("display-sway");
    let sway = Sway::start(&scratch);
    sway.ask(&scratch, "workspace kiosk");
    let notify_path = scratch.dir.join("notify.sock");
    let mut notify = Notify::bind(&notify_path);
    let child = sway.play(&scratch, &notify_path, &[]);
    let t0 = Instant::now();
    let step = |notify: &mut Notify, what: &str, after: Instant| {
        notify
            .wait_for(what, after, Duration::from_secs(90))
            .unwrap_or_else(|| panic!("waited for {what:?}: {:?}", notify.statuses()))
    };
    let playing = step(&mut notify, "STATUS=playing at 1280x720", t0);
    // Another workspace hides the player: sway asks it for no frames.
    sway.ask(&scratch, "workspace blank");
    let away = step(&mut notify, NO_DISPLAY, playing);
    notify.receive_for(Duration::from_secs(4));
    let back_asked = Instant::now();
    let pings = notify.pings_between(away, back_asked);
    sway.ask(&scratch, "workspace kiosk");
    let back = step(&mut notify, "STATUS=playing at 1280x720", back_asked);
    sway.ask(&scratch, "output HEADLESS-1 mode 800x600");
    let resized = step(&mut notify, "STATUS=playing at 800x600", back);
    // A few frames at the new size, then the screen as sway composes it.
    notify.receive_for(Duration::from_secs(2));
    let shot = scratch.dir.join("screen.png");
    let grim = Command::new("grim")
        .env("XDG_RUNTIME_DIR", &scratch.runtime)
        .env("WAYLAND_DISPLAY", "wayland-1")
        .arg(&shot)
        .status()
        .unwrap();
    let err = stop(child);
    drop(sway);
    assert!(
        pings >= 3,
        "{pings} pings in {:.1} s hidden: {:?}",
        (back_asked - away).as_secs_f64(),
        notify.said
    );
    assert!(resized > back, "{:?}", notify.statuses());
    assert!(err.contains("frames are shown again, at 1280x720"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    assert!(grim.success());
    let (w, h, pixels) = common::read_png(&shot).expect("grim's screenshot");
    assert_eq!((w, h), (800, 600));
    let channels = pixels.len() / (w * h) as usize;
    let rgba: Vec<u8> = pixels
        .chunks_exact(channels)
        .flat_map(|p| [p[0], p[1], p[2], 255])
        .collect();
    common::keep_picture("display-800x600", w, h, &rgba);
    // The face is drawn at the new size, and the player's own background
    // reaches every corner: the surface fills the output.
    let coverage = common::coverage(&rgba);
    assert!(coverage > 0.15, "face covers {coverage:.3}");
    for (x, y) in [(1, 1), (w - 2, 1), (1, h - 2), (w - 2, h - 2)] {
        let i = ((y * w + x) * 4) as usize;
        assert!(
            !common::is_face(&rgba[i..i + 4]),
            "corner ({x}, {y}) is {:?}, not the background",
            &rgba[i..i + 3]
        );
    }
}

/// Closed hours whose `display_off` leaves the compositor asking for no
/// frames (as DPMS off does on a real display): the exhibit must still
/// open on time, which only a show that keeps time without frames can do.
/// Here `display_off` shows another workspace (the player's window is
/// assigned to its own, so it is hidden even when closing comes before the
/// window is mapped), `display_on` the player's again, and the
/// exhibit opens at the next whole minute of the local clock.
#[test]
fn closed_hours_with_the_display_off_open_on_time() {
    assert!(
        installed("sway"),
        "sway is missing: apt-get install sway (tests/run.sh does)"
    );
    let scratch = CompositorScratch::new("display-hours");
    let sway = Sway::start(&scratch);
    sway.ask(&scratch, "workspace kiosk");
    // At least 30 s of closed hours first, so the player starts closed
    // even on a loaded machine; the opening is a minute of today, so a run
    // in the day's last minutes waits for midnight.
    let (now, minute) = loop {
        let now = jiff::ZonedDateTime::now();
        let mut minute = now.hour() as u16 * 60 + now.minute() as u16 + 1;
        if now.second() > 30 {
            minute += 1;
        }
        if minute < 1440 {
            break (now, minute);
        }
        std::thread::sleep(Duration::from_secs(10));
    };
    let weekday = lianpu_kiosk::schedule::WEEKDAYS[now.weekday().to_monday_zero_offset() as usize];
    let opening = format!("{:02}:{:02}", minute / 60, minute % 60);
    let config = scratch.dir.join("kiosk.toml");
    std::fs::write(
        &config,
        format!(
            "[hours]\n{weekday} = \"{opening}-24:00\"\n\
             display_off = [\"/usr/bin/swaymsg\", \"workspace blank\"]\n\
             display_on = [\"/usr/bin/swaymsg\", \"workspace kiosk\"]\n"
        ),
    )
    .unwrap();
    std::fs::set_permissions(&config, std::fs::Permissions::from_mode(0o644)).unwrap();
    let notify_path = scratch.dir.join("notify.sock");
    let mut notify = Notify::bind(&notify_path);
    let child = sway.play(
        &scratch,
        &notify_path,
        &["--config", config.to_str().unwrap()],
    );
    let t0 = Instant::now();
    let away = notify.wait_for(NO_DISPLAY, t0, Duration::from_secs(90));
    let back = away.and_then(|away| {
        notify.wait_for("STATUS=playing at 1280x720", away, Duration::from_secs(150))
    });
    let opened_at = jiff::ZonedDateTime::now();
    let err = stop(child);
    drop(sway);
    let said = notify.statuses();
    assert!(away.is_some(), "never without a display: {said:?}\n{err}");
    assert!(back.is_some(), "never opened at {opening}: {said:?}\n{err}");
    assert!(err.contains("opening hours: closed"), "{err}");
    assert!(err.contains("opening hours: open"), "{err}");
    // Opened at the minute, not before (the display came back because the
    // exhibit opened, not because it never went).
    let at = opened_at.hour() as u16 * 60 + opened_at.minute() as u16;
    assert!(at >= minute, "opened at {at}, before {minute}");
    assert!(!err.contains("panicked"), "{err}");
}
