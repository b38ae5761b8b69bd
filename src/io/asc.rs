//! ESRI ASCII grid (`.asc`, GDAL's "AAIGrid"): a six-line header (`ncols`, `nrows`,
//! `xllcorner`/`xllcenter`, `yllcorner`/`yllcenter`, `cellsize`, optional `NODATA_value`),
//! then the values row by row from the top (north) row, separated by white space.
//!
//! mrualign writes elevations (positive up, metres: the negative of depth), as GIS tools
//! expect of a terrain model, with NODATA_value −9999 and a `.prj` beside the grid where the
//! coordinates are a map projection.

use crate::report::grid::Grid;
use std::io::{self, BufWriter, Write};
use std::path::Path;

/// The value written for an empty cell.
pub const NODATA: f64 = -9999.0;

/// Writes `grid` (NaN = no data) with `decimals` digits after the point.
pub fn write_grid(path: &Path, grid: &Grid, decimals: usize) -> io::Result<()> {
    super::write_atomic_with(path, |f| {
        let mut w = BufWriter::new(f);
        writeln!(w, "ncols {}", grid.columns)?;
        writeln!(w, "nrows {}", grid.rows)?;
        writeln!(w, "xllcorner {}", grid.x_min)?;
        writeln!(w, "yllcorner {}", grid.y_min)?;
        writeln!(w, "cellsize {}", grid.cell_m)?;
        writeln!(w, "NODATA_value {NODATA}")?;
        let mut line = String::new();
        for r in 0..grid.rows {
            line.clear();
            for c in 0..grid.columns {
                if c > 0 {
                    line.push(' ');
                }
                let v = grid.at(r, c);
                if v.is_nan() {
                    line.push_str("-9999");
                } else {
                    use std::fmt::Write as _;
                    let _ = write!(line, "{v:.decimals$}");
                }
            }
            line.push('\n');
            w.write_all(line.as_bytes())?;
        }
        w.flush()
    })
}

#[derive(Debug, thiserror::Error)]
pub enum AscError {
    #[error("{path}: {source}")]
    Io { path: String, source: io::Error },
    #[error("{path}: {message}")]
    Format { path: String, message: String },
}

/// Reads an ESRI ASCII grid; cells equal to NODATA_value become NaN. A `*llcenter` origin is
/// turned into the corner. Cells must be square.
pub fn read_grid(path: &Path) -> Result<Grid, AscError> {
    let p = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|source| AscError::Io { path: p.clone(), source })?;
    parse_grid(&text).map_err(|message| AscError::Format { path: p, message })
}

/// [`read_grid`] on text in memory.
pub fn parse_grid(text: &str) -> Result<Grid, String> {
    let mut tokens = text.split_ascii_whitespace().peekable();
    let (mut ncols, mut nrows, mut cell, mut nodata) = (None, None, None, None);
    let (mut x, mut y, mut centred) = (None, None, false);
    while let Some(&key) = tokens.peek() {
        if key.parse::<f64>().is_ok() {
            break;
        }
        tokens.next();
        let value = tokens.next().ok_or_else(|| format!("`{key}` has no value"))?;
        let num = value.parse::<f64>().map_err(|e| format!("`{key} {value}`: {e}"))?;
        match key.to_ascii_lowercase().as_str() {
            "ncols" => ncols = Some(num as usize),
            "nrows" => nrows = Some(num as usize),
            "xllcorner" => x = Some(num),
            "yllcorner" => y = Some(num),
            "xllcenter" => (x, centred) = (Some(num), true),
            "yllcenter" => (y, centred) = (Some(num), true),
            "cellsize" => cell = Some(num),
            "nodata_value" => nodata = Some(num),
            other => return Err(format!("unknown header key `{other}`")),
        }
    }
    let (Some(columns), Some(rows), Some(cell_m)) = (ncols, nrows, cell) else {
        return Err("the header lacks ncols, nrows or cellsize".into());
    };
    let (mut x_min, mut y_min) = (x.ok_or("the header lacks xllcorner")?, y.ok_or("the header lacks yllcorner")?);
    if centred {
        x_min -= cell_m / 2.0;
        y_min -= cell_m / 2.0;
    }
    let mut grid = Grid::new(columns, rows, x_min, y_min, cell_m);
    let mut n = 0;
    for t in tokens {
        if n >= grid.values.len() {
            return Err(format!("more than {} values", grid.values.len()));
        }
        let v = t.parse::<f64>().map_err(|e| format!("value {}: `{t}`: {e}", n + 1))?;
        grid.values[n] = if Some(v) == nodata { f64::NAN } else { v };
        n += 1;
    }
    if n != grid.values.len() {
        return Err(format!("{n} values for {columns} × {rows} cells"));
    }
    Ok(grid)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_with_empty_cells() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("g.asc");
        let mut g = Grid::new(3, 2, 500_000.0, 3_375_000.0, 2.5);
        g.values = vec![-75.125, -75.5, f64::NAN, -74.0, -73.25, -72.0];
        write_grid(&path, &g, 3).unwrap();
        let back = read_grid(&path).unwrap();
        assert_eq!((back.columns, back.rows, back.x_min, back.y_min, back.cell_m), (3, 2, 500_000.0, 3_375_000.0, 2.5));
        for (a, b) in g.values.iter().zip(&back.values) {
            assert!((a.is_nan() && b.is_nan()) || a == b, "{a} {b}");
        }
    }

    #[test]
    fn gdal_style_header_and_centre_origin() {
        let text = "ncols        2\nnrows        2\nxllcenter    1.0\nyllcenter    1.0\ncellsize     2\n\
                    NODATA_value 0\n 0 12\n 200 255\n";
        let g = parse_grid(text).unwrap();
        assert_eq!((g.x_min, g.y_min), (0.0, 0.0));
        assert!(g.values[0].is_nan() && g.values[3] == 255.0);
        assert!(parse_grid("ncols 2\nnrows 1\nxllcorner 0\nyllcorner 0\ncellsize 1\n1\n").is_err());
    }
}
