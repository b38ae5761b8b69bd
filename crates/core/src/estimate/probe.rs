//! The uncertainty of the zero crossing, from per-block regression sums at four probe
//! candidates around α̂: a block bootstrap over pings (blocks of two wave periods, so the
//! residuals' correlation from ping to ping stays inside a block) and a delete-one-segment
//! jackknife over eighths of each line, made one by interval.rs (the jackknife where it exceeds
//! the bootstrap beyond chance, the two pooled otherwise; then coherence.rs's where it exceeds
//! that, in result.rs); the slope's gain near
//! the crossing (eq. 16: −cos α ≈ −1) and the spread of the detrended signature, per line
//! and pooled.

use super::config::EstimateConfig;
use super::interval::StandardError;
use super::regression::{regress, Regression};
use crate::engine::{CandidateSums, RegressorSums};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The four candidates the bootstrap and the before/after statistics take their per-block
/// sums at: α = 0, α̂, and α̂ ± 0.2° for the slope of the crossing.
pub(super) fn probe_candidates_deg(alpha_hat: f64) -> [f64; 4] {
    let h = 0.2f64;
    [0.0, alpha_hat, alpha_hat - h, alpha_hat + h]
}

/// Per-block regression sums at the four probe candidates (α = 0, α̂, α̂ ∓ h) of every line,
/// in survey order: what the block bootstrap and the segments' jackknife of the zero crossing
/// resample.
pub(super) struct ProbeBlocks {
    pub(super) probe_deg: [f64; 4],
    /// Per block, at each probe: the regressor and candidate sums.
    pub(super) sums: Vec<[(RegressorSums, CandidateSums); 4]>,
    /// The blocks of each line.
    pub(super) line_blocks: Vec<std::ops::Range<usize>>,
}

type ProbeSums = [(RegressorSums, CandidateSums); 4];

/// What the probes' sums say of a line, or of the pooled lines: the crossing, its standard
/// errors, the slope's gain near it and the spread of the detrended signature.
#[derive(Debug, Clone, Default)]
pub(super) struct CrossingFit {
    pub(super) alpha: Option<f64>,
    pub(super) stderr_bootstrap: Option<f64>,
    pub(super) stderr_segments: Option<f64>,
    /// How many blocks the bootstrap resampled and how many segments the jackknife left out
    /// in turn (their degrees of freedom, interval.rs).
    pub(super) blocks: usize,
    pub(super) segments: usize,
    /// d(slope)/dα at the crossing, per radian (eq. 16: −cos α ≈ −1).
    pub(super) gain: f64,
    /// RMS of the detrended tanθ·sin p′.
    pub(super) signature_rms: f64,
}

impl CrossingFit {
    /// The block bootstrap's and the segments' standard errors made one (interval.rs): the
    /// bootstrap sees the noise from block to block, the segments what a stretch of terrain and
    /// motion as long as an eighth of the line can do; with the degrees of freedom it rests on.
    pub(super) fn standard_error(&self) -> Option<StandardError> {
        StandardError::of_blocks_and_segments(self.stderr_bootstrap, self.blocks, self.stderr_segments, self.segments)
    }
}

/// What [`ProbeBlocks::summarise`] gives.
pub(super) struct ProbeSummary {
    /// The regressions at the four probes over every block (None: singular).
    pub(super) all: Option<[Regression; 4]>,
    pub(super) pooled: CrossingFit,
    pub(super) before_se: f64,
    pub(super) after_se: f64,
    pub(super) per_line: Vec<CrossingFit>,
}

/// How many contiguous segments a line of `blocks` blocks is cut into for the jackknife.
pub const SEGMENTS_PER_LINE: usize = 8;

impl ProbeBlocks {
    fn total(&self, blocks: impl Iterator<Item = usize>) -> ProbeSums {
        let mut s = [(RegressorSums::default(), CandidateSums::default()); 4];
        for b in blocks {
            add_probe_sums(&mut s, &self.sums[b]);
        }
        s
    }

    /// The regressions at the four probes of sums `s`.
    fn fit_sums(s: &ProbeSums) -> Option<[Regression; 4]> {
        let out: Vec<Regression> = s.iter().filter_map(|(r, s)| regress(r, s)).collect();
        out.try_into().ok()
    }

    /// The regressions at the four probes over the given blocks.
    fn fit(&self, blocks: impl Iterator<Item = usize>) -> Option<[Regression; 4]> {
        Self::fit_sums(&self.total(blocks))
    }

    /// The zero crossing between the two bracketing probes.
    fn crossing(&self, f: &[Regression; 4]) -> f64 {
        let (b0, b1) = (f[2].slope_pitch, f[3].slope_pitch);
        self.probe_deg[2] + (self.probe_deg[3] - self.probe_deg[2]) * b0 / (b0 - b1)
    }

    /// The slope's change per radian of candidate between the bracketing probes.
    fn gain(&self, f: &[Regression; 4]) -> f64 {
        (f[3].slope_pitch - f[2].slope_pitch) / (self.probe_deg[3] - self.probe_deg[2]).to_radians()
    }

    /// Bootstrap standard deviations of the crossing and of the pitch slope before and after,
    /// resampling `blocks` with replacement.
    fn bootstrap(&self, blocks: std::ops::Range<usize>, replicates: usize, seed: u64) -> (Option<f64>, f64, f64) {
        let n = blocks.len();
        if n < 2 {
            return (None, f64::NAN, f64::NAN);
        }
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let (mut alpha, mut before, mut after) = (Vec::with_capacity(replicates), Vec::new(), Vec::new());
        for _ in 0..replicates {
            let picks: Vec<usize> = (0..n).map(|_| blocks.start + rng.gen_range(0..n)).collect();
            if let Some(f) = self.fit(picks.into_iter()) {
                alpha.push(self.crossing(&f));
                before.push(f[0].slope_pitch);
                after.push(f[1].slope_pitch);
            }
        }
        (Some(std_dev(&alpha)).filter(|s| s.is_finite()), std_dev(&before), std_dev(&after))
    }

    fn segments(blocks: std::ops::Range<usize>) -> Vec<std::ops::Range<usize>> {
        segments_of(blocks)
    }

    /// The delete-one-segment jackknife standard error of the crossing over `segments`.
    fn jackknife(&self, segments: &[std::ops::Range<usize>]) -> Option<f64> {
        let g = segments.len();
        if g < 3 {
            return None;
        }
        let seg_sums: Vec<ProbeSums> = segments.iter().map(|r| self.total(r.clone())).collect();
        let alphas: Vec<f64> = (0..g)
            .filter_map(|leave| {
                let mut s = [(RegressorSums::default(), CandidateSums::default()); 4];
                for (k, part) in seg_sums.iter().enumerate() {
                    if k != leave {
                        add_probe_sums(&mut s, part);
                    }
                }
                Self::fit_sums(&s).map(|f| self.crossing(&f)).filter(|a| a.is_finite())
            })
            .collect();
        if alphas.len() < g {
            return None;
        }
        let m = alphas.iter().sum::<f64>() / g as f64;
        Some(((g - 1) as f64 / g as f64 * alphas.iter().map(|a| (a - m).powi(2)).sum::<f64>()).sqrt())
    }

    /// The crossing and its standard errors over `blocks` cut into `segments`.
    fn crossing_fit(
        &self,
        blocks: std::ops::Range<usize>,
        segments: &[std::ops::Range<usize>],
        cfg: &EstimateConfig,
        seed: u64,
    ) -> (CrossingFit, f64, f64) {
        let s = self.total(blocks.clone());
        let Some(f) = Self::fit_sums(&s) else { return (CrossingFit::default(), f64::NAN, f64::NAN) };
        let r = s[1].0;
        let mean = r.gp / r.n;
        let (stderr_bootstrap, before_se, after_se) = self.bootstrap(blocks.clone(), cfg.bootstrap_replicates, seed);
        let fit = CrossingFit {
            alpha: Some(self.crossing(&f)).filter(|a| a.is_finite()),
            stderr_bootstrap,
            stderr_segments: self.jackknife(segments),
            blocks: blocks.len(),
            segments: segments.len(),
            gain: self.gain(&f),
            signature_rms: (r.gp2 / r.n - mean * mean).max(0.0).sqrt(),
        };
        (fit, before_se, after_se)
    }

    /// The fit over everything with its standard errors, and each line's own.
    pub(super) fn summarise(&self, cfg: &EstimateConfig) -> ProbeSummary {
        let n = self.sums.len();
        let line_segments: Vec<Vec<std::ops::Range<usize>>> =
            self.line_blocks.iter().map(|b| Self::segments(b.clone())).collect();
        let all_segments: Vec<std::ops::Range<usize>> = line_segments.iter().flatten().cloned().collect();
        let (pooled, before_se, after_se) = self.crossing_fit(0..n, &all_segments, cfg, cfg.seed);
        let per_line = self
            .line_blocks
            .iter()
            .zip(&line_segments)
            .enumerate()
            .map(|(i, (blocks, segs))| self.crossing_fit(blocks.clone(), segs, cfg, cfg.seed + 1 + i as u64).0)
            .collect();
        ProbeSummary { all: self.fit(0..n), pooled, before_se, after_se, per_line }
    }
}

/// A line's blocks cut into contiguous segments for the jackknife ([`SEGMENTS_PER_LINE`],
/// fewer on a line of fewer than 16 blocks, none under 6).
pub fn segments_of(blocks: std::ops::Range<usize>) -> Vec<std::ops::Range<usize>> {
    let n = blocks.len();
    let g = if n >= 2 * SEGMENTS_PER_LINE {
        SEGMENTS_PER_LINE
    } else if n >= 6 {
        n / 2
    } else {
        return Vec::new();
    };
    (0..g).map(|k| blocks.start + k * n / g..blocks.start + (k + 1) * n / g).collect()
}

fn add_probe_sums(to: &mut ProbeSums, from: &ProbeSums) {
    for c in 0..4 {
        to[c].0 += from[c].0;
        to[c].1 += from[c].1;
    }
}

fn std_dev(x: &[f64]) -> f64 {
    if x.len() < 2 {
        return f64::NAN;
    }
    let m = x.iter().sum::<f64>() / x.len() as f64;
    (x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (x.len() - 1) as f64).sqrt()
}
