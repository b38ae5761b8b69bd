//! ## Plain-text line format (v1)
//!
//! One survey line is one `.csv` file (UTF-8, LF or CRLF line ends), one row per beam,
//! cells separated by commas (no quoting: no cell holds a comma).
//!
//! **Metadata.** Optional lines starting with `#` may come before the header row:
//!
//! - `# mrualign line v1`: the format and its version (any other version is an error);
//! - `# name: <line name>`: the line's name (else the name is the file's stem);
//! - `# applied_mru_heading_deg: a`: the MRU heading offset already applied to the line's
//!   attitude and beams (else 0), as GSF's `APPLIED_MRU_HEADING`;
//! - `# lever_arm_m: dx,dy,dz`: the lever arm the sonar applied, from the MRU to the
//!   transducer, x forward, y starboard, z down, metres (else 0,0,0).
//!
//! Other `#` lines are ignored. Comment lines may appear only before the header; blank lines
//! are ignored anywhere.
//!
//! **Header row.** Column names, in any order, each at most once, spelled exactly:
//!
//! `ping,time_s,roll_deg,pitch_deg,heave_m,heading_deg,latitude_deg,longitude_deg,beam,along_m,across_m,depth_m,valid,beam_angle_deg,travel_time_s`
//!
//! | column | unit | required | when absent or empty |
//! | --- | --- | --- | --- |
//! | `ping` | ping number (any number) | yes | |
//! | `time_s` | seconds from any fixed epoch | yes | |
//! | `roll_deg` | degrees, positive starboard down | yes | |
//! | `pitch_deg` | degrees, positive bow up | yes | |
//! | `heave_m` | metres at the MRU, positive up | yes | |
//! | `heading_deg` | degrees clockwise from north | no | 0 |
//! | `latitude_deg`, `longitude_deg` | degrees | no | position not known |
//! | `beam` | beam number within the ping | no | informational: not read; written as the 0-based index |
//! | `along_m` | metres from the transducer, positive forward | no | 0 |
//! | `across_m` | metres from the transducer, positive to starboard | yes | |
//! | `depth_m` | metres, positive down (heave and induced heave removed) | yes | |
//! | `valid` | `1`/`0` or `true`/`false` | no | 1 (valid) |
//! | `beam_angle_deg` | degrees in the transducer frame, positive to starboard | no | not known |
//! | `travel_time_s` | two-way travel time, seconds | no | not known |
//!
//! Any other column name is an error.
//!
//! **Pings.** Consecutive rows with the same `ping` value are the beams of one ping, in
//! order. The per-ping columns (`time_s`, `roll_deg`, `pitch_deg`, `heave_m`, `heading_deg`,
//! `latitude_deg`, `longitude_deg`) must hold the same value on every row of a ping. A
//! `ping` value that reappears after another ping is an error. A file with a header and no
//! rows is a line with no pings.
//!
//! **Numbers.** Anything Rust's `f64` parser accepts (`12`, `-0.5`, `1e-3`); surrounding
//! spaces are ignored. NaN and infinities are errors. In an optional column an empty cell
//! means "not known"; such a column must be filled on every row or empty on every row (an
//! all-empty column is as if absent).
//!
//! **Writing.** Columns are written in the header order above; `latitude_deg`,
//! `longitude_deg`, `beam_angle_deg` and `travel_time_s` only when the line has them.
//! Distances and heave with 4 decimals (0.1 mm), angles with 6, times with 4, latitude and
//! longitude with 8, travel times with 7; `ping` and `beam` as 0-based indices. A ping with
//! no beams cannot be written; the lever arm is written in full (shortest round-trip form).
//!
//! Errors in a file name the file, the 1-based line number in the file and the column (or
//! metadata key); a file without a header row, and I/O errors, name the file.

use std::collections::HashSet;
use std::fmt::Write as _;
use std::fs;
use std::io::{self, BufWriter, Write};
use std::path::Path;

use crate::survey::{Beams, Line, Pings, ShapeError};

/// An error reading or writing a line in the text format.
#[derive(Debug, thiserror::Error)]
pub enum TextError {
    /// The file could not be read or written.
    #[error("{file}: {source}")]
    Io {
        file: String,
        #[source]
        source: io::Error,
    },
    /// A row, cell, header or metadata line is wrong. `row` is the 1-based line number in
    /// the file; `column` the column (or metadata key) at fault.
    #[error("{file}: line {row}, column `{column}`: {message}")]
    Parse { file: String, row: usize, column: String, message: String },
    /// The file holds no header row (it is empty or holds only comment and blank lines).
    #[error("{file}: no header row (the file is empty or holds only comment lines)")]
    NoHeader { file: String },
    /// The line cannot be written: its arrays do not fit together, or a value cannot be
    /// written in this format.
    #[error("{file}: cannot write the line: {reason}")]
    Unwritable {
        file: String,
        #[source]
        reason: Unwritable,
    },
}

/// Why a line cannot be written in the text format and read back.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Unwritable {
    /// The line's arrays do not fit together.
    #[error("{0}")]
    Shape(#[from] ShapeError),
    /// The name would end the `# name:` line.
    #[error("the line's name holds a line break")]
    NameLineBreak,
    #[error("lever_arm_m {lever_arm_m:?} holds a value that is not finite")]
    LeverArmNotFinite { lever_arm_m: [f64; 3] },
    /// The format holds one row per beam: a ping without beams has none.
    #[error("ping {ping} has no beams (the text format holds one row per beam)")]
    PingWithoutBeams { ping: usize },
    /// A value of `array` (a line's array: `time_s`, `depth_m`, …) that is NaN or infinite.
    #[error("{array}[{index}] is {value}, not finite")]
    NotFinite { array: &'static str, index: usize, value: f64 },
}

/// Column names, in the order they are written.
const COLUMNS: [&str; 15] = [
    "ping",
    "time_s",
    "roll_deg",
    "pitch_deg",
    "heave_m",
    "heading_deg",
    "latitude_deg",
    "longitude_deg",
    "beam",
    "along_m",
    "across_m",
    "depth_m",
    "valid",
    "beam_angle_deg",
    "travel_time_s",
];

const PING: usize = 0;
const TIME: usize = 1;
const ROLL: usize = 2;
const PITCH: usize = 3;
const HEAVE: usize = 4;
const HEADING: usize = 5;
const LAT: usize = 6;
const LON: usize = 7;
const ALONG: usize = 9;
const ACROSS: usize = 10;
const DEPTH: usize = 11;
const VALID: usize = 12;
const ANGLE: usize = 13;
const TRAVEL: usize = 14;

const REQUIRED: [usize; 7] = [PING, TIME, ROLL, PITCH, HEAVE, ACROSS, DEPTH];
/// Columns that hold one value per ping.
const PER_PING: [usize; 7] = [TIME, ROLL, PITCH, HEAVE, HEADING, LAT, LON];
/// Optional columns: filled on every row or empty on every row.
const OPTIONAL: [usize; 7] = [HEADING, LAT, LON, ALONG, VALID, ANGLE, TRAVEL];

/// Reads a line from a file in the text format.
pub fn read_line(path: &Path) -> Result<Line, TextError> {
    let file = path.display().to_string();
    let text = fs::read_to_string(path).map_err(|source| TextError::Io { file: file.clone(), source })?;
    parse_line(&text, &file)
}

/// Parses a line in the text format. `file_name` names the file in errors, and its stem is
/// the line's name unless a `# name:` line gives one.
pub fn parse_line(text: &str, file_name: &str) -> Result<Line, TextError> {
    Parser { file: file_name, presence: [None; 15] }.parse(text)
}

/// Writes a line to `path` in the text format, atomically: the text goes to a temporary
/// file in the same directory, which is then renamed over `path`. On any error no file is
/// left behind and an existing file at `path` is unchanged.
pub fn write_line(path: &Path, line: &Line) -> Result<(), TextError> {
    let file = path.display().to_string();
    check_writable(line).map_err(|reason| TextError::Unwritable { file: file.clone(), reason })?;
    let io_err = |source| TextError::Io { file: file.clone(), source };
    super::write_atomic_with(path, |out| format_line(line, out)).map_err(io_err)
}

/// Formats a line in the text format. Fails with [`io::ErrorKind::InvalidInput`] when the
/// line's shape check fails or a value cannot be written (see [`write_line`]).
pub fn format_line(line: &Line, out: &mut impl Write) -> io::Result<()> {
    check_writable(line).map_err(|reason| io::Error::new(io::ErrorKind::InvalidInput, reason))?;
    let mut w = BufWriter::with_capacity(1 << 16, out);
    writeln!(w, "# mrualign line v1")?;
    if !line.name.is_empty() {
        writeln!(w, "# name: {}", line.name)?;
    }
    let [dx, dy, dz] = line.lever_arm_m;
    writeln!(w, "# lever_arm_m: {dx},{dy},{dz}")?;
    if line.applied_alpha_deg != 0.0 {
        writeln!(w, "# applied_mru_heading_deg: {}", line.applied_alpha_deg)?;
    }

    let p = &line.pings;
    let b = &line.beams;
    let header: Vec<&str> = COLUMNS
        .iter()
        .copied()
        .filter(|&c| match c {
            "latitude_deg" => p.latitude_deg.is_some(),
            "longitude_deg" => p.longitude_deg.is_some(),
            "beam_angle_deg" => b.beam_angle_deg.is_some(),
            "travel_time_s" => b.travel_time_s.is_some(),
            _ => true,
        })
        .collect();
    writeln!(w, "{}", header.join(","))?;

    let mut prefix = String::with_capacity(128);
    let mut row = String::with_capacity(128);
    for i in 0..line.ping_count() {
        prefix.clear();
        // Writing to a String cannot fail.
        let _ = write!(
            prefix,
            "{i},{:.4},{:.6},{:.6},{:.4},{:.6}",
            p.time_s[i],
            p.roll[i].to_degrees(),
            p.pitch[i].to_degrees(),
            p.heave_m[i],
            p.heading[i].to_degrees()
        );
        if let Some(lat) = &p.latitude_deg {
            let _ = write!(prefix, ",{:.8}", lat[i]);
        }
        if let Some(lon) = &p.longitude_deg {
            let _ = write!(prefix, ",{:.8}", lon[i]);
        }
        for (k, j) in line.beam_range(i).enumerate() {
            row.clear();
            row.push_str(&prefix);
            let _ = write!(
                row,
                ",{k},{:.4},{:.4},{:.4},{}",
                b.along_m[j],
                b.across_m[j],
                b.depth_m[j],
                if b.valid[j] { 1 } else { 0 }
            );
            if let Some(a) = &b.beam_angle_deg {
                let _ = write!(row, ",{:.6}", a[j]);
            }
            if let Some(t) = &b.travel_time_s {
                let _ = write!(row, ",{:.7}", t[j]);
            }
            row.push('\n');
            w.write_all(row.as_bytes())?;
        }
    }
    w.flush()
}

/// Checks that `line` can be written and read back: shape, finite values, no ping without
/// beams, a name on one line.
fn check_writable(line: &Line) -> Result<(), Unwritable> {
    line.validate_shape()?;
    if line.name.contains(['\n', '\r']) {
        return Err(Unwritable::NameLineBreak);
    }
    if line.lever_arm_m.iter().any(|v| !v.is_finite()) {
        return Err(Unwritable::LeverArmNotFinite { lever_arm_m: line.lever_arm_m });
    }
    if let Some(ping) = line.ping_offsets.windows(2).position(|w| w[0] == w[1]) {
        return Err(Unwritable::PingWithoutBeams { ping });
    }
    let p = &line.pings;
    let b = &line.beams;
    let arrays: [(&'static str, Option<&Vec<f64>>); 12] = [
        ("time_s", Some(&p.time_s)),
        ("roll", Some(&p.roll)),
        ("pitch", Some(&p.pitch)),
        ("heave_m", Some(&p.heave_m)),
        ("heading", Some(&p.heading)),
        ("latitude_deg", p.latitude_deg.as_ref()),
        ("longitude_deg", p.longitude_deg.as_ref()),
        ("along_m", Some(&b.along_m)),
        ("across_m", Some(&b.across_m)),
        ("depth_m", Some(&b.depth_m)),
        ("beam_angle_deg", b.beam_angle_deg.as_ref()),
        ("travel_time_s", b.travel_time_s.as_ref()),
    ];
    for (array, values) in arrays {
        if let Some(values) = values {
            if let Some(index) = values.iter().position(|v| !v.is_finite()) {
                return Err(Unwritable::NotFinite { array, index, value: values[index] });
            }
        }
    }
    Ok(())
}

struct Parser<'f> {
    file: &'f str,
    /// For each optional column: whether its first row had a value, and that row.
    presence: [Option<(bool, usize)>; 15],
}

/// The ping being read: its `ping` cell, first row and per-ping cells of that row.
struct Current<'t> {
    ping_text: &'t str,
    ping_value: f64,
    first_row: usize,
    cells: [&'t str; 15],
}

impl<'f> Parser<'f> {
    fn err(&self, row: usize, column: &str, message: impl Into<String>) -> TextError {
        TextError::Parse { file: self.file.to_string(), row, column: column.to_string(), message: message.into() }
    }

    fn number(&self, row: usize, col: usize, cell: &str) -> Result<f64, TextError> {
        if cell.is_empty() {
            return Err(self.err(row, COLUMNS[col], "empty cell in a required column"));
        }
        let v: f64 = cell.parse().map_err(|_| self.err(row, COLUMNS[col], format!("`{cell}` is not a number")))?;
        if !v.is_finite() {
            return Err(self.err(row, COLUMNS[col], format!("`{cell}` is not a finite number")));
        }
        Ok(v)
    }

    fn optional_number(&self, row: usize, col: usize, cell: &str) -> Result<Option<f64>, TextError> {
        if cell.is_empty() {
            Ok(None)
        } else {
            self.number(row, col, cell).map(Some)
        }
    }

    /// Records whether optional column `col` has a value on `row`; errors if an earlier row
    /// disagreed.
    fn presence(&mut self, row: usize, col: usize, filled: bool) -> Result<(), TextError> {
        match self.presence[col] {
            None => {
                self.presence[col] = Some((filled, row));
                Ok(())
            }
            Some((f, _)) if f == filled => Ok(()),
            Some((_, first)) => Err(self.err(
                row,
                COLUMNS[col],
                if filled {
                    format!("a value here, but the cell is empty on line {first}: the column must be filled on every row or on none")
                } else {
                    format!("empty here, but a value is given on line {first}: the column must be filled on every row or on none")
                },
            )),
        }
    }

    fn filled(&self, col: usize) -> bool {
        matches!(self.presence[col], Some((true, _)))
    }

    fn parse(mut self, text: &str) -> Result<Line, TextError> {
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        let mut rows = text
            .split('\n')
            .enumerate()
            .map(|(i, l)| (i + 1, l.strip_suffix('\r').unwrap_or(l)))
            .filter(|(_, l)| !l.trim().is_empty());

        // Metadata and header.
        let mut name: Option<String> = None;
        let mut lever_arm: Option<[f64; 3]> = None;
        let mut applied: Option<f64> = None;
        let (header_row, header) = loop {
            let Some((row, l)) = rows.next() else {
                return Err(TextError::NoHeader { file: self.file.to_string() });
            };
            let Some(comment) = l.trim_start().strip_prefix('#') else {
                break (row, l);
            };
            let comment = comment.trim();
            if let Some(version) = comment.strip_prefix("mrualign line") {
                let version = version.trim();
                if version != "v1" {
                    return Err(self.err(
                        row,
                        "version",
                        format!("unsupported format version `{version}` (this reads v1)"),
                    ));
                }
            } else if let Some((key, value)) = comment.split_once(':') {
                match key.trim() {
                    "name" => {
                        if name.is_some() {
                            return Err(self.err(row, "name", "a second `# name:` line"));
                        }
                        name = Some(value.trim().to_string());
                    }
                    "lever_arm_m" => {
                        if lever_arm.is_some() {
                            return Err(self.err(row, "lever_arm_m", "a second `# lever_arm_m:` line"));
                        }
                        lever_arm = Some(self.lever_arm(row, value)?);
                    }
                    "applied_mru_heading_deg" => {
                        let key = "applied_mru_heading_deg";
                        if applied.is_some() {
                            return Err(self.err(row, key, "a second `# applied_mru_heading_deg:` line"));
                        }
                        let v: f64 = value.trim().parse().map_err(|_| {
                            self.err(row, key, format!("`{}` is not a number", crate::io::shorten(value.trim())))
                        })?;
                        if !(v.is_finite() && v.abs() <= 45.0) {
                            return Err(self.err(row, key, format!("{v} is not an angle within ±45°")));
                        }
                        applied = Some(v);
                    }
                    _ => {}
                }
            }
        };

        // Header: cell position of each known column.
        let mut position: [Option<usize>; 15] = [None; 15];
        let mut n_cells = 0;
        for (k, name) in header.split(',').enumerate() {
            n_cells += 1;
            let name = name.trim();
            let Some(col) = COLUMNS.iter().position(|&c| c == name) else {
                let shown = if name.is_empty() { format!("(cell {})", k + 1) } else { name.to_string() };
                return Err(self.err(
                    header_row,
                    &shown,
                    format!("unknown column name (the columns are: {})", COLUMNS.join(",")),
                ));
            };
            if position[col].is_some() {
                return Err(self.err(header_row, name, "the column appears twice in the header"));
            }
            position[col] = Some(k);
        }
        for col in REQUIRED {
            if position[col].is_none() {
                return Err(self.err(header_row, COLUMNS[col], "required column missing from the header"));
            }
        }
        let present: Vec<usize> = (0..15).filter(|&c| position[c].is_some()).collect();
        let per_ping: Vec<usize> = PER_PING.iter().copied().filter(|&c| position[c].is_some()).collect();
        let optional: Vec<usize> = OPTIONAL.iter().copied().filter(|&c| position[c].is_some()).collect();
        let first_column = COLUMNS[(0..15).find(|&c| position[c] == Some(0)).unwrap_or(PING)];

        let mut pings = Pings::default();
        let mut lat = Vec::new();
        let mut lon = Vec::new();
        let mut beams = Beams::default();
        let mut angle = Vec::new();
        let mut travel = Vec::new();
        let mut ping_offsets = vec![0usize];
        let mut seen: HashSet<u64> = HashSet::new();
        let mut current: Option<Current> = None;
        let mut split: Vec<&str> = Vec::with_capacity(n_cells);

        for (row, l) in rows {
            if l.trim_start().starts_with('#') {
                return Err(self.err(
                    row,
                    first_column,
                    "a comment line after the header (comments may appear only before it)",
                ));
            }
            split.clear();
            split.extend(l.split(',').map(str::trim));
            if split.len() != n_cells {
                let column = if split.len() < n_cells {
                    COLUMNS[(0..15).find(|&c| position[c] == Some(split.len())).unwrap_or(PING)]
                } else {
                    COLUMNS[(0..15).find(|&c| position[c] == Some(n_cells - 1)).unwrap_or(PING)]
                };
                return Err(self.err(
                    row,
                    column,
                    format!("{} cells on this row, {n_cells} columns in the header (line {header_row})", split.len()),
                ));
            }
            let mut cells: [&str; 15] = [""; 15];
            for &c in &present {
                cells[c] = split[position[c].unwrap_or(0)];
            }
            for &c in &optional {
                self.presence(row, c, !cells[c].is_empty())?;
            }

            // Which ping this row belongs to.
            let ping_text = cells[PING];
            let same = match &current {
                Some(cur) if cur.ping_text == ping_text => true,
                Some(cur) => self.number(row, PING, ping_text)? == cur.ping_value,
                None => false,
            };
            if same {
                let cur = current.as_ref().expect("a current ping");
                for &c in &per_ping {
                    let (here, first) = (cells[c], cur.cells[c]);
                    if here == first {
                        continue;
                    }
                    let (a, b) = if REQUIRED.contains(&c) {
                        (Some(self.number(row, c, here)?), Some(self.number(cur.first_row, c, first)?))
                    } else {
                        (self.optional_number(row, c, here)?, self.optional_number(cur.first_row, c, first)?)
                    };
                    if a != b {
                        return Err(self.err(
                            row,
                            COLUMNS[c],
                            format!(
                                "`{here}` differs from `{first}` on line {} within ping `{}` (a per-ping value must be the same on every row of its ping)",
                                cur.first_row, cur.ping_text
                            ),
                        ));
                    }
                }
            } else {
                let value = self.number(row, PING, ping_text)?;
                let key = if value == 0.0 { 0 } else { value.to_bits() };
                if !seen.insert(key) {
                    return Err(self.err(
                        row,
                        "ping",
                        format!(
                            "ping `{ping_text}` appears again after another ping (rows of a ping must be consecutive)"
                        ),
                    ));
                }
                if current.is_some() {
                    ping_offsets.push(beams.depth_m.len());
                }
                pings.time_s.push(self.number(row, TIME, cells[TIME])?);
                pings.roll.push(self.number(row, ROLL, cells[ROLL])?.to_radians());
                pings.pitch.push(self.number(row, PITCH, cells[PITCH])?.to_radians());
                pings.heave_m.push(self.number(row, HEAVE, cells[HEAVE])?);
                let heading = self.optional_number(row, HEADING, cells[HEADING])?;
                pings.heading.push(heading.unwrap_or(0.0).to_radians());
                if let Some(v) = self.optional_number(row, LAT, cells[LAT])? {
                    lat.push(v);
                }
                if let Some(v) = self.optional_number(row, LON, cells[LON])? {
                    lon.push(v);
                }
                current = Some(Current { ping_text, ping_value: value, first_row: row, cells });
            }

            // The beam.
            let along = self.optional_number(row, ALONG, cells[ALONG])?;
            beams.along_m.push(along.unwrap_or(0.0));
            beams.across_m.push(self.number(row, ACROSS, cells[ACROSS])?);
            beams.depth_m.push(self.number(row, DEPTH, cells[DEPTH])?);
            let valid = match cells[VALID] {
                "" | "1" => true,
                "0" => false,
                s if s.eq_ignore_ascii_case("true") => true,
                s if s.eq_ignore_ascii_case("false") => false,
                s => return Err(self.err(row, "valid", format!("`{s}` is not 1, 0, true or false"))),
            };
            beams.valid.push(valid);
            if let Some(v) = self.optional_number(row, ANGLE, cells[ANGLE])? {
                angle.push(v);
            }
            if let Some(v) = self.optional_number(row, TRAVEL, cells[TRAVEL])? {
                travel.push(v);
            }
        }
        if current.is_some() {
            ping_offsets.push(beams.depth_m.len());
        }
        pings.latitude_deg = self.filled(LAT).then_some(lat);
        pings.longitude_deg = self.filled(LON).then_some(lon);
        beams.beam_angle_deg = self.filled(ANGLE).then_some(angle);
        beams.travel_time_s = self.filled(TRAVEL).then_some(travel);

        let name = match name {
            Some(n) if !n.is_empty() => n,
            _ => Path::new(self.file).file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default(),
        };
        let line = Line {
            name,
            lever_arm_m: lever_arm.unwrap_or([0.0; 3]),
            applied_alpha_deg: applied.unwrap_or(0.0),
            pings,
            ping_offsets,
            beams,
        };
        debug_assert_eq!(line.validate_shape(), Ok(()));
        Ok(line)
    }

    fn lever_arm(&self, row: usize, value: &str) -> Result<[f64; 3], TextError> {
        let parts: Vec<&str> = value.split(',').map(str::trim).collect();
        let bad = |m: String| self.err(row, "lever_arm_m", m);
        if parts.len() != 3 {
            return Err(bad(format!("`{}` is not three numbers dx,dy,dz", value.trim())));
        }
        let mut out = [0.0; 3];
        for (o, p) in out.iter_mut().zip(&parts) {
            let v: f64 = p.parse().map_err(|_| bad(format!("`{p}` is not a number")))?;
            if !v.is_finite() {
                return Err(bad(format!("`{p}` is not a finite number")));
            }
            *o = v;
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests;
