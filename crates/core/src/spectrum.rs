//! Periodograms (rustfft), their peak periods, and the paper's §2.2 diagnosis.
//!
//! The periodogram is the one-sided power spectral density of the mean-removed series under a
//! periodic Hann window: P(f_k) = c·|Σ w_n (x_n − x̄) e^(−2πikn/N)|² / (f_s Σ w_n²), c = 2
//! except at 0 and the Nyquist frequency (scipy.signal.periodogram's 'density' scaling).
//!
//! Diagnosis (paper §2.2): the residuals of the mid-outer beams of a misaligned MRU follow
//! sin p′ and so peak at the pitch period; a roll scale or latency error follows the roll and
//! peaks at the roll period. A peak is "present" when the mean power in a ±15% band around the
//! period exceeds [`PEAK_TO_FLOOR`] times the median power of the wave band, and is at least
//! [`SECONDARY_SHARE`] of the stronger of the two bands (roll–pitch coupling of a real sea
//! leaks a little of each into the other), and the depth error it carries reaches
//! [`MIN_EFFECT_PCT_DEPTH`]: after a correction to within 0.005° the pitch peak of the demo
//! line is 4700 times lower and still ten times the median power, a thousandth of a percent
//! of depth.

use rustfft::{num_complex::Complex, FftPlanner};
use serde::Serialize;

/// Band power over the wave band's median for a peak to count.
pub const PEAK_TO_FLOOR: f64 = 10.0;
/// A weaker band counts only when it holds at least this share of the stronger one's power.
pub const SECONDARY_SHARE: f64 = 0.1;
/// Relative half-width of the band around a period.
pub const BAND_HALF_WIDTH: f64 = 0.15;

#[derive(Debug, Clone, PartialEq)]
pub struct Spectrum {
    pub freq_hz: Vec<f64>,
    pub power: Vec<f64>,
}

/// Hann window, periodic form (as scipy's get_window('hann', N)).
fn hann(n: usize) -> Vec<f64> {
    (0..n).map(|i| 0.5 - 0.5 * (2.0 * std::f64::consts::PI * i as f64 / n as f64).cos()).collect()
}

/// The periodogram of `x` sampled at `sample_rate_hz` (see the module comment).
pub fn periodogram(x: &[f64], sample_rate_hz: f64) -> Spectrum {
    let n = x.len();
    if n < 2 {
        return Spectrum { freq_hz: vec![], power: vec![] };
    }
    let mean = x.iter().sum::<f64>() / n as f64;
    let w = hann(n);
    let mut buf: Vec<Complex<f64>> = x.iter().zip(&w).map(|(v, w)| Complex::new((v - mean) * w, 0.0)).collect();
    FftPlanner::new().plan_fft_forward(n).process(&mut buf);
    let scale = 1.0 / (sample_rate_hz * w.iter().map(|v| v * v).sum::<f64>());
    let m = n / 2 + 1;
    let freq_hz = (0..m).map(|k| k as f64 * sample_rate_hz / n as f64).collect();
    let power = (0..m)
        .map(|k| {
            let edge = k == 0 || (n % 2 == 0 && k == n / 2);
            buf[k].norm_sqr() * scale * if edge { 1.0 } else { 2.0 }
        })
        .collect();
    Spectrum { freq_hz, power }
}

impl Spectrum {
    /// Daniell smoothing: a moving average over ±`half_width` bins.
    pub fn smoothed(&self, half_width: usize) -> Spectrum {
        let n = self.power.len();
        let power = (0..n)
            .map(|k| {
                let lo = k.saturating_sub(half_width);
                let hi = (k + half_width + 1).min(n);
                self.power[lo..hi].iter().sum::<f64>() / (hi - lo) as f64
            })
            .collect();
        Spectrum { freq_hz: self.freq_hz.clone(), power }
    }

    fn indices_in(&self, f_lo: f64, f_hi: f64) -> impl Iterator<Item = usize> + '_ {
        (0..self.freq_hz.len()).filter(move |&k| self.freq_hz[k] >= f_lo && self.freq_hz[k] <= f_hi && k > 0)
    }

    /// The peak period between `min_period_s` and `max_period_s`: the power-weighted centroid
    /// frequency of the half-power region around the maximum of the lightly smoothed spectrum.
    pub fn peak_period_s(&self, min_period_s: f64, max_period_s: f64) -> Option<f64> {
        let s = self.smoothed(2);
        let (f_lo, f_hi) = (1.0 / max_period_s, 1.0 / min_period_s);
        let k_max = s.indices_in(f_lo, f_hi).max_by(|&a, &b| s.power[a].total_cmp(&s.power[b]))?;
        let half = s.power[k_max] / 2.0;
        if !(half > 0.0) {
            return None;
        }
        let (mut lo, mut hi) = (k_max, k_max);
        while lo > 1 && s.power[lo - 1] >= half {
            lo -= 1;
        }
        while hi + 1 < s.power.len() && s.power[hi + 1] >= half {
            hi += 1;
        }
        let (num, den) = (lo..=hi).fold((0.0, 0.0), |(n, d), k| (n + s.freq_hz[k] * s.power[k], d + s.power[k]));
        (den > 0.0).then(|| den / num)
    }

    /// The lower half-power frequency below the peak between the given periods: the lowest
    /// frequency at which the attitude still holds energy (f_a of eq. 12).
    pub fn lower_half_power_hz(&self, min_period_s: f64, max_period_s: f64) -> Option<f64> {
        let s = self.smoothed(2);
        let k_max =
            s.indices_in(1.0 / max_period_s, 1.0 / min_period_s).max_by(|&a, &b| s.power[a].total_cmp(&s.power[b]))?;
        let half = s.power[k_max] / 2.0;
        let mut k = k_max;
        while k > 1 && s.power[k - 1] >= half {
            k -= 1;
        }
        Some(s.freq_hz[k])
    }

    /// Mean power in the band `f_center`·(1 ± `BAND_HALF_WIDTH`).
    pub fn band_power(&self, f_center: f64) -> f64 {
        let ks: Vec<usize> =
            self.indices_in(f_center * (1.0 - BAND_HALF_WIDTH), f_center * (1.0 + BAND_HALF_WIDTH)).collect();
        if ks.is_empty() {
            return 0.0;
        }
        ks.iter().map(|&k| self.power[k]).sum::<f64>() / ks.len() as f64
    }

    /// Median power between two frequencies.
    pub fn median_power(&self, f_lo: f64, f_hi: f64) -> f64 {
        let mut v: Vec<f64> = self.indices_in(f_lo, f_hi).map(|k| self.power[k]).collect();
        if v.is_empty() {
            return 0.0;
        }
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Diagnosis {
    Misalignment,
    RollScaleOrLatency,
    Both,
    None,
}

impl Diagnosis {
    pub fn as_str(self) -> &'static str {
        match self {
            Diagnosis::Misalignment => "misalignment",
            Diagnosis::RollScaleOrLatency => "roll_scale_or_latency",
            Diagnosis::Both => "both",
            Diagnosis::None => "none",
        }
    }
}

/// The evidence behind a diagnosis.
#[derive(Debug, Clone, Serialize)]
pub struct SpectralEvidence {
    pub residual_period_s: Option<f64>,
    pub roll_period_s: Option<f64>,
    pub pitch_period_s: Option<f64>,
    /// Band power at the pitch and roll periods over the wave band's median.
    pub pitch_band_to_floor: f64,
    pub roll_band_to_floor: f64,
    /// The depth error the band carries above the floor, RMS, % of depth, on one side of the
    /// swath (half the starboard-minus-port series): a peak counts only where this reaches
    /// [`MIN_EFFECT_PCT_DEPTH`].
    pub pitch_band_effect_pct_depth: f64,
    pub roll_band_effect_pct_depth: f64,
}

/// The smallest depth effect that counts, % of depth: a hundredth of a percent (7.5 mm in
/// 75 m, an eightieth of IHO S-44 Special order there). A peak ten times the floor after a
/// correction to 0.005° is real and matters to nobody; the joint model's `present` uses the
/// same rule.
pub const MIN_EFFECT_PCT_DEPTH: f64 = 0.01;

/// Shortest and longest periods taken as wave motion (paper §2.1: a few seconds to a few tens).
pub const WAVE_PERIOD_RANGE_S: (f64, f64) = (2.0, 60.0);

/// The paper's §2.2 diagnosis from the spectra of the residual, roll and pitch series; the
/// residual series' unit is `pct_per_unit` % of depth (100 for a fraction of depth).
pub fn diagnose(
    residual: &Spectrum,
    roll: &Spectrum,
    pitch: &Spectrum,
    pct_per_unit: f64,
) -> (Diagnosis, SpectralEvidence) {
    let (pmin, pmax) = WAVE_PERIOD_RANGE_S;
    let roll_period_s = roll.peak_period_s(pmin, pmax);
    let pitch_period_s = pitch.peak_period_s(pmin, pmax);
    let residual_period_s = residual.peak_period_s(pmin, pmax);
    let nyquist = residual.freq_hz.last().copied().unwrap_or(0.0);
    let floor = residual.median_power(1.0 / pmax, nyquist.min(1.0 / pmin));
    let ratio = |period: Option<f64>| match period {
        Some(t) if floor > 0.0 => residual.band_power(1.0 / t) / floor,
        _ => 0.0,
    };
    let (pr, rr) = (ratio(pitch_period_s), ratio(roll_period_s));
    // The RMS of the band above the floor: (mean power − floor) × the band's width, its
    // square root; half of it on one side of the swath; in % of depth.
    let effect = |period: Option<f64>| match period {
        Some(t) => {
            let width_hz = 2.0 * BAND_HALF_WIDTH / t;
            pct_per_unit * 0.5 * ((residual.band_power(1.0 / t) - floor).max(0.0) * width_hz).sqrt()
        }
        None => 0.0,
    };
    let (pe, re) = (effect(pitch_period_s), effect(roll_period_s));
    let strongest = pr.max(rr);
    let present = |x: f64, e: f64| x > PEAK_TO_FLOOR && x >= SECONDARY_SHARE * strongest && e >= MIN_EFFECT_PCT_DEPTH;
    // Where the roll and pitch periods are too close to tell apart, the bands overlap: the
    // stronger regression signature (decided by the caller) must settle it.
    let d = match (present(pr, pe), present(rr, re)) {
        (true, true) => Diagnosis::Both,
        (true, false) => Diagnosis::Misalignment,
        (false, true) => Diagnosis::RollScaleOrLatency,
        (false, false) => Diagnosis::None,
    };
    (
        d,
        SpectralEvidence {
            residual_period_s,
            roll_period_s,
            pitch_period_s,
            pitch_band_to_floor: pr,
            roll_band_to_floor: rr,
            pitch_band_effect_pct_depth: pe,
            roll_band_effect_pct_depth: re,
        },
    )
}

/// The lag products a(k) = Σ_t x_t·x_{t+k}, k = 0..n, of a series (through an FFT padded to
/// twice its length, so no lag wraps round).
pub fn lag_products(x: &[f64]) -> Vec<f64> {
    let n = x.len();
    if n == 0 {
        return Vec::new();
    }
    let m = (2 * n).next_power_of_two();
    let mut buf: Vec<Complex<f64>> = x.iter().map(|v| Complex::new(*v, 0.0)).collect();
    buf.resize(m, Complex::new(0.0, 0.0));
    let mut planner = FftPlanner::new();
    planner.plan_fft_forward(m).process(&mut buf);
    for c in buf.iter_mut() {
        *c = Complex::new(c.norm_sqr(), 0.0);
    }
    planner.plan_fft_inverse(m).process(&mut buf);
    buf[..n].iter().map(|c| c.re / m as f64).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lag_products_are_the_sums_of_products() {
        for n in [1usize, 2, 9, 64, 300] {
            let x: Vec<f64> = (0..n).map(|i| ((i * 7919) % 101) as f64 / 10.0 - 5.0 + (i as f64 * 0.3).sin()).collect();
            let a = lag_products(&x);
            for k in 0..n {
                let direct: f64 = (0..n - k).map(|t| x[t] * x[t + k]).sum();
                assert!((a[k] - direct).abs() <= 1e-9 * direct.abs().max(1.0), "n {n} lag {k}: {} {direct}", a[k]);
            }
        }
    }

    /// The slow, obvious DFT the FFT is held to.
    fn periodogram_oracle(x: &[f64], fs: f64) -> Vec<f64> {
        let n = x.len();
        let mean = x.iter().sum::<f64>() / n as f64;
        let w = hann(n);
        let s2: f64 = w.iter().map(|v| v * v).sum();
        (0..=n / 2)
            .map(|k| {
                let (mut re, mut im) = (0.0, 0.0);
                for (j, v) in x.iter().enumerate() {
                    let ph = -2.0 * std::f64::consts::PI * (k * j) as f64 / n as f64;
                    re += (v - mean) * w[j] * ph.cos();
                    im += (v - mean) * w[j] * ph.sin();
                }
                let c = if k == 0 || (n % 2 == 0 && k == n / 2) { 1.0 } else { 2.0 };
                c * (re * re + im * im) / (fs * s2)
            })
            .collect()
    }

    #[test]
    fn fft_matches_the_oracle() {
        for n in [2usize, 7, 64, 101, 250] {
            let x: Vec<f64> = (0..n).map(|i| ((i * 7919) % 101) as f64 / 10.0 + (i as f64 * 0.3).sin()).collect();
            let s = periodogram(&x, 2.0);
            let o = periodogram_oracle(&x, 2.0);
            assert_eq!(s.power.len(), o.len());
            let scale = o.iter().cloned().fold(0.0, f64::max);
            for (a, b) in s.power.iter().zip(&o) {
                assert!((a - b).abs() <= 1e-10 * scale, "n={n}: {a} vs {b}");
            }
        }
    }

    #[test]
    fn parseval_for_the_hann_density() {
        // Σ P Δf equals the window-weighted variance Σ w²(x − x̄)² / Σ w².
        let n = 512;
        let x: Vec<f64> = (0..n).map(|i| (i as f64 * 0.37).sin() * 2.0 + ((i * 31) % 17) as f64 * 0.1).collect();
        let s = periodogram(&x, 2.0);
        let df = 2.0 / n as f64;
        let total: f64 = s.power.iter().sum::<f64>() * df;
        let mean = x.iter().sum::<f64>() / n as f64;
        let w = hann(n);
        let var =
            x.iter().zip(&w).map(|(v, w)| (w * (v - mean)).powi(2)).sum::<f64>() / w.iter().map(|v| v * v).sum::<f64>();
        assert!((total - var).abs() < 1e-9 * var, "{total} vs {var}");
    }

    #[test]
    fn peak_period_of_a_sine() {
        let x: Vec<f64> = (0..2400).map(|i| (2.0 * std::f64::consts::PI * i as f64 * 0.5 / 20.0).sin()).collect();
        let s = periodogram(&x, 2.0);
        let t = s.peak_period_s(2.0, 60.0).unwrap();
        assert!((t - 20.0).abs() < 0.2, "{t}");
        let f_a = s.lower_half_power_hz(2.0, 60.0).unwrap();
        assert!(f_a <= 0.05 && f_a > 0.045, "{f_a}");
    }

    #[test]
    fn diagnosis_follows_the_peaks() {
        let fs = 2.0;
        let sine = |period: f64, amp: f64| -> Vec<f64> {
            (0..2400).map(|i| amp * (2.0 * std::f64::consts::PI * i as f64 / fs / period).sin()).collect()
        };
        let mut state = 42u64;
        let noise: Vec<f64> = (0..2400)
            .map(|_| {
                state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                ((state >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 0.2
            })
            .collect();
        let roll = periodogram(&sine(10.0, 1.0), fs);
        let pitch = periodogram(&sine(20.0, 1.0), fs);
        let mix =
            |a: &[f64], b: &[f64]| -> Vec<f64> { a.iter().zip(b).zip(&noise).map(|((x, y), n)| x + y + n).collect() };
        let zero = vec![0.0; 2400];
        let cases = [
            (mix(&sine(20.0, 1.0), &zero), Diagnosis::Misalignment),
            (mix(&sine(10.0, 1.0), &zero), Diagnosis::RollScaleOrLatency),
            (mix(&sine(20.0, 1.0), &sine(10.0, 0.8)), Diagnosis::Both),
            (mix(&zero, &zero), Diagnosis::None),
        ];
        for (series, want) in &cases {
            // The series as fractions of depth: a sine of amplitude 1 is 100% of depth.
            let (d, ev) = diagnose(&periodogram(series, fs), &roll, &pitch, 100.0);
            assert_eq!(d, *want, "{ev:?}");
        }
        // The same peaks, a millionth of the size: ten times the floor still, and a depth
        // error of 0.0000035% that matters to nobody.
        let tiny: Vec<f64> = cases[0].0.iter().map(|v| v * 1e-6).collect();
        let (d, ev) = diagnose(&periodogram(&tiny, fs), &roll, &pitch, 100.0);
        assert!(ev.pitch_band_to_floor > PEAK_TO_FLOOR, "{ev:?}");
        assert_eq!(d, Diagnosis::None, "{ev:?}");
        // The band's RMS: a sine of amplitude 1e-6 (of depth), half of it a side, is
        // 1e-4 · 0.5 / √2 % of depth; the band holds most of it.
        let want = 1e-4 * 0.5 / 2f64.sqrt();
        assert!(
            (ev.pitch_band_effect_pct_depth / want - 1.0).abs() < 0.2,
            "{} against {want}",
            ev.pitch_band_effect_pct_depth
        );
    }
}
