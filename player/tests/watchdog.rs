//! systemd's view of the player, through a notify socket of the test's
//! own (as systemd gives one to a Type=notify unit): READY once the first
//! frame is up, WATCHDOG pings from the frame loop, and silence when that
//! loop hangs, which is what makes systemd restart it.

use crate::common;

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

#[test]
fn the_frame_loop_pings_the_watchdog_and_a_hung_loop_stops_pinging() {
    let dir = std::env::temp_dir().join(format!("lianpu-watchdog-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let pack = dir.join("demo.lpk");
    std::fs::write(&pack, common::demo_pack_bytes()).unwrap();
    let socket_path = dir.join("notify.sock");
    let mut notify = common::Notify::bind(&socket_path);
    let mut child = Command::new("xvfb-run")
        .args(["-a", "-s", "-screen 0 640x480x24"])
        .arg(env!("CARGO_BIN_EXE_lianpu-player"))
        .args(["play", "--windowed", "96x72", "--no-hid", "--no-sound"])
        .args(["--panel", "/nonexistent/panel", "--test-hang-after", "120"])
        .arg("--pack")
        .arg(&pack)
        .env("NOTIFY_SOCKET", &socket_path)
        // A 400 ms watchdog: pings every 200 ms at least.
        .env("WATCHDOG_USEC", "400000")
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let started = Instant::now();
    // Until the loop hangs, and a while after.
    while started.elapsed() < Duration::from_secs(120) {
        notify.receive_for(Duration::from_millis(200));
        let pings = notify.pings_between(started, Instant::now());
        let quiet = notify
            .said
            .last()
            .is_some_and(|(t, _)| t.elapsed() > Duration::from_secs(3));
        if pings > 0 && quiet {
            break;
        }
    }
    let _ = child.kill();
    let _ = Command::new("pkill")
        .args(["-f", "test-hang-after"])
        .status();
    let _ = child.wait();
    let messages = &notify.said;
    assert!(
        messages.first().is_some_and(|(_, m)| m.contains("READY=1")),
        "{messages:?}"
    );
    let pings: Vec<Instant> = messages
        .iter()
        .filter(|(_, m)| m.contains("WATCHDOG=1"))
        .map(|(t, _)| *t)
        .collect();
    assert!(pings.len() >= 3, "{} pings", pings.len());
    // While the loop ran, pings came at half the watchdog's 400 ms: nine
    // gaps in ten under it (a loaded CI core may stall one frame).
    let mut gaps: Vec<Duration> = pings.windows(2).map(|w| w[1] - w[0]).collect();
    gaps.sort();
    let p90 = gaps[gaps.len() * 9 / 10];
    assert!(p90 < Duration::from_millis(400), "gaps {gaps:?}");
    // After the hang: silence, for far longer than the watchdog allows.
    let last = messages.last().unwrap().0;
    assert!(last.elapsed() > Duration::from_secs(2), "pings went on");
}
