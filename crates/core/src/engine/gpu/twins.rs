//! CPU twins of the shaders: for every shader in shaders/, a function of the same name whose
//! loop body reads like the shader's, in f32, over the same buffers. The tests hold the GPU
//! to its twin and the twin to the f64 engine, so that a difference can be placed on one
//! side or the other (and the f32 numerics are tested on machines without a GPU).

use super::layout::{
    BeamGroupF32, DeltaSums, GeoreferenceParams, HuberFitF32, PingBlock, PingCorrection, SweepParams, WeightedSumsF32,
};
use crate::engine::BASIS;

/// Candidates one invocation of a sweep shader holds in registers (the shaders are given this
/// constant: shaders.rs, `host_constants`).
pub const CANDIDATES_PER_INVOCATION: u32 = 4;

type V4 = [f32; 4];

fn map4(f: impl Fn(usize) -> f32) -> V4 {
    std::array::from_fn(f)
}

fn dot(a: V4, b: V4) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3]
}

/// shared/beams.wgsl `residual_delta`.
pub fn residual_delta(g: &BeamGroupF32, d: &[f32; BASIS]) -> V4 {
    let mut de = map4(|l| d[0] * g.u[0][l]);
    for k in 1..BASIS {
        de = map4(|l| d[k].mul_add(g.u[k][l], de[l]));
    }
    de
}

/// shared/beams.wgsl `lane_sum`.
pub fn lane_sum(v: V4) -> f32 {
    (v[0] + v[1]) + (v[2] + v[3])
}

/// The buffers a sweep shader binds (shared/sweep_inputs.wgsl).
pub struct SweepBuffers<'a> {
    pub params: SweepParams,
    pub groups: &'a [BeamGroupF32],
    pub group_offsets: &'a [u32],
    pub deltas: &'a [f32],
    pub blocks: &'a [PingBlock],
}

impl SweepBuffers<'_> {
    /// shared/sweep_inputs.wgsl `ping_deltas`.
    pub fn ping_deltas(&self, ping: u32, candidate: u32) -> [f32; BASIS] {
        let (row, s) = (ping as usize * BASIS, self.params.delta_stride as usize);
        let c = (self.params.candidate_base + candidate) as usize;
        std::array::from_fn(|k| self.deltas[(row + k) * s + c])
    }

    /// shared/sweep_inputs.wgsl `load_invocation_deltas`.
    pub fn load_invocation_deltas(&self, ping: u32, c0: u32) -> [[f32; BASIS]; CANDIDATES_PER_INVOCATION as usize] {
        std::array::from_fn(|j| self.ping_deltas(ping, (c0 + j as u32).min(self.params.candidates - 1)))
    }

    /// Every invocation of a dispatch: (block, first candidate).
    fn invocations(&self) -> impl Iterator<Item = (u32, u32)> + '_ {
        let rows = self.params.candidates.div_ceil(CANDIDATES_PER_INVOCATION);
        (0..self.params.blocks).flat_map(move |b| (0..rows).map(move |y| (b, y * CANDIDATES_PER_INVOCATION)))
    }
}

/// sweep_ls.wgsl, every invocation of the dispatch.
pub fn sweep_ls(buf: &SweepBuffers, partials: &mut [DeltaSums]) {
    let params = buf.params;
    for (b, c0) in buf.invocations() {
        let block = buf.blocks[b as usize];
        let mut acc = [DeltaSums::default(); CANDIDATES_PER_INVOCATION as usize];
        for p in block.ping_lo..block.ping_hi {
            let d = buf.load_invocation_deltas(p, c0);
            for i in buf.group_offsets[p as usize]..buf.group_offsets[p as usize + 1] {
                let g = &buf.groups[i as usize];
                for (j, a) in acc.iter_mut().enumerate() {
                    let de = residual_delta(g, &d[j]);
                    a.de += lane_sum(de);
                    a.de2 += dot(de, de);
                    a.de_eps0 += dot(de, g.eps0);
                    a.de_gp += dot(de, g.g_pitch);
                    a.de_gr += dot(de, g.g_roll);
                }
            }
        }
        for (j, a) in acc.iter().enumerate() {
            if c0 + (j as u32) < params.candidates {
                partials[(b * params.candidates + c0 + j as u32) as usize] = *a;
            }
        }
    }
}

/// sweep_huber.wgsl, every invocation of the dispatch.
pub fn sweep_huber(buf: &SweepBuffers, fits: &[HuberFitF32], ping_beams: &[u32], partials: &mut [WeightedSumsF32]) {
    let params = buf.params;
    for (b, c0) in buf.invocations() {
        let block = buf.blocks[b as usize];
        let fit: [HuberFitF32; CANDIDATES_PER_INVOCATION as usize] = std::array::from_fn(|j| {
            fits[(params.candidate_base + (c0 + j as u32).min(params.candidates - 1)) as usize]
        });
        let mut acc = [WeightedSumsF32::default(); CANDIDATES_PER_INVOCATION as usize];
        for p in block.ping_lo..block.ping_hi {
            let d = buf.load_invocation_deltas(p, c0);
            let g_lo = buf.group_offsets[p as usize];
            let beams = ping_beams[p as usize];
            for i in g_lo..buf.group_offsets[p as usize + 1] {
                let g = &buf.groups[i as usize];
                let first = 4 * (i - g_lo);
                let live = map4(|l| if first + (l as u32) < beams { 1.0 } else { 0.0 });
                for (j, a) in acc.iter_mut().enumerate() {
                    let de = residual_delta(g, &d[j]);
                    let eps = map4(|l| g.eps0[l] + de[l]);
                    let f = fit[j];
                    let r =
                        map4(|l| eps[l] - (f.intercept + f.slope_pitch * g.g_pitch[l] + f.slope_roll * g.g_roll[l]));
                    let ar = r.map(f32::abs);
                    let w = map4(|l| live[l] * if ar[l] > f.clip { f.clip / ar[l].max(1e-30) } else { 1.0 });
                    let rc = ar.map(|x| x.min(f.clip));
                    let w_gp = map4(|l| w[l] * g.g_pitch[l]);
                    let w_gr = map4(|l| w[l] * g.g_roll[l]);
                    let w_eps = map4(|l| w[l] * eps[l]);
                    a.w += lane_sum(w);
                    a.w_gp += lane_sum(w_gp);
                    a.w_gr += lane_sum(w_gr);
                    a.w_gp2 += dot(w_gp, g.g_pitch);
                    a.w_gr2 += dot(w_gr, g.g_roll);
                    a.w_gpgr += dot(w_gp, g.g_roll);
                    a.w_eps += lane_sum(w_eps);
                    a.w_eps2 += dot(w_eps, eps);
                    a.w_eps_gp += dot(w_eps, g.g_pitch);
                    a.w_eps_gr += dot(w_eps, g.g_roll);
                    a.clipped_r2 += dot(map4(|l| live[l] * rc[l]), rc);
                }
            }
        }
        for (j, a) in acc.iter().enumerate() {
            if c0 + (j as u32) < params.candidates {
                partials[(b * params.candidates + c0 + j as u32) as usize] = *a;
            }
        }
    }
}

/// georeference.wgsl, every invocation of the dispatch.
pub fn georeference(
    params: GeoreferenceParams,
    pings: &[PingCorrection],
    beams: &[[f32; 4]],
    beam_ping: &[u32],
    moved: &mut [[f32; 4]],
) {
    for j in 0..params.beams as usize {
        let c = &pings[beam_ping[j] as usize];
        let b = beams[j];
        let q = [b[0], b[1], b[2] + c.vertical_m];
        let row = |r: usize| c.m_minus_i[r][0] * q[0] + c.m_minus_i[r][1] * q[1] + c.m_minus_i[r][2] * q[2];
        moved[j] = [row(0), row(1), row(2) + c.depth_shift_m, 0.0];
    }
}

/// A whole sweep on the twins, with the GPU path's host side (chunks of at most
/// `max_bytes`, blocks, deltas, f64 sums): what [`super::GpuEngine`] computes, without a
/// device. `fits`: the robust sweep, else least squares.
pub fn sweep_on_twins(
    input: &crate::engine::EngineInput,
    alphas: &[f64],
    fits: Option<&[crate::engine::HuberFit]>,
    block_pings: usize,
    max_bytes: u64,
) -> (Vec<crate::engine::CandidateSums>, Vec<crate::engine::WeightedSums>) {
    use super::plan;
    let block_pings = block_pings.max(1);
    let blocks_out = input.ping_count().div_ceil(block_pings);
    let k = alphas.len();
    let mut ls = vec![crate::engine::CandidateSums::default(); k * blocks_out];
    let mut huber = vec![crate::engine::WeightedSums::default(); k * blocks_out];
    let alpha_sc: Vec<(f64, f64)> = alphas.iter().map(|a| a.sin_cos()).collect();
    let fits32: Vec<HuberFitF32> = fits.unwrap_or(&[]).iter().map(plan::fit_f32).collect();
    for (lo, hi) in plan::chunk_ranges(input, max_bytes).expect("pings fit") {
        let data = plan::chunk_data(input, lo, hi);
        let beams: Vec<u32> = (lo..hi).map(|p| input.beams_in_ping(p) as u32).collect();
        let (blocks, owner) = plan::chunk_blocks(lo, hi, block_pings);
        let per = plan::candidate_chunk(k, hi - lo, 0, 0, max_bytes);
        for cand_lo in (0..k).step_by(per) {
            let n = per.min(k - cand_lo);
            let deltas = plan::deltas_f32(input, lo, hi, &alpha_sc[cand_lo..cand_lo + n]);
            let buf = SweepBuffers {
                params: SweepParams {
                    candidates: n as u32,
                    blocks: blocks.len() as u32,
                    delta_stride: n as u32,
                    candidate_base: 0,
                },
                groups: &data.groups,
                group_offsets: &data.group_offsets,
                deltas: &deltas,
                blocks: &blocks,
            };
            if fits.is_some() {
                let mut parts = vec![WeightedSumsF32::default(); blocks.len() * n];
                sweep_huber(&buf, &fits32[cand_lo..cand_lo + n], &beams, &mut parts);
                for (bi, &b) in owner.iter().enumerate() {
                    for c in 0..n {
                        huber[(cand_lo + c) * blocks_out + b] += plan::weighted_sums_f64(&parts[bi * n + c]);
                    }
                }
            } else {
                let mut parts = vec![DeltaSums::default(); blocks.len() * n];
                sweep_ls(&buf, &mut parts);
                for (bi, &b) in owner.iter().enumerate() {
                    for c in 0..n {
                        plan::add_delta_sums(&mut ls[(cand_lo + c) * blocks_out + b], &parts[bi * n + c]);
                    }
                }
            }
        }
    }
    plan::add_base_sums(&mut ls, &plan::base_sums_per_ping(input), block_pings);
    (ls, huber)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bench::random_input;
    use crate::engine::compare::{assert_none, ls_mismatches, weighted_mismatches};
    use crate::engine::{cpu::CpuEngine, regressor_sums, Engine, HuberEngine, HuberFit};

    fn alphas(n: usize) -> Vec<f64> {
        (0..n).map(|i| (-5.0 + 10.0 * i as f64 / n.max(2) as f64).to_radians()).collect()
    }

    #[test]
    fn least_squares_twin_matches_the_cpu_engine_across_chunks() {
        let beams: Vec<usize> = (0..90).map(|p| [0, 1, 7, 126, 33][p % 5]).collect();
        let input = random_input(3, &beams, 0.01);
        let a = alphas(70);
        // 40 KiB bindings: chunks of 26 pings, candidates in chunks of 64.
        let (got, _) = sweep_on_twins(&input, &a, None, 11, 40 << 10);
        let want = CpuEngine.sweep(&input, &a, 11).unwrap();
        let reg = regressor_sums(&input, 11);
        let reg: Vec<_> = (0..a.len()).flat_map(|_| reg.iter().copied()).collect();
        assert_none("twin sweep_ls", &ls_mismatches(&want, &got, &reg, 1e-5));
    }

    #[test]
    fn huber_twin_matches_the_cpu_engine() {
        let beams: Vec<usize> = (0..40).map(|p| [3, 126, 0, 50][p % 4]).collect();
        let input = random_input(4, &beams, 0.0);
        let a = alphas(13);
        let fits: Vec<HuberFit> = (0..a.len())
            .map(|c| HuberFit { intercept: 1e-4, slope_pitch: 0.01 * c as f64, slope_roll: -0.002, clip: 2e-3 })
            .collect();
        let (_, got) = sweep_on_twins(&input, &a, Some(&fits), 9, 1 << 27);
        let want = CpuEngine.sweep_huber(&input, &a, &fits, 9).unwrap();
        assert_none("twin sweep_huber", &weighted_mismatches(&want, &got, 1e-5));
    }

    #[test]
    fn georeference_twin_corrects_as_the_cpu_does() {
        use crate::correct::{correct_line, Correction};
        use crate::engine::gpu::correct::{apply_changes, ping_corrections, valid_beams};
        let s = crate::sim::simulate(&crate::sim::SimConfig { pings: 100, depth_m: 300.0, ..Default::default() });
        let c = Correction { alpha_deg: 2.5, lever_arm_m: Some([1.0, 2.0, -0.5]), ..Default::default() };
        let pings = ping_corrections(&s.recorded, &c);
        let (beams, beam_ping, index) = valid_beams(&s.recorded);
        let mut moved = vec![[0f32; 4]; beams.len()];
        let params = GeoreferenceParams { beams: beams.len() as u32, ..Default::default() };
        georeference(params, &pings, &beams, &beam_ping, &mut moved);
        let got = apply_changes(&s.recorded, &c, &index, &moved);
        let want = correct_line(&s.recorded, &c).unwrap();
        let d = crate::correct::diff_lines(&got, &want).unwrap();
        assert!(d.max_abs_m < 1e-3, "{d:?}");
        assert_eq!(got.pings.roll, want.pings.roll);
    }
}
