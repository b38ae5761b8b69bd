//! Swaths of either Kongsberg format → [`Line`] (the conventions: the module comment of
//! `io::kongsberg`).

use super::{attitude_at, AttitudeSample, Installation};
use crate::geometry::{induced_heave_m, level_rotation, vessel_from_mru, BeamPosition, RollPitch};
use crate::survey::{Beams, Line, Pings};
use nalgebra::Vector3;

/// A sounding farther than this from the vessel in any coordinate is no sounding (the
/// deepest ocean is 11 km, the widest swath a few times the depth).
const MAX_SOUNDING_M: f64 = 100_000.0;

/// The sound speed that turns a slant range into a travel time where a file gives none (and
/// the `.kmall` writer's), m/s.
pub(super) const SOUND_SPEED_M_S: f64 = 1500.0;

/// The longest two-way travel time kept (a 12 km slant range at 1,500 m/s is 16 s).
const MAX_TRAVEL_TIME_S: f64 = 60.0;

/// What a format's soundings are measured from, and what its attitude already holds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Convention {
    /// The transducer from the soundings' origin, in the vessel frame, metres.
    pub transducer_from_origin_m: [f64; 3],
    /// Whether z is already from the transducer (`.all`), not from the origin (`.kmall`).
    pub vertical_from_transducer: bool,
    /// Whether the file's attitude has the motion sensor's installation angles and delay
    /// applied (`.all` attitude 65), rather than as the sensor gave it (`.kmall` #SKM).
    pub attitude_offsets_applied: bool,
}

/// One swath of a ping as a file gives it: soundings in a level, heading-aligned frame
/// (x forward, y starboard, z down), metres.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Swath {
    pub time_s: f64,
    pub heading_deg: f64,
    pub latitude_deg: Option<f64>,
    pub longitude_deg: Option<f64>,
    pub x_m: Vec<f64>,
    pub y_m: Vec<f64>,
    pub z_m: Vec<f64>,
    pub valid: Vec<bool>,
    /// Beam angles across the vessel, positive to starboard, where known: the file's angle re
    /// the receive array (positive to port) turned by the array's mounting roll,
    /// [`across_angle_deg`].
    pub beam_angle_deg: Option<Vec<f64>>,
    pub travel_time_s: Option<Vec<f64>>,
    /// Per beam, seconds from the ping's time to the beam's reception (its sector's transmit
    /// delay plus its two-way travel time), where the file gives them.
    pub receive_offset_s: Option<Vec<f64>>,
    /// What turns the file's z into the depth below the water line (`.kmall`:
    /// −z_waterLevelReRefPoint_m; `.all`: the transmit transducer's depth).
    pub to_waterline_m: f64,
}

/// A beam's angle across the vessel, positive to starboard, from its angle re the receive
/// array (positive to port, as both formats record it) and the array's mounting roll (`.kmall`
/// `TRAI_RX1 R`, `.all` `S2R`/`S3R`): −(angle + roll). The sign is the one the two receive
/// arrays of `EM2040_Belgica_0077.all`, rolled +35.54° and −34.13°, agree with: their
/// beams then point where their soundings are within 0.25° (the other sign is 70° off).
pub fn across_angle_deg(angle_re_array_deg: f64, array_roll_deg: f64) -> f64 {
    -(angle_re_array_deg + array_roll_deg)
}

/// The time from a ping to the reception the line takes its roll and pitch at: the median of
/// the valid beams' reception offsets (`offsets`, seconds; those that are no time left out),
/// 0 where there is none. The `.kmall` writer stamps its samples with the same.
pub fn reception_offset_s(offsets: impl Iterator<Item = f64>) -> f64 {
    let mut v: Vec<f64> = offsets.filter(|t| (0.0..=MAX_TRAVEL_TIME_S).contains(t)).collect();
    if v.is_empty() {
        return 0.0;
    }
    let mid = v.len() / 2;
    let (_, m, _) = v.select_nth_unstable_by(mid, f64::total_cmp);
    *m
}

/// RMS within-ping change of the pitch (the α term's, eq. 16) above which a line says it
/// holds the attitude of its median beam only, degrees.
const WITHIN_PING_DEG: f64 = 0.05;

/// What [`line_from_swaths`] gives: the line, the transducer's position and the per-ping
/// attitude the system applied (to turn a line back into the file's coordinates), and what
/// it found.
#[derive(Debug, Clone)]
pub struct KongsbergLine {
    pub line: Line,
    pub convention: Convention,
    /// Per ping, metres from the line's depth to the file's depth below the water line.
    pub depth_corrector_m: Vec<f64>,
    pub warnings: Vec<String>,
}

impl Convention {
    /// The file's coordinates of beam `b` of ping `i` of `line` (a line in this convention):
    /// the inverse of the conversion that made it.
    pub fn file_coordinates(&self, line: &Line, i: usize, b: BeamPosition) -> [f64; 3] {
        let att = RollPitch { roll: line.pings.roll[i], pitch: line.pings.pitch[i] };
        let t = level_rotation(att) * Vector3::from(self.transducer_from_origin_m);
        let t_z = if self.vertical_from_transducer { 0.0 } else { t.z };
        let vertical = b.depth_m + line.pings.heave_m[i] + induced_heave_m(line.lever_arm_m, att);
        [b.along_m + t.x, b.across_m + t.y, vertical + t_z]
    }
}

/// The line of `swaths` (any order: the line is in time order), with the attitude of
/// `samples` (sorted by time) and the installation `inst`. Swaths with no attitude within
/// reach are left out, and counted in a warning.
pub fn line_from_swaths(
    name: &str,
    mut swaths: Vec<Swath>,
    convention: Convention,
    samples: &[AttitudeSample],
    inst: &Installation,
) -> KongsbergLine {
    let mut warnings = Vec::new();
    let lever_arm_m = inst.lever_arm_m().unwrap_or_else(|| {
        warnings.push(format!(
            "{name}: the installation does not place both the transducer and the motion sensor: lever arm 0 \
             (give --lever to say what the system applied)"
        ));
        [0.0; 3]
    });
    let [r_off, p_off, h_off] = inst.motion_sensor_angles_deg;
    let unapplied = r_off != 0.0 || p_off != 0.0 || inst.motion_sensor_delay_s != 0.0;
    if unapplied && !convention.attitude_offsets_applied {
        warnings.push(format!(
            "{name}: the motion sensor's roll offset {r_off}°, pitch offset {p_off}° and delay {} s are not applied to \
             the attitude read",
            inst.motion_sensor_delay_s
        ));
    }
    // The heading offset the system applied: to be turned back where the file's attitude is
    // the sensor's; already in the attitude where the system recorded it applied.
    let alpha = if convention.attitude_offsets_applied { 0.0 } else { h_off.to_radians() };
    swaths.sort_by(|a, b| a.time_s.total_cmp(&b.time_s));
    let mut pings = Pings { latitude_deg: Some(Vec::new()), longitude_deg: Some(Vec::new()), ..Pings::default() };
    let mut beams = Beams {
        beam_angle_deg: swaths.iter().all(|s| s.beam_angle_deg.is_some()).then(Vec::new),
        travel_time_s: swaths.iter().all(|s| s.travel_time_s.is_some()).then(Vec::new),
        ..Beams::default()
    };
    let mut ping_offsets = vec![0];
    let mut depth_corrector_m = Vec::new();
    let (mut without_attitude, mut not_numbers) = (0, 0);
    let t = Vector3::from(convention.transducer_from_origin_m);
    let (mut from_range, mut spread_pitch_deg, mut spread_s) = (0, 0.0f64, 0.0f64);
    let (mut pitch_sq_deg2, mut spread_beams) = (0.0, 0usize);
    for s in &swaths {
        // Where the file has no reception times, the slant range from the transducer at
        // 1,500 m/s gives them to the sound speed's few per cent.
        let from_slant_range: Vec<f64>;
        let offsets: &[f64] = if let Some(o) = &s.receive_offset_s {
            o
        } else {
            from_range += 1;
            from_slant_range = (0..s.z_m.len())
                .map(|j| {
                    let d = [
                        s.x_m[j] - t.x,
                        s.y_m[j] - t.y,
                        s.z_m[j] - if convention.vertical_from_transducer { 0.0 } else { t.z },
                    ];
                    2.0 * d.iter().map(|c| c * c).sum::<f64>().sqrt() / SOUND_SPEED_M_S
                })
                .collect();
            &from_slant_range
        };
        let valid_offsets = || offsets.iter().zip(&s.valid).filter(|(_, v)| **v).map(|(o, _)| *o);
        let rx_s = reception_offset_s(valid_offsets());
        let (Some(a), Some(rx)) = (attitude_at(samples, s.time_s), attitude_at(samples, s.time_s + rx_s)) else {
            without_attitude += 1;
            continue;
        };
        for o in valid_offsets().filter(|o| (0.0..=MAX_TRAVEL_TIME_S).contains(o)) {
            if let Some(b) = attitude_at(samples, s.time_s + o) {
                let dp = b.pitch_deg - rx.pitch_deg;
                spread_pitch_deg = spread_pitch_deg.max(dp.abs());
                spread_s = spread_s.max((o - rx_s).abs());
                pitch_sq_deg2 += dp * dp;
                spread_beams += 1;
            }
        }
        // Roll and pitch at the reception, heave and heading at the ping (see the module's
        // comment).
        let measured = RollPitch { roll: rx.roll_deg.to_radians(), pitch: rx.pitch_deg.to_radians() };
        let vessel = if alpha != 0.0 { vessel_from_mru(measured, alpha) } else { measured };
        let heave_m = -a.heave_down_m;
        let t_level = level_rotation(vessel) * t;
        let t_z = if convention.vertical_from_transducer { 0.0 } else { t_level.z };
        let below = heave_m + induced_heave_m(lever_arm_m, vessel);
        // Below the water line: z + to_waterline = (line depth + below + t_z) + to_waterline.
        depth_corrector_m.push(below + t_z + s.to_waterline_m);
        pings.time_s.push(s.time_s);
        pings.roll.push(vessel.roll);
        pings.pitch.push(vessel.pitch);
        pings.heave_m.push(heave_m);
        let heading_deg = if s.heading_deg.is_finite() { s.heading_deg } else { a.heading_deg };
        pings.heading.push(heading_deg.to_radians());
        let (lat, lon) = (s.latitude_deg.unwrap_or(f64::NAN), s.longitude_deg.unwrap_or(f64::NAN));
        pings.latitude_deg.as_mut().expect("set").push(lat);
        pings.longitude_deg.as_mut().expect("set").push(lon);
        for j in 0..s.z_m.len() {
            let possible = [s.x_m[j], s.y_m[j], s.z_m[j]].iter().all(|c| c.abs() <= MAX_SOUNDING_M);
            if !possible {
                // In the line as an invalid beam at the transducer: no value is not a number.
                not_numbers += 1;
                beams.along_m.push(0.0);
                beams.across_m.push(0.0);
                beams.depth_m.push(0.0);
                beams.valid.push(false);
                continue;
            }
            beams.along_m.push(s.x_m[j] - t_level.x);
            beams.across_m.push(s.y_m[j] - t_level.y);
            beams.depth_m.push(s.z_m[j] - t_z - below);
            beams.valid.push(s.valid[j]);
        }
        // An impossible angle or time reads as 0 (its beam is
        // used all the same: the estimate does not take them).
        if let (Some(out), Some(a)) = (beams.beam_angle_deg.as_mut(), &s.beam_angle_deg) {
            out.extend(a.iter().map(|&x| if x.abs() <= 180.0 { x } else { 0.0 }));
        }
        if let (Some(out), Some(t)) = (beams.travel_time_s.as_mut(), &s.travel_time_s) {
            out.extend(t.iter().map(|&x| if (0.0..=MAX_TRAVEL_TIME_S).contains(&x) { x } else { 0.0 }));
        }
        ping_offsets.push(beams.depth_m.len());
    }
    if not_numbers > 0 {
        warnings.push(format!(
            "{name}: {not_numbers} soundings whose x, y or z is not a number or beyond {MAX_SOUNDING_M} m are set aside"
        ));
    }
    if from_range > 0 {
        warnings.push(format!(
            "{name}: {from_range} pings have no two-way travel times (no raw range and angle): their beams' reception \
             is taken from the slant range at 1,500 m/s"
        ));
    }
    let rms_pitch_deg = (pitch_sq_deg2 / spread_beams.max(1) as f64).sqrt();
    if rms_pitch_deg > WITHIN_PING_DEG {
        warnings.push(format!(
            "{name}: the beams of a ping are received up to {spread_s:.2} s from its median beam, and the pitch at \
             their reception differs from the median beam's by {rms_pitch_deg:.2}° RMS (up to {spread_pitch_deg:.2}°); \
             the line holds the median beam's attitude for all of them: to first order the difference is in \
             quadrature with the pitch (scatter in the α term, not bias)"
        ));
    }
    if without_attitude > 0 {
        warnings.push(format!(
            "{name}: {without_attitude} of {} pings have no attitude sample within {} s and are left out",
            swaths.len(),
            super::REACH_S
        ));
    }
    if pings.latitude_deg.as_ref().is_some_and(|l| l.iter().all(|x| x.is_nan())) {
        pings.latitude_deg = None;
        pings.longitude_deg = None;
    }
    let line = Line { name: name.to_string(), lever_arm_m, applied_alpha_deg: h_off, pings, ping_offsets, beams };
    KongsbergLine { line, convention, depth_corrector_m, warnings }
}
