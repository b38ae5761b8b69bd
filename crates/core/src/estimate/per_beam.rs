//! The path of the robust metric: every beam evaluated under every candidate by the engine,
//! the lines detrended together, the residuals weighed by Huber regression (estimate/robust.rs): by
//! each candidate's own fit on the per-beam engines, or, on the factorised engine, by the fit
//! at α̂ as weighted moments, iterated until α̂ settles.

use super::coherence::{odd_signatures, CoherenceSums};
use super::combine::crossing_or_reason;
use super::config::{check_range, EstimateConfig, EstimateError, Metric, Progress};
use super::detrending::{level_needed, Detrending};
use super::identify::LineMotion;
use super::line_geometry::LineGeometry;
use super::probe::{probe_candidates_deg, ProbeBlocks};
use super::regression::regress;
use super::residuals::{side_series, PreparedLine};
use super::result::{Estimate, EstimateParts, LineMeta};
use crate::engine::{
    self, cpu::CpuEngine, CandidateSums, Engine, EngineError, EngineInput, HuberEngine, RegressorSums,
};
use crate::estimate::robust;
use crate::spectrum;
use crate::survey::Line;

/// The estimate with every beam evaluated under every candidate by the engine, the lines
/// detrended together: the path of the robust metric, whose weights depend on each beam and
/// so have no moments.
pub(super) fn estimate_per_beam(
    lines: &[Line],
    cfg: &EstimateConfig,
    engine: &dyn Engine,
    progress: Progress,
) -> Result<Estimate, EstimateError> {
    let start = std::time::Instant::now();
    check_range(cfg)?;
    let geoms: Vec<LineGeometry> =
        lines.iter().map(|l| LineGeometry::new(l, cfg.lever_arm_m)).collect::<Result<_, _>>()?;
    if geoms.is_empty() {
        return Err(EstimateError::NoLines);
    }
    let d = Detrending::choose(&geoms, cfg);
    let main = &geoms[d.main];
    let (level, trend_max_hz, f_a) = (d.config.level, d.trend_max_hz, d.lowest_attitude_hz);
    let detrend_cfg = d.config;

    let alphas_deg = cfg.candidates_deg();
    let alphas: Vec<f64> = alphas_deg.iter().map(|a| a.to_radians()).collect();
    let mut base_deg: f64 = 0.0;
    let mut history = Vec::new();
    let mut no_crossing = None;
    let mut prepared: Vec<PreparedLine>;
    // The factorised engine takes the robust metric as weighted moments; the per-beam
    // engines fit every candidate (the reference).
    let fast_robust = cfg.metric == Metric::Robust && engine.factorised().is_some();
    let mut weighing = match cfg.metric {
        Metric::Ls => Weighing::None,
        Metric::Robust => Weighing::PerCandidate,
    };
    loop {
        progress("detrending", history.len(), cfg.max_iterations);
        prepared = geoms.iter().map(|g| g.prepare(base_deg.to_radians(), &detrend_cfg)).collect();
        let beams: usize = prepared.iter().map(|p| p.input.beam_count()).sum();
        if beams < 10 {
            return Err(EstimateError::TooFewTrendBeams { line: String::new(), beams, needed: 10 });
        }
        progress("sweeping candidates", history.len(), cfg.max_iterations);
        let whole = vec![usize::MAX; prepared.len()];
        let slopes = |w: &Weighing| -> Result<Vec<f64>, EstimateError> {
            let mut totals = vec![(RegressorSums::default(), CandidateSums::default()); alphas.len()];
            for line in blocked_sums(engine, &prepared, &alphas, w, &whole)? {
                for (t, s) in totals.iter_mut().zip(&line) {
                    t.0 += s.0;
                    t.1 += s.1;
                }
            }
            Ok(totals.iter().map(|(r, s)| regress(r, s).map_or(f64::NAN, |r| r.slope_pitch)).collect())
        };
        let first = if fast_robust { Weighing::None } else { weighing.clone() };
        let (mut alpha_hat, mut reason) = crossing_or_reason(&alphas_deg, &slopes(&first)?, cfg)?;
        if fast_robust && reason.is_none() {
            // IRLS as weighted moments (estimate/robust.rs): the Huber fit's weights at α̂, every
            // candidate's weighted slope, the crossing, until α̂ settles.
            let inputs: Vec<&EngineInput> = prepared.iter().map(|p| &p.input).collect();
            for _ in 0..robust::MAX_STEPS {
                let at = alpha_hat.to_radians();
                // From the last fit (the previous α̂'s, or the previous trend's).
                let last = match &weighing {
                    Weighing::At(_, f) => Some(*f),
                    _ => None,
                };
                let w = Weighing::At(at, robust::huber_fit_at(per_beam_engine(engine), &inputs, at, last)?);
                let (next, r) = crossing_or_reason(&alphas_deg, &slopes(&w)?, cfg)?;
                weighing = w;
                if r.is_some() {
                    reason = r;
                    break;
                }
                let moved = (next - alpha_hat).abs();
                alpha_hat = next;
                if moved < robust::ALPHA_TOLERANCE_DEG {
                    break;
                }
            }
        }
        if reason.is_some() {
            no_crossing = reason;
            base_deg = 0.0;
            break;
        }
        history.push(alpha_hat);
        let moved = (alpha_hat - base_deg).abs();
        base_deg = alpha_hat;
        if moved < cfg.tolerance_deg || history.len() >= cfg.max_iterations {
            break;
        }
    }
    let alpha_hat = base_deg;
    // The final prepared input was built at the previous base (within the tolerance of α̂).

    // Bootstrap and before/after statistics from per-block sums at four candidates.
    let probe_deg = probe_candidates_deg(alpha_hat);
    let probe: Vec<f64> = probe_deg.iter().map(|a| a.to_radians()).collect();
    // Per block: the regression sums at each probe (under the robust metric, with the
    // weights of the fit to all the data).
    let mut block_sums: Vec<[(RegressorSums, CandidateSums); 4]> = Vec::new();
    let mut line_blocks: Vec<std::ops::Range<usize>> = Vec::new();
    let block_pings: Vec<usize> =
        prepared.iter().map(|p| d.block_pings(p.ping_rate_hz, p.input.ping_count())).collect();
    for line in blocked_sums(engine, &prepared, &probe, &weighing, &block_pings)? {
        let nb = line.len() / probe.len();
        let first = block_sums.len();
        for b in 0..nb {
            block_sums.push(std::array::from_fn(|c| line[c * nb + b]));
        }
        line_blocks.push(first..block_sums.len());
    }
    let lines_meta: Vec<LineMeta> = prepared
        .iter()
        .zip(&geoms)
        .zip(&block_pings)
        .map(|((p, g), &block_pings)| LineMeta {
            name: g.line.name.clone(),
            pings: g.ping_count(),
            beams_used: p.input.beam_count(),
            block_pings,
            iterations: history.len(),
            lever_arm_m: g.lever_arm_m,
            motion: LineMotion::of(
                &g.measured.iter().map(|m| [m.roll, m.pitch]).collect::<Vec<_>>(),
                g.ping_rate_hz,
                level,
                level_needed(cfg, g.ping_rate_hz, f_a),
            ),
            screened: g.screened.clone(),
        })
        .collect();
    // The odd residual at α̂ against α's motion, sin p′ (coherence.rs).
    let coherence: Vec<CoherenceSums> = prepared
        .iter()
        .zip(&geoms)
        .zip(&block_pings)
        .map(|((p, g), &block_pings)| {
            let (roll, pitch): (Vec<f64>, Vec<f64>) = g.measured.iter().map(|m| (m.roll, m.pitch)).unzip();
            let w = side_series(p, alpha_hat.to_radians());
            odd_signatures(&w, &roll, &pitch, g.ping_rate_hz, trend_max_hz, block_pings)[0]
        })
        .collect();
    let series = side_series(&prepared[d.main], 0.0);
    let residual_spec = spectrum::periodogram(&series, main.ping_rate_hz);
    EstimateParts {
        alpha_hat,
        no_crossing,
        probes: ProbeBlocks { probe_deg, sums: block_sums, line_blocks },
        lines: lines_meta,
        coherence,
        spectra: [&residual_spec, &d.roll_spectrum, &d.pitch_spectrum],
        wavelet_levels: level,
        trend_max_hz,
        lowest_attitude_hz: f_a,
        alpha_history_deg: history,
        candidates: alphas.len(),
        backend: engine.name(),
        warnings: Vec::new(),
        start,
    }
    .finish(cfg)
}

/// How beams are weighed: not (least squares), by each candidate's own Huber fit (the
/// robust metric on the per-beam engines), or by the Huber fit at one candidate (radians),
/// fixed for every candidate (the robust metric as weighted moments).
#[derive(Debug, Clone)]
enum Weighing {
    None,
    PerCandidate,
    At(f64, engine::HuberFit),
}

/// The engine that weighs every beam: `engine` where it can, else the CPU oracle (the
/// factorised engine's robust path needs the exact Huber fit at one candidate).
fn per_beam_engine(engine: &dyn Engine) -> &dyn HuberEngine {
    engine.huber().unwrap_or(&CpuEngine)
}

/// Per line, per block of `block_pings[line]` pings, each candidate's regression sums under
/// the metric: `out[line][candidate * blocks + block]`. Under the robust metric the weights
/// are those of each candidate's fit to all the lines.
fn blocked_sums(
    engine: &dyn Engine,
    prepared: &[PreparedLine],
    alphas: &[f64],
    weighing: &Weighing,
    block_pings: &[usize],
) -> Result<Vec<Vec<(RegressorSums, CandidateSums)>>, EngineError> {
    let fits = match weighing {
        Weighing::None => None,
        Weighing::PerCandidate => {
            let inputs: Vec<&EngineInput> = prepared.iter().map(|p| &p.input).collect();
            Some(robust::huber_fits(per_beam_engine(engine), &inputs, alphas)?.0)
        }
        Weighing::At(alpha, fit) => {
            return Ok(prepared
                .iter()
                .zip(block_pings)
                .map(|(p, &bp)| robust::weighted_sweep(&p.input, &robust::weigh(&p.input, *alpha, fit), alphas, bp))
                .collect())
        }
    };
    prepared
        .iter()
        .zip(block_pings)
        .map(|(p, &bp)| match &fits {
            None => {
                let reg = engine::regressor_sums(&p.input, bp);
                let sums = engine.sweep(&p.input, alphas, bp)?;
                Ok(sums.iter().enumerate().map(|(i, s)| (reg[i % reg.len()], *s)).collect())
            }
            Some(f) => Ok(per_beam_engine(engine)
                .sweep_huber(&p.input, alphas, f, bp)?
                .iter()
                .map(|w| w.regression_sums())
                .collect()),
        })
        .collect()
}
