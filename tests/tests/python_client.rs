//! The Python client printed in `controller_fw/PROTOCOL.md`, run as it is
//! printed (pyserial, no other package) against the simulated panel on a
//! real pseudo-terminal, with garbage on the line between good frames: it
//! must survive it, see Hello, its LED command's Ack and the presses.

use std::io::BufRead;
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use lianpu_panel_protocol::message::LedMode;
use lianpu_tests::SimPanel;

fn the_documented_client() -> String {
    let doc = include_str!("../../controller_fw/PROTOCOL.md");
    let section = doc
        .split("## A client in a few lines")
        .nth(1)
        .expect("PROTOCOL.md has its client section");
    let start = section.find("```python\n").expect("a python block") + "```python\n".len();
    let end = section[start..].find("```").expect("the block ends") + start;
    section[start..end].to_owned()
}

#[test]
fn the_client_in_protocol_md_works_against_the_panel() {
    // Debian's python3 has apt's pyserial; a python3 earlier on PATH (a
    // pyenv) may not.
    let python = ["python3", "/usr/bin/python3"]
        .into_iter()
        .find(|p| {
            Command::new(p)
                .args(["-c", "import serial"])
                .stderr(Stdio::null())
                .status()
                .is_ok_and(|s| s.success())
        })
        .expect("python3 with pyserial is missing (apt-get install python3-serial)");
    let dir = std::env::temp_dir().join(format!("lianpu-pyclient-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let script = dir.join("client.py");
    std::fs::write(&script, the_documented_client()).unwrap();
    let link = dir.join("panel");
    let mut panel = SimPanel::start(&link).unwrap();

    let mut child = Command::new(python)
        .arg("-u")
        .arg(&script)
        .arg(&link)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let (tx, lines) = mpsc::channel();
    let stdout = child.stdout.take().unwrap();
    std::thread::spawn(move || {
        for l in std::io::BufReader::new(stdout)
            .lines()
            .map_while(Result::ok)
        {
            let _ = tx.send(l);
        }
    });
    let mut seen: Vec<String> = Vec::new();
    let wait_for = |what: &str, seen: &mut Vec<String>| -> bool {
        let deadline = Instant::now() + Duration::from_secs(10);
        while Instant::now() < deadline {
            if seen.iter().any(|l| l.contains(what)) {
                return true;
            }
            if let Ok(l) = lines.recv_timeout(Duration::from_millis(100)) {
                seen.push(l);
            }
        }
        false
    };
    let ok = wait_for("hello: protocol 1.2, 7 buttons", &mut seen)
        && wait_for("ack type 0x10 seq 1", &mut seen);
    // Garbage the receiver rules say a client survives: a 1-byte frame,
    // bad COBS, a bad CRC, a burst of noise.
    panel.send_raw(vec![0, 2, 0x41, 0]);
    panel.send_raw(vec![0, 5, 1, 2, 0]);
    panel.send_raw(vec![0, 4, 0x02, 0x41, 0x41, 0x41, 0x41, 0]);
    panel.send_raw((0u8..200).map(|i| i.wrapping_mul(37) | 1).collect());
    panel.send_raw(vec![0]);
    std::thread::sleep(Duration::from_millis(200));
    // Two buttons at the same instant, then one released.
    panel.set(0b0000_0000_0000_0110);
    std::thread::sleep(Duration::from_millis(100));
    panel.release(1);
    let pressed = ok
        && wait_for("buttons 0000000000000110", &mut seen)
        && wait_for("buttons 0000000000000100", &mut seen);
    let _ = child.kill();
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        pressed,
        "the documented client did not see what the panel sent; it printed {seen:?}; stderr: {stderr}"
    );
    assert!(!stderr.contains("Traceback"), "the client raised: {stderr}");
    assert_eq!(
        panel.led(0),
        Some(LedMode::Breathe),
        "its LED command was not taken"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
