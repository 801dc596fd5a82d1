//! The panel logic on the real instruction set: the thumbv6m build of
//! `PanelCore` runs on an emulated micro:bit (`qemu-system-arm -M
//! microbit`), its UART on a pseudo-terminal, and the player's panel
//! thread reads it through `serialport` as it would read the real panel.
//! The test sets the emulated panel's raw button lines over the same line.

use std::io::{BufRead, BufReader, Write};
use std::os::fd::AsFd;
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use lianpu_kiosk::{Action, KioskConfig};
use lianpu_panel_protocol::frame::{self, MAX_FRAME};
use lianpu_panel_protocol::message::Message;
use lianpu_player::control::Control;
use lianpu_player::panel::{self, PanelSource};

fn image() -> PathBuf {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../controller_fw/qemu-microbit/target/thumbv6m-none-eabi/release/lianpu-panel-qemu");
    assert!(
        p.exists(),
        "{} is missing: bash controller_fw/qemu-microbit/build.sh (tests/run.sh does)",
        p.display()
    );
    p
}

struct Qemu(std::process::Child);

impl Drop for Qemu {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

#[test]
fn the_panel_logic_under_qemu_drives_the_player() {
    let image = image();
    let mut child = Command::new("qemu-system-arm")
        .args([
            "-M",
            "microbit",
            "-nographic",
            "-monitor",
            "none",
            "-serial",
            "pty",
            "-kernel",
        ])
        .arg(&image)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("qemu-system-arm is missing: apt-get install qemu-system-arm (tests/run.sh does)");
    let stderr = child.stderr.take().unwrap();
    let stdout = child.stdout.take().unwrap();
    let qemu = Qemu(child);
    // qemu names the pty on stdout or stderr, depending on its version.
    let (tx, rx) = mpsc::channel();
    for pipe in [
        Box::new(stdout) as Box<dyn std::io::Read + Send>,
        Box::new(stderr),
    ] {
        let tx = tx.clone();
        std::thread::spawn(move || {
            for line in BufReader::new(pipe).lines().map_while(Result::ok) {
                if let Some(i) = line.find("/dev/pts/") {
                    let path: String = line[i..]
                        .chars()
                        .take_while(|c| !c.is_whitespace())
                        .collect();
                    let _ = tx.send(path);
                }
            }
        });
    }
    let pts = rx
        .recv_timeout(Duration::from_secs(10))
        .expect("qemu named no pty");
    let link = std::env::temp_dir().join(format!("lianpu-qemu-{}", std::process::id()));
    let _ = std::fs::remove_file(&link);
    std::os::unix::fs::symlink(&pts, &link).unwrap();

    // The harness's own handle on the line: raw, write only.
    let mut line = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .open(&pts)
        .unwrap();
    let mut t = nix::sys::termios::tcgetattr(line.as_fd()).unwrap();
    nix::sys::termios::cfmakeraw(&mut t);
    nix::sys::termios::tcsetattr(line.as_fd(), nix::sys::termios::SetArg::TCSANOW, &t).unwrap();

    let (events_tx, events) = mpsc::channel();
    let (_leds, leds_rx) = mpsc::channel();
    panel::spawn(
        PanelSource {
            serial: Some(link.clone()),
            hid: false,
        },
        KioskConfig::default().buttons,
        events_tx,
        leds_rx,
    );
    std::thread::sleep(Duration::from_millis(500));
    let mut send = |m: Message| {
        let mut buf = [0u8; MAX_FRAME];
        let n = frame::encode(&m, &mut buf);
        line.write_all(&buf[..n]).unwrap();
    };
    let want = Control::Act(Action::Character("cao-cao".into()));
    let mut got = None;
    let started = Instant::now();
    // The player may still be connecting: press until the action arrives.
    while got.is_none() && started.elapsed() < Duration::from_secs(10) {
        send(Message::SimLines { raw: 1 << 2 });
        std::thread::sleep(Duration::from_millis(40));
        send(Message::SimLines { raw: 0 });
        let end = Instant::now() + Duration::from_millis(500);
        while let Some(left) = end.checked_duration_since(Instant::now()) {
            match events.recv_timeout(left) {
                Ok(c) if c == want => {
                    got = Some(c);
                    break;
                }
                Ok(_) => {}
                Err(_) => break,
            }
        }
    }
    drop(qemu);
    let _ = std::fs::remove_file(&link);
    assert_eq!(
        got,
        Some(want),
        "the emulated panel's press never reached the player"
    );
}
