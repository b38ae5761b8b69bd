//! Gridding the beams of survey lines into a regular raster (a digital terrain model) for the
//! sun-illuminated view.
//!
//! Two frames. One line is shown as the paper's Fig. 4 shows it: in track coordinates, x the
//! across-track distance (positive to starboard), y the distance along track (forward up), so
//! stripes across the track run along the image rows. A multi-line survey is shown on a map
//! grid, UTM eastings and northings from the ping positions. The surface is a triangulation of
//! the swath: each pair of consecutive pings is joined into a strip of triangles across track,
//! and every cell centre inside a triangle takes the linear interpolation of its corners (the
//! mean where triangles overlap, as the outer beams of a pitching ship do). Holes stay empty.

use super::utm::Zone;
use crate::survey::Line;

/// A north-up (or forward-up) raster of square cells. Row 0 is the top row (largest y).
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    pub columns: usize,
    pub rows: usize,
    /// x of the left edge of column 0 and y of the bottom edge of the last row, metres.
    pub x_min: f64,
    pub y_min: f64,
    pub cell_m: f64,
    /// `values[row * columns + column]`; NaN where there is no data.
    pub values: Vec<f64>,
}

impl Grid {
    pub fn new(columns: usize, rows: usize, x_min: f64, y_min: f64, cell_m: f64) -> Grid {
        Grid { columns, rows, x_min, y_min, cell_m, values: vec![f64::NAN; columns * rows] }
    }

    pub fn y_max(&self) -> f64 {
        self.y_min + self.rows as f64 * self.cell_m
    }

    pub fn x_max(&self) -> f64 {
        self.x_min + self.columns as f64 * self.cell_m
    }

    pub fn at(&self, row: usize, column: usize) -> f64 {
        self.values[row * self.columns + column]
    }

    /// x of the centre of a column, y of the centre of a row.
    pub fn x_of(&self, column: usize) -> f64 {
        self.x_min + (column as f64 + 0.5) * self.cell_m
    }

    pub fn y_of(&self, row: usize) -> f64 {
        self.y_max() - (row as f64 + 0.5) * self.cell_m
    }

    /// The grid with every value mapped (NaN stays NaN).
    pub fn map(&self, f: impl Fn(f64) -> f64) -> Grid {
        Grid { values: self.values.iter().map(|&v| if v.is_nan() { v } else { f(v) }).collect(), ..self.clone() }
    }

    /// Smallest and largest value, None when all are empty.
    pub fn range(&self) -> Option<(f64, f64)> {
        let (lo, hi) = self
            .values
            .iter()
            .filter(|v| !v.is_nan())
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| (lo.min(v), hi.max(v)));
        (lo <= hi).then_some((lo, hi))
    }
}

/// How beams are placed on the plane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Frame {
    /// Track coordinates of one line: x across track (starboard positive), y along track.
    /// Along-track distance comes from the positions where the line has them (projected in
    /// `zone`, the axis from the first to the last ping), else from the ping times at
    /// `speed_m_s`.
    Track { zone: Option<Zone>, speed_m_s: f64 },
    /// UTM eastings (x) and northings (y).
    Map { zone: Zone },
}

/// Whether a line has a position for every ping.
pub fn has_positions(line: &Line) -> bool {
    match (&line.pings.latitude_deg, &line.pings.longitude_deg) {
        (Some(lat), Some(lon)) => {
            lat.len() == line.ping_count() && lon.len() == lat.len() && lat.iter().chain(lon).all(|v| v.is_finite())
        }
        _ => false,
    }
}

/// The zone of the mean position of the lines that have positions.
pub fn survey_zone<'a>(lines: impl IntoIterator<Item = &'a Line>) -> Option<Zone> {
    let (mut n, mut lat, mut lon) = (0usize, 0.0, 0.0);
    for l in lines.into_iter().filter(|l| has_positions(l)) {
        let (la, lo) = (l.pings.latitude_deg.as_ref().unwrap(), l.pings.longitude_deg.as_ref().unwrap());
        n += la.len();
        lat += la.iter().sum::<f64>();
        lon += lo.iter().sum::<f64>();
    }
    (n > 0).then(|| Zone::of(lat / n as f64, lon / n as f64))
}

/// The course made good of a line, radians clockwise from north (from its first to its last
/// position), where it has positions.
pub fn course_made_good(line: &Line, zone: Zone) -> Option<f64> {
    if !has_positions(line) || line.ping_count() < 2 {
        return None;
    }
    let (lat, lon) = (line.pings.latitude_deg.as_ref().unwrap(), line.pings.longitude_deg.as_ref().unwrap());
    let (e0, n0) = zone.project(lat[0], lon[0]);
    let last = lat.len() - 1;
    let (e1, n1) = zone.project(lat[last], lon[last]);
    ((e1 - e0).hypot(n1 - n0) > 0.0).then(|| (e1 - e0).atan2(n1 - n0))
}

/// The plane position of every beam of a line (NaN for rejected beams and, in the map frame,
/// for a line without positions).
pub fn beam_positions(line: &Line, frame: Frame) -> Vec<[f64; 2]> {
    let n = line.beam_count();
    let mut out = vec![[f64::NAN; 2]; n];
    let b = &line.beams;
    let zone = match frame {
        Frame::Track { zone, .. } => zone.filter(|_| has_positions(line)),
        Frame::Map { zone } => {
            if !has_positions(line) {
                return out;
            }
            Some(zone)
        }
    };
    let Some(zone) = zone else {
        // Track frame from times: the beams' own along/across offsets from the ping.
        let Frame::Track { speed_m_s, .. } = frame else { unreachable!() };
        let t0 = line.pings.time_s.first().copied().unwrap_or(0.0);
        for p in 0..line.ping_count() {
            let along = (line.pings.time_s[p] - t0) * speed_m_s;
            for j in line.beam_range(p).filter(|&j| b.valid[j]) {
                out[j] = [b.across_m[j], along + b.along_m[j]];
            }
        }
        return out;
    };
    let (lat, lon) = (line.pings.latitude_deg.as_ref().unwrap(), line.pings.longitude_deg.as_ref().unwrap());
    // Track axis: from the first ping towards the last, starboard to its right.
    let (origin, axis) = match frame {
        Frame::Track { .. } => {
            let c = course_made_good(line, zone).unwrap_or(line.pings.heading.first().copied().unwrap_or(0.0));
            (zone.project(lat[0], lon[0]), Some(c))
        }
        Frame::Map { .. } => ((0.0, 0.0), None),
    };
    for p in 0..line.ping_count() {
        let (e, nn) = zone.project(lat[p], lon[p]);
        let (sh, ch) = line.pings.heading[p].sin_cos();
        for j in line.beam_range(p).filter(|&j| b.valid[j]) {
            // Heading clockwise from north: forward is (sin h, cos h) in (east, north),
            // starboard (cos h, −sin h).
            let east = e + b.along_m[j] * sh + b.across_m[j] * ch;
            let north = nn + b.along_m[j] * ch - b.across_m[j] * sh;
            out[j] = match axis {
                Some(c) => {
                    let (sc, cc) = c.sin_cos();
                    let (de, dn) = (east - origin.0, north - origin.1);
                    [de * cc - dn * sc, de * sc + dn * cc]
                }
                None => [east, north],
            };
        }
    }
    out
}

/// A cell size for lines: about the spacing of pings along track and of beams near nadir,
/// rounded up to 1, 2 or 5 × 10ⁿ m.
pub fn suggested_cell_m(lines: &[&Line], positions: &[Vec<[f64; 2]>]) -> f64 {
    let mut spacings = Vec::new();
    for (line, pos) in lines.iter().zip(positions) {
        for p in 0..line.ping_count() {
            let r = line.beam_range(p);
            let pts: Vec<[f64; 2]> = r.map(|j| pos[j]).filter(|q| q[0].is_finite()).collect();
            if pts.len() < 4 {
                continue;
            }
            // The across spacing of the two middle beams.
            let m = pts.len() / 2;
            spacings.push((pts[m][0] - pts[m - 1][0]).hypot(pts[m][1] - pts[m - 1][1]));
            if p + 1 < line.ping_count() {
                let next: Vec<[f64; 2]> = line.beam_range(p + 1).map(|j| pos[j]).filter(|q| q[0].is_finite()).collect();
                if next.len() == pts.len() {
                    spacings.push((next[m][0] - pts[m][0]).hypot(next[m][1] - pts[m][1]));
                }
            }
        }
    }
    if spacings.is_empty() {
        return 1.0;
    }
    spacings.sort_by(f64::total_cmp);
    let s = spacings[spacings.len() / 2].max(0.01);
    let decade = 10f64.powf(s.log10().floor());
    [1.0, 2.0, 5.0, 10.0].iter().map(|k| k * decade).find(|&c| c >= s * 0.999).unwrap_or(10.0 * decade)
}

/// Most cells a grid may have; a finer cell is coarsened until it fits.
pub const MAX_CELLS: usize = 16_000_000;

/// Share of the beams left outside the grid at each end of x and of y: the few grazing
/// outermost beams of the steepest rolls would otherwise widen the grid several times.
pub const EXTENT_TRIM: f64 = 0.001;

/// Grids the valid beams of `lines` (depth, positive down) at their plane positions.
pub fn grid_lines(lines: &[&Line], positions: &[Vec<[f64; 2]>], cell_m: f64) -> Option<Grid> {
    let (mut xs, mut ys): (Vec<f64>, Vec<f64>) = positions
        .iter()
        .flat_map(|p| p.iter())
        .filter(|q| q[0].is_finite() && q[1].is_finite())
        .map(|q| (q[0], q[1]))
        .unzip();
    if xs.len() < 3 {
        return None;
    }
    let trimmed = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        let k = (v.len() as f64 * EXTENT_TRIM) as usize;
        (v[k], v[v.len() - 1 - k])
    };
    let ((x0, x1), (y0, y1)) = (trimmed(&mut xs), trimmed(&mut ys));
    if !(x1 > x0 && y1 > y0) {
        return None;
    }
    let mut cell = cell_m;
    let size = |c: f64| (((x1 - x0) / c).floor() as usize + 1, ((y1 - y0) / c).floor() as usize + 1);
    while size(cell).0 * size(cell).1 > MAX_CELLS {
        cell *= 2.0;
    }
    let (cols, rows) = size(cell);
    // Snap the corner to a multiple of the cell, so grids of the same data line up.
    let xs = (x0 / cell).floor() * cell;
    let ys = (y0 / cell).floor() * cell;
    let cols = cols + ((x0 - xs) / cell).ceil() as usize;
    let rows = rows + ((y0 - ys) / cell).ceil() as usize;
    Some(grid_like(lines, positions, &Grid::new(cols, rows, xs, ys, cell)))
}

/// Grids the beams onto the cells of `template` (its values are not used), so that two
/// versions of the same lines, before and after a correction, share one grid.
pub fn grid_like(lines: &[&Line], positions: &[Vec<[f64; 2]>], template: &Grid) -> Grid {
    let mut grid = Grid { values: vec![f64::NAN; template.columns * template.rows], ..template.clone() };
    let mut sum = vec![0.0f64; grid.values.len()];
    let mut count = vec![0u32; grid.values.len()];
    for (line, pos) in lines.iter().zip(positions) {
        triangulate_line(line, pos, &mut |tri| rasterize(&grid, tri, &mut sum, &mut count));
    }
    for (v, (s, c)) in grid.values.iter_mut().zip(sum.iter().zip(&count)) {
        if *c > 0 {
            *v = s / *c as f64;
        }
    }
    grid
}

type Vertex = [f64; 3];

/// Calls `emit` with the triangles joining each pair of consecutive pings: the two profiles,
/// ordered across track, are zipped into a strip. Pings further apart in time than five
/// typical intervals are not joined, nor points further apart than a quarter of the swath.
fn triangulate_line(line: &Line, pos: &[[f64; 2]], emit: &mut dyn FnMut([Vertex; 3])) {
    let profile = |p: usize| -> Vec<Vertex> {
        line.beam_range(p)
            .filter(|&j| pos[j][0].is_finite() && pos[j][1].is_finite() && line.beams.depth_m[j].is_finite())
            .map(|j| [pos[j][0], pos[j][1], line.beams.depth_m[j]])
            .collect()
    };
    let max_dt = line.ping_rate_hz().map_or(f64::INFINITY, |f| 5.0 / f);
    let mut prev = if line.ping_count() > 0 { profile(0) } else { vec![] };
    for p in 1..line.ping_count() {
        let cur = profile(p);
        let joined = line.pings.time_s[p] - line.pings.time_s[p - 1] <= max_dt;
        if joined && prev.len() >= 2 && cur.len() >= 2 {
            let width = |v: &[Vertex]| {
                let (a, b) = (v[0], v[v.len() - 1]);
                (a[0] - b[0]).hypot(a[1] - b[1])
            };
            let max_edge = 0.25 * width(&prev).max(width(&cur));
            let far = |a: &Vertex, b: &Vertex| (a[0] - b[0]).hypot(a[1] - b[1]) > max_edge;
            let (mut i, mut k) = (0, 0);
            while i + 1 < prev.len() || k + 1 < cur.len() {
                // Advance on the profile whose next point is nearer the start of the swath
                // (measured along the profile: by its index share), so the strip stays even.
                let advance_prev = if i + 1 >= prev.len() {
                    false
                } else if k + 1 >= cur.len() {
                    true
                } else {
                    (i + 1) as f64 / prev.len() as f64 <= (k + 1) as f64 / cur.len() as f64
                };
                let tri = if advance_prev {
                    i += 1;
                    [prev[i - 1], prev[i], cur[k]]
                } else {
                    k += 1;
                    [cur[k - 1], cur[k], prev[i]]
                };
                if !(far(&tri[0], &tri[1]) || far(&tri[1], &tri[2]) || far(&tri[0], &tri[2])) {
                    emit(tri);
                }
            }
        }
        prev = cur;
    }
}

/// Adds the linear interpolation over a triangle to every cell centre inside it.
fn rasterize(grid: &Grid, t: [Vertex; 3], sum: &mut [f64], count: &mut [u32]) {
    let [a, b, c] = t;
    let det = (b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1]);
    if det.abs() < 1e-12 {
        return;
    }
    let cell = grid.cell_m;
    let y_max = grid.y_max();
    let col_of = |x: f64| (x - grid.x_min) / cell - 0.5;
    let row_of = |y: f64| (y_max - y) / cell - 0.5;
    let c0 = col_of(a[0].min(b[0]).min(c[0])).ceil().max(0.0) as usize;
    let c1 = (col_of(a[0].max(b[0]).max(c[0])).floor() as isize).min(grid.columns as isize - 1);
    let r0 = row_of(a[1].max(b[1]).max(c[1])).ceil().max(0.0) as usize;
    let r1 = (row_of(a[1].min(b[1]).min(c[1])).floor() as isize).min(grid.rows as isize - 1);
    if c1 < 0 || r1 < 0 {
        return;
    }
    let eps = -1e-9;
    for r in r0..=r1 as usize {
        let y = grid.y_of(r);
        for col in c0..=c1 as usize {
            let x = grid.x_of(col);
            let wb = ((x - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (y - a[1])) / det;
            let wc = ((b[0] - a[0]) * (y - a[1]) - (x - a[0]) * (b[1] - a[1])) / det;
            let wa = 1.0 - wb - wc;
            if wa >= eps && wb >= eps && wc >= eps {
                let k = r * grid.columns + col;
                sum[k] += wa * a[2] + wb * b[2] + wc * c[2];
                count[k] += 1;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::{simulate, SimConfig, Terrain};

    #[test]
    fn a_plane_is_gridded_exactly() {
        // A flat line with no errors: every gridded cell is the plane the beams lie on.
        let cfg = SimConfig {
            pings: 60,
            alpha_deg: 0.0,
            terrain: Terrain::Slope,
            range_noise_m: 0.0,
            range_noise_fraction: 0.0,
            angle_noise_deg: 0.0,
            ..Default::default()
        };
        let s = simulate(&cfg);
        let line = &s.truth;
        let pos = beam_positions(line, Frame::Track { zone: None, speed_m_s: 4.0 });
        let g = grid_lines(&[line], &[pos], 2.0).unwrap();
        let filled = g.values.iter().filter(|v| !v.is_nan()).count();
        assert!(filled > g.values.len() / 2, "{filled} of {}", g.values.len());
        // Depth = 75 + 0.02·(across in the simulator's track frame) − the transducer's sway of
        // at most 3 m: within 0.02·3 + interpolation on the plane (exact).
        for r in 0..g.rows {
            for c in 0..g.columns {
                let v = g.at(r, c);
                if !v.is_nan() {
                    assert!((v - (75.0 + 0.02 * g.x_of(c))).abs() < 0.07, "{v} at x {}", g.x_of(c));
                }
            }
        }
    }

    #[test]
    fn track_frame_from_positions_matches_the_frame_from_times() {
        // The simulator sails a straight course at 4 m/s with a small sway: along-track
        // distances from positions and from times agree to the sway and yaw.
        let s = simulate(&SimConfig { pings: 200, ..Default::default() });
        let line = &s.recorded;
        let zone = survey_zone([line]).unwrap();
        let a = beam_positions(line, Frame::Track { zone: Some(zone), speed_m_s: 4.0 });
        let b = beam_positions(line, Frame::Track { zone: None, speed_m_s: 4.0 });
        let mid = line.beam_range(100).start + 63;
        assert!((a[mid][1] - b[mid][1]).abs() < 1.0, "{:?} vs {:?}", a[mid], b[mid]);
        assert!((a[mid][0] - b[mid][0]).abs() < 4.0, "{:?} vs {:?}", a[mid], b[mid]);
        // Course 35° true; the sway (3 m over 300 s) and the grid convergence (0.1° here)
        // turn the first-to-last direction on the UTM grid by less than a degree.
        let c = course_made_good(line, zone).unwrap().to_degrees();
        assert!((c - 35.0).abs() < 1.0, "{c}");
    }

    #[test]
    fn cell_size_follows_the_sounding_density() {
        let s = simulate(&SimConfig { pings: 40, ..Default::default() });
        let pos = beam_positions(&s.recorded, Frame::Track { zone: None, speed_m_s: 4.0 });
        // 2 m between pings at 4 m/s, 1.6 m between beams at nadir in 75 m of water.
        assert_eq!(suggested_cell_m(&[&s.recorded], &[pos]), 2.0);
    }
}
