//! The standard error kept from the two resampling schemes, and the 95% interval of an
//! estimate from that standard error and the degrees of freedom it rests on.
//!
//! A line's error has two parts: what varies from one block of pings (two wave periods) to
//! the next, which the block bootstrap sees with about b − 1 degrees of freedom, and what a
//! stretch of terrain and motion longer than a block does, which only the delete-one-segment
//! jackknife over g segments sees, with g − 1 (7 for the eight segments of one line). Where
//! the second part is absent both estimate the same variance, and keeping the larger of the
//! two keeps the noise of the jackknife's seven degrees on the high side only: over many lines
//! the intervals then hold the truth 97% of the time instead of 95% (a Monte Carlo of the two
//! estimates over 30 blocks and 8 segments, the test below: 97.3% with none of the variance
//! beyond the blocks, 95.1% with all of it). So the
//! jackknife is kept only where it exceeds the bootstrap by more than its own scatter would
//! make it: its variance over the bootstrap's above the F quantile 1 − [`JACKKNIFE_TEST_LEVEL`]
//! of (g − 1, b − 1) degrees of freedom. Otherwise the two say the same thing, and their
//! variances are pooled, weighted by their degrees; the pooled error rests on the blocks'
//! b − 1 (the two are made from the same pings, so their degrees do not add). Over the same
//! Monte Carlo the intervals hold the truth 96.3% of the time with no variance beyond the
//! blocks, at least 94.4% in between, 95.1% with all of it.
//!
//! The error over such a standard error follows Student's t, not the normal, and its 95%
//! interval is ±t₀.₉₇₅(ν)·σ (±2.36σ for eight segments, ±1.96σ as ν grows): the usual rule for
//! errors clustered in G groups (a t with G − 1 degrees of freedom). A standard error scaled
//! by the lines' Birge ratio rests, for that scale, on the lines' χ² (lines − 1 degrees of
//! freedom): the smaller count is kept.

use serde::Serialize;

/// The chance that a jackknife estimating the same variance as the bootstrap is taken for a
/// larger one (the F test's level, [`StandardError::of_blocks_and_segments`]).
pub const JACKKNIFE_TEST_LEVEL: f64 = 0.25;

/// A standard error and what it rests on.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct StandardError {
    pub value: f64,
    /// Degrees of freedom of `value` (∞, null in JSON, where it is not an estimate).
    pub dof: f64,
}

impl StandardError {
    /// The two-sided 95% quantile of Student's t with `dof` degrees of freedom (1.96 for ∞;
    /// NaN under one degree of freedom).
    pub fn t_95(dof: f64) -> f64 {
        use statrs::distribution::{ContinuousCDF, StudentsT};
        if dof.is_nan() || dof < 1.0 {
            return f64::NAN;
        }
        if dof > 1e6 {
            return 1.959_963_984_540_054;
        }
        StudentsT::new(0.0, 1.0, dof).map_or(f64::NAN, |t| t.inverse_cdf(0.975))
    }

    /// Half the width of the 95% interval, ±t₀.₉₇₅(ν)·σ.
    pub fn half_width_95(&self) -> f64 {
        self.value * Self::t_95(self.dof)
    }

    /// The 95% interval around `estimate`.
    pub fn interval_95(&self, estimate: f64) -> [f64; 2] {
        let h = self.half_width_95();
        [estimate - h, estimate + h]
    }

    /// The standard error of a block bootstrap's (over `blocks` blocks) and a segments'
    /// jackknife's (over `segments` segments), with its degrees of freedom: the jackknife where
    /// it exceeds the bootstrap by more than chance would (the F test of the module's comment),
    /// otherwise the two pooled. Either alone where the other is missing.
    pub fn of_blocks_and_segments(
        bootstrap: Option<f64>,
        blocks: usize,
        jackknife: Option<f64>,
        segments: usize,
    ) -> Option<Self> {
        use statrs::distribution::{ContinuousCDF, FisherSnedecor};
        let boot = bootstrap.filter(|s| s.is_finite()).map(|v| Self { value: v, dof: blocks as f64 - 1.0 });
        let jack = jackknife.filter(|s| s.is_finite()).map(|v| Self { value: v, dof: segments as f64 - 1.0 });
        match (boot, jack) {
            (Some(b), Some(j)) if b.dof >= 1.0 && j.dof >= 1.0 && b.value > 0.0 => {
                let critical = FisherSnedecor::new(j.dof, b.dof)
                    .map_or(f64::INFINITY, |f| f.inverse_cdf(1.0 - JACKKNIFE_TEST_LEVEL));
                if (j.value / b.value).powi(2) > critical {
                    Some(j)
                } else {
                    let pooled = (b.dof * b.value.powi(2) + j.dof * j.value.powi(2)) / (b.dof + j.dof);
                    Some(Self { value: pooled.sqrt(), dof: b.dof })
                }
            }
            // A bootstrap of no spread or under two blocks says nothing against the jackknife.
            (Some(b), Some(j)) => Some(if j.value >= b.value || b.dof < 1.0 { j } else { b }),
            (b, j) => b.or(j),
        }
    }

    /// Scaled by the lines' Birge ratio where it exceeds 1: the scale rests on the lines' χ²,
    /// of `chi2_dof` (lines − 1) degrees of freedom.
    pub fn scaled_by_birge(self, ratio: f64, chi2_dof: usize) -> Self {
        if ratio > 1.0 {
            Self { value: self.value * ratio, dof: self.dof.min(chi2_dof as f64) }
        } else {
            self
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_are_students() {
        // Tables of Student's t, 0.975: ν = 1 12.706, 7 2.365, 15 2.131, 30 2.042.
        for (dof, t) in [(1.0, 12.706), (7.0, 2.365), (15.0, 2.131), (30.0, 2.042)] {
            assert!((StandardError::t_95(dof) - t).abs() < 5e-4, "{dof}: {}", StandardError::t_95(dof));
        }
        assert!((StandardError::t_95(f64::INFINITY) - 1.96).abs() < 1e-3);
        assert!(StandardError::t_95(0.5).is_nan());
    }

    /// The Monte Carlo the module's comment cites: an error of variance 1 of which a share
    /// lies beyond the blocks, a bootstrap that sees the rest over 30 blocks, a jackknife that
    /// sees it all over 8 segments; the share of 95% intervals that hold the truth, kept by
    /// this rule and by the larger of the two. Seeded: the same draws every run.
    fn coverage_of(share: f64, rule: impl Fn(f64, f64) -> StandardError) -> f64 {
        use rand::SeedableRng;
        use rand_distr::{ChiSquared, Distribution, StandardNormal};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let (blocks, segments) = (ChiSquared::<f64>::new(29.0).unwrap(), ChiSquared::<f64>::new(7.0).unwrap());
        let n = 40_000;
        let held = (0..n)
            .filter(|_| {
                let e: f64 = StandardNormal.sample(&mut rng);
                let b = ((1.0 - share) * blocks.sample(&mut rng) / 29.0).sqrt();
                let j = (segments.sample(&mut rng) / 7.0).sqrt();
                e.abs() <= rule(b, j).half_width_95()
            })
            .count();
        held as f64 / n as f64
    }

    #[test]
    fn intervals_hold_the_truth_whatever_share_of_the_error_the_blocks_miss() {
        let rule = |b: f64, j: f64| StandardError::of_blocks_and_segments(Some(b), 30, Some(j), 8).unwrap();
        let larger = |b: f64, j: f64| {
            if j >= b {
                StandardError { value: j, dof: 7.0 }
            } else {
                StandardError { value: b, dof: 29.0 }
            }
        };
        let shares = [0.0, 0.2, 0.4, 0.6, 0.8, 1.0];
        let ours: Vec<f64> = shares.iter().map(|&s| coverage_of(s, rule)).collect();
        let max: Vec<f64> = shares.iter().map(|&s| coverage_of(s, larger)).collect();
        println!("share beyond the blocks {shares:?}\n  this rule {ours:.3?}\n  the larger {max:.3?}");
        // The larger of the two holds 97% where the blocks miss nothing: wider than it says.
        assert!(max[0] > 0.97, "{max:?}");
        // This rule: within a point and a half of 95% at every share, and 95% where the
        // jackknife alone sees the error.
        assert!(ours.iter().all(|&c| (0.94..=0.965).contains(&c)), "{ours:?}");
        assert!((ours[5] - 0.95).abs() < 0.005, "{ours:?}");
    }

    #[test]
    fn the_jackknife_counts_where_it_exceeds_the_bootstrap_beyond_chance() {
        // F(7, 39) at 0.75 is 1.36: a jackknife twice the bootstrap (variance ratio 4) is kept
        // with its 7 degrees; one 1.1 times it (1.21) is pooled with it: √((39·1 + 7·1.21)/46).
        let s = StandardError::of_blocks_and_segments(Some(1.0), 40, Some(2.0), 8).unwrap();
        assert_eq!((s.value, s.dof), (2.0, 7.0));
        let s = StandardError::of_blocks_and_segments(Some(1.0), 40, Some(1.1), 8).unwrap();
        assert!((s.value - ((39.0 + 7.0 * 1.21) / 46.0f64).sqrt()).abs() < 1e-12 && s.dof == 39.0, "{s:?}");
        // A jackknife below the bootstrap is pooled too: the error lies between the two.
        let s = StandardError::of_blocks_and_segments(Some(3.0), 40, Some(2.0), 8).unwrap();
        assert!(s.value > 2.0 && s.value < 3.0 && s.dof == 39.0, "{s:?}");
        let s = StandardError::of_blocks_and_segments(Some(3.0), 40, None, 0).unwrap();
        assert_eq!((s.value, s.dof), (3.0, 39.0));
        assert!(StandardError::of_blocks_and_segments(None, 0, Some(f64::NAN), 8).is_none());
        // A bootstrap of no spread says nothing against the jackknife.
        let s = StandardError::of_blocks_and_segments(Some(0.0), 40, Some(2.0), 8).unwrap();
        assert_eq!((s.value, s.dof), (2.0, 7.0));
        let [lo, hi] = StandardError { value: 1.0, dof: 7.0 }.interval_95(10.0);
        assert!((lo - 7.635).abs() < 1e-3 && (hi - 12.365).abs() < 1e-3);
        let b = StandardError { value: 1.0, dof: 15.0 }.scaled_by_birge(2.0, 2);
        assert_eq!((b.value, b.dof), (2.0, 2.0));
        assert_eq!(StandardError { value: 1.0, dof: 15.0 }.scaled_by_birge(0.7, 2).dof, 15.0);
    }
}
