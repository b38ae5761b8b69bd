//! The GPU engine: WGSL compute shaders (shaders/) evaluate every candidate over every beam
//! in f32 and reduce the sums per (candidate, block of pings); the host finishes in f64.
//!
//! Numerics (DESIGN.md): no trigonometry in a shader. The host computes each ping's
//! coefficient differences from the base candidate in f64 and uploads them as f32; the
//! least-squares shader sums only terms of Δε (the change of a beam's residual) and the host
//! adds the candidate-independent sums of ε0 in f64. Bindings stay within the device's
//! limits: the input is cut into chunks of pings, the candidates into chunks of whole
//! workgroups. An input's beams can stay on the device across sweeps ([`GpuEngine::upload`]),
//! which is what `mrualign bench` times apart from the sweep.

pub mod correct;
pub mod device;
pub mod layout;
pub mod plan;
pub mod shaders;
pub mod sweep;
pub mod twins;

use super::{check_fits, CandidateSums, Engine, EngineError, EngineInput, HuberFit, WeightedSums, BASIS};
use device::GpuContext;
use shaders::Shader;
pub use sweep::{ResidentCandidates, ResidentInput};

#[derive(Debug, thiserror::Error)]
pub enum GpuError {
    #[error(
        "no GPU adapter (backends {backends}); install a Vulkan driver (mesa-vulkan-drivers gives lavapipe) or use --backend cpu"
    )]
    NoAdapter { backends: String },
    #[error("WGPU_ADAPTER_NAME={wanted:?} matches none of the adapters ({})", available.join(", "))]
    AdapterNotFound { wanted: String, available: Vec<String> },
    #[error("{adapter}: cannot open the device: {source}")]
    RequestDevice {
        adapter: String,
        #[source]
        source: wgpu::RequestDeviceError,
    },
    #[error("shader {shader}: {message}")]
    Shader { shader: &'static str, message: String },
    #[error("{what}: {source}")]
    Wgpu {
        what: &'static str,
        #[source]
        source: wgpu::Error,
    },
    #[error("waiting for the GPU: {0}")]
    Poll(#[source] wgpu::PollError),
    #[error("reading results back: the map callback never ran")]
    MapNeverRan,
    #[error("reading results back: {0}")]
    Map(#[source] wgpu::BufferAsyncError),
    #[error("reading results back: {0}")]
    MappedRange(#[source] wgpu::MapRangeError),
    #[error("ping {ping} alone needs more than the {limit_bytes} bytes one binding may hold")]
    PingTooLarge { ping: usize, limit_bytes: u64 },
    #[error("a dispatch of {columns}×{rows} workgroups is more than the device allows")]
    TooManyWorkgroups { columns: usize, rows: usize },
    #[error("the line: candidate {candidate} has coefficients for {given} pings, the input has {pings}")]
    CandidatePings { candidate: usize, given: usize, pings: usize },
    /// The line's arrays do not fit together.
    #[error("the line: {0}")]
    LineShape(#[source] crate::survey::ShapeError),
    #[error("the only adapter is a software one ({adapter}), slower than the CPU engine")]
    SoftwareOnly { adapter: String },
}

/// The GPU engine on one device.
pub struct GpuEngine {
    ctx: GpuContext,
    sweep_ls: wgpu::ComputePipeline,
    sweep_huber: wgpu::ComputePipeline,
    georeference: wgpu::ComputePipeline,
    max_binding_bytes: u64,
}

impl GpuEngine {
    /// Opens the device the environment asks for (or the best there is, a software
    /// rasterizer such as lavapipe included) and builds the pipelines.
    pub fn new() -> Result<Self, GpuError> {
        Self::with_context(GpuContext::new(false)?)
    }

    /// As [`new`](Self::new), but a software rasterizer only where WGPU_ADAPTER_NAME names
    /// it: on lavapipe the engine is slower than the CPU engine (`--backend auto`).
    pub fn new_hardware() -> Result<Self, GpuError> {
        Self::with_context(GpuContext::new(true)?)
    }

    fn with_context(ctx: GpuContext) -> Result<Self, GpuError> {
        Ok(Self {
            sweep_ls: pipeline(&ctx, Shader::SweepLs)?,
            sweep_huber: pipeline(&ctx, Shader::SweepHuber)?,
            georeference: pipeline(&ctx, Shader::Georeference)?,
            max_binding_bytes: ctx.max_binding_bytes(),
            ctx,
        })
    }

    /// The adapter's name, e.g. "llvmpipe (LLVM 15.0.6, 256 bits)".
    pub fn adapter(&self) -> &str {
        &self.ctx.info.name
    }

    pub fn adapter_info(&self) -> &wgpu::AdapterInfo {
        &self.ctx.info
    }

    /// Caps every binding at `bytes` (the tests use it to force chunks).
    pub fn with_max_binding_bytes(mut self, bytes: u64) -> Self {
        self.max_binding_bytes = bytes.min(self.ctx.max_binding_bytes());
        self
    }
}

fn pipeline(ctx: &GpuContext, shader: Shader) -> Result<wgpu::ComputePipeline, GpuError> {
    // naga first: its message is the useful one.
    shader.module()?;
    let src = shader.source();
    ctx.checked("pipeline", || {
        let module = ctx.device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some(shader.entry_point()),
            source: wgpu::ShaderSource::Wgsl(src.into()),
        });
        ctx.device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some(shader.entry_point()),
            layout: None,
            module: &module,
            entry_point: Some(shader.entry_point()),
            compilation_options: Default::default(),
            cache: None,
        })
    })
    .map_err(|e| match e {
        GpuError::Wgpu { source, .. } => GpuError::Shader { shader: shader.entry_point(), message: source.to_string() },
        e => e,
    })
}

impl Engine for GpuEngine {
    fn name(&self) -> String {
        format!("gpu: {}", self.adapter())
    }

    fn sweep(
        &self,
        input: &EngineInput,
        alphas: &[f64],
        block_pings: usize,
    ) -> Result<Vec<CandidateSums>, EngineError> {
        let resident = self.upload(input)?;
        let cands = self.upload_candidates(&resident, input, alphas)?;
        Ok(self.sweep_resident(&resident, &cands, block_pings)?)
    }

    fn sweep_deltas(
        &self,
        input: &EngineInput,
        deltas: &[Vec<[f64; BASIS]>],
        block_pings: usize,
    ) -> Result<Vec<CandidateSums>, EngineError> {
        let resident = self.upload(input)?;
        let cands = self.upload_candidate_deltas(&resident, deltas)?;
        Ok(self.sweep_resident(&resident, &cands, block_pings)?)
    }

    fn huber(&self) -> Option<&dyn crate::engine::HuberEngine> {
        Some(self)
    }
}

impl crate::engine::HuberEngine for GpuEngine {
    fn sweep_huber(
        &self,
        input: &EngineInput,
        alphas: &[f64],
        fits: &[HuberFit],
        block_pings: usize,
    ) -> Result<Vec<WeightedSums>, EngineError> {
        check_fits(alphas, fits)?;
        let resident = self.upload(input)?;
        let cands = self.upload_candidates(&resident, input, alphas)?;
        Ok(self.sweep_huber_resident(&resident, &cands, fits, block_pings)?)
    }
}
