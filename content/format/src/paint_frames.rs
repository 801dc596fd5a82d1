//! Paint frames: where each tree node lies in the face's painting (its UV
//! and how UV changes across its footprint), so that a splat is coloured
//! per pixel from the scheme's paint texture instead of by one colour.
//! One file per tree; every scheme with a texture shares it.

use crate::bytes::{Bytes, Put};
use crate::FormatError;

pub const MAGIC: [u8; 4] = *b"LPUV";
pub const VERSION: u16 = 1;
pub const HEADER_LEN: usize = 32;
pub const RECORD_LEN: usize = 16;

/// A node's place in the painting: UV (0 to 1, v down the picture) at the
/// node's centre, and the gradients of u and v in UV per model unit (in
/// the surface's tangent plane at the neutral pose). `None`: the node is
/// not on the painted face (eyes, teeth, a node across a UV seam) and is
/// drawn in its colour column's colour.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PaintFrame {
    pub uv: [f32; 2],
    pub du: [f32; 3],
    pub dv: [f32; 3],
}

/// The record of a node without a frame: u and v 0xFFFF, gradients zero.
const UNPAINTED: [u8; RECORD_LEN] = [0xff, 0xff, 0xff, 0xff, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0];

fn unorm16(v: f32) -> u16 {
    (v.clamp(0.0, 1.0) * 65535.0).round() as u16
}

pub fn encode(tree_id: u64, frames: &[Option<PaintFrame>]) -> Vec<u8> {
    let mut out = Vec::with_capacity(HEADER_LEN + frames.len() * RECORD_LEN);
    out.extend_from_slice(&MAGIC);
    out.put_u16(VERSION);
    out.put_u16(HEADER_LEN as u16);
    out.put_u32(frames.len() as u32);
    out.put_u32(0);
    out.put_u64(tree_id);
    out.resize(HEADER_LEN, 0);
    for f in frames {
        match f {
            None => out.extend_from_slice(&UNPAINTED),
            Some(f) => {
                // 0xFFFF in both is the mark of no frame: a painted node
                // at the very corner moves by one step.
                let (mut u, v) = (unorm16(f.uv[0]), unorm16(f.uv[1]));
                if (u, v) == (0xffff, 0xffff) {
                    u = 0xfffe;
                }
                out.put_u16(u);
                out.put_u16(v);
                for g in f.du.iter().chain(&f.dv) {
                    let h = half::f16::from_f32(*g);
                    let h = if h.is_finite() { h } else { half::f16::ZERO };
                    out.extend_from_slice(&h.to_le_bytes());
                }
            }
        }
    }
    out
}

pub struct PaintFrames<'a> {
    pub tree_id: u64,
    records: &'a [u8],
}

impl<'a> PaintFrames<'a> {
    /// Parses a file and checks that it belongs to the tree `tree_id` with
    /// `node_count` nodes, and that every gradient is a finite number.
    pub fn parse(data: &'a [u8], tree_id: u64, node_count: usize) -> Result<Self, FormatError> {
        let mut b = Bytes::new(data);
        b.file_header(MAGIC, VERSION, HEADER_LEN, "paint frames")?;
        let count = b.u32("paint frame count")? as usize;
        b.reserved(4, "paint frames reserved")?;
        let id = b.u64("paint frames tree id")?;
        b.reserved(HEADER_LEN - 24, "paint frames reserved")?;
        if id != tree_id {
            return Err(FormatError::invalid(
                "paint frames tree id",
                16,
                format!("frames are for tree {id:016x}, not {tree_id:016x}"),
            ));
        }
        if count != node_count {
            return Err(FormatError::invalid(
                "paint frame count",
                8,
                format!("{count} frames for {node_count} nodes"),
            ));
        }
        let body = b.take(
            count.checked_mul(RECORD_LEN).ok_or(FormatError::TooLarge {
                what: "paint frames",
                count: count as u64,
            })?,
            "paint frames",
        )?;
        if !b.is_empty() {
            return Err(FormatError::invalid(
                "paint frames length",
                b.offset(),
                format!("{} bytes after the frames", b.len()),
            ));
        }
        let records = body.rest();
        for (i, r) in records.chunks_exact(RECORD_LEN).enumerate() {
            let at = HEADER_LEN + i * RECORD_LEN;
            if r[..4] == UNPAINTED[..4] {
                if r[4..] != UNPAINTED[4..] {
                    return Err(FormatError::invalid(
                        "paint frame",
                        at,
                        format!("node {i} has no frame but nonzero gradients"),
                    ));
                }
                continue;
            }
            if r[4..]
                .chunks_exact(2)
                .any(|h| !half::f16::from_le_bytes([h[0], h[1]]).is_finite())
            {
                return Err(FormatError::NotFinite {
                    what: "paint frame gradient",
                    offset: at + 4,
                });
            }
        }
        Ok(PaintFrames { tree_id, records })
    }

    pub fn len(&self) -> usize {
        self.records.len() / RECORD_LEN
    }

    pub fn is_empty(&self) -> bool {
        self.records.is_empty()
    }

    /// The records as they go to the GPU (16 bytes a node: u and v as
    /// unorm16, then the six gradients as half floats).
    pub fn bytes(&self) -> &'a [u8] {
        self.records
    }

    /// Where `bytes` lie in the file parsed: a reader that holds the file
    /// (a pack's memory map) can upload them from there.
    pub fn bytes_range(&self) -> std::ops::Range<usize> {
        HEADER_LEN..HEADER_LEN + self.records.len()
    }

    pub fn get(&self, i: usize) -> Option<Option<PaintFrame>> {
        let r = self.records.get(i * RECORD_LEN..(i + 1) * RECORD_LEN)?;
        if r[..4] == UNPAINTED[..4] {
            return Some(None);
        }
        let h = |k: usize| half::f16::from_le_bytes([r[4 + 2 * k], r[5 + 2 * k]]).to_f32();
        let q = |k: usize| u16::from_le_bytes([r[k], r[k + 1]]) as f32 / 65535.0;
        Some(Some(PaintFrame {
            uv: [q(0), q(2)],
            du: [h(0), h(1), h(2)],
            dv: [h(3), h(4), h(5)],
        }))
    }
}
