//! Frames, sign conventions and the beam geometry of Yang et al. (2010), written down once.
//!
//! Vessel frame: x forward, y starboard, z down (right-handed). Roll r is positive when the
//! starboard side goes down (port up), pitch p positive bow up, heading clockwise from north.
//! Heave is positive up (the paper's convention; GSF stores it positive down and the I/O layer
//! converts). Depth is positive down. All angles are radians unless a name says `_deg`.
//!
//! Attitude rotation (Tate–Bryant): R(h, p, r) = Rz(h)·Ry(p)·Rx(r) takes a vessel-frame vector
//! to the local level frame (north, east, down). A beam's along/across/depth lives in the
//! heading-aligned level frame, so only A(p, r) = Ry(p)·Rx(r) enters here.
//!
//! Misalignment: the MRU's axes are the vessel's turned by α about z, R_mru = R_vessel·Rz(α);
//! it reports the roll and pitch of R_mru. The heading the sonar uses comes from its own
//! heading sensor, so α enters the beams through roll and pitch only. The roll and pitch of
//! R·Rz(α) depend on the last row of R alone, which does not involve heading: the two
//! directions of the exact model below are exact for any heading.

use nalgebra::{Matrix3, Rotation3, Vector3};

/// Roll and pitch, radians.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RollPitch {
    pub roll: f64,
    pub pitch: f64,
}

impl RollPitch {
    pub fn new(roll: f64, pitch: f64) -> Self {
        Self { roll, pitch }
    }
    pub fn from_deg(roll_deg: f64, pitch_deg: f64) -> Self {
        Self::new(roll_deg.to_radians(), pitch_deg.to_radians())
    }
}

/// An angle into (−turn/2, turn/2], `turn` the full turn in its unit (360 for degrees, 2π
/// for radians): headings and courses compared across north.
pub fn wrap_angle(a: f64, turn: f64) -> f64 {
    let w = a.rem_euclid(turn);
    if w > turn / 2.0 {
        w - turn
    } else {
        w
    }
}

/// A(p, r) = Ry(p)·Rx(r): vessel frame to the heading-aligned level frame (eq. 6 without R3).
pub fn level_rotation(att: RollPitch) -> Matrix3<f64> {
    let ry = Rotation3::from_axis_angle(&Vector3::y_axis(), att.pitch);
    let rx = Rotation3::from_axis_angle(&Vector3::x_axis(), att.roll);
    (ry * rx).into_inner()
}

/// Roll and pitch of a rotation matrix (Tate–Bryant, from its last row).
fn roll_pitch_of_last_row(m20: f64, m21: f64, m22: f64) -> RollPitch {
    RollPitch { roll: m21.atan2(m22), pitch: (-m20).clamp(-1.0, 1.0).asin() }
}

/// Exact model, vessel → MRU: the roll and pitch an MRU turned by `alpha` about z measures
/// when the vessel has attitude `vessel` (R_mru = R_vessel·Rz(α)).
pub fn mru_from_vessel(vessel: RollPitch, alpha: f64) -> RollPitch {
    let m = level_rotation(vessel) * Rotation3::from_axis_angle(&Vector3::z_axis(), alpha);
    roll_pitch_of_last_row(m[(2, 0)], m[(2, 1)], m[(2, 2)])
}

/// Exact model, MRU → vessel: the vessel's roll and pitch from the MRU's measurement when the
/// MRU is turned by `alpha` (R_vessel = R_mru·Rz(−α)).
pub fn vessel_from_mru(measured: RollPitch, alpha: f64) -> RollPitch {
    vessel_from_mru_fast(measured, alpha.sin(), alpha.cos())
}

/// [`vessel_from_mru`] written out in scalars, with sin α and cos α given: the form the
/// engines use for every ping and candidate (the last row of A(p′, r′)·Rz(−α)).
pub fn vessel_from_mru_fast(measured: RollPitch, sin_alpha: f64, cos_alpha: f64) -> RollPitch {
    let (sr, cr) = measured.roll.sin_cos();
    let (sp, cp) = measured.pitch.sin_cos();
    // last row of A(p', r') = (-sp, cp·sr, cp·cr); times Rz(-α) = [[cα, sα, 0], [-sα, cα, 0], [0, 0, 1]]
    let a = -sp;
    let b = cp * sr;
    let m20 = a * cos_alpha - b * sin_alpha;
    let m21 = a * sin_alpha + b * cos_alpha;
    let m22 = cp * cr;
    roll_pitch_of_last_row(m20, m21, m22)
}

/// The paper's first-order form, eq. 3: sin r′ = sin α sin p + cos α sin r,
/// sin p′ = cos α sin p − sin α sin r.
pub fn mru_from_vessel_first_order(vessel: RollPitch, alpha: f64) -> RollPitch {
    let (sa, ca) = alpha.sin_cos();
    let (sr, sp) = (vessel.roll.sin(), vessel.pitch.sin());
    RollPitch { roll: (sa * sp + ca * sr).clamp(-1.0, 1.0).asin(), pitch: (ca * sp - sa * sr).clamp(-1.0, 1.0).asin() }
}

/// Induced heave (eq. 5), metres, positive up: the vertical displacement of a transducer at
/// lever arm (dx, dy, dz) from the MRU (vessel frame) when the vessel has attitude `att`.
/// δi = dx sin p − dy sin r cos p + dz (1 − cos r cos p).
pub fn induced_heave_m(lever_arm_m: [f64; 3], att: RollPitch) -> f64 {
    let [dx, dy, dz] = lever_arm_m;
    let (sr, cr) = att.roll.sin_cos();
    let (sp, cp) = att.pitch.sin_cos();
    dx * sp - dy * sr * cp + dz * (1.0 - cr * cp)
}

/// A georeferenced beam relative to the transducer in the heading-aligned level frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BeamPosition {
    pub along_m: f64,
    pub across_m: f64,
    /// Depth below the reference: vertical below the transducer less heave δh = δm + δi (eq. 4, 8).
    pub depth_m: f64,
}

/// The transducer-frame straight-ray vector of a beam of slant range `range_m` at across-track
/// angle `theta` (positive to starboard) and along-track angle `theta_fwd` (positive forward).
pub fn transducer_vector(range_m: f64, theta: f64, theta_fwd: f64) -> Vector3<f64> {
    let (st, ct) = theta.sin_cos();
    let (sf, cf) = theta_fwd.sin_cos();
    // Unit vector: forward component sin(θ_fwd), the rest split by θ across.
    Vector3::new(range_m * sf, range_m * cf * st, range_m * cf * ct)
}

/// A ping's attitude, heave and lever arm with their rotation A(p, r) and induced heave
/// computed once: every beam of the ping is then a few products. [`georeference`] and
/// [`back_compute`] are this with a frame made for one beam, so both give the same bits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PingFrame {
    rotation: Matrix3<f64>,
    heave_m: f64,
    induced_heave_m: f64,
}

impl PingFrame {
    pub fn new(att: RollPitch, heave_m: f64, lever_arm_m: [f64; 3]) -> Self {
        PingFrame { rotation: level_rotation(att), heave_m, induced_heave_m: induced_heave_m(lever_arm_m, att) }
    }

    /// Georeferencing (eq. 6–9) of the transducer-frame vector `v`.
    pub fn georeference(&self, v: Vector3<f64>) -> BeamPosition {
        let w = self.rotation * v;
        BeamPosition { along_m: w.x, across_m: w.y, depth_m: w.z - self.heave_m - self.induced_heave_m }
    }

    /// The transducer-frame straight-ray vector of a recorded beam (§2.3 step 2).
    pub fn back_compute(&self, beam: BeamPosition) -> Vector3<f64> {
        let vertical = beam.depth_m + self.heave_m + self.induced_heave_m;
        self.rotation.transpose() * Vector3::new(beam.along_m, beam.across_m, vertical)
    }

    /// [`back_compute`](Self::back_compute) under this frame, then
    /// [`georeference`](Self::georeference) under `to`, as one rotation per ping: a beam is
    /// then one product by a matrix instead of two (the same result to rounding).
    pub fn onto(&self, to: &PingFrame) -> Regeoreferencing {
        Regeoreferencing {
            rotation: to.rotation * self.rotation.transpose(),
            vertical_in_m: self.heave_m + self.induced_heave_m,
            vertical_out_m: to.heave_m + to.induced_heave_m,
        }
    }
}

/// A beam recorded under one ping frame, georeferenced under another ([`PingFrame::onto`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Regeoreferencing {
    rotation: Matrix3<f64>,
    vertical_in_m: f64,
    vertical_out_m: f64,
}

impl Regeoreferencing {
    #[inline]
    pub fn apply(&self, beam: BeamPosition) -> BeamPosition {
        let w = self.rotation * Vector3::new(beam.along_m, beam.across_m, beam.depth_m + self.vertical_in_m);
        BeamPosition { along_m: w.x, across_m: w.y, depth_m: w.z - self.vertical_out_m }
    }
}

/// Georeferencing (eq. 6–9): the beam with transducer-frame vector `v` under attitude `att`,
/// heave `heave_m` (at the MRU, positive up) and lever arm `lever_arm_m`:
/// z′ = (A(p, r)·v)_z − δm − δi. With v = (0, L sin θ, L cos θ) the depth is eq. 9,
/// z′ = L cos p cos(θ − r) − δm − dx sin p + dy sin r cos p − dz (1 − cos r cos p).
pub fn georeference(v: Vector3<f64>, att: RollPitch, heave_m: f64, lever_arm_m: [f64; 3]) -> BeamPosition {
    PingFrame::new(att, heave_m, lever_arm_m).georeference(v)
}

/// Paper §2.3 step 2: the transducer-frame straight-ray vector of a recorded beam (an
/// equivalent single sound speed), from the attitude, heave and lever arm the sonar applied:
/// v = A(p′, r′)ᵀ·(along, across, depth + δm + δi(p′, r′)).
pub fn back_compute(beam: BeamPosition, att: RollPitch, heave_m: f64, lever_arm_m: [f64; 3]) -> Vector3<f64> {
    PingFrame::new(att, heave_m, lever_arm_m).back_compute(beam)
}

/// Depth error from misalignment (eq. 10): eq. 9 at the measured attitude minus eq. 9 at the
/// vessel's, for a beam of slant range `range_m` at transducer angle `theta`.
pub fn depth_error_m(range_m: f64, theta: f64, vessel: RollPitch, measured: RollPitch, lever_arm_m: [f64; 3]) -> f64 {
    let eq9 = |att: RollPitch| {
        let [dx, dy, dz] = lever_arm_m;
        let (sr, cr) = att.roll.sin_cos();
        let (sp, cp) = att.pitch.sin_cos();
        range_m * cp * (theta - att.roll).cos() - dx * sp + dy * sr * cp - dz * (1.0 - cr * cp)
    };
    eq9(measured) - eq9(vessel)
}

/// Per-ping coefficients of re-georeferencing under a candidate attitude: the rows of
/// A(p, r) that give depth and across-track, and the induced heave. A beam's depth is
/// `depth_row · v − δm − induced_heave_m`, its across-track `across_row · v`
/// (across_row = (0, cos r, −sin r)).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PingCoefficients {
    /// (−sin p, cos p sin r, cos p cos r)
    pub depth_row: [f64; 3],
    /// (cos r, −sin r): the y and z entries of the across-track row (its x entry is 0).
    pub across_row: [f64; 2],
    pub induced_heave_m: f64,
}

impl PingCoefficients {
    pub fn new(att: RollPitch, lever_arm_m: [f64; 3]) -> Self {
        let (sr, cr) = att.roll.sin_cos();
        let (sp, cp) = att.pitch.sin_cos();
        Self {
            depth_row: [-sp, cp * sr, cp * cr],
            across_row: [cr, -sr],
            induced_heave_m: induced_heave_m(lever_arm_m, att),
        }
    }

    /// (depth row, across row, induced heave) in one array: the engines' order.
    pub fn flatten(&self) -> [f64; 6] {
        let (d, a) = (self.depth_row, self.across_row);
        [d[0], d[1], d[2], a[0], a[1], self.induced_heave_m]
    }
}

/// The coefficients of ping attitude `measured` under candidate α (given as sin α, cos α):
/// (depth row of A(p, r), (cos r, −sin r), δi), with (r, p) = vessel_from_mru(measured, α).
/// `measured_sc` is (sin r′, cos r′, sin p′, cos p′). The six are the engines' basis
/// (`engine::BASIS`).
#[inline]
pub fn candidate_coefficients(
    measured_sc: [f64; 4],
    sin_alpha: f64,
    cos_alpha: f64,
    lever_arm_m: [f64; 3],
) -> [f64; 6] {
    let [sr, cr, sp, cp] = measured_sc;
    let a = -sp;
    let b = cp * sr;
    let m20 = a * cos_alpha - b * sin_alpha; // −sin p
    let m21 = a * sin_alpha + b * cos_alpha; // cos p sin r
    let m22 = cp * cr; //                       cos p cos r
    let h = (m21 * m21 + m22 * m22).sqrt(); // cos p
    let (roll_sin, roll_cos) = (m21 / h, m22 / h);
    let [dx, dy, dz] = lever_arm_m;
    // eq. 5: δi = dx sin p − dy sin r cos p + dz (1 − cos r cos p)
    let induced = -dx * m20 - dy * m21 + dz * (1.0 - m22);
    [m20, m21, m22, roll_cos, -roll_sin, induced]
}

#[cfg(test)]
mod tests {
    use super::*;

    const DEG: f64 = std::f64::consts::PI / 180.0;

    #[test]
    fn one_turn_per_ping_is_back_computing_then_georeferencing() {
        let from = PingFrame::new(RollPitch::from_deg(8.0, 5.0), 0.7, [1.2, -0.4, 2.5]);
        let to = PingFrame::new(RollPitch::from_deg(8.25, 4.57), 0.7, [0.0, 0.3, 1.0]);
        let turn = from.onto(&to);
        for k in 0..50 {
            let theta = (-65.0 + 2.6 * k as f64) * DEG;
            let beam = to.georeference(transducer_vector(40.0 + k as f64, theta, 0.5 * DEG));
            let (a, b) = (turn.apply(beam), to.georeference(from.back_compute(beam)));
            for (x, y) in [(a.along_m, b.along_m), (a.across_m, b.across_m), (a.depth_m, b.depth_m)] {
                assert!((x - y).abs() < 1e-12, "beam {k}: {x} against {y}");
            }
            // And it moves the beam: the frames differ.
            assert!((a.depth_m - beam.depth_m).abs() > 1e-3, "beam {k}");
        }
    }

    #[test]
    fn paper_numbers_alpha3_p5_r8() {
        // Paper §1: α = 3°, p = 5°, r = 8° gives r′ = 8.25°, p′ = 4.57°.
        let vessel = RollPitch::from_deg(8.0, 5.0);
        for m in [mru_from_vessel(vessel, 3.0 * DEG), mru_from_vessel_first_order(vessel, 3.0 * DEG)] {
            assert!((m.roll / DEG - 8.25).abs() < 0.01, "r' = {}", m.roll / DEG);
            assert!((m.pitch / DEG - 4.57).abs() < 0.01, "p' = {}", m.pitch / DEG);
        }
    }

    #[test]
    fn pure_pitch_matches_eq1_and_pure_roll_eq2() {
        let a = 2.0 * DEG;
        let m = mru_from_vessel(RollPitch::from_deg(0.0, 5.0), a);
        // eq. 1: sin r′ = sin α sin p (exact form: cos p′ sin r′ = sin α sin p), sin p′ = cos α sin p
        assert!((m.pitch.sin() - a.cos() * (5.0 * DEG).sin()).abs() < 1e-15);
        assert!((m.pitch.cos() * m.roll.sin() - a.sin() * (5.0 * DEG).sin()).abs() < 1e-15);
        // eq. 2: with roll only, sin p′ = −sin α sin r
        let m = mru_from_vessel(RollPitch::from_deg(6.0, 0.0), a);
        assert!((m.pitch.sin() + a.sin() * (6.0 * DEG).sin()).abs() < 1e-15);
    }

    #[test]
    fn exact_model_round_trips() {
        for &(r, p, a) in &[(8.0, 5.0, 3.0), (-12.0, 7.0, -4.0), (0.0, 0.0, 1.0), (25.0, -15.0, 10.0)] {
            let vessel = RollPitch::from_deg(r, p);
            let back = vessel_from_mru(mru_from_vessel(vessel, a * DEG), a * DEG);
            assert!((back.roll - vessel.roll).abs() < 1e-12 && (back.pitch - vessel.pitch).abs() < 1e-12);
            let measured = vessel;
            let fwd = mru_from_vessel(vessel_from_mru(measured, a * DEG), a * DEG);
            assert!((fwd.roll - measured.roll).abs() < 1e-12 && (fwd.pitch - measured.pitch).abs() < 1e-12);
        }
    }

    #[test]
    fn exact_model_is_a_rotation_about_z() {
        // The nalgebra form and the scalar form agree, and α = 0 is the identity.
        let m = RollPitch::from_deg(4.0, -3.0);
        let slow = {
            let r = level_rotation(m) * Rotation3::from_axis_angle(&Vector3::z_axis(), -1.7 * DEG);
            roll_pitch_of_last_row(r[(2, 0)], r[(2, 1)], r[(2, 2)])
        };
        let fast = vessel_from_mru(m, 1.7 * DEG);
        assert!((slow.roll - fast.roll).abs() < 1e-15 && (slow.pitch - fast.pitch).abs() < 1e-15);
        let id = vessel_from_mru(m, 0.0);
        assert!((id.roll - m.roll).abs() < 1e-15 && (id.pitch - m.pitch).abs() < 1e-15);
    }

    #[test]
    fn georeference_is_eq9_and_eq7() {
        let (l, theta) = (120.0, 50.0 * DEG);
        let att = RollPitch::from_deg(4.0, -2.5);
        let lever = [6.0, -3.0, 4.0];
        let heave = 0.4;
        let b = georeference(transducer_vector(l, theta, 0.0), att, heave, lever);
        let [dx, dy, dz] = lever;
        let (r, p) = (att.roll, att.pitch);
        let eq9 = l * p.cos() * (theta - r).cos() - heave - dx * p.sin() + dy * r.sin() * p.cos()
            - dz * (1.0 - r.cos() * p.cos());
        assert!((b.depth_m - eq9).abs() < 1e-12);
        // eq. 7 with α = 0: x = L[sinθ sin r sin p + cosθ cos r sin p], y = L[sinθ cos r − cosθ sin r]
        let x = l * (theta.sin() * r.sin() * p.sin() + theta.cos() * r.cos() * p.sin());
        let y = l * (theta.sin() * r.cos() - theta.cos() * r.sin());
        assert!((b.along_m - x).abs() < 1e-12 && (b.across_m - y).abs() < 1e-12);
    }

    #[test]
    fn back_compute_then_georeference_gives_the_beam_back() {
        let lever = [6.0, -3.0, 4.0];
        for &(r, p, th, fwd) in &[(5.0, 3.0, 70.0, 0.0), (-4.0, -5.0, -60.0, 1.0), (0.0, 0.0, 0.0, 0.0)] {
            let att = RollPitch::from_deg(r, p);
            let rec = georeference(transducer_vector(250.0, th * DEG, fwd * DEG), att, -0.7, lever);
            let v = back_compute(rec, att, -0.7, lever);
            let again = georeference(v, att, -0.7, lever);
            assert!((again.depth_m - rec.depth_m).abs() < 1e-9);
            assert!((again.across_m - rec.across_m).abs() < 1e-9);
            assert!((again.along_m - rec.along_m).abs() < 1e-9);
            assert!((v.norm() - 250.0).abs() < 1e-9, "straight-ray vector keeps the slant range");
        }
    }

    #[test]
    fn depth_error_eq10_is_eq16_to_first_order() {
        // E/Z ≈ tanθ · sin α · sin p (eq. 13–16) for small α; check the sign and size.
        let (a, theta) = (2.0 * DEG, 60.0 * DEG);
        let vessel = RollPitch::from_deg(0.0, 5.0);
        let measured = mru_from_vessel(vessel, a);
        let l = 75.0 / theta.cos();
        let e = depth_error_m(l, theta, vessel, measured, [0.0; 3]);
        let z = l * theta.cos();
        let predicted = theta.tan() * a.sin() * (5.0 * DEG).sin();
        assert!(((e / z) - predicted).abs() < 0.05 * predicted.abs(), "{} vs {predicted}", e / z);
    }

    #[test]
    fn ping_coefficients_reproduce_georeference() {
        let att = RollPitch::from_deg(3.0, -4.0);
        let lever = [1.0, 2.0, -0.5];
        let v = transducer_vector(90.0, -40.0 * DEG, 0.5 * DEG);
        let c = PingCoefficients::new(att, lever);
        let b = georeference(v, att, 0.2, lever);
        let depth = c.depth_row[0] * v.x + c.depth_row[1] * v.y + c.depth_row[2] * v.z - 0.2 - c.induced_heave_m;
        let across = c.across_row[0] * v.y + c.across_row[1] * v.z;
        assert!((depth - b.depth_m).abs() < 1e-12 && (across - b.across_m).abs() < 1e-12);
    }
}
