//! What a joint fit that could not free every parameter reports: its notes, in order, and,
//! where it fell back to α alone, α as `estimate` gives it.

use super::{JointConfig, JointEstimate, MIN_EFFECT_PCT_DEPTH};
use crate::engine::Engine;
use crate::estimate::{EstimateError, Progress};
use crate::survey::Line;

/// What a fit held or fell back to, in the order it happened, as one sentence.
pub(super) fn one_after_another(notes: impl IntoIterator<Item = String>) -> Option<String> {
    let notes: Vec<String> = notes.into_iter().collect();
    (!notes.is_empty()).then(|| notes.join("; then "))
}

/// Where the joint fit falls back to α alone, α is what `estimate` gives: the paper's
/// crossing with its error bar. The joint model's own α-only fit ignores the roll scale and
/// latency it could not fit as much as the crossing does, but its error bar does not show
/// what they do to it: on a line of replayed motion with a roll scale of 0.029 and a latency
/// of 26 ms (the coverage benchmark's draw 57, seed 1) it gave −0.830° ± 0.017° for a true
/// −0.694°, the crossing −0.139° ± 0.420°.
pub(super) fn alpha_as_estimate_gives(
    j: &mut JointEstimate,
    lines: &[Line],
    cfg: &JointConfig,
    engine: &dyn Engine,
    progress: Progress,
) -> Result<(), EstimateError> {
    let p = &mut j.parameters[0];
    match crate::estimate::estimate(lines, &cfg.estimate, engine, progress) {
        // No crossing at all: the joint model's own α stays, said not to be told.
        Ok(a) if !a.alpha_deg.is_finite() => {
            p.identifiable = false;
            p.present = false;
            p.why = if a.why.is_empty() { vec!["the slope does not cross zero".into()] } else { a.why.clone() };
        }
        Ok(a) => {
            p.value = a.alpha_deg;
            p.stderr = a.alpha_stderr_deg;
            p.z = a.alpha_z;
            p.identifiable = a.identifiable;
            p.why = a.why.clone();
            p.within_bounds = a.alpha_deg.abs() <= cfg.bounds.alpha_deg;
            p.present = j.converged
                && a.misalignment_significant
                && p.within_bounds
                && p.effect_pct_depth >= MIN_EFFECT_PCT_DEPTH;
        }
        Err(EstimateError::CannotTell { why }) => {
            p.identifiable = false;
            p.present = false;
            p.why = why;
        }
        Err(e @ EstimateError::NoCrossing { .. }) => {
            p.identifiable = false;
            p.present = false;
            p.why = vec![e.to_string()];
        }
        Err(e) => return Err(e),
    }
    j.alpha_deg = p.value;
    j.alpha_stderr_deg = p.stderr;
    j.identifiable = p.identifiable;
    j.why = p.why.clone();
    j.misalignment_significant = p.present;
    j.within_bounds = j.parameters.iter().all(|p| p.within_bounds);
    j.present = j.parameters.iter().filter(|p| p.present).map(|p| p.name).collect();
    if let Some(f) = j.fallback.as_mut() {
        f.push_str("; α is what `estimate` gives: its crossing and error bar");
    }
    Ok(())
}
