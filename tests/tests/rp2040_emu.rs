//! The panel firmware as built for the Pico: its UF2 boots on an emulated
//! RP2040 (rp2040js under Node, `controller_fw/rp2040-emu/`) from the B1
//! boot ROM, and this test is its USB host. It enumerates the device as a
//! host would, reads the descriptors, raises DTR, speaks the protocol with
//! the protocol crate's own encoder and decoder, presses a button on its
//! GPIO, reads the LEDs' PWM duty, and stalls a test build's main loop to
//! see the watchdog reset the panel. The emulator's time is its own: the
//! checks count emulated milliseconds, never wall time.

use std::io::{BufRead, BufReader, Write};
use std::path::PathBuf;
use std::process::{Child, ChildStdin, ChildStdout, Command, Stdio};

use lianpu_panel_protocol::frame::{self, Decoder, MAX_FRAME};
use lianpu_panel_protocol::hid::{InputReport, LedReport, REPORT_DESCRIPTOR};
use lianpu_panel_protocol::message::{LedMode, Message, ERROR_LED_MODE, LEDS};
use lianpu_panel_protocol::{PROTOCOL_MAJOR, PROTOCOL_MINOR, USB_PID, USB_VID};
use serde_json::{json, Value};

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn uf2(name: &str) -> PathBuf {
    let p = repo().join("controller_fw/firmware/target").join(name);
    assert!(
        p.exists(),
        "{} is missing: bash controller_fw/firmware/build.sh (tests/run.sh does)",
        p.display()
    );
    p
}

/// The emulator process and what it has reported.
struct Emu {
    child: Child,
    stdin: ChildStdin,
    stdout: BufReader<ChildStdout>,
    /// IN packets on endpoints 1 to 15, in order: (endpoint, bytes, µs).
    packets: Vec<(u8, Vec<u8>, u64)>,
    bus_resets: usize,
    watchdog_resets: Vec<u64>,
}

impl Drop for Emu {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Emu {
    fn start(image: &str) -> Emu {
        let dir = repo().join("controller_fw/rp2040-emu");
        assert!(
            dir.join("node_modules/rp2040js").exists(),
            "rp2040js is missing: (cd controller_fw/rp2040-emu && npm ci) (tests/run.sh does)"
        );
        let mut child = Command::new("node")
            .arg(dir.join("panel-emu.mjs"))
            .arg("--uf2")
            .arg(uf2(image))
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .spawn()
            .expect("node is missing: apt-get install nodejs npm (tests/run.sh does)");
        let stdin = child.stdin.take().unwrap();
        let stdout = BufReader::new(child.stdout.take().unwrap());
        Emu {
            child,
            stdin,
            stdout,
            packets: Vec::new(),
            bus_resets: 0,
            watchdog_resets: Vec::new(),
        }
    }

    fn cmd(&mut self, c: Value) -> Value {
        writeln!(self.stdin, "{c}").unwrap();
        let mut line = String::new();
        self.stdout.read_line(&mut line).unwrap();
        assert!(!line.is_empty(), "the emulator exited after {c}");
        let reply: Value = serde_json::from_str(&line).unwrap();
        for e in reply["events"].as_array().unwrap() {
            match e["kind"].as_str().unwrap() {
                "in" => self.packets.push((
                    e["ep"].as_u64().unwrap() as u8,
                    unhex(e["hex"].as_str().unwrap()),
                    e["us"].as_u64().unwrap(),
                )),
                "bus_reset" => self.bus_resets += 1,
                "watchdog_reset" => self.watchdog_resets.push(e["us"].as_u64().unwrap()),
                other => panic!("unknown event {other}"),
            }
        }
        reply
    }

    /// Says how much of Node's CPU time the emulated time took.
    fn report_cpu(&mut self) {
        let cpu = self.cmd(json!({"op": "cpu"}));
        eprintln!(
            "rp2040js: {:.0} ms emulated in {:.0} ms of Node's CPU time",
            cpu["emulated_ms"].as_f64().unwrap(),
            cpu["cpu_ms"].as_f64().unwrap()
        );
    }

    fn run(&mut self, ms: u32) {
        let r = self.cmd(json!({"op": "run", "ms": ms}));
        assert_eq!(r["ok"], true, "{r}");
    }

    /// Runs until `done` holds, `step` ms at a time, at most `limit` ms.
    fn run_until(&mut self, limit: u32, what: &str, mut done: impl FnMut(&Emu) -> bool) -> u32 {
        let mut t = 0;
        while !done(self) {
            assert!(t < limit, "{what}: not within {limit} ms of emulated time");
            self.run(5);
            t += 5;
        }
        t
    }

    fn control(&mut self, setup: [u8; 8], data: &[u8]) -> Result<Vec<u8>, String> {
        let r = self.cmd(json!({"op": "control", "setup": hexs(&setup), "data": hexs(data)}));
        if r["ok"] == true {
            Ok(unhex(r["hex"].as_str().unwrap()))
        } else {
            Err(r["error"].as_str().unwrap_or("?").to_string())
        }
    }

    fn control_in(&mut self, rt: u8, req: u8, value: u16, index: u16, len: u16) -> Vec<u8> {
        let s = setup(rt, req, value, index, len);
        self.control(s, &[])
            .unwrap_or_else(|e| panic!("control IN {s:02x?}: {e}"))
    }

    fn control_out(&mut self, rt: u8, req: u8, value: u16, index: u16, data: &[u8]) {
        let s = setup(rt, req, value, index, data.len() as u16);
        self.control(s, data)
            .unwrap_or_else(|e| panic!("control OUT {s:02x?}: {e}"));
    }

    /// Drives an input line; returns the emulated time (µs) it changed at.
    fn gpio(&mut self, pin: u8, high: bool) -> u64 {
        let r = self.cmd(json!({"op": "gpio", "pin": pin, "high": high}));
        r["us"].as_u64().unwrap()
    }

    fn pwm(&mut self, pin: u8) -> Value {
        self.cmd(json!({"op": "pwm", "pin": pin}))
    }

    fn out(&mut self, ep: u8, bytes: &[u8]) {
        self.cmd(json!({"op": "out", "ep": ep, "hex": hexs(bytes)}));
    }
}

fn setup(rt: u8, req: u8, value: u16, index: u16, len: u16) -> [u8; 8] {
    let [v0, v1] = value.to_le_bytes();
    let [i0, i1] = index.to_le_bytes();
    let [l0, l1] = len.to_le_bytes();
    [rt, req, v0, v1, i0, i1, l0, l1]
}

fn hexs(b: &[u8]) -> String {
    b.iter().map(|x| format!("{x:02x}")).collect()
}

fn unhex(s: &str) -> Vec<u8> {
    (0..s.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&s[i..i + 2], 16).unwrap())
        .collect()
}

const GET_DESCRIPTOR: u8 = 6;
const SET_ADDRESS: u8 = 5;
const SET_CONFIGURATION: u8 = 9;
const CDC_SET_CONTROL_LINE_STATE: u8 = 0x22;
const HID_SET_REPORT: u8 = 0x09;

/// What enumeration found: the endpoints and interfaces the rest uses.
#[derive(Debug, Default)]
struct Device {
    config: Vec<u8>,
    cdc_comm: u16,
    bulk_in: u8,
    bulk_out: u8,
    hid_interface: u16,
    hid_in: u8,
    hid_out: Option<u8>,
}

fn string(emu: &mut Emu, index: u8) -> String {
    let d = emu.control_in(0x80, GET_DESCRIPTOR, 0x0300 | index as u16, 0x0409, 255);
    assert_eq!(d[1], 3, "string descriptor {index}: {d:02x?}");
    let units: Vec<u16> = d[2..d[0] as usize]
        .chunks(2)
        .map(|c| u16::from_le_bytes([c[0], c[1]]))
        .collect();
    String::from_utf16(&units).unwrap()
}

/// Enumerates as Linux does: the device descriptor at address 0, an
/// address, the configuration's header then all of it, the strings, the
/// configuration set, the HID report descriptor.
fn enumerate(emu: &mut Emu) -> Device {
    let resets = emu.bus_resets;
    emu.run_until(2000, "a bus reset after the firmware enables USB", |e| {
        e.bus_resets > resets
    });
    let dev = emu.control_in(0x80, GET_DESCRIPTOR, 0x0100, 0, 64);
    assert_eq!(dev.len(), 18, "device descriptor {dev:02x?}");
    assert_eq!(dev[1], 1);
    assert_eq!(dev[7], 64, "endpoint 0's packet size");
    assert_eq!(u16::from_le_bytes([dev[8], dev[9]]), USB_VID);
    assert_eq!(u16::from_le_bytes([dev[10], dev[11]]), USB_PID);
    assert_eq!(dev[17], 1, "one configuration");
    emu.control_out(0x00, SET_ADDRESS, 7, 0, &[]);
    let head = emu.control_in(0x80, GET_DESCRIPTOR, 0x0200, 0, 9);
    assert_eq!(head.len(), 9, "configuration header {head:02x?}");
    let total = u16::from_le_bytes([head[2], head[3]]);
    let config = emu.control_in(0x80, GET_DESCRIPTOR, 0x0200, 0, total);
    assert_eq!(config.len(), total as usize, "the whole configuration");

    let mut d = Device {
        config: config.clone(),
        ..Default::default()
    };
    let mut class = 0;
    let mut i = 0;
    while i + 2 <= config.len() {
        let (len, kind) = (config[i] as usize, config[i + 1]);
        assert!(len >= 2 && i + len <= config.len(), "descriptor at {i}");
        let b = &config[i..i + len];
        match kind {
            4 => {
                let interface = b[2] as u16;
                class = b[5];
                match class {
                    2 => d.cdc_comm = interface,
                    3 => d.hid_interface = interface,
                    _ => {}
                }
            }
            5 => {
                let (addr, attr) = (b[2], b[3] & 3);
                match (class, attr, addr & 0x80 != 0) {
                    (10, 2, true) => d.bulk_in = addr & 15,
                    (10, 2, false) => d.bulk_out = addr & 15,
                    (3, 3, true) => d.hid_in = addr & 15,
                    (3, 3, false) => d.hid_out = Some(addr & 15),
                    _ => {}
                }
            }
            _ => {}
        }
        i += len;
    }
    assert!(
        d.bulk_in != 0 && d.bulk_out != 0,
        "CDC data endpoints in {config:02x?}"
    );
    assert!(d.hid_in != 0, "HID interrupt IN endpoint in {config:02x?}");

    assert_eq!(string(emu, dev[15]), "Lianpu button panel");
    assert_eq!(string(emu, dev[14]), "Lianpu");
    let serial = string(emu, dev[16]);
    assert!(
        serial.len() == 19
            && serial.starts_with("LP-")
            && serial[3..].chars().all(|c| c.is_ascii_hexdigit()),
        "serial number {serial:?}: LP- and the flash's 64-bit unique id"
    );
    emu.control_out(0x00, SET_CONFIGURATION, 1, 0, &[]);
    let report = emu.control_in(0x81, GET_DESCRIPTOR, 0x2200, d.hid_interface, 255);
    assert_eq!(report, REPORT_DESCRIPTOR, "the HID report descriptor");
    d
}

/// The messages in the CDC bulk IN packets from `from` on.
fn messages(emu: &Emu, dev: &Device, from: usize) -> Vec<Message> {
    let mut dec = Decoder::default();
    let mut out = Vec::new();
    for (ep, bytes, _) in &emu.packets[from..] {
        if *ep != dev.bulk_in {
            continue;
        }
        for &b in bytes {
            if let Some(r) = dec.push(b) {
                out.push(r.unwrap_or_else(|e| panic!("a bad frame from the panel: {e:?}")));
            }
        }
    }
    out
}

fn send(emu: &mut Emu, dev: &Device, m: &Message) {
    let mut buf = [0u8; MAX_FRAME];
    let n = frame::encode(m, &mut buf);
    emu.out(dev.bulk_out, &buf[..n]);
}

fn dtr(emu: &mut Emu, dev: &Device, on: bool) {
    emu.control_out(
        0x21,
        CDC_SET_CONTROL_LINE_STATE,
        on as u16,
        dev.cdc_comm,
        &[],
    );
}

fn hid_reports(emu: &Emu, dev: &Device, from: usize) -> Vec<InputReport> {
    emu.packets[from..]
        .iter()
        .filter(|(ep, _, _)| *ep == dev.hid_in)
        .map(|(_, b, _)| InputReport::parse(b).unwrap())
        .collect()
}

/// Waits for a message that `want` picks, among those since `from`.
fn wait_for(
    emu: &mut Emu,
    dev: &Device,
    from: usize,
    limit: u32,
    what: &str,
    want: impl Fn(&Message) -> bool,
) -> Message {
    emu.run_until(limit, what, |e| messages(e, dev, from).iter().any(&want));
    messages(emu, dev, from).into_iter().find(want).unwrap()
}

/// Drives GPIO `pin` to `high` and returns the bitmap of the Buttons that
/// follows within 50 ms.
fn buttons_after_line(emu: &mut Emu, dev: &Device, pin: u8, high: bool) -> u16 {
    let mark = emu.packets.len();
    emu.gpio(pin, high);
    let what = format!(
        "Buttons after GPIO {pin} went {}",
        if high { "high" } else { "low" }
    );
    match wait_for(emu, dev, mark, 50, &what, |m| {
        matches!(m, Message::Buttons { .. })
    }) {
        Message::Buttons { bitmap, .. } => bitmap,
        _ => unreachable!(),
    }
}

fn is_hello(m: &Message) -> bool {
    matches!(m, Message::Hello { .. })
}

fn duty(emu: &mut Emu, pin: u8) -> f64 {
    let p = emu.pwm(pin);
    assert_eq!(
        p["pwm_function"], true,
        "GPIO {pin} is not on its PWM slice: {p}"
    );
    assert_eq!(p["enabled"], true, "GPIO {pin}'s PWM slice is off: {p}");
    p["duty"].as_f64().unwrap()
}

#[test]
fn the_firmware_boots_enumerates_and_speaks_the_protocol_in_rp2040js() {
    let mut emu = Emu::start("lianpu-panel-firmware.uf2");
    let dev = enumerate(&mut emu);
    eprintln!(
        "rp2040js: enumerated, {}-byte configuration, CDC {}/{} HID {}",
        dev.config.len(),
        dev.bulk_in,
        dev.bulk_out,
        dev.hid_in
    );
    assert_eq!(dev.config.len(), 107, "the configuration's length");

    // Nothing on the serial line before DTR; Hello when it rises.
    emu.run(600);
    assert!(messages(&emu, &dev, 0).is_empty(), "frames before DTR");
    let mark = emu.packets.len();
    dtr(&mut emu, &dev, true);
    let hello = wait_for(&mut emu, &dev, mark, 200, "Hello on DTR", is_hello);
    assert!(
        matches!(
            hello,
            Message::Hello {
                major: PROTOCOL_MAJOR,
                buttons: 7,
                ..
            }
        ),
        "{hello:?}"
    );

    // HostHello of our major: Hello. Another major: Refused, then silence.
    let mark = emu.packets.len();
    send(
        &mut emu,
        &dev,
        &Message::HostHello {
            major: PROTOCOL_MAJOR,
            minor: PROTOCOL_MINOR,
        },
    );
    wait_for(&mut emu, &dev, mark, 100, "Hello for HostHello", is_hello);
    let mark = emu.packets.len();
    send(
        &mut emu,
        &dev,
        &Message::HostHello {
            major: PROTOCOL_MAJOR + 1,
            minor: 0,
        },
    );
    let refused = wait_for(&mut emu, &dev, mark, 100, "Refused for major 2", |m| {
        matches!(m, Message::Refused { .. })
    });
    assert_eq!(
        refused,
        Message::Refused {
            panel_major: PROTOCOL_MAJOR,
            panel_minor: PROTOCOL_MINOR,
            host_major: PROTOCOL_MAJOR + 1,
            host_minor: 0
        }
    );
    let mark = emu.packets.len();
    emu.run(1200);
    assert!(
        messages(&emu, &dev, mark).is_empty(),
        "the refused panel kept sending: {:?}",
        messages(&emu, &dev, mark)
    );
    send(
        &mut emu,
        &dev,
        &Message::HostHello {
            major: PROTOCOL_MAJOR,
            minor: PROTOCOL_MINOR,
        },
    );
    wait_for(
        &mut emu,
        &dev,
        mark,
        100,
        "Hello ending the refusal",
        is_hello,
    );

    // A frame with a bad CRC, counted in the next Stats.
    let mut bad = [0u8; MAX_FRAME];
    let n = frame::encode(&Message::HostHello { major: 1, minor: 2 }, &mut bad);
    bad[2] ^= 0x40;
    emu.out(dev.bulk_out, &bad[..n]);

    // Button 0 (GPIO 2) closed to ground: Buttons and an HID report.
    let mark = emu.packets.len();
    assert_eq!(buttons_after_line(&mut emu, &dev, 2, false), 1, "the press");
    emu.run_until(20, "the HID report of the press", |e| {
        !hid_reports(e, &dev, mark).is_empty()
    });
    assert_eq!(hid_reports(&emu, &dev, mark)[0].buttons, 1);
    assert_eq!(
        buttons_after_line(&mut emu, &dev, 2, true),
        0,
        "the release"
    );

    // Leds: button 2's LED (GPIO 12, slice 6 A) full on, the others off.
    let mark = emu.packets.len();
    send(
        &mut emu,
        &dev,
        &Message::Leds {
            mask: 1 << 2,
            mode: LedMode::On,
            period_ms: 0,
            seq: 9,
        },
    );
    let ack = wait_for(&mut emu, &dev, mark, 50, "Ack for Leds", |m| {
        matches!(m, Message::Ack { .. })
    });
    assert_eq!(ack, Message::Ack { kind: LEDS, seq: 9 });
    emu.run(5);
    assert!(duty(&mut emu, 12) > 0.99, "GPIO 12 {}", emu.pwm(12));
    for pin in [10, 11, 13, 14, 15, 16] {
        assert!(duty(&mut emu, pin) < 0.01, "GPIO {pin} {}", emu.pwm(pin));
    }
    // A bad mode is answered by Error and changes nothing.
    let mark = emu.packets.len();
    // Mask 1, mode 7, period 0, sequence 10: a body the encoder cannot build.
    let body = [LEDS, 1, 0, 7, 0, 0, 10];
    emu.out(dev.bulk_out, &frame_of(&body));
    let error = wait_for(&mut emu, &dev, mark, 50, "Error for mode 7", |m| {
        matches!(m, Message::Error { .. })
    });
    assert_eq!(
        error,
        Message::Error {
            kind: LEDS,
            seq: 10,
            code: ERROR_LED_MODE
        }
    );
    emu.run(5);
    assert!(duty(&mut emu, 10) < 0.01, "a refused Leds lit GPIO 10");

    // The HID output report: button 0 on, button 2 off.
    let mut r = LedReport::default();
    r.set(0, LedMode::On);
    match dev.hid_out {
        Some(ep) => emu.out(ep, &r.encode()),
        None => emu.control_out(
            0x21,
            HID_SET_REPORT,
            0x0200 | r.encode()[0] as u16,
            dev.hid_interface,
            &r.encode()[1..],
        ),
    }
    emu.run(10);
    assert!(
        duty(&mut emu, 10) > 0.99,
        "HID report: GPIO 10 {}",
        emu.pwm(10)
    );
    assert!(
        duty(&mut emu, 12) < 0.01,
        "HID report: GPIO 12 {}",
        emu.pwm(12)
    );

    // Stats within 5 s of Heartbeats, with the bad CRC counted.
    let mark = emu.packets.len();
    let stats = wait_for(&mut emu, &dev, mark, 5200, "Stats", |m| {
        matches!(m, Message::Stats { .. })
    });
    assert!(
        matches!(
            stats,
            Message::Stats {
                crc: 1,
                too_long: 0,
                cobs: 0,
                ..
            }
        ),
        "{stats:?}"
    );
    // Stats rides with every tenth Heartbeat, and Heartbeats come every
    // 500 ms of the panel's own clock.
    let since = messages(&emu, &dev, mark);
    let at = since.iter().position(|m| *m == stats).unwrap();
    let beats: Vec<(u8, u32)> = since[..at]
        .iter()
        .filter_map(|m| match m {
            Message::Heartbeat { seq, uptime_ms } => Some((*seq, *uptime_ms)),
            _ => None,
        })
        .collect();
    assert!(
        matches!(since[..at].last(), Some(Message::Heartbeat { seq, .. }) if seq % 10 == 0),
        "Stats after {:?}",
        since[..at].last()
    );
    assert!(beats.len() >= 2, "{beats:?}");
    for w in beats.windows(2) {
        assert_eq!(
            w[1].0,
            w[0].0.wrapping_add(1),
            "Heartbeat sequence {beats:?}"
        );
        assert_eq!(w[1].1 - w[0].1, 500, "Heartbeat interval {beats:?}");
    }
    assert!(
        emu.watchdog_resets.is_empty(),
        "the watchdog fired on a running panel"
    );

    emu.report_cpu();
}

/// A frame around a body the protocol crate would not build (a bad mode).
fn frame_of(body: &[u8]) -> Vec<u8> {
    let crc = crc::Crc::<u16>::new(&crc::CRC_16_IBM_3740).checksum(body);
    let mut raw = body.to_vec();
    raw.extend_from_slice(&crc.to_le_bytes());
    let mut out = vec![0u8];
    out.extend(cobs::encode_vec(&raw));
    out.push(0);
    out
}

#[test]
fn a_stalled_main_loop_is_reset_by_the_watchdog_and_the_panel_comes_back() {
    let mut emu = Emu::start("lianpu-panel-firmware-stall-test.uf2");
    let dev = enumerate(&mut emu);
    dtr(&mut emu, &dev, true);
    wait_for(&mut emu, &dev, 0, 200, "Hello on DTR", is_hello);
    emu.run(100);
    assert!(emu.watchdog_resets.is_empty(), "reset before the stall");

    // The test build's main loop stops (feeding nothing) while GPIO 9 is low.
    let stalled_at = emu.gpio(9, false);
    emu.run_until(300, "a watchdog reset after the stall", |e| {
        !e.watchdog_resets.is_empty()
    });
    let fired = emu.watchdog_resets[0];
    eprintln!(
        "rp2040js: the watchdog reset the panel {} ms after its loop stalled",
        (fired - stalled_at) / 1000
    );
    // Its period is 100 ms from the last feed, which came up to 1 ms
    // before the line went low (the loop feeds and reads it once a ms).
    assert!(
        (98_900..=100_100).contains(&(fired - stalled_at)),
        "the watchdog took {} µs (its period is 100 ms)",
        fired - stalled_at
    );
    emu.gpio(9, true);
    let dev = enumerate(&mut emu);
    let mark = emu.packets.len();
    dtr(&mut emu, &dev, true);
    wait_for(&mut emu, &dev, mark, 200, "Hello after the reset", is_hello);
    let mark = emu.packets.len();
    let beat = wait_for(
        &mut emu,
        &dev,
        mark,
        600,
        "a Heartbeat after the reset",
        |m| matches!(m, Message::Heartbeat { .. }),
    );
    // The uptime starts again from the reset.
    match beat {
        Message::Heartbeat { uptime_ms, .. } => assert!(uptime_ms < 3000, "{beat:?}"),
        _ => unreachable!(),
    }
    emu.report_cpu();
}
