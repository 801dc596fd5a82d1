//! The panel protocol and logic on the host: messages, frames under
//! garbage, HID reports, debounce, gestures and LEDs.

use lianpu_panel_protocol::debounce::{DebounceConfig, Debouncer};
use lianpu_panel_protocol::frame::{self, Decoder, FrameError, MAX_FRAME};
use lianpu_panel_protocol::gestures::{Gesture, GestureConfig, Gestures};
use lianpu_panel_protocol::hid::{HidError, InputReport, LedReport, REPORT_DESCRIPTOR};
use lianpu_panel_protocol::leds;
use lianpu_panel_protocol::message::{
    self, check_peer, DecodeError, LedMode, Message, MAX_MESSAGE,
};

fn all_messages() -> Vec<Message> {
    vec![
        Message::hello([1, 2, 3], 12, message::CAP_HID | message::CAP_LEDS),
        Message::HostHello { major: 1, minor: 0 },
        Message::Buttons {
            bitmap: 0xA5C3,
            seq: 250,
            panel_ms: 0xDEAD_BEEF,
        },
        Message::Heartbeat {
            seq: 7,
            uptime_ms: 123_456,
        },
        Message::Leds {
            mask: 0x0101,
            mode: LedMode::Breathe,
            period_ms: 2000,
        },
        Message::Ack {
            kind: message::LEDS,
            seq: 9,
        },
    ]
}

fn wire(msgs: &[Message]) -> Vec<u8> {
    let mut out = Vec::new();
    for m in msgs {
        let mut buf = [0u8; MAX_FRAME];
        let n = frame::encode(m, &mut buf);
        out.extend_from_slice(&buf[..n]);
    }
    out
}

fn decode_all(dec: &mut Decoder, bytes: &[u8]) -> Vec<Result<Message, FrameError>> {
    bytes.iter().filter_map(|&b| dec.push(b)).collect()
}

#[test]
fn messages_round_trip() {
    for m in all_messages() {
        let mut buf = [0u8; MAX_MESSAGE];
        let n = m.encode(&mut buf);
        assert_eq!(Message::decode(&buf[..n]), Ok(m));
        assert_eq!(
            Message::decode(&buf[..n - 1]),
            Err(DecodeError::Length {
                kind: m.kind(),
                len: n - 2
            })
        );
    }
    assert_eq!(
        Message::decode(&[0x7D, 1, 2]),
        Err(DecodeError::UnknownType(0x7D))
    );
    assert_eq!(
        Message::decode(&[message::LEDS, 1, 0, 9, 0, 0]),
        Err(DecodeError::BadField {
            kind: message::LEDS
        })
    );
}

#[test]
fn frames_round_trip_torn_at_every_byte() {
    let msgs = all_messages();
    let bytes = wire(&msgs);
    for cut in 0..bytes.len() {
        let mut dec = Decoder::default();
        let mut got = decode_all(&mut dec, &bytes[..cut]);
        got.extend(decode_all(&mut dec, &bytes[cut..]));
        assert_eq!(
            got,
            msgs.iter().map(|m| Ok(*m)).collect::<Vec<_>>(),
            "torn at {cut}"
        );
    }
}

#[test]
fn a_megabyte_of_garbage_then_good_frames() {
    let mut rng = 0x2545_f491_4f6c_dd1du64;
    let mut garbage = Vec::with_capacity(1 << 20);
    for _ in 0..(1 << 20) {
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        garbage.push(rng as u8);
    }
    let mut dec = Decoder::default();
    let junk = decode_all(&mut dec, &garbage);
    let accepted = junk.iter().filter(|r| r.is_ok()).count();
    assert!(
        accepted <= 1,
        "{accepted} random frames passed COBS, CRC and decoding"
    );
    let s = dec.stats;
    assert!(
        s.crc + s.cobs + s.too_long + s.malformed + s.unknown > 1000,
        "{s:?}"
    );
    // Valid frames right after the garbage (no delimiter in between) decode.
    let msgs = all_messages();
    let got = decode_all(&mut dec, &wire(&msgs));
    let good: Vec<Message> = got.into_iter().filter_map(Result::ok).collect();
    assert_eq!(good, msgs);
}

#[test]
fn a_flipped_bit_is_caught() {
    let m = Message::Buttons {
        bitmap: 3,
        seq: 1,
        panel_ms: 99,
    };
    let bytes = wire(&[m]);
    for i in 0..bytes.len() {
        for bit in 0..8 {
            let mut b = bytes.clone();
            b[i] ^= 1 << bit;
            let mut dec = Decoder::default();
            let got = decode_all(&mut dec, &b);
            assert!(
                !got.contains(&Ok(m)),
                "a flip at byte {i} bit {bit} still decoded as the original"
            );
            assert!(
                got.iter().all(|r| r.is_err()),
                "a flip at byte {i} bit {bit} decoded as {got:?}"
            );
        }
    }
}

#[test]
fn version_policy() {
    assert!(check_peer(1, 7).is_ok(), "a newer minor version is fine");
    let e = check_peer(2, 0).unwrap_err();
    assert_eq!(
        e.to_string(),
        "the panel speaks protocol 2.0, this side speaks 1.0: update the player side"
    );
    // A newer panel's extra message type, in a frame with a good CRC, is
    // counted as unknown (not as damage), and the next frame still decodes.
    let crc = crc::Crc::<u16>::new(&crc::CRC_16_IBM_3740);
    let body = [0x42u8, 0x01, 0x02, 0x03];
    let mut raw = body.to_vec();
    raw.extend(crc.checksum(&body).to_le_bytes());
    let mut cobs_bytes = [0u8; 32];
    let n = cobs::encode(&raw, &mut cobs_bytes);
    let mut wire = vec![0u8];
    wire.extend(&cobs_bytes[..n]);
    wire.push(0);
    let hello = Message::HostHello { major: 1, minor: 0 };
    let mut good = [0u8; MAX_FRAME];
    let g = frame::encode(&hello, &mut good);
    wire.extend(&good[..g]);
    let mut dec = Decoder::default();
    let r = decode_all(&mut dec, &wire);
    assert_eq!(
        r,
        vec![
            Err(FrameError::Message(DecodeError::UnknownType(0x42))),
            Ok(hello)
        ]
    );
    assert_eq!((dec.stats.unknown, dec.stats.crc), (1, 0));
}

#[test]
fn debounce_and_gestures_cross_the_millisecond_wrap() {
    // The panel's millisecond clock wraps after 49.7 days of uptime.
    let start = u32::MAX - 2;
    let at = |ms: u32| start.wrapping_add(ms);
    let mut d = Debouncer::new(DebounceConfig::default());
    assert_eq!(d.scan(0b1, at(0)), 0b1, "the first edge passes at once");
    // Bounce inside the 5 ms lockout, across the wrap: ignored.
    assert_eq!(d.scan(0b0, at(2)), 0b1);
    assert_eq!(d.scan(0b1, at(4)), 0b1);
    // After the lockout (now past zero) a release is taken.
    assert_eq!(d.scan(0b0, at(6)), 0b0);

    let mut g = Gestures::new(GestureConfig::default());
    let start = u32::MAX - 100;
    let at = |ms: u32| start.wrapping_add(ms);
    assert_eq!(g.update(0b1, at(0)).as_slice(), &[Gesture::Press(0)]);
    assert!(g.update(0b1, at(1000)).is_empty(), "not long yet");
    assert_eq!(g.update(0b1, at(1500)).as_slice(), &[Gesture::LongPress(0)]);
    assert_eq!(
        g.update(0b0, at(1600)).as_slice(),
        &[Gesture::Release {
            button: 0,
            held_ms: 1600
        }]
    );
}

#[test]
fn hid_reports() {
    assert_eq!(REPORT_DESCRIPTOR.len(), 47);
    assert_eq!(
        REPORT_DESCRIPTOR[REPORT_DESCRIPTOR.len() - 1],
        0xC0,
        "the collection is closed"
    );
    let r = InputReport {
        buttons: 0x8001,
        seq: 42,
    };
    assert_eq!(InputReport::parse(&r.encode()), Ok(r));
    assert_eq!(
        InputReport::parse(&[9, 0, 0, 0]),
        Err(HidError::UnknownReport(9))
    );
    assert_eq!(InputReport::parse(&[1, 0]), Err(HidError::Length(2)));
    let mut leds = LedReport::default();
    leds.set(0, LedMode::On);
    leds.set(15, LedMode::Breathe);
    leds.set(3, LedMode::Blink);
    let back = LedReport::parse(&leds.encode()).unwrap();
    assert_eq!(
        (back.get(0), back.get(3), back.get(15), back.get(1)),
        (LedMode::On, LedMode::Blink, LedMode::Breathe, LedMode::Off)
    );
}

/// A contact that bounces for `bounce` ms around each edge.
fn bouncy(edges: &[(u32, bool)], bounce: u32, t: u32) -> bool {
    let mut level = false;
    for &(at, to) in edges {
        if t >= at + bounce {
            level = to;
        } else if t >= at {
            level = if (t - at).is_multiple_of(2) { to } else { !to };
        }
    }
    level
}

#[test]
fn first_edge_passes_at_once_and_bounce_is_ignored() {
    let mut d = Debouncer::new(DebounceConfig::default());
    let edges = [(100, true), (400, false)];
    let mut transitions = Vec::new();
    let mut last = 0;
    for t in 0..600 {
        let raw = bouncy(&edges, 3, t) as u16;
        let s = d.scan(raw, t);
        if s != last {
            transitions.push((t, s));
            last = s;
        }
    }
    assert_eq!(transitions, vec![(100, 1), (400, 0)]);
}

#[test]
fn static_discharge_is_dropped_and_counted() {
    let mut d = Debouncer::new(DebounceConfig::default());
    assert_eq!(d.scan(0xFF00, 10), 0, "eight lines at once is interference");
    assert_eq!(d.glitches, 1);
    assert_eq!(d.scan(0x0001, 11), 1);
}

#[test]
fn a_hundred_presses_a_second_on_every_button() {
    // Each of 12 buttons pressed and released every 10 ms, starting 1 ms
    // apart so that no more than three change in the same scan.
    let mut d = Debouncer::new(DebounceConfig::default());
    let mut g = Gestures::new(GestureConfig::default());
    let (mut presses, mut releases) = (0i32, 0i32);
    for t in 0..10_000u32 {
        let mut raw = 0u16;
        for b in 0..12u32 {
            if t >= b && (t - b) % 10 < 5 {
                raw |= 1 << b;
            }
        }
        let s = d.scan(raw, t);
        for e in g.update(s, t) {
            match e {
                Gesture::Press(_) => presses += 1,
                Gesture::Release { .. } => releases += 1,
                _ => {}
            }
        }
        // With edges 5 ms apart and a 5 ms lock-out, nothing is lost.
        assert_eq!(s, raw, "at {t} ms");
    }
    assert!((11_900..=12_000).contains(&presses), "{presses} presses");
    assert!((presses - releases).abs() <= 12);
}

#[test]
fn long_press_and_combination() {
    let mut g = Gestures::new(GestureConfig::default());
    assert_eq!(g.update(0b001, 0).as_slice(), &[Gesture::Press(0)]);
    assert!(g.update(0b001, 1499).is_empty());
    assert_eq!(g.update(0b001, 1500).as_slice(), &[Gesture::LongPress(0)]);
    assert!(
        g.update(0b001, 3000).is_empty(),
        "a long press fires once per hold"
    );
    assert_eq!(
        g.update(0b000, 3100).as_slice(),
        &[Gesture::Release {
            button: 0,
            held_ms: 3100
        }]
    );
    // Two buttons within the window: a combination.
    g.update(0b010, 4000);
    assert_eq!(
        g.update(0b110, 4100).as_slice(),
        &[Gesture::Press(2), Gesture::Combo(0b110)]
    );
    g.update(0, 4200);
    // Too far apart: no combination.
    g.update(0b010, 5000);
    assert_eq!(g.update(0b110, 5400).as_slice(), &[Gesture::Press(2)]);
}

#[test]
fn led_patterns() {
    assert_eq!(leds::level(LedMode::On, 1000, 123), 255);
    assert_eq!(leds::level(LedMode::Off, 1000, 123), 0);
    assert_eq!(
        (
            leds::level(LedMode::Blink, 1000, 100),
            leds::level(LedMode::Blink, 1000, 600)
        ),
        (255, 0)
    );
    let breathe: Vec<u8> = (0..=4)
        .map(|k| leds::level(LedMode::Breathe, 2000, k * 500))
        .collect();
    assert_eq!(breathe, vec![0, 127, 255, 127, 0]);
}

mod panel_core {
    use lianpu_panel_protocol::debounce::DebounceConfig;
    use lianpu_panel_protocol::message::{LedMode, Message};
    use lianpu_panel_protocol::panel::PanelCore;

    #[test]
    fn a_press_is_reported_at_once_with_a_sequence_and_heartbeats_follow() {
        let mut p = PanelCore::new([1, 0, 0], 8, DebounceConfig::default());
        let (out, report) = p.scan(0, 0);
        assert!(report.is_none());
        assert!(matches!(out[..], [Message::Heartbeat { .. }]) || out.is_empty());
        let (out, report) = p.scan(0b100, 10);
        assert_eq!(
            out[0],
            Message::Buttons {
                bitmap: 0b100,
                seq: 1,
                panel_ms: 10
            }
        );
        assert_eq!(report.unwrap().buttons, 0b100);
        // Bounce inside the lock-out changes nothing.
        let (out, report) = p.scan(0, 12);
        assert!(out.is_empty() && report.is_none());
        let (out, _) = p.scan(0, 20);
        assert_eq!(
            out[0],
            Message::Buttons {
                bitmap: 0,
                seq: 2,
                panel_ms: 20
            }
        );
        // Lines beyond the panel's buttons are ignored.
        let (out, _) = p.scan(0x8000, 30);
        assert!(out.is_empty());
        let (out, _) = p.scan(0, 600);
        assert!(matches!(out[0], Message::Heartbeat { .. }));
    }

    #[test]
    fn hello_leds_and_a_refused_host() {
        let mut p = PanelCore::new([1, 2, 3], 7, DebounceConfig::default());
        let reply = p.receive(&Message::HostHello { major: 1, minor: 4 });
        assert!(matches!(
            reply,
            Some(Message::Hello {
                buttons: 7,
                firmware: [1, 2, 3],
                ..
            })
        ));
        p.receive(&Message::Leds {
            mask: 0b11,
            mode: LedMode::Breathe,
            period_ms: 2000,
        });
        assert_eq!(p.led_mode(1), LedMode::Breathe);
        assert_eq!(p.led_mode(2), LedMode::Off);
        let lv = p.led_levels(500);
        assert!(
            lv[0] > 100 && lv[0] < 155,
            "half way up a 2 s breath: {}",
            lv[0]
        );
        assert_eq!(lv[2], 0);
        p.receive(&Message::HostHello { major: 9, minor: 0 });
        assert!(p.host_refused);
        let (out, _) = p.scan(1, 1000);
        assert!(
            out.is_empty(),
            "a panel refused by its host stays quiet on serial"
        );
    }
}
