//! Messages on the CDC serial line, both directions. Each is a type byte
//! and a fixed little-endian body (PROTOCOL.md, "Messages").

use crate::{PROTOCOL_MAJOR, PROTOCOL_MINOR};

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LedMode {
    Off = 0,
    On = 1,
    Blink = 2,
    Breathe = 3,
}

impl LedMode {
    pub fn from_u8(v: u8) -> Option<LedMode> {
        [LedMode::Off, LedMode::On, LedMode::Blink, LedMode::Breathe]
            .get(v as usize)
            .copied()
    }
}

pub const CAP_HID: u8 = 1;
pub const CAP_LEDS: u8 = 2;
pub const CAP_BREATHE: u8 = 4;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Message {
    /// Panel to player, at start and on request: who it is.
    Hello {
        major: u8,
        minor: u8,
        firmware: [u8; 3],
        buttons: u8,
        capabilities: u8,
    },
    /// Player to panel, at start: the protocol the player speaks.
    HostHello { major: u8, minor: u8 },
    /// Panel to player: the debounced button bitmap changed.
    Buttons { bitmap: u16, seq: u8, panel_ms: u32 },
    /// Panel to player, every 500 ms: still here.
    Heartbeat { seq: u8, uptime_ms: u32 },
    /// Player to panel: set the LEDs of the buttons in `mask`.
    Leds {
        mask: u16,
        mode: LedMode,
        period_ms: u16,
    },
    /// Either way: the message of `kind` with sequence `seq` arrived.
    Ack { kind: u8, seq: u8 },
    /// Test harness to an emulated panel (no buttons wired): its raw
    /// button lines. Real panels ignore it.
    SimLines { raw: u16 },
}

pub const HELLO: u8 = 0x01;
pub const BUTTONS: u8 = 0x02;
pub const HEARTBEAT: u8 = 0x03;
pub const HOST_HELLO: u8 = 0x04;
pub const LEDS: u8 = 0x10;
pub const ACK: u8 = 0x20;
pub const SIM_LINES: u8 = 0x7E;

/// Longest encoded message: type byte and body.
pub const MAX_MESSAGE: usize = 8;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DecodeError {
    Empty,
    /// A type this version does not know (a newer peer's): ignore it.
    UnknownType(u8),
    Length {
        kind: u8,
        len: usize,
    },
    BadField {
        kind: u8,
    },
}

impl Message {
    pub fn hello(firmware: [u8; 3], buttons: u8, capabilities: u8) -> Message {
        Message::Hello {
            major: PROTOCOL_MAJOR,
            minor: PROTOCOL_MINOR,
            firmware,
            buttons,
            capabilities,
        }
    }

    pub fn kind(&self) -> u8 {
        match self {
            Message::Hello { .. } => HELLO,
            Message::HostHello { .. } => HOST_HELLO,
            Message::Buttons { .. } => BUTTONS,
            Message::Heartbeat { .. } => HEARTBEAT,
            Message::Leds { .. } => LEDS,
            Message::Ack { .. } => ACK,
            Message::SimLines { .. } => SIM_LINES,
        }
    }

    /// Writes the message into `out`; returns the length used.
    pub fn encode(&self, out: &mut [u8; MAX_MESSAGE]) -> usize {
        out[0] = self.kind();
        let body: &[u8] = match *self {
            Message::Hello {
                major,
                minor,
                firmware,
                buttons,
                capabilities,
            } => &[
                major,
                minor,
                firmware[0],
                firmware[1],
                firmware[2],
                buttons,
                capabilities,
            ],
            Message::HostHello { major, minor } => &[major, minor],
            Message::Buttons {
                bitmap,
                seq,
                panel_ms,
            } => {
                let [b0, b1] = bitmap.to_le_bytes();
                let [t0, t1, t2, t3] = panel_ms.to_le_bytes();
                &[b0, b1, seq, t0, t1, t2, t3]
            }
            Message::Heartbeat { seq, uptime_ms } => {
                let [t0, t1, t2, t3] = uptime_ms.to_le_bytes();
                &[seq, t0, t1, t2, t3]
            }
            Message::Leds {
                mask,
                mode,
                period_ms,
            } => {
                let [m0, m1] = mask.to_le_bytes();
                let [p0, p1] = period_ms.to_le_bytes();
                &[m0, m1, mode as u8, p0, p1]
            }
            Message::Ack { kind, seq } => &[kind, seq],
            Message::SimLines { raw } => &raw.to_le_bytes(),
        };
        out[1..1 + body.len()].copy_from_slice(body);
        1 + body.len()
    }

    pub fn decode(bytes: &[u8]) -> Result<Message, DecodeError> {
        let (&kind, body) = bytes.split_first().ok_or(DecodeError::Empty)?;
        let need = match kind {
            HELLO | BUTTONS => 7,
            HEARTBEAT | LEDS => 5,
            HOST_HELLO | ACK | SIM_LINES => 2,
            k => return Err(DecodeError::UnknownType(k)),
        };
        if body.len() != need {
            return Err(DecodeError::Length {
                kind,
                len: body.len(),
            });
        }
        let u16_at = |i: usize| u16::from_le_bytes([body[i], body[i + 1]]);
        let u32_at =
            |i: usize| u32::from_le_bytes([body[i], body[i + 1], body[i + 2], body[i + 3]]);
        Ok(match kind {
            HELLO => Message::Hello {
                major: body[0],
                minor: body[1],
                firmware: [body[2], body[3], body[4]],
                buttons: body[5],
                capabilities: body[6],
            },
            HOST_HELLO => Message::HostHello {
                major: body[0],
                minor: body[1],
            },
            BUTTONS => Message::Buttons {
                bitmap: u16_at(0),
                seq: body[2],
                panel_ms: u32_at(3),
            },
            HEARTBEAT => Message::Heartbeat {
                seq: body[0],
                uptime_ms: u32_at(1),
            },
            LEDS => Message::Leds {
                mask: u16_at(0),
                mode: LedMode::from_u8(body[2]).ok_or(DecodeError::BadField { kind })?,
                period_ms: u16_at(3),
            },
            SIM_LINES => Message::SimLines { raw: u16_at(0) },
            _ => Message::Ack {
                kind: body[0],
                seq: body[1],
            },
        })
    }
}

/// Whether a peer's hello can be worked with, and if not, why in words.
pub fn check_peer(major: u8, minor: u8) -> Result<(), VersionMismatch> {
    if major == PROTOCOL_MAJOR {
        Ok(())
    } else {
        Err(VersionMismatch {
            ours: (PROTOCOL_MAJOR, PROTOCOL_MINOR),
            theirs: (major, minor),
        })
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct VersionMismatch {
    pub ours: (u8, u8),
    pub theirs: (u8, u8),
}

impl core::fmt::Display for VersionMismatch {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let newer = if self.theirs.0 > self.ours.0 {
            "newer"
        } else {
            "older"
        };
        write!(
            f,
            "the panel speaks protocol {}.{}, this side speaks {}.{}: update the {} side",
            self.theirs.0,
            self.theirs.1,
            self.ours.0,
            self.ours.1,
            if newer == "newer" {
                "player"
            } else {
                "panel firmware"
            }
        )
    }
}
