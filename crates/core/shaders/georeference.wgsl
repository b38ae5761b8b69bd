// Correction on the GPU (paper §2.3 step 3): every beam of a line re-georeferenced in one
// pass. The host composes, per ping and in f64, the rotation from the attitude the sonar
// applied to the corrected one, M = A(p, r)·A(p′, r′)ᵀ, and uploads M − I; the beam's level
// vector from the transducer is q = (along, across, depth + heave + δi′), and the shader
// returns the change of the beam, (M − I)·q + (0, 0, δi′ − δi): small numbers, which the host
// adds to the f64 beam. Keep PingCorrection and GeoreferenceParams in sync with
// src/engine/gpu/layout.rs.

struct PingCorrection {
    // Rows of M − I (w unused).
    m_minus_i: array<vec4<f32>, 3>,
    // heave + δi′: from the recorded depth to the vertical below the transducer.
    vertical_m: f32,
    // δi′ − δi: the change of induced heave.
    depth_shift_m: f32,
    _pad0: u32,
    _pad1: u32,
}

struct GeoreferenceParams {
    // Beams in this dispatch.
    beams: u32,
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
}

@group(0) @binding(0) var<uniform> params: GeoreferenceParams;
@group(0) @binding(1) var<storage, read> pings: array<PingCorrection>;
// Per beam of the dispatch: (along, across, depth) in metres; w unused.
@group(0) @binding(2) var<storage, read> beams: array<vec4<f32>>;
// The ping (its index in `pings`) of each beam of the dispatch.
@group(0) @binding(3) var<storage, read> beam_ping: array<u32>;
@group(0) @binding(4) var<storage, read_write> moved: array<vec4<f32>>;

@compute @workgroup_size(WORKGROUP_SIZE)
fn georeference(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) n: vec3<u32>) {
    let j = gid.x + gid.y * n.x * 64u;
    if j >= params.beams {
        return;
    }
    let c = pings[beam_ping[j]];
    let b = beams[j];
    let q = vec3<f32>(b.x, b.y, b.z + c.vertical_m);
    moved[j] = vec4<f32>(dot(c.m_minus_i[0].xyz, q), dot(c.m_minus_i[1].xyz, q), dot(c.m_minus_i[2].xyz, q) + c.depth_shift_m, 0.0);
}
