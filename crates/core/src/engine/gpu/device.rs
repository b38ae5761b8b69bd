//! The headless wgpu device: adapter choice through the environment (`WGPU_BACKEND`,
//! `WGPU_ADAPTER_NAME`), the adapter's own limits, and the few operations the engine needs
//! (buffers, a dispatch, a readback), each failure a [`GpuError`] rather than a panic:
//! wgpu reports validation and out-of-memory errors through error scopes, which every
//! operation here opens and closes.

use super::GpuError;
use wgpu::util::DeviceExt;

/// The smallest buffer made: larger than any one element a shader binds.
const MIN_BUFFER_BYTES: usize = 256;

/// A device and its queue, and what was chosen.
pub struct GpuContext {
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
    pub info: wgpu::AdapterInfo,
    pub limits: wgpu::Limits,
}

/// The ranking of adapters when the environment does not name one: real GPUs first, and
/// the native APIs before OpenGL.
fn adapter_rank(info: &wgpu::AdapterInfo) -> (u8, u8) {
    let device = match info.device_type {
        wgpu::DeviceType::DiscreteGpu => 0,
        wgpu::DeviceType::IntegratedGpu => 1,
        wgpu::DeviceType::VirtualGpu => 2,
        wgpu::DeviceType::Other => 3,
        wgpu::DeviceType::Cpu => 4,
    };
    let backend = match info.backend {
        wgpu::Backend::Vulkan | wgpu::Backend::Metal | wgpu::Backend::Dx12 => 0,
        _ => 1,
    };
    (device, backend)
}

/// On a machine without a desktop session, Mesa's implicit Vulkan layer that orders devices
/// by the session's default (VK_LAYER_MESA_device_select) tries to reach a Wayland display
/// and prints "error: XDG_RUNTIME_DIR is invalid or not set in the environment." twice on
/// every probe, whatever the run does. Where there is no such session (no valid
/// XDG_RUNTIME_DIR) it has nothing to order by, so it is turned off for this process
/// (NODEVICE_SELECT=1, the switch its manifest declares), unless the user set that variable.
fn quiet_headless_probe() {
    let session = std::env::var_os("XDG_RUNTIME_DIR").is_some_and(|d| std::path::Path::new(&d).is_dir());
    if !session && std::env::var_os("NODEVICE_SELECT").is_none() {
        // Set before the instance exists and before the estimate's threads read the
        // environment (the engine is chosen first).
        std::env::set_var("NODEVICE_SELECT", "1");
    }
}

impl GpuContext {
    /// Opens the adapter the environment asks for, else the best one there is; with
    /// `hardware_only`, refuses a software rasterizer unless WGPU_ADAPTER_NAME names it.
    pub fn new(hardware_only: bool) -> Result<Self, GpuError> {
        pollster::block_on(Self::new_async(hardware_only))
    }

    async fn new_async(hardware_only: bool) -> Result<Self, GpuError> {
        quiet_headless_probe();
        let mut desc = wgpu::InstanceDescriptor::new_without_display_handle_from_env();
        // Without WGPU_BACKEND: Vulkan, Metal or DX12 (OpenGL's compute is no better, and
        // probing it prints EGL's complaints on headless machines).
        desc.backends = wgpu::Backends::from_env().unwrap_or(wgpu::Backends::PRIMARY);
        let backends = desc.backends;
        let instance = wgpu::Instance::new(desc);
        let mut adapters = instance.enumerate_adapters(backends).await;
        // The noop backend is no device to compute on.
        adapters.retain(|a| a.get_info().backend != wgpu::Backend::Noop);
        let names: Vec<String> =
            adapters.iter().map(|a| format!("{} ({:?})", a.get_info().name, a.get_info().backend)).collect();
        let wanted = std::env::var("WGPU_ADAPTER_NAME").ok().map(|s| s.to_lowercase());
        let adapter = match &wanted {
            Some(w) => adapters
                .into_iter()
                .find(|a| a.get_info().name.to_lowercase().contains(w.as_str()))
                .ok_or_else(|| GpuError::AdapterNotFound { wanted: w.clone(), available: names.clone() })?,
            None => adapters
                .into_iter()
                .min_by_key(|a| adapter_rank(&a.get_info()))
                .ok_or_else(|| GpuError::NoAdapter { backends: format!("{backends:?}") })?,
        };
        let info = adapter.get_info();
        if hardware_only && wanted.is_none() && info.device_type == wgpu::DeviceType::Cpu {
            return Err(GpuError::SoftwareOnly { adapter: info.name });
        }
        let limits = adapter.limits();
        let (device, queue) = adapter
            .request_device(&wgpu::DeviceDescriptor {
                label: Some("mrualign"),
                required_features: wgpu::Features::empty(),
                required_limits: limits.clone(),
                experimental_features: wgpu::ExperimentalFeatures::disabled(),
                memory_hints: wgpu::MemoryHints::Performance,
                trace: wgpu::Trace::Off,
            })
            .await
            .map_err(|source| GpuError::RequestDevice { adapter: info.name.clone(), source })?;
        // Every operation runs in error scopes (`checked`); anything that escapes them is
        // reported, not turned into a panic as wgpu's default handler would.
        device.on_uncaptured_error(std::sync::Arc::new(|e: wgpu::Error| eprintln!("mrualign: GPU error: {e}")));
        Ok(Self { device, queue, info, limits })
    }

    /// The largest storage binding the engine makes: the device's limit, at most 1 GiB so
    /// that one chunk never holds the whole memory of a small card.
    pub fn max_binding_bytes(&self) -> u64 {
        self.limits.max_storage_buffer_binding_size.min(self.limits.max_buffer_size).min(1 << 30)
    }

    /// Runs `f` inside validation and out-of-memory error scopes; `what` names it in errors.
    pub fn checked<T>(&self, what: &'static str, f: impl FnOnce() -> T) -> Result<T, GpuError> {
        let oom = self.device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
        let validation = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let out = f();
        let v = pollster::block_on(validation.pop());
        let o = pollster::block_on(oom.pop());
        match v.or(o) {
            Some(source) => Err(GpuError::Wgpu { what, source }),
            None => Ok(out),
        }
    }

    /// A storage (or uniform) buffer holding `bytes`.
    pub fn buffer_init(
        &self,
        what: &'static str,
        bytes: &[u8],
        usage: wgpu::BufferUsages,
    ) -> Result<wgpu::Buffer, GpuError> {
        // A binding must hold at least one element of its array: short contents (an empty
        // chunk, no blocks) are padded with zeros that no shader reads.
        let mut padded;
        let contents = if bytes.len() < MIN_BUFFER_BYTES {
            padded = bytes.to_vec();
            padded.resize(MIN_BUFFER_BYTES, 0);
            &padded[..]
        } else {
            bytes
        };
        self.checked(what, || {
            self.device.create_buffer_init(&wgpu::util::BufferInitDescriptor { label: Some(what), contents, usage })
        })
    }

    /// A uniform buffer holding `bytes`, for use inside [`checked`](Self::checked).
    pub fn uniform(&self, bytes: &[u8]) -> wgpu::Buffer {
        self.device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("params"),
            contents: bytes,
            usage: wgpu::BufferUsages::UNIFORM,
        })
    }

    /// An uninitialised buffer of `size` bytes.
    pub fn buffer(&self, what: &'static str, size: u64, usage: wgpu::BufferUsages) -> Result<wgpu::Buffer, GpuError> {
        self.checked(what, || {
            self.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(what),
                size: size.max(MIN_BUFFER_BYTES as u64),
                usage,
                mapped_at_creation: false,
            })
        })
    }

    /// Copies `size` bytes of `src` back to the host once the queue has finished.
    pub fn read_back(&self, src: &wgpu::Buffer, size: u64) -> Result<Vec<u8>, GpuError> {
        let staging = self.buffer("readback", size, wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST)?;
        self.checked("readback copy", || {
            let mut enc =
                self.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("readback") });
            enc.copy_buffer_to_buffer(src, 0, &staging, 0, size);
            self.queue.submit([enc.finish()]);
        })?;
        let (tx, rx) = std::sync::mpsc::channel();
        staging.map_async(wgpu::MapMode::Read, ..size, move |r| {
            let _ = tx.send(r);
        });
        self.device.poll(wgpu::PollType::wait_indefinitely()).map_err(GpuError::Poll)?;
        rx.recv().map_err(|_| GpuError::MapNeverRan)?.map_err(GpuError::Map)?;
        let bytes = staging.get_mapped_range(..size).map_err(GpuError::MappedRange)?.to_vec();
        staging.unmap();
        Ok(bytes)
    }
}
