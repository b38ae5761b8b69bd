// Beams and blocks as every sweep shader sees them, and the residual change of a candidate.
// Keep in sync with src/engine/gpu/layout.rs (BeamGroupF32, PingBlock, SweepParams).

// Four beams side by side, one lane each (as engine::BeamGroup, in f32). Padding lanes are
// zero and add nothing to any sum.
struct BeamGroup {
    eps0: vec4<f32>,
    u: array<vec4<f32>, 6>,
    g_pitch: vec4<f32>,
    g_roll: vec4<f32>,
}

// Pings ping_lo..ping_hi of the chunk: the pings one partial sum covers.
struct PingBlock {
    ping_lo: u32,
    ping_hi: u32,
}

struct SweepParams {
    // Candidates in this dispatch; a partial's index is block * candidates + candidate.
    candidates: u32,
    // Blocks of pings in `blocks` (the buffer may be longer).
    blocks: u32,
    // Candidates in the delta buffer's rows (the candidate chunk).
    delta_stride: u32,
    // First candidate of this dispatch within the delta buffer's rows.
    candidate_base: u32,
}

// Δε = Σₖ Δₖ·uₖ for the four beams of a group: the change of their residuals from the base
// candidate (engine/mod.rs). No trigonometry: Δ comes from the CPU, computed in f64.
fn residual_delta(g: BeamGroup, d: array<f32, 6>) -> vec4<f32> {
    var de = d[0] * g.u[0];
    de = fma(vec4<f32>(d[1]), g.u[1], de);
    de = fma(vec4<f32>(d[2]), g.u[2], de);
    de = fma(vec4<f32>(d[3]), g.u[3], de);
    de = fma(vec4<f32>(d[4]), g.u[4], de);
    de = fma(vec4<f32>(d[5]), g.u[5], de);
    return de;
}

fn lane_sum(v: vec4<f32>) -> f32 {
    return (v.x + v.y) + (v.z + v.w);
}
