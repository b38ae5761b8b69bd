//! The first pass of a streamed file: every record framed (so a truncated file fails before
//! any output), the processing parameters gathered (the last value of a key wins, as
//! [`super::GsfFile::parameter`]), the attitude records checked, the pings counted. Ping
//! records are not decoded (only their headers, where the attitude is asked for) and their
//! checksums not summed here: the streaming pass does that. Memory: the parameters and, on
//! request, four numbers a ping.

use super::blocks::{RecordBlocks, RecordRef, Verify};
use super::convert::{attitude_is_fill, vessel_attitude, ParameterSource};
use super::ping::decode_ping_header;
use super::records::{decode_attitude, decode_processing_parameters};
use super::{header_record, no_records, record_id, GsfError, Loc, ProcessingParameterRecord};
use crate::mounting::AttitudeSeries;
use std::path::Path;

/// Bytes a first pass reads at a time.
const SCAN_BLOCK_BYTES: usize = 4 << 20;

/// Per ping, what the ping header says of the attitude: enough to interpolate the attitude
/// between pings (a latency correction) before the pings are read.
#[derive(Debug, Clone, Default)]
pub(crate) struct HeaderAttitudes {
    pub time_s: Vec<f64>,
    pub roll_deg: Vec<f64>,
    pub pitch_deg: Vec<f64>,
    pub fill: Vec<bool>,
}

impl HeaderAttitudes {
    /// The vessel attitude series of the line (`APPLIED_MRU_HEADING` α in radians), as
    /// `line_from_gsf` gives its pings.
    pub fn series(&self, alpha: f64, lever_arm_m: [f64; 3]) -> AttitudeSeries {
        let n = self.time_s.len();
        let (mut roll, mut pitch) = (Vec::with_capacity(n), Vec::with_capacity(n));
        for i in 0..n {
            let v = vessel_attitude(self.roll_deg[i], self.pitch_deg[i], self.fill[i], alpha);
            roll.push(v.roll);
            pitch.push(v.pitch);
        }
        AttitudeSeries { time_s: self.time_s.clone(), roll, pitch, lever_arm_m }
    }
}

/// What the first pass found.
#[derive(Debug, Clone)]
pub(crate) struct Scan {
    pub name: String,
    pub version_major: u32,
    pub ping_count: usize,
    /// Every processing parameters record, with its byte offset.
    pub parameter_records: Vec<(ProcessingParameterRecord, u64)>,
    /// The byte offset of the first ping record, where the pass reached one.
    pub first_ping_offset: Option<u64>,
    /// Present when asked for.
    pub attitudes: Option<HeaderAttitudes>,
    /// The reader's findings about the records read (as [`super::GsfFile::warnings`]).
    pub warnings: Vec<String>,
}

impl ParameterSource for Scan {
    fn name(&self) -> String {
        self.name.clone()
    }
    fn parameter(&self, key: &str) -> Option<&str> {
        let mut params = self.parameter_records.iter().rev().flat_map(|(r, _)| r.params.iter().rev());
        params.find(|p| p.key == key).map(|p| p.value.as_str())
    }
    fn parameter_loc(&self, key: &str) -> Loc {
        let found = self.parameter_records.iter().rev().find(|(r, _)| r.params.iter().any(|p| p.key == key));
        let (record, offset) = found.map_or((0, 0), |(r, o)| (r.record, *o));
        Loc { file: self.name.clone(), record, offset }
    }
}

/// Keeps the first error of a record; the pass goes on to frame the rest of the file.
fn keep(first: &mut Option<GsfError>, r: Result<(), GsfError>) {
    if let Err(e) = r {
        first.get_or_insert(e);
    }
}

/// How far a first pass reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Extent {
    WholeFile,
    /// Up to the first ping record (not counted): what precedes the pings, usually all the
    /// processing parameters.
    UntilFirstPing,
}

/// What a first pass gathers record by record: [`scan`] over a file, or a stream that reads
/// the records after those [`Extent::UntilFirstPing`] read (`stream.rs`, speculative).
#[derive(Debug)]
pub(crate) struct Scanner {
    s: Scan,
    /// None before the first record; Some(None) after a first record that is no header.
    major: Option<Option<u32>>,
    first_error: Option<GsfError>,
    warnings: Vec<String>,
}

impl Scanner {
    pub fn new(name: &str, keep_attitudes: bool) -> Scanner {
        Scanner {
            s: Scan {
                name: name.to_string(),
                version_major: 0,
                ping_count: 0,
                parameter_records: Vec::new(),
                first_ping_offset: None,
                attitudes: keep_attitudes.then(HeaderAttitudes::default),
                warnings: Vec::new(),
            },
            major: None,
            first_error: None,
            warnings: Vec::new(),
        }
    }

    /// The framing's findings of a block, before those of its records.
    pub fn framing(&mut self, framing: &mut Vec<String>) {
        self.warnings.append(framing);
    }

    /// One record of a block whose bytes are `bytes`.
    pub fn record(&mut self, rec: &RecordRef, bytes: &[u8]) {
        let Scanner { s, major, first_error, warnings } = self;
        let name = s.name.as_str();
        let ctx = rec.ctx(name);
        let body = rec.body(bytes);
        let major = *major.get_or_insert_with(|| {
            let header = header_record(rec.record_id(), body, name);
            header.map(|(_, m, _)| m).map_err(|e| first_error.get_or_insert(e)).ok()
        });
        let Some(major) = major else {
            return; // framing only, after an error in the header
        };
        match rec.record_id() {
            record_id::HEADER if rec.index > 0 => warnings.push(format!("{}: a second header record", ctx.loc())),
            record_id::SWATH_BATHYMETRY_PING => {
                s.ping_count += 1;
                s.first_ping_offset.get_or_insert(rec.offset);
                if let Some(a) = s.attitudes.as_mut() {
                    keep(
                        first_error,
                        decode_ping_header(body, &ctx, major).map(|h| {
                            a.time_s.push(h.time);
                            a.roll_deg.push(h.roll);
                            a.pitch_deg.push(h.pitch);
                            a.fill.push(attitude_is_fill(h.roll, h.pitch, h.heave));
                        }),
                    );
                }
            }
            record_id::PROCESSING_PARAMETERS => keep(
                first_error,
                decode_processing_parameters(body, &ctx, warnings).map(|p| s.parameter_records.push((p, rec.offset))),
            ),
            record_id::ATTITUDE => keep(first_error, decode_attitude(body, &ctx, warnings).map(drop)),
            _ => {}
        }
    }

    /// Errors of the framing come first (the caller's), then the first error in the records.
    pub fn finish(self) -> Result<Scan, GsfError> {
        let Scanner { mut s, major, first_error, warnings } = self;
        let Some(major) = major else {
            return Err(no_records(&s.name));
        };
        if let Some(e) = first_error {
            return Err(e);
        }
        s.version_major = major.unwrap_or(0);
        s.warnings = warnings;
        Ok(s)
    }
}

/// Reads `path` (named `name` in messages) once. Errors of the framing come first, as in
/// [`super::read`]; then the first error in the records read (header, processing
/// parameters, attitude, ping headers).
pub(crate) fn scan(path: &Path, name: &str, keep_attitudes: bool, extent: Extent) -> Result<Scan, GsfError> {
    let mut blocks = RecordBlocks::open(path, name, SCAN_BLOCK_BYTES, Verify::AllButPings)?;
    let mut scanner = Scanner::new(name, keep_attitudes);
    let mut reuse = None;
    let mut framing = Vec::new();
    'blocks: while let Some(block) = blocks.next_block(&mut framing, reuse.take())? {
        // Up to the first ping the framing is left to the pass that follows, which reads on.
        if extent == Extent::WholeFile {
            scanner.framing(&mut framing);
        }
        framing.clear();
        for rec in &block.records {
            if extent == Extent::UntilFirstPing && rec.is_ping() {
                break 'blocks;
            }
            scanner.record(rec, &block.bytes);
        }
        reuse = Some(block.bytes);
    }
    scanner.finish()
}
