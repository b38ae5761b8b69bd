//! `estimate` and `merge`: the survey estimate through the pipeline, printed and written.

use super::*;

pub(super) fn estimate_config(a: &EstimateOptions) -> Result<EstimateConfig> {
    let wavelet =
        Wavelet::from_name(&a.wavelet).with_context(|| format!("unknown wavelet `{}` (db1…db8)", a.wavelet))?;
    Ok(EstimateConfig {
        alpha: a.alpha_range.into(),
        lever_arm_m: a.lever,
        wavelet,
        level: a.level,
        bootstrap_replicates: a.bootstrap,
        metric: a.metric,
        ..Default::default()
    })
}

pub(super) fn run_estimate(lines: &[Line], cfg: &EstimateConfig, engine: &dyn Engine) -> Result<Estimate> {
    let pb = progress_bar(cfg.max_iterations as u64, "estimating");
    let progress = |what: &str, done: usize, _total: usize| {
        pb.set_message(what.to_string());
        pb.set_position(done as u64);
    };
    let e = estimate::estimate(lines, cfg, engine, &progress);
    pb.finish_and_clear();
    Ok(e?)
}

pub(super) fn print_estimate(e: &Estimate) -> Result<()> {
    warn_all(&e.warnings);
    if e.alpha_deg.is_finite() && e.alpha_stderr_deg.is_finite() {
        say!(
            "α = {:.4}° ± {:.4}° (1σ: {}{}), z = {:.1}",
            e.alpha_deg,
            e.alpha_stderr_deg,
            stderr_source(e),
            degrees(e.alpha_stderr_dof),
            e.alpha_z
        );
        if let Some([lo, hi]) = e.alpha_interval_95_deg {
            say!("95% interval: {lo:.4}° … {hi:.4}°");
        }
    } else if e.alpha_deg.is_finite() {
        // Too few pings for any error bar: the crossing is shown, but not as an estimate.
        say!("α ≈ {:.4}° (no error bar: too few pings to resample)", e.alpha_deg);
    }
    if !e.identifiable {
        say!("α cannot be told from these lines: {}.", e.why.join("; "));
    }
    say!(
        "misalignment {}; diagnosis: {}",
        if e.misalignment_significant { "significant" } else { "not significant" },
        e.diagnosis.as_str()
    );
    let per = |x: Option<f64>| x.map_or("–".to_string(), |v| format!("{v:.1} s"));
    say!(
        "periods: residual {}, roll {}, pitch {}",
        per(e.residual_period_s),
        per(e.roll_period_s),
        per(e.pitch_period_s)
    );
    if !e.alpha_deg.is_finite() {
        say!(
            "slope on tanθ·sin p′: {:.5}; on tanθ·sin r′: {:.5}; residual RMS {:.3}% of depth (no α, so no after)",
            e.slope_pitch_before,
            e.slope_roll_before,
            e.residual_rms_before_pct
        );
    } else {
        say!(
            "slope on tanθ·sin p′: {:.5} → {:.5}; on tanθ·sin r′: {:.5} → {:.5}; residual RMS {:.3}% → {:.3}% of depth",
            e.slope_pitch_before,
            e.slope_pitch_after,
            e.slope_roll_before,
            e.slope_roll_after,
            e.residual_rms_before_pct,
            e.residual_rms_after_pct
        );
    }
    say!(
        "{} beams of {} pings, {} candidates, wavelet {} level {}, {} iterations, {} in {:.2} s",
        e.beams_used,
        e.pings,
        e.candidates,
        e.wavelet,
        e.wavelet_levels,
        e.iterations,
        e.backend,
        e.elapsed_s
    );
    if e.lines.len() > 1 {
        for l in &e.lines {
            let f = |x: Option<f64>| x.map_or("–".into(), |v| format!("{v:.4}"));
            if l.identifiability.identifiable {
                say!("  {}: α = {}° ± {}°", l.file, f(l.alpha_deg), f(l.alpha_stderr_deg));
            } else {
                // A value whose error bar is hundreds of degrees is no answer: the reason is
                // (the JSON keeps the numbers, marked not identifiable).
                say!("  {}: cannot tell α: {}", l.file, l.identifiability.sentence());
            }
        }
        if let Some(b) = &e.between_lines {
            say!(
                "lines' agreement: χ² = {:.2} on {} degrees of freedom (p = {:.3}), Birge ratio {:.2}{}",
                b.chi2,
                b.dof,
                b.p_value,
                b.birge_ratio,
                if b.birge_ratio > 1.0 { ": the pooled error is scaled by it" } else { "" }
            );
        }
    }
    Ok(())
}

/// ", ν degrees of freedom" where ν is finite.
fn degrees(dof: f64) -> String {
    if dof.is_finite() {
        format!(", {dof:.0} degrees of freedom")
    } else {
        String::new()
    }
}

/// Which of the error estimates set the standard error.
pub(super) fn stderr_source(e: &Estimate) -> &'static str {
    let boot = e.alpha_stderr_bootstrap_deg.unwrap_or(0.0);
    let seg = e.alpha_stderr_segments_deg.unwrap_or(0.0);
    let scaled = e.between_lines.as_ref().is_some_and(|b| b.birge_ratio > 1.0);
    let coherent = e.alpha_stderr_coherence_factor > 1.0;
    match (seg > boot, coherent, scaled) {
        (false, false, false) => "block bootstrap",
        (true, false, false) => "segments' jackknife",
        (false, true, false) => "block bootstrap × coherence factor",
        (true, true, false) => "segments' jackknife × coherence factor",
        (false, false, true) => "block bootstrap × Birge ratio",
        (true, false, true) => "segments' jackknife × Birge ratio",
        (false, true, true) => "block bootstrap × coherence factor × Birge ratio",
        (true, true, true) => "segments' jackknife × coherence factor × Birge ratio",
    }
}

pub(super) fn print_joint(e: &crate::joint::JointEstimate) -> Result<()> {
    warn_all(&e.warnings);
    if let Some(f) = &e.fallback {
        say!("{f}.");
    }
    if !e.converged {
        say!(
            "the fit did not converge ({}): these values are not an estimate, and `correct --from` refuses them",
            e.not_converged_because.as_deref().unwrap_or("")
        );
    }
    say!(
        "{:<12} {:>12} {:>12} {:>4} {:>27} {:>8} {:>10}  present",
        "parameter",
        "value",
        "stderr",
        "dof",
        "95% interval",
        "z",
        "effect %"
    );
    for p in &e.parameters {
        let held = p.why.first().is_some_and(|w| w.starts_with("not estimated"));
        let present = if p.present {
            "yes".to_string()
        } else if held {
            "no: held at 0".to_string()
        } else if !p.identifiable {
            format!("no: cannot tell ({})", p.why.join("; "))
        } else {
            "no".to_string()
        };
        let [lo, hi] = p.interval_95;
        say!(
            "{:<12} {:>12.5} {:>12.5} {:>4} {:>27} {:>8.1} {:>10.4}  {present}",
            p.name,
            p.value,
            p.stderr,
            if p.stderr_dof.is_finite() { format!("{:.0}", p.stderr_dof) } else { "–".into() },
            format!("{lo:.5} … {hi:.5}"),
            p.z,
            p.effect_pct_depth
        );
    }
    if e.converged {
        say!("lever arm to apply: {:.3}, {:.3}, {:.3} m", e.lever_arm_m[0], e.lever_arm_m[1], e.lever_arm_m[2]);
    }
    say!("{:<24} {:>10} {:>8} {:>10} {:>8}", "signature slope", "before", "t", "after", "t");
    for s in &e.slopes {
        say!("{:<24} {:>10.5} {:>8.1} {:>10.5} {:>8.1}", s.regressor, s.before, s.before_t, s.after, s.after_t);
    }
    let present = if e.present.is_empty() { "none".to_string() } else { e.present.join(", ") };
    say!("present: {present}; spectral diagnosis: {}", e.diagnosis.as_str());
    if let Some(g) = &e.grid {
        say!(
            "refinement grid {n}×{n}×{n}: minimum at α {:.4}°, s {:.5}, τ {:.5} s ({:.2} steps from the solution)",
            g.minimum[0],
            g.minimum[1],
            g.minimum[2],
            g.distance_steps,
            n = g.points_per_axis
        );
        if let Some(engine) = &g.engine {
            say!(
                "  on {engine}: least variance at α {:.4}°, s {:.5}, τ {:.5} s ({:.2} standard errors from the solution)",
                g.engine_minimum[0],
                g.engine_minimum[1],
                g.engine_minimum[2],
                g.engine_distance_stderr
            );
        }
    }
    say!(
        "residual RMS {:.3}% → {:.3}% of depth; {} iterations, {} beams, {} in {:.2} s",
        e.residual_rms_before_pct,
        e.residual_rms_after_pct,
        e.iterations,
        e.beams_used,
        e.backend,
        e.elapsed_s
    );
    Ok(())
}

pub(super) fn estimate_cmd(a: &EstimateArgs) -> Result<()> {
    {
        let inputs = expand_inputs(&a.files)?;
        let mut outs: Vec<(&str, &Path)> = Vec::new();
        if let Some(j) = &a.json {
            outs.push(("--json", j));
        }
        if let Some(p) = &a.partial {
            outs.push(("--partial", p));
        }
        guard_outputs(&inputs.iter().map(|f| f.as_path()).collect::<Vec<_>>(), &outs)?;
    }
    let cfg = EstimateConfig { window_beams: a.window_beams, ..estimate_config(&a.options)? };
    let chosen = a.backend.choose(a.engine_grid || cfg.metric == Metric::Robust)?;
    let model = if a.joint { pipeline::Model::Joint(joint_config(a, cfg)?) } else { pipeline::Model::Alpha(cfg) };
    let survey = pipeline::SurveyConfig { model, stream: a.stream, partial: a.partial.clone() };
    let watch = BarWatch::new();
    let e = pipeline::estimate_survey(&a.files, &survey, chosen.engine(), &watch);
    watch.bar.finish_and_clear();
    match e? {
        pipeline::SurveyEstimate::Alpha(e) => {
            let advice = installation_advice(&a.files, &|f, inst| {
                let tells = e.identifiable && e.alpha_deg.is_finite();
                tells.then(|| io::kongsberg::heading_offset_advice(f, inst, e.alpha_deg)).into_iter().collect()
            })?;
            write_estimate_json(a.json.as_deref(), &*e, &advice)?;
            print_estimate(&e)?;
            say_advice(&advice)
        }
        pipeline::SurveyEstimate::Joint(e) => {
            let advice = installation_advice(&a.files, &|f, inst| joint_advice(&e, f, inst))?;
            write_estimate_json(a.json.as_deref(), &*e, &advice)?;
            print_joint(&e)?;
            say_advice(&advice)
        }
        pipeline::SurveyEstimate::CannotTell { why } => {
            // An answer: written as such, exit 0; `correct --from` refuses it.
            let (json, said) = match a.joint {
                true => (
                    serde_json::json!({ "identifiable": false, "converged": false, "why": why, "present": [] }),
                    "the joint model cannot be fitted to these lines",
                ),
                false => (serde_json::json!({ "identifiable": false, "why": why }), "these lines cannot tell α"),
            };
            if let Some(j) = &a.json {
                write_json(j, &json)?;
            }
            say!("{said}: {}.", why.join("; "));
            Ok(())
        }
    }
}

/// An estimate's JSON at `path`, with the installation advice where there is any (and then
/// its sign conventions); as the estimate alone serialises where there is none.
fn write_estimate_json(
    path: Option<&Path>,
    e: &impl serde::Serialize,
    advice: &[io::kongsberg::SettingAdvice],
) -> Result<()> {
    let Some(path) = path else { return Ok(()) };
    if advice.is_empty() {
        return write_json(path, e);
    }
    let mut v = serde_json::to_value(e)?;
    v["installation"] = serde_json::to_value(advice)?;
    v["installation_convention"] = io::kongsberg::ADVICE_CONVENTION.into();
    write_json(path, &v)
}

/// What each Kongsberg line's settings should be (`advise` of the file and its
/// installation; none for other formats).
fn installation_advice(
    files: &[PathBuf],
    advise: &dyn Fn(&str, &io::kongsberg::Installation) -> Vec<io::kongsberg::SettingAdvice>,
) -> Result<Vec<io::kongsberg::SettingAdvice>> {
    let mut out = Vec::new();
    for f in expand_inputs(files)? {
        if let Some(inst) = io::kongsberg::installation_of(&f)? {
            out.extend(advise(&f.display().to_string(), &inst));
        }
    }
    Ok(out)
}

/// A joint estimate's advice: the heading offset, roll scale and delay of the parameters it
/// finds present (converged, identifiable and mattering).
fn joint_advice(
    e: &crate::joint::JointEstimate,
    file: &str,
    inst: &io::kongsberg::Installation,
) -> Vec<io::kongsberg::SettingAdvice> {
    let present = |name: &str| e.parameters.iter().any(|p| p.name == name && p.present);
    let mut out = Vec::new();
    if present("alpha_deg") {
        out.push(io::kongsberg::heading_offset_advice(file, inst, e.alpha_deg));
    }
    if present("roll_scale") {
        out.extend(io::kongsberg::roll_scale_advice(file, inst, e.roll_scale));
    }
    if present("latency_s") {
        out.push(io::kongsberg::delay_advice(file, inst, e.latency_s));
    }
    out
}

/// The advice in a sentence per setting (lines that share one are said once).
fn say_advice(advice: &[io::kongsberg::SettingAdvice]) -> Result<()> {
    let mut said: Vec<(&str, f64)> = Vec::new();
    for a in advice {
        if said.contains(&(a.parameter.as_str(), a.current)) {
            continue;
        }
        said.push((a.parameter.as_str(), a.current));
        let unit = match a.unit {
            "deg" => "°",
            "ms" => " ms",
            _ => "",
        };
        say!(
            "installation: {} is {:+.3}{unit} ({}); for its error to vanish set it to {:+.3}{unit}",
            a.parameter,
            a.current,
            a.file,
            a.proposed
        );
    }
    if !advice.is_empty() {
        say!("  ({})", io::kongsberg::ADVICE_CONVENTION);
    }
    Ok(())
}

/// The joint model's settings from the command line.
pub(super) fn joint_config(a: &EstimateArgs, estimate: EstimateConfig) -> Result<crate::joint::JointConfig> {
    let mut free = [false; crate::mounting::PARAMS];
    for name in &a.free {
        let k = crate::mounting::NAMES.iter().position(|n| n == name).with_context(|| {
            format!("--free: unknown parameter `{name}` (one of {})", crate::mounting::NAMES.join(", "))
        })?;
        free[k] = true;
    }
    let bounds = crate::joint::fit::Bounds {
        alpha_deg: a.max_alpha_deg,
        roll_scale: a.max_roll_scale,
        latency_s: a.max_latency_s,
        lever_m: a.max_lever_m,
    };
    Ok(crate::joint::JointConfig { estimate, free, bounds, engine_grid: a.engine_grid, ..Default::default() })
}

/// A survey's progress on a bar (hidden when stderr is not a terminal), its warnings on
/// stderr.
pub(super) struct BarWatch {
    pub(super) bar: ProgressBar,
}

impl BarWatch {
    pub(super) fn new() -> BarWatch {
        BarWatch { bar: progress_bar(0, "estimating") }
    }
}

impl pipeline::Watch for BarWatch {
    fn progress(&self, what: &str, done: usize, total: usize) {
        self.bar.set_length(total as u64);
        self.bar.set_message(what.to_string());
        self.bar.set_position(done as u64);
    }

    fn warn(&self, message: &str) {
        self.bar.suspend(|| eprintln!("mrualign: warning: {message}"));
    }
}

/// The JSON first (a closed stdout must not lose it), then the terminal.
pub(super) fn report_estimate(e: &Estimate, json: Option<&Path>) -> Result<()> {
    if let Some(j) = json {
        write_json(j, e)?;
    }
    print_estimate(e)
}

pub(super) fn merge_cmd(a: &MergeArgs) -> Result<()> {
    if let Some(j) = &a.json {
        guard_outputs(&a.files.iter().map(|f| f.as_path()).collect::<Vec<_>>(), &[("--json", j)])?;
    }
    let start = std::time::Instant::now();
    let files = a
        .files
        .iter()
        .map(|f| regular_file(f).and_then(|()| Ok(crate::partial::read(f)?)))
        .collect::<Result<Vec<_>>>()?;
    let names: Vec<String> = a.files.iter().map(|f| f.display().to_string()).collect();
    let (cfg, lines) = crate::partial::gather(&files, &names)?;
    let e =
        estimate::combine(&lines, &cfg, "merge of partials", start).with_context(|| pipeline::these_lines(&a.files))?;
    report_estimate(&e, a.json.as_deref())
}
