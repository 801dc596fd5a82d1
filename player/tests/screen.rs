//! Captions as a visitor sees them: the player presents into a window on a
//! real X server (Xvfb), and the test reads the X screen back with `xwd`
//! (offscreen read-backs once hid text drawn upside down in the window).
//! The caption bar holds the Chinese line over the smaller English line:
//! the bar's taller band of ink must be the upper one.

use crate::common;

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// An XWD dump (X11 window dump, format 7) of a 24-bit TrueColor screen as
/// RGB rows.
fn parse_xwd(b: &[u8]) -> Option<(usize, usize, Vec<[u8; 3]>)> {
    let u = |i: usize| -> Option<usize> {
        Some(u32::from_be_bytes(b.get(4 * i..4 * i + 4)?.try_into().ok()?) as usize)
    };
    let (header, version) = (u(0)?, u(1)?);
    let (width, height) = (u(4)?, u(5)?);
    let (byte_order, bits_per_pixel, bytes_per_line) = (u(7)?, u(11)?, u(12)?);
    let ncolors = u(19)?;
    if version != 7 || bits_per_pixel != 32 {
        return None;
    }
    let start = header + 12 * ncolors;
    let mut px = Vec::with_capacity(width * height);
    for y in 0..height {
        for x in 0..width {
            let p = b.get(start + y * bytes_per_line + 4 * x..)?.get(..4)?;
            let v = if byte_order == 0 {
                u32::from_le_bytes(p.try_into().ok()?)
            } else {
                u32::from_be_bytes(p.try_into().ok()?)
            };
            px.push([(v >> 16) as u8, (v >> 8) as u8, v as u8]);
        }
    }
    Some((width, height, px))
}

/// Bands of rows with caption ink (near-white pixels) in the bottom fifth
/// (the caption bar; the face above it has white teeth and eyes),
/// top to bottom, as (first row, rows).
fn ink_bands(w: usize, h: usize, px: &[[u8; 3]]) -> Vec<(usize, usize)> {
    let inked = |y: usize| {
        (0..w)
            .filter(|&x| px[y * w + x].iter().all(|&c| c > 200))
            .count()
            >= 2
    };
    let mut bands: Vec<(usize, usize)> = Vec::new();
    for y in h * 8 / 10..h {
        if inked(y) {
            match bands.last_mut() {
                Some((start, n)) if *start + *n == y => *n += 1,
                _ => bands.push((y, 1)),
            }
        }
    }
    bands.retain(|&(_, n)| n >= 3);
    bands
}

#[test]
fn captions_on_the_presented_screen_stand_the_right_way_up() {
    for tool in ["Xvfb", "xwd"] {
        let found = Command::new("sh")
            .args(["-c", &format!("command -v {tool}")])
            .status()
            .is_ok_and(|s| s.success());
        assert!(
            found,
            "{tool} is missing: apt-get install xvfb x11-apps (tests/run.sh does)"
        );
    }
    let dir = std::env::temp_dir().join(format!("lianpu-screen-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let pack = dir.join("demo.lpk");
    std::fs::write(&pack, common::demo_pack_bytes()).unwrap();
    // Our own X server, so the test knows its display.
    let display = format!(":{}", 50 + std::process::id() % 40);
    let mut xvfb = Command::new("Xvfb")
        .args([
            display.as_str(),
            "-screen",
            "0",
            "480x270x24",
            "-nolisten",
            "tcp",
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(800));
    let mut player = Command::new(env!("CARGO_BIN_EXE_lianpu-player"))
        .args(["play", "--windowed", "480x270", "--no-hid", "--no-sound"])
        .args([
            "--panel",
            "/nonexistent/panel",
            "--frames",
            "100000",
            "--pack",
        ])
        .arg(&pack)
        .env("DISPLAY", &display)
        .env_remove("WAYLAND_DISPLAY")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let started = Instant::now();
    let mut seen = None;
    while started.elapsed() < Duration::from_secs(150) && seen.is_none() {
        std::thread::sleep(Duration::from_millis(400));
        let out = Command::new("xwd")
            .args(["-root", "-silent", "-display", &display])
            .output()
            .unwrap();
        let Some((w, h, px)) = parse_xwd(&out.stdout) else {
            continue;
        };
        let bands = ink_bands(w, h, &px);
        if bands.len() == 2 {
            seen = Some(bands);
        }
    }
    let _ = player.kill();
    let _ = player.wait();
    let _ = xvfb.kill();
    let _ = xvfb.wait();
    let bands = seen.expect("a two-line caption appeared on the screen within 150 s");
    let (upper, lower) = (bands[0], bands[1]);
    assert!(
        upper.1 > lower.1,
        "the upper line of ink is {} rows tall, the lower {}: the Chinese line (larger) must be on top",
        upper.1,
        lower.1
    );
}
