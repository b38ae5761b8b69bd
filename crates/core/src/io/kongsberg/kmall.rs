//! `.kmall` (Kongsberg EM datagram format, doc. 410224 Rev. F–J): the datagrams a line is
//! made of, read one at a time from the file (only the decoded values are kept).
//!
//! Framing: every datagram starts with a 20-byte header (u32 numBytesDgm, 4-byte dgmType
//! such as `#MRZ`, u8 dgmVersion, u8 systemID, u16 echoSounderID, u32 time_sec, u32
//! time_nanosec) and ends with numBytesDgm repeated (checked: the format has no checksum).
//! Every part of a datagram is found through the size fields the format gives for it
//! (numBytesCmnPart, numBytesInfoData, numBytesPerTxSector, numBytesRxInfo,
//! numBytesPerClass, numBytesPerSounding), so the versions of the field (Rev. F to J, MRZ
//! versions 0 to 3), which append fields at the end of a part, read alike.
//!
//! Decoded: #MRZ (M partition: datagrams split in parts are joined; cmnPart: pingCnt,
//! rxFansPerPing, rxFanIndex, swathsPerPing, swathAlongPosition, txTransducerInd; pingInfo:
//! headingVessel_deg, soundSpeedAtTxDepth_mPerSec, txTransducerDepth_m,
//! z_waterLevelReRefPoint_m, latitude_deg, longitude_deg; txSectorInfo:
//! sectorTransmitDelay_sec; rxInfo: numSoundingsMaxMain, numExtraDetections; every
//! sounding: txSectorNumb, detectionType, detectionMethod, beamAngleReRx_deg,
//! twoWayTravelTime_sec, z/y/x_reRefPoint_m), #SKM (infoPart: sensorSystem,
//! numSamplesArray, numBytesPerSample; each KM binary sample: time_sec, time_nanosec,
//! status, roll_deg, pitch_deg, heading_deg, heave_m) and #IIP (install_txt). Every other
//! datagram is counted and skipped.

use super::{
    line_from_swaths, AttitudeSample, Convention, Fields, Installation, KongsbergError, KongsbergLine, Loc, Swath,
};
use std::collections::BTreeMap;
use std::io::{BufReader, Read};
use std::path::Path;

/// The header every datagram starts with, and the numBytesDgm it ends with.
const HEADER_BYTES: usize = 20;
const TRAILER_BYTES: usize = 4;

/// The largest datagram read: a #MRZ of 1,024 soundings with seabed image is about 200 kB,
/// a #MWC a few MB; a length beyond this is a corrupt file, not a datagram.
const MAX_DATAGRAM_BYTES: usize = 256 << 20;

/// Smallest sizes of the parts of #MRZ read here (the fields used end there).
const MIN_CMN_PART: usize = 12;
const MIN_PING_INFO: usize = 144;
const MIN_RX_INFO: usize = 32;
const MIN_SOUNDING: usize = 108;

/// SKM sample status bit: roll and pitch invalid.
const SKM_ROLL_PITCH_INVALID: u32 = 1 << 1;

/// The soundings of one #MRZ datagram (main soundings, then extra detections), as recorded.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Soundings {
    pub z_m: Vec<f64>,
    pub y_m: Vec<f64>,
    pub x_m: Vec<f64>,
    pub beam_angle_deg: Vec<f64>,
    pub travel_time_s: Vec<f64>,
    /// The transmit delay of the sounding's sector (txSectorInfo.sectorTransmitDelay_sec of
    /// its sounding.txSectorNumb; 0 where the number names no sector), seconds from the
    /// datagram's time.
    pub transmit_delay_s: Vec<f64>,
    pub detection_type: Vec<u8>,
    pub detection_method: Vec<u8>,
}

/// One #MRZ datagram: one receive fan of one swath of a ping.
#[derive(Debug, Clone, PartialEq)]
pub struct MrzPing {
    pub datagram: usize,
    pub offset: u64,
    pub dgm_version: u8,
    /// Midpoint of the first transmit pulse, seconds since 1970.
    pub time_s: f64,
    pub ping_counter: u16,
    pub rx_fans_per_ping: u8,
    pub rx_fan_index: u8,
    pub swaths_per_ping: u8,
    pub swath_along_position: u8,
    pub tx_transducer_index: u8,
    pub heading_deg: f64,
    pub sound_speed_m_s: f64,
    pub tx_transducer_depth_m: f64,
    pub z_water_level_m: f64,
    pub latitude_deg: f64,
    pub longitude_deg: f64,
    /// The first `number_main` soundings are the swath's; the rest are extra detections.
    pub number_main: usize,
    pub soundings: Soundings,
}

/// What a `.kmall` file holds for a line.
#[derive(Debug, Clone, Default)]
pub struct KmallFile {
    pub name: String,
    /// Datagrams by type (`#MRZ`, `#SKM`, …), every one in the file.
    pub datagrams: BTreeMap<String, usize>,
    pub pings: Vec<MrzPing>,
    /// Attitude samples in file order, with the sensor system that gave them.
    pub attitude: Vec<(u8, AttitudeSample)>,
    /// The first #IIP's installation text.
    pub installation_text: Option<String>,
    /// KM binary samples set aside because their status says roll and pitch are invalid.
    pub invalid_attitude_samples: usize,
}

/// Reads the datagrams of a `.kmall` file.
pub fn read(path: &Path) -> Result<KmallFile, KongsbergError> {
    let name = path.display().to_string();
    let io = |source| KongsbergError::Io { file: name.clone(), source };
    let file = std::fs::File::open(path).map_err(io)?;
    let size = file.metadata().map_err(io)?.len();
    let mut reader = BufReader::with_capacity(1 << 20, file);
    let mut out = KmallFile { name: name.clone(), ..KmallFile::default() };
    let mut buf = Vec::new();
    let mut joined: Option<Partial> = None;
    let (mut offset, mut index) = (0u64, 0usize);
    while offset < size {
        let left = size - offset;
        let mut loc = Loc { file: name.clone(), datagram: index, kind: "?".into(), offset };
        if left < 4 {
            return Err(truncated(&loc, "numBytesDgm", 4, left));
        }
        let mut len_bytes = [0u8; 4];
        reader.read_exact(&mut len_bytes).map_err(io)?;
        let len = u32::from_le_bytes(len_bytes) as usize;
        if !(HEADER_BYTES + TRAILER_BYTES..=MAX_DATAGRAM_BYTES).contains(&len) {
            return Err(invalid(
                &loc,
                "numBytesDgm",
                format!("{len} bytes is no datagram (24 to {MAX_DATAGRAM_BYTES})"),
            ));
        }
        if len as u64 > left {
            return Err(truncated(&loc, "datagram", len, left));
        }
        buf.resize(len, 0);
        buf[..4].copy_from_slice(&len_bytes);
        reader.read_exact(&mut buf[4..]).map_err(io)?;
        let kind = &buf[4..8];
        if kind[0] != b'#' || !kind[1..].iter().all(|c| c.is_ascii_alphanumeric()) {
            let detail = format!(
                "{:?} is no datagram type (#MRZ, #SKM, …): not a .kmall file, or a corrupt one",
                String::from_utf8_lossy(kind)
            );
            return Err(invalid(&loc, "dgmType", detail));
        }
        loc.kind = String::from_utf8_lossy(kind).into_owned();
        let trailing = u32::from_le_bytes(buf[len - 4..].try_into().expect("4 bytes")) as usize;
        if trailing != len {
            return Err(invalid(
                &loc,
                "numBytesDgm (repeated at the end)",
                format!("{trailing}, where the datagram starts with {len}"),
            ));
        }
        *out.datagrams.entry(loc.kind.clone()).or_insert(0) += 1;
        let fields = Fields { bytes: &buf[..len - TRAILER_BYTES], loc: &loc };
        match loc.kind.as_str() {
            "#MRZ" => match join_parts(&mut joined, &fields)? {
                Joined::Whole => out.pings.push(parse_mrz(&fields)?),
                Joined::Done(p) => out.pings.push(parse_mrz(&Fields { bytes: &p.bytes, loc: &p.loc })?),
                Joined::Pending => {}
            },
            "#SKM" => parse_skm(&fields, &mut out)?,
            "#IIP" if out.installation_text.is_none() => out.installation_text = Some(installation_text(&fields)?),
            _ => {}
        }
        offset += len as u64;
        index += 1;
    }
    if let Some(p) = joined {
        return Err(invalid(
            &p.loc,
            "partition",
            format!("part {} of {} is the last in the file", p.parts_seen, p.parts),
        ));
    }
    Ok(out)
}

/// A #MRZ split in parts, being joined.
struct Partial {
    loc: Loc,
    parts: u16,
    parts_seen: u16,
    bytes: Vec<u8>,
}

/// Where a #MRZ stands in its partition.
enum Joined {
    /// Not split: the datagram is the whole one.
    Whole,
    /// The last part read: the joined datagram, located at its first part.
    Done(Partial),
    /// A part read, more to come.
    Pending,
}

/// Joins the parts of a split #MRZ: the parts after the first add their bytes after the
/// header and partition.
fn join_parts(joined: &mut Option<Partial>, f: &Fields) -> Result<Joined, KongsbergError> {
    let parts = f.u16(20, "partition.numOfDgms")?;
    let part = f.u16(22, "partition.dgmNum")?;
    if parts <= 1 {
        if joined.is_some() {
            return Err(f.invalid("partition", "a whole datagram where the parts of a split one were expected"));
        }
        return Ok(Joined::Whole);
    }
    match joined {
        None if part == 1 => {
            *joined = Some(Partial { loc: f.loc.clone(), parts, parts_seen: 1, bytes: f.bytes.to_vec() });
        }
        Some(p) if part == p.parts_seen + 1 && parts == p.parts => {
            p.bytes.extend_from_slice(f.slice(24, f.bytes.len() - 24, "partition data")?);
            p.parts_seen = part;
        }
        _ => return Err(f.invalid("partition.dgmNum", format!("part {part} of {parts} out of order"))),
    }
    if joined.as_ref().is_some_and(|p| p.parts_seen == p.parts) {
        return Ok(Joined::Done(joined.take().expect("a partial")));
    }
    Ok(Joined::Pending)
}

/// The installation text of an #IIP datagram (without its trailing length): numBytesCmnPart
/// counts itself, info and status (6 bytes) and the text from byte 26.
pub(crate) fn installation_text(f: &Fields) -> Result<String, KongsbergError> {
    let n = usize::from(f.u16(20, "numBytesCmnPart")?).saturating_sub(6);
    let text = f.slice(26, n, "install_txt")?;
    Ok(String::from_utf8_lossy(text).trim_end_matches('\0').to_string())
}

fn time_s(f: &Fields, at: usize, field: &str) -> Result<f64, KongsbergError> {
    let sec = f.u32(at, field)?;
    let nanosec = f.u32(at + 4, field)?;
    Ok(f64::from(sec) + f64::from(nanosec) * 1e-9)
}

/// A part's size field, checked against the smallest size the fields read here need.
fn part_size(f: &Fields, at: usize, field: &str, min: usize) -> Result<usize, KongsbergError> {
    let n = usize::from(f.u16(at, field)?);
    if n < min {
        return Err(f.invalid(field, format!("{n} bytes, where the fields read need {min}")));
    }
    Ok(n)
}

fn parse_mrz(f: &Fields) -> Result<MrzPing, KongsbergError> {
    const CMN: usize = 24;
    let cmn_bytes = part_size(f, CMN, "cmnPart.numBytesCmnPart", MIN_CMN_PART)?;
    let pi = CMN + cmn_bytes;
    let info_bytes = part_size(f, pi, "pingInfo.numBytesInfoData", MIN_PING_INFO)?;
    let sectors = usize::from(f.u16(pi + 92, "pingInfo.numTxSectors")?);
    let sector_bytes = usize::from(f.u16(pi + 94, "pingInfo.numBytesPerTxSector")?);
    let rx = pi + info_bytes + sectors * sector_bytes;
    let mut delays = Vec::with_capacity(sectors);
    if sector_bytes >= 8 {
        for k in 0..sectors {
            delays.push(f.f32(pi + info_bytes + k * sector_bytes + 4, "txSectorInfo.sectorTransmitDelay_sec")?);
        }
    }
    let rx_bytes = part_size(f, rx, "rxInfo.numBytesRxInfo", MIN_RX_INFO)?;
    let main = usize::from(f.u16(rx + 2, "rxInfo.numSoundingsMaxMain")?);
    let sounding_bytes = part_size(f, rx + 6, "rxInfo.numBytesPerSounding", MIN_SOUNDING)?;
    let extra = usize::from(f.u16(rx + 26, "rxInfo.numExtraDetections")?);
    let classes = usize::from(f.u16(rx + 28, "rxInfo.numExtraDetectionClasses")?);
    let class_bytes = usize::from(f.u16(rx + 30, "rxInfo.numBytesPerClass")?);
    let first = rx + rx_bytes + classes * class_bytes;
    let count = main + extra;
    f.slice(first, count * sounding_bytes, "soundings")?;
    let mut s = Soundings::default();
    for k in 0..count {
        let at = first + k * sounding_bytes;
        s.detection_type.push(f.u8(at + 3, "sounding.detectionType")?);
        s.detection_method.push(f.u8(at + 4, "sounding.detectionMethod")?);
        s.beam_angle_deg.push(f.f32(at + 72, "sounding.beamAngleReRx_deg")?);
        s.travel_time_s.push(f.f32(at + 80, "sounding.twoWayTravelTime_sec")?);
        let sector = usize::from(f.u8(at + 2, "sounding.txSectorNumb")?);
        s.transmit_delay_s.push(delays.get(sector).copied().unwrap_or(0.0));
        s.z_m.push(f.f32(at + 96, "sounding.z_reRefPoint_m")?);
        s.y_m.push(f.f32(at + 100, "sounding.y_reRefPoint_m")?);
        s.x_m.push(f.f32(at + 104, "sounding.x_reRefPoint_m")?);
    }
    Ok(MrzPing {
        datagram: f.loc.datagram,
        offset: f.loc.offset,
        dgm_version: f.u8(8, "dgmVersion")?,
        time_s: time_s(f, 12, "time_sec")?,
        ping_counter: f.u16(CMN + 2, "cmnPart.pingCnt")?,
        rx_fans_per_ping: f.u8(CMN + 4, "cmnPart.rxFansPerPing")?,
        rx_fan_index: f.u8(CMN + 5, "cmnPart.rxFanIndex")?,
        swaths_per_ping: f.u8(CMN + 6, "cmnPart.swathsPerPing")?,
        swath_along_position: f.u8(CMN + 7, "cmnPart.swathAlongPosition")?,
        tx_transducer_index: f.u8(CMN + 8, "cmnPart.txTransducerInd")?,
        heading_deg: f.f32(pi + 96, "pingInfo.headingVessel_deg")?,
        sound_speed_m_s: f.f32(pi + 100, "pingInfo.soundSpeedAtTxDepth_mPerSec")?,
        tx_transducer_depth_m: f.f32(pi + 104, "pingInfo.txTransducerDepth_m")?,
        z_water_level_m: f.f32(pi + 108, "pingInfo.z_waterLevelReRefPoint_m")?,
        latitude_deg: f.f64(pi + 124, "pingInfo.latitude_deg")?,
        longitude_deg: f.f64(pi + 132, "pingInfo.longitude_deg")?,
        number_main: main,
        soundings: s,
    })
}

fn parse_skm(f: &Fields, out: &mut KmallFile) -> Result<(), KongsbergError> {
    const INFO: usize = 20;
    let info_bytes = part_size(f, INFO, "infoPart.numBytesInfoPart", 12)?;
    let system = f.u8(INFO + 2, "infoPart.sensorSystem")?;
    let samples = usize::from(f.u16(INFO + 6, "infoPart.numSamplesArray")?);
    let sample_bytes = part_size(f, INFO + 8, "infoPart.numBytesPerSample", 56)?;
    let first = INFO + info_bytes;
    f.slice(first, samples * sample_bytes, "samples")?;
    for k in 0..samples {
        let at = first + k * sample_bytes;
        if f.slice(at, 4, "KMdefault.dgmType")? != b"#KMB" {
            return Err(f.invalid("KMdefault.dgmType", format!("sample {k} is not a KM binary sample (#KMB)")));
        }
        if f.u32(at + 16, "KMdefault.status")? & SKM_ROLL_PITCH_INVALID != 0 {
            out.invalid_attitude_samples += 1;
            continue;
        }
        let sample = AttitudeSample {
            time_s: time_s(f, at + 8, "KMdefault.time_sec")?,
            roll_deg: f.f32(at + 40, "KMdefault.roll_deg")?,
            pitch_deg: f.f32(at + 44, "KMdefault.pitch_deg")?,
            heading_deg: f.f32(at + 48, "KMdefault.heading_deg")?,
            heave_down_m: f.f32(at + 52, "KMdefault.heave_m")?,
        };
        out.attitude.push((system, sample));
    }
    Ok(())
}

fn truncated(loc: &Loc, field: &str, needed: usize, left: u64) -> KongsbergError {
    KongsbergError::Truncated {
        loc: loc.clone(),
        field: field.into(),
        needed,
        available: usize::try_from(left).unwrap_or(usize::MAX),
    }
}

fn invalid(loc: &Loc, field: &str, detail: String) -> KongsbergError {
    KongsbergError::Invalid { loc: loc.clone(), field: field.into(), detail }
}

/// The installation of #IIP's text: entries separated by `,`, each `NAME:KEY=VALUE;…`.
/// The transducer is the receive array `TRAI_RX1` (`TRAI_HD1` on single-head systems,
/// `TRAI_TX1` where neither is given); the motion sensor the first `ATTI_n` whose `U` is
/// `ACTIVE`.
pub fn installation(text: &str) -> Installation {
    let entry = |name: &str| -> Option<Vec<(String, String)>> {
        text.split(',').find_map(|e| {
            let (n, rest) = e.split_once(':')?;
            (n.trim() == name).then(|| super::text_items(rest, &[';']))
        })
    };
    let get = super::number;
    let xyz = |items: &[(String, String)]| Some([get(items, "X")?, get(items, "Y")?, get(items, "Z")?]);
    // The receive array: where a beam's angle is measured from (TRAI_HD1 on a single head).
    let transducer = entry("TRAI_RX1").or_else(|| entry("TRAI_HD1")).or_else(|| entry("TRAI_TX1"));
    let active =
        (1..=2).find(|n| entry(&format!("ATTI_{n}")).is_some_and(|i| i.iter().any(|(k, v)| k == "U" && v == "ACTIVE")));
    let sensor_number = active.unwrap_or(1);
    let rx_roll = entry("TRAI_RX1").or_else(|| entry("TRAI_HD1")).and_then(|e| get(&e, "R")).unwrap_or(0.0);
    let sensor = entry(&format!("ATTI_{sensor_number}"));
    let angle = |key: &str| sensor.as_deref().and_then(|s| get(s, key)).unwrap_or(0.0);
    Installation {
        transducer_m: transducer.as_deref().and_then(xyz),
        receiver_roll_deg: vec![(0, rx_roll)],
        motion_sensor_m: sensor.as_deref().and_then(xyz),
        motion_sensor_angles_deg: [angle("R"), angle("P"), angle("H")],
        motion_sensor_delay_s: angle("D") * 1e-3,
        heading_offset_name: format!("ATTI_{sensor_number} H (#IIP)"),
        delay_name: format!("ATTI_{sensor_number} D (#IIP)"),
        // #IIP has no roll scale setting: a scale error is corrected in the sensor itself.
        roll_scale: Some(("the motion sensor's roll scale (no #IIP setting; 1 assumed)".into(), 1.0)),
        active_motion_sensor: sensor_number - 1,
        text: text.to_string(),
    }
}

/// The line of a `.kmall` file: one ping a swath (the receive fans of a swath joined), the
/// main soundings only (extra detections are in the water column), the attitude of the
/// active motion sensor. Also the file, for `dump`.
/// Per main sounding, seconds from the ping's time to its reception: its sector's transmit
/// delay plus its two-way travel time.
fn receive_offsets(s: &Soundings, main: usize) -> impl Iterator<Item = f64> + '_ {
    s.transmit_delay_s[..main].iter().zip(&s.travel_time_s[..main]).map(|(d, t)| d + t)
}

pub fn read_line(path: &Path) -> Result<(KmallFile, KongsbergLine), KongsbergError> {
    let file = read(path)?;
    let name = file.name.clone();
    if file.pings.is_empty() {
        return Err(KongsbergError::NoLine { file: name, detail: "no #MRZ datagram: no soundings".into() });
    }
    let mut warnings = Vec::new();
    let inst = match &file.installation_text {
        Some(t) => installation(t),
        None => {
            warnings.push(format!("{name}: no #IIP datagram: the installation is not known"));
            Installation::default()
        }
    };
    let system = u8::try_from(inst.active_motion_sensor).unwrap_or(0);
    let samples = super::attitude_of(&file.attitude, system);
    if file.invalid_attitude_samples > 0 {
        warnings.push(format!(
            "{name}: {} #SKM samples whose status says roll and pitch are invalid are set aside",
            file.invalid_attitude_samples
        ));
    }
    let rx_roll = inst.receiver_roll_deg.first().map_or(0.0, |r| r.1);
    let across =
        |a: &[f64]| a.iter().map(move |&x| super::across_angle_deg(x, rx_roll)).collect::<Vec<_>>().into_iter();
    let mut swaths: Vec<Swath> = Vec::new();
    let mut keys: Vec<(u16, u8)> = Vec::new();
    for p in &file.pings {
        let key = (p.ping_counter, p.swath_along_position);
        let s = &p.soundings;
        let main = p.number_main.min(s.z_m.len());
        let valid = (0..main).map(|k| s.detection_type[k] == 0 && s.detection_method[k] != 0);
        let recent = keys.len().saturating_sub(super::JOIN_WITHIN);
        let earlier = (p.rx_fans_per_ping > 1).then(|| keys[recent..].iter().rposition(|k| *k == key)).flatten();
        if let Some(w) = earlier.map(|k| &mut swaths[recent + k]) {
            // Another receive fan of the same swath.
            w.x_m.extend_from_slice(&s.x_m[..main]);
            w.y_m.extend_from_slice(&s.y_m[..main]);
            w.z_m.extend_from_slice(&s.z_m[..main]);
            w.valid.extend(valid);
            w.beam_angle_deg.as_mut().expect("set").extend(across(&s.beam_angle_deg[..main]));
            w.travel_time_s.as_mut().expect("set").extend_from_slice(&s.travel_time_s[..main]);
            w.receive_offset_s.as_mut().expect("set").extend(receive_offsets(s, main));
            continue;
        }
        keys.push(key);
        swaths.push(Swath {
            time_s: p.time_s,
            heading_deg: p.heading_deg,
            latitude_deg: Some(p.latitude_deg).filter(|l| l.abs() <= 90.0),
            longitude_deg: Some(p.longitude_deg).filter(|l| l.abs() <= 180.0),
            x_m: s.x_m[..main].to_vec(),
            y_m: s.y_m[..main].to_vec(),
            z_m: s.z_m[..main].to_vec(),
            valid: valid.collect(),
            beam_angle_deg: Some(across(&s.beam_angle_deg[..main]).collect()),
            travel_time_s: Some(s.travel_time_s[..main].to_vec()),
            receive_offset_s: Some(receive_offsets(s, main).collect()),
            to_waterline_m: if p.z_water_level_m.is_finite() { -p.z_water_level_m } else { 0.0 },
        });
    }
    let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| name.clone());
    let convention = Convention {
        transducer_from_origin_m: inst.transducer_m.unwrap_or([0.0; 3]),
        vertical_from_transducer: false,
        attitude_offsets_applied: false,
    };
    let mut line = line_from_swaths(&stem, swaths, convention, &samples, &inst);
    warnings.append(&mut line.warnings);
    line.warnings = warnings;
    Ok((file, line))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A #MRZ split in two parts (as the processing unit sends one over UDP) reads as the
    /// whole one; parts out of order are refused.
    #[test]
    fn a_split_mrz_is_joined() {
        let sim = crate::sim::simulate(&crate::sim::SimConfig { pings: 3, beams: 40, ..Default::default() });
        let whole = super::super::kmall_write::kmall_bytes(&sim.recorded).unwrap();
        // The file with its first #MRZ split after its partition into two parts.
        let split = |reversed: bool| {
            let (mut at, mut out, mut done) = (0, Vec::new(), false);
            while at < whole.len() {
                let n = u32::from_le_bytes(whole[at..at + 4].try_into().unwrap()) as usize;
                let d = &whole[at..at + n];
                if &d[4..8] == b"#MRZ" && !done {
                    let data = &d[24..n - 4];
                    let (a, b) = data.split_at(data.len() / 2);
                    let mut parts = vec![(1u16, a), (2u16, b)];
                    if reversed {
                        parts.reverse();
                    }
                    for (k, part) in parts {
                        let len = (24 + part.len() + 4) as u32;
                        out.extend_from_slice(&len.to_le_bytes());
                        out.extend_from_slice(&d[4..20]);
                        out.extend_from_slice(&2u16.to_le_bytes());
                        out.extend_from_slice(&k.to_le_bytes());
                        out.extend_from_slice(part);
                        out.extend_from_slice(&len.to_le_bytes());
                    }
                    done = true;
                } else {
                    out.extend_from_slice(d);
                }
                at += n;
            }
            out
        };
        let dir = std::env::temp_dir().join(format!("mrualign-split-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let write = |name: &str, bytes: &[u8]| {
            let p = dir.join(name);
            std::fs::write(&p, bytes).unwrap();
            p
        };
        let a = read(&write("whole.kmall", &whole)).unwrap();
        let b = read(&write("split.kmall", &split(false))).unwrap();
        assert_eq!(a.pings.len(), 3);
        assert_eq!(b.datagrams["#MRZ"], 4, "four parts of three pings counted");
        let soundings = |f: &KmallFile| f.pings.iter().map(|p| p.soundings.clone()).collect::<Vec<_>>();
        assert_eq!(soundings(&a), soundings(&b));
        assert_eq!(a.pings[0].time_s, b.pings[0].time_s);
        let e = read(&write("reversed.kmall", &split(true))).unwrap_err().to_string();
        assert!(e.contains("out of order"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn installation_text_gives_lever_arm_and_angles() {
        let text = "SYSTEM:EM 2042,TRAI_TX1:N=5001;X=-0.2;Y=0.5;Z=1.0,TRAI_RX1:N=5003;X=-0.512;Y=-0.090;Z=1.714;R=0.045;H=177.920,\
                    ATTI_1:X=0.100;Y=0.000;Z=0.500;R=0.000;P=0.000;H=1.250;D=0.000;U=ACTIVE,ATTI_2:U=NOT_SET,";
        let i = installation(text);
        assert_eq!(i.transducer_m, Some([-0.512, -0.090, 1.714]));
        assert_eq!(i.motion_sensor_angles_deg, [0.0, 0.0, 1.25]);
        let l = i.lever_arm_m().unwrap();
        assert!((l[0] + 0.612).abs() < 1e-12 && (l[2] - 1.214).abs() < 1e-12);
        assert_eq!(i.active_motion_sensor, 0);
        assert_eq!(installation("ATTI_1:U=NOT_SET").lever_arm_m(), None);
    }
}
