//! A line written as a new `.kmall` file (what `simulate --out line.kmall` makes, so that the
//! estimate has a known answer on this format): one #IIP, #SKM datagrams of KM binary
//! samples at the pings' times and their receptions (so that the reader, which takes roll
//! and pitch at a ping's reception and heave at its time, finds the line's attitude), one
//! #MRZ a ping. The layouts are Rev. G–H's (#MRZ version 2:
//! pingInfo 152 bytes, one 48-byte transmit sector, rxInfo 32 bytes, 120-byte soundings, no
//! seabed image; #SKM samples of 132 bytes with the delayed heave), which pykmall and this
//! module's reader read alike.
//!
//! The installation puts the motion sensor at the reference point (`ATTI_1` X = Y = Z = 0,
//! its heading offset H = the line's applied α) and the receive array at the line's lever
//! arm (`TRAI_RX1`); the water line is at the reference point. The soundings are the line's
//! beams in the file's coordinates (the inverse of `line_from_swaths`), the attitude samples
//! the MRU's measurement (the line's vessel attitude turned by its applied α). Beam angles
//! and travel times are the line's where it has them, else the back-computed ray's (angle
//! positive to port, 1,500 m/s).

use super::line::SOUND_SPEED_M_S;
use super::{reception_offset_s, Convention, KongsbergError};
use crate::geometry::{mru_from_vessel, BeamPosition, PingFrame, RollPitch};
use crate::survey::Line;

/// KM binary samples a #SKM datagram holds (a second of a 100 Hz sensor).
const SAMPLES_PER_SKM: usize = 100;
const SKM_SAMPLE_BYTES: usize = 132;
const PING_INFO_BYTES: usize = 152;
const TX_SECTOR_BYTES: usize = 48;
const RX_INFO_BYTES: usize = 32;
const SOUNDING_BYTES: usize = 120;

/// A datagram under construction: the header, then the body, then the length again.
struct Datagram(Vec<u8>);

impl Datagram {
    fn new(kind: &[u8; 4], version: u8, time_s: f64) -> Self {
        let mut b = Vec::with_capacity(256);
        b.extend_from_slice(&[0; 4]);
        b.extend_from_slice(kind);
        b.extend_from_slice(&[version, 0]);
        b.extend_from_slice(&2040u16.to_le_bytes());
        put_time(&mut b, time_s);
        Datagram(b)
    }
    fn finish(mut self, out: &mut Vec<u8>) {
        let n = (self.0.len() + 4) as u32;
        self.0[..4].copy_from_slice(&n.to_le_bytes());
        self.0.extend_from_slice(&n.to_le_bytes());
        out.extend_from_slice(&self.0);
    }
}

fn put_time(b: &mut Vec<u8>, time_s: f64) {
    let t = time_s.max(0.0);
    let sec = t.floor();
    let nanosec = ((t - sec) * 1e9).round().min(999_999_999.0);
    b.extend_from_slice(&(sec as u32).to_le_bytes());
    b.extend_from_slice(&(nanosec as u32).to_le_bytes());
}

fn put_f32(b: &mut [u8], at: usize, v: f64) {
    b[at..at + 4].copy_from_slice(&(v as f32).to_le_bytes());
}

fn put_u16(b: &mut [u8], at: usize, v: u16) {
    b[at..at + 2].copy_from_slice(&v.to_le_bytes());
}

/// The installation text of a line: the receive array at the lever arm from the motion
/// sensor, which is at the reference point.
fn installation_text(line: &Line) -> String {
    let [x, y, z] = line.lever_arm_m;
    format!(
        "OSCV:mrualign,EMXV:EM2040,PU_0,SN=1,\nSYSTEM:EM 2040 - simulated,TRAI_RX1:N=1;X={x:.3};Y={y:.3};Z={z:.3};R=0.000;P=0.000;H=0.000,\
         ATTI_1:X=0.000;Y=0.000;Z=0.000;R=0.000;P=0.000;H={:.3};D=0.000;M=Rotation;F=KM Binary;U=ACTIVE,ATTI_2:U=NOT_SET,",
        line.applied_alpha_deg
    )
}

/// The two-way travel times written for the beams of ping `i`: the line's, else the
/// back-computed rays' at 1,500 m/s.
fn travel_times_s(line: &Line, i: usize) -> Vec<f64> {
    let beams = line.beam_range(i);
    if let Some(t) = &line.beams.travel_time_s {
        return t[beams].to_vec();
    }
    let frame = PingFrame::new(
        RollPitch { roll: line.pings.roll[i], pitch: line.pings.pitch[i] },
        line.pings.heave_m[i],
        line.lever_arm_m,
    );
    let b = &line.beams;
    beams
        .map(|j| {
            let at = BeamPosition { along_m: b.along_m[j], across_m: b.across_m[j], depth_m: b.depth_m[j] };
            2.0 * frame.back_compute(at).norm() / SOUND_SPEED_M_S
        })
        .collect()
}

/// One KM binary sample to write: the attitude series at `time_s`, with the position and
/// heading of ping `ping` (the last at or before it).
struct Sample {
    time_s: f64,
    ping: usize,
    roll_deg: f64,
    pitch_deg: f64,
    heave_down_m: f64,
}

/// The samples that give each ping back the attitude of the line as the reader takes it: roll
/// and pitch at the ping's reception (its time plus the median of its beams' travel times,
/// as written: no transmit delay), heave at the ping's time. The two series are written at
/// the union of their times, each interpolated linearly between its own knots, so the reader
/// finds every knot as a sample of its own.
fn attitude_samples(line: &Line, measured: &dyn Fn(usize) -> RollPitch) -> Vec<Sample> {
    let pings = line.ping_count();
    let reception: Vec<f64> = (0..pings)
        .map(|i| {
            let valid = line.beam_range(i).zip(travel_times_s(line, i)).filter(|(j, _)| line.beams.valid[*j]);
            line.pings.time_s[i] + reception_offset_s(valid.map(|(_, t)| f64::from(t as f32)))
        })
        .collect();
    let mut angles: Vec<(f64, f64, f64)> = (0..pings)
        .map(|i| {
            let m = measured(i);
            (reception[i], m.roll.to_degrees(), m.pitch.to_degrees())
        })
        .collect();
    angles.sort_by(|a, b| a.0.total_cmp(&b.0));
    let heave: Vec<(f64, f64)> = (0..pings).map(|i| (line.pings.time_s[i], -line.pings.heave_m[i])).collect();
    let mut times: Vec<f64> = reception.iter().chain(&line.pings.time_s).copied().collect();
    times.sort_by(f64::total_cmp);
    times.dedup();
    let lerp = |knots: &[(f64, f64)], t: f64| {
        let k = knots.partition_point(|x| x.0 < t);
        match (knots.get(k.wrapping_sub(1)), knots.get(k)) {
            (_, Some(b)) if b.0 == t => b.1,
            (Some(a), Some(b)) => a.1 + (t - a.0) / (b.0 - a.0) * (b.1 - a.1),
            (Some(a), None) => a.1,
            (None, Some(b)) => b.1,
            (None, None) => 0.0,
        }
    };
    let roll: Vec<(f64, f64)> = angles.iter().map(|a| (a.0, a.1)).collect();
    let pitch: Vec<(f64, f64)> = angles.iter().map(|a| (a.0, a.2)).collect();
    times
        .into_iter()
        .map(|t| Sample {
            time_s: t,
            ping: line.pings.time_s.partition_point(|&p| p <= t).saturating_sub(1),
            roll_deg: lerp(&roll, t),
            pitch_deg: lerp(&pitch, t),
            heave_down_m: lerp(&heave, t),
        })
        .collect()
}

/// The bytes of `line` as a `.kmall` file; an error where a ping has more beams than #MRZ
/// counts (65,535).
pub fn kmall_bytes(line: &Line) -> Result<Vec<u8>, KongsbergError> {
    if let Some(i) = (0..line.ping_count()).find(|&i| line.beam_range(i).len() > usize::from(u16::MAX)) {
        let detail = format!("ping {i} has {} beams, more than the 65,535 a #MRZ counts", line.beam_range(i).len());
        return Err(KongsbergError::NoLine { file: line.name.clone(), detail });
    }
    let mut out = Vec::new();
    let t0 = line.pings.time_s.first().copied().unwrap_or(0.0);
    let mut iip = Datagram::new(b"#IIP", 0, t0);
    let text = installation_text(line);
    iip.0.extend_from_slice(&((text.len() + 6) as u16).to_le_bytes());
    iip.0.extend_from_slice(&[0; 4]);
    iip.0.extend_from_slice(text.as_bytes());
    iip.finish(&mut out);

    let alpha = line.applied_alpha_deg.to_radians();
    let measured = |i: usize| {
        let vessel = RollPitch { roll: line.pings.roll[i], pitch: line.pings.pitch[i] };
        if alpha != 0.0 {
            mru_from_vessel(vessel, alpha)
        } else {
            vessel
        }
    };
    let pings = line.ping_count();
    let samples = attitude_samples(line, &measured);
    for chunk in samples.chunks(SAMPLES_PER_SKM) {
        let mut skm = Datagram::new(b"#SKM", 1, chunk[0].time_s);
        let info = [12u16.to_le_bytes(), [0, 0], 1u16.to_le_bytes(), (chunk.len() as u16).to_le_bytes()];
        info.iter().for_each(|f| skm.0.extend_from_slice(f));
        skm.0.extend_from_slice(&(SKM_SAMPLE_BYTES as u16).to_le_bytes());
        skm.0.extend_from_slice(&0b1110u16.to_le_bytes());
        for k in chunk {
            let at = skm.0.len();
            skm.0.extend_from_slice(b"#KMB");
            skm.0.extend_from_slice(&120u16.to_le_bytes());
            skm.0.extend_from_slice(&1u16.to_le_bytes());
            put_time(&mut skm.0, k.time_s);
            skm.0.resize(at + SKM_SAMPLE_BYTES, 0);
            let s = &mut skm.0[at..];
            let i = k.ping;
            s[20..28].copy_from_slice(&line.pings.latitude_deg.as_ref().map_or(0.0, |l| l[i]).to_le_bytes());
            s[28..36].copy_from_slice(&line.pings.longitude_deg.as_ref().map_or(0.0, |l| l[i]).to_le_bytes());
            put_f32(s, 40, k.roll_deg);
            put_f32(s, 44, k.pitch_deg);
            put_f32(s, 48, line.pings.heading[i].to_degrees().rem_euclid(360.0));
            put_f32(s, 52, k.heave_down_m);
        }
        skm.finish(&mut out);
    }

    let convention = Convention {
        transducer_from_origin_m: line.lever_arm_m,
        vertical_from_transducer: false,
        attitude_offsets_applied: false,
    };
    for i in 0..pings {
        let frame = PingFrame::new(
            RollPitch { roll: line.pings.roll[i], pitch: line.pings.pitch[i] },
            line.pings.heave_m[i],
            line.lever_arm_m,
        );
        let beams = line.beam_range(i);
        let travel_times = travel_times_s(line, i);
        let mut d = Datagram::new(b"#MRZ", 2, line.pings.time_s[i]);
        d.0.extend_from_slice(&1u16.to_le_bytes());
        d.0.extend_from_slice(&1u16.to_le_bytes());
        let counter = (i % 65_536) as u16;
        let cmn = [12u16.to_le_bytes(), counter.to_le_bytes()];
        cmn.iter().for_each(|f| d.0.extend_from_slice(f));
        d.0.extend_from_slice(&[1, 0, 1, 0, 0, 0, 1, 0]);
        let pi = d.0.len();
        d.0.resize(pi + PING_INFO_BYTES + TX_SECTOR_BYTES + RX_INFO_BYTES, 0);
        {
            let p = &mut d.0[pi..];
            put_u16(p, 0, PING_INFO_BYTES as u16);
            put_u16(p, 92, 1);
            put_u16(p, 94, TX_SECTOR_BYTES as u16);
            put_f32(p, 96, line.pings.heading[i].to_degrees().rem_euclid(360.0));
            put_f32(p, 100, SOUND_SPEED_M_S);
            put_f32(p, 104, line.lever_arm_m[2]);
            p[124..132].copy_from_slice(&line.pings.latitude_deg.as_ref().map_or(f64::NAN, |l| l[i]).to_le_bytes());
            p[132..140].copy_from_slice(&line.pings.longitude_deg.as_ref().map_or(f64::NAN, |l| l[i]).to_le_bytes());
            let rx = &mut p[PING_INFO_BYTES + TX_SECTOR_BYTES..];
            put_u16(rx, 0, RX_INFO_BYTES as u16);
            put_u16(rx, 2, beams.len() as u16);
            put_u16(rx, 4, beams.clone().filter(|&j| line.beams.valid[j]).count() as u16);
            put_u16(rx, 6, SOUNDING_BYTES as u16);
        }
        for (n, j) in beams.enumerate() {
            let at = d.0.len();
            d.0.resize(at + SOUNDING_BYTES, 0);
            let b = BeamPosition {
                along_m: line.beams.along_m[j],
                across_m: line.beams.across_m[j],
                depth_m: line.beams.depth_m[j],
            };
            let v = frame.back_compute(b);
            let [x, y, z] = convention.file_coordinates(line, i, b);
            // Re the receive array, which the installation mounts with no roll.
            let angle_port_deg = line.beams.beam_angle_deg.as_ref().map_or(-v.y.atan2(v.z).to_degrees(), |a| -a[j]);
            let twtt = travel_times[n];
            let s = &mut d.0[at..];
            put_u16(s, 0, n as u16);
            let valid = line.beams.valid[j];
            s[3] = if valid { 0 } else { 2 };
            s[4] = if valid { 1 } else { 0 };
            put_f32(s, 12, 100.0);
            put_f32(s, 72, angle_port_deg);
            put_f32(s, 80, twtt);
            put_f32(s, 96, z);
            put_f32(s, 100, y);
            put_f32(s, 104, x);
        }
        d.finish(&mut out);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::{simulate, SimConfig};

    /// A written line reads back with every ping's attitude (roll and pitch at its reception,
    /// heave at its time) as the line holds it, to the file's f32: also where the reception
    /// comes several pings later (2 km deep, 2.7 s) and where the pings are farther apart than
    /// the reader interpolates across (2 s, more than `GAP_S`).
    #[test]
    fn the_attitude_reads_back_at_reception_and_ping() {
        for (depth_m, ping_interval_s) in [(40.0, 0.2), (2000.0, 0.5), (60.0, 2.0)] {
            let cfg = SimConfig { pings: 40, beams: 30, depth_m, ping_interval_s, ..Default::default() };
            let line = simulate(&cfg).recorded;
            let dir = std::env::temp_dir().join(format!("mrualign-kmall-write-{}", std::process::id()));
            std::fs::create_dir_all(&dir).unwrap();
            let path = dir.join(format!("d{depth_m}.kmall"));
            std::fs::write(&path, kmall_bytes(&line).unwrap()).unwrap();
            let back = super::super::kmall::read_line(&path).unwrap().1.line;
            let _ = std::fs::remove_file(&path);
            assert_eq!(back.ping_count(), line.ping_count(), "depth {depth_m} m");
            let worst = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
            let (roll, pitch) =
                (worst(&back.pings.roll, &line.pings.roll), worst(&back.pings.pitch, &line.pings.pitch));
            let heave = worst(&back.pings.heave_m, &line.pings.heave_m);
            // f32 holds a few degrees to 1e-6° and metres to 1e-6 m.
            assert!(
                roll.to_degrees() < 1e-5 && pitch.to_degrees() < 1e-5,
                "depth {depth_m} m: roll {roll}, pitch {pitch} rad"
            );
            assert!(heave < 1e-5, "depth {depth_m} m: heave {heave} m");
        }
    }
}
