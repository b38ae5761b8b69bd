//! "Cannot tell" is an answer: whether a line (or the pooled lines) determines α, and why not.
//!
//! A line of 50 pings six seconds apart, one whose MRU reports no pitch, or one whose slope on
//! tanθ·sin p′ does not behave as eq. 16 says it must, used to get "widen --alpha-range" (which
//! cannot help) or a number with nothing behind it. Each rule below is one a hydrographer can
//! check on the line, and each failure is said in the words of the line:
//!
//! - the pitch must vary: a misalignment puts a depth error of tanθ·sin α·sin p (eq. 15–16)
//!   into the beams, nothing where sin p′ is constant ([`MIN_PITCH_RMS_DEG`]);
//! - the line must span enough wave periods for the block bootstrap to have blocks of two
//!   periods and for the trend to be told from the motion ([`MIN_WAVE_PERIODS`]);
//! - the wavelet level that puts the trend below the motion band (eq. 11–12) must fit in the
//!   line's length; where the length caps it, the trend keeps part of the motion;
//! - the slope must cross zero, and near its zero it must change with the candidate as eq. 16
//!   says: slope ≈ sin α − sin α_c, a gain of −1 per radian ([`GAIN_RANGE`]);
//! - the detrended signature tanθ·sin p′ must vary ([`MIN_SIGNATURE_RMS`]: a narrow swath or a
//!   trend that absorbs the pitch leaves nothing to regress on);
//! - the standard error must be small enough for the value to be of use
//!   ([`MAX_ALPHA_STDERR_DEG`]).

use serde::Serialize;

/// Below this RMS of the MRU's pitch (degrees) a misalignment leaves no signature.
pub const MIN_PITCH_RMS_DEG: f64 = 0.05;
/// A line must span at least this many of its longest wave period (roll or pitch).
pub const MIN_WAVE_PERIODS: f64 = 10.0;
/// The slope's change per radian of candidate near its zero must lie within (−hi, −lo).
pub const GAIN_RANGE: (f64, f64) = (0.5, 2.0);
/// Below this RMS of the detrended tanθ·sin p′ there is nothing to regress on.
pub const MIN_SIGNATURE_RMS: f64 = 1e-4;
/// An estimate whose standard error exceeds this (degrees) says the line cannot tell.
pub const MAX_ALPHA_STDERR_DEG: f64 = 0.5;

/// Whether α can be determined, and the reasons where it cannot.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Identifiability {
    pub identifiable: bool,
    /// Each reason, a sentence; empty where identifiable.
    pub why: Vec<String>,
}

impl Identifiability {
    pub fn from_reasons(why: Vec<String>) -> Identifiability {
        Identifiability { identifiable: why.is_empty(), why }
    }

    /// The reasons as one sentence.
    pub fn sentence(&self) -> String {
        self.why.join("; ")
    }
}

/// What a line's motion and length allow, before any fit.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct LineMotion {
    pub pings: usize,
    pub duration_s: f64,
    pub ping_interval_s: f64,
    /// Standard deviation of the MRU's pitch and roll, degrees.
    pub pitch_rms_deg: f64,
    pub roll_rms_deg: f64,
    /// Spectral peaks within the wave band, seconds.
    pub pitch_period_s: Option<f64>,
    pub roll_period_s: Option<f64>,
    /// The wavelet level used, and the one eq. 11–12 ask for before the line's length caps it.
    pub wavelet_level: usize,
    pub wavelet_level_needed: usize,
}

impl LineMotion {
    /// The motion of a line of measured (roll, pitch) in radians, pings `ping_rate_hz` apart.
    pub fn of(roll_pitch: &[[f64; 2]], ping_rate_hz: f64, level: usize, level_needed: usize) -> LineMotion {
        let sd = |k: usize| {
            let n = roll_pitch.len() as f64;
            if n < 2.0 {
                return 0.0;
            }
            let m = roll_pitch.iter().map(|v| v[k]).sum::<f64>() / n;
            (roll_pitch.iter().map(|v| (v[k] - m).powi(2)).sum::<f64>() / (n - 1.0)).sqrt().to_degrees()
        };
        let measured: Vec<crate::geometry::RollPitch> =
            roll_pitch.iter().map(|v| crate::geometry::RollPitch::new(v[0], v[1])).collect();
        let (roll, pitch) = super::attitude_spectra(&measured, ping_rate_hz);
        let (pmin, pmax) = crate::spectrum::WAVE_PERIOD_RANGE_S;
        LineMotion {
            pings: roll_pitch.len(),
            duration_s: roll_pitch.len().saturating_sub(1) as f64 / ping_rate_hz,
            ping_interval_s: 1.0 / ping_rate_hz,
            pitch_rms_deg: sd(1),
            roll_rms_deg: sd(0),
            pitch_period_s: pitch.peak_period_s(pmin, pmax),
            roll_period_s: roll.peak_period_s(pmin, pmax),
            wavelet_level: level,
            wavelet_level_needed: level_needed,
        }
    }

    /// The reasons, from the motion and length alone, why this line cannot determine α.
    pub fn reasons(&self) -> Vec<String> {
        let mut why = Vec::new();
        if !(self.pitch_rms_deg >= MIN_PITCH_RMS_DEG) {
            why.push(format!(
                "the MRU's pitch barely varies (RMS {:.3}°, below {MIN_PITCH_RMS_DEG}°): a misalignment puts no depth error that follows it",
                self.pitch_rms_deg
            ));
        }
        if !(self.roll_rms_deg >= MIN_PITCH_RMS_DEG) {
            why.push(format!(
                "the MRU's roll barely varies (RMS {:.3}°, below {MIN_PITCH_RMS_DEG}°): the regression has no roll signature to hold apart from the pitch's",
                self.roll_rms_deg
            ));
        }
        let longest = [self.pitch_period_s, self.roll_period_s].into_iter().flatten().fold(f64::NAN, f64::max);
        if longest.is_finite() && self.duration_s < MIN_WAVE_PERIODS * longest {
            why.push(format!(
                "the line spans {:.1} of its {:.1} s wave periods ({} pings {:.2} s apart), fewer than the {MIN_WAVE_PERIODS} the trend and the error bar need",
                self.duration_s / longest,
                longest,
                self.pings,
                self.ping_interval_s
            ));
        } else if !longest.is_finite() && self.pings >= 2 {
            why.push(format!(
                "no roll or pitch period between 2 and 60 s is seen in {} pings {:.2} s apart",
                self.pings, self.ping_interval_s
            ));
        }
        if self.wavelet_level < self.wavelet_level_needed {
            why.push(format!(
                "the motion needs wavelet level {} to keep the trend below it (eq. 11–12), but {} pings hold only level {}",
                self.wavelet_level_needed, self.pings, self.wavelet_level
            ));
        }
        why
    }
}

/// The reasons the fit itself gives: the slope's gain near its zero, the detrended signature's
/// spread, the standard error.
pub fn fit_reasons(gain_per_rad: f64, signature_rms: f64, stderr_deg: f64) -> Vec<String> {
    let mut why = Vec::new();
    if !(signature_rms >= MIN_SIGNATURE_RMS) {
        why.push(format!(
            "the detrended signature tanθ·sin p′ barely varies (RMS {signature_rms:.1e}): the swath is too narrow or the trend holds the pitch"
        ));
    }
    let (lo, hi) = GAIN_RANGE;
    if !(-gain_per_rad >= lo && -gain_per_rad <= hi) {
        why.push(format!(
            "near its zero the slope on tanθ·sin p′ changes by {gain_per_rad:.2} per radian of α where eq. 16 says −1: what it follows is not a misalignment"
        ));
    }
    if stderr_deg.is_nan() {
        why.push("the lines are too short to resample for an error bar of α".to_string());
    } else if !(stderr_deg <= MAX_ALPHA_STDERR_DEG) {
        why.push(format!(
            "the lines determine α only to ±{stderr_deg:.2}° (1σ), more than the {MAX_ALPHA_STDERR_DEG}° a correction can use"
        ));
    }
    why
}

/// The largest mounting error taken as plausible, degrees: an MRU turned further off the
/// vessel's axis is a gross installation error, and a slope whose trend crosses zero beyond it
/// is set by something else (the joint model's default bound on α is the same).
pub const PLAUSIBLE_ALPHA_DEG: f64 = 10.0;

/// Where the candidates' slopes do not cross zero: the crossing their trend points to, in
/// degrees, if the trend behaves as eq. 16 says (slope ≈ a + g·sin α_c with g near −1) and its
/// zero lies within ±30°, else None (then the range is not what is wrong).
pub fn crossing_outside(alphas_deg: &[f64], slopes: &[f64]) -> Option<f64> {
    let pts: Vec<(f64, f64)> =
        alphas_deg.iter().zip(slopes).filter(|(_, b)| b.is_finite()).map(|(a, b)| (a.to_radians().sin(), *b)).collect();
    if pts.len() < 3 {
        return None;
    }
    let n = pts.len() as f64;
    let (mx, my) = (pts.iter().map(|p| p.0).sum::<f64>() / n, pts.iter().map(|p| p.1).sum::<f64>() / n);
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    if !(sxx > 0.0) {
        return None;
    }
    let g = sxy / sxx;
    let (lo, hi) = GAIN_RANGE;
    if !(-g >= lo && -g <= hi) {
        return None;
    }
    let root = mx - my / g;
    (root.abs() <= 30f64.to_radians().sin()).then(|| root.asin().to_degrees())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_slope_that_falls_as_eq_16_points_past_the_range() {
        // slope = sin 8° − sin α_c over −5°…5°: its zero is at 8°.
        let a: Vec<f64> = (-50..=50).map(|i| i as f64 * 0.1).collect();
        let b: Vec<f64> = a.iter().map(|x: &f64| 8f64.to_radians().sin() - x.to_radians().sin()).collect();
        let root = crossing_outside(&a, &b).unwrap();
        assert!((root - 8.0).abs() < 1e-9, "{root}");
        // A flat slope, or one that rises, points nowhere.
        assert_eq!(crossing_outside(&a, &vec![0.01; a.len()]), None);
        let rising: Vec<f64> = b.iter().map(|x| -x).collect();
        assert_eq!(crossing_outside(&a, &rising), None);
    }

    #[test]
    fn each_rule_says_what_is_wrong() {
        let ok = LineMotion {
            pings: 2400,
            duration_s: 1200.0,
            ping_interval_s: 0.5,
            pitch_rms_deg: 3.0,
            roll_rms_deg: 3.0,
            pitch_period_s: Some(20.0),
            roll_period_s: Some(10.0),
            wavelet_level: 5,
            wavelet_level_needed: 5,
        };
        assert!(ok.reasons().is_empty());
        let flat = LineMotion { pitch_rms_deg: 0.0, ..ok.clone() };
        assert!(flat.reasons()[0].contains("pitch barely varies"));
        let short =
            LineMotion { pings: 50, duration_s: 294.0, ping_interval_s: 6.0, pitch_period_s: Some(70.4), ..ok.clone() };
        assert!(short.reasons()[0].contains("spans 4.2 of its 70.4 s wave periods"), "{:?}", short.reasons());
        let capped = LineMotion { wavelet_level: 2, ..ok };
        assert!(capped.reasons()[0].contains("needs wavelet level 5"));
        assert!(fit_reasons(-1.0, 1e-2, 0.01).is_empty());
        assert_eq!(fit_reasons(-0.1, 1e-2, 0.01).len(), 1);
        assert_eq!(fit_reasons(-1.0, 1e-6, 0.9).len(), 2);
        assert_eq!(fit_reasons(f64::NAN, 1e-2, f64::NAN).len(), 2);
    }
}
