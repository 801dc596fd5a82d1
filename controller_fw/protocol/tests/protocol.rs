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
            seq: 0,
        },
        Message::Leds {
            mask: 0x0003,
            mode: LedMode::Blink,
            period_ms: 0,
            seq: 200,
        },
        Message::Ack {
            kind: message::LEDS,
            seq: 9,
        },
        Message::Stats {
            too_long: 1,
            cobs: 2,
            crc: 65535,
            malformed: 4,
            unknown: 5,
            glitches: 6,
        },
        Message::Refused {
            panel_major: 1,
            panel_minor: 1,
            host_major: 2,
            host_minor: 0,
        },
        Message::Error {
            kind: message::LEDS,
            seq: 3,
            code: message::ERROR_LED_MODE,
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
        // One byte short is the wrong length, except a Leds with a
        // sequence, whose first five bytes are 1.0's form.
        if !matches!(m, Message::Leds { seq, .. } if seq != 0) {
            assert_eq!(
                Message::decode(&buf[..n - 1]),
                Err(DecodeError::Length {
                    kind: m.kind(),
                    len: n - 2
                })
            );
        }
    }
    assert_eq!(
        Message::decode(&[0x7D, 1, 2]),
        Err(DecodeError::UnknownType(0x7D))
    );
    assert_eq!(
        Message::decode(&[message::LEDS, 1, 0, 9, 0, 0]),
        Err(DecodeError::BadLedMode { seq: 0, mode: 9 })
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
    // A megabyte of noise is mostly frames too long or not COBS (one in
    // 256 bytes is a delimiter), so its totals say little of the CRC. A
    // frame damaged on the line but still framed (a flipped bit, a line at
    // the wrong baud rate) passes COBS and the length check: the CRC must
    // refuse it, and be counted as having done so.
    let mut framed = Decoder::default();
    let mut noise = Vec::new();
    let tries = 20_000;
    for _ in 0..tries {
        let mut raw = Vec::new();
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        let len = 3 + (rng % (MAX_MESSAGE as u64 - 1)) as usize;
        for _ in 0..len {
            rng ^= rng << 13;
            rng ^= rng >> 7;
            rng ^= rng << 17;
            raw.push(rng as u8);
        }
        let mut out = [0u8; MAX_FRAME];
        let n = cobs::encode(&raw, &mut out);
        noise.extend_from_slice(&out[..n]);
        noise.push(0);
    }
    let got = decode_all(&mut framed, &noise);
    let passed = got.iter().filter(|r| r.is_ok()).count();
    let s = framed.stats;
    assert!(passed <= 1, "{passed} damaged frames decoded: {s:?}");
    assert!(
        s.crc as f64 >= 0.999 * tries as f64,
        "of {tries} damaged frames the CRC refused {}: {s:?}",
        s.crc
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
        "the panel speaks protocol 2.0, this side speaks 1.2: update the player side"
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
    assert_eq!(d.scan(0xFF00, 10), 0, "eight lines at once is held back");
    assert_eq!(
        d.scan(0x0001, 11),
        1,
        "it reverted; a real press still passes"
    );
    assert_eq!(d.glitches, 1);
}

#[test]
fn a_palm_lifted_off_six_held_buttons_is_taken_once_it_holds() {
    let mut d = Debouncer::new(DebounceConfig::default());
    // Six buttons pressed one after another, then held.
    for b in 0..6u32 {
        d.scan((1u16 << (b + 1)) - 1, b * 10);
    }
    assert_eq!(d.scan(0x3F, 100), 0x3F);
    // All six let go in one scan and stay up: held back 3 ms, then taken.
    assert_eq!(d.scan(0, 200), 0x3F);
    assert_eq!(d.scan(0, 201), 0x3F);
    assert_eq!(
        d.scan(0, 203),
        0,
        "six buttons stayed down after the hand left"
    );
    assert_eq!(d.glitches, 0, "a real release counted as interference");
    // And six pressed at once by a palm are taken the same way.
    assert_eq!(d.scan(0x3F, 300), 0);
    assert_eq!(d.scan(0x3F, 303), 0x3F);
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
            seq: 0,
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

    fn frame_of(bytes: &[u8]) -> Vec<u8> {
        // A frame around arbitrary message bytes, as another client would
        // write it from PROTOCOL.md.
        let crc = crc::Crc::<u16>::new(&crc::CRC_16_IBM_3740).checksum(bytes);
        let mut raw = bytes.to_vec();
        raw.extend_from_slice(&crc.to_le_bytes());
        let mut out = vec![0u8; raw.len() + 2];
        let n = cobs::encode(&raw, &mut out);
        let mut f = vec![0];
        f.extend_from_slice(&out[..n]);
        f.push(0);
        f
    }

    fn replies(p: &mut PanelCore, bytes: &[u8]) -> Vec<Message> {
        let mut out = Vec::new();
        p.receive_bytes(bytes, |m| out.push(*m));
        out
    }

    #[test]
    fn what_protocol_1_2_settles_holds() {
        use lianpu_panel_protocol::message::{ERROR_LED_MODE, LEDS};
        let mut p = PanelCore::new([1, 0, 0], 7, DebounceConfig::default());
        // A 6-byte Leds with sequence 0 is the 5-byte one: Acked with 0.
        let got = replies(&mut p, &frame_of(&[0x10, 1, 0, 1, 0, 0, 0]));
        assert_eq!(got, [Message::Ack { kind: LEDS, seq: 0 }]);
        // A bad mode and a bad mask: the mode's error wins.
        let got = replies(&mut p, &frame_of(&[0x10, 0, 0x80, 9, 0, 0, 5]));
        assert_eq!(
            got,
            [Message::Error {
                kind: LEDS,
                seq: 5,
                code: ERROR_LED_MODE
            }]
        );
        // Refused stays refused until a HostHello of its major, whatever
        // else arrives (a reopen sends nothing the panel could see).
        let _ = replies(&mut p, &frame_of(&[0x04, 2, 0]));
        assert!(p.host_refused);
        assert!(replies(&mut p, &frame_of(&[0x10, 1, 0, 1, 0, 0, 3])).is_empty());
        let (out, _) = p.scan(0b1, 10_000);
        assert!(out.is_empty(), "a refused host was sent {out:?}");
        assert!(matches!(
            replies(&mut p, &frame_of(&[0x04, 1, 2]))[..],
            [Message::Hello { .. }]
        ));
        assert!(!p.host_refused);
    }

    #[test]
    fn acks_echo_the_command_sequence() {
        use lianpu_panel_protocol::message::LEDS;
        let mut p = PanelCore::new([1, 0, 0], 7, DebounceConfig::default());
        // 1.1: the sequence byte is echoed.
        let got = replies(&mut p, &frame_of(&[LEDS, 0b1, 0, 3, 0xD0, 0x07, 42]));
        assert_eq!(
            got,
            [Message::Ack {
                kind: LEDS,
                seq: 42
            }]
        );
        assert_eq!(p.led_mode(0), LedMode::Breathe);
        // 1.0's five-byte form is still taken, and Acked with 0.
        let got = replies(&mut p, &frame_of(&[LEDS, 0b10, 0, 1, 0, 0]));
        assert_eq!(got, [Message::Ack { kind: LEDS, seq: 0 }]);
        assert_eq!(p.led_mode(1), LedMode::On);
        // HostHello is answered by Hello, never Acked.
        let got = replies(&mut p, &frame_of(&[0x04, 1, 0]));
        assert!(
            matches!(
                got[..],
                [Message::Hello {
                    major: 1,
                    minor: 2,
                    ..
                }]
            ),
            "{got:?}"
        );
    }

    #[test]
    fn values_outside_the_defined_sets_get_an_error_and_change_nothing() {
        use lianpu_panel_protocol::message::{ERROR_LED_MODE, ERROR_NO_SUCH_BUTTON, LEDS};
        let mut p = PanelCore::new([1, 0, 0], 7, DebounceConfig::default());
        for mode in [4u8, 255] {
            let got = replies(&mut p, &frame_of(&[LEDS, 0b1, 0, mode, 0, 0, 7]));
            assert_eq!(
                got,
                [Message::Error {
                    kind: LEDS,
                    seq: 7,
                    code: ERROR_LED_MODE
                }],
                "mode {mode}"
            );
        }
        assert_eq!(p.led_mode(0), LedMode::Off);
        // Button 7 on a 7-button panel (buttons 0 to 6).
        let got = replies(&mut p, &frame_of(&[LEDS, 0x81, 0, 1, 0, 0, 8]));
        assert_eq!(
            got,
            [Message::Error {
                kind: LEDS,
                seq: 8,
                code: ERROR_NO_SUCH_BUTTON
            }]
        );
        assert_eq!(p.led_mode(0), LedMode::Off, "a refused command set a LED");
        // Period 0 is the panel's default: 2 s for breathe, 1 s for blink.
        replies(&mut p, &frame_of(&[LEDS, 0b1, 0, 3, 0, 0, 9]));
        replies(&mut p, &frame_of(&[LEDS, 0b10, 0, 2, 0, 0, 10]));
        let at = |t| p.led_levels(t);
        assert_eq!(at(1000)[0], 255, "breathe peaks at half of 2 s");
        assert_eq!(at(400)[1], 255);
        assert_eq!(at(600)[1], 0, "blink is off in the second half of 1 s");
    }

    #[test]
    fn a_host_of_another_major_version_is_refused_on_the_wire() {
        use lianpu_panel_protocol::message::LEDS;
        let mut p = PanelCore::new([1, 0, 0], 7, DebounceConfig::default());
        let got = replies(&mut p, &frame_of(&[0x04, 2, 3]));
        assert_eq!(
            got,
            [Message::Refused {
                panel_major: 1,
                panel_minor: 2,
                host_major: 2,
                host_minor: 3
            }]
        );
        // Positive control first: a press is on the wire before the refusal.
        let mut q = PanelCore::new([1, 0, 0], 7, DebounceConfig::default());
        assert!(q
            .scan(1, 10)
            .0
            .iter()
            .any(|m| matches!(m, Message::Buttons { .. })));
        // Refused: no Buttons, Heartbeat or Stats, and Leds are not done.
        for t in (0..6000).step_by(10) {
            let (out, _) = p.scan(if t % 200 < 100 { 1 } else { 0 }, t);
            assert!(out.is_empty(), "at {t} ms a refused panel sent {out:?}");
        }
        assert!(replies(&mut p, &frame_of(&[LEDS, 0b1, 0, 1, 0, 0, 5])).is_empty());
        assert_eq!(p.led_mode(0), LedMode::Off);
        // A HostHello of its major lifts the refusal.
        let got = replies(&mut p, &frame_of(&[0x04, 1, 0]));
        assert!(matches!(got[..], [Message::Hello { .. }]), "{got:?}");
        assert!(!replies(&mut p, &frame_of(&[LEDS, 0b1, 0, 1, 0, 0, 6])).is_empty());
    }

    #[test]
    fn drop_counts_go_out_every_five_seconds() {
        let mut p = PanelCore::new([1, 0, 0], 7, DebounceConfig::default());
        // Garbage: bad COBS, a bad CRC, a 1-byte frame, an unknown type.
        let mut junk = vec![0, 5, 1, 0];
        let mut bad_crc = frame_of(&[0x04, 1, 0]);
        bad_crc[2] ^= 0x40;
        junk.extend(bad_crc);
        junk.extend([0, 2, 0x41, 0]);
        junk.extend(frame_of(&[0x33, 1, 2]));
        junk.extend([0x55; 40]);
        junk.push(0);
        replies(&mut p, &junk);
        let mut stats = Vec::new();
        for t in 0..=10_000 {
            let (out, _) = p.scan(0, t);
            stats.extend(
                out.into_iter()
                    .filter(|m| matches!(m, Message::Stats { .. })),
            );
        }
        assert_eq!(stats.len(), 2, "one Stats per 5 s: {stats:?}");
        match stats[0] {
            Message::Stats {
                too_long,
                cobs,
                crc,
                malformed,
                unknown,
                ..
            } => {
                assert_eq!(
                    (too_long, cobs, crc, malformed, unknown),
                    (1, 1, 1, 1, 1),
                    "{stats:?}"
                );
            }
            _ => unreachable!(),
        }
    }

    #[test]
    fn the_longest_frame_is_eighteen_bytes_with_its_delimiters() {
        use lianpu_panel_protocol::frame::{self, MAX_FRAME};
        assert_eq!(MAX_FRAME, 18);
        let mut buf = [0u8; MAX_FRAME];
        assert!(frame::encode(&super::the_longest_message(), &mut buf) <= MAX_FRAME);
    }

    #[test]
    fn an_emulated_panel_says_it_has_no_hid() {
        use lianpu_panel_protocol::message::{CAP_HID, CAP_LEDS};
        let p = PanelCore::with_capabilities([0, 1, 0], 7, DebounceConfig::default(), CAP_LEDS);
        match p.hello() {
            Message::Hello { capabilities, .. } => assert_eq!(capabilities & CAP_HID, 0),
            _ => unreachable!(),
        }
    }
}

mod serial_backpressure {
    use lianpu_panel_protocol::frame::Decoder;
    use lianpu_panel_protocol::link::SerialOut;
    use lianpu_panel_protocol::message::{Message, LEDS};

    fn hello() -> Message {
        Message::hello([1, 0, 0], 7, 0)
    }

    fn buttons(seq: u8) -> Message {
        Message::Buttons {
            bitmap: seq as u16,
            seq,
            panel_ms: seq as u32,
        }
    }

    fn decoded(bytes: &[u8]) -> Vec<Message> {
        let mut d = Decoder::default();
        let out: Vec<Message> = bytes
            .iter()
            .filter_map(|&b| d.push(b))
            .map(|r| r.unwrap())
            .collect();
        assert_eq!(d.stats.frames as usize, out.len());
        out
    }

    #[test]
    fn nothing_goes_while_the_port_is_closed_and_hello_leads_when_it_opens() {
        let mut q = SerialOut::default();
        let mut wire = Vec::new();
        for s in 1..=20 {
            q.send(&buttons(s));
            q.reply(&Message::Ack { kind: LEDS, seq: s });
        }
        q.flush(|b| {
            wire.extend_from_slice(b);
            b.len()
        });
        assert!(wire.is_empty(), "frames went out with the port closed");
        q.set_open(true, &hello());
        q.send(&buttons(21));
        q.flush(|b| {
            wire.extend_from_slice(b);
            b.len()
        });
        assert_eq!(
            decoded(&wire),
            [hello(), buttons(21)],
            "stale frames were kept for the host"
        );
    }

    #[test]
    fn partial_writes_resume_and_replies_go_first() {
        let mut q = SerialOut::default();
        q.set_open(true, &hello());
        for s in 1..=3 {
            q.send(&buttons(s));
        }
        let mut wire = Vec::new();
        // The line takes 3 bytes per pass; an Ack arrives mid-stream.
        for pass in 0..200 {
            if pass == 5 {
                q.reply(&Message::Ack { kind: LEDS, seq: 9 });
            }
            q.flush(|b| {
                let n = b.len().min(3);
                wire.extend_from_slice(&b[..n]);
                n
            });
        }
        let got = decoded(&wire);
        assert_eq!(got.len(), 5, "{got:?}");
        assert_eq!(got[0], hello());
        // The Ack overtakes every stream frame not yet started, and no
        // frame is cut by another.
        let ack = got
            .iter()
            .position(|m| matches!(m, Message::Ack { .. }))
            .unwrap();
        assert!(ack <= 2, "the Ack waited behind the stream: {got:?}");
        let seqs: Vec<u8> = got
            .iter()
            .filter_map(|m| match m {
                Message::Buttons { seq, .. } => Some(*seq),
                _ => None,
            })
            .collect();
        assert_eq!(seqs, [1, 2, 3]);
        assert_eq!(q.pending(), 0);
    }

    #[test]
    fn a_host_not_reading_loses_old_frames_not_the_newest() {
        let mut q = SerialOut::default();
        q.set_open(true, &hello());
        for s in 1..=100 {
            q.send(&buttons(s));
        }
        assert!(q.dropped >= 90);
        let mut wire = Vec::new();
        q.flush(|b| {
            wire.extend_from_slice(b);
            b.len()
        });
        let got = decoded(&wire);
        assert_eq!(got.last(), Some(&buttons(100)), "the newest state was lost");
    }
}

/// The HID report descriptor read item by item, as a host's HID parser
/// reads it (HID 1.11, 6.2.2): the report sizes it declares must be the
/// reports this crate encodes and parses.
#[test]
fn the_report_descriptor_declares_the_reports_we_send() {
    use lianpu_panel_protocol::hid::{INPUT_REPORT_LEN, LED_REPORT_LEN};
    let d = &REPORT_DESCRIPTOR;
    let (mut i, mut depth) = (0usize, 0i32);
    let (mut size, mut count, mut report_id) = (0u32, 0u32, 0u8);
    let mut usage_page = 0u32;
    let mut input_bits: std::collections::BTreeMap<u8, u32> = Default::default();
    let mut output_bits: std::collections::BTreeMap<u8, u32> = Default::default();
    let mut button_usages = 0u32;
    let (mut usage_min, mut usage_max) = (0u32, 0u32);
    let mut first_collection = None;
    while i < d.len() {
        let prefix = d[i];
        assert_ne!(prefix, 0xFE, "no long items");
        let len = [0, 1, 2, 4][(prefix & 3) as usize];
        assert!(i + 1 + len <= d.len(), "item at byte {i} runs past the end");
        let data = d[i + 1..i + 1 + len]
            .iter()
            .rev()
            .fold(0u32, |v, &b| v << 8 | b as u32);
        match prefix & 0xFC {
            0x04 => usage_page = data,
            0x74 => size = data,
            0x94 => count = data,
            0x84 => report_id = data as u8,
            0x18 => usage_min = data,
            0x28 => usage_max = data,
            0xA0 => {
                depth += 1;
                first_collection.get_or_insert(data);
            }
            0xC0 => depth -= 1,
            0x80 => {
                *input_bits.entry(report_id).or_default() += size * count;
                if usage_page == 0x09 {
                    button_usages = usage_max - usage_min + 1;
                }
            }
            0x90 => *output_bits.entry(report_id).or_default() += size * count,
            _ => {}
        }
        assert!(
            depth >= 0,
            "End Collection without a Collection at byte {i}"
        );
        i += 1 + len;
    }
    assert_eq!(depth, 0, "a collection is left open");
    assert_eq!(
        first_collection,
        Some(1),
        "the top collection is an Application"
    );
    assert_eq!(d[..4], [0x05, 0x01, 0x09, 0x05], "Generic Desktop, Gamepad");
    assert_eq!(button_usages, 16, "buttons 1 to 16");
    // Each report is its id byte plus the declared fields, whole bytes.
    assert_eq!(
        input_bits.get(&1).copied(),
        Some(8 * (INPUT_REPORT_LEN as u32 - 1))
    );
    assert_eq!(
        output_bits.get(&2).copied(),
        Some(8 * (LED_REPORT_LEN as u32 - 1))
    );
    assert_eq!(
        input_bits.len() + output_bits.len(),
        2,
        "exactly the two reports"
    );
}

/// Stats with every count saturated: the longest message there is.
fn the_longest_message() -> Message {
    Message::Stats {
        too_long: 0xFFFF,
        cobs: 0xFFFF,
        crc: 0xFFFF,
        malformed: 0xFFFF,
        unknown: 0xFFFF,
        glitches: 0xFFFF,
    }
}

#[test]
fn more_than_sixteen_bytes_between_delimiters_is_too_long() {
    // PROTOCOL.md's limit: 16 bytes between delimiters. The receiver's
    // buffer held 18, so 17 and 18 were counted as bad COBS or CRC.
    use lianpu_panel_protocol::frame::MAX_BETWEEN;
    assert_eq!(MAX_BETWEEN, 16);
    for n in [17usize, 18, 19, 40] {
        let mut d = Decoder::default();
        let mut result = None;
        for b in std::iter::once(0)
            .chain(std::iter::repeat_n(0x41, n))
            .chain([0])
        {
            if let Some(r) = d.push(b) {
                result = Some(r);
            }
        }
        assert_eq!(result, Some(Err(FrameError::TooLong)), "{n} bytes");
        assert_eq!(d.stats.too_long, 1, "{n} bytes");
        assert_eq!(d.stats.cobs + d.stats.crc + d.stats.malformed, 0);
    }
    // The longest real frame, 16 bytes between its delimiters, still passes.
    let stats = the_longest_message();
    let mut buf = [0u8; MAX_FRAME];
    let n = frame::encode(&stats, &mut buf);
    assert_eq!(n - 2, MAX_BETWEEN);
    let mut d = Decoder::default();
    let got: Vec<_> = buf[..n].iter().filter_map(|&b| d.push(b)).collect();
    assert_eq!(got, vec![Ok(stats)]);
}
