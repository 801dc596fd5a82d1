//! Framing on the serial line: message bytes, then their CRC-16
//! (CRC-16/CCITT-FALSE, little-endian), COBS-encoded, between two 0x00
//! delimiters. A reader resynchronises at every 0x00; the leading one ends
//! whatever garbage came before, so garbage never costs the next frame.

use crc::{Crc, CRC_16_IBM_3740};

use crate::message::{DecodeError, Message, MAX_MESSAGE};

const CRC: Crc<u16> = Crc::<u16>::new(&CRC_16_IBM_3740);

/// Longest frame on the wire: COBS of message and CRC, and two delimiters.
pub const MAX_FRAME: usize = cobs::max_encoding_length(MAX_MESSAGE + 2) + 2;

/// Most bytes between a frame's two delimiters (PROTOCOL.md): a receiver
/// counts anything longer as too long.
pub const MAX_BETWEEN: usize = MAX_FRAME - 2;

/// Encodes `msg` into `out`; returns how many bytes to send.
pub fn encode(msg: &Message, out: &mut [u8; MAX_FRAME]) -> usize {
    let mut raw = [0u8; MAX_MESSAGE + 2];
    let mut body = [0u8; MAX_MESSAGE];
    let n = msg.encode(&mut body);
    raw[..n].copy_from_slice(&body[..n]);
    raw[n..n + 2].copy_from_slice(&CRC.checksum(&body[..n]).to_le_bytes());
    out[0] = 0;
    let len = cobs::encode(&raw[..n + 2], &mut out[1..MAX_FRAME - 1]);
    out[len + 1] = 0;
    len + 2
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FrameError {
    /// More bytes than any frame holds before a delimiter.
    TooLong,
    /// Not valid COBS.
    Cobs,
    /// The checksum does not match: bytes were damaged.
    Crc,
    Message(DecodeError),
}

/// Counts of what a decoder has seen, for the player's log.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct LineStats {
    pub frames: u32,
    pub too_long: u32,
    pub cobs: u32,
    pub crc: u32,
    pub unknown: u32,
    pub malformed: u32,
}

/// A streaming decoder with a fixed buffer: bounded memory whatever
/// arrives.
#[derive(Clone, Debug)]
pub struct Decoder {
    buf: [u8; MAX_FRAME],
    len: usize,
    overflowed: bool,
    pub stats: LineStats,
}

impl Default for Decoder {
    fn default() -> Self {
        Decoder {
            buf: [0; MAX_FRAME],
            len: 0,
            overflowed: false,
            stats: LineStats::default(),
        }
    }
}

impl Decoder {
    /// Feeds one byte; at a delimiter, returns what the frame held.
    pub fn push(&mut self, byte: u8) -> Option<Result<Message, FrameError>> {
        if byte != 0 {
            if self.len < MAX_BETWEEN {
                self.buf[self.len] = byte;
                self.len += 1;
            } else {
                self.overflowed = true;
            }
            return None;
        }
        let (len, overflowed) = (self.len, self.overflowed);
        self.len = 0;
        self.overflowed = false;
        if len == 0 && !overflowed {
            // Back-to-back delimiters: a resync marker, not a frame.
            return None;
        }
        let result = if overflowed {
            self.stats.too_long += 1;
            Err(FrameError::TooLong)
        } else {
            self.frame(len)
        };
        if result.is_ok() {
            self.stats.frames += 1;
        }
        Some(result)
    }

    fn frame(&mut self, len: usize) -> Result<Message, FrameError> {
        let mut raw = [0u8; MAX_FRAME];
        let n = match cobs::decode(&self.buf[..len], &mut raw) {
            Ok(r) => r.frame_size(),
            Err(_) => {
                self.stats.cobs += 1;
                return Err(FrameError::Cobs);
            }
        };
        if n < 3 {
            self.stats.malformed += 1;
            return Err(FrameError::Message(DecodeError::Empty));
        }
        let (body, crc) = raw[..n].split_at(n - 2);
        if CRC.checksum(body).to_le_bytes() != [crc[0], crc[1]] {
            self.stats.crc += 1;
            return Err(FrameError::Crc);
        }
        Message::decode(body).map_err(|e| {
            match e {
                DecodeError::UnknownType(_) => self.stats.unknown += 1,
                _ => self.stats.malformed += 1,
            }
            FrameError::Message(e)
        })
    }
}
