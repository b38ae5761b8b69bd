//! GSF (Generic Sensor Format) codec: reader and byte-preserving writer. This crate knows
//! GSF only; mrualign's line model and its corrections are in `mrualign-core`'s `io::gsf`.
//!
//! GSF is the multibeam exchange format of the US Naval Oceanographic Office.  This module
//! follows the "Generic Sensor Format Specification, version 03.06" (Leidos doc 98-16v,
//! 30 June 2014; the Markdown copy in github.com/schwehr/generic-sensor-format,
//! `doc/GSF_spec.md`), and, where the specification is silent or ambiguous, the behaviour of
//! libgsf (the reference C library; libgsf 3.09's decoding of the test files in
//! `shared/data/libgsf/*.json` is the oracle of the tests).  It is written by hand because no
//! maintained Rust GSF crate exists and libgsf is C, not packaged for Rust builds (and its
//! decoder allocates, keeps global per-file state and trusts sizes in the file).
//!
//! # What is decoded
//!
//! * Framing of every record (section 4.3.1): big-endian `u32` data size, `u32` identifier
//!   (bit 31 = checksum present, bits 22..30 reserved, bits 12..21 registry, bits 0..11 data
//!   type), the optional `u32` checksum, then the data, padded to four bytes.  The checksum is
//!   the wrapping `u32` sum of every data byte after the checksum word up to the end of the
//!   record, padding included (libgsf sums the padded size), and is verified on read.  Every
//!   record is kept as [`RawRecord`] with its byte offset, identifier and full framed bytes, so
//!   [`GsfFile::to_bytes`] gives the file back byte for byte.
//! * Header (id 1): the version string, e.g. `GSF-v03.07`.
//! * Swath bathymetry ping (id 2): the header (56 bytes for GSF major version >= 3, 42 bytes
//!   before: libgsf's rule; the specification says "prior to 3.01"), the scale factors
//!   subrecord (id 100) and the beam arrays depth (1), across track (2), along track (3),
//!   travel time (4), beam angle (5), beam flags (16) and beam angle forward (18).  Every
//!   subrecord, decoded or not (sensor specific >= 102, intensity series 21, unknown ids), is
//!   kept in [`Ping::subrecords`] with its raw bytes.  See [`Ping`] for units and signs.
//! * Attitude (id 12): base time and samples of (time offset, pitch, roll, heave, heading).
//! * Processing parameters (id 4): the `KEYWORD=VALUE` texts in order.
//! * Every other record (SVP, comment, history, summary, ...) is kept raw.
//!
//! # Public API
//!
//! * [`read`]`(path)` / [`parse`]`(bytes, name)` -> [`GsfFile`] (records, pings, attitude,
//!   processing parameters, warnings).
//! * [`blocks`]: a file of any size read a block of records at a time, each record framed and
//!   its checksum verified; [`ping`]'s decoders then decode one ping from its record.
//! * [`dump_json`]`(&file)`: a `serde_json::Value` shaped like libgsf's JSON in
//!   `shared/data/libgsf/` (`file`, `records`, `pings`, `attitude`).
//! * [`encode_with_edits`]`(&file, &[PingEdit], &[(key, value)])`: new file bytes where only
//!   the depth / across-track / along-track values of the edited pings and the values of the
//!   named processing parameters change.
//! * [`encode`]`(&file, &`[`Edits`]`)`: the same, and also the roll and pitch of ping headers
//!   and attitude samples, processing parameters added where the file lacks them, and
//!   scale-factor offsets moved where new beam values no longer fit their field ([`widen`]).
//! * [`checksum`] and [`frame_record`]: the record checksum and framing (used by the writer,
//!   public for tests and tools).
//!
//! What a file means to mrualign (a line of beams in its conventions, a correction written
//! back record by record, a file written through a temporary file and a rename) is the
//! library's `io::gsf` (crates/core), which re-exports this crate.
//!
//! # Fill values
//!
//! Values are decoded exactly as stored; GSF's "null" conventions (libgsf's `GSF_NULL_*`,
//! e.g. 99.0 for pitch/roll/heave and 361.0 for heading in attitude samples, 99.99 for the
//! depth corrector) are not
//! replaced.  Test them with [`is_fill`] and the constants in [`fill`], or with
//! [`AttitudeSample::is_fill`] and [`Ping::fill_fields`].  The parser also adds one entry to
//! [`GsfFile::warnings`] for every attitude record holding fill samples, naming the record.

use serde::Serialize;
use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};

pub mod blocks;
pub mod dump;
pub mod ping;
pub mod records;
pub mod widen;
pub mod write;

pub use dump::dump_json;
pub use ping::EncodeError;
pub use records::{checksum, frame_record};
pub use write::{encode, encode_with_edits, format_angle_param, AttitudeEdit, Edits, PingAttitudeEdit, PingEdit};

/// Record identifiers of Appendix A.1 (registry 0).
pub mod record_id {
    pub const HEADER: u32 = 1;
    pub const SWATH_BATHYMETRY_PING: u32 = 2;
    pub const SOUND_VELOCITY_PROFILE: u32 = 3;
    pub const PROCESSING_PARAMETERS: u32 = 4;
    pub const SENSOR_PARAMETERS: u32 = 5;
    pub const COMMENT: u32 = 6;
    pub const HISTORY: u32 = 7;
    pub const NAVIGATION_ERROR: u32 = 8;
    pub const SWATH_BATHY_SUMMARY: u32 = 9;
    pub const SINGLE_BEAM_SOUNDING: u32 = 10;
    pub const HV_NAVIGATION_ERROR: u32 = 11;
    pub const ATTITUDE: u32 = 12;
}

/// Swath bathymetry ping subrecord identifiers of Appendix A.2 used by this module.
pub mod subrecord_id {
    pub const DEPTH: u8 = 1;
    pub const ACROSS_TRACK: u8 = 2;
    pub const ALONG_TRACK: u8 = 3;
    pub const TRAVEL_TIME: u8 = 4;
    pub const BEAM_ANGLE: u8 = 5;
    pub const BEAM_FLAGS: u8 = 16;
    pub const BEAM_ANGLE_FORWARD: u8 = 18;
    pub const INTENSITY_SERIES: u8 = 21;
    pub const SCALE_FACTORS: u8 = 100;
}

/// GSF "null" values (libgsf `GSF_NULL_*`), in physical units.
pub mod fill {
    pub const LATITUDE: f64 = 91.0;
    pub const LONGITUDE: f64 = 181.0;
    pub const HEADING: f64 = 361.0;
    pub const COURSE: f64 = 361.0;
    pub const SPEED: f64 = 99.0;
    pub const PITCH: f64 = 99.0;
    pub const ROLL: f64 = 99.0;
    pub const HEAVE: f64 = 99.0;
    pub const DEPTH_CORRECTOR: f64 = 99.99;
    pub const TIDE_CORRECTOR: f64 = 99.99;
    pub const HEIGHT: f64 = 9999.99;
    pub const SEPARATION: f64 = 9999.99;
}

/// True when `value` equals the fill value `fill` to within 1e-6 (all GSF fills are stored
/// exactly at 0.01 or 0.001 resolution, so this is exact for decoded values).
pub fn is_fill(value: f64, fill: f64) -> bool {
    (value - fill).abs() < 1e-6
}

/// Where an error happened: file name, record index (0-based, in file order) and the byte
/// offset of the start of that record in the file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Loc {
    pub file: String,
    pub record: usize,
    pub offset: u64,
}

impl fmt::Display for Loc {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: record {} (byte offset {})", self.file, self.record, self.offset)
    }
}

/// Errors of this module.  Every message names the file, and where one applies the record
/// index and byte offset ([`Loc`]) and the field.
#[derive(Debug, thiserror::Error)]
pub enum GsfError {
    #[error("{file}: I/O error: {source}")]
    Io {
        file: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{loc}: truncated file: field '{field}' needs {needed} bytes, only {available} left in the file")]
    Truncated { loc: Loc, field: String, needed: usize, available: usize },
    #[error("{loc}: bad checksum: stored {stored:#010x}, computed {computed:#010x} over {len} data bytes")]
    BadChecksum { loc: Loc, stored: u32, computed: u32, len: usize },
    #[error("{loc}: field '{field}': {detail} runs past the end of the record")]
    Overrun { loc: Loc, field: String, detail: String },
    #[error("{loc}: field '{field}': unknown scale-factor encoding: {detail}")]
    UnknownScaleEncoding { loc: Loc, field: String, detail: String },
    #[error("{loc}: field '{field}': {detail}")]
    Invalid { loc: Loc, field: String, detail: String },
    /// A value with no stored integer in its field; `no_offset_holds`: also after widening,
    /// no offset of the scale factor holds the group's values at this multiplier.
    #[error(
        "{file}: ping {ping} (record {record}), beam {beam}, field '{field}': {reason}{}",
        if *no_offset_holds { "; no offset of the scale factor holds the values at this multiplier" } else { "" }
    )]
    ValueOutOfRange {
        file: String,
        ping: usize,
        record: usize,
        beam: usize,
        field: String,
        #[source]
        reason: EncodeError,
        no_offset_holds: bool,
    },
    #[error("{file}: edit: {detail}")]
    Edit { file: String, detail: String },
    /// An error of a layer above the codec about `file` (the line made of its pings, or a
    /// correction of them): what failed, and its cause.
    #[error("{file}: {what}: {source}")]
    Line {
        file: String,
        what: &'static str,
        #[source]
        source: Box<dyn std::error::Error + Send + Sync + 'static>,
    },
    #[error(
        "{file}: APPLIED_MRU_HEADING={applied}: an MRU heading offset has already been applied to this file's beams; \
         applying {requested}° as well needs --force-reapply (the file then records the sum)"
    )]
    AlreadyApplied { file: String, applied: String, requested: f64 },
}

impl GsfError {
    /// The record index the error refers to, where it refers to one.
    pub fn record(&self) -> Option<usize> {
        match self {
            GsfError::Truncated { loc, .. }
            | GsfError::BadChecksum { loc, .. }
            | GsfError::Overrun { loc, .. }
            | GsfError::UnknownScaleEncoding { loc, .. }
            | GsfError::Invalid { loc, .. } => Some(loc.record),
            GsfError::ValueOutOfRange { record, .. } => Some(*record),
            GsfError::Io { .. } | GsfError::Edit { .. } | GsfError::Line { .. } | GsfError::AlreadyApplied { .. } => {
                None
            }
        }
    }
}

/// One record exactly as it is in the file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RawRecord {
    /// Position of the record in the file (0-based).
    pub index: usize,
    /// Byte offset of the record's first byte (its size word) in the file.
    pub offset: u64,
    /// The full identifier word: checksum flag, reserved bits, registry and data type.
    pub id_word: u32,
    /// The data size from the size word (padding included).
    pub data_size: u32,
    /// The stored checksum, when the checksum flag is set (already verified).
    pub checksum: Option<u32>,
    /// The framed record: size word, identifier word, optional checksum, data.
    pub bytes: Vec<u8>,
}

impl RawRecord {
    /// Registry and data type (the low 22 bits of the identifier); equals the data type for
    /// the standard records of registry 0.
    pub fn record_id(&self) -> u32 {
        self.id_word & 0x003F_FFFF
    }
    pub fn data_type(&self) -> u32 {
        self.id_word & 0x0FFF
    }
    pub fn registry(&self) -> u32 {
        (self.id_word >> 12) & 0x03FF
    }
    pub fn has_checksum(&self) -> bool {
        self.id_word & 0x8000_0000 != 0
    }
    /// Length of the size, identifier and checksum words: 8 or 12.
    pub fn header_len(&self) -> usize {
        if self.has_checksum() {
            12
        } else {
            8
        }
    }
    /// The data portion (after the checksum word, padding included).
    pub fn body(&self) -> &[u8] {
        self.bytes.get(self.header_len()..).unwrap_or(&[])
    }
}

/// One scale factor entry of a ping's scale factors subrecord (section 4.3.4.2): stored value
/// = (physical value + offset) * multiplier, i.e. physical = stored / multiplier - offset.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct ScaleFactor {
    /// High nibble: field size (0x00 default, 0x10 one, 0x20 two, 0x40 four bytes); low
    /// nibble: compression (none defined).
    pub compression_flag: u8,
    pub multiplier: u32,
    pub offset: i32,
}

impl ScaleFactor {
    /// Field size in bytes named by the high nibble; `Some(None)` for "default", `None` for
    /// a value the specification does not define.
    pub fn field_size(&self) -> Option<Option<u8>> {
        match self.compression_flag & 0xF0 {
            0x00 => Some(None),
            0x10 => Some(Some(1)),
            0x20 => Some(Some(2)),
            0x40 => Some(Some(4)),
            _ => None,
        }
    }
}

/// The scale factors in force for a ping, by array subrecord id.  A ping without a scale
/// factors subrecord uses the last ones seen; a subrecord replaces only the entries it lists
/// (libgsf keeps one table per file and overwrites the listed entries).
pub type ScaleFactors = BTreeMap<u8, ScaleFactor>;

/// One subrecord of a ping record.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Subrecord {
    pub id: u8,
    /// The 24-bit size from the subrecord identifier word.
    pub declared_size: u32,
    /// Offset of the subrecord's identifier word within the record data.
    pub header_offset: usize,
    /// Offset of the subrecord's content within the record data.
    pub content_offset: usize,
    /// Content length used.  Equals `declared_size` except for the intensity series (21),
    /// whose size libgsf writes including the 4-byte identifier word (content = size - 4).
    pub len: usize,
    /// For decoded scaled arrays: bytes per beam value (1, 2 or 4).
    pub bytes_per_value: Option<u8>,
    /// For decoded scaled arrays: the scale factor used.
    pub scale: Option<ScaleFactor>,
    /// The content bytes.
    #[serde(skip)]
    pub raw: Vec<u8>,
}

/// A swath bathymetry ping (record id 2).
///
/// Units and signs are those of the specification (section 3.4 and table 4-3): time in
/// seconds since 1970-01-01 UTC; latitude/longitude in degrees (north/east positive); heading
/// and course in degrees from true north; pitch and roll in degrees (roll positive starboard
/// down, pitch positive bow up); heave in metres **as GSF stores it, positive down** ("heave is
/// positive if the vessel moves below the mean or reference surface"); tide and depth
/// correctors in metres; speed in knots; height, separation and GPS tide corrector in metres
/// (GSF >= 3 only, `None` before).  Beam arrays are in physical units (depth positive down,
/// across track positive to starboard, along track positive forward, metres; travel time in
/// seconds; angles in degrees); the first beam is the outermost port beam.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Ping {
    /// Index of this ping's record in [`GsfFile::records`].
    pub record: usize,
    pub time_sec: u32,
    pub time_nsec: u32,
    /// `time_sec + time_nsec / 1e9`.
    pub time: f64,
    pub longitude: f64,
    pub latitude: f64,
    pub number_beams: u16,
    pub center_beam: u16,
    pub ping_flags: u16,
    pub reserved: u16,
    pub tide_corrector: f64,
    pub depth_corrector: f64,
    pub heading: f64,
    pub pitch: f64,
    pub roll: f64,
    pub heave: f64,
    pub course: f64,
    pub speed: f64,
    pub height: Option<f64>,
    pub separation: Option<f64>,
    pub gps_tide_corrector: Option<f64>,
    /// Whether this ping carries its own scale factors subrecord.
    pub has_scale_factors_subrecord: bool,
    /// The scale factors in force after this ping's subrecords were read.
    pub scale_factors: ScaleFactors,
    pub depth: Option<Vec<f64>>,
    pub across_track: Option<Vec<f64>>,
    pub along_track: Option<Vec<f64>>,
    pub travel_time: Option<Vec<f64>>,
    pub beam_angle: Option<Vec<f64>>,
    pub beam_angle_forward: Option<Vec<f64>>,
    pub beam_flags: Option<Vec<u8>>,
    /// Every subrecord in file order, including the decoded ones.
    pub subrecords: Vec<Subrecord>,
}

impl Ping {
    /// The first subrecord with this id.
    pub fn subrecord(&self, id: u8) -> Option<&Subrecord> {
        self.subrecords.iter().find(|s| s.id == id)
    }

    /// Names of the header fields that hold a GSF fill ("null") value.
    pub fn fill_fields(&self) -> Vec<&'static str> {
        let mut out = Vec::new();
        let checks = [
            ("latitude", self.latitude, fill::LATITUDE),
            ("longitude", self.longitude, fill::LONGITUDE),
            ("heading", self.heading, fill::HEADING),
            ("course", self.course, fill::COURSE),
            ("speed", self.speed, fill::SPEED),
            ("pitch", self.pitch, fill::PITCH),
            ("roll", self.roll, fill::ROLL),
            ("heave", self.heave, fill::HEAVE),
            ("depth_corrector", self.depth_corrector, fill::DEPTH_CORRECTOR),
            ("tide_corrector", self.tide_corrector, fill::TIDE_CORRECTOR),
        ];
        for (name, v, f) in checks {
            if is_fill(v, f) {
                out.push(name);
            }
        }
        let opt = [
            ("height", self.height, fill::HEIGHT),
            ("separation", self.separation, fill::SEPARATION),
            ("gps_tide_corrector", self.gps_tide_corrector, fill::TIDE_CORRECTOR),
        ];
        for (name, v, f) in opt {
            if v.is_some_and(|v| is_fill(v, f)) {
                out.push(name);
            }
        }
        out
    }
}

/// One attitude sample.  Pitch/roll/heading in degrees, heave in metres positive down.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct AttitudeSample {
    /// Offset from the record's base time, milliseconds (as stored).
    pub time_offset_ms: u16,
    /// Seconds since 1970.
    pub time: f64,
    pub pitch: f64,
    pub roll: f64,
    pub heave: f64,
    pub heading: f64,
}

impl AttitudeSample {
    pub fn pitch_is_fill(&self) -> bool {
        is_fill(self.pitch, fill::PITCH)
    }
    pub fn roll_is_fill(&self) -> bool {
        is_fill(self.roll, fill::ROLL)
    }
    pub fn heave_is_fill(&self) -> bool {
        is_fill(self.heave, fill::HEAVE)
    }
    pub fn heading_is_fill(&self) -> bool {
        is_fill(self.heading, fill::HEADING)
    }
    /// True when any of pitch, roll, heave or heading holds its fill value.
    pub fn is_fill(&self) -> bool {
        self.pitch_is_fill() || self.roll_is_fill() || self.heave_is_fill() || self.heading_is_fill()
    }
}

/// An attitude record (id 12).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AttitudeRecord {
    pub record: usize,
    pub base_sec: u32,
    pub base_nsec: u32,
    pub samples: Vec<AttitudeSample>,
}

/// One processing parameter text.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct ProcessingParameter {
    /// Text before the first '=' (the whole text when there is none).
    pub key: String,
    /// Text after the first '=', up to the first NUL.
    pub value: String,
    /// The stored text bytes (the size word's count, usually with a trailing NUL).
    #[serde(skip)]
    pub raw: Vec<u8>,
}

/// A processing parameters record (id 4).
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct ProcessingParameterRecord {
    pub record: usize,
    pub time_sec: u32,
    pub time_nsec: u32,
    pub params: Vec<ProcessingParameter>,
}

/// A parsed GSF file.
#[derive(Debug, Clone)]
pub struct GsfFile {
    pub path: PathBuf,
    /// The header record's text, e.g. `GSF-v03.07`.
    pub version: String,
    pub version_major: u32,
    pub version_minor: u32,
    /// Every record, in file order; concatenated they are the file.
    pub records: Vec<RawRecord>,
    pub pings: Vec<Ping>,
    pub attitude: Vec<AttitudeRecord>,
    pub processing_parameter_records: Vec<ProcessingParameterRecord>,
    /// All processing parameters of all id-4 records, in order, as (key, value).
    pub processing_parameters: Vec<(String, String)>,
    /// Non-fatal findings, each naming the record.
    pub warnings: Vec<String>,
}

impl GsfFile {
    /// The file's bytes (the concatenation of the records).
    pub fn to_bytes(&self) -> Vec<u8> {
        let n = self.records.iter().map(|r| r.bytes.len()).sum();
        let mut out = Vec::with_capacity(n);
        for r in &self.records {
            out.extend_from_slice(&r.bytes);
        }
        out
    }

    /// Number of records by [`RawRecord::record_id`].
    pub fn record_counts(&self) -> BTreeMap<u32, usize> {
        let mut m = BTreeMap::new();
        for r in &self.records {
            *m.entry(r.record_id()).or_insert(0) += 1;
        }
        m
    }

    /// The value of the last processing parameter with this key.
    pub fn parameter(&self, key: &str) -> Option<&str> {
        self.processing_parameters.iter().rev().find(|(k, _)| k == key).map(|(_, v)| v.as_str())
    }

    /// All attitude samples of all records, in file order.
    pub fn attitude_samples(&self) -> impl Iterator<Item = &AttitudeSample> + '_ {
        self.attitude.iter().flat_map(|a| a.samples.iter())
    }

    /// The file name used in messages.
    pub fn name(&self) -> String {
        self.path.display().to_string()
    }
}

/// Reads and parses a GSF file.
pub fn read(path: &Path) -> Result<GsfFile, GsfError> {
    let bytes = std::fs::read(path).map_err(|source| GsfError::Io { file: path.display().to_string(), source })?;
    let mut f = parse(&bytes, &path.display().to_string())?;
    f.path = path.to_path_buf();
    Ok(f)
}

/// The reader's finding about `count` of `pings` pings whose depth corrector holds its fill.
pub fn fill_corrector_warning(name: &str, count: usize, pings: usize) -> Option<String> {
    (count > 0).then(|| format!("{name}: {count} of {pings} pings hold the fill value 99.99 in depth_corrector"))
}

/// The error of a file without records.
pub fn no_records(name: &str) -> GsfError {
    GsfError::Invalid {
        loc: Loc { file: name.to_string(), record: 0, offset: 0 },
        field: "header record".into(),
        detail: "the file holds no records".into(),
    }
}

/// The version (text, major, minor) of a file whose first record has this id and data; an
/// error unless that record is the header.
pub fn header_record(id: u32, body: &[u8], name: &str) -> Result<(String, u32, u32), GsfError> {
    let loc0 = Loc { file: name.to_string(), record: 0, offset: 0 };
    if id != record_id::HEADER {
        return Err(GsfError::Invalid {
            loc: loc0,
            field: "header record".into(),
            detail: format!("the first record has id {id}, not the header record (id 1)"),
        });
    }
    records::decode_header(body, &loc0)
}

/// Parses GSF bytes; `name` is used in messages and as [`GsfFile::path`].
pub fn parse(bytes: &[u8], name: &str) -> Result<GsfFile, GsfError> {
    let mut warnings = Vec::new();
    let records = records::split_records(bytes, name, &mut warnings)?;
    let first = records.first().ok_or_else(|| no_records(name))?;
    let (version, major, minor) = header_record(first.record_id(), first.body(), name)?;

    let mut pings = Vec::new();
    let mut attitude = Vec::new();
    let mut pp_records = Vec::new();
    let mut scale = ScaleFactors::new();
    let mut last_scale_factors = Vec::new();
    let mut fill_corrector = 0usize;
    for rec in &records {
        let ctx = records::Ctx { file: name, record: rec.index, offset: rec.offset };
        match rec.record_id() {
            record_id::HEADER if rec.index > 0 => {
                warnings.push(format!("{}: a second header record", ctx.loc()));
            }
            record_id::SWATH_BATHYMETRY_PING => {
                let p = ping::decode_ping(rec.body(), &ctx, major, &mut scale, &mut last_scale_factors, &mut warnings)?;
                if is_fill(p.depth_corrector, fill::DEPTH_CORRECTOR) {
                    fill_corrector += 1;
                }
                pings.push(p);
            }
            record_id::PROCESSING_PARAMETERS => {
                pp_records.push(records::decode_processing_parameters(rec.body(), &ctx, &mut warnings)?);
            }
            record_id::ATTITUDE => {
                attitude.push(records::decode_attitude(rec.body(), &ctx, &mut warnings)?);
            }
            _ => {}
        }
    }
    warnings.extend(fill_corrector_warning(name, fill_corrector, pings.len()));
    let processing_parameters = pp_records
        .iter()
        .flat_map(|r: &ProcessingParameterRecord| r.params.iter())
        .map(|p| (p.key.clone(), p.value.clone()))
        .collect();
    Ok(GsfFile {
        path: PathBuf::from(name),
        version,
        version_major: major,
        version_minor: minor,
        records,
        pings,
        attitude,
        processing_parameter_records: pp_records,
        processing_parameters,
        warnings,
    })
}
