//! The factorised engine's pass over a window of a line, in three sweeps and without a
//! single per-beam array: what [`LineGeometry::prepared_blocks`] followed by
//! [`ping_moments`](crate::engine::moments::ping_moments) gives, bit for bit (the same
//! operations in the same order), at a fraction of the memory traffic.
//!
//! 1. Per ping: re-georeference its beams under the base, resample depth, g_p and g_r onto
//!    the line's grid (detrend.rs).
//! 2. Per group of columns: bridge the gaps and take the wavelet approximation of each
//!    series along track (eq. 11–12), into a column-major trend.
//! 3. Per ping of the interior: re-georeference its beams again, look their trend up, and
//!    add their residual, basis values and regressors to the ping's moments.
//!
//! A beam is re-georeferenced twice rather than kept: its five multiplications cost less
//! than writing and reading back the twenty values the per-beam path stores for it. The
//! two grids are kept in a [`Workspace`] from one window to the next, so a pass over a line
//! maps no fresh memory after its first window.

use super::residuals::mean_or_zero;
use super::{beam_terms, diagnosis_side, footprint, georeference_beam, LineGeometry, SideMoments, SwathFrame, Vectors};
use crate::detrend::{resample_ping, DetrendConfig};
use crate::engine::moments::PingMoments;
use crate::engine::{BeamGroup, RegressorSums, BASIS, LANES as GROUP_LANES};
use crate::wavelet;
use rayon::prelude::*;
use std::ops::Range;

/// The series resampled and detrended: depth, g_p = tanθ·sin p′, g_r = tanθ·sin r′.
const SERIES: usize = 3;

/// Columns per task of the along-track transforms.
const COLUMN_GROUP: usize = 8;

/// Series transformed together along the track, as the lanes of one sample (not the
/// engines' beams per group, `engine::LANES`).
const SERIES_LANES: usize = 4;

// Pings per task of the resampling and of the moments: the line's parallel blocks.
use super::line_geometry::{blocks_of, BLOCK_PINGS};

/// One ping's beams in the moments step: their re-georeferenced positions, one array per
/// quantity, and the beams that have a trend. Which beams those are is decided one beam at a
/// time (the trend's lookups); the arithmetic before and after runs over whole arrays, in
/// vectors.
#[derive(Default)]
struct PingColumns {
    vertical: Vec<f64>,
    depth: Vec<f64>,
    across: Vec<f64>,
    used: Vec<UsedBeam>,
    /// The along-track profile at each used beam's footprint (footprint.rs).
    profile: Vec<f64>,
    groups: Vec<BeamGroup>,
}

/// A beam that has a trend: its vector, position, and the trend of depth, g_p and g_r there
/// with the depth trend's across-track slope.
#[derive(Clone, Copy)]
struct UsedBeam {
    v: [f64; 3],
    depth_m: f64,
    across_m: f64,
    vertical_m: f64,
    trend: [f64; SERIES],
    slope: f64,
}

impl PingColumns {
    /// Every beam of a ping under coefficients `c` (beams not used come out NaN).
    fn georeference(&mut self, c: &[f64; BASIS], vectors: Vectors, heave_m: f64) {
        let n = vectors.len();
        for a in [&mut self.vertical, &mut self.depth, &mut self.across] {
            a.clear();
            a.resize(n, 0.0);
        }
        let out = self.vertical.iter_mut().zip(self.depth.iter_mut()).zip(self.across.iter_mut());
        for (j, ((z, d), y)) in out.enumerate() {
            let b = georeference_beam(c, vectors.at(j), heave_m);
            (*z, *d, *y) = (b.vertical_m, b.depth_m, b.across_m);
        }
    }

    /// g_p and g_r of the used beams centred on the ping ([`centre_on_ping`](super::residuals::centre_on_ping): the same sums
    /// in the same order).
    fn centre_regressors(&mut self) {
        let n = self.used.len();
        let lane = |b: usize| (b / GROUP_LANES, b % GROUP_LANES);
        let groups = &self.groups;
        let mp = mean_or_zero((0..n).map(|b| groups[lane(b).0].g_pitch[lane(b).1]));
        let mr = mean_or_zero((0..n).map(|b| groups[lane(b).0].g_roll[lane(b).1]));
        for b in 0..n {
            let (g, l) = lane(b);
            self.groups[g].g_pitch[l] -= mp;
            self.groups[g].g_roll[l] -= mr;
        }
    }

    /// The used beams' values in groups of [`GROUP_LANES`] (the grouping of
    /// `EngineInput::push_beam`: in order, the last group padded with zeros), from the sines
    /// of the ping's measured roll and pitch.
    fn group(&mut self, sin_rp: (f64, f64)) {
        self.groups.clear();
        self.groups.resize(self.used.len().div_ceil(GROUP_LANES), BeamGroup::default());
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has the features the function was compiled for.
            return unsafe { group_avx2(&self.used, &mut self.groups, sin_rp) };
        }
        group_beams(&self.used, &mut self.groups, sin_rp);
    }
}

/// [`group_beams`] in 4-wide vectors (no fused multiply-adds: the same bits).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn group_avx2(used: &[UsedBeam], groups: &mut [BeamGroup], sin_rp: (f64, f64)) {
    group_beams(used, groups, sin_rp)
}

/// Each used beam's residual, basis values and detrended regressors into its group's lane.
#[inline(always)]
fn group_beams(used: &[UsedBeam], groups: &mut [BeamGroup], (sr, sp): (f64, f64)) {
    for (g, beams) in groups.iter_mut().zip(used.chunks(GROUP_LANES)) {
        for (l, b) in beams.iter().enumerate() {
            let (eps0, u) = beam_terms(b.v, b.depth_m, b.trend[0], b.slope);
            let tan = b.across_m / b.vertical_m;
            g.eps0[l] = eps0;
            for k in 0..BASIS {
                g.u[k][l] = u[k];
            }
            g.g_pitch[l] = tan * sp - b.trend[1];
            g.g_roll[l] = tan * sr - b.trend[2];
        }
    }
}

/// The grids of a window, kept for the next.
#[derive(Default)]
pub struct Workspace {
    /// Resampled series, each column's three one after the other along track:
    /// `grid[(column * SERIES + series) * pings + ping]`, `column` counted from the first
    /// usable one. The resampling writes it a block of pings per task; the transforms then
    /// bridge and read each series in place.
    grid: Vec<f64>,
    /// Their trends, `trend[column * pings + ping]` (NaN in columns not used).
    trend: Vec<[f64; SERIES]>,
}

/// What the interior of a window gives, per ping.
#[derive(Debug, Default, Clone, PartialEq)]
pub struct WindowMoments {
    pub moments: Vec<PingMoments>,
    pub regressors: Vec<RegressorSums>,
    pub side: Vec<SideMoments>,
}

impl WindowMoments {
    /// Zero sums for `pings` pings.
    pub fn zeroed(pings: usize) -> WindowMoments {
        WindowMoments {
            moments: vec![PingMoments::default(); pings],
            regressors: vec![RegressorSums::default(); pings],
            side: vec![SideMoments::default(); pings],
        }
    }

    /// All of it, to be written.
    pub fn slices(&mut self) -> PingSumsMut<'_> {
        PingSumsMut { moments: &mut self.moments, regressors: &mut self.regressors, side: &mut self.side }
    }
}

/// Per-ping sums to be written, one entry per ping of a run of pings.
pub struct PingSumsMut<'a> {
    pub moments: &'a mut [PingMoments],
    pub regressors: &'a mut [RegressorSums],
    pub side: &'a mut [SideMoments],
}

impl PingSumsMut<'_> {
    /// Entries `r` of each.
    pub fn range(&mut self, r: Range<usize>) -> PingSumsMut<'_> {
        PingSumsMut {
            moments: &mut self.moments[r.clone()],
            regressors: &mut self.regressors[r.clone()],
            side: &mut self.side[r],
        }
    }
}

/// The columns from the first usable one to the last (empty where none is).
fn usable_span(usable: &[bool]) -> Range<usize> {
    match (usable.iter().position(|&u| u), usable.iter().rposition(|&u| u)) {
        (Some(a), Some(b)) => a..b + 1,
        _ => 0..0,
    }
}

/// `v` holding exactly `n` entries, its old ones kept (every one is written before it is read).
fn resize<T: Copy>(v: &mut Vec<T>, n: usize, fill: T) {
    if v.len() < n {
        v.resize(n, fill);
    } else {
        v.truncate(n);
    }
}

/// The grid as the resampling's tasks write it, each the entries of its own pings.
#[derive(Clone, Copy)]
struct GridWriter {
    grid: *mut f64,
    pings: usize,
}

// SAFETY: the tasks that share it write disjoint entries (those of their own pings).
unsafe impl Send for GridWriter {}
unsafe impl Sync for GridWriter {}

impl GridWriter {
    /// Writes series `values` of `column` at `ping`.
    ///
    /// # Safety
    /// `column` and `ping` are within the grid's, and no other task writes this ping.
    #[inline]
    unsafe fn put(self, column: usize, ping: usize, values: [f64; SERIES]) {
        for (s, v) in values.into_iter().enumerate() {
            // SAFETY: within the grid, as the caller promises.
            unsafe { *self.grid.add((column * SERIES + s) * self.pings + ping) = v };
        }
    }
}

impl LineGeometry<'_> {
    /// The moments of pings `interior` under base coefficients `base` (one per ping of the
    /// geometry), detrended over every ping of the geometry in `frame`, written into `out`,
    /// one entry per ping of `interior`: a pass over a line writes every window into its
    /// per-ping arrays, which it keeps from one pass to the next (no fresh pages, no copies).
    pub fn window_moments_into(
        &self,
        base: &[[f64; BASIS]],
        cfg: &DetrendConfig,
        frame: Option<&SwathFrame>,
        interior: Range<usize>,
        ws: &mut Workspace,
        out: PingSumsMut,
    ) {
        assert_eq!(out.moments.len(), interior.len(), "one entry per ping of the interior");
        assert!(out.regressors.len() == out.moments.len() && out.side.len() == out.moments.len());
        let Some(frame) = frame.filter(|_| self.ping_count() > 0) else {
            out.moments.fill(PingMoments::default());
            out.regressors.fill(RegressorSums::default());
            out.side.fill(SideMoments::default());
            return;
        };
        let pings = self.ping_count();
        let grid = frame.columns.grid;
        let usable: Vec<bool> = frame.columns.usable.iter().map(|&u| u && pings > 0).collect();
        // The grids hold the run of columns from the first usable one to the last: a line
        // whose swath widens in deep water spans many more columns than most of its pings
        // reach (big.gsf: 16 usable of 126), and no other column is written or read.
        let span = usable_span(&usable);
        let columns = span.len();
        resize(&mut ws.grid, pings * columns * SERIES, f64::NAN);
        resize(&mut ws.trend, pings * columns, [f64::NAN; SERIES]);

        // 1. Resample.
        let rows = GridWriter { grid: ws.grid.as_mut_ptr(), pings };
        (0..pings.div_ceil(BLOCK_PINGS)).into_par_iter().for_each_init(
            || (PingColumns::default(), Vec::new(), Vec::new()),
            |(cols, values, order), blk| {
                for p in blk * BLOCK_PINGS..((blk + 1) * BLOCK_PINGS).min(pings) {
                    // SAFETY (the writes below): k < columns, p < pings, and ping p is this
                    // task's alone.
                    let (sr, sp) = (self.measured[p].roll.sin(), self.measured[p].pitch.sin());
                    let beams = self.beam_range(p);
                    let valid = &self.valid[beams.clone()];
                    cols.georeference(&base[p], self.vectors().range(beams), self.heave_m(p));
                    // Depth, g_p and g_r of every beam (those of beams not used are not read).
                    values.clear();
                    let level = cols.depth.iter().zip(&cols.across).zip(&cols.vertical);
                    values.extend(level.map(|((&depth, &across), &vertical)| {
                        let tan = across / vertical;
                        [depth, tan * sp, tan * sr]
                    }));
                    // The columns the ping reaches are a run (the grid ascends across track):
                    // the usable ones outside it are gaps, NaN. Unusable columns are never read.
                    let (mut first, mut end) = (span.end, 0);
                    resample_ping(&grid, &cols.across, valid, order, |k, a, b, w| {
                        if usable[k] {
                            let (va, vb) = (values[a], values[b]);
                            let v = std::array::from_fn(|s| va[s] * (1.0 - w) + vb[s] * w);
                            unsafe { rows.put(k - span.start, p, v) };
                            (first, end) = (first.min(k), k + 1);
                        }
                    });
                    for k in span.clone().filter(|&k| usable[k] && !(first..end).contains(&k)) {
                        unsafe { rows.put(k - span.start, p, [f64::NAN; SERIES]) };
                    }
                }
            },
        );

        // 2. Detrend along track, a group of columns at a time.
        let group_len = COLUMN_GROUP * SERIES * pings;
        let groups = ws.grid.par_chunks_mut(group_len).zip(ws.trend.par_chunks_mut(COLUMN_GROUP * pings));
        groups.enumerate().for_each_init(
            || (Vec::new(), Vec::<[f64; SERIES_LANES]>::new()),
            |(known, packed), (g, (series, out))| {
                let first = span.start + g * COLUMN_GROUP;
                let group = out.len() / pings;
                // Bridge every used series, then transform them SERIES_LANES at a time.
                let mut used: Vec<(usize, usize)> = Vec::with_capacity(group * SERIES);
                for c in 0..group {
                    if !usable[first + c] {
                        out[c * pings..(c + 1) * pings].fill([f64::NAN; SERIES]);
                        continue;
                    }
                    for s in 0..SERIES {
                        let x = &mut series[(c * SERIES + s) * pings..(c * SERIES + s + 1) * pings];
                        known.clear();
                        known.extend(x.iter().map(|v: &f64| v.is_finite()));
                        wavelet::bridge_gaps(x, known);
                        used.push((c, s));
                    }
                }
                let series = &*series;
                let of = |(c, s): (usize, usize)| &series[(c * SERIES + s) * pings..(c * SERIES + s + 1) * pings];
                let zeros = vec![0.0; pings];
                for lanes in used.chunks(SERIES_LANES) {
                    let x: [&[f64]; SERIES_LANES] =
                        std::array::from_fn(|l| lanes.get(l).map_or(&zeros[..], |&cs| of(cs)));
                    packed.clear();
                    packed.extend((0..pings).map(|p| std::array::from_fn(|l| x[l][p])));
                    let approx = wavelet::approximation_of(packed, cfg.wavelet, cfg.level);
                    for (l, &(c, s)) in lanes.iter().enumerate() {
                        for (t, a) in out[c * pings..(c + 1) * pings].iter_mut().zip(&approx) {
                            t[s] = a[l];
                        }
                    }
                }
            },
        );

        // 3. Moments.
        let trend = &ws.trend;
        let span_start = span.start;
        let track = self.track.as_ref().filter(|_| cfg.footprint);
        // The trend at beam j of ping p (re-georeferenced in `cols`) where it lands
        // (footprint.rs): its columns' bracket, the trend there, and where along the track the
        // footprint lies, in pings from its own.
        let at_beam = |p: usize, j: usize, cols: &PingColumns, vectors: &Vectors| {
            let (k, t) = grid.bracket(cols.across[j], &usable)?;
            // Both columns usable, so both within the span.
            let at_column = (k - span_start) * pings + p;
            let (lo, hi) = (trend[at_column][0], trend[at_column + pings][0]);
            let t0 = lo + t * (hi - lo);
            if !(t0 > 0.0) {
                return None;
            }
            let (Some(track), Some((a, b))) = (track, footprint::neighbours(p, pings)) else {
                return Some((k, t, t0, None));
            };
            let depth_at = |q: usize| {
                let c = (k - span_start) * pings + q;
                let (lo, hi) = (trend[c][0], trend[c + pings][0]);
                lo + t * (hi - lo)
            };
            let along = footprint::along_m(&base[p], vectors.at(j));
            let along = track.along_track_m(p, along, cols.across[j]);
            let distance = (b - a) as f64 * track.spacing_m[p];
            let t0 = footprint::at_footprint(t0, depth_at(a), depth_at(b), distance, along);
            Some((k, t, t0, track.offset_pings(p, along)))
        };
        // The terrain along the track that the trend leaves (footprint.rs), from the residuals
        // of the pings around the interior, added in ping order.
        let profile = track.map(|_| {
            let feeders = footprint::profile_feeders(&interior, pings);
            let per_block: Vec<Vec<(usize, f64, bool, f64)>> = blocks_of(feeders)
                .into_par_iter()
                .map_init(PingColumns::default, |cols, block| {
                    let mut v = Vec::new();
                    for p in block {
                        let beams = self.beam_range(p);
                        let (vectors, valid) = (self.vectors().range(beams.clone()), &self.valid[beams]);
                        cols.georeference(&base[p], vectors, self.heave_m(p));
                        for j in (0..vectors.len()).filter(|&j| valid[j]) {
                            if let Some((_, _, t0, Some(a))) = at_beam(p, j, cols, &vectors) {
                                v.push((p, a, cols.across[j] > 0.0, cols.depth[j] - t0));
                            }
                        }
                    }
                    v
                })
                .collect();
            footprint::ProfileBuilder::of_beams(pings, per_block.into_iter().flatten())
        });
        let (tan_lo, tan_hi) = frame.mid_outer_tan();
        let chunks = out.moments.par_chunks_mut(BLOCK_PINGS).zip(out.regressors.par_chunks_mut(BLOCK_PINGS));
        chunks.zip(out.side.par_chunks_mut(BLOCK_PINGS)).enumerate().for_each_init(
            PingColumns::default,
            |cols, (blk, ((moments, regressors), side))| {
                let p0 = interior.start + blk * BLOCK_PINGS;
                for (i, p) in (p0..p0 + moments.len()).enumerate() {
                    let beams = self.beam_range(p);
                    let (vectors, valid) = (self.vectors().range(beams.clone()), &self.valid[beams]);
                    cols.georeference(&base[p], vectors, self.heave_m(p));
                    // The beams that have a trend, in order.
                    cols.used.clear();
                    cols.profile.clear();
                    for j in 0..vectors.len() {
                        if !valid[j] {
                            continue;
                        }
                        let Some((k, t, t0, offset)) = at_beam(p, j, cols, &vectors) else { continue };
                        cols.profile.push(match (&profile, offset) {
                            (Some(profile), Some(a)) => profile.at(p, a),
                            _ => 0.0,
                        });
                        let at_column = (k - span.start) * pings + p;
                        let (lo, hi) = (trend[at_column], trend[at_column + pings]);
                        let at = |s: usize| lo[s] + t * (hi[s] - lo[s]);
                        let slope = (hi[0] - lo[0]) / grid.spacing_m;
                        cols.used.push(UsedBeam {
                            v: vectors.at(j),
                            depth_m: cols.depth[j],
                            across_m: cols.across[j],
                            vertical_m: cols.vertical[j],
                            trend: [t0, at(1), at(2)],
                            slope,
                        });
                    }
                    // The profile's change across the ping's footprints (footprint.rs).
                    let shift = footprint::profile_shift(cols.profile.iter().copied());
                    for (used, at) in cols.used.iter_mut().zip(&cols.profile) {
                        used.trend[0] += at - shift;
                    }
                    let sin_rp = (self.measured[p].roll.sin(), self.measured[p].pitch.sin());
                    cols.group(sin_rp);
                    cols.centre_regressors();
                    let (mut r, mut s) = (RegressorSums::default(), SideMoments::default());
                    for (b, used) in cols.used.iter().enumerate() {
                        let g = &cols.groups[b / GROUP_LANES];
                        let l = b % GROUP_LANES;
                        let (eps0, u) = (g.eps0[l], std::array::from_fn(|k| g.u[k][l]));
                        r.n += 1.0;
                        r.add_regressors(g.g_pitch[l], g.g_roll[l]);
                        let side = diagnosis_side(used.across_m, used.across_m / used.vertical_m, tan_lo, tan_hi);
                        if side != 0.0 {
                            s.add_beam(side, eps0, &u);
                        }
                    }
                    moments[i] = PingMoments::of_groups(&cols.groups);
                    regressors[i] = r;
                    side[i] = s;
                }
            },
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::moments::ping_moments;
    use crate::estimate::line_partial::side_moments;
    use crate::estimate::{EstimateConfig, PreparedLine};
    use crate::sim::{simulate, SimConfig, Terrain};
    use crate::wavelet::Wavelet;

    /// What the per-beam path gives for the same window: its prepared beams' moments.
    fn per_beam(
        g: &LineGeometry,
        base: &[[f64; BASIS]],
        cfg: &DetrendConfig,
        frame: &SwathFrame,
        interior: Range<usize>,
    ) -> WindowMoments {
        let blocks = g.prepared_blocks(base, cfg, Some(frame), interior, &|p: PreparedLine| {
            (ping_moments(&p.input), crate::engine::regressor_sums(&p.input, 1), side_moments(&p))
        });
        let mut out = WindowMoments::default();
        for (m, r, s) in blocks {
            out.moments.extend(m);
            out.regressors.extend(r);
            out.side.extend(s);
        }
        out
    }

    /// Bit for bit the per-beam path's moments, over sand waves with flagged beams, a
    /// stretch of pings without their outer beams and one whose swath is three times as
    /// wide (so that the outer columns of the grid are not usable), with one workspace for
    /// windows of different sizes in turn.
    #[test]
    fn the_fused_pass_gives_the_per_beam_moments_bit_for_bit() {
        let mut line = simulate(&SimConfig {
            pings: 2400,
            beams: 41,
            alpha_deg: 1.3,
            terrain: Terrain::Sandwaves,
            seed: 9,
            ..Default::default()
        })
        .recorded;
        for p in 0..line.ping_count() {
            let r = line.beam_range(p);
            for (k, j) in r.clone().enumerate() {
                if ((900..1000).contains(&p) && k < 4) || (p * 41 + k) % 89 == 0 {
                    line.beams.valid[j] = false;
                }
                if (1500..1560).contains(&p) {
                    line.beams.across_m[j] *= 3.0;
                }
            }
        }
        let g = LineGeometry::new(&line, None).unwrap();
        let cfg = DetrendConfig {
            wavelet: Wavelet::Db4,
            level: 5,
            min_coverage: EstimateConfig::default().min_coverage,
            footprint: true,
        };
        let frame = SwathFrame::from_extents(&g.extents(), cfg.min_coverage).unwrap();
        let usable = &frame.columns.usable;
        assert!(!usable[0] && usable[usable.len() / 2] && !usable[usable.len() - 1]);
        let mut ws = Workspace::default();
        for (pings, interior) in [(0..2400, 0..2400), (700..1900, 200..1000), (100..600, 0..500)] {
            let w = g.window(pings.clone());
            let base = alpha_base(&w, 0.8f64.to_radians());
            let mut fused = WindowMoments::zeroed(interior.len());
            w.window_moments_into(&base, &cfg, Some(&frame), interior.clone(), &mut ws, fused.slices());
            let expected = per_beam(&w, &base, &cfg, &frame, interior.clone());
            assert_eq!(fused.moments.len(), interior.len());
            assert!(fused.regressors.iter().map(|r| r.n).sum::<f64>() > 10_000.0);
            assert_eq!(fused, expected, "window {pings:?}, interior {interior:?}");
        }
    }

    fn alpha_base(g: &LineGeometry, alpha: f64) -> Vec<[f64; BASIS]> {
        g.alpha_coefficients(alpha)
    }
}
