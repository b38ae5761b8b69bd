//! Hillshade by Horn's method, computed as GDAL's `gdaldem hillshade` computes it, so that the
//! sun-illuminated terrain of the report is the one a hydrographer gets from GDAL.
//!
//! For the 3×3 window a b c / d e f / g h i around a cell (row 0 north, elevations), with
//! cell sizes ewres > 0 and nsres < 0 (north-up) and scale the ratio of vertical to
//! horizontal units:
//!
//!   x = ((a + 2d + g) − (c + 2f + i)) / (ewres·scale),  y = ((g + 2h + i) − (a + 2b + c)) / (nsres·scale)
//!   k = z/8,  v = 254·(sin alt − k·cos alt·(y cos az − x sin az)) / √(1 + k²(x² + y²))
//!   value = 1 + v where v > 0, else 1; stored as a byte (nearest integer).
//!
//! 0 is "no data": the outermost rows and columns (gdaldem's default, without
//! `-compute_edges`) and every cell whose window holds an empty cell. Azimuth is the
//! direction the light comes from, clockwise from the top of the grid; altitude its
//! elevation above the horizon.

use super::grid::Grid;

/// The light and the exaggeration of a hillshade (gdaldem's -az, -alt, -z, -s).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Light {
    pub azimuth_deg: f64,
    pub altitude_deg: f64,
    pub z_factor: f64,
    pub scale: f64,
}

impl Default for Light {
    /// The paper's Fig. 4: light from straight ahead (the top of a forward-up grid) at 30°.
    fn default() -> Self {
        Light { azimuth_deg: 0.0, altitude_deg: 30.0, z_factor: 1.0, scale: 1.0 }
    }
}

/// The hillshade of an elevation grid (positive up), one byte per cell, 0 for no data.
pub fn hillshade(elevation: &Grid, light: &Light) -> Vec<u8> {
    let (w, h) = (elevation.columns, elevation.rows);
    let mut out = vec![0u8; w * h];
    if w < 3 || h < 3 {
        return out;
    }
    let inv_ew = 1.0 / (elevation.cell_m * light.scale);
    let inv_ns = 1.0 / (-elevation.cell_m * light.scale);
    let (az, alt) = (light.azimuth_deg.to_radians(), light.altitude_deg.to_radians());
    let k = light.z_factor / 8.0;
    let sin_alt_254 = 254.0 * alt.sin();
    let cos_az_254 = 254.0 * az.cos() * alt.cos() * k;
    let sin_az_254 = 254.0 * az.sin() * alt.cos() * k;
    let kk = k * k;
    let v = &elevation.values;
    for r in 1..h - 1 {
        for c in 1..w - 1 {
            let at = |dr: usize, dc: usize| v[(r + dr - 1) * w + (c + dc - 1)];
            let win = [at(0, 0), at(0, 1), at(0, 2), at(1, 0), at(1, 1), at(1, 2), at(2, 0), at(2, 1), at(2, 2)];
            if win.iter().any(|z| z.is_nan()) {
                continue;
            }
            let x = ((win[0] + 2.0 * win[3] + win[6]) - (win[2] + 2.0 * win[5] + win[8])) * inv_ew;
            let y = ((win[6] + 2.0 * win[7] + win[8]) - (win[0] + 2.0 * win[1] + win[2])) * inv_ns;
            let shade = (sin_alt_254 - (y * cos_az_254 - x * sin_az_254)) / (1.0 + kk * (x * x + y * y)).sqrt();
            let value = if shade <= 0.0 { 1.0 } else { 1.0 + shade };
            out[r * w + c] = (value + 0.5).floor().clamp(0.0, 255.0) as u8;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plane(dz_dx: f64, dz_dy: f64) -> Grid {
        let mut g = Grid::new(5, 5, 0.0, 0.0, 2.0);
        for r in 0..5 {
            for c in 0..5 {
                g.values[r * 5 + c] = dz_dx * g.x_of(c) + dz_dy * g.y_of(r);
            }
        }
        g
    }

    #[test]
    fn flat_ground_is_254_sin_altitude_and_edges_are_empty() {
        let hs = hillshade(&plane(0.0, 0.0), &Light::default());
        assert_eq!(hs[2 * 5 + 2], (1.0 + 254.0 * 0.5f64 + 0.5).floor() as u8);
        assert!((0..5).all(|i| hs[i] == 0 && hs[20 + i] == 0 && hs[i * 5] == 0 && hs[i * 5 + 4] == 0));
    }

    #[test]
    fn a_slope_facing_the_light_is_brighter() {
        // Light from the top (north): ground falling to the north faces it.
        let facing = hillshade(&plane(0.0, -0.2), &Light::default())[12];
        let away = hillshade(&plane(0.0, 0.2), &Light::default())[12];
        assert!(facing > 128 && away < 128, "{facing} {away}");
        // cos of the angle between the normal (0, −0.2·k, 1)/|…| and the light: exact.
        let n = (1.0f64 + 0.04).sqrt();
        let want = 1.0 + 254.0 * (30f64.to_radians().sin() + 0.2 * 30f64.to_radians().cos()) / n;
        assert_eq!(facing, (want + 0.5).floor() as u8);
    }

    #[test]
    fn an_empty_cell_empties_its_neighbours() {
        let mut g = plane(0.1, 0.0);
        g.values[12] = f64::NAN;
        let hs = hillshade(&g, &Light::default());
        assert!([6, 7, 8, 11, 12, 13, 16, 17, 18].iter().all(|&k| hs[k] == 0));
    }
}
