//! What a coincidence of terrain and motion can do to a signature's slope, which resampling
//! blocks or segments of the line cannot see.
//!
//! The error of a slope is Σ g·ε over the beams, per ping about m̃ₜ·Wₜ: the signature's
//! motion (sin p′ for α, sin r′ for the roll scale, ṙ′ for the latency, its trend taken off)
//! times the ping's odd-weighted residual. Where terrain left in the residual shares a narrow
//! band with the motion (sand waves under a roll inside the wavelet's transition band:
//! DESIGN.md, "Estimating α"), the product keeps its sign for longer than a block or a
//! segment; the blocks then vary little about a mean that is itself the error, and both the
//! block bootstrap and the segments' jackknife miss it. Terrain and motion are independent,
//! so Var Σₜ m̃ₜWₜ = Σ_{t,s} γ_m(t−s)·γ_W(t−s): made from the two series' own lag products, it
//! sees such a product, where the blocks see only its spread.
//!
//! W here is the mid-outer beams' odd residual of each ping (the diagnosis series: port
//! against starboard), a proxy for the whole swath's; what is used is the ratio of the two
//! variances of the same proxy sum, the factor by which the block methods fall short on
//! these two series: the bootstrap's standard error times its square root is a third
//! standard error, kept where it exceeds the one the bootstrap and the segments give by more
//! than [`COHERENCE_GATE`] (interval.rs says how those two make one).
//! Both variances are over the same pings, so white residuals give a ratio about 1.

use crate::spectrum::lag_products;

/// The two variances of Σ m̃·W over one line or several (they add over lines).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct CoherenceSums {
    /// From the lag products of m̃ and of W apart, both signs of the lag (Bartlett window).
    pub independent: f64,
    /// Of the blocks' sums of m̃·W, times the number of blocks (a block bootstrap's variance).
    pub blocks: f64,
}

impl std::ops::AddAssign for CoherenceSums {
    fn add_assign(&mut self, o: Self) {
        self.independent += o.independent;
        self.blocks += o.blocks;
    }
}

impl CoherenceSums {
    /// The variances of one line for each of `motions` (per ping, their trend not yet taken
    /// off: a moving mean over `trend_pings` is) against `residual` (W per ping), blocks of
    /// `block_pings`. W first loses what the motions explain of it (least squares on all of
    /// them): what is locked to the motion in quadrature (a latency's signature against α's,
    /// say) is not a coincidence, and would count as one in the independent variance. Nothing
    /// from a line of fewer than 20 pings or 2 blocks, or with a value that is not finite.
    pub fn of_each(residual: &[f64], motions: &[Vec<f64>], trend_pings: usize, block_pings: usize) -> Vec<Self> {
        let n = motions.iter().map(|m| m.len()).fold(residual.len(), usize::min);
        let block_pings = block_pings.max(1);
        let finite = residual[..n].iter().chain(motions.iter().flat_map(|m| &m[..n])).all(|v| v.is_finite());
        if n < 20 || n < 2 * block_pings || !finite {
            return vec![Self::default(); motions.len()];
        }
        let m: Vec<Vec<f64>> = motions.iter().map(|x| detrended(&x[..n], trend_pings)).collect();
        let w = unexplained(&residual[..n], &m);
        let aw = lag_products(&w);
        m.iter()
            .map(|m| {
                let am = lag_products(m);
                // Σ over every lag of (n − |k|)·γ_m(k)·γ_W(k)·(1 − |k|/n), γ(k) = a(k)/(n − |k|):
                // Bartlett weights over the whole line.
                let independent = (am[0] * aw[0] + 2.0 * (1..n).map(|k| am[k] * aw[k]).sum::<f64>()) / n as f64;
                let q: Vec<f64> = m
                    .chunks(block_pings)
                    .zip(w.chunks(block_pings))
                    .map(|(a, b)| a.iter().zip(b).map(|(x, y)| x * y).sum())
                    .collect();
                let b = q.len() as f64;
                let qm = q.iter().sum::<f64>() / b;
                let blocks = q.iter().map(|x| (x - qm).powi(2)).sum::<f64>() * b / (b - 1.0);
                Self { independent, blocks }
            })
            .collect()
    }

    /// The standard error the block bootstrap's `bootstrap` becomes when its variance is
    /// taken to fall short by the ratio of the two variances: bootstrap·√(independent/blocks)
    /// (NaN where there is no ratio: no line long enough).
    pub fn independent_stderr(&self, bootstrap: f64) -> f64 {
        let r = self.independent / self.blocks;
        if self.blocks > 0.0 && r.is_finite() && r >= 0.0 {
            bootstrap * r.sqrt()
        } else {
            f64::NAN
        }
    }
}

/// How far the independent standard error must exceed the kept one to count. The ratio of
/// the two variances is itself an estimate, and a noisy one where the motion is narrow-band
/// (few independent frequencies carry Σ m̃·W): on the coverage benchmark's lines without
/// bedforms, where no terrain shares the motion's band, the independent error over the kept
/// one has its 90th percentile at 1.13–1.36 and its 95th at 1.24–1.51 (α alone, the joint α,
/// s and τ; seeds 1 and 2, 400 lines each). Counting every excess widened the intervals of
/// lines that needed nothing: the latency's held the truth 98.6% of the time (seed 2). The
/// coincidences it was made for give 1.35–2.6 (DESIGN.md, "Estimating α").
pub const COHERENCE_GATE: f64 = 1.3;

/// The factor a kept standard error `kept` carries where the independent one (above) exceeds
/// it by more than [`COHERENCE_GATE`]: the kept error is then this one, so a jackknife that saw
/// the coincidence already is not scaled again. 1 where it does not exceed it so.
pub fn factor(kept: f64, independent: f64) -> f64 {
    if independent > COHERENCE_GATE * kept && kept > 0.0 && independent.is_finite() {
        independent / kept
    } else {
        1.0
    }
}

/// [`CoherenceSums::of_each`] of one line's odd residual `residual` against the motions of the
/// odd signatures ([`odd_motions`]: α's, the roll scale's, the latency's, then ṗ′), their trend
/// taken off over the period of the trend's highest frequency `trend_max_hz`.
pub fn odd_signatures(
    residual: &[f64],
    roll: &[f64],
    pitch: &[f64],
    ping_rate_hz: f64,
    trend_max_hz: f64,
    block_pings: usize,
) -> Vec<CoherenceSums> {
    let trend_pings = (ping_rate_hz / trend_max_hz).round().max(1.0) as usize;
    CoherenceSums::of_each(residual, &odd_motions(roll, pitch, ping_rate_hz), trend_pings, block_pings)
}

/// The motions of the odd signatures per ping, from the MRU's roll and pitch (radians): sin p′
/// (α's), sin r′ (the roll scale's), ṙ′ (the latency's, per second) and ṗ′ (in quadrature with
/// α's), the rates by central differences at `ping_rate_hz`.
fn odd_motions(roll: &[f64], pitch: &[f64], ping_rate_hz: f64) -> Vec<Vec<f64>> {
    let rate = |x: &[f64]| -> Vec<f64> {
        let n = x.len();
        (0..n)
            .map(|t| {
                let (a, b) = (t.saturating_sub(1), (t + 1).min(n.saturating_sub(1)));
                if b > a {
                    (x[b] - x[a]) * ping_rate_hz / (b - a) as f64
                } else {
                    0.0
                }
            })
            .collect()
    };
    vec![pitch.iter().map(|p| p.sin()).collect(), roll.iter().map(|r| r.sin()).collect(), rate(roll), rate(pitch)]
}

/// `w` less its mean and its least-squares fit on the series `m` (as they are; a singular
/// fit takes nothing off but the mean).
fn unexplained(w: &[f64], m: &[Vec<f64>]) -> Vec<f64> {
    let n = w.len();
    let mean = w.iter().sum::<f64>() / n as f64;
    let w: Vec<f64> = w.iter().map(|v| v - mean).collect();
    let k = m.len();
    let x = nalgebra::DMatrix::from_fn(n, k + 1, |t, j| if j == k { 1.0 } else { m[j][t] });
    let y = nalgebra::DVector::from_column_slice(&w);
    let normal = x.transpose() * &x;
    match normal.cholesky() {
        Some(c) => {
            let beta = c.solve(&(x.transpose() * &y));
            (y - x * beta).iter().copied().collect()
        }
        None => w,
    }
}

/// `x` less its centred moving mean over `window` pings (fewer at the ends).
fn detrended(x: &[f64], window: usize) -> Vec<f64> {
    let n = x.len();
    let half = window.max(1) / 2;
    let mut prefix = vec![0.0; n + 1];
    for t in 0..n {
        prefix[t + 1] = prefix[t] + x[t];
    }
    (0..n)
        .map(|t| {
            let (lo, hi) = (t.saturating_sub(half), (t + half + 1).min(n));
            x[t] - (prefix[hi] - prefix[lo]) / (hi - lo) as f64
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A seeded uniform in −½…½.
    fn noise(seed: u64) -> impl FnMut() -> f64 {
        let mut s = seed;
        move || {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        }
    }

    #[test]
    fn white_residuals_give_no_factor_beyond_the_blocks_noise() {
        // A 12 s roll pinged every 0.35 s, residuals white: the two variances estimate the
        // same thing, and the factor stays near 1 (its own noise: 16 blocks).
        let n = 1100;
        let mut r = noise(3);
        let m: Vec<f64> = (0..n).map(|t| (2.0 * std::f64::consts::PI * t as f64 * 0.35 / 12.0).sin()).collect();
        let w: Vec<f64> = (0..n).map(|_| r()).collect();
        let c = CoherenceSums::of_each(&w, &[m], 64, 69)[0];
        let ratio = c.independent / c.blocks;
        assert!(ratio > 0.4 && ratio < 2.0, "{ratio}");
    }

    #[test]
    fn a_residual_in_the_motions_band_is_seen_where_blocks_are_not() {
        // The residual a sinusoid 2% off the motion's frequency: over the line the product
        // keeps one sign, every block's sum alike, and the blocks' variance about their mean
        // is small; the independent variance is of the size of the product's square. (W
        // first loses its fit on m, the sum itself; what stays of it is still in the band:
        // the ratio is 4.1.)
        let n = 1100;
        let f = 0.35 / 12.0;
        let m: Vec<f64> = (0..n).map(|t| (2.0 * std::f64::consts::PI * t as f64 * f).sin()).collect();
        let w: Vec<f64> = (0..n).map(|t| (2.0 * std::f64::consts::PI * t as f64 * f * 1.02 + 0.4).sin()).collect();
        let c = CoherenceSums::of_each(&w, std::slice::from_ref(&m), 64, 69)[0];
        assert!(c.independent / c.blocks > 3.0, "{c:?}");
        assert!(factor(1.0, c.independent_stderr(1.0)) > 1.7);
        let wm = w.iter().sum::<f64>() / n as f64;
        let q: f64 = detrended(&m, 64).iter().zip(&w).map(|(a, b)| a * (b - wm)).sum();
        assert!(c.independent > 0.1 * q * q, "{c:?} against Q² {}", q * q);
        // A residual locked to the motion in quadrature is no coincidence: taken off first.
        let quadrature: Vec<f64> = (0..n).map(|t| (2.0 * std::f64::consts::PI * t as f64 * f).cos()).collect();
        let locked = CoherenceSums::of_each(&quadrature, &[m.clone(), quadrature.clone()], 64, 69)[0];
        assert!(locked.independent < 1e-3 * c.independent, "{locked:?}");
    }

    #[test]
    fn short_lines_and_bad_values_say_nothing() {
        assert_eq!(CoherenceSums::of_each(&[0.1; 10], &[vec![0.2; 10]], 4, 2), vec![CoherenceSums::default()]);
        let mut w = vec![0.1; 100];
        w[7] = f64::NAN;
        assert_eq!(CoherenceSums::of_each(&w, &[vec![0.2; 100]], 4, 10), vec![CoherenceSums::default()]);
        assert!(CoherenceSums::default().independent_stderr(1.0).is_nan());
        assert_eq!(factor(1.0, f64::NAN), 1.0);
        let mut sum = CoherenceSums { independent: 4.0, blocks: 1.0 };
        sum += CoherenceSums { independent: 5.0, blocks: 2.0 };
        assert_eq!(sum.independent_stderr(2.0), 2.0 * 3.0f64.sqrt());
        // A kept error larger than the bootstrap already: only the excess over it counts, and
        // only beyond the gate (3.46 is 1.15 times 3: within what noise gives).
        assert_eq!(factor(2.5, sum.independent_stderr(2.0)), 2.0 * 3.0f64.sqrt() / 2.5);
        assert_eq!(factor(3.0, sum.independent_stderr(2.0)), 1.0);
        assert_eq!(factor(4.0, sum.independent_stderr(2.0)), 1.0);
    }
}
