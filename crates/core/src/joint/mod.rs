//! Beyond the paper: misalignment, roll scale, latency and lever arm corrections estimated
//! jointly from the lines themselves, with block-bootstrap uncertainties and correlations
//! (Hughes Clarke 2003 lists the family; the paper removes the roll scale and α one after
//! the other). `model` maps parameters to per-ping coefficients, `line` detrends a line into
//! per-ping moments under a base, `fit` solves for the parameters from them, `settle` says
//! when the re-detrendings have settled, `fallback` what a fit with fewer parameters free
//! reports.

mod fallback;
pub mod fit;
mod line;
mod settle;
/// The mounting error model, at its old path.
pub use crate::mounting as model;

use crate::engine::{Engine, BASIS};
use crate::estimate::coherence::{self, CoherenceSums};
use crate::estimate::identify::{self, Identifiability, LineMotion};
use crate::estimate::{Detrending, EstimateConfig, EstimateError, LineGeometry, Progress, StandardError};
use crate::mounting::{Params, NAMES, PARAMS};
use crate::spectrum::{self, Diagnosis, SpectralEvidence};
use crate::survey::Line;
use fallback::{alpha_as_estimate_gives, one_after_another};
use fit::{JointLine, JointRegression, REGRESSORS, REGRESSOR_NAMES};
use rayon::prelude::*;
use serde::Serialize;
use settle::{settled, settles_within_tolerance};

/// One estimated parameter.
#[derive(Debug, Clone, Serialize)]
pub struct Parameter {
    pub name: &'static str,
    pub value: f64,
    pub stderr: f64,
    /// Degrees of freedom of `stderr`: the segments' less one where the jackknife is the
    /// kept, the blocks' less one where the two are pooled (estimate/interval.rs).
    pub stderr_dof: f64,
    /// The linearised block bootstrap's standard error and the segments' jackknife's (None
    /// under three segments), which `stderr` makes one (estimate/interval.rs).
    pub stderr_bootstrap: f64,
    pub stderr_segments: Option<f64>,
    /// The third, for a coincidence of terrain and motion (estimate/coherence.rs; α, s, τ).
    pub stderr_coherence: Option<f64>,
    /// value ± t₀.₉₇₅(ν)·stderr.
    pub interval_95: [f64; 2],
    /// value / stderr
    pub z: f64,
    /// The factor `stderr` carries for what a coincidence of terrain and motion does to the
    /// slope, which the blocks and segments do not see (estimate/coherence.rs; α, s and τ; 1
    /// for the lever arms).
    pub coherence_factor: f64,
    /// RMS of the depth error the parameter causes, % of depth: |θ|·|∂slope/∂θ|·RMS(signature).
    pub effect_pct_depth: f64,
    /// The fit converged, the parameter is identifiable and within its bound, significant
    /// (|z| above the threshold) and large enough to matter (effect at least
    /// [`MIN_EFFECT_PCT_DEPTH`]).
    pub present: bool,
    pub within_bounds: bool,
    /// Whether the lines determine it, and why not.
    pub identifiable: bool,
    pub why: Vec<String>,
}

/// A signature slope with its t value (ordinary least squares, which ignores correlation).
#[derive(Debug, Clone, Serialize)]
pub struct Slope {
    pub regressor: &'static str,
    pub before: f64,
    pub before_t: f64,
    pub after: f64,
    pub after_t: f64,
}

/// The refinement grid over (α, s, τ) around the solution, the lever arm held at its estimate.
#[derive(Debug, Clone, Serialize)]
pub struct GridCheck {
    pub points_per_axis: usize,
    /// Half-widths of the grid: α (°), s, τ (s).
    pub half_width: [f64; 3],
    /// The grid point with the smallest Σ t² of the three slopes.
    pub minimum: [f64; 3],
    /// How far the grid minimum is from the solution, in grid steps (≤ 1 where they agree).
    pub distance_steps: f64,
    /// The same grid evaluated by the engine (every beam under every candidate on the CPU or
    /// the GPU, the trend at the solution): the point of least residual variance.
    pub engine_minimum: [f64; 3],
    /// Its distance from the solution in standard errors (in grid steps along an axis whose
    /// step is larger than its standard error).
    pub engine_distance_stderr: f64,
    /// The engine that evaluated it (`JointConfig::engine_grid`; none: not evaluated, and the
    /// two fields above are null).
    pub engine: Option<String>,
}

#[derive(Debug, Clone, Serialize)]
pub struct LineJoint {
    pub file: String,
    pub pings: usize,
    pub beams_used: usize,
    pub parameters: [f64; PARAMS],
    pub alpha_deg: f64,
    pub alpha_stderr_deg: f64,
    /// This line's own solve converged (else its α does not enter the grouping).
    pub converged: bool,
}

#[derive(Debug, Clone, Serialize)]
pub struct JointEstimate {
    pub parameters: Vec<Parameter>,
    pub alpha_deg: f64,
    pub alpha_stderr_deg: f64,
    pub roll_scale: f64,
    pub roll_scale_stderr: f64,
    pub latency_s: f64,
    pub latency_stderr_s: f64,
    pub lever_delta_m: [f64; 3],
    pub lever_delta_stderr_m: [f64; 3],
    /// The lever arm to re-georeference with: the applied one plus the correction.
    pub lever_arm_m: [f64; 3],
    /// The fit whose values these are converged inside the bounds (`correct --from` refuses
    /// an estimate where it did not).
    pub converged: bool,
    /// Every value lies within its bound.
    pub within_bounds: bool,
    /// Where the joint fit did not converge, or some parameters could not be told, and the
    /// fit was made with fewer parameters free (α alone, at the last): what and why.
    pub fallback: Option<String>,
    /// The parameters the reported fit had free.
    #[serde(skip)]
    pub free: fit::Free,
    /// Where the fit reported did not converge: why.
    pub not_converged_because: Option<String>,
    pub bounds: fit::Bounds,
    /// Whether the lines determine α, and why not.
    pub identifiable: bool,
    pub why: Vec<String>,
    /// Correlation matrix of the parameters (order of `parameters`).
    pub correlation: [[f64; PARAMS]; PARAMS],
    /// Names of the parameters found significant.
    pub present: Vec<&'static str>,
    pub misalignment_significant: bool,
    pub diagnosis: Diagnosis,
    pub spectral_evidence: SpectralEvidence,
    pub slopes: Vec<Slope>,
    /// The one-pass linear least-squares estimate at the first base (before refinement).
    pub first_estimate: [f64; PARAMS],
    pub grid: Option<GridCheck>,
    pub iterations: usize,
    pub history: Vec<[f64; PARAMS]>,
    pub residual_rms_before_pct: f64,
    pub residual_rms_after_pct: f64,
    pub wavelet_levels: usize,
    pub beams_used: usize,
    /// Beams set aside as impossible before detrending (screen.rs).
    pub beams_set_aside: usize,
    pub pings: usize,
    pub bootstrap_replicates: usize,
    pub lines: Vec<LineJoint>,
    /// Lines grouped by their own α (was the MRU re-mounted?).
    pub groups: crate::groups::Grouping,
    pub warnings: Vec<String>,
    pub backend: String,
    pub elapsed_s: f64,
}

#[derive(Debug, Clone)]
pub struct JointConfig {
    pub estimate: EstimateConfig,
    pub max_iterations: usize,
    /// Points per axis of the refinement grid (0: none), evaluated from the moments.
    pub grid_points: usize,
    /// Also evaluate that grid on the engine, every beam under every point: the check that
    /// the moments hold (tests/suite/joint.rs, gpu_parity.rs); it took 0.29 s on two cores
    /// for the default line, more than the rest of the joint estimate.
    pub engine_grid: bool,
    /// The parameters to estimate; the others stay 0.
    pub free: fit::Free,
    /// The physical bounds the fit stays within.
    pub bounds: fit::Bounds,
    /// Detrend the six signatures again under every solution, as the depths are, rather
    /// than once under the first base: the check that holding them changes nothing that
    /// matters (tests/suite/joint.rs).
    pub signatures_each_time: bool,
}

impl Default for JointConfig {
    fn default() -> Self {
        Self {
            estimate: EstimateConfig::default(),
            max_iterations: 8,
            // ±4σ in steps of one σ: enough to see a solution off the minimum.
            grid_points: 9,
            engine_grid: false,
            free: fit::ALL_FREE,
            bounds: fit::Bounds::default(),
            signatures_each_time: false,
        }
    }
}

/// The smallest depth effect reported as present, % of depth (spectrum.rs says why): smaller
/// effects can be statistically significant on a long line (the lever arm signatures pick up
/// millimetres of terrain) and matter to nobody.
pub const MIN_EFFECT_PCT_DEPTH: f64 = spectrum::MIN_EFFECT_PCT_DEPTH;

fn t_values(r: &JointRegression) -> [f64; REGRESSORS] {
    std::array::from_fn(|k| r.slopes[k] / r.ols_stderr[k])
}

/// One fit of the joint model with some parameters free: the lines prepared under the
/// solution, and how it ended.
struct Fit {
    prepared: Vec<JointLine>,
    theta: Params,
    converged: bool,
    /// Why it did not converge.
    why_not: Option<String>,
    /// The free parameters at their bounds.
    at_bound: Vec<usize>,
    history: Vec<[f64; PARAMS]>,
    first_estimate: [f64; PARAMS],
    first_side: Vec<f64>,
}

/// Re-detrends under each new solution until it settles, the solve bounded and damped.
fn fit_lines(
    geoms: &[LineGeometry],
    d: &Detrending,
    cfg: &JointConfig,
    free: &fit::Free,
    progress: Progress,
) -> Result<Fit, EstimateError> {
    let singular = || EstimateError::Singular;
    let mut base = Params::default();
    let mut history = Vec::new();
    let mut first = None;
    let mut prepared: Vec<JointLine>;
    let mut settled_once = false;
    // The signatures are the measured attitude's, at the beams' angles: detrended once, with
    // the depths under the first base, and held while the depths are detrended again under
    // each solution (their change with the base is second order: see ARCHITECTURE.md).
    let mut held: Option<Vec<Vec<Vec<f64>>>> = None;
    loop {
        progress("joint fit", history.len(), cfg.max_iterations);
        prepared = if cfg.signatures_each_time {
            geoms.iter().map(|g| JointLine::prepare(g, &base, &d.config)).collect()
        } else if let Some(h) = &held {
            geoms.iter().zip(h).map(|(g, h)| JointLine::prepare_with(g, &base, &d.config, Some(&h[..]))).collect()
        } else {
            let (p, h) = geoms.iter().map(|g| JointLine::prepare_holding(g, &base, &d.config)).unzip();
            held = Some(h);
            p
        };
        if prepared.iter().map(|l| l.beams_used()).sum::<usize>() < 50 {
            return Err(EstimateError::TooFewTrendBeams {
                line: String::new(),
                beams: prepared.iter().map(|l| l.beams_used()).sum(),
                needed: 50,
            });
        }
        if first.is_none() {
            let at = fit::total_sums(&prepared, &base);
            let sh: [fit::JointSums; PARAMS] = std::array::from_fn(|l| {
                let mut a = base.to_array();
                a[l] += fit::STEPS[l];
                fit::total_sums(&prepared, &Params::from_array(a))
            });
            let step = fit::newton_step(&at, &sh, free).unwrap_or([f64::NAN; PARAMS]);
            first = Some((step, prepared[d.main].side_series()));
        }
        let theta = fit::solve(&prepared, base, free, &cfg.bounds).ok_or_else(singular)?.theta;
        history.push(theta.to_array());
        let step = |n: usize| -> [f64; PARAMS] { std::array::from_fn(|k| history[n][k] - history[n - 1][k]) };
        let h = history.len();
        let done = settled(&theta, &base) || (h >= 3 && settles_within_tolerance(&step(h - 2), &step(h - 1)));
        base = theta;
        if done {
            settled_once = true;
            break;
        }
        if history.len() >= cfg.max_iterations {
            break;
        }
    }
    let solution = fit::solve(&prepared, base, free, &cfg.bounds).ok_or_else(singular)?;
    let t = solution.theta.to_array();
    let b = cfg.bounds.to_array();
    let at_bound: Vec<usize> = (0..PARAMS).filter(|&k| free[k] && t[k].abs() >= b[k]).collect();
    let why_not = if let Some(&k) = at_bound.first() {
        Some(format!("{} reached its bound ({} against ±{})", NAMES[k], t[k], b[k]))
    } else if !solution.converged {
        Some(format!("the slopes did not vanish (Σ t² = {:.3})", solution.merit))
    } else if !settled_once {
        Some(format!("the trend did not settle in {} re-detrendings", cfg.max_iterations))
    } else {
        None
    };
    let (first_estimate, first_side) = first.unwrap_or_default();
    Ok(Fit {
        prepared,
        theta: solution.theta,
        converged: why_not.is_none(),
        why_not,
        at_bound,
        history,
        first_estimate,
        first_side,
    })
}

/// Whether each parameter is determined by the lines, and why not: the motion and length of
/// the lines for α (estimate/identify.rs), a roll that varies for the roll scale and latency,
/// a standard error well inside the parameter's bound, and no near-total correlation with
/// another free parameter.
fn parameter_identifiability(
    k: usize,
    free: &fit::Free,
    motions: &[LineMotion],
    stderr: &[f64; PARAMS],
    correlation: &[[f64; PARAMS]; PARAMS],
    bounds: &fit::Bounds,
) -> Identifiability {
    if !free[k] {
        return Identifiability::from_reasons(vec!["not estimated: held at 0".into()]);
    }
    let mut why = Vec::new();
    if k == 0 && !motions.is_empty() && motions.iter().all(|m| !m.reasons().is_empty()) {
        let main = (0..motions.len()).max_by_key(|&i| motions[i].pings).unwrap_or(0);
        why.extend(motions[main].reasons());
    }
    if (k == 1 || k == 2) && motions.iter().all(|m| !(m.roll_rms_deg >= identify::MIN_PITCH_RMS_DEG)) {
        why.push("the MRU's roll barely varies: a roll scale or latency puts no depth error that follows it".into());
    }
    // The latency reads the attitude between pings (six-point Lagrange): the pings must
    // resolve the roll. The roll scale is told from the latency only where they do.
    if k == 1 || k == 2 {
        // An aliased roll shows a long period in the spectrum: pings more than a second apart
        // cannot rule out a roll of a few seconds.
        let resolved = |m: &LineMotion| {
            m.ping_interval_s <= MAX_PING_INTERVAL_FOR_LATENCY_S
                && m.roll_period_s.is_some_and(|t| t >= MIN_PINGS_PER_ROLL * m.ping_interval_s)
        };
        if let Some(m) = motions.iter().find(|m| !resolved(m)) {
            why.push(format!(
                "the pings, {:.2} s apart, do not resolve the {} roll ({} pings a period at least): the latency is read between pings",
                m.ping_interval_s,
                m.roll_period_s.map_or("unseen".to_string(), |t| format!("{t:.1} s")),
                MIN_PINGS_PER_ROLL
            ));
        }
    }
    let b = bounds.to_array()[k];
    if !(2.0 * stderr[k] <= b) {
        why.push(format!("determined only to ±{:.3} (1σ), against a bound of ±{b}", stderr[k]));
    }
    if k == 0 && stderr[0] > identify::MAX_ALPHA_STDERR_DEG {
        why.push(format!("α is determined only to ±{:.2}° (1σ)", stderr[0]));
    }
    if let Some((l, r)) = (0..PARAMS)
        .filter(|&l| l != k && free[l])
        .map(|l| (l, correlation[k][l]))
        .filter(|(_, r)| r.is_finite())
        .max_by(|a, b| a.1.abs().total_cmp(&b.1.abs()))
    {
        if r.abs() > MAX_CORRELATION {
            why.push(format!("inseparable from {} on these lines (correlation {r:.3})", NAMES[l]));
        }
    }
    Identifiability::from_reasons(why)
}

/// The latency and roll scale need at least this many pings a roll period.
pub const MIN_PINGS_PER_ROLL: f64 = 8.0;
/// … and pings at most this far apart, seconds: a ship's roll can be as short as 4–8 s, and
/// aliased it looks long (a 7 s roll sampled every 6 s peaks at 42 s).
pub const MAX_PING_INTERVAL_FOR_LATENCY_S: f64 = 1.0;

/// Above this correlation with another free parameter, a parameter cannot be told apart.
pub const MAX_CORRELATION: f64 = 0.98;

/// Estimates every parameter of the joint model from one or more lines; `engine` evaluates
/// the refinement grid. The solve is bounded (`JointConfig::bounds`) and damped; where it
/// does not converge, α alone is fitted instead and the estimate says so (`fallback`). A
/// parameter the lines cannot tell (a latency on pings that do not resolve the roll, say)
/// would bend the others through its correlations: the fit is made again without it, held at
/// 0, and the estimate says so.
pub fn estimate_joint(
    lines: &[Line],
    cfg: &JointConfig,
    engine: &dyn Engine,
    progress: Progress,
) -> Result<JointEstimate, EstimateError> {
    let e = estimate_joint_free(lines, cfg, engine, progress)?;
    let fell_back_to_alpha = |j: &JointEstimate| j.free == fit::ALPHA_ONLY && cfg.free != fit::ALPHA_ONLY;
    let cannot: Vec<usize> = if fell_back_to_alpha(&e) {
        Vec::new()
    } else {
        (1..PARAMS).filter(|&k| e.free[k] && !e.parameters[k].identifiable).collect()
    };
    let mut j = if cannot.is_empty() {
        e
    } else {
        let said: Vec<String> =
            cannot.iter().map(|&k| format!("{} ({})", NAMES[k], e.parameters[k].why.join("; "))).collect();
        let free: fit::Free = std::array::from_fn(|k| e.free[k] && !cannot.contains(&k));
        let mut again = estimate_joint_free(lines, &JointConfig { free, ..cfg.clone() }, engine, progress)?;
        let note = format!("these lines cannot tell {}: fitted without them, held at 0", said.join(", "));
        again.fallback = one_after_another(e.fallback.iter().cloned().chain([note]).chain(again.fallback.take()));
        for k in (1..PARAMS).filter(|&k| cfg.free[k] && !free[k]) {
            again.parameters[k].identifiable = false;
            again.parameters[k].why = e.parameters[k].why.clone();
        }
        again
    };
    if fell_back_to_alpha(&j) {
        alpha_as_estimate_gives(&mut j, lines, cfg, engine, progress)?;
    }
    Ok(j)
}

/// [`estimate_joint`] with the parameters `cfg.free` free, as it is.
fn estimate_joint_free(
    lines: &[Line],
    cfg: &JointConfig,
    engine: &dyn Engine,
    progress: Progress,
) -> Result<JointEstimate, EstimateError> {
    let start = std::time::Instant::now();
    let ecfg = &cfg.estimate;
    let geoms: Vec<LineGeometry> =
        lines.iter().map(|l| LineGeometry::new(l, ecfg.lever_arm_m)).collect::<Result<_, _>>()?;
    if geoms.is_empty() {
        return Err(EstimateError::NoLines);
    }
    let d = Detrending::choose(&geoms, ecfg);
    let singular = || EstimateError::Singular;
    let motions: Vec<LineMotion> = geoms
        .iter()
        .map(|g| {
            let rp: Vec<[f64; 2]> = g.measured.iter().map(|m| [m.roll, m.pitch]).collect();
            let needed = crate::estimate::level_needed(ecfg, g.ping_rate_hz, d.lowest_attitude_hz);
            LineMotion::of(&rp, g.ping_rate_hz, d.config.level, needed)
        })
        .collect();

    // A regression that is singular from the start (a signature that does not vary: no
    // pitch, no roll) is an answer: the lines cannot tell.
    let full = match fit_lines(&geoms, &d, cfg, &cfg.free, progress) {
        Err(EstimateError::Singular) => {
            let mut why =
                vec!["the joint regression is singular: one of its six signatures does not vary on these lines"
                    .to_string()];
            let main = (0..motions.len()).max_by_key(|&i| motions[i].pings).unwrap_or(0);
            why.extend(motions[main].reasons());
            return Err(EstimateError::CannotTell { why });
        }
        other => other?,
    };
    // A parameter other than α that runs to its bound is one these lines do not determine
    // (a z lever arm on one line of little roll, say): it is held at 0 and the rest fitted
    // again. A fit that still fails, or fails otherwise, falls back to α alone.
    let mut chosen = full;
    let mut free = cfg.free;
    let mut held_at_bound: Vec<(usize, String)> = Vec::new();
    let mut fallback = None;
    while !chosen.converged && free[0] && free != fit::ALPHA_ONLY {
        let why = chosen.why_not.clone().unwrap_or_default();
        let bound: Vec<usize> = chosen.at_bound.iter().copied().filter(|&k| k != 0 && free[k]).collect();
        // α at its bound is a fit run away, not one parameter these lines cannot tell.
        if bound.is_empty() || chosen.at_bound.contains(&0) {
            chosen = fit_lines(&geoms, &d, cfg, &fit::ALPHA_ONLY, progress)?;
            free = fit::ALPHA_ONLY;
            fallback = Some(format!("the joint fit did not converge ({why}): α alone was fitted"));
            break;
        }
        let (t, b) = (chosen.theta.to_array(), cfg.bounds.to_array());
        for &k in &bound {
            free[k] = false;
            held_at_bound.push((k, format!("{} reached its bound ({} against ±{})", NAMES[k], t[k], b[k])));
        }
        chosen = fit_lines(&geoms, &d, cfg, &free, progress)?;
    }
    if !held_at_bound.is_empty() {
        let names: Vec<&str> = held_at_bound.iter().map(|(k, _)| NAMES[*k]).collect();
        let (it, its) = if names.len() == 1 { ("it", "its bound") } else { ("them", "their bounds") };
        let note = format!("these lines cannot tell {}: the fit ran {it} to {its}; held at 0", names.join(", "));
        fallback = one_after_another([note].into_iter().chain(fallback));
    }
    let Fit { prepared, theta, converged, why_not, history, first_estimate, first_side, .. } = chosen;

    // Linearised block bootstrap: θ* = θ̂ + Newton step of the resampled sums.
    progress("bootstrap", 0, 1);
    let blocks = fit::block_sums(&prepared, &theta, &d);
    let replicate = |seed: u64| blocks.replicate(&theta, &free, seed);
    let reps: Vec<[f64; PARAMS]> = (0..ecfg.bootstrap_replicates as u64)
        .into_par_iter()
        .filter_map(|i| replicate(ecfg.seed.wrapping_add(i)))
        .collect();
    let (boot_stderr, correlation) = covariance(&reps);
    // The bootstrap's and the segments' (what a stretch of terrain and motion an eighth of a
    // line long can do) made one, as for α alone (estimate/interval.rs).
    let jack = blocks.jackknife(&theta, &free);
    let (blocks_n, segments_n) = (blocks.at.len(), blocks.segments().len());
    // And what a coincidence of terrain and motion does to the three odd signatures' slopes,
    // which neither sees (estimate/coherence.rs): kept where it exceeds that beyond its gate.
    let mut odd = [CoherenceSums::default(); 3];
    for l in &prepared {
        for (total, c) in odd.iter_mut().zip(l.coherence(&theta, &d)) {
            *total += c;
        }
    }
    let mut coherence = [1.0; PARAMS];
    let independent: [Option<f64>; PARAMS] =
        std::array::from_fn(|k| (k < 3).then(|| odd[k].independent_stderr(boot_stderr[k])).filter(|v| v.is_finite()));
    let errors: [StandardError; PARAMS] = std::array::from_fn(|k| {
        let e = StandardError::of_blocks_and_segments(Some(boot_stderr[k]), blocks_n, jack.map(|j| j[k]), segments_n)
            .unwrap_or(StandardError { value: f64::NAN, dof: f64::NAN });
        if let Some(i) = independent[k] {
            coherence[k] = coherence::factor(e.value, i);
        }
        StandardError { value: e.value * coherence[k], ..e }
    });
    let stderr: [f64; PARAMS] = std::array::from_fn(|k| errors[k].value);
    let t = theta.to_array();
    let effect = depth_effects(&prepared, &theta).ok_or_else(singular)?;
    let within = cfg.bounds.holds(&t);
    let parameters: Vec<Parameter> = (0..PARAMS)
        .map(|k| {
            let z = t[k] / stderr[k];
            let mut id = parameter_identifiability(k, &free, &motions, &stderr, &correlation, &cfg.bounds);
            if let Some((_, why)) = held_at_bound.iter().find(|(h, _)| *h == k) {
                id = Identifiability::from_reasons(vec![format!("the fit with it free did not converge ({why})")]);
            }
            let within_bounds = t[k].abs() <= cfg.bounds.to_array()[k];
            let present = free[k]
                && converged
                && id.identifiable
                && within_bounds
                && z.abs() > ecfg.significance_z
                && effect[k] >= MIN_EFFECT_PCT_DEPTH;
            Parameter {
                name: NAMES[k],
                value: t[k],
                stderr: stderr[k],
                stderr_dof: errors[k].dof,
                stderr_bootstrap: boot_stderr[k],
                stderr_segments: jack.map(|j| j[k]),
                stderr_coherence: independent[k],
                interval_95: errors[k].interval_95(t[k]),
                z,
                effect_pct_depth: effect[k],
                coherence_factor: coherence[k],
                present,
                within_bounds,
                identifiable: id.identifiable,
                why: id.why,
            }
        })
        .collect();
    let present: Vec<&'static str> = parameters.iter().filter(|p| p.present).map(|p| p.name).collect();

    // Evidence: slopes before (θ = 0) and after, and the §2.2 spectra.
    let before = fit::regress(&fit::total_sums(&prepared, &Params::default())).ok_or_else(singular)?;
    let after = fit::regress(&fit::total_sums(&prepared, &theta)).ok_or_else(singular)?;
    let (tb, ta) = (t_values(&before), t_values(&after));
    let slopes = (0..REGRESSORS)
        .map(|k| Slope {
            regressor: REGRESSOR_NAMES[k],
            before: before.slopes[k],
            before_t: tb[k],
            after: after.slopes[k],
            after_t: ta[k],
        })
        .collect();
    let residual_spec = spectrum::periodogram(&first_side, geoms[d.main].ping_rate_hz);
    let (diagnosis, spectral_evidence) = spectrum::diagnose(&residual_spec, &d.roll_spectrum, &d.pitch_spectrum, 100.0);

    progress("refinement grid", 0, 1);
    let grid = if cfg.grid_points >= 3 && free[..3].iter().all(|f| *f) && stderr.iter().take(3).all(|s| s.is_finite()) {
        let mut g = refinement_grid(&prepared, &theta, &stderr, cfg.grid_points);
        if cfg.engine_grid {
            progress("engine grid", 0, 1);
            let (m, dist) = engine_grid(&geoms, &prepared, &d.config, &theta, &stderr, &g, engine)?;
            g.engine_minimum = m;
            g.engine_distance_stderr = dist;
            g.engine = Some(engine.name());
        }
        Some(g)
    } else {
        None
    };

    // Each line's own solution, from the pooled one.
    progress("each line", 0, 1);
    let lines_out: Vec<LineJoint> = prepared
        .iter()
        .map(|l| {
            let own = fit::solve(std::slice::from_ref(l), theta, &free, &cfg.bounds);
            let (own, own_converged) = own.map_or((theta, false), |s| (s.theta, s.converged));
            let b = fit::block_sums(std::slice::from_ref(l), &own, &d);
            let alphas: Vec<[f64; PARAMS]> = (0..ecfg.bootstrap_replicates.min(200) as u64)
                .filter_map(|seed| b.replicate(&own, &free, seed))
                .collect();
            LineJoint {
                file: l.name.clone(),
                pings: l.moments.len(),
                beams_used: l.beams_used(),
                parameters: own.to_array(),
                alpha_deg: own.alpha_deg,
                alpha_stderr_deg: covariance(&alphas).0[0],
                converged: own_converged,
            }
        })
        .collect();

    let lever_arm_m = std::array::from_fn(|k| geoms[0].lever_arm_m[k] + theta.lever_delta_m[k]);
    let groups = crate::groups::group_lines(
        &lines_out
            .iter()
            .map(|l| {
                let ok = l.converged;
                (
                    l.file.clone(),
                    if ok { l.alpha_deg } else { f64::NAN },
                    if ok { l.alpha_stderr_deg } else { f64::NAN },
                )
            })
            .collect::<Vec<_>>(),
        ecfg.significance_z,
    );
    let warnings: Vec<String> = geoms.iter().filter_map(|g| g.screened.describe(&g.line.name)).collect();
    Ok(JointEstimate {
        alpha_deg: t[0],
        alpha_stderr_deg: stderr[0],
        roll_scale: t[1],
        roll_scale_stderr: stderr[1],
        latency_s: t[2],
        latency_stderr_s: stderr[2],
        lever_delta_m: theta.lever_delta_m,
        lever_delta_stderr_m: [stderr[3], stderr[4], stderr[5]],
        lever_arm_m,
        converged,
        within_bounds: within,
        free,
        fallback,
        not_converged_because: why_not,
        bounds: cfg.bounds,
        identifiable: parameters[0].identifiable,
        why: parameters[0].why.clone(),
        misalignment_significant: parameters[0].present,
        parameters,
        correlation,
        present,
        diagnosis,
        spectral_evidence,
        slopes,
        first_estimate,
        grid,
        iterations: history.len(),
        history,
        residual_rms_before_pct: 100.0 * before.residual_rms,
        residual_rms_after_pct: 100.0 * after.residual_rms,
        wavelet_levels: d.config.level,
        beams_used: prepared.iter().map(|l| l.beams_used()).sum(),
        beams_set_aside: geoms.iter().map(|g| g.screened.beams()).sum(),
        pings: lines.iter().map(|l| l.ping_count()).sum(),
        bootstrap_replicates: reps.len(),
        lines: lines_out,
        groups,
        warnings,
        backend: format!("cpu moments (f64, {} threads)", rayon::current_num_threads()),
        elapsed_s: start.elapsed().as_secs_f64(),
    })
}

/// The RMS depth error (% of depth) each parameter causes at its estimated value.
fn depth_effects(lines: &[JointLine], theta: &Params) -> Option<[f64; PARAMS]> {
    let at = fit::total_sums(lines, theta);
    let b = fit::regress(&at)?.slopes;
    let t = theta.to_array();
    let mut out = [0.0; PARAMS];
    let mut diag = 0;
    for k in 0..PARAMS {
        let mut a = t;
        a[k] += fit::STEPS[k];
        let bk = fit::regress(&fit::total_sums(lines, &Params::from_array(a)))?.slopes[k];
        let gain = (bk - b[k]) / fit::STEPS[k];
        let mean = at.g[k] / at.n;
        let rms = (at.gg[diag] / at.n - mean * mean).max(0.0).sqrt();
        diag += PARAMS - k;
        out[k] = 100.0 * (t[k] * gain).abs() * rms;
    }
    Some(out)
}

/// Standard deviations and correlation matrix of bootstrap replicates.
fn covariance(reps: &[[f64; PARAMS]]) -> ([f64; PARAMS], [[f64; PARAMS]; PARAMS]) {
    let n = reps.len() as f64;
    if reps.len() < 2 {
        return ([f64::NAN; PARAMS], [[f64::NAN; PARAMS]; PARAMS]);
    }
    let mean: [f64; PARAMS] = std::array::from_fn(|k| reps.iter().map(|r| r[k]).sum::<f64>() / n);
    let cov = |a: usize, b: usize| reps.iter().map(|r| (r[a] - mean[a]) * (r[b] - mean[b])).sum::<f64>() / (n - 1.0);
    let sd: [f64; PARAMS] = std::array::from_fn(|k| cov(k, k).sqrt());
    let corr = std::array::from_fn(|a| std::array::from_fn(|b| cov(a, b) / (sd[a] * sd[b])));
    (sd, corr)
}

/// Σ t² of the α, roll scale and latency slopes over a grid around θ̂.
fn refinement_grid(lines: &[JointLine], theta: &Params, stderr: &[f64; PARAMS], n: usize) -> GridCheck {
    let min_half = [0.01, 0.001, 0.001];
    let half: [f64; 3] = std::array::from_fn(|k| (4.0 * stderr[k]).max(min_half[k]));
    let t = theta.to_array();
    let axis = |k: usize, i: usize| t[k] - half[k] + 2.0 * half[k] * i as f64 / (n - 1) as f64;
    // Each line's attitude read late once per latency of the grid, scaled once per scale; the
    // α of each (latency, scale) from it without trigonometry.
    let delayed: Vec<Vec<crate::mounting::Delayed>> =
        (0..n).into_par_iter().map(|l| lines.iter().map(|line| line.series.delayed(axis(2, l))).collect()).collect();
    let best = (0..n * n)
        .into_par_iter()
        .flat_map_iter(|lj| {
            let (l, j) = (lj / n, lj % n);
            let scaled: Vec<Vec<[f64; 4]>> = delayed[l].iter().map(|d| d.scaled(axis(1, j))).collect();
            let points: Vec<[f64; PARAMS]> = (0..n)
                .map(|i| {
                    let mut a = t;
                    a[0] = axis(0, i);
                    a[1] = axis(1, j);
                    a[2] = axis(2, l);
                    a
                })
                .collect();
            let params: Vec<Params> = points.iter().map(|&a| Params::from_array(a)).collect();
            let mut sums = vec![fit::JointSums::default(); n];
            for (line, sc) in lines.iter().zip(&scaled) {
                for (total, s) in sums.iter_mut().zip(line.sums_scaled(sc, &params)) {
                    *total += s;
                }
            }
            points
                .into_iter()
                .zip(sums)
                .filter_map(|(a, s)| {
                    let r = fit::regress(&s)?;
                    let q: f64 = (0..3).map(|k| (r.slopes[k] / r.ols_stderr[k]).powi(2)).sum();
                    Some((q, [a[0], a[1], a[2]]))
                })
                .collect::<Vec<_>>()
        })
        .min_by(|x, y| x.0.total_cmp(&y.0))
        .map(|(_, p)| p)
        .unwrap_or([t[0], t[1], t[2]]);
    let distance_steps =
        (0..3).map(|k| ((best[k] - t[k]) / (2.0 * half[k] / (n - 1) as f64)).powi(2)).sum::<f64>().sqrt();
    GridCheck {
        points_per_axis: n,
        half_width: half,
        minimum: best,
        distance_steps,
        engine_minimum: [f64::NAN; 3],
        engine_distance_stderr: f64::NAN,
        engine: None,
    }
}

/// The grid of [`refinement_grid`] on an engine: every line prepared with its trend under θ̂,
/// every grid point's per-ping coefficients evaluated over every beam, the point of least
/// residual variance (at the solution's own trend its minimum is the solution, to within
/// the noise).
fn engine_grid(
    geoms: &[LineGeometry],
    lines: &[JointLine],
    detrend: &crate::detrend::DetrendConfig,
    theta: &Params,
    stderr: &[f64; PARAMS],
    grid: &GridCheck,
    engine: &dyn Engine,
) -> Result<([f64; 3], f64), EstimateError> {
    let n = grid.points_per_axis;
    let t = theta.to_array();
    let axis = |k: usize, i: usize| t[k] - grid.half_width[k] + 2.0 * grid.half_width[k] * i as f64 / (n - 1) as f64;
    let mut totals = vec![(0.0f64, 0.0f64, 0.0f64); n * n * n];
    for (geom, line) in geoms.iter().zip(lines) {
        let base = line.series.coefficients(theta);
        let prepared = geom.prepare_with_base(base.clone(), detrend);
        let count = prepared.input.beam_count() as f64;
        let delayed: Vec<crate::mounting::Delayed> =
            (0..n).into_par_iter().map(|l| line.series.delayed(axis(2, l))).collect();
        // One α slice of the grid at a time keeps the coefficient differences small.
        for i in 0..n {
            let deltas: Vec<Vec<[f64; BASIS]>> = (0..n * n)
                .into_par_iter()
                .map(|jl| {
                    let mut a = t;
                    a[0] = axis(0, i);
                    a[1] = axis(1, jl / n);
                    a[2] = axis(2, jl % n);
                    let coef = line.series.coefficients_delayed(&delayed[jl % n], &Params::from_array(a));
                    coef.iter().zip(&base).map(|(c, b)| std::array::from_fn(|k| c[k] - b[k])).collect()
                })
                .collect();
            let sums = engine.sweep_deltas(&prepared.input, &deltas, usize::MAX)?;
            for (jl, s) in sums.iter().enumerate() {
                let tot = &mut totals[i * n * n + jl];
                tot.0 += count;
                tot.1 += s.eps;
                tot.2 += s.eps2;
            }
        }
    }
    let best = (0..n * n * n)
        .min_by(|&x, &y| {
            let var = |k: usize| totals[k].2 - totals[k].1 * totals[k].1 / totals[k].0;
            var(x).total_cmp(&var(y))
        })
        .unwrap_or(0);
    let (i, j, l) = (best / (n * n), (best / n) % n, best % n);
    let m = [axis(0, i), axis(1, j), axis(2, l)];
    // In standard errors, or in grid steps where a step is larger: the grid cannot place its
    // minimum closer than a step.
    let step = |k: usize| 2.0 * grid.half_width[k] / (n - 1) as f64;
    let dist = (0..3).map(|k| ((m[k] - t[k]) / stderr[k].max(step(k))).powi(2)).sum::<f64>().sqrt();
    Ok((m, dist))
}
