//! A survey is lines; a line is pings and their beams, stored as arrays (struct of arrays).
//!
//! Conventions are those of [`crate::geometry`]: angles in radians, roll positive starboard
//! down, pitch positive bow up, heave positive up, depth positive down, across-track positive
//! to starboard, along-track positive forward. Beams of ping `i` are
//! `ping_offsets[i]..ping_offsets[i + 1]` of the beam arrays.

/// Per-ping values, one entry per ping.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Pings {
    /// Time of the ping, seconds from any fixed epoch.
    pub time_s: Vec<f64>,
    /// Roll the sonar applied (the MRU's measurement), radians.
    pub roll: Vec<f64>,
    /// Pitch the sonar applied, radians.
    pub pitch: Vec<f64>,
    /// Heave the sonar applied, at the MRU, metres, positive up.
    pub heave_m: Vec<f64>,
    /// Heading, radians clockwise from north.
    pub heading: Vec<f64>,
    /// Position of the ping, where known.
    pub latitude_deg: Option<Vec<f64>>,
    pub longitude_deg: Option<Vec<f64>>,
}

/// Per-beam values, one entry per beam of every ping.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Beams {
    /// Along-track distance from the transducer, metres, positive forward.
    pub along_m: Vec<f64>,
    /// Across-track distance from the transducer, metres, positive to starboard.
    pub across_m: Vec<f64>,
    /// Depth below the reference (heave and induced heave removed), metres, positive down.
    pub depth_m: Vec<f64>,
    /// False for beams flagged as rejected: never used, never changed.
    pub valid: Vec<bool>,
    /// Beam angle in the transducer frame, degrees, positive to starboard, where known.
    pub beam_angle_deg: Option<Vec<f64>>,
    /// Two-way travel time, seconds, where known.
    pub travel_time_s: Option<Vec<f64>>,
}

/// One survey line: what one sonar recorded in one file.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Line {
    pub name: String,
    /// Lever arm from the MRU to the transducer in the vessel frame (x forward, y starboard,
    /// z down), metres: what the sonar applied for induced heave (eq. 5).
    pub lever_arm_m: [f64; 3],
    /// The MRU heading offset α already applied to this line's attitude and beams, degrees
    /// (GSF's `APPLIED_MRU_HEADING`, the text format's `# applied_mru_heading_deg:`): what a
    /// correction adds to, and what keeps one from being applied twice by accident.
    pub applied_alpha_deg: f64,
    pub pings: Pings,
    /// `ping_offsets.len() == pings + 1`; beams of ping `i` are `ping_offsets[i]..ping_offsets[i+1]`.
    pub ping_offsets: Vec<usize>,
    pub beams: Beams,
}

/// A survey: lines recorded with the same MRU mounting.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Survey {
    pub lines: Vec<Line>,
}

/// How a line's arrays fail to fit together ([`Line::validate_shape`]): an array of the
/// wrong length, or ping offsets that do not divide the beams into pings.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ShapeError {
    /// A per-ping array (`roll`, `heave_m`, `latitude_deg`, …) of another length than the
    /// line's pings.
    #[error("{array} has {values} values for {pings} pings")]
    PerPing { array: &'static str, values: usize, pings: usize },
    /// `ping_offsets` does not hold one entry more than there are pings.
    #[error("ping_offsets has {entries} entries for {pings} pings")]
    OffsetCount { entries: usize, pings: usize },
    /// The offsets do not run from 0 to the number of beams.
    #[error("ping_offsets do not span the beams (they run from {first} to {last}, for {beams} beams)")]
    OffsetSpan { first: usize, last: usize, beams: usize },
    /// Ping `ping + 1` starts before ping `ping`.
    #[error("ping_offsets decrease (after ping {ping})")]
    OffsetsDecrease { ping: usize },
    /// A per-beam array (`depth_m`, `valid`, `travel_time_s`, …) of another length than the
    /// line's beams.
    #[error("{array} has {values} values for {beams} beams")]
    PerBeam { array: &'static str, values: usize, beams: usize },
}

impl Line {
    pub fn ping_count(&self) -> usize {
        self.pings.time_s.len()
    }

    pub fn beam_count(&self) -> usize {
        self.beams.depth_m.len()
    }

    /// The range of beam indices of ping `ping`.
    pub fn beam_range(&self, ping: usize) -> std::ops::Range<usize> {
        self.ping_offsets[ping]..self.ping_offsets[ping + 1]
    }

    pub fn valid_beam_count(&self) -> usize {
        self.beams.valid.iter().filter(|&&v| v).count()
    }

    /// Checks that every array has the length its counts say. Returns the first mismatch.
    pub fn validate_shape(&self) -> Result<(), ShapeError> {
        let p = self.ping_count();
        let b = self.beam_count();
        let per_ping: [(&'static str, Option<usize>); 6] = [
            ("roll", Some(self.pings.roll.len())),
            ("pitch", Some(self.pings.pitch.len())),
            ("heave_m", Some(self.pings.heave_m.len())),
            ("heading", Some(self.pings.heading.len())),
            ("latitude_deg", self.pings.latitude_deg.as_ref().map(Vec::len)),
            ("longitude_deg", self.pings.longitude_deg.as_ref().map(Vec::len)),
        ];
        if let Some((array, Some(values))) = per_ping.into_iter().find(|&(_, len)| len.is_some_and(|n| n != p)) {
            return Err(ShapeError::PerPing { array, values, pings: p });
        }
        if self.ping_offsets.len() != p + 1 {
            return Err(ShapeError::OffsetCount { entries: self.ping_offsets.len(), pings: p });
        }
        let (first, last) = (self.ping_offsets[0], self.ping_offsets[p]);
        if first != 0 || last != b {
            return Err(ShapeError::OffsetSpan { first, last, beams: b });
        }
        if let Some(ping) = self.ping_offsets.windows(2).position(|w| w[1] < w[0]) {
            return Err(ShapeError::OffsetsDecrease { ping });
        }
        let per_beam: [(&'static str, Option<usize>); 6] = [
            ("across_m", Some(self.beams.across_m.len())),
            ("depth_m", Some(self.beams.depth_m.len())),
            ("valid", Some(self.beams.valid.len())),
            ("beam_angle_deg", self.beams.beam_angle_deg.as_ref().map(Vec::len)),
            ("travel_time_s", self.beams.travel_time_s.as_ref().map(Vec::len)),
            ("along_m", Some(self.beams.along_m.len())),
        ];
        if let Some((array, Some(values))) = per_beam.into_iter().find(|&(_, len)| len.is_some_and(|n| n != b)) {
            return Err(ShapeError::PerBeam { array, values, beams: b });
        }
        Ok(())
    }

    /// A copy of pings `pings` (with their beams) as a line of its own: same name and lever arm.
    pub fn ping_slice(&self, pings: std::ops::Range<usize>) -> Line {
        let (b0, b1) = (self.ping_offsets[pings.start], self.ping_offsets[pings.end]);
        let per_ping = |v: &Vec<f64>| v[pings.clone()].to_vec();
        let per_beam = |v: &Vec<f64>| v[b0..b1].to_vec();
        Line {
            name: self.name.clone(),
            lever_arm_m: self.lever_arm_m,
            applied_alpha_deg: self.applied_alpha_deg,
            pings: Pings {
                time_s: per_ping(&self.pings.time_s),
                roll: per_ping(&self.pings.roll),
                pitch: per_ping(&self.pings.pitch),
                heave_m: per_ping(&self.pings.heave_m),
                heading: per_ping(&self.pings.heading),
                latitude_deg: self.pings.latitude_deg.as_ref().map(per_ping),
                longitude_deg: self.pings.longitude_deg.as_ref().map(per_ping),
            },
            ping_offsets: self.ping_offsets[pings.start..=pings.end].iter().map(|o| o - b0).collect(),
            beams: Beams {
                along_m: per_beam(&self.beams.along_m),
                across_m: per_beam(&self.beams.across_m),
                depth_m: per_beam(&self.beams.depth_m),
                valid: self.beams.valid[b0..b1].to_vec(),
                beam_angle_deg: self.beams.beam_angle_deg.as_ref().map(per_beam),
                travel_time_s: self.beams.travel_time_s.as_ref().map(per_beam),
            },
        }
    }

    /// Appends the pings of `other` (a later piece of the same line). An optional array
    /// stays only where both have it.
    pub fn append(&mut self, other: &Line) {
        fn both(a: &mut Option<Vec<f64>>, b: &Option<Vec<f64>>) {
            match (a.as_mut(), b) {
                (Some(a), Some(b)) => a.extend_from_slice(b),
                _ => *a = None,
            }
        }
        let empty = self.ping_count() == 0;
        let base = self.beam_count();
        let (p, o) = (&mut self.pings, &other.pings);
        p.time_s.extend_from_slice(&o.time_s);
        p.roll.extend_from_slice(&o.roll);
        p.pitch.extend_from_slice(&o.pitch);
        p.heave_m.extend_from_slice(&o.heave_m);
        p.heading.extend_from_slice(&o.heading);
        if empty {
            p.latitude_deg = o.latitude_deg.clone();
            p.longitude_deg = o.longitude_deg.clone();
        } else {
            both(&mut p.latitude_deg, &o.latitude_deg);
            both(&mut p.longitude_deg, &o.longitude_deg);
        }
        if self.ping_offsets.is_empty() {
            self.ping_offsets.push(0);
        }
        self.ping_offsets.extend(other.ping_offsets.iter().skip(1).map(|x| x + base));
        let (b, o) = (&mut self.beams, &other.beams);
        b.along_m.extend_from_slice(&o.along_m);
        b.across_m.extend_from_slice(&o.across_m);
        b.depth_m.extend_from_slice(&o.depth_m);
        b.valid.extend_from_slice(&o.valid);
        if empty {
            b.beam_angle_deg = o.beam_angle_deg.clone();
            b.travel_time_s = o.travel_time_s.clone();
        } else {
            both(&mut b.beam_angle_deg, &o.beam_angle_deg);
            both(&mut b.travel_time_s, &o.travel_time_s);
        }
    }

    /// Removes the first `n` pings (and their beams) in place: the line then holds pings
    /// `n..`, in the allocations it had, which later appends fill again (a buffer that is
    /// read from the front and filled at the back maps no fresh memory).
    pub fn drop_first_pings(&mut self, n: usize) {
        let n = n.min(self.ping_count());
        let b0 = self.ping_offsets.get(n).copied().unwrap_or(0);
        let p = &mut self.pings;
        for v in [&mut p.time_s, &mut p.roll, &mut p.pitch, &mut p.heave_m, &mut p.heading] {
            v.drain(..n);
        }
        for v in [p.latitude_deg.as_mut(), p.longitude_deg.as_mut()].into_iter().flatten() {
            v.drain(..n);
        }
        if !self.ping_offsets.is_empty() {
            self.ping_offsets.drain(..n);
            self.ping_offsets.iter_mut().for_each(|o| *o -= b0);
        }
        let b = &mut self.beams;
        for v in [&mut b.along_m, &mut b.across_m, &mut b.depth_m] {
            v.drain(..b0);
        }
        b.valid.drain(..b0);
        for v in [b.beam_angle_deg.as_mut(), b.travel_time_s.as_mut()].into_iter().flatten() {
            v.drain(..b0);
        }
    }

    /// Ping rate in Hz from the median interval between pings.
    pub fn ping_rate_hz(&self) -> Option<f64> {
        ping_rate_hz(&self.pings.time_s)
    }
}

/// Ping rate in Hz from the median positive interval between ping times `t`.
pub fn ping_rate_hz(t: &[f64]) -> Option<f64> {
    if t.len() < 2 {
        return None;
    }
    let mut dt: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).filter(|d| *d > 0.0).collect();
    if dt.is_empty() {
        return None;
    }
    dt.sort_by(f64::total_cmp);
    Some(1.0 / dt[dt.len() / 2])
}

/// A recorded series of vessel motion: times from its start, roll and pitch in radians, heave
/// in metres positive up.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct MotionRecord {
    pub time_s: Vec<f64>,
    pub roll: Vec<f64>,
    pub pitch: Vec<f64>,
    pub heave_m: Vec<f64>,
}

impl MotionRecord {
    pub fn duration_s(&self) -> f64 {
        match (self.time_s.first(), self.time_s.last()) {
            (Some(a), Some(b)) => b - a,
            _ => 0.0,
        }
    }

    /// (roll, pitch, heave) at `t` seconds from the start, interpolated linearly between
    /// samples (times must increase); held at the first or last sample outside the series.
    pub fn at(&self, t: f64) -> (f64, f64, f64) {
        let ts = &self.time_s;
        if ts.is_empty() {
            return (0.0, 0.0, 0.0);
        }
        let t = t + ts[0];
        let k = ts.partition_point(|&x| x <= t);
        if k == 0 || k == ts.len() {
            let i = if k == 0 { 0 } else { ts.len() - 1 };
            return (self.roll[i], self.pitch[i], self.heave_m[i]);
        }
        let (a, b) = (k - 1, k);
        let w = (t - ts[a]) / (ts[b] - ts[a]);
        let lerp = |x: &[f64]| x[a] + w * (x[b] - x[a]);
        (lerp(&self.roll), lerp(&self.pitch), lerp(&self.heave_m))
    }
}

#[cfg(test)]
mod tests {
    use super::ShapeError;
    use crate::sim::{simulate, SimConfig};

    /// Each mismatch is named by the array and the counts, as the messages always said.
    #[test]
    fn a_shape_error_names_the_array_and_the_counts() {
        let line = simulate(&SimConfig { pings: 4, beams: 3, ..Default::default() }).recorded;
        let mut short = line.clone();
        short.pings.pitch.pop();
        let e = short.validate_shape().unwrap_err();
        assert_eq!(e, ShapeError::PerPing { array: "pitch", values: 3, pings: 4 });
        assert_eq!(e.to_string(), "pitch has 3 values for 4 pings");
        let mut long = line.clone();
        long.beams.travel_time_s = Some(vec![0.1; 13]);
        assert_eq!(long.validate_shape(), Err(ShapeError::PerBeam { array: "travel_time_s", values: 13, beams: 12 }));
        let mut back = line.clone();
        back.ping_offsets.swap(1, 2);
        assert_eq!(back.validate_shape(), Err(ShapeError::OffsetsDecrease { ping: 1 }));
        let mut cut = line;
        cut.ping_offsets[4] = 11;
        let e = cut.validate_shape().unwrap_err();
        assert_eq!(e.to_string(), "ping_offsets do not span the beams (they run from 0 to 11, for 12 beams)");
    }

    /// A buffer read from the front and filled at the back holds the line's pings after
    /// those dropped, with every per-ping and per-beam array, the optional ones included.
    #[test]
    fn pings_dropped_from_the_front_leave_the_rest_of_the_line() {
        let mut line = simulate(&SimConfig { pings: 40, beams: 7, ..Default::default() }).recorded;
        line.beams.travel_time_s = Some((0..line.beam_count()).map(|j| j as f64 * 1e-3).collect());
        line.beams.beam_angle_deg = Some((0..line.beam_count()).map(|j| j as f64).collect());
        line.pings.latitude_deg = Some((0..40).map(|p| 50.0 + p as f64 * 1e-4).collect());
        line.pings.longitude_deg = Some((0..40).map(|p| -4.0 - p as f64 * 1e-4).collect());
        let mut buffer = line.clone();
        buffer.drop_first_pings(0);
        assert_eq!(buffer, line);
        let mut dropped = 0;
        for n in [1, 6, 20] {
            buffer.drop_first_pings(n);
            dropped += n;
            assert_eq!(buffer, line.ping_slice(dropped..40), "after dropping {dropped} pings");
            buffer.validate_shape().unwrap();
        }
        buffer.append(&line.ping_slice(0..3));
        let mut expected = line.ping_slice(dropped..40);
        expected.append(&line.ping_slice(0..3));
        assert_eq!(buffer, expected, "an append after the drops");
        buffer.drop_first_pings(100);
        assert_eq!((buffer.ping_count(), buffer.beam_count()), (0, 0));
    }

    #[test]
    fn slices_appended_in_order_are_the_line() {
        let line = simulate(&SimConfig { pings: 50, beams: 9, ..Default::default() }).recorded;
        let mut whole = line.ping_slice(0..0);
        for r in [0..7, 7..8, 8..31, 31..50] {
            whole.append(&line.ping_slice(r));
        }
        assert_eq!(whole, line);
        let piece = line.ping_slice(10..20);
        assert_eq!(piece.ping_count(), 10);
        assert_eq!(piece.beam_count(), 90);
        assert_eq!(piece.beams.depth_m[..], line.beams.depth_m[90..180]);
        piece.validate_shape().unwrap();
    }
}
