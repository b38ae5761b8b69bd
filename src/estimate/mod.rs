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
//! sums at two candidates around α̂. The misalignment is significant when |α̂| exceeds
//! `significance_z` standard errors.

use crate::detrend::{self, Columns, DetrendConfig, PingExtent, Resampler};
use crate::engine::moments::{ping_moments, sweep_moments, PingMoments};
use crate::engine::{self, BeamValues, CandidateSums, Engine, EngineError, EngineInput, RegressorSums, BASIS};
use crate::geometry::{self, BeamPosition, PingCoefficients, RollPitch};
use crate::robust;
use crate::screen::Screened;
use crate::spectrum::{self, Diagnosis, SpectralEvidence};
use crate::survey::Line;
use crate::wavelet::Wavelet;
use identify::{Identifiability, LineMotion};
use nalgebra::{Matrix3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::borrow::Cow;
use window::{LineSource, WindowPlan};

pub mod footprint;
pub mod fused;
pub mod identify;
pub mod window;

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
    /// Huber regression by iteratively reweighted least squares ([`crate::robust`]).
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
    #[error("no usable beams: {0}")]
    NoBeams(String),
    /// The lines cannot determine the parameters at all (a singular regression): an answer,
    /// not a failure; each reason a sentence.
    #[error("these lines cannot tell: {}", why.join("; "))]
    CannotTell { why: Vec<String> },
    #[error(transparent)]
    Engine(#[from] EngineError),
    /// Reading a line's file failed (the message names the file, record and field).
    #[error("{0}")]
    Source(String),
}

/// What one line contributes, prepared for the engine under one base candidate.
pub struct PreparedLine {
    pub input: EngineInput,
    /// Per used beam: +1 / −1 for mid-outer beams of the starboard / port side, 0 otherwise.
    pub diagnosis_side: Vec<f64>,
    pub ping_rate_hz: f64,
}

/// The per-line data that does not depend on the candidate: each beam's transducer vector,
/// for the whole line or for a window of its pings (then ping and beam indices are the
/// window's own).
pub struct LineGeometry<'a> {
    pub line: &'a Line,
    /// The line's index of the first ping.
    pub first_ping: usize,
    /// Beams of ping `p` are `ping_offsets[p]..ping_offsets[p + 1]`, from 0.
    pub ping_offsets: Vec<usize>,
    pub measured: Vec<RollPitch>,
    /// Transducer-frame vectors of the valid beams (NaN for the others), one array per
    /// component ([`vectors`](Self::vectors)).
    xyz: [Cow<'a, [f64]>; 3],
    pub valid: Cow<'a, [bool]>,
    pub lever_arm_m: [f64; 3],
    pub ping_rate_hz: f64,
    /// What was set aside as impossible (screen.rs), its pings counted from this geometry's
    /// first; empty for a window of another geometry.
    pub screened: Screened,
    /// The ship's along-track advance per ping and its yaw off the track (footprint.rs);
    /// None without positions.
    pub track: Option<footprint::Track>,
}

impl<'a> LineGeometry<'a> {
    pub fn new(line: &'a Line, lever_arm_m: Option<[f64; 3]>) -> Result<Self, EstimateError> {
        let ping_rate_hz = line.ping_rate_hz().ok_or_else(|| EstimateError::BadLine {
            line: line.name.clone(),
            message: "fewer than two pings with increasing times".into(),
        })?;
        Self::with_rate(line, lever_arm_m, ping_rate_hz)
    }

    /// [`new`](Self::new) for a piece of a line, whose ping rate is the whole line's.
    pub fn with_rate(line: &'a Line, lever_arm_m: Option<[f64; 3]>, ping_rate_hz: f64) -> Result<Self, EstimateError> {
        Self::of_pings(line, 0..line.ping_count(), lever_arm_m, ping_rate_hz)
    }

    /// The geometry of pings `pings` of a line whose ping rate is `ping_rate_hz`.
    pub fn of_pings(
        line: &'a Line,
        pings: std::ops::Range<usize>,
        lever_arm_m: Option<[f64; 3]>,
        ping_rate_hz: f64,
    ) -> Result<Self, EstimateError> {
        Ok(Self::build_from(line, pings, lever_arm_m, ping_rate_hz, false, Arrays::New)?.0)
    }

    /// [`of_pings`](Self::of_pings) in the arrays of a geometry done with
    /// ([`into_arrays`](Self::into_arrays)): the windows of a streamed line, one after the
    /// other, then map no fresh memory.
    pub fn of_pings_reusing(
        line: &'a Line,
        pings: std::ops::Range<usize>,
        lever_arm_m: Option<[f64; 3]>,
        ping_rate_hz: f64,
        spare: GeometryArrays,
    ) -> Result<Self, EstimateError> {
        Ok(Self::build_from(line, pings, lever_arm_m, ping_rate_hz, false, Arrays::Reused(spare))?.0)
    }

    /// The arrays this geometry owns, for another ([`of_pings_reusing`](Self::of_pings_reusing));
    /// empty ones where it borrows them.
    pub fn into_arrays(self) -> GeometryArrays {
        let [x, y, z] = self.xyz.map(|a| match a {
            Cow::Owned(v) => v,
            Cow::Borrowed(_) => Vec::new(),
        });
        let valid = match self.valid {
            Cow::Owned(v) => v,
            Cow::Borrowed(_) => Vec::new(),
        };
        GeometryArrays { xyz: [x, y, z], valid }
    }

    /// [`with_rate`](Self::with_rate) and the [`extents`](Self::extents), in one pass over
    /// the beams (each beam's vector georeferenced as it is made, not read back).
    pub fn with_extents(
        line: &'a Line,
        lever_arm_m: Option<[f64; 3]>,
        ping_rate_hz: f64,
    ) -> Result<(Self, Vec<PingExtent>), EstimateError> {
        Self::build_from(line, 0..line.ping_count(), lever_arm_m, ping_rate_hz, true, Arrays::New)
    }

    /// [`with_extents`](Self::with_extents) of a line given up to its geometry: the
    /// vectors are made in the line's own along-track, across-track and depth arrays and the
    /// beams used in its flags, which are taken from it (its beam arrays are left empty; the
    /// geometry keeps its pings). No array of the size of the line is allocated: an estimate
    /// of a 9.5 M-beam line maps 228 MB fewer pages.
    pub fn with_extents_in_place(
        line: &'a mut Line,
        lever_arm_m: Option<[f64; 3]>,
        ping_rate_hz: f64,
    ) -> Result<(Self, Vec<PingExtent>), EstimateError> {
        line.check_shape().map_err(|message| EstimateError::BadLine { line: line.name.clone(), message })?;
        let b = &mut line.beams;
        let arrays = [std::mem::take(&mut b.along_m), std::mem::take(&mut b.across_m), std::mem::take(&mut b.depth_m)];
        let valid = std::mem::take(&mut b.valid);
        (b.beam_angle_deg, b.travel_time_s) = (None, None);
        let line: &'a Line = line;
        let arrays = Arrays::InPlace(GeometryArrays { xyz: arrays, valid });
        Self::build_from(line, 0..line.ping_count(), lever_arm_m, ping_rate_hz, true, arrays)
    }

    /// The geometry of pings `pings`, in `arrays`: from the line's beams, or, in place, in
    /// the line's own arrays.
    fn build_from(
        line: &'a Line,
        pings: std::ops::Range<usize>,
        lever_arm_m: Option<[f64; 3]>,
        ping_rate_hz: f64,
        with_extents: bool,
        arrays: Arrays,
    ) -> Result<(Self, Vec<PingExtent>), EstimateError> {
        let from_line = !matches!(arrays, Arrays::InPlace(_));
        if from_line {
            line.check_shape().map_err(|message| EstimateError::BadLine { line: line.name.clone(), message })?;
        }
        let lever_arm_m = lever_arm_m.unwrap_or(line.lever_arm_m);
        let first_beam = line.ping_offsets[pings.start];
        let ping_offsets: Vec<usize> =
            line.ping_offsets[pings.start..=pings.end].iter().map(|o| o - first_beam).collect();
        // Pings with an impossible attitude (screen.rs) lose their beams, and take their
        // neighbour's attitude so that the spectra do not see the spike.
        let mut screened = Screened::default();
        let bad_ping: Vec<bool> = pings
            .clone()
            .enumerate()
            .map(|(p, i)| !screened.check_ping(p, line.pings.roll[i], line.pings.pitch[i], line.pings.heave_m[i]))
            .collect();
        let mut roll_pitch: Vec<(f64, f64)> =
            pings.clone().map(|i| (line.pings.roll[i], line.pings.pitch[i])).collect();
        if screened.pings_bad_attitude > 0 {
            crate::screen::bridge_bad_pings(&mut roll_pitch, &bad_ping);
        }
        let measured: Vec<RollPitch> = roll_pitch.iter().map(|&(r, p)| RollPitch::new(r, p)).collect();
        let beams = ping_offsets[ping_offsets.len() - 1];
        // New arrays are zeroed, so that the tasks below fault their own pages in; every
        // entry is written there: a vector for the beams used, NaN for the others.
        let GeometryArrays { xyz: [mut x, mut y, mut z], mut valid } = match arrays {
            Arrays::New => GeometryArrays {
                xyz: [vec![0.0; beams], vec![0.0; beams], vec![0.0; beams]],
                valid: vec![false; beams],
            },
            Arrays::Reused(mut a) => {
                a.xyz.iter_mut().for_each(|v| v.resize(beams, 0.0));
                a.valid.resize(beams, false);
                a
            }
            Arrays::InPlace(a) => a,
        };
        let b = &line.beams;
        let blocks = ping_blocks(&ping_offsets);
        let pieces: Vec<_> = split_beams(&mut x, &ping_offsets, &blocks)
            .into_iter()
            .zip(split_beams(&mut y, &ping_offsets, &blocks))
            .zip(split_beams(&mut z, &ping_offsets, &blocks))
            .zip(split_beams(&mut valid, &ping_offsets, &blocks))
            .zip(blocks.iter().cloned())
            .collect();
        let extents = pieces.into_par_iter().map(|((((x, y), z), ok), block)| {
            let b0 = ping_offsets[block.start];
            let mut extents = Vec::with_capacity(if with_extents { block.len() } else { 0 });
            let (mut across, mut vertical) = (Vec::new(), Vec::new());
            let mut screened = Screened::default();
            for p in block {
                let heave = line.pings.heave_m[pings.start + p];
                let back = geometry::PingFrame::new(measured[p], heave, line.lever_arm_m);
                let beams = ping_offsets[p] - b0..ping_offsets[p + 1] - b0;
                // The recorded beam: from the line, or where its vector goes.
                let recorded = |j: usize, x: &[f64], y: &[f64], z: &[f64], ok: &[bool]| {
                    if from_line {
                        let g = j + b0 + first_beam;
                        (
                            BeamPosition { along_m: b.along_m[g], across_m: b.across_m[g], depth_m: b.depth_m[g] },
                            b.valid[g],
                        )
                    } else {
                        (BeamPosition { along_m: x[j], across_m: y[j], depth_m: z[j] }, ok[j])
                    }
                };
                let median_depth = crate::screen::median_depth_m(
                    beams
                        .clone()
                        .map(|j| recorded(j, x, y, z, ok))
                        .filter(|(_, flag)| *flag)
                        .map(|(beam, _)| beam.depth_m),
                    &mut vertical,
                );
                // Range spikes among the beams the other checks would keep.
                let candidates: Vec<(usize, (f64, f64))> = beams
                    .clone()
                    .filter_map(|j| {
                        let (beam, flag) = recorded(j, x, y, z, ok);
                        let fine = flag
                            && !bad_ping[p]
                            && crate::screen::possible(beam.along_m, beam.across_m, beam.depth_m, median_depth);
                        fine.then_some((j, (beam.across_m, beam.depth_m)))
                    })
                    .collect();
                let depths: Vec<(f64, f64)> = candidates.iter().map(|c| c.1).collect();
                let mut spike = vec![None; beams.len()];
                for (c, s) in candidates.iter().zip(crate::screen::depth_spikes(&depths, median_depth)) {
                    spike[c.0 - beams.start] = s;
                }
                let first_in_ping = beams.start;
                for j in beams {
                    let (beam, flag) = recorded(j, x, y, z, ok);
                    (x[j], y[j], z[j], ok[j]) = (f64::NAN, f64::NAN, f64::NAN, false);
                    if !(flag && beam.depth_m.is_finite() && beam.across_m.is_finite() && beam.along_m.is_finite()) {
                        continue;
                    }
                    let in_ping = j - first_in_ping;
                    // (A spike was judged only among the beams of a sound ping.)
                    if let Some(m) = spike[in_ping] {
                        screened.spike(p, in_ping, beam.depth_m, m);
                        continue;
                    }
                    if bad_ping[p] {
                        screened.beams_of_bad_pings += 1;
                        continue;
                    }
                    if !screened.check_beam(p, in_ping, beam.along_m, beam.across_m, beam.depth_m, median_depth) {
                        continue;
                    }
                    let t = back.back_compute(beam);
                    if t.z > 0.0 {
                        (x[j], y[j], z[j], ok[j]) = (t.x, t.y, t.z, true);
                    }
                }
                if with_extents {
                    let beams = ping_offsets[p] - b0..ping_offsets[p + 1] - b0;
                    let coefs = ping_alpha_coefficients(measured[p], 0.0, lever_arm_m);
                    let v = Vectors { x: &x[beams.clone()], y: &y[beams.clone()], z: &z[beams.clone()] };
                    extents.push(ping_extent(&coefs, v, &ok[beams], heave, &mut across, &mut vertical));
                }
            }
            (extents, screened)
        });
        let (extents, pieces_screened): (Vec<Vec<PingExtent>>, Vec<Screened>) = extents.unzip();
        for s in &pieces_screened {
            screened.merge(s, 0);
        }
        let geometry = Self {
            line,
            first_ping: pings.start,
            ping_offsets,
            measured,
            xyz: [Cow::Owned(x), Cow::Owned(y), Cow::Owned(z)],
            valid: Cow::Owned(valid),
            lever_arm_m,
            ping_rate_hz,
            screened,
            track: footprint::Track::of(line, pings.clone()),
        };
        Ok((geometry, extents.concat()))
    }

    /// The transducer-frame vectors of the beams.
    pub fn vectors(&self) -> Vectors<'_> {
        let [x, y, z] = &self.xyz;
        Vectors { x, y, z }
    }

    /// The geometry of pings `pings` of this one, its beams borrowed.
    pub fn window(&self, pings: std::ops::Range<usize>) -> LineGeometry<'_> {
        let (b0, b1) = (self.ping_offsets[pings.start], self.ping_offsets[pings.end]);
        LineGeometry {
            line: self.line,
            first_ping: self.first_ping + pings.start,
            ping_offsets: self.ping_offsets[pings.start..=pings.end].iter().map(|o| o - b0).collect(),
            measured: self.measured[pings.clone()].to_vec(),
            xyz: std::array::from_fn(|k| Cow::Borrowed(&self.xyz[k][b0..b1])),
            valid: Cow::Borrowed(&self.valid[b0..b1]),
            lever_arm_m: self.lever_arm_m,
            ping_rate_hz: self.ping_rate_hz,
            screened: Screened::default(),
            track: self.track.as_ref().map(|t| t.slice(pings)),
        }
    }

    pub fn ping_count(&self) -> usize {
        self.measured.len()
    }

    /// The beam indices of ping `p`.
    pub fn beam_range(&self, p: usize) -> std::ops::Range<usize> {
        self.ping_offsets[p]..self.ping_offsets[p + 1]
    }

    /// The heave the sonar applied at ping `p`.
    pub fn heave_m(&self, p: usize) -> f64 {
        self.line.pings.heave_m[self.first_ping + p]
    }

    /// Every valid beam re-georeferenced with per-ping coefficients `coefs`
    /// ([`geometry::PingCoefficients`] flattened: depth row, across row, induced heave).
    pub fn georeference_all(&self, coefs: &[[f64; BASIS]]) -> Georeferenced {
        let (n, vectors) = (self.valid.len(), self.vectors());
        let mut g = Georeferenced { depth: vec![f64::NAN; n], across: vec![f64::NAN; n], vertical: vec![f64::NAN; n] };
        let blocks = ping_blocks(&self.ping_offsets);
        let pieces = split_beams(&mut g.depth, &self.ping_offsets, &blocks)
            .into_iter()
            .zip(split_beams(&mut g.across, &self.ping_offsets, &blocks))
            .zip(split_beams(&mut g.vertical, &self.ping_offsets, &blocks))
            .zip(blocks.iter().cloned());
        pieces.collect::<Vec<_>>().into_par_iter().for_each(|(((depth, across), vertical), pings)| {
            let b0 = self.ping_offsets[pings.start];
            for p in pings {
                let c = &coefs[p];
                let heave = self.heave_m(p);
                for j in self.beam_range(p) {
                    if !self.valid[j] {
                        continue;
                    }
                    let b = georeference_beam(c, vectors.at(j), heave);
                    vertical[j - b0] = b.vertical_m;
                    depth[j - b0] = b.depth_m;
                    across[j - b0] = b.across_m;
                }
            }
        });
        g
    }

    /// How far each ping's valid beams reach where the sonar put them (α = 0 under the
    /// attitude it applied): what fixes the line's detrending frame.
    pub fn extents(&self) -> Vec<PingExtent> {
        let coefs = self.alpha_coefficients(0.0);
        (0..self.ping_count())
            .into_par_iter()
            .map_init(
                || (Vec::new(), Vec::new()),
                |(across, vertical), p| {
                    let r = self.beam_range(p);
                    let v = self.vectors().range(r.clone());
                    ping_extent(&coefs[p], v, &self.valid[r], self.heave_m(p), across, vertical)
                },
            )
            .collect()
    }

    /// The residuals of the beams of pings `interior` that have a trend, under base
    /// coefficients `coefs` (one per ping of the geometry), with the raw regressors that
    /// `regressors` makes from the georeferenced beams passed through the same detrending as
    /// the depths. The trend runs over every ping of the geometry: a window of a line
    /// detrends as the whole line does in its interior (see `window`).
    pub fn residuals(
        &self,
        coefs: &[[f64; BASIS]],
        regressors: &dyn Fn(&Georeferenced) -> Vec<Vec<f64>>,
        detrend_cfg: &DetrendConfig,
        frame: Option<&SwathFrame>,
        interior: std::ops::Range<usize>,
    ) -> Residuals {
        let pieces = self.residual_blocks(coefs, regressors, detrend_cfg, frame, interior, &|r| r);
        let mut out = Residuals { ping_offsets: vec![0], ..Default::default() };
        for piece in &pieces {
            out.append(piece);
        }
        out
    }

    /// [`residuals`](Self::residuals) in blocks of consecutive pings, each handed to `finish`
    /// in the task that made it (while it is in cache), in ping order.
    pub fn residual_blocks<T: Send>(
        &self,
        coefs: &[[f64; BASIS]],
        regressors: &dyn Fn(&Georeferenced) -> Vec<Vec<f64>>,
        detrend_cfg: &DetrendConfig,
        frame: Option<&SwathFrame>,
        interior: std::ops::Range<usize>,
        finish: &(dyn Fn(Residuals) -> T + Sync),
    ) -> Vec<T> {
        let geo = self.georeference_all(coefs);
        let raw = regressors(&geo);
        let Some(frame) = frame else {
            let empty = Residuals {
                first_ping: interior.start,
                ping_offsets: vec![0; interior.len() + 1],
                regressors: vec![vec![]; raw.len()],
                ..Default::default()
            };
            return vec![finish(empty)];
        };
        let usable = &frame.columns.usable;
        let resampler = Resampler::new(frame.columns.grid, &self.ping_offsets, &geo.across, &self.valid);
        let mut series: Vec<&[f64]> = vec![&geo.depth];
        series.extend(raw.iter().map(|r| &r[..]));
        let mut trends = resampler.trends(&series, detrend_cfg, usable);
        let trend = trends.remove(0);
        let (tan_lo, tan_hi) = frame.mid_outer_tan();
        let vectors = self.vectors();
        let out = blocks_of(interior)
            .into_par_iter()
            .map(|pings| {
                let beams = self.ping_offsets[pings.end] - self.ping_offsets[pings.start];
                let mut out = Residuals::with_capacity(pings.start, pings.len(), beams, raw.len());
                let mut detrended = vec![0.0; raw.len()];
                for p in pings {
                    'beams: for j in self.beam_range(p) {
                        if !self.valid[j] {
                            continue;
                        }
                        let Some((t0, slope)) = trend.at(p, geo.across[j]) else { continue };
                        if !(t0 > 0.0) {
                            continue;
                        }
                        // The trend where the beam lands along the track (footprint.rs).
                        let track = self.track.as_ref().filter(|_| detrend_cfg.footprint);
                        let t0 = match (track, footprint::neighbours(p, self.ping_count())) {
                            (Some(track), Some((a, b))) => {
                                let (ta, tb) = (trend.at(a, geo.across[j]), trend.at(b, geo.across[j]));
                                let along = footprint::along_m(&coefs[p], vectors.at(j));
                                let along = track.along_track_m(p, along, geo.across[j]);
                                let distance = (b - a) as f64 * track.spacing_m[p];
                                match (ta, tb) {
                                    (Some((ta, _)), Some((tb, _))) => {
                                        footprint::at_footprint(t0, ta, tb, distance, along)
                                    }
                                    _ => t0,
                                }
                            }
                            _ => t0,
                        };
                        for (k, t) in trends.iter().enumerate() {
                            let Some((tk, _)) = t.at(p, geo.across[j]) else { continue 'beams };
                            detrended[k] = raw[k][j] - tk;
                        }
                        let (eps0, u) = beam_terms(vectors.at(j), geo.depth[j], t0, slope);
                        out.beam.push(j);
                        out.eps0.push(eps0);
                        out.u.push(u);
                        for (k, d) in detrended.iter().enumerate() {
                            out.regressors[k].push(*d);
                        }
                        out.side.push(diagnosis_side(geo.across[j], geo.tan_theta(j), tan_lo, tan_hi));
                    }
                    out.ping_offsets.push(out.beam.len());
                }
                finish(out)
            })
            .collect();
        out
    }

    /// The base coefficients of candidate α (radians) for every ping.
    pub fn alpha_coefficients(&self, alpha: f64) -> Vec<[f64; BASIS]> {
        alpha_coefficients(&self.measured, alpha, self.lever_arm_m)
    }

    /// Everything the engine needs under base candidate `base_alpha` (radians).
    pub fn prepare(&self, base_alpha: f64, detrend_cfg: &DetrendConfig) -> PreparedLine {
        self.prepare_with_base(self.alpha_coefficients(base_alpha), detrend_cfg)
    }

    /// Everything the engine needs under base coefficients of any attitude model, the whole
    /// line in its own frame.
    pub fn prepare_with_base(&self, base: Vec<[f64; BASIS]>, detrend_cfg: &DetrendConfig) -> PreparedLine {
        let frame = SwathFrame::from_extents(&self.extents(), detrend_cfg.min_coverage);
        self.prepare_window(&base, detrend_cfg, frame.as_ref(), 0..self.ping_count())
    }

    /// Everything the engine needs of pings `interior`, detrended over every ping of the
    /// geometry in `frame` (the line's), under base coefficients `base` (one per ping).
    pub fn prepare_window(
        &self,
        base: &[[f64; BASIS]],
        detrend_cfg: &DetrendConfig,
        frame: Option<&SwathFrame>,
        interior: std::ops::Range<usize>,
    ) -> PreparedLine {
        let pieces = self.prepared_blocks(base, detrend_cfg, frame, interior, &|p| p);
        let mut out = PreparedLine {
            input: EngineInput::new(self.lever_arm_m),
            diagnosis_side: Vec::new(),
            ping_rate_hz: self.ping_rate_hz,
        };
        for piece in &pieces {
            out.input.append(&piece.input);
            out.diagnosis_side.extend_from_slice(&piece.diagnosis_side);
        }
        out
    }

    /// [`prepare_window`](Self::prepare_window) in blocks of consecutive pings, each handed to
    /// `finish` in the task that made it, in ping order.
    pub fn prepared_blocks<T: Send>(
        &self,
        base: &[[f64; BASIS]],
        detrend_cfg: &DetrendConfig,
        frame: Option<&SwathFrame>,
        interior: std::ops::Range<usize>,
        finish: &(dyn Fn(PreparedLine) -> T + Sync),
    ) -> Vec<T> {
        let signatures = |geo: &Georeferenced| -> Vec<Vec<f64>> {
            let n = geo.depth.len();
            let (mut g_p, mut g_r) = (vec![0.0; n], vec![0.0; n]);
            let blocks = ping_blocks(&self.ping_offsets);
            let pieces: Vec<_> = split_beams(&mut g_p, &self.ping_offsets, &blocks)
                .into_iter()
                .zip(split_beams(&mut g_r, &self.ping_offsets, &blocks))
                .zip(blocks.iter().cloned())
                .collect();
            pieces.into_par_iter().for_each(|((gp, gr), pings)| {
                let b0 = self.ping_offsets[pings.start];
                for p in pings {
                    let (sr, sp) = (self.measured[p].roll.sin(), self.measured[p].pitch.sin());
                    for j in self.beam_range(p) {
                        if self.valid[j] {
                            gp[j - b0] = geo.tan_theta(j) * sp;
                            gr[j - b0] = geo.tan_theta(j) * sr;
                        }
                    }
                }
            });
            vec![g_p, g_r]
        };
        self.residual_blocks(base, &signatures, detrend_cfg, frame, interior, &|r: Residuals| {
            let (p0, pings) = (r.first_ping, r.ping_offsets.len() - 1);
            let mut input = EngineInput::new(self.lever_arm_m);
            input.reserve(pings, r.beam.len());
            for k in 0..pings {
                for i in r.ping_offsets[k]..r.ping_offsets[k + 1] {
                    input.push_beam(BeamValues {
                        eps0: r.eps0[i],
                        u: r.u[i],
                        g_pitch: r.regressors[0][i],
                        g_roll: r.regressors[1][i],
                    });
                }
                input.end_ping(self.measured[p0 + k], base[p0 + k]);
            }
            finish(PreparedLine { input, diagnosis_side: r.side, ping_rate_hz: self.ping_rate_hz })
        })
    }
}

/// What a line's detrending fixes once from all its pings, where the sonar put the beams, so
/// that every window of the line and every base candidate detrend in the same frame: the
/// columns of the trend surface, and the typical outermost beam angle (the diagnosis takes
/// the mid-outer beams, between half and nine tenths of it: paper §2.2, the inner beams
/// barely feel roll and the outermost are noisiest).
#[derive(Debug, Clone, PartialEq)]
pub struct SwathFrame {
    pub columns: Columns,
    /// Median over pings of the largest level-frame beam angle, radians.
    pub outer_theta_rad: f64,
}

impl SwathFrame {
    /// The mid-outer beams of the diagnosis: level angles between half and nine tenths of the
    /// line's typical outermost one, as a range of tangents.
    pub fn mid_outer_tan(&self) -> (f64, f64) {
        ((0.5 * self.outer_theta_rad).tan(), (0.9 * self.outer_theta_rad).tan())
    }

    /// None when the beams span no width.
    pub fn from_extents(extents: &[PingExtent], min_coverage: f64) -> Option<SwathFrame> {
        let columns = Columns::from_extents(extents, min_coverage)?;
        let mut outer: Vec<f64> = extents.iter().filter(|e| e.beams > 0).map(|e| e.outer_theta_rad).collect();
        outer.sort_by(f64::total_cmp);
        Some(SwathFrame { columns, outer_theta_rad: outer.get(outer.len() / 2).copied().unwrap_or(0.0) })
    }
}

/// The base coefficients of candidate α (radians) for pings of measured attitude `measured`.
pub fn alpha_coefficients(measured: &[RollPitch], alpha: f64, lever_arm_m: [f64; 3]) -> Vec<[f64; BASIS]> {
    measured.iter().map(|&m| ping_alpha_coefficients(m, alpha, lever_arm_m)).collect()
}

/// One ping's entry of [`alpha_coefficients`].
fn ping_alpha_coefficients(measured: RollPitch, alpha: f64, lever_arm_m: [f64; 3]) -> [f64; BASIS] {
    PingCoefficients::new(geometry::vessel_from_mru(measured, alpha), lever_arm_m).flatten()
}

/// The extent of a ping's beams of transducer-frame vectors `vectors` under coefficients
/// `coefs` and applied heave `heave_m` (`across`, `vertical`: buffers).
fn ping_extent(
    coefs: &[f64; BASIS],
    vectors: Vectors,
    valid: &[bool],
    heave_m: f64,
    across: &mut Vec<f64>,
    vertical: &mut Vec<f64>,
) -> PingExtent {
    across.clear();
    vertical.clear();
    for (j, &ok) in valid.iter().enumerate() {
        let b = georeference_beam(coefs, vectors.at(j), heave_m);
        across.push(if ok { b.across_m } else { f64::NAN });
        vertical.push(if ok { b.vertical_m } else { f64::NAN });
    }
    PingExtent::of(across, vertical, valid)
}

/// A geometry's arrays: its vectors' components and its beams used.
#[derive(Debug, Default)]
pub struct GeometryArrays {
    xyz: [Vec<f64>; 3],
    valid: Vec<bool>,
}

/// Where a geometry's arrays come from.
enum Arrays {
    New,
    /// Those of a geometry done with, whatever they hold.
    Reused(GeometryArrays),
    /// The line's own along-track, across-track and depth arrays and flags (all its pings),
    /// which hold its recorded beams.
    InPlace(GeometryArrays),
}

/// Transducer-frame vectors of beams, one slice per component.
#[derive(Debug, Clone, Copy)]
pub struct Vectors<'s> {
    pub x: &'s [f64],
    pub y: &'s [f64],
    pub z: &'s [f64],
}

impl<'s> Vectors<'s> {
    pub fn len(&self) -> usize {
        self.x.len()
    }

    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// Beam `j`'s vector.
    #[inline]
    pub fn at(&self, j: usize) -> [f64; 3] {
        [self.x[j], self.y[j], self.z[j]]
    }

    /// Beams `r`.
    pub fn range(&self, r: std::ops::Range<usize>) -> Vectors<'s> {
        Vectors { x: &self.x[r.clone()], y: &self.y[r.clone()], z: &self.z[r] }
    }
}

/// One beam re-georeferenced (eq. 5–7 with the per-ping coefficients).
#[derive(Debug, Clone, Copy)]
pub struct LevelBeam {
    /// Below the transducer.
    pub vertical_m: f64,
    pub depth_m: f64,
    pub across_m: f64,
}

impl LevelBeam {
    /// tanθ: across-track over vertical, θ from the vertical in the level frame.
    #[inline]
    pub fn tan_theta(&self) -> f64 {
        self.across_m / self.vertical_m
    }
}

/// Transducer-frame vector `v` of a ping with coefficients `c` ([`geometry::PingCoefficients`]
/// flattened: depth row, across row, induced heave) and applied heave `heave_m`.
#[inline]
pub fn georeference_beam(c: &[f64; BASIS], v: [f64; 3], heave_m: f64) -> LevelBeam {
    let z = c[0] * v[0] + c[1] * v[1] + c[2] * v[2];
    LevelBeam { vertical_m: z, depth_m: z - heave_m - c[5], across_m: c[3] * v[1] + c[4] * v[2] }
}

/// A beam's base residual ε0 = (z − t)/t as a fraction of the trend t, and its basis values u
/// (engine/mod.rs): under a candidate ε = ε0 + d·u, the trend moving with the across-track
/// position by its slope.
#[inline]
pub fn beam_terms(v: [f64; 3], depth_m: f64, trend_m: f64, slope: f64) -> (f64, [f64; BASIS]) {
    let inv = 1.0 / trend_m;
    ((depth_m - trend_m) * inv, [v[0] * inv, v[1] * inv, v[2] * inv, -slope * v[1] * inv, -slope * v[2] * inv, -inv])
}

/// +1 / −1 for a mid-outer beam (|tanθ| within `tan_lo..=tan_hi`) of the starboard / port
/// side, 0 otherwise.
#[inline]
pub fn diagnosis_side(across_m: f64, tan_theta: f64, tan_lo: f64, tan_hi: f64) -> f64 {
    let tan = tan_theta.abs();
    if tan >= tan_lo && tan <= tan_hi {
        across_m.signum()
    } else {
        0.0
    }
}

/// Every beam of a line re-georeferenced: depth, across-track distance, and vertical below
/// the transducer (NaN for beams not used).
#[derive(Debug, Clone, Default)]
pub struct Georeferenced {
    pub depth: Vec<f64>,
    pub across: Vec<f64>,
    pub vertical: Vec<f64>,
}

impl Georeferenced {
    /// tanθ of beam `j`: across-track over vertical, θ from the vertical in the level frame.
    pub fn tan_theta(&self, j: usize) -> f64 {
        self.across[j] / self.vertical[j]
    }
}

/// The beams of a line that have a trend, in ping order, with their residual under the base
/// candidate, basis values (engine/mod.rs) and detrended regressors.
#[derive(Debug, Clone, Default)]
pub struct Residuals {
    /// The geometry's index of the first ping.
    pub first_ping: usize,
    /// Entries of its ping `p` are `ping_offsets[p]..ping_offsets[p + 1]`.
    pub ping_offsets: Vec<usize>,
    /// The line's beam index of each entry.
    pub beam: Vec<usize>,
    pub eps0: Vec<f64>,
    pub u: Vec<[f64; BASIS]>,
    pub regressors: Vec<Vec<f64>>,
    /// +1 / −1 for mid-outer beams of the starboard / port side, 0 otherwise.
    pub side: Vec<f64>,
}

impl Residuals {
    fn with_capacity(first_ping: usize, pings: usize, beams: usize, regressors: usize) -> Residuals {
        let mut ping_offsets = Vec::with_capacity(pings + 1);
        ping_offsets.push(0);
        Residuals {
            first_ping,
            ping_offsets,
            beam: Vec::with_capacity(beams),
            eps0: Vec::with_capacity(beams),
            u: Vec::with_capacity(beams),
            regressors: vec![Vec::with_capacity(beams); regressors],
            side: Vec::with_capacity(beams),
        }
    }

    /// Appends the entries of the next pings.
    fn append(&mut self, o: &Residuals) {
        if self.ping_offsets.len() == 1 {
            self.first_ping = o.first_ping;
        }
        if self.regressors.is_empty() {
            self.regressors = vec![vec![]; o.regressors.len()];
        }
        let n = self.beam.len();
        self.ping_offsets.extend(o.ping_offsets[1..].iter().map(|x| x + n));
        self.beam.extend_from_slice(&o.beam);
        self.eps0.extend_from_slice(&o.eps0);
        self.u.extend_from_slice(&o.u);
        for (r, q) in self.regressors.iter_mut().zip(&o.regressors) {
            r.extend_from_slice(q);
        }
        self.side.extend_from_slice(&o.side);
    }
}

/// Pings per block of the parallel passes over a line's beams.
const BLOCK_PINGS: usize = 256;

/// Blocks of consecutive pings of a line with `ping_offsets`.
fn ping_blocks(ping_offsets: &[usize]) -> Vec<std::ops::Range<usize>> {
    blocks_of(0..ping_offsets.len().saturating_sub(1))
}

/// The pings `pings` in blocks of [`BLOCK_PINGS`].
fn blocks_of(pings: std::ops::Range<usize>) -> Vec<std::ops::Range<usize>> {
    pings.clone().step_by(BLOCK_PINGS).map(|a| a..(a + BLOCK_PINGS).min(pings.end)).collect()
}

/// `v` (one value per beam) cut at the beam boundaries of ping blocks `blocks`.
fn split_beams<'v, T>(v: &'v mut [T], ping_offsets: &[usize], blocks: &[std::ops::Range<usize>]) -> Vec<&'v mut [T]> {
    let mut rest = v;
    let mut out = Vec::with_capacity(blocks.len());
    for b in blocks {
        let (head, tail) = std::mem::take(&mut rest).split_at_mut(ping_offsets[b.end] - ping_offsets[b.start]);
        out.push(head);
        rest = tail;
    }
    out
}

/// The joint regression of ε on (1, g_p, g_r) from sums.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Regression {
    pub slope_pitch: f64,
    pub slope_roll: f64,
    pub intercept: f64,
    /// Ordinary least-squares standard error of slope_pitch (ignores correlation).
    pub slope_pitch_ols_stderr: f64,
    pub residual_rms: f64,
}

pub fn regress(r: &RegressorSums, s: &CandidateSums) -> Option<Regression> {
    let xtx = Matrix3::new(r.n, r.gp, r.gr, r.gp, r.gp2, r.gpgr, r.gr, r.gpgr, r.gr2);
    let xty = Vector3::new(s.eps, s.eps_gp, s.eps_gr);
    let inv = xtx.try_inverse()?;
    let b = inv * xty;
    let ss = (s.eps2 - b.dot(&xty)).max(0.0);
    let dof = (r.n - 3.0).max(1.0);
    let var = ss / dof;
    Some(Regression {
        intercept: b[0],
        slope_pitch: b[1],
        slope_roll: b[2],
        slope_pitch_ols_stderr: (var * inv[(1, 1)]).max(0.0).sqrt(),
        residual_rms: (ss / r.n.max(1.0)).sqrt(),
    })
}

/// Where the slopes cross zero going down (eq. 16: slope ≈ sin α − sin α_c), interpolated
/// between candidates; the steepest such crossing where there are several.
pub fn zero_crossing(alphas: &[f64], slopes: &[f64]) -> Option<f64> {
    let mut best: Option<(f64, f64)> = None;
    for i in 0..alphas.len().saturating_sub(1) {
        let (b0, b1) = (slopes[i], slopes[i + 1]);
        if !(b0.is_finite() && b1.is_finite()) || !(b0 >= 0.0 && b1 < 0.0) {
            continue;
        }
        let a = alphas[i] + (alphas[i + 1] - alphas[i]) * b0 / (b0 - b1);
        let steep = b0 - b1;
        if best.is_none_or(|(_, s)| steep > s) {
            best = Some((a, steep));
        }
    }
    best.map(|(a, _)| a)
}

#[derive(Debug, Clone, Serialize)]
pub struct LineEstimate {
    pub file: String,
    pub pings: usize,
    pub beams_used: usize,
    pub alpha_deg: Option<f64>,
    /// The larger of the two below.
    pub alpha_stderr_deg: Option<f64>,
    pub alpha_stderr_bootstrap_deg: Option<f64>,
    /// Delete-one-segment jackknife over eighths of the line.
    pub alpha_stderr_segments_deg: Option<f64>,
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
    /// The larger of the block bootstrap's and the segments' standard errors, times the
    /// Birge ratio of the lines where it exceeds 1.
    pub alpha_stderr_deg: f64,
    pub alpha_stderr_bootstrap_deg: Option<f64>,
    pub alpha_stderr_segments_deg: Option<f64>,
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

/// The periodograms of sin r′ and sin p′ of pings of measured attitude `measured`.
pub fn attitude_spectra(measured: &[RollPitch], ping_rate_hz: f64) -> (spectrum::Spectrum, spectrum::Spectrum) {
    let roll: Vec<f64> = measured.iter().map(|m| m.roll.sin()).collect();
    let pitch: Vec<f64> = measured.iter().map(|m| m.pitch.sin()).collect();
    (spectrum::periodogram(&roll, ping_rate_hz), spectrum::periodogram(&pitch, ping_rate_hz))
}

/// The detrending settings of a set of lines, from the attitude spectra of the longest.
pub struct Detrending {
    /// Index of the longest line.
    pub main: usize,
    pub roll_spectrum: spectrum::Spectrum,
    pub pitch_spectrum: spectrum::Spectrum,
    /// f_a of eq. 12: the lower half-power frequency of the roll and pitch spectra.
    pub lowest_attitude_hz: f64,
    /// (f_s/2)/2ⁿ: the highest frequency the trend keeps.
    pub trend_max_hz: f64,
    pub config: DetrendConfig,
}

impl Detrending {
    pub fn choose(geoms: &[LineGeometry], cfg: &EstimateConfig) -> Detrending {
        let main = (0..geoms.len()).max_by_key(|&i| geoms[i].ping_count()).unwrap_or(0);
        let g = &geoms[main];
        Detrending { main, ..Self::for_line(&g.measured, g.ping_rate_hz, cfg) }
    }

    /// The settings from one line's measured attitude (its pings in order).
    pub fn for_line(measured: &[RollPitch], ping_rate_hz: f64, cfg: &EstimateConfig) -> Detrending {
        let (roll_spectrum, pitch_spectrum) = attitude_spectra(measured, ping_rate_hz);
        let (pmin, pmax) = spectrum::WAVE_PERIOD_RANGE_S;
        let f_a = [&roll_spectrum, &pitch_spectrum]
            .iter()
            .filter_map(|s| s.lower_half_power_hz(pmin, pmax))
            .fold(f64::INFINITY, f64::min);
        let lowest_attitude_hz = if f_a.is_finite() { f_a } else { 1.0 / pmax };
        let (auto_level, _) = detrend::wavelet_level(ping_rate_hz, lowest_attitude_hz, measured.len(), cfg.wavelet);
        // A level given is held to what the line's length allows, as eq. 11–12's is.
        let level =
            cfg.level.map_or(auto_level, |l| l.min(crate::wavelet::max_level(measured.len(), cfg.wavelet).max(1)));
        Detrending {
            main: 0,
            roll_spectrum,
            pitch_spectrum,
            lowest_attitude_hz,
            trend_max_hz: ping_rate_hz / 2.0 / 2f64.powi(level as i32),
            config: DetrendConfig {
                wavelet: cfg.wavelet,
                level,
                min_coverage: cfg.min_coverage,
                // The trend's along-track slope is terrain only where the trend lies below the
                // motion band: where the line's length caps the level eq. 11–12 ask for, the
                // trend keeps part of the motion (EM302_0059.gsf: 50 pings, level 2 of 3), and
                // its slope times the footprint's offset, which follows the pitch, would pose as
                // misalignment.
                footprint: level >= level_needed(cfg, ping_rate_hz, lowest_attitude_hz),
            },
        }
    }

    /// The bootstrap's block length in pings of a line: [`block_s`](Self::block_s) at its ping
    /// rate, at most a tenth of the line (so that there are blocks to resample), at least one.
    pub fn block_pings(&self, ping_rate_hz: f64, pings: usize) -> usize {
        ((self.block_s() * ping_rate_hz).ceil() as usize).min(pings / 10).max(1)
    }

    /// Twice the longest of the roll and pitch periods: the bootstrap's block length, seconds.
    pub fn block_s(&self) -> f64 {
        let (pmin, pmax) = spectrum::WAVE_PERIOD_RANGE_S;
        2.0 * [self.roll_spectrum.peak_period_s(pmin, pmax), self.pitch_spectrum.peak_period_s(pmin, pmax)]
            .into_iter()
            .flatten()
            .fold(0.0f64, f64::max)
            .max(pmin)
    }
}

/// The joint regression at every candidate α (radians), pooled over the prepared lines.
pub fn sweep_regressions(
    prepared: &[PreparedLine],
    alphas: &[f64],
    engine: &dyn Engine,
) -> Result<Vec<Option<Regression>>, EngineError> {
    let mut totals = vec![CandidateSums::default(); alphas.len()];
    let mut reg = RegressorSums::default();
    for p in prepared {
        let sums = engine.sweep(&p.input, alphas, usize::MAX)?;
        for (t, s) in totals.iter_mut().zip(&sums) {
            *t += *s;
        }
        reg += engine::regressor_sums(&p.input, usize::MAX)[0];
    }
    Ok(totals.iter().map(|s| regress(&reg, s)).collect())
}

/// Progress callback: (what, done, total).
pub type Progress<'a> = &'a (dyn Fn(&str, usize, usize) + Sync);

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

impl LinePartial {
    /// Every per-ping array of the length `pings` says, the ping rate and lever arm finite:
    /// what the combination relies on (a partial read from a file is input).
    pub fn check_shape(&self) -> Result<(), String> {
        let arrays = [
            ("measured", self.measured.len()),
            ("base", self.base.len()),
            ("moments", self.moments.len()),
            ("regressors", self.regressors.len()),
            ("side", self.side.len()),
        ];
        if let Some((name, n)) = arrays.iter().find(|(_, n)| *n != self.pings) {
            return Err(format!("`{name}` holds {n} entries where `pings` says {}", self.pings));
        }
        if !(self.ping_rate_hz > 0.0 && self.ping_rate_hz.is_finite()) {
            return Err(format!("`ping_rate_hz` {} is not a finite number above zero", self.ping_rate_hz));
        }
        if !(self.block_pings >= 1 && self.block_pings <= self.pings.max(1)) {
            return Err(format!("`block_pings` {} is not from 1 to the line's {} pings", self.block_pings, self.pings));
        }
        if !self.lever_arm_m.iter().chain([&self.base_alpha_deg]).all(|v| v.is_finite()) {
            return Err("`lever_arm_m` or `base_alpha_deg` is not finite".into());
        }
        if self.wavelet_levels == 0 || self.wavelet_levels > 30 {
            return Err(format!("`wavelet_levels` {} is not from 1 to 30", self.wavelet_levels));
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

    fn attitude_spectra(&self) -> (spectrum::Spectrum, spectrum::Spectrum) {
        attitude_spectra(&self.measured(), self.ping_rate_hz)
    }
}

fn check_range(cfg: &EstimateConfig) -> Result<(), EstimateError> {
    if !(cfg.alpha_step_deg > 0.0) || !(cfg.alpha_max_deg > cfg.alpha_min_deg) {
        return Err(EstimateError::BadRange {
            min: cfg.alpha_min_deg,
            max: cfg.alpha_max_deg,
            step: cfg.alpha_step_deg,
        });
    }
    Ok(())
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
}

impl LineScan {
    /// The next pings, of geometry `g`, their `extents` and times.
    fn add(&mut self, g: &LineGeometry, extents: Vec<PingExtent>, times: &[f64]) {
        if self.time_s.is_empty() {
            self.lever_arm_m = g.lever_arm_m;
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
fn side_moments(prepared: &PreparedLine) -> Vec<SideMoments> {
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
    let d = Detrending::for_line(&scan.measured, ping_rate_hz, cfg);
    let frame = SwathFrame::from_extents(&scan.extents, d.config.min_coverage);
    drop(scan.extents);
    let plan = WindowPlan::new(pings, scan.beams, cfg.window_beams, d.config.level, cfg.wavelet);
    let alphas_deg = cfg.candidates_deg();
    let alphas: Vec<f64> = alphas_deg.iter().map(|a| a.to_radians()).collect();
    let sc = engine::measured_sin_cos(&scan.measured);
    let from_moments = engine.sweeps_moments();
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
                    LineGeometry::of_pings_reusing(line, w.clone(), cfg.lever_arm_m, ping_rate_hz, spare)?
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
            return Err(EstimateError::NoBeams(format!(
                "{name}: {} beams have a trend (is the swath too narrow or the line too short?)",
                pass.beams_used
            )));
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
        swept: from_moments.then(|| (alphas, pass.sums)),
        moments: pass.per_ping.moments,
        regressors: pass.per_ping.regressors,
        side: pass.per_ping.side,
        screened: scan.screened,
    })
}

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

/// What the combination keeps of each line.
struct LineMeta {
    name: String,
    pings: usize,
    beams_used: usize,
    block_pings: usize,
    iterations: usize,
    lever_arm_m: [f64; 3],
    motion: LineMotion,
    screened: Screened,
}

/// The wavelet level eq. 11–12 ask for at a ping rate and lowest attitude frequency, before a
/// line's length caps it; where the level was given, that one.
pub(crate) fn level_needed(cfg: &EstimateConfig, ping_rate_hz: f64, lowest_attitude_hz: f64) -> usize {
    // The wave band ends at 60 s: a lower f_a is a spectrum with nothing in the band.
    let f_a = lowest_attitude_hz.max(1.0 / spectrum::WAVE_PERIOD_RANGE_S.1);
    cfg.level.unwrap_or_else(|| detrend::wavelet_level(ping_rate_hz, f_a, usize::MAX >> 1, cfg.wavelet).0)
}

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
fn crossing_or_reason(
    alphas_deg: &[f64],
    slopes: &[f64],
    cfg: &EstimateConfig,
) -> Result<(f64, Option<String>), EstimateError> {
    if let Some(a) = zero_crossing(alphas_deg, slopes) {
        return Ok((a, None));
    }
    if let Some(at) = identify::crossing_outside(alphas_deg, slopes) {
        return Err(EstimateError::NoCrossing { min: cfg.alpha_min_deg, max: cfg.alpha_max_deg, at });
    }
    let why = if slopes.iter().all(|b| !b.is_finite()) {
        "the regression on tanθ·sin p′ and tanθ·sin r′ is singular at every candidate: one of the signatures does not vary".to_string()
    } else {
        format!(
            "the slope on tanθ·sin p′ does not cross zero between {}° and {}°, and its trend does not fall as eq. 16 says a misalignment's does: a wider range would not help",
            cfg.alpha_min_deg, cfg.alpha_max_deg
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
    let main =
        (0..meta.len()).max_by_key(|&i| meta[i].pings).ok_or_else(|| EstimateError::NoBeams("no lines".into()))?;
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
    })?;
    let (roll_spec, pitch_spec, residual_spec, wavelet_levels, trend_max_hz, f_a, main_history) =
        main_line.ok_or_else(|| EstimateError::NoBeams("the partials changed between passes".into()))?;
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

/// The four candidates the bootstrap and the before/after statistics take their per-block
/// sums at: α = 0, α̂, and α̂ ± 0.2° for the slope of the crossing.
fn probe_candidates_deg(alpha_hat: f64) -> [f64; 4] {
    let h = 0.2f64;
    [0.0, alpha_hat, alpha_hat - h, alpha_hat + h]
}

/// What an estimate rests on once α̂ is found, by either path: the per-block sums at the
/// probes, the lines, the main line's spectra (mid-outer residual, roll, pitch) and
/// detrending, and the run's particulars.
struct EstimateParts<'s> {
    /// The crossing; 0 where there is none (then `no_crossing` says why).
    alpha_hat: f64,
    no_crossing: Option<String>,
    probes: ProbeBlocks,
    lines: Vec<LineMeta>,
    spectra: [&'s spectrum::Spectrum; 3],
    wavelet_levels: usize,
    trend_max_hz: f64,
    lowest_attitude_hz: f64,
    alpha_history_deg: Vec<f64>,
    candidates: usize,
    backend: String,
    /// Warnings from the combination (duplicate lines).
    warnings: Vec<String>,
    start: std::time::Instant,
}

impl EstimateParts<'_> {
    /// The bootstrap and the segments' jackknife, the per-line estimates and whether each
    /// line can tell, the lines' agreement, the diagnosis, and the estimate.
    fn finish(self, cfg: &EstimateConfig) -> Result<Estimate, EstimateError> {
        let sum = self.probes.summarise(cfg);
        let meta = &self.lines;
        let lines_out: Vec<LineEstimate> = meta
            .iter()
            .zip(&sum.per_line)
            .map(|(m, f)| {
                let mut why = m.motion.reasons();
                match f.alpha {
                    Some(_) => {
                        why.extend(identify::fit_reasons(f.gain, f.signature_rms, f.stderr().unwrap_or(f64::NAN)))
                    }
                    None => why.push("its own regression is singular at the crossing".to_string()),
                }
                LineEstimate {
                    file: m.name.clone(),
                    pings: m.pings,
                    beams_used: m.beams_used,
                    alpha_deg: f.alpha,
                    alpha_stderr_deg: f.stderr(),
                    alpha_stderr_bootstrap_deg: f.stderr_bootstrap,
                    alpha_stderr_segments_deg: f.stderr_segments,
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
        let birge = between.as_ref().map_or(1.0, |b| b.birge_ratio.max(1.0));
        let pooled_se = sum.pooled.stderr().map(|s| s * birge).unwrap_or(f64::NAN);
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
            alpha_range_deg: [cfg.alpha_min_deg, cfg.alpha_max_deg, cfg.alpha_step_deg],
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

/// The estimate with every beam evaluated under every candidate by the engine, the lines
/// detrended together: the path of the robust metric, whose weights depend on each beam and
/// so have no moments.
fn estimate_per_beam(
    lines: &[Line],
    cfg: &EstimateConfig,
    engine: &dyn Engine,
    progress: Progress,
) -> Result<Estimate, EstimateError> {
    let start = std::time::Instant::now();
    check_range(cfg)?;
    let geoms: Vec<LineGeometry> =
        lines.iter().map(|l| LineGeometry::new(l, cfg.lever_arm_m)).collect::<Result<_, _>>()?;
    if geoms.is_empty() {
        return Err(EstimateError::NoBeams("no lines".into()));
    }
    let d = Detrending::choose(&geoms, cfg);
    let main = &geoms[d.main];
    let (level, trend_max_hz, f_a) = (d.config.level, d.trend_max_hz, d.lowest_attitude_hz);
    let detrend_cfg = d.config;

    let alphas_deg = cfg.candidates_deg();
    let alphas: Vec<f64> = alphas_deg.iter().map(|a| a.to_radians()).collect();
    let mut base_deg: f64 = 0.0;
    let mut history = Vec::new();
    let mut no_crossing = None;
    let mut prepared: Vec<PreparedLine>;
    // The factorised engine takes the robust metric as weighted moments; the per-beam
    // engines fit every candidate (the reference).
    let fast_robust = cfg.metric == Metric::Robust && engine.sweeps_moments();
    let mut weighing = match cfg.metric {
        Metric::Ls => Weighing::None,
        Metric::Robust => Weighing::PerCandidate,
    };
    loop {
        progress("detrending", history.len(), cfg.max_iterations);
        prepared = geoms.iter().map(|g| g.prepare(base_deg.to_radians(), &detrend_cfg)).collect();
        let beams: usize = prepared.iter().map(|p| p.input.beam_count()).sum();
        if beams < 10 {
            return Err(EstimateError::NoBeams(format!(
                "{beams} beams have a trend (is the swath too narrow or the line too short?)"
            )));
        }
        progress("sweeping candidates", history.len(), cfg.max_iterations);
        let whole = vec![usize::MAX; prepared.len()];
        let slopes = |w: &Weighing| -> Result<Vec<f64>, EstimateError> {
            let mut totals = vec![(RegressorSums::default(), CandidateSums::default()); alphas.len()];
            for line in blocked_sums(engine, &prepared, &alphas, w, &whole)? {
                for (t, s) in totals.iter_mut().zip(&line) {
                    t.0 += s.0;
                    t.1 += s.1;
                }
            }
            Ok(totals.iter().map(|(r, s)| regress(r, s).map_or(f64::NAN, |r| r.slope_pitch)).collect())
        };
        let first = if fast_robust { Weighing::None } else { weighing.clone() };
        let (mut alpha_hat, mut reason) = crossing_or_reason(&alphas_deg, &slopes(&first)?, cfg)?;
        if fast_robust && reason.is_none() {
            // IRLS as weighted moments (robust.rs): the Huber fit's weights at α̂, every
            // candidate's weighted slope, the crossing, until α̂ settles.
            let inputs: Vec<&EngineInput> = prepared.iter().map(|p| &p.input).collect();
            for _ in 0..robust::MAX_STEPS {
                let at = alpha_hat.to_radians();
                // From the last fit (the previous α̂'s, or the previous trend's).
                let last = match &weighing {
                    Weighing::At(_, f) => Some(*f),
                    _ => None,
                };
                let w = Weighing::At(at, robust::huber_fit_at(engine, &inputs, at, last)?);
                let (next, r) = crossing_or_reason(&alphas_deg, &slopes(&w)?, cfg)?;
                weighing = w;
                if r.is_some() {
                    reason = r;
                    break;
                }
                let moved = (next - alpha_hat).abs();
                alpha_hat = next;
                if moved < robust::ALPHA_TOLERANCE_DEG {
                    break;
                }
            }
        }
        if reason.is_some() {
            no_crossing = reason;
            base_deg = 0.0;
            break;
        }
        history.push(alpha_hat);
        let moved = (alpha_hat - base_deg).abs();
        base_deg = alpha_hat;
        if moved < cfg.tolerance_deg || history.len() >= cfg.max_iterations {
            break;
        }
    }
    let alpha_hat = base_deg;
    // The final prepared input was built at the previous base (within the tolerance of α̂).

    // Bootstrap and before/after statistics from per-block sums at four candidates.
    let probe_deg = probe_candidates_deg(alpha_hat);
    let probe: Vec<f64> = probe_deg.iter().map(|a| a.to_radians()).collect();
    // Per block: the regression sums at each probe (under the robust metric, with the
    // weights of the fit to all the data).
    let mut block_sums: Vec<[(RegressorSums, CandidateSums); 4]> = Vec::new();
    let mut line_blocks: Vec<std::ops::Range<usize>> = Vec::new();
    let block_pings: Vec<usize> =
        prepared.iter().map(|p| d.block_pings(p.ping_rate_hz, p.input.ping_count())).collect();
    for line in blocked_sums(engine, &prepared, &probe, &weighing, &block_pings)? {
        let nb = line.len() / probe.len();
        let first = block_sums.len();
        for b in 0..nb {
            block_sums.push(std::array::from_fn(|c| line[c * nb + b]));
        }
        line_blocks.push(first..block_sums.len());
    }
    let lines_meta: Vec<LineMeta> = prepared
        .iter()
        .zip(&geoms)
        .zip(&block_pings)
        .map(|((p, g), &block_pings)| LineMeta {
            name: g.line.name.clone(),
            pings: g.ping_count(),
            beams_used: p.input.beam_count(),
            block_pings,
            iterations: history.len(),
            lever_arm_m: g.lever_arm_m,
            motion: LineMotion::of(
                &g.measured.iter().map(|m| [m.roll, m.pitch]).collect::<Vec<_>>(),
                g.ping_rate_hz,
                level,
                level_needed(cfg, g.ping_rate_hz, f_a),
            ),
            screened: g.screened.clone(),
        })
        .collect();
    let series = side_series(&prepared[d.main], 0.0);
    let residual_spec = spectrum::periodogram(&series, main.ping_rate_hz);
    EstimateParts {
        alpha_hat,
        no_crossing,
        probes: ProbeBlocks { probe_deg, sums: block_sums, line_blocks },
        lines: lines_meta,
        spectra: [&residual_spec, &d.roll_spectrum, &d.pitch_spectrum],
        wavelet_levels: level,
        trend_max_hz,
        lowest_attitude_hz: f_a,
        alpha_history_deg: history,
        candidates: alphas.len(),
        backend: engine.name(),
        warnings: Vec::new(),
        start,
    }
    .finish(cfg)
}

/// How beams are weighed: not (least squares), by each candidate's own Huber fit (the
/// robust metric on the per-beam engines), or by the Huber fit at one candidate (radians),
/// fixed for every candidate (the robust metric as weighted moments).
#[derive(Debug, Clone)]
enum Weighing {
    None,
    PerCandidate,
    At(f64, engine::HuberFit),
}

/// Per line, per block of `block_pings[line]` pings, each candidate's regression sums under
/// the metric: `out[line][candidate * blocks + block]`. Under the robust metric the weights
/// are those of each candidate's fit to all the lines.
fn blocked_sums(
    engine: &dyn Engine,
    prepared: &[PreparedLine],
    alphas: &[f64],
    weighing: &Weighing,
    block_pings: &[usize],
) -> Result<Vec<Vec<(RegressorSums, CandidateSums)>>, EngineError> {
    let fits = match weighing {
        Weighing::None => None,
        Weighing::PerCandidate => {
            let inputs: Vec<&EngineInput> = prepared.iter().map(|p| &p.input).collect();
            Some(robust::huber_fits(engine, &inputs, alphas)?.0)
        }
        Weighing::At(alpha, fit) => {
            return Ok(prepared
                .iter()
                .zip(block_pings)
                .map(|(p, &bp)| robust::weighted_sweep(&p.input, &robust::weigh(&p.input, *alpha, fit), alphas, bp))
                .collect())
        }
    };
    prepared
        .iter()
        .zip(block_pings)
        .map(|(p, &bp)| match &fits {
            None => {
                let reg = engine::regressor_sums(&p.input, bp);
                let sums = engine.sweep(&p.input, alphas, bp)?;
                Ok(sums.iter().enumerate().map(|(i, s)| (reg[i % reg.len()], *s)).collect())
            }
            Some(f) => Ok(engine.sweep_huber(&p.input, alphas, f, bp)?.iter().map(|w| w.regression_sums()).collect()),
        })
        .collect()
}

/// Per-block regression sums at the four probe candidates (α = 0, α̂, α̂ ∓ h) of every line,
/// in survey order: what the block bootstrap and the segments' jackknife of the zero crossing
/// resample.
struct ProbeBlocks {
    probe_deg: [f64; 4],
    /// Per block, at each probe: the regressor and candidate sums.
    sums: Vec<[(RegressorSums, CandidateSums); 4]>,
    /// The blocks of each line.
    line_blocks: Vec<std::ops::Range<usize>>,
}

type ProbeSums = [(RegressorSums, CandidateSums); 4];

/// What the probes' sums say of a line, or of the pooled lines: the crossing, its standard
/// errors, the slope's gain near it and the spread of the detrended signature.
#[derive(Debug, Clone, Default)]
struct CrossingFit {
    alpha: Option<f64>,
    stderr_bootstrap: Option<f64>,
    stderr_segments: Option<f64>,
    /// d(slope)/dα at the crossing, per radian (eq. 16: −cos α ≈ −1).
    gain: f64,
    /// RMS of the detrended tanθ·sin p′.
    signature_rms: f64,
}

impl CrossingFit {
    /// The larger of the block bootstrap's and the segments' standard errors: the bootstrap
    /// sees the noise from block to block, the segments what a stretch of terrain and motion
    /// as long as an eighth of the line can do.
    fn stderr(&self) -> Option<f64> {
        match (self.stderr_bootstrap.filter(|s| s.is_finite()), self.stderr_segments.filter(|s| s.is_finite())) {
            (Some(a), Some(b)) => Some(a.max(b)),
            (a, b) => a.or(b),
        }
    }
}

/// What [`ProbeBlocks::summarise`] gives.
struct ProbeSummary {
    /// The regressions at the four probes over every block (None: singular).
    all: Option<[Regression; 4]>,
    pooled: CrossingFit,
    before_se: f64,
    after_se: f64,
    per_line: Vec<CrossingFit>,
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
        let (stderr_bootstrap, before_se, after_se) = self.bootstrap(blocks, cfg.bootstrap_replicates, seed);
        let fit = CrossingFit {
            alpha: Some(self.crossing(&f)).filter(|a| a.is_finite()),
            stderr_bootstrap,
            stderr_segments: self.jackknife(segments),
            gain: self.gain(&f),
            signature_rms: (r.gp2 / r.n - mean * mean).max(0.0).sqrt(),
        };
        (fit, before_se, after_se)
    }

    /// The fit over everything with its standard errors, and each line's own.
    fn summarise(&self, cfg: &EstimateConfig) -> ProbeSummary {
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

/// How well the lines' own estimates agree with one α: χ² of the identifiable lines' α about
/// their weighted mean, its degrees of freedom and p value, and the Birge ratio √(χ²/dof),
/// by which the pooled standard error is scaled where it exceeds 1 (the lines disagree by more
/// than their own error bars say: what one line's terrain and motion did is then in the
/// pooled error too).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BetweenLines {
    pub lines: usize,
    pub chi2: f64,
    pub dof: usize,
    pub p_value: f64,
    pub birge_ratio: f64,
}

impl BetweenLines {
    fn of(lines: &[LineEstimate]) -> Option<BetweenLines> {
        use statrs::distribution::{ChiSquared, ContinuousCDF};
        let own: Vec<(f64, f64)> = lines
            .iter()
            .filter(|l| l.identifiability.identifiable)
            .filter_map(|l| Some((l.alpha_deg?, l.alpha_stderr_deg?)))
            .filter(|(a, s)| a.is_finite() && *s > 0.0 && s.is_finite())
            .collect();
        if own.len() < 2 {
            return None;
        }
        let w: f64 = own.iter().map(|(_, s)| 1.0 / (s * s)).sum();
        let mean = own.iter().map(|(a, s)| a / (s * s)).sum::<f64>() / w;
        let chi2: f64 = own.iter().map(|(a, s)| ((a - mean) / s).powi(2)).sum();
        let dof = own.len() - 1;
        let p_value = ChiSquared::new(dof as f64).map_or(f64::NAN, |d| d.sf(chi2));
        Some(BetweenLines { lines: own.len(), chi2, dof, p_value, birge_ratio: (chi2 / dof as f64).sqrt() })
    }
}

/// The lines grouped by their own α (lines without one join the current group).
fn group_line_estimates(lines: &[LineEstimate], z: f64) -> crate::groups::Grouping {
    let own: Vec<(String, f64, f64)> = lines
        .iter()
        .map(|l| (l.file.clone(), l.alpha_deg.unwrap_or(f64::NAN), l.alpha_stderr_deg.unwrap_or(f64::NAN)))
        .collect();
    crate::groups::group_lines(&own, z)
}

fn std_dev(x: &[f64]) -> f64 {
    if x.len() < 2 {
        return f64::NAN;
    }
    let m = x.iter().sum::<f64>() / x.len() as f64;
    (x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (x.len() - 1) as f64).sqrt()
}

/// Per ping, the mean residual of the mid-outer beams under candidate `alpha`, starboard
/// minus port (a roll-like error has opposite signs on the two sides).
pub fn side_series(p: &PreparedLine, alpha: f64) -> Vec<f64> {
    let inp = &p.input;
    let sc = engine::measured_sin_cos(&inp.measured);
    (0..inp.ping_count())
        .map(|i| {
            let coef = engine::candidate_coefficients(sc[i], alpha.sin(), alpha.cos(), inp.lever_arm_m);
            let (mut sum, mut n) = (0.0, 0usize);
            for b in 0..inp.beams_in_ping(i) {
                let side = p.diagnosis_side[inp.ping_offsets[i] + b];
                if side == 0.0 {
                    continue;
                }
                let v = inp.beam(i, b);
                let mut e = v.eps0;
                for k in 0..BASIS {
                    e += (coef[k] - inp.base[i][k]) * v.u[k];
                }
                sum += side * e;
                n += 1;
            }
            if n > 0 {
                sum / n as f64
            } else {
                0.0
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The first pass's extents, made with the vectors, are those read back from them.
    #[test]
    fn extents_made_with_the_geometry_are_its_extents() {
        use crate::sim::{simulate, SimConfig, Terrain};
        let mut line =
            simulate(&SimConfig { pings: 700, beams: 31, terrain: Terrain::Sandwaves, ..Default::default() }).recorded;
        for j in (0..line.beams.valid.len()).filter(|j| j % 17 == 0 || (310..341).contains(j)) {
            line.beams.valid[j] = false;
        }
        let rate = line.ping_rate_hz().unwrap();
        let (g, extents) = LineGeometry::with_extents(&line, Some([0.4, -0.2, 1.1]), rate).unwrap();
        let read_back = g.extents();
        assert_eq!(extents.len(), 700);
        assert_eq!(extents[20].beams, 31 - (20 * 31..21 * 31).filter(|j| j % 17 == 0).count());
        assert!(extents[20].outer_theta_rad > 0.5);
        // Ping 10 has no beams, and a NaN angle: compare the bits.
        assert_eq!(extents[10].beams, 0);
        assert!(extents[10].outer_theta_rad.is_nan());
        let bits = |e: &[PingExtent]| -> Vec<([u64; 3], usize)> {
            e.iter().map(|x| ([x.lo_m.to_bits(), x.hi_m.to_bits(), x.outer_theta_rad.to_bits()], x.beams)).collect()
        };
        assert_eq!(bits(&extents), bits(&read_back));
    }

    /// A line given up to its geometry gives what the line lent to it gives: the same
    /// vectors, flags and extents bit for bit, and the same partial.
    #[test]
    fn the_geometry_made_in_the_line_is_the_one_made_from_it() {
        use crate::sim::{simulate, SimConfig, Terrain};
        let mut line = simulate(&SimConfig {
            pings: 1500,
            beams: 31,
            alpha_deg: 1.1,
            terrain: Terrain::Sandwaves,
            ..Default::default()
        })
        .recorded;
        for j in (0..line.beams.valid.len()).filter(|j| j % 17 == 0 || (310..341).contains(j)) {
            line.beams.valid[j] = false;
        }
        // Valid beams without a finite position, and one above the transducer.
        (line.beams.depth_m[400], line.beams.across_m[401], line.beams.along_m[402]) =
            (f64::NAN, f64::INFINITY, f64::NAN);
        line.beams.depth_m[403] = -50.0;
        let rate = line.ping_rate_hz().unwrap();
        let lever = Some([0.4, -0.2, 1.1]);
        let (g, extents) = LineGeometry::with_extents(&line, lever, rate).unwrap();
        let mut given = line.clone();
        let (h, in_place) = LineGeometry::with_extents_in_place(&mut given, lever, rate).unwrap();
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        let (a, b) = (g.vectors(), h.vectors());
        for (u, w) in [(a.x, b.x), (a.y, b.y), (a.z, b.z)] {
            assert!(bits(u) == bits(w), "the vectors differ");
        }
        assert!(a.x[400].is_nan() && a.x[403].is_nan() && !g.valid[401] && g.valid[404]);
        assert!(g.valid == h.valid, "the flags differ");
        assert!((&g.ping_offsets, &g.measured) == (&h.ping_offsets, &h.measured), "the pings differ");
        let ext = |e: &[PingExtent]| {
            e.iter().map(|x| (bits(&[x.lo_m, x.hi_m, x.outer_theta_rad]), x.beams)).collect::<Vec<_>>()
        };
        assert!(ext(&extents) == ext(&in_place), "the extents differ");
        drop(h);
        assert!(
            given.beams.depth_m.is_empty() && given.beams.valid.is_empty(),
            "the line's beams went to the geometry"
        );
        let cfg = EstimateConfig::default();
        let engine = crate::engine::moments::MomentsEngine;
        let lent = line_partial(&line, &cfg, &engine, &|_, _, _| {}).unwrap();
        let mut given = line.clone();
        let own = line_partial_in_place(&mut given, &cfg, &engine, &|_, _, _| {}).unwrap();
        assert!(lent.beams_used > 30_000 && lent.alpha_history_deg.len() >= 2);
        assert_eq!(lent.alpha_history_deg, own.alpha_history_deg);
        assert!(
            (lent.moments, lent.regressors, lent.side) == (own.moments, own.regressors, own.side),
            "the sums differ"
        );
    }

    #[test]
    fn zero_crossing_interpolates_the_falling_crossing() {
        let a = [-2.0, -1.0, 0.0, 1.0, 2.0];
        let s: Vec<f64> = a.iter().map(|x: &f64| (0.3f64 - x).to_radians().sin()).collect();
        let z = zero_crossing(&a, &s).unwrap();
        assert!((z - 0.3).abs() < 1e-4, "{z}");
        // A rising crossing is not a solution.
        let rising: Vec<f64> = s.iter().map(|v| -v).collect();
        assert!(zero_crossing(&a, &rising).is_none());
    }

    #[test]
    fn regression_recovers_known_slopes() {
        let mut r = RegressorSums::default();
        let mut s = CandidateSums::default();
        for i in 0..1000 {
            let gp = ((i * 37) % 101) as f64 / 100.0 - 0.5;
            let gr = ((i * 53) % 97) as f64 / 97.0 - 0.5;
            let e = 0.01 + 0.03 * gp - 0.02 * gr;
            r += RegressorSums { n: 1.0, gp, gr, gp2: gp * gp, gr2: gr * gr, gpgr: gp * gr };
            s += CandidateSums { eps: e, eps2: e * e, eps_gp: e * gp, eps_gr: e * gr };
        }
        let f = regress(&r, &s).unwrap();
        assert!(
            (f.slope_pitch - 0.03).abs() < 1e-12
                && (f.slope_roll + 0.02).abs() < 1e-12
                && (f.intercept - 0.01).abs() < 1e-12
        );
        assert!(f.residual_rms < 1e-9);
    }

    #[test]
    fn candidate_grid_includes_both_ends() {
        let c = EstimateConfig::default().candidates_deg();
        assert_eq!(c.len(), 1001);
        assert!((c[0] + 5.0).abs() < 1e-12 && (c[1000] - 5.0).abs() < 1e-9 && c[500].abs() < 1e-9);
    }
}
