// Robust sweep: one step of iteratively reweighted least squares with Huber's weights, per
// candidate. Laid out as sweep_ls.wgsl (one invocation per block of pings and
// CANDIDATES_PER_INVOCATION candidates). Each candidate brings its current fit
// ε ≈ b0 + b1·g_p + b2·g_r and its clip c = k·s; a beam of residual r from that fit weighs
// w = min(1, c/|r|). The weighted sums give the next fit, and Σ min(r², c²) the next scale
// (Huber's proposal 2). Weights are not linear in ε, so these sums hold ε itself (a
// fraction of depth, ε0 + Δε), not only Δε.
// Keep HuberFitF32 and WeightedSums in sync with src/engine/gpu/layout.rs.

struct HuberFitF32 {
    intercept: f32,
    slope_pitch: f32,
    slope_roll: f32,
    clip: f32,
}

struct WeightedSums {
    w: f32,
    w_gp: f32,
    w_gr: f32,
    w_gp2: f32,
    w_gr2: f32,
    w_gpgr: f32,
    w_eps: f32,
    w_eps2: f32,
    w_eps_gp: f32,
    w_eps_gr: f32,
    clipped_r2: f32,
}

@group(0) @binding(5) var<storage, read_write> partials: array<WeightedSums>;
@group(0) @binding(6) var<storage, read> fits: array<HuberFitF32>;
// Beams of each ping of the chunk: lanes past them are padding and weigh nothing.
@group(0) @binding(7) var<storage, read> ping_beams: array<u32>;

@compute @workgroup_size(WORKGROUP_SIZE)
fn sweep_huber(@builtin(global_invocation_id) gid: vec3<u32>) {
    let b = gid.x;
    if b >= params.blocks {
        return;
    }
    let c0 = gid.y * CANDIDATES_PER_INVOCATION;
    let block = blocks[b];
    var fit: array<HuberFitF32, CANDIDATES_PER_INVOCATION>;
    for (var j = 0u; j < CANDIDATES_PER_INVOCATION; j++) {
        fit[j] = fits[params.candidate_base + min(c0 + j, params.candidates - 1u)];
    }
    var acc: array<WeightedSums, CANDIDATES_PER_INVOCATION>;
    var d: array<array<f32, 6>, CANDIDATES_PER_INVOCATION>;
    for (var p = block.ping_lo; p < block.ping_hi; p++) {
        load_invocation_deltas(p, c0, &d);
        let g_lo = group_offsets[p];
        let beams = ping_beams[p];
        for (var i = g_lo; i < group_offsets[p + 1u]; i++) {
            let g = groups[i];
            let first = 4u * (i - g_lo);
            let live = vec4<f32>(vec4<u32>(first, first + 1u, first + 2u, first + 3u) < vec4<u32>(beams));
            for (var j = 0u; j < CANDIDATES_PER_INVOCATION; j++) {
                let eps = g.eps0 + residual_delta(g, d[j]);
                let f = fit[j];
                let r = eps - (f.intercept + f.slope_pitch * g.g_pitch + f.slope_roll * g.g_roll);
                let ar = abs(r);
                let w = live * select(vec4<f32>(1.0), f.clip / max(ar, vec4<f32>(1e-30)), ar > vec4<f32>(f.clip));
                let rc = min(ar, vec4<f32>(f.clip));
                let w_gp = w * g.g_pitch;
                let w_gr = w * g.g_roll;
                let w_eps = w * eps;
                acc[j].w += lane_sum(w);
                acc[j].w_gp += lane_sum(w_gp);
                acc[j].w_gr += lane_sum(w_gr);
                acc[j].w_gp2 += dot(w_gp, g.g_pitch);
                acc[j].w_gr2 += dot(w_gr, g.g_roll);
                acc[j].w_gpgr += dot(w_gp, g.g_roll);
                acc[j].w_eps += lane_sum(w_eps);
                acc[j].w_eps2 += dot(w_eps, eps);
                acc[j].w_eps_gp += dot(w_eps, g.g_pitch);
                acc[j].w_eps_gr += dot(w_eps, g.g_roll);
                acc[j].clipped_r2 += dot(live * rc, rc);
            }
        }
    }
    for (var j = 0u; j < CANDIDATES_PER_INVOCATION; j++) {
        if c0 + j < params.candidates {
            partials[b * params.candidates + c0 + j] = acc[j];
        }
    }
}
