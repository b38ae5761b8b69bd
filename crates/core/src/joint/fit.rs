//! The joint fit: residuals regressed on six detrended signature regressors at once,
//!
//!   g = (tanθ·sin p′, tanθ·sin r′, tanθ·ṙ′, sin p′/z, −sin r′ cos p′/z, (1 − cos r′ cos p′)/z),
//!
//! the signatures of misalignment (eq. 13–16), roll scale, latency and the three lever arm
//! components (eq. 5, divided by depth as the residuals are). At the true parameters every
//! partial slope vanishes, so the estimate solves slopes(θ) = 0 by Newton's method with a
//! finite-difference Jacobian; every evaluation comes from per-ping beam moments (the
//! factorised form of engine/moments.rs with six regressors), so it costs nothing per beam.
//! Then the trend is recomputed under θ̂ and the solve repeated until θ̂ settles.

pub use super::line::{JointLine, GRID_LANES};
use crate::engine::BASIS;
use crate::estimate::Detrending;
use crate::mounting::{Delayed, Params, PARAMS};
use nalgebra::{SMatrix, SVector};
use rayon::prelude::*;
use serde::Serialize;

/// Number of signature regressors (one per parameter).
pub const REGRESSORS: usize = PARAMS;
pub const REGRESSOR_NAMES: [&str; REGRESSORS] =
    ["tanθ·sin p′", "tanθ·sin r′", "tanθ·ṙ′", "sin p′/z", "−sin r′·cos p′/z", "(1 − cos r′·cos p′)/z"];
const UU: usize = BASIS * (BASIS + 1) / 2;
pub(super) const GG: usize = REGRESSORS * (REGRESSORS + 1) / 2;

/// The beam moments of one ping (or a block of pings, at one base) for the joint regression.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointMoments {
    pub n: f64,
    pub e0: f64,
    pub e0e0: f64,
    pub u: [f64; BASIS],
    pub uu: [f64; UU],
    pub e0u: [f64; BASIS],
    pub g: [f64; REGRESSORS],
    pub gg: [f64; GG],
    pub e0g: [f64; REGRESSORS],
    /// Σ uₖ·g_l, [k][l].
    pub ug: [[f64; REGRESSORS]; BASIS],
    /// Σ side·ε0, Σ side·u and the count of mid-outer beams (the diagnosis series, and the
    /// odd residual of estimate/coherence.rs under any candidate).
    pub side_e0: f64,
    pub side_u: [f64; BASIS],
    pub side_n: f64,
}

impl Default for JointMoments {
    fn default() -> Self {
        Self {
            n: 0.0,
            e0: 0.0,
            e0e0: 0.0,
            u: [0.0; BASIS],
            uu: [0.0; UU],
            e0u: [0.0; BASIS],
            g: [0.0; REGRESSORS],
            gg: [0.0; GG],
            e0g: [0.0; REGRESSORS],
            ug: [[0.0; REGRESSORS]; BASIS],
            side_e0: 0.0,
            side_u: [0.0; BASIS],
            side_n: 0.0,
        }
    }
}

/// Sums of the joint regression under one candidate: additive over pings, blocks and lines.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointSums {
    pub n: f64,
    pub e: f64,
    pub ee: f64,
    pub eg: [f64; REGRESSORS],
    pub g: [f64; REGRESSORS],
    pub gg: [f64; GG],
}

impl Default for JointSums {
    fn default() -> Self {
        Self { n: 0.0, e: 0.0, ee: 0.0, eg: [0.0; REGRESSORS], g: [0.0; REGRESSORS], gg: [0.0; GG] }
    }
}

impl std::ops::AddAssign for JointSums {
    fn add_assign(&mut self, o: Self) {
        self.n += o.n;
        self.e += o.e;
        self.ee += o.ee;
        for k in 0..REGRESSORS {
            self.eg[k] += o.eg[k];
            self.g[k] += o.g[k];
        }
        for k in 0..GG {
            self.gg[k] += o.gg[k];
        }
    }
}

impl JointMoments {
    pub(super) fn add_beam(&mut self, e0: f64, u: &[f64; BASIS], g: &[f64; REGRESSORS], side: f64) {
        self.n += 1.0;
        self.e0 += e0;
        self.e0e0 += e0 * e0;
        let mut i = 0;
        for k in 0..BASIS {
            self.u[k] += u[k];
            self.e0u[k] += e0 * u[k];
            for l in k..BASIS {
                self.uu[i] += u[k] * u[l];
                i += 1;
            }
            for l in 0..REGRESSORS {
                self.ug[k][l] += u[k] * g[l];
            }
        }
        let mut i = 0;
        for k in 0..REGRESSORS {
            self.g[k] += g[k];
            self.e0g[k] += e0 * g[k];
            for l in k..REGRESSORS {
                self.gg[i] += g[k] * g[l];
                i += 1;
            }
        }
        if side != 0.0 {
            self.side_e0 += side * e0;
            for k in 0..BASIS {
                self.side_u[k] += side * u[k];
            }
            self.side_n += 1.0;
        }
    }

    /// The sums under per-ping coefficient differences `d` (ε = ε0 + d·u).
    pub fn sums(&self, d: &[f64; BASIS]) -> JointSums {
        let dot = |a: &[f64; BASIS]| (0..BASIS).map(|k| d[k] * a[k]).sum::<f64>();
        let quad = crate::engine::moments::quadratic_form(d, &self.uu);
        let eg = std::array::from_fn(|l| self.e0g[l] + (0..BASIS).map(|k| d[k] * self.ug[k][l]).sum::<f64>());
        JointSums {
            n: self.n,
            e: self.e0 + dot(&self.u),
            ee: self.e0e0 + 2.0 * dot(&self.e0u) + quad,
            eg,
            g: self.g,
            gg: self.gg,
        }
    }
}

/// The joint regression of ε on (1, g₁…g₆).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct JointRegression {
    pub slopes: [f64; REGRESSORS],
    /// Ordinary least-squares standard errors (they ignore correlation from ping to ping).
    pub ols_stderr: [f64; REGRESSORS],
    pub intercept: f64,
    pub residual_rms: f64,
}

pub fn regress(s: &JointSums) -> Option<JointRegression> {
    const N: usize = REGRESSORS + 1;
    let mut xtx = SMatrix::<f64, N, N>::zeros();
    let mut xty = SVector::<f64, N>::zeros();
    xtx[(0, 0)] = s.n;
    xty[0] = s.e;
    let mut i = 0;
    for k in 0..REGRESSORS {
        xtx[(0, k + 1)] = s.g[k];
        xtx[(k + 1, 0)] = s.g[k];
        xty[k + 1] = s.eg[k];
        for l in k..REGRESSORS {
            xtx[(k + 1, l + 1)] = s.gg[i];
            xtx[(l + 1, k + 1)] = s.gg[i];
            i += 1;
        }
    }
    let inv = xtx.try_inverse()?;
    let b = inv * xty;
    let ss = (s.ee - b.dot(&xty)).max(0.0);
    let var = ss / (s.n - N as f64).max(1.0);
    Some(JointRegression {
        slopes: std::array::from_fn(|k| b[k + 1]),
        ols_stderr: std::array::from_fn(|k| (var * inv[(k + 1, k + 1)]).max(0.0).sqrt()),
        intercept: b[0],
        residual_rms: (ss / s.n.max(1.0)).sqrt(),
    })
}

/// Finite-difference steps of the parameters (α in degrees, s, τ in seconds, lever in metres).
pub const STEPS: [f64; PARAMS] = [0.02, 0.002, 0.002, 0.05, 0.05, 0.05];

/// Sums of several lines under `params`.
pub fn total_sums(lines: &[JointLine], params: &Params) -> JointSums {
    let mut s = JointSums::default();
    for l in lines {
        s += l.sums(params);
    }
    s
}

/// Which parameters a fit may move (the others stay where they start).
pub type Free = [bool; PARAMS];
pub const ALL_FREE: Free = [true; PARAMS];
/// α alone free: the fall-back of a joint fit that does not converge.
pub const ALPHA_ONLY: Free = [true, false, false, false, false, false];

/// The Newton step that zeroes the free parameters' slopes, with the Jacobian from sums at θ
/// and at θ + hₗeₗ (finite differences).
pub fn newton_step(at: &JointSums, shifted: &[JointSums; PARAMS], free: &Free) -> Option<[f64; PARAMS]> {
    let idx: Vec<usize> = (0..PARAMS).filter(|&k| free[k]).collect();
    let (jac, rhs) = jacobian(at, shifted, &idx)?;
    let step = jac.lu().solve(&rhs)?;
    let mut out = [0.0; PARAMS];
    for (c, &l) in idx.iter().enumerate() {
        out[l] = -step[c];
    }
    Some(out)
}

fn shifted(params: &Params) -> [Params; PARAMS] {
    std::array::from_fn(|l| {
        let mut a = params.to_array();
        a[l] += STEPS[l];
        Params::from_array(a)
    })
}

/// Physical bounds of the joint parameters: |α| (°), |s|, |τ| (s) and each lever arm
/// correction component (m). A fit that reaches one did not find the parameters inside what
/// a real installation can be.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
pub struct Bounds {
    pub alpha_deg: f64,
    pub roll_scale: f64,
    pub latency_s: f64,
    pub lever_m: f64,
}

impl Default for Bounds {
    fn default() -> Self {
        Self { alpha_deg: 10.0, roll_scale: 0.2, latency_s: 1.0, lever_m: 5.0 }
    }
}

impl Bounds {
    /// Per parameter, in the order of [`Params::to_array`].
    pub fn to_array(&self) -> [f64; PARAMS] {
        [self.alpha_deg, self.roll_scale, self.latency_s, self.lever_m, self.lever_m, self.lever_m]
    }

    /// Whether every value lies within its bound.
    pub fn holds(&self, values: &[f64; PARAMS]) -> bool {
        let b = self.to_array();
        (0..PARAMS).all(|k| values[k].abs() <= b[k])
    }
}

/// The largest t of a free slope at a solution that converged: the slopes vanish there.
pub const MAX_T_AT_ROOT: f64 = 0.01;

/// How a solve ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Solution {
    pub theta: Params,
    /// The steps became negligible with every slope at zero, inside the bounds.
    pub converged: bool,
    /// Σ t² of the free slopes at the solution.
    pub merit: f64,
}

/// Σ (b_k / σ_k)² over the free slopes of `at`, with σ_k their OLS standard errors: the merit
/// the damped steps decrease.
fn merit(at: &JointSums, free: &Free) -> Option<f64> {
    let r = regress(at)?;
    Some((0..PARAMS).filter(|&k| free[k]).map(|k| (r.slopes[k] / r.ols_stderr[k]).powi(2)).sum())
}

/// Projects `a` onto the bounds' box.
fn clamp(a: [f64; PARAMS], bounds: &Bounds) -> [f64; PARAMS] {
    let b = bounds.to_array();
    std::array::from_fn(|k| a[k].clamp(-b[k], b[k]))
}

/// Solves slopes(θ) = 0 for the free parameters over the lines at their current bases, from
/// `start`, by Levenberg–Marquardt steps on the slopes' t values: a full Newton step where it
/// lowers Σ t² (then the solve is Newton's, as on every line that determines the parameters),
/// a damped one (λ grown fourfold) where it does not, every step kept inside `bounds`.
/// It stops when a step moves every parameter by less than 1e-4 of its finite-difference
/// step, or when no damped step lowers Σ t²; it converged where no free slope's t exceeds
/// [`MAX_T_AT_ROOT`] and no parameter sits on its bound.
pub fn solve(lines: &[JointLine], start: Params, free: &Free, bounds: &Bounds) -> Option<Solution> {
    let idx: Vec<usize> = (0..PARAMS).filter(|&k| free[k]).collect();
    let mut theta = Params::from_array(clamp(start.to_array(), bounds));
    let mut at = total_sums(lines, &theta);
    let mut f = merit(&at, free)?;
    let mut lambda = 0.0f64;
    let mut small_step = false;
    for _ in 0..40 {
        // Five of the six shifted points share θ's latency: its attitude read late once. The
        // six evaluated side by side, each summed as on its own.
        let delayed: Vec<Delayed> = lines.par_iter().map(|l| l.series.delayed(theta.latency_s)).collect();
        let points = shifted(&theta);
        let sums: Vec<JointSums> = points
            .par_iter()
            .map(|p| {
                let mut s = JointSums::default();
                for (l, d) in lines.iter().zip(&delayed) {
                    s += if p.latency_s == theta.latency_s { l.sums_delayed(d, p) } else { l.sums(p) };
                }
                s
            })
            .collect();
        let sh: [JointSums; PARAMS] = std::array::from_fn(|k| sums[k]);
        let (jac, b) = jacobian(&at, &sh, &idx)?;
        let r = regress(&at)?;
        // Scaled by the slopes' standard errors: the merit is Σ t².
        let w = nalgebra::DVector::from_iterator(idx.len(), idx.iter().map(|&k| 1.0 / r.ols_stderr[k]));
        let js = nalgebra::DMatrix::from_fn(idx.len(), idx.len(), |i, j| jac[(i, j)] * w[i]);
        let bs = b.component_mul(&w);
        let jtj = js.transpose() * &js;
        let jtb = js.transpose() * &bs;
        let mut accepted = false;
        for _ in 0..12 {
            let step = if lambda == 0.0 {
                jac.clone().lu().solve(&b)
            } else {
                let mut a = jtj.clone();
                for i in 0..idx.len() {
                    a[(i, i)] += lambda * jtj[(i, i)].max(1e-12);
                }
                a.lu().solve(&jtb)
            };
            let Some(step) = step.filter(|v| v.iter().all(|x| x.is_finite())) else {
                lambda = if lambda == 0.0 { 1e-3 } else { lambda * 4.0 };
                continue;
            };
            let mut a = theta.to_array();
            for (c, &l) in idx.iter().enumerate() {
                a[l] -= step[c];
            }
            let next = Params::from_array(clamp(a, bounds));
            let next_at = total_sums(lines, &next);
            match merit(&next_at, free) {
                // (Within rounding of the merit: at the root it is of the order of 1e-20.)
                Some(nf) if nf <= f * (1.0 + 1e-9) + 1e-18 => {
                    let moved = theta.to_array();
                    let na = next.to_array();
                    small_step = (0..PARAMS).all(|k| (na[k] - moved[k]).abs() < 1e-4 * STEPS[k]);
                    theta = next;
                    at = next_at;
                    f = nf;
                    lambda = if lambda == 0.0 { 0.0 } else { (lambda / 3.0).max(1e-9) };
                    accepted = true;
                    break;
                }
                _ => lambda = if lambda == 0.0 { 1e-3 } else { lambda * 4.0 },
            }
        }
        if !accepted || small_step {
            break;
        }
    }
    let b = bounds.to_array();
    let t = theta.to_array();
    let inside = (0..PARAMS).all(|k| !free[k] || t[k].abs() < b[k]);
    let max_t = {
        let r = regress(&at)?;
        idx.iter().map(|&k| (r.slopes[k] / r.ols_stderr[k]).abs()).fold(0.0, f64::max)
    };
    Some(Solution { theta, converged: inside && max_t < MAX_T_AT_ROOT, merit: f })
}

/// The finite-difference Jacobian of the free slopes (rows: slopes, columns: parameters) and
/// the slopes at θ.
fn jacobian(
    at: &JointSums,
    shifted: &[JointSums; PARAMS],
    idx: &[usize],
) -> Option<(nalgebra::DMatrix<f64>, nalgebra::DVector<f64>)> {
    let b = regress(at)?.slopes;
    let m = idx.len();
    let mut jac = nalgebra::DMatrix::<f64>::zeros(m, m);
    for (c, &l) in idx.iter().enumerate() {
        let bl = regress(&shifted[l])?.slopes;
        for (r, &k) in idx.iter().enumerate() {
            jac[(r, c)] = (bl[k] - b[k]) / STEPS[l];
        }
    }
    Some((jac, nalgebra::DVector::from_iterator(m, idx.iter().map(|&k| b[k]))))
}

/// Per-block sums at θ̂ and at the shifted points, for the linearised block bootstrap and the
/// segments' jackknife.
pub struct BlockSums {
    pub at: Vec<JointSums>,
    pub shifted: Vec<[JointSums; PARAMS]>,
    /// The blocks of each line.
    pub line_blocks: Vec<std::ops::Range<usize>>,
}

impl BlockSums {
    /// One bootstrap replicate: the blocks resampled with replacement (seeded), and
    /// θ* = θ + the Newton step of their sums.
    pub fn replicate(&self, theta: &Params, free: &Free, seed: u64) -> Option<[f64; PARAMS]> {
        use rand::{Rng, SeedableRng};
        let n = self.at.len();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut at = JointSums::default();
        let mut sh = [JointSums::default(); PARAMS];
        for _ in 0..n {
            let b = rng.gen_range(0..n);
            at += self.at[b];
            for k in 0..PARAMS {
                sh[k] += self.shifted[b][k];
            }
        }
        let step = newton_step(&at, &sh, free)?;
        let t = theta.to_array();
        Some(std::array::from_fn(|k| t[k] + step[k]))
    }

    /// Each line's blocks cut into the jackknife's segments (estimate/probe.rs).
    pub fn segments(&self) -> Vec<std::ops::Range<usize>> {
        self.line_blocks.iter().flat_map(|b| crate::estimate::segments_of(b.clone())).collect()
    }

    /// The delete-one-segment jackknife standard errors: each line's blocks cut into
    /// contiguous segments (as the α estimate cuts them, estimate/probe.rs), θ* = θ̂ + the Newton
    /// step of the sums without one segment. None with fewer than three segments.
    pub fn jackknife(&self, theta: &Params, free: &Free) -> Option<[f64; PARAMS]> {
        let segments = self.segments();
        let g = segments.len();
        if g < 3 {
            return None;
        }
        let sum = |r: std::ops::Range<usize>| {
            let mut at = JointSums::default();
            let mut sh = [JointSums::default(); PARAMS];
            for b in r {
                at += self.at[b];
                for k in 0..PARAMS {
                    sh[k] += self.shifted[b][k];
                }
            }
            (at, sh)
        };
        let parts: Vec<(JointSums, [JointSums; PARAMS])> = segments.iter().map(|r| sum(r.clone())).collect();
        let t = theta.to_array();
        let mut reps = Vec::with_capacity(g);
        for leave in 0..g {
            let mut at = JointSums::default();
            let mut sh = [JointSums::default(); PARAMS];
            for (k, (a, s)) in parts.iter().enumerate() {
                if k != leave {
                    at += *a;
                    for l in 0..PARAMS {
                        sh[l] += s[l];
                    }
                }
            }
            let step = newton_step(&at, &sh, free)?;
            reps.push(std::array::from_fn::<f64, PARAMS, _>(|k| t[k] + step[k]));
        }
        let n = g as f64;
        Some(std::array::from_fn(|k| {
            let m = reps.iter().map(|r| r[k]).sum::<f64>() / n;
            ((n - 1.0) / n * reps.iter().map(|r| (r[k] - m).powi(2)).sum::<f64>()).sqrt()
        }))
    }
}

pub fn block_sums(lines: &[JointLine], theta: &Params, detrending: &Detrending) -> BlockSums {
    let mut at = Vec::new();
    let mut sh: Vec<[JointSums; PARAMS]> = Vec::new();
    let mut line_blocks = Vec::new();
    let shifts = shifted(theta);
    for l in lines {
        let first = at.len();
        let block_pings = detrending.block_pings(l.ping_rate_hz, l.moments.len());
        let (a, s): (Vec<JointSums>, Vec<Vec<JointSums>>) = rayon::join(
            || l.block_sums(theta, block_pings),
            || shifts.par_iter().map(|p| l.block_sums(p, block_pings)).collect(),
        );
        for b in 0..a.len() {
            at.push(a[b]);
            sh.push(std::array::from_fn(|k| s[k][b]));
        }
        line_blocks.push(first..at.len());
    }
    BlockSums { at, shifted: sh, line_blocks }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn moments_reproduce_direct_sums() {
        // Three beams, explicit: the moment form equals the sums computed beam by beam.
        let beams = [
            (0.001, [0.1, 0.5, 1.0, -0.01, 0.02, -1.0], [0.2, -0.1, 0.05, 0.01, 0.0, 0.003]),
            (-0.002, [0.0, -0.7, 1.1, 0.03, -0.01, -1.0], [-0.3, 0.1, -0.02, 0.01, 0.002, 0.001]),
            (0.0005, [0.2, 0.1, 0.9, 0.0, 0.01, -1.0], [0.05, 0.02, 0.04, -0.01, -0.001, 0.002]),
        ];
        let mut m = JointMoments::default();
        for (e0, u, g) in &beams {
            m.add_beam(*e0, u, g, 1.0);
        }
        let d = [0.01, -0.02, 0.003, 0.004, -0.001, 0.05];
        let s = m.sums(&d);
        let (mut e, mut ee, mut eg) = (0.0, 0.0, [0.0; REGRESSORS]);
        for (e0, u, g) in &beams {
            let x = e0 + (0..BASIS).map(|k| d[k] * u[k]).sum::<f64>();
            e += x;
            ee += x * x;
            for k in 0..REGRESSORS {
                eg[k] += x * g[k];
            }
        }
        assert!((s.e - e).abs() < 1e-15 && (s.ee - ee).abs() < 1e-15);
        for k in 0..REGRESSORS {
            assert!((s.eg[k] - eg[k]).abs() < 1e-15);
        }
    }

    #[test]
    fn regression_recovers_six_slopes() {
        let truth = [0.03, -0.02, 0.05, 0.4, -0.3, 1.5];
        let mut m = JointMoments::default();
        let mut state = 7u64;
        let mut next = || {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for _ in 0..500 {
            let g: [f64; REGRESSORS] = std::array::from_fn(|_| next());
            let e0 = 0.002 + (0..REGRESSORS).map(|k| truth[k] * g[k]).sum::<f64>();
            m.add_beam(e0, &[0.0; BASIS], &g, 0.0);
        }
        let r = regress(&m.sums(&[0.0; BASIS])).unwrap();
        for k in 0..REGRESSORS {
            assert!((r.slopes[k] - truth[k]).abs() < 1e-10, "{k}: {}", r.slopes[k]);
        }
        assert!((r.intercept - 0.002).abs() < 1e-12);
    }
}
