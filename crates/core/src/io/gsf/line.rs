//! GSF ↔ [`Line`]: where GSF's conventions meet the engine's (`crate::geometry`).
//!
//! Reading a file ([`line_from_gsf`]), one line ping per ping record:
//!
//! * Attitude: the ping header's roll and pitch (0.01°) in radians. GSF's roll is positive
//!   when the starboard side goes down and its pitch positive bow up (spec 3.6.7.3–4), the
//!   signs of `geometry`. The header holds the MRU's measurement: when mrualign corrects a
//!   file it records the α it applied to the beams in `APPLIED_MRU_HEADING` and leaves the
//!   headers and attitude records as recorded, so a file whose `APPLIED_MRU_HEADING` is a
//!   is read with the vessel attitude `vessel_from_mru(header, a)`, the attitude its beams
//!   now agree with (an `UNKNWN` or absent value counts as 0, with a warning for `UNKNWN`).
//! * Heave: GSF's is positive when the vessel moves down (3.4); the line's is positive up.
//! * Depth: the header's depth corrector (dynamic draft) and tide corrector (the GPS tide
//!   corrector when ping flag bit 13 says vertical control is by GPS) have been added to
//!   every depth (4.3.4.1, table 4-3, appendix C.1); they are taken off, so that the line's
//!   depth is relative to the transducer's reference as `geometry::back_compute` expects.
//!   A corrector holding its fill value (99.99) counts as 0, with a warning.
//! * Lever arm: `APPLIED_TRANSDUCER_OFFSET − APPLIED_MRU_OFFSET` (ship frame of 3.4: x
//!   forward, y starboard, z down; the first transducer where two are given; an unknown MRU
//!   offset counts as 0). An unknown transducer offset gives a zero lever arm and a warning:
//!   `--lever` then says what the sonar applied.
//! * Validity: a beam is invalid (never used, never changed) when its beam flag has bit 0
//!   set ("ignore", 4.3.4.15), its ping's flag has bit 0 set (4.3.4.1), or its ping's
//!   header roll, pitch or heave holds the fill value 99.0, or a roll or pitch beyond ±90° or
//!   a heave beyond ±50 m (the largest values of the 2-byte fields, 327.67, are spikes seen
//!   in real files).
//! * Pings without a depth or across-track array are in the line with no beams; a missing
//!   along-track array reads as zeros and is not written back.
//! * Beam angles are made positive to starboard (the line's convention): GSF does not fix
//!   their sign and Kongsberg writes them positive to port, so they are negated where they
//!   run against the across-track distances over the file.
//!
//! Writing a line back ([`line_edits`], [`correct`], [`inject`]) changes only the depth,
//! across-track and along-track subrecords of ping records (re-encoded with the file's
//! scale factors and field sizes), plus what each function says. A value that no longer
//! fits its field is an error naming the ping and beam ([`GsfError::ValueOutOfRange`]): the
//! scale factors are never widened, because a correction of a fraction of a degree moves
//! beams by far less than the headroom real files carry, and a file whose stored integers
//! are unchanged except where the beams moved is easier to audit than one with new scale
//! factors.

pub use super::convert::parse_offset_triplet;
use super::convert::{applied_alpha, wrap_deg, LineBuilder, LineParams, ParameterSource};
use super::convert::{APPLIED_MRU_HEADING, APPLIED_TRANSDUCER_OFFSET};
use super::write::{encode, AttitudeEdit, Edits, PingAttitudeEdit, PingEdit};
use super::{format_angle_param, GsfError, GsfFile, Loc, Ping};
use crate::correct::inject_line;
use crate::correct::{correct_line, Correction};
use crate::geometry::{mru_from_vessel, vessel_from_mru, RollPitch};
use crate::survey::Line;
use crate::survey::MotionRecord;

/// A GSF file read as a line, with what it takes to write the line back.
#[derive(Debug, Clone)]
pub struct GsfLine {
    pub line: Line,
    /// Per ping: metres the file added to every depth (depth corrector plus tide or GPS tide
    /// corrector), taken off in `line`.
    pub vertical_offset_m: Vec<f64>,
    /// Per ping: whether the header's roll, pitch or heave held a fill value.
    pub attitude_fill: Vec<bool>,
    /// The α that `APPLIED_MRU_HEADING` says was applied to the beams, degrees in (−180, 180].
    pub applied_alpha_deg: f64,
    /// `APPLIED_MRU_OFFSET` (0 where unknown), to write a lever arm back as a transducer offset.
    pub mru_offset_m: [f64; 3],
    /// Whether the file's beam angles were negated (see the module comment).
    pub beam_angle_negated: bool,
    /// Findings, each naming the file and, where one applies, the record.
    pub warnings: Vec<String>,
}

fn format_offset_triplet(v: [f64; 3]) -> String {
    format!("{:+06.2},{:+06.2},{:+06.2}", v[0], v[1], v[2])
}

/// Rounds to 0.01: the resolution of GSF's angle and offset parameters.
pub(crate) fn round_centi(v: f64) -> f64 {
    (v * 100.0).round() / 100.0
}

impl ParameterSource for GsfFile {
    fn name(&self) -> String {
        GsfFile::name(self)
    }
    fn parameter(&self, key: &str) -> Option<&str> {
        GsfFile::parameter(self, key)
    }
    fn parameter_loc(&self, key: &str) -> Loc {
        let pr = self.processing_parameter_records.iter().rev().find(|r| r.params.iter().any(|p| p.key == key));
        let record = pr.map_or(0, |r| r.record);
        Loc { file: self.name(), record, offset: self.records.get(record).map_or(0, |r| r.offset) }
    }
}

/// Reads a parsed GSF file as a line (conventions: see the module comment).
pub fn line_from_gsf(file: &GsfFile) -> Result<GsfLine, GsfError> {
    let name = file.name();
    let params = LineParams::read(file)?;
    let mut built = LineBuilder::new(&name, params.applied_alpha_deg.to_radians(), true);
    let with_beams = |p: &&Ping| p.depth.is_some() && p.across_track.is_some();
    built.reserve(file.pings.len(), file.pings.iter().filter(with_beams).map(|p| usize::from(p.number_beams)).sum());
    for (i, p) in file.pings.iter().enumerate() {
        built.push(p, i, file.records.get(p.record).map_or(0, |r| r.offset));
    }
    let mut warnings = params.warnings;
    warnings.append(&mut built.warnings);
    built.tally.warnings(&name, &mut warnings);
    let mut beams = built.beams;
    // Beam angles positive to starboard: negate them when they run against across-track.
    let mut beam_angle_negated = false;
    if let Some(angles) = beams.beam_angle_deg.as_mut() {
        let dot: f64 = (0..angles.len()).filter(|&j| beams.valid[j]).map(|j| angles[j] * beams.across_m[j]).sum();
        if dot < 0.0 {
            angles.iter_mut().for_each(|a| *a = -*a);
            beam_angle_negated = true;
        }
    }
    let line = Line {
        name: line_name(&file.path, &name),
        lever_arm_m: params.lever_arm_m,
        applied_alpha_deg: params.applied_alpha_deg,
        pings: built.pings,
        ping_offsets: built.ping_offsets,
        beams,
    };
    line.validate_shape().map_err(|source| GsfError::Line {
        file: name.clone(),
        what: "the line\'s arrays do not fit together",
        source: Box::new(source),
    })?;
    Ok(GsfLine {
        line,
        vertical_offset_m: built.vertical_offset_m,
        attitude_fill: built.attitude_fill,
        applied_alpha_deg: params.applied_alpha_deg,
        mru_offset_m: params.mru_offset_m,
        beam_angle_negated,
        warnings,
    })
}

/// A line's name: the file's stem (`name` where the path has none).
pub(crate) fn line_name(path: &std::path::Path, name: &str) -> String {
    path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| name.to_string())
}

/// The ping edits that write `line` (a changed copy of `read.line`: same pings and beams)
/// back into `file`: depth (the vertical offset added again), across-track and, where the
/// file has it, along-track of every ping with beams. Invalid beams get the file's own
/// values, so they are re-encoded to the same bytes.
pub fn line_edits(file: &GsfFile, read: &GsfLine, line: &Line) -> Result<Vec<PingEdit>, GsfError> {
    if line.ping_offsets != read.line.ping_offsets {
        return Err(GsfError::Edit {
            file: file.name(),
            detail: format!(
                "the line has {} pings / {} beams, the file {} / {}",
                line.ping_count(),
                line.beam_count(),
                read.line.ping_count(),
                read.line.beam_count()
            ),
        });
    }
    let pings = file.pings.iter().enumerate();
    Ok(pings.filter_map(|(i, p)| ping_edit(p, i, line, i, read.vertical_offset_m[i])).collect())
}

/// The edit that writes ping `line_ping` of `line` back into `p`, the file's ping `ping`:
/// see [`edit_array`]. None for a ping without beams or beam arrays.
pub(crate) fn ping_edit(
    p: &Ping,
    ping: usize,
    line: &Line,
    line_ping: usize,
    vertical_offset_m: f64,
) -> Option<PingEdit> {
    if !is_edited(p, line, line_ping) {
        return None;
    }
    let pick = |array: usize| {
        let mut v = Vec::new();
        edit_array(p, line, line_ping, vertical_offset_m, array, &mut v).then_some(v)
    };
    Some(PingEdit { ping, depth_m: pick(0), across_m: pick(1), along_m: pick(2) })
}

/// Whether ping `p`, ping `line_ping` of `line`, is written back: it has beams, and depth
/// and across-track arrays.
fn is_edited(p: &Ping, line: &Line, line_ping: usize) -> bool {
    p.depth.is_some() && p.across_track.is_some() && !line.beam_range(line_ping).is_empty()
}

/// The values that write ping `line_ping` of `line` back into array `array` (0 depth, 1
/// across-track, 2 along-track) of `p`, into `out`: depth with `vertical_offset_m` (what the
/// file adds to its depths) added again; the file's own values for invalid beams, so that
/// they are re-encoded to the same bytes. False, `out` untouched, where the ping is not
/// written back or has no such array.
pub(crate) fn edit_array(
    p: &Ping,
    line: &Line,
    line_ping: usize,
    vertical_offset_m: f64,
    array: usize,
    out: &mut Vec<f64>,
) -> bool {
    let b = &line.beams;
    let (new, old, add) = match array {
        0 => (&b.depth_m, &p.depth, vertical_offset_m),
        1 => (&b.across_m, &p.across_track, 0.0),
        _ => (&b.along_m, &p.along_track, 0.0),
    };
    let (Some(old), true) = (old, is_edited(p, line, line_ping)) else { return false };
    out.clear();
    let r = line.beam_range(line_ping);
    // The ping's arrays and the line's ping hold the same beams (`LineBuilder::push`).
    debug_assert_eq!(old.len(), r.len());
    let (new, valid) = (&new[r.clone()], &b.valid[r]);
    out.extend(new.iter().zip(valid).zip(old).map(|((&n, &v), &o)| if v { n + add } else { o }));
    true
}

/// `line_edits` plus the lever arm parameter when one is given (rounded to the 0.01 m of the
/// parameter), encoded.
fn encode_line(
    file: &GsfFile,
    read: &GsfLine,
    line: &Line,
    mut edits: Edits,
    lever_arm_m: Option<[f64; 3]>,
) -> Result<Vec<u8>, GsfError> {
    edits.pings = line_edits(file, read, line)?;
    edits.params.extend(lever_arm_m.map(|l| lever_param(l, read.mru_offset_m)));
    edits.add_missing_params = true;
    edits.widen_offsets = true;
    encode(file, &edits)
}

/// The `APPLIED_TRANSDUCER_OFFSET` that says the sonar applied lever arm `l` from an MRU at
/// `mru_offset_m`.
fn lever_param(l: [f64; 3], mru_offset_m: [f64; 3]) -> (String, String) {
    let o = mru_offset_m;
    (APPLIED_TRANSDUCER_OFFSET.into(), format_offset_triplet([l[0] + o[0], l[1] + o[1], l[2] + o[2]]))
}

/// A lever arm rounded to the 0.01 m a GSF offset parameter holds.
fn round_lever(l: Option<[f64; 3]>) -> Option<[f64; 3]> {
    l.map(|l| l.map(round_centi))
}

/// What a correction applies and records, decided before any beam is read.
#[derive(Debug, Clone)]
pub(crate) struct CorrectionPlan {
    /// The correction of the beams: α and lever arm rounded as the parameters hold them.
    pub correction: Correction,
    /// What `APPLIED_MRU_HEADING` says after it.
    pub alpha_total_deg: f64,
    /// The processing parameters to set.
    pub params: Vec<(String, String)>,
}

/// The plan of [`correct`] for a file whose parameters are `src` and say `applied_alpha_deg`
/// and `mru_offset_m` (see there).
pub(crate) fn plan_correction(
    src: &impl ParameterSource,
    applied_alpha_deg: f64,
    mru_offset_m: [f64; 3],
    c: &Correction,
    force_reapply: bool,
) -> Result<CorrectionPlan, GsfError> {
    if applied_alpha_deg != 0.0 && !force_reapply {
        return Err(GsfError::AlreadyApplied {
            file: src.name(),
            applied: src.parameter(APPLIED_MRU_HEADING).unwrap_or_default().trim().to_string(),
            requested: c.alpha_deg,
        });
    }
    let alpha = round_centi(c.alpha_deg);
    let lever = round_lever(c.lever_arm_m);
    let total = wrap_deg(applied_alpha_deg + alpha);
    let mut params = Vec::new();
    if alpha != 0.0 {
        params.push((APPLIED_MRU_HEADING.into(), format_angle_param(total)));
    }
    params.extend(lever.map(|l| lever_param(l, mru_offset_m)));
    let correction = Correction { alpha_deg: alpha, lever_arm_m: lever, ..*c };
    Ok(CorrectionPlan { correction, alpha_total_deg: total, params })
}

/// What [`correct`] made of a file.
#[derive(Debug, Clone)]
pub struct CorrectedFile {
    pub bytes: Vec<u8>,
    /// The corrected line.
    pub line: Line,
    /// The α applied now (the one asked for, rounded to the 0.01° of `APPLIED_MRU_HEADING`).
    pub alpha_applied_deg: f64,
    /// What `APPLIED_MRU_HEADING` says now: the α applied before plus this one.
    pub alpha_total_deg: f64,
    pub warnings: Vec<String>,
}

/// Corrects a GSF file for an MRU turned by `c.alpha_deg`: every valid beam re-georeferenced
/// (`correct::correct_line`), `APPLIED_MRU_HEADING` set to the α now applied in all (written
/// only when this correction is not zero), `APPLIED_TRANSDUCER_OFFSET` to the lever arm when
/// one is given. The α is rounded to 0.01°, the resolution of the parameter, so that the file
/// says exactly what was applied; the lever arm likewise to 0.01 m. A file whose
/// `APPLIED_MRU_HEADING` is already non-zero is refused unless `force_reapply`, which
/// applies the new α on top (rotations about z add).
pub fn correct(file: &GsfFile, c: &Correction, force_reapply: bool) -> Result<CorrectedFile, GsfError> {
    let read = line_from_gsf(file)?;
    let plan = plan_correction(file, read.applied_alpha_deg, read.mru_offset_m, c, force_reapply)?;
    let fixed = correct_line(&read.line, &plan.correction).map_err(|source| GsfError::Line {
        file: file.name(),
        what: "cannot correct the line",
        source: Box::new(source),
    })?;
    let edits = Edits { params: plan.params, ..Default::default() };
    let bytes = encode_line(file, &read, &fixed, edits, None)?;
    Ok(CorrectedFile {
        bytes,
        line: fixed,
        alpha_applied_deg: plan.correction.alpha_deg,
        alpha_total_deg: plan.alpha_total_deg,
        warnings: read.warnings,
    })
}

/// What the sonar would have recorded had its MRU been turned by `alpha_deg` more, treating
/// the file as truth: the measured roll and pitch of the exact model
/// (`geometry::mru_from_vessel`) written into every ping header and attitude sample (0.01°;
/// fill samples and pings whose header holds fills are left alone), and every valid beam
/// re-georeferenced with the measured attitude at full precision (`correct::inject_line`), as a
/// sonar georeferences with its motion sensor's output and writes the header rounded.
/// (Georeferencing with the rounded header instead would put the rounding, up to 0.005° of
/// roll, into every corrected beam: first order in the rounding. This way the correction's
/// rotation differs from the exact one only by the rounding times α.)
/// `APPLIED_MRU_HEADING` is not changed: the sonar did not know. `lever_arm_m`: the lever arm
/// the sonar of the new file applied (default: the file's), written to
/// `APPLIED_TRANSDUCER_OFFSET` when given. Returns the file's bytes and the new line.
pub fn inject(file: &GsfFile, alpha_deg: f64, lever_arm_m: Option<[f64; 3]>) -> Result<(Vec<u8>, Line), GsfError> {
    let read = line_from_gsf(file)?;
    let a = read.applied_alpha_deg.to_radians();
    let turn = alpha_deg.to_radians();
    let lever = round_lever(lever_arm_m);
    let new = inject_line(&read.line, alpha_deg, lever).map_err(|source| GsfError::Line {
        file: file.name(),
        what: "the line\'s arrays do not fit together",
        source: Box::new(source),
    })?;
    let mut edits = Edits::default();
    for i in 0..new.ping_count() {
        if read.attitude_fill[i] {
            continue;
        }
        let h = mru_from_vessel(RollPitch::new(new.pings.roll[i], new.pings.pitch[i]), a);
        edits.ping_attitude.push(PingAttitudeEdit {
            ping: i,
            roll_deg: h.roll.to_degrees(),
            pitch_deg: h.pitch.to_degrees(),
        });
    }
    for (k, rec) in file.attitude.iter().enumerate() {
        let roll_pitch_deg = rec
            .samples
            .iter()
            .map(|s| {
                (!(s.roll_is_fill() || s.pitch_is_fill())).then(|| {
                    // Turning the MRU's axes by `turn` more composes with `a` (rotations about z).
                    let m = mru_from_vessel(RollPitch::from_deg(s.roll, s.pitch), turn);
                    (m.roll.to_degrees(), m.pitch.to_degrees())
                })
            })
            .collect();
        edits.attitude.push(AttitudeEdit { record: k, roll_pitch_deg });
    }
    let bytes = encode_line(file, &read, &new, edits, lever)?;
    Ok((bytes, new))
}

/// The file's attitude samples (id 12) as a series of vessel motion for a simulator: times
/// from the first sample, roll and pitch in radians (`APPLIED_MRU_HEADING` taken off, as for
/// the pings), heave positive up. Fill samples are skipped, as are samples whose time does
/// not increase; at least two samples must remain.
pub fn attitude_series(file: &GsfFile) -> Result<MotionRecord, GsfError> {
    let mut warnings = Vec::new();
    let a = applied_alpha(file, &mut warnings)?.to_radians();
    let mut s = MotionRecord::default();
    let mut t0 = None;
    for x in file.attitude_samples() {
        if x.is_fill() {
            continue;
        }
        let t = x.time - *t0.get_or_insert(x.time);
        if s.time_s.last().is_some_and(|&last| t <= last) {
            continue;
        }
        let v = vessel_from_mru(RollPitch::from_deg(x.roll, x.pitch), a);
        s.time_s.push(t);
        s.roll.push(v.roll);
        s.pitch.push(v.pitch);
        s.heave_m.push(-x.heave);
    }
    if s.time_s.len() < 2 {
        return Err(GsfError::Edit {
            file: file.name(),
            detail: format!("{} usable attitude samples: a replay needs at least two", s.time_s.len()),
        });
    }
    Ok(s)
}
