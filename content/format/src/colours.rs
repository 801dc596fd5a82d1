//! A colour column: one RGBA8 colour per tree node for one colour scheme,
//! stored apart from the tree so a scheme streams or swaps on its own.

use crate::bytes::{Bytes, Put};
use crate::FormatError;

pub const MAGIC: [u8; 4] = *b"LPCS";
pub const VERSION: u16 = 1;
pub const HEADER_LEN: usize = 32;

pub fn encode(tree_id: u64, colours: &[[u8; 4]]) -> Vec<u8> {
    let mut out = Vec::with_capacity(HEADER_LEN + colours.len() * 4);
    out.extend_from_slice(&MAGIC);
    out.put_u16(VERSION);
    out.put_u16(HEADER_LEN as u16);
    out.put_u32(colours.len() as u32);
    out.put_u32(0);
    out.put_u64(tree_id);
    out.pad_to(HEADER_LEN);
    for c in colours {
        out.extend_from_slice(c);
    }
    out
}

pub struct ColourColumn<'a> {
    pub tree_id: u64,
    rgba: &'a [u8],
}

impl<'a> ColourColumn<'a> {
    /// Parses a column and checks that it belongs to the tree `tree_id`
    /// with `node_count` nodes.
    pub fn parse(data: &'a [u8], tree_id: u64, node_count: usize) -> Result<Self, FormatError> {
        let mut b = Bytes::new(data);
        b.file_header(MAGIC, VERSION, HEADER_LEN, "colour scheme")?;
        let count = b.u32("colour count")? as usize;
        b.reserved(4, "colour reserved")?;
        let id = b.u64("colour tree id")?;
        b.reserved(HEADER_LEN - 24, "colour reserved")?;
        if id != tree_id {
            return Err(FormatError::invalid(
                "colour tree id",
                16,
                format!("column is for tree {id:016x}, not {tree_id:016x}"),
            ));
        }
        if count != node_count {
            return Err(FormatError::invalid(
                "colour count",
                8,
                format!("{count} colours for {node_count} nodes"),
            ));
        }
        let body = b.take(
            count.checked_mul(4).ok_or(FormatError::TooLarge {
                what: "colours",
                count: count as u64,
            })?,
            "colours",
        )?;
        if !b.is_empty() {
            return Err(FormatError::invalid(
                "colour file length",
                b.offset(),
                format!("{} bytes after the colours", b.len()),
            ));
        }
        Ok(ColourColumn {
            tree_id,
            rgba: body.rest(),
        })
    }

    pub fn len(&self) -> usize {
        self.rgba.len() / 4
    }

    pub fn is_empty(&self) -> bool {
        self.rgba.is_empty()
    }

    pub fn get(&self, i: usize) -> Option<[u8; 4]> {
        self.rgba
            .get(i * 4..i * 4 + 4)
            .map(|c| [c[0], c[1], c[2], c[3]])
    }

    pub fn bytes(&self) -> &'a [u8] {
        self.rgba
    }
}
