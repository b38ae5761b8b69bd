//! What an estimate is asked for, and how it fails: the candidate grid of α (degrees), the
//! lever arm to re-georeference with, the wavelet and level of the detrending (eq. 11–12),
//! the bootstrap, the metric each candidate is judged by, and the memory bound of a window.

use crate::engine::EngineError;
use crate::wavelet::Wavelet;
use serde::{Deserialize, Serialize};

/// The settings of an estimate: the one struct of them. A partial file holds it as its
/// `config` (serde), so a merge can tell partials computed with other settings; what only a
/// run uses (the metric, the window's memory bound) is not written.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EstimateConfig {
    /// The candidate grid of α, degrees: written `alpha_range_deg: [min, max, step]`.
    #[serde(rename = "alpha_range_deg")]
    pub alpha: CandidateRange,
    /// Lever arm to re-georeference with; None: the one each line says its sonar applied.
    pub lever_arm_m: Option<[f64; 3]>,
    /// Written by its pywt name (`db4`).
    pub wavelet: Wavelet,
    /// Wavelet level; None: from eq. 11–12.
    pub level: Option<usize>,
    pub min_coverage: f64,
    pub max_iterations: usize,
    pub tolerance_deg: f64,
    pub bootstrap_replicates: usize,
    pub seed: u64,
    pub significance_z: f64,
    /// Not written: a partial holds least-squares moments.
    #[serde(skip)]
    pub metric: Metric,
    /// About how many beams a window of a long line holds (window.rs): the bound on memory.
    /// Not written: it changes how a line is read, not its partial.
    #[serde(skip, default = "default_window_beams")]
    pub window_beams: usize,
}

/// The candidates of α, degrees: min, min + step, …, max.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(from = "[f64; 3]", into = "[f64; 3]")]
pub struct CandidateRange {
    pub min_deg: f64,
    pub max_deg: f64,
    pub step_deg: f64,
}

impl From<[f64; 3]> for CandidateRange {
    fn from([min_deg, max_deg, step_deg]: [f64; 3]) -> Self {
        CandidateRange { min_deg, max_deg, step_deg }
    }
}

impl From<CandidateRange> for [f64; 3] {
    fn from(r: CandidateRange) -> Self {
        [r.min_deg, r.max_deg, r.step_deg]
    }
}

fn default_window_beams() -> usize {
    EstimateConfig::default().window_beams
}

/// A setting out of what an estimate takes (the command line's bounds; a partial file's
/// `config` is input and held to them).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SettingError {
    #[error("config: alpha_range_deg {range:?} is not MIN < MAX within ±45° with at most 10⁶ candidates")]
    AlphaRange { range: [f64; 3] },
    /// `setting` does not hold `rule` (`level`: `1 to 20`, …).
    #[error("config: {setting} ({rule}) does not hold")]
    Setting { setting: &'static str, rule: &'static str },
    #[error("config: lever_arm_m {lever_arm_m:?} is not finite")]
    LeverArm { lever_arm_m: [f64; 3] },
}

impl EstimateConfig {
    /// Every setting within what an estimate takes from the command line.
    pub fn check(&self) -> Result<(), SettingError> {
        let CandidateRange { min_deg: min, max_deg: max, step_deg: step } = self.alpha;
        if !(step > 0.0 && max > min && min >= -45.0 && max <= 45.0 && (max - min) / step <= 1e6) {
            return Err(SettingError::AlphaRange { range: self.alpha.into() });
        }
        let checks: [(&'static str, &'static str, bool); 6] = [
            ("level", "1 to 20", self.level.is_none_or(|l| (1..=20).contains(&l))),
            ("min_coverage", "above 0, at most 1", self.min_coverage > 0.0 && self.min_coverage <= 1.0),
            ("max_iterations", "1 to 100", (1..=100).contains(&self.max_iterations)),
            ("tolerance_deg", "above 0", self.tolerance_deg > 0.0 && self.tolerance_deg.is_finite()),
            ("bootstrap_replicates", "10 to 100000", (10..=100_000).contains(&self.bootstrap_replicates)),
            ("significance_z", "above 0", self.significance_z > 0.0 && self.significance_z.is_finite()),
        ];
        if let Some(&(setting, rule, _)) = checks.iter().find(|(_, _, ok)| !ok) {
            return Err(SettingError::Setting { setting, rule });
        }
        if let Some(lever_arm_m) = self.lever_arm_m.filter(|l| !l.iter().all(|v| v.is_finite())) {
            return Err(SettingError::LeverArm { lever_arm_m });
        }
        Ok(())
    }

    /// The first setting written in a partial that differs between `self` and `other`, with
    /// both values (shortened): for the error that refuses to merge them.
    pub fn difference(&self, other: &EstimateConfig) -> Option<String> {
        let (a, b) = (serde_json::to_value(self).ok()?, serde_json::to_value(other).ok()?);
        let (a, b) = (a.as_object()?, b.as_object()?);
        a.iter().find(|(k, v)| b.get(*k) != Some(v)).map(|(k, v)| {
            let theirs = b.get(k).unwrap_or(&serde_json::Value::Null).to_string();
            let (k, v, theirs) =
                (crate::io::shorten(k), crate::io::shorten(&v.to_string()), crate::io::shorten(&theirs));
            format!("{k}: {v} against {theirs}")
        })
    }
}

/// The regression each candidate is judged by.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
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
            alpha: CandidateRange { min_deg: -5.0, max_deg: 5.0, step_deg: 0.01 },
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
        let CandidateRange { min_deg, max_deg, step_deg } = self.alpha;
        let n = ((max_deg - min_deg) / step_deg + 1e-9).floor() as usize + 1;
        (0..n).map(|i| min_deg + i as f64 * step_deg).collect()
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
    #[error("{}{beams} beams have a depth trend to detrend against, fewer than the {needed} an estimate needs (is the swath too narrow or the line too short?)", if line.is_empty() { String::new() } else { format!("{line}: ") })]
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
    if !(cfg.alpha.step_deg > 0.0) || !(cfg.alpha.max_deg > cfg.alpha.min_deg) {
        return Err(EstimateError::BadRange {
            min: cfg.alpha.min_deg,
            max: cfg.alpha.max_deg,
            step: cfg.alpha.step_deg,
        });
    }
    Ok(())
}
