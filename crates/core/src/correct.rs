//! Correction (paper §2.3 step 3): every valid beam of a line re-georeferenced with the
//! estimated α (and roll scale, latency and lever arm: mounting.rs), induced heave included. Rejected beams stay as they are.
//!
//! Each beam is turned back into its transducer-frame vector with the attitude, heave and
//! lever arm the sonar applied, then georeferenced again with the vessel attitude that the
//! MRU's measurement and α give (exact model). The corrected line records that attitude and
//! lever arm, so that estimating on it again starts from what was applied.

use crate::geometry::{BeamPosition, PingFrame, RollPitch};
use crate::mounting::{AttitudeSeries, Params};
use crate::survey::{Line, ShapeError};

/// Why a line cannot be corrected, or two lines compared.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum CorrectError {
    /// The line's arrays do not fit together.
    #[error("{0}")]
    Shape(#[from] ShapeError),
    /// A part of a line reaches past the end of the line's attitude series.
    #[error("pings {first_ping}..{end_ping} of a line whose attitude series has {series_pings} pings")]
    BeyondAttitude { first_ping: usize, end_ping: usize, series_pings: usize },
    /// [`diff_lines`] of two lines whose pings do not hold the same beams.
    #[error("the lines do not have the same pings and beams ({pings_a} pings / {beams_a} beams against {pings_b} / {beams_b})")]
    NotTheSameBeams { pings_a: usize, beams_a: usize, pings_b: usize, beams_b: usize },
}

#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Correction {
    pub alpha_deg: f64,
    /// Roll scale s: the vessel's roll is (1 + s) times the MRU's.
    pub roll_scale: f64,
    /// Latency: each ping takes the MRU's attitude of `latency_s` later.
    pub latency_s: f64,
    /// Lever arm to re-georeference with; None: the one the line says its sonar applied.
    pub lever_arm_m: Option<[f64; 3]>,
}

impl Correction {
    pub fn alpha(alpha_deg: f64) -> Self {
        Self { alpha_deg, ..Default::default() }
    }
}

/// The corrected copy of a line.
pub fn correct_line(line: &Line, c: &Correction) -> Result<Line, CorrectError> {
    correct_owned(line.clone(), c)
}

/// [`correct_line`] in place.
pub fn correct_owned(line: Line, c: &Correction) -> Result<Line, CorrectError> {
    let series = AttitudeSeries {
        time_s: line.pings.time_s.clone(),
        roll: line.pings.roll.clone(),
        pitch: line.pings.pitch.clone(),
        lever_arm_m: line.lever_arm_m,
    };
    correct_part(line, &series, 0, c)
}

/// [`correct_line`] in place for `line`, pings `first_ping..` of a longer line whose MRU
/// attitude is `series` (a latency reads the attitude between pings, beyond the part's own).
pub fn correct_part(
    line: Line,
    series: &AttitudeSeries,
    first_ping: usize,
    c: &Correction,
) -> Result<Line, CorrectError> {
    if first_ping + line.ping_count() > series.time_s.len() {
        return Err(CorrectError::BeyondAttitude {
            first_ping,
            end_ping: first_ping + line.ping_count(),
            series_pings: series.time_s.len(),
        });
    }
    let params =
        Params { alpha_deg: c.alpha_deg, roll_scale: c.roll_scale, latency_s: c.latency_s, ..Default::default() };
    Ok(regeoreference_in_place(line, &|p, _| series.vessel(first_ping + p, &params), c.lever_arm_m)?)
}

/// A copy of `line` whose pings carry the attitude `new_attitude` makes of theirs (given the
/// ping's index and its applied attitude), and whose valid beams are re-georeferenced with
/// it: each beam turned back into its transducer-frame vector with the attitude, heave and
/// lever arm the line says were applied, then georeferenced with the new attitude, the same
/// heave and `lever_arm_m` (default: the line's). Correction and injection are both this,
/// with opposite turns.
pub fn regeoreference(
    line: &Line,
    new_attitude: &dyn Fn(usize, RollPitch) -> RollPitch,
    lever_arm_m: Option<[f64; 3]>,
) -> Result<Line, ShapeError> {
    regeoreference_in_place(line.clone(), new_attitude, lever_arm_m)
}

/// [`regeoreference`], changing `line` itself.
pub fn regeoreference_in_place(
    mut line: Line,
    new_attitude: &dyn Fn(usize, RollPitch) -> RollPitch,
    lever_arm_m: Option<[f64; 3]>,
) -> Result<Line, ShapeError> {
    line.validate_shape()?;
    let lever_applied = line.lever_arm_m;
    let lever_new = lever_arm_m.unwrap_or(lever_applied);
    for p in 0..line.ping_count() {
        let applied = RollPitch::new(line.pings.roll[p], line.pings.pitch[p]);
        let heave = line.pings.heave_m[p];
        let new = new_attitude(p, applied);
        line.pings.roll[p] = new.roll;
        line.pings.pitch[p] = new.pitch;
        let turn = PingFrame::new(applied, heave, lever_applied).onto(&PingFrame::new(new, heave, lever_new));
        let range = line.beam_range(p);
        let b = &mut line.beams;
        let beams = b.along_m[range.clone()].iter_mut().zip(&mut b.across_m[range.clone()]);
        for (((along, across), depth), &valid) in beams.zip(&mut b.depth_m[range.clone()]).zip(&b.valid[range]) {
            if valid {
                let pos = turn.apply(BeamPosition { along_m: *along, across_m: *across, depth_m: *depth });
                (*along, *across, *depth) = (pos.along_m, pos.across_m, pos.depth_m);
            }
        }
    }
    line.lever_arm_m = lever_new;
    Ok(line)
}

/// Depth differences of two versions of a line, beam by beam (beams valid in both).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct DepthDiff {
    pub beams_compared: usize,
    pub rms_m: f64,
    pub max_abs_m: f64,
    pub rms_pct_depth: f64,
}

pub fn diff_lines(a: &Line, b: &Line) -> Result<DepthDiff, CorrectError> {
    if a.ping_offsets != b.ping_offsets {
        return Err(CorrectError::NotTheSameBeams {
            pings_a: a.ping_count(),
            beams_a: a.beam_count(),
            pings_b: b.ping_count(),
            beams_b: b.beam_count(),
        });
    }
    let (mut n, mut ss, mut ss_pct, mut max) = (0usize, 0.0, 0.0, 0.0f64);
    for j in 0..a.beam_count() {
        if !(a.beams.valid[j] && b.beams.valid[j]) {
            continue;
        }
        let d = a.beams.depth_m[j] - b.beams.depth_m[j];
        if !d.is_finite() {
            continue;
        }
        n += 1;
        ss += d * d;
        ss_pct += (100.0 * d / b.beams.depth_m[j]).powi(2);
        max = max.max(d.abs());
    }
    let k = n.max(1) as f64;
    Ok(DepthDiff { beams_compared: n, rms_m: (ss / k).sqrt(), max_abs_m: max, rms_pct_depth: (ss_pct / k).sqrt() })
}

/// What the sonar would have recorded of `line` had its MRU been turned by `alpha_deg`,
/// treating the line as truth: each ping's measured attitude from the exact model
/// (`crate::geometry::mru_from_vessel`), and every valid beam re-georeferenced with it
/// (back-computed with the line's attitude, heave and lever arm; georeferenced with the
/// measured attitude, the same heave and `lever_arm_m`, default the line's). A known answer
/// on real data. Fails only where the line's arrays do not fit together.
pub fn inject_line(line: &Line, alpha_deg: f64, lever_arm_m: Option<[f64; 3]>) -> Result<Line, ShapeError> {
    let alpha = alpha_deg.to_radians();
    regeoreference(line, &|_, vessel| crate::geometry::mru_from_vessel(vessel, alpha), lever_arm_m)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::{simulate, SimConfig};

    #[test]
    fn the_true_alpha_gives_the_truth_back() {
        let s = simulate(&SimConfig { pings: 200, ..Default::default() });
        let fixed = correct_line(&s.recorded, &Correction::alpha(2.0)).unwrap();
        let d = diff_lines(&fixed, &s.truth).unwrap();
        assert!(d.max_abs_m < 1e-9, "{d:?}");
        let before = diff_lines(&s.recorded, &s.truth).unwrap();
        assert!(before.rms_m > 0.05, "{before:?}");
        // The corrected line carries the vessel attitude.
        for p in 0..200 {
            assert!((fixed.pings.roll[p] - s.truth.pings.roll[p]).abs() < 1e-12);
        }
    }

    #[test]
    fn zero_alpha_changes_nothing_and_rejected_beams_are_untouched() {
        let s = simulate(&SimConfig { pings: 50, ..Default::default() });
        let same = correct_line(&s.recorded, &Correction::alpha(0.0)).unwrap();
        assert!(diff_lines(&same, &s.recorded).unwrap().max_abs_m < 1e-9);
        let moved = correct_line(
            &s.recorded,
            &Correction { alpha_deg: 3.0, lever_arm_m: Some([0.0; 3]), ..Default::default() },
        )
        .unwrap();
        let mut rejected = 0;
        for j in 0..s.recorded.beam_count() {
            if !s.recorded.beams.valid[j] {
                rejected += 1;
                assert_eq!(moved.beams.depth_m[j].to_bits(), s.recorded.beams.depth_m[j].to_bits());
            }
        }
        assert!(rejected > 0, "the simulation flags some beams");
    }

    #[test]
    fn diff_refuses_lines_of_other_shapes() {
        let a = simulate(&SimConfig { pings: 10, ..Default::default() });
        let b = simulate(&SimConfig { pings: 11, ..Default::default() });
        let e = diff_lines(&a.recorded, &b.recorded).unwrap_err();
        assert!(matches!(e, CorrectError::NotTheSameBeams { pings_a: 10, pings_b: 11, .. }), "{e}");
    }
}
