//! ESRI ASCII grid (`.asc`, GDAL's "AAIGrid"): a six-line header (`ncols`, `nrows`,
//! `xllcorner`/`xllcenter`, `yllcorner`/`yllcenter`, `cellsize`, optional `NODATA_value`),
//! then the values row by row from the top (north) row, separated by white space.
//!
//! mrualign writes elevations (positive up, metres: the negative of depth), as GIS tools
//! expect of a terrain model, with NODATA_value −9999 and a `.prj` beside the grid where the
//! coordinates are a map projection.

use super::grid::Grid;
use std::io::{self, BufWriter, Write};
use std::path::Path;

/// The value written for an empty cell.
pub const NODATA: f64 = -9999.0;

/// Writes `grid` (NaN = no data) with `decimals` digits after the point.
pub fn write_grid(path: &Path, grid: &Grid, decimals: usize) -> io::Result<()> {
    crate::io::write_atomic_with(path, |f| {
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
    #[error("{path}: {source}")]
    Format {
        path: String,
        #[source]
        source: GridError,
    },
}

/// What is wrong with the text of a grid ([`parse_grid`]).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GridError {
    /// A header key is the last word of the text.
    #[error("`{key}` has no value")]
    NoValue { key: String },
    /// A header key's value is not a number.
    #[error("`{key} {value}`: {source}")]
    NotANumber {
        key: String,
        value: String,
        #[source]
        source: std::num::ParseFloatError,
    },
    /// A header key (lower-cased) that is none of the format's.
    #[error("unknown header key `{key}`")]
    UnknownKey { key: String },
    /// A key the grid cannot be placed without: `ncols`, `nrows`, `cellsize`, `xllcorner` or `yllcorner`.
    #[error("the header lacks {key}")]
    MissingKey { key: &'static str },
    /// Value `index` (1-based, in file order) is not a number.
    #[error("value {index}: `{text}`: {source}")]
    BadValue {
        index: usize,
        text: String,
        #[source]
        source: std::num::ParseFloatError,
    },
    /// More values than `ncols` × `nrows` cells.
    #[error("more than {cells} values")]
    TooManyValues { cells: usize },
    /// Fewer values than `ncols` × `nrows` cells.
    #[error("{values} values for {columns} × {rows} cells")]
    TooFewValues { values: usize, columns: usize, rows: usize },
}

/// Reads an ESRI ASCII grid; cells equal to NODATA_value become NaN. A `*llcenter` origin is
/// turned into the corner. Cells must be square.
pub fn read_grid(path: &Path) -> Result<Grid, AscError> {
    let p = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|source| AscError::Io { path: p.clone(), source })?;
    parse_grid(&text).map_err(|source| AscError::Format { path: p, source })
}

/// [`read_grid`] on text in memory.
pub fn parse_grid(text: &str) -> Result<Grid, GridError> {
    let mut tokens = text.split_ascii_whitespace().peekable();
    let (mut ncols, mut nrows, mut cell, mut nodata) = (None, None, None, None);
    let (mut x, mut y, mut centred) = (None, None, false);
    while let Some(&key) = tokens.peek() {
        if key.parse::<f64>().is_ok() {
            break;
        }
        tokens.next();
        let value = tokens.next().ok_or_else(|| GridError::NoValue { key: key.to_string() })?;
        let num = value.parse::<f64>().map_err(|source| GridError::NotANumber {
            key: key.to_string(),
            value: value.to_string(),
            source,
        })?;
        match key.to_ascii_lowercase().as_str() {
            "ncols" => ncols = Some(num as usize),
            "nrows" => nrows = Some(num as usize),
            "xllcorner" => x = Some(num),
            "yllcorner" => y = Some(num),
            "xllcenter" => (x, centred) = (Some(num), true),
            "yllcenter" => (y, centred) = (Some(num), true),
            "cellsize" => cell = Some(num),
            "nodata_value" => nodata = Some(num),
            other => return Err(GridError::UnknownKey { key: other.to_string() }),
        }
    }
    let lacks = |key| GridError::MissingKey { key };
    let columns = ncols.ok_or(lacks("ncols"))?;
    let rows = nrows.ok_or(lacks("nrows"))?;
    let cell_m = cell.ok_or(lacks("cellsize"))?;
    let (mut x_min, mut y_min) = (x.ok_or(lacks("xllcorner"))?, y.ok_or(lacks("yllcorner"))?);
    if centred {
        x_min -= cell_m / 2.0;
        y_min -= cell_m / 2.0;
    }
    let mut grid = Grid::new(columns, rows, x_min, y_min, cell_m);
    let mut n = 0;
    for t in tokens {
        if n >= grid.values.len() {
            return Err(GridError::TooManyValues { cells: grid.values.len() });
        }
        let v = t.parse::<f64>().map_err(|source| GridError::BadValue { index: n + 1, text: t.to_string(), source })?;
        grid.values[n] = if Some(v) == nodata { f64::NAN } else { v };
        n += 1;
    }
    if n != grid.values.len() {
        return Err(GridError::TooFewValues { values: n, columns, rows });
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
        let short = parse_grid("ncols 2\nnrows 1\nxllcorner 0\nyllcorner 0\ncellsize 1\n1\n").unwrap_err();
        assert_eq!(short, GridError::TooFewValues { values: 1, columns: 2, rows: 1 });
        let e = parse_grid("ncols 2\nnrows 1\nyllcorner 0\ncellsize 1\n1 2\n").unwrap_err();
        assert_eq!(e.to_string(), "the header lacks xllcorner");
    }
}
