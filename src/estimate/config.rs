//! What an estimate is asked for, and how it fails: the candidate grid of α (degrees), the
//! lever arm to re-georeference with, the wavelet and level of the detrending (eq. 11–12),
//! the bootstrap, the metric each candidate is judged by, and the memory bound of a window.

use crate::engine::EngineError;
use crate::wavelet::Wavelet;
use serde::Serialize;

#[derive(Debug, Clone)]
pub struct EstimateConfig {
    pub alpha_min_deg: f64,
    pub alpha_max_deg: f64,
    pub alpha_step_deg: f64,
    /// Lever arm to re-georeference with; None: the one each line says its sonar applied.
    pub lever_arm_m: Option<[f64; 3]>,
    pub wavelet: Wavelet,
    /// Wavelet level; None: from eq. 11–12.
    pub level: Option<usize>,
    pub min_coverage: f64,
    pub max_iterations: usize,
    pub tolerance_deg: f64,
    pub bootstrap_replicates: usize,
    pub seed: u64,
    pub significance_z: f64,
    pub metric: Metric,
    /// About how many beams a window of a long line holds (window.rs): the bound on memory.
    pub window_beams: usize,
}

/// The regression each candidate is judged by.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Metric {
    /// Ordinary least squares.
    #[default]
    Ls,
    /// Huber regression by iteratively reweighted least squares ([`crate::estimate::robust`]).
    Robust,
}

impl Default for EstimateConfig {
    fn default() -> Self {
        Self {
            alpha_min_deg: -5.0,
            alpha_max_deg: 5.0,
            alpha_step_deg: 0.01,
            lever_arm_m: None,
            wavelet: Wavelet::Db4,
            level: None,
            min_coverage: 0.5,
            max_iterations: 10,
            tolerance_deg: 0.001,
            bootstrap_replicates: 500,
            seed: 1,
            significance_z: 3.0,
            metric: Metric::Ls,
            window_beams: 1 << 20,
        }
    }
}

impl EstimateConfig {
    /// The candidate grid, degrees: min, min + step, …, max (max included within 1e-9).
    pub fn candidates_deg(&self) -> Vec<f64> {
        let n = ((self.alpha_max_deg - self.alpha_min_deg) / self.alpha_step_deg + 1e-9).floor() as usize + 1;
        (0..n).map(|i| self.alpha_min_deg + i as f64 * self.alpha_step_deg).collect()
    }
}

#[derive(Debug, thiserror::Error)]
pub enum EstimateError {
    #[error("line {line}: {message}")]
    BadLine { line: String, message: String },
    #[error("the candidate range is empty or not increasing (min {min}°, max {max}°, step {step}°)")]
    BadRange { min: f64, max: f64, step: f64 },
    #[error("the slope on tanθ·sin p′ does not cross zero between {min}° and {max}°, and its trend crosses at about {at:.1}°: widen --alpha-range to include it")]
    NoCrossing { min: f64, max: f64, at: f64 },
    /// A line's arrays disagree in length: a reader or a caller built it wrong.
    #[error("line {line}: {source}")]
    Shape {
        line: String,
        #[source]
        source: crate::survey::ShapeError,
    },
    #[error("no usable beams: no lines")]
    NoLines,
    /// Fewer than `needed` beams have a depth trend to detrend against (`line` empty for the
    /// lines together).
    #[error("no usable beams: {}{beams} beams have a trend (is the swath too narrow or the line too short?)", if line.is_empty() { String::new() } else { format!("{line}: ") })]
    TooFewTrendBeams { line: String, beams: usize, needed: usize },
    /// The passes over a survey's partials saw different lines.
    #[error("no usable beams: the partials changed between passes")]
    PartialsChanged,
    /// The joint regression's normal matrix cannot be inverted.
    #[error("no usable beams: the joint regression is singular (too few beams or pings?)")]
    Singular,
    /// The lines cannot determine the parameters at all (a singular regression): an answer,
    /// not a failure; each reason a sentence.
    #[error("these lines cannot tell: {}", why.join("; "))]
    CannotTell { why: Vec<String> },
    #[error(transparent)]
    Engine(#[from] EngineError),
    /// Reading a line's file failed (the error names the file, record and field).
    #[error(transparent)]
    Source(#[from] crate::io::gsf::GsfError),
    /// A GSF file streamed twice read differently the second time.
    #[error("{line}: the file changed between two reads (a processing parameters record after the first ping)")]
    FileChanged { line: String },
    /// The temporary file that keeps a survey's line partials between passes failed.
    #[error("the temporary file of line partials: {0}")]
    Spill(#[source] bincode::Error),
}

/// Progress callback: (what, done, total).
pub type Progress<'a> = &'a (dyn Fn(&str, usize, usize) + Sync);

pub(super) fn check_range(cfg: &EstimateConfig) -> Result<(), EstimateError> {
    if !(cfg.alpha_step_deg > 0.0) || !(cfg.alpha_max_deg > cfg.alpha_min_deg) {
        return Err(EstimateError::BadRange {
            min: cfg.alpha_min_deg,
            max: cfg.alpha_max_deg,
            step: cfg.alpha_step_deg,
        });
    }
    Ok(())
}
