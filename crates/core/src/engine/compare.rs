//! How two engines' sums are compared (the GPU's f32 against the CPU's f64).
//!
//! "Relative" is taken against the largest a sum could be given the size of its terms, not
//! against the sum itself, which may cancel to near zero (Σε·g over both sides of a swath):
//! by Cauchy–Schwarz |Σε·g| ≤ √(Σε²·Σg²) and |Σε| ≤ √(n·Σε²). A difference of 1e-4 of that
//! bound is a difference of 1e-4 in the correlation the regression works from. Sums of
//! squares (and Σw) are their own bound.

use super::{CandidateSums, RegressorSums, WeightedSums};

/// One difference beyond the tolerance: where, what, the two values and the bound.
#[derive(Debug, Clone, PartialEq)]
pub struct Mismatch {
    pub index: usize,
    pub sum: &'static str,
    pub want: f64,
    pub got: f64,
    pub bound: f64,
}

impl std::fmt::Display for Mismatch {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        write!(
            f,
            "[{}] {}: want {:.9e}, got {:.9e}, difference {:.3e} of the bound {:.3e}",
            self.index,
            self.sum,
            self.want,
            self.got,
            (self.got - self.want).abs() / self.bound,
            self.bound
        )
    }
}

fn check(out: &mut Vec<Mismatch>, index: usize, sum: &'static str, want: f64, got: f64, bound: f64, rel: f64) {
    let bound = bound.abs().max(f64::MIN_POSITIVE);
    if !((got - want).abs() <= rel * bound) {
        out.push(Mismatch { index, sum, want, got, bound });
    }
}

fn check_lengths(out: &mut Vec<Mismatch>, want: usize, got: usize) {
    if want != got {
        out.push(Mismatch { index: want.min(got), sum: "length", want: want as f64, got: got as f64, bound: 1.0 });
    }
}

/// Least-squares sums `got` against `want` (same layout), with `reg[i]` the regressor sums
/// of entry i's beams (for n, Σg²).
pub fn ls_mismatches(want: &[CandidateSums], got: &[CandidateSums], reg: &[RegressorSums], rel: f64) -> Vec<Mismatch> {
    let mut out = Vec::new();
    for (i, ((w, g), r)) in want.iter().zip(got).zip(reg).enumerate() {
        check(&mut out, i, "Σε", w.eps, g.eps, (r.n * w.eps2).sqrt(), rel);
        check(&mut out, i, "Σε²", w.eps2, g.eps2, w.eps2, rel);
        check(&mut out, i, "Σε·g_p", w.eps_gp, g.eps_gp, (w.eps2 * r.gp2).sqrt(), rel);
        check(&mut out, i, "Σε·g_r", w.eps_gr, g.eps_gr, (w.eps2 * r.gr2).sqrt(), rel);
    }
    check_lengths(&mut out, want.len(), got.len());
    out
}

/// Robust sums `got` against `want`.
pub fn weighted_mismatches(want: &[WeightedSums], got: &[WeightedSums], rel: f64) -> Vec<Mismatch> {
    let mut out = Vec::new();
    for (i, (w, g)) in want.iter().zip(got).enumerate() {
        let c = |out: &mut Vec<Mismatch>, sum, a: f64, b: f64, bound: f64| check(out, i, sum, a, b, bound, rel);
        c(&mut out, "Σw", w.w, g.w, w.w);
        c(&mut out, "Σw·g_p", w.w_gp, g.w_gp, (w.w * w.w_gp2).sqrt());
        c(&mut out, "Σw·g_r", w.w_gr, g.w_gr, (w.w * w.w_gr2).sqrt());
        c(&mut out, "Σw·g_p²", w.w_gp2, g.w_gp2, w.w_gp2);
        c(&mut out, "Σw·g_r²", w.w_gr2, g.w_gr2, w.w_gr2);
        c(&mut out, "Σw·g_p·g_r", w.w_gpgr, g.w_gpgr, (w.w_gp2 * w.w_gr2).sqrt());
        c(&mut out, "Σw·ε", w.w_eps, g.w_eps, (w.w * w.w_eps2).sqrt());
        c(&mut out, "Σw·ε²", w.w_eps2, g.w_eps2, w.w_eps2);
        c(&mut out, "Σw·ε·g_p", w.w_eps_gp, g.w_eps_gp, (w.w_eps2 * w.w_gp2).sqrt());
        c(&mut out, "Σw·ε·g_r", w.w_eps_gr, g.w_eps_gr, (w.w_eps2 * w.w_gr2).sqrt());
        c(&mut out, "Σmin(r², clip²)", w.clipped_r2, g.clipped_r2, w.clipped_r2);
    }
    check_lengths(&mut out, want.len(), got.len());
    out
}

/// Panics with the first differences, if any (for tests).
pub fn assert_none(what: &str, mismatches: &[Mismatch]) {
    if mismatches.is_empty() {
        return;
    }
    let first: Vec<String> = mismatches.iter().take(8).map(|m| format!("  {m}")).collect();
    panic!("{what}: {} sums differ; the first:\n{}", mismatches.len(), first.join("\n"));
}
