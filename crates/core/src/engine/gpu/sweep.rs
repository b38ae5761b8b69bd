//! Sweeps on the device: an input's beams put there once ([`ResidentInput`]), the
//! coefficient differences of a set of candidates ([`ResidentCandidates`]), and the
//! dispatches of either sweep shader over every chunk of pings and candidates, whose
//! partials the host adds up in f64.

use super::device::GpuContext;
use super::layout::{DeltaSums, HuberFitF32, SweepParams, WeightedSumsF32};
use super::plan::{self, MAX_WORKGROUPS};
use super::twins::CANDIDATES_PER_INVOCATION;
use super::{GpuEngine, GpuError};
use crate::engine::{CandidateSums, EngineInput, HuberFit, WeightedSums, BASIS};

pub(super) const STORAGE: wgpu::BufferUsages = wgpu::BufferUsages::STORAGE.union(wgpu::BufferUsages::COPY_DST);

/// One chunk of an input's pings on the device.
struct ResidentChunk {
    ping_lo: usize,
    ping_hi: usize,
    groups: wgpu::Buffer,
    group_offsets: wgpu::Buffer,
    ping_beams: wgpu::Buffer,
}

/// An input's beams on the device, with the host's f64 sums of its base residuals.
pub struct ResidentInput {
    chunks: Vec<ResidentChunk>,
    base_sums: Vec<CandidateSums>,
    pings: usize,
}

/// The coefficient differences of a set of candidates for a resident input: per chunk of
/// pings, buffers of whole workgroups of candidates.
pub struct ResidentCandidates {
    candidates: usize,
    /// Per chunk of pings: (first candidate, candidates, buffer).
    deltas: Vec<Vec<(usize, usize, wgpu::Buffer)>>,
}

/// What a sweep dispatch binds beyond the shared inputs.
enum Kernel<'a> {
    Ls,
    /// Fits of every candidate of the sweep.
    Huber(&'a [HuberFitF32]),
}

fn entry(binding: u32, buffer: &wgpu::Buffer) -> wgpu::BindGroupEntry<'_> {
    wgpu::BindGroupEntry { binding, resource: buffer.as_entire_binding() }
}

impl GpuEngine {
    /// Puts the beams of `input` on the device.
    pub fn upload(&self, input: &EngineInput) -> Result<ResidentInput, GpuError> {
        let ranges = plan::chunk_ranges(input, self.max_binding_bytes)
            .map_err(|ping| GpuError::PingTooLarge { ping, limit_bytes: self.max_binding_bytes })?;
        let mut chunks = Vec::with_capacity(ranges.len());
        for (lo, hi) in ranges {
            let data = plan::chunk_data(input, lo, hi);
            let beams: Vec<u32> = (lo..hi).map(|p| input.beams_in_ping(p) as u32).collect();
            let ctx = &self.ctx;
            chunks.push(ResidentChunk {
                ping_lo: lo,
                ping_hi: hi,
                groups: ctx.buffer_init("beam groups", bytemuck::cast_slice(&data.groups), STORAGE)?,
                group_offsets: ctx.buffer_init("group offsets", bytemuck::cast_slice(&data.group_offsets), STORAGE)?,
                ping_beams: ctx.buffer_init("ping beams", bytemuck::cast_slice(&beams), STORAGE)?,
            });
        }
        Ok(ResidentInput { chunks, base_sums: plan::base_sums_per_ping(input), pings: input.ping_count() })
    }

    /// Puts the coefficient differences of candidates `alphas` (radians) on the device.
    pub fn upload_candidates(
        &self,
        resident: &ResidentInput,
        input: &EngineInput,
        alphas: &[f64],
    ) -> Result<ResidentCandidates, GpuError> {
        let alpha_sc: Vec<(f64, f64)> = alphas.iter().map(|a| a.sin_cos()).collect();
        let mut deltas = Vec::with_capacity(resident.chunks.len());
        for ch in &resident.chunks {
            let per = plan::candidate_chunk(alphas.len(), ch.ping_hi - ch.ping_lo, 0, 0, self.max_binding_bytes);
            let mut bufs = Vec::new();
            for lo in (0..alphas.len()).step_by(per) {
                let hi = (lo + per).min(alphas.len());
                let d = plan::deltas_f32(input, ch.ping_lo, ch.ping_hi, &alpha_sc[lo..hi]);
                bufs.push((lo, hi - lo, self.ctx.buffer_init("deltas", bytemuck::cast_slice(&d), STORAGE)?));
            }
            deltas.push(bufs);
        }
        Ok(ResidentCandidates { candidates: alphas.len(), deltas })
    }

    /// Candidates given as per-ping coefficient differences (`deltas[candidate][ping]`, any
    /// attitude model: mounting.rs) put on the device.
    pub fn upload_candidate_deltas(
        &self,
        resident: &ResidentInput,
        given: &[Vec<[f64; BASIS]>],
    ) -> Result<ResidentCandidates, GpuError> {
        if let Some(c) = given.iter().position(|d| d.len() != resident.pings) {
            return Err(GpuError::CandidatePings { candidate: c, given: given[c].len(), pings: resident.pings });
        }
        let mut deltas = Vec::with_capacity(resident.chunks.len());
        for ch in &resident.chunks {
            let per = plan::candidate_chunk(given.len(), ch.ping_hi - ch.ping_lo, 0, 0, self.max_binding_bytes);
            let mut bufs = Vec::new();
            for lo in (0..given.len()).step_by(per) {
                let hi = (lo + per).min(given.len());
                let d = plan::given_deltas_f32(given, ch.ping_lo, ch.ping_hi, lo, hi);
                bufs.push((lo, hi - lo, self.ctx.buffer_init("deltas", bytemuck::cast_slice(&d), STORAGE)?));
            }
            deltas.push(bufs);
        }
        Ok(ResidentCandidates { candidates: given.len(), deltas })
    }

    /// The least-squares sums of every candidate per block of `block_pings` pings, as
    /// `Engine::sweep` returns them, for data already on the device.
    pub fn sweep_resident(
        &self,
        resident: &ResidentInput,
        cands: &ResidentCandidates,
        block_pings: usize,
    ) -> Result<Vec<CandidateSums>, GpuError> {
        let block_pings = block_pings.max(1);
        let blocks_out = resident.pings.div_ceil(block_pings);
        let mut out = vec![CandidateSums::default(); cands.candidates * blocks_out];
        self.dispatch_sweeps(resident, cands, block_pings, Kernel::Ls, |c, b, part: &DeltaSums| {
            plan::add_delta_sums(&mut out[c * blocks_out + b], part)
        })?;
        // The candidate-independent sums of ε0, in f64.
        plan::add_base_sums(&mut out, &resident.base_sums, block_pings);
        Ok(out)
    }

    /// The robust sums of every candidate under its fit, as `Engine::sweep_huber` returns
    /// them, for data already on the device.
    pub fn sweep_huber_resident(
        &self,
        resident: &ResidentInput,
        cands: &ResidentCandidates,
        fits: &[HuberFit],
        block_pings: usize,
    ) -> Result<Vec<WeightedSums>, GpuError> {
        let block_pings = block_pings.max(1);
        let blocks_out = resident.pings.div_ceil(block_pings);
        let fits32: Vec<HuberFitF32> = fits.iter().map(plan::fit_f32).collect();
        let mut out = vec![WeightedSums::default(); cands.candidates * blocks_out];
        self.dispatch_sweeps(resident, cands, block_pings, Kernel::Huber(&fits32), |c, b, p: &WeightedSumsF32| {
            out[c * blocks_out + b] += plan::weighted_sums_f64(p)
        })?;
        Ok(out)
    }

    /// Every dispatch of a sweep; `add(candidate, caller's block, partial)` for each partial.
    fn dispatch_sweeps<P: bytemuck::Pod>(
        &self,
        resident: &ResidentInput,
        cands: &ResidentCandidates,
        block_pings: usize,
        kernel: Kernel,
        mut add: impl FnMut(usize, usize, &P),
    ) -> Result<(), GpuError> {
        let ctx: &GpuContext = &self.ctx;
        let pipeline = match kernel {
            Kernel::Ls => &self.sweep_ls,
            Kernel::Huber(_) => &self.sweep_huber,
        };
        let partial_bytes = std::mem::size_of::<P>();
        for (ch, deltas) in resident.chunks.iter().zip(&cands.deltas) {
            let (blocks, owner) = plan::chunk_blocks(ch.ping_lo, ch.ping_hi, block_pings);
            let blocks_buf = ctx.buffer_init("ping blocks", bytemuck::cast_slice(&blocks), STORAGE)?;
            for (cand_lo, n, delta_buf) in deltas {
                let fits_buf = match kernel {
                    Kernel::Ls => None,
                    Kernel::Huber(f) => {
                        Some(ctx.buffer_init("fits", bytemuck::cast_slice(&f[*cand_lo..cand_lo + n]), STORAGE)?)
                    }
                };
                // Candidates per dispatch: the partials must fit a binding too.
                let per = plan::candidate_chunk(*n, 0, blocks.len(), partial_bytes, self.max_binding_bytes);
                for sub in (0..*n).step_by(per) {
                    let m = per.min(n - sub);
                    let bytes = (blocks.len() * m * partial_bytes) as u64;
                    let partials =
                        ctx.buffer("partials", bytes, wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC)?;
                    let params = SweepParams {
                        candidates: m as u32,
                        blocks: blocks.len() as u32,
                        delta_stride: *n as u32,
                        candidate_base: sub as u32,
                    };
                    let rows = m.div_ceil(CANDIDATES_PER_INVOCATION as usize);
                    let columns = blocks.len().div_ceil(plan::WORKGROUP_SIZE);
                    if rows > MAX_WORKGROUPS || columns > MAX_WORKGROUPS {
                        return Err(GpuError::TooManyWorkgroups { columns, rows });
                    }
                    ctx.checked("sweep dispatch", || {
                        let params_buf = ctx.uniform(bytemuck::bytes_of(&params));
                        let mut entries = vec![
                            entry(0, &params_buf),
                            entry(1, &ch.groups),
                            entry(2, &ch.group_offsets),
                            entry(3, delta_buf),
                            entry(4, &blocks_buf),
                            entry(5, &partials),
                        ];
                        if let Some(f) = &fits_buf {
                            entries.push(entry(6, f));
                            entries.push(entry(7, &ch.ping_beams));
                        }
                        let bind = ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
                            label: Some("sweep"),
                            layout: &pipeline.get_bind_group_layout(0),
                            entries: &entries,
                        });
                        let mut enc =
                            ctx.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("sweep") });
                        {
                            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor::default());
                            pass.set_pipeline(pipeline);
                            pass.set_bind_group(0, &bind, &[]);
                            pass.dispatch_workgroups(columns as u32, rows as u32, 1);
                        }
                        ctx.queue.submit([enc.finish()]);
                    })?;
                    let bytes = ctx.read_back(&partials, bytes)?;
                    let parts: &[P] = bytemuck::cast_slice(&bytes);
                    for (bi, &b) in owner.iter().enumerate() {
                        for c in 0..m {
                            add(cand_lo + sub + c, b, &parts[bi * m + c]);
                        }
                    }
                }
            }
        }
        Ok(())
    }
}
