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

impl AcrossGrid {
    /// A grid over the span of the beams, with as many columns as the median ping has beams
    /// (so the grid is about as fine as the beams near nadir, finer than them outside).
    pub fn for_pings(ping_offsets: &[usize], across_m: &[f64], valid: &[bool]) -> Option<AcrossGrid> {
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        let mut counts = Vec::new();
        for w in ping_offsets.windows(2) {
            let mut n = 0;
            for j in w[0]..w[1] {
                if valid[j] && across_m[j].is_finite() {
                    lo = lo.min(across_m[j]);
                    hi = hi.max(across_m[j]);
                    n += 1;
                }
            }
            counts.push(n);
        }
        if !(hi > lo) {
            return None;
        }
        counts.sort_unstable();
        let median = counts[counts.len() / 2].max(2);
        let columns = median.clamp(8, 4096);
        let spacing_m = (hi - lo) / (columns - 1) as f64;
        Some(AcrossGrid { y0_m: lo, spacing_m, columns })
    }
}

/// Settings of the detrending.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DetrendConfig {
    pub wavelet: Wavelet,
    pub level: usize,
    /// Share of pings that must reach a position for it to be used.
    pub min_coverage: f64,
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
        let g = &self.grid;
        let x = (across_m - g.y0_m) / g.spacing_m;
        if !(x >= 0.0) || x > (g.columns - 1) as f64 {
            return None;
        }
        let j = (x.floor() as usize).min(g.columns.saturating_sub(2));
        if !self.usable[j] || !self.usable[j + 1] {
            return None;
        }
        let t = x - j as f64;
        let a = self.values[j * self.pings + ping];
        let b = self.values[(j + 1) * self.pings + ping];
        Some((a + t * (b - a), (b - a) / g.spacing_m))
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
    /// per (column, ping): (beam a, beam b, weight of b) or None for a gap.
    cells: Vec<Option<(u32, u32, f64)>>,
    /// Share of pings that reach each column.
    pub coverage: Vec<f64>,
}

impl Resampler {
    pub fn new(grid: AcrossGrid, ping_offsets: &[usize], across_m: &[f64], valid: &[bool]) -> Resampler {
        let pings = ping_offsets.len().saturating_sub(1);
        let mut cells = vec![None; grid.columns * pings];
        let mut order: Vec<usize> = Vec::new();
        for p in 0..pings {
            order.clear();
            order.extend((ping_offsets[p]..ping_offsets[p + 1]).filter(|&j| valid[j] && across_m[j].is_finite()));
            order.sort_by(|&a, &b| across_m[a].total_cmp(&across_m[b]));
            if order.len() < 2 {
                continue;
            }
            let mut s = 0;
            for k in 0..grid.columns {
                let y = grid.y0_m + k as f64 * grid.spacing_m;
                if y < across_m[order[0]] || y > across_m[order[order.len() - 1]] {
                    continue;
                }
                while s + 2 < order.len() && across_m[order[s + 1]] < y {
                    s += 1;
                }
                let (a, b) = (order[s], order[s + 1]);
                let (ya, yb) = (across_m[a], across_m[b]);
                let w = if yb > ya { ((y - ya) / (yb - ya)).clamp(0.0, 1.0) } else { 0.5 };
                cells[k * pings + p] = Some((a as u32, b as u32, w));
            }
        }
        let coverage = (0..grid.columns)
            .map(|k| {
                cells[k * pings..(k + 1) * pings].iter().filter(|c| c.is_some()).count() as f64 / pings.max(1) as f64
            })
            .collect();
        Resampler { grid, pings, cells, coverage }
    }

    /// The trend surface of per-beam `values` (bridged gaps, wavelet approximation per column).
    pub fn trend(&self, values: &[f64], cfg: &DetrendConfig) -> TrendSurface {
        let pings = self.pings;
        let usable: Vec<bool> = self.coverage.iter().map(|&c| c >= cfg.min_coverage && pings > 0).collect();
        let columns: Vec<Vec<f64>> = (0..self.grid.columns)
            .into_par_iter()
            .map(|k| {
                if !usable[k] {
                    return vec![f64::NAN; pings];
                }
                let cells = &self.cells[k * pings..(k + 1) * pings];
                let mut series: Vec<f64> = cells
                    .iter()
                    .map(|c| match c {
                        Some((a, b, w)) => {
                            let w = *w;
                            values[*a as usize] * (1.0 - w) + values[*b as usize] * w
                        }
                        None => f64::NAN,
                    })
                    .collect();
                let known: Vec<bool> = series.iter().map(|v| v.is_finite()).collect();
                wavelet::bridge_gaps(&mut series, &known);
                wavelet::approximation(&series, cfg.wavelet, cfg.level)
            })
            .collect();
        TrendSurface { grid: self.grid, pings, values: columns.concat(), usable }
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

    #[test]
    fn a_plane_is_its_own_trend_wherever_the_beams_fall() {
        let pings = 256;
        let (off, across, valid) = geometry(pings, |p| 8.0 * (p as f64 * 0.7).sin());
        let depth: Vec<f64> = across.iter().map(|y| 50.0 + 0.02 * y).collect();
        let grid = AcrossGrid::for_pings(&off, &across, &valid).unwrap();
        let r = Resampler::new(grid, &off, &across, &valid);
        let cfg = DetrendConfig { wavelet: Wavelet::Db4, level: 4, min_coverage: 0.5 };
        let t = r.trend(&depth, &cfg);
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
        let grid = AcrossGrid::for_pings(&off, &across, &valid).unwrap();
        let r = Resampler::new(grid, &off, &across, &valid);
        let t = r.trend(&depth, &DetrendConfig { wavelet: Wavelet::Db4, level: 5, min_coverage: 0.5 });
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
        let grid = AcrossGrid::for_pings(&off, &across, &valid).unwrap();
        let r = Resampler::new(grid, &off, &across, &valid);
        let t = r.trend(&depth, &DetrendConfig { wavelet: Wavelet::Db4, level: 3, min_coverage: 0.5 });
        let (v, _) = t.at(3, 0.0).unwrap();
        assert!((v - 40.0).abs() < 1e-9, "{v}");
    }
}
