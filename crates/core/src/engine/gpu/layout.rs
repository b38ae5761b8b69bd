//! The `#[repr(C)]` structs that the GPU engine shares with its WGSL shaders, byte for byte.
//! Each says which WGSL struct it must stay in sync with; a test compares their sizes and
//! field offsets with naga's layout of the shaders (`shaders::tests`).

use bytemuck::{Pod, Zeroable};

/// Four beams in f32, one lane each: `engine::BeamGroup` as the shaders read it.
/// Keep in sync with `BeamGroup` in shaders/shared/beams.wgsl.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Pod, Zeroable)]
pub struct BeamGroupF32 {
    pub eps0: [f32; 4],
    pub u: [[f32; 4]; 6],
    pub g_pitch: [f32; 4],
    pub g_roll: [f32; 4],
}

/// Pings `ping_lo..ping_hi` of a chunk: what one partial sum covers.
/// Keep in sync with `PingBlock` in shaders/shared/beams.wgsl.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Pod, Zeroable)]
pub struct PingBlock {
    pub ping_lo: u32,
    pub ping_hi: u32,
}

/// The uniforms of one sweep dispatch. Keep in sync with `SweepParams` in
/// shaders/shared/beams.wgsl.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Pod, Zeroable)]
pub struct SweepParams {
    pub candidates: u32,
    pub blocks: u32,
    pub delta_stride: u32,
    pub candidate_base: u32,
}

/// One (block, candidate) partial of the least-squares sweep: sums of Δε only.
/// Keep in sync with `DeltaSums` in shaders/sweep_ls.wgsl.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Pod, Zeroable)]
pub struct DeltaSums {
    pub de: f32,
    pub de2: f32,
    pub de_eps0: f32,
    pub de_gp: f32,
    pub de_gr: f32,
}

/// A candidate's current robust fit and clip k·s. Keep in sync with `HuberFitF32` in
/// shaders/sweep_huber.wgsl.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Pod, Zeroable)]
pub struct HuberFitF32 {
    pub intercept: f32,
    pub slope_pitch: f32,
    pub slope_roll: f32,
    pub clip: f32,
}

/// One (block, candidate) partial of the robust sweep. Keep in sync with `WeightedSums` in
/// shaders/sweep_huber.wgsl.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Pod, Zeroable)]
pub struct WeightedSumsF32 {
    pub w: f32,
    pub w_gp: f32,
    pub w_gr: f32,
    pub w_gp2: f32,
    pub w_gr2: f32,
    pub w_gpgr: f32,
    pub w_eps: f32,
    pub w_eps2: f32,
    pub w_eps_gp: f32,
    pub w_eps_gr: f32,
    pub clipped_r2: f32,
}

/// One ping's re-georeferencing. Keep in sync with `PingCorrection` in
/// shaders/georeference.wgsl.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Pod, Zeroable)]
pub struct PingCorrection {
    pub m_minus_i: [[f32; 4]; 3],
    pub vertical_m: f32,
    pub depth_shift_m: f32,
    pub _pad0: u32,
    pub _pad1: u32,
}

/// Keep in sync with `GeoreferenceParams` in shaders/georeference.wgsl.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Pod, Zeroable)]
pub struct GeoreferenceParams {
    pub beams: u32,
    pub _pad0: u32,
    pub _pad1: u32,
    pub _pad2: u32,
}
