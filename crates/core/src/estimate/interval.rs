//! The 95% interval of an estimate from its standard error and the degrees of freedom that
//! standard error rests on.
//!
//! A standard error from a delete-one-segment jackknife over g segments is itself an estimate
//! with g − 1 degrees of freedom, and one from a block bootstrap over b blocks has about b − 1;
//! the error over such a standard error follows Student's t, not the normal, and its 95%
//! interval is ±t₀.₉₇₅(ν)·σ (±2.36σ for the eight segments of one line, ±1.96σ as ν grows).
//! This is the usual rule for errors clustered in G groups (a t with G − 1 degrees of
//! freedom). A standard error scaled by the lines' Birge ratio rests, for that scale, on the
//! lines' χ² (lines − 1 degrees of freedom): the smaller count is kept.

use serde::Serialize;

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

    /// The larger of a block bootstrap's standard error (over `blocks` blocks) and a
    /// segments' jackknife's (over `segments` segments), with its degrees of freedom.
    pub fn larger_of(bootstrap: Option<f64>, blocks: usize, jackknife: Option<f64>, segments: usize) -> Option<Self> {
        let boot = bootstrap.filter(|s| s.is_finite()).map(|v| Self { value: v, dof: blocks as f64 - 1.0 });
        let jack = jackknife.filter(|s| s.is_finite()).map(|v| Self { value: v, dof: segments as f64 - 1.0 });
        match (boot, jack) {
            // The jackknife where it is not the smaller (ties go to the fewer degrees).
            (Some(b), Some(j)) => Some(if j.value >= b.value { j } else { b }),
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

    #[test]
    fn the_larger_error_brings_its_degrees() {
        let s = StandardError::larger_of(Some(1.0), 40, Some(2.0), 8).unwrap();
        assert_eq!((s.value, s.dof), (2.0, 7.0));
        let s = StandardError::larger_of(Some(3.0), 40, Some(2.0), 8).unwrap();
        assert_eq!((s.value, s.dof), (3.0, 39.0));
        let s = StandardError::larger_of(Some(3.0), 40, None, 0).unwrap();
        assert_eq!(s.dof, 39.0);
        assert!(StandardError::larger_of(None, 0, Some(f64::NAN), 8).is_none());
        let [lo, hi] = StandardError { value: 1.0, dof: 7.0 }.interval_95(10.0);
        assert!((lo - 7.635).abs() < 1e-3 && (hi - 12.365).abs() < 1e-3);
        let b = StandardError { value: 1.0, dof: 15.0 }.scaled_by_birge(2.0, 2);
        assert_eq!((b.value, b.dof), (2.0, 2.0));
        assert_eq!(StandardError { value: 1.0, dof: 15.0 }.scaled_by_birge(0.7, 2).dof, 15.0);
    }
}
