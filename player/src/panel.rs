//! The control panel, player side. `PanelSession` is the pure part: bytes
//! from the serial line (or HID input reports) in, actions and staff
//! messages out, LED states out as frames or reports; it counts garbled
//! input and refuses a panel speaking another major protocol version. The
//! `spawn` shell finds the panel (a serial port path or udev symlink, or a
//! HID device by vendor and product id), reconnects within a second after
//! an unplug, and forwards everything to the kiosk loop.

use std::path::PathBuf;
use std::sync::mpsc::{Receiver, Sender};
use std::time::{Duration, Instant};

use lianpu_kiosk::ButtonMap;
use lianpu_panel_protocol::frame::{self, Decoder, LineStats, MAX_FRAME};
use lianpu_panel_protocol::gestures::{Gesture, GestureConfig, Gestures};
use lianpu_panel_protocol::hid::{InputReport, LedReport};
use lianpu_panel_protocol::message::{check_peer, LedMode, Message};
use lianpu_panel_protocol::{PROTOCOL_MAJOR, PROTOCOL_MINOR};

use crate::control::Control;

pub use lianpu_panel_protocol::{USB_PID, USB_VID};

pub struct PanelSession {
    decoder: Decoder,
    gestures: Gestures,
    map: ButtonMap,
    /// Hello from the panel: (major, minor, firmware, buttons).
    pub peer: Option<(u8, u8, [u8; 3], u8)>,
    refused: bool,
    bitmap: u16,
    last_seq: Option<u8>,
    /// Button messages or reports missed (gaps in their sequence numbers).
    pub lost: u64,
    last_reported_garble: u64,
    /// Garbled frames when the player was last told.
    last_garbled: u64,
    /// From the panel's last Stats: frames it dropped, scans it rejected.
    pub panel_drops: (u64, u16),
}

impl PanelSession {
    pub fn new(map: ButtonMap, gestures: GestureConfig) -> PanelSession {
        PanelSession {
            decoder: Decoder::default(),
            gestures: Gestures::new(gestures),
            map,
            peer: None,
            refused: false,
            bitmap: 0,
            last_seq: None,
            lost: 0,
            last_reported_garble: 0,
            last_garbled: 0,
            panel_drops: (0, 0),
        }
    }

    /// What the player says first on a serial line.
    pub fn host_hello() -> Vec<u8> {
        encode(&Message::HostHello {
            major: PROTOCOL_MAJOR,
            minor: PROTOCOL_MINOR,
        })
    }

    pub fn stats(&self) -> LineStats {
        self.decoder.stats
    }

    /// Garbled frames so far (bad COBS, CRC, length or field).
    pub fn garbled(&self) -> u64 {
        let s = self.decoder.stats;
        (s.cobs + s.crc + s.malformed + s.too_long) as u64
    }

    /// Bytes read from the serial line at `now_ms`.
    pub fn on_bytes(&mut self, bytes: &[u8], now_ms: u32) -> Vec<Control> {
        let mut out = Vec::new();
        for &b in bytes {
            // Garbled frames are counted by the decoder and skipped.
            if let Some(Ok(msg)) = self.decoder.push(b) {
                self.on_message(msg, now_ms, &mut out);
            }
        }
        let garbled = self.garbled();
        if garbled != self.last_garbled {
            self.last_garbled = garbled;
            out.push(Control::Panel {
                connected: true,
                garbled,
            });
        }
        // Say so once per burst, not once per byte.
        if garbled >= self.last_reported_garble + 100
            || (garbled > 0 && self.last_reported_garble == 0)
        {
            tracing::warn!("panel line: {:?}", self.decoder.stats);
            out.push(Control::Message(format!(
                "panel: {garbled} garbled frames so far (a loose cable or interference?)"
            )));
            self.last_reported_garble = garbled;
        }
        out
    }

    fn on_message(&mut self, msg: Message, now_ms: u32, out: &mut Vec<Control>) {
        match msg {
            Message::Hello {
                major,
                minor,
                firmware,
                buttons,
                ..
            } => {
                self.peer = Some((major, minor, firmware, buttons));
                match check_peer(major, minor) {
                    Ok(()) => {
                        self.refused = false;
                        tracing::info!(
                            "panel: protocol {major}.{minor}, firmware {}.{}.{}, {buttons} buttons",
                            firmware[0],
                            firmware[1],
                            firmware[2]
                        );
                    }
                    Err(_) => {
                        self.refused = true;
                        out.push(Control::Message(format!(
                            "panel speaks protocol {major}.{minor}; this player speaks {PROTOCOL_MAJOR}.{PROTOCOL_MINOR}: update one of them (its buttons are ignored)"
                        )));
                    }
                }
            }
            Message::Buttons { bitmap, seq, .. } if !self.refused => {
                self.buttons(bitmap, seq, now_ms, out)
            }
            Message::Refused {
                panel_major,
                panel_minor,
                host_major,
                host_minor,
            } => {
                self.refused = true;
                out.push(Control::Message(format!(
                    "the panel (protocol {panel_major}.{panel_minor}) refused this player (protocol {host_major}.{host_minor}): update the {} (its buttons are ignored)",
                    if panel_major < host_major { "panel firmware" } else { "player" }
                )));
            }
            Message::Error { kind, seq, code } => {
                tracing::warn!("panel: refused command type {kind:#04x} (seq {seq}): error {code}");
                out.push(Control::Message(format!(
                    "panel: a command was refused (type {kind:#04x}, error {code}): this player and the panel disagree; see the log"
                )));
            }
            Message::Stats {
                too_long,
                cobs,
                crc,
                malformed,
                unknown,
                glitches,
            } => {
                let garbled = too_long as u64 + cobs as u64 + crc as u64 + malformed as u64;
                if (garbled, glitches) != self.panel_drops {
                    tracing::info!(
                        "panel receiver: {too_long} too long, {cobs} bad COBS, {crc} bad CRC, {malformed} malformed, {unknown} unknown; {glitches} scans rejected as interference"
                    );
                    self.panel_drops = (garbled, glitches);
                }
            }
            _ => {}
        }
    }

    fn buttons(&mut self, bitmap: u16, seq: u8, now_ms: u32, out: &mut Vec<Control>) {
        if let Some(last) = self.last_seq {
            let gap = seq.wrapping_sub(last);
            if gap == 0 {
                return; // a duplicated frame
            }
            self.lost += gap as u64 - 1;
        }
        self.last_seq = Some(seq);
        self.bitmap = bitmap;
        self.gestures_at(now_ms, out);
    }

    /// An input report read by hidapi (report id first).
    pub fn on_hid_report(&mut self, bytes: &[u8], now_ms: u32) -> Vec<Control> {
        let mut out = Vec::new();
        match InputReport::parse(bytes) {
            Ok(r) => self.buttons(r.buttons, r.seq, now_ms, &mut out),
            Err(e) => tracing::debug!("panel HID: ignored report {e:?}"),
        }
        out
    }

    /// Time passes with the buttons as they are (long presses fire here).
    pub fn tick(&mut self, now_ms: u32) -> Vec<Control> {
        let mut out = Vec::new();
        self.gestures_at(now_ms, &mut out);
        out
    }

    fn gestures_at(&mut self, now_ms: u32, out: &mut Vec<Control>) {
        for g in self.gestures.update(self.bitmap, now_ms) {
            match g {
                Gesture::Press(b) => {
                    if let Some(a) = self.map.on_press(b) {
                        out.push(Control::Act(a.clone()));
                    }
                }
                Gesture::LongPress(b) => {
                    if let Some(a) = self.map.on_long_press(b) {
                        out.push(Control::Act(a.clone()));
                    }
                }
                Gesture::Release { .. } | Gesture::Combo(_) => {}
            }
        }
    }
}

fn encode(msg: &Message) -> Vec<u8> {
    let mut buf = [0u8; MAX_FRAME];
    let n = frame::encode(msg, &mut buf);
    buf[..n].to_vec()
}

/// Serial frames that set every listed button's LED (one per mode used).
pub fn led_frames(leds: &[(u8, LedMode)]) -> Vec<u8> {
    let mut out = Vec::new();
    for mode in [LedMode::Off, LedMode::On, LedMode::Blink, LedMode::Breathe] {
        let mask = leds
            .iter()
            .filter(|(_, m)| *m == mode)
            .fold(0u16, |m, (b, _)| m | 1 << (*b as u16 & 15));
        if mask != 0 {
            out.extend(encode(&Message::Leds {
                mask,
                mode,
                period_ms: 2000,
                // No sequence: the 1.0 form, which every panel takes.
                seq: 0,
            }));
        }
    }
    out
}

/// The HID output report for the same LED states.
pub fn led_report(leds: &[(u8, LedMode)]) -> [u8; 5] {
    let mut r = LedReport::default();
    for &(b, m) in leds {
        r.set(b as usize & 15, m);
    }
    r.encode()
}

/// Where to look for the panel.
#[derive(Clone, Debug)]
pub struct PanelSource {
    /// A serial port path or udev symlink (deploy/udev names it /dev/lianpu-panel).
    pub serial: Option<PathBuf>,
    /// Look for the HID interface by vendor and product id too.
    pub hid: bool,
}

/// Runs the panel on a thread for as long as the player runs: finds it,
/// reads it, reconnects after an unplug, forwards its events.
pub fn spawn(
    source: PanelSource,
    map: ButtonMap,
    events: Sender<Control>,
    leds: Receiver<Vec<(u8, LedMode)>>,
) -> std::thread::JoinHandle<()> {
    std::thread::Builder::new()
        .name("panel".into())
        .spawn(move || run(source, map, events, leds))
        .expect("spawning the panel thread")
}

fn run(
    source: PanelSource,
    map: ButtonMap,
    events: Sender<Control>,
    leds: Receiver<Vec<(u8, LedMode)>>,
) {
    let start = Instant::now();
    let now_ms = || start.elapsed().as_millis() as u32;
    let mut last_leds: Vec<(u8, LedMode)> = Vec::new();
    let mut was_connected = false;
    let mut said_missing = false;
    let send = |c: Control| events.send(c).is_ok();
    loop {
        if let Some(path) = &source.serial {
            if let Ok(port) = serialport::new(path.to_string_lossy(), 115_200)
                .timeout(Duration::from_millis(5))
                .open()
            {
                tracing::info!("panel: serial {}", path.display());
                if was_connected && !send(Control::Message("panel reconnected".into())) {
                    return;
                }
                was_connected = true;
                said_missing = false;
                let why = session(
                    &mut SerialLink(port),
                    &map,
                    &events,
                    &leds,
                    &mut last_leds,
                    &now_ms,
                );
                if !report_end(&events, why) {
                    return;
                }
                continue;
            }
        }
        if source.hid {
            if let Some(mut link) = open_hid() {
                let why = session(&mut link, &map, &events, &leds, &mut last_leds, &now_ms);
                was_connected = true;
                if !report_end(&events, why) {
                    return;
                }
                continue;
            }
        }
        if !said_missing {
            said_missing = true;
            let msg = if was_connected {
                "panel still unplugged"
            } else {
                "no panel found; keyboard only"
            };
            if !send(Control::Message(msg.into())) {
                return;
            }
        }
        // Keep the LED state current for when it comes back.
        while let Ok(l) = leds.try_recv() {
            last_leds = l;
        }
        // Four looks a second: back within a second of being plugged in.
        std::thread::sleep(Duration::from_millis(250));
    }
}

#[derive(Debug, PartialEq)]
pub enum Ended {
    PlayerGone,
    Unplugged(String),
}

/// Tells staff the panel went away; false when the player has gone.
fn report_end(events: &Sender<Control>, why: Ended) -> bool {
    match why {
        Ended::PlayerGone => false,
        Ended::Unplugged(e) => {
            events
                .send(Control::Panel {
                    connected: false,
                    garbled: 0,
                })
                .is_ok()
                && events
                    .send(Control::Message(format!(
                        "panel unplugged ({e}); waiting for it"
                    )))
                    .is_ok()
        }
    }
}

fn forward(events: &Sender<Control>, evs: Vec<Control>) -> bool {
    for e in evs {
        if events.send(e).is_err() {
            return false;
        }
    }
    true
}

/// A connected panel, over serial or HID: what a session needs of it. The
/// session loop (greeting, input, gestures, LEDs, the end) is written once
/// for both, and tested with a link of the tests' own.
pub trait PanelLink {
    /// What arrived within a few milliseconds: `Ok(None)` when nothing did,
    /// an error when the panel has gone.
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<Option<usize>>;
    fn write(&mut self, bytes: &[u8]) -> std::io::Result<()>;
    /// What was read, through the session: serial bytes or one HID report.
    fn input(&self, session: &mut PanelSession, bytes: &[u8], now_ms: u32) -> Vec<Control>;
    /// The first bytes of a session: the hello (serial) and the LED state.
    fn greeting(&self, leds: &[(u8, LedMode)]) -> Vec<u8>;
    /// The bytes that set these LEDs.
    fn leds(&self, leds: &[(u8, LedMode)]) -> Vec<u8>;
}

struct SerialLink(Box<dyn serialport::SerialPort>);

impl PanelLink for SerialLink {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<Option<usize>> {
        match self.0.read(buf) {
            Ok(0) => Err(std::io::Error::new(
                std::io::ErrorKind::UnexpectedEof,
                "end of file",
            )),
            Ok(n) => Ok(Some(n)),
            Err(e) if e.kind() == std::io::ErrorKind::TimedOut => Ok(None),
            Err(e) => Err(e),
        }
    }
    fn write(&mut self, bytes: &[u8]) -> std::io::Result<()> {
        self.0.write_all(bytes)
    }
    fn input(&self, session: &mut PanelSession, bytes: &[u8], now_ms: u32) -> Vec<Control> {
        session.on_bytes(bytes, now_ms)
    }
    fn greeting(&self, leds: &[(u8, LedMode)]) -> Vec<u8> {
        let mut hello = PanelSession::host_hello();
        hello.extend(led_frames(leds));
        hello
    }
    fn leds(&self, leds: &[(u8, LedMode)]) -> Vec<u8> {
        led_frames(leds)
    }
}

struct HidLink(hidapi::HidDevice);

impl PanelLink for HidLink {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<Option<usize>> {
        match self.0.read_timeout(buf, 5) {
            Ok(0) => Ok(None),
            Ok(n) => Ok(Some(n)),
            Err(e) => Err(std::io::Error::other(e.to_string())),
        }
    }
    fn write(&mut self, bytes: &[u8]) -> std::io::Result<()> {
        self.0
            .write(bytes)
            .map(|_| ())
            .map_err(|e| std::io::Error::other(e.to_string()))
    }
    fn input(&self, session: &mut PanelSession, bytes: &[u8], now_ms: u32) -> Vec<Control> {
        session.on_hid_report(bytes, now_ms)
    }
    fn greeting(&self, leds: &[(u8, LedMode)]) -> Vec<u8> {
        led_report(leds).to_vec()
    }
    fn leds(&self, leds: &[(u8, LedMode)]) -> Vec<u8> {
        led_report(leds).to_vec()
    }
}

/// One session with a connected panel, until it goes or the player does.
pub fn session(
    link: &mut dyn PanelLink,
    map: &ButtonMap,
    events: &Sender<Control>,
    leds: &Receiver<Vec<(u8, LedMode)>>,
    last_leds: &mut Vec<(u8, LedMode)>,
    now_ms: &dyn Fn() -> u32,
) -> Ended {
    let mut session = PanelSession::new(map.clone(), GestureConfig::default());
    if let Err(e) = link.write(&link.greeting(last_leds)) {
        return Ended::Unplugged(e.to_string());
    }
    let connected = Control::Panel {
        connected: true,
        garbled: 0,
    };
    if events.send(connected).is_err() {
        return Ended::PlayerGone;
    }
    let mut buf = [0u8; 4096];
    loop {
        match link.read(&mut buf) {
            Ok(None) => {}
            Ok(Some(n)) => {
                if !forward(events, link.input(&mut session, &buf[..n], now_ms())) {
                    return Ended::PlayerGone;
                }
            }
            Err(e) => return Ended::Unplugged(e.to_string()),
        }
        if !forward(events, session.tick(now_ms())) {
            return Ended::PlayerGone;
        }
        let mut newest = None;
        loop {
            match leds.try_recv() {
                Ok(l) => newest = Some(l),
                Err(std::sync::mpsc::TryRecvError::Empty) => break,
                Err(std::sync::mpsc::TryRecvError::Disconnected) => return Ended::PlayerGone,
            }
        }
        if let Some(l) = newest {
            *last_leds = l;
            if let Err(e) = link.write(&link.leds(last_leds)) {
                return Ended::Unplugged(e.to_string());
            }
        }
    }
}

/// The panel's HID interface, when it is present.
fn open_hid() -> Option<HidLink> {
    let api = hidapi::HidApi::new().ok()?;
    let device = api.open(USB_VID, USB_PID).ok()?;
    tracing::info!("panel: HID {USB_VID:04x}:{USB_PID:04x}");
    Some(HidLink(device))
}
