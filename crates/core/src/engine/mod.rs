//! The engines: one trait, implementations that take the same inputs and return the same
//! statistics. `cpu` (f64, rayon) is the reference.
//!
//! Under a candidate α a beam's residual is linear in per-ping coefficients (DESIGN.md,
//! "Numerics"): with the transducer-frame vector v, the trend T0 and its across-track slope S
//! at the beam's position under the base candidate, and n = 1/T0,
//!
//!   ε(α) = ε0 + Σₖ Δₖ(ping, α) · uₖ(beam),
//!   u = (vx·n, vy·n, vz·n, −S·vy·n, −S·vz·n, −n),
//!   Δ = (Δ depth row of A(p, r) (3), Δ across-track row (2), Δ induced heave (eq. 5)),
//!
//! the differences taken from the base candidate's coefficients, so a shader adds a small
//! Δε to a residual computed once in f64. The per-ping coefficients need no trigonometry:
//! the depth row of A(p, r) is the last row of A(p′, r′)·Rz(−α) ([`geometry::vessel_from_mru_fast`]).

pub mod choice;
pub mod compare;
pub mod cpu;
pub mod gpu;
pub mod moments;

use crate::geometry::RollPitch;

/// Number of per-ping coefficients (and per-beam basis values) of the linear residual model.
pub const BASIS: usize = 6;

/// Beams side by side in fours (one lane each), so that an engine's loads are whole vectors.
/// A ping's last group is padded with zero lanes, which add nothing to any sum (ε = 0 and
/// g = 0 there).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
#[repr(C, align(32))]
pub struct BeamGroup {
    /// Residual under the base candidate, as a fraction of depth.
    pub eps0: [f64; LANES],
    /// Basis values uₖ (see the module comment).
    pub u: [[f64; LANES]; BASIS],
    /// Detrended regressors tanθ·sin p′ and tanθ·sin r′.
    pub g_pitch: [f64; LANES],
    pub g_roll: [f64; LANES],
}

/// Beams per [`BeamGroup`].
pub const LANES: usize = 4;

impl BeamGroup {
    /// Adds the `beam`-th beam of a ping (from 0) to the ping's `groups`: a group of
    /// [`LANES`] beams after another, the last one padded with zeros.
    #[inline]
    pub fn push(groups: &mut Vec<BeamGroup>, beam: usize, b: BeamValues) {
        let lane = beam % LANES;
        if lane == 0 {
            groups.push(BeamGroup::default());
        }
        let g = groups.last_mut().expect("a group was opened at lane 0");
        g.eps0[lane] = b.eps0;
        for k in 0..BASIS {
            g.u[k][lane] = b.u[k];
        }
        g.g_pitch[lane] = b.g_pitch;
        g.g_roll[lane] = b.g_roll;
    }
}

/// One beam's values.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct BeamValues {
    pub eps0: f64,
    pub u: [f64; BASIS],
    pub g_pitch: f64,
    pub g_roll: f64,
}

/// What an engine evaluates: the beams used for estimation of one line (or one chunk of a
/// line), grouped by ping, with their base residual, basis values and detrended regressors.
#[derive(Debug, Clone)]
pub struct EngineInput {
    /// Beams of ping `i` are `ping_offsets[i]..ping_offsets[i + 1]` (real beams, no padding).
    pub ping_offsets: Vec<usize>,
    /// Groups of ping `i` are `groups[group_offsets[i]..group_offsets[i + 1]]`.
    pub group_offsets: Vec<usize>,
    pub groups: Vec<BeamGroup>,
    /// Per ping: the attitude the sonar applied (the MRU's measurement).
    pub measured: Vec<RollPitch>,
    /// Per ping: the base candidate's coefficients.
    pub base: Vec<[f64; BASIS]>,
    /// Lever arm used to re-georeference (eq. 5).
    pub lever_arm_m: [f64; 3],
    /// Beams pushed into the ping not yet closed.
    open_beams: usize,
}

impl EngineInput {
    /// An input with no pings yet; add beams with [`push_beam`](Self::push_beam) and close
    /// each ping with [`end_ping`](Self::end_ping).
    pub fn new(lever_arm_m: [f64; 3]) -> Self {
        Self {
            ping_offsets: vec![0],
            group_offsets: vec![0],
            groups: vec![],
            measured: vec![],
            base: vec![],
            lever_arm_m,
            open_beams: 0,
        }
    }

    pub fn push_beam(&mut self, b: BeamValues) {
        BeamGroup::push(&mut self.groups, self.open_beams, b);
        self.open_beams += 1;
    }

    /// Closes the current ping: its attitude as measured and its base coefficients.
    pub fn end_ping(&mut self, measured: RollPitch, base: [f64; BASIS]) {
        let n = self.beam_count();
        self.ping_offsets.push(n);
        self.open_beams = 0;
        self.group_offsets.push(self.groups.len());
        self.measured.push(measured);
        self.base.push(base);
    }

    pub fn ping_count(&self) -> usize {
        self.ping_offsets.len() - 1
    }

    /// Room for `beams` more beams in `pings` more pings.
    pub fn reserve(&mut self, pings: usize, beams: usize) {
        self.groups.reserve(beams.div_ceil(LANES) + pings);
        self.ping_offsets.reserve(pings);
        self.group_offsets.reserve(pings);
        self.measured.reserve(pings);
        self.base.reserve(pings);
    }

    /// Appends the closed pings of `other` (the next pings of the same line).
    pub fn append(&mut self, other: &EngineInput) {
        let (beams, groups) = (self.beam_count(), self.groups.len());
        self.ping_offsets.extend(other.ping_offsets[1..].iter().map(|o| o + beams));
        self.group_offsets.extend(other.group_offsets[1..].iter().map(|o| o + groups));
        self.groups.extend_from_slice(&other.groups);
        self.measured.extend_from_slice(&other.measured);
        self.base.extend_from_slice(&other.base);
    }

    /// Beams pushed so far (closed pings and the open one).
    pub fn beam_count(&self) -> usize {
        self.ping_offsets[self.ping_offsets.len() - 1] + self.open_beams
    }

    /// Beam `b` of ping `p`.
    pub fn beam(&self, p: usize, b: usize) -> BeamValues {
        let g = &self.groups[self.group_offsets[p] + b / LANES];
        let l = b % LANES;
        BeamValues {
            eps0: g.eps0[l],
            u: std::array::from_fn(|k| g.u[k][l]),
            g_pitch: g.g_pitch[l],
            g_roll: g.g_roll[l],
        }
    }

    /// Beams in ping `p`.
    pub fn beams_in_ping(&self, p: usize) -> usize {
        self.ping_offsets[p + 1] - self.ping_offsets[p]
    }
}

pub use crate::geometry::candidate_coefficients;

/// (sin r′, cos r′, sin p′, cos p′) of each ping.
pub fn measured_sin_cos(measured: &[RollPitch]) -> Vec<[f64; 4]> {
    measured
        .iter()
        .map(|m| {
            let (sr, cr) = m.roll.sin_cos();
            let (sp, cp) = m.pitch.sin_cos();
            [sr, cr, sp, cp]
        })
        .collect()
}

/// The candidate-dependent regression sums of one candidate over some beams.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct CandidateSums {
    /// Σε, Σε², Σε·g_pitch, Σε·g_roll
    pub eps: f64,
    pub eps2: f64,
    pub eps_gp: f64,
    pub eps_gr: f64,
}

impl std::ops::AddAssign for CandidateSums {
    fn add_assign(&mut self, o: Self) {
        self.eps += o.eps;
        self.eps2 += o.eps2;
        self.eps_gp += o.eps_gp;
        self.eps_gr += o.eps_gr;
    }
}

/// The candidate-independent sums: Σ1, Σg_p, Σg_r, Σg_p², Σg_r², Σg_p·g_r.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RegressorSums {
    pub n: f64,
    pub gp: f64,
    pub gr: f64,
    pub gp2: f64,
    pub gr2: f64,
    pub gpgr: f64,
}

impl RegressorSums {
    /// Adds one beam's detrended regressors to the sums (not to the count).
    #[inline]
    pub fn add_regressors(&mut self, gp: f64, gr: f64) {
        // A weight of 1 multiplies exactly: the same bits as unweighted sums.
        self.add_weighted_regressors(1.0, gp, gr);
    }

    /// Adds one beam's regressors with weight `w` (not to the count).
    #[inline]
    pub fn add_weighted_regressors(&mut self, w: f64, gp: f64, gr: f64) {
        let (wgp, wgr) = (w * gp, w * gr);
        self.gp += wgp;
        self.gr += wgr;
        self.gp2 += wgp * gp;
        self.gr2 += wgr * gr;
        self.gpgr += wgp * gr;
    }
}

impl std::ops::AddAssign for RegressorSums {
    fn add_assign(&mut self, o: Self) {
        self.n += o.n;
        self.gp += o.gp;
        self.gr += o.gr;
        self.gp2 += o.gp2;
        self.gr2 += o.gr2;
        self.gpgr += o.gpgr;
    }
}

/// A candidate's current robust fit, which its weights come from: ε ≈ intercept +
/// slope_pitch·g_p + slope_roll·g_r, and a beam whose residual r from it exceeds `clip`
/// (k·s, Huber's k times the scale) weighs clip/|r| instead of 1.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct HuberFit {
    pub intercept: f64,
    pub slope_pitch: f64,
    pub slope_roll: f64,
    pub clip: f64,
}

impl HuberFit {
    /// The weight of a beam with residual `eps` and regressors `g_pitch`, `g_roll`, and its
    /// squared residual clipped at the clip, min(r², clip²).
    #[inline]
    pub fn weigh(&self, eps: f64, g_pitch: f64, g_roll: f64) -> (f64, f64) {
        let r = (eps - (self.intercept + self.slope_pitch * g_pitch + self.slope_roll * g_roll)).abs();
        let w = if r > self.clip { self.clip / r } else { 1.0 };
        let rc = r.min(self.clip);
        (w, rc * rc)
    }
}

/// The weighted sums of one candidate over some beams under its [`HuberFit`].
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct WeightedSums {
    /// Σw, Σw·g_p, Σw·g_r, Σw·g_p², Σw·g_r², Σw·g_p·g_r
    pub w: f64,
    pub w_gp: f64,
    pub w_gr: f64,
    pub w_gp2: f64,
    pub w_gr2: f64,
    pub w_gpgr: f64,
    /// Σw·ε, Σw·ε², Σw·ε·g_p, Σw·ε·g_r
    pub w_eps: f64,
    pub w_eps2: f64,
    pub w_eps_gp: f64,
    pub w_eps_gr: f64,
    /// Σ min(r², clip²): the next scale (Huber's proposal 2).
    pub clipped_r2: f64,
}

impl WeightedSums {
    /// One beam.
    #[inline]
    pub fn beam(w: f64, clipped_r2: f64, eps: f64, gp: f64, gr: f64) -> Self {
        let (wgp, wgr, we) = (w * gp, w * gr, w * eps);
        Self {
            w,
            w_gp: wgp,
            w_gr: wgr,
            w_gp2: wgp * gp,
            w_gr2: wgr * gr,
            w_gpgr: wgp * gr,
            w_eps: we,
            w_eps2: we * eps,
            w_eps_gp: we * gp,
            w_eps_gr: we * gr,
            clipped_r2,
        }
    }

    /// The sums of the weighted regression in the form [`crate::estimate::regress`] takes.
    pub fn regression_sums(&self) -> (RegressorSums, CandidateSums) {
        (
            RegressorSums {
                n: self.w,
                gp: self.w_gp,
                gr: self.w_gr,
                gp2: self.w_gp2,
                gr2: self.w_gr2,
                gpgr: self.w_gpgr,
            },
            CandidateSums { eps: self.w_eps, eps2: self.w_eps2, eps_gp: self.w_eps_gp, eps_gr: self.w_eps_gr },
        )
    }

    /// The sums as an array, in field order (for tests and comparisons).
    pub fn to_array(&self) -> [f64; 11] {
        [
            self.w,
            self.w_gp,
            self.w_gr,
            self.w_gp2,
            self.w_gr2,
            self.w_gpgr,
            self.w_eps,
            self.w_eps2,
            self.w_eps_gp,
            self.w_eps_gr,
            self.clipped_r2,
        ]
    }
}

impl std::ops::AddAssign for WeightedSums {
    fn add_assign(&mut self, o: Self) {
        self.w += o.w;
        self.w_gp += o.w_gp;
        self.w_gr += o.w_gr;
        self.w_gp2 += o.w_gp2;
        self.w_gr2 += o.w_gr2;
        self.w_gpgr += o.w_gpgr;
        self.w_eps += o.w_eps;
        self.w_eps2 += o.w_eps2;
        self.w_eps_gp += o.w_eps_gp;
        self.w_eps_gr += o.w_eps_gr;
        self.clipped_r2 += o.clipped_r2;
    }
}

/// Regressor sums per block of `block_pings` pings.
pub fn regressor_sums(input: &EngineInput, block_pings: usize) -> Vec<RegressorSums> {
    let p = input.ping_count();
    let block_pings = block_pings.max(1);
    (0..p.div_ceil(block_pings))
        .map(|b| {
            let (p_lo, p_hi) = (b * block_pings, ((b + 1) * block_pings).min(p));
            let mut s =
                RegressorSums { n: (input.ping_offsets[p_hi] - input.ping_offsets[p_lo]) as f64, ..Default::default() };
            // Padding lanes hold g = 0 and add nothing.
            for g in &input.groups[input.group_offsets[p_lo]..input.group_offsets[p_hi]] {
                for l in 0..LANES {
                    s.add_regressors(g.g_pitch[l], g.g_roll[l]);
                }
            }
            s
        })
        .collect()
}

/// Why an engine could not evaluate.
#[derive(Debug, thiserror::Error)]
pub enum EngineError {
    #[error("GPU engine: {0}")]
    Gpu(#[from] gpu::GpuError),
    #[error("{fits} robust fits for {candidates} candidates")]
    FitsMismatch { fits: usize, candidates: usize },
}

/// One fit per candidate, or the error that says otherwise.
pub fn check_fits(alphas: &[f64], fits: &[HuberFit]) -> Result<(), EngineError> {
    if fits.len() == alphas.len() {
        Ok(())
    } else {
        Err(EngineError::FitsMismatch { fits: fits.len(), candidates: alphas.len() })
    }
}

/// An engine evaluates every candidate over every beam of an input.
pub trait Engine: Sync {
    /// What ran: "cpu (f64, N threads)" or "gpu: ADAPTER".
    fn name(&self) -> String;
    /// Sums of every candidate (α in radians) per block of `block_pings` pings:
    /// `result[candidate * blocks + block]`, blocks = ceil(pings / block_pings).
    fn sweep(&self, input: &EngineInput, alphas: &[f64], block_pings: usize)
        -> Result<Vec<CandidateSums>, EngineError>;

    /// The per-beam robust sweep ([`HuberEngine`]), where the engine weighs every beam. The
    /// factorised engine has none: its sums are per-ping moments, which no per-candidate
    /// weight of a beam can enter.
    fn huber(&self) -> Option<&dyn HuberEngine> {
        None
    }

    /// The factorised form (engine/moments.rs), where the engine is it: a line is then swept
    /// once from its per-ping moments instead of window by window, and the robust metric is
    /// taken as weighted moments.
    fn factorised(&self) -> Option<&moments::MomentsEngine> {
        None
    }

    /// Sums of candidates given as per-ping coefficient differences from the base,
    /// `deltas[candidate][ping]` (any attitude model: mounting.rs), laid out as
    /// [`sweep`](Self::sweep)'s. The default evaluates them through the beam moments (exact, f64).
    fn sweep_deltas(
        &self,
        input: &EngineInput,
        deltas: &[Vec<[f64; BASIS]>],
        block_pings: usize,
    ) -> Result<Vec<CandidateSums>, EngineError> {
        Ok(moments::sweep_moments_deltas(&moments::ping_moments(input), deltas, block_pings))
    }
}

/// An engine that weighs every beam under every candidate: the robust metric's exact step.
pub trait HuberEngine: Engine {
    /// Weighted sums of every candidate under its fit (`fits[candidate]`), laid out as
    /// [`Engine::sweep`]'s.
    fn sweep_huber(
        &self,
        input: &EngineInput,
        alphas: &[f64],
        fits: &[HuberFit],
        block_pings: usize,
    ) -> Result<Vec<WeightedSums>, EngineError>;
}

/// Adds the blocks of a sweep up: one CandidateSums per candidate.
pub fn total_per_candidate(sums: &[CandidateSums], candidates: usize) -> Vec<CandidateSums> {
    if candidates == 0 {
        return vec![];
    }
    let blocks = sums.len() / candidates;
    (0..candidates)
        .map(|c| {
            let mut t = CandidateSums::default();
            for s in &sums[c * blocks..(c + 1) * blocks] {
                t += *s;
            }
            t
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{self, PingCoefficients};

    #[test]
    fn candidate_coefficients_equal_the_geometry() {
        let lever = [6.0, -3.0, 4.0];
        for &(r, p, a) in &[(4.0, -3.0, 2.0), (-7.0, 5.0, -3.5), (0.0, 0.0, 0.0)] {
            let m = RollPitch::from_deg(r, p);
            let alpha = f64::to_radians(a);
            let sc = measured_sin_cos(&[m])[0];
            let fast = candidate_coefficients(sc, alpha.sin(), alpha.cos(), lever);
            let c = PingCoefficients::new(geometry::vessel_from_mru(m, alpha), lever);
            let slow =
                [c.depth_row[0], c.depth_row[1], c.depth_row[2], c.across_row[0], c.across_row[1], c.induced_heave_m];
            for k in 0..BASIS {
                assert!((fast[k] - slow[k]).abs() < 1e-14, "k={k}: {} vs {}", fast[k], slow[k]);
            }
        }
    }
}
