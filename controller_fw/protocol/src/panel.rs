//! The panel's whole behaviour at one scan, with no hardware: raw button
//! lines in, debounced states out as HID reports and serial messages, host
//! messages (hello, LEDs) answered, a heartbeat every 500 ms, LED levels
//! for the PWM. The RP2040 firmware calls it from its 1 kHz loop; the
//! simulated panel and the qemu build call the same code.

use heapless::Vec;

use crate::debounce::{DebounceConfig, Debouncer};
use crate::hid::{InputReport, LedReport};
use crate::message::{check_peer, LedMode, Message, CAP_BREATHE, CAP_HID, CAP_LEDS};

pub const HEARTBEAT_MS: u32 = 500;

/// What one scan produces: at most a button message and a heartbeat.
pub type Outgoing = Vec<Message, 2>;

#[derive(Clone, Debug)]
pub struct PanelCore {
    debouncer: Debouncer,
    firmware: [u8; 3],
    buttons: u8,
    seq: u8,
    last_sent: u16,
    last_heartbeat_ms: u32,
    heartbeat_seq: u8,
    leds: LedReport,
    led_period_ms: [u16; 16],
    /// The host said it speaks a protocol we cannot: stay quiet on serial.
    pub host_refused: bool,
}

impl PanelCore {
    pub fn new(firmware: [u8; 3], buttons: u8, debounce: DebounceConfig) -> PanelCore {
        PanelCore {
            debouncer: Debouncer::new(debounce),
            firmware,
            buttons,
            seq: 0,
            last_sent: 0,
            last_heartbeat_ms: 0,
            heartbeat_seq: 0,
            leds: LedReport::default(),
            led_period_ms: [1000; 16],
            host_refused: false,
        }
    }

    pub fn hello(&self) -> Message {
        Message::hello(
            self.firmware,
            self.buttons,
            CAP_HID | CAP_LEDS | CAP_BREATHE,
        )
    }

    /// One scan of the raw lines at `now_ms`: the messages to send (a
    /// button change, a heartbeat when due) and the HID report when the
    /// debounced state changed.
    pub fn scan(&mut self, raw: u16, now_ms: u32) -> (Outgoing, Option<InputReport>) {
        let mask = if self.buttons >= 16 {
            u16::MAX
        } else {
            (1u16 << self.buttons) - 1
        };
        let state = self.debouncer.scan(raw & mask, now_ms);
        let mut out = Outgoing::new();
        let mut report = None;
        if state != self.last_sent {
            self.last_sent = state;
            self.seq = self.seq.wrapping_add(1);
            let _ = out.push(Message::Buttons {
                bitmap: state,
                seq: self.seq,
                panel_ms: now_ms,
            });
            report = Some(InputReport {
                buttons: state,
                seq: self.seq,
            });
        }
        if now_ms.wrapping_sub(self.last_heartbeat_ms) >= HEARTBEAT_MS {
            self.last_heartbeat_ms = now_ms;
            self.heartbeat_seq = self.heartbeat_seq.wrapping_add(1);
            let _ = out.push(Message::Heartbeat {
                seq: self.heartbeat_seq,
                uptime_ms: now_ms,
            });
        }
        if self.host_refused {
            out.clear();
        }
        (out, report)
    }

    /// A message from the host; returns the reply, if any.
    pub fn receive(&mut self, msg: &Message) -> Option<Message> {
        match *msg {
            Message::HostHello { major, minor } => {
                self.host_refused = check_peer(major, minor).is_err();
                Some(self.hello())
            }
            Message::Leds {
                mask,
                mode,
                period_ms,
            } => {
                for b in 0..16 {
                    if mask & (1 << b) != 0 {
                        self.leds.set(b, mode);
                        self.led_period_ms[b] = period_ms;
                    }
                }
                Some(Message::Ack {
                    kind: msg.kind(),
                    seq: 0,
                })
            }
            _ => None,
        }
    }

    /// The LED state from a HID output report.
    pub fn receive_hid_leds(&mut self, report: LedReport) {
        self.leds = report;
    }

    pub fn led_mode(&self, button: usize) -> LedMode {
        self.leds.get(button)
    }

    /// Brightness (0 to 255) of each button's LED at `now_ms`.
    pub fn led_levels(&self, now_ms: u32) -> [u8; 16] {
        let mut out = [0u8; 16];
        for (b, level) in out.iter_mut().enumerate() {
            *level = crate::leds::level(self.leds.get(b), self.led_period_ms[b], now_ms);
        }
        out
    }

    pub fn glitches(&self) -> u32 {
        self.debouncer.glitches
    }
}
