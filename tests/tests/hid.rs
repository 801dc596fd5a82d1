//! HID up to the OS boundary: the reports the firmware's logic produces,
//! fed byte for byte through the player's HID report parser and session,
//! and the player's LED report read back by the panel logic. (A virtual
//! HID device needs /dev/uhid, which this machine's kernel lacks.)

use lianpu_kiosk::{Action, KioskConfig};
use lianpu_panel_protocol::debounce::DebounceConfig;
use lianpu_panel_protocol::gestures::GestureConfig;
use lianpu_panel_protocol::hid::LedReport;
use lianpu_panel_protocol::message::LedMode;
use lianpu_panel_protocol::panel::PanelCore;
use lianpu_player::control::Control;
use lianpu_player::panel::{led_report, PanelSession};

#[test]
fn firmware_reports_become_actions_and_led_reports_reach_the_panel() {
    let mut core = PanelCore::new([0, 1, 0], 7, DebounceConfig::default());
    let mut session = PanelSession::new(KioskConfig::default().buttons, GestureConfig::default());
    let mut actions = Vec::new();
    // Button 3 down at 10 ms (with bounce), up at 80 ms; button 4 held 2 s.
    let script = |t: u32| -> u16 {
        let mut raw = 0;
        if (10..80).contains(&t) && !(12..14).contains(&t) {
            raw |= 1 << 3;
        }
        if (200..2200).contains(&t) {
            raw |= 1 << 4;
        }
        raw
    };
    for t in 0..2500u32 {
        let (_, report) = core.scan(script(t), t);
        let mut events = match report {
            Some(r) => session.on_hid_report(&r.encode(), t),
            None => Vec::new(),
        };
        events.extend(session.tick(t));
        actions.extend(events.into_iter().filter_map(|e| match e {
            Control::Act(a) => Some(a),
            _ => None,
        }));
    }
    assert_eq!(
        actions,
        vec![
            Action::Character("sun-wukong".into()),
            Action::NextScheme,
            Action::Staff
        ]
    );
    assert_eq!(session.lost, 0, "no report was skipped");
    // A report with a gap in its sequence is counted as lost input.
    session.on_hid_report(&[1, 0, 0, 40], 3000);
    assert!(session.lost > 0);
    // Reports the parser does not know are ignored, not fatal.
    assert!(session.on_hid_report(&[9, 1, 2], 3001).is_empty());
    assert!(session.on_hid_report(&[], 3002).is_empty());

    let bytes = led_report(&[(0, LedMode::Breathe), (1, LedMode::On), (6, LedMode::Blink)]);
    core.receive_hid_leds(LedReport::parse(&bytes).unwrap());
    assert_eq!(core.led_mode(0), LedMode::Breathe);
    assert_eq!(core.led_mode(1), LedMode::On);
    assert_eq!(core.led_mode(2), LedMode::Off);
    assert_eq!(core.led_mode(6), LedMode::Blink);
}

#[test]
fn the_udev_rule_names_the_ids_the_firmware_and_player_use() {
    // One pair of ids in code (the protocol crate); the rule must match it,
    // or the kiosk finds no /dev/lianpu-panel.
    let rule = include_str!("../../deploy/udev/99-lianpu-panel.rules");
    let vid = format!(
        "ATTRS{{idVendor}}==\"{:04x}\"",
        lianpu_panel_protocol::USB_VID
    );
    let pid = format!(
        "ATTRS{{idProduct}}==\"{:04x}\"",
        lianpu_panel_protocol::USB_PID
    );
    let lines: Vec<&str> = rule
        .lines()
        .filter(|l| l.starts_with("SUBSYSTEM"))
        .collect();
    assert_eq!(lines.len(), 2, "a tty and a hidraw rule");
    for l in lines {
        assert!(
            l.contains(&vid) && l.contains(&pid),
            "{l} does not name {vid} {pid}"
        );
    }
}

/// A HID panel as the session sees it, with reports scripted and writes
/// recorded; when the script runs out the device is gone (unplugged).
struct ScriptedHid {
    reports: std::collections::VecDeque<Vec<u8>>,
    written: Vec<Vec<u8>>,
}

impl lianpu_player::panel::PanelLink for ScriptedHid {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<Option<usize>> {
        std::thread::sleep(std::time::Duration::from_millis(2));
        match self.reports.pop_front() {
            Some(r) => {
                buf[..r.len()].copy_from_slice(&r);
                Ok(Some(r.len()))
            }
            None => Err(std::io::Error::other("hidapi: device disconnected")),
        }
    }
    fn write(&mut self, bytes: &[u8]) -> std::io::Result<()> {
        self.written.push(bytes.to_vec());
        Ok(())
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

#[test]
fn a_hid_panel_pulled_and_plugged_back_gets_its_leds_again() {
    use lianpu_panel_protocol::hid::InputReport;
    use lianpu_player::panel::{session, Ended};
    let map = KioskConfig::default().buttons;
    let (events, actions) = std::sync::mpsc::channel();
    let (leds, leds_rx) = std::sync::mpsc::channel();
    let mut last_leds = Vec::new();
    let start = std::time::Instant::now();
    let now = || start.elapsed().as_millis() as u32;
    let report = |buttons: u16, seq: u8| InputReport { buttons, seq }.encode().to_vec();
    // The kiosk lights button 2 while the first session runs.
    leds.send(vec![(2, LedMode::Breathe)]).unwrap();
    let mut first = ScriptedHid {
        reports: [report(0b10, 1), report(0, 2)].into(),
        written: Vec::new(),
    };
    let why = session(&mut first, &map, &events, &leds_rx, &mut last_leds, &now);
    assert!(
        matches!(why, Ended::Unplugged(ref e) if e.contains("disconnected")),
        "{why:?}"
    );
    // Each session first says the panel is connected (for the metrics).
    assert_eq!(
        actions.try_recv().ok(),
        Some(Control::Panel {
            connected: true,
            garbled: 0
        })
    );
    assert_eq!(
        actions.try_recv().ok(),
        Some(Control::Act(Action::Character("bao-zheng".into())))
    );
    let lit = led_report(&[(2, LedMode::Breathe)]).to_vec();
    assert!(
        first.written.contains(&lit),
        "the LEDs never reached the first panel"
    );
    // Plugged back: the new device's first write is the LED state.
    let mut second = ScriptedHid {
        reports: [report(0b1, 1)].into(),
        written: Vec::new(),
    };
    session(&mut second, &map, &events, &leds_rx, &mut last_leds, &now);
    assert_eq!(
        second.written.first(),
        Some(&lit),
        "the LEDs were not set again after the replug"
    );
    let after: Vec<Control> = actions.try_iter().collect();
    assert_eq!(
        after,
        [
            Control::Panel {
                connected: true,
                garbled: 0
            },
            Control::Act(Action::Character("guan-yu".into()))
        ]
    );
}
