//! `report`, `dump` and `diff`: what a hydrographer looks at.

use super::*;

pub(super) fn report_cmd(a: &ReportArgs) -> Result<()> {
    let mut est = estimate_config(&a.options)?;
    let alpha = match (&a.alpha_deg, &a.from) {
        (Some(alpha_deg), _) => report::AlphaChoice::Given { alpha_deg: *alpha_deg },
        (None, Some(path)) => {
            let (alpha_deg, alpha_stderr, lever) = read_estimate_json(path)?;
            est.lever_arm_m = est.lever_arm_m.or(lever);
            report::AlphaChoice::FromFile { path: path.display().to_string(), alpha_deg, alpha_stderr }
        }
        (None, None) => report::AlphaChoice::Estimate,
    };
    if let Some(c) = a.cell_m {
        if !(c > 0.0) {
            bail!("--cell-m must be positive");
        }
    }
    let cfg = report::ReportConfig {
        alpha,
        estimate: est,
        cell_m: a.cell_m,
        speed_m_s: a.speed_m_s,
        sun_altitude_deg: a.sun_altitude_deg,
        z_factor: a.z_factor,
        ..Default::default()
    };
    let chosen = a.backend.choose(a.options.metric == Metric::Robust)?;
    let engine = chosen.engine();
    let lines = read_lines(&a.files)?;
    let pb = progress_bar((report::BUILD_STEPS + report::WRITE_STEPS) as u64, "report");
    // Steps last seconds: keep the spinner turning between them.
    pb.enable_steady_tick(std::time::Duration::from_millis(150));
    let build_progress = |what: &str, done: usize, _total: usize| {
        pb.set_message(what.to_string());
        pb.set_position(done as u64);
    };
    let built = report::build(&lines, &cfg, engine, &build_progress);
    let written = built.and_then(|mut r| {
        let write_progress = |what: &str, done: usize, _total: usize| {
            pb.set_message(what.to_string());
            pb.set_position((report::BUILD_STEPS + done) as u64);
        };
        report::write(&mut r, &a.out, &write_progress).map(|w| (r, w))
    });
    pb.finish_and_clear();
    let (r, written) = written?;
    let s = &r.summary;
    match s.alpha_stderr_deg {
        Some(se) => say!(
            "α = {:.4}° ± {:.4}° ({}); diagnosis: {}",
            s.alpha_deg,
            se,
            s.alpha_source,
            s.diagnosis_before.as_str()
        ),
        None => say!("α = {:.4}° ({}); diagnosis: {}", s.alpha_deg, s.alpha_source, s.diagnosis_before.as_str()),
    }
    if let Some(st) = &s.stripes {
        say!(
            "stripes: hillshade power at the pitch wavenumber {:.3} → {:.3} ({:.1}× less)",
            st.power_before,
            st.power_after,
            st.ratio
        );
    }
    if !s.lines_without_positions.is_empty() {
        say!("lines without positions: {}", s.lines_without_positions.join(", "));
    }
    say!("{} files in {}; open {}", written.len(), a.out.display(), a.out.join("index.html").display());
    Ok(())
}

pub(super) fn dump_cmd(a: &DumpArgs) -> Result<()> {
    regular_file(&a.file)?;
    if let Some(j) = &a.json {
        guard_outputs(&[&a.file], &[("--json", j)])?;
    }
    let value = match source::format(&a.file)? {
        Format::Kmall => io::kongsberg::dump::kmall_json(&io::kongsberg::kmall::read(&a.file)?),
        Format::All => io::kongsberg::dump::all_json(&io::kongsberg::all::read(&a.file)?),
        _ => {
            let file = gsf::read(&a.file)?;
            warn_all(&file.warnings);
            gsf::dump_json(&file)
        }
    };
    match &a.json {
        Some(path) => write_json(path, &value),
        None => {
            use std::io::Write as _;
            let mut out = std::io::stdout().lock();
            serde_json::to_writer(&mut out, &value)?;
            writeln!(out)?;
            Ok(())
        }
    }
}

pub(super) fn diff_cmd(a: &DiffArgs) -> Result<()> {
    if let Some(j) = &a.json {
        guard_outputs(&[&a.file_a, &a.file_b], &[("--json", j)])?;
    }
    let (x, y) = (read_line(&a.file_a)?, read_line(&a.file_b)?);
    let d = correct::diff_lines(&x, &y).with_context(|| format!("{} vs {}", a.file_a.display(), a.file_b.display()))?;
    say!(
        "{} beams compared: RMS {:.4} m, max {:.4} m, RMS {:.4}% of depth",
        d.beams_compared,
        d.rms_m,
        d.max_abs_m,
        d.rms_pct_depth
    );
    if let Some(j) = &a.json {
        write_json(j, &d)?;
    }
    Ok(())
}
