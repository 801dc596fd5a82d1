//! The clips' sound through rodio and ALSA, with the player in an Xvfb
//! window: ALSA's default device pointed (by an `.asoundrc` in a home of
//! the test's own) at a `file` device, whose bytes are read back, or at a
//! card that does not exist. ALSA's file and null devices take samples as
//! fast as they come, so nothing here is timed against them: the clock
//! that follows a real card is tested with a simulated one
//! (`lianpu_anim::media_clock`).

use crate::common;

use std::path::{Path, PathBuf};
use std::process::Command;

/// Samples of 16-bit little-endian PCM louder than the noise floor.
fn audible_samples(pcm: &[u8]) -> usize {
    pcm.chunks_exact(2)
        .filter(|s| i16::from_le_bytes([s[0], s[1]]).unsigned_abs() > 64)
        .count()
}

/// The home of the test `name`: its `.asoundrc`, pack and report, and
/// what the file device writes.
fn home_dir(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("lianpu-sound-{}-{name}", std::process::id()))
}

fn home(name: &str, asoundrc: &str) -> PathBuf {
    let dir = home_dir(name);
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join(".asoundrc"), asoundrc).unwrap();
    dir
}

fn play(home: &Path, frames: u32) -> serde_json::Value {
    let pack = home.join("demo.lpk");
    std::fs::write(&pack, common::demo_pack_bytes()).unwrap();
    let report = home.join("report.json");
    let out = Command::new("xvfb-run")
        .args(["-a", "-s", "-screen 0 640x480x24"])
        .arg(env!("CARGO_BIN_EXE_lianpu-player"))
        .args(["play", "--windowed", "160x120", "--no-hid"])
        .args(["--panel", "/nonexistent/panel", "--frames"])
        .arg(frames.to_string())
        .arg("--pack")
        .arg(&pack)
        .arg("--report")
        .arg(&report)
        .env("HOME", home)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "play failed: {err}");
    assert!(!err.contains("panicked"), "{err}");
    serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap()
}

#[test]
fn the_first_clip_is_heard_through_alsa() {
    let raw = home_dir("file").join("out.raw");
    let dir = home(
        "file",
        &format!(
            "pcm.!default {{\n type plug\n slave.pcm {{\n  type file\n  slave.pcm \"null\"\n  file \"{}\"\n  format \"raw\"\n }}\n}}\n",
            raw.display()
        ),
    );
    let _ = std::fs::remove_file(&raw);
    let r = play(&dir, 40);
    let audio = &r["audio"];
    assert_eq!(audio["device"], true, "{r}");
    assert!(audio["clips_started"].as_u64().unwrap() >= 1, "{r}");
    assert_eq!(audio["clips_silent"], 0, "{r}");
    // The attract loop's first clip has sound: the card received it, not
    // only silence. Its WAV holds this many samples at least.
    let pack = lianpu_format::pack::Pack::open(common::demo_pack_bytes()).unwrap();
    let first = &pack.manifest.attract[0];
    let clip = pack
        .manifest
        .characters
        .iter()
        .find(|c| c.id == first.character)
        .and_then(|c| c.clips.iter().find(|k| k.id == first.clip))
        .unwrap();
    assert!(!clip.audio.is_empty() && clip.audio_ms > 500, "{clip:?}");
    let bytes = std::fs::read(&raw).unwrap();
    // ALSA's file device writes as fast as the null device takes samples.
    let _ = std::fs::remove_dir_all(&dir);
    let sound = audible_samples(&bytes);
    assert!(
        sound > 8_000,
        "{} bytes reached the card, {sound} samples of them not silent",
        bytes.len()
    );
}

#[test]
fn without_a_sound_card_the_show_plays_silently_and_says_so_once() {
    let dir = home(
        "none",
        "pcm.!default {\n type hw\n card 9\n}\nctl.!default {\n type hw\n card 9\n}\n",
    );
    let r = play(&dir, 40);
    let _ = std::fs::remove_dir_all(&dir);
    assert_eq!(r["frames"], 40, "{r}");
    assert_eq!(r["audio"]["device"], false, "{r}");
    assert_eq!(r["audio"]["clips_started"], 0, "{r}");
    let said: Vec<&str> = r["messages"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|m| m.as_str())
        .filter(|m| m.contains("sound card"))
        .collect();
    assert_eq!(said.len(), 1, "{r}");
    assert!(said[0].contains("plays silently"), "{said:?}");
}

/// The player with a card that fails and comes back: ALSA's file device
/// writes into a folder that does not exist, so its stream fails, until
/// the test makes the folder (once the player has said the card is
/// missing or gone, so a slow start cannot open it first). Returns the
/// report and what reached the card, and removes what the run wrote.
fn play_with_a_card_that_comes_back(name: &str, frames: u32) -> (serde_json::Value, Vec<u8>) {
    use std::io::BufRead;
    let card = home_dir(name).join("card");
    let _ = std::fs::remove_dir_all(&card);
    let raw = card.join("out.raw");
    let dir = home(
        name,
        &format!(
            "pcm.!default {{\n type plug\n slave.pcm {{\n  type file\n  slave.pcm \"null\"\n  file \"{}\"\n  format \"raw\"\n }}\n}}\n",
            raw.display()
        ),
    );
    let pack = dir.join("demo.lpk");
    std::fs::write(&pack, common::demo_pack_bytes()).unwrap();
    let report = dir.join("report.json");
    let mut child = Command::new("xvfb-run")
        .args(["-a", "-s", "-screen 0 640x480x24"])
        .arg(env!("CARGO_BIN_EXE_lianpu-player"))
        .args(["play", "--windowed", "64x48", "--no-hid"])
        .args(["--panel", "/nonexistent/panel", "--frames"])
        .arg(frames.to_string())
        .arg("--pack")
        .arg(&pack)
        .arg("--report")
        .arg(&report)
        .env("HOME", &dir)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let stderr = std::io::BufReader::new(child.stderr.take().unwrap());
    let mut err = String::new();
    for line in stderr.lines() {
        let line = line.unwrap();
        if line.contains("no sound card") || line.contains("the sound card went away") {
            std::fs::create_dir_all(&card).unwrap();
        }
        err.push_str(&line);
        err.push('\n');
    }
    let status = child.wait().unwrap();
    assert!(status.success(), "play failed: {err}");
    assert!(!err.contains("panicked"), "{err}");
    assert!(
        card.exists(),
        "the player never said the card was missing: {err}"
    );
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    let pcm = std::fs::read(&raw).unwrap_or_default();
    // ALSA's file device writes as fast as the null device takes samples:
    // hundreds of MB a run.
    let _ = std::fs::remove_dir_all(&dir);
    (r, pcm)
}

fn messages_with(r: &serde_json::Value, needle: &str) -> usize {
    r["messages"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|m| m.as_str().is_some_and(|m| m.contains(needle)))
        .count()
}

/// The show goes silent and says so once, looks again, says the card is
/// back, and the card then receives sound.
#[test]
fn a_sound_card_that_comes_back_is_used_again() {
    // Long enough for the 5 s retry and clips after it, even slowly.
    let (r, bytes) = play_with_a_card_that_comes_back("back", 1500);
    assert_eq!(
        messages_with(&r, "no sound card") + messages_with(&r, "the sound card went away"),
        1,
        "{r}"
    );
    assert_eq!(messages_with(&r, "the sound card is back"), 1, "{r}");
    assert_eq!(r["audio"]["device"], true, "{r}");
    assert!(r["audio"]["clips_started"].as_u64().unwrap() >= 1, "{r}");
    let sound = audible_samples(&bytes);
    assert!(
        sound > 1_000,
        "{} bytes reached the card after it came back, {sound} samples of them not silent",
        bytes.len()
    );
}

/// A card back in the middle of a clip plays the rest of that clip: the
/// show ends (9 s) inside the attract loop's first clip (10.6 s), so no
/// later clip could bring the sound back.
#[test]
fn a_sound_card_back_mid_clip_joins_the_clip_under_way() {
    let (r, bytes) = play_with_a_card_that_comes_back("mid-clip", 540);
    assert_eq!(messages_with(&r, "the sound card is back"), 1, "{r}");
    assert!(r["audio"]["clips_started"].as_u64().unwrap() >= 1, "{r}");
    let sound = audible_samples(&bytes);
    assert!(
        sound > 1_000,
        "{} bytes reached the card, {sound} samples of them not silent: {r}",
        bytes.len()
    );
}

/// A minute without a card, as the journal gets it: alsa-lib's own lines
/// (eight each time the player looks, every 5 s, with ALSA's default
/// config on a machine whose card is missing) go to the log at debug
/// level, and what reaches stderr at the kiosk's level is the player's
/// one line. `ALSA_CARD` names a card no machine has, so the run is the
/// same on a machine with sound. The debug lines are asked for (and
/// counted apart) to show that ALSA did try to print, a dozen times.
#[test]
fn a_minute_without_a_card_is_one_line_in_the_journal() {
    use std::io::BufRead;
    use std::time::{Duration, Instant};
    // No .asoundrc: ALSA's own default device, on the card named below.
    let dir = home_dir("minute");
    std::fs::create_dir_all(&dir).unwrap();
    let pack = dir.join("demo.lpk");
    std::fs::write(&pack, common::demo_pack_bytes()).unwrap();
    // 65 s of frames at 60 Hz (Fifo paces them; slower only makes it
    // longer), so the player ends by itself and xvfb-run takes its X
    // server down.
    let mut child = Command::new("xvfb-run")
        .args(["-a", "-s", "-screen 0 640x480x24"])
        .arg(env!("CARGO_BIN_EXE_lianpu-player"))
        .args(["play", "--windowed", "64x48", "--no-hid"])
        .args(["--panel", "/nonexistent/panel", "--frames", "3900"])
        .arg("--pack")
        .arg(&pack)
        .env("HOME", &dir)
        .env("ALSA_CARD", "lianpu_no_such_card")
        .env("LIANPU_LOG", "info,alsa=debug")
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let stderr = std::io::BufReader::new(child.stderr.take().unwrap());
    let lines: Vec<(Instant, String)> = stderr
        .lines()
        .map_while(Result::ok)
        .map(|l| (Instant::now(), l))
        .collect();
    let status = child.wait().unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    let all: Vec<&str> = lines.iter().map(|(_, l)| l.as_str()).collect();
    let all = all.join("\n");
    assert!(status.success(), "play failed: {all}");
    let first = lines
        .iter()
        .find(|(_, l)| l.contains("sound card") && !l.contains(" DEBUG "))
        .map(|(t, _)| *t)
        .unwrap_or_else(|| panic!("the player never said the card is missing: {all}"));
    let (end, _) = lines.last().unwrap();
    assert!(
        end.duration_since(first) >= Duration::from_secs(55),
        "the run was shorter than a minute: {all}"
    );
    let minute: Vec<&str> = lines
        .iter()
        .filter(|(t, _)| t.saturating_duration_since(first) < Duration::from_secs(60))
        .map(|(_, l)| l.as_str())
        .collect();
    let (alsa_debug, journal): (Vec<&str>, Vec<&str>) =
        minute.iter().partition(|l| l.contains(" DEBUG alsa"));
    let text = journal.join("\n");
    assert!(!all.contains("panicked"), "{all}");
    assert_eq!(
        journal.iter().filter(|l| l.contains("ALSA lib")).count(),
        0,
        "ALSA printed its own lines: {text}"
    );
    assert_eq!(
        journal.iter().filter(|l| l.contains("sound card")).count(),
        1,
        "{text}"
    );
    // Start-up says a few lines (the display, the panel, the pack); none
    // come back every few seconds.
    assert!(journal.len() <= 12, "{} lines: {text}", journal.len());
    // Looked for about twelve times (each try is eight lines).
    assert!(
        alsa_debug.len() >= 8 * 8,
        "ALSA tried to print only {} lines",
        alsa_debug.len()
    );
    eprintln!(
        "a minute without a card: {} journal lines, {} ALSA lines sent to debug",
        journal.len(),
        alsa_debug.len()
    );
}
