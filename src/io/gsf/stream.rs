//! A GSF file read as a line in chunks of pings, for files larger than memory.
//!
//! [`GsfLineStream::open`] makes a first pass (`scan.rs`): every record framed, the
//! processing parameters gathered, the pings counted, ping data not decoded. So the lever arm
//! and the applied α are known before the first ping, and a truncated file fails at once.
//! [`GsfLineStream::next_chunk`] then reads the file in blocks (`blocks.rs`) and converts its
//! pings with the code [`super::line_from_gsf`] uses (`convert.rs`), decoding spans of pings
//! in parallel (`batch.rs`). Memory holds one block of records (2 MiB) and one chunk.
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
use super::scan::{scan, Extent, Scan};
use super::{fill_corrector_warning, GsfError, ScaleFactors};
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
        let name = path.display().to_string();
        let scan = scan(path, &name, false, Extent::WholeFile)?;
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
        })
    }

    /// Lines of beam positions and flags only, for what needs no travel times (an
    /// estimate): their arrays are checked but not decoded.
    pub fn positions_only(mut self) -> GsfLineStream {
        self.other_arrays = false;
        self
    }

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
            if from == block.records.len() {
                let reuse = std::mem::take(&mut block.bytes);
                // The first pass reported the framing.
                match blocks.next_block(&mut Vec::new(), Some(reuse))? {
                    Some(b) => (*block, from) = (b, 0),
                    None => return Ok(None),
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
