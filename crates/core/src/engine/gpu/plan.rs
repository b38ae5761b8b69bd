//! What the GPU engine computes on the host before and after a dispatch, shared by the GPU
//! path and the CPU twins: chunks of pings that fit a binding, blocks of pings per partial,
//! the per-ping per-candidate coefficient differences (in f64, stored as f32), and the f64
//! sums of the base residuals that turn the shader's Δε sums into the engine's sums.

use super::layout::{BeamGroupF32, DeltaSums, HuberFitF32, PingBlock, WeightedSumsF32};
use crate::engine::{
    candidate_coefficients, measured_sin_cos, BeamGroup, CandidateSums, EngineInput, HuberFit, WeightedSums, BASIS,
    LANES,
};
use rayon::prelude::*;

/// Pings one partial sum covers at most: long enough to amortise a partial's write, short
/// enough to keep f32 sums of a block short (the CPU adds blocks in f64).
pub const GPU_BLOCK_PINGS: usize = 64;
/// Invocations per workgroup of every shader (`@workgroup_size(WORKGROUP_SIZE)`: the
/// shaders' source is given this constant, shaders.rs).
pub const WORKGROUP_SIZE: usize = 64;
/// Candidates are cut into chunks of this many (whole rows of workgroups).
pub const WORKGROUP_CANDIDATES: usize = 64;
/// The most workgroups a dispatch may have along one dimension (WebGPU's default limit).
pub const MAX_WORKGROUPS: usize = 65535;

/// A range of pings whose beam groups fit one binding, in the layout the shaders read.
pub struct ChunkData {
    pub ping_lo: usize,
    pub ping_hi: usize,
    pub groups: Vec<BeamGroupF32>,
    /// Groups of ping `ping_lo + i` are `group_offsets[i]..group_offsets[i + 1]` of `groups`.
    pub group_offsets: Vec<u32>,
}

pub fn group_f32(g: &BeamGroup) -> BeamGroupF32 {
    let f = |a: [f64; LANES]| a.map(|x| x as f32);
    BeamGroupF32 { eps0: f(g.eps0), u: g.u.map(f), g_pitch: f(g.g_pitch), g_roll: f(g.g_roll) }
}

/// Ping ranges whose groups (and whose deltas for a workgroup of candidates) fit in
/// `max_bytes`. A single ping larger than that is an error for the caller to report.
pub fn chunk_ranges(input: &EngineInput, max_bytes: u64) -> Result<Vec<(usize, usize)>, usize> {
    let group_bytes = std::mem::size_of::<BeamGroupF32>() as u64;
    let delta_bytes_per_ping = (BASIS * WORKGROUP_CANDIDATES * 4) as u64;
    let max_pings = (max_bytes / delta_bytes_per_ping).max(1) as usize;
    let mut out = Vec::new();
    let mut lo = 0;
    let p = input.ping_count();
    while lo < p {
        let mut hi = lo;
        while hi < p && hi - lo < max_pings {
            let groups = (input.group_offsets[hi + 1] - input.group_offsets[lo]) as u64;
            if groups * group_bytes > max_bytes {
                break;
            }
            hi += 1;
        }
        if hi == lo {
            return Err(lo);
        }
        out.push((lo, hi));
        lo = hi;
    }
    Ok(out)
}

pub fn chunk_data(input: &EngineInput, ping_lo: usize, ping_hi: usize) -> ChunkData {
    let (g_lo, g_hi) = (input.group_offsets[ping_lo], input.group_offsets[ping_hi]);
    ChunkData {
        ping_lo,
        ping_hi,
        groups: input.groups[g_lo..g_hi].iter().map(group_f32).collect(),
        group_offsets: input.group_offsets[ping_lo..=ping_hi].iter().map(|&o| (o - g_lo) as u32).collect(),
    }
}

/// The blocks of pings of a chunk's partials: the caller's blocks of `block_pings` pings
/// (counted from ping 0 of the input), cut into pieces of at most [`GPU_BLOCK_PINGS`].
/// Returns the pieces (relative to the chunk) and the caller's block each belongs to.
pub fn chunk_blocks(ping_lo: usize, ping_hi: usize, block_pings: usize) -> (Vec<PingBlock>, Vec<usize>) {
    let block_pings = block_pings.max(1);
    let mut blocks = Vec::new();
    let mut owner = Vec::new();
    let mut p = ping_lo;
    while p < ping_hi {
        let b = p / block_pings;
        let end = ((b + 1).saturating_mul(block_pings)).min(ping_hi).min(p + GPU_BLOCK_PINGS);
        blocks.push(PingBlock { ping_lo: (p - ping_lo) as u32, ping_hi: (end - ping_lo) as u32 });
        owner.push(b);
        p = end;
    }
    (blocks, owner)
}

/// Coefficient differences from the base candidate of pings `ping_lo..ping_hi` for the
/// candidates `alpha_sc` (sin α, cos α), computed in f64 and stored as f32:
/// `deltas[(ping * BASIS + k) * alpha_sc.len() + candidate]`, ping counted in the chunk.
pub fn deltas_f32(input: &EngineInput, ping_lo: usize, ping_hi: usize, alpha_sc: &[(f64, f64)]) -> Vec<f32> {
    let n = alpha_sc.len();
    let sc = measured_sin_cos(&input.measured[ping_lo..ping_hi]);
    let mut out = vec![0f32; (ping_hi - ping_lo) * BASIS * n];
    if n == 0 {
        return out;
    }
    out.par_chunks_mut(BASIS * n).enumerate().for_each(|(i, rows)| {
        let base = &input.base[ping_lo + i];
        for (c, &(sa, ca)) in alpha_sc.iter().enumerate() {
            let coef = candidate_coefficients(sc[i], sa, ca, input.lever_arm_m);
            for k in 0..BASIS {
                rows[k * n + c] = (coef[k] - base[k]) as f32;
            }
        }
    });
    out
}

/// [`deltas_f32`]'s layout for candidates given as per-ping coefficient differences,
/// `deltas[candidate][ping]`, candidates `c_lo..c_hi` of pings `ping_lo..ping_hi`.
pub fn given_deltas_f32(
    deltas: &[Vec<[f64; BASIS]>],
    ping_lo: usize,
    ping_hi: usize,
    c_lo: usize,
    c_hi: usize,
) -> Vec<f32> {
    let n = c_hi - c_lo;
    let mut out = vec![0f32; (ping_hi - ping_lo) * BASIS * n];
    if n == 0 {
        return out;
    }
    out.par_chunks_mut(BASIS * n).enumerate().for_each(|(i, rows)| {
        for c in 0..n {
            let d = &deltas[c_lo + c][ping_lo + i];
            for k in 0..BASIS {
                rows[k * n + c] = d[k] as f32;
            }
        }
    });
    out
}

/// Per ping, the candidate-independent sums of the base residual, in f64:
/// (Σε0, Σε0², Σε0·g_p, Σε0·g_r).
pub fn base_sums_per_ping(input: &EngineInput) -> Vec<CandidateSums> {
    (0..input.ping_count())
        .into_par_iter()
        .map(|p| {
            let mut s = CandidateSums::default();
            for g in &input.groups[input.group_offsets[p]..input.group_offsets[p + 1]] {
                for l in 0..LANES {
                    let e = g.eps0[l];
                    s += CandidateSums { eps: e, eps2: e * e, eps_gp: e * g.g_pitch[l], eps_gr: e * g.g_roll[l] };
                }
            }
            s
        })
        .collect()
}

/// The engine's sums from the shader's: ε = ε0 + Δε, so Σε = Σε0 + ΣΔε,
/// Σε² = Σε0² + 2ΣΔε·ε0 + ΣΔε², Σε·g = Σε0·g + ΣΔε·g.
pub fn add_delta_sums(out: &mut CandidateSums, d: &DeltaSums) {
    out.eps += d.de as f64;
    out.eps2 += 2.0 * d.de_eps0 as f64 + d.de2 as f64;
    out.eps_gp += d.de_gp as f64;
    out.eps_gr += d.de_gr as f64;
}

pub fn fit_f32(f: &HuberFit) -> HuberFitF32 {
    HuberFitF32 {
        intercept: f.intercept as f32,
        slope_pitch: f.slope_pitch as f32,
        slope_roll: f.slope_roll as f32,
        clip: f.clip as f32,
    }
}

pub fn weighted_sums_f64(p: &WeightedSumsF32) -> WeightedSums {
    WeightedSums {
        w: p.w as f64,
        w_gp: p.w_gp as f64,
        w_gr: p.w_gr as f64,
        w_gp2: p.w_gp2 as f64,
        w_gr2: p.w_gr2 as f64,
        w_gpgr: p.w_gpgr as f64,
        w_eps: p.w_eps as f64,
        w_eps2: p.w_eps2 as f64,
        w_eps_gp: p.w_eps_gp as f64,
        w_eps_gr: p.w_eps_gr as f64,
        clipped_r2: p.clipped_r2 as f64,
    }
}

/// Adds each caller's block's f64 sums of ε0 (from [`base_sums_per_ping`]) to every
/// candidate's sums of that block: `out[candidate * blocks + block]`.
pub fn add_base_sums(out: &mut [CandidateSums], base_sums: &[CandidateSums], block_pings: usize) {
    let pings = base_sums.len();
    let block_pings = block_pings.max(1);
    let blocks = pings.div_ceil(block_pings);
    if blocks == 0 {
        return;
    }
    for b in 0..blocks {
        let mut base = CandidateSums::default();
        for s in &base_sums[b * block_pings..((b + 1) * block_pings).min(pings)] {
            base += *s;
        }
        for c in 0..out.len() / blocks {
            out[c * blocks + b] += base;
        }
    }
}

/// Candidates per delta buffer for a chunk of `pings` pings with `blocks` partial blocks,
/// each partial `partial_bytes` long: the deltas and the partials both fit `max_bytes`;
/// a multiple of the workgroup size unless all candidates fit.
pub fn candidate_chunk(candidates: usize, pings: usize, blocks: usize, partial_bytes: usize, max_bytes: u64) -> usize {
    let per_candidate = (pings * BASIS * 4).max(blocks * partial_bytes).max(1) as u64;
    let fit = (max_bytes / per_candidate) as usize;
    if fit >= candidates {
        return candidates.max(1);
    }
    (fit / WORKGROUP_CANDIDATES * WORKGROUP_CANDIDATES).max(WORKGROUP_CANDIDATES).min(candidates)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blocks_nest_in_the_callers_blocks() {
        let (b, owner) = chunk_blocks(100, 300, 70);
        // Caller's blocks: …, 70..140, 140..210, 210..280, 280..350.
        let got: Vec<(u32, u32, usize)> = b.iter().zip(&owner).map(|(b, &o)| (b.ping_lo, b.ping_hi, o)).collect();
        assert_eq!(got, [(0, 40, 1), (40, 104, 2), (104, 110, 2), (110, 174, 3), (174, 180, 3), (180, 200, 4)]);
        let (b, owner) = chunk_blocks(0, 5, usize::MAX);
        assert_eq!((b.len(), owner[0]), (1, 0));
    }

    #[test]
    fn candidate_chunks_are_whole_workgroups() {
        assert_eq!(candidate_chunk(1001, 8000, 125, 20, 1 << 27), 640);
        assert_eq!(candidate_chunk(1001, 100, 2, 20, 1 << 27), 1001);
        assert_eq!(candidate_chunk(10, 1 << 20, 2, 20, 1 << 20), 10);
    }
}
