//! The simulated panel and the player's panel thread over real
//! pseudo-terminals through `serialport`: presses become kiosk actions,
//! LEDs follow the kiosk, and the line survives garbage, torn and
//! duplicated frames, unplugging mid-frame, floods of presses and a panel
//! speaking a newer protocol. (HID is tested up to the OS boundary in
//! `hid.rs`: there is no /dev/uhid here to make a virtual HID device.)

use std::path::PathBuf;
use std::sync::mpsc::{self, Receiver, Sender};
use std::time::{Duration, Instant};

use lianpu_kiosk::{Action, KioskConfig};
use lianpu_panel_protocol::message::{LedMode, Message};
use lianpu_player::control::Control;
use lianpu_player::panel::{self, PanelSource};
use lianpu_tests::SimPanel;

/// The panel tests take their timing from the wall clock on two loaded
/// cores: they run one at a time, not beside each other.
fn one_at_a_time() -> std::sync::MutexGuard<'static, ()> {
    static ONE: std::sync::Mutex<()> = std::sync::Mutex::new(());
    ONE.lock().unwrap_or_else(|e| e.into_inner())
}

fn link(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("lianpu-panel-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

struct Player {
    events: Receiver<Control>,
    leds: Sender<Vec<(u8, LedMode)>>,
}

fn player(link: &std::path::Path) -> Player {
    let (tx, events) = mpsc::channel();
    let (leds, leds_rx) = mpsc::channel();
    panel::spawn(
        PanelSource {
            serial: Some(link.to_path_buf()),
            hid: false,
        },
        KioskConfig::default().buttons,
        tx,
        leds_rx,
    );
    Player { events, leds }
}

impl Player {
    /// Events until `until` holds for one (returned), or `timeout` passes.
    fn wait_for(
        &self,
        timeout: Duration,
        until: impl Fn(&Control) -> bool,
    ) -> (Vec<Control>, Option<Control>) {
        let end = Instant::now() + timeout;
        let mut seen = Vec::new();
        while let Some(left) = end.checked_duration_since(Instant::now()) {
            match self.events.recv_timeout(left) {
                Ok(c) if until(&c) => return (seen, Some(c)),
                Ok(c) => seen.push(c),
                Err(_) => break,
            }
        }
        (seen, None)
    }

    fn actions_for(&self, d: Duration) -> Vec<Action> {
        let end = Instant::now() + d;
        let mut out = Vec::new();
        while let Some(left) = end.checked_duration_since(Instant::now()) {
            if let Ok(Control::Act(a)) = self.events.recv_timeout(left) {
                out.push(a);
            }
        }
        out
    }
}

fn is_act(a: Action) -> impl Fn(&Control) -> bool {
    move |c| *c == Control::Act(a.clone())
}

fn click(panel: &mut SimPanel, b: u8) {
    panel.press(b);
    std::thread::sleep(Duration::from_millis(30));
    panel.release(b);
    std::thread::sleep(Duration::from_millis(30));
}

#[test]
fn a_press_becomes_an_action_and_leds_follow_the_kiosk() {
    let _one = one_at_a_time();
    let l = link("basic");
    let mut sim = SimPanel::start(&l).unwrap();
    let p = player(&l);
    std::thread::sleep(Duration::from_millis(300));
    let t0 = Instant::now();
    sim.press(1);
    let (_, got) = p.wait_for(
        Duration::from_secs(2),
        is_act(Action::Character("bao-zheng".into())),
    );
    assert!(got.is_some(), "button 1 did not select bao-zheng");
    eprintln!("press to action: {:?}", t0.elapsed());
    sim.release(1);
    // A long press on the scheme button opens the staff screen.
    sim.press(4);
    let (before, got) = p.wait_for(Duration::from_secs(3), is_act(Action::Staff));
    assert!(
        got.is_some(),
        "no staff action after a long press: {before:?}"
    );
    assert!(before.contains(&Control::Act(Action::NextScheme)));
    sim.release(4);
    p.leds
        .send(vec![
            (0, LedMode::Off),
            (1, LedMode::On),
            (2, LedMode::Breathe),
        ])
        .unwrap();
    let end = Instant::now() + Duration::from_secs(2);
    while sim.led(2) != Some(LedMode::Breathe) && Instant::now() < end {
        std::thread::sleep(Duration::from_millis(10));
    }
    assert_eq!(
        (sim.led(0), sim.led(1), sim.led(2)),
        (
            Some(LedMode::Off),
            Some(LedMode::On),
            Some(LedMode::Breathe)
        )
    );
    let seen = sim.seen.lock().unwrap();
    assert!(
        matches!(
            seen.messages.first(),
            Some(Message::HostHello { major: 1, .. })
        ),
        "{:?}",
        seen.messages.first()
    );
}

#[test]
fn a_megabyte_of_garbage_torn_and_duplicated_frames_leave_the_line_working() {
    let _one = one_at_a_time();
    let l = link("garbage");
    let mut sim = SimPanel::start(&l).unwrap();
    let p = player(&l);
    std::thread::sleep(Duration::from_millis(300));
    // 1 MiB from a fixed-seed generator (xorshift), zeros included.
    let mut x = 0x9E37_79B9_7F4A_7C15u64;
    let garbage: Vec<u8> = (0..1 << 20)
        .map(|_| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 24) as u8
        })
        .collect();
    sim.send_raw(garbage);
    let (_, warned) = p.wait_for(
        Duration::from_secs(20),
        |c| matches!(c, Control::Message(m) if m.contains("garbled")),
    );
    assert!(warned.is_some(), "no word about the garbage");
    std::thread::sleep(Duration::from_millis(500));
    click(&mut sim, 2);
    let (_, got) = p.wait_for(
        Duration::from_secs(5),
        is_act(Action::Character("cao-cao".into())),
    );
    assert!(got.is_some(), "a press after the garbage was lost");

    // A frame torn in two writes, then the same frame again.
    let mut buf = [0u8; lianpu_panel_protocol::frame::MAX_FRAME];
    let n = lianpu_panel_protocol::frame::encode(
        &Message::Buttons {
            bitmap: 1 << 3,
            seq: 200,
            panel_ms: 1,
        },
        &mut buf,
    );
    sim.send_raw(buf[..n / 2].to_vec());
    std::thread::sleep(Duration::from_millis(50));
    sim.send_raw(buf[n / 2..n].to_vec());
    sim.send_raw(buf[..n].to_vec());
    let acts = p.actions_for(Duration::from_millis(2000));
    assert_eq!(
        acts,
        vec![Action::Character("sun-wukong".into())],
        "a torn frame, then its duplicate"
    );
}

#[test]
fn unplugged_mid_frame_and_plugged_back_it_works_within_a_second() {
    let _one = one_at_a_time();
    let l = link("unplug");
    let mut sim = SimPanel::start(&l).unwrap();
    let p = player(&l);
    std::thread::sleep(Duration::from_millis(300));
    // The kiosk's LED state reaches the panel...
    p.leds
        .send(vec![(0, LedMode::On), (2, LedMode::Breathe)])
        .unwrap();
    let lit =
        |sim: &SimPanel| sim.led(0) == Some(LedMode::On) && sim.led(2) == Some(LedMode::Breathe);
    let end = Instant::now() + Duration::from_secs(3);
    while !lit(&sim) && Instant::now() < end {
        std::thread::sleep(Duration::from_millis(10));
    }
    assert!(lit(&sim), "the kiosk's LEDs never reached the panel");
    let mut buf = [0u8; lianpu_panel_protocol::frame::MAX_FRAME];
    let n = lianpu_panel_protocol::frame::encode(
        &Message::Buttons {
            bitmap: 1,
            seq: 77,
            panel_ms: 1,
        },
        &mut buf,
    );
    sim.send_raw(buf[..n / 2].to_vec());
    std::thread::sleep(Duration::from_millis(20));
    sim.unplug();
    let (_, gone) = p.wait_for(
        Duration::from_secs(3),
        |c| matches!(c, Control::Message(m) if m.contains("unplugged")),
    );
    assert!(gone.is_some(), "the unplug was not reported");
    std::thread::sleep(Duration::from_millis(300));
    let replugged = Instant::now();
    sim.replug();
    let (_, back) = p.wait_for(
        Duration::from_secs(3),
        |c| matches!(c, Control::Message(m) if m.contains("reconnected")),
    );
    assert!(back.is_some(), "no reconnection");
    // About a second is the design (README figures); the margin is for two
    // loaded cores running sibling tests.
    let took = replugged.elapsed();
    eprintln!("replug to reconnected: {took:?}");
    assert!(took < Duration::from_secs(3), "reconnected after {took:?}");
    // ...and is sent again to the panel plugged back, which came up dark.
    let end = Instant::now() + Duration::from_secs(3);
    while !lit(&sim) && Instant::now() < end {
        std::thread::sleep(Duration::from_millis(10));
    }
    assert!(
        lit(&sim),
        "the LEDs were not set again after the replug: {:?}",
        (sim.led(0), sim.led(2))
    );
    click(&mut sim, 0);
    let (_, got) = p.wait_for(
        Duration::from_secs(2),
        is_act(Action::Character("guan-yu".into())),
    );
    assert!(got.is_some(), "no press after the replug");
}

#[test]
fn a_hundred_presses_a_second_on_every_button_keep_the_state_consistent() {
    let _one = one_at_a_time();
    let l = link("flood");
    let mut sim = SimPanel::start(&l).unwrap();
    let p = player(&l);
    std::thread::sleep(Duration::from_millis(300));
    // Each button toggles every 5 ms (100 presses a second), staggered by a
    // millisecond so the discharge filter does not take it for a spark.
    let start = Instant::now();
    let mut raw = 0u16;
    let mut k = 0u64;
    while start.elapsed() < Duration::from_secs(1) {
        let b = (k % 7) as u16;
        raw ^= 1 << b;
        sim.set(raw);
        k += 1;
        std::thread::sleep(Duration::from_micros(700));
    }
    sim.set(0);
    let acts = p.actions_for(Duration::from_millis(1500));
    // What the panel said, press by press, is what the player did.
    let sent = sim.seen.lock().unwrap().bitmaps.clone();
    let map = KioskConfig::default().buttons;
    let mut expected = Vec::new();
    let mut prev = 0u16;
    for &b in &sent {
        for i in 0..16u8 {
            if b & !prev & (1 << i) != 0 {
                expected.extend(map.on_press(i).cloned());
            }
        }
        prev = b;
    }
    assert!(
        expected.len() >= 100,
        "only {} presses in the flood",
        expected.len()
    );
    assert_eq!(
        sent.last(),
        Some(&0),
        "a button is still down after the flood"
    );
    assert!(
        !acts.contains(&Action::Staff),
        "a stray staff action in the flood"
    );
    assert_eq!(
        acts.len(),
        expected.len(),
        "the player acted {} times on {} presses the panel sent",
        acts.len(),
        expected.len()
    );
    assert!(
        acts == expected,
        "the player's actions differ from the panel's presses"
    );
    // Afterwards the panel behaves as before.
    click(&mut sim, 5);
    let (_, got) = p.wait_for(Duration::from_secs(2), is_act(Action::NextClip));
    assert!(got.is_some(), "the panel stopped working after the flood");
}

#[test]
fn a_panel_speaking_a_newer_protocol_is_refused_politely() {
    let _one = one_at_a_time();
    let l = link("newer");
    let mut sim = SimPanel::start_speaking(&l, Some((2, 0))).unwrap();
    let p = player(&l);
    let (_, refused) = p.wait_for(
        Duration::from_secs(3),
        |c| matches!(c, Control::Message(m) if m.contains("protocol 2.0")),
    );
    let refused = refused.expect("no word about the version");
    assert!(
        matches!(&refused, Control::Message(m) if m.contains("update")),
        "{refused:?}"
    );
    let sent_before = sim.seen.lock().unwrap().bitmaps.len();
    click(&mut sim, 1);
    let acts = p.actions_for(Duration::from_millis(1500));
    // The press was on the wire (a positive control), and did nothing.
    let sent = sim.seen.lock().unwrap().bitmaps[sent_before..].to_vec();
    assert!(
        sent.contains(&0b10),
        "the panel never sent the press: {sent:?}"
    );
    assert!(acts.is_empty(), "a refused panel's buttons acted: {acts:?}");
}

#[test]
fn with_no_panel_it_says_keyboard_only_and_takes_one_plugged_in_later() {
    let _one = one_at_a_time();
    // No serial line at the path and no HID device on this machine (hidapi
    // enumerates for real: the OS boundary).
    let l = link("later");
    let _ = std::fs::remove_file(&l);
    let (tx, events) = mpsc::channel();
    let (leds, leds_rx) = mpsc::channel();
    panel::spawn(
        PanelSource {
            serial: Some(l.clone()),
            hid: true,
        },
        KioskConfig::default().buttons,
        tx,
        leds_rx,
    );
    let p = Player { events, leds };
    let (_, said) = p.wait_for(
        Duration::from_secs(3),
        |c| matches!(c, Control::Message(m) if m.contains("keyboard only")),
    );
    assert!(said.is_some(), "no word that there is no panel");
    // The kiosk sets its LEDs while no panel is there...
    p.leds.send(vec![(3, LedMode::Blink)]).unwrap();
    std::thread::sleep(Duration::from_millis(300));
    // ...then the panel is plugged in: it is found, lit, and read.
    let mut sim = SimPanel::start(&l).unwrap();
    let end = Instant::now() + Duration::from_secs(3);
    while sim.led(3) != Some(LedMode::Blink) && Instant::now() < end {
        std::thread::sleep(Duration::from_millis(10));
    }
    assert_eq!(
        sim.led(3),
        Some(LedMode::Blink),
        "the LEDs set before the panel came were not sent"
    );
    click(&mut sim, 2);
    let (_, got) = p.wait_for(
        Duration::from_secs(3),
        is_act(Action::Character("cao-cao".into())),
    );
    assert!(got.is_some(), "a panel plugged in after start is not read");
}

#[test]
fn sim_lines_from_a_host_go_through_the_debounce_and_interference_filter() {
    // PROTOCOL.md: an emulated panel takes SimLines as its raw lines. The
    // simulated panel ignored them, so a client could not exercise the
    // interference filter: its counter stayed 0.
    use lianpu_panel_protocol::frame::{self, Decoder, MAX_FRAME};
    use std::io::{Read, Write};
    let _one = one_at_a_time();
    let link = link("sim-lines");
    let _panel = SimPanel::start(&link).unwrap();
    let mut port = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .open(&link)
        .unwrap();
    let mut reader = port.try_clone().unwrap();
    let (tx, rx) = mpsc::channel::<Vec<u8>>();
    std::thread::spawn(move || {
        let mut b = [0u8; 256];
        while let Ok(n) = reader.read(&mut b) {
            if n == 0 || tx.send(b[..n].to_vec()).is_err() {
                break;
            }
        }
    });
    let mut send = |m: Message| {
        let mut f = [0u8; MAX_FRAME];
        let n = frame::encode(&m, &mut f);
        port.write_all(&f[..n]).unwrap();
    };
    send(Message::HostHello { major: 1, minor: 2 });
    // Six lines closing in one scan: a static discharge, dropped and
    // counted. Then two, which are a press.
    send(Message::SimLines { raw: 0b11_1111 });
    std::thread::sleep(Duration::from_millis(3));
    send(Message::SimLines { raw: 0 });
    std::thread::sleep(Duration::from_millis(50));
    send(Message::SimLines { raw: 0b11 });
    let (mut hello, mut two, mut glitches) = (false, false, 0u16);
    let mut decoder = Decoder::default();
    let deadline = Instant::now() + Duration::from_millis(5600);
    while Instant::now() < deadline && !(hello && two && glitches > 0) {
        let Ok(bytes) = rx.recv_timeout(Duration::from_millis(100)) else {
            continue;
        };
        for b in bytes {
            match decoder.push(b) {
                Some(Ok(Message::Hello { .. })) => hello = true,
                Some(Ok(Message::Buttons { bitmap, .. })) => {
                    assert!(
                        bitmap.count_ones() < 6,
                        "a discharge of six lines became a press: {bitmap:016b}"
                    );
                    two |= bitmap == 0b11;
                }
                Some(Ok(Message::Stats { glitches: g, .. })) => glitches = g,
                _ => {}
            }
        }
    }
    assert!(hello, "no Hello answered the HostHello");
    assert!(two, "two lines closed by SimLines were not a press");
    assert!(glitches > 0, "the discharge was not counted in Stats");
}
