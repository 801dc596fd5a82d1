//! The player as the kiosk unit runs it: fullscreen under cage, the
//! Wayland kiosk compositor, here on wlroots' headless backend with the
//! pixman renderer (no display, no GPU needed by cage itself). cage will
//! not run as root, so as root the test runs it as `nobody` (setpriv),
//! with the binary and the pack copied where `nobody` may read them.

mod common;

use std::os::unix::fs::PermissionsExt;
use std::process::Command;

fn installed(program: &str) -> bool {
    Command::new("sh")
        .args(["-c", &format!("command -v {program}")])
        .output()
        .is_ok_and(|o| o.status.success())
}

#[test]
fn fullscreen_under_cage_the_face_fills_the_whole_output() {
    assert!(
        installed("cage") && installed("Xwayland"),
        "cage or Xwayland is missing: apt-get install cage xwayland (tests/run.sh does)"
    );
    let dir = std::env::temp_dir().join(format!("lianpu-cage-{}", std::process::id()));
    let runtime = dir.join("runtime");
    std::fs::create_dir_all(&runtime).unwrap();
    let player = dir.join("lianpu-player");
    std::fs::copy(env!("CARGO_BIN_EXE_lianpu-player"), &player).unwrap();
    let pack = dir.join("demo.lpk");
    std::fs::write(&pack, common::demo_pack_bytes()).unwrap();
    let report = dir.join("report.json");
    std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o777)).unwrap();
    std::fs::set_permissions(&runtime, std::fs::Permissions::from_mode(0o700)).unwrap();
    let root = uid() == 0;
    let mut cmd = if root {
        // nobody's runtime directory must be its own.
        let status = Command::new("chown")
            .args(["65534:65534"])
            .arg(&runtime)
            .status()
            .unwrap();
        assert!(status.success());
        let mut c = Command::new("setpriv");
        c.args(["--reuid=65534", "--regid=65534", "--clear-groups", "cage"]);
        c
    } else {
        Command::new("cage")
    };
    let out = cmd
        .env_clear()
        .env("PATH", "/usr/bin:/bin")
        .env("XDG_RUNTIME_DIR", &runtime)
        .env("WLR_BACKENDS", "headless")
        .env("WLR_RENDERER", "pixman")
        .env("WLR_LIBINPUT_NO_DEVICES", "1")
        .arg("--")
        .arg(&player)
        .args(["play", "--frames", "12", "--no-hid", "--no-sound"])
        .args(["--panel", "/nonexistent", "--pack"])
        .arg(&pack)
        .arg("--report")
        .arg(&report)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    let said: String = err
        .lines()
        .filter(|l| !l.contains("Basic output test failed"))
        .collect::<Vec<_>>()
        .join("\n");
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
    let _ = std::fs::remove_dir_all(&dir);
}

fn uid() -> u32 {
    // SAFETY: getuid has no preconditions and cannot fail.
    unsafe { libc::getuid() }
}
