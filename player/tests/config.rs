//! `check-config` and what `play` does with a config that does not parse.

use crate::common;

use std::process::Command;

fn dir() -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("lianpu-config-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn check_config_names_every_mistake_with_file_and_line() {
    let d = dir();
    let pack = d.join("demo.lpk");
    std::fs::write(&pack, common::demo_pack_bytes()).unwrap();
    let config = d.join("kiosk.toml");
    std::fs::write(
        &config,
        "buttons = [\n  \"character:guan-yu\",\n  \"character:zhang-fei\",\n]\nidle_return_s = 45\n",
    )
    .unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_lianpu-player"))
        .args(["check-config"])
        .arg(&config)
        .arg("--pack")
        .arg(&pack)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(1), "{text}");
    assert!(
        text.contains(&format!(
            "{}:3: button 1 asks for character \"zhang-fei\"",
            config.display()
        )),
        "{text}"
    );
    // A config with one out-of-range number is refused, naming its line.
    for (toml, says) in [
        (
            "idle_return_s = 45\n[sound]\nvolume = 7\n",
            ":3: volume = 7: must be 0 to 1",
        ),
        (
            "compute_splats_px = 20\n",
            ":1: compute_splats_px = 20: must be 0 to 8 pixels",
        ),
    ] {
        std::fs::write(&config, toml).unwrap();
        let out = Command::new(env!("CARGO_BIN_EXE_lianpu-player"))
            .arg("check-config")
            .arg(&config)
            .output()
            .unwrap();
        let text = String::from_utf8_lossy(&out.stdout);
        assert_eq!(out.status.code(), Some(1), "{text}");
        assert!(text.contains(says), "{text}");
    }
    // The shipped config is checked against the demo pack.
    let shipped = concat!(env!("CARGO_MANIFEST_DIR"), "/../deploy/kiosk.toml");
    let out = Command::new(env!("CARGO_BIN_EXE_lianpu-player"))
        .args(["check-config", shipped, "--pack"])
        .arg(&pack)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stdout)
    );
}

#[test]
fn a_config_that_does_not_parse_plays_the_defaults_and_says_why() {
    let d = dir();
    let pack = d.join("demo-play.lpk");
    std::fs::write(&pack, common::demo_pack_bytes()).unwrap();
    let config = d.join("broken.toml");
    std::fs::write(&config, "idle_return_s = \"soon\"\n").unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_lianpu-player"))
        .args([
            "play",
            "--headless",
            "--frames",
            "5",
            "--size",
            "64x36",
            "--config",
        ])
        .arg(&config)
        .arg("--pack")
        .arg(&pack)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(
        err.contains("broken.toml:1") && err.contains("built-in defaults"),
        "{err}"
    );
}
