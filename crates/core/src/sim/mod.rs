//! Synthetic survey lines as a multibeam sonar with a misaligned MRU would record them.
//!
//! Defaults are the paper's Fig. 3 case (α = 2°, lever arm 6, −3, 4 m, roll 10 s / 5°, pitch
//! 20 s / 5°) on the paper's field sonar (Seabeam 1180: 126 beams over 150°, 75 m of water).
//! The sea is a narrow-band random process around each period with some roll–pitch coupling,
//! not two pure sines. Each beam is a straight ray traced from the transducer (heave and
//! induced heave included) to the seafloor with the vessel's true attitude; the sonar then
//! records it with the attitude the MRU reports (exact model, `geometry::mru_from_vessel`).
//! The truth line records the same rays, with the same noise, under the true attitude.

use crate::geometry::{self, RollPitch};
use crate::survey::{Beams, Line, Pings};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use std::f64::consts::PI;

pub mod seafloor;

pub use crate::correct::inject_line;
pub use crate::survey::MotionRecord;
pub use seafloor::{Bedforms, Features, Seafloor, Terrain};

/// Where the vessel's roll, pitch and heave come from.
#[derive(Debug, Clone, Default, PartialEq)]
pub enum AttitudeSource {
    /// The narrow-band random sea of the periods and amplitudes in [`SimConfig`].
    #[default]
    RandomSea,
    /// A recorded series (real ship motion, say), replayed from its start at the ping times;
    /// the periods and amplitudes of [`SimConfig`] are then not used. A line longer than the
    /// series holds its last sample: check [`MotionRecord::duration_s`] first.
    Replay(MotionRecord),
}

#[derive(Debug, Clone)]
pub struct SimConfig {
    pub alpha_deg: f64,
    /// Roll scale error s: the vessel's roll is (1 + s) times the MRU's.
    pub roll_scale: f64,
    /// Latency: the sonar applies the attitude of `latency_s` earlier.
    pub latency_s: f64,
    pub lever_arm_m: [f64; 3],
    pub pings: usize,
    pub beams: usize,
    pub swath_deg: f64,
    pub depth_m: f64,
    pub ping_interval_s: f64,
    pub roll_period_s: f64,
    pub roll_amplitude_deg: f64,
    pub pitch_period_s: f64,
    pub pitch_amplitude_deg: f64,
    pub heave_period_s: f64,
    pub heave_amplitude_m: f64,
    pub speed_m_s: f64,
    pub course_deg: f64,
    pub terrain: Terrain,
    /// Range noise: σ = range_noise_m + range_noise_fraction · range.
    pub range_noise_m: f64,
    pub range_noise_fraction: f64,
    /// Beam pointing noise, degrees (1σ).
    pub angle_noise_deg: f64,
    /// Share of beams flagged as rejected.
    pub rejected_fraction: f64,
    pub seed: u64,
    pub attitude: AttitudeSource,
    /// What is added to the terrain preset (seafloor.rs).
    pub features: Features,
    /// Roll and pitch (of the random sea or of a replay) times this; heave too.
    pub motion_gain: f64,
    /// The line runs back over the ground of a line of this course and length: heading
    /// turned by 180°, from its end to its start.
    pub reciprocal: bool,
    /// Share of valid beams whose range carries a spike of 5–30% (multipath, a fish): in the
    /// recorded line and in the truth alike.
    pub spike_fraction: f64,
    /// Pings (evenly spread) whose recorded pitch holds 327.67°, the largest value of GSF's
    /// 2-byte field: a header spike seen in real files.
    pub fill_pings: usize,
    /// The true lever arm less the one the sonar applied (`lever_arm_m`), metres: the rays
    /// leave from the true transducer, the sonar georeferences them from the applied one.
    pub lever_error_m: [f64; 3],
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            alpha_deg: 2.0,
            roll_scale: 0.0,
            latency_s: 0.0,
            lever_arm_m: [6.0, -3.0, 4.0],
            pings: 2400,
            beams: 126,
            swath_deg: 150.0,
            depth_m: 75.0,
            ping_interval_s: 0.5,
            roll_period_s: 10.0,
            roll_amplitude_deg: 5.0,
            pitch_period_s: 20.0,
            pitch_amplitude_deg: 5.0,
            heave_period_s: 8.0,
            heave_amplitude_m: 0.5,
            speed_m_s: 4.0,
            course_deg: 35.0,
            terrain: Terrain::Sandwaves,
            range_noise_m: 0.02,
            range_noise_fraction: 0.0005,
            angle_noise_deg: 0.02,
            rejected_fraction: 0.005,
            seed: 1,
            attitude: AttitudeSource::RandomSea,
            features: Features::default(),
            motion_gain: 1.0,
            reciprocal: false,
            spike_fraction: 0.0,
            fill_pings: 0,
            lever_error_m: [0.0; 3],
        }
    }
}

/// A simulated line: what the sonar recorded, and the same survey without the misalignment.
pub struct Simulated {
    pub recorded: Line,
    pub truth: Line,
    /// The vessel's true roll and pitch per ping.
    pub vessel_attitude: Vec<RollPitch>,
}

/// A narrow-band random sea: a sum of sinusoids with frequencies spread ±5% (1σ) around
/// 1/period and random phases, scaled so that its standard deviation is amplitude/√2 (the
/// standard deviation of a sine of that amplitude).
struct NarrowBand {
    components: Vec<(f64, f64, f64)>, // (angular frequency, amplitude, phase)
}

impl NarrowBand {
    fn new(rng: &mut ChaCha8Rng, period_s: f64, amplitude: f64) -> Self {
        let n = 48;
        let spread = Normal::new(1.0, 0.05).unwrap();
        let mut components: Vec<(f64, f64, f64)> = (0..n)
            .map(|_| {
                let f = f64::max(spread.sample(rng), 0.5) / period_s;
                // Rayleigh-distributed amplitudes, as in a random-phase sea.
                let u: f64 = rng.gen_range(1e-12..1.0);
                (2.0 * PI * f, (-2.0 * u.ln()).sqrt(), rng.gen_range(0.0..2.0 * PI))
            })
            .collect();
        let var: f64 = components.iter().map(|c| c.1 * c.1 / 2.0).sum();
        let scale = amplitude / (2.0 * var).sqrt();
        for c in &mut components {
            c.1 *= scale;
        }
        Self { components }
    }

    fn at(&self, t: f64) -> f64 {
        self.components.iter().map(|&(w, a, ph)| a * (w * t + ph).sin()).sum()
    }
}

/// Simulates one line.
pub fn simulate(cfg: &SimConfig) -> Simulated {
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    let roll_sea = NarrowBand::new(&mut rng, cfg.roll_period_s, cfg.roll_amplitude_deg.to_radians());
    let pitch_sea = NarrowBand::new(&mut rng, cfg.pitch_period_s, cfg.pitch_amplitude_deg.to_radians());
    let heave_sea = NarrowBand::new(&mut rng, cfg.heave_period_s, cfg.heave_amplitude_m);
    let yaw_sea = NarrowBand::new(&mut rng, 30.0, 1f64.to_radians());
    // Roll–pitch coupling: each carries a tenth of the other, rescaled to its amplitude.
    let coupling: f64 = 0.1;
    let norm = 1.0 / (1.0 + coupling * coupling).sqrt();
    let alpha = cfg.alpha_deg.to_radians();
    let noise = Normal::new(0.0, 1.0).unwrap();
    let half_swath = cfg.swath_deg.to_radians() / 2.0;

    let p = cfg.pings;
    let nb = cfg.beams;
    let mut rec_pings = Pings {
        latitude_deg: Some(Vec::with_capacity(p)),
        longitude_deg: Some(Vec::with_capacity(p)),
        ..Default::default()
    };
    let mut rec = Beams {
        beam_angle_deg: Some(Vec::with_capacity(p * nb)),
        travel_time_s: Some(Vec::with_capacity(p * nb)),
        ..Default::default()
    };
    let mut truth = rec.clone();
    let mut truth_roll = Vec::with_capacity(p);
    let mut truth_pitch = Vec::with_capacity(p);
    let mut vessel_attitude = Vec::with_capacity(p);
    let (lat0, lon0) = (30.5f64, 122.8f64);
    let metres_per_deg_lat = 111_132.0;
    let metres_per_deg_lon = 111_320.0 * lat0.to_radians().cos();
    let course = cfg.course_deg.to_radians();
    let mut ping_offsets = vec![0usize];

    // The sea over the line, scaled so that each series has exactly the requested equivalent
    // sine amplitude (√2·σ) over the line: a narrow-band sea is groupy, and a 20-minute line
    // would otherwise see anywhere between 4° and 6°.
    let times: Vec<f64> = (0..p).map(|i| i as f64 * cfg.ping_interval_s).collect();
    let scaled = |f: &dyn Fn(f64) -> f64, amplitude: f64| -> (f64, f64) {
        let x: Vec<f64> = times.iter().map(|&t| f(t)).collect();
        let mean = x.iter().sum::<f64>() / p.max(1) as f64;
        let sd = (x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / p.max(1) as f64).sqrt();
        (mean, if sd > 0.0 { amplitude / (2f64.sqrt() * sd) } else { 0.0 })
    };
    let roll_raw = |t: f64| norm * (roll_sea.at(t) + coupling * pitch_sea.at(t));
    let pitch_raw = |t: f64| norm * (pitch_sea.at(t) + coupling * roll_sea.at(t));
    let (roll_mean, roll_scale) = scaled(&roll_raw, cfg.roll_amplitude_deg.to_radians());
    let (pitch_mean, pitch_scale) = scaled(&pitch_raw, cfg.pitch_amplitude_deg.to_radians());
    let (heave_mean, heave_scale) = scaled(&|t| heave_sea.at(t), cfg.heave_amplitude_m);
    // The vessel's attitude and heave at any time: the random sea, or a recording replayed.
    let gain = cfg.motion_gain;
    let motion_at = |t: f64| -> (RollPitch, f64) {
        match &cfg.attitude {
            AttitudeSource::RandomSea => (
                RollPitch::new(
                    gain * (roll_raw(t) - roll_mean) * roll_scale,
                    gain * (pitch_raw(t) - pitch_mean) * pitch_scale,
                ),
                gain * (heave_sea.at(t) - heave_mean) * heave_scale,
            ),
            AttitudeSource::Replay(rec) => {
                let (r, p, h) = rec.at(t);
                (RollPitch::new(gain * r, gain * p), gain * h)
            }
        }
    };
    let floor = Seafloor::new(cfg.terrain, cfg.depth_m, &cfg.features);
    // A reciprocal line runs from the end of the line of this course back to its start.
    let (dir, start_m) =
        if cfg.reciprocal { (-1.0, cfg.speed_m_s * times.last().copied().unwrap_or(0.0)) } else { (1.0, 0.0) };
    let spike = rand_distr::Uniform::new(0.05, 0.30);
    let fill_every = if cfg.fill_pings > 0 { (p / (cfg.fill_pings + 1)).max(1) } else { usize::MAX };

    for i in 0..p {
        let t = times[i];
        let (vessel, heave_m) = motion_at(t);
        // What the sonar applies: the MRU's reading of the attitude `latency_s` earlier, its
        // roll short by the scale error (r = (1 + s)·r′).
        let mru = geometry::mru_from_vessel(motion_at(t - cfg.latency_s).0, alpha);
        let measured = RollPitch::new(mru.roll / (1.0 + cfg.roll_scale), mru.pitch);
        let yaw = yaw_sea.at(t);
        let heading = course + yaw + if cfg.reciprocal { PI } else { 0.0 };
        // Terrain coordinates of the transducer: along the course, with a small sway.
        let along0 = start_m + dir * cfg.speed_m_s * t;
        let across0 = 3.0 * (2.0 * PI * t / 300.0).sin();
        let north = along0 * course.cos() - across0 * course.sin();
        let east = along0 * course.sin() + across0 * course.cos();
        rec_pings.time_s.push(t);
        rec_pings.roll.push(measured.roll);
        let header_spike = cfg.fill_pings > 0 && (i + 1) % fill_every == 0 && (i + 1) / fill_every <= cfg.fill_pings;
        rec_pings.pitch.push(if header_spike { 327.67f64.to_radians() } else { measured.pitch });
        rec_pings.heave_m.push(heave_m);
        rec_pings.heading.push(heading.rem_euclid(2.0 * PI));
        rec_pings.latitude_deg.as_mut().unwrap().push(lat0 + north / metres_per_deg_lat);
        rec_pings.longitude_deg.as_mut().unwrap().push(lon0 + east / metres_per_deg_lon);
        truth_roll.push(vessel.roll);
        truth_pitch.push(vessel.pitch);
        vessel_attitude.push(vessel);

        let a_true = geometry::level_rotation(vessel);
        let true_lever: [f64; 3] = std::array::from_fn(|k| cfg.lever_arm_m[k] + cfg.lever_error_m[k]);
        let transducer_down_m = -(heave_m + geometry::induced_heave_m(true_lever, vessel));
        let (sy, cy) = yaw.sin_cos();
        for b in 0..nb {
            let theta = -half_swath + 2.0 * half_swath * b as f64 / (nb - 1).max(1) as f64;
            // The ray actually travels at θ + pointing noise; the sonar believes θ.
            let theta_true = theta + cfg.angle_noise_deg.to_radians() * noise.sample(&mut rng);
            let d = a_true * geometry::transducer_vector(1.0, theta_true, 0.0);
            let mut range = cfg.depth_m / d.z.max(0.05);
            for _ in 0..8 {
                let (x, y) = (range * d.x, range * d.y);
                let along = along0 + dir * (x * cy - y * sy);
                let across = across0 + dir * (x * sy + y * cy);
                let floor = floor.depth_m(along, across);
                range = (floor - transducer_down_m) / d.z.max(0.05);
            }
            let sigma = cfg.range_noise_m + cfg.range_noise_fraction * range;
            let mut measured_range = range + sigma * noise.sample(&mut rng);
            if cfg.spike_fraction > 0.0 && rng.gen::<f64>() < cfg.spike_fraction {
                let sign = if rng.gen::<bool>() { 1.0 } else { -1.0 };
                measured_range *= 1.0 + sign * spike.sample(&mut rng);
            }
            let v = geometry::transducer_vector(measured_range, theta, 0.0);
            let valid = rng.gen::<f64>() >= cfg.rejected_fraction;
            for (beams, att, lever) in [(&mut rec, measured, cfg.lever_arm_m), (&mut truth, vessel, true_lever)] {
                let pos = geometry::georeference(v, att, heave_m, lever);
                beams.along_m.push(pos.along_m);
                beams.across_m.push(pos.across_m);
                beams.depth_m.push(pos.depth_m);
                beams.valid.push(valid);
                beams.beam_angle_deg.as_mut().unwrap().push(theta.to_degrees());
                beams.travel_time_s.as_mut().unwrap().push(2.0 * measured_range / 1500.0);
            }
        }
        ping_offsets.push(rec.depth_m.len());
    }

    let recorded = Line {
        name: format!("sim-alpha{}-seed{}", cfg.alpha_deg, cfg.seed),
        lever_arm_m: cfg.lever_arm_m,
        applied_alpha_deg: 0.0,
        pings: rec_pings.clone(),
        ping_offsets: ping_offsets.clone(),
        beams: rec,
    };
    let truth = Line {
        name: format!("sim-truth-seed{}", cfg.seed),
        lever_arm_m: cfg.lever_arm_m,
        applied_alpha_deg: 0.0,
        pings: Pings { roll: truth_roll, pitch: truth_pitch, ..rec_pings },
        ping_offsets,
        beams: truth,
    };
    Simulated { recorded, truth, vessel_attitude }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn small(alpha_deg: f64) -> SimConfig {
        SimConfig { pings: 400, alpha_deg, ..Default::default() }
    }

    #[test]
    fn seeded_and_reproducible() {
        let a = simulate(&small(2.0));
        let b = simulate(&small(2.0));
        assert!(a.recorded == b.recorded, "the same seed gave two surveys");
        let c = simulate(&SimConfig { seed: 7, ..small(2.0) });
        assert_ne!(a.recorded.beams.depth_m, c.recorded.beams.depth_m);
        a.recorded.validate_shape().unwrap();
        a.truth.validate_shape().unwrap();
    }

    #[test]
    fn zero_alpha_records_the_truth() {
        let s = simulate(&small(0.0));
        let worst =
            s.recorded.beams.depth_m.iter().zip(&s.truth.beams.depth_m).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        assert!(worst < 1e-9, "recorded and truth differ by {worst} m");
    }

    #[test]
    fn attitude_has_the_requested_periods_and_amplitudes() {
        let s = simulate(&SimConfig { pings: 4800, ..Default::default() });
        let std = |x: &[f64]| {
            let m = x.iter().sum::<f64>() / x.len() as f64;
            (x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / x.len() as f64).sqrt()
        };
        let roll: Vec<f64> = s.vessel_attitude.iter().map(|a| a.roll.to_degrees()).collect();
        let pitch: Vec<f64> = s.vessel_attitude.iter().map(|a| a.pitch.to_degrees()).collect();
        // Equivalent sine amplitude √2·σ of 5°.
        for x in [&roll, &pitch] {
            let amp = std(x) * 2f64.sqrt();
            assert!((amp - 5.0).abs() < 1e-9, "amplitude {amp}");
        }
        // Mean zero-up-crossing period near the nominal period.
        let period = |x: &[f64]| {
            let ups = x.windows(2).filter(|w| w[0] < 0.0 && w[1] >= 0.0).count();
            x.len() as f64 * 0.5 / ups as f64
        };
        assert!((period(&roll) - 10.0).abs() < 1.5, "roll period {}", period(&roll));
        assert!((period(&pitch) - 20.0).abs() < 3.0, "pitch period {}", period(&pitch));
    }

    #[test]
    fn misalignment_error_follows_sin_pitch_on_outer_beams() {
        // eq. 16: E/Z ≈ tanθ · sin α · sin p′ on the outer beams.
        let s = simulate(&SimConfig {
            terrain: Terrain::Flat,
            range_noise_m: 0.0,
            range_noise_fraction: 0.0,
            angle_noise_deg: 0.0,
            ..small(2.0)
        });
        let line = &s.recorded;
        let mut num = 0.0;
        let mut den = 0.0;
        for i in 0..line.ping_count() {
            let r = line.beam_range(i);
            let b = r.start + 110; // a starboard mid-outer beam
            let e = (line.beams.depth_m[b] - s.truth.beams.depth_m[b]) / s.truth.beams.depth_m[b];
            let g = (s.truth.beams.across_m[b] / (s.truth.beams.depth_m[b])) * line.pings.pitch[i].sin();
            num += e * g;
            den += g * g;
        }
        let k = num / den;
        assert!((k - 2f64.to_radians().sin()).abs() < 0.1 * 2f64.to_radians().sin(), "slope {k}");
    }

    #[test]
    fn rays_land_on_the_seafloor() {
        let cfg = SimConfig {
            range_noise_m: 0.0,
            range_noise_fraction: 0.0,
            angle_noise_deg: 0.0,
            terrain: Terrain::Slope,
            ..small(0.0)
        };
        let s = simulate(&cfg);
        let line = &s.truth;
        // On the slope the depth is 75 + 0.02·(across position in track coordinates).
        let i = 123;
        for b in line.beam_range(i) {
            let t = line.pings.time_s[i];
            let yaw = line.pings.heading[i] - cfg.course_deg.to_radians();
            let across = 3.0 * (2.0 * PI * t / 300.0).sin()
                + line.beams.along_m[b] * yaw.sin()
                + line.beams.across_m[b] * yaw.cos();
            let expected = 75.0 + 0.02 * across;
            assert!(
                (line.beams.depth_m[b] - expected).abs() < 1e-3,
                "beam {b}: {} vs {expected}",
                line.beams.depth_m[b]
            );
        }
    }
}
