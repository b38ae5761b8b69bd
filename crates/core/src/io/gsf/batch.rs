//! Ping records decoded in parallel. A ping's arrays decode with the scale factors in force
//! at it, which earlier pings may have set, so a run of records is cut into spans and a
//! quick sequential walk over the scale-factor subrecords (`ping::advance_scale_factors`)
//! gives the table at each span's start; then each span is decoded and converted into line
//! pings (`convert::LineBuilder`) on its own thread, exactly as a sequential decode would.

use super::blocks::{Block, RecordRef};
use super::convert::LineBuilder;
use super::ping::{advance_scale_factors, decode_ping_reusing, Keep, Recycled};
use super::{fill, is_fill, GsfError, Ping, ScaleFactors};
use std::ops::Range;

/// Ping records a span holds at most.
pub(crate) const SPAN_PINGS: usize = 32;

/// Consecutive records of a block, and the scale factors in force at the first.
#[derive(Debug, Clone)]
pub(crate) struct Span {
    /// Indices into the block's records.
    pub records: Range<usize>,
    pub table: ScaleFactors,
    /// The file's index of the span's first ping.
    pub first_ping: usize,
}

/// Cuts `block.records[records]` into spans of up to `span_pings` ping records; `table`
/// (the scale factors before the first record) is advanced past them, `next_ping` (the
/// file's index of the next ping) likewise. Where a ping's framing fails the walk stops: the
/// last span ends with that ping, whose decoding then fails, and the error is returned too.
pub(crate) fn spans(
    block: &Block,
    records: Range<usize>,
    name: &str,
    major: u32,
    table: &mut ScaleFactors,
    next_ping: &mut usize,
    span_pings: usize,
) -> (Vec<Span>, Option<GsfError>) {
    let mut out = Vec::new();
    let mut start = records.start;
    let (mut pings, mut first_ping) = (0usize, *next_ping);
    let mut at_start = table.clone();
    let mut last = Vec::new();
    for i in records.clone() {
        let rec = &block.records[i];
        if !rec.is_ping() {
            continue;
        }
        if let Some(ahead) = block.records.get(i + PREFETCH_RECORDS) {
            prefetch(&block.bytes[ahead.start..ahead.start + ahead.len]);
        }
        let walked = advance_scale_factors(rec.body(&block.bytes), &rec.ctx(name), major, table, &mut last);
        pings += 1;
        *next_ping += 1;
        if let Err(e) = walked {
            out.push(Span { records: start..i + 1, table: at_start, first_ping });
            return (out, Some(e));
        }
        if pings == span_pings.max(1) {
            out.push(Span {
                records: start..i + 1,
                table: std::mem::replace(&mut at_start, table.clone()),
                first_ping,
            });
            (start, pings, first_ping) = (i + 1, 0, *next_ping);
        }
    }
    if start < records.end {
        out.push(Span { records: start..records.end, table: at_start, first_ping });
    }
    (out, None)
}

/// How many records ahead the walk over the scale factors asks for the bytes it will read.
/// The walk reads one word per subrecord, each on another cache line of a block just read
/// into memory: it waited on memory. With the record two ahead prefetched, the walk over a
/// 515 MB file took 54–67 ms instead of 104–129 ms.
const PREFETCH_RECORDS: usize = 2;

/// Asks the CPU to bring `bytes` into its cache ahead of their use (a hint: where there is
/// no such instruction, nothing).
#[inline]
fn prefetch(bytes: &[u8]) {
    #[cfg(target_arch = "x86_64")]
    for line in bytes.chunks(64) {
        use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
        // SAFETY: a prefetch reads nothing the program sees and cannot fault, whatever the
        // address; this one is inside a live slice.
        unsafe { _mm_prefetch::<_MM_HINT_T0>(line.as_ptr().cast()) };
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = bytes;
}

/// A span decoded.
#[derive(Debug)]
pub(crate) struct Decoded {
    /// Its pings in the line's conventions.
    pub line: LineBuilder,
    /// Its pings as decoded, where asked for.
    pub pings: Vec<Ping>,
    /// The reader's findings (as [`super::GsfFile::warnings`]).
    pub warnings: Vec<String>,
    /// Pings whose depth corrector holds its fill value (a finding of the whole file's).
    pub fill_depth_correctors: usize,
}

/// How a span's pings are converted.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Conversion<'a> {
    pub name: &'a str,
    pub major: u32,
    /// The applied α, radians.
    pub alpha: f64,
    pub keep_beam_angles: bool,
    /// Keep the decoded pings in [`Decoded::pings`].
    pub keep_pings: bool,
    /// What of each ping to decode beyond what the line needs.
    pub keep: Keep,
}

/// Decodes and converts the ping records of `span`; `bytes` holds the block's bytes from
/// block offset `base` on, `records` the block's records. The pings decode into the
/// allocations of those in `spare` (pings done with), and those not kept go back there.
pub(crate) fn decode_span(
    bytes: &[u8],
    base: usize,
    records: &[RecordRef],
    span: &Span,
    c: &Conversion,
    spare: &mut Vec<Ping>,
) -> Result<Decoded, GsfError> {
    let mut table = span.table.clone();
    let mut last = Vec::new();
    let mut out = Decoded {
        line: LineBuilder::new(c.name, c.alpha, c.keep_beam_angles),
        pings: Vec::new(),
        warnings: Vec::new(),
        fill_depth_correctors: 0,
    };
    let ping_records = records[span.records.clone()].iter().filter(|r| r.is_ping());
    let pings = ping_records.clone().count();
    // Room for the beams of pings like the first (grown as needed).
    let beams_guess = ping_records.clone().next().map_or(0, |r| r.len / 12);
    out.line.reserve(pings, pings * beams_guess);
    out.pings.reserve(if c.keep_pings { pings } else { 0 });
    for (ping_index, rec) in (span.first_ping..).zip(ping_records) {
        let body = &bytes[rec.start + rec.header_len - base..rec.start + rec.len - base];
        let room = spare.pop().map(Recycled::from).unwrap_or_default();
        let ping = decode_ping_reusing(
            body,
            &rec.ctx(c.name),
            c.major,
            &mut table,
            &mut last,
            &mut out.warnings,
            c.keep,
            room,
        )?;
        out.line.push(&ping, ping_index, rec.offset);
        out.fill_depth_correctors += usize::from(is_fill(ping.depth_corrector, fill::DEPTH_CORRECTOR));
        if c.keep_pings {
            out.pings.push(ping);
        } else {
            spare.push(ping);
        }
    }
    Ok(out)
}
