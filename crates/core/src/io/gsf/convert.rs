//! One GSF ping into a line's ping and beams, in the conventions of `line.rs` (heave sign,
//! depth correctors off, flags → valid, `APPLIED_MRU_HEADING` taken into the attitude), and
//! the processing parameters those conventions need. [`super::line_from_gsf`] runs it over a
//! whole file and the stream over each chunk: one piece of code, so the two cannot drift.

use super::{fill, is_fill, GsfError, Loc, Ping};
use crate::geometry::{vessel_from_mru, RollPitch};
use crate::survey::{Beams, Pings};

/// Ping flag bit 0: the ping is not to be used (4.3.4.1, appendix C.1).
const PING_IGNORE: u16 = 0x0001;
/// Ping flag bit 13: the GPS tide corrector, not the tide corrector, was added to the depths.
const PING_GPS_VERTICAL_CONTROL: u16 = 0x2000;
/// Beam flag bit 0: the beam is not to be used (4.3.4.15, appendix C.2).
const BEAM_IGNORE: u8 = 0x01;

pub const APPLIED_MRU_HEADING: &str = "APPLIED_MRU_HEADING";
pub const APPLIED_TRANSDUCER_OFFSET: &str = "APPLIED_TRANSDUCER_OFFSET";
pub const APPLIED_MRU_OFFSET: &str = "APPLIED_MRU_OFFSET";

/// Where processing parameters come from: a parsed file or the stream's first pass.
pub(crate) trait ParameterSource {
    /// The file name used in messages.
    fn name(&self) -> String;
    /// The value of the last processing parameter with this key.
    fn parameter(&self, key: &str) -> Option<&str>;
    /// Where that parameter is (its record), for messages.
    fn parameter_loc(&self, key: &str) -> Loc;
}

/// Three comma-separated numbers of an offset parameter (`+06.19,+01.80,+06.86`; spaces
/// ignored; only the first three of six); None for `UNKNWN` or anything else.
pub fn parse_offset_triplet(value: &str) -> Option<[f64; 3]> {
    let cleaned: String = value.chars().filter(|c| !c.is_whitespace()).collect();
    let mut it = cleaned.split(',').map(|s| s.parse::<f64>().ok().filter(|v| v.is_finite()));
    Some([it.next()??, it.next()??, it.next()??])
}

/// An angle into (−180, 180] degrees (heading offsets are written as +359.88 for −0.12).
pub(crate) fn wrap_deg(a: f64) -> f64 {
    crate::geometry::wrap_angle(a, 360.0)
}

/// The α of `APPLIED_MRU_HEADING`, degrees (0 when absent or `UNKNWN`, with a warning for
/// `UNKNWN`).
pub(crate) fn applied_alpha(src: &impl ParameterSource, warnings: &mut Vec<String>) -> Result<f64, GsfError> {
    let Some(text) = src.parameter(APPLIED_MRU_HEADING) else {
        return Ok(0.0);
    };
    let t = text.trim();
    if t.starts_with("UNKNWN") {
        warnings.push(format!(
            "{}: {APPLIED_MRU_HEADING}={t}: taken as 0 (no heading offset of the MRU applied)",
            src.parameter_loc(APPLIED_MRU_HEADING)
        ));
        return Ok(0.0);
    }
    match t.parse::<f64>() {
        Ok(a) if a.is_finite() => Ok(wrap_deg(a)),
        _ => Err(GsfError::Invalid {
            loc: src.parameter_loc(APPLIED_MRU_HEADING),
            field: APPLIED_MRU_HEADING.into(),
            detail: format!("'{t}' is not an angle in degrees"),
        }),
    }
}

/// What the processing parameters say about a whole line: known before its first ping.
#[derive(Debug, Clone)]
pub(crate) struct LineParams {
    /// `APPLIED_MRU_HEADING`, degrees in (−180, 180].
    pub applied_alpha_deg: f64,
    /// `APPLIED_MRU_OFFSET` (0 where unknown).
    pub mru_offset_m: [f64; 3],
    /// `APPLIED_TRANSDUCER_OFFSET − APPLIED_MRU_OFFSET` (0 where unknown).
    pub lever_arm_m: [f64; 3],
    /// The findings, in the order `line_from_gsf` reports them.
    pub warnings: Vec<String>,
}

impl LineParams {
    pub fn read(src: &impl ParameterSource) -> Result<LineParams, GsfError> {
        let mut warnings = Vec::new();
        let applied_alpha_deg = applied_alpha(src, &mut warnings)?;
        let mru_offset_m = src.parameter(APPLIED_MRU_OFFSET).and_then(parse_offset_triplet).unwrap_or([0.0; 3]);
        let lever_arm_m = match src.parameter(APPLIED_TRANSDUCER_OFFSET).and_then(parse_offset_triplet) {
            Some(t) => [t[0] - mru_offset_m[0], t[1] - mru_offset_m[1], t[2] - mru_offset_m[2]],
            None => {
                warnings.push(format!(
                    "{}: no known {APPLIED_TRANSDUCER_OFFSET}: lever arm MRU → transducer taken as 0,0,0 \
                     (give the one the sonar applied with --lever)",
                    src.name()
                ));
                [0.0; 3]
            }
        };
        Ok(LineParams { applied_alpha_deg, mru_offset_m, lever_arm_m, warnings })
    }
}

/// Whether a ping header's roll, pitch or heave holds a fill value.
pub(crate) fn attitude_is_fill(roll_deg: f64, pitch_deg: f64, heave_m: f64) -> bool {
    is_fill(roll_deg, fill::ROLL)
        || is_fill(pitch_deg, fill::PITCH)
        || is_fill(heave_m, fill::HEAVE)
        || attitude_impossible(roll_deg, pitch_deg, heave_m).is_some()
}

/// A header roll or pitch beyond ±90° (the 2-byte fields reach ±327.67°) or a heave beyond
/// ±50 m (screen.rs): the field and its value. Such a ping is used as a fill one is, and its
/// attitude must be judged here, before the applied α turns it into angles that look real.
pub(crate) fn attitude_impossible(
    roll_deg: f64,
    pitch_deg: f64,
    heave_m: f64,
) -> Option<(&'static str, f64, &'static str)> {
    use crate::screen::{MAX_ATTITUDE_DEG, MAX_HEAVE_M};
    if !(roll_deg.abs() <= MAX_ATTITUDE_DEG) {
        Some(("roll", roll_deg, "°"))
    } else if !(pitch_deg.abs() <= MAX_ATTITUDE_DEG) {
        Some(("pitch", pitch_deg, "°"))
    } else if !(heave_m.abs() <= MAX_HEAVE_M) {
        Some(("heave", heave_m, " m"))
    } else {
        None
    }
}

/// The vessel attitude of a ping header's roll and pitch (degrees, the MRU's measurement)
/// under the applied α (radians); a header with fills counts as level.
pub(crate) fn vessel_attitude(roll_deg: f64, pitch_deg: f64, fill: bool, alpha: f64) -> RollPitch {
    let (roll, pitch) = if fill { (0.0, 0.0) } else { (roll_deg, pitch_deg) };
    vessel_from_mru(RollPitch::from_deg(roll, pitch), alpha)
}

/// What the conversion counted over pings, for the summary warnings of a whole line.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct Tally {
    pub pings: usize,
    /// Pings without a depth or across-track array, and the first of them (ping, record).
    pub no_arrays: usize,
    pub first_no_arrays: Option<(usize, usize)>,
    /// Depth or tide correctors holding their fill value.
    pub fill_correctors: usize,
}

impl Tally {
    /// Adds the counts of later pings.
    pub fn add(&mut self, later: &Tally) {
        self.pings += later.pings;
        self.no_arrays += later.no_arrays;
        self.first_no_arrays = self.first_no_arrays.or(later.first_no_arrays);
        self.fill_correctors += later.fill_correctors;
    }

    /// The summary warnings of a line of these pings.
    pub fn warnings(&self, name: &str, out: &mut Vec<String>) {
        if let Some((ping, record)) = self.first_no_arrays {
            out.push(format!(
                "{name}: {} of {} pings have no depth or across-track array and no beams (first: ping {ping}, record {record})",
                self.no_arrays, self.pings
            ));
        }
        if self.fill_correctors > 0 {
            out.push(format!(
                "{name}: {} depth or tide correctors hold their fill value 99.99: taken as 0",
                self.fill_correctors
            ));
        }
    }
}

/// Pings converted one after another into the per-ping and per-beam arrays of a line.
#[derive(Debug)]
pub(crate) struct LineBuilder {
    name: String,
    /// The applied α, radians.
    alpha: f64,
    pub pings: Pings,
    pub ping_offsets: Vec<usize>,
    pub beams: Beams,
    pub vertical_offset_m: Vec<f64>,
    pub attitude_fill: Vec<bool>,
    pub tally: Tally,
    /// Per-ping findings, in ping order.
    pub warnings: Vec<String>,
}

impl LineBuilder {
    /// `keep_beam_angles`: collect the beam angles as recorded (the line's sign convention is
    /// settled over the whole line, by the caller).
    pub fn new(name: &str, alpha: f64, keep_beam_angles: bool) -> Self {
        LineBuilder {
            name: name.to_string(),
            alpha,
            pings: Pings { latitude_deg: Some(Vec::new()), longitude_deg: Some(Vec::new()), ..Default::default() },
            ping_offsets: vec![0],
            beams: Beams {
                beam_angle_deg: keep_beam_angles.then(Vec::new),
                travel_time_s: Some(Vec::new()),
                ..Default::default()
            },
            vertical_offset_m: Vec::new(),
            attitude_fill: Vec::new(),
            tally: Tally::default(),
            warnings: Vec::new(),
        }
    }

    /// Room for `pings` pings of `beams` beams in all.
    pub fn reserve(&mut self, pings: usize, beams: usize) {
        let p = &mut self.pings;
        for v in [&mut p.time_s, &mut p.roll, &mut p.pitch, &mut p.heave_m, &mut p.heading] {
            v.reserve(pings);
        }
        for v in [p.latitude_deg.as_mut(), p.longitude_deg.as_mut()].into_iter().flatten() {
            v.reserve(pings);
        }
        self.vertical_offset_m.reserve(pings);
        self.attitude_fill.reserve(pings);
        self.ping_offsets.reserve(pings);
        let b = &mut self.beams;
        for v in [&mut b.along_m, &mut b.across_m, &mut b.depth_m] {
            v.reserve(beams);
        }
        b.valid.reserve(beams);
        for v in [b.beam_angle_deg.as_mut(), b.travel_time_s.as_mut()].into_iter().flatten() {
            v.reserve(beams);
        }
    }

    /// Adds ping `ping_index` of the file, whose record starts at byte `record_offset`.
    pub fn push(&mut self, p: &Ping, ping_index: usize, record_offset: u64) {
        let att_fill = attitude_is_fill(p.roll, p.pitch, p.heave);
        if att_fill {
            let loc = Loc { file: self.name.clone(), record: p.record, offset: record_offset };
            self.warnings.push(match attitude_impossible(p.roll, p.pitch, p.heave) {
                Some((field, value, unit)) => format!(
                    "{loc}: ping {ping_index}: {field} {value}{unit} in the header is beyond what a ship does: its beams are not used"
                ),
                None => format!(
                    "{loc}: ping {ping_index}: the header's roll, pitch or heave holds the fill value 99.0: its beams are not used"
                ),
            });
        }
        let heave = if att_fill { 0.0 } else { p.heave };
        let vessel = vessel_attitude(p.roll, p.pitch, att_fill, self.alpha);
        let pings = &mut self.pings;
        pings.time_s.push(p.time);
        pings.roll.push(vessel.roll);
        pings.pitch.push(vessel.pitch);
        pings.heave_m.push(-heave);
        pings.heading.push(if is_fill(p.heading, fill::HEADING) { 0.0 } else { p.heading.to_radians() });
        if let (Some(lat), Some(lon)) = (pings.latitude_deg.as_mut(), pings.longitude_deg.as_mut()) {
            lat.push(p.latitude);
            lon.push(p.longitude);
        }
        self.attitude_fill.push(att_fill);
        self.tally.pings += 1;

        let fills = &mut self.tally.fill_correctors;
        let mut corrector = |v: f64, f: f64| {
            if is_fill(v, f) {
                *fills += 1;
                0.0
            } else {
                v
            }
        };
        let draft = corrector(p.depth_corrector, fill::DEPTH_CORRECTOR);
        let tide = if p.ping_flags & PING_GPS_VERTICAL_CONTROL != 0 {
            corrector(p.gps_tide_corrector.unwrap_or(0.0), fill::TIDE_CORRECTOR)
        } else {
            corrector(p.tide_corrector, fill::TIDE_CORRECTOR)
        };
        let offset = draft + tide;
        self.vertical_offset_m.push(offset);

        let beams = &mut self.beams;
        let (Some(depth), Some(across)) = (&p.depth, &p.across_track) else {
            self.tally.no_arrays += 1;
            self.tally.first_no_arrays.get_or_insert((ping_index, p.record));
            self.ping_offsets.push(beams.depth_m.len());
            return;
        };
        let ping_ok = p.ping_flags & PING_IGNORE == 0 && !att_fill;
        // Decoded arrays hold one value per beam; a shorter one (a hand-made ping) leaves
        // the line out of shape, which `Line::validate_shape` reports.
        let n = usize::from(p.number_beams);
        beams.depth_m.extend(depth.iter().take(n).map(|d| d - offset));
        beams.across_m.extend(across.iter().take(n));
        match &p.along_track {
            Some(a) => beams.along_m.extend(a.iter().take(n)),
            None => beams.along_m.resize(beams.along_m.len() + n, 0.0),
        }
        match &p.beam_flags {
            Some(f) => beams.valid.extend(f.iter().take(n).map(|&f| ping_ok && f & BEAM_IGNORE == 0)),
            None => beams.valid.resize(beams.valid.len() + n, ping_ok),
        }
        for (dst, src) in [(&mut beams.beam_angle_deg, &p.beam_angle), (&mut beams.travel_time_s, &p.travel_time)] {
            match (dst.as_mut(), src) {
                (Some(d), Some(s)) => d.extend_from_slice(s),
                _ => *dst = None,
            }
        }
        self.ping_offsets.push(beams.depth_m.len());
    }

    /// Appends the pings of `later`, converted after these.
    pub fn append(&mut self, mut later: LineBuilder) {
        let p = &mut self.pings;
        let q = &mut later.pings;
        for (a, b) in [
            (&mut p.time_s, &mut q.time_s),
            (&mut p.roll, &mut q.roll),
            (&mut p.pitch, &mut q.pitch),
            (&mut p.heave_m, &mut q.heave_m),
            (&mut p.heading, &mut q.heading),
        ] {
            a.append(b);
        }
        for (a, b) in [(&mut p.latitude_deg, &mut q.latitude_deg), (&mut p.longitude_deg, &mut q.longitude_deg)] {
            append_optional(a, b);
        }
        let shift = self.beams.depth_m.len();
        self.ping_offsets.extend(later.ping_offsets.iter().skip(1).map(|o| o + shift));
        let b = &mut self.beams;
        let c = &mut later.beams;
        for (x, y) in
            [(&mut b.along_m, &mut c.along_m), (&mut b.across_m, &mut c.across_m), (&mut b.depth_m, &mut c.depth_m)]
        {
            x.append(y);
        }
        b.valid.append(&mut c.valid);
        for (x, y) in [(&mut b.beam_angle_deg, &mut c.beam_angle_deg), (&mut b.travel_time_s, &mut c.travel_time_s)] {
            append_optional(x, y);
        }
        self.vertical_offset_m.append(&mut later.vertical_offset_m);
        self.attitude_fill.append(&mut later.attitude_fill);
        self.tally.add(&later.tally);
        self.warnings.append(&mut later.warnings);
    }
}

/// Concatenates two optional arrays: known only where both are.
fn append_optional(a: &mut Option<Vec<f64>>, b: &mut Option<Vec<f64>>) {
    match (a.as_mut(), b.as_mut()) {
        (Some(x), Some(y)) => x.append(y),
        _ => *a = None,
    }
}
