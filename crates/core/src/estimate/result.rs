//! What an estimate reports, per line and pooled, and how it is made from what either path
//! (combine.rs, per_beam.rs) found once α̂ is known: each line's own crossing and whether it
//! can tell (identify.rs), the lines' agreement (between_lines.rs), the §2.2 diagnosis from
//! the main line's spectra, and the slopes and residuals before and after the correction.

use super::between_lines::{group_line_estimates, BetweenLines};
use super::coherence::{self, CoherenceSums};
use super::config::{EstimateConfig, EstimateError, Metric};
use super::identify::{self, Identifiability, LineMotion};
use super::interval::StandardError;
use super::probe::{CrossingFit, ProbeBlocks};
use super::regression::Regression;
use crate::screen::Screened;
use crate::spectrum::{self, Diagnosis, SpectralEvidence};
use serde::Serialize;

#[derive(Debug, Clone, Serialize)]
pub struct LineEstimate {
    pub file: String,
    pub pings: usize,
    pub beams_used: usize,
    pub alpha_deg: Option<f64>,
    /// The two below made one (the jackknife where it exceeds the bootstrap beyond chance,
    /// the two pooled otherwise: interval.rs), times the coherence factor.
    pub alpha_stderr_deg: Option<f64>,
    pub alpha_stderr_bootstrap_deg: Option<f64>,
    /// Delete-one-segment jackknife over eighths of the line.
    pub alpha_stderr_segments_deg: Option<f64>,
    /// Degrees of freedom of `alpha_stderr_deg` (interval.rs).
    pub alpha_stderr_dof: Option<f64>,
    /// α ± t₀.₉₇₅(ν)·σ.
    pub alpha_interval_95_deg: Option<[f64; 2]>,
    /// The factor `alpha_stderr_deg` carries for a coincidence of terrain and motion that
    /// the bootstrap and the segments do not see (coherence.rs); 1 where there is none.
    pub alpha_stderr_coherence_factor: f64,
    /// That third standard error itself (coherence.rs), whether or not it counted.
    pub alpha_stderr_coherence_deg: Option<f64>,
    /// Whether this line alone determines α, and why not (identify.rs).
    #[serde(flatten)]
    pub identifiability: Identifiability,
    /// Beams set aside as impossible (screen.rs).
    pub beams_set_aside: usize,
}

#[derive(Debug, Clone, Serialize)]
pub struct Estimate {
    /// α̂, degrees; NaN (null in JSON) where the slope does not cross zero.
    pub alpha_deg: f64,
    /// The block bootstrap's and the segments' standard errors made one (interval.rs), times
    /// the coherence factor (coherence.rs) and the Birge ratio of the lines where they exceed 1.
    pub alpha_stderr_deg: f64,
    pub alpha_stderr_bootstrap_deg: Option<f64>,
    pub alpha_stderr_segments_deg: Option<f64>,
    /// Those two made one (interval.rs), before the coherence factor and the Birge ratio.
    pub alpha_stderr_resampling_deg: Option<f64>,
    /// Degrees of freedom of `alpha_stderr_deg`: the segments' less one where the jackknife
    /// is kept, the blocks' less one where the two are pooled, at most the lines' less one
    /// where the Birge ratio scales it (interval.rs).
    pub alpha_stderr_dof: f64,
    /// α ± t₀.₉₇₅(ν)·σ, the 95% interval; null where there is no crossing.
    pub alpha_interval_95_deg: Option<[f64; 2]>,
    /// The factor `alpha_stderr_deg` carries for a coincidence of terrain and motion that
    /// the bootstrap and the segments do not see (coherence.rs), all lines' sums pooled.
    pub alpha_stderr_coherence_factor: f64,
    /// That third standard error itself, whether or not it counted.
    pub alpha_stderr_coherence_deg: Option<f64>,
    /// The lines' agreement with one α (two identifiable lines or more).
    pub between_lines: Option<BetweenLines>,
    /// α̂ / standard error.
    pub alpha_z: f64,
    /// Identifiable, and |z| above `significance_z`.
    pub misalignment_significant: bool,
    /// Whether the lines determine α, and why not (identify.rs).
    pub identifiable: bool,
    pub why: Vec<String>,
    /// d(slope on tanθ·sin p′)/dα at the crossing, per radian: −1 for a misalignment (eq. 16).
    pub slope_gain_per_rad: f64,
    pub diagnosis: Diagnosis,
    /// Partial slopes of ε (fraction of depth) on tanθ·sin p′ and tanθ·sin r′, before (α = 0)
    /// and after (α = α̂) the correction, with their bootstrap standard errors.
    pub slope_pitch_before: f64,
    pub slope_pitch_after: f64,
    pub slope_roll_before: f64,
    pub slope_roll_after: f64,
    pub slope_pitch_before_stderr: f64,
    pub slope_pitch_after_stderr: f64,
    pub residual_period_s: Option<f64>,
    pub roll_period_s: Option<f64>,
    pub pitch_period_s: Option<f64>,
    pub spectral_evidence: SpectralEvidence,
    pub wavelet: String,
    pub wavelet_levels: usize,
    /// The highest frequency the trend keeps, (f_s/2)/2ⁿ (eq. 12).
    pub trend_max_frequency_hz: f64,
    pub lowest_attitude_frequency_hz: f64,
    pub iterations: usize,
    /// α̂ after each iteration.
    pub alpha_history_deg: Vec<f64>,
    pub candidates: usize,
    pub alpha_range_deg: [f64; 3],
    pub beams_used: usize,
    /// Beams set aside as impossible before detrending (screen.rs), all lines.
    pub beams_set_aside: usize,
    pub pings: usize,
    pub lever_arm_m: [f64; 3],
    pub bootstrap_replicates: usize,
    pub bootstrap_block_pings: usize,
    pub residual_rms_before_pct: f64,
    pub residual_rms_after_pct: f64,
    pub lines: Vec<LineEstimate>,
    /// Lines grouped by their own α (was the MRU re-mounted?).
    pub groups: crate::groups::Grouping,
    /// What a user should know: values set aside, lines given twice.
    pub warnings: Vec<String>,
    pub metric: Metric,
    pub backend: String,
    pub elapsed_s: f64,
    /// Peak resident memory of the process, MiB, where the platform tells (Linux).
    pub peak_resident_mib: Option<f64>,
}

/// The peak resident memory of this process so far, MiB (Linux: VmHWM).
pub fn peak_resident_mib() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib / 1024.0)
}

/// What the combination keeps of each line.
pub(super) struct LineMeta {
    pub(super) name: String,
    pub(super) pings: usize,
    pub(super) beams_used: usize,
    pub(super) block_pings: usize,
    pub(super) iterations: usize,
    pub(super) lever_arm_m: [f64; 3],
    pub(super) motion: LineMotion,
    pub(super) screened: Screened,
}

/// What an estimate rests on once α̂ is found, by either path: the per-block sums at the
/// probes, the lines, the main line's spectra (mid-outer residual, roll, pitch) and
/// detrending, and the run's particulars.
pub(super) struct EstimateParts<'s> {
    /// The crossing; 0 where there is none (then `no_crossing` says why).
    pub(super) alpha_hat: f64,
    pub(super) no_crossing: Option<String>,
    pub(super) probes: ProbeBlocks,
    pub(super) lines: Vec<LineMeta>,
    /// Per line, what a coincidence of terrain and motion does (coherence.rs).
    pub(super) coherence: Vec<CoherenceSums>,
    pub(super) spectra: [&'s spectrum::Spectrum; 3],
    pub(super) wavelet_levels: usize,
    pub(super) trend_max_hz: f64,
    pub(super) lowest_attitude_hz: f64,
    pub(super) alpha_history_deg: Vec<f64>,
    pub(super) candidates: usize,
    pub(super) backend: String,
    /// Warnings from the combination (duplicate lines).
    pub(super) warnings: Vec<String>,
    pub(super) start: std::time::Instant,
}

impl EstimateParts<'_> {
    /// The bootstrap and the segments' jackknife, the per-line estimates and whether each
    /// line can tell, the lines' agreement, the diagnosis, and the estimate.
    pub(super) fn finish(self, cfg: &EstimateConfig) -> Result<Estimate, EstimateError> {
        let sum = self.probes.summarise(cfg);
        let meta = &self.lines;
        // The bootstrap's and the segments' made one (interval.rs), the coherence's where it
        // exceeds that beyond its gate (coherence.rs), and the factor the last made.
        let kept = |f: &CrossingFit, c: Option<&CoherenceSums>| {
            let se = f.standard_error();
            let independent = match (c, f.stderr_bootstrap) {
                (Some(c), Some(boot)) => c.independent_stderr(boot),
                _ => f64::NAN,
            };
            let factor = se.map_or(1.0, |s| coherence::factor(s.value, independent));
            let scaled = se.map(|s| StandardError { value: s.value * factor, ..s });
            (scaled, factor, Some(independent).filter(|v| v.is_finite()), se.map(|s| s.value))
        };
        let lines_out: Vec<LineEstimate> = meta
            .iter()
            .zip(&sum.per_line)
            .enumerate()
            .map(|(i, (m, f))| {
                let (se, factor, independent, _) = kept(f, self.coherence.get(i));
                let mut why = m.motion.reasons();
                match f.alpha {
                    Some(_) => {
                        why.extend(identify::fit_reasons(f.gain, f.signature_rms, se.map_or(f64::NAN, |s| s.value)))
                    }
                    None => why.push("its own regression is singular at the crossing".to_string()),
                }
                LineEstimate {
                    file: m.name.clone(),
                    pings: m.pings,
                    beams_used: m.beams_used,
                    alpha_deg: f.alpha,
                    alpha_stderr_deg: se.map(|s| s.value),
                    alpha_stderr_bootstrap_deg: f.stderr_bootstrap,
                    alpha_stderr_segments_deg: f.stderr_segments,
                    alpha_stderr_dof: se.map(|s| s.dof),
                    alpha_interval_95_deg: f.alpha.zip(se).map(|(a, s)| s.interval_95(a)),
                    alpha_stderr_coherence_factor: factor,
                    alpha_stderr_coherence_deg: independent,
                    identifiability: Identifiability::from_reasons(why),
                    beams_set_aside: m.screened.beams(),
                }
            })
            .collect();
        let between = BetweenLines::of(&lines_out);

        // The pooled estimate can tell where some line's motion and length allow it and the
        // pooled fit behaves.
        let mut why: Vec<String> = self.no_crossing.iter().cloned().collect();
        if !lines_out.is_empty() && meta.iter().all(|m| !m.motion.reasons().is_empty()) {
            let main = (0..meta.len()).max_by_key(|&i| meta[i].pings).unwrap_or(0);
            why.extend(meta[main].motion.reasons());
        }
        let mut pooled_coherence = CoherenceSums::default();
        for c in &self.coherence {
            pooled_coherence += *c;
        }
        let (pooled, pooled_factor, pooled_independent, pooled_resampling) = kept(&sum.pooled, Some(&pooled_coherence));
        let pooled = pooled.map(|s| match &between {
            Some(b) => s.scaled_by_birge(b.birge_ratio, b.dof),
            None => s,
        });
        let pooled_se = pooled.map_or(f64::NAN, |s| s.value);
        if self.no_crossing.is_none() {
            match sum.all {
                Some(_) => why.extend(identify::fit_reasons(sum.pooled.gain, sum.pooled.signature_rms, pooled_se)),
                None => why.push("the pooled regression is singular at the crossing".to_string()),
            }
        }
        let identifiability = Identifiability::from_reasons(why);
        let crossed = self.no_crossing.is_none();
        let (alpha_deg, alpha_se) = if crossed { (self.alpha_hat, pooled_se) } else { (f64::NAN, f64::NAN) };

        let mut warnings = self.warnings;
        warnings.extend(meta.iter().filter_map(|m| m.screened.describe(&m.name)));
        // Diagnosis: the mid-outer residual series at α = 0, port and starboard folded together.
        let [residual_spec, roll_spec, pitch_spec] = self.spectra;
        let (diagnosis, evidence) = spectrum::diagnose(residual_spec, roll_spec, pitch_spec, 100.0);
        let z = alpha_deg / alpha_se;
        let grouped: Vec<LineEstimate> = lines_out
            .iter()
            .map(|l| {
                let own = l.identifiability.identifiable;
                LineEstimate {
                    alpha_deg: l.alpha_deg.filter(|_| own),
                    alpha_stderr_deg: l.alpha_stderr_deg.filter(|_| own),
                    alpha_interval_95_deg: l.alpha_interval_95_deg.filter(|_| own),
                    ..l.clone()
                }
            })
            .collect();
        let groups = group_line_estimates(&grouped, cfg.significance_z);
        let nan = Regression {
            slope_pitch: f64::NAN,
            slope_roll: f64::NAN,
            intercept: f64::NAN,
            slope_pitch_ols_stderr: f64::NAN,
            residual_rms: f64::NAN,
        };
        let all = sum.all.unwrap_or([nan; 4]);
        let after = if crossed { all[1] } else { nan };
        Ok(Estimate {
            alpha_deg,
            alpha_stderr_deg: alpha_se,
            alpha_stderr_bootstrap_deg: if crossed { sum.pooled.stderr_bootstrap } else { None },
            alpha_stderr_segments_deg: if crossed { sum.pooled.stderr_segments } else { None },
            alpha_stderr_resampling_deg: pooled_resampling.filter(|_| crossed),
            alpha_stderr_dof: pooled.map_or(f64::NAN, |s| s.dof),
            alpha_stderr_coherence_factor: pooled_factor,
            alpha_stderr_coherence_deg: if crossed { pooled_independent } else { None },
            alpha_interval_95_deg: pooled.filter(|_| crossed).map(|s| s.interval_95(alpha_deg)),
            between_lines: between,
            alpha_z: z,
            misalignment_significant: identifiability.identifiable && z.abs() > cfg.significance_z,
            identifiable: identifiability.identifiable,
            why: identifiability.why,
            slope_gain_per_rad: if crossed { sum.pooled.gain } else { f64::NAN },
            diagnosis,
            slope_pitch_before: all[0].slope_pitch,
            slope_pitch_after: after.slope_pitch,
            slope_roll_before: all[0].slope_roll,
            slope_roll_after: after.slope_roll,
            slope_pitch_before_stderr: sum.before_se,
            slope_pitch_after_stderr: if crossed { sum.after_se } else { f64::NAN },
            residual_period_s: evidence.residual_period_s,
            roll_period_s: evidence.roll_period_s,
            pitch_period_s: evidence.pitch_period_s,
            spectral_evidence: evidence,
            wavelet: cfg.wavelet.name().to_string(),
            wavelet_levels: self.wavelet_levels,
            trend_max_frequency_hz: self.trend_max_hz,
            lowest_attitude_frequency_hz: self.lowest_attitude_hz,
            iterations: meta.iter().map(|p| p.iterations).max().unwrap_or(0),
            alpha_history_deg: self.alpha_history_deg,
            candidates: self.candidates,
            alpha_range_deg: cfg.alpha.into(),
            beams_used: meta.iter().map(|p| p.beams_used).sum(),
            beams_set_aside: meta.iter().map(|p| p.screened.beams()).sum(),
            pings: meta.iter().map(|p| p.pings).sum(),
            lever_arm_m: meta[0].lever_arm_m,
            bootstrap_replicates: cfg.bootstrap_replicates,
            bootstrap_block_pings: meta.iter().map(|p| p.block_pings).max().unwrap_or(0),
            residual_rms_before_pct: 100.0 * all[0].residual_rms,
            residual_rms_after_pct: 100.0 * after.residual_rms,
            lines: lines_out,
            groups,
            warnings,
            metric: cfg.metric,
            backend: self.backend,
            elapsed_s: self.start.elapsed().as_secs_f64(),
            peak_resident_mib: peak_resident_mib(),
        })
    }
}
