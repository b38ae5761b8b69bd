//! Record framing, checksums, and the header, processing parameter and attitude records.

use super::{AttitudeRecord, AttitudeSample, GsfError, Loc, ProcessingParameter, ProcessingParameterRecord, RawRecord};

/// Borrowed location of a record, turned into a [`Loc`] only when an error is built.
#[derive(Debug, Clone, Copy)]
pub struct Ctx<'a> {
    pub file: &'a str,
    pub record: usize,
    pub offset: u64,
}

impl Ctx<'_> {
    pub fn loc(&self) -> Loc {
        Loc { file: self.file.to_string(), record: self.record, offset: self.offset }
    }
}

/// Bounds-checked big-endian reader over a record's data.
pub struct Reader<'a, 'c> {
    buf: &'a [u8],
    pos: usize,
    ctx: &'c Ctx<'c>,
}

impl<'a, 'c> Reader<'a, 'c> {
    pub fn new(buf: &'a [u8], ctx: &'c Ctx<'c>) -> Self {
        Reader { buf, pos: 0, ctx }
    }
    pub fn pos(&self) -> usize {
        self.pos
    }
    pub fn remaining(&self) -> usize {
        self.buf.len().saturating_sub(self.pos)
    }
    pub fn rest(&self) -> &'a [u8] {
        self.buf.get(self.pos..).unwrap_or(&[])
    }
    pub fn take(&mut self, n: usize, field: &str) -> Result<&'a [u8], GsfError> {
        let s =
            self.pos.checked_add(n).and_then(|end| self.buf.get(self.pos..end)).ok_or_else(|| GsfError::Overrun {
                loc: self.ctx.loc(),
                field: field.to_string(),
                detail: format!("{n} bytes at data byte {} (record data is {} bytes)", self.pos, self.buf.len()),
            })?;
        self.pos += n;
        Ok(s)
    }
    fn array<const N: usize>(&mut self, field: &str) -> Result<[u8; N], GsfError> {
        let s = self.take(N, field)?;
        let mut a = [0u8; N];
        a.copy_from_slice(s);
        Ok(a)
    }
    pub fn u16(&mut self, field: &str) -> Result<u16, GsfError> {
        Ok(u16::from_be_bytes(self.array(field)?))
    }
    pub fn i16(&mut self, field: &str) -> Result<i16, GsfError> {
        Ok(i16::from_be_bytes(self.array(field)?))
    }
    pub fn u32(&mut self, field: &str) -> Result<u32, GsfError> {
        Ok(u32::from_be_bytes(self.array(field)?))
    }
    pub fn i32(&mut self, field: &str) -> Result<i32, GsfError> {
        Ok(i32::from_be_bytes(self.array(field)?))
    }
}

/// Big-endian u32 at `pos` of `data`, if present.
fn be_u32(data: &[u8], pos: usize) -> Option<u32> {
    let s = data.get(pos..pos.checked_add(4)?)?;
    Some(u32::from_be_bytes([s[0], s[1], s[2], s[3]]))
}

/// The GSF record checksum (section 4.3.1.3): the sum, modulo 2^32, of the data bytes from the
/// word after the checksum to the end of the record (padding included, as libgsf computes it).
pub fn checksum(data: &[u8]) -> u32 {
    data.iter().fold(0u32, |a, &b| a.wrapping_add(u32::from(b)))
}

/// Frames a record: the data is padded with zeros to a multiple of four bytes, the size word
/// holds the padded size, bit 31 of the identifier is set or cleared per `with_checksum`, and
/// the checksum of the padded data follows the identifier when it is set.  `id_word`'s other
/// bits (reserved, registry, data type) are kept.
pub fn frame_record(id_word: u32, data: &[u8], with_checksum: bool) -> Vec<u8> {
    let pad = (4 - data.len() % 4) % 4;
    let size = data.len() + pad;
    let mut out = Vec::with_capacity(size + 12);
    out.extend_from_slice(&(size as u32).to_be_bytes());
    let id = if with_checksum { id_word | 0x8000_0000 } else { id_word & 0x7FFF_FFFF };
    out.extend_from_slice(&id.to_be_bytes());
    let mut body = Vec::with_capacity(size);
    body.extend_from_slice(data);
    body.resize(size, 0);
    if with_checksum {
        out.extend_from_slice(&checksum(&body).to_be_bytes());
    }
    out.extend_from_slice(&body);
    out
}

/// The framing words of one record: what its size and identifier words say.
#[derive(Debug, Clone, Copy)]
pub struct Frame {
    pub data_size: u32,
    pub id_word: u32,
    /// 8, or 12 with a checksum word.
    pub header_len: usize,
    /// Framing words and data: the record's length in the file.
    pub total: usize,
}

/// Reads the framing of the record whose bytes start `head` (at least its first 12 bytes, or
/// all that is left of the file), checking that the `left` bytes from its start to the end
/// of the file hold it.
pub fn frame(head: &[u8], left: usize, ctx: &Ctx) -> Result<Frame, GsfError> {
    let truncated = |field: &str, needed: usize, available: usize| GsfError::Truncated {
        loc: ctx.loc(),
        field: field.to_string(),
        needed,
        available,
    };
    let (Some(data_size), Some(id_word)) = (be_u32(head, 0), be_u32(head, 4)) else {
        return Err(truncated("record size and identifier words", 8, left));
    };
    let header_len = if id_word & 0x8000_0000 != 0 { 12 } else { 8 };
    if left < header_len {
        return Err(truncated("record checksum word", header_len, left));
    }
    let total = (data_size as usize).saturating_add(header_len);
    if total > left {
        return Err(truncated("record data", data_size as usize, left - header_len));
    }
    Ok(Frame { data_size, id_word, header_len, total })
}

/// Verifies the checksum of a framed record (`bytes`: all of it) where it has one and
/// `verify` asks; returns the stored checksum. Warns of a data size that is not a multiple
/// of four.
pub fn check_record(
    bytes: &[u8],
    f: &Frame,
    ctx: &Ctx,
    verify: bool,
    warnings: &mut Vec<String>,
) -> Result<Option<u32>, GsfError> {
    let stored = if f.header_len == 12 { be_u32(bytes, 8) } else { None };
    if let Some(stored) = stored.filter(|_| verify) {
        let body = bytes.get(12..).unwrap_or(&[]);
        let computed = checksum(body);
        if computed != stored {
            return Err(GsfError::BadChecksum { loc: ctx.loc(), stored, computed, len: body.len() });
        }
    }
    if f.data_size % 4 != 0 {
        warnings.push(format!("{}: data size {} is not a multiple of four", ctx.loc(), f.data_size));
    }
    Ok(stored)
}

/// Splits the file into records, verifying checksums.
pub fn split_records(data: &[u8], file: &str, warnings: &mut Vec<String>) -> Result<Vec<RawRecord>, GsfError> {
    let mut out = Vec::new();
    let mut off = 0usize;
    while off < data.len() {
        let ctx = Ctx { file, record: out.len(), offset: off as u64 };
        let rest = &data[off..];
        let f = frame(rest, rest.len(), &ctx)?;
        let bytes = &rest[..f.total];
        let checksum = check_record(bytes, &f, &ctx, true, warnings)?;
        out.push(RawRecord {
            index: out.len(),
            offset: off as u64,
            id_word: f.id_word,
            data_size: f.data_size,
            checksum,
            bytes: bytes.to_vec(),
        });
        off += f.total;
    }
    Ok(out)
}

/// Text up to the first NUL, lossily decoded.
fn c_text(b: &[u8]) -> String {
    let end = b.iter().position(|&c| c == 0).unwrap_or(b.len());
    String::from_utf8_lossy(b.get(..end).unwrap_or(b)).into_owned()
}

/// Decodes the header record: (version text, major, minor).
pub fn decode_header(data: &[u8], loc: &Loc) -> Result<(String, u32, u32), GsfError> {
    let text = c_text(data);
    let bad = || GsfError::Invalid {
        loc: loc.clone(),
        field: "header version".into(),
        detail: format!("'{text}' is not a GSF version string like 'GSF-v03.07'"),
    };
    let rest = text.trim().strip_prefix("GSF-v").ok_or_else(bad)?;
    let (maj, min) = rest.split_once('.').ok_or_else(bad)?;
    let major: u32 = maj.trim().parse().map_err(|_| bad())?;
    let minor: u32 = min.trim().parse().map_err(|_| bad())?;
    Ok((text, major, minor))
}

/// Splits a parameter text into key and value at the first '='.
pub fn split_param(raw: &[u8]) -> (String, String) {
    let text = c_text(raw);
    match text.split_once('=') {
        Some((k, v)) => (k.to_string(), v.to_string()),
        None => (text, String::new()),
    }
}

/// Decodes a processing parameters record (section 4.3.8, table 4-7).
pub fn decode_processing_parameters(
    data: &[u8],
    ctx: &Ctx,
    warnings: &mut Vec<String>,
) -> Result<ProcessingParameterRecord, GsfError> {
    let mut r = Reader::new(data, ctx);
    let time_sec = r.u32("processing parameters time (seconds)")?;
    let time_nsec = r.u32("processing parameters time (nanoseconds)")?;
    let count = r.u16("processing parameters count")?;
    let mut params = Vec::with_capacity(usize::from(count).min(4096));
    for i in 0..count {
        let len = r.u16(&format!("processing parameter {i} size"))?;
        let raw = r.take(usize::from(len), &format!("processing parameter {i} text ({len} bytes; count {count})"))?;
        let (key, value) = split_param(raw);
        params.push(ProcessingParameter { key, value, raw: raw.to_vec() });
    }
    if r.rest().iter().any(|&b| b != 0) {
        warnings.push(format!("{}: {} non-zero bytes after the last processing parameter", ctx.loc(), r.remaining()));
    }
    Ok(ProcessingParameterRecord { record: ctx.record, time_sec, time_nsec, params })
}

/// Seconds since 1970 of (sec, nsec) plus `add_ms` milliseconds, carried in integers first.
pub fn time_plus_ms(sec: u32, nsec: u32, add_ms: u16) -> f64 {
    let ns = u64::from(nsec) + u64::from(add_ms) * 1_000_000;
    let s = u64::from(sec) + ns / 1_000_000_000;
    s as f64 + (ns % 1_000_000_000) as f64 / 1e9
}

/// Decodes an attitude record (section 4.3.14).  On disk each sample is stored as five
/// consecutive big-endian 2-byte values: time offset from the base time (unsigned,
/// milliseconds), pitch, roll, heave (signed, 0.01 degree / 0.01 m) and heading (unsigned,
/// 0.01 degree), as libgsf writes them (table 4-14 lists them as separate arrays).
pub fn decode_attitude(data: &[u8], ctx: &Ctx, warnings: &mut Vec<String>) -> Result<AttitudeRecord, GsfError> {
    let mut r = Reader::new(data, ctx);
    let base_sec = r.u32("attitude base time (seconds)")?;
    let base_nsec = r.u32("attitude base time (nanoseconds)")?;
    let count = r.u16("attitude measurement count")?;
    let need = usize::from(count) * 10;
    if need > r.remaining() {
        return Err(GsfError::Overrun {
            loc: ctx.loc(),
            field: "attitude measurement count".into(),
            detail: format!(
                "{count} samples x 10 bytes = {need} bytes at data byte {} (record data is {} bytes)",
                r.pos(),
                data.len()
            ),
        });
    }
    let mut samples = Vec::with_capacity(usize::from(count));
    let mut fills = 0usize;
    for _ in 0..count {
        let off = r.u16("attitude time offset")?;
        let pitch = f64::from(r.i16("attitude pitch")?) / 100.0;
        let roll = f64::from(r.i16("attitude roll")?) / 100.0;
        let heave = f64::from(r.i16("attitude heave")?) / 100.0;
        let heading = f64::from(r.u16("attitude heading")?) / 100.0;
        let s = AttitudeSample {
            time_offset_ms: off,
            time: time_plus_ms(base_sec, base_nsec, off),
            pitch,
            roll,
            heave,
            heading,
        };
        if s.is_fill() {
            fills += 1;
        }
        samples.push(s);
    }
    if fills > 0 {
        warnings.push(format!(
            "{}: attitude: {fills} of {count} samples hold a fill value (99.0 pitch/roll/heave or 361.0 heading)",
            ctx.loc()
        ));
    }
    Ok(AttitudeRecord { record: ctx.record, base_sec, base_nsec, samples })
}
