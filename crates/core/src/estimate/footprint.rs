//! The trend where the beam lands, along the track as well as across it.
//!
//! The trend surface is made on fixed across-track positions ping by ping (paper §2.1, in
//! space): it follows the seafloor across the swath. Along the track it is a series in ping
//! order, so a beam's trend was the trend at its ping. But a pitching ship moves every
//! footprint along the track by about depth × tan(pitch) (6.5 m at 75 m and 5°), and where
//! the seafloor slopes along the track the depth found there changes by the slope times that
//! distance: terrain that follows the pitch, which the regression read as misalignment. On
//! `simulate` lines of sand waves (along-track gradient up to 0.7%) the error was fixed by the
//! seed's sea, not by α (+0.005°, −0.004°, −0.002° for seeds 1–3 at α = 2°, −1° and 0.5°).
//!
//! So the trend a beam is held to is the trend at its footprint, to first order:
//!
//!   T_fp = T(p, y) + ∂T/∂x · x_b,   ∂T/∂x = (∂T/∂p) / (dx/dp)
//!
//! with ∂T/∂p the trend's central difference between the neighbouring pings at the beam's
//! across-track position, dx/dp the ship's advance along its track per ping (from its
//! positions, over ±[`SPACING_RADIUS`] pings), and x_b the beam's along-track offset under
//! the base candidate: the first row of A(p, r) applied to its transducer vector, turned by
//! the ship's yaw off its course over ground. The trend is low-passed along the ship's
//! track, so what a yawing swath does is not in it: turned by a degree, the beams 150 m out
//! land 2.6 m ahead on one side and behind on the other, and the simulator's 30 s yaw over
//! bedforms of 60 s along the track made a 20 s signal, antisymmetric across the swath, that
//! followed its 20 s pitch (α off by −0.01° to −0.018°, up to −6.7σ, on five lines; within
//! 0.009° and 1.3σ with the yaw). The
//! term is evaluated under the base, not under each candidate: a candidate turns the pitch
//! by about sin(α_c − α_base)·sin r, which moves x_b by a few centimetres within the crossing's
//! reach, and the base is re-detrended at α̂ until it settles. The factorised sums keep their
//! form: the term is part of the base residual ε0 and of the trend the basis values divide by.
//!
//! A line without positions has no along-track distance: its trend stays at the pings (the
//! estimate's JSON says `footprint_trend: false`).

use crate::survey::Line;

/// Pings on each side over which the ship's advance and course are taken: far less than a
/// window's reach beyond its interior (448 pings for db4 at level 5), so windows see the
/// track the whole line does.
pub const SPACING_RADIUS: usize = 8;

/// Below this advance between neighbouring pings (metres) the ship is taken as stopped: no
/// along-track term.
pub const MIN_SPACING_M: f64 = 0.01;

/// Metres per degree of latitude and of longitude at latitude `lat_deg` (WGS 84, to 0.1%).
fn metres_per_degree(lat_deg: f64) -> (f64, f64) {
    let phi = lat_deg.to_radians();
    let lat = 111_132.954 - 559.822 * (2.0 * phi).cos() + 1.175 * (4.0 * phi).cos();
    let lon = 111_412.84 * phi.cos() - 93.5 * (3.0 * phi).cos();
    (lat, lon)
}

/// Per ping, how the ship moves along its track (from its positions and headings).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Track {
    /// The ship's advance along its track per ping, metres: the track's length over the
    /// ±[`SPACING_RADIUS`] pings around it (fewer at the line's ends) over their intervals.
    pub spacing_m: Vec<f64>,
    /// The heading less the course over ground between those pings, radians (0 where the
    /// line's headings are not known, all 0, or where the ship is more than 45° off its track).
    pub yaw: Vec<f64>,
}

impl Track {
    /// The track of pings `pings` of `line`. None where the line has no positions or they are
    /// not all finite.
    pub fn of(line: &Line, pings: std::ops::Range<usize>) -> Option<Track> {
        let (lat, lon) = (line.pings.latitude_deg.as_ref()?, line.pings.longitude_deg.as_ref()?);
        let n = line.ping_count();
        if n < 2 || pings.is_empty() || lat.len() != n || lon.len() != n {
            return None;
        }
        // The track's steps, each from its two pings alone, so that a window of a line adds
        // up the same steps in the same order as the whole line (the same bits).
        let lo = pings.start.saturating_sub(SPACING_RADIUS);
        let hi = (pings.end + SPACING_RADIUS).min(n);
        let mut step = vec![0.0; hi - lo];
        for i in lo + 1..hi {
            let (my, mx) = metres_per_degree(0.5 * (lat[i] + lat[i - 1]));
            let d = ((lat[i] - lat[i - 1]) * my).hypot((lon[i] - lon[i - 1]) * mx);
            if !d.is_finite() {
                return None;
            }
            step[i - lo] = d;
        }
        let heading = &line.pings.heading;
        let known = heading.len() == n && heading.iter().any(|h| *h != 0.0);
        let mut t = Track::default();
        for p in pings {
            let (a, b) = (p.saturating_sub(SPACING_RADIUS), (p + SPACING_RADIUS).min(n - 1));
            t.spacing_m.push(step[a + 1 - lo..=b - lo].iter().sum::<f64>() / (b - a) as f64);
            let (my, mx) = metres_per_degree(0.5 * (lat[a] + lat[b]));
            let (north, east) = ((lat[b] - lat[a]) * my, (lon[b] - lon[a]) * mx);
            let yaw = if known && north.hypot(east) > 0.0 && heading[p].is_finite() {
                let pi = std::f64::consts::PI;
                let y = (heading[p] - east.atan2(north)).rem_euclid(2.0 * pi);
                let y = if y > pi { y - 2.0 * pi } else { y };
                if y.abs() <= std::f64::consts::FRAC_PI_4 {
                    y
                } else {
                    0.0
                }
            } else {
                0.0
            };
            t.yaw.push(yaw);
        }
        Some(t)
    }

    /// The entries of pings `r` of this track.
    pub fn slice(&self, r: std::ops::Range<usize>) -> Track {
        Track { spacing_m: self.spacing_m[r.clone()].to_vec(), yaw: self.yaw[r].to_vec() }
    }

    /// The along-track offset of a beam `along_m` ahead and `across_m` to starboard of the
    /// ship at ping `p` (its own frame), in the frame of the track.
    #[inline]
    pub fn along_track_m(&self, p: usize, along_m: f64, across_m: f64) -> f64 {
        let (s, c) = self.yaw[p].sin_cos();
        along_m * c - across_m * s
    }
}

/// A beam's along-track offset in the ship's frame under coefficients `c` (engine order:
/// depth row (−sin p, cos p sin r, cos p cos r), across row (cos r, −sin r), induced heave):
/// the first row of A(p, r), (cos p, sin p sin r, sin p cos r), applied to its vector `v`.
#[inline]
pub fn along_m(c: &[f64; 6], v: [f64; 3]) -> f64 {
    let cos_p = (c[1] * c[1] + c[2] * c[2]).sqrt();
    cos_p * v[0] + c[0] * c[4] * v[1] - c[0] * c[3] * v[2]
}

/// The trend at the footprint: `t0` (the trend at the ping) moved by the along-track slope
/// `(t_next − t_prev) / distance_m` (the trend's change between the neighbouring pings over
/// the ship's advance between them) over the beam's along-track offset.
#[inline]
pub fn at_footprint(t0: f64, t_prev: f64, t_next: f64, distance_m: f64, along_m: f64) -> f64 {
    if !(distance_m >= MIN_SPACING_M) {
        return t0;
    }
    let slope = (t_next - t_prev) / distance_m;
    if slope.is_finite() {
        t0 + slope * along_m
    } else {
        t0
    }
}

/// The neighbours of ping `p` of `pings` the along-track difference is taken between (p ± 1,
/// or p and its one neighbour at an end; None for a single ping).
#[inline]
pub fn neighbours(p: usize, pings: usize) -> Option<(usize, usize)> {
    if pings < 2 {
        return None;
    }
    Some((p.saturating_sub(1), (p + 1).min(pings - 1)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{PingCoefficients, RollPitch};

    #[test]
    fn the_along_row_is_the_rotation_s_first() {
        // A beam straight down from a ship pitched 5° bow up lands z·tan 5° ahead of it.
        let att = RollPitch::new(3f64.to_radians(), 5f64.to_radians());
        let c = PingCoefficients::new(att, [0.0; 3]).flatten();
        let a = crate::geometry::level_rotation(att);
        for v in [[0.0, 0.0, 75.0], [1.0, 20.0, 60.0], [-2.0, -50.0, 40.0]] {
            let want = a[(0, 0)] * v[0] + a[(0, 1)] * v[1] + a[(0, 2)] * v[2];
            assert!((along_m(&c, v) - want).abs() < 1e-12, "{v:?}");
        }
        let down = [0.0, 0.0, 75.0];
        let c0 = PingCoefficients::new(RollPitch::new(0.0, 5f64.to_radians()), [0.0; 3]).flatten();
        assert!((along_m(&c0, down) - 75.0 * 5f64.to_radians().sin()).abs() < 1e-12);
    }

    #[test]
    fn a_slope_along_the_track_moves_the_trend_to_the_footprint() {
        // A trend rising 0.02 m between neighbours 4 m apart: 0.5% along track; 6 m ahead, 3 cm.
        assert!((at_footprint(75.0, 74.99, 75.01, 4.0, 6.0) - 75.03).abs() < 1e-12);
        // A ship that does not move, or no neighbours: the trend at the ping.
        assert_eq!(at_footprint(75.0, 74.99, 75.01, 0.0, 6.0), 75.0);
        assert_eq!(neighbours(0, 1), None);
        assert_eq!(neighbours(0, 5), Some((0, 1)));
        assert_eq!(neighbours(2, 5), Some((1, 3)));
        assert_eq!(neighbours(4, 5), Some((3, 4)));
    }

    #[test]
    fn the_track_is_the_ships_advance_and_its_yaw() {
        // 40 pings 2 m apart due north at 30° N.
        let (my, _) = metres_per_degree(30.0);
        let mut line = Line::default();
        for i in 0..40 {
            line.pings.time_s.push(i as f64);
            line.pings.heading.push(0.0);
        }
        line.pings.latitude_deg = Some((0..40).map(|i| 30.0 + 2.0 * i as f64 / my).collect());
        line.pings.longitude_deg = Some(vec![120.0; 40]);
        // Headings unknown (all 0): no yaw.
        let t = Track::of(&line, 0..40).unwrap();
        assert!(t.spacing_m.iter().all(|d| (d - 2.0).abs() < 1e-3), "{:?}", t.spacing_m);
        assert!(t.yaw.iter().all(|y| *y == 0.0));
        // A window sees what the whole line does (to the rounding of the sums).
        let w = Track::of(&line, 10..30).unwrap();
        assert_eq!(w.spacing_m[..], t.spacing_m[10..30]);
        // Heading 2° to starboard of the track: the starboard beams land behind.
        line.pings.heading = vec![2f64.to_radians(); 40];
        let t = Track::of(&line, 0..40).unwrap();
        assert!(t.yaw.iter().all(|y| (y - 2f64.to_radians()).abs() < 1e-6), "{:?}", t.yaw);
        let x = t.along_track_m(5, 0.0, 150.0);
        assert!((x + 150.0 * 2f64.to_radians().sin()).abs() < 1e-3, "{x}");
        line.pings.latitude_deg = None;
        assert_eq!(Track::of(&line, 0..40), None);
    }
}
