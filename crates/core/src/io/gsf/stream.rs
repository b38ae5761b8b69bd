//! A GSF file read as a line in chunks of pings, for files larger than memory.
//!
//! [`GsfLineStream::open`] makes a first pass (`scan.rs`): every record framed, the
//! processing parameters gathered, the pings counted, ping data not decoded. So the lever arm
//! and the applied α are known before the first ping, and a truncated file fails at once.
//! [`GsfLineStream::next_chunk`] then reads the file in blocks (`crates/gsf/src/blocks.rs`) and converts its
//! pings with the code [`super::line_from_gsf`] uses (`convert.rs`), decoding spans of pings
//! in parallel (`batch.rs`). Memory holds one block of records (2 MiB) and one chunk.
//!
//! [`GsfLineStream::open_speculative`] reads the file once: its first pass stops at the first
//! ping, and the rest of that pass's work (framing findings, the other records' checks, the
//! ping count) is done on the blocks as the stream reads them. That holds while every
//! processing parameters record precedes the first ping, as writers put them; a later one
//! stops the stream, and [`read_whole`] then reads the file again after a full first pass, as
//! it does after any error, so that errors come in `open`'s order. An estimate of a 204 MB
//! file: 1.088 → 1.026 s (medians of 9 interleaved rounds, 2 cores).
//!
//! Chunks concatenated are `line_from_gsf`'s line, with one difference: a chunk's
//! `beam_angle_deg` is None. `line_from_gsf` makes beam angles positive to starboard by
//! comparing their sign with the across-track distances over the whole file, which a stream
//! cannot know before its end without decoding every ping twice; estimation and correction
//! do not use beam angles.
//!
//! Errors name the file, record, byte offset and field as [`super::read`] does. A file with
//! several faults may report another one first: the stream reports the framing of every
//! record and the faults of the records the first pass reads (header, processing parameters,
//! attitude) at `open`, and faults inside ping records (their checksums included) when it
//! reaches them.

use super::batch::{decode_span, spans, Conversion, Decoded, SPAN_PINGS};
use super::blocks::{Block, RecordBlocks, Verify};
use super::convert::{LineBuilder, LineParams, Tally};
use super::line::line_name;
use super::ping::Keep;
use super::scan::{scan, Extent, Scan, Scanner};
use super::{fill_corrector_warning, record_id, GsfError, ScaleFactors};
use crate::survey::Line;
use rayon::prelude::*;
use std::path::Path;

/// Bytes of the file read at a time. Measured on a 515 MB file (2 cores): 1, 2, 4 and 8 MiB
/// blocks corrected it in the same time; smaller ones hold less memory.
pub(crate) const BLOCK_BYTES: usize = 2 << 20;

/// Pings [first_ping, first_ping + line.ping_count()) of a GSF file as a line, in the
/// conventions of `line_from_gsf` (heave sign, correctors off, flags → valid, lever arm,
/// APPLIED_MRU_HEADING taken into the attitude); `beam_angle_deg` is None (module comment).
#[derive(Debug, Clone)]
pub struct LineChunk {
    pub first_ping: usize,
    pub line: Line,
    /// Per ping: metres the file added to every depth, taken off in `line` (as
    /// [`super::GsfLine::vertical_offset_m`]).
    pub vertical_offset_m: Vec<f64>,
    /// Per ping: whether the header's roll, pitch or heave held a fill value.
    pub attitude_fill: Vec<bool>,
}

/// A piece of a block of records: its spans decoded.
struct Piece {
    decoded: Vec<Result<Decoded, GsfError>>,
    /// Where the walk over the scale factors stopped, if it did.
    walk_error: Option<GsfError>,
    pings: usize,
    /// The record after the piece.
    end: usize,
}

/// A GSF file read sequentially, chunk by chunk (module comment).
#[derive(Debug)]
pub struct GsfLineStream {
    name: String,
    line_name: String,
    scan: Scan,
    params: LineParams,
    blocks: RecordBlocks,
    block: Block,
    /// The next record of `block` to read.
    cursor: usize,
    table: ScaleFactors,
    next_ping: usize,
    tally: Tally,
    fill_depth_correctors: usize,
    warnings: Vec<String>,
    reader_warnings: Vec<String>,
    state: State,
    /// Whether the lines keep the beam arrays other than the positions (travel times).
    other_arrays: bool,
    /// Where the first pass read only what precedes the first ping: the first pass's work
    /// on the records, done as the stream reads them ([`GsfLineStream::open_speculative`]).
    speculation: Option<Speculation>,
}

/// The first pass of a speculative stream, made along the way.
#[derive(Debug)]
struct Speculation {
    scanner: Scanner,
    seen_ping: bool,
    /// A processing parameters record after the first ping: the stream stopped, and the
    /// file is to be read again after a first pass over all of it.
    late_parameters: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum State {
    Reading,
    Done,
    Failed,
}

impl GsfLineStream {
    /// Opens a file: the first pass (module comment), then positions at its start.
    pub fn open(path: &Path) -> Result<GsfLineStream, GsfError> {
        Self::open_after(path, Extent::WholeFile)
    }

    /// Opens a file after a first pass over what precedes its first ping only, where the
    /// processing parameters usually all are: the rest of the first pass's work (framing,
    /// ping count, the other records' checks) is done as the stream reads on, so the file
    /// is read once instead of twice. The stream stops at a processing parameters record
    /// after the first ping (`restart_needed`), and its errors may come in another order
    /// than [`open`](Self::open)'s: [`read_whole`] reads such a file again the usual way.
    pub fn open_speculative(path: &Path) -> Result<GsfLineStream, GsfError> {
        let mut stream = Self::open_after(path, Extent::UntilFirstPing)?;
        stream.speculation =
            Some(Speculation { scanner: Scanner::new(&stream.name, false), seen_ping: false, late_parameters: false });
        stream.reader_warnings.clear(); // the scanner finds them all again, in file order
        Ok(stream)
    }

    /// Whether every processing parameters record precedes the first ping, as a full first
    /// pass found (`open`): then a speculative stream of the same file reads it as this
    /// one does.
    pub fn parameters_precede_pings(&self) -> bool {
        let first_ping = self.scan.first_ping_offset.unwrap_or(u64::MAX);
        self.speculation.is_none() && self.scan.parameter_records.iter().all(|(_, offset)| *offset < first_ping)
    }

    /// Whether a speculative stream stopped at a processing parameters record after the
    /// first ping: what it gave is to be thrown away.
    pub fn restart_needed(&self) -> bool {
        self.speculation.as_ref().is_some_and(|s| s.late_parameters)
    }

    fn open_after(path: &Path, extent: Extent) -> Result<GsfLineStream, GsfError> {
        let name = path.display().to_string();
        let scan = scan(path, &name, false, extent)?;
        let params = LineParams::read(&scan)?;
        let blocks = RecordBlocks::open(path, &name, BLOCK_BYTES, Verify::All)?;
        Ok(GsfLineStream {
            line_name: line_name(path, &name),
            warnings: params.warnings.clone(),
            reader_warnings: scan.warnings.clone(),
            name,
            scan,
            params,
            blocks,
            block: Block::default(),
            cursor: 0,
            table: ScaleFactors::new(),
            next_ping: 0,
            tally: Tally::default(),
            fill_depth_correctors: 0,
            state: State::Reading,
            other_arrays: true,
            speculation: None,
        })
    }

    /// Lines of beam positions and flags only, for what needs no travel times (an
    /// estimate): their arrays are checked but not decoded.
    pub fn positions_only(mut self) -> GsfLineStream {
        self.other_arrays = false;
        self
    }

    /// The pings of the file: from `open` on, or, for a speculative stream, once
    /// `next_chunk` has returned None (0 before).
    pub fn ping_count(&self) -> usize {
        self.scan.ping_count
    }

    /// `APPLIED_TRANSDUCER_OFFSET − APPLIED_MRU_OFFSET`, as `line_from_gsf` gives it.
    pub fn lever_arm_m(&self) -> [f64; 3] {
        self.params.lever_arm_m
    }

    /// `APPLIED_MRU_HEADING`, degrees in (−180, 180].
    pub fn applied_alpha_deg(&self) -> f64 {
        self.params.applied_alpha_deg
    }

    /// `APPLIED_MRU_OFFSET` (0 where unknown).
    pub fn mru_offset_m(&self) -> [f64; 3] {
        self.params.mru_offset_m
    }

    /// The findings `line_from_gsf` reports, as far as the stream has read: those of the
    /// parameters from `open`, each ping's as its chunk is read, the summary ones once
    /// `next_chunk` has returned None.
    pub fn warnings(&self) -> &[String] {
        &self.warnings
    }

    /// The reader's findings ([`super::GsfFile::warnings`]), as far as the stream has read.
    pub fn reader_warnings(&self) -> &[String] {
        &self.reader_warnings
    }

    /// The next up to `max_pings` pings (at least one; records of other kinds are skipped);
    /// None at the end of the file. After an error the stream is finished: later calls fail.
    pub fn next_chunk(&mut self, max_pings: usize) -> Result<Option<LineChunk>, GsfError> {
        match self.state {
            State::Done => return Ok(None),
            State::Failed => {
                return Err(GsfError::Edit {
                    file: self.name.clone(),
                    detail: "the stream stopped at an earlier error".into(),
                })
            }
            State::Reading => {}
        }
        let first_ping = self.next_ping;
        let read = self.read_pings(max_pings.max(1));
        let built = match read {
            Ok(b) => b,
            Err(e) => {
                self.state = State::Failed;
                return Err(e);
            }
        };
        let Some(mut built) = built else {
            if self.restart_needed() {
                self.state = State::Failed;
                return Ok(None);
            }
            if let Some(sp) = self.speculation.take() {
                let scan = match sp.scanner.finish() {
                    Ok(scan) => scan,
                    Err(e) => {
                        self.state = State::Failed;
                        return Err(e);
                    }
                };
                // The first pass's findings come first, as after `open`.
                let decoded = std::mem::replace(&mut self.reader_warnings, scan.warnings.clone());
                self.reader_warnings.extend(decoded);
                self.scan.ping_count = scan.ping_count;
            }
            self.state = State::Done;
            self.tally.warnings(&self.name, &mut self.warnings);
            let fills = fill_corrector_warning(&self.name, self.fill_depth_correctors, self.scan.ping_count);
            self.reader_warnings.extend(fills);
            return Ok(None);
        };
        self.warnings.append(&mut built.warnings);
        self.tally.add(&built.tally);
        let line = Line {
            name: self.line_name.clone(),
            lever_arm_m: self.params.lever_arm_m,
            applied_alpha_deg: self.params.applied_alpha_deg,
            pings: built.pings,
            ping_offsets: built.ping_offsets,
            beams: built.beams,
        };
        Ok(Some(LineChunk {
            first_ping,
            line,
            vertical_offset_m: built.vertical_offset_m,
            attitude_fill: built.attitude_fill,
        }))
    }

    /// Reads up to `max_pings` pings; None when none is left. A piece of a block is decoded
    /// while the one before it is added to the line: the adding is a copy on one thread,
    /// which would otherwise leave the other core idle for a third of the read.
    fn read_pings(&mut self, max_pings: usize) -> Result<Option<LineBuilder>, GsfError> {
        let GsfLineStream {
            name,
            scan,
            params,
            blocks,
            block,
            cursor,
            table,
            next_ping,
            fill_depth_correctors,
            reader_warnings,
            other_arrays,
            speculation,
            ..
        } = self;
        let c = Conversion {
            name,
            major: scan.version_major,
            alpha: params.applied_alpha_deg.to_radians(),
            keep_beam_angles: false,
            keep_pings: false,
            keep: Keep { other_arrays: *other_arrays, raw: false },
        };
        // The next piece after record `from` of the block: its spans decoded, the walk's
        // error, its pings and the record after it; None at the end of the file.
        let mut next = |mut from: usize, got: usize| -> Result<Option<Piece>, GsfError> {
            if speculation.as_ref().is_some_and(|sp| sp.late_parameters) {
                return Ok(None);
            }
            if from == block.records.len() {
                let reuse = std::mem::take(&mut block.bytes);
                let mut framing = Vec::new();
                match blocks.next_block(&mut framing, Some(reuse))? {
                    Some(b) => (*block, from) = (b, 0),
                    None => return Ok(None),
                }
                // A full first pass reported the framing; a speculative one is made here.
                if let Some(sp) = speculation.as_mut() {
                    sp.scanner.framing(&mut framing);
                    for rec in &block.records {
                        if sp.seen_ping && rec.record_id() == record_id::PROCESSING_PARAMETERS {
                            sp.late_parameters = true;
                            return Ok(None);
                        }
                        sp.scanner.record(rec, &block.bytes);
                        sp.seen_ping |= rec.is_ping();
                    }
                }
            }
            let mut end = from;
            let mut pings = 0usize;
            while end < block.records.len() && got + pings < max_pings {
                pings += usize::from(block.records[end].is_ping());
                end += 1;
            }
            let (found, walk_error) = spans(block, from..end, c.name, scan.version_major, table, next_ping, SPAN_PINGS);
            let b: &Block = block;
            let decoded =
                found.par_iter().map(|s| decode_span(&b.bytes, 0, &b.records, s, &c, &mut Vec::new())).collect();
            Ok(Some(Piece { decoded, walk_error, pings, end }))
        };
        let mut absorb = |decoded: Vec<Result<Decoded, GsfError>>, out: &mut Option<LineBuilder>| {
            for d in decoded {
                let mut d = d?;
                reader_warnings.append(&mut d.warnings);
                *fill_depth_correctors += d.fill_depth_correctors;
                match out.as_mut() {
                    Some(o) => o.append(d.line),
                    None => *out = Some(d.line),
                }
            }
            Ok::<(), GsfError>(())
        };
        let mut out: Option<LineBuilder> = None;
        let mut got = 0usize;
        let mut pending: Option<Vec<Result<Decoded, GsfError>>> = None;
        while got < max_pings {
            let (piece, added) = match pending.take() {
                Some(p) => rayon::join(|| next(*cursor, got), || absorb(p, &mut out)),
                None => (next(*cursor, got), Ok(())),
            };
            added?;
            let Some(piece) = piece? else { break };
            *cursor = piece.end;
            if let Some(e) = piece.walk_error {
                absorb(piece.decoded, &mut out)?;
                return Err(e);
            }
            got += piece.pings;
            pending = Some(piece.decoded);
        }
        if let Some(p) = pending {
            absorb(p, &mut out)?;
        }
        Ok(out.filter(|o| o.tally.pings > 0))
    }
}

/// What [`read_whole`] gives: the line (None without pings) and the findings.
pub type WholeLine = (Option<Line>, Vec<String>);

/// A whole file as one line (its chunks joined; None without pings) and the stream's
/// findings (`warnings`, then `reader_warnings`): read once where the processing parameters
/// all precede the first ping ([`GsfLineStream::open_speculative`]), else, and where the
/// speculative read fails (so that errors come in [`GsfLineStream::open`]'s order), after a
/// full first pass.
pub fn read_whole(path: &Path, positions_only: bool) -> Result<WholeLine, GsfError> {
    // None where the stream asked to be read again.
    let read = |stream: GsfLineStream| -> Result<Option<WholeLine>, GsfError> {
        let mut stream = if positions_only { stream.positions_only() } else { stream };
        let mut line: Option<Line> = None;
        while let Some(chunk) = stream.next_chunk(usize::MAX)? {
            match line.as_mut() {
                Some(l) => l.append(&chunk.line),
                None => line = Some(chunk.line),
            }
        }
        if stream.restart_needed() {
            return Ok(None);
        }
        Ok(Some((line, stream.warnings().iter().chain(stream.reader_warnings()).cloned().collect())))
    };
    if let Ok(Some(whole)) = GsfLineStream::open_speculative(path).and_then(read) {
        return Ok(whole);
    }
    read(GsfLineStream::open(path)?)?.ok_or_else(|| GsfError::Edit {
        file: path.display().to_string(),
        detail: "a read after a full first pass asked to start again".into(),
    })
}
