//! A new GSF file from a line: what `simulate --out FILE.gsf` writes.
//!
//! A minimal valid file in the layout libgsf writes (GSF-v03.09, no checksums): the header
//! record; one processing parameters record (`APPLIED_TRANSDUCER_OFFSET` holds the line's
//! lever arm, at the parameter's 0.01 m; `APPLIED_MRU_HEADING=+00.00`); one swath bathymetry
//! ping record per ping with the 56-byte header and the subrecords scale factors, depth,
//! across-track and along-track (4-byte values at 1 mm), travel time (4 bytes at 1 µs) and
//! beam angle (2 bytes at 0.01°) where the line has them, and beam flags (0, or 0x01
//! "ignore" for invalid beams); and attitude records (id 12) holding each ping's roll,
//! pitch, heave and heading, at most 60 s to a record (section 4.3.14). Conventions are
//! those of [`super::line_from_gsf`] read backwards: heave positive down, depth and tide
//! correctors 0, so that reading the file gives the line back within the stored resolution.

use super::ping::{encode_value, put_value, ACROSS, ALONG, DEPTH};
use super::records::frame_record;
use super::subrecord_id as sid;
use super::{fill, record_id, GsfError, ScaleFactor};
use crate::survey::Line;

const VERSION: &str = "GSF-v03.09";

struct Array<'a> {
    id: u8,
    name: &'static str,
    values: &'a [f64],
    width: u8,
    signed: bool,
    scale: ScaleFactor,
}

fn array<'a>(id: u8, name: &'static str, values: &'a [f64], width: u8, signed: bool, scale: ScaleFactor) -> Array<'a> {
    Array { id, name, values, width, signed, scale }
}

fn scale(width: u8, multiplier: u32, offset: i32) -> ScaleFactor {
    let compression_flag = match width {
        1 => 0x10,
        2 => 0x20,
        _ => 0x40,
    };
    ScaleFactor { compression_flag, multiplier, offset }
}

fn invalid(file: &str, record: usize, field: &str, detail: String) -> GsfError {
    GsfError::Invalid { loc: super::Loc { file: file.to_string(), record, offset: 0 }, field: field.into(), detail }
}

fn centi_i16(file: &str, record: usize, field: &str, v: f64) -> Result<i16, GsfError> {
    let r = (v * 100.0).round();
    if !(r.is_finite() && r >= f64::from(i16::MIN) && r <= f64::from(i16::MAX)) {
        return Err(invalid(file, record, field, format!("{v} does not fit the 0.01-unit 2-byte field")));
    }
    Ok(r as i16)
}

/// Whole seconds and nanoseconds of a time in seconds since 1970.
fn split_time(file: &str, record: usize, t: f64) -> Result<(u32, u32), GsfError> {
    if !(t.is_finite() && t >= 0.0 && t < f64::from(u32::MAX)) {
        return Err(invalid(file, record, "time", format!("{t} s is not a time GSF holds (seconds since 1970)")));
    }
    let mut sec = t.floor();
    let mut nsec = ((t - sec) * 1e9).round();
    if nsec >= 1e9 {
        sec += 1.0;
        nsec -= 1e9;
    }
    Ok((sec as u32, nsec as u32))
}

fn processing_parameters(line: &Line, applied_alpha_deg: f64) -> Vec<u8> {
    let [dx, dy, dz] = line.lever_arm_m;
    let texts = [
        "REFERENCE TIME=1970/001 00:00:00".to_string(),
        "ROLL_COMPENSATED=YES".into(),
        "PITCH_COMPENSATED=YES".into(),
        "HEAVE_COMPENSATED=YES".into(),
        "TIDE_COMPENSATED=NO".into(),
        "DEPTH_CALCULATION=CORRECTED".into(),
        "MSB_APPLIED_TO_ATTITUDE=NO".into(),
        "APPLIED_DRAFT=+00.00".into(),
        format!("APPLIED_TRANSDUCER_OFFSET={dx:+06.2},{dy:+06.2},{dz:+06.2}"),
        "APPLIED_MRU_ROLL=+00.00".into(),
        "APPLIED_MRU_PITCH=+00.00".into(),
        format!("APPLIED_MRU_HEADING={}", super::format_angle_param(applied_alpha_deg)),
        "APPLIED_MRU_OFFSET=+00.00,+00.00,+00.00".into(),
    ];
    let mut b = Vec::new();
    b.extend_from_slice(&0u32.to_be_bytes());
    b.extend_from_slice(&0u32.to_be_bytes());
    b.extend_from_slice(&(texts.len() as u16).to_be_bytes());
    for t in texts {
        let mut s = t.into_bytes();
        s.push(0);
        b.extend_from_slice(&(s.len() as u16).to_be_bytes());
        b.extend_from_slice(&s);
    }
    b
}

/// One subrecord: identifier word (id in the top 8 bits, size in the low 24), then content.
fn subrecord(out: &mut Vec<u8>, id: u8, content: &[u8]) {
    out.extend_from_slice(&((u32::from(id) << 24) | content.len() as u32).to_be_bytes());
    out.extend_from_slice(content);
}

/// A new GSF file holding `line` (see the module comment); `file` names it in errors. A value
/// that does not fit its field is a [`GsfError::ValueOutOfRange`] naming the ping and beam.
pub fn file_from_line(line: &Line, file: &str) -> Result<Vec<u8>, GsfError> {
    file_from_line_with(line, file, None)
}

/// [`file_from_line`], each ping's depths below the water line where `depth_corrector_m`
/// gives, per ping, the metres from the line's depth to it (the transducer's depth below the
/// water line): the header's depth corrector (to its 0.01 m) holds it and every depth has it
/// added (GSF 4.3.4.1), so that libgsf reads depths below the water line and mrualign the
/// line's depths again.
pub fn file_from_line_with(line: &Line, file: &str, depth_corrector_m: Option<&[f64]>) -> Result<Vec<u8>, GsfError> {
    line.validate_shape().map_err(|source| GsfError::Line {
        file: file.to_string(),
        what: "the line\'s arrays do not fit together",
        source: Box::new(source),
    })?;
    let corrector_cm: Vec<i32> = match depth_corrector_m {
        Some(c) if c.len() != line.ping_count() => {
            return Err(invalid(
                file,
                0,
                "depth corrector",
                format!("{} values for {} pings", c.len(), line.ping_count()),
            ))
        }
        Some(c) => {
            c.iter().map(|&m| if m.is_finite() && m.abs() < 1e6 { (m * 100.0).round() as i32 } else { 0 }).collect()
        }
        None => vec![0; line.ping_count()],
    };
    let below_waterline: Vec<f64>;
    let depths: &[f64] = if depth_corrector_m.is_some() {
        below_waterline = (0..line.ping_count())
            .flat_map(|i| line.beam_range(i).map(move |j| (i, j)))
            .map(|(i, j)| line.beams.depth_m[j] + f64::from(corrector_cm[i]) / 100.0)
            .collect();
        &below_waterline
    } else {
        &line.beams.depth_m
    };
    let mut out = frame_record(record_id::HEADER, VERSION.as_bytes(), false);
    // A line that says an α was applied keeps saying it (to the 0.01° of the parameter): its
    // headers hold the MRU's attitude, which the reader turns back into the line's.
    let applied = super::line::round_centi(line.applied_alpha_deg);
    out.extend(frame_record(record_id::PROCESSING_PARAMETERS, &processing_parameters(line, applied), false));
    let turned: Vec<(f64, f64)> = (0..line.ping_count())
        .map(|i| {
            let v = crate::geometry::RollPitch::new(line.pings.roll[i], line.pings.pitch[i]);
            let m = if applied == 0.0 { v } else { crate::geometry::mru_from_vessel(v, applied.to_radians()) };
            (m.roll, m.pitch)
        })
        .collect();
    // Depths are unsigned: an offset keeps any beam above the reference storable.
    let min_depth = depths.iter().copied().filter(|d| d.is_finite()).fold(0.0f64, f64::min);
    let depth_offset = (-min_depth).ceil() as i32;
    let p = &line.pings;
    let record_of_ping = |i: usize| i + 2;
    for i in 0..line.ping_count() {
        let rec = record_of_ping(i);
        let r = line.beam_range(i);
        let n = u16::try_from(r.len())
            .map_err(|_| invalid(file, rec, "number of beams", format!("{} beams do not fit 2 bytes", r.len())))?;
        let (sec, nsec) = split_time(file, rec, p.time_s[i])?;
        let degrees_e7 = |v: Option<&Vec<f64>>, fill: f64| {
            let d = v.map_or(fill, |v| v[i]);
            (d * 1e7).round() as i32
        };
        let heading = (p.heading[i].to_degrees().rem_euclid(360.0) * 100.0).round() as u32 % 36_000;
        let mut b = Vec::with_capacity(64 + r.len() * 30);
        b.extend_from_slice(&sec.to_be_bytes());
        b.extend_from_slice(&nsec.to_be_bytes());
        b.extend_from_slice(&degrees_e7(p.longitude_deg.as_ref(), fill::LONGITUDE).to_be_bytes());
        b.extend_from_slice(&degrees_e7(p.latitude_deg.as_ref(), fill::LATITUDE).to_be_bytes());
        b.extend_from_slice(&n.to_be_bytes());
        b.extend_from_slice(&(n / 2).to_be_bytes()); // center beam
        b.extend_from_slice(&0u16.to_be_bytes()); // ping flags
        b.extend_from_slice(&0u16.to_be_bytes()); // reserved
        b.extend_from_slice(&0i16.to_be_bytes()); // tide corrector
        b.extend_from_slice(&corrector_cm[i].to_be_bytes()); // depth corrector (cm)
        b.extend_from_slice(&(heading as u16).to_be_bytes());
        b.extend_from_slice(&centi_i16(file, rec, "pitch", turned[i].1.to_degrees())?.to_be_bytes());
        b.extend_from_slice(&centi_i16(file, rec, "roll", turned[i].0.to_degrees())?.to_be_bytes());
        b.extend_from_slice(&centi_i16(file, rec, "heave", -p.heave_m[i])?.to_be_bytes());
        b.extend_from_slice(&(heading as u16).to_be_bytes()); // course
        b.extend_from_slice(&0u16.to_be_bytes()); // speed
        b.extend_from_slice(&0i32.to_be_bytes()); // height
        b.extend_from_slice(&0i32.to_be_bytes()); // separation
        b.extend_from_slice(&0i32.to_be_bytes()); // GPS tide corrector
        b.extend_from_slice(&0u16.to_be_bytes()); // spare

        let bm = &line.beams;
        let mut arrays = vec![
            array(DEPTH.id, DEPTH.name, &depths[r.clone()], 4, false, scale(4, 1000, depth_offset)),
            array(ACROSS.id, ACROSS.name, &bm.across_m[r.clone()], 4, true, scale(4, 1000, 0)),
            array(ALONG.id, ALONG.name, &bm.along_m[r.clone()], 4, true, scale(4, 1000, 0)),
        ];
        if let Some(t) = &bm.travel_time_s {
            arrays.push(array(sid::TRAVEL_TIME, "travel_time", &t[r.clone()], 4, false, scale(4, 1_000_000, 0)));
        }
        if let Some(a) = &bm.beam_angle_deg {
            arrays.push(array(sid::BEAM_ANGLE, "beam_angle", &a[r.clone()], 2, true, scale(2, 100, 0)));
        }
        let mut sf = Vec::new();
        sf.extend_from_slice(&(arrays.len() as u32 + 1).to_be_bytes());
        let flags_scale = scale(1, 1, 0);
        for (id, s) in arrays.iter().map(|a| (a.id, a.scale)).chain(std::iter::once((sid::BEAM_FLAGS, flags_scale))) {
            sf.extend_from_slice(&((u32::from(id) << 24) | (u32::from(s.compression_flag) << 16)).to_be_bytes());
            sf.extend_from_slice(&s.multiplier.to_be_bytes());
            sf.extend_from_slice(&s.offset.to_be_bytes());
        }
        subrecord(&mut b, sid::SCALE_FACTORS, &sf);
        for a in &arrays {
            let w = usize::from(a.width);
            let mut content = vec![0u8; a.values.len() * w];
            for (beam, (&v, slot)) in a.values.iter().zip(content.chunks_exact_mut(w)).enumerate() {
                let raw = encode_value(v, a.width, a.signed, &a.scale).map_err(|reason| GsfError::ValueOutOfRange {
                    file: file.to_string(),
                    ping: i,
                    record: rec,
                    beam,
                    field: a.name.to_string(),
                    reason,
                    no_offset_holds: false,
                })?;
                put_value(slot, raw, a.width);
            }
            subrecord(&mut b, a.id, &content);
        }
        let flags: Vec<u8> = bm.valid[r].iter().map(|&v| if v { 0 } else { 0x01 }).collect();
        subrecord(&mut b, sid::BEAM_FLAGS, &flags);
        out.extend(frame_record(record_id::SWATH_BATHYMETRY_PING, &b, false));
    }

    // Attitude records: each ping's attitude, a record per 60 s at most.
    let mut rec = record_of_ping(line.ping_count());
    let mut i = 0;
    while i < line.ping_count() {
        let (sec, nsec) = split_time(file, rec, p.time_s[i])?;
        let base = p.time_s[i];
        let mut samples = Vec::new();
        while i < line.ping_count() && p.time_s[i] - base < 60.0 && samples.len() < 6000 {
            let ms = ((p.time_s[i] - base) * 1000.0).round().max(0.0) as u16;
            let heading = (p.heading[i].to_degrees().rem_euclid(360.0) * 100.0).round() as u32 % 36_000;
            samples.extend_from_slice(&ms.to_be_bytes());
            samples.extend_from_slice(&centi_i16(file, rec, "attitude pitch", turned[i].1.to_degrees())?.to_be_bytes());
            samples.extend_from_slice(&centi_i16(file, rec, "attitude roll", turned[i].0.to_degrees())?.to_be_bytes());
            samples.extend_from_slice(&centi_i16(file, rec, "attitude heave", -p.heave_m[i])?.to_be_bytes());
            samples.extend_from_slice(&(heading as u16).to_be_bytes());
            i += 1;
        }
        let count = (samples.len() / 10) as u16;
        let mut b = Vec::with_capacity(10 + samples.len());
        b.extend_from_slice(&sec.to_be_bytes());
        b.extend_from_slice(&nsec.to_be_bytes());
        b.extend_from_slice(&count.to_be_bytes());
        b.extend_from_slice(&samples);
        out.extend(frame_record(record_id::ATTITUDE, &b, false));
        rec += 1;
    }
    Ok(out)
}
