//! `correct` and `inject`: every beam re-georeferenced with an estimate, or turned by a known α.

use super::*;

impl CorrectArgs {
    /// The correction of one input line: --from (its group's α where the estimate grouped
    /// the lines), then the flags.
    pub(super) fn correction(&self, file: &Path) -> Result<Correction> {
        let mut c = Correction::default();
        let mut have_alpha = false;
        if let Some(path) = &self.from {
            let text = std::fs::read_to_string(path).with_context(|| format!("{}: cannot read", path.display()))?;
            let v: serde_json::Value =
                serde_json::from_str(&text).with_context(|| format!("{}: not an estimate JSON", path.display()))?;
            let num = |key: &str| v.get(key).and_then(|x| x.as_f64());
            refuse_unusable_estimate(&v, path)?;
            c.alpha_deg = num("alpha_deg").with_context(|| format!("{}: no `alpha_deg`", path.display()))?;
            have_alpha = true;
            c.roll_scale = num("roll_scale").unwrap_or(0.0);
            c.latency_s = num("latency_s").unwrap_or(0.0);
            if let Some(l) = v.get("lever_arm_m").and_then(|x| serde_json::from_value::<[f64; 3]>(x.clone()).ok()) {
                c.lever_arm_m = Some(l);
            }
            if let Some(a) = group_alpha(&v, file) {
                c.alpha_deg = a;
            }
        }
        if let Some(a) = self.alpha_deg {
            c.alpha_deg = a;
            have_alpha = true;
        }
        if !have_alpha {
            bail!("give --alpha-deg or --from ESTIMATE.json");
        }
        if let Some(s) = self.roll_scale {
            c.roll_scale = s;
        }
        if let Some(t) = self.latency_s {
            c.latency_s = t;
        }
        if self.lever.is_some() {
            c.lever_arm_m = self.lever;
        }
        Ok(c)
    }
}

/// An estimate `correct --from` must not apply: one that says the lines cannot tell α, a
/// joint fit that did not converge, or values beyond the bounds it was fitted within.
pub(super) fn refuse_unusable_estimate(v: &serde_json::Value, path: &Path) -> Result<()> {
    let why = |key: &str| {
        v.get(key)
            .and_then(|w| w.as_array())
            .map(|w| w.iter().filter_map(|x| x.as_str()).collect::<Vec<_>>().join("; "))
            .unwrap_or_default()
    };
    if let Some(because) = v.get("not_converged_because").and_then(|x| x.as_str()) {
        bail!("{}: the fit did not converge ({because}): it is not an estimate to correct with", path.display());
    }
    if v.get("within_bounds").and_then(|x| x.as_bool()) == Some(false) {
        bail!("{}: the estimate's values lie beyond the bounds it was fitted within: not applied", path.display());
    }
    if v.get("identifiable").and_then(|x| x.as_bool()) == Some(false) {
        bail!(
            "{}: the estimate says these lines cannot tell α ({}); give --alpha-deg to apply a value of your own",
            path.display(),
            why("why")
        );
    }
    if v.get("converged").and_then(|x| x.as_bool()) == Some(false) {
        bail!("{}: the fit did not converge: it is not an estimate to correct with", path.display());
    }
    if !v.get("alpha_deg").and_then(|x| x.as_f64()).is_some_and(f64::is_finite) {
        bail!("{}: no finite `alpha_deg` (is it the output of estimate --json?)", path.display());
    }
    Ok(())
}

/// The α of the group an estimate put `file` in, where it grouped the lines.
pub(super) fn group_alpha(estimate: &serde_json::Value, file: &Path) -> Option<f64> {
    let groups = estimate.get("groups")?.get("groups")?.as_array()?;
    let same = |name: &str| Path::new(name) == file || Path::new(name).file_name() == file.file_name();
    groups
        .iter()
        .find(|g| {
            g.get("lines").and_then(|l| l.as_array()).is_some_and(|l| l.iter().any(|n| n.as_str().is_some_and(same)))
        })
        .and_then(|g| g.get("alpha_deg")?.as_f64())
}

pub(super) fn correct_cmd(a: &CorrectArgs) -> Result<()> {
    let inputs = expand_inputs(&a.files)?;
    let to_folder = a.files.len() > 1 || a.files.iter().any(|p| p.is_dir()) || a.out.is_dir();
    let outputs: Vec<PathBuf> = inputs
        .iter()
        .map(|input| match (to_folder, input.file_name()) {
            (true, Some(name)) => a.out.join(name),
            _ => a.out.clone(),
        })
        .collect();
    // Before anything is read: no output is an input, and no two inputs land on one output.
    let names: Vec<String> = inputs.iter().map(|i| format!("the output of {}", i.display())).collect();
    let outs: Vec<(&str, &Path)> = names.iter().map(|n| n.as_str()).zip(outputs.iter().map(|o| o.as_path())).collect();
    guard_outputs(&inputs.iter().map(|f| f.as_path()).collect::<Vec<_>>(), &outs)?;
    if to_folder {
        std::fs::create_dir_all(&a.out).with_context(|| format!("{}: cannot create the folder", a.out.display()))?;
    }
    for (input, out) in inputs.iter().zip(&outputs) {
        let c = a.correction(input)?;
        correct_one(input, out, &c, a.force_reapply)?;
    }
    Ok(())
}

/// Corrects one line. A GSF input is corrected in its own file (only the beam arrays and
/// APPLIED_MRU_HEADING change): streamed into a GSF output (`gsf::correct_file`, memory
/// bounded whatever the file's size), in memory for a .csv output, which holds the line.
pub(super) fn correct_one(input: &Path, out: &Path, c: &Correction, force_reapply: bool) -> Result<()> {
    let (in_fmt, out_fmt) = (format_or_bail(input)?, format_or_bail(out)?);
    let gsf_note = |applied: f64, total: f64| {
        format!("α = {applied:+.2}° (rounded to the 0.01° of APPLIED_MRU_HEADING, which now says {total:+.2}°)")
    };
    let (valid_beams, pings, note) = if (in_fmt, out_fmt) == (Format::Gsf, Format::Gsf) {
        let size = std::fs::metadata(input).map(|m| m.len()).unwrap_or(0);
        let pb = byte_progress_bar(size, "correcting");
        let r = gsf::correct_file(input, out, c, force_reapply, &|done, total| {
            pb.set_length(total);
            pb.set_position(done);
        });
        pb.finish_and_clear();
        let r = r?;
        warn_all(&r.reader_warnings);
        warn_all(&r.warnings);
        (r.valid_beams, r.pings, gsf_note(r.alpha_applied_deg, r.alpha_total_deg))
    } else if in_fmt == Format::Gsf {
        let (file, _) = read_gsf_line(input)?;
        let r = gsf::correct(&file, c, force_reapply)?;
        // The text output carries what was applied, so that the guard holds through it.
        let line = Line { applied_alpha_deg: r.alpha_total_deg, ..r.line };
        write_line(out, &line)?;
        let r = gsf::CorrectedFile { line, ..r };
        (r.line.valid_beam_count(), r.line.ping_count(), gsf_note(r.alpha_applied_deg, r.alpha_total_deg))
    } else {
        let read = source::read_line(input)?;
        warn_all(&read.warnings);
        let line = read.line;
        if line.applied_alpha_deg != 0.0 && !force_reapply {
            bail!(
                "{}: applied_mru_heading_deg {}: an MRU heading offset has already been applied to this line's beams; \
                 applying {}° as well needs --force-reapply (the line then records the sum)",
                input.display(),
                line.applied_alpha_deg,
                c.alpha_deg
            );
        }
        let applied = line.applied_alpha_deg + c.alpha_deg;
        let fixed = correct::correct_line(&line, c).with_context(|| input.display().to_string())?;
        let fixed = Line { applied_alpha_deg: applied, ..fixed };
        write_line_with(out, &fixed, read.depth_corrector_m.as_deref())?;
        (fixed.valid_beam_count(), fixed.ping_count(), format!("α = {}°", c.alpha_deg))
    };
    let note = if c.roll_scale != 0.0 || c.latency_s != 0.0 {
        format!("{note}, roll scale {}, latency {} s", c.roll_scale, c.latency_s)
    } else {
        note
    };
    say!("corrected {valid_beams} beams of {pings} pings of {} with {note} → {}", input.display(), out.display());
    Ok(())
}

/// Reads the lines of files and folders, each named by its path.
pub(super) fn read_lines(paths: &[PathBuf]) -> Result<Vec<Line>> {
    let watch = BarWatch::new();
    let lines = pipeline::read_lines(paths, &watch);
    watch.bar.finish_and_clear();
    Ok(lines?)
}

/// The α (and standard error, with its degrees of freedom where the file says them) of an
/// estimate written by `estimate --json`, and the lever arm it used.
pub(super) fn read_estimate_json(path: &Path) -> Result<(f64, Option<StandardError>, Option<[f64; 3]>)> {
    let text = std::fs::read_to_string(path).with_context(|| format!("{}: cannot read", path.display()))?;
    let v: serde_json::Value = serde_json::from_str(&text).with_context(|| format!("{}: not JSON", path.display()))?;
    let alpha = v
        .get("alpha_deg")
        .and_then(|x| x.as_f64())
        .with_context(|| format!("{}: no number `alpha_deg` (is it the output of estimate --json?)", path.display()))?;
    let dof = v.get("alpha_stderr_dof").and_then(|x| x.as_f64()).unwrap_or(f64::INFINITY);
    let se = v
        .get("alpha_stderr_deg")
        .and_then(|x| x.as_f64())
        .filter(|x| x.is_finite())
        .map(|value| StandardError { value, dof });
    let lever = v.get("lever_arm_m").and_then(|x| serde_json::from_value::<[f64; 3]>(x.clone()).ok());
    Ok((alpha, se, lever))
}

pub(super) fn inject_cmd(a: &InjectArgs) -> Result<()> {
    guard_outputs(&[&a.file], &[("--out", &a.out)])?;
    let (in_fmt, out_fmt) = (format_or_bail(&a.file)?, format_or_bail(&a.out)?);
    let line = if in_fmt == Format::Gsf {
        let (file, _) = read_gsf_line(&a.file)?;
        let (bytes, line) = gsf::inject(&file, a.alpha_deg, a.lever)?;
        if out_fmt == Format::Gsf {
            write_bytes(&a.out, &bytes)?;
        } else {
            write_line(&a.out, &line)?;
        }
        line
    } else {
        if out_fmt == Format::Gsf && in_fmt == Format::Text {
            bail!("{}: a GSF output needs a GSF or Kongsberg input (simulate writes new GSF lines)", a.out.display());
        }
        let read = source::read_line(&a.file)?;
        warn_all(&read.warnings);
        let turned =
            sim::inject_line(&read.line, a.alpha_deg, a.lever).with_context(|| a.file.display().to_string())?;
        write_line_with(&a.out, &turned, read.depth_corrector_m.as_deref())?;
        turned
    };
    say!(
        "injected α = {}° into {} beams of {} pings of {} (lever arm {:?} m) → {}",
        a.alpha_deg,
        line.valid_beam_count(),
        line.ping_count(),
        a.file.display(),
        line.lever_arm_m,
        a.out.display()
    );
    Ok(())
}
