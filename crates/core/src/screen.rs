//! Impossible values set aside before anything is fitted.
//!
//! One beam at depth 0, one across-track distance of 1e308 m or one ping header whose pitch
//! holds the largest value of its 2-byte GSF field (327.67°) used to ruin a whole line: the
//! trend and the slope are least squares, and a single value a million times the noise steers
//! both. Real files hold such spikes and fill values. So every beam and every ping is checked
//! where its transducer vector is made (`LineGeometry`, the one place every estimate passes
//! through), against limits no real sounding reaches:
//!
//! - a ping whose roll or pitch is beyond ±90°, or whose heave is beyond ±50 m, or any of them
//!   not finite: all its beams are set aside, and its attitude is replaced by its neighbour's
//!   so that the attitude spectra (the wavelet level, the bootstrap's block) do not see it;
//! - a beam whose depth is not positive;
//! - a beam farther across or along than [`REACH_PER_DEPTH`] times its ping's median depth
//!   (beyond 86° from the vertical) plus [`REACH_MARGIN_M`];
//! - a beam deeper than [`DEPTH_RATIO`] times its ping's median depth, or shallower than that
//!   median over [`DEPTH_RATIO`]: no seafloor changes fivefold within one swath's footprint;
//! - a beam that stands out of what its four nearest beams in the ping predict by more than
//!   [`SPIKE_SIGMAS`] robust standard deviations of the ping's such differences, and more than
//!   8 × [`SPIKE_FLOOR_PER_DEPTH`] of its median depth ([`depth_spikes`]): a range spike.
//!
//! What is set aside is counted by reason and the first few are named (line, ping, beam,
//! field, value) in the estimate's warnings. Beams flagged as rejected in the file are not
//! counted: they were never used.

use serde::{Deserialize, Serialize};

/// Roll and pitch beyond this are not a ship's attitude, degrees.
pub const MAX_ATTITUDE_DEG: f64 = 90.0;
/// Heave beyond this is not a ship's heave, metres.
pub const MAX_HEAVE_M: f64 = 50.0;
/// A beam's across- or along-track distance may reach this many times its ping's median
/// depth (tan 86° ≈ 14.3).
pub const REACH_PER_DEPTH: f64 = 15.0;
/// Added to the reach, so that a very shallow ping keeps its outer beams, metres.
pub const REACH_MARGIN_M: f64 = 10.0;
/// A beam's depth may be at most this many times its ping's median depth, and at least that
/// median over it.
pub const DEPTH_RATIO: f64 = 5.0;
/// How many set-aside values are named in the warning.
pub const EXAMPLES: usize = 5;

/// What was set aside in a line (or a piece of it), by reason.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Screened {
    /// Beams whose depth is zero or negative.
    pub depth_not_positive: usize,
    /// Beams deeper or shallower than [`DEPTH_RATIO`] against their ping's median depth.
    pub depth_beyond_ping: usize,
    /// Beams farther across or along than the ping's depth lets a beam reach.
    pub beyond_reach: usize,
    /// Beams standing out of what their neighbours in the ping predict by more than
    /// [`SPIKE_SIGMAS`] robust standard deviations of the ping's such differences.
    #[serde(default)]
    pub depth_spikes: usize,
    /// Pings with an impossible roll, pitch or heave.
    pub pings_bad_attitude: usize,
    /// The beams of those pings (that the file did not flag already).
    pub beams_of_bad_pings: usize,
    /// The first few values set aside, each naming its ping, beam and field.
    pub examples: Vec<SetAside>,
}

/// One value set aside: the line's ping (0-based, in file order) and what was wrong.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SetAside {
    pub ping: usize,
    /// The beam (0-based within its ping), where a beam was set aside rather than its ping.
    pub beam: Option<usize>,
    pub what: String,
}

impl std::fmt::Display for SetAside {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.beam {
            Some(b) => write!(f, "ping {} beam {b}: {}", self.ping, self.what),
            None => write!(f, "ping {}: {}", self.ping, self.what),
        }
    }
}

impl Screened {
    /// Beams set aside, for every reason.
    pub fn beams(&self) -> usize {
        self.depth_not_positive
            + self.depth_beyond_ping
            + self.depth_spikes
            + self.beyond_reach
            + self.beams_of_bad_pings
    }

    pub fn is_empty(&self) -> bool {
        self.beams() == 0 && self.pings_bad_attitude == 0
    }

    /// Adds the counts of the next piece of the line, whose first ping is the line's
    /// `first_ping` (its examples after these).
    pub fn merge(&mut self, o: &Screened, first_ping: usize) {
        self.depth_not_positive += o.depth_not_positive;
        self.depth_beyond_ping += o.depth_beyond_ping;
        self.depth_spikes += o.depth_spikes;
        self.beyond_reach += o.beyond_reach;
        self.pings_bad_attitude += o.pings_bad_attitude;
        self.beams_of_bad_pings += o.beams_of_bad_pings;
        for e in &o.examples {
            if self.examples.len() < EXAMPLES {
                self.examples.push(SetAside { ping: e.ping + first_ping, ..e.clone() });
            }
        }
    }

    /// Counts beam `beam` of `ping` (depth `depth_m`, where its neighbours predict
    /// `predicted_m`) as a range spike.
    pub fn spike(&mut self, ping: usize, beam: usize, depth_m: f64, predicted_m: f64) {
        self.depth_spikes += 1;
        self.example(ping, Some(beam), || {
            format!("depth {} m where its neighbours give {} m", short(depth_m), short(predicted_m))
        });
    }

    fn example(&mut self, ping: usize, beam: Option<usize>, what: impl FnOnce() -> String) {
        if self.examples.len() < EXAMPLES {
            self.examples.push(SetAside { ping, beam, what: what() });
        }
    }

    /// One sentence for a warning about line `line`, or None when nothing was set aside.
    pub fn describe(&self, line: &str) -> Option<String> {
        if self.is_empty() {
            return None;
        }
        let mut parts = Vec::new();
        let mut count = |n: usize, one: &str, many: &str, what: &str| {
            if n > 0 {
                parts.push(format!("{n} {} {what}", if n == 1 { one } else { many }));
            }
        };
        count(self.pings_bad_attitude, "ping", "pings", "with an impossible roll, pitch or heave (all its beams)");
        count(self.depth_not_positive, "beam", "beams", "with a depth ≤ 0");
        count(self.depth_beyond_ping, "beam", "beams", "more than 5× off its ping's median depth");
        count(self.beyond_reach, "beam", "beams", "beyond the swath's reach");
        count(self.depth_spikes, "beam", "beams", "standing out of their neighbours (range spikes)");
        Some(format!(
            "{line}: set aside {} ({})",
            parts.join(", "),
            self.examples.iter().map(|e| e.to_string()).collect::<Vec<_>>().join("; ")
        ))
    }

    /// Checks a ping's attitude (radians, metres); false where it is impossible.
    pub fn check_ping(&mut self, ping: usize, roll: f64, pitch: f64, heave_m: f64) -> bool {
        let limit = MAX_ATTITUDE_DEG.to_radians();
        let bad = if !(roll.abs() <= limit) {
            Some(("roll", roll.to_degrees(), "°"))
        } else if !(pitch.abs() <= limit) {
            Some(("pitch", pitch.to_degrees(), "°"))
        } else if !(heave_m.abs() <= MAX_HEAVE_M) {
            Some(("heave", heave_m, " m"))
        } else {
            None
        };
        match bad {
            None => true,
            Some((field, value, unit)) => {
                self.pings_bad_attitude += 1;
                self.example(ping, None, || format!("{field} {}{unit}", short(value)));
                false
            }
        }
    }

    /// Checks a beam (recorded along, across, depth, metres) of a ping whose median depth is
    /// `median_depth_m`; true where it may be used.
    pub fn check_beam(
        &mut self,
        ping: usize,
        beam: usize,
        along_m: f64,
        across_m: f64,
        depth_m: f64,
        median_depth_m: f64,
    ) -> bool {
        match fault(along_m, across_m, depth_m, median_depth_m) {
            None => true,
            Some(Fault::NotPositive) => {
                self.depth_not_positive += 1;
                self.example(ping, Some(beam), || format!("depth {} m", short(depth_m)));
                false
            }
            Some(Fault::BeyondReach(reach)) => {
                self.beyond_reach += 1;
                let (field, value) =
                    if across_m.abs() <= reach { ("along-track", along_m) } else { ("across-track", across_m) };
                self.example(ping, Some(beam), || {
                    format!("{field} {} m where the ping reaches {} m", short(value), short(reach))
                });
                false
            }
            Some(Fault::DepthBeyondPing) => {
                self.depth_beyond_ping += 1;
                self.example(ping, Some(beam), || {
                    format!("depth {} m where the ping's median is {} m", short(depth_m), short(median_depth_m))
                });
                false
            }
        }
    }
}

/// Why a beam cannot be a sounding.
enum Fault {
    NotPositive,
    /// Beyond the reach (metres) across or along.
    BeyondReach(f64),
    DepthBeyondPing,
}

fn fault(along_m: f64, across_m: f64, depth_m: f64, median_depth_m: f64) -> Option<Fault> {
    if !(depth_m > 0.0) {
        return Some(Fault::NotPositive);
    }
    if !median_depth_m.is_finite() {
        return None;
    }
    let reach = REACH_PER_DEPTH * median_depth_m + REACH_MARGIN_M;
    if !(across_m.abs() <= reach && along_m.abs() <= reach) {
        return Some(Fault::BeyondReach(reach));
    }
    if !(depth_m <= DEPTH_RATIO * median_depth_m && depth_m * DEPTH_RATIO >= median_depth_m) {
        return Some(Fault::DepthBeyondPing);
    }
    None
}

/// Whether [`Screened::check_beam`] would keep the beam (without counting it): the beams a
/// spike is judged among.
pub fn possible(along_m: f64, across_m: f64, depth_m: f64, median_depth_m: f64) -> bool {
    fault(along_m, across_m, depth_m, median_depth_m).is_none()
}

/// The median of the positive, finite depths among `depths` (`scratch` is reused), NaN where
/// there is none.
pub fn median_depth_m(depths: impl Iterator<Item = f64>, scratch: &mut Vec<f64>) -> f64 {
    scratch.clear();
    scratch.extend(depths.filter(|d| *d > 0.0 && d.is_finite()));
    if scratch.is_empty() {
        return f64::NAN;
    }
    let mid = scratch.len() / 2;
    let (_, m, _) = scratch.select_nth_unstable_by(mid, f64::total_cmp);
    *m
}

/// A value for a message: at most 12 significant characters.
fn short(x: f64) -> String {
    if x.is_finite() && x.abs() < 1e6 {
        let s = format!("{x:.3}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        format!("{x:.3e}")
    }
}

/// For each ping whose attitude failed [`Screened::check_ping`] (`bad`), the roll and pitch of
/// the nearest earlier good ping (or the first good one after it), so that the attitude
/// series the spectra are taken of carries no spike; unchanged where every ping is bad.
pub fn bridge_bad_pings(roll_pitch: &mut [(f64, f64)], bad: &[bool]) {
    let Some(first_good) = bad.iter().position(|b| !b) else { return };
    let mut last = roll_pitch[first_good];
    for (v, &b) in roll_pitch.iter_mut().zip(bad) {
        if b {
            *v = last;
        } else {
            last = *v;
        }
    }
}

/// A beam's depth may stand this many robust standard deviations (1.4826·MAD of the ping's
/// beams' differences from what their neighbours predict) out of that prediction.
pub const SPIKE_SIGMAS: f64 = 8.0;
/// The robust standard deviation is taken at least this share of the ping's median depth, so
/// that a very smooth ping does not call its noise or its relief spikes: a spike must stand
/// out by 3.2% of the depth, the smallest the simulator's (5–30% of the range) do.
pub const SPIKE_FLOOR_PER_DEPTH: f64 = 0.004;

/// Range spikes in one ping: `beams` its valid beams' (across-track, depth) in metres, in
/// beam order; for each, what its neighbours predict where it stands out of that prediction
/// by more than [`SPIKE_SIGMAS`] robust standard deviations, else None. The prediction is the
/// median of the six lines through pairs of its four nearest beams (two a side where there
/// are), evaluated at its across-track position: exact on a plane seafloor, at the swath's
/// edges too, where a plain median of one side's beams is off by the slope times the beams'
/// spacing and set real edge beams aside; a spike among the four moves only the three lines
/// through it. A spike (multipath, a fish) moves a footprint along its ray by 5–30% of the
/// range; left in, it steers the trend (1% of beams spiked biased the joint model's roll
/// scale by 6–8 standard errors, through the trend: setting them aside from the sums alone
/// did not remove it).
pub fn depth_spikes(beams: &[(f64, f64)], median_depth_m: f64) -> Vec<Option<f64>> {
    let n = beams.len();
    if n < 7 || !(median_depth_m > 0.0) {
        return vec![None; n];
    }
    let none = vec![false; n];
    let mut predicted: Vec<f64> = (0..n).map(|j| predicted_depth(beams, j, &none)).collect();
    let mut dev: Vec<f64> = beams.iter().zip(&predicted).map(|(b, m)| (b.1 - m).abs()).collect();
    let mut spread: Vec<f64> = dev.iter().copied().filter(|d| d.is_finite()).collect();
    if spread.is_empty() {
        return vec![None; n];
    }
    let k = spread.len() / 2;
    let mad = *spread.select_nth_unstable_by(k, f64::total_cmp).1;
    let limit = SPIKE_SIGMAS * (1.4826 * mad).max(SPIKE_FLOOR_PER_DEPTH * median_depth_m);
    // The largest spike first: set aside, its neighbours judged again without it (a large
    // spike moves their predictions too), until no beam stands out; at most a quarter of the
    // ping.
    let mut excluded = vec![false; n];
    let mut out = vec![None; n];
    for _ in 0..n / 4 {
        let Some(j) = (0..n).filter(|&i| !excluded[i] && dev[i].is_finite()).max_by(|&a, &b| dev[a].total_cmp(&dev[b]))
        else {
            break;
        };
        if !(dev[j] > limit) {
            break;
        }
        excluded[j] = true;
        out[j] = Some(predicted[j]);
        for i in j.saturating_sub(8)..(j + 9).min(n) {
            if !excluded[i] {
                predicted[i] = predicted_depth(beams, i, &excluded);
                dev[i] = (beams[i].1 - predicted[i]).abs();
            }
        }
    }
    out
}

/// What the four nearest beams of beam `j` not `excluded` (two a side where there are)
/// predict of its depth: the median of the six lines through pairs of them, at its
/// across-track position. (Fixed-size arrays: it runs for every beam of every line.)
fn predicted_depth(beams: &[(f64, f64)], j: usize, excluded: &[bool]) -> f64 {
    let (mut left, mut right) = ([0usize; 4], [0usize; 4]);
    let (mut nl, mut nr) = (0, 0);
    let mut i = j;
    while i > 0 && nl < 4 {
        i -= 1;
        if !excluded[i] {
            left[nl] = i;
            nl += 1;
        }
    }
    for i in j + 1..beams.len() {
        if nr == 4 {
            break;
        }
        if !excluded[i] {
            right[nr] = i;
            nr += 1;
        }
    }
    let (mut l, mut r) = (nl.min(2), nr.min(2));
    while l + r < 4 && (l < nl || r < nr) {
        if l < nl {
            l += 1;
        } else {
            r += 1;
        }
    }
    let mut near = [(0.0, 0.0); 4];
    let mut m = 0;
    for &k in left[..l].iter().chain(&right[..r]) {
        near[m] = beams[k];
        m += 1;
    }
    let x = beams[j].0;
    let mut lines = [0.0f64; 6];
    let mut k = 0;
    for a in 0..m {
        for b in a + 1..m {
            let ((xa, za), (xb, zb)) = (near[a], near[b]);
            if xb != xa {
                lines[k] = za + (zb - za) * (x - xa) / (xb - xa);
                k += 1;
            }
        }
    }
    let lines = &mut lines[..k];
    lines.sort_unstable_by(f64::total_cmp);
    match k {
        0 => f64::NAN,
        k if k % 2 == 0 => 0.5 * (lines[k / 2 - 1] + lines[k / 2]),
        k => lines[k / 2],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A ping's profile: 128 equiangular beams over ±70° (the spacing grows to the edges) on a
    /// 10% across slope with sand-wave relief and deterministic noise of 0.1 m, 50 m deep.
    fn profile() -> Vec<(f64, f64)> {
        (0..128)
            .map(|j| {
                let x = 50.0 * (-70.0f64 + 140.0 * j as f64 / 127.0).to_radians().tan();
                let noise = (((j * 37) % 17) as f64 / 17.0 - 0.5) * 0.1;
                (x, 50.0 + 0.1 * x + 0.5 * (x / 8.0).sin() + noise)
            })
            .collect()
    }

    #[test]
    fn range_spikes_stand_out_of_their_neighbours_and_terrain_does_not() {
        let clean = profile();
        let none = |p: &[(f64, f64)]| depth_spikes(p, 50.0).iter().all(|s| s.is_none());
        assert!(none(&clean), "a sloping, rippled ping has no spike");
        let mut spiky = clean.clone();
        // 5% deeper in the middle, 8% shallower at the very edge, 30% deeper next to the edge.
        for (j, f) in [(60, 1.05), (0, 0.92), (126, 1.30)] {
            spiky[j].1 *= f;
        }
        let found: Vec<usize> =
            depth_spikes(&spiky, 50.0).iter().enumerate().filter_map(|(j, s)| s.map(|_| j)).collect();
        assert_eq!(found, vec![0, 60, 126]);
        // Too few beams to judge: nothing.
        assert!(none(&spiky[..6]));
    }

    #[test]
    fn every_reason_is_counted_and_named() {
        let mut s = Screened::default();
        let m = 75.0;
        assert!(s.check_beam(3, 0, 1.0, 100.0, 75.0, m));
        assert!(!s.check_beam(3, 1, 1.0, 100.0, 0.0, m));
        assert!(!s.check_beam(3, 2, 1.0, 100.0, -5.0, m));
        assert!(!s.check_beam(4, 7, 1.0, 1e308, 75.0, m));
        assert!(!s.check_beam(4, 8, 1.0, 10.0, 1e4, m));
        assert!(!s.check_beam(4, 9, 1.0, 10.0, 0.001, m));
        assert!(!s.check_ping(5, 0.0, 327.67f64.to_radians(), 0.0));
        assert!(!s.check_ping(6, f64::NAN, 0.0, 0.0));
        assert!(s.check_ping(7, 0.1, -0.1, 1.0));
        assert_eq!((s.depth_not_positive, s.beyond_reach, s.depth_beyond_ping, s.pings_bad_attitude), (2, 1, 2, 2));
        assert_eq!(s.examples.len(), EXAMPLES);
        assert_eq!(s.examples[0].to_string(), "ping 3 beam 1: depth 0 m");
        assert!(s.examples[2].to_string().contains("across-track 1.000e308 m"), "{}", s.examples[2]);
        let mut line = Screened::default();
        line.merge(&s, 100);
        assert_eq!(line.examples[0].to_string(), "ping 103 beam 1: depth 0 m");
        let text = s.describe("a.gsf").unwrap();
        assert!(text.starts_with("a.gsf: set aside 2 pings with"), "{text}");
    }

    #[test]
    fn the_limits_keep_a_wide_shallow_swath() {
        // 150° over 2 m of water: the outer beams reach 7.5 m, well within 15·2 + 10 m.
        let mut s = Screened::default();
        assert!(s.check_beam(0, 0, 0.0, 2.0 * 75f64.to_radians().tan(), 2.0, 2.0));
        assert!(s.is_empty());
    }

    #[test]
    fn the_median_ignores_what_cannot_be_a_depth() {
        let mut scratch = Vec::new();
        assert_eq!(median_depth_m([75.0, 0.0, -5.0, 76.0, 74.0, f64::NAN].into_iter(), &mut scratch), 75.0);
        assert!(median_depth_m([0.0].into_iter(), &mut scratch).is_nan());
    }

    #[test]
    fn bad_pings_take_their_neighbours_attitude() {
        let mut rp = vec![(9.0, 9.0), (0.1, 0.2), (5.7, 5.7), (0.3, 0.4)];
        bridge_bad_pings(&mut rp, &[true, false, true, false]);
        assert_eq!(rp, vec![(0.1, 0.2), (0.1, 0.2), (0.1, 0.2), (0.3, 0.4)]);
    }
}
