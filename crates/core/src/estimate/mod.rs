//! Estimation of α (paper §2.2–2.3, and DESIGN.md "Estimating α").
//!
//! For each line: turn every valid beam back into its transducer-frame vector (§2.3 step 2),
//! re-georeference it under the base candidate, build the trend surface over (ping,
//! across-track position) and take each beam's residual from it, as a fraction of depth.
//! The signature regressors g_p = tanθ·sin p′ and g_r = tanθ·sin r′ go through the same
//! detrending (Frisch–Waugh–Lovell: then the trend can stay fixed while candidates are swept).
//! The engine evaluates every candidate over every beam; the residual is regressed on g_p and
//! g_r jointly, and α̂ is where the partial slope on g_p crosses zero (eq. 16: the slope is
//! ≈ sin α − sin α_c). Re-detrend with α̂ and repeat until α̂ moves less than the tolerance.
//!
//! Uncertainty: a block bootstrap over pings (blocks of two wave periods, so the residuals'
//! correlation from ping to ping stays inside a block) of the zero crossing, from per-block
//! sums at two candidates around α̂, a jackknife over segments of each line, and an error for a
//! coincidence of terrain and motion that neither sees (coherence.rs), the largest kept; its
//! 95% interval is Student's for the degrees of freedom it rests on (interval.rs).
//! The misalignment is significant when |α̂| exceeds `significance_z` standard errors.
//!
//! The stages, one to a file, in the order a line goes through them:
//!
//! - config.rs: the candidate grid and the settings of a run, and its errors;
//! - line_geometry.rs: each beam back to its transducer-frame vector (§2.3 step 2), the
//!   pings' extents and the swath frame;
//! - detrending.rs: the wavelet level (eq. 11–12) and the bootstrap's block length from the
//!   attitude spectra;
//! - residuals.rs: re-georeferencing under a base candidate (eq. 5–7), the trend surface and
//!   each beam's residual, basis values and detrended regressors;
//! - regression.rs: the joint regression and its zero crossing (eq. 16);
//! - line_partial.rs: one line re-detrended until its own α̂ settles, kept as moments;
//! - combine.rs: the lines' partials pooled into one sweep and one crossing;
//! - per_beam.rs: the same with every beam evaluated (the robust metric);
//! - probe.rs: the bootstrap and the segments' jackknife of the crossing;
//! - coherence.rs: the error a coincidence of terrain and motion makes, from the lag products
//!   of the odd residual and of the motion apart;
//! - interval.rs: the 95% interval of a standard error with its degrees of freedom;
//! - between_lines.rs: the lines' agreement with one α, and their grouping;
//! - result.rs: the estimate and each line's, made from what either path found.
//!
//! window.rs cuts a long line into windows, fused.rs is the factorised engine's pass over one,
//! footprint.rs takes the trend at the beam's footprint, identify.rs says whether the lines
//! can tell α.

pub mod coherence;
pub mod footprint;
pub mod fused;
pub mod identify;
pub mod interval;
pub mod robust;
pub mod window;

mod between_lines;
mod combine;
mod config;
mod detrending;
mod line_geometry;
mod line_partial;
mod per_beam;
mod probe;
mod regression;
mod residuals;
mod result;
#[cfg(test)]
mod tests;

pub use between_lines::BetweenLines;
pub use combine::{combine, combine_from, estimate, PartialSource};
pub use config::{CandidateRange, EstimateConfig, EstimateError, Metric, Progress, SettingError};
pub(crate) use detrending::level_needed;
pub use detrending::{attitude_spectra, Detrending};
pub use interval::StandardError;
pub use line_geometry::{
    alpha_coefficients, georeference_beam, GeometryArrays, LevelBeam, LineGeometry, SwathFrame, Vectors,
};
pub use line_partial::{
    line_partial, line_partial_from, line_partial_in_place, LinePartial, PartialShapeError, SideMoments,
};
pub use probe::{segments_of, SEGMENTS_PER_LINE};
pub use regression::{regress, sweep_regressions, zero_crossing, Regression};
pub use residuals::{beam_terms, diagnosis_side, side_series, Georeferenced, PreparedLine, Regressors, ResidualSink};
pub use result::{peak_resident_mib, Estimate, LineEstimate};
