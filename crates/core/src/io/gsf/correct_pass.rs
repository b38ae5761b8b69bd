//! One pass of the streaming correction (`stream_correct.rs`) over a file: a thread reads
//! blocks of records and does what is sequential (the scale factors in force at each span of
//! pings, the processing parameters records rebuilt as `write::encode` rebuilds them), one
//! corrector thread per core corrects whole blocks, each its own (decoded and converted by
//! `batch.rs`, corrected by `correct::correct_part`, re-encoded in place by
//! `write::encode_array`), this one adds up their findings in the file's order, a thread
//! writes the blocks out in order, and another starts the disk writing what was written
//! (write-behind). Each stage hands the next one block at a time, and the blocks' buffers
//! go round, so memory holds a few blocks per core whatever the file's size.
//!
//! Correctors own whole blocks rather than sharing each block's spans (rayon over the spans
//! of one block at a time): the threads no longer meet at the end of every block, nor wait
//! for one another to wake.

use super::batch::{decode_span, spans, Conversion, Span, SPAN_PINGS};
use super::blocks::{Block, RecordBlocks, RecordRef, Verify};
use super::convert::{LineParams, Tally};
use super::line::{edit_array, CorrectionPlan};
use super::ping::{ArraySpec, Keep, ACROSS, ALONG, DEPTH};
use super::records::{decode_attitude, decode_processing_parameters};
use super::scan::Scan;
use super::stream::BLOCK_BYTES;
use super::widen::{find, ArrayNote, Tracker, Widened};
use super::write::{
    array_encoding, encode_array, has_scaled_array, new_parameter_record, parameter_map, rebuild_parameter_record,
    refresh_checksum, scale_entry, value_range, RecordAt,
};
use super::{record_id, GsfError, Ping, ScaleFactors};
use crate::correct::{correct_owned, correct_part};
use crate::mounting::AttitudeSeries;
use crate::survey::Line;
use std::collections::{BTreeMap, BTreeSet};
use std::io::Write;
use std::path::Path;
use std::sync::mpsc::{channel, sync_channel, Receiver, SyncSender};

/// The arrays a correction re-encodes, in the order `encode` handles them.
const ARRAYS: [ArraySpec; 3] = [DEPTH, ACROSS, ALONG];

/// Block buffers a pass holds beyond those of its correctors: one being read, one being
/// merged, one being written, and those waiting for the writer.
const BUFFERS: usize = WRITE_QUEUE + 3;

/// Block buffers each corrector holds: one waiting for it, one it corrects, one corrected.
const CORRECTOR_BUFFERS: usize = 3;

/// Blocks that may wait for the writer (some 24 MB): room for the writer to wait on the
/// disk's queue without holding up the correction.
const WRITE_QUEUE: usize = 12;

/// Bytes written between starts of their writeback (write-behind). The output is synced
/// before its rename anyway; on a 515 MB output that final sync took 0.23–0.25 s when it was
/// the only one, and 16 ms after syncs every 64 MiB (0.94 s → 0.85 s in all). A thread of
/// their own starts them, so that neither the writer nor the correction waits for the disk
/// (0.78 → 0.70 s and 0.80 → 0.76 s, medians of ten, against the writer syncing itself).
/// It only starts the writeback (`sync_file_range`): waiting for it (`fdatasync`) held the
/// writer up on the file system's locks, and writing past the page cache (`O_DIRECT`) left
/// the disk writing one request at a time; in the same rounds, 0.505 s against 0.530 and
/// 0.569 s (medians of nine).
const WRITE_BEHIND_BYTES: u64 = 64 << 20;

/// Why a pass stopped.
#[derive(Debug)]
pub(crate) enum Halt {
    Failed(GsfError),
    /// A speculative pass met a processing parameters record after the first ping: what it
    /// assumed of the parameters may not hold; the correction starts again from a full first
    /// pass.
    Restart,
}

impl From<GsfError> for Halt {
    fn from(e: GsfError) -> Self {
        Halt::Failed(e)
    }
}

/// Everything a pass needs.
pub(crate) struct Job<'a> {
    pub input: &'a Path,
    pub output: &'a Path,
    pub name: &'a str,
    /// The first pass; `speculative` where it read only what precedes the first ping.
    pub scan: &'a Scan,
    pub speculative: bool,
    pub params: &'a LineParams,
    pub plan: &'a CorrectionPlan,
    /// The whole line's attitude, for a latency.
    pub series: Option<&'a AttitudeSeries>,
    pub progress: &'a (dyn Fn(u64, u64) + Sync),
}

/// What one pass found.
#[derive(Debug, Default)]
pub(crate) struct Pass {
    pub tally: Tally,
    pub fill_depth_correctors: usize,
    pub valid_beams: usize,
    pub warnings: Vec<String>,
    pub reader_warnings: Vec<String>,
    /// Groups whose offsets must move (a second pass), by array; None where none must.
    pub widened: Option<[Vec<Widened>; 3]>,
}

/// The processing parameters a correction sets, as `encode` sets them.
struct ParameterEdits<'a> {
    map: BTreeMap<&'a str, &'a str>,
    /// Keys no record holds, appended to the last record (or to a new one after the header).
    missing: Vec<(&'a str, &'a str)>,
    last_record: Option<usize>,
}

impl<'a> ParameterEdits<'a> {
    fn new(name: &str, scan: &Scan, params: &'a [(String, String)]) -> Result<Self, GsfError> {
        let map = parameter_map(name, params)?;
        let held: BTreeSet<&str> =
            scan.parameter_records.iter().flat_map(|(r, _)| r.params.iter().map(|p| p.key.as_str())).collect();
        let missing = map.iter().filter(|(k, _)| !held.contains(**k)).map(|(k, v)| (*k, *v)).collect();
        Ok(ParameterEdits { map, missing, last_record: scan.parameter_records.last().map(|(r, _)| r.record) })
    }

    /// The bytes that replace record `rec` (data `body`, framed `bytes`), if any.
    fn replacement(&self, name: &str, rec: &RecordRef, bytes: &[u8]) -> Result<Option<Vec<u8>>, GsfError> {
        if self.map.is_empty() {
            return Ok(None);
        }
        let body = &bytes[rec.header_len..];
        if rec.record_id() == record_id::PROCESSING_PARAMETERS {
            let pr = decode_processing_parameters(body, &rec.ctx(name), &mut Vec::new())?;
            let append = if Some(rec.index) == self.last_record { &self.missing[..] } else { &[] };
            return rebuild_parameter_record(name, &pr, rec.id_word, &self.map, append, &mut BTreeSet::new());
        }
        if rec.index == 0 && self.last_record.is_none() && !self.missing.is_empty() {
            // After the header record, where readers look for it.
            let mut out = bytes.to_vec();
            out.extend(new_parameter_record(name, &self.missing, rec.header_len == 12)?);
            return Ok(Some(out));
        }
        Ok(None)
    }
}

/// Where the reader is: the scale factors in force and the next ping's index.
struct Position {
    table: ScaleFactors,
    next_ping: usize,
    seen_ping: bool,
}

/// A block read, with what is sequential done: its spans, each with the scale factors in
/// force at its start, and the new bytes of the records a correction replaces.
struct Prepared {
    block: Block,
    /// The reader's findings about its records.
    warnings: Vec<String>,
    spans: Vec<Span>,
    /// Where the walk over the scale factors failed (the spans end with that ping).
    walk_error: Option<GsfError>,
    /// Records replaced (index in the block, bytes).
    replaced: Vec<(usize, Vec<u8>)>,
}

/// A block corrected, and what its spans found.
struct Corrected {
    prepared: Prepared,
    outcomes: Vec<Result<SpanOutcome, GsfError>>,
}

/// What correcting one span found.
#[derive(Debug, Default)]
struct SpanOutcome {
    tally: Tally,
    fill_depth_correctors: usize,
    valid_beams: usize,
    warnings: Vec<String>,
    reader_warnings: Vec<String>,
    /// Per ping: its index and what its arrays contribute to their scale factor groups.
    notes: Vec<(usize, [ArrayNote; 3])>,
}

impl Job<'_> {
    pub fn write_error(&self, source: std::io::Error) -> GsfError {
        GsfError::Io { file: self.output.display().to_string(), source }
    }

    /// One pass over the file into `out`, with the offsets of `widened` moved. Reading,
    /// correcting and writing overlap: a thread reads blocks and prepares them (what is
    /// sequential: the scale factors in force at each span, the processing parameters
    /// records), correctors correct them, this one merges them in order, a thread writes
    /// them, each handing the next one block at a time.
    pub fn pass(&self, out: &mut std::fs::File, widened: &[Vec<Widened>; 3]) -> Result<Pass, Halt> {
        let edits = ParameterEdits::new(self.name, self.scan, &self.plan.params)?;
        let mut blocks = RecordBlocks::open(self.input, self.name, BLOCK_BYTES, Verify::All)?;
        let total = blocks.file_len();
        // The blocks' buffers go round, reader to writer and back: memory stays bounded
        // whatever the file's size, and the pages of a buffer are touched once.
        let correctors = rayon::current_num_threads().max(1);
        let (recycle, reusable) = channel::<Vec<u8>>();
        for _ in 0..BUFFERS + CORRECTOR_BUFFERS * correctors {
            let _ = recycle.send(Vec::new());
        }
        std::thread::scope(|scope| {
            // Block k goes to corrector k mod n and comes back from it in turn: the blocks stay
            // in order with no reordering, and the correctors never wait for each other.
            let (to_correct, from_reader): (Vec<_>, Vec<_>) =
                (0..correctors).map(|_| sync_channel::<Result<Prepared, Halt>>(1)).unzip();
            let (to_merge, corrected): (Vec<_>, Vec<_>) =
                (0..correctors).map(|_| sync_channel::<Result<Corrected, Halt>>(1)).unzip();
            let (write_tx, write_rx) = sync_channel::<Prepared>(WRITE_QUEUE);
            let edits = &edits;
            scope.spawn(move || {
                let mut at = Position { table: ScaleFactors::new(), next_ping: 0, seen_ping: false };
                for corrector in to_correct.iter().cycle() {
                    let Ok(buffer) = reusable.recv() else { break };
                    let read = self.prepare(&mut blocks, buffer, edits, &mut at).transpose();
                    let Some(read) = read else { break };
                    let stop = read.is_err();
                    if corrector.send(read).is_err() || stop {
                        break;
                    }
                }
            });
            for (blocks, done) in from_reader.into_iter().zip(to_merge) {
                scope.spawn(move || {
                    let mut scratch = Scratch::default();
                    for read in blocks {
                        let fixed = read.map(|mut p| {
                            let outcomes = self.correct_spans(&mut p.block, &p.spans, widened, &mut scratch);
                            Corrected { prepared: p, outcomes }
                        });
                        if done.send(fixed).is_err() {
                            break;
                        }
                    }
                });
            }
            // The writer hands the starts of writeback to a thread of their own: one may wait
            // for the disk's queue, and a writer that waited with it held up the blocks behind
            // it, and the correction.
            let out: &std::fs::File = out;
            let (behind_tx, behind_rx) = channel::<u64>();
            let syncer = scope.spawn(move || -> std::io::Result<()> {
                let mut started = 0u64;
                while let Ok(mut written) = behind_rx.recv() {
                    while let Ok(w) = behind_rx.try_recv() {
                        written = w; // one start covers every request so far
                    }
                    start_writeback(out, started..written)?;
                    started = written;
                }
                Ok(())
            });
            let writer = scope.spawn(move || -> Result<(), GsfError> {
                let (mut written, mut behind) = (0u64, 0u64);
                let mut sink = out;
                for p in write_rx {
                    write_block(&mut sink, &p.block, &p.replaced).map_err(|e| self.write_error(e))?;
                    written += p.block.bytes.len() as u64;
                    if written - behind >= WRITE_BEHIND_BYTES {
                        let _ = behind_tx.send(written);
                        behind = written;
                    }
                    (self.progress)(written.min(total), total);
                    let _ = recycle.send(p.block.bytes);
                }
                drop(behind_tx);
                syncer.join().unwrap_or_else(|panic| std::panic::resume_unwind(panic)).map_err(|e| self.write_error(e))
            });
            let merged = self.merge_blocks(&corrected, &write_tx, widened);
            drop((corrected, write_tx));
            let written = writer.join().unwrap_or_else(|panic| std::panic::resume_unwind(panic));
            let pass = merged?;
            written?;
            Ok(pass)
        })
    }

    /// The next block read into `buffer` and prepared; None at the end of the file. In a
    /// speculative pass it also checks the records after the first ping as the first pass
    /// would have.
    fn prepare(
        &self,
        blocks: &mut RecordBlocks,
        buffer: Vec<u8>,
        edits: &ParameterEdits,
        at: &mut Position,
    ) -> Result<Option<Prepared>, Halt> {
        let mut warnings = Vec::new();
        let Some(block) = blocks.next_block(&mut warnings, Some(buffer))? else { return Ok(None) };
        if !self.speculative {
            warnings.clear(); // the full first pass reported the framing
        }
        let mut replaced = Vec::new();
        for (k, rec) in block.records.iter().enumerate() {
            let bytes = &block.bytes[rec.start..rec.start + rec.len];
            if self.speculative && at.seen_ping {
                self.check_late_record(rec, bytes, &mut warnings)?;
            }
            at.seen_ping |= rec.is_ping();
            if let Some(r) = edits.replacement(self.name, rec, bytes)? {
                replaced.push((k, r));
            }
        }
        let records = 0..block.records.len();
        let major = self.scan.version_major;
        let (spans, walk_error) =
            spans(&block, records, self.name, major, &mut at.table, &mut at.next_ping, SPAN_PINGS);
        Ok(Some(Prepared { block, warnings, spans, walk_error, replaced }))
    }

    /// What the first pass checks of a record after the first ping, which a speculative one
    /// did not read: a processing parameters record restarts the correction.
    fn check_late_record(&self, rec: &RecordRef, bytes: &[u8], warnings: &mut Vec<String>) -> Result<(), Halt> {
        let ctx = rec.ctx(self.name);
        match rec.record_id() {
            record_id::PROCESSING_PARAMETERS => return Err(Halt::Restart),
            record_id::ATTITUDE => {
                decode_attitude(&bytes[rec.header_len..], &ctx, warnings)?;
            }
            record_id::HEADER => warnings.push(format!("{}: a second header record", ctx.loc())),
            _ => {}
        }
        Ok(())
    }

    /// The last stage of [`Job::pass`] before the writer: the blocks from `correctors` in
    /// turn, in the file's order, their findings added up, to `done`.
    fn merge_blocks(
        &self,
        correctors: &[Receiver<Result<Corrected, Halt>>],
        done: &SyncSender<Prepared>,
        widened: &[Vec<Widened>; 3],
    ) -> Result<Pass, Halt> {
        let mut trackers = ARRAYS.map(Tracker::new);
        let mut pass = Pass::default();
        for corrector in correctors.iter().cycle() {
            let Ok(fixed) = corrector.recv() else { break };
            let Corrected { prepared: mut p, outcomes } = fixed?;
            pass.reader_warnings.append(&mut p.warnings);
            for o in outcomes {
                let o = o?;
                pass.tally.add(&o.tally);
                pass.fill_depth_correctors += o.fill_depth_correctors;
                pass.valid_beams += o.valid_beams;
                pass.warnings.extend(o.warnings);
                pass.reader_warnings.extend(o.reader_warnings);
                for (ping, notes) in o.notes {
                    for (t, n) in trackers.iter_mut().zip(notes) {
                        t.note(ping, n);
                    }
                }
            }
            if let Some(e) = p.walk_error.take() {
                return Err(e.into());
            }
            if done.send(p).is_err() {
                // The writer stopped at an error, which `pass` reports.
                return Ok(pass);
            }
        }
        let [d, a, l] = trackers.map(|t| t.finish(pass.tally.pings));
        let found = [d?, a?, l?];
        if found.iter().any(|w| !w.is_empty()) {
            if widened.iter().any(|w| !w.is_empty()) {
                return Err(Halt::Failed(GsfError::Edit {
                    file: self.name.to_string(),
                    detail: "values still do not fit after the scale factor offsets were moved".into(),
                }));
            }
            pass.widened = Some(found);
        }
        Ok(pass)
    }

    /// Corrects the spans of a block in turn, each in its own part of the block's bytes, up
    /// to the first that fails.
    fn correct_spans(
        &self,
        block: &mut Block,
        found: &[Span],
        widened: &[Vec<Widened>; 3],
        scratch: &mut Scratch,
    ) -> Vec<Result<SpanOutcome, GsfError>> {
        let Block { bytes, records } = block;
        let mut outcomes = Vec::with_capacity(found.len());
        let mut rest: &mut [u8] = bytes;
        let mut at = 0usize;
        for s in found {
            let end = records[s.records.end - 1].start + records[s.records.end - 1].len;
            let (part, tail) = std::mem::take(&mut rest).split_at_mut(end - at);
            let outcome = self.correct_span(part, at, records, s, widened, scratch);
            let failed = outcome.is_err();
            outcomes.push(outcome);
            if failed {
                break;
            }
            (rest, at) = (tail, end);
        }
        outcomes
    }

    /// Decodes, corrects and re-encodes the pings of one span in `bytes` (the block's bytes
    /// from block offset `base` on).
    fn correct_span(
        &self,
        bytes: &mut [u8],
        base: usize,
        records: &[RecordRef],
        span: &Span,
        widened: &[Vec<Widened>; 3],
        scratch: &mut Scratch,
    ) -> Result<SpanOutcome, GsfError> {
        let c = Conversion {
            name: self.name,
            major: self.scan.version_major,
            alpha: self.params.applied_alpha_deg.to_radians(),
            keep_beam_angles: false,
            keep_pings: true,
            keep: Keep { other_arrays: false, raw: false },
        };
        let d = decode_span(bytes, base, records, span, &c, &mut scratch.pings)?;
        let b = d.line;
        let line = Line {
            name: String::new(),
            lever_arm_m: self.params.lever_arm_m,
            applied_alpha_deg: self.params.applied_alpha_deg,
            pings: b.pings,
            ping_offsets: b.ping_offsets,
            beams: b.beams,
        };
        let fixed = match self.series {
            Some(s) => correct_part(line, s, span.first_ping, &self.plan.correction),
            None => correct_owned(line, &self.plan.correction),
        }
        .map_err(|source| GsfError::Line {
            file: self.name.to_string(),
            what: "cannot correct the line",
            source: Box::new(source),
        })?;
        let mut out = SpanOutcome {
            tally: b.tally,
            fill_depth_correctors: d.fill_depth_correctors,
            valid_beams: fixed.valid_beam_count(),
            warnings: b.warnings,
            reader_warnings: d.warnings,
            notes: Vec::with_capacity(d.pings.len()),
        };
        let pings = records[span.records.clone()].iter().filter(|r| r.is_ping());
        let buffers = &mut scratch.values;
        for (k, (p, rec)) in d.pings.iter().zip(pings).enumerate() {
            let i = span.first_ping + k;
            let framed = &mut bytes[rec.start - base..rec.start - base + rec.len];
            let at = RecordAt { file: self.name, record: rec.index, header_len: rec.header_len };
            let mut touched = false;
            let mut notes: [ArrayNote; 3] = Default::default();
            for (s, spec) in ARRAYS.iter().enumerate() {
                let edited = edit_array(p, &fixed, k, b.vertical_offset_m[k], s, &mut buffers[s]);
                touched |= edited;
                let new = |s: usize| edited.then_some(&buffers[s][..]);
                let note = &mut notes[s];
                note.defines = scale_entry(p, rec.header_len, spec.id);
                note.member = has_scaled_array(p, spec.id).then(|| array_encoding(p, spec.id));
                let values = new(s).or_else(|| note.member.and(decoded(p, s)));
                note.range = values.map(value_range);
                match (find(&widened[s], i), values) {
                    (Some(w), Some(v)) if note.member.is_some() => {
                        encode_array(&at, p, i, framed, spec, v, Some(w.scale))?;
                        touched = true;
                    }
                    _ => {
                        if let Some(v) = new(s) {
                            note.failure = encode_array(&at, p, i, framed, spec, v, None).err().map(Box::new);
                        }
                    }
                }
                if let Some(w) = find(&widened[s], i).filter(|w| w.defining_ping == i) {
                    let pos = w.offset_word_at;
                    let word = framed.get_mut(pos..pos + 4).ok_or_else(|| GsfError::Edit {
                        file: self.name.to_string(),
                        detail: format!("ping {i}: scale factor outside the record"),
                    })?;
                    word.copy_from_slice(&w.scale.offset.to_be_bytes());
                    touched = true;
                }
            }
            if touched {
                refresh_checksum(rec.header_len == 12, framed);
            }
            out.notes.push((i, notes));
        }
        scratch.pings.extend(d.pings);
        Ok(out)
    }
}

/// What a corrector keeps from span to span: the allocations of the pings it decoded and
/// of the values it encodes.
#[derive(Default)]
struct Scratch {
    pings: Vec<Ping>,
    values: [Vec<f64>; 3],
}

/// The decoded values of array `s` (depth, across-track, along-track) of a ping.
fn decoded(p: &Ping, s: usize) -> Option<&[f64]> {
    [&p.depth, &p.across_track, &p.along_track][s].as_deref()
}

/// Starts the disk writing bytes `range` of `out` from the page cache, without waiting for it
/// (where the platform has no such call, syncs the file). A file system that does not take
/// the call is no error: the sync before the rename writes the file all the same.
fn start_writeback(out: &std::fs::File, range: std::ops::Range<u64>) -> std::io::Result<()> {
    #[cfg(target_os = "linux")]
    {
        use std::os::fd::AsRawFd;
        let (from, len) = (range.start as libc::off64_t, (range.end - range.start) as libc::off64_t);
        // SAFETY: a system call on a descriptor the File owns, with integer arguments only.
        if unsafe { libc::sync_file_range(out.as_raw_fd(), from, len, libc::SYNC_FILE_RANGE_WRITE) } != 0 {
            let e = std::io::Error::last_os_error();
            if !matches!(e.raw_os_error(), Some(libc::EINVAL | libc::ENOSYS | libc::ESPIPE | libc::EOPNOTSUPP)) {
                return Err(e);
            }
        }
        Ok(())
    }
    #[cfg(not(target_os = "linux"))]
    {
        let _ = range;
        out.sync_data()
    }
}

/// Bytes per `write` call. Measured on Linux 6.18 (ext4, page cache): 515 MB written in
/// calls of 64 KiB to 512 KiB took 0.17–0.2 s of system time, in calls of 1 MiB or 8 MiB
/// 0.9–1.2 s.
const WRITE_BYTES: usize = 256 << 10;

/// `write_all` in calls of [`WRITE_BYTES`].
fn write_in_pieces(out: &mut impl Write, bytes: &[u8]) -> std::io::Result<()> {
    bytes.chunks(WRITE_BYTES).try_for_each(|piece| out.write_all(piece))
}

/// Writes a block's records in order, `replaced` ones (by index in the block) by their new
/// bytes.
fn write_block(out: &mut impl Write, block: &Block, replaced: &[(usize, Vec<u8>)]) -> std::io::Result<()> {
    let mut from = 0usize;
    for (k, bytes) in replaced {
        let rec = &block.records[*k];
        write_in_pieces(out, &block.bytes[from..rec.start])?;
        out.write_all(bytes)?;
        from = rec.start + rec.len;
    }
    write_in_pieces(out, &block.bytes[from..])
}
