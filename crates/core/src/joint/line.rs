//! One line prepared for the joint fit: its beams detrended under a base parameter set and
//! reduced, as the detrending makes them, to per-ping joint moments (fit.rs), and the sums of
//! any candidate from those moments.

use super::fit::{JointMoments, JointSums, GG, REGRESSORS};
use crate::detrend::DetrendConfig;
use crate::engine::BASIS;
use crate::estimate::coherence::{self, CoherenceSums};
use crate::estimate::{Detrending, Georeferenced, LineGeometry, Regressors, ResidualSink, SwathFrame};
use crate::mounting::{AttitudeSeries, Delayed, Params};
use rayon::prelude::*;

/// Candidates of the refinement grid whose sums one pass over a line's moments makes, one a
/// vector lane (the nine α of a latency and roll scale fit in one pass).
pub const GRID_LANES: usize = 9;

/// One line prepared for the joint fit under a base parameter set.
#[derive(Debug, Clone)]
pub struct JointLine {
    pub name: String,
    pub series: AttitudeSeries,
    pub base_params: Params,
    pub base: Vec<[f64; BASIS]>,
    pub moments: Vec<JointMoments>,
    pub ping_rate_hz: f64,
}

/// The signatures centred on each ping (estimate/residuals.rs, `centre_on_ping`): α's, the
/// first, as the α-only estimate's is. The roll scale's and the latency's are odd across the
/// swath too, but a rolled swath reaches further on one side, so their mean over a ping is
/// about r·sin r, a part of them the lever arms' induced heave shares: centred, they lose it,
/// and with it the fit held the signatures' trend from its first base no longer gave what
/// detrending them again gives (the roll scale 0.18σ off on the default line, against 0.02σ).
/// The lever arms' three (induced heave over each beam's vertical, nearly the same across a
/// ping) are never centred.
const CENTRED_SIGNATURES: usize = 1;

/// The six raw signature regressors of every beam (measured attitude, level-frame θ).
fn signatures(geom: &LineGeometry, series: &AttitudeSeries, geo: &Georeferenced) -> Vec<Vec<f64>> {
    let n = geo.depth.len();
    let rate = series.roll_rate();
    // Beam-major in blocks of pings, one block a task, then split into the six series.
    let blocks = geom.ping_blocks();
    let pieces: Vec<Vec<[f64; REGRESSORS]>> = blocks
        .par_iter()
        .map(|pings| {
            let b0 = geom.ping_offsets[pings.start];
            let mut out = vec![[0.0; REGRESSORS]; geom.ping_offsets[pings.end] - b0];
            for p in pings.clone() {
                let (sr, cr) = series.roll[p].sin_cos();
                let (sp, cp) = series.pitch[p].sin_cos();
                for j in geom.beam_range(p) {
                    if !geom.valid[j] {
                        continue;
                    }
                    let (t, z) = (geo.tan_theta(j), geo.vertical[j]);
                    out[j - b0] = [t * sp, t * sr, t * rate[p], sp / z, -sr * cp / z, (1.0 - cr * cp) / z];
                }
            }
            out
        })
        .collect();
    (0..REGRESSORS)
        .into_par_iter()
        .map(|k| {
            let mut g = Vec::with_capacity(n);
            for piece in &pieces {
                g.extend(piece.iter().map(|v| v[k]));
            }
            g
        })
        .collect()
}

impl JointLine {
    pub fn prepare(geom: &LineGeometry, base_params: &Params, detrend_cfg: &DetrendConfig) -> JointLine {
        Self::prepare_with(geom, base_params, detrend_cfg, None)
    }

    /// [`Self::prepare`] that also keeps the six signatures as this pass detrended them, per
    /// beam (NaN where a beam has no trend): what [`Self::prepare_with`] takes under the next
    /// bases instead of detrending them again. The same pass, not a second one before it.
    pub fn prepare_holding(
        geom: &LineGeometry,
        base_params: &Params,
        detrend_cfg: &DetrendConfig,
    ) -> (JointLine, Vec<Vec<f64>>) {
        let start = |pings: std::ops::Range<usize>, beams: usize| HoldingSink {
            moments: MomentsSink::new(pings.len()),
            first_beam: geom.ping_offsets[pings.start],
            held: vec![[f64::NAN; REGRESSORS]; beams],
        };
        let (line, blocks) = Self::prepare_into(geom, base_params, detrend_cfg, None, &start, &|h: HoldingSink| {
            (h.moments.pings, h.held)
        });
        let n = geom.valid.len();
        let held = (0..REGRESSORS)
            .into_par_iter()
            .map(|k| {
                let mut g: Vec<f64> = blocks.iter().flat_map(|b| b.iter().map(|v| v[k])).collect();
                // A line without a swath frame: no block held a beam.
                g.resize(n, f64::NAN);
                g
            })
            .collect();
        (line, held)
    }

    fn series_of(geom: &LineGeometry) -> AttitudeSeries {
        let line = geom.line;
        AttitudeSeries {
            time_s: line.pings.time_s.clone(),
            roll: line.pings.roll.clone(),
            pitch: line.pings.pitch.clone(),
            lever_arm_m: geom.lever_arm_m,
        }
    }

    /// [`Self::prepare`], with the signatures detrended already where `signatures_detrended`
    /// holds them ([`Self::prepare_holding`]): only the depths are detrended under the base.
    pub fn prepare_with(
        geom: &LineGeometry,
        base_params: &Params,
        detrend_cfg: &DetrendConfig,
        signatures_detrended: Option<&[Vec<f64>]>,
    ) -> JointLine {
        // Each beam added to its ping's moments as the detrending makes it: no per-beam array.
        let start = |pings: std::ops::Range<usize>, _beams: usize| MomentsSink::new(pings.len());
        Self::prepare_into(geom, base_params, detrend_cfg, signatures_detrended, &start, &|m: MomentsSink| {
            (m.pings, ())
        })
        .0
    }

    /// The line detrended under `base_params` into per-ping moments through the sinks that
    /// `start` makes (one per block of pings), each block's `finish` giving its pings' moments
    /// and what else the sink kept.
    fn prepare_into<S: ResidualSink, X: Send>(
        geom: &LineGeometry,
        base_params: &Params,
        detrend_cfg: &DetrendConfig,
        signatures_detrended: Option<&[Vec<f64>]>,
        start: &(dyn Fn(std::ops::Range<usize>, usize) -> S + Sync),
        finish: &(dyn Fn(S) -> (Vec<JointMoments>, X) + Sync),
    ) -> (JointLine, Vec<X>) {
        let line = geom.line;
        let series = Self::series_of(geom);
        let base = series.coefficients(base_params);
        let frame = SwathFrame::from_extents(&geom.extents(), detrend_cfg.min_coverage);
        let interior = 0..line.ping_count();
        let signatures = |geo: &Georeferenced| signatures(geom, &series, geo);
        let regressors = match signatures_detrended {
            Some(d) => Regressors::Detrended(d),
            None => Regressors::Raw(&signatures),
        };
        let blocks = geom.residual_blocks(&base, regressors, detrend_cfg, frame.as_ref(), interior, start, finish);
        // Every ping of the line, in order (a line without a swath frame: every one empty).
        let (moments, kept): (Vec<Vec<JointMoments>>, Vec<X>) = blocks.into_iter().unzip();
        let moments: Vec<JointMoments> = moments.into_iter().flatten().collect();
        debug_assert_eq!(moments.len(), line.ping_count());
        let joint = JointLine {
            name: line.name.clone(),
            series,
            base_params: *base_params,
            base,
            moments,
            ping_rate_hz: geom.ping_rate_hz,
        };
        (joint, kept)
    }

    /// Sums under `params` per block of `block_pings` pings.
    pub fn block_sums(&self, params: &Params, block_pings: usize) -> Vec<JointSums> {
        self.block_sums_delayed(&self.series.delayed(params.latency_s), params, block_pings)
    }

    /// [`Self::block_sums`] with the attitude read late already (`delayed`, at `params`'s latency).
    pub fn block_sums_delayed(&self, delayed: &Delayed, params: &Params, block_pings: usize) -> Vec<JointSums> {
        let coefs = self.series.coefficients_delayed(delayed, params);
        let block_pings = block_pings.max(1);
        self.moments
            .chunks(block_pings)
            .enumerate()
            .map(|(b, ms)| {
                let mut s = JointSums::default();
                for (i, m) in ms.iter().enumerate() {
                    let p = b * block_pings + i;
                    let d: [f64; BASIS] = std::array::from_fn(|k| coefs[p][k] - self.base[p][k]);
                    s += m.sums(&d);
                }
                s
            })
            .collect()
    }

    /// [`Self::sums`] of each of `params` (one latency and roll scale, any α and lever arm)
    /// with the attitude read late and scaled already (`scaled`, [`Delayed::scaled`]): one
    /// pass over the pings, each ping's moments read once for all of them, no trigonometry
    /// (the refinement grid's α of each latency and scale).
    pub fn sums_scaled(&self, scaled: &[[f64; 4]], params: &[Params]) -> Vec<JointSums> {
        let mut out = Vec::with_capacity(params.len());
        for chunk in params.chunks(GRID_LANES) {
            out.extend_from_slice(&self.sums_scaled_lanes(scaled, chunk)[..chunk.len()]);
        }
        // What no candidate changes, summed once.
        let fixed = self.moments.iter().fold(JointSums::default(), |mut s, m| {
            s.n += m.n;
            (0..REGRESSORS).for_each(|k| s.g[k] += m.g[k]);
            (0..GG).for_each(|k| s.gg[k] += m.gg[k]);
            s
        });
        for s in &mut out {
            s.n = fixed.n;
            s.g = fixed.g;
            s.gg = fixed.gg;
        }
        out
    }

    /// [`Self::sums_scaled`] of up to [`GRID_LANES`] candidates, one a lane (the arithmetic
    /// of a ping runs across the lanes, in vectors; lanes past `params` repeat its last).
    fn sums_scaled_lanes(&self, scaled: &[[f64; 4]], params: &[Params]) -> [JointSums; GRID_LANES] {
        const L: usize = GRID_LANES;
        let at = |c: usize| &params[c.min(params.len() - 1)];
        let lever: [[f64; 3]; L] = std::array::from_fn(|c| self.series.lever_arm(at(c)));
        let sin_cos: [(f64, f64); L] = std::array::from_fn(|c| at(c).alpha_deg.to_radians().sin_cos());
        let (mut e, mut ee, mut eg) = ([0.0; L], [0.0; L], [[0.0; L]; REGRESSORS]);
        for ((m, sc), base) in self.moments.iter().zip(scaled).zip(&self.base) {
            // d[k][c]: the candidate's coefficient difference k in lane c.
            let mut d = [[0.0; L]; BASIS];
            for c in 0..L {
                let coef = crate::geometry::candidate_coefficients(*sc, sin_cos[c].0, sin_cos[c].1, lever[c]);
                for k in 0..BASIS {
                    d[k][c] = coef[k] - base[k];
                }
            }
            let mut i = 0;
            for k in 0..BASIS {
                for c in 0..L {
                    e[c] += d[k][c] * m.u[k];
                    ee[c] += 2.0 * d[k][c] * m.e0u[k] + d[k][c] * d[k][c] * m.uu[i];
                }
                i += 1;
                for l in k + 1..BASIS {
                    for c in 0..L {
                        ee[c] += 2.0 * d[k][c] * d[l][c] * m.uu[i];
                    }
                    i += 1;
                }
                for (r, eg_r) in eg.iter_mut().enumerate() {
                    for c in 0..L {
                        eg_r[c] += d[k][c] * m.ug[k][r];
                    }
                }
            }
            for c in 0..L {
                e[c] += m.e0;
                ee[c] += m.e0e0;
            }
            for (r, eg_r) in eg.iter_mut().enumerate() {
                for c in 0..L {
                    eg_r[c] += m.e0g[r];
                }
            }
        }
        std::array::from_fn(|c| JointSums {
            e: e[c],
            ee: ee[c],
            eg: std::array::from_fn(|r| eg[r][c]),
            ..JointSums::default()
        })
    }

    pub fn sums(&self, params: &Params) -> JointSums {
        self.sums_delayed(&self.series.delayed(params.latency_s), params)
    }

    /// [`Self::sums`] with the attitude read late already (`delayed`, at `params`'s latency).
    pub fn sums_delayed(&self, delayed: &Delayed, params: &Params) -> JointSums {
        self.block_sums_delayed(delayed, params, usize::MAX).pop().unwrap_or_default()
    }

    pub fn beams_used(&self) -> usize {
        self.moments.iter().map(|m| m.n as usize).sum()
    }

    /// Per ping, the mean base residual of the mid-outer beams, starboard minus port.
    pub fn side_series(&self) -> Vec<f64> {
        self.moments.iter().map(|m| if m.side_n > 0.0 { m.side_e0 / m.side_n } else { 0.0 }).collect()
    }

    /// The same under `params` (ε = ε0 + d·u), 0 for a ping without mid-outer beams.
    pub fn side_series_at(&self, params: &Params) -> Vec<f64> {
        let coefs = self.series.coefficients_delayed(&self.series.delayed(params.latency_s), params);
        self.moments
            .iter()
            .enumerate()
            .map(|(p, m)| {
                if m.side_n == 0.0 {
                    return 0.0;
                }
                let d: f64 = (0..BASIS).map(|k| (coefs[p][k] - self.base[p][k]) * m.side_u[k]).sum();
                (m.side_e0 + d) / m.side_n
            })
            .collect()
    }

    /// [`CoherenceSums`] of the three odd signatures (α: sin p′, s: sin r′, τ: ṙ′) under
    /// `params`: what a coincidence of terrain and motion does to their slopes.
    pub fn coherence(&self, params: &Params, detrending: &Detrending) -> [CoherenceSums; 3] {
        let block_pings = detrending.block_pings(self.ping_rate_hz, self.moments.len());
        let each = coherence::odd_signatures(
            &self.side_series_at(params),
            &self.series.roll,
            &self.series.pitch,
            self.ping_rate_hz,
            detrending.trend_max_hz,
            block_pings,
        );
        [each[0], each[1], each[2]]
    }
}

/// The joint moments of a block of pings, made beam by beam ([`ResidualSink`]).
struct MomentsSink {
    pings: Vec<JointMoments>,
    current: JointMoments,
}

impl MomentsSink {
    /// A sink for a block of `pings` pings.
    fn new(pings: usize) -> MomentsSink {
        MomentsSink { pings: Vec::with_capacity(pings), current: JointMoments::default() }
    }
}

impl ResidualSink for MomentsSink {
    #[inline]
    fn beam(&mut self, _j: usize, eps0: f64, u: &[f64; BASIS], regressors: &[f64], side: f64) {
        let g: [f64; REGRESSORS] = std::array::from_fn(|k| regressors[k]);
        self.current.add_beam(eps0, u, &g, side);
    }

    fn end_ping(&mut self) {
        self.pings.push(std::mem::take(&mut self.current));
    }

    fn centred_regressors(&self) -> usize {
        CENTRED_SIGNATURES
    }
}

/// [`MomentsSink`] that also keeps each beam's detrended signatures, for
/// [`JointLine::prepare_holding`].
struct HoldingSink {
    moments: MomentsSink,
    /// The line's index of the block's first beam.
    first_beam: usize,
    held: Vec<[f64; REGRESSORS]>,
}

impl ResidualSink for HoldingSink {
    #[inline]
    fn beam(&mut self, j: usize, eps0: f64, u: &[f64; BASIS], regressors: &[f64], side: f64) {
        self.moments.beam(j, eps0, u, regressors, side);
        self.held[j - self.first_beam] = std::array::from_fn(|k| regressors[k]);
    }

    fn end_ping(&mut self) {
        self.moments.end_ping();
    }

    fn centred_regressors(&self) -> usize {
        CENTRED_SIGNATURES
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimate::Detrending;

    /// The refinement grid's sums (each latency and scale's attitude scaled once, each
    /// ping's moments read once for all α) are the sums of each candidate on its own.
    #[test]
    fn scaled_sums_of_several_candidates_are_each_ones_sums() {
        let cfg = crate::sim::SimConfig { pings: 200, beams: 40, alpha_deg: 1.0, ..Default::default() };
        let line = crate::sim::simulate(&cfg).recorded;
        let ecfg = crate::estimate::EstimateConfig::default();
        let geom = LineGeometry::new(&line, ecfg.lever_arm_m).unwrap();
        let d = Detrending::choose(std::slice::from_ref(&geom), &ecfg);
        let prepared = JointLine::prepare(&geom, &Params::default(), &d.config);
        assert!(prepared.beams_used() > 1000);
        let at =
            |alpha_deg: f64| Params { alpha_deg, roll_scale: 0.01, latency_s: 0.03, lever_delta_m: [0.1, -0.2, 0.3] };
        let params: Vec<Params> = [-0.5, 0.7, 1.3].into_iter().map(at).collect();
        let scaled = prepared.series.delayed(0.03).scaled(0.01);
        for (p, got) in params.iter().zip(prepared.sums_scaled(&scaled, &params)) {
            let want = prepared.sums(p);
            let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * b.abs().max(1e-9);
            assert_eq!(got.n, want.n);
            assert!(close(got.e, want.e) && close(got.ee, want.ee), "α {}: {got:?} against {want:?}", p.alpha_deg);
            assert!((0..REGRESSORS).all(|k| close(got.eg[k], want.eg[k]) && close(got.g[k], want.g[k])));
            assert!((0..GG).all(|k| close(got.gg[k], want.gg[k])));
        }
    }
}
