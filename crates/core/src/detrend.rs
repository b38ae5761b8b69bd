//! The trend surface (paper §2.1, done in space): each ping's profile is resampled onto fixed
//! across-track positions, and the series of each position along track is reduced to its
//! wavelet approximation at level n (eq. 11–12). Gaps (flagged beams, positions a ping's swath
//! does not reach) are bridged before the transform; positions that too few pings reach are
//! not used at all, and beams there are kept out of the statistics.
//!
//! Why not per beam number, as the paper does over a flat area: on a sloping seafloor a beam's
//! footprint moves across the slope as the ship rolls, so a beam's own series carries a
//! roll-driven terrain signal and α comes out wrong (DESIGN.md, "Estimating α").

use crate::wavelet::{self, Wavelet};
use rayon::prelude::*;

/// Fixed across-track positions y_k = y0 + k·spacing, k = 0..columns.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AcrossGrid {
    pub y0_m: f64,
    pub spacing_m: f64,
    pub columns: usize,
}

/// How far one ping's valid beams reach: the across-track span, how many there are, and the
/// largest level-frame beam angle (from the vertical).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PingExtent {
    pub lo_m: f64,
    pub hi_m: f64,
    pub beams: usize,
    /// NaN for a ping without valid beams.
    pub outer_theta_rad: f64,
}

impl PingExtent {
    /// The extent of one ping's beams (`vertical_m`: below the transducer, for the angle).
    pub fn of(across_m: &[f64], vertical_m: &[f64], valid: &[bool]) -> PingExtent {
        let mut e = PingExtent { lo_m: f64::INFINITY, hi_m: f64::NEG_INFINITY, beams: 0, outer_theta_rad: f64::NAN };
        let mut outer_tan = f64::NAN;
        for j in 0..across_m.len() {
            if valid[j] && across_m[j].is_finite() {
                e.lo_m = e.lo_m.min(across_m[j]);
                e.hi_m = e.hi_m.max(across_m[j]);
                e.beams += 1;
                let tan = (across_m[j] / vertical_m[j]).abs();
                if !(tan <= outer_tan) {
                    outer_tan = tan;
                }
            }
        }
        e.outer_theta_rad = outer_tan.atan();
        e
    }
}

impl AcrossGrid {
    /// A grid over the span of the pings' beams, with as many columns as the median ping has
    /// beams (so the grid is about as fine as the beams near nadir, finer than them outside).
    pub fn for_extents(extents: &[PingExtent]) -> Option<AcrossGrid> {
        let lo = extents.iter().map(|e| e.lo_m).fold(f64::INFINITY, f64::min);
        let hi = extents.iter().map(|e| e.hi_m).fold(f64::NEG_INFINITY, f64::max);
        if !(hi > lo) {
            return None;
        }
        let mut counts: Vec<usize> = extents.iter().map(|e| e.beams).collect();
        counts.sort_unstable();
        let median = counts[counts.len() / 2].max(2);
        let columns = median.clamp(8, 4096);
        let spacing_m = (hi - lo) / (columns - 1) as f64;
        Some(AcrossGrid { y0_m: lo, spacing_m, columns })
    }

    /// Position of column `k`, metres.
    #[inline]
    pub fn y_m(&self, k: usize) -> f64 {
        self.y0_m + k as f64 * self.spacing_m
    }

    /// The columns j, j + 1 that bracket `across_m` and the weight of j + 1; None outside
    /// the grid or where either column is not `usable`.
    #[inline]
    pub fn bracket(&self, across_m: f64, usable: &[bool]) -> Option<(usize, f64)> {
        let x = (across_m - self.y0_m) / self.spacing_m;
        if !(x >= 0.0) || x > (self.columns - 1) as f64 {
            return None;
        }
        // x ≥ 0: truncation is the floor (and no call to libm's).
        let j = (x as usize).min(self.columns.saturating_sub(2));
        if !usable[j] || !usable[j + 1] {
            return None;
        }
        Some((j, x - j as f64))
    }
}

/// What the detrending of a line fixes once from all its pings, so that the line can be
/// detrended window by window: the grid, and which of its columns enough pings reach.
#[derive(Debug, Clone, PartialEq)]
pub struct Columns {
    pub grid: AcrossGrid,
    /// Share of pings that reach each column.
    pub coverage: Vec<f64>,
    /// Whether each column is used (coverage at least `min_coverage`).
    pub usable: Vec<bool>,
}

impl Columns {
    /// The grid of [`AcrossGrid::for_extents`] and the coverage of its columns: a ping with at
    /// least two beams reaches the columns within its span. None where there is no span.
    pub fn from_extents(extents: &[PingExtent], min_coverage: f64) -> Option<Columns> {
        let grid = AcrossGrid::for_extents(extents)?;
        let mut reach = vec![0i64; grid.columns + 1];
        for e in extents.iter().filter(|e| e.beams >= 2) {
            // First and last columns with lo ≤ y ≤ hi, by the same comparisons as the resampling.
            let guess = ((e.lo_m - grid.y0_m) / grid.spacing_m).ceil().max(0.0) as usize;
            let mut first = guess.min(grid.columns);
            while first > 0 && grid.y_m(first - 1) >= e.lo_m {
                first -= 1;
            }
            while first < grid.columns && grid.y_m(first) < e.lo_m {
                first += 1;
            }
            let mut end = first;
            let guess = ((e.hi_m - grid.y0_m) / grid.spacing_m).floor().max(0.0) as usize + 1;
            end = end.max(guess.min(grid.columns));
            while end > first && grid.y_m(end - 1) > e.hi_m {
                end -= 1;
            }
            while end < grid.columns && grid.y_m(end) <= e.hi_m {
                end += 1;
            }
            if end > first {
                reach[first] += 1;
                reach[end] -= 1;
            }
        }
        let pings = extents.len().max(1) as f64;
        let mut run = 0i64;
        let coverage: Vec<f64> = (0..grid.columns)
            .map(|k| {
                run += reach[k];
                run as f64 / pings
            })
            .collect();
        let usable = coverage.iter().map(|&c| c >= min_coverage && !extents.is_empty()).collect();
        Some(Columns { grid, coverage, usable })
    }
}

/// Settings of the detrending.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DetrendConfig {
    pub wavelet: Wavelet,
    pub level: usize,
    /// Share of pings that must reach a position for it to be used.
    pub min_coverage: f64,
    /// Take each beam's trend at its footprint along the track (estimate/footprint.rs): only
    /// where the trend lies below the motion band, so that its along-track slope is terrain.
    pub footprint: bool,
}

/// A trend over (ping, across-track position).
#[derive(Debug, Clone)]
pub struct TrendSurface {
    pub grid: AcrossGrid,
    pub pings: usize,
    /// values[column * pings + ping]; NaN in unused columns.
    values: Vec<f64>,
    /// Whether each column is used.
    pub usable: Vec<bool>,
}

impl TrendSurface {
    /// The trend and its across-track slope at `across_m` in ping `ping`; None where the
    /// position is outside the usable columns.
    #[inline]
    pub fn at(&self, ping: usize, across_m: f64) -> Option<(f64, f64)> {
        let (j, t) = self.grid.bracket(across_m, &self.usable)?;
        let a = self.values[j * self.pings + ping];
        let b = self.values[(j + 1) * self.pings + ping];
        Some((a + t * (b - a), (b - a) / self.grid.spacing_m))
    }

    /// The series of one column (NaN where unused).
    pub fn column(&self, k: usize) -> &[f64] {
        &self.values[k * self.pings..(k + 1) * self.pings]
    }
}

/// The per-ping resampling of beam values onto the grid: for each ping and column, the
/// two bracketing beams and the interpolation weight; computed once per geometry and
/// applied to depths and to every regressor alike (the same linear filter for all).
#[derive(Debug, Clone)]
pub struct Resampler {
    pub grid: AcrossGrid,
    pub pings: usize,
    /// Blocks of consecutive pings: (first ping, pings, cells), cells per (column, ping of
    /// the block) `cells[column * pings + ping]`: (beam a, beam b, weight of b) or None for a
    /// gap. In blocks so that pings resample in parallel and a column still reads runs.
    blocks: Vec<CellBlock>,
}

/// A resampling cell: the two bracketing beams and the weight of the second.
type Cell = Option<(u32, u32, f64)>;

/// A block of pings' cells: (first ping, pings, cells by column then ping).
type CellBlock = (usize, usize, Vec<Cell>);

/// Pings per block of the resampling.
const RESAMPLE_BLOCK_PINGS: usize = 512;

impl Resampler {
    pub fn new(grid: AcrossGrid, ping_offsets: &[usize], across_m: &[f64], valid: &[bool]) -> Resampler {
        let pings = ping_offsets.len().saturating_sub(1);
        let blocks = (0..pings.div_ceil(RESAMPLE_BLOCK_PINGS))
            .into_par_iter()
            .map(|blk| {
                let p0 = blk * RESAMPLE_BLOCK_PINGS;
                let n = RESAMPLE_BLOCK_PINGS.min(pings - p0);
                let mut cells = vec![None; grid.columns * n];
                let mut order: Vec<usize> = Vec::new();
                for i in 0..n {
                    let r = ping_offsets[p0 + i]..ping_offsets[p0 + i + 1];
                    let first = r.start;
                    resample_ping(&grid, &across_m[r.clone()], &valid[r], &mut order, |k, a, b, w| {
                        cells[k * n + i] = Some(((first + a) as u32, (first + b) as u32, w));
                    });
                }
                (p0, n, cells)
            })
            .collect();
        Resampler { grid, pings, blocks }
    }

    /// The cell of column `k` in ping `p`.
    pub fn cell(&self, k: usize, p: usize) -> Option<(u32, u32, f64)> {
        let (p0, n, cells) = &self.blocks[p / RESAMPLE_BLOCK_PINGS];
        cells[k * n + (p - p0)]
    }

    /// The trend surface of per-beam `values` (bridged gaps, wavelet approximation per column)
    /// in the columns `usable` says.
    pub fn trend(&self, values: &[f64], cfg: &DetrendConfig, usable: &[bool]) -> TrendSurface {
        self.trends(&[values], cfg, usable).pop().expect("one trend")
    }

    /// [`trend`](Self::trend) of several per-beam arrays at once (one read of the cells).
    pub fn trends(&self, values: &[&[f64]], cfg: &DetrendConfig, usable: &[bool]) -> Vec<TrendSurface> {
        let pings = self.pings;
        let usable: Vec<bool> = usable.iter().map(|&u| u && pings > 0).collect();
        let columns: Vec<Vec<Vec<f64>>> = (0..self.grid.columns)
            .into_par_iter()
            .map(|k| {
                if !usable[k] {
                    return vec![vec![f64::NAN; pings]; values.len()];
                }
                let mut series: Vec<Vec<f64>> = vec![Vec::with_capacity(pings); values.len()];
                for (_, n, cells) in &self.blocks {
                    for c in &cells[k * n..(k + 1) * n] {
                        for (s, v) in series.iter_mut().zip(values) {
                            s.push(match c {
                                Some((a, b, w)) => v[*a as usize] * (1.0 - w) + v[*b as usize] * w,
                                None => f64::NAN,
                            });
                        }
                    }
                }
                series
                    .into_iter()
                    .map(|mut s| {
                        let known: Vec<bool> = s.iter().map(|v| v.is_finite()).collect();
                        wavelet::bridge_gaps(&mut s, &known);
                        wavelet::approximation(&s, cfg.wavelet, cfg.level)
                    })
                    .collect()
            })
            .collect();
        (0..values.len())
            .map(|i| {
                let mut flat = Vec::with_capacity(self.grid.columns * pings);
                for c in &columns {
                    flat.extend_from_slice(&c[i]);
                }
                TrendSurface { grid: self.grid, pings, values: flat, usable: usable.clone() }
            })
            .collect()
    }
}

/// The resampling of one ping's beams onto `grid`: for every column within the span of the
/// beams `i` with `valid[i]` and a finite `across_m[i]`, `cell(k, a, b, w)` with the two beams
/// that bracket column k in across-track order (ties by index) and the weight w of b.
/// `order` is scratch.
#[inline]
pub fn resample_ping(
    grid: &AcrossGrid,
    across_m: &[f64],
    valid: &[bool],
    order: &mut Vec<usize>,
    mut cell: impl FnMut(usize, usize, usize, f64),
) {
    order.clear();
    order.extend((0..across_m.len()).filter(|&j| valid[j] && across_m[j].is_finite()));
    order.sort_unstable_by(|&a, &b| across_m[a].total_cmp(&across_m[b]).then(a.cmp(&b)));
    if order.len() < 2 {
        return;
    }
    let (lo, hi) = (across_m[order[0]], across_m[order[order.len() - 1]]);
    let mut s = 0;
    for k in 0..grid.columns {
        let y = grid.y_m(k);
        if y < lo || y > hi {
            continue;
        }
        while s + 2 < order.len() && across_m[order[s + 1]] < y {
            s += 1;
        }
        let (a, b) = (order[s], order[s + 1]);
        let (ya, yb) = (across_m[a], across_m[b]);
        let w = if yb > ya { ((y - ya) / (yb - ya)).clamp(0.0, 1.0) } else { 0.5 };
        cell(k, a, b, w);
    }
}

/// The wavelet level of eq. 11–12: the smallest n with (f_s/2)/2ⁿ < f_a, f_a the lowest
/// attitude frequency; clamped to 1..=max level of a series of `pings` samples.
/// Returns (n, (f_s/2)/2ⁿ: the highest frequency the trend keeps).
pub fn wavelet_level(ping_rate_hz: f64, lowest_attitude_hz: f64, pings: usize, wavelet: Wavelet) -> (usize, f64) {
    let nyquist = ping_rate_hz / 2.0; // eq. 11
    let mut n = 1;
    while nyquist / 2f64.powi(n as i32) >= lowest_attitude_hz && n < 30 {
        n += 1;
    }
    let n = n.min(wavelet::max_level(pings, wavelet).max(1));
    (n, nyquist / 2f64.powi(n as i32))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn level_from_eq_11_12() {
        // 2 Hz pings (ω = 1 Hz), pitch down to 0.045 Hz: 1/2⁵ = 0.031 < 0.045 < 1/2⁴.
        assert_eq!(wavelet_level(2.0, 0.045, 2400, Wavelet::Db4).0, 5);
        // The level never exceeds what the series can hold.
        assert_eq!(wavelet_level(2.0, 0.001, 100, Wavelet::Db4).0, wavelet::max_level(100, Wavelet::Db4));
        assert_eq!(wavelet_level(0.17, 0.1, 50, Wavelet::Db4).0, 1);
    }

    /// Pings of 21 beams from −100 to 100 m across, shifted by `shift(p)`.
    fn geometry(pings: usize, shift: impl Fn(usize) -> f64) -> (Vec<usize>, Vec<f64>, Vec<bool>) {
        let offsets: Vec<usize> = (0..=pings).map(|p| p * 21).collect();
        let across: Vec<f64> = (0..pings).flat_map(|_| (0..21).map(move |b| -100.0 + 10.0 * b as f64)).collect();
        let across = across.iter().enumerate().map(|(j, y)| y + shift(j / 21)).collect();
        (offsets, across, vec![true; pings * 21])
    }

    /// The columns of pings at 50 m below the transducer, min coverage one half.
    fn columns(off: &[usize], across: &[f64], valid: &[bool]) -> Columns {
        let extents: Vec<PingExtent> = off
            .windows(2)
            .map(|w| PingExtent::of(&across[w[0]..w[1]], &vec![50.0; w[1] - w[0]], &valid[w[0]..w[1]]))
            .collect();
        Columns::from_extents(&extents, 0.5).unwrap()
    }

    /// The coverage of the extents is the share of pings whose resampling reaches a column.
    #[test]
    fn coverage_from_extents_is_the_resampling_reach() {
        let pings = 300;
        let (off, across, valid) = geometry(pings, |p| 13.0 * (p as f64 * 0.37).sin());
        let c = columns(&off, &across, &valid);
        let r = Resampler::new(c.grid, &off, &across, &valid);
        for k in 0..c.grid.columns {
            let reached = (0..pings).filter(|&p| r.cell(k, p).is_some()).count();
            assert_eq!(c.coverage[k], reached as f64 / pings as f64, "column {k}");
        }
        assert!(c.usable.iter().any(|u| !u) && c.usable.iter().any(|u| *u));
    }

    #[test]
    fn a_plane_is_its_own_trend_wherever_the_beams_fall() {
        let pings = 256;
        let (off, across, valid) = geometry(pings, |p| 8.0 * (p as f64 * 0.7).sin());
        let depth: Vec<f64> = across.iter().map(|y| 50.0 + 0.02 * y).collect();
        let c = columns(&off, &across, &valid);
        let r = Resampler::new(c.grid, &off, &across, &valid);
        let cfg = DetrendConfig { wavelet: Wavelet::Db4, level: 4, min_coverage: 0.5, footprint: true };
        let t = r.trend(&depth, &cfg, &c.usable);
        for p in [0, 17, 128, 255] {
            for j in off[p]..off[p + 1] {
                if let Some((v, s)) = t.at(p, across[j]) {
                    assert!((v - depth[j]).abs() < 1e-9, "ping {p}: {v} vs {}", depth[j]);
                    assert!((s - 0.02).abs() < 1e-9);
                }
            }
        }
        // The swath edge, which only some pings reach, is not used.
        assert!(t.at(0, -107.5).is_none());
        assert!(t.at(0, 0.0).is_some());
    }

    #[test]
    fn wave_period_signal_is_removed_and_slow_terrain_kept() {
        let pings = 2048;
        let (off, across, valid) = geometry(pings, |_| 0.0);
        // Terrain with a 400-ping period, error with a 40-ping period on the outer beams.
        let depth: Vec<f64> = across
            .iter()
            .enumerate()
            .map(|(j, y)| {
                let p = (j / 21) as f64;
                60.0 + 2.0 * (2.0 * std::f64::consts::PI * p / 400.0).sin()
                    + 0.01 * y * (2.0 * std::f64::consts::PI * p / 40.0).sin()
            })
            .collect();
        let c = columns(&off, &across, &valid);
        let r = Resampler::new(c.grid, &off, &across, &valid);
        let t = r.trend(
            &depth,
            &DetrendConfig { wavelet: Wavelet::Db4, level: 5, min_coverage: 0.5, footprint: true },
            &c.usable,
        );
        // At 100 m across the 40-ping error is 1 m and the terrain 2 m: the trend must follow
        // the terrain and drop the error (a trend that kept either would be ~1 m off).
        let mut worst = 0.0f64;
        for p in 200..1800 {
            let (v, _) = t.at(p, 100.0).unwrap();
            let terrain = 60.0 + 2.0 * (2.0 * std::f64::consts::PI * p as f64 / 400.0).sin();
            worst = worst.max((v - terrain).abs());
        }
        assert!(worst < 0.2, "trend is {worst} m from the terrain");
    }

    #[test]
    fn gaps_are_bridged_and_flagged_beams_ignored() {
        let pings = 128;
        let (off, across, mut valid) = geometry(pings, |_| 0.0);
        let mut depth: Vec<f64> = across.iter().map(|y| 40.0 + 0.01 * y).collect();
        for p in (0..pings).step_by(3) {
            valid[off[p] + 10] = false; // nadir beam flagged, with a wild depth
            depth[off[p] + 10] = 1e6;
        }
        let c = columns(&off, &across, &valid);
        let r = Resampler::new(c.grid, &off, &across, &valid);
        let t = r.trend(
            &depth,
            &DetrendConfig { wavelet: Wavelet::Db4, level: 3, min_coverage: 0.5, footprint: true },
            &c.usable,
        );
        let (v, _) = t.at(3, 0.0).unwrap();
        assert!((v - 40.0).abs() < 1e-9, "{v}");
    }
}
