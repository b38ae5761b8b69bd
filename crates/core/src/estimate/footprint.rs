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
//! The yaw is the heading less the line's course, from its first ping's position to its
//! last's, not less the course over ground between neighbouring pings: a ship that sways
//! (the simulator's 3 m over 300 s) turns its course over ground by a degree and more while
//! the seafloor stays where it is, and on bedforms of 150 m crossed at 2.5 m/s the local
//! course left σ at 0.006° where the line's gives 0.001–0.004° (seeds 1–5). A streamed line
//! takes its course from the first pass over it, so its windows see the course the whole
//! line does.
//!
//! What the trend cannot hold is terrain inside the motion band: sand waves of 17 m crossed
//! at 2.5 m/s pass every 6.8 s, and the wavelet approximation leaves them whole in the
//! residual. Crests across the track are the same seafloor on both sides of the swath, so at
//! one ping they are nearly symmetric and the odd signature hardly sees them, except that a
//! yawed swath samples them at different places along the track on its two sides (1° puts
//! the beams 176 m out 3 m ahead on one side and behind on the other), and the yaw follows the
//! sea. So the line's own residuals make an along-track profile of the terrain
//! ([`ProfileBuilder`]): every beam's residual under the base, binned by where its footprint
//! lies along the track (in pings: the ping's index plus its along-track offset over the
//! ship's advance, in bins one ping wide), the mean of the port beams and the mean of the
//! starboard beams averaged, so that what is odd across the swath, the misalignment's
//! signature above all, cancels in it. Each beam's trend is then the trend at its footprint
//! plus the profile there less the profile's mean over its ping's footprints
//! ([`profile_shift`]): the profile moves the trend across the swath and leaves each ping's
//! mean alone, which is where heave and the lever arms' induced heave are (on one line they
//! cannot be told from terrain there; reciprocal lines can). What the ping's beams share is
//! kept out of α's slope by centring its signature on each ping instead
//! (estimate/residuals.rs, `centre_on_ping`). On the case above (256 beams over 140°, 64 m,
//! α = 0.975°, seeds 1–5) the errors went from +0.002°, +0.014°, +0.020°, −0.003°, −0.011°
//! at σ 0.012–0.016° to +0.003°, −0.001°, −0.002°, −0.003°, −0.000° at σ 0.004–0.013°.
//! Terrain that varies along the crests as well (rugged relief, crests oblique to the track)
//! is averaged across the swath by the profile, which then holds little of it: what stays is
//! in the error bars (the segments' jackknife, estimate/result.rs).
//!
//! The factorised sums keep their form: the profile is part of the base trend, as the
//! along-track slope term is, so it is in every beam's ε0 and in the trend its basis values
//! divide by, and the engines see nothing new. What it costs is a pass over the beams of a
//! window before the moments (each re-georeferenced under the base and looked up in the
//! trend, as the moments do), the profile's bins added in ping order on one thread, and a
//! mean per ping.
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

/// Along-track offsets of more than this many pings are not binned in the profile, and the
/// beams so far ahead or behind get no profile term: a ping's footprints reach at most this far
/// (64 m deep at 5° of pitch and 1° of yaw, 17 pings of 0.5 m). A window's margin beyond its
/// interior is at least the wavelet's reach and twice this and more (window.rs), so that the
/// pings that feed its interior's bins have the whole line's trend and its profile is the
/// whole line's there.
pub const PROFILE_REACH_PINGS: usize = 32;

/// The line's course: the direction from its first ping's position to its last's.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Course {
    /// Radians clockwise from north.
    pub azimuth: f64,
}

impl Course {
    /// The course from (lat0, lon0) to (lat1, lon1), degrees; None where they are not finite
    /// or the same place.
    pub fn between(lat0: f64, lon0: f64, lat1: f64, lon1: f64) -> Option<Course> {
        let (my, mx) = metres_per_degree(0.5 * (lat0 + lat1));
        let (north, east) = ((lat1 - lat0) * my, (lon1 - lon0) * mx);
        (north.is_finite() && east.is_finite() && north.hypot(east) > 0.0)
            .then(|| Course { azimuth: east.atan2(north) })
    }

    /// The course of `line`, from its first and last pings' positions.
    pub fn of_line(line: &Line) -> Option<Course> {
        let (lat, lon) = (line.pings.latitude_deg.as_ref()?, line.pings.longitude_deg.as_ref()?);
        Course::between(*lat.first()?, *lon.first()?, *lat.last()?, *lon.last()?)
    }
}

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
    /// The heading less the line's course ([`Course`]; where the course over ground between
    /// those pings turns more than [`BEND_DEG`] from it, a bend, less that), radians (0 where
    /// the line's headings are not known, all 0, or where the ship is more than 45° off its
    /// course).
    pub yaw: Vec<f64>,
    /// Whether the ping is on the course (its heading unknown, or within 45° of the course):
    /// where it is not, its beams are not binned in the profile and get no profile term.
    pub on_course: Vec<bool>,
    /// The headings (radians; empty where the line's are not known).
    heading: Vec<f64>,
    /// sin and cos of each ping's yaw, made once: every beam turns by its ping's.
    yaw_sin_cos: Vec<(f64, f64)>,
    /// The course over ground between the ±[`SPACING_RADIUS`] pings around each ping, radians
    /// clockwise from north (NaN where they are at one place).
    local_course: Vec<f64>,
}

/// Where the course over ground around a ping turns more than this from the line's course,
/// the line bends there and the ping's yaw is taken against its course over ground: a line
/// with its run-in turn, or an arc, whose chord is no course. Sway turns the course over
/// ground by a degree or two (3 m over 300 s at 2.5 m/s: 1.4°).
pub const BEND_DEG: f64 = 10.0;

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
        for p in pings.clone() {
            let (a, b) = (p.saturating_sub(SPACING_RADIUS), (p + SPACING_RADIUS).min(n - 1));
            t.spacing_m.push(step[a + 1 - lo..=b - lo].iter().sum::<f64>() / (b - a) as f64);
            t.local_course.push(Course::between(lat[a], lon[a], lat[b], lon[b]).map_or(f64::NAN, |c| c.azimuth));
        }
        if known {
            t.heading = heading[pings].to_vec();
        }
        t.set_course(Course::of_line(line));
        Some(t)
    }

    /// The yaw of every ping against `course` (none: no yaw, every ping on the course).
    pub fn set_course(&mut self, course: Option<Course>) {
        let n = self.spacing_m.len();
        (self.yaw, self.on_course, self.yaw_sin_cos) = (vec![0.0; n], vec![true; n], vec![(0.0, 1.0); n]);
        let Some(course) = course.filter(|_| self.heading.len() == n) else { return };
        let wrapped = |a: f64| crate::geometry::wrap_angle(a, std::f64::consts::TAU);
        for (p, h) in self.heading.iter().enumerate() {
            if !h.is_finite() {
                continue;
            }
            let local = self.local_course.get(p).copied().unwrap_or(f64::NAN);
            let bend = wrapped(local - course.azimuth).abs() > BEND_DEG.to_radians();
            let y = wrapped(h - if bend { local } else { course.azimuth });
            if y.abs() <= std::f64::consts::FRAC_PI_4 {
                self.yaw[p] = y;
                self.yaw_sin_cos[p] = y.sin_cos();
            } else {
                self.on_course[p] = false;
            }
        }
    }

    /// Where a beam `along_m` ahead of ping `p` along the course lies, in pings from it (its
    /// offset over the ship's advance per ping); None for a ship stopped or off its course, or
    /// an offset beyond [`PROFILE_REACH_PINGS`].
    #[inline]
    pub fn offset_pings(&self, p: usize, along_m: f64) -> Option<f64> {
        let spacing = self.spacing_m[p];
        if !(spacing >= MIN_SPACING_M) || !self.on_course[p] {
            return None;
        }
        let a = along_m / spacing;
        (a.abs() <= PROFILE_REACH_PINGS as f64).then_some(a)
    }

    /// The entries of pings `r` of this track.
    pub fn slice(&self, r: std::ops::Range<usize>) -> Track {
        Track {
            spacing_m: self.spacing_m[r.clone()].to_vec(),
            yaw: self.yaw[r.clone()].to_vec(),
            on_course: self.on_course[r.clone()].to_vec(),
            yaw_sin_cos: self.yaw_sin_cos[r.clone()].to_vec(),
            local_course: self.local_course[r.clone()].to_vec(),
            heading: if self.heading.is_empty() { Vec::new() } else { self.heading[r].to_vec() },
        }
    }

    /// The along-track offset of a beam `along_m` ahead and `across_m` to starboard of the
    /// ship at ping `p` (its own frame), in the frame of the track.
    #[inline]
    pub fn along_track_m(&self, p: usize, along_m: f64, across_m: f64) -> f64 {
        let (s, c) = self.yaw_sin_cos[p];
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

/// The along-track profile of a window's residuals, being made: per bin (one ping wide, at
/// `p + ⌊a⌋` for a beam of ping `p` whose footprint lies `a` pings ahead), the weights and
/// weighted residuals of the port and of the starboard beams, each beam shared between its
/// two bins in proportion to how near it lies. Beams are added in ping order, so that a
/// window adds the same beams in the same order into the bins its interior reads as the
/// whole line does.
pub struct ProfileBuilder {
    /// [port weight, port residual, starboard weight, starboard residual] per bin, the first
    /// bin [`PROFILE_REACH_PINGS`] pings before ping 0.
    sums: Vec<[f64; 4]>,
}

impl ProfileBuilder {
    /// A profile over `pings` pings.
    pub fn new(pings: usize) -> ProfileBuilder {
        ProfileBuilder { sums: vec![[0.0; 4]; pings + 2 * PROFILE_REACH_PINGS + 2] }
    }

    /// The bin below a footprint `a` pings ahead of ping `p`, and its share of the next.
    #[inline]
    fn bin(p: usize, a: f64) -> (usize, f64) {
        let whole = a.floor();
        ((p + PROFILE_REACH_PINGS).wrapping_add_signed(whole as isize), a - whole)
    }

    /// Adds a beam of ping `p`, `a` pings ahead along the track ([`Track::offset_pings`]), on
    /// the starboard side or not, with residual `residual_m` (depth less its trend, metres).
    #[inline]
    pub fn add(&mut self, p: usize, a: f64, starboard: bool, residual_m: f64) {
        if !residual_m.is_finite() {
            return;
        }
        let (i, w) = Self::bin(p, a);
        let side = if starboard { 2 } else { 0 };
        for (k, share) in [(i, 1.0 - w), (i + 1, w)] {
            let bin = &mut self.sums[k];
            bin[side] += share;
            bin[side + 1] += share * residual_m;
        }
    }

    /// The profile over `pings` pings of `beams`, each (ping, pings ahead, starboard,
    /// residual) as [`add`](Self::add) takes them, in ping order.
    pub fn of_beams(pings: usize, beams: impl Iterator<Item = (usize, f64, bool, f64)>) -> AlongProfile {
        let mut builder = ProfileBuilder::new(pings);
        for (p, a, starboard, r) in beams {
            builder.add(p, a, starboard, r);
        }
        builder.finish()
    }

    /// The profile: per bin the mean of the port beams' residuals and the starboard beams'
    /// averaged; NaN where a side has none.
    pub fn finish(self) -> AlongProfile {
        let values = self
            .sums
            .iter()
            .map(|[wp, rp, ws, rs]| if *wp > 0.0 && *ws > 0.0 { 0.5 * (rp / wp + rs / ws) } else { f64::NAN })
            .collect();
        AlongProfile { values }
    }
}

/// The terrain along the track that the trend does not hold ([`ProfileBuilder`]), metres.
pub struct AlongProfile {
    values: Vec<f64>,
}

impl AlongProfile {
    /// The profile at a footprint `a` pings ahead of ping `p`: between its two bins, 0 where
    /// either has no value.
    #[inline]
    pub fn at(&self, p: usize, a: f64) -> f64 {
        let (i, w) = ProfileBuilder::bin(p, a);
        let (lo, hi) = (self.values[i], self.values[i + 1]);
        // On a bin (w = 0) the next one does not count, whether it has a value or not.
        let v = if w == 0.0 { lo } else { lo * (1.0 - w) + hi * w };
        if v.is_finite() {
            v
        } else {
            0.0
        }
    }
}

/// What is taken off the profile at every beam of a ping, given the profile at its beams'
/// footprints (`at`): their mean, so that the profile changes the trend across the ping's
/// footprints and not the ping's mean. What a ping's beams share is what heave and the lever
/// arms' induced heave move (the joint model's lever signatures vary across a ping only with
/// each beam's vertical, not at all over a flat seafloor), and on one line terrain cannot be told from them there (reciprocal or crossing
/// lines can); the profile is for what differs across the swath.
pub fn profile_shift(at: impl Iterator<Item = f64>) -> f64 {
    super::residuals::mean_or_zero(at)
}

/// The pings whose beams feed the profile bins that the beams of pings `interior` read:
/// every footprint lies within [`PROFILE_REACH_PINGS`] of its ping.
pub fn profile_feeders(interior: &std::ops::Range<usize>, pings: usize) -> std::ops::Range<usize> {
    let reach = 2 * PROFILE_REACH_PINGS + 2;
    interior.start.saturating_sub(reach)..(interior.end + reach).min(pings)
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
    fn the_profile_holds_what_both_sides_share_and_not_what_they_oppose() {
        // Ten pings; at every ping a beam each side, both footprints 0.25 pings ahead. The
        // terrain rises 1 cm a ping; the signature is +5 cm to starboard, −5 cm to port.
        let mut b = ProfileBuilder::new(10);
        for p in 0..10 {
            let terrain = 0.01 * (p as f64 + 0.25);
            b.add(p, 0.25, true, terrain + 0.05);
            b.add(p, 0.25, false, terrain - 0.05);
        }
        let profile = b.finish();
        for p in 1..9 {
            // At the footprints the profile is the terrain alone.
            let want = 0.01 * (p as f64 + 0.25);
            assert!((profile.at(p, 0.25) - want).abs() < 1e-12, "ping {p}: {}", profile.at(p, 0.25));
        }
        // Where a side has no beam the profile says nothing.
        let mut b = ProfileBuilder::new(4);
        b.add(1, 0.0, true, 0.3);
        let profile = b.finish();
        assert_eq!(profile.at(1, 0.0), 0.0);
        // A residual that is not a number is not added.
        let mut b = ProfileBuilder::new(4);
        b.add(1, 0.0, true, f64::NAN);
        b.add(1, 0.0, true, 0.2);
        b.add(1, 0.0, false, 0.4);
        assert!((b.finish().at(1, 0.0) - 0.3).abs() < 1e-12);
    }

    #[test]
    fn the_profile_reaches_as_far_as_it_bins_and_no_further() {
        let mut t = Track {
            spacing_m: vec![0.5; 4],
            yaw: vec![0.0; 4],
            on_course: vec![true, true, false, true],
            heading: Vec::new(),
            yaw_sin_cos: vec![(0.0, 1.0); 4],
            local_course: vec![0.0; 4],
        };
        assert_eq!(t.offset_pings(0, 3.0), Some(6.0));
        assert_eq!(t.offset_pings(0, 0.5 * PROFILE_REACH_PINGS as f64 + 0.1), None);
        // Off the course, or stopped: no offset.
        assert_eq!(t.offset_pings(2, 1.0), None);
        t.spacing_m[3] = 0.0;
        assert_eq!(t.offset_pings(3, 1.0), None);
        // The pings that feed an interior's bins: within twice the reach, and one more.
        let r = 2 * PROFILE_REACH_PINGS + 2;
        assert_eq!(profile_feeders(&(100..200), 1000), 100 - r..200 + r);
        assert_eq!(profile_feeders(&(10..20), 40), 0..40);
        // Every bin a beam within the reach can land in exists.
        let mut b = ProfileBuilder::new(3);
        b.add(0, -(PROFILE_REACH_PINGS as f64), true, 1.0);
        b.add(2, PROFILE_REACH_PINGS as f64, false, 1.0);
    }

    #[test]
    fn the_yaw_is_taken_against_the_lines_course() {
        // A line due north whose ship sways: its course over ground turns 3° either way, its
        // heading holds north. The yaw is the heading against the line's course: none.
        let (my, mx) = metres_per_degree(30.0);
        let mut line = Line::default();
        // Two whole periods of sway, so that the line ends where its course began.
        let n = 201;
        for i in 0..n {
            line.pings.time_s.push(i as f64);
            line.pings.heading.push(1e-9);
        }
        let sway = |i: usize| 3.0 * (2.0 * std::f64::consts::PI * i as f64 / 100.0).sin();
        line.pings.latitude_deg = Some((0..n).map(|i| 30.0 + 2.0 * i as f64 / my).collect());
        line.pings.longitude_deg = Some((0..n).map(|i| 120.0 + sway(i) / mx).collect());
        let t = Track::of(&line, 0..n).unwrap();
        assert!(t.yaw.iter().all(|y| y.abs() < 1e-6), "{:?}", &t.yaw[..10]);
        // A course given (a streamed line's, from its first pass) is the one taken: 2.9° east
        // of north, within the bend's 10° of the sway's course over ground (at most 5.4°).
        let mut w = Track::of(&line, 50..60).unwrap();
        let course = Course::between(30.0, 120.0, 30.0 + 1.0 / my, 120.0 + 0.05 / mx);
        w.set_course(course);
        assert!(w.yaw.iter().all(|y| (y + 0.05f64.atan2(1.0)).abs() < 1e-3), "{:?}", w.yaw);
        // A heading more than 45° off the course: off the course, no yaw.
        w.heading = vec![60f64.to_radians(); 10];
        w.set_course(course);
        assert!(w.yaw.iter().all(|y| *y == 0.0) && w.on_course.iter().all(|c| !c));
        assert_eq!(Course::between(30.0, 120.0, 30.0, 120.0), None);
    }

    #[test]
    fn where_the_line_bends_the_yaw_is_taken_against_the_course_over_ground() {
        // 100 pings due north, then 100 due east, the ship heading where it goes: the chord
        // runs north-east, 45° off both legs, but no ping is yawed.
        let (my, mx) = metres_per_degree(30.0);
        let mut line = Line::default();
        let (mut lat, mut lon) = (Vec::new(), Vec::new());
        for i in 0..200usize {
            line.pings.time_s.push(i as f64);
            let (north, east) = if i < 100 { (2.0 * i as f64, 0.0) } else { (198.0, 2.0 * (i - 99) as f64) };
            lat.push(30.0 + north / my);
            lon.push(120.0 + east / mx);
            line.pings.heading.push(if i < 100 { 1e-9 } else { std::f64::consts::FRAC_PI_2 });
        }
        (line.pings.latitude_deg, line.pings.longitude_deg) = (Some(lat), Some(lon));
        let t = Track::of(&line, 0..200).unwrap();
        for p in (0..90).chain(110..200) {
            assert!(t.yaw[p].abs() < 1e-3 && t.on_course[p], "ping {p}: yaw {}", t.yaw[p]);
        }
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
