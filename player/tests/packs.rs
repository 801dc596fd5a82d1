//! The player binary refuses what it must not show, before any window or
//! GPU: packs signed by another key, unsigned or damaged packs, and paths
//! that are not regular files (a FIFO would block it forever, a device
//! would be read until memory runs out). Each exits 1 naming the cause.

use crate::common;

use std::path::{Path, PathBuf};
use std::process::Command;

use lianpu_content::signing::{keygen, SecretKey};

struct Keys {
    public: PathBuf,
    secret: SecretKey,
}

fn keys(dir: &Path, name: &str) -> Keys {
    let (public, secret) = keygen(None).unwrap();
    let path = dir.join(format!("{name}.pub"));
    std::fs::write(&path, public).unwrap();
    Keys {
        public: path,
        secret: SecretKey::from_text(&secret, None).unwrap(),
    }
}

/// Runs `cmd`, which must not panic; its exit code and stderr.
fn exit_and_stderr(cmd: &mut Command) -> (Option<i32>, String) {
    let out = cmd.output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(!err.contains("panicked"), "{err}");
    (out.status.code(), err)
}

/// `lianpu-player render` of the demo's first character; its exit code
/// and stderr. `render` opens the pack exactly as `play` does.
fn render(pack: &Path, key: &Path) -> (Option<i32>, String) {
    exit_and_stderr(
        Command::new(env!("CARGO_BIN_EXE_lianpu-player"))
            .args([
                "render",
                "--character",
                "guan-yu",
                "--scheme",
                "classic",
                "--size",
                "32x24",
                "-o",
            ])
            .arg(pack.with_extension("png"))
            .arg("--pack")
            .arg(pack)
            .arg("--key")
            .arg(key),
    )
}

/// `lianpu-player play` in an Xvfb window for a few frames with `--key`;
/// its exit code and stderr.
fn play(pack: &Path, key: &Path) -> (Option<i32>, String) {
    exit_and_stderr(
        Command::new("xvfb-run")
            .args(["-a", "-s", "-screen 0 320x240x24"])
            .arg(env!("CARGO_BIN_EXE_lianpu-player"))
            .args(["play", "--windowed", "32x24", "--frames", "3", "--no-hid"])
            .args(["--no-sound", "--panel", "/nonexistent", "--pack"])
            .arg(pack)
            .arg("--key")
            .arg(key),
    )
}

#[test]
fn only_packs_signed_by_the_trusted_key_play() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (museum, stranger) = (keys(d, "museum"), keys(d, "stranger"));
    let signed =
        lianpu_content::packing::sign_pack(common::demo_pack_bytes(), &museum.secret).unwrap();
    let write = |name: &str, bytes: &[u8]| {
        let p = d.join(name);
        std::fs::write(&p, bytes).unwrap();
        p
    };
    let good = write("good.lpk", &signed);
    // A positive control: the same pack and key draw a picture.
    let (code, err) = render(&good, &museum.public);
    assert_eq!(code, Some(0), "{err}");

    let (code, err) = render(&good, &stranger.public);
    assert_eq!(code, Some(1), "{err}");
    assert!(err.contains("signature is not valid"), "{err}");

    let unsigned = write("unsigned.lpk", common::demo_pack_bytes());
    let (code, err) = render(&unsigned, &museum.public);
    assert_eq!(code, Some(1), "{err}");
    assert!(err.contains("not signed"), "{err}");

    // One byte flipped inside a file's content (past the manifest and
    // signature): its digest no longer matches the signed manifest.
    let mut flipped = signed.clone();
    let at = flipped.len() - 4096;
    flipped[at] ^= 0x20;
    let flipped = write("flipped.lpk", &flipped);
    let (code, err) = render(&flipped, &museum.public);
    assert_eq!(code, Some(1), "{err}");
    assert!(
        err.contains("does not match its SHA-256") || err.contains("non-zero byte"),
        "{err}"
    );

    // The same four through `play` in a window: the good pack plays, and
    // each bad one exits 1 naming the cause, before any window opens.
    let (code, err) = play(&good, &museum.public);
    assert_eq!(code, Some(0), "{err}");
    for (pack, key, says) in [
        (&good, &stranger.public, "signature is not valid"),
        (&unsigned, &museum.public, "not signed"),
        (&flipped, &museum.public, "does not match its SHA-256"),
    ] {
        let (code, err) = play(pack, key);
        assert_eq!(code, Some(1), "{}: {err}", pack.display());
        assert!(err.contains(says), "{}: {err}", pack.display());
    }
}

#[test]
fn paths_that_are_not_regular_files_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let museum = keys(d, "museum");
    let pack = d.join("demo.lpk");
    std::fs::write(&pack, common::demo_pack_bytes()).unwrap();

    let fifo = d.join("fifo.lpk");
    assert!(Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .unwrap()
        .success());
    let (code, err) = render(&fifo, &museum.public);
    assert_eq!(code, Some(1), "{err}");
    assert!(err.contains("not a regular file"), "{err}");

    let (code, err) = render(d, &museum.public);
    assert_eq!(code, Some(1), "{err}");
    assert!(err.contains("is a directory"), "{err}");

    let (code, err) = render(&pack, Path::new("/dev/zero"));
    assert_eq!(code, Some(1), "{err}");
    assert!(
        err.contains("/dev/zero") && err.contains("not a regular file"),
        "{err}"
    );

    let big_key = d.join("big.pub");
    std::fs::write(&big_key, vec![b'A'; 1 << 20]).unwrap();
    let (code, err) = render(&pack, &big_key);
    assert_eq!(code, Some(1), "{err}");
    assert!(err.contains("over 1024 bytes"), "{err}");
}
