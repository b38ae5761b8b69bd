//! `.all` (Kongsberg "EM Series datagram formats", doc. 850-160692): the datagrams a line is
//! made of.
//!
//! Framing: u32 length (the bytes that follow it), STX (0x02), u8 type, u16 EM model, u32
//! date (yyyymmdd), u32 time (ms since midnight), u16 counter, u16 serial number, the body,
//! ETX (0x03) and a u16 checksum: the sum of the bytes from the type to the one before ETX,
//! modulo 2¹⁶, checked on every datagram. Offsets below count from STX.
//!
//! Decoded: XYZ 88 (16 heading u16 0.01°, 18 sound speed u16 0.1 m/s, 20 transmit
//! transducer depth f32 m, 24 N u16, 26 valid u16; 20-byte beams from 36: z, y, x f32 m,
//! 14 quality factor u8, 16 detection info u8, bit 7 set for an invalid sounding), attitude
//! 65 (16 N u16; 12-byte samples from 18: time u16 ms after the datagram's, status u16, roll
//! i16 0.01°, pitch i16 0.01°, heave i16 cm positive down, heading u16 0.01°; then the sensor
//! system descriptor u8, bits 4–5 the motion sensor: 0 the first), network attitude 110
//! (16 N u16, 18 descriptor; entries from 20: time u16 ms, roll, pitch, heave, heading as in
//! 65, then N bytes of the sensor's own record), installation parameters 73/105 (text from
//! 18), raw range and angle 78 (18 Ntx u16, 20 Nrx u16; 24-byte sectors from 32: 8 sector
//! transmit delay f32 s; then 16-byte beams: angle i16 0.01° positive to port re the
//! receive array, 2 transmit sector number u8, 8 two-way travel time f32 s), position 80 (16 latitude i32 in 1/20,000,000°, 20 longitude i32 in 1/10,000,000°,
//! 32 position system descriptor u8, bit 7 the active system: each ping's position
//! interpolated from the active system's). Every other datagram is counted.
//!
//! The conventions (the specification's notes on XYZ 88 and attitude 65): the soundings are
//! from the transmit transducer vertically and from the active positioning system's
//! reference (`APS`, its `PnX/PnY/PnZ`) horizontally, level and heading-aligned; the attitude
//! datagram already has the sensor's delay (`MSD`) and its roll, pitch and heading offsets
//! (`MSR`, `MSP`, `MSG`) applied.

use super::{line_from_swaths, AttitudeSample, Convention, Installation, KongsbergError, KongsbergLine, Loc, Swath};
use std::collections::BTreeMap;
use std::io::{BufReader, Read};
use std::path::Path;

const STX: u8 = 0x02;
const ETX: u8 = 0x03;
/// The smallest datagram: STX, the 15-byte header, ETX and the checksum.
const MIN_DATAGRAM: usize = 20;
const MAX_DATAGRAM: usize = 64 << 20;
/// Position system descriptor bit 7: the active positioning system.
const ACTIVE_POSITION: u8 = 0x80;
/// Detection info bit 7: the sounding is invalid.
const INVALID_SOUNDING: u8 = 0x80;

/// One XYZ 88 datagram: the soundings of one receiver of a ping.
#[derive(Debug, Clone, PartialEq)]
pub struct XyzPing {
    pub datagram: usize,
    pub offset: u64,
    pub time_s: f64,
    pub ping_counter: u16,
    pub serial: u16,
    pub model: u16,
    pub heading_deg: f64,
    pub sound_speed_m_s: f64,
    pub tx_transducer_depth_m: f64,
    pub number_valid: u16,
    pub z_m: Vec<f64>,
    pub y_m: Vec<f64>,
    pub x_m: Vec<f64>,
    pub detection_info: Vec<u8>,
    pub quality_factor: Vec<u8>,
}

/// One raw range and angle 78 datagram's beams.
#[derive(Debug, Clone, PartialEq)]
pub struct RawRangeAngle {
    pub ping_counter: u16,
    pub serial: u16,
    pub beam_angle_deg: Vec<f64>,
    pub travel_time_s: Vec<f64>,
    /// The transmit delay of each beam's sector (the sector's transmit delay, by the beam's
    /// transmit sector number; 0 where the number names no sector), seconds from the ping's
    /// time.
    pub transmit_delay_s: Vec<f64>,
}

/// What a `.all` file holds for a line.
#[derive(Debug, Clone, Default)]
pub struct AllFile {
    pub name: String,
    /// Datagrams by type byte.
    pub datagrams: BTreeMap<u8, usize>,
    pub checksums_verified: usize,
    pub pings: Vec<XyzPing>,
    pub raw_range_angle: Vec<RawRangeAngle>,
    /// Attitude 65 samples with their motion sensor (bits 4–5 of the descriptor) and status.
    pub attitude: Vec<(u8, AttitudeSample, u16)>,
    /// Network attitude 110 samples with their motion sensor.
    pub network_attitude: Vec<(u8, AttitudeSample)>,
    /// Position 80: time, latitude and longitude (degrees) and the system descriptor.
    pub positions: Vec<Position>,
    pub installation_text: Option<String>,
}

/// One position 80 datagram.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Position {
    pub time_s: f64,
    pub latitude_deg: f64,
    pub longitude_deg: f64,
    /// The position system descriptor (bit 7: the active system).
    pub descriptor: u8,
}

/// The longest gap between positions interpolated across, seconds.
const POSITION_GAP_S: f64 = 5.0;

/// The active system's position at `t` (every system's where none says it is active),
/// interpolated linearly; None outside their span or inside a gap of more than
/// [`POSITION_GAP_S`].
impl RawRangeAngle {
    /// Per beam, seconds from the ping's time to the beam's reception: its sector's transmit
    /// delay plus its two-way travel time.
    pub fn receive_offsets_s(&self) -> impl Iterator<Item = f64> + '_ {
        self.transmit_delay_s.iter().zip(&self.travel_time_s).map(|(d, t)| d + t)
    }
}

fn position_at(positions: &[Position], t: f64) -> Option<(f64, f64)> {
    let (a, b, w) = super::bracket(positions, |p| p.time_s, t, POSITION_GAP_S)?;
    Some((
        a.latitude_deg + w * (b.latitude_deg - a.latitude_deg),
        a.longitude_deg + w * (b.longitude_deg - a.longitude_deg),
    ))
}

/// Days from 1970-01-01 to a proleptic Gregorian date (H. Hinnant's days_from_civil).
fn days_from_civil(y: i64, m: i64, d: i64) -> i64 {
    let y = if m <= 2 { y - 1 } else { y };
    let era = y.div_euclid(400);
    let yoe = y - era * 400;
    let doy = (153 * (m + if m > 2 { -3 } else { 9 }) + 2) / 5 + d - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    era * 146_097 + doe - 719_468
}

/// Reads the datagrams of a `.all` file, checking every checksum.
pub fn read(path: &Path) -> Result<AllFile, KongsbergError> {
    let name = path.display().to_string();
    let io = |source| KongsbergError::Io { file: name.clone(), source };
    let file = std::fs::File::open(path).map_err(io)?;
    let size = file.metadata().map_err(io)?.len();
    let mut reader = BufReader::with_capacity(1 << 20, file);
    let mut out = AllFile { name: name.clone(), ..AllFile::default() };
    let mut buf = Vec::new();
    let (mut offset, mut index) = (0u64, 0usize);
    while offset < size {
        let left = size - offset;
        let mut loc = Loc { file: name.clone(), datagram: index, kind: "?".into(), offset };
        if left < 4 {
            return Err(KongsbergError::Truncated { loc, field: "length".into(), needed: 4, available: left as usize });
        }
        let mut len_bytes = [0u8; 4];
        reader.read_exact(&mut len_bytes).map_err(io)?;
        let len = u32::from_le_bytes(len_bytes) as usize;
        if !(MIN_DATAGRAM..=MAX_DATAGRAM).contains(&len) {
            let detail = format!(
                "{len} bytes is no datagram ({MIN_DATAGRAM} to {MAX_DATAGRAM}): not a .all file, or a corrupt one"
            );
            return Err(KongsbergError::Invalid { loc, field: "length".into(), detail });
        }
        if len as u64 > left - 4 {
            return Err(KongsbergError::Truncated {
                loc,
                field: "datagram".into(),
                needed: len,
                available: (left - 4) as usize,
            });
        }
        buf.resize(len, 0);
        reader.read_exact(&mut buf).map_err(io)?;
        loc.kind = format!("type {}", buf[1]);
        let f = super::Fields { bytes: &buf, loc: &loc };
        if buf[0] != STX || buf[len - 3] != ETX {
            return Err(f.invalid(
                "STX/ETX",
                format!(
                    "{:#04x} … {:#04x}, where 0x02 … 0x03 frame a datagram: not a .all file, or a corrupt one",
                    buf[0],
                    buf[len - 3]
                ),
            ));
        }
        let stored = f.u16(len - 2, "checksum")?;
        let computed = buf[1..len - 3].iter().fold(0u16, |s, &b| s.wrapping_add(u16::from(b)));
        if stored != computed {
            return Err(KongsbergError::BadChecksum { loc, stored, computed });
        }
        out.checksums_verified += 1;
        *out.datagrams.entry(buf[1]).or_insert(0) += 1;
        let body = super::Fields { bytes: &buf[..len - 3], loc: &loc };
        match buf[1] {
            88 => out.pings.push(parse_xyz(&body)?),
            65 => parse_attitude(&body, &mut out)?,
            110 => parse_network_attitude(&body, &mut out)?,
            78 => out.raw_range_angle.push(parse_raw_range(&body)?),
            80 => out.positions.push(parse_position(&body)?),
            73 | 105 if out.installation_text.is_none() => out.installation_text = Some(installation_text(&body)?),
            _ => {}
        }
        offset += 4 + len as u64;
        index += 1;
    }
    Ok(out)
}

/// The text of an installation parameters datagram 73/105 (`body`: from STX to before
/// ETX): from byte 18, after the header and the second serial number.
pub(crate) fn installation_text(body: &super::Fields) -> Result<String, KongsbergError> {
    let text = body.slice(18, body.bytes.len().saturating_sub(18), "installation text")?;
    Ok(String::from_utf8_lossy(text).trim_end_matches('\0').to_string())
}

/// The header's date and time, seconds since 1970.
fn header_time_s(f: &super::Fields) -> Result<f64, KongsbergError> {
    let date = i64::from(f.u32(4, "date")?);
    let ms = f.u32(8, "time")?;
    let (y, m, d) = (date / 10_000, date / 100 % 100, date % 100);
    if !(1..=12).contains(&m) || !(1..=31).contains(&d) {
        return Err(f.invalid("date", format!("{date} is no yyyymmdd date")));
    }
    Ok((days_from_civil(y, m, d) * 86_400_000 + i64::from(ms)) as f64 / 1000.0)
}

fn parse_xyz(f: &super::Fields) -> Result<XyzPing, KongsbergError> {
    let n = usize::from(f.u16(24, "number of beams")?);
    f.slice(36, n * 20, "beams")?;
    let mut p = XyzPing {
        datagram: f.loc.datagram,
        offset: f.loc.offset,
        time_s: header_time_s(f)?,
        ping_counter: f.u16(12, "ping counter")?,
        serial: f.u16(14, "serial number")?,
        model: f.u16(2, "EM model")?,
        heading_deg: f64::from(f.u16(16, "heading")?) * 0.01,
        sound_speed_m_s: f64::from(f.u16(18, "sound speed")?) * 0.1,
        tx_transducer_depth_m: f.f32(20, "transmit transducer depth")?,
        number_valid: f.u16(26, "number of valid detections")?,
        z_m: Vec::with_capacity(n),
        y_m: Vec::with_capacity(n),
        x_m: Vec::with_capacity(n),
        detection_info: Vec::with_capacity(n),
        quality_factor: Vec::with_capacity(n),
    };
    for k in 0..n {
        let at = 36 + 20 * k;
        p.z_m.push(f.f32(at, "beam depth z")?);
        p.y_m.push(f.f32(at + 4, "beam acrosstrack y")?);
        p.x_m.push(f.f32(at + 8, "beam alongtrack x")?);
        p.quality_factor.push(f.u8(at + 14, "beam quality factor")?);
        p.detection_info.push(f.u8(at + 16, "beam detection info")?);
    }
    Ok(p)
}

/// An attitude sample's roll, pitch, heave and heading from `at` (0.01°, cm, 0.01°).
fn sample(f: &super::Fields, t0: f64, dt_ms: u16, at: usize) -> Result<AttitudeSample, KongsbergError> {
    Ok(AttitudeSample {
        time_s: t0 + f64::from(dt_ms) / 1000.0,
        roll_deg: f64::from(f.i16(at, "roll")?) * 0.01,
        pitch_deg: f64::from(f.i16(at + 2, "pitch")?) * 0.01,
        heave_down_m: f64::from(f.i16(at + 4, "heave")?) * 0.01,
        heading_deg: f64::from(f.u16(at + 6, "heading")?) * 0.01,
    })
}

fn parse_attitude(f: &super::Fields, out: &mut AllFile) -> Result<(), KongsbergError> {
    let t0 = header_time_s(f)?;
    let n = usize::from(f.u16(16, "number of entries")?);
    let sensor = (f.u8(18 + 12 * n, "sensor system descriptor")? >> 4) & 0x3;
    for k in 0..n {
        let at = 18 + 12 * k;
        let status = f.u16(at + 2, "sensor status")?;
        out.attitude.push((sensor, sample(f, t0, f.u16(at, "time")?, at + 4)?, status));
    }
    Ok(())
}

fn parse_network_attitude(f: &super::Fields, out: &mut AllFile) -> Result<(), KongsbergError> {
    let t0 = header_time_s(f)?;
    let n = usize::from(f.u16(16, "number of entries")?);
    let sensor = (f.u8(18, "sensor system descriptor")? >> 4) & 0x3;
    let mut at = 20;
    for _ in 0..n {
        let s = sample(f, t0, f.u16(at, "time")?, at + 2)?;
        out.network_attitude.push((sensor, s));
        at += 11 + usize::from(f.u8(at + 10, "number of bytes in input datagram")?);
    }
    Ok(())
}

fn parse_position(f: &super::Fields) -> Result<Position, KongsbergError> {
    Ok(Position {
        time_s: header_time_s(f)?,
        latitude_deg: f64::from(f.u32(16, "latitude")? as i32) / 20_000_000.0,
        longitude_deg: f64::from(f.u32(20, "longitude")? as i32) / 10_000_000.0,
        descriptor: f.u8(32, "position system descriptor")?,
    })
}

fn parse_raw_range(f: &super::Fields) -> Result<RawRangeAngle, KongsbergError> {
    let ntx = usize::from(f.u16(18, "number of transmit sectors")?);
    let nrx = usize::from(f.u16(20, "number of receiver beams")?);
    let first = 32 + 24 * ntx;
    f.slice(first, 16 * nrx, "receiver beams")?;
    let mut r = RawRangeAngle {
        ping_counter: f.u16(12, "ping counter")?,
        serial: f.u16(14, "serial number")?,
        beam_angle_deg: Vec::with_capacity(nrx),
        travel_time_s: Vec::with_capacity(nrx),
        transmit_delay_s: Vec::with_capacity(nrx),
    };
    let delays = (0..ntx).map(|k| f.f32(32 + 24 * k + 8, "sector transmit delay")).collect::<Result<Vec<_>, _>>()?;
    for k in 0..nrx {
        let at = first + 16 * k;
        r.beam_angle_deg.push(f64::from(f.i16(at, "beam pointing angle")?) * 0.01);
        r.travel_time_s.push(f.f32(at + 8, "two way travel time")?);
        let sector = usize::from(f.u8(at + 2, "transmit sector number")?);
        r.transmit_delay_s.push(delays.get(sector).copied().unwrap_or(0.0));
    }
    Ok(r)
}

/// The installation of the parameter text: `KEY=VALUE,` items. The transducer is the
/// receive array, where a beam's angle is measured from: `S2X/S2Y/S2Z` where the system has
/// separate transmit and receive arrays (`STC` absent, 0, 3 or 4), else the head `S1`. The
/// motion sensor is `MSX/MSY/MSZ`, with its offsets `MSR`, `MSP`, `MSG` (degrees) and delay
/// `MSD` (ms).
pub fn installation(text: &str) -> Installation {
    let items = super::text_items(text, &[',']);
    let get = |key: &str| {
        items.iter().find(|(k, _)| k == key).and_then(|(_, v)| v.parse::<f64>().ok()).filter(|v| v.is_finite())
    };
    let xyz = |p: &str| Some([get(&format!("{p}X"))?, get(&format!("{p}Y"))?, get(&format!("{p}Z"))?]);
    let heads = matches!(get("STC").map(|s| s as i64), Some(1 | 2 | 5));
    // The receivers by serial number: R1S/R2S name them where there are two (S2 and S3 the
    // arrays of a transmitter with two receivers); otherwise one receiver, S2 (S1 a head).
    let roll = |p: &str| get(&format!("{p}R")).unwrap_or(0.0);
    let receiver_roll_deg = match (get("R1S"), get("R2S")) {
        (Some(a), Some(b)) if !heads => vec![(a as u16, roll("S2")), (b as u16, roll("S3"))],
        _ => vec![(0, if heads || get("S2X").is_none() { roll("S1") } else { roll("S2") })],
    };
    Installation {
        transducer_m: if heads { xyz("S1") } else { xyz("S2").or_else(|| xyz("S1")) },
        receiver_roll_deg,
        motion_sensor_m: xyz("MS"),
        motion_sensor_angles_deg: [get("MSR").unwrap_or(0.0), get("MSP").unwrap_or(0.0), get("MSG").unwrap_or(0.0)],
        motion_sensor_delay_s: get("MSD").unwrap_or(0.0) * 1e-3,
        heading_offset_name: "MSG (installation parameters)".into(),
        delay_name: "MSD (installation parameters)".into(),
        roll_scale: Some(("MAS (installation parameters)".into(), get("MAS").unwrap_or(1.0))),
        active_motion_sensor: 0,
        text: text.to_string(),
    }
}

/// The active positioning system's reference (`APS`: 0 for `P1X/P1Y/P1Z`), where the
/// soundings' horizontal coordinates are measured from; 0 where the text does not say.
fn positioning_reference_m(text: &str) -> [f64; 3] {
    let items = super::text_items(text, &[',']);
    let get = |key: &str| {
        items.iter().find(|(k, _)| k == key).and_then(|(_, v)| v.parse::<f64>().ok()).filter(|v| v.is_finite())
    };
    let n = get("APS").map_or(1, |a| a as i64 + 1);
    let c = |axis: &str| get(&format!("P{n}{axis}")).unwrap_or(0.0);
    [c("X"), c("Y"), c("Z")]
}

/// The line of a `.all` file: one ping a ping counter (the receivers' XYZ 88 datagrams of a
/// ping joined), beam angles and travel times from raw range and angle 78 where it matches,
/// the attitude of motion sensor 1 (attitude 65, else network attitude 110). Also the file.
pub fn read_line(path: &Path) -> Result<(AllFile, KongsbergLine), KongsbergError> {
    let file = read(path)?;
    let name = file.name.clone();
    if file.pings.is_empty() {
        return Err(KongsbergError::NoLine { file: name, detail: "no XYZ 88 datagram: no soundings".into() });
    }
    let mut warnings = Vec::new();
    let (inst, reference) = match &file.installation_text {
        Some(t) => (installation(t), positioning_reference_m(t)),
        None => {
            warnings.push(format!("{name}: no installation parameters datagram: the installation is not known"));
            (Installation::default(), [0.0; 3])
        }
    };
    let attitude: Vec<(u8, AttitudeSample)> = if file.attitude.is_empty() {
        file.network_attitude.clone()
    } else {
        file.attitude.iter().map(|(s, a, _)| (*s, *a)).collect()
    };
    let samples = super::attitude_of(&attitude, 0);
    let active = file.positions.iter().any(|p| p.descriptor & ACTIVE_POSITION != 0);
    let mut positions: Vec<Position> = file
        .positions
        .iter()
        .filter(|p| {
            (!active || p.descriptor & ACTIVE_POSITION != 0)
                && p.latitude_deg.abs() <= 90.0
                && p.longitude_deg.abs() <= 180.0
        })
        .copied()
        .collect();
    positions.sort_by(|a, b| a.time_s.total_cmp(&b.time_s));
    let raw: BTreeMap<(u16, u16), &RawRangeAngle> =
        file.raw_range_angle.iter().map(|r| ((r.ping_counter, r.serial), r)).collect();
    // A receiver's angles across the vessel: turned by its array's roll (by serial number;
    // the only receiver's where one is given).
    let roll_of = |serial: u16| {
        let r = &inst.receiver_roll_deg;
        r.iter().find(|(s, _)| *s == serial).or(if r.len() == 1 { r.first() } else { None }).map_or(0.0, |x| x.1)
    };
    let across = |r: &RawRangeAngle| {
        r.beam_angle_deg.iter().map(|&a| super::across_angle_deg(a, roll_of(r.serial))).collect::<Vec<_>>()
    };
    let mut swaths: Vec<Swath> = Vec::new();
    let mut counters: Vec<u16> = Vec::new();
    for p in &file.pings {
        let matched = raw.get(&(p.ping_counter, p.serial)).filter(|r| r.beam_angle_deg.len() == p.z_m.len());
        let valid = p.detection_info.iter().map(|d| d & INVALID_SOUNDING == 0);
        let recent = counters.len().saturating_sub(super::JOIN_WITHIN);
        if let Some(k) = counters[recent..].iter().rposition(|c| *c == p.ping_counter) {
            // The other receiver of the same ping (the heads' datagrams interleave).
            let w = &mut swaths[recent + k];
            w.x_m.extend_from_slice(&p.x_m);
            w.y_m.extend_from_slice(&p.y_m);
            w.z_m.extend_from_slice(&p.z_m);
            w.valid.extend(valid);
            match (w.beam_angle_deg.as_mut(), matched) {
                (Some(a), Some(r)) => a.extend(across(r)),
                _ => w.beam_angle_deg = None,
            }
            match (w.travel_time_s.as_mut(), matched) {
                (Some(t), Some(r)) => t.extend_from_slice(&r.travel_time_s),
                _ => w.travel_time_s = None,
            }
            match (w.receive_offset_s.as_mut(), matched) {
                (Some(t), Some(r)) => t.extend(r.receive_offsets_s()),
                _ => w.receive_offset_s = None,
            }
            continue;
        }
        counters.push(p.ping_counter);
        let at = position_at(&positions, p.time_s);
        swaths.push(Swath {
            time_s: p.time_s,
            heading_deg: p.heading_deg,
            latitude_deg: at.map(|a| a.0),
            longitude_deg: at.map(|a| a.1),
            x_m: p.x_m.clone(),
            y_m: p.y_m.clone(),
            z_m: p.z_m.clone(),
            valid: valid.collect(),
            beam_angle_deg: matched.map(|r| across(r)),
            travel_time_s: matched.map(|r| r.travel_time_s.clone()),
            receive_offset_s: matched.map(|r| r.receive_offsets_s().collect()),
            to_waterline_m: if p.tx_transducer_depth_m.is_finite() { p.tx_transducer_depth_m } else { 0.0 },
        });
    }
    let t = inst.transducer_m.unwrap_or([0.0; 3]);
    let convention = Convention {
        transducer_from_origin_m: [t[0] - reference[0], t[1] - reference[1], t[2] - reference[2]],
        vertical_from_transducer: true,
        attitude_offsets_applied: true,
    };
    let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| name.clone());
    let mut line = line_from_swaths(&stem, swaths, convention, &samples, &inst);
    warnings.append(&mut line.warnings);
    line.warnings = warnings;
    Ok((file, line))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dates_count_days_from_1970() {
        assert_eq!(days_from_civil(1970, 1, 1), 0);
        assert_eq!(days_from_civil(2000, 3, 1), 11_017);
        assert_eq!(days_from_civil(2015, 2, 7), 16_473);
    }

    #[test]
    fn installation_keys_place_sensor_and_transducer() {
        let t = "WLZ=3.384,S1X=10.698,S1Y=-0.004,S1Z=9.060,APS=1,P1X=0.0,P2X=1.5,P2Y=2.0,P2Z=-3.0,\
                 MSX=14.574,MSY=-0.365,MSZ=5.717,MSD=0,MSR=0.920,MSP=-0.900,MSG=0.300,";
        let i = installation(t);
        assert_eq!(i.motion_sensor_angles_deg, [0.92, -0.9, 0.3]);
        let l = i.lever_arm_m().unwrap();
        assert!((l[0] - (10.698 - 14.574)).abs() < 1e-12, "no S2: the head S1");
        let with_rx = installation(&format!("{t}S2X=6.140,S2Y=-0.004,S2Z=9.155,"));
        assert_eq!(with_rx.transducer_m, Some([6.14, -0.004, 9.155]));
        let one_head = installation(&format!("{t}STC=1,S2X=6.140,S2Y=-0.004,S2Z=9.155,"));
        assert_eq!(one_head.transducer_m, Some([10.698, -0.004, 9.060]));
        assert_eq!(positioning_reference_m(t), [1.5, 2.0, -3.0]);
        assert_eq!(positioning_reference_m("APS=0,P1X=-7.887,P1Y=0.875,P1Z=-5.968"), [-7.887, 0.875, -5.968]);
    }
}
