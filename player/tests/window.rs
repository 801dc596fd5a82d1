//! The player binary in a real X window (Xvfb, the virtual X server; CI
//! installs it), presenting through the real wgpu surface; and its errors
//! when there is no display or the pack is bad.

use crate::common;

use std::process::Command;

fn pack_file(name: &str, bytes: &[u8]) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("lianpu-window-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(name);
    std::fs::write(&path, bytes).unwrap();
    path
}

/// The tests here that draw hold this while they do, one at a time: the
/// pacing test measures frame times, which other renders beside it on the
/// same two cores would stretch.
static DRAWING: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn drawing() -> std::sync::MutexGuard<'static, ()> {
    DRAWING.lock().unwrap_or_else(|e| e.into_inner())
}

fn player() -> Command {
    Command::new(env!("CARGO_BIN_EXE_lianpu-player"))
}

/// Runs `cmd`, which must fail with exit code 1 and no panic; its stderr.
fn failure(cmd: &mut Command) -> String {
    let out = cmd.output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    err
}

/// `play --pack DEMO --report R ARGS` in an Xvfb window; the player must
/// succeed without a panic. Its stderr and its report.
fn play_in_xvfb(name: &str, args: &[&str]) -> (String, serde_json::Value) {
    let pack = pack_file(&format!("{name}.lpk"), common::demo_pack_bytes());
    let report = pack.with_file_name(format!("report-{name}.json"));
    let out = Command::new("xvfb-run")
        .args(["-a", "-s", "-screen 0 640x480x24"])
        .arg(env!("CARGO_BIN_EXE_lianpu-player"))
        .arg("play")
        .args(args)
        .arg("--pack")
        .arg(&pack)
        .arg("--report")
        .arg(&report)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "play failed: {err}");
    assert!(!err.contains("panicked"), "{err}");
    let r = serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    (err, r)
}

#[test]
fn the_player_presents_frames_in_a_window() {
    let _one_at_a_time = drawing();
    let has_xvfb = Command::new("sh")
        .args(["-c", "command -v xvfb-run"])
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false);
    assert!(
        has_xvfb,
        "xvfb-run is missing: apt-get install xvfb xauth (tests/run.sh does)"
    );
    let (_, r) = play_in_xvfb("demo", &["--windowed", "160x120", "--frames", "40"]);
    assert_eq!(r["frames"], 40);
    assert_eq!(r["present_mode"], "Fifo");
    assert_eq!(
        (r["width"].as_u64(), r["height"].as_u64()),
        (Some(160), Some(120))
    );
    assert!(r["splats"].as_u64().unwrap() > 0, "{r}");
    // Frames asked for and shown: the display never counted as away.
    assert_eq!(r["display_absences"], 0, "{r}");
}

/// Frames are paced to the configured rate even where the display runs
/// faster: at 20 per second on Xvfb, whose Fifo presentation alone runs
/// at 60. The exhibit is closed all week (a weekday left out of [hours]
/// is closed), so each frame is black and
/// cheap (an open face would not do: the level-of-detail controller
/// spends the whole interval on it), and a frame takes one interval
/// (50 ms), not the display's 16.7 ms (unpaced) nor a multiple of 50.
#[test]
fn a_cheap_scene_is_paced_at_the_configured_rate() {
    let _one_at_a_time = drawing();
    let config = std::env::temp_dir()
        .join(format!("lianpu-window-{}", std::process::id()))
        .join("kiosk-20.toml");
    std::fs::create_dir_all(config.parent().unwrap()).unwrap();
    std::fs::write(
        &config,
        "frames_per_second = 20\n[hours]\nmonday = \"closed\"\n",
    )
    .unwrap();
    let (_, r) = play_in_xvfb(
        "demo-paced",
        &[
            "--windowed",
            "48x36",
            "--frames",
            "90",
            "--no-hid",
            "--no-sound",
            "--panel",
            "/nonexistent",
            "--config",
            config.to_str().unwrap(),
        ],
    );
    let median = r["median_ms"].as_f64().unwrap();
    assert!((45.0..=56.0).contains(&median), "{r}");
}

#[test]
fn no_display_is_a_clear_error() {
    let pack = pack_file("demo-nodisplay.lpk", common::demo_pack_bytes());
    let err = failure(
        player()
            .env_remove("DISPLAY")
            .env_remove("WAYLAND_DISPLAY")
            .args(["play", "--frames", "1", "--pack"])
            .arg(&pack),
    );
    assert!(err.contains("no display"), "{err}");
}

#[test]
fn a_truncated_pack_is_refused_before_any_window() {
    let bytes = common::demo_pack_bytes();
    let pack = pack_file("truncated.lpk", &bytes[..bytes.len() / 2]);
    let err = failure(
        player()
            .args(["play", "--frames", "1", "--pack"])
            .arg(&pack),
    );
    assert!(err.contains("truncated.lpk"), "{err}");
    let err = failure(
        player()
            .args([
                "render",
                "--character",
                "nobody",
                "--scheme",
                "x",
                "-o",
                "/dev/null",
                "--pack",
            ])
            .arg(pack_file("demo-render.lpk", bytes)),
    );
    assert!(
        err.contains("no character \"nobody\"") && err.contains("guan-yu"),
        "{err}"
    );
}

/// The GPU lost while playing (the device destroyed, as a driver reset
/// would): the player's own recovery makes a new device and rebuilds the
/// show on it (`Show::rebuild`, the kiosk state kept), and plays on.
#[test]
fn a_lost_gpu_is_recovered_and_the_show_goes_on() {
    let _one_at_a_time = drawing();
    let (err, r) = play_in_xvfb(
        "demo-lost",
        &[
            "--windowed",
            "160x120",
            "--frames",
            "40",
            "--no-hid",
            "--no-sound",
            "--panel",
            "/nonexistent",
            "--test-lose-gpu-after",
            "10",
        ],
    );
    assert!(err.contains("GPU device lost"), "{err}");
    assert!(err.contains("starting again on a new device"), "{err}");
    assert_eq!(r["device_recoveries"], 1, "{r}");
    assert_eq!(r["frames"], 40, "{r}");
    assert!(r["splats"].as_u64().unwrap() > 0, "{r}");
}

/// The X server going away under the player (Xvfb killed) ends the
/// process at once, with a non-zero exit, rather than leaving it hung, so
/// systemd's `Restart=always` starts it again. Which part notices first
/// is a race: Xlib's I/O error handler exits with 1 ("X connection ...
/// broken" or "XIO: fatal IO error"), or winit's X11 backend panics on
/// the dead connection (101);
/// neither lets a program carry on with a new connection.
#[test]
fn a_display_that_goes_away_ends_the_player_at_once() {
    let _one_at_a_time = drawing();
    let pack = pack_file("demo-gone.lpk", common::demo_pack_bytes());
    // A display number no other server holds: xvfb-run -a (the sound
    // tests) takes free ones from :99 up, and this one's Xvfb cannot start
    // on a number taken (the player then met another server and stopped).
    let display = (0..400u32)
        .map(|i| 400 + (std::process::id() + i) % 400)
        .find(|n| {
            !std::path::Path::new(&format!("/tmp/.X{n}-lock")).exists()
                && !std::path::Path::new(&format!("/tmp/.X11-unix/X{n}")).exists()
        })
        .map(|n| format!(":{n}"))
        .expect("a free display number");
    let mut xvfb = Command::new("Xvfb")
        .args([
            display.as_str(),
            "-screen",
            "0",
            "640x480x24",
            "-nolisten",
            "tcp",
        ])
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_secs(1));
    let mut child = player()
        .env("DISPLAY", &display)
        .env_remove("WAYLAND_DISPLAY")
        .args(["play", "--windowed", "160x120", "--frames", "100000"])
        .args([
            "--no-hid",
            "--no-sound",
            "--panel",
            "/nonexistent",
            "--pack",
        ])
        .arg(&pack)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_secs(4));
    assert!(
        child.try_wait().unwrap().is_none(),
        "it stopped before the display went"
    );
    xvfb.kill().unwrap();
    let _ = xvfb.wait();
    let gone = std::time::Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if gone.elapsed() > std::time::Duration::from_secs(20) {
            let _ = child.kill();
            panic!("the player still runs 20 s after its display went away");
        }
        std::thread::sleep(std::time::Duration::from_millis(100));
    };
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        matches!(status.code(), Some(1) | Some(101)),
        "{status:?}: {err}"
    );
    // Xlib says "X connection to :N broken" or "XIO: fatal IO error ...
    // on X server"; winit's panic names its "Connection(IoError ...)".
    assert!(
        err.contains("X connection") || err.contains("XIO:") || err.contains("Connection("),
        "{err}"
    );
}
