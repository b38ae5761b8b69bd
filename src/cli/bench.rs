//! `bench`: beam-candidate evaluations per second of the engines, and the coverage runs.

use super::*;

#[derive(serde::Serialize)]
pub(super) struct BenchRow {
    backend: String,
    beam_candidate_evals_per_s: f64,
    pings: usize,
    beams: usize,
    candidates: usize,
    /// Median time of one sweep (for the GPU: with beams and deltas on the device).
    seconds: f64,
    /// GPU only: putting the beams on the device, and computing (f64) and putting the
    /// candidates' coefficient differences there.
    upload_beams_s: Option<f64>,
    upload_candidates_s: Option<f64>,
}

/// `bench --estimates`: the three estimates a careful user runs, timed in one run (the
/// median of `--repeat`), each with the ratio to least squares on the same line.
pub(super) fn bench_estimates(a: &BenchArgs) -> Result<()> {
    let sim = |pings: usize| {
        crate::sim::simulate(&crate::sim::SimConfig {
            alpha_deg: 1.5,
            roll_scale: 0.02,
            latency_s: 0.05,
            pings,
            seed: 21,
            ..Default::default()
        })
        .recorded
    };
    let long = [sim(2400)];
    let short = [sim(600)];
    let moments = crate::engine::moments::MomentsEngine;
    let chosen = a.backend.choose(true)?;
    let ls = EstimateConfig::default();
    let robust = EstimateConfig { metric: Metric::Robust, ..EstimateConfig::default() };
    let quiet = |_: &str, _: usize, _: usize| {};
    let t_ls = median_time(a.repeat, || Ok(estimate::estimate(&long, &ls, &moments, &quiet)?))?;
    let jcfg = crate::joint::JointConfig::default();
    let t_joint = median_time(a.repeat, || Ok(crate::joint::estimate_joint(&long, &jcfg, chosen.engine(), &quiet)?))?;
    let t_robust = median_time(a.repeat, || Ok(estimate::estimate(&long, &robust, &moments, &quiet)?))?;
    let t_ls_short = median_time(a.repeat, || Ok(estimate::estimate(&short, &ls, &moments, &quiet)?))?;
    // The exact per-candidate Huber fit: every beam under every candidate, on a per-beam engine.
    let per_beam: &dyn crate::engine::Engine = match &chosen {
        ChosenEngine::Moments(_) => &crate::engine::cpu::CpuEngine,
        other => other.engine(),
    };
    let t_exact = median_time(a.repeat, || Ok(estimate::estimate(&short, &robust, per_beam, &quiet)?))?;
    let beams = |l: &[Line]| l.iter().map(|l| l.beams.depth_m.len()).sum::<usize>();
    say!("least squares, {} pings ({} beams): {t_ls:.3} s", long[0].ping_count(), beams(&long));
    say!("joint model, same line, {}: {t_joint:.3} s ({:.1}× least squares)", chosen.engine().name(), t_joint / t_ls);
    say!("robust metric as weighted moments, same line: {t_robust:.3} s ({:.1}× least squares)", t_robust / t_ls);
    say!("least squares, {} pings: {t_ls_short:.3} s", short[0].ping_count());
    say!(
        "robust metric, exact per-candidate Huber fit on {}, same 600 pings: {t_exact:.3} s ({:.0}× least squares)",
        per_beam.name(),
        t_exact / t_ls_short
    );
    if let Some(j) = &a.json {
        write_json(
            j,
            &serde_json::json!({
                "least_squares_s": t_ls, "joint_s": t_joint, "joint_ratio": t_joint / t_ls,
                "robust_s": t_robust, "robust_ratio": t_robust / t_ls,
                "least_squares_600_pings_s": t_ls_short, "robust_exact_600_pings_s": t_exact,
                "robust_exact_ratio": t_exact / t_ls_short, "per_beam_engine": per_beam.name(),
                "engine": chosen.engine().name(),
                "pings": long[0].ping_count(), "repeat": a.repeat,
            }),
        )?;
    }
    Ok(())
}

/// The median of `repeat` timings of `f`.
pub(super) fn median_time<T>(repeat: usize, mut f: impl FnMut() -> Result<T>) -> Result<f64> {
    let pb = progress_bar(repeat as u64, "benchmarking");
    let mut times = Vec::new();
    for _ in 0..repeat.max(1) {
        let t = std::time::Instant::now();
        std::hint::black_box(f()?);
        times.push(t.elapsed().as_secs_f64());
        pb.inc(1);
    }
    pb.finish_and_clear();
    times.sort_by(f64::total_cmp);
    Ok(times[times.len() / 2])
}

pub(super) fn coverage_cmd(a: &BenchArgs) -> Result<()> {
    // The recorded motion of a real line, where the shared data are at hand.
    let replay = ["../shared/data/EM302_0059.gsf", "shared/data/EM302_0059.gsf"]
        .iter()
        .map(Path::new)
        .find(|p| p.is_file())
        .and_then(|p| gsf::read(p).ok())
        .and_then(|f| gsf::attitude_series(&f).ok());
    let lines = a.lines.unwrap_or(if a.quick { 20 } else { 200 });
    if lines == 0 || lines > 100_000 {
        bail!("--lines {lines}: from 1 to 100000");
    }
    let cfg = crate::coverage::CoverageConfig {
        lines,
        seed: a.seed,
        quick: a.quick,
        joint: a.joint,
        replay,
        only: a.only.clone(),
        ..Default::default()
    };
    if let Some(i) = cfg.only.iter().find(|&&i| i >= lines) {
        bail!("--only {i}: the draws are numbered from 0 to {}", lines - 1);
    }
    let pb = progress_bar(if cfg.only.is_empty() { lines } else { cfg.only.len() } as u64, "coverage");
    let report = crate::coverage::run(&cfg, &MomentsEngine, &|_| pb.inc(1));
    pb.finish_and_clear();
    if let Some(j) = &a.json {
        write_json(j, &report)?;
    }
    say!(
        "{:<18} {:<12} {:>6} {:>8} {:>10} {:>10} {:>12} {:>12}",
        "estimate",
        "parameter",
        "lines",
        "ident.",
        "in 95%",
        "RMS z",
        "median |e|",
        "worst |e|"
    );
    for s in &report.summary {
        say!(
            "{:<18} {:<12} {:>6} {:>8} {:>9.1}% {:>10.3} {:>12.5} {:>12.5}",
            s.estimate,
            s.parameter,
            s.lines,
            s.identifiable,
            100.0 * s.coverage_95,
            s.rms_error_over_stderr,
            s.median_abs_error,
            s.worst_abs_error
        );
    }
    let failed = report.lines.iter().filter(|l| l.error.is_some()).count();
    say!("{} lines in {:.1} s (seed {}); {failed} estimates failed", report.lines.len(), report.elapsed_s, report.seed);
    Ok(())
}

pub(super) fn bench_cmd(a: &BenchArgs) -> Result<()> {
    if a.coverage {
        return coverage_cmd(a);
    }
    if a.estimates {
        return bench_estimates(a);
    }
    let chosen = a.backend.choose(true)?;
    let input = crate::bench::synthetic_input(a.pings, a.beams);
    let alphas: Vec<f64> =
        (0..a.candidates).map(|i| (-5.0 + 10.0 * i as f64 / (a.candidates.max(2) - 1) as f64).to_radians()).collect();
    let (secs, uploads) = match &chosen {
        ChosenEngine::Cpu(e) => (median_time(a.repeat, || Ok(e.sweep(&input, &alphas, usize::MAX)?))?, None),
        ChosenEngine::Moments(e) => (median_time(a.repeat, || Ok(e.sweep(&input, &alphas, usize::MAX)?))?, None),
        ChosenEngine::Gpu(g) => {
            let t = std::time::Instant::now();
            let resident = g.upload(&input)?;
            let t_beams = t.elapsed().as_secs_f64();
            let t = std::time::Instant::now();
            let cands = g.upload_candidates(&resident, &input, &alphas)?;
            let t_cands = t.elapsed().as_secs_f64();
            let secs = median_time(a.repeat, || Ok(g.sweep_resident(&resident, &cands, usize::MAX)?))?;
            (secs, Some((t_beams, t_cands)))
        }
    };
    let engine = chosen.engine();
    let beams = input.beam_count();
    let evals = (beams * a.candidates) as f64 / secs;
    say!(
        "{}: {:.4e} beam-candidate evaluations/s ({}×{} beams, {} candidates, {:.3} s, median of {})",
        engine.name(),
        evals,
        a.pings,
        a.beams,
        a.candidates,
        secs,
        a.repeat.max(1)
    );
    if let Some((b, c)) = uploads {
        say!("  upload: beams {b:.3} s, candidates' coefficient differences {c:.3} s (f64 on the host, then f32 to the device)");
    }
    if let Some(j) = &a.json {
        write_json(
            j,
            &vec![BenchRow {
                backend: engine.name(),
                beam_candidate_evals_per_s: evals,
                pings: a.pings,
                beams: a.beams,
                candidates: a.candidates,
                seconds: secs,
                upload_beams_s: uploads.map(|u| u.0),
                upload_candidates_s: uploads.map(|u| u.1),
            }],
        )?;
    }
    Ok(())
}
