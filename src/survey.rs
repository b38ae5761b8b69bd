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
    pub fn check_shape(&self) -> Result<(), String> {
        let p = self.ping_count();
        let b = self.beam_count();
        let per_ping: [(&str, usize); 4] = [
            ("roll", self.pings.roll.len()),
            ("pitch", self.pings.pitch.len()),
            ("heave_m", self.pings.heave_m.len()),
            ("heading", self.pings.heading.len()),
        ];
        for (name, len) in per_ping {
            if len != p {
                return Err(format!("{name} has {len} values for {p} pings"));
            }
        }
        for (name, v) in [("latitude_deg", &self.pings.latitude_deg), ("longitude_deg", &self.pings.longitude_deg)] {
            if let Some(v) = v {
                if v.len() != p {
                    return Err(format!("{name} has {} values for {p} pings", v.len()));
                }
            }
        }
        if self.ping_offsets.len() != p + 1 {
            return Err(format!("ping_offsets has {} entries for {p} pings", self.ping_offsets.len()));
        }
        if self.ping_offsets.first() != Some(&0) || self.ping_offsets.last() != Some(&b) {
            return Err("ping_offsets do not span the beams".into());
        }
        if self.ping_offsets.windows(2).any(|w| w[1] < w[0]) {
            return Err("ping_offsets decrease".into());
        }
        let per_beam: [(&str, usize); 3] = [
            ("across_m", self.beams.across_m.len()),
            ("depth_m", self.beams.depth_m.len()),
            ("valid", self.beams.valid.len()),
        ];
        for (name, len) in per_beam {
            if len != b {
                return Err(format!("{name} has {len} values for {b} beams"));
            }
        }
        for (name, v) in [("beam_angle_deg", &self.beams.beam_angle_deg), ("travel_time_s", &self.beams.travel_time_s)]
        {
            if let Some(v) = v {
                if v.len() != b {
                    return Err(format!("{name} has {} values for {b} beams", v.len()));
                }
            }
        }
        if self.beams.along_m.len() != b {
            return Err(format!("along_m has {} values for {b} beams", self.beams.along_m.len()));
        }
        Ok(())
    }

    /// Ping rate in Hz from the median interval between pings.
    pub fn ping_rate_hz(&self) -> Option<f64> {
        let t = &self.pings.time_s;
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
}
