//! Inflow and outflow on the GPU: the Rust twin of `shaders/flow.wgsl` (CPU twin:
//! `Solver::add_fluid` and `remove_fluid`). Between steps, at the flows' events
//! (`sim::flow`), never inside a batch of steps:
//! - an emitter's rows are written after the last particle (`queue.write_buffer`
//!   into the state's buffers, which have room to a capacity: `GpuSolver::capacity`);
//! - a sweep removes the fluid inside regions by a stable stream compaction (mark,
//!   prefix sum, compact), reading back 4 bytes (the count kept) and, when some went,
//!   their masses (4 bytes each), which the ledger sums exactly.

use super::buffers::{GpuVec, Uniform};
use super::prefix_sum::{PrefixSum, ScanPlan};
use super::recorder::Recorder;
use super::{GpuContext, GpuError, ShaderFile, WORKGROUP_SIZE};
use crate::sim::flow::Region;
use bytemuck::{Pod, Zeroable};

pub const FLOW_WGSL: ShaderFile = ShaderFile {
    file: "flow.wgsl",
    source: include_str!("../../shaders/flow.wgsl"),
    includes: &[],
    entry_points: &[
        ("mark", [WORKGROUP_SIZE, 1, 1]),
        ("compact_motion", [WORKGROUP_SIZE, 1, 1]),
        ("compact_scalars", [WORKGROUP_SIZE, 1, 1]),
        ("compact_vec2", [WORKGROUP_SIZE, 1, 1]),
    ],
    overrides: &[],
};

/// The most regions one sweep removes from (`scene::flow::MAX_SINKS` sinks, or the
/// erase tool's one disc).
pub const MAX_REGIONS: usize = crate::scene::flow::MAX_SINKS;

/// Kept in sync with `FlowParams` in `shaders/flow.wgsl` (a uniform; checked by
/// `tests/shader_validation.rs`).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Pod, Zeroable)]
pub struct GpuFlowParams {
    pub n: u32,
    pub n_regions: u32,
    pub n_keep: u32,
    pub _pad0: u32,
}

/// Kept in sync with `Region` in `shaders/flow.wgsl` (checked by
/// `tests/shader_validation.rs`): kind 0 the box [a, b], kind 1 the disc of centre a,
/// radius b.x. m.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuRegion {
    pub a: [f32; 2],
    pub b: [f32; 2],
    pub kind: u32,
    pub _pad0: u32,
    pub _pad1: u32,
    pub _pad2: u32,
}

impl From<&Region> for GpuRegion {
    fn from(r: &Region) -> Self {
        match *r {
            Region::Box { min, max } => GpuRegion { a: min.to_array(), b: max.to_array(), kind: 0, _pad0: 0, _pad1: 0, _pad2: 0 },
            Region::Disc { centre, radius } => GpuRegion { a: centre.to_array(), b: [radius, 0.0], kind: 1, _pad0: 0, _pad1: 0, _pad2: 0 },
        }
    }
}

/// The state's buffers a compaction reads, and the scratch it writes (then copies
/// back): each `capacity` long.
#[derive(Debug, Clone, Copy)]
pub struct FlowBindings<'a> {
    pub pos: &'a GpuVec<[f32; 2]>,
    pub vel: &'a GpuVec<[f32; 2]>,
    pub rho: &'a GpuVec<f32>,
    pub mass: &'a GpuVec<f32>,
    pub pos_out: &'a GpuVec<[f32; 2]>,
    pub vel_out: &'a GpuVec<[f32; 2]>,
    pub rho_out: &'a GpuVec<f32>,
    pub mass_out: &'a GpuVec<f32>,
    /// The last drift correction (m/s, in the state's order), where the next step's
    /// continuity reads it (`sim::transport_continuity`): compacted with the particles,
    /// through `pos_out` and `vel_out` once they are copied back.
    pub drift: Option<&'a GpuVec<[f32; 2]>>,
}

/// The compaction's pipelines, buffers and bind groups for one solver's buffers.
#[derive(Debug)]
pub struct GpuCompaction {
    mark: wgpu::ComputePipeline,
    compact_motion: wgpu::ComputePipeline,
    compact_scalars: wgpu::ComputePipeline,
    compact_vec2: wgpu::ComputePipeline,
    scan: PrefixSum,
    plan: ScanPlan,
    params: Uniform<GpuFlowParams>,
    regions: GpuVec<GpuRegion>,
    /// Bound to the passes, never read by the host.
    _keep: GpuVec<u32>,
    gone: GpuVec<f32>,
    mark_group: wgpu::BindGroup,
    motion_group: wgpu::BindGroup,
    scalars_group: wgpu::BindGroup,
    /// `compact_vec2` on the drift correction (into `pos_out`), where there is one to
    /// keep.
    drift_group: Option<(wgpu::BindGroup, wgpu::Buffer)>,
    capacity: u32,
}

impl GpuCompaction {
    /// For state buffers of `capacity` particles (`b`'s, which it binds).
    pub fn new(ctx: &GpuContext, b: &FlowBindings, capacity: u32) -> Result<Self, GpuError> {
        let module = ctx.shader_module(&FLOW_WGSL)?;
        let mark = ctx.compute_pipeline("sph.flow.mark", &module, "mark")?;
        let compact_motion = ctx.compute_pipeline("sph.flow.compact_motion", &module, "compact_motion")?;
        let compact_scalars = ctx.compute_pipeline("sph.flow.compact_scalars", &module, "compact_scalars")?;
        let compact_vec2 = ctx.compute_pipeline("sph.flow.compact_vec2", &module, "compact_vec2")?;
        let n_keep = capacity + 1;
        let keep = GpuVec::<u32>::zeroed(ctx, "sph.flow.keep", n_keep as usize)?;
        let gone = GpuVec::<f32>::zeroed(ctx, "sph.flow.gone", capacity as usize)?;
        let regions = GpuVec::<GpuRegion>::zeroed(ctx, "sph.flow.regions", MAX_REGIONS)?;
        let params = Uniform::new(ctx, "sph.flow.params", &GpuFlowParams { n: 0, n_regions: 0, n_keep, _pad0: 0 });
        let scan = PrefixSum::new(ctx)?;
        let plan = ScanPlan::new(ctx, &scan, &keep, n_keep)?;
        let mark_group = ctx.bind_group(
            "sph.flow.mark",
            &mark,
            &[(0, params.binding()), (1, regions.binding()), (2, b.pos.binding()), (3, keep.binding())],
        );
        let motion_group = ctx.bind_group(
            "sph.flow.compact_motion",
            &compact_motion,
            &[
                (0, params.binding()),
                (2, b.pos.binding()),
                (3, keep.binding()),
                (4, b.vel.binding()),
                (5, b.pos_out.binding()),
                (6, b.vel_out.binding()),
            ],
        );
        let scalars_group = ctx.bind_group(
            "sph.flow.compact_scalars",
            &compact_scalars,
            &[
                (0, params.binding()),
                (3, keep.binding()),
                (7, b.rho.binding()),
                (8, b.mass.binding()),
                (9, b.rho_out.binding()),
                (10, b.mass_out.binding()),
                (11, gone.binding()),
            ],
        );
        let drift_group = b.drift.map(|d| {
            let group = ctx.bind_group(
                "sph.flow.compact_drift",
                &compact_vec2,
                &[(0, params.binding()), (2, d.binding()), (3, keep.binding()), (5, b.pos_out.binding())],
            );
            (group, d.buffer().clone())
        });
        Ok(Self {
            drift_group,
            mark,
            compact_motion,
            compact_scalars,
            compact_vec2,
            scan,
            plan,
            params,
            regions,
            _keep: keep,
            gone,
            mark_group,
            motion_group,
            scalars_group,
            capacity,
        })
    }

    /// Removes, from the first `n` particles of `b`'s state, those inside any of
    /// `regions`, keeping the others' order. Returns the count kept and the masses
    /// removed (kg/m).
    pub fn remove(&self, ctx: &GpuContext, b: &FlowBindings, n: u32, regions: &[Region]) -> Result<(u32, Vec<f32>), GpuError> {
        if regions.len() > MAX_REGIONS {
            return Err(GpuError::Unsupported {
                what: format!("{} regions to remove fluid from; the GPU sweep takes at most {MAX_REGIONS}", regions.len()),
            });
        }
        assert!(n <= self.capacity, "{n} particles in buffers of {}", self.capacity);
        let gpu_regions: Vec<GpuRegion> = regions.iter().map(GpuRegion::from).collect();
        ctx.queue.write_buffer(self.regions.buffer(), 0, bytemuck::cast_slice(&gpu_regions));
        self.params.write(ctx, &GpuFlowParams { n, n_regions: regions.len() as u32, n_keep: self.capacity + 1, _pad0: 0 });
        let mut rec = Recorder::new(ctx, "sph.flow.mark");
        rec.dispatch_items("sph.flow.mark", &self.mark, &self.mark_group, self.capacity + 1);
        self.scan.record(&mut rec, &self.plan);
        ctx.queue.submit([rec.finish()]);
        let kept = self.plan.total().read_to_vec(ctx)?[0];
        if kept == n {
            return Ok((n, Vec::new()));
        }
        let removed = (n - kept) as usize;
        let mut rec = Recorder::new(ctx, "sph.flow.compact");
        rec.dispatch_items("sph.flow.compact_motion", &self.compact_motion, &self.motion_group, n);
        rec.dispatch_items("sph.flow.compact_scalars", &self.compact_scalars, &self.scalars_group, n);
        let k = kept as u64;
        if k > 0 {
            let encoder = rec.encoder();
            encoder.copy_buffer_to_buffer(b.pos_out.buffer(), 0, b.pos.buffer(), 0, 8 * k);
            encoder.copy_buffer_to_buffer(b.vel_out.buffer(), 0, b.vel.buffer(), 0, 8 * k);
            encoder.copy_buffer_to_buffer(b.rho_out.buffer(), 0, b.rho.buffer(), 0, 4 * k);
            encoder.copy_buffer_to_buffer(b.mass_out.buffer(), 0, b.mass.buffer(), 0, 4 * k);
        }
        if let Some((group, drift)) = &self.drift_group {
            // After the copies above: pos_out is free again.
            rec.dispatch_items("sph.flow.compact_drift", &self.compact_vec2, group, n);
            if k > 0 {
                rec.encoder().copy_buffer_to_buffer(b.pos_out.buffer(), 0, drift, 0, 8 * k);
            }
        }
        let gone = GpuVec::<f32>::zeroed(ctx, "sph.flow.gone_read", removed)?;
        rec.encoder().copy_buffer_to_buffer(self.gone.buffer(), 0, gone.buffer(), 0, 4 * removed as u64);
        ctx.queue.submit([rec.finish()]);
        Ok((kept, gone.read_to_vec(ctx)?))
    }
}
