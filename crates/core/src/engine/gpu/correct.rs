//! Correction on the GPU: every valid beam of a line re-georeferenced in one pass of
//! shaders/georeference.wgsl, held to [`crate::correct::correct_line`] (the tests ask 1 mm).
//! The host composes each ping's rotation in f64 and the shader returns small changes, which
//! the host adds to the f64 beams.

use super::layout::{GeoreferenceParams, PingCorrection};
use super::plan::{MAX_WORKGROUPS, WORKGROUP_SIZE};
use super::sweep::STORAGE;
use super::{GpuEngine, GpuError};
use crate::correct::Correction;
use crate::geometry::{self, RollPitch};
use crate::survey::Line;
use nalgebra::Matrix3;

/// Per ping: M − I with M = A(vessel)·A(measured)ᵀ, heave + δi′ and δi′ − δi (module comment of
/// georeference.wgsl), all from f64.
pub fn ping_corrections(line: &Line, c: &Correction) -> Vec<PingCorrection> {
    let alpha = c.alpha_deg.to_radians();
    let lever_new = c.lever_arm_m.unwrap_or(line.lever_arm_m);
    (0..line.ping_count())
        .map(|p| {
            let measured = RollPitch::new(line.pings.roll[p], line.pings.pitch[p]);
            let vessel = geometry::vessel_from_mru(measured, alpha);
            let m =
                geometry::level_rotation(vessel) * geometry::level_rotation(measured).transpose() - Matrix3::identity();
            let induced_old = geometry::induced_heave_m(line.lever_arm_m, measured);
            let induced_new = geometry::induced_heave_m(lever_new, vessel);
            PingCorrection {
                m_minus_i: std::array::from_fn(|r| [m[(r, 0)] as f32, m[(r, 1)] as f32, m[(r, 2)] as f32, 0.0]),
                vertical_m: (line.pings.heave_m[p] + induced_old) as f32,
                depth_shift_m: (induced_old - induced_new) as f32,
                ..Default::default()
            }
        })
        .collect()
}

/// The valid beams of a line as the shader reads them: (along, across, depth, 0), their
/// pings, and their indices in the line.
pub fn valid_beams(line: &Line) -> (Vec<[f32; 4]>, Vec<u32>, Vec<usize>) {
    let b = &line.beams;
    let (mut beams, mut pings, mut index) = (Vec::new(), Vec::new(), Vec::new());
    for p in 0..line.ping_count() {
        for j in line.beam_range(p) {
            if b.valid[j] {
                beams.push([b.along_m[j] as f32, b.across_m[j] as f32, b.depth_m[j] as f32, 0.0]);
                pings.push(p as u32);
                index.push(j);
            }
        }
    }
    (beams, pings, index)
}

/// The corrected copy of the line, `out`, given the changes of its valid beams.
pub fn apply_changes(line: &Line, c: &Correction, index: &[usize], moved: &[[f32; 4]]) -> Line {
    let alpha = c.alpha_deg.to_radians();
    let mut out = line.clone();
    for p in 0..line.ping_count() {
        let vessel = geometry::vessel_from_mru(RollPitch::new(line.pings.roll[p], line.pings.pitch[p]), alpha);
        out.pings.roll[p] = vessel.roll;
        out.pings.pitch[p] = vessel.pitch;
    }
    for (&j, d) in index.iter().zip(moved) {
        out.beams.along_m[j] += d[0] as f64;
        out.beams.across_m[j] += d[1] as f64;
        out.beams.depth_m[j] += d[2] as f64;
    }
    out.lever_arm_m = c.lever_arm_m.unwrap_or(line.lever_arm_m);
    out
}

impl GpuEngine {
    /// [`crate::correct::correct_line`] on the device.
    pub fn correct_line(&self, line: &Line, c: &Correction) -> Result<Line, GpuError> {
        line.validate_shape().map_err(GpuError::LineShape)?;
        let ctx = &self.ctx;
        let pings = ping_corrections(line, c);
        let (beams, beam_ping, index) = valid_beams(line);
        let pings_buf = ctx.buffer_init("ping corrections", bytemuck::cast_slice(&pings), STORAGE)?;
        if pings.len() * std::mem::size_of::<PingCorrection>() > self.max_binding_bytes as usize {
            return Err(GpuError::PingTooLarge { ping: 0, limit_bytes: self.max_binding_bytes });
        }
        let per = (self.max_binding_bytes as usize / 16).clamp(WORKGROUP_SIZE, MAX_WORKGROUPS * WORKGROUP_SIZE * 64);
        let mut moved = Vec::with_capacity(beams.len());
        for lo in (0..beams.len()).step_by(per) {
            let hi = (lo + per).min(beams.len());
            let n = hi - lo;
            let beams_buf = ctx.buffer_init("beams", bytemuck::cast_slice(&beams[lo..hi]), STORAGE)?;
            let ping_buf = ctx.buffer_init("beam pings", bytemuck::cast_slice(&beam_ping[lo..hi]), STORAGE)?;
            let bytes = (n * 16) as u64;
            let out = ctx.buffer("moved", bytes, wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC)?;
            let groups = n.div_ceil(WORKGROUP_SIZE);
            let (x, y) = (groups.min(MAX_WORKGROUPS), groups.div_ceil(MAX_WORKGROUPS));
            ctx.checked("georeference dispatch", || {
                let params =
                    ctx.uniform(bytemuck::bytes_of(&GeoreferenceParams { beams: n as u32, ..Default::default() }));
                let layout = self.georeference.get_bind_group_layout(0);
                let entries: Vec<wgpu::BindGroupEntry> = [&params, &pings_buf, &beams_buf, &ping_buf, &out]
                    .iter()
                    .enumerate()
                    .map(|(i, b)| wgpu::BindGroupEntry { binding: i as u32, resource: b.as_entire_binding() })
                    .collect();
                let bind = ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
                    label: Some("georeference"),
                    layout: &layout,
                    entries: &entries,
                });
                let mut enc = ctx.device.create_command_encoder(&wgpu::CommandEncoderDescriptor::default());
                {
                    let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor::default());
                    pass.set_pipeline(&self.georeference);
                    pass.set_bind_group(0, &bind, &[]);
                    pass.dispatch_workgroups(x as u32, y as u32, 1);
                }
                ctx.queue.submit([enc.finish()]);
            })?;
            if n > 0 {
                moved.extend_from_slice(bytemuck::cast_slice::<u8, [f32; 4]>(&ctx.read_back(&out, bytes)?));
            }
        }
        Ok(apply_changes(line, c, &index, &moved))
    }
}
