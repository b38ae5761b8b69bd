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
    candidate_coefficients, measured_sin_cos, BeamGroup, CandidateSums, Engine, EngineError, EngineInput, BASIS, LANES,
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

/// d·U·d of the symmetric U stored as its upper triangle row by row (`uu`: U₀₀, U₀₁, …,
/// U₀₅, U₁₁, …): Σ d² of a beam's basis values, from their moments.
#[inline]
pub fn quadratic_form(d: &[f64; BASIS], uu: &[f64]) -> f64 {
    let mut quad = 0.0;
    let mut i = 0;
    for k in 0..BASIS {
        quad += d[k] * d[k] * uu[i];
        i += 1;
        for l in k + 1..BASIS {
            quad += 2.0 * d[k] * d[l] * uu[i];
            i += 1;
        }
    }
    quad
}

impl PingMoments {
    /// Adds one beam: base residual `e0`, basis values `u`, detrended regressors `gp`, `gr`.
    #[inline]
    pub fn add_beam(&mut self, e0: f64, u: &[f64; BASIS], gp: f64, gr: f64) {
        // A weight of 1 multiplies exactly: the same bits as the unweighted sums.
        self.add_weighted_beam(1.0, e0, u, gp, gr);
    }

    /// Adds one beam with weight `w`: every sum weighed by it (the robust metric's fixed
    /// weights, estimate/robust.rs).
    #[inline]
    pub fn add_weighted_beam(&mut self, w: f64, e0: f64, u: &[f64; BASIS], gp: f64, gr: f64) {
        let we0 = w * e0;
        self.e0 += we0;
        self.e0e0 += we0 * e0;
        self.e0gp += we0 * gp;
        self.e0gr += we0 * gr;
        let mut i = 0;
        for k in 0..BASIS {
            let wu = w * u[k];
            self.u[k] += wu;
            self.e0u[k] += we0 * u[k];
            self.ugp[k] += wu * gp;
            self.ugr[k] += wu * gr;
            for ul in &u[k..] {
                self.uu[i] += wu * ul;
                i += 1;
            }
        }
    }

    /// The moments of a ping's beams in groups (padding lanes zero): lane by lane, a beam of
    /// a group into its lane's sums, then the lanes added in order, four beams in one vector
    /// operation (measured: the fused pass's moments step over 10⁷ beams, 0.19 → 0.17 s).
    /// The sums differ from [`add_beam`](Self::add_beam)'s in their last bits only.
    pub fn of_groups(groups: &[BeamGroup]) -> PingMoments {
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has the features the function was compiled for.
            return unsafe { lanes_avx2(groups) }.sum();
        }
        lanes(groups).sum()
    }

    /// The sums of this ping under per-ping coefficient differences `d`.
    #[inline]
    pub fn sums(&self, d: &[f64; BASIS]) -> CandidateSums {
        let dot = |a: &[f64; BASIS]| (0..BASIS).map(|k| d[k] * a[k]).sum::<f64>();
        let quad = quadratic_form(d, &self.uu);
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
        .map(|p| PingMoments::of_groups(&input.groups[input.group_offsets[p]..input.group_offsets[p + 1]]))
        .collect()
}

/// [`PingMoments`] with a sum per lane.
#[derive(Clone, Copy)]
struct LaneMoments {
    e0: [f64; LANES],
    e0e0: [f64; LANES],
    e0gp: [f64; LANES],
    e0gr: [f64; LANES],
    u: [[f64; LANES]; BASIS],
    e0u: [[f64; LANES]; BASIS],
    ugp: [[f64; LANES]; BASIS],
    ugr: [[f64; LANES]; BASIS],
    uu: [[f64; LANES]; UU],
}

/// Each beam of `groups` into its lane's sums (no fused multiply-adds: every CPU gives the
/// same bits). The 49 sums of four lanes do not fit in the registers, so the groups (a
/// ping's, a few kB, in L1) are read in five sweeps of at most a dozen sums each, which stay
/// in registers: one sweep over all of them spilled every sum to the stack and back for
/// every group. Each sum still adds its beams in group order, so the bits are the same.
#[inline(always)]
fn lanes(groups: &[BeamGroup]) -> LaneMoments {
    let z = [0.0; LANES];
    // Σε0, Σε0², Σε0·g, Σu.
    let (mut e0, mut e0e0, mut e0gp, mut e0gr, mut u) = (z, z, z, z, [z; BASIS]);
    for g in groups {
        for l in 0..LANES {
            let (x, gp, gr) = (g.eps0[l], g.g_pitch[l], g.g_roll[l]);
            e0[l] += x;
            e0e0[l] += x * x;
            e0gp[l] += x * gp;
            e0gr[l] += x * gr;
        }
        for k in 0..BASIS {
            for l in 0..LANES {
                u[k][l] += g.u[k][l];
            }
        }
    }
    // Σε0·u, Σu·g_p.
    let (mut e0u, mut ugp) = ([z; BASIS], [z; BASIS]);
    for g in groups {
        for k in 0..BASIS {
            for l in 0..LANES {
                e0u[k][l] += g.eps0[l] * g.u[k][l];
                ugp[k][l] += g.u[k][l] * g.g_pitch[l];
            }
        }
    }
    // Σu·g_r and the first row of Σuuᵀ.
    let (mut ugr, mut row0) = ([z; BASIS], [z; BASIS]);
    for g in groups {
        for k in 0..BASIS {
            for l in 0..LANES {
                ugr[k][l] += g.u[k][l] * g.g_roll[l];
                row0[k][l] += g.u[0][l] * g.u[k][l];
            }
        }
    }
    let mut uu = [z; UU];
    uu[..BASIS].copy_from_slice(&row0);
    // The other rows, in two sweeps.
    uu_rows::<1, 3>(groups, &mut uu);
    uu_rows::<3, BASIS>(groups, &mut uu);
    LaneMoments { e0, e0e0, e0gp, e0gr, u, e0u, ugp, ugr, uu }
}

/// Index in [`PingMoments::uu`] of the first entry of row `k` (k ≤ l, row by row).
const fn uu_row_start(k: usize) -> usize {
    k * BASIS - k * (k.saturating_sub(1)) / 2
}

/// Rows `FIRST..END` of Σuuᵀ (at most a dozen entries) over `groups`, in one sweep.
#[inline(always)]
fn uu_rows<const FIRST: usize, const END: usize>(groups: &[BeamGroup], uu: &mut [[f64; LANES]; UU]) {
    const MAX: usize = 12;
    let (start, end) = (uu_row_start(FIRST), uu_row_start(END));
    debug_assert!(end - start <= MAX);
    let mut acc = [[0.0; LANES]; MAX];
    for g in groups {
        let mut i = 0;
        for k in FIRST..END {
            for ul in &g.u[k..] {
                for l in 0..LANES {
                    acc[i][l] += g.u[k][l] * ul[l];
                }
                i += 1;
            }
        }
    }
    uu[start..end].copy_from_slice(&acc[..end - start]);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn lanes_avx2(groups: &[BeamGroup]) -> LaneMoments {
    lanes(groups)
}

impl LaneMoments {
    /// The lanes added in order.
    fn sum(&self) -> PingMoments {
        let add = |x: &[f64; LANES]| x.iter().fold(0.0, |s, v| s + v);
        PingMoments {
            e0: add(&self.e0),
            e0e0: add(&self.e0e0),
            e0gp: add(&self.e0gp),
            e0gr: add(&self.e0gr),
            u: std::array::from_fn(|k| add(&self.u[k])),
            e0u: std::array::from_fn(|k| add(&self.e0u[k])),
            ugp: std::array::from_fn(|k| add(&self.ugp[k])),
            ugr: std::array::from_fn(|k| add(&self.ugr[k])),
            uu: std::array::from_fn(|i| add(&self.uu[i])),
        }
    }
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
    if alphas.len() >= CHEBYSHEV_MIN_CANDIDATES {
        if let Some(s) = chebyshev::sweep(moments, measured_sc, base, lever_arm_m, alphas, block_pings) {
            return s;
        }
    }
    sweep_moments_direct(moments, measured_sc, base, lever_arm_m, alphas, block_pings)
}

/// From this many candidates on, the sweep goes through the Chebyshev form.
pub const CHEBYSHEV_MIN_CANDIDATES: usize = 64;

/// [`sweep_moments`] candidate by candidate, ping by ping.
pub fn sweep_moments_direct(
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

/// The candidates' cost made independent of the number of pings: over the candidate range,
/// each ping's coefficient differences d(α) are smooth (sines, cosines and a square root of
/// them), so a Chebyshev series of degree [`chebyshev::DEGREE`] holds them to rounding.
/// The sums, linear and quadratic in d, then reduce over a block's pings to Chebyshev
/// coefficients once; each candidate costs a few hundred operations per block.
pub mod chebyshev {
    use super::*;
    use std::ops::Range;

    /// Terms of the series over candidates spanning up to ±[`NARROW_HALF_RAD`] (degree 8)
    /// and wider (degree 16). A candidate's coefficients are linear in sin α and cos α, whose
    /// Chebyshev coefficients over a half-width h are Bessel values |J_j(h)| ≤ (h/2)ʲ/j!: the
    /// first left out is below 6e-18 for degree 8 and h ≤ 0.1 rad, and below 1e-24 for
    /// degree 16 and h ≤ 0.55 rad (the widest span taken). The sweep costs ~N² a ping.
    pub(super) const NARROW_TERMS: usize = 9;
    pub(super) const WIDE_TERMS: usize = 17;
    /// Half-width of the widest span summed with [`NARROW_TERMS`] terms, radians (5.7°).
    pub const NARROW_HALF_RAD: f64 = 0.1;

    /// A block's sums as Chebyshev series in the normalised candidate x ∈ [−1, 1].
    struct BlockSeries<const N: usize> {
        e0: f64,
        e0e0: f64,
        e0gp: f64,
        e0gr: f64,
        eps: [f64; N],
        eps2_lin: [f64; N],
        eps_gp: [f64; N],
        eps_gr: [f64; N],
        eps2_quad: [[f64; N]; N],
    }

    impl<const N: usize> BlockSeries<N> {
        fn zero() -> Self {
            Self {
                e0: 0.0,
                e0e0: 0.0,
                e0gp: 0.0,
                e0gr: 0.0,
                eps: [0.0; N],
                eps2_lin: [0.0; N],
                eps_gp: [0.0; N],
                eps_gr: [0.0; N],
                eps2_quad: [[0.0; N]; N],
            }
        }

        fn add(&mut self, o: &Self) {
            self.e0 += o.e0;
            self.e0e0 += o.e0e0;
            self.e0gp += o.e0gp;
            self.e0gr += o.e0gr;
            for j in 0..N {
                self.eps[j] += o.eps[j];
                self.eps2_lin[j] += o.eps2_lin[j];
                self.eps_gp[j] += o.eps_gp[j];
                self.eps_gr[j] += o.eps_gr[j];
                for l in 0..N {
                    self.eps2_quad[j][l] += o.eps2_quad[j][l];
                }
            }
        }

        /// One ping with Chebyshev coefficients `c[k][j]` of its coefficient differences.
        #[inline(always)]
        fn add_ping(&mut self, m: &PingMoments, c: &[[f64; N]; BASIS]) {
            self.e0 += m.e0;
            self.e0e0 += m.e0e0;
            self.e0gp += m.e0gp;
            self.e0gr += m.e0gr;
            let mut uu = [[0.0; BASIS]; BASIS];
            let mut i = 0;
            for k in 0..BASIS {
                for l in k..BASIS {
                    uu[k][l] = m.uu[i];
                    uu[l][k] = m.uu[i];
                    i += 1;
                }
            }
            for j in 0..N {
                for k in 0..BASIS {
                    self.eps[j] += m.u[k] * c[k][j];
                    self.eps2_lin[j] += 2.0 * m.e0u[k] * c[k][j];
                    self.eps_gp[j] += m.ugp[k] * c[k][j];
                    self.eps_gr[j] += m.ugr[k] * c[k][j];
                }
            }
            // W = U·C, then Cᵀ·W.
            let mut w = [[0.0; N]; BASIS];
            for k in 0..BASIS {
                for l in 0..BASIS {
                    for j in 0..N {
                        w[k][j] += uu[k][l] * c[l][j];
                    }
                }
            }
            for j in 0..N {
                for l in 0..N {
                    let mut q = 0.0;
                    for k in 0..BASIS {
                        q += c[k][j] * w[k][l];
                    }
                    self.eps2_quad[j][l] += q;
                }
            }
        }

        fn at(&self, t: &[f64; N]) -> CandidateSums {
            let dot = |a: &[f64; N]| (0..N).map(|j| a[j] * t[j]).sum::<f64>();
            let quad: f64 = (0..N).map(|j| t[j] * dot(&self.eps2_quad[j])).sum();
            CandidateSums {
                eps: self.e0 + dot(&self.eps),
                eps2: self.e0e0 + dot(&self.eps2_lin) + quad,
                eps_gp: self.e0gp + dot(&self.eps_gp),
                eps_gr: self.e0gr + dot(&self.eps_gr),
            }
        }
    }

    fn chebyshev_t<const N: usize>(x: f64) -> [f64; N] {
        let mut t = [0.0; N];
        t[0] = 1.0;
        if N > 1 {
            t[1] = x;
        }
        for j in 2..N {
            t[j] = 2.0 * x * t[j - 1] - t[j - 2];
        }
        t
    }

    /// What a run of pings is summed from.
    struct Run<'a, const N: usize> {
        moments: &'a [PingMoments],
        measured_sc: &'a [[f64; 4]],
        base: &'a [[f64; BASIS]],
        lever_arm_m: [f64; 3],
        node_sc: &'a [(f64, f64)],
        t_nodes: &'a [[f64; N]],
    }

    impl<const N: usize> Run<'_, N> {
        /// The series of pings `pings`, summed in order.
        fn series(&self, pings: Range<usize>) -> BlockSeries<N> {
            #[cfg(target_arch = "x86_64")]
            if std::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU has the features the function was compiled for.
                return unsafe { self.series_avx2(pings) };
            }
            self.series_of(pings)
        }

        /// [`series_of`](Self::series_of) in 4-wide vectors (no fused multiply-adds: the
        /// same bits).
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx2")]
        unsafe fn series_avx2(&self, pings: Range<usize>) -> BlockSeries<N> {
            self.series_of(pings)
        }

        #[inline(always)]
        fn series_of(&self, pings: Range<usize>) -> BlockSeries<N> {
            let mut acc = BlockSeries::zero();
            for i in pings {
                let mut c = [[0.0; N]; BASIS];
                for (n, &(sa, ca)) in self.node_sc.iter().enumerate() {
                    let coef = candidate_coefficients(self.measured_sc[i], sa, ca, self.lever_arm_m);
                    for k in 0..BASIS {
                        let d = coef[k] - self.base[i][k];
                        for j in 0..N {
                            c[k][j] += d * self.t_nodes[n][j];
                        }
                    }
                }
                for row in c.iter_mut() {
                    for (j, v) in row.iter_mut().enumerate() {
                        *v *= if j == 0 { 1.0 } else { 2.0 } / N as f64;
                    }
                }
                acc.add_ping(&self.moments[i], &c);
            }
            acc
        }
    }

    /// Pings a task of the sweep sums, in order (fixed, so that the sums do not depend on
    /// how the work was shared).
    const SWEEP_RUN_PINGS: usize = 256;

    /// The Chebyshev form of the sweep; None where the candidates span no range.
    pub fn sweep(
        moments: &[PingMoments],
        measured_sc: &[[f64; 4]],
        base: &[[f64; BASIS]],
        lever_arm_m: [f64; 3],
        alphas: &[f64],
        block_pings: usize,
    ) -> Option<Vec<CandidateSums>> {
        let lo = alphas.iter().cloned().fold(f64::INFINITY, f64::min);
        let hi = alphas.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        if !(hi > lo) || hi - lo > 1.1 {
            return None;
        }
        let (mid, half) = ((hi + lo) / 2.0, (hi - lo) / 2.0);
        Some(if half <= NARROW_HALF_RAD {
            sweep_in::<NARROW_TERMS>(moments, measured_sc, base, lever_arm_m, alphas, block_pings, (mid, half))
        } else {
            sweep_in::<WIDE_TERMS>(moments, measured_sc, base, lever_arm_m, alphas, block_pings, (mid, half))
        })
    }

    /// [`sweep`] with `N` terms, over candidates centred on `mid` ± `half` (radians).
    pub(super) fn sweep_in<const N: usize>(
        moments: &[PingMoments],
        measured_sc: &[[f64; 4]],
        base: &[[f64; BASIS]],
        lever_arm_m: [f64; 3],
        alphas: &[f64],
        block_pings: usize,
        (mid, half): (f64, f64),
    ) -> Vec<CandidateSums> {
        // Chebyshev nodes of the first kind and the values of T_j there.
        let nodes: Vec<f64> = (0..N).map(|i| (std::f64::consts::PI * (i as f64 + 0.5) / N as f64).cos()).collect();
        let t_nodes: Vec<[f64; N]> = nodes.iter().map(|&x| chebyshev_t(x)).collect();
        let node_sc: Vec<(f64, f64)> = nodes.iter().map(|&x| (mid + half * x).sin_cos()).collect();
        let p = moments.len();
        let block_pings = block_pings.max(1);
        let blocks = p.div_ceil(block_pings);
        let series: Vec<BlockSeries<N>> = (0..blocks)
            .into_par_iter()
            .map(|b| {
                // Pings in runs of a fixed length, summed in order: the same bits whatever
                // the threads (a fold split where work was stolen summed in another order).
                let (start, end) = (b * block_pings, ((b + 1) * block_pings).min(p));
                let runs: Vec<BlockSeries<N>> = (start..end)
                    .step_by(SWEEP_RUN_PINGS)
                    .collect::<Vec<_>>()
                    .into_par_iter()
                    .map(|r| {
                        let run = Run { moments, measured_sc, base, lever_arm_m, node_sc: &node_sc, t_nodes: &t_nodes };
                        run.series(r..(r + SWEEP_RUN_PINGS).min(end))
                    })
                    .collect();
                runs.iter().fold(BlockSeries::zero(), |mut a, r| {
                    a.add(r);
                    a
                })
            })
            .collect();
        let mut out = Vec::with_capacity(alphas.len() * blocks);
        for &a in alphas {
            let t = chebyshev_t(((a - mid) / half).clamp(-1.0, 1.0));
            for s in &series {
                out.push(s.at(&t));
            }
        }
        out
    }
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

    fn factorised(&self) -> Option<&MomentsEngine> {
        Some(self)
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
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bench::synthetic_input;
    use crate::engine::cpu::CpuEngine;

    /// The lanes' sums are the beam-by-beam sums to rounding, and the same bits with and
    /// without the 4-wide instructions.
    #[test]
    fn moments_in_lanes_are_the_beam_by_beam_moments() {
        let input = synthetic_input(40, 13);
        for p in 0..input.ping_count() {
            let groups = &input.groups[input.group_offsets[p]..input.group_offsets[p + 1]];
            let mut by_beam = PingMoments::default();
            for g in groups {
                for l in 0..LANES {
                    by_beam.add_beam(g.eps0[l], &std::array::from_fn(|k| g.u[k][l]), g.g_pitch[l], g.g_roll[l]);
                }
            }
            let lanes_m = PingMoments::of_groups(groups);
            let flat = |m: &PingMoments| {
                let mut v = vec![m.e0, m.e0e0, m.e0gp, m.e0gr];
                for a in [&m.u, &m.e0u, &m.ugp, &m.ugr] {
                    v.extend_from_slice(a);
                }
                v.extend_from_slice(&m.uu);
                v
            };
            let (a, b) = (flat(&lanes_m), flat(&by_beam));
            let scale = b.iter().fold(0.0f64, |s, x| s.max(x.abs()));
            assert!(scale > 0.0);
            for (x, y) in a.iter().zip(&b) {
                assert!((x - y).abs() <= 1e-13 * scale, "ping {p}: {x} against {y}");
            }
            assert_eq!(lanes(groups).sum(), lanes_m, "ping {p}: the plain build gives other bits");
        }
    }

    #[test]
    fn the_chebyshev_form_gives_the_direct_sums() {
        let input = synthetic_input(300, 13);
        let m = ping_moments(&input);
        let sc = measured_sin_cos(&input.measured);
        for (lo, hi, n) in [(-5.0, 5.0, 1001usize), (1.0, 3.0, 101), (-30.0, 30.0, 121)] {
            let alphas: Vec<f64> =
                (0..n).map(|i| f64::to_radians(lo + (hi - lo) * i as f64 / (n - 1) as f64)).collect();
            for block in [usize::MAX, 40] {
                let direct = sweep_moments_direct(&m, &sc, &input.base, input.lever_arm_m, &alphas, block);
                let cheb = chebyshev::sweep(&m, &sc, &input.base, input.lever_arm_m, &alphas, block).unwrap();
                assert_eq!(direct.len(), cheb.len());
                for (x, y) in direct.iter().zip(&cheb) {
                    for (u, v) in [(x.eps, y.eps), (x.eps2, y.eps2), (x.eps_gp, y.eps_gp), (x.eps_gr, y.eps_gr)] {
                        assert!(
                            (u - v).abs() <= 1e-9 * x.eps2.abs().sqrt().max(u.abs()).max(1e-12),
                            "±{hi}: {u} vs {v}"
                        );
                    }
                }
            }
        }
    }

    /// Degree 8 is enough over ±5.7°: it gives degree 16's sums to rounding.
    #[test]
    fn the_narrow_series_gives_the_wide_series_sums() {
        use chebyshev::{sweep_in, NARROW_HALF_RAD, NARROW_TERMS, WIDE_TERMS};
        let input = synthetic_input(300, 13);
        let m = ping_moments(&input);
        let sc = measured_sin_cos(&input.measured);
        for (mid, half) in [(0.0, NARROW_HALF_RAD), (0.02, 0.01), (-0.03, 0.087)] {
            let alphas: Vec<f64> = (0..201).map(|i| mid + half * (i as f64 / 100.0 - 1.0)).collect();
            let sweep = |narrow: bool| {
                let (base, arm) = (&input.base, input.lever_arm_m);
                if narrow {
                    sweep_in::<NARROW_TERMS>(&m, &sc, base, arm, &alphas, 40, (mid, half))
                } else {
                    sweep_in::<WIDE_TERMS>(&m, &sc, base, arm, &alphas, 40, (mid, half))
                }
            };
            let (narrow, wide) = (sweep(true), sweep(false));
            assert_eq!(narrow.len(), wide.len());
            let mut worst = 0.0f64;
            for (x, y) in narrow.iter().zip(&wide) {
                let scale = y.eps2.sqrt();
                for (u, v) in [(x.eps, y.eps), (x.eps2, y.eps2), (x.eps_gp, y.eps_gp), (x.eps_gr, y.eps_gr)] {
                    worst = worst.max((u - v).abs() / scale.max(v.abs()));
                }
            }
            assert!(worst <= 1e-13, "±{half} rad: {worst:e}");
        }
    }

    #[test]
    fn the_chebyshev_sweep_has_the_same_bits_on_any_number_of_threads() {
        let input = synthetic_input(3000, 5);
        let m = ping_moments(&input);
        let sc = measured_sin_cos(&input.measured);
        let alphas: Vec<f64> = (0..201).map(|i| f64::to_radians(-5.0 + 0.05 * i as f64)).collect();
        let on = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            pool.install(|| chebyshev::sweep(&m, &sc, &input.base, input.lever_arm_m, &alphas, usize::MAX).unwrap())
        };
        let bits = |s: &[CandidateSums]| -> Vec<[u64; 4]> {
            s.iter().map(|x| [x.eps, x.eps2, x.eps_gp, x.eps_gr].map(f64::to_bits)).collect()
        };
        let one = bits(&on(1));
        for threads in [2, 3, 8] {
            assert_eq!(bits(&on(threads)), one, "{threads} threads");
        }
    }

    #[test]
    fn moments_give_the_per_beam_sums() {
        let input = synthetic_input(37, 13);
        let few: Vec<f64> = [-4.0, -0.5, 0.0, 0.01, 2.0, 5.0].iter().map(|a: &f64| a.to_radians()).collect();
        // And enough candidates for the Chebyshev form.
        let many: Vec<f64> = (0..101).map(|i| f64::to_radians(-5.0 + 0.1 * i as f64)).collect();
        for (alphas, block) in [(&few, 1), (&few, 5), (&few, 100), (&many, 7), (&many, usize::MAX)] {
            let a = CpuEngine.sweep(&input, alphas, block).unwrap();
            let b = MomentsEngine.sweep(&input, alphas, block).unwrap();
            assert_eq!(a.len(), b.len());
            // Relative to each sum's scale: a sum near zero (Σε) is held to the size of the
            // terms it adds, √Σε², not to its own value.
            for (x, y) in a.iter().zip(&b) {
                let scale = x.eps2.sqrt();
                for (u, v) in [(x.eps, y.eps), (x.eps2, y.eps2), (x.eps_gp, y.eps_gp), (x.eps_gr, y.eps_gr)] {
                    assert!((u - v).abs() <= 1e-9 * scale.max(u.abs()).max(1e-12), "block {block}: {u} vs {v}");
                }
            }
        }
    }
}
