// Least-squares sweep. One invocation per (block of pings, CANDIDATES_PER_INVOCATION
// candidates): it loops over the block's pings and their beam groups with no barrier and
// writes one partial per (block, candidate). Neighbouring invocations take neighbouring
// blocks, so every lane loads beams of its own. Measured on lavapipe against one
// invocation per candidate (every lane loading the same beams, 2.5× slower) and one
// workgroup per ping with a tree reduction per candidate (barriers, 25× slower).
//
// It sums only terms of Δε, the change of each beam's residual from the base candidate; the
// host adds the candidate-independent sums of ε0 in f64, so f32 never holds a cancellation
// of large against small. Keep DeltaSums in sync with src/engine/gpu/layout.rs.

struct DeltaSums {
    de: f32,
    de2: f32,
    de_eps0: f32,
    de_gp: f32,
    de_gr: f32,
}

@group(0) @binding(5) var<storage, read_write> partials: array<DeltaSums>;

@compute @workgroup_size(WORKGROUP_SIZE)
fn sweep_ls(@builtin(global_invocation_id) gid: vec3<u32>) {
    let b = gid.x;
    if b >= params.blocks {
        return;
    }
    let c0 = gid.y * CANDIDATES_PER_INVOCATION;
    let block = blocks[b];
    var acc: array<DeltaSums, CANDIDATES_PER_INVOCATION>;
    var d: array<array<f32, 6>, CANDIDATES_PER_INVOCATION>;
    for (var p = block.ping_lo; p < block.ping_hi; p++) {
        load_invocation_deltas(p, c0, &d);
        for (var i = group_offsets[p]; i < group_offsets[p + 1u]; i++) {
            let g = groups[i];
            for (var j = 0u; j < CANDIDATES_PER_INVOCATION; j++) {
                let de = residual_delta(g, d[j]);
                acc[j].de += lane_sum(de);
                acc[j].de2 += dot(de, de);
                acc[j].de_eps0 += dot(de, g.eps0);
                acc[j].de_gp += dot(de, g.g_pitch);
                acc[j].de_gr += dot(de, g.g_roll);
            }
        }
    }
    for (var j = 0u; j < CANDIDATES_PER_INVOCATION; j++) {
        if c0 + j < params.candidates {
            partials[b * params.candidates + c0 + j] = acc[j];
        }
    }
}
