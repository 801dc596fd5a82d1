//! The player binary in a real X window (Xvfb, the virtual X server; CI
//! installs it), presenting through the real wgpu surface; and its errors
//! when there is no display or the pack is bad.

mod common;

use std::process::Command;

fn pack_file(name: &str, bytes: &[u8]) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("lianpu-window-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(name);
    std::fs::write(&path, bytes).unwrap();
    path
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

#[test]
fn the_player_presents_frames_in_a_window() {
    let has_xvfb = Command::new("sh")
        .args(["-c", "command -v xvfb-run"])
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false);
    assert!(
        has_xvfb,
        "xvfb-run is missing: apt-get install xvfb xauth (tests/run.sh does)"
    );
    let pack = pack_file("demo.lpk", common::demo_pack_bytes());
    let report = pack.with_file_name("report.json");
    let out = Command::new("xvfb-run")
        .args(["-a", "-s", "-screen 0 640x480x24"])
        .arg(env!("CARGO_BIN_EXE_lianpu-player"))
        .args(["play", "--windowed", "160x120", "--frames", "40", "--pack"])
        .arg(&pack)
        .arg("--report")
        .arg(&report)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "play failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    assert_eq!(r["frames"], 40);
    assert_eq!(r["present_mode"], "Fifo");
    assert_eq!(
        (r["width"].as_u64(), r["height"].as_u64()),
        (Some(160), Some(120))
    );
    assert!(r["splats"].as_u64().unwrap() > 0, "{r}");
    // Frames are paced to the configured 60 per second even where the
    // virtual display does not wait.
    assert!(r["median_ms"].as_f64().unwrap() > 10.0, "{r}");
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
