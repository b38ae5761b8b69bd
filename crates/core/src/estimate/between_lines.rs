//! How well the lines' own estimates agree with one α: χ² about their weighted mean and the
//! Birge ratio that scales the pooled standard error, and the lines grouped by their own α
//! (was the MRU re-mounted?).

use super::result::LineEstimate;
use serde::Serialize;

/// How well the lines' own estimates agree with one α: χ² of the identifiable lines' α about
/// their weighted mean, its degrees of freedom and p value, and the Birge ratio √(χ²/dof),
/// by which the pooled standard error is scaled where it exceeds 1 (the lines disagree by more
/// than their own error bars say: what one line's terrain and motion did is then in the
/// pooled error too).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BetweenLines {
    pub lines: usize,
    pub chi2: f64,
    pub dof: usize,
    pub p_value: f64,
    pub birge_ratio: f64,
}

impl BetweenLines {
    pub(super) fn of(lines: &[LineEstimate]) -> Option<BetweenLines> {
        use statrs::distribution::{ChiSquared, ContinuousCDF};
        let own: Vec<(f64, f64)> = lines
            .iter()
            .filter(|l| l.identifiability.identifiable)
            .filter_map(|l| Some((l.alpha_deg?, l.alpha_stderr_deg?)))
            .filter(|(a, s)| a.is_finite() && *s > 0.0 && s.is_finite())
            .collect();
        if own.len() < 2 {
            return None;
        }
        let w: f64 = own.iter().map(|(_, s)| 1.0 / (s * s)).sum();
        let mean = own.iter().map(|(a, s)| a / (s * s)).sum::<f64>() / w;
        let chi2: f64 = own.iter().map(|(a, s)| ((a - mean) / s).powi(2)).sum();
        let dof = own.len() - 1;
        let p_value = ChiSquared::new(dof as f64).map_or(f64::NAN, |d| d.sf(chi2));
        Some(BetweenLines { lines: own.len(), chi2, dof, p_value, birge_ratio: (chi2 / dof as f64).sqrt() })
    }
}

/// The lines grouped by their own α (lines without one join the current group).
pub(super) fn group_line_estimates(lines: &[LineEstimate], z: f64) -> crate::groups::Grouping {
    let own: Vec<(String, f64, f64)> = lines
        .iter()
        .map(|l| (l.file.clone(), l.alpha_deg.unwrap_or(f64::NAN), l.alpha_stderr_deg.unwrap_or(f64::NAN)))
        .collect();
    crate::groups::group_lines(&own, z)
}
