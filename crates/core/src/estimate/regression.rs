//! Stage 3: the joint regression of ε on (1, g_p, g_r) from the engines' sums, and α̂ where
//! the partial slope on g_p crosses zero going down (eq. 16: the slope is ≈ sin α − sin α_c).

use super::residuals::PreparedLine;
use crate::engine::{self, CandidateSums, Engine, EngineError, RegressorSums};
use nalgebra::{Matrix3, Vector3};

/// The joint regression of ε on (1, g_p, g_r) from sums.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Regression {
    pub slope_pitch: f64,
    pub slope_roll: f64,
    pub intercept: f64,
    /// Ordinary least-squares standard error of slope_pitch (ignores correlation).
    pub slope_pitch_ols_stderr: f64,
    pub residual_rms: f64,
}

pub fn regress(r: &RegressorSums, s: &CandidateSums) -> Option<Regression> {
    let xtx = Matrix3::new(r.n, r.gp, r.gr, r.gp, r.gp2, r.gpgr, r.gr, r.gpgr, r.gr2);
    let xty = Vector3::new(s.eps, s.eps_gp, s.eps_gr);
    let inv = xtx.try_inverse()?;
    let b = inv * xty;
    let ss = (s.eps2 - b.dot(&xty)).max(0.0);
    let dof = (r.n - 3.0).max(1.0);
    let var = ss / dof;
    Some(Regression {
        intercept: b[0],
        slope_pitch: b[1],
        slope_roll: b[2],
        slope_pitch_ols_stderr: (var * inv[(1, 1)]).max(0.0).sqrt(),
        residual_rms: (ss / r.n.max(1.0)).sqrt(),
    })
}

/// Where the slopes cross zero going down (eq. 16: slope ≈ sin α − sin α_c), interpolated
/// between candidates; the steepest such crossing where there are several.
pub fn zero_crossing(alphas: &[f64], slopes: &[f64]) -> Option<f64> {
    let mut best: Option<(f64, f64)> = None;
    for i in 0..alphas.len().saturating_sub(1) {
        let (b0, b1) = (slopes[i], slopes[i + 1]);
        if !(b0.is_finite() && b1.is_finite() && b0 >= 0.0 && b1 < 0.0) {
            continue;
        }
        let a = alphas[i] + (alphas[i + 1] - alphas[i]) * b0 / (b0 - b1);
        let steep = b0 - b1;
        if best.is_none_or(|(_, s)| steep > s) {
            best = Some((a, steep));
        }
    }
    best.map(|(a, _)| a)
}

/// The joint regression at every candidate α (radians), pooled over the prepared lines.
pub fn sweep_regressions(
    prepared: &[PreparedLine],
    alphas: &[f64],
    engine: &dyn Engine,
) -> Result<Vec<Option<Regression>>, EngineError> {
    let mut totals = vec![CandidateSums::default(); alphas.len()];
    let mut reg = RegressorSums::default();
    for p in prepared {
        let sums = engine.sweep(&p.input, alphas, usize::MAX)?;
        for (t, s) in totals.iter_mut().zip(&sums) {
            *t += *s;
        }
        reg += engine::regressor_sums(&p.input, usize::MAX)[0];
    }
    Ok(totals.iter().map(|s| regress(&reg, s)).collect())
}
