//! The survey estimate: paths and a configuration in, an estimate out. What `mrualign
//! estimate` runs, as a library function ([`estimate_survey`]); the command line parses,
//! prints and draws progress around it.
//!
//! The stages (ARCHITECTURE.md): line sources (`io::source`) → lines → per-line partials
//! (`estimate::line_partial_*`: the per-ping moments, the one boundary that is serialised) →
//! combination (`estimate::combine_from`) → the survey's estimate. For least squares a survey
//! is reduced one line at a time: read, reduced to its partial, spilled to disk, let go, so
//! memory holds one line (or one window of a long one) and the combination's per-block sums,
//! whatever the number of lines (tests/suite/survey_memory.rs). The robust metric and the
//! joint model weigh every beam against a fit to all the lines, so their lines are read
//! together.

use crate::engine::Engine;
use crate::estimate::{self, window::GsfSource, Estimate, EstimateConfig, EstimateError, LinePartial, Metric};
use crate::io::source::{self, SourceError};
use crate::joint::{self, JointConfig, JointEstimate};
use crate::partial;
use crate::survey::Line;
use std::path::{Path, PathBuf};

/// What is estimated, and how the lines are read.
#[derive(Debug, Clone)]
pub struct SurveyConfig {
    pub model: Model,
    /// Read every GSF line from its file for each pass, whatever its size (else only files
    /// over [`source::IN_MEMORY_GSF_BYTES`] are).
    pub stream: bool,
    /// Also write the lines' partials here (least squares only), for `merge`.
    pub partial: Option<PathBuf>,
}

/// α alone (least squares or the robust metric, as `EstimateConfig::metric` says), or the
/// joint model.
#[derive(Debug, Clone)]
pub enum Model {
    Alpha(EstimateConfig),
    Joint(JointConfig),
}

/// The survey's estimate.
#[derive(Debug)]
pub enum SurveyEstimate {
    Alpha(Box<Estimate>),
    Joint(Box<JointEstimate>),
    /// The lines cannot tell at all (no line long or wide enough to detrend; a joint
    /// regression singular from the start): an answer of the model asked for, each reason a
    /// sentence.
    CannotTell {
        why: Vec<String>,
    },
}

/// What a caller is told while a survey is estimated: progress, and what the readers found.
pub trait Watch: Sync {
    /// `done` of `total` steps of `what`.
    fn progress(&self, what: &str, done: usize, total: usize);
    /// A finding that does not stop the estimate (values set aside, records skipped).
    fn warn(&self, message: &str);
}

/// A [`Watch`] that says nothing.
pub struct Quiet;

impl Watch for Quiet {
    fn progress(&self, _: &str, _: usize, _: usize) {}
    fn warn(&self, _: &str) {}
}

#[derive(Debug, thiserror::Error)]
pub enum SurveyError {
    #[error(transparent)]
    Source(#[from] SourceError),
    /// The estimate of `lines` (a file, or the first files and how many) failed.
    #[error("{lines}")]
    Estimate {
        lines: String,
        #[source]
        source: Box<EstimateError>,
    },
    #[error(transparent)]
    Partial(#[from] partial::PartialError),
    #[error("--partial holds least-squares moments: it does not go with --metric robust or --joint")]
    PartialOfWeighedFit,
}

/// Estimates the survey of `paths` (files, or folders of them) on `engine`.
pub fn estimate_survey(
    paths: &[PathBuf],
    cfg: &SurveyConfig,
    engine: &dyn Engine,
    watch: &dyn Watch,
) -> Result<SurveyEstimate, SurveyError> {
    let progress = |what: &str, done: usize, total: usize| watch.progress(what, done, total);
    match &cfg.model {
        Model::Joint(jcfg) => {
            let lines = lines_weighed_together(paths, cfg, watch)?;
            answer(joint::estimate_joint(&lines, jcfg, engine, &progress), paths, |e| {
                SurveyEstimate::Joint(Box::new(e))
            })
        }
        Model::Alpha(ecfg) if ecfg.metric == Metric::Robust => {
            let lines = lines_weighed_together(paths, cfg, watch)?;
            answer(estimate::estimate(&lines, ecfg, engine, &progress), paths, |e| SurveyEstimate::Alpha(Box::new(e)))
        }
        Model::Alpha(ecfg) => least_squares(paths, ecfg, cfg, engine, watch),
    }
}

/// The lines of a fit that weighs every beam against a fit to all of them (the robust
/// metric, the joint model): read together, and no partial of one line can hold them.
fn lines_weighed_together(paths: &[PathBuf], cfg: &SurveyConfig, watch: &dyn Watch) -> Result<Vec<Line>, SurveyError> {
    if cfg.partial.is_some() {
        return Err(SurveyError::PartialOfWeighedFit);
    }
    Ok(read_lines(paths, watch)?)
}

/// An estimate of the lines of `paths` as the survey's: lines that cannot tell (a regression
/// singular from the start, too few beams with a trend) are an answer, not a failure.
fn answer<T>(
    estimate: Result<T, EstimateError>,
    paths: &[PathBuf],
    survey: impl FnOnce(T) -> SurveyEstimate,
) -> Result<SurveyEstimate, SurveyError> {
    match estimate {
        Ok(e) => Ok(survey(e)),
        Err(EstimateError::CannotTell { why }) => Ok(SurveyEstimate::CannotTell { why }),
        Err(e @ EstimateError::TooFewTrendBeams { .. }) => Ok(SurveyEstimate::CannotTell { why: vec![e.to_string()] }),
        Err(source) => Err(SurveyError::Estimate { lines: these_lines(paths), source: Box::new(source) }),
    }
}

/// One line at a time: read, reduced to its partial, spilled to disk, let go. A line with
/// too few beams to detrend (too short, too narrow) is left out with a warning that names it;
/// where no line is left, the lines cannot tell.
fn least_squares(
    paths: &[PathBuf],
    ecfg: &EstimateConfig,
    cfg: &SurveyConfig,
    engine: &dyn Engine,
    watch: &dyn Watch,
) -> Result<SurveyEstimate, SurveyError> {
    let start = std::time::Instant::now();
    let ecfg = EstimateConfig { window_beams: ecfg.window_beams.max(1), ..ecfg.clone() };
    let files = source::expand(paths)?;
    let mut spill = partial::Spill::new()?;
    let mut left_out = Vec::new();
    for (k, f) in files.iter().enumerate() {
        watch.progress(&format!("estimating {}", f.display()), k, files.len());
        match line_partial(f, &ecfg, cfg.stream, engine, watch) {
            Ok(p) => spill.push(p)?,
            Err(SurveyError::Estimate { source, .. }) if matches!(*source, EstimateError::TooFewTrendBeams { .. }) => {
                if files.len() > 1 {
                    watch.warn(&format!("left out of the estimate: {source}"));
                }
                left_out.push(source.to_string());
            }
            Err(e) => return Err(e),
        }
    }
    watch.progress("estimating", files.len(), files.len());
    let partials = |visit: &mut dyn FnMut(&LinePartial)| spill.visit(visit);
    if let Some(p) = &cfg.partial {
        partial::write_from(p, &ecfg, &partials)?;
    }
    if spill.is_empty() {
        return Ok(SurveyEstimate::CannotTell { why: left_out });
    }
    estimate::combine_from(&partials, &ecfg, &engine.name(), start)
        .map(|e| SurveyEstimate::Alpha(Box::new(e)))
        .map_err(|source| SurveyError::Estimate { lines: these_lines(&files), source: Box::new(source) })
}

/// The partial of the line in `file`: streamed from the file pass by pass where it is large
/// (or `stream` asks for it), else read into memory once.
fn line_partial(
    file: &Path,
    cfg: &EstimateConfig,
    stream: bool,
    engine: &dyn Engine,
    watch: &dyn Watch,
) -> Result<LinePartial, SurveyError> {
    let name = file.display().to_string();
    let partial = if source::streamed(file, stream)? {
        let lines = GsfSource::new(file.to_path_buf());
        let p = estimate::line_partial_from(&lines, cfg, engine, &|_, _, _| {});
        lines.take_warnings().iter().for_each(|w| watch.warn(w));
        p
    } else {
        let read = source::read_line_for_estimate(file)?;
        read.warnings.iter().for_each(|w| watch.warn(w));
        let mut line = read.line;
        line.name = name.clone();
        estimate::line_partial_in_place(&mut line, cfg, engine, &|_, _, _| {})
    };
    partial.map_err(|source| SurveyError::Estimate { lines: name, source: Box::new(source) })
}

/// The lines of `paths` (files, or folders of them), each named after its file.
pub fn read_lines(paths: &[PathBuf], watch: &dyn Watch) -> Result<Vec<Line>, SourceError> {
    let files = source::expand(paths)?;
    let mut lines = Vec::with_capacity(files.len());
    for (k, f) in files.iter().enumerate() {
        watch.progress("reading", k, files.len());
        let read = source::read_line(f)?;
        read.warnings.iter().for_each(|w| watch.warn(w));
        let mut line = read.line;
        line.name = f.display().to_string();
        lines.push(line);
    }
    watch.progress("reading", files.len(), files.len());
    Ok(lines)
}

/// The lines an estimate is of, for its errors: the file, or the first ones and how many.
pub fn these_lines(files: &[PathBuf]) -> String {
    match files {
        [one] => one.display().to_string(),
        _ => {
            let first: Vec<String> = files.iter().take(3).map(|f| f.display().to_string()).collect();
            let more = if files.len() > 3 { format!(" and {} more", files.len() - 3) } else { String::new() };
            format!("the {} lines {}{more}", files.len(), first.join(", "))
        }
    }
}
