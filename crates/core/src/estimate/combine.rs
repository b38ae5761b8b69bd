//! The estimate of a survey from its lines' partials: their pooled sweep over the candidates
//! and its zero crossing (eq. 16), then, in a second pass, their per-block sums at the probes
//! (probe.rs) and the main line's spectra for the diagnosis. The same pings given twice are
//! used once.

use super::coherence::{odd_signatures, CoherenceSums};
use super::config::{check_range, EstimateConfig, EstimateError, Metric, Progress};
use super::detrending::level_needed;
use super::identify::{self, LineMotion};
use super::line_partial::{line_partial, LinePartial};
use super::per_beam::estimate_per_beam;
use super::probe::{probe_candidates_deg, ProbeBlocks};
use super::regression::{regress, zero_crossing};
use super::result::{Estimate, EstimateParts, LineMeta};
use crate::engine::{CandidateSums, Engine, RegressorSums};
use crate::spectrum;
use crate::survey::Line;

/// Estimates α from one or more lines recorded with the same MRU mounting: each line's
/// partial, then their combination.
pub fn estimate(
    lines: &[Line],
    cfg: &EstimateConfig,
    engine: &dyn Engine,
    progress: Progress,
) -> Result<Estimate, EstimateError> {
    if cfg.metric == Metric::Robust {
        return estimate_per_beam(lines, cfg, engine, progress);
    }
    let start = std::time::Instant::now();
    let partials = lines.iter().map(|l| line_partial(l, cfg, engine, progress)).collect::<Result<Vec<_>, _>>()?;
    combine(&partials, cfg, &engine.name(), start)
}

/// The estimate of a survey from its lines' partials (in survey order).
pub fn combine(
    partials: &[LinePartial],
    cfg: &EstimateConfig,
    backend: &str,
    start: std::time::Instant,
) -> Result<Estimate, EstimateError> {
    combine_from(
        &|visit: &mut dyn FnMut(&LinePartial)| {
            partials.iter().for_each(&mut *visit);
            Ok(())
        },
        cfg,
        backend,
        start,
    )
}

/// Partials visited in survey order, as often as asked (twice): from memory, or read back
/// from a file, so that a survey's estimate holds one line's partial at a time.
pub type PartialSource<'a> = &'a dyn Fn(&mut dyn FnMut(&LinePartial)) -> Result<(), EstimateError>;

/// A hash of what a partial holds of its pings (their attitude and moments, bit for bit): the
/// same line given twice, under any name, hashes the same.
fn content_hash(p: &LinePartial) -> u64 {
    use std::hash::{Hash, Hasher};
    let mut h = std::collections::hash_map::DefaultHasher::new();
    p.pings.hash(&mut h);
    p.beams_used.hash(&mut h);
    for m in &p.measured {
        m[0].to_bits().hash(&mut h);
        m[1].to_bits().hash(&mut h);
    }
    for r in &p.regressors {
        r.n.to_bits().hash(&mut h);
        r.gp.to_bits().hash(&mut h);
        r.gp2.to_bits().hash(&mut h);
    }
    h.finish()
}

/// The crossing of the slopes, or, where they do not cross, the α the probes are taken at (0)
/// and why the lines cannot tell; an error only where the slopes' trend points past the range.
pub(super) fn crossing_or_reason(
    alphas_deg: &[f64],
    slopes: &[f64],
    cfg: &EstimateConfig,
) -> Result<(f64, Option<String>), EstimateError> {
    if let Some(a) = zero_crossing(alphas_deg, slopes) {
        return Ok((a, None));
    }
    if let Some(at) = identify::crossing_outside(alphas_deg, slopes) {
        if at.abs() <= identify::PLAUSIBLE_ALPHA_DEG {
            return Err(EstimateError::NoCrossing { min: cfg.alpha.min_deg, max: cfg.alpha.max_deg, at });
        }
        // A crossing far beyond any mounting error says that something else (terrain, another
        // sensor error) sets the slope: the line cannot tell α, and widening would give that
        // something else as α.
        let wide = (at.abs() + 5.0).ceil();
        return Ok((
            0.0,
            Some(format!(
                "the slope on tanθ·sin p′ does not cross zero between {}° and {}°, and its trend crosses at about {at:.1}°, beyond a plausible mounting error (±{}°): a slope this far from zero is more likely terrain or another error than a misalignment (if the MRU may be turned that far, --alpha-range -{wide}:{wide}:0.01 searches it)",
                cfg.alpha.min_deg,
                cfg.alpha.max_deg,
                identify::PLAUSIBLE_ALPHA_DEG
            )),
        ));
    }
    let why = if slopes.iter().all(|b| !b.is_finite()) {
        "the regression on tanθ·sin p′ and tanθ·sin r′ is singular at every candidate: one of the signatures does not vary".to_string()
    } else {
        format!(
            "the slope on tanθ·sin p′ does not cross zero between {}° and {}°, and its trend does not fall as eq. 16 says a misalignment's does: a wider range would not help",
            cfg.alpha.min_deg, cfg.alpha.max_deg
        )
    };
    Ok((0.0, Some(why)))
}

/// [`combine`] over partials from a source: one pass for the sweep, one for the blocks.
pub fn combine_from(
    source: PartialSource,
    cfg: &EstimateConfig,
    backend: &str,
    start: std::time::Instant,
) -> Result<Estimate, EstimateError> {
    check_range(cfg)?;
    let alphas_deg = cfg.candidates_deg();
    let alphas: Vec<f64> = alphas_deg.iter().map(|a| a.to_radians()).collect();
    let mut totals = vec![CandidateSums::default(); alphas.len()];
    let mut reg = RegressorSums::default();
    let mut meta: Vec<LineMeta> = Vec::new();
    // The same pings given twice (the same file, a copy, a partial merged twice) are used once.
    let mut seen: std::collections::HashMap<u64, String> = std::collections::HashMap::new();
    let mut skip: Vec<bool> = Vec::new();
    let mut warnings: Vec<String> = Vec::new();
    source(&mut |p: &LinePartial| {
        if let Some(first) = seen.get(&content_hash(p)) {
            warnings.push(format!("{}: the same pings as {first}: used once", p.name));
            skip.push(true);
            return;
        }
        seen.insert(content_hash(p), p.name.clone());
        skip.push(false);
        for (t, s) in totals.iter_mut().zip(p.sweep(&alphas, usize::MAX)) {
            *t += s;
        }
        reg += p.regressor_sums(usize::MAX).into_iter().next().unwrap_or_default();
        let needed = level_needed(cfg, p.ping_rate_hz, p.lowest_attitude_frequency_hz);
        meta.push(LineMeta {
            name: p.name.clone(),
            pings: p.pings,
            beams_used: p.beams_used,
            block_pings: p.block_pings,
            iterations: p.alpha_history_deg.len(),
            lever_arm_m: p.lever_arm_m,
            motion: LineMotion::of(&p.measured, p.ping_rate_hz, p.wavelet_levels, needed),
            screened: p.screened.clone(),
        });
    })?;
    let main = (0..meta.len()).max_by_key(|&i| meta[i].pings).ok_or(EstimateError::NoLines)?;
    let slopes: Vec<f64> = totals.iter().map(|s| regress(&reg, s).map_or(f64::NAN, |r| r.slope_pitch)).collect();
    let (alpha_hat, no_crossing) = crossing_or_reason(&alphas_deg, &slopes, cfg)?;

    // Bootstrap and before/after statistics from per-block sums at four candidates; the
    // diagnosis from the longest line.
    let probe_deg = probe_candidates_deg(alpha_hat);
    let probe: Vec<f64> = probe_deg.iter().map(|a| a.to_radians()).collect();
    let mut block_reg: Vec<RegressorSums> = Vec::new();
    let mut block_sums: Vec<[CandidateSums; 4]> = Vec::new();
    let mut line_blocks: Vec<std::ops::Range<usize>> = Vec::new();
    let mut main_line = None;
    let mut coherence: Vec<CoherenceSums> = Vec::new();
    let mut visited = 0;
    source(&mut |p: &LinePartial| {
        visited += 1;
        if skip.get(visited - 1).copied().unwrap_or(true) {
            return;
        }
        let sums = p.sweep(&probe, p.block_pings);
        let reg = p.regressor_sums(p.block_pings);
        let nb = reg.len();
        let first = block_reg.len();
        for b in 0..nb {
            block_reg.push(reg[b]);
            block_sums.push(std::array::from_fn(|c| sums[c * nb + b]));
        }
        if line_blocks.len() == main {
            let (roll, pitch) = p.attitude_spectra();
            main_line = Some((
                roll,
                pitch,
                spectrum::periodogram(&p.side_series(0.0), p.ping_rate_hz),
                p.wavelet_levels,
                p.trend_max_frequency_hz,
                p.lowest_attitude_frequency_hz,
                p.alpha_history_deg.clone(),
            ));
        }
        line_blocks.push(first..block_reg.len());
        // The odd residual at α̂ against α's motion, sin p′ (coherence.rs).
        let (roll, pitch): (Vec<f64>, Vec<f64>) = p.measured.iter().map(|m| (m[0], m[1])).unzip();
        let w = p.side_series(alpha_hat.to_radians());
        let each = odd_signatures(&w, &roll, &pitch, p.ping_rate_hz, p.trend_max_frequency_hz, p.block_pings);
        coherence.push(each[0]);
    })?;
    let (roll_spec, pitch_spec, residual_spec, wavelet_levels, trend_max_hz, f_a, main_history) =
        main_line.ok_or(EstimateError::PartialsChanged)?;
    let probes = ProbeBlocks {
        probe_deg,
        sums: block_sums.iter().zip(&block_reg).map(|(c, r)| std::array::from_fn(|k| (*r, c[k]))).collect(),
        line_blocks,
    };
    EstimateParts {
        alpha_hat,
        no_crossing,
        probes,
        lines: meta,
        coherence,
        spectra: [&residual_spec, &roll_spec, &pitch_spec],
        wavelet_levels,
        trend_max_hz,
        lowest_attitude_hz: f_a,
        alpha_history_deg: main_history,
        candidates: alphas.len(),
        backend: backend.to_string(),
        warnings,
        start,
    }
    .finish(cfg)
}
