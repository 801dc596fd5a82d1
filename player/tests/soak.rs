//! The short soak (its own test binary, so no other test shares the
//! process whose memory it measures): the player binary runs the show
//! headless with a random visitor every few frames, switching character
//! dozens of times, and its resident memory, descriptors and GPU bytes stay
//! flat after warm-up. The long soak is `lianpu-player play --headless`
//! with more frames (see the README).

use crate::common;

use std::process::Command;

#[test]
fn the_show_runs_headless_with_flat_memory() {
    let dir = tempfile::tempdir().unwrap();
    let pack = dir.path().join("demo.lpk");
    std::fs::write(&pack, common::demo_pack_bytes()).unwrap();
    let report = dir.path().join("soak.json");
    let out = Command::new(env!("CARGO_BIN_EXE_lianpu-player"))
        .args([
            "play",
            "--headless",
            "--frames",
            "1800",
            "--size",
            "64x36",
            "--actions-every",
            "15",
            "--sample-every",
            "300",
            "--pack",
        ])
        .arg(&pack)
        .arg("--report")
        .arg(&report)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "headless play failed: {}{stdout}",
        String::from_utf8_lossy(&out.stderr)
    );
    println!("{stdout}");
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    assert_eq!(r["frames"], 1800);
    assert_eq!(r["gpu_errors"], 0, "{r}");
    assert!(r["actions"].as_u64().unwrap() >= 100, "{r}");
    assert!(
        r["character_switches"].as_u64().unwrap() >= 20,
        "too few switches to show anything: {r}"
    );
    let samples = r["samples"].as_array().unwrap();
    let at = |frame: u64, key: &str| {
        samples
            .iter()
            .find(|s| s["frame"] == frame)
            .unwrap_or_else(|| panic!("no sample at frame {frame}: {r}"))[key]
            .as_u64()
            .unwrap()
    };
    // Warm-up: every character and scheme has been shown by frame 600.
    let (rss0, rss1) = (at(600, "rss_bytes"), at(1800, "rss_bytes"));
    // Before the fix, lavapipe kept about 300 KB a frame: these 1,200
    // frames grew RSS by some 350 MiB. Allocator noise is a few MiB (up
    // to 17 MiB was seen while another soak loaded both cores).
    let grown = rss1.saturating_sub(rss0);
    assert!(
        grown < 32 << 20,
        "RSS grew {:.1} MiB from frame 600 to 1800 ({rss0} -> {rss1} bytes)",
        grown as f64 / (1 << 20) as f64
    );
    assert_eq!(at(600, "open_fds"), at(1800, "open_fds"), "{r}");
    let gpu = (at(600, "gpu_bytes"), at(1800, "gpu_bytes"));
    assert!(
        gpu.1 <= gpu.0 * 2,
        "GPU bytes grew from {} to {}",
        gpu.0,
        gpu.1
    );
}
