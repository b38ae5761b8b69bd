// The inputs every sweep shader binds: one chunk of pings (its beam groups), its blocks of
// pings, and the deltas of a chunk of candidates.

@group(0) @binding(0) var<uniform> params: SweepParams;
@group(0) @binding(1) var<storage, read> groups: array<BeamGroup>;
// Groups of ping p of the chunk are group_offsets[p]..group_offsets[p + 1].
@group(0) @binding(2) var<storage, read> group_offsets: array<u32>;
// Row (ping, k) holds Δₖ of every candidate of the chunk, so that neighbouring invocations
// (candidates) read neighbouring words.
@group(0) @binding(3) var<storage, read> deltas: array<f32>;
@group(0) @binding(4) var<storage, read> blocks: array<PingBlock>;

// Candidates one invocation evaluates, held in registers: each beam group loaded serves them
// all. On llvmpipe a load whose address is not a constant costs a scalar loop over the SIMD
// lanes, so the fewer loads per evaluation the better, but more candidates spill registers:
// 2, 4, 8, 16 ran at 2.1, 3.8, 3.6 and 3.3 ×10⁸ evaluations/s there.
// CANDIDATES_PER_INVOCATION (and WORKGROUP_SIZE) are set by the host, from the Rust constants
// (src/engine/gpu/shaders.rs, `host_constants`).

fn ping_deltas(ping: u32, candidate: u32) -> array<f32, 6> {
    let row = ping * 6u;
    let s = params.delta_stride;
    let c = params.candidate_base + candidate;
    return array<f32, 6>(
        deltas[(row + 0u) * s + c],
        deltas[(row + 1u) * s + c],
        deltas[(row + 2u) * s + c],
        deltas[(row + 3u) * s + c],
        deltas[(row + 4u) * s + c],
        deltas[(row + 5u) * s + c],
    );
}

// The deltas of the invocation's candidates c0, c0 + 1, … into `d`; past the last candidate
// of the dispatch, the last one again (evaluated, never written). `d` must be a `var`: a
// dynamic index into a `let` array makes naga copy the whole array at every access (5× slower
// on lavapipe in the innermost loop).
fn load_invocation_deltas(ping: u32, c0: u32, d: ptr<function, array<array<f32, 6>, CANDIDATES_PER_INVOCATION>>) {
    for (var j = 0u; j < CANDIDATES_PER_INVOCATION; j++) {
        (*d)[j] = ping_deltas(ping, min(c0 + j, params.candidates - 1u));
    }
}
