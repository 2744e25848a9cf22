//! The GPU solver's foundation: a wgpu context, typed buffers, the
//! parameters shared with WGSL, and the counting sort by cell as compute passes.
//!
//! One WGSL file per pass in `shaders/`, each with a Rust twin here of the same name
//! (`bin_count.wgsl` and `scatter.wgsl`: [`bin`]; `prefix_sum.wgsl`: [`prefix_sum`];
//! `density_rate.wgsl`: [`density_rate`]; `dynamic_walls.wgsl`: [`dynamic_walls`];
//! `forces.wgsl`: [`forces`] (with the drift correction); `time_step.wgsl`: [`time_step`];
//! `integrate.wgsl`: [`integrate`]; `solver.wgsl`, the glue that chains them into whole
//! steps of either integrator: [`solver`]);
//! `shaders/common.wgsl` (structs, kernels, EOS) is prepended to each by [`compose`].
//! Pipelines are immutable and built once; the buffers they act on live apart
//! ([`bin::BinBuffers`]), so one set of pipelines serves any number of states.

pub mod bin;
pub mod buffers;
pub mod density_rate;
pub mod dynamic_walls;
pub mod flow;
pub mod forces;
pub mod integrate;
pub mod params;
pub mod prefix_sum;
pub mod probe;
pub mod profile;
pub mod recorder;
pub mod solver;
pub mod time_step;

pub use buffers::{assert_per_particle, GpuVec, PerParticle, Uniform};
pub use params::GpuSimParams;
pub use recorder::Recorder;
/// The wgpu this module is built on, for callers that encode their own passes.
pub use wgpu;

use std::borrow::Cow;
use std::time::Duration;

/// Threads per workgroup of the per-particle and per-cell passes
/// (`WG_SIZE` in `shaders/common.wgsl`).
pub const WORKGROUP_SIZE: u32 = 256;

/// The most storage buffers one pass of the solver binds: the in-cell sort moving the
/// state with the drift correction the continuity reads (cell starts, the two
/// permutations, pos, vel, rho, mass, drift and their sorted copies:
/// `sim::transport_continuity`); the force pass with dynamic walls and the density
/// pass bind 11.
/// [`solver::GpuSolver::new`] refuses a device with fewer, by name, so the app and
/// `--backend auto` fall back to the CPU solver. Checked against every entry point by
/// `tests/shader_validation.rs`.
pub const STORAGE_BUFFERS_NEEDED: u32 = 12;
/// The storage buffers per shader stage a device is requested with where its adapter
/// has them: room above [`STORAGE_BUFFERS_NEEDED`] without asking for an unusual
/// limit.
pub const STORAGE_BUFFERS_WANTED: u32 = 16;

/// How long a wait for the GPU may take before it is reported as an error. Generous:
/// lavapipe runs the shaders on the CPU, and a test machine may be busy.
pub const POLL_TIMEOUT: Duration = Duration::from_secs(300);

/// `shaders/common.wgsl`, prepended to every pass.
pub const COMMON_WGSL: &str = include_str!("../../shaders/common.wgsl");
/// `shaders/neighbour_scan.wgsl`, the one neighbour scan of the passes that list it in
/// [`ShaderFile::includes`] (they declare the `params`, `cell_start` and
/// `wall_cell_start` it reads).
pub const NEIGHBOUR_SCAN_WGSL: &str = include_str!("../../shaders/neighbour_scan.wgsl");

/// A pass's WGSL file and the entry points (with workgroup sizes) its Rust twin
/// creates pipelines for; `tests/shader_validation.rs` checks both with naga.
#[derive(Debug, Clone, Copy)]
pub struct ShaderFile {
    /// File name under `shaders/`.
    pub file: &'static str,
    /// The pass's own source (without the common part).
    pub source: &'static str,
    /// Shared parts composed between common.wgsl and the pass ([`NEIGHBOUR_SCAN_WGSL`]).
    pub includes: &'static [&'static str],
    pub entry_points: &'static [(&'static str, [u32; 3])],
    /// The WGSL `override` constants the Rust twin sets per pipeline
    /// ([`GpuContext::specialised_pipeline`]): the variants of an entry point.
    pub overrides: &'static [&'static str],
}

impl ShaderFile {
    /// The full module source: common part first, then the included parts, as the
    /// runtime compiles it.
    pub fn composed(&self) -> String {
        compose_with(self.includes, self.source)
    }
}

/// Every pass's shader.
pub const SHADERS: &[ShaderFile] = &[
    bin::BIN_COUNT_WGSL,
    prefix_sum::PREFIX_SUM_WGSL,
    bin::SCATTER_WGSL,
    density_rate::DENSITY_RATE_WGSL,
    dynamic_walls::DYNAMIC_WALLS_WGSL,
    forces::FORCES_WGSL,
    time_step::TIME_STEP_WGSL,
    integrate::INTEGRATE_WGSL,
    solver::SOLVER_WGSL,
    probe::PROBE_WGSL,
    flow::FLOW_WGSL,
];

/// A pass's module source: `shaders/common.wgsl` followed by the pass.
pub fn compose(pass_source: &str) -> String {
    compose_with(&[], pass_source)
}

/// `shaders/common.wgsl`, then `includes`, then the pass, a line break between parts.
fn compose_with(includes: &[&str], pass_source: &str) -> String {
    let mut out = String::from(COMMON_WGSL);
    for part in includes.iter().chain([&pass_source]) {
        out.push('\n');
        out.push_str(part);
    }
    out
}

/// Workgroups for `items` invocations of `workgroup_size` threads, as (x, y): a count
/// above the per-dimension limit is split into rows (the shaders rebuild the linear
/// index from `workgroup_id` and `num_workgroups`; surplus invocations are guarded).
pub fn dispatch_size(items: u32, workgroup_size: u32, max_per_dim: u32) -> (u32, u32) {
    let groups = items.div_ceil(workgroup_size).max(1);
    if groups <= max_per_dim {
        (groups, 1)
    } else {
        let y = groups.div_ceil(max_per_dim);
        (groups.div_ceil(y), y)
    }
}

#[derive(Debug, thiserror::Error)]
pub enum GpuError {
    #[error("no {prefer:?} graphics adapter found (wgpu saw: {seen})")]
    NoAdapter { prefer: AdapterPreference, seen: String },
    #[error("the adapter `{adapter}` refused a device: {source}")]
    RequestDevice {
        adapter: String,
        #[source]
        source: wgpu::RequestDeviceError,
    },
    #[error("waiting for the GPU failed: {0}")]
    Poll(#[from] wgpu::PollError),
    #[error("reading back GPU buffer `{label}` failed: {message}")]
    Readback { label: String, message: String },
    #[error("GPU buffer `{label}` needs {bytes} bytes, above the device's limit of {limit} bytes ({what})")]
    TooLarge { label: String, bytes: u64, limit: u64, what: &'static str },
    #[error("creating the GPU pipeline `{label}` failed: {message}")]
    Pipeline { label: String, message: String },
    #[error("the scene has {particles} fluid particles; this GPU holds at most {max_particles} ({limit} = {limit_bytes} bytes, 16 bytes per particle in the widest array): use a larger dx or the CPU backend")]
    TooManyParticles { particles: u64, max_particles: u64, limit: &'static str, limit_bytes: u64 },
    /// What the GPU solver cannot do in place (today: a live parameter change that
    /// alters what is recorded or allocated; see `GpuSolver::set_params`).
    #[error("{what}")]
    Unsupported { what: String },
    /// The solution failed a step (non-finite, dt collapsed, density past its bound,
    /// particles escaped): the solvers' one failure type, the GPU state the last good
    /// one. Particles are named by their index in the last sort's order.
    #[error(transparent)]
    Sim(#[from] crate::sim::SimError),
}

/// Which adapter [`GpuContext::new`] prefers when several exist.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AdapterPreference {
    /// A discrete GPU, else an integrated one, else anything.
    HighPerformance,
    /// A CPU implementation (lavapipe, WARP, SwiftShader), else anything: tests use
    /// it so their results do not depend on the machine's GPU.
    Cpu,
}

/// A device and queue with the adapter they came from.
#[derive(Debug, Clone)]
pub struct GpuContext {
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
    pub adapter_info: wgpu::AdapterInfo,
    /// The limits the device was created with (the adapter's own storage buffer sizes).
    pub limits: wgpu::Limits,
    /// The shader modules and pipelines built on this device, shared by its clones: a
    /// solver rebuilt from its state (growth for inflow, a live change it cannot take
    /// in place, a restore, the leapfrog's inflow) compiles nothing again.
    cache: std::sync::Arc<std::sync::Mutex<PipelineCache>>,
}

/// [`GpuContext`]'s compiled shaders, by file, and pipelines, by module, entry point
/// and override constants (their bits).
#[derive(Debug, Default)]
struct PipelineCache {
    modules: std::collections::HashMap<&'static str, wgpu::ShaderModule>,
    pipelines: std::collections::HashMap<PipelineKey, wgpu::ComputePipeline>,
}

/// A specialised pipeline: its module, entry point and override constants (name, bits).
type PipelineKey = (wgpu::ShaderModule, String, Vec<(String, u64)>);

impl GpuContext {
    /// Enumerates the adapters, picks one by `prefer`, and requests a device with the
    /// default (WebGPU) limits, raised to the adapter's own maximum buffer and storage
    /// binding sizes (millions of particles need more than the default 128 MiB) and
    /// to [`STORAGE_BUFFERS_WANTED`] storage buffers per shader stage where the
    /// adapter has them (see [`GpuContext::limits_for`]). The other limits stay at the
    /// defaults. `wgpu::Features::TIMESTAMP_QUERY` is requested where the adapter has
    /// it (see [`GpuContext::has_timestamps`]).
    pub fn new(prefer: AdapterPreference) -> Result<Self, GpuError> {
        let desc = wgpu::InstanceDescriptor::new_without_display_handle_from_env();
        let backends = desc.backends;
        let instance = wgpu::Instance::new(desc);
        let adapters = pollster::block_on(instance.enumerate_adapters(backends));
        let seen = if adapters.is_empty() {
            "no adapters".to_string()
        } else {
            adapters.iter().map(|a| describe(&a.get_info())).collect::<Vec<_>>().join("; ")
        };
        let adapter = adapters
            .into_iter()
            .filter(|a| a.get_downlevel_capabilities().flags.contains(wgpu::DownlevelFlags::COMPUTE_SHADERS))
            .max_by_key(|a| rank(&a.get_info(), prefer))
            .ok_or(GpuError::NoAdapter { prefer, seen })?;
        let adapter_info = adapter.get_info();
        let limits = Self::limits_for(&adapter);
        // Timestamp queries where offered (per-pass timings, `GpuSolver::profile`);
        // never required.
        let features = adapter.features() & wgpu::Features::TIMESTAMP_QUERY;
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("sph.device"),
            required_features: features,
            required_limits: limits.clone(),
            ..Default::default()
        }))
        .map_err(|source| GpuError::RequestDevice { adapter: describe(&adapter_info), source })?;
        Ok(Self { device, queue, adapter_info, limits, cache: Default::default() })
    }

    /// A context around a device created elsewhere (the app creates its device for
    /// the window's surface). `limits` must be the limits the device was created with.
    pub fn from_device(device: wgpu::Device, queue: wgpu::Queue, adapter_info: wgpu::AdapterInfo) -> Self {
        let limits = device.limits();
        Self { device, queue, adapter_info, limits, cache: Default::default() }
    }

    /// The limits [`GpuContext::new`] requests from `adapter`: the defaults (or the
    /// downlevel defaults where the adapter cannot meet them), with the adapter's own
    /// maximum buffer and storage-binding sizes and up to [`STORAGE_BUFFERS_WANTED`]
    /// storage buffers per shader stage (the WebGPU default is 8; Vulkan, Metal and
    /// DX12 adapters offer 16 or more, lavapipe 32, llvmpipe's GL 16). The app
    /// requests the same.
    pub fn limits_for(adapter: &wgpu::Adapter) -> wgpu::Limits {
        let supported = adapter.limits();
        let mut limits =
            if wgpu::Limits::defaults().check_limits(&supported) { wgpu::Limits::defaults() } else { wgpu::Limits::downlevel_defaults() };
        limits.max_storage_buffer_binding_size = limits.max_storage_buffer_binding_size.max(supported.max_storage_buffer_binding_size);
        limits.max_buffer_size = limits.max_buffer_size.max(supported.max_buffer_size);
        limits.max_storage_buffers_per_shader_stage =
            limits.max_storage_buffers_per_shader_stage.max(supported.max_storage_buffers_per_shader_stage.min(STORAGE_BUFFERS_WANTED));
        limits
    }

    /// Whether the device times passes (`wgpu::Features::TIMESTAMP_QUERY`).
    pub fn has_timestamps(&self) -> bool {
        self.device.features().contains(wgpu::Features::TIMESTAMP_QUERY)
    }

    /// "name (backend, device type)".
    pub fn describe(&self) -> String {
        describe(&self.adapter_info)
    }

    /// Blocks until `submission` (or, with None, everything submitted) has finished.
    pub fn wait(&self, submission: Option<wgpu::SubmissionIndex>) -> Result<(), GpuError> {
        self.device.poll(wgpu::PollType::Wait { submission_index: submission, timeout: Some(POLL_TIMEOUT) })?;
        Ok(())
    }

    /// A shader module from a pass's WGSL, common part prepended.
    pub fn shader_module(&self, shader: &ShaderFile) -> Result<wgpu::ShaderModule, GpuError> {
        self.cached(|c| &mut c.modules, shader.file, || self.compile_module(shader))
    }

    /// What `key` holds in the part of the cache `part` picks, built by `build` (and
    /// kept) the first time; the lock is not held while building.
    fn cached<K: Eq + std::hash::Hash, V: Clone>(
        &self,
        part: fn(&mut PipelineCache) -> &mut std::collections::HashMap<K, V>,
        key: K,
        build: impl FnOnce() -> Result<V, GpuError>,
    ) -> Result<V, GpuError> {
        if let Some(v) = self.cache.lock().ok().and_then(|mut c| part(&mut c).get(&key).cloned()) {
            return Ok(v);
        }
        let v = build()?;
        if let Ok(mut c) = self.cache.lock() {
            part(&mut c).insert(key, v.clone());
        }
        Ok(v)
    }

    fn compile_module(&self, shader: &ShaderFile) -> Result<wgpu::ShaderModule, GpuError> {
        let scope = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let module = self.device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some(shader.file),
            source: wgpu::ShaderSource::Wgsl(Cow::Owned(shader.composed())),
        });
        match pollster::block_on(scope.pop()) {
            None => Ok(module),
            Some(e) => Err(GpuError::Pipeline { label: shader.file.to_string(), message: e.to_string() }),
        }
    }

    /// A compute pipeline with the layout wgpu derives from the shader, labelled
    /// `label` (e.g. "sph.bin_count").
    pub fn compute_pipeline(&self, label: &str, module: &wgpu::ShaderModule, entry_point: &str) -> Result<wgpu::ComputePipeline, GpuError> {
        self.specialised_pipeline(label, module, entry_point, &[])
    }

    /// [`GpuContext::compute_pipeline`] with the WGSL `override` constants set to
    /// `constants` (name, value; a bool is 0 or 1): one entry point, specialised per
    /// pipeline. The layout is derived before specialisation, so a binding read only
    /// under an override that is off must still be bound.
    pub fn specialised_pipeline(
        &self,
        label: &str,
        module: &wgpu::ShaderModule,
        entry_point: &str,
        constants: &[(&str, f64)],
    ) -> Result<wgpu::ComputePipeline, GpuError> {
        let key =
            (module.clone(), entry_point.to_string(), constants.iter().map(|(k, v)| (k.to_string(), v.to_bits())).collect::<Vec<_>>());
        self.cached(|c| &mut c.pipelines, key, || self.build_pipeline(label, module, entry_point, constants))
    }

    fn build_pipeline(
        &self,
        label: &str,
        module: &wgpu::ShaderModule,
        entry_point: &str,
        constants: &[(&str, f64)],
    ) -> Result<wgpu::ComputePipeline, GpuError> {
        let scope = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let pipeline = self.device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some(label),
            layout: None,
            module,
            entry_point: Some(entry_point),
            compilation_options: wgpu::PipelineCompilationOptions { constants, ..Default::default() },
            cache: None,
        });
        match pollster::block_on(scope.pop()) {
            None => Ok(pipeline),
            Some(e) => Err(GpuError::Pipeline { label: label.to_string(), message: e.to_string() }),
        }
    }

    /// A bind group of `pipeline`'s derived layout (group 0) from (binding, resource)
    /// pairs, labelled `label`.
    pub fn bind_group(
        &self,
        label: &str,
        pipeline: &wgpu::ComputePipeline,
        entries: &[(u32, wgpu::BindingResource<'_>)],
    ) -> wgpu::BindGroup {
        let entries: Vec<_> =
            entries.iter().map(|(binding, resource)| wgpu::BindGroupEntry { binding: *binding, resource: resource.clone() }).collect();
        let group = self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some(label),
            layout: &pipeline.get_bind_group_layout(0),
            entries: &entries,
        });
        profile::register(&group, &entries);
        group
    }

    /// [`GpuContext::bind_group`] with the entries of `all` whose binding is in `which`:
    /// one list of a pass's bindings serving each entry point's layout.
    pub fn bind_group_of(
        &self,
        label: &str,
        pipeline: &wgpu::ComputePipeline,
        all: &[(u32, wgpu::BindingResource<'_>)],
        which: &[u32],
    ) -> wgpu::BindGroup {
        let entries: Vec<_> = all.iter().filter(|(binding, _)| which.contains(binding)).cloned().collect();
        self.bind_group(label, pipeline, &entries)
    }

    /// Workgroups (x, y) for `items` invocations of [`WORKGROUP_SIZE`] threads.
    pub fn dispatch_size(&self, items: u32) -> (u32, u32) {
        dispatch_size(items, WORKGROUP_SIZE, self.limits.max_compute_workgroups_per_dimension)
    }
}

fn describe(info: &wgpu::AdapterInfo) -> String {
    format!("{} ({:?}, {:?})", info.name, info.backend, info.device_type)
}

/// Higher is preferred; native backends over GL at equal device type.
fn rank(info: &wgpu::AdapterInfo, prefer: AdapterPreference) -> (u8, u8) {
    use wgpu::DeviceType as D;
    let kind = match (prefer, info.device_type) {
        (AdapterPreference::Cpu, D::Cpu) => 5,
        (_, D::DiscreteGpu) => 4,
        (_, D::IntegratedGpu) => 3,
        (_, D::VirtualGpu) => 2,
        (_, D::Cpu) => 1,
        (_, D::Other) => 0,
    };
    let backend = match info.backend {
        wgpu::Backend::Vulkan | wgpu::Backend::Metal | wgpu::Backend::Dx12 => 2,
        wgpu::Backend::Gl => 1,
        _ => 0,
    };
    (kind, backend)
}

/// The context GPU tests run on: a CPU adapter (lavapipe) where one exists, so results
/// do not depend on the machine's GPU. Where no adapter exists, prints why and returns
/// None (the test then passes without running), unless `SPHLAB_REQUIRE_GPU=1`, where
/// it panics: CI sets it so the real shaders always run there.
pub fn gpu_for_tests() -> Option<GpuContext> {
    let required = std::env::var("SPHLAB_REQUIRE_GPU").is_ok_and(|v| v == "1");
    // SPHLAB_TEST_ADAPTER=gpu: the fastest adapter (scripts/gpu-bench.sh on a real GPU).
    let prefer = match std::env::var("SPHLAB_TEST_ADAPTER").as_deref() {
        Ok("gpu") => AdapterPreference::HighPerformance,
        _ => AdapterPreference::Cpu,
    };
    match GpuContext::new(prefer) {
        Ok(ctx) => {
            eprintln!("GPU test on {}", ctx.describe());
            Some(ctx)
        }
        Err(e) if required => panic!("SPHLAB_REQUIRE_GPU=1 but no GPU context could be created: {e}"),
        Err(e) => {
            println!("skipping GPU test: no adapter ({e})");
            None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dispatch_splits_above_the_per_dimension_limit() {
        assert_eq!(dispatch_size(0, 256, 65535), (1, 1));
        assert_eq!(dispatch_size(1, 256, 65535), (1, 1));
        assert_eq!(dispatch_size(257, 256, 65535), (2, 1));
        let (x, y) = dispatch_size(20_000_000, 256, 65535);
        assert!(x <= 65535 && y > 1 && x as u64 * y as u64 * 256 >= 20_000_000);
        let (x, y) = dispatch_size(u32::MAX, WORKGROUP_SIZE, 65535);
        assert!(x <= 65535 && y <= 65535 && x as u64 * y as u64 * WORKGROUP_SIZE as u64 >= u32::MAX as u64);
        let (x, y) = dispatch_size(65535 * 65535, 1, 65535);
        assert_eq!((x, y), (65535, 65535));
    }
}
