//! Kongsberg `.kmall` and `.all`: the files EM multibeam systems record, read into a
//! [`Line`]. Written by hand, as the GSF codec is: no maintained Rust crate reads either
//! format. `.kmall` follows Kongsberg's "EM datagram format" (doc. 410224, revisions F to J),
//! `.all` the "EM Series datagram formats" (doc. 850-160692); both are little-endian.
//!
//! # What a line is made of
//!
//! * Soundings: `.kmall` #MRZ gives x, y, z of every sounding from the vessel reference
//!   point at the time of the ping (midpoint of the first transmit pulse: the datagram's
//!   time), in the surface coordinate system (SCS: level, x along the vessel's heading, y to
//!   starboard, z down); `.all` XYZ 88 gives them from the transmit transducer, likewise in a
//!   level, heading-aligned frame. The soundings are heave-corrected by the system: the
//!   reference point moves with the vessel, so z from it is the seafloor's depth below the
//!   point at the time of the ping.
//! * The transducer: the point the line's beams are measured from is the receive array,
//!   where a beam's angle is measured (`.kmall` #IIP `TRAI_RX1`, or `TRAI_HD1` for a single
//!   head; `.all` `S2X/S2Y/S2Z`, or `S1` for a head), in the vessel frame of the installation
//!   (x forward, y starboard, z down). Its level-frame position at the ping, R(p, r)·t, is
//!   taken off each sounding's horizontal coordinates, and for `.kmall` off z too. On a line
//!   of two receivers (dual heads, or one transmitter and two receive arrays) the first one's
//!   is used for all beams: the second's rays are back-computed from a point their
//!   separation away, a tilt of about separation / depth. Beam angles are made across-vessel
//!   angles, positive to starboard: −(angle re the array + the array's mounting roll).
//!   Taking the transmitter instead tilts the back-computed beams of `OS01.kmall`
//!   (transmitter and receiver 0.11 m apart across, 5 m deep) by 1.4°.
//! * The attitude the system applied to a ping: the active motion sensor's samples (`.kmall`
//!   #SKM KM binary samples, at their own sensor times; `.all` attitude 65) interpolated
//!   linearly. A receive beam is formed, and its angle measured, with the roll at its
//!   reception: the ping's time plus its sector's transmit delay (`.kmall`
//!   txSectorInfo.sectorTransmitDelay_sec of sounding.txSectorNumb; `.all` 78's sector
//!   transmit delay of the beam's transmit sector number) plus its two-way travel time. The
//!   line holds one attitude a ping: roll and pitch at the median valid beam's reception,
//!   heave and heading at the ping's time (the transducer depth and the reference point are
//!   the ping's). Without travel times (an `.all` with no 78) the reception comes from the
//!   slant range at 1,500 m/s. `EM122_0243.all`, 3.5 km deep, 5 s from ping to reception,
//!   tells: with the attitude at the ping's time the back-computed beams were tilted by
//!   +0.65° on average, following the roll at 1.46 per degree; at the reception, −0.007° and
//!   +0.04 per degree (tests/suite/kongsberg.rs). Where the beams of a ping are received over
//!   long enough for the attitude to change by more than 0.05°, the line says so in a
//!   warning: its farthest beams' α term is taken with the median beam's pitch. Roll positive
//!   port up, pitch positive bow up (Kongsberg's convention, the same as
//!   `crate::geometry`'s), heave positive down in the files and positive up in the line.
//! * The motion sensor's installation (`.kmall` `ATTI_n`: X, Y, Z, R, P, H, D; `.all` `MSX`,
//!   `MSY`, `MSZ`, `MSR`, `MSP`, `MSG`, `MSD`): its position gives the lever arm
//!   transducer − sensor of eq. 5. A heading offset H (MSG) is the α the system already
//!   applied: the line reads it as `applied_alpha_deg` with the attitude turned back to the
//!   vessel's (`geometry::vessel_from_mru`) where the file's attitude is the sensor's
//!   (`.kmall`), as GSF's `APPLIED_MRU_HEADING` is; `.all`'s attitude 65 has the offsets and
//!   the delay applied already (the specification's note), so it is the vessel's as the system
//!   took it. Non-zero roll and pitch offsets and a delay of a `.kmall` sensor are not applied,
//!   and said in a warning: neither `.kmall` file at hand has one, so their sign has not been
//!   checked against a recording.
//! * A line's depth is the vertical from the transducer less heave and induced heave (eq. 4,
//!   8), what `geometry::back_compute` expects: z − R(p, r)·t (`.kmall`) or z (`.all`) less
//!   δm + δi at the ping's attitude. Re-georeferencing the vector this gives under the same
//!   attitude gives the recorded sounding back (tests/suite/kongsberg.rs).
//! * Written: `kmall_write` makes a new `.kmall` of a line (the simulator's), with the same
//!   conventions; a file that was recorded is never written. The installation advice
//!   ([`heading_offset_advice`], [`roll_scale_advice`], [`delay_advice`]) is the recorded
//!   setting plus the estimate (times 1 + s for the roll scale).
//! * Positions: `.kmall` pingInfo's latitude and longitude; `.all` position 80 of the active
//!   system, interpolated at the ping's time.
//! * Validity: `.kmall` soundings of detection type 0 (normal) with a detection method; extra
//!   detections (type 1, in the water column) are not part of the line; rejected ones (type 2)
//!   are in it, invalid. `.all`: a sounding whose detection info has bit 7 set is invalid.

pub mod all;
pub mod dump;
pub mod kmall;
pub mod kmall_write;
mod line;

pub use line::{across_angle_deg, line_from_swaths, reception_offset_s, Convention, KongsbergLine, Swath};

use std::fmt;

/// Where an error happened: the file, the datagram (0-based, in file order), its type and
/// the byte offset of its start.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Loc {
    pub file: String,
    pub datagram: usize,
    pub kind: String,
    pub offset: u64,
}

impl fmt::Display for Loc {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: datagram {} ({}) at byte offset {}", self.file, self.datagram, self.kind, self.offset)
    }
}

/// Why a Kongsberg file gives no line. Every message names the file and, where one applies,
/// the datagram, its byte offset and the field.
#[derive(Debug, thiserror::Error)]
pub enum KongsbergError {
    #[error("{file}: I/O error: {source}")]
    Io {
        file: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{loc}: truncated: field '{field}' needs {needed} bytes, only {available} left")]
    Truncated { loc: Loc, field: String, needed: usize, available: usize },
    #[error("{loc}: field '{field}': {detail}")]
    Invalid { loc: Loc, field: String, detail: String },
    #[error("{loc}: bad checksum: stored {stored:#06x}, computed {computed:#06x}")]
    BadChecksum { loc: Loc, stored: u16, computed: u16 },
    #[error("{file}: {detail}")]
    NoLine { file: String, detail: String },
}

/// Little-endian fields of one datagram, each read by name: a field past the end is
/// [`KongsbergError::Truncated`] naming it.
pub(crate) struct Fields<'a> {
    pub bytes: &'a [u8],
    pub loc: &'a Loc,
}

impl<'a> Fields<'a> {
    pub fn slice(&self, at: usize, len: usize, field: &str) -> Result<&'a [u8], KongsbergError> {
        match at.checked_add(len).filter(|&end| end <= self.bytes.len()) {
            Some(end) => Ok(&self.bytes[at..end]),
            None => Err(KongsbergError::Truncated {
                loc: self.loc.clone(),
                field: field.to_string(),
                needed: len,
                available: self.bytes.len().saturating_sub(at),
            }),
        }
    }
    fn array<const N: usize>(&self, at: usize, field: &str) -> Result<[u8; N], KongsbergError> {
        let s = self.slice(at, N, field)?;
        let mut a = [0u8; N];
        a.copy_from_slice(s);
        Ok(a)
    }
    pub fn u8(&self, at: usize, field: &str) -> Result<u8, KongsbergError> {
        Ok(self.array::<1>(at, field)?[0])
    }
    pub fn u16(&self, at: usize, field: &str) -> Result<u16, KongsbergError> {
        Ok(u16::from_le_bytes(self.array(at, field)?))
    }
    pub fn i16(&self, at: usize, field: &str) -> Result<i16, KongsbergError> {
        Ok(i16::from_le_bytes(self.array(at, field)?))
    }
    pub fn u32(&self, at: usize, field: &str) -> Result<u32, KongsbergError> {
        Ok(u32::from_le_bytes(self.array(at, field)?))
    }
    pub fn f32(&self, at: usize, field: &str) -> Result<f64, KongsbergError> {
        Ok(f64::from(f32::from_le_bytes(self.array(at, field)?)))
    }
    pub fn f64(&self, at: usize, field: &str) -> Result<f64, KongsbergError> {
        Ok(f64::from_le_bytes(self.array(at, field)?))
    }
    pub fn invalid(&self, field: &str, detail: impl Into<String>) -> KongsbergError {
        KongsbergError::Invalid { loc: self.loc.clone(), field: field.to_string(), detail: detail.into() }
    }
}

/// One attitude sample as the file records it: degrees, heave in metres positive down.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeSample {
    pub time_s: f64,
    pub roll_deg: f64,
    pub pitch_deg: f64,
    pub heave_down_m: f64,
    pub heading_deg: f64,
}

/// Where the motion sensor and the transducer are installed, as the file says.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Installation {
    /// The receive array (the transducer of the line) in the vessel frame (x forward, y
    /// starboard, z down), metres.
    pub transducer_m: Option<[f64; 3]>,
    /// The receive arrays' mounting roll, degrees, by receiver (`.all`: by serial number; 0
    /// for the only one of a `.kmall` line).
    pub receiver_roll_deg: Vec<(u16, f64)>,
    /// The active motion sensor's position, metres.
    pub motion_sensor_m: Option<[f64; 3]>,
    /// The motion sensor's roll, pitch and heading offsets, degrees, as entered in the
    /// acquisition system.
    pub motion_sensor_angles_deg: [f64; 3],
    /// The motion sensor's delay, seconds.
    pub motion_sensor_delay_s: f64,
    /// The name of the heading offset in the acquisition system (`ATTI_1 H`, `MSG`).
    pub heading_offset_name: String,
    /// The name of the delay there (`ATTI_1 D`, `MSD`).
    pub delay_name: String,
    /// The roll scale setting and its value (`.all` `MAS`; for `.kmall` the sensor's own, 1).
    pub roll_scale: Option<(String, f64)>,
    /// Which motion sensor is active (0 for the first).
    pub active_motion_sensor: usize,
    /// The installation text, as recorded.
    pub text: String,
}

impl Installation {
    /// The lever arm from the motion sensor to the transducer (eq. 5), where both are known.
    pub fn lever_arm_m(&self) -> Option<[f64; 3]> {
        let (t, m) = (self.transducer_m?, self.motion_sensor_m?);
        Some([t[0] - m[0], t[1] - m[1], t[2] - m[2]])
    }
}

/// The sign conventions of the installation advice, as printed and written in the JSON.
pub const ADVICE_CONVENTION: &str = "the heading offset is the turn of the motion sensor's axes from the vessel's, \
     degrees clockwise seen from above (the sense of α): enter the recorded one plus α; the roll scale multiplies the \
     sensor's roll: enter the recorded one times 1 + s; the delay is how late the sensor's time stamps are: enter the \
     recorded one plus τ";

/// A setting of the acquisition system as the file records it, and what it should be for the
/// estimate's error to vanish.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SettingAdvice {
    pub file: String,
    /// The parameter's name in the acquisition system (`ATTI_1 H (#IIP)`, `MSG (…)`).
    pub parameter: String,
    /// Its unit there: `deg`, `ms` or `` (a factor).
    pub unit: &'static str,
    pub current: f64,
    pub proposed: f64,
}

/// The heading offset to enter for a line of `file` with installation `inst` and estimate
/// `alpha_deg`.
pub fn heading_offset_advice(file: &str, inst: &Installation, alpha_deg: f64) -> SettingAdvice {
    let current = inst.motion_sensor_angles_deg[2];
    let proposed = (current + alpha_deg + 180.0).rem_euclid(360.0) - 180.0;
    SettingAdvice {
        file: file.to_string(),
        parameter: inst.heading_offset_name.clone(),
        unit: "deg",
        current,
        proposed,
    }
}

/// The roll scale to enter for a joint estimate's roll scale error `s` (r = (1 + s)·r′):
/// `.all`'s `MAS`; for `.kmall`, whose #IIP has no such setting, the sensor's own, taken as 1.
pub fn roll_scale_advice(file: &str, inst: &Installation, s: f64) -> Option<SettingAdvice> {
    let (name, current) = inst.roll_scale.clone()?;
    Some(SettingAdvice { file: file.to_string(), parameter: name, unit: "", current, proposed: current * (1.0 + s) })
}

/// The delay to enter for a joint estimate's latency `latency_s` (the vessel's attitude at t
/// is the sensor's at t + τ).
pub fn delay_advice(file: &str, inst: &Installation, latency_s: f64) -> SettingAdvice {
    let current = inst.motion_sensor_delay_s * 1e3;
    SettingAdvice {
        file: file.to_string(),
        parameter: inst.delay_name.clone(),
        unit: "ms",
        current,
        proposed: current + latency_s * 1e3,
    }
}

/// The installation a Kongsberg file records (its first installation datagram, read without
/// the rest of the file); None for another format or a file without one.
pub fn installation_of(path: &std::path::Path) -> Result<Option<Installation>, KongsbergError> {
    use std::io::Read;
    let ext = path.extension().and_then(|e| e.to_str()).map(|e| e.to_ascii_lowercase());
    let kmall = match ext.as_deref() {
        Some("kmall") => true,
        Some("all") => false,
        _ => return Ok(None),
    };
    let name = path.display().to_string();
    let io = |source| KongsbergError::Io { file: name.clone(), source };
    let mut f = std::io::BufReader::new(std::fs::File::open(path).map_err(io)?);
    let mut head = [0u8; 10];
    let (mut offset, mut datagram) = (0u64, 0usize);
    while f.read_exact(&mut head).is_ok() {
        let n = u32::from_le_bytes(head[..4].try_into().expect("4 bytes")) as usize;
        // .kmall: the length counts itself, the type is the 4 bytes at 4; .all: the length
        // counts what follows it, STX at 4, the type at 5.
        let (len, is_installation) =
            if kmall { (n, &head[4..8] == b"#IIP") } else { (n + 4, matches!(head[5], 73 | 105)) };
        let Some(rest) = len.checked_sub(10).filter(|&r| r <= 64 << 20) else { return Ok(None) };
        if is_installation {
            let mut whole = head.to_vec();
            whole.resize(len, 0);
            f.read_exact(&mut whole[10..]).map_err(io)?;
            let kind = if kmall { "#IIP".to_string() } else { format!("type {}", head[5]) };
            let loc = Loc { file: name.clone(), datagram, kind, offset };
            // The reader's own text of the datagram: .kmall without its trailing length,
            // .all from STX to before ETX.
            let (text, inst): (_, fn(&str) -> Installation) = if kmall {
                (
                    kmall::installation_text(&Fields { bytes: &whole[..len.saturating_sub(4)], loc: &loc })?,
                    kmall::installation,
                )
            } else {
                (
                    all::installation_text(&Fields { bytes: &whole[4..len.saturating_sub(3)], loc: &loc })?,
                    all::installation,
                )
            };
            return Ok(Some(inst(&text)));
        }
        f.seek_relative(rest as i64).map_err(io)?;
        offset += len as u64;
        datagram += 1;
    }
    Ok(None)
}

/// Times closer than this are the same time (a microsecond: `.kmall` stamps nanoseconds,
/// `.all` milliseconds; a time and its sum with a travel time differ by rounding).
const SAME_TIME_S: f64 = 1e-6;

/// The items of `items` (sorted by `time_s`) either side of `t`, and the weight of the later
/// one: the item at `t` itself twice (weight 0) where there is one within [`SAME_TIME_S`]; None before the first,
/// after the last, or across a gap of more than `gap_s`.
pub(crate) fn bracket<T>(items: &[T], time_s: impl Fn(&T) -> f64, t: f64, gap_s: f64) -> Option<(&T, &T, f64)> {
    let k = items.partition_point(|x| time_s(x) <= t);
    let a = items.get(k.checked_sub(1)?)?;
    let ta = time_s(a);
    if t - ta <= SAME_TIME_S {
        return Some((a, a, 0.0));
    }
    let b = items.get(k)?;
    let tb = time_s(b);
    if tb - t <= SAME_TIME_S {
        return Some((b, b, 0.0));
    }
    (tb - ta <= gap_s).then(|| (a, b, (t - ta) / (tb - ta)))
}

/// `samples` (sorted by time) interpolated linearly at `t`; None where there are none, more
/// than [`REACH_S`] before the first or after the last, or inside a gap of more than
/// [`GAP_S`] between two.
pub(crate) fn attitude_at(samples: &[AttitudeSample], t: f64) -> Option<AttitudeSample> {
    let first = samples.first()?;
    let last = samples.last()?;
    if t <= first.time_s {
        return (first.time_s - t <= REACH_S).then_some(AttitudeSample { time_s: t, ..*first });
    }
    if t >= last.time_s {
        return (t - last.time_s <= REACH_S).then_some(AttitudeSample { time_s: t, ..*last });
    }
    // A sample at the ping's time (a sparse series: one a ping) is the attitude: weight 0.
    let (a, b, w) = bracket(samples, |s| s.time_s, t, GAP_S)?;
    let lerp = |x: f64, y: f64| x + w * (y - x);
    // Heading wraps at 360°: interpolate the short way round.
    let dh = (b.heading_deg - a.heading_deg + 540.0).rem_euclid(360.0) - 180.0;
    Some(AttitudeSample {
        time_s: t,
        roll_deg: lerp(a.roll_deg, b.roll_deg),
        pitch_deg: lerp(a.pitch_deg, b.pitch_deg),
        heave_down_m: lerp(a.heave_down_m, b.heave_down_m),
        heading_deg: (a.heading_deg + w * dh).rem_euclid(360.0),
    })
}

/// How many swaths back a datagram of the same ping (another receive fan, another head) is
/// looked for: the heads of a dual-receiver system interleave their datagrams.
pub(crate) const JOIN_WITHIN: usize = 8;

/// How far before the first attitude sample or after the last a ping still takes the nearest
/// (a tenth of a second: ten samples of a 100 Hz sensor, where roll changes by hundredths of
/// a degree).
pub const REACH_S: f64 = 0.1;

/// The longest gap between attitude samples that is interpolated across.
pub const GAP_S: f64 = 0.5;

/// `samples` of the sensor system `system` (all of them where none is of it) that can be an
/// attitude, sorted by time, one a time.
pub(crate) fn attitude_of(samples: &[(u8, AttitudeSample)], system: u8) -> Vec<AttitudeSample> {
    let of_system = samples.iter().any(|(s, _)| *s == system);
    // A sample that is no attitude (not a number, or beyond ±90°) is not interpolated from.
    let possible = |a: &AttitudeSample| {
        a.time_s.is_finite()
            && a.roll_deg.abs() <= 90.0
            && a.pitch_deg.abs() <= 90.0
            && a.heave_down_m.abs() <= 50.0
            && a.heading_deg.is_finite()
    };
    let mut out: Vec<AttitudeSample> =
        samples.iter().filter(|(s, a)| (!of_system || *s == system) && possible(a)).map(|(_, a)| *a).collect();
    out.sort_by(|a, b| a.time_s.total_cmp(&b.time_s));
    out.dedup_by(|a, b| a.time_s == b.time_s);
    out
}

/// Parses `KEY=VALUE` items separated by `;` or `,` (both formats' installation text) into
/// a lookup of the first value of every key.
pub(crate) fn text_items(text: &str, separators: &[char]) -> Vec<(String, String)> {
    text.split(|c| separators.contains(&c))
        .filter_map(|item| {
            let (k, v) = item.split_once('=')?;
            Some((k.trim().to_string(), v.trim().to_string()))
        })
        .collect()
}

/// The first value of `key` among `items`, where it is a finite number.
pub(crate) fn number(items: &[(String, String)], key: &str) -> Option<f64> {
    items.iter().find(|(k, _)| k == key).and_then(|(_, v)| v.parse::<f64>().ok()).filter(|v| v.is_finite())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(t: f64, roll: f64, heading: f64) -> AttitudeSample {
        AttitudeSample { time_s: t, roll_deg: roll, pitch_deg: 0.0, heave_down_m: 0.0, heading_deg: heading }
    }

    #[test]
    fn attitude_interpolates_and_wraps_heading() {
        let s = [sample(0.0, 1.0, 359.0), sample(0.1, 2.0, 1.0)];
        let a = attitude_at(&s, 0.05).unwrap();
        assert!((a.roll_deg - 1.5).abs() < 1e-12);
        assert!((a.heading_deg - 0.0).abs() < 1e-9 || (a.heading_deg - 360.0).abs() < 1e-9);
        assert!(attitude_at(&s, 0.15).is_some() && attitude_at(&s, 0.25).is_none());
        assert!(attitude_at(&[], 0.0).is_none());
        let gap = [sample(0.0, 1.0, 0.0), sample(5.0, 2.0, 0.0), sample(10.0, 3.0, 0.0)];
        assert!(attitude_at(&gap, 2.5).is_none());
        assert_eq!(attitude_at(&gap, 5.0).map(|a| a.roll_deg), Some(2.0), "a sample at the time itself");
    }

    #[test]
    fn a_field_past_the_end_names_itself() {
        let loc = Loc { file: "f".into(), datagram: 3, kind: "#MRZ".into(), offset: 99 };
        let f = Fields { bytes: &[1, 2, 3], loc: &loc };
        assert_eq!(f.u16(0, "x").unwrap(), 0x0201);
        let e = f.u32(1, "pingInfo.heading").unwrap_err().to_string();
        assert!(e.contains("datagram 3 (#MRZ) at byte offset 99") && e.contains("pingInfo.heading"), "{e}");
        assert!(f.slice(usize::MAX, 2, "y").is_err());
    }

    #[test]
    fn advice_adds_the_estimate_to_what_is_recorded() {
        let inst = all::installation("MSX=0,MSY=0,MSZ=0,MSG=0.300,MSD=10,MAS=1.000,S1X=1,S1Y=0,S1Z=2,");
        let h = heading_offset_advice("f", &inst, -0.5);
        assert_eq!((h.parameter.as_str(), h.current), ("MSG (installation parameters)", 0.3));
        assert!((h.proposed + 0.2).abs() < 1e-12);
        let r = roll_scale_advice("f", &inst, 0.02).unwrap();
        assert!((r.proposed - 1.02).abs() < 1e-12 && r.parameter.starts_with("MAS"));
        let d = delay_advice("f", &inst, 0.005);
        assert!((d.current - 10.0).abs() < 1e-9 && (d.proposed - 15.0).abs() < 1e-9, "{d:?}");
        // A heading offset stays in (−180°, 180°].
        let turned =
            heading_offset_advice("f", &Installation { motion_sensor_angles_deg: [0.0, 0.0, 179.5], ..inst }, 1.0);
        assert!((turned.proposed + 179.5).abs() < 1e-9, "{turned:?}");
    }
}
