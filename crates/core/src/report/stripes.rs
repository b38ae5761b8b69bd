//! The stripes of the sun-illuminated terrain, measured: a misaligned MRU leaves ridges across
//! the track at the pitch period, stronger towards the outer beams (paper §1, last paragraph). In the track grid the along-track direction runs
//! down the columns, so the measure is the periodogram of each column of the hillshade (grey
//! levels against along-track distance), averaged over the columns of the mid-outer swath,
//! and its mean power within ±15 % of the pitch wavenumber (pitch period × speed).

use super::Terrain;
use crate::spectrum;
use serde::Serialize;

/// The part of the swath measured: columns whose across-track distance lies between these
/// shares of the largest.
pub const ACROSS_BAND: (f64, f64) = (0.3, 0.9);

/// Fewest filled cells a column needs to be measured.
pub const MIN_SAMPLES: usize = 64;

#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct StripeMeasure {
    /// 1 / (pitch period × along-track speed), cycles per metre.
    pub pitch_wavenumber_per_m: f64,
    /// Mean power of the grey levels within ±15 % of that wavenumber (grey level² · m).
    pub power_before: f64,
    pub power_after: f64,
    /// power_before / power_after.
    pub ratio: f64,
    pub columns: usize,
}

/// Mean band power at `wavenumber_per_m` of the columns of a hillshade (0 = empty) whose
/// across-track distance is inside `across_m`; None when no column qualifies.
pub fn column_band_power(
    hillshade: &[u8],
    columns: usize,
    rows: usize,
    cell_m: f64,
    column_x: impl Fn(usize) -> f64,
    across_m: (f64, f64),
    wavenumber_per_m: f64,
) -> Option<(f64, usize)> {
    let mut total = 0.0;
    let mut used = 0;
    let mut series = Vec::with_capacity(rows);
    for c in 0..columns {
        let x = column_x(c).abs();
        if x < across_m.0 || x > across_m.1 {
            continue;
        }
        // The filled run of the column, its empty cells (rare inside the swath) at its mean.
        let filled: Vec<usize> = (0..rows).filter(|&r| hillshade[r * columns + c] != 0).collect();
        let (Some(&first), Some(&last)) = (filled.first(), filled.last()) else { continue };
        if filled.len() < MIN_SAMPLES || filled.len() * 10 < (last - first + 1) * 9 {
            continue;
        }
        let mean = filled.iter().map(|&r| hillshade[r * columns + c] as f64).sum::<f64>() / filled.len() as f64;
        series.clear();
        series.extend((first..=last).map(|r| match hillshade[r * columns + c] {
            0 => mean,
            v => v as f64,
        }));
        let s = spectrum::periodogram(&series, 1.0 / cell_m);
        total += s.band_power(wavenumber_per_m);
        used += 1;
    }
    (used > 0).then(|| (total / used as f64, used))
}

/// The stripe measure of a track-frame terrain before and after the correction.
pub fn measure(t: &Terrain, wavenumber_per_m: f64) -> Option<StripeMeasure> {
    if !(wavenumber_per_m.is_finite() && wavenumber_per_m > 0.0) {
        return None;
    }
    let g = &t.before;
    // The swath's half-width: the median over rows of the largest |x| filled.
    let mut widths: Vec<f64> = (0..g.rows)
        .filter_map(|r| (0..g.columns).filter(|&c| !g.at(r, c).is_nan()).map(|c| g.x_of(c).abs()).reduce(f64::max))
        .collect();
    if widths.is_empty() {
        return None;
    }
    widths.sort_by(f64::total_cmp);
    let half_width = widths[widths.len() / 2];
    let band = (ACROSS_BAND.0 * half_width, ACROSS_BAND.1 * half_width);
    let power = |h: &[u8]| column_band_power(h, g.columns, g.rows, g.cell_m, |c| g.x_of(c), band, wavenumber_per_m);
    let (before, columns) = power(&t.hillshade_before)?;
    let (after, _) = power(&t.hillshade_after)?;
    Some(StripeMeasure {
        pitch_wavenumber_per_m: wavenumber_per_m,
        power_before: before,
        power_after: after,
        ratio: before / after,
        columns,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_ripple_at_the_wavenumber_has_the_power_and_flat_columns_none() {
        let (columns, rows, cell) = (4usize, 512usize, 2.0);
        let k = 1.0 / 80.0;
        let mut h = vec![0u8; columns * rows];
        for r in 0..rows {
            let ripple = 100.0 + 20.0 * (2.0 * std::f64::consts::PI * k * r as f64 * cell).sin();
            h[r * columns] = ripple.round() as u8;
            h[r * columns + 1] = 100;
            h[r * columns + 2] = ripple.round() as u8;
        }
        let x = |c: usize| c as f64 * 10.0;
        let (ripple, n) = column_band_power(&h, columns, rows, cell, x, (0.0, 5.0), k).unwrap();
        let (flat, _) = column_band_power(&h, columns, rows, cell, x, (5.0, 15.0), k).unwrap();
        assert_eq!(n, 1);
        assert!(ripple > 1e3 * flat.max(1e-12), "{ripple} vs {flat}");
        // Column 3 is empty: nothing to measure there.
        assert!(column_band_power(&h, columns, rows, cell, x, (25.0, 35.0), k).is_none());
    }
}
