//! The robust metric (`--metric robust`): per candidate, a Huber regression of the residual ε
//! on (1, g_p, g_r) by iteratively reweighted least squares, so that spikes and multipath do
//! not drag the slope, and so α̂. Only per-beam evaluation gives it: the weights depend on
//! each beam's residual under each candidate. Each step is one sweep of the engine
//! ([`HuberEngine::sweep_huber`]) from every candidate's current fit; the scale follows Huber's
//! proposal 2, s² = Σ min(r², (k·s)²) / ((n − 3)·β), with β = E[min(Z², k²)] for a standard
//! normal Z so that s is the standard deviation for normal residuals. Huber's loss is convex:
//! the fit does not depend on where the iteration starts.
//!
//! **As weighted moments** ([`weighted_sweep`], the factorised engine's robust path): IRLS whose
//! weights are fixed within a step is a weighted least-squares sweep, and a weighted sum over
//! a ping's beams is a combination of that ping's weighted beam moments, as the unweighted
//! ones are (engine/moments.rs). So: the Huber fit at the current α̂ alone (every beam, one
//! candidate), its weights on every beam, the weighted moments once, every candidate's
//! weighted slope from them, the zero crossing, and again from the new α̂ until it settles.
//! At the fixed point the weights are those of the Huber fit at α̂, whose pitch slope is then
//! zero: the exact per-candidate fit crosses zero at the same α̂. Near it the two slopes
//! differ (the exact one's weights move with the candidate), so the gain, and with it the
//! error bar, can differ by a little (tests/suite/robust.rs holds them together).

use crate::engine::moments::{sweep_moments, PingMoments};
use crate::engine::{
    candidate_coefficients, measured_sin_cos, regressor_sums, CandidateSums, EngineError, EngineInput, HuberEngine,
    HuberFit, RegressorSums, BASIS, LANES,
};
use crate::estimate::regress;

/// Huber's tuning constant: 95% efficiency at the normal.
pub const HUBER_K: f64 = 1.345;
/// E[min(Z², k²)] for a standard normal Z at k = [`HUBER_K`].
pub const HUBER_BETA: f64 = 0.710_165;
/// Steps of reweighting at most, and the change of every slope below which it stops.
pub const MAX_STEPS: usize = 30;
pub const SLOPE_TOLERANCE: f64 = 1e-8;
/// The change of α̂ (°) below which the weighted-moments iteration stops: a thousandth of the
/// smallest standard errors seen on a line.
pub const ALPHA_TOLERANCE_DEG: f64 = 1e-5;

/// A candidate's weighted regressor and candidate sums.
pub type WeighedSums = (RegressorSums, CandidateSums);

/// The fit of every candidate after the reweighting has settled, over all the inputs (the
/// lines of a survey), and the weighted sums it was computed from.
pub fn huber_fits(
    engine: &dyn HuberEngine,
    inputs: &[&EngineInput],
    alphas: &[f64],
) -> Result<(Vec<HuberFit>, Vec<WeighedSums>), EngineError> {
    huber_fits_from(engine, inputs, alphas, None)
}

/// [`huber_fits`] from given fits (one per candidate) instead of least squares: the loss is
/// convex, so the start changes how many steps it takes, not where it ends (to within
/// [`SLOPE_TOLERANCE`]).
pub fn huber_fits_from(
    engine: &dyn HuberEngine,
    inputs: &[&EngineInput],
    alphas: &[f64],
    start: Option<&[HuberFit]>,
) -> Result<(Vec<HuberFit>, Vec<WeighedSums>), EngineError> {
    let k = alphas.len();
    let beams: f64 = inputs.iter().map(|i| i.beam_count() as f64).sum();
    if let Some(fits) = start.filter(|f| f.len() == k) {
        return iterate(engine, inputs, alphas, fits.to_vec(), vec![Default::default(); k], beams);
    }
    // Start from least squares.
    let mut sums = vec![(RegressorSums::default(), CandidateSums::default()); k];
    for input in inputs {
        let reg = regressor_sums(input, usize::MAX);
        let ls = engine.sweep(input, alphas, usize::MAX)?;
        for (c, s) in sums.iter_mut().enumerate() {
            if let (Some(r), Some(l)) = (reg.first(), ls.get(c)) {
                s.0 += *r;
                s.1 += *l;
            }
        }
    }
    let fits: Vec<HuberFit> = sums
        .iter()
        .map(|(r, s)| {
            let f = regress(r, s);
            let scale = f.map_or(0.0, |f| f.residual_rms);
            fit_of(f.as_ref(), scale)
        })
        .collect();
    iterate(engine, inputs, alphas, fits, sums, beams)
}

/// The reweighting steps from `fits` until no slope moves by [`SLOPE_TOLERANCE`].
fn iterate(
    engine: &dyn HuberEngine,
    inputs: &[&EngineInput],
    alphas: &[f64],
    mut fits: Vec<HuberFit>,
    mut sums: Vec<WeighedSums>,
    beams: f64,
) -> Result<(Vec<HuberFit>, Vec<WeighedSums>), EngineError> {
    let k = alphas.len();
    for _ in 0..MAX_STEPS {
        let mut ws = vec![crate::engine::WeightedSums::default(); k];
        for input in inputs {
            for (t, s) in ws.iter_mut().zip(engine.sweep_huber(input, alphas, &fits, usize::MAX)?) {
                *t += s;
            }
        }
        let mut moved = 0.0f64;
        for c in 0..k {
            sums[c] = ws[c].regression_sums();
            let f = regress(&sums[c].0, &sums[c].1);
            let scale = (ws[c].clipped_r2 / ((beams - 3.0).max(1.0) * HUBER_BETA)).sqrt();
            let next = fit_of(f.as_ref(), scale);
            moved = moved.max((next.slope_pitch - fits[c].slope_pitch).abs());
            fits[c] = next;
        }
        if !(moved > SLOPE_TOLERANCE) {
            break;
        }
    }
    Ok((fits, sums))
}

/// An input's beams weighed by a Huber fit at one candidate: per ping the weighted beam
/// moments and the weighted regressor sums (Σw in place of the count).
pub struct Weighted {
    pub moments: Vec<PingMoments>,
    pub regressors: Vec<RegressorSums>,
    /// (sin r′, cos r′, sin p′, cos p′) of each ping, for the sweep.
    measured_sc: Vec<[f64; 4]>,
}

/// The weights of `fit` (at candidate `alpha`, radians) on every beam of `input`, as moments.
pub fn weigh(input: &EngineInput, alpha: f64, fit: &HuberFit) -> Weighted {
    use rayon::prelude::*;
    let sc = measured_sin_cos(&input.measured);
    let (sa, ca) = alpha.sin_cos();
    let (moments, regressors) = (0..input.ping_count())
        .into_par_iter()
        .map(|p| {
            let c = candidate_coefficients(sc[p], sa, ca, input.lever_arm_m);
            let d: [f64; BASIS] = std::array::from_fn(|k| c[k] - input.base[p][k]);
            weigh_ping_dispatch(input, p, &d, fit)
        })
        .unzip();
    Weighted { moments, regressors, measured_sc: sc }
}

/// [`weigh_ping`] in 4-wide vectors where the processor has AVX2 (no fused multiply-adds:
/// the same bits).
fn weigh_ping_dispatch(
    input: &EngineInput,
    p: usize,
    d: &[f64; BASIS],
    fit: &HuberFit,
) -> (PingMoments, RegressorSums) {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has the features the function was compiled for.
        return unsafe { weigh_ping_avx2(input, p, d, fit) };
    }
    weigh_ping(input, p, d, fit)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn weigh_ping_avx2(
    input: &EngineInput,
    p: usize,
    d: &[f64; BASIS],
    fit: &HuberFit,
) -> (PingMoments, RegressorSums) {
    weigh_ping(input, p, d, fit)
}

/// Ping `p`'s beams weighed by `fit` under coefficient differences `d`: its weighted beam
/// moments and weighted regressor sums.
#[inline(always)]
fn weigh_ping(input: &EngineInput, p: usize, d: &[f64; BASIS], fit: &HuberFit) -> (PingMoments, RegressorSums) {
    let beams = input.ping_offsets[p + 1] - input.ping_offsets[p];
    let mut m = PingMoments::default();
    let mut r = RegressorSums::default();
    for (gi, g) in input.groups[input.group_offsets[p]..input.group_offsets[p + 1]].iter().enumerate() {
        // Padding lanes are not beams.
        for l in 0..LANES.min(beams - gi * LANES) {
            let u: [f64; BASIS] = std::array::from_fn(|k| g.u[k][l]);
            let (e0, gp, gr) = (g.eps0[l], g.g_pitch[l], g.g_roll[l]);
            let eps = e0 + (0..BASIS).map(|k| d[k] * u[k]).sum::<f64>();
            let (w, _) = fit.weigh(eps, gp, gr);
            m.add_weighted_beam(w, e0, &u, gp, gr);
            r.n += w;
            r.add_weighted_regressors(w, gp, gr);
        }
    }
    (m, r)
}

/// Every candidate's weighted regression sums per block of `block_pings` pings, from the
/// weighted moments: `out[candidate * blocks + block]`, as the engines order them.
pub fn weighted_sweep(
    input: &EngineInput,
    w: &Weighted,
    alphas: &[f64],
    block_pings: usize,
) -> Vec<(RegressorSums, CandidateSums)> {
    let sums = sweep_moments(&w.moments, &w.measured_sc, &input.base, input.lever_arm_m, alphas, block_pings);
    let bp = block_pings.max(1);
    let blocks: Vec<RegressorSums> = w
        .regressors
        .chunks(bp)
        .map(|c| {
            let mut s = RegressorSums::default();
            for r in c {
                s += *r;
            }
            s
        })
        .collect();
    sums.iter().enumerate().map(|(i, s)| (blocks[i % blocks.len().max(1)], *s)).collect()
}

/// The Huber fit at one candidate over all the inputs, by IRLS on every beam, from `start`
/// (the fit at a nearby candidate) where there is one.
pub fn huber_fit_at(
    engine: &dyn HuberEngine,
    inputs: &[&EngineInput],
    alpha: f64,
    start: Option<HuberFit>,
) -> Result<HuberFit, EngineError> {
    let start = start.map(|f| [f]);
    Ok(huber_fits_from(engine, inputs, &[alpha], start.as_ref().map(|f| &f[..]))?.0[0])
}

fn fit_of(f: Option<&crate::estimate::Regression>, scale: f64) -> HuberFit {
    // A zero scale would weigh every beam off a perfect fit to nothing.
    let clip = HUBER_K * scale.max(1e-12);
    match f {
        Some(f) => HuberFit { intercept: f.intercept, slope_pitch: f.slope_pitch, slope_roll: f.slope_roll, clip },
        None => HuberFit { clip, ..Default::default() },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::cpu::CpuEngine;
    use crate::engine::{BeamValues, Engine, BASIS};
    use crate::geometry::RollPitch;

    /// Beams whose residual is exactly 0.01·g_p plus small noise, and a few large spikes.
    fn spiky_input(spikes: bool) -> EngineInput {
        let mut input = EngineInput::new([0.0; 3]);
        for p in 0..50 {
            for b in 0..40 {
                let gp = ((p * 7 + b * 13) % 41) as f64 / 41.0 - 0.5;
                let gr = ((p * 11 + b * 3) % 37) as f64 / 37.0 - 0.5;
                let noise = (((p * 31 + b * 17) % 23) as f64 / 23.0 - 0.5) * 1e-4;
                let spike = if spikes && (p * 40 + b) % 97 == 0 { 0.05 * gp.signum() } else { 0.0 };
                input.push_beam(BeamValues {
                    eps0: 0.01 * gp + noise + spike,
                    u: [0.0; BASIS],
                    g_pitch: gp,
                    g_roll: gr,
                });
            }
            input.end_ping(RollPitch::new(0.0, 0.0), [0.0; BASIS]);
        }
        input
    }

    #[test]
    fn a_warm_start_ends_where_least_squares_does() {
        // Huber's loss is convex: from a poor start (a slope 10× off, a wide clip) the fit
        // ends where the one from least squares does.
        let spiky = spiky_input(true);
        let cold = huber_fit_at(&CpuEngine, &[&spiky], 0.0, None).unwrap();
        let poor = HuberFit { slope_pitch: 0.1, clip: 1.0, ..cold };
        let warm = huber_fit_at(&CpuEngine, &[&spiky], 0.0, Some(poor)).unwrap();
        assert!(
            (warm.slope_pitch - cold.slope_pitch).abs() < 1e-7,
            "{} against {}",
            warm.slope_pitch,
            cold.slope_pitch
        );
        assert!((warm.clip / cold.clip - 1.0).abs() < 1e-4, "{} against {}", warm.clip, cold.clip);
    }

    #[test]
    fn huber_resists_spikes_that_drag_least_squares() {
        let clean = spiky_input(false);
        let spiky = spiky_input(true);
        let (fits, _) = huber_fits(&CpuEngine, &[&spiky], &[0.0]).unwrap();
        let ls =
            regress(&regressor_sums(&spiky, usize::MAX)[0], &CpuEngine.sweep(&spiky, &[0.0], usize::MAX).unwrap()[0])
                .unwrap();
        let (clean_fit, _) = huber_fits(&CpuEngine, &[&clean], &[0.0]).unwrap();
        assert!((ls.slope_pitch - 0.01).abs() > 5e-4, "the spikes drag least squares: {}", ls.slope_pitch);
        assert!((fits[0].slope_pitch - 0.01).abs() < 1e-4, "Huber: {}", fits[0].slope_pitch);
        assert!((clean_fit[0].slope_pitch - 0.01).abs() < 1e-5, "{}", clean_fit[0].slope_pitch);
    }
}
