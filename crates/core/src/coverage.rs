//! The coverage benchmark: do the 95% intervals hold the truth on lines drawn over what
//! surveys meet? (`mrualign bench --coverage`, and its quick form in the tests.)
//!
//! Each line is drawn from a seeded generator over:
//!
//! - depth log-uniform over 10–3000 m, the ping interval the two-way travel time to the outer
//!   beam allows (× 1–1.5, within 0.1–6 s), 32–512 beams (log-uniform) over 90–150°;
//! - the seafloor (sim/seafloor.rs): flat; a plane sloping up to 10% across and 1% along the
//!   track; a ridge along the track; rugged relief; the sand-wave preset; and on half of the
//!   lines bedforms whose along-track period (wavelength over the ship's speed, crests at any
//!   angle) falls inside the motion band, 4–20 s;
//! - the motion: a random sea with roll periods of 6–14 s and pitch periods of 5–20 s,
//!   amplitudes of 1–8° (roll) and 0.5–5° (pitch), coupled a tenth each way (the simulator's
//!   sea), or, on a fifth of the lines where the recorded motion of `EM302_0059.gsf` is at
//!   hand, that motion replayed with a gain of 0.5–2;
//! - spikes on a third of the lines (0.1–1% of the beams) and header spikes (327.67°) on a
//!   fifth;
//! - α uniform over ±5°, and on half of the lines a roll scale error of up to ±3% and a latency
//!   of up to ±50 ms.
//!
//! For α alone (`estimate`) and, with `--joint`, for α, s and τ of the joint model, it
//! reports the share of the lines each estimate calls identifiable, and over those: the share
//! of the 95% intervals the estimates report (±t₀.₉₇₅(ν)·σ, estimate/interval.rs) that hold the
//! truth, the RMS of error/stderr, the median and the worst error.

use crate::engine::Engine;
use crate::estimate::{self, CandidateRange, EstimateConfig, StandardError};
use crate::joint::{self, JointConfig};
use crate::sim::{self, AttitudeSource, Bedforms, Features, MotionRecord, SimConfig, Terrain};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::Serialize;

/// What a run of the benchmark is.
#[derive(Debug, Clone)]
pub struct CoverageConfig {
    pub lines: usize,
    pub seed: u64,
    /// Short lines of few beams (about a tenth of the work a line).
    pub quick: bool,
    /// Also the joint model (α, roll scale, latency and lever arm free).
    pub joint: bool,
    /// Recorded motion to replay on some lines.
    pub replay: Option<MotionRecord>,
    pub bootstrap_replicates: usize,
    /// Only these draws (all of them when empty).
    pub only: Vec<usize>,
}

impl Default for CoverageConfig {
    fn default() -> Self {
        Self {
            lines: 200,
            seed: 1,
            quick: false,
            joint: false,
            replay: None,
            bootstrap_replicates: 200,
            only: Vec::new(),
        }
    }
}

/// One line drawn: its simulation and the words for it.
#[derive(Debug, Clone)]
pub struct Draw {
    pub sim: SimConfig,
    pub terrain: String,
    pub motion: String,
}

/// Draws line `index` of the benchmark.
pub fn draw(cfg: &CoverageConfig, index: usize) -> Draw {
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed.wrapping_mul(1_000_003).wrapping_add(index as u64));
    let log_uniform = |rng: &mut ChaCha8Rng, lo: f64, hi: f64| lo * (hi / lo).powf(rng.gen::<f64>());
    let depth_m = log_uniform(&mut rng, 10.0, 3000.0);
    let swath_deg = rng.gen_range(90.0..150.0);
    let beams = if cfg.quick { rng.gen_range(32..96) } else { log_uniform(&mut rng, 32.0, 512.0).round() as usize };
    let slant = 2.0 * depth_m / (swath_deg / 2.0f64).to_radians().cos() / 1500.0;
    let ping_interval_s = (slant * rng.gen_range(1.0..1.5)).clamp(0.1, 6.0);
    let speed_m_s = rng.gen_range(2.0..6.0);
    let mut features = Features { terrain_seed: rng.gen(), ..Default::default() };
    let (terrain, mut words) = match rng.gen_range(0..5) {
        0 => (Terrain::Flat, "flat".to_string()),
        1 => {
            features.slope_across = rng.gen_range(-0.10..0.10);
            features.slope_along = rng.gen_range(-0.01..0.01);
            (
                Terrain::Flat,
                format!(
                    "slope {:.1}% across, {:.2}% along",
                    100.0 * features.slope_across,
                    100.0 * features.slope_along
                ),
            )
        }
        2 => {
            features.ridge_height_m = depth_m * rng.gen_range(0.05..0.3);
            features.ridge_width_m = depth_m * rng.gen_range(0.3..1.5);
            features.ridge_offset_m = depth_m * rng.gen_range(-1.0..1.0);
            (Terrain::Flat, format!("ridge {:.1} m", features.ridge_height_m))
        }
        3 => {
            features.rugged_m = depth_m * rng.gen_range(0.002..0.02);
            (Terrain::Flat, format!("rugged {:.2} m RMS", features.rugged_m))
        }
        _ => (Terrain::Sandwaves, "sand waves".to_string()),
    };
    if rng.gen_bool(0.5) {
        let period_s = rng.gen_range(4.0..20.0);
        let crest_deg: f64 = rng.gen_range(0.0..90.0);
        // The along-track period is the wavelength over speed × sin(crest angle).
        let wavelength_m = period_s * speed_m_s * crest_deg.to_radians().sin().max(0.05);
        let height_m = rng.gen_range(0.1..0.6);
        features.bedforms = Some(Bedforms { wavelength_m, height_m, crest_deg });
        words += &format!(", bedforms {wavelength_m:.0} m × {height_m:.2} m at {crest_deg:.0}° ({period_s:.1} s)");
    }
    // Lines long enough for the wave periods: 30 of the longest (20 in the quick form).
    let pings_for = |seconds: f64| ((seconds / ping_interval_s).round() as usize).clamp(300, 6000);
    let roll_period_s = rng.gen_range(6.0..14.0);
    let pitch_period_s = rng.gen_range(5.0..20.0);
    let mut sim = SimConfig {
        alpha_deg: rng.gen_range(-5.0..5.0),
        depth_m,
        swath_deg,
        beams,
        ping_interval_s,
        speed_m_s,
        terrain,
        features,
        roll_period_s,
        pitch_period_s,
        roll_amplitude_deg: rng.gen_range(1.0..8.0),
        pitch_amplitude_deg: rng.gen_range(0.5..5.0),
        seed: rng.gen(),
        pings: pings_for(if cfg.quick { 20.0 } else { 30.0 } * roll_period_s.max(pitch_period_s)),
        ..Default::default()
    };
    let mut motion = format!("random sea, roll {roll_period_s:.0} s, pitch {pitch_period_s:.0} s");
    if let Some(rec) = cfg.replay.as_ref().filter(|_| rng.gen_bool(0.2)) {
        let pings = ((rec.duration_s() / ping_interval_s) as usize).min(sim.pings);
        if pings >= 300 {
            sim.pings = pings;
            sim.motion_gain = rng.gen_range(0.5..2.0);
            sim.attitude = AttitudeSource::Replay(rec.clone());
            motion = format!("replayed × {:.2}", sim.motion_gain);
        }
    }
    if rng.gen_bool(1.0 / 3.0) {
        sim.spike_fraction = rng.gen_range(0.001..0.01);
        motion += &format!(", {:.1}% spikes", 100.0 * sim.spike_fraction);
    }
    if rng.gen_bool(0.2) {
        sim.fill_pings = rng.gen_range(1..4);
        motion += &format!(", {} header spikes", sim.fill_pings);
    }
    if rng.gen_bool(0.5) {
        sim.roll_scale = rng.gen_range(-0.03..0.03);
        sim.latency_s = rng.gen_range(-0.05..0.05);
    }
    // An along-track slope moves the seafloor by the slope times the line's length: held to a
    // third of the depth over the line, so that a long shallow line does not run aground
    // (1% over 2.9 km of a 10.8 m line put the seafloor above the transducer).
    let most = depth_m / 3.0 / (sim.pings as f64 * ping_interval_s * speed_m_s);
    let along = sim.features.slope_along;
    if along.abs() > most {
        sim.features.slope_along = along.clamp(-most, most);
        words += &format!(" (held to {:.3}% along over the line)", 100.0 * sim.features.slope_along);
    }
    Draw { sim, terrain: words, motion }
}

/// What one line gave.
#[derive(Debug, Clone, Serialize)]
pub struct LineOutcome {
    pub index: usize,
    pub terrain: String,
    pub motion: String,
    pub depth_m: f64,
    pub ping_interval_s: f64,
    pub pings: usize,
    pub beams: usize,
    /// True α, roll scale, latency.
    pub truth: [f64; 3],
    /// α alone: value, standard error, identifiable (None: the estimate failed, with why).
    pub alpha: Option<(f64, f64, bool)>,
    /// The joint model's α, s, τ: value, standard error, identifiable and converged.
    pub joint: Option<[(f64, f64, bool); 3]>,
    /// The degrees of freedom of those standard errors: α alone, then the joint α, s, τ.
    pub dof: [f64; 4],
    /// The coherence factors of the joint α, s, τ's standard errors (estimate/coherence.rs).
    pub coherence: [f64; 3],
    /// What each standard error was made of: the block bootstrap's and the segments'
    /// jackknife's, for α alone, then the joint α, s, τ (NaN where absent).
    pub bootstrap_stderr: [f64; 4],
    pub segments_stderr: [f64; 4],
    /// The coherence factor of α alone's standard error.
    pub alpha_coherence: f64,
    /// The third standard errors (coherence.rs), α alone then the joint α, s, τ.
    pub coherence_stderr: [f64; 4],
    /// What the joint model held or fell back to, and why.
    pub joint_note: Option<String>,
    /// Why α alone cannot tell, where it cannot.
    pub alpha_why: Vec<String>,
    pub error: Option<String>,
}

/// The figures of one parameter.
#[derive(Debug, Clone, Serialize)]
pub struct ParameterCoverage {
    pub estimate: String,
    pub parameter: String,
    pub lines: usize,
    pub identifiable: usize,
    /// Over the identifiable lines.
    pub coverage_95: f64,
    pub rms_error_over_stderr: f64,
    pub median_abs_error: f64,
    pub worst_abs_error: f64,
    pub not_identifiable_share: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct CoverageReport {
    pub seed: u64,
    pub quick: bool,
    pub summary: Vec<ParameterCoverage>,
    pub lines: Vec<LineOutcome>,
    pub elapsed_s: f64,
}

/// One line's estimate of one parameter, as the summary takes it.
struct Row {
    value: f64,
    stderr: StandardError,
    truth: f64,
    identifiable: bool,
}

fn summarise(estimate: &str, parameter: &str, lines: usize, rows: &[Row]) -> ParameterCoverage {
    let ok: Vec<&Row> = rows.iter().filter(|r| r.identifiable && r.value.is_finite() && r.stderr.value > 0.0).collect();
    let n = ok.len().max(1) as f64;
    let z: Vec<f64> = ok.iter().map(|r| (r.value - r.truth) / r.stderr.value).collect();
    let held = ok.iter().filter(|r| (r.value - r.truth).abs() <= r.stderr.half_width_95()).count();
    let mut err: Vec<f64> = ok.iter().map(|r| (r.value - r.truth).abs()).collect();
    err.sort_by(f64::total_cmp);
    ParameterCoverage {
        estimate: estimate.into(),
        parameter: parameter.into(),
        lines,
        identifiable: ok.len(),
        coverage_95: held as f64 / n,
        rms_error_over_stderr: (z.iter().map(|z| z * z).sum::<f64>() / n).sqrt(),
        median_abs_error: err.get(err.len() / 2).copied().unwrap_or(f64::NAN),
        worst_abs_error: err.last().copied().unwrap_or(f64::NAN),
        not_identifiable_share: 1.0 - ok.len() as f64 / lines.max(1) as f64,
    }
}

/// Runs the benchmark; `done` is told of each line as it finishes.
pub fn run(cfg: &CoverageConfig, engine: &dyn Engine, done: &(dyn Fn(usize) + Sync)) -> CoverageReport {
    let start = std::time::Instant::now();
    let indices: Vec<usize> = if cfg.only.is_empty() { (0..cfg.lines).collect() } else { cfg.only.clone() };
    let outcomes: Vec<LineOutcome> = indices
        .into_par_iter()
        .map(|i| {
            let d = draw(cfg, i);
            let line = sim::simulate(&d.sim).recorded;
            let ecfg = EstimateConfig { bootstrap_replicates: cfg.bootstrap_replicates, ..Default::default() };
            let mut out = LineOutcome {
                index: i,
                terrain: d.terrain.clone(),
                motion: d.motion.clone(),
                depth_m: d.sim.depth_m,
                ping_interval_s: d.sim.ping_interval_s,
                pings: d.sim.pings,
                beams: d.sim.beams,
                truth: [d.sim.alpha_deg, d.sim.roll_scale, d.sim.latency_s],
                alpha: None,
                joint: None,
                dof: [f64::NAN; 4],
                coherence: [f64::NAN; 3],
                bootstrap_stderr: [f64::NAN; 4],
                segments_stderr: [f64::NAN; 4],
                alpha_coherence: f64::NAN,
                coherence_stderr: [f64::NAN; 4],
                joint_note: None,
                alpha_why: Vec::new(),
                error: None,
            };
            // Where the estimate asks for a wider range, it gets it, as a user would give it.
            let mut result = estimate::estimate(std::slice::from_ref(&line), &ecfg, engine, &|_, _, _| {});
            if let Err(estimate::EstimateError::NoCrossing { at, .. }) = &result {
                let wide = EstimateConfig {
                    alpha: CandidateRange { min_deg: -(at.abs() + 3.0), max_deg: at.abs() + 3.0, ..ecfg.alpha },
                    ..ecfg.clone()
                };
                result = estimate::estimate(std::slice::from_ref(&line), &wide, engine, &|_, _, _| {});
            }
            match result {
                Ok(e) => {
                    out.alpha = Some((e.alpha_deg, e.alpha_stderr_deg, e.identifiable));
                    out.dof[0] = e.alpha_stderr_dof;
                    out.bootstrap_stderr[0] = e.alpha_stderr_bootstrap_deg.unwrap_or(f64::NAN);
                    out.segments_stderr[0] = e.alpha_stderr_segments_deg.unwrap_or(f64::NAN);
                    out.alpha_coherence = e.alpha_stderr_coherence_factor;
                    out.coherence_stderr[0] = e.alpha_stderr_coherence_deg.unwrap_or(f64::NAN);
                    out.alpha_why = e.why.clone();
                }
                Err(e) => out.error = Some(e.to_string()),
            }
            if cfg.joint {
                let jcfg = JointConfig { estimate: ecfg.clone(), grid_points: 0, ..Default::default() };
                match joint::estimate_joint(std::slice::from_ref(&line), &jcfg, engine, &|_, _, _| {}) {
                    Ok(j) => {
                        out.joint_note = j.fallback.clone();
                        for k in 0..3 {
                            out.dof[1 + k] = j.parameters[k].stderr_dof;
                            out.coherence[k] = j.parameters[k].coherence_factor;
                            out.bootstrap_stderr[1 + k] = j.parameters[k].stderr_bootstrap;
                            out.segments_stderr[1 + k] = j.parameters[k].stderr_segments.unwrap_or(f64::NAN);
                            out.coherence_stderr[1 + k] = j.parameters[k].stderr_coherence.unwrap_or(f64::NAN);
                        }
                        out.joint = Some(std::array::from_fn(|k| {
                            let p = &j.parameters[k];
                            // A parameter held at 0 (not identifiable) or a fit fallen back
                            // to α alone does not count as an estimate of it.
                            (p.value, p.stderr, p.identifiable && j.converged)
                        }))
                    }
                    // Both failures said, where α alone failed too.
                    Err(e) => {
                        out.error = Some(match out.error.take() {
                            Some(alone) => format!("{alone}; joint: {e}"),
                            None => format!("joint: {e}"),
                        })
                    }
                }
            }
            done(i);
            out
        })
        .collect();
    let n = outcomes.len();
    let row = |v: Option<(f64, f64, bool)>, dof: f64, truth: f64| match v {
        Some((value, s, identifiable)) => Row { value, stderr: StandardError { value: s, dof }, truth, identifiable },
        None => Row { value: f64::NAN, stderr: StandardError { value: f64::NAN, dof }, truth, identifiable: false },
    };
    let alpha_rows: Vec<Row> = outcomes.iter().map(|o| row(o.alpha, o.dof[0], o.truth[0])).collect();
    let mut summary = vec![summarise("estimate", "alpha_deg", n, &alpha_rows)];
    if cfg.joint {
        for (k, name) in ["alpha_deg", "roll_scale", "latency_s"].iter().enumerate() {
            let rows: Vec<Row> =
                outcomes.iter().map(|o| row(o.joint.map(|j| j[k]), o.dof[1 + k], o.truth[k])).collect();
            summary.push(summarise("estimate --joint", name, n, &rows));
        }
    }
    CoverageReport {
        seed: cfg.seed,
        quick: cfg.quick,
        summary,
        lines: outcomes,
        elapsed_s: start.elapsed().as_secs_f64(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn no_draw_runs_aground() {
        // Draw 9 of seed 2 sloped 0.93% along 2.9 km of a 10.8 m line before the slope was held.
        for seed in [1, 2] {
            let cfg = CoverageConfig { seed, ..Default::default() };
            for i in 0..200 {
                let d = draw(&cfg, i).sim;
                let rise = d.features.slope_along.abs() * d.pings as f64 * d.ping_interval_s * d.speed_m_s;
                assert!(rise <= d.depth_m / 3.0 * (1.0 + 1e-12), "seed {seed} draw {i}: {rise} m on {} m", d.depth_m);
            }
        }
        let d = draw(&CoverageConfig { seed: 2, ..Default::default() }, 9);
        assert!(d.terrain.contains("held to"), "{}", d.terrain);
    }

    #[test]
    fn draws_are_seeded_and_span_what_the_module_says() {
        let cfg = CoverageConfig::default();
        let a = draw(&cfg, 17);
        let b = draw(&cfg, 17);
        assert_eq!(a.sim.depth_m, b.sim.depth_m);
        assert_eq!(a.sim.alpha_deg, b.sim.alpha_deg);
        let draws: Vec<Draw> = (0..400).map(|i| draw(&cfg, i)).collect();
        for d in &draws {
            let s = &d.sim;
            assert!((10.0..=3000.0).contains(&s.depth_m) && (0.1..=6.0).contains(&s.ping_interval_s));
            assert!((32..=512).contains(&s.beams) && (90.0..=150.0).contains(&s.swath_deg));
            assert!(s.alpha_deg.abs() <= 5.0 && s.roll_scale.abs() <= 0.03 && s.latency_s.abs() <= 0.05);
            if let Some(b) = s.features.bedforms {
                let period = b.wavelength_m / (s.speed_m_s * b.crest_deg.to_radians().sin().max(0.05));
                assert!((4.0..=20.0 + 1e-9).contains(&period), "{period}");
            }
        }
        let share = |f: &dyn Fn(&Draw) -> bool| draws.iter().filter(|d| f(d)).count() as f64 / draws.len() as f64;
        assert!(share(&|d| d.sim.features.bedforms.is_some()) > 0.4);
        assert!(share(&|d| d.sim.spike_fraction > 0.0) > 0.25);
        assert!(share(&|d| d.sim.features.ridge_height_m > 0.0) > 0.1);
        assert!(share(&|d| d.sim.features.rugged_m > 0.0) > 0.1);
        assert!(share(&|d| d.sim.depth_m > 1000.0) > 0.1);
    }
}
