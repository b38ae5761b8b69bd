//! The CPU engine: f64, every candidate over every beam, parallel over chunks of pings
//! (rayon). It is the reference the GPU engine is held to.
//!
//! Loop order: ping → candidate → beam, so a ping's beams (a few kB) stay in L1 while every
//! candidate passes over them; the per-ping coefficients of a candidate cost a square root.
//! The beam loop keeps four independent lanes of each sum so that it vectorises; on x86-64
//! with AVX2 and FMA a second copy of the kernel is compiled for those and chosen at run time.

use super::{
    candidate_coefficients, measured_sin_cos, BeamGroup, CandidateSums, Engine, EngineError, EngineInput, HuberFit,
    WeightedSums, BASIS, LANES,
};
use rayon::prelude::*;

#[derive(Debug, Clone, Copy, Default)]
pub struct CpuEngine;

/// Candidates evaluated per pass over a ping's beams.
const CANDIDATES_PER_PASS: usize = 2;

#[inline(always)]
fn madd<const FMA: bool>(a: f64, b: f64, c: f64) -> f64 {
    if FMA {
        a.mul_add(b, c)
    } else {
        a * b + c
    }
}

/// One ping under `C` candidates at once (each beam's values are loaded once for all `C`):
/// ε = ε0 + Σ Δₖuₖ for every beam, and the sums.
#[inline(always)]
fn ping_sums<const FMA: bool, const C: usize>(groups: &[BeamGroup], d: &[[f64; BASIS]; C]) -> [CandidateSums; C] {
    let mut se = [[0.0f64; LANES]; C];
    let mut see = [[0.0f64; LANES]; C];
    let mut sgp = [[0.0f64; LANES]; C];
    let mut sgr = [[0.0f64; LANES]; C];
    for g in groups {
        for c in 0..C {
            for l in 0..LANES {
                let mut e = g.eps0[l];
                for k in 0..BASIS {
                    e = madd::<FMA>(d[c][k], g.u[k][l], e);
                }
                se[c][l] += e;
                see[c][l] = madd::<FMA>(e, e, see[c][l]);
                sgp[c][l] = madd::<FMA>(e, g.g_pitch[l], sgp[c][l]);
                sgr[c][l] = madd::<FMA>(e, g.g_roll[l], sgr[c][l]);
            }
        }
    }
    let sum = |a: [f64; LANES]| (a[0] + a[1]) + (a[2] + a[3]);
    std::array::from_fn(|c| CandidateSums {
        eps: sum(se[c]),
        eps2: sum(see[c]),
        eps_gp: sum(sgp[c]),
        eps_gr: sum(sgr[c]),
    })
}

/// What the candidates are: misalignments (per-ping coefficients computed here) or per-ping
/// coefficient differences given outright (any attitude model, mounting.rs).
enum Candidates<'a> {
    Alphas { measured_sc: Vec<[f64; 4]>, alpha_sc: Vec<(f64, f64)> },
    Deltas(&'a [Vec<[f64; BASIS]>]),
}

impl Candidates<'_> {
    fn count(&self) -> usize {
        match self {
            Candidates::Alphas { alpha_sc, .. } => alpha_sc.len(),
            Candidates::Deltas(d) => d.len(),
        }
    }

    #[inline(always)]
    fn delta(&self, input: &EngineInput, c: usize, p: usize) -> [f64; BASIS] {
        match self {
            Candidates::Alphas { measured_sc, alpha_sc } => {
                let (sa, ca) = alpha_sc[c];
                let coef = candidate_coefficients(measured_sc[p], sa, ca, input.lever_arm_m);
                std::array::from_fn(|k| coef[k] - input.base[p][k])
            }
            Candidates::Deltas(d) => d[c][p],
        }
    }
}

/// Pings `p_lo..p_hi` under every candidate, added into `out[candidate]`.
#[inline(always)]
fn chunk_sums<const FMA: bool>(
    input: &EngineInput,
    candidates: &Candidates,
    p_lo: usize,
    p_hi: usize,
    out: &mut [CandidateSums],
) {
    for p in p_lo..p_hi {
        let groups = &input.groups[input.group_offsets[p]..input.group_offsets[p + 1]];
        if groups.is_empty() {
            continue;
        }
        let delta = |c: usize| candidates.delta(input, c, p);
        let k = candidates.count();
        let mut c = 0;
        while c + CANDIDATES_PER_PASS <= k {
            let d: [[f64; BASIS]; CANDIDATES_PER_PASS] = std::array::from_fn(|i| delta(c + i));
            let s = ping_sums::<FMA, CANDIDATES_PER_PASS>(groups, &d);
            for i in 0..CANDIDATES_PER_PASS {
                out[c + i] += s[i];
            }
            c += CANDIDATES_PER_PASS;
        }
        for c in c..k {
            out[c] += ping_sums::<FMA, 1>(groups, &[delta(c)])[0];
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn chunk_sums_avx2_fma(
    input: &EngineInput,
    candidates: &Candidates,
    p_lo: usize,
    p_hi: usize,
    out: &mut [CandidateSums],
) {
    chunk_sums::<true>(input, candidates, p_lo, p_hi, out)
}

fn chunk_sums_dispatch(
    input: &EngineInput,
    candidates: &Candidates,
    p_lo: usize,
    p_hi: usize,
    out: &mut [CandidateSums],
) {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
        // SAFETY: the CPU has the features the function was compiled for.
        return unsafe { chunk_sums_avx2_fma(input, candidates, p_lo, p_hi, out) };
    }
    chunk_sums::<false>(input, candidates, p_lo, p_hi, out)
}

/// Runs `chunk(lo, hi, out)` over chunks of pings that do not straddle a block (about eight
/// per thread at least) in parallel, each adding into its own `out[candidate]`, and gathers
/// the chunks into `result[candidate * blocks + block]`.
fn per_block<S>(
    input: &EngineInput,
    k: usize,
    block_pings: usize,
    chunk: impl Fn(usize, usize, &mut [S]) + Sync,
) -> Vec<S>
where
    S: Default + Copy + Send + std::ops::AddAssign,
{
    let p = input.ping_count();
    let block_pings = block_pings.max(1);
    let blocks = p.div_ceil(block_pings);
    let target = (p / (8 * rayon::current_num_threads()).max(1)).clamp(1, 64);
    let tasks: Vec<(usize, usize, usize)> = (0..blocks)
        .flat_map(|b| {
            let (lo, hi) = (b * block_pings, ((b + 1) * block_pings).min(p));
            (lo..hi).step_by(target).map(move |s| (b, s, (s + target).min(hi)))
        })
        .collect();
    let partials: Vec<Vec<S>> = tasks
        .par_iter()
        .map(|&(_, lo, hi)| {
            let mut out = vec![S::default(); k];
            chunk(lo, hi, &mut out);
            out
        })
        .collect();
    let mut result = vec![S::default(); k * blocks];
    for (&(b, _, _), part) in tasks.iter().zip(&partials) {
        for (c, s) in part.iter().enumerate() {
            result[c * blocks + b] += *s;
        }
    }
    result
}

/// What the robust sums of a chunk of pings read: the input, its pings' measured (sin, cos),
/// the candidates' (sin α, cos α) and their current fits.
struct HuberChunk<'a> {
    input: &'a EngineInput,
    sc: &'a [[f64; 4]],
    alpha_sc: &'a [(f64, f64)],
    fits: &'a [HuberFit],
}

impl HuberChunk<'_> {
    /// [`Self::sums_of`] in 4-wide vectors where the processor has AVX2 (no fused
    /// multiply-adds: the same bits).
    fn sums(&self, p_lo: usize, p_hi: usize, out: &mut [WeightedSums]) {
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has the features the function was compiled for.
            return unsafe { self.sums_avx2(p_lo, p_hi, out) };
        }
        self.sums_of(p_lo, p_hi, out)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn sums_avx2(&self, p_lo: usize, p_hi: usize, out: &mut [WeightedSums]) {
        self.sums_of(p_lo, p_hi, out)
    }

    /// The robust sums of pings `p_lo..p_hi`, added into `out[candidate]`: ping → candidate
    /// → beam, as the least-squares kernel. Each group's residuals and weights are made lane
    /// by lane in one go (each lane's arithmetic in the order of a beam on its own), then
    /// added beam by beam in order.
    #[inline(always)]
    fn sums_of(&self, p_lo: usize, p_hi: usize, out: &mut [WeightedSums]) {
        let input = self.input;
        for p in p_lo..p_hi {
            let n = input.beams_in_ping(p);
            let groups = &input.groups[input.group_offsets[p]..input.group_offsets[p + 1]];
            for (c, &(sa, ca)) in self.alpha_sc.iter().enumerate() {
                let coef = candidate_coefficients(self.sc[p], sa, ca, input.lever_arm_m);
                let d: [f64; BASIS] = std::array::from_fn(|k| coef[k] - input.base[p][k]);
                let fit = &self.fits[c];
                let mut s = WeightedSums::default();
                for (gi, g) in groups.iter().enumerate() {
                    let mut e = g.eps0;
                    for k in 0..BASIS {
                        for l in 0..LANES {
                            e[l] += d[k] * g.u[k][l];
                        }
                    }
                    let weighed: [(f64, f64); LANES] =
                        std::array::from_fn(|l| fit.weigh(e[l], g.g_pitch[l], g.g_roll[l]));
                    // Padding lanes are not beams.
                    for l in 0..LANES.min(n - gi * LANES) {
                        let (w, rc2) = weighed[l];
                        s += WeightedSums::beam(w, rc2, e[l], g.g_pitch[l], g.g_roll[l]);
                    }
                }
                out[c] += s;
            }
        }
    }
}

impl Engine for CpuEngine {
    fn name(&self) -> String {
        format!("cpu (f64, {} threads)", rayon::current_num_threads())
    }

    fn sweep(
        &self,
        input: &EngineInput,
        alphas: &[f64],
        block_pings: usize,
    ) -> Result<Vec<CandidateSums>, EngineError> {
        let candidates = Candidates::Alphas {
            measured_sc: measured_sin_cos(&input.measured),
            alpha_sc: alphas.iter().map(|a| a.sin_cos()).collect(),
        };
        Ok(per_block(input, candidates.count(), block_pings, |lo, hi, out| {
            chunk_sums_dispatch(input, &candidates, lo, hi, out)
        }))
    }

    fn huber(&self) -> Option<&dyn super::HuberEngine> {
        Some(self)
    }

    fn sweep_deltas(
        &self,
        input: &EngineInput,
        deltas: &[Vec<[f64; BASIS]>],
        block_pings: usize,
    ) -> Result<Vec<CandidateSums>, EngineError> {
        let candidates = Candidates::Deltas(deltas);
        Ok(per_block(input, deltas.len(), block_pings, |lo, hi, out| {
            chunk_sums_dispatch(input, &candidates, lo, hi, out)
        }))
    }
}

impl super::HuberEngine for CpuEngine {
    fn sweep_huber(
        &self,
        input: &EngineInput,
        alphas: &[f64],
        fits: &[HuberFit],
        block_pings: usize,
    ) -> Result<Vec<WeightedSums>, EngineError> {
        super::check_fits(alphas, fits)?;
        let sc = measured_sin_cos(&input.measured);
        let alpha_sc: Vec<(f64, f64)> = alphas.iter().map(|a| a.sin_cos()).collect();
        let chunk = HuberChunk { input, sc: &sc, alpha_sc: &alpha_sc, fits };
        Ok(per_block(input, alphas.len(), block_pings, |lo, hi, out| chunk.sums(lo, hi, out)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::BeamValues;
    use crate::geometry::RollPitch;

    /// A small random input with `beams(p)` beams in ping p.
    fn input(pings: usize, beams: impl Fn(usize) -> usize) -> EngineInput {
        let mut state = 12345u64;
        let mut next = || {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((state >> 11) as f64 / (1u64 << 53) as f64) - 0.5
        };
        let lever = [6.0, -3.0, 4.0];
        let mut inp = EngineInput::new(lever);
        for p in 0..pings {
            for _ in 0..beams(p) {
                inp.push_beam(BeamValues {
                    eps0: next() * 0.01,
                    u: std::array::from_fn(|_| next() * 2.0),
                    g_pitch: next() * 0.2,
                    g_roll: next() * 0.2,
                });
            }
            let m = RollPitch::new(next() * 0.2, next() * 0.2);
            inp.end_ping(m, candidate_coefficients(measured_sin_cos(&[m])[0], 0.0, 1.0, lever));
        }
        inp
    }

    /// The obvious loop the engine is held to.
    fn oracle(input: &EngineInput, alpha: f64) -> CandidateSums {
        let sc = measured_sin_cos(&input.measured);
        let mut s = CandidateSums::default();
        for p in 0..input.ping_count() {
            let coef = candidate_coefficients(sc[p], alpha.sin(), alpha.cos(), input.lever_arm_m);
            for b in 0..input.beams_in_ping(p) {
                let v = input.beam(p, b);
                let mut e = v.eps0;
                for k in 0..BASIS {
                    e += (coef[k] - input.base[p][k]) * v.u[k];
                }
                s += CandidateSums { eps: e, eps2: e * e, eps_gp: e * v.g_pitch, eps_gr: e * v.g_roll };
            }
        }
        s
    }

    #[test]
    fn sweep_matches_the_oracle_per_block() {
        let inp = input(37, |p| 11 + p % 5);
        let alphas = [-0.05, 0.0, 0.013, 0.08];
        let got = CpuEngine.sweep(&inp, &alphas, 10).unwrap();
        assert_eq!(got.len(), alphas.len() * 4);
        let totals = super::super::total_per_candidate(&got, alphas.len());
        for (c, &a) in alphas.iter().enumerate() {
            let want = oracle(&inp, a);
            let t = totals[c];
            for (x, y) in [(t.eps, want.eps), (t.eps2, want.eps2), (t.eps_gp, want.eps_gp), (t.eps_gr, want.eps_gr)] {
                assert!((x - y).abs() <= 1e-12 * (1.0 + y.abs()), "candidate {c}: {x} vs {y}");
            }
        }
        // At the base candidate (α = 0) Δ vanishes and ε = ε0.
        let want: f64 = (0..inp.ping_count())
            .flat_map(|p| (0..inp.beams_in_ping(p)).map(move |b| (p, b)))
            .map(|(p, b)| inp.beam(p, b).eps0)
            .sum();
        assert!((totals[1].eps - want).abs() < 1e-12);
    }

    #[test]
    fn blocks_add_up_to_one_block() {
        let inp = input(50, |_| 7);
        let alphas = [0.01, -0.02];
        let one = CpuEngine.sweep(&inp, &alphas, 1000).unwrap();
        let many = super::super::total_per_candidate(&CpuEngine.sweep(&inp, &alphas, 3).unwrap(), 2);
        for c in 0..2 {
            assert!((one[c].eps_gp - many[c].eps_gp).abs() < 1e-13);
            assert!((one[c].eps2 - many[c].eps2).abs() < 1e-13);
        }
    }

    #[test]
    fn empty_pings_and_no_candidates() {
        let inp = input(5, |p| [0, 3, 0, 12, 0][p]);
        assert_eq!(CpuEngine.sweep(&inp, &[0.01], 2).unwrap().len(), 3);
        assert!(CpuEngine.sweep(&inp, &[], 2).unwrap().is_empty());
    }
}
