//! The factorised fast path: under a candidate a beam's residual is ε0 + d·u with per-ping
//! coefficients d (engine/mod.rs), so every regression sum over a ping's beams is a
//! combination of that ping's beam moments:
//!
//!   Σε     = Σε0 + d·Σu
//!   Σε²    = Σε0² + 2 d·Σε0u + dᵀ(Σuuᵀ)d
//!   Σε·g   = Σε0·g + d·Σu·g          (g = g_p, g_r)
//!
//! One pass over the beams gives 49 numbers per ping; every candidate then costs a few dozen
//! operations per ping instead of per beam. The moments are also what a partial of a survey
//! stores: they hold the sums of every candidate.

use super::{
    candidate_coefficients, measured_sin_cos, CandidateSums, Engine, EngineError, EngineInput, HuberFit, WeightedSums,
    BASIS, LANES,
};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Entries of the upper triangle of Σuuᵀ.
pub const UU: usize = BASIS * (BASIS + 1) / 2;

/// The beam moments of one ping.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct PingMoments {
    pub e0: f64,
    pub e0e0: f64,
    pub e0gp: f64,
    pub e0gr: f64,
    pub u: [f64; BASIS],
    pub e0u: [f64; BASIS],
    pub ugp: [f64; BASIS],
    pub ugr: [f64; BASIS],
    /// Σ uₖuₗ for k ≤ l, row by row.
    pub uu: [f64; UU],
}

impl PingMoments {
    /// The sums of this ping under per-ping coefficient differences `d`.
    #[inline]
    pub fn sums(&self, d: &[f64; BASIS]) -> CandidateSums {
        let dot = |a: &[f64; BASIS]| (0..BASIS).map(|k| d[k] * a[k]).sum::<f64>();
        let mut quad = 0.0;
        let mut i = 0;
        for k in 0..BASIS {
            quad += d[k] * d[k] * self.uu[i];
            i += 1;
            for l in k + 1..BASIS {
                quad += 2.0 * d[k] * d[l] * self.uu[i];
                i += 1;
            }
        }
        CandidateSums {
            eps: self.e0 + dot(&self.u),
            eps2: self.e0e0 + 2.0 * dot(&self.e0u) + quad,
            eps_gp: self.e0gp + dot(&self.ugp),
            eps_gr: self.e0gr + dot(&self.ugr),
        }
    }
}

/// The moments of every ping of an input (padding lanes are zero and add nothing).
pub fn ping_moments(input: &EngineInput) -> Vec<PingMoments> {
    (0..input.ping_count())
        .into_par_iter()
        .map(|p| {
            let mut m = PingMoments::default();
            for g in &input.groups[input.group_offsets[p]..input.group_offsets[p + 1]] {
                for l in 0..LANES {
                    let (e0, gp, gr) = (g.eps0[l], g.g_pitch[l], g.g_roll[l]);
                    let u: [f64; BASIS] = std::array::from_fn(|k| g.u[k][l]);
                    m.e0 += e0;
                    m.e0e0 += e0 * e0;
                    m.e0gp += e0 * gp;
                    m.e0gr += e0 * gr;
                    let mut i = 0;
                    for k in 0..BASIS {
                        m.u[k] += u[k];
                        m.e0u[k] += e0 * u[k];
                        m.ugp[k] += u[k] * gp;
                        m.ugr[k] += u[k] * gr;
                        for ul in &u[k..] {
                            m.uu[i] += u[k] * ul;
                            i += 1;
                        }
                    }
                }
            }
            m
        })
        .collect()
}

/// Sums per candidate per block of pings from moments (the sweep of [`MomentsEngine`]).
pub fn sweep_moments(
    moments: &[PingMoments],
    measured_sc: &[[f64; 4]],
    base: &[[f64; BASIS]],
    lever_arm_m: [f64; 3],
    alphas: &[f64],
    block_pings: usize,
) -> Vec<CandidateSums> {
    let p = moments.len();
    let block_pings = block_pings.max(1);
    let blocks = p.div_ceil(block_pings);
    alphas
        .par_iter()
        .flat_map_iter(|&alpha| {
            let (sa, ca) = alpha.sin_cos();
            (0..blocks).map(move |b| {
                let mut s = CandidateSums::default();
                for i in b * block_pings..((b + 1) * block_pings).min(p) {
                    let coef = candidate_coefficients(measured_sc[i], sa, ca, lever_arm_m);
                    let d: [f64; BASIS] = std::array::from_fn(|k| coef[k] - base[i][k]);
                    s += moments[i].sums(&d);
                }
                s
            })
        })
        .collect()
}

/// Sums per candidate per block of pings from moments, candidates given as per-ping
/// coefficient differences `deltas[candidate][ping]`.
pub fn sweep_moments_deltas(
    moments: &[PingMoments],
    deltas: &[Vec<[f64; BASIS]>],
    block_pings: usize,
) -> Vec<CandidateSums> {
    let p = moments.len();
    let block_pings = block_pings.max(1);
    let blocks = p.div_ceil(block_pings);
    deltas
        .par_iter()
        .flat_map_iter(|d| {
            (0..blocks).map(move |b| {
                let mut s = CandidateSums::default();
                for i in b * block_pings..((b + 1) * block_pings).min(p) {
                    s += moments[i].sums(&d[i]);
                }
                s
            })
        })
        .collect()
}

/// The factorised engine: moments once, then every candidate per ping.
#[derive(Debug, Clone, Copy, Default)]
pub struct MomentsEngine;

impl Engine for MomentsEngine {
    fn name(&self) -> String {
        format!("cpu moments (f64, {} threads)", rayon::current_num_threads())
    }

    fn sweep(
        &self,
        input: &EngineInput,
        alphas: &[f64],
        block_pings: usize,
    ) -> Result<Vec<CandidateSums>, EngineError> {
        let moments = ping_moments(input);
        let sc = measured_sin_cos(&input.measured);
        Ok(sweep_moments(&moments, &sc, &input.base, input.lever_arm_m, alphas, block_pings))
    }

    /// The robust metric weighs every beam: there are no moments for it, so the per-beam
    /// CPU engine evaluates it.
    fn sweep_huber(
        &self,
        input: &EngineInput,
        alphas: &[f64],
        fits: &[HuberFit],
        block_pings: usize,
    ) -> Result<Vec<WeightedSums>, EngineError> {
        super::cpu::CpuEngine.sweep_huber(input, alphas, fits, block_pings)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bench::synthetic_input;
    use crate::engine::cpu::CpuEngine;

    #[test]
    fn moments_give_the_per_beam_sums() {
        let input = synthetic_input(37, 13);
        let alphas: Vec<f64> = [-4.0, -0.5, 0.0, 0.01, 2.0, 5.0].iter().map(|a: &f64| a.to_radians()).collect();
        for block in [1, 5, 100] {
            let a = CpuEngine.sweep(&input, &alphas, block).unwrap();
            let b = MomentsEngine.sweep(&input, &alphas, block).unwrap();
            assert_eq!(a.len(), b.len());
            for (x, y) in a.iter().zip(&b) {
                for (u, v) in [(x.eps, y.eps), (x.eps2, y.eps2), (x.eps_gp, y.eps_gp), (x.eps_gr, y.eps_gr)] {
                    assert!((u - v).abs() <= 1e-10 * (u.abs() + v.abs()).max(1e-12), "block {block}: {u} vs {v}");
                }
            }
        }
    }
}
