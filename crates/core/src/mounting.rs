//! The joint error model: the vessel's attitude from the MRU's under yaw misalignment α, roll
//! scale s (r = (1 + s)·r′), latency τ (the attitude of a ping is the MRU's at t + τ), and a
//! lever arm correction (ddx, ddy, ddz) through induced heave (eq. 5). Each maps to the
//! per-ping coefficients of the engines' linear residual model (engine/mod.rs), so every
//! engine evaluates them as it evaluates α.

use crate::geometry::{self, RollPitch};
use serde::{Deserialize, Serialize};

/// Number of joint parameters.
pub const PARAMS: usize = 6;
/// Their names, in the order of [`Params::to_array`].
pub const NAMES: [&str; PARAMS] = ["alpha_deg", "roll_scale", "latency_s", "lever_dx_m", "lever_dy_m", "lever_dz_m"];

#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Params {
    pub alpha_deg: f64,
    pub roll_scale: f64,
    pub latency_s: f64,
    /// Correction to the lever arm the sonar applied, metres (x forward, y starboard, z down).
    pub lever_delta_m: [f64; 3],
}

impl Params {
    pub fn to_array(&self) -> [f64; PARAMS] {
        let [x, y, z] = self.lever_delta_m;
        [self.alpha_deg, self.roll_scale, self.latency_s, x, y, z]
    }
    pub fn from_array(a: [f64; PARAMS]) -> Self {
        Self { alpha_deg: a[0], roll_scale: a[1], latency_s: a[2], lever_delta_m: [a[3], a[4], a[5]] }
    }
}

/// The value of a sampled series at time `t` by local Lagrange interpolation through six
/// samples around `t` (quintic; shifted inwards at the ends); held beyond the ends. A 10 s roll sampled
/// every 0.5 s is read between pings to about 1e-5 of its amplitude, well below what a
/// latency of milliseconds changes.
pub fn interpolate(times: &[f64], values: &[f64], t: f64) -> f64 {
    interpolate_pair(times, values, values, t).0
}

/// [`interpolate`] of two series sampled at the same times, the weights found once.
pub fn interpolate_pair(times: &[f64], a: &[f64], b: &[f64], t: f64) -> (f64, f64) {
    let n = times.len();
    if n == 0 {
        return (f64::NAN, f64::NAN);
    }
    if n == 1 || t <= times[0] {
        return (a[0], b[0]);
    }
    if t >= times[n - 1] {
        return (a[n - 1], b[n - 1]);
    }
    let i = times.partition_point(|&x| x <= t); // times[i-1] <= t < times[i]
    let lo = i.saturating_sub(3).min(n.saturating_sub(6));
    let hi = (lo + 6).min(n);
    let (mut sa, mut sb) = (0.0, 0.0);
    for k in lo..hi {
        let mut w = 1.0;
        for l in lo..hi {
            if l != k {
                let den = times[k] - times[l];
                if den == 0.0 {
                    return (a[i - 1], b[i - 1]);
                }
                w *= (t - times[l]) / den;
            }
        }
        sa += w * a[k];
        sb += w * b[k];
    }
    (sa, sb)
}

/// The MRU's attitude series of a line, with what the model needs of it.
#[derive(Debug, Clone)]
pub struct AttitudeSeries {
    pub time_s: Vec<f64>,
    pub roll: Vec<f64>,
    pub pitch: Vec<f64>,
    /// The lever arm the sonar applied.
    pub lever_arm_m: [f64; 3],
}

/// The MRU's roll and pitch of every ping read `latency_s` late: what a latency candidate
/// changes, computed once for every candidate that shares it (the refinement grid holds many
/// α and s at one τ; the interpolation is most of a candidate's cost otherwise).
#[derive(Debug, Clone)]
pub struct Delayed {
    pub latency_s: f64,
    pub roll: Vec<f64>,
    /// (sin p′, cos p′) of the pitch read late.
    pub pitch_sin_cos: Vec<(f64, f64)>,
}

impl Delayed {
    /// Per ping, (sin, cos) of the MRU's roll scaled by 1 + `roll_scale` and of its pitch,
    /// read late: what [`geometry::candidate_coefficients`] turns into a candidate's
    /// coefficients without trigonometry, for any α.
    pub fn scaled(&self, roll_scale: f64) -> Vec<[f64; 4]> {
        self.scaled_iter(roll_scale).collect()
    }

    /// [`Self::scaled`], ping by ping.
    fn scaled_iter(&self, roll_scale: f64) -> impl Iterator<Item = [f64; 4]> + '_ {
        let scale = 1.0 + roll_scale;
        self.roll.iter().zip(&self.pitch_sin_cos).map(move |(&r, &(sp, cp))| {
            let (sr, cr) = (scale * r).sin_cos();
            [sr, cr, sp, cp]
        })
    }
}

impl AttitudeSeries {
    /// The vessel's attitude at ping `i` under `params`.
    pub fn vessel(&self, i: usize, params: &Params) -> RollPitch {
        let t = self.time_s[i] + params.latency_s;
        let (roll, pitch) = if params.latency_s == 0.0 {
            (self.roll[i], self.pitch[i])
        } else {
            interpolate_pair(&self.time_s, &self.roll, &self.pitch, t)
        };
        Self::vessel_from(roll, pitch, params)
    }

    fn vessel_from(roll: f64, pitch: f64, params: &Params) -> RollPitch {
        let mru = RollPitch::new((1.0 + params.roll_scale) * roll, pitch);
        geometry::vessel_from_mru(mru, params.alpha_deg.to_radians())
    }

    /// The attitude of every ping read `latency_s` late.
    pub fn delayed(&self, latency_s: f64) -> Delayed {
        let (roll, pitch): (Vec<f64>, Vec<f64>) = if latency_s == 0.0 {
            (self.roll.clone(), self.pitch.clone())
        } else {
            self.time_s.iter().map(|&t| interpolate_pair(&self.time_s, &self.roll, &self.pitch, t + latency_s)).unzip()
        };
        Delayed { latency_s, roll, pitch_sin_cos: pitch.iter().map(|p| p.sin_cos()).collect() }
    }

    /// The lever arm to re-georeference with under `params`.
    pub fn lever_arm(&self, params: &Params) -> [f64; 3] {
        std::array::from_fn(|k| self.lever_arm_m[k] + params.lever_delta_m[k])
    }

    /// Per-ping coefficients under `params`.
    pub fn coefficients(&self, params: &Params) -> Vec<[f64; 6]> {
        self.coefficients_delayed(&self.delayed(params.latency_s), params)
    }

    /// Per-ping coefficients under `params`, the attitude read late as `delayed` holds it
    /// (its latency is `params`'s).
    pub fn coefficients_delayed(&self, delayed: &Delayed, params: &Params) -> Vec<[f64; 6]> {
        debug_assert_eq!(delayed.latency_s, params.latency_s);
        let lever = self.lever_arm(params);
        let (sa, ca) = params.alpha_deg.to_radians().sin_cos();
        delayed.scaled_iter(params.roll_scale).map(|sc| geometry::candidate_coefficients(sc, sa, ca, lever)).collect()
    }

    /// The roll rate of the MRU at each ping, rad/s (central differences).
    pub fn roll_rate(&self) -> Vec<f64> {
        let n = self.time_s.len();
        (0..n)
            .map(|i| {
                let (a, b) = (i.saturating_sub(1), (i + 1).min(n.saturating_sub(1)));
                let dt = self.time_s[b] - self.time_s[a];
                if dt > 0.0 {
                    (self.roll[b] - self.roll[a]) / dt
                } else {
                    0.0
                }
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::PingCoefficients;

    #[test]
    fn interpolation_is_exact_for_quintics_inside_and_holds_at_the_ends() {
        let t: Vec<f64> = (0..20).map(|i| i as f64 * 0.5).collect();
        let f = |x: f64| 0.3 * x - 0.02 * x * x + 0.001 * x.powi(5);
        let v: Vec<f64> = t.iter().map(|&x| f(x)).collect();
        // Lagrange through six points reproduces polynomials up to degree five.
        for x in [0.75, 3.1, 7.9] {
            assert!((interpolate(&t, &v, x) - f(x)).abs() < 1e-9, "{x}");
        }
        assert_eq!(interpolate(&t, &v, -1.0), v[0]);
        assert_eq!(interpolate(&t, &v, 100.0), v[19]);
        assert_eq!(interpolate(&t, &v, 2.0), v[4]);
    }

    #[test]
    fn interpolated_sines_are_accurate_at_the_ping_rate() {
        // A 10 s roll sampled every 0.5 s: the model reads it between pings to 3e-5 of its amplitude.
        let t: Vec<f64> = (0..200).map(|i| i as f64 * 0.5).collect();
        let v: Vec<f64> = t.iter().map(|&x| (2.0 * std::f64::consts::PI * x / 10.0).sin()).collect();
        let worst = (10..190)
            .map(|i| i as f64 * 0.5 + 0.05)
            .map(|x| (interpolate(&t, &v, x) - (2.0 * std::f64::consts::PI * x / 10.0).sin()).abs())
            .fold(0.0, f64::max);
        assert!(worst < 3e-5, "{worst}");
    }

    #[test]
    fn coefficients_of_a_delayed_attitude_are_those_of_each_ping() {
        // The sweep's trig-free form against the vessel attitude of each ping, with a latency
        // (interpolated) and without.
        let t: Vec<f64> = (0..80).map(|i| i as f64 * 0.5).collect();
        let series = AttitudeSeries {
            roll: t.iter().map(|&x| 0.09 * (x / 1.6).sin()).collect(),
            pitch: t.iter().map(|&x| 0.05 * (x / 3.1).cos()).collect(),
            time_s: t,
            lever_arm_m: [6.0, -3.0, 4.0],
        };
        for latency_s in [0.0, 0.07, -0.2] {
            let p = Params { alpha_deg: 1.7, roll_scale: 0.02, latency_s, lever_delta_m: [0.1, 0.0, -0.3] };
            let fast = series.coefficients(&p);
            for (i, f) in fast.iter().enumerate() {
                let slow = PingCoefficients::new(series.vessel(i, &p), series.lever_arm(&p)).flatten();
                for k in 0..6 {
                    assert!(
                        (f[k] - slow[k]).abs() < 1e-13,
                        "τ {latency_s}, ping {i}, entry {k}: {} against {}",
                        f[k],
                        slow[k]
                    );
                }
            }
        }
    }

    #[test]
    fn the_model_undoes_what_the_simulator_does() {
        // Roll scale and misalignment undone exactly; zero parameters give the measurement back.
        let vessel = RollPitch::from_deg(4.0, -3.0);
        let (alpha, s) = (2.1f64, 0.013);
        let mru = geometry::mru_from_vessel(vessel, alpha.to_radians());
        let series = AttitudeSeries {
            time_s: vec![0.0, 0.5],
            roll: vec![mru.roll / (1.0 + s); 2],
            pitch: vec![mru.pitch; 2],
            lever_arm_m: [1.0, 2.0, 3.0],
        };
        let p = Params { alpha_deg: alpha, roll_scale: s, ..Default::default() };
        let back = series.vessel(0, &p);
        assert!((back.roll - vessel.roll).abs() < 1e-12 && (back.pitch - vessel.pitch).abs() < 1e-12);
        let same = series.vessel(1, &Params::default());
        assert!((same.roll - series.roll[1]).abs() < 1e-15);
        assert_eq!(series.lever_arm(&Params { lever_delta_m: [0.5, 0.0, -1.0], ..p }), [1.5, 2.0, 2.0]);
        let a = Params::from_array(p.to_array());
        assert_eq!(a, p);
    }
}
