//! Which engine a piece of work runs on. Least squares has per-ping beam moments, so every
//! candidate costs a few dozen operations a ping on any device: `auto` takes the factorised
//! CPU engine. Work that weighs every beam (the robust metric's exact fit, the joint model's
//! grid check) is the GPU's kind: `auto` takes a hardware adapter where there is one, and the
//! factorised engine where there is none.

use super::{cpu::CpuEngine, gpu::GpuEngine, gpu::GpuError, moments::MomentsEngine, Engine};

/// The engine asked for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum Backend {
    /// The factorised engine for least squares; for work on every beam a hardware GPU where
    /// there is one (a software adapter such as lavapipe only if WGPU_ADAPTER_NAME names it),
    /// else the factorised engine.
    Auto,
    /// The f64 reference: every beam under every candidate.
    Cpu,
    /// f64, factorised per ping: the fast path for least squares.
    Moments,
    /// WGSL through wgpu, any adapter (WGPU_BACKEND and WGPU_ADAPTER_NAME choose it).
    Gpu,
}

/// The engine chosen.
pub enum ChosenEngine {
    Cpu(CpuEngine),
    Moments(MomentsEngine),
    /// Boxed: a GPU engine holds its device, queue and pipelines.
    Gpu(Box<GpuEngine>),
}

impl ChosenEngine {
    pub fn engine(&self) -> &dyn Engine {
        match self {
            ChosenEngine::Cpu(e) => e,
            ChosenEngine::Moments(e) => e,
            ChosenEngine::Gpu(e) => e.as_ref(),
        }
    }
}

/// The engine for `backend`, for work on beam moments (`per_beam` false) or on every beam,
/// and for `auto` what it chose and why, to be said to the user. `gpu` without an adapter is
/// an error; `auto` without one falls back to the factorised engine.
pub fn choose(backend: Backend, per_beam: bool) -> Result<(ChosenEngine, Option<String>), GpuError> {
    Ok(match backend {
        Backend::Cpu => (ChosenEngine::Cpu(CpuEngine), None),
        Backend::Moments => (ChosenEngine::Moments(MomentsEngine), None),
        Backend::Gpu => (ChosenEngine::Gpu(Box::new(GpuEngine::new()?)), None),
        Backend::Auto if !per_beam => (ChosenEngine::Moments(MomentsEngine), None),
        Backend::Auto => match GpuEngine::new_hardware() {
            Ok(g) => {
                let said = format!("backend auto: {}", g.name());
                (ChosenEngine::Gpu(Box::new(g)), Some(said))
            }
            Err(e) => (
                ChosenEngine::Moments(MomentsEngine),
                Some(format!("backend auto: {e}; using the factorised CPU engine")),
            ),
        },
    })
}
