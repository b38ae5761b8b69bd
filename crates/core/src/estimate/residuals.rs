//! Stage 2: a line's residuals under a base candidate. Every valid beam re-georeferenced
//! (eq. 5–7 with the per-ping coefficients), the trend surface over (ping, across-track
//! position) and each beam's residual ε0 = (z − t)/t from it, as a fraction of depth, with
//! its basis values u (engine/mod.rs: under a candidate ε = ε0 + d·u). The signature
//! regressors g_p = tanθ·sin p′ and g_r = tanθ·sin r′ go through the same detrending
//! (Frisch–Waugh–Lovell), so the trend stays fixed while the candidates are swept. Also the
//! mid-outer beams of the §2.2 diagnosis, and their per-ping series.

use super::footprint;
use super::line_geometry::{blocks_of, georeference_beam, ping_blocks, split_beams, LineGeometry, SwathFrame};
use crate::detrend::{DetrendConfig, Resampler};
use crate::engine::{self, BeamValues, EngineInput, BASIS};
use crate::geometry::RollPitch;
use rayon::prelude::*;

/// The regressors of [`LineGeometry::residual_blocks`]: made from the beams
/// georeferenced under the base and detrended with the depths, or detrended already (per
/// beam, NaN where a beam has no trend, as a pass with them raw kept them: the joint model's
/// `JointLine::prepare_holding`).
pub enum Regressors<'a> {
    Raw(&'a dyn Fn(&Georeferenced) -> Vec<Vec<f64>>),
    Detrended(&'a [Vec<f64>]),
}

/// What one line contributes, prepared for the engine under one base candidate.
pub struct PreparedLine {
    pub input: EngineInput,
    /// Per used beam: +1 / −1 for mid-outer beams of the starboard / port side, 0 otherwise.
    pub diagnosis_side: Vec<f64>,
    pub ping_rate_hz: f64,
}

impl LineGeometry<'_> {
    /// Every valid beam re-georeferenced with per-ping coefficients `coefs`
    /// ([`geometry::PingCoefficients`](crate::geometry::PingCoefficients) flattened: depth row, across row, induced heave).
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

    /// The residuals of the beams of pings `interior` that have a trend, under base
    /// coefficients `coefs` (one per ping of the geometry), in blocks of consecutive pings,
    /// each block's beams handed as they are made to the [`ResidualSink`] that `start` makes
    /// for it (given its pings and an upper bound on its beams) and
    /// the sink to `finish` in the task that filled it, in ping order: nothing per beam is
    /// kept but what the sink keeps (the engine's input; the joint model's per-ping moments).
    /// The regressors are raw (made from the georeferenced beams and passed through the same
    /// detrending as the depths) or detrended already. The trend runs over every ping of the
    /// geometry: a window of a line detrends as the whole line does in its interior (see
    /// `window`).
    #[allow(clippy::too_many_arguments)]
    pub fn residual_blocks<S: ResidualSink, T: Send>(
        &self,
        coefs: &[[f64; BASIS]],
        regressors: Regressors<'_>,
        detrend_cfg: &DetrendConfig,
        frame: Option<&SwathFrame>,
        interior: std::ops::Range<usize>,
        start: &(dyn Fn(std::ops::Range<usize>, usize) -> S + Sync),
        finish: &(dyn Fn(S) -> T + Sync),
    ) -> Vec<T> {
        let geo = self.georeference_all(coefs);
        let (raw, detrended_already): (std::borrow::Cow<[Vec<f64>]>, bool) = match regressors {
            Regressors::Raw(f) => (f(&geo).into(), false),
            Regressors::Detrended(d) => (d.into(), true),
        };
        let Some(frame) = frame else {
            let mut empty = start(interior.clone(), 0);
            interior.for_each(|_| empty.end_ping());
            return vec![finish(empty)];
        };
        let usable = &frame.columns.usable;
        let resampler = Resampler::new(frame.columns.grid, &self.ping_offsets, &geo.across, &self.valid);
        let mut series: Vec<&[f64]> = vec![&geo.depth];
        if !detrended_already {
            series.extend(raw.iter().map(|r| &r[..]));
        }
        let mut trends = resampler.trends(&series, detrend_cfg, usable);
        let trend = trends.remove(0);
        let (tan_lo, tan_hi) = frame.mid_outer_tan();
        let vectors = self.vectors();
        let pings = self.ping_count();
        // The trend at beam j of ping p where it lands (footprint.rs), its across-track slope,
        // and where along the track the footprint lies, in pings from its own.
        let track = self.track.as_ref().filter(|_| detrend_cfg.footprint);
        let at_beam = |p: usize, j: usize| -> Option<(f64, f64, Option<f64>)> {
            let (t0, slope) = trend.at(p, geo.across[j])?;
            if !(t0 > 0.0) {
                return None;
            }
            let (Some(track), Some((a, b))) = (track, footprint::neighbours(p, pings)) else {
                return Some((t0, slope, None));
            };
            let along = footprint::along_m(&coefs[p], vectors.at(j));
            let along = track.along_track_m(p, along, geo.across[j]);
            let distance = (b - a) as f64 * track.spacing_m[p];
            let t0 = match (trend.at(a, geo.across[j]), trend.at(b, geo.across[j])) {
                (Some((ta, _)), Some((tb, _))) => footprint::at_footprint(t0, ta, tb, distance, along),
                _ => t0,
            };
            Some((t0, slope, track.offset_pings(p, along)))
        };
        // The terrain along the track that the trend leaves (footprint.rs), from the
        // residuals of the pings around the interior, added in ping order.
        let profile = track.map(|_| {
            let feeders = footprint::profile_feeders(&interior, pings);
            let per_block: Vec<Vec<(usize, f64, bool, f64)>> = blocks_of(feeders)
                .into_par_iter()
                .map(|block| {
                    let mut v = Vec::new();
                    for p in block {
                        for j in self.beam_range(p).filter(|&j| self.valid[j]) {
                            if let Some((t0, _, Some(a))) = at_beam(p, j) {
                                v.push((p, a, geo.across[j] > 0.0, geo.depth[j] - t0));
                            }
                        }
                    }
                    v
                })
                .collect();
            footprint::ProfileBuilder::of_beams(pings, per_block.into_iter().flatten())
        });
        let out = blocks_of(interior)
            .into_par_iter()
            .map(|pings| {
                let beams = self.ping_offsets[pings.end] - self.ping_offsets[pings.start];
                let mut out = start(pings.clone(), beams);
                let regressors = raw.len();
                let centred = out.centred_regressors().min(regressors);
                // The ping's beams with a trend: index, trend, its slope, the profile at the
                // footprint; and their detrended regressors, `regressors` a beam.
                let mut beams: Vec<(usize, f64, f64, f64)> = Vec::new();
                let mut detrended: Vec<f64> = Vec::new();
                for p in pings {
                    beams.clear();
                    detrended.clear();
                    'beams: for j in self.beam_range(p).filter(|&j| self.valid[j]) {
                        let Some((t0, slope, offset)) = at_beam(p, j) else { continue };
                        let first = detrended.len();
                        if detrended_already {
                            for r in raw.iter() {
                                if !r[j].is_finite() {
                                    detrended.truncate(first);
                                    continue 'beams;
                                }
                                detrended.push(r[j]);
                            }
                        }
                        for (k, t) in trends.iter().enumerate() {
                            let Some((tk, _)) = t.at(p, geo.across[j]) else {
                                detrended.truncate(first);
                                continue 'beams;
                            };
                            detrended.push(raw[k][j] - tk);
                        }
                        let at = match (&profile, offset) {
                            (Some(profile), Some(a)) => profile.at(p, a),
                            _ => 0.0,
                        };
                        beams.push((j, t0, slope, at));
                    }
                    // The sink's signatures centred on the ping (held ones were when held).
                    if !detrended_already {
                        centre_on_ping(&mut detrended, regressors, centred);
                    }
                    let shift = footprint::profile_shift(beams.iter().map(|b| b.3));
                    for (b, &(j, t0, slope, at)) in beams.iter().enumerate() {
                        let g = &detrended[b * regressors..(b + 1) * regressors];
                        let t0 = t0 + (at - shift);
                        let (eps0, u) = beam_terms(vectors.at(j), geo.depth[j], t0, slope);
                        let side = diagnosis_side(geo.across[j], geo.tan_theta(j), tan_lo, tan_hi);
                        out.beam(j, eps0, &u, g, side);
                    }
                    out.end_ping();
                }
                finish(out)
            })
            .collect();
        out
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
        // The pieces' arrays in one allocation each: grown piece by piece, the beams (22 MB
        // for the default line) were copied five times over into fresh pages.
        let pings = pieces.iter().map(|p| p.input.ping_count()).sum();
        let beams = pieces.iter().map(|p| p.input.beam_count()).sum();
        out.input.reserve(pings, beams);
        out.diagnosis_side.reserve_exact(pieces.iter().map(|p| p.diagnosis_side.len()).sum());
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
        // Each beam pushed into its block's engine input as the detrending makes it.
        let start = |pings: std::ops::Range<usize>, beams: usize| {
            let mut input = EngineInput::new(self.lever_arm_m);
            input.reserve(pings.len(), beams);
            PreparedSink {
                input,
                side: Vec::with_capacity(beams),
                measured: &self.measured,
                base,
                next_ping: pings.start,
            }
        };
        self.residual_blocks(base, Regressors::Raw(&signatures), detrend_cfg, frame, interior, &start, &|s| {
            finish(PreparedLine { input: s.input, diagnosis_side: s.side, ping_rate_hz: self.ping_rate_hz })
        })
    }
}

/// A block of pings' beams as the engines take them ([`LineGeometry::prepared_blocks`]).
struct PreparedSink<'g> {
    input: EngineInput,
    side: Vec<f64>,
    measured: &'g [RollPitch],
    base: &'g [[f64; BASIS]],
    /// The geometry's index of the ping being filled.
    next_ping: usize,
}

impl ResidualSink for PreparedSink<'_> {
    #[inline]
    fn beam(&mut self, _j: usize, eps0: f64, u: &[f64; BASIS], regressors: &[f64], side: f64) {
        self.input.push_beam(BeamValues { eps0, u: *u, g_pitch: regressors[0], g_roll: regressors[1] });
        self.side.push(side);
    }

    fn end_ping(&mut self) {
        self.input.end_ping(self.measured[self.next_ping], self.base[self.next_ping]);
        self.next_ping += 1;
    }

    /// g_p and g_r.
    fn centred_regressors(&self) -> usize {
        2
    }
}

/// Takes off each of the first `centred` of a ping's regressors (`values`, `regressors` a
/// beam, beam after beam) its mean over the ping's beams. A signature centred so is fitted
/// within each ping, as with an intercept per ping (Frisch–Waugh–Lovell): what all of a ping's
/// beams share (heave, the terrain the ship passes over, the lever arms' induced heave) has no
/// part in its slope, where the signature's own mean over the ping (a rolled swath reaches
/// further on one side) gave it one. The α-only estimate centres g_p and g_r; the joint model
/// α's alone (joint/line.rs).
pub fn centre_on_ping(values: &mut [f64], regressors: usize, centred: usize) {
    if regressors == 0 || values.is_empty() {
        return;
    }
    let beams = values.len() / regressors;
    for k in 0..centred {
        let mean = mean_or_zero((0..beams).map(|b| values[b * regressors + k]));
        for b in 0..beams {
            values[b * regressors + k] -= mean;
        }
    }
}

/// The mean of `values`, summed in their order (0 for none): one sum for the centring of
/// either path and the profile's shift, so that the two paths make the same bits.
pub fn mean_or_zero(values: impl Iterator<Item = f64>) -> f64 {
    let (mut sum, mut n) = (0.0, 0usize);
    for v in values {
        sum += v;
        n += 1;
    }
    if n > 0 {
        sum / n as f64
    } else {
        0.0
    }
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

/// Where [`LineGeometry::residual_blocks`] hands each beam with a trend, in ping order.
pub trait ResidualSink: Send {
    /// Beam `j` of the line: its residual ε0 under the base, basis values u and detrended
    /// regressors, and its diagnosis side (+1 / −1 mid-outer starboard / port, else 0).
    fn beam(&mut self, j: usize, eps0: f64, u: &[f64; BASIS], regressors: &[f64], side: f64);
    /// The end of a ping (one call for every ping of the block, with beams or not).
    fn end_ping(&mut self);
    /// How many of the regressors, the first ones, are centred on each ping
    /// ([`centre_on_ping`]).
    fn centred_regressors(&self) -> usize;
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
