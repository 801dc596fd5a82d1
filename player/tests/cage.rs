//! The player as the kiosk unit runs it: fullscreen under cage, the
//! Wayland kiosk compositor, here on wlroots' headless backend with the
//! pixman renderer (no display, no GPU needed by cage itself). cage will
//! not run as root, so as root the test runs it as `nobody` (setpriv),
//! with the binary and the pack copied where `nobody` may read them.

use crate::common;

use std::path::Path;

use common::{compositor_log, installed, CompositorScratch};

#[test]
fn fullscreen_under_cage_the_face_fills_the_whole_output() {
    assert!(
        installed("cage") && installed("Xwayland"),
        "cage or Xwayland is missing: apt-get install cage xwayland (tests/run.sh does)"
    );
    let scratch = CompositorScratch::new("cage");
    let report = scratch.dir.join("report.json");
    let out = scratch
        .command(Path::new("cage"))
        .arg("--")
        .arg(&scratch.player)
        .args(["play", "--frames", "12", "--no-hid", "--no-sound"])
        .args(["--panel", "/nonexistent", "--pack"])
        .arg(&scratch.pack)
        .arg("--report")
        .arg(&report)
        .output()
        .unwrap();
    let said = compositor_log(&out.stderr);
    assert!(!said.contains("panicked"), "{said}");
    let r: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(&report).unwrap_or_else(|e| panic!("no report ({e}): {said}")),
    )
    .unwrap();
    assert_eq!(r["frames"], 12, "{r}");
    assert_eq!(r["present_mode"], "Fifo", "{r}");
    // The headless output is 1280x720; a title bar drawn by the client
    // would take 35 rows of it.
    assert_eq!(
        (r["width"].as_u64(), r["height"].as_u64()),
        (Some(1280), Some(720)),
        "{r}"
    );
}
