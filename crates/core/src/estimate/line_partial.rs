//! One line's contribution to an estimate: re-detrend with the line's own α̂ until it settles,
//! one pass over the line's windows (window.rs) per re-detrending, then keep the per-ping
//! beam moments (engine/moments.rs) at the last base, which hold the regression sums of every
//! candidate, with the regressor sums and the mid-outer side sums of the diagnosis.

use super::config::{check_range, EstimateConfig, EstimateError, Progress};
use super::detrending::{attitude_spectra, Detrending};
use super::line_geometry::{alpha_coefficients, Arrays, GeometryArrays, LineGeometry, SwathFrame};
use super::regression::{regress, zero_crossing};
use super::residuals::PreparedLine;
use super::window::{self, LineSource, WindowPlan};
use super::{footprint, fused};
use crate::detrend::PingExtent;
use crate::engine::moments::{ping_moments, sweep_moments, PingMoments};
use crate::engine::{self, CandidateSums, Engine, EngineInput, RegressorSums, BASIS};
use crate::geometry::RollPitch;
use crate::screen::Screened;
use crate::spectrum;
use crate::survey::Line;
use serde::{Deserialize, Serialize};

/// Estimates α from one or more lines recorded with the same MRU mounting.
/// What one line contributes to an estimate, under its own converged base α: per-ping beam
/// moments (engine/moments.rs), which hold the regression sums of every candidate, with
/// what the diagnosis and the bootstrap need. Partials of many lines (from many machines)
/// combine into the same estimate as one run over all of them (`mrualign merge`).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct LinePartial {
    pub name: String,
    pub pings: usize,
    pub beams_used: usize,
    pub ping_rate_hz: f64,
    pub lever_arm_m: [f64; 3],
    /// The line's own α̂ after each re-detrending; the last is the base of the moments.
    pub alpha_history_deg: Vec<f64>,
    pub base_alpha_deg: f64,
    pub wavelet_levels: usize,
    pub trend_max_frequency_hz: f64,
    pub lowest_attitude_frequency_hz: f64,
    /// Bootstrap block length of this line, pings.
    pub block_pings: usize,
    /// Per ping: the MRU's roll and pitch (radians).
    pub measured: Vec<[f64; 2]>,
    /// Per ping: the base candidate's coefficients.
    pub base: Vec<[f64; BASIS]>,
    pub moments: Vec<PingMoments>,
    pub regressors: Vec<RegressorSums>,
    /// Per ping: Σ side·ε0, Σ side·u, and the count of mid-outer beams.
    pub side: Vec<SideMoments>,
    /// What was set aside as impossible before the line was detrended (screen.rs).
    #[serde(default)]
    pub screened: Screened,
    /// The last pass's sweep of the moments in one block, with its candidates (radians):
    /// what [`LinePartial::sweep`] gives for them, kept so that the combination does not
    /// compute it again. Not written out.
    #[serde(skip)]
    pub swept: Option<(Vec<f64>, Vec<CandidateSums>)>,
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct SideMoments {
    pub e0: f64,
    pub u: [f64; BASIS],
    pub n: f64,
}

impl SideMoments {
    /// Adds a mid-outer beam of side `side` (±1) with base residual `e0` and basis values `u`.
    #[inline]
    pub fn add_beam(&mut self, side: f64, e0: f64, u: &[f64; BASIS]) {
        self.e0 += side * e0;
        for k in 0..BASIS {
            self.u[k] += side * u[k];
        }
        self.n += 1.0;
    }
}

/// What a line partial holds that the combination cannot use (a partial read from a file
/// is input): the field, and what it holds.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PartialShapeError {
    #[error("`{array}` holds {entries} entries where `pings` says {pings}")]
    ArrayLength { array: &'static str, entries: usize, pings: usize },
    #[error("`ping_rate_hz` {ping_rate_hz} is not a finite number above zero")]
    PingRate { ping_rate_hz: f64 },
    #[error("`block_pings` {block_pings} is not from 1 to the line's {pings} pings")]
    BlockPings { block_pings: usize, pings: usize },
    #[error("`lever_arm_m` or `base_alpha_deg` is not finite")]
    NotFinite,
    #[error("`wavelet_levels` {levels} is not from 1 to 30")]
    WaveletLevels { levels: usize },
}

impl LinePartial {
    /// Every per-ping array of the length `pings` says, the ping rate and lever arm finite:
    /// what the combination relies on (a partial read from a file is input).
    pub fn check_shape(&self) -> Result<(), PartialShapeError> {
        let arrays = [
            ("measured", self.measured.len()),
            ("base", self.base.len()),
            ("moments", self.moments.len()),
            ("regressors", self.regressors.len()),
            ("side", self.side.len()),
        ];
        if let Some(&(array, entries)) = arrays.iter().find(|(_, n)| *n != self.pings) {
            return Err(PartialShapeError::ArrayLength { array, entries, pings: self.pings });
        }
        if !(self.ping_rate_hz > 0.0 && self.ping_rate_hz.is_finite()) {
            return Err(PartialShapeError::PingRate { ping_rate_hz: self.ping_rate_hz });
        }
        if !(self.block_pings >= 1 && self.block_pings <= self.pings.max(1)) {
            return Err(PartialShapeError::BlockPings { block_pings: self.block_pings, pings: self.pings });
        }
        if !self.lever_arm_m.iter().chain([&self.base_alpha_deg]).all(|v| v.is_finite()) {
            return Err(PartialShapeError::NotFinite);
        }
        if self.wavelet_levels == 0 || self.wavelet_levels > 30 {
            return Err(PartialShapeError::WaveletLevels { levels: self.wavelet_levels });
        }
        Ok(())
    }

    fn measured(&self) -> Vec<RollPitch> {
        self.measured.iter().map(|m| RollPitch::new(m[0], m[1])).collect()
    }

    /// Sums per candidate (radians) per block of `block_pings`.
    pub fn sweep(&self, alphas: &[f64], block_pings: usize) -> Vec<CandidateSums> {
        if let Some((swept, sums)) = &self.swept {
            if block_pings >= self.pings && swept[..] == alphas[..] {
                return sums.clone();
            }
        }
        let sc = engine::measured_sin_cos(&self.measured());
        sweep_moments(&self.moments, &sc, &self.base, self.lever_arm_m, alphas, block_pings)
    }

    pub fn regressor_sums(&self, block_pings: usize) -> Vec<RegressorSums> {
        self.regressors
            .chunks(block_pings.max(1))
            .map(|c| {
                let mut s = RegressorSums::default();
                for r in c {
                    s += *r;
                }
                s
            })
            .collect()
    }

    /// Per ping, the mean residual of the mid-outer beams under `alpha`, starboard minus port.
    pub fn side_series(&self, alpha: f64) -> Vec<f64> {
        let sc = engine::measured_sin_cos(&self.measured());
        (0..self.pings)
            .map(|i| {
                let m = &self.side[i];
                if m.n == 0.0 {
                    return 0.0;
                }
                let coef = engine::candidate_coefficients(sc[i], alpha.sin(), alpha.cos(), self.lever_arm_m);
                let d: f64 = (0..BASIS).map(|k| (coef[k] - self.base[i][k]) * m.u[k]).sum();
                (m.e0 + d) / m.n
            })
            .collect()
    }

    pub(super) fn attitude_spectra(&self) -> (spectrum::Spectrum, spectrum::Spectrum) {
        attitude_spectra(&self.measured(), self.ping_rate_hz)
    }
}

/// One line's partial: re-detrend with the line's own α̂ until it settles (every candidate
/// evaluated by `engine`), then the moments at the last base.
pub fn line_partial(
    line: &Line,
    cfg: &EstimateConfig,
    engine: &dyn Engine,
    progress: Progress,
) -> Result<LinePartial, EstimateError> {
    line_partial_from(line, cfg, engine, progress)
}

/// What the first pass over a line keeps: per ping, its time, measured attitude and extent.
#[derive(Default)]
struct LineScan {
    lever_arm_m: [f64; 3],
    time_s: Vec<f64>,
    measured: Vec<RollPitch>,
    extents: Vec<PingExtent>,
    beams: usize,
    screened: Screened,
    /// The positions (latitude, longitude) of the first ping and of the last so far: the
    /// line's course (footprint.rs), which every window takes.
    first_position: Option<(f64, f64)>,
    last_position: Option<(f64, f64)>,
}

impl LineScan {
    /// The line's course, from its first and last pings' positions.
    fn course(&self) -> Option<footprint::Course> {
        let ((lat0, lon0), (lat1, lon1)) = (self.first_position?, self.last_position?);
        footprint::Course::between(lat0, lon0, lat1, lon1)
    }

    /// The next pings, of geometry `g`, their `extents` and times.
    fn add(&mut self, g: &LineGeometry, extents: Vec<PingExtent>, times: &[f64]) {
        if self.time_s.is_empty() {
            self.lever_arm_m = g.lever_arm_m;
        }
        let pings = g.first_ping..g.first_ping + g.ping_count();
        if let (Some(lat), Some(lon)) = (&g.line.pings.latitude_deg, &g.line.pings.longitude_deg) {
            let at = |p: usize| Some((*lat.get(p)?, *lon.get(p)?));
            if self.time_s.is_empty() && !pings.is_empty() {
                self.first_position = at(pings.start);
            }
            if !pings.is_empty() {
                self.last_position = at(pings.end - 1);
            }
        }
        self.screened.merge(&g.screened, self.time_s.len());
        self.time_s.extend_from_slice(times);
        self.measured.extend_from_slice(&g.measured);
        self.extents.extend(extents);
        self.beams += g.valid.len();
    }
}

/// What one pass over a line's windows gathers, per ping of the line.
#[derive(Default)]
struct LinePass {
    /// Written in place by every pass.
    per_ping: fused::WindowMoments,
    beams_used: usize,
    /// Per candidate, summed over the windows (engines that do not sweep from the moments).
    sums: Vec<CandidateSums>,
}

/// Per ping: Σ side·ε0, Σ side·u and the count of the mid-outer beams of a prepared window.
pub(super) fn side_moments(prepared: &PreparedLine) -> Vec<SideMoments> {
    let input = &prepared.input;
    (0..input.ping_count())
        .map(|p| {
            let mut m = SideMoments::default();
            for b in 0..input.beams_in_ping(p) {
                let s = prepared.diagnosis_side[input.ping_offsets[p] + b];
                if s != 0.0 {
                    let v = input.beam(p, b);
                    m.add_beam(s, v.eps0, &v.u);
                }
            }
            m
        })
        .collect()
}

/// [`line_partial`] of a line handed over piece by piece (window.rs): a first pass for the
/// pings' attitude and extents, then one pass over the line's windows per re-detrending.
/// Memory is bounded by a window (`EstimateConfig::window_beams`) and the per-ping sums.
pub fn line_partial_from(
    source: &dyn LineSource,
    cfg: &EstimateConfig,
    engine: &dyn Engine,
    progress: Progress,
) -> Result<LinePartial, EstimateError> {
    check_range(cfg)?;
    let mut scan = LineScan::default();
    // A line in memory is back-computed once for every pass; one read from a file, for
    // every pass, window by window.
    let whole = match source.in_memory() {
        Some(line) => {
            let (g, extents) = LineGeometry::with_extents(line, cfg.lever_arm_m, f64::NAN)?;
            scan.add(&g, extents, &line.pings.time_s);
            Some(g)
        }
        None => {
            let mut spare = GeometryArrays::default();
            source.visit(window::SCAN_PINGS, &mut |piece: Line| {
                let arrays = Arrays::Reused(std::mem::take(&mut spare));
                let (g, extents) =
                    LineGeometry::build_from(&piece, 0..piece.ping_count(), cfg.lever_arm_m, f64::NAN, true, arrays)?;
                scan.add(&g, extents, &piece.pings.time_s);
                spare = g.into_arrays();
                Ok(())
            })?;
            None
        }
    };
    partial_after_first_pass(source, whole, scan, cfg, engine, progress)
}

/// [`line_partial`] of a line given up to it: its geometry is made in its own beam arrays
/// ([`LineGeometry::with_extents_in_place`]), which are left empty.
pub fn line_partial_in_place(
    line: &mut Line,
    cfg: &EstimateConfig,
    engine: &dyn Engine,
    progress: Progress,
) -> Result<LinePartial, EstimateError> {
    check_range(cfg)?;
    let (g, extents) = LineGeometry::with_extents_in_place(line, cfg.lever_arm_m, f64::NAN)?;
    let mut scan = LineScan::default();
    let line = g.line;
    scan.add(&g, extents, &line.pings.time_s);
    // The windows are read from the geometry, so the line's empty beam arrays are not.
    partial_after_first_pass(line, Some(g), scan, cfg, engine, progress)
}

/// The passes over a line's windows after the first pass (`whole`: the line's geometry, where
/// it is kept; else each window's is made again from `source`).
fn partial_after_first_pass(
    source: &dyn LineSource,
    mut whole: Option<LineGeometry>,
    scan: LineScan,
    cfg: &EstimateConfig,
    engine: &dyn Engine,
    progress: Progress,
) -> Result<LinePartial, EstimateError> {
    let name = source.name();
    let ping_rate_hz = crate::survey::ping_rate_hz(&scan.time_s).ok_or_else(|| EstimateError::BadLine {
        line: name.clone(),
        message: "fewer than two pings with increasing times".into(),
    })?;
    let pings = scan.time_s.len();
    if let Some(g) = whole.as_mut() {
        g.ping_rate_hz = ping_rate_hz;
    }
    let course = scan.course();
    let d = Detrending::for_line(&scan.measured, ping_rate_hz, cfg);
    let frame = SwathFrame::from_extents(&scan.extents, d.config.min_coverage);
    drop(scan.extents);
    let plan = WindowPlan::new(pings, scan.beams, cfg.window_beams, d.config.level, cfg.wavelet);
    let alphas_deg = cfg.candidates_deg();
    let alphas: Vec<f64> = alphas_deg.iter().map(|a| a.to_radians()).collect();
    let sc = engine::measured_sin_cos(&scan.measured);
    let from_moments = engine.factorised().is_some();
    let windows = plan.windows().len();

    let mut workspace = fused::Workspace::default();
    // A streamed line's windows are made one after the other in the same arrays.
    let mut spare = GeometryArrays::default();
    let mut base_deg: f64 = 0.0;
    let mut history = Vec::new();
    // Every pass writes every ping's sums (the windows' interiors tile the line), into the
    // arrays of the pass before.
    let mut pass = LinePass { per_ping: fused::WindowMoments::zeroed(pings), ..Default::default() };
    let base = loop {
        let base = alpha_coefficients(&scan.measured, base_deg.to_radians(), scan.lever_arm_m);
        pass.sums = vec![CandidateSums::default(); alphas.len()];
        let mut written = 0;
        let mut done = 0;
        window::for_each_window(source, &plan, &mut |line: &Line, w, interior, first_ping| {
            progress("detrending and sweeping", history.len() * windows + done, cfg.max_iterations * windows);
            let g = match &whole {
                Some(g) => g.window(w.clone()),
                None => {
                    let spare = std::mem::take(&mut spare);
                    let mut g = LineGeometry::of_pings_reusing(line, w.clone(), cfg.lever_arm_m, ping_rate_hz, spare)?;
                    // The whole line's course, not the window's.
                    if let Some(track) = g.track.as_mut() {
                        track.set_course(course);
                    }
                    g
                }
            };
            let wbase = &base[first_ping..first_ping + w.len()];
            let own = interior.start - w.start..interior.end - w.start;
            // The line's pings of the interior.
            let at = first_ping + own.start..first_ping + own.end;
            if at.start != written {
                return Err(EstimateError::BadLine {
                    line: name.clone(),
                    message: format!("window interiors out of order: pings {at:?} after {written}"),
                });
            }
            written = at.end;
            let mut line_sums = pass.per_ping.slices();
            let mut out = line_sums.range(at);
            if from_moments {
                g.window_moments_into(wbase, &d.config, frame.as_ref(), own, &mut workspace, out);
            } else {
                // Per block of pings, while it is in cache: its moments, regressor and side
                // sums, and its beams for the engine to sweep.
                let blocks = g.prepared_blocks(wbase, &d.config, frame.as_ref(), own, &|p: PreparedLine| {
                    let sums = (ping_moments(&p.input), engine::regressor_sums(&p.input, 1), side_moments(&p));
                    (sums, p.input)
                });
                let mut input = EngineInput::new(g.lever_arm_m);
                let mut i = 0;
                for ((moments, regressors, side), block_input) in blocks {
                    let o = out.range(i..i + moments.len());
                    o.moments.copy_from_slice(&moments);
                    o.regressors.copy_from_slice(&regressors);
                    o.side.copy_from_slice(&side);
                    i += moments.len();
                    input.append(&block_input);
                }
                for (t, s) in pass.sums.iter_mut().zip(engine.sweep(&input, &alphas, usize::MAX)?) {
                    *t += s;
                }
            }
            done += 1;
            if whole.is_none() {
                spare = g.into_arrays();
            }
            Ok(())
        })?;
        if written != pings {
            return Err(EstimateError::BadLine {
                line: name.clone(),
                message: format!("the windows reached {written} of the line's {pings} pings"),
            });
        }
        pass.beams_used = pass.per_ping.regressors.iter().map(|r| r.n as usize).sum();
        if pass.beams_used < 10 {
            return Err(EstimateError::TooFewTrendBeams { line: name.clone(), beams: pass.beams_used, needed: 10 });
        }
        if from_moments {
            pass.sums = sweep_moments(&pass.per_ping.moments, &sc, &base, scan.lever_arm_m, &alphas, usize::MAX);
        }
        let mut reg = RegressorSums::default();
        for r in &pass.per_ping.regressors {
            reg += *r;
        }
        let slopes: Vec<f64> = pass.sums.iter().map(|s| regress(&reg, s).map_or(f64::NAN, |r| r.slope_pitch)).collect();
        // A line too short to cross zero on its own keeps its base; the pooled sweep decides.
        let Some(alpha_hat) = zero_crossing(&alphas_deg, &slopes) else { break base };
        history.push(alpha_hat);
        let moved = (alpha_hat - base_deg).abs();
        if moved < cfg.tolerance_deg || history.len() >= cfg.max_iterations {
            break base;
        }
        base_deg = alpha_hat;
    };
    Ok(LinePartial {
        name,
        pings,
        beams_used: pass.beams_used,
        ping_rate_hz,
        lever_arm_m: scan.lever_arm_m,
        alpha_history_deg: history,
        base_alpha_deg: base_deg,
        wavelet_levels: d.config.level,
        trend_max_frequency_hz: d.trend_max_hz,
        lowest_attitude_frequency_hz: d.lowest_attitude_hz,
        block_pings: d.block_pings(ping_rate_hz, pings),
        measured: scan.measured.iter().map(|m| [m.roll, m.pitch]).collect(),
        base,
        swept: from_moments.then_some((alphas, pass.sums)),
        moments: pass.per_ping.moments,
        regressors: pass.per_ping.regressors,
        side: pass.per_ping.side,
        screened: scan.screened,
    })
}
