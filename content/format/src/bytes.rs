//! A bounds-checked little-endian reader over a byte slice.
//!
//! Every read checks the remaining length first and reports the absolute
//! offset where it failed, so a reader can never be lied to by a length field.

use crate::FormatError;

#[derive(Clone, Copy)]
pub struct Bytes<'a> {
    data: &'a [u8],
    /// Offset of `data[0]` within the whole file, for error messages.
    base: usize,
}

impl<'a> Bytes<'a> {
    pub fn new(data: &'a [u8]) -> Self {
        Bytes { data, base: 0 }
    }

    pub fn offset(&self) -> usize {
        self.base
    }

    pub fn len(&self) -> usize {
        self.data.len()
    }

    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }

    pub fn rest(&self) -> &'a [u8] {
        self.data
    }

    /// The 8 bytes that open every Lianpu file: magic, version, header length.
    pub fn file_header(
        &mut self,
        magic: [u8; 4],
        version: u16,
        header_len: usize,
        what: &'static str,
    ) -> Result<(), FormatError> {
        self.file_header_from(magic, version..=version, header_len, what)
            .map(|_| ())
    }

    /// As `file_header`, for a reader of several versions: returns the
    /// file's.
    pub fn file_header_from(
        &mut self,
        magic: [u8; 4],
        versions: std::ops::RangeInclusive<u16>,
        header_len: usize,
        what: &'static str,
    ) -> Result<u16, FormatError> {
        let found: [u8; 4] = self.array("magic")?;
        if found != magic {
            return Err(FormatError::BadMagic { what, found });
        }
        let v = self.u16("version")?;
        if !versions.contains(&v) {
            return Err(FormatError::Version {
                what,
                found: v,
                supported: *versions.end(),
            });
        }
        let len = self.u16("header length")?;
        if len as usize != header_len {
            return Err(FormatError::invalid(
                "header length",
                6,
                format!("{what}: {len}, expected {header_len}"),
            ));
        }
        Ok(v)
    }

    /// Splits off the next `len` bytes as a sub-reader.
    pub fn take(&mut self, len: usize, what: &'static str) -> Result<Bytes<'a>, FormatError> {
        if len > self.data.len() {
            return Err(FormatError::Truncated {
                what,
                offset: self.base,
                needed: len,
                available: self.data.len(),
            });
        }
        let (head, tail) = self.data.split_at(len);
        let out = Bytes {
            data: head,
            base: self.base,
        };
        self.data = tail;
        self.base += len;
        Ok(out)
    }

    pub fn array<const N: usize>(&mut self, what: &'static str) -> Result<[u8; N], FormatError> {
        let b = self.take(N, what)?;
        let mut out = [0u8; N];
        out.copy_from_slice(b.data);
        Ok(out)
    }

    pub fn u8(&mut self, what: &'static str) -> Result<u8, FormatError> {
        Ok(self.array::<1>(what)?[0])
    }

    pub fn u16(&mut self, what: &'static str) -> Result<u16, FormatError> {
        Ok(u16::from_le_bytes(self.array(what)?))
    }

    pub fn i16(&mut self, what: &'static str) -> Result<i16, FormatError> {
        Ok(i16::from_le_bytes(self.array(what)?))
    }

    pub fn u32(&mut self, what: &'static str) -> Result<u32, FormatError> {
        Ok(u32::from_le_bytes(self.array(what)?))
    }

    pub fn u64(&mut self, what: &'static str) -> Result<u64, FormatError> {
        Ok(u64::from_le_bytes(self.array(what)?))
    }

    /// A finite `f32`; NaN and infinities are rejected where they are read.
    pub fn f32(&mut self, what: &'static str) -> Result<f32, FormatError> {
        let offset = self.base;
        let v = f32::from_le_bytes(self.array(what)?);
        if !v.is_finite() {
            return Err(FormatError::NotFinite { what, offset });
        }
        Ok(v)
    }

    pub fn vec3(&mut self, what: &'static str) -> Result<[f32; 3], FormatError> {
        Ok([self.f32(what)?, self.f32(what)?, self.f32(what)?])
    }

    /// Skips bytes that the format reserves; they must be zero so that a
    /// later version can give them a meaning without old files lying.
    pub fn reserved(&mut self, len: usize, what: &'static str) -> Result<(), FormatError> {
        let b = self.take(len, what)?;
        if let Some(i) = b.data.iter().position(|&x| x != 0) {
            return Err(FormatError::Invalid {
                what,
                offset: b.base + i,
                reason: "reserved byte is not zero".into(),
            });
        }
        Ok(())
    }
}

/// Checked `count * size`, for table lengths declared by a file.
pub fn table_len(count: u32, size: usize, what: &'static str) -> Result<usize, FormatError> {
    (count as usize)
        .checked_mul(size)
        .ok_or(FormatError::TooLarge {
            what,
            count: count as u64,
        })
}

/// The sub-slice `[offset, offset + len)` of `data`, checked.
pub fn slice_at<'a>(
    data: &'a [u8],
    offset: u32,
    len: usize,
    what: &'static str,
) -> Result<Bytes<'a>, FormatError> {
    let start = offset as usize;
    let end = start.checked_add(len).ok_or(FormatError::TooLarge {
        what,
        count: len as u64,
    })?;
    if end > data.len() {
        return Err(FormatError::Truncated {
            what,
            offset: start,
            needed: len,
            available: data.len().saturating_sub(start),
        });
    }
    Ok(Bytes {
        data: &data[start..end],
        base: start,
    })
}

/// Writer helpers: plain little-endian appends.
pub trait Put {
    fn put_u8(&mut self, v: u8);
    fn put_u16(&mut self, v: u16);
    fn put_i16(&mut self, v: i16);
    fn put_u32(&mut self, v: u32);
    fn put_u64(&mut self, v: u64);
    fn put_f32(&mut self, v: f32);
    fn put_vec3(&mut self, v: [f32; 3]);
    fn pad_to(&mut self, len: usize);
}

impl Put for Vec<u8> {
    fn put_u8(&mut self, v: u8) {
        self.push(v);
    }
    fn put_u16(&mut self, v: u16) {
        self.extend_from_slice(&v.to_le_bytes());
    }
    fn put_i16(&mut self, v: i16) {
        self.extend_from_slice(&v.to_le_bytes());
    }
    fn put_u32(&mut self, v: u32) {
        self.extend_from_slice(&v.to_le_bytes());
    }
    fn put_u64(&mut self, v: u64) {
        self.extend_from_slice(&v.to_le_bytes());
    }
    fn put_f32(&mut self, v: f32) {
        self.extend_from_slice(&v.to_le_bytes());
    }
    fn put_vec3(&mut self, v: [f32; 3]) {
        for x in v {
            self.put_f32(x);
        }
    }
    fn pad_to(&mut self, len: usize) {
        debug_assert!(self.len() <= len);
        self.resize(len, 0);
    }
}

/// A fixed-size, NUL-padded UTF-8 name field.
pub fn put_name(out: &mut Vec<u8>, name: &str, size: usize) {
    let bytes = name.as_bytes();
    assert!(bytes.len() < size, "name {name:?} longer than {size} bytes");
    out.extend_from_slice(bytes);
    out.resize(out.len() + size - bytes.len(), 0);
}

pub fn read_name(
    b: &mut Bytes<'_>,
    size: usize,
    what: &'static str,
) -> Result<String, FormatError> {
    let field = b.take(size, what)?;
    let raw = field.rest();
    let end = raw
        .iter()
        .position(|&c| c == 0)
        .ok_or(FormatError::Invalid {
            what,
            offset: field.offset(),
            reason: "name is not NUL-terminated".into(),
        })?;
    if raw[end..].iter().any(|&c| c != 0) {
        return Err(FormatError::Invalid {
            what,
            offset: field.offset() + end,
            reason: "bytes after the name's NUL are not zero".into(),
        });
    }
    std::str::from_utf8(&raw[..end])
        .map(str::to_owned)
        .map_err(|_| FormatError::Invalid {
            what,
            offset: field.offset(),
            reason: "name is not UTF-8".into(),
        })
}
