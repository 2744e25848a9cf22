//! The whole step on the GPU: [`GpuSolver`] owns the particle buffers and the pipelines
//! of every pass and chains them as `Solver::step` does (src/sim/mod.rs), for both
//! integrators, with no value coming back to the host between steps.
//!
//! The symplectic Euler step (eq 49):
//!
//! 0. "sph.begin_step": the dt-collapse check, then dt = min(dt, time left to the
//!    target) (the CPU's `max_dt`, so a batch lands on an output time exactly);
//! 1. "sph.bin_count" .. "sph.gather": sort the state (`pos`, `vel`, `rho`, `mass`)
//!    by cell into the sorted copies;
//! 2. "sph.pack": the sorted pos and vel into `pos_vel`;
//! 3. the dynamic walls' density ("sph.wall_density_rate", or "sph.wall_summation"),
//!    "sph.density_rate" (with the walls' part of the sum), then "sph.advance_density"
//!    and "sph.wall_advance_eos" (continuity: rho += dt drho with the previous step's
//!    dt, before the forces see it);
//! 4. "sph.eos", "sph.forces" (with the LJ or dynamic walls and gravity), "sph.xsph"
//!    (eps > 0);
//! 5. "sph.time_step": the new CFL limit (and the non-finite check, the max density
//!    error) into `step_next`;
//! 6. "sph.end_step": a non-finite derivative, then the blow-up guard (a density
//!    error past `max_density_error`, a fluid particle out of the region, both
//!    reduced by "sph.time_step") fails the batch at this step; else the dt joins the
//!    batch's clock (time, steps, dt range);
//! 7. "sph.integrate" with the previous step's dt (`step_prev`): v += dt a,
//!    x += dt (v + xsph);
//! 8. "sph.unpack" and buffer copies: the sorted, advanced arrays become the state
//!    the next binning sorts;
//! 9. "sph.commit_step": `step_next` becomes `step_prev` (for a step taken).
//!
//! The leapfrog (kick-drift-kick), whose dt comes from the CFL limit of the stored
//! derivatives, those of the state (no lag):
//!
//! 0. "sph.begin_step" as above;
//! 1. "sph.leapfrog_kick_drift" (and "sph.wall_half_kick"): v += dt/2 a,
//!    rho += dt/2 drho (continuity), x += dt (v + xsph), on the state with the stored
//!    derivatives; both are in the last sort's order;
//! 2. the binning, which also gathers the stored acc, drho (and xsph) into sorted copies;
//! 3. "sph.pack_predict" and "sph.predict_density": the passes see v + dt/2 a and
//!    rho + dt/2 drho (`Eval::Predict`), the state is not changed;
//!    "sph.wall_predict_eos" likewise for the walls;
//! 4. the density, force, XSPH and time-step passes as above, writing the new
//!    derivatives (in the new sort's order) and their CFL limit;
//! 5. "sph.end_step";
//! 6. "sph.leapfrog_kick", "sph.leapfrog_kick_density", "sph.wall_leapfrog_kick": the
//!    second half kick from the sorted arrays into the state (positions and masses
//!    copied), which is now in this sort's order, as the new derivatives are;
//! 7. "sph.commit_step".
//!
//! A step recorded past the target time (or after a failure) has dt = 0: it moves
//! nothing, and its evaluation's derivatives are dropped (the leapfrog kicks restore
//! the stored ones, "sph.commit_step" keeps the stored CFL check), so the run does not
//! depend on where the batches end, as the CPU's does not.
//!
//! As on the CPU, the first step's dt comes from one plain evaluation at the initial
//! state (recorded once by [`GpuSolver::new`]; for the leapfrog this is the predictor
//! evaluation with dt = 0, after which the state is stored in its sort's order so that
//! the derivatives line up with it). [`GpuSolver::advance`] runs batches of steps, one
//! submission each, and reads back the clock and the CFL check once per batch. Each
//! batch begins by copying aside on the GPU everything a step reads from the step
//! before (the state, the walls' densities, the stored step and, for the leapfrog,
//! the stored derivatives); after a failure the batch is replayed from that copy up to
//! the failed step (every pass is deterministic: the sort's in-cell order is stable,
//! the reductions are trees), so the state kept is the last good one, as the CPU's.
//! With a fixed dt the time is counted on the host in f64 (steps x dt) as the CPU
//! counts it; with an adaptive dt it is the batch's compensated f32 sum added to an f64.


use super::buffers::{GpuVec, Uniform};
use super::density_rate::{DensityRateBindings, DensityRateGroup, DensityWallBindings, GpuDensityRate};
use super::dynamic_walls::{DynamicWallBindings, DynamicWallGroup, GpuDynamicWalls, GpuWallParticle, WallPass};
use super::forces::{DynamicWallForceBindings, ForcesBindings, ForcesGroup, GpuForces, WallBindings};
use super::integrate::{
    AdvanceDensityBindings, GpuIntegrate, IntegrateGroup, KickDriftBindings, LeapfrogDensityBindings, LeapfrogKickBindings,
    LeapfrogKickDriftBindings,
};
use super::params::{GpuSimParams, FLAG_GRAVITY};
use super::time_step::{GpuStep, GpuTimeStep, TimeStepBindings, TimeStepGroup, LIMIT_FORCE, NO_INDEX};
use super::xsph::{GpuXsph, XsphBindings, XsphGroup};
use super::{GpuContext, GpuError, ShaderFile, WORKGROUP_SIZE};
use crate::gpu::bin::{BinBuffers, GpuBin};
use crate::scene::{DensityMode, Integrator, TimeStepMode};
use crate::sim::bin::CellGrid;
use crate::sim::{DtLimit, SimError, SimParams, Solver};

/// What a GPU non-finite failure names: the force pass's derivatives, of a particle
/// in the last sort's order.
pub const NON_FINITE_FIELD: &str = "derivative (GPU; particle in sorted order)";
use bytemuck::{Pod, Zeroable};
use glam::Vec2;

pub const SOLVER_WGSL: ShaderFile = ShaderFile {
    file: "solver.wgsl",
    source: include_str!("../../shaders/solver.wgsl"),
    entry_points: &[
        ("pack", [WORKGROUP_SIZE, 1, 1]),
        ("pack_predict", [WORKGROUP_SIZE, 1, 1]),
        ("predict_density", [WORKGROUP_SIZE, 1, 1]),
        ("unpack", [WORKGROUP_SIZE, 1, 1]),
        ("begin_step", [1, 1, 1]),
        ("end_step", [1, 1, 1]),
        ("commit_step", [1, 1, 1]),
    ],
};

/// How one recorded evaluation treats the state it reads (the CPU's `Eval`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum EvalKind {
    /// The state as it is.
    Plain,
    /// The density advanced with `step_prev`'s dt before the forces (symplectic Euler).
    Advance,
    /// The passes see v + dt/2 a and rho + dt/2 drho of the stored derivatives, dt from
    /// `step_prev` (the leapfrog predictor).
    Predict,
}

/// A GPU simulation of one scene: buffers, pipelines and bound passes.
#[derive(Debug)]
pub struct GpuSolver {
    n: u32,
    dispatch: (u32, u32),
    summation: bool,
    integrator: Integrator,
    bin: GpuBin,
    density: GpuDensityRate,
    forces: GpuForces,
    xsph: GpuXsph,
    time_step: GpuTimeStep,
    integrate: GpuIntegrate,
    pack_pipeline: wgpu::ComputePipeline,
    pack_predict_pipeline: wgpu::ComputePipeline,
    predict_density_pipeline: wgpu::ComputePipeline,
    unpack_pipeline: wgpu::ComputePipeline,
    begin_pipeline: wgpu::ComputePipeline,
    end_pipeline: wgpu::ComputePipeline,
    commit_pipeline: wgpu::ComputePipeline,
    params: Uniform<GpuSimParams>,
    host_params: GpuSimParams,
    grid: CellGrid,
    // The state, in the order of the previous step's sort.
    pos: GpuVec<[f32; 2]>,
    vel: GpuVec<[f32; 2]>,
    rho: GpuVec<f32>,
    mass: GpuVec<f32>,
    // Sorted copies and derivatives.
    pos_s: GpuVec<[f32; 2]>,
    vel_s: GpuVec<[f32; 2]>,
    rho_s: GpuVec<f32>,
    mass_s: GpuVec<f32>,
    rho_out: GpuVec<f32>,
    step_prev: GpuVec<GpuStep>,
    step_next: GpuVec<GpuStep>,
    clock: GpuVec<GpuClock>,
    /// What a step reads from the step before, copied aside at the start of the batch
    /// in flight: restored on a failure.
    backup: Backup,
    /// The leapfrog's buffers and passes (None for symplectic Euler).
    leapfrog: Option<Leapfrog>,
    /// The dynamic boundary particles (None without them).
    walls: Option<DynamicWalls>,
    // Bound to the passes, never read by the host.
    _scratch: Scratch,
    bin_buffers: BinBuffers,
    density_group: DensityRateGroup,
    advance_group: Option<IntegrateGroup>,
    forces_group: ForcesGroup,
    xsph_group: XsphGroup,
    time_group: TimeStepGroup,
    kick_group: IntegrateGroup,
    pack_group: wgpu::BindGroup,
    unpack_group: wgpu::BindGroup,
    clock_group: wgpu::BindGroup,
    end_group: wgpu::BindGroup,
    commit_group: wgpu::BindGroup,
    /// s: 1e-6 h / c0, below which an adaptive step has collapsed (as on the CPU).
    dt_floor: f32,
    /// The most steps one submission holds (bounds a submission's length).
    max_batch: u32,
    /// The last step's dt, s, to size the next batch.
    last_dt: f32,
    last_step: GpuStep,
    /// The fixed dt in f64, s (None when adaptive): a batch of whole fixed steps
    /// advances the time by steps x dt in f64, as the CPU counts it.
    fixed_dt: Option<f64>,
    time_secs: f64,
    steps: u64,
}

/// Kept in sync with `Clock` in `shaders/common.wgsl` (checked by
/// `tests/shader_validation.rs`): the clock of one batch of steps (see `solver.wgsl`).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct GpuClock {
    /// s to the target time; each dt is clamped to it
    pub remaining: f32,
    /// s since the batch began (compensated sum)
    pub elapsed: f32,
    pub compensation: f32,
    /// steps taken (dt > 0) before a failure
    pub steps: u32,
    /// s
    pub dt_min: f32,
    /// s
    pub dt_max: f32,
    /// s: an adaptive CFL step below this has collapsed
    pub dt_floor: f32,
    /// [`CLOCK_OK`], [`CLOCK_NON_FINITE`], [`CLOCK_DT_COLLAPSED`], [`CLOCK_DENSITY`]
    /// or [`CLOCK_ESCAPED`]
    pub failure: u32,
    /// index in the batch of the step that failed, or [`NO_INDEX`]
    pub failed_step: u32,
    /// sorted index of the first non-finite, over-bound or escaped particle
    pub failed_particle: u32,
    /// steps recorded so far in the batch
    pub index: u32,
    /// s: the collapsed CFL step
    pub failed_dt: f32,
    /// [`CLOCK_DENSITY`]: the density error of `failed_particle` (rho / rho0 - 1, |.|
    /// outside summation mode)
    pub failed_value: f32,
    /// [`CLOCK_ESCAPED`]: the fluid particles out of the region
    pub failed_count: u32,
}

const _: () = assert!(std::mem::size_of::<GpuClock>() == 56);

pub const CLOCK_OK: u32 = 0;
pub const CLOCK_NON_FINITE: u32 = 1;
pub const CLOCK_DT_COLLAPSED: u32 = 2;
/// The density error passed `GpuSimParams::max_density_error`.
pub const CLOCK_DENSITY: u32 = 3;
/// A fluid particle left [region_min, region_max].
pub const CLOCK_ESCAPED: u32 = 4;

impl GpuClock {
    fn start(remaining: f32, dt_floor: f32) -> Self {
        Self {
            remaining,
            elapsed: 0.0,
            compensation: 0.0,
            steps: 0,
            dt_min: f32::MAX,
            dt_max: 0.0,
            dt_floor,
            failure: CLOCK_OK,
            failed_step: NO_INDEX,
            failed_particle: NO_INDEX,
            index: 0,
            failed_dt: 0.0,
            failed_value: 0.0,
            failed_count: 0,
        }
    }
}

/// What [`GpuSolver::advance`] did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Advance {
    /// Steps taken.
    pub steps: u64,
    /// Smallest and largest step taken, s (0 when none).
    pub dt_min: f64,
    pub dt_max: f64,
    /// The CFL check of the last state reached: its limit, the dt the next step
    /// takes, max |rho / rho0 - 1|.
    pub last: GpuStep,
}

/// Pairs (state, its copy, bytes) of every buffer a step reads from the step before:
/// pos, vel, rho, mass, the stored step; the walls (their densities); for the leapfrog
/// the stored derivatives acc, drho, xsph and the walls' drho.
#[derive(Debug)]
struct Backup {
    pairs: Vec<(wgpu::Buffer, wgpu::Buffer, u64)>,
}

impl Backup {
    /// Adds a copy of `v` to the backup.
    fn add<T: Pod>(&mut self, ctx: &GpuContext, v: &GpuVec<T>) -> Result<(), GpuError> {
        let copy = GpuVec::<T>::zeroed(ctx, &format!("sph.backup.{}", v.label().trim_start_matches("sph.")), v.len())?;
        self.pairs.push((v.buffer().clone(), copy.buffer().clone(), v.size_bytes()));
        Ok(())
    }
}

/// The leapfrog's own buffers and bound passes.
#[derive(Debug)]
struct Leapfrog {
    /// The sorted copies of the stored derivatives (gathered by each binning), and
    /// the predicted density (continuity).
    _acc_s: GpuVec<[f32; 2]>,
    _drho_s: GpuVec<f32>,
    _xsph_s: Option<GpuVec<[f32; 2]>>,
    _rho_pred: Option<GpuVec<f32>>,
    kick_drift: IntegrateGroup,
    kick: IntegrateGroup,
    kick_density: Option<IntegrateGroup>,
    pack_predict_group: wgpu::BindGroup,
    predict_density_group: Option<wgpu::BindGroup>,
}

/// The dynamic boundary particles: fixed positions sorted by cell once, their state
/// and their passes.
#[derive(Debug)]
struct DynamicWalls {
    passes: GpuDynamicWalls,
    group: DynamicWallGroup,
    n: usize,
    walls: GpuVec<GpuWallParticle>,
    drho: GpuVec<f32>,
    _drho_prev: GpuVec<f32>,
    /// Bound to the density and force passes.
    props: GpuVec<[f32; 4]>,
    cell_start: GpuVec<u32>,
    /// mDBC: each wall particle's ghost node (None: plain DBC, eq 25 for the walls).
    mdbc: Option<GpuVec<[f32; 2]>>,
}

impl DynamicWalls {
    fn is_mdbc(&self) -> bool {
        self.mdbc.is_some()
    }
}

#[derive(Debug)]
struct Scratch {
    _pos_vel: GpuVec<[f32; 4]>,
    _drho: GpuVec<f32>,
    _props: GpuVec<[f32; 4]>,
    _acc: GpuVec<[f32; 2]>,
    _mu_max: GpuVec<f32>,
    _xsph: GpuVec<[f32; 2]>,
    _walls: Option<(GpuVec<[f32; 2]>, GpuVec<u32>)>,
}

fn v2(v: &[Vec2]) -> Vec<[f32; 2]> {
    v.iter().map(|a| a.to_array()).collect()
}

/// GPU memory per fluid particle with the symplectic Euler step, bytes: the state
/// (24), its sorted copies (24), pos_vel (16), drho and the summation density (8), the
/// EOS terms (16), acc, mu_max and XSPH (20), the batch backup (24) and the sort's five
/// index arrays (20).
pub const BYTES_PER_PARTICLE: u64 = 152;
/// What the leapfrog adds per fluid particle, bytes: the sorted copies of the stored
/// acc, drho and xsph (20), the predicted density (4) and their backup (20).
pub const LEAPFROG_BYTES_PER_PARTICLE: u64 = 44;
/// GPU memory per dynamic wall particle, bytes: pos/rho/mass (16), drho and its
/// predictor copy (8), the EOS terms (16), and their backup (16, and 4 more for the
/// leapfrog's stored drho).
pub const BYTES_PER_WALL_PARTICLE: u64 = 60;
/// The widest per-particle array (pos_vel, props: `vec4<f32>`), bytes per particle.
pub const WIDEST_ARRAY_BYTES: u64 = 16;

/// The most fluid particles `limits` allow: the widest per-particle array must fit one
/// storage binding and one buffer. Returns the count and the limit that sets it.
pub fn max_particles(limits: &wgpu::Limits) -> (u64, &'static str, u64) {
    let binding = limits.max_storage_buffer_binding_size;
    let buffer = limits.max_buffer_size;
    if binding <= buffer {
        (binding / WIDEST_ARRAY_BYTES, "max_storage_buffer_binding_size", binding)
    } else {
        (buffer / WIDEST_ARRAY_BYTES, "max_buffer_size", buffer)
    }
}

/// A bind group of `pipeline`'s derived layout with `entries`.
fn bind_group(
    ctx: &GpuContext,
    pipeline: &wgpu::ComputePipeline,
    label: &str,
    entries: Vec<(u32, wgpu::BindingResource<'_>)>,
) -> wgpu::BindGroup {
    let entries: Vec<_> = entries.into_iter().map(|(binding, resource)| wgpu::BindGroupEntry { binding, resource }).collect();
    ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some(label),
        layout: &pipeline.get_bind_group_layout(0),
        entries: &entries,
    })
}

impl GpuSolver {
    /// Uploads `solver`'s particles, parameters, grid and walls (LJ or dynamic), for
    /// either integrator and density mode. Fails only where the device cannot hold the
    /// scene ([`GpuError::TooManyParticles`], [`GpuError::TooLarge`]), a pipeline does
    /// not build, or the initial state has a non-finite derivative.
    pub fn new(ctx: &GpuContext, solver: &Solver) -> Result<Self, GpuError> {
        let f = &solver.fluid;
        let n = f.len();
        let grid = solver.grid();
        // Refuse before allocating anything: the particle count against the device.
        let (max, limit, limit_bytes) = max_particles(&ctx.limits);
        if n as u64 > max {
            return Err(GpuError::TooManyParticles { particles: n as u64, max_particles: max, limit, limit_bytes });
        }
        let cells = grid.nx as u64 * grid.ny as u64 + 1;
        if cells * 4 > limit_bytes.min(ctx.limits.max_storage_buffer_binding_size) {
            return Err(GpuError::TooLarge {
                label: "sph.bin.cell_start".into(),
                bytes: cells * 4,
                limit: ctx.limits.max_storage_buffer_binding_size,
                what: "the cell grid: a smaller domain or a larger h",
            });
        }
        let mut host = GpuSimParams::from_params(&solver.params, grid, n as u32);
        host.dt = match solver.params.time_step {
            TimeStepMode::Fixed => solver.params.fixed_dt.unwrap_or(0.0) as f32,
            TimeStepMode::Adaptive => 0.0,
        };
        let params = Uniform::new(ctx, "sph.params", &host);
        let summation = solver.params.density_mode == DensityMode::Summation;
        let integrator = solver.params.integrator;
        let leapfrog = integrator == Integrator::Leapfrog;
        let xsph_on = host.xsph_eps > 0.0;

        let bin = GpuBin::new(ctx)?;
        let density = GpuDensityRate::new(ctx)?;
        let forces = GpuForces::new(ctx)?;
        let xsph_p = GpuXsph::new(ctx)?;
        let time_step = GpuTimeStep::new(ctx)?;
        let integrate = GpuIntegrate::new(ctx)?;
        let module = ctx.shader_module(&SOLVER_WGSL)?;
        let pack_pipeline = ctx.compute_pipeline("sph.pack", &module, "pack")?;
        let pack_predict_pipeline = ctx.compute_pipeline("sph.pack_predict", &module, "pack_predict")?;
        let predict_density_pipeline = ctx.compute_pipeline("sph.predict_density", &module, "predict_density")?;
        let unpack_pipeline = ctx.compute_pipeline("sph.unpack", &module, "unpack")?;
        let begin_pipeline = ctx.compute_pipeline("sph.begin_step", &module, "begin_step")?;
        let end_pipeline = ctx.compute_pipeline("sph.end_step", &module, "end_step")?;
        let commit_pipeline = ctx.compute_pipeline("sph.commit_step", &module, "commit_step")?;

        let pos = GpuVec::from_slice(ctx, "sph.pos", &v2(&f.pos))?;
        let vel = GpuVec::from_slice(ctx, "sph.vel", &v2(&f.vel))?;
        let rho = GpuVec::from_slice(ctx, "sph.rho", &f.rho)?;
        let mass = GpuVec::from_slice(ctx, "sph.mass", &f.mass)?;
        let pos_s = GpuVec::<[f32; 2]>::zeroed(ctx, "sph.pos_sorted", n)?;
        let vel_s = GpuVec::<[f32; 2]>::zeroed(ctx, "sph.vel_sorted", n)?;
        let rho_s = GpuVec::<f32>::zeroed(ctx, "sph.rho_sorted", n)?;
        let mass_s = GpuVec::<f32>::zeroed(ctx, "sph.mass_sorted", n)?;
        let pos_vel = GpuVec::<[f32; 4]>::zeroed(ctx, "sph.pos_vel", n)?;
        let drho = GpuVec::<f32>::zeroed(ctx, "sph.drho", n)?;
        let rho_out = GpuVec::<f32>::zeroed(ctx, "sph.rho_out", n)?;
        let props = GpuVec::<[f32; 4]>::zeroed(ctx, "sph.props", n)?;
        let acc = GpuVec::<[f32; 2]>::zeroed(ctx, "sph.acc", n)?;
        let mu_max = GpuVec::<f32>::zeroed(ctx, "sph.mu_max", n)?;
        let xsph = GpuVec::<[f32; 2]>::zeroed(ctx, "sph.xsph", n)?;
        let step_prev = GpuVec::<GpuStep>::zeroed(ctx, "sph.step_prev", 1)?;
        let step_next = GpuVec::<GpuStep>::zeroed(ctx, "sph.step_next", 1)?;
        let dt_floor = 1e-6 * solver.params.h / solver.params.eos.c0;
        let clock = GpuVec::from_slice(ctx, "sph.clock", &[GpuClock::start(f32::MAX, dt_floor)])?;
        let lj_walls = match solver.walls.as_ref() {
            Some(w) => Some((
                GpuVec::from_slice(ctx, "sph.wall_pos", &v2(&w.pos))?,
                GpuVec::from_slice(ctx, "sph.wall_cell_start", &w.grid.cell_start)?,
            )),
            None => None,
        };

        let num_cells = host.num_cells;
        let mut bin_buffers = BinBuffers::new(ctx, &bin, &params, &pos, num_cells)?;
        bin_buffers.add_gather(ctx, &bin, &params, &pos, &pos_s);
        bin_buffers.add_gather(ctx, &bin, &params, &vel, &vel_s);
        bin_buffers.add_gather(ctx, &bin, &params, &rho, &rho_s);
        bin_buffers.add_gather(ctx, &bin, &params, &mass, &mass_s);
        // The leapfrog's stored derivatives, sorted with the state for the predictor
        // (and kept for a step not taken).
        let lf_buffers = if leapfrog {
            let acc_s = GpuVec::<[f32; 2]>::zeroed(ctx, "sph.acc_sorted", n)?;
            let drho_s = GpuVec::<f32>::zeroed(ctx, "sph.drho_sorted", n)?;
            let xsph_s = if xsph_on { Some(GpuVec::<[f32; 2]>::zeroed(ctx, "sph.xsph_sorted", n)?) } else { None };
            let rho_pred = if summation { None } else { Some(GpuVec::<f32>::zeroed(ctx, "sph.rho_predicted", n)?) };
            bin_buffers.add_gather(ctx, &bin, &params, &acc, &acc_s);
            bin_buffers.add_gather(ctx, &bin, &params, &drho, &drho_s);
            if let Some(xs) = &xsph_s {
                bin_buffers.add_gather(ctx, &bin, &params, &xsph, xs);
            }
            Some((acc_s, drho_s, xsph_s, rho_pred))
        } else {
            None
        };
        let cell_start = &bin_buffers.cell_start;

        // The density the passes see: the sorted state's (advanced in place by the
        // symplectic Euler step), the leapfrog's predicted one, or the summation's.
        let rho_seen = match &lf_buffers {
            Some((_, _, _, Some(rho_pred))) => rho_pred,
            _ => &rho_s,
        };
        // The dynamic walls: uploaded in the CPU's order (sorted by cell of its grid,
        // the same as this one), with their cell starts.
        let walls = match solver.dynamic_walls.as_ref().filter(|w| !w.is_empty()) {
            Some(w) => {
                let particles: Vec<GpuWallParticle> =
                    (0..w.len()).map(|i| GpuWallParticle { pos: w.pos[i].to_array(), rho: w.rho[i], mass: w.mass[i] }).collect();
                assert_eq!(w.grid.cell_start.len(), cells as usize, "the dynamic walls are binned on the fluid's grid");
                let wall_buf = GpuVec::from_slice(ctx, "sph.walls", &particles)?;
                let wall_cell_start = GpuVec::from_slice(ctx, "sph.walls.cell_start", &w.grid.cell_start)?;
                let wall_drho = GpuVec::from_slice(ctx, "sph.walls.drho", &w.drho)?;
                let wall_drho_prev = GpuVec::<f32>::zeroed(ctx, "sph.walls.drho_prev", w.len())?;
                let wall_props = GpuVec::<[f32; 4]>::zeroed(ctx, "sph.walls.props", w.len())?;
                let ghosts = match w.is_mdbc() {
                    true => Some(GpuVec::from_slice(ctx, "sph.walls.ghosts", &v2(&w.ghost))?),
                    false => None,
                };
                let passes = GpuDynamicWalls::new(ctx)?;
                let group = passes.bind(
                    ctx,
                    &params,
                    DynamicWallBindings {
                        walls: &wall_buf,
                        wall_cell_start: &wall_cell_start,
                        drho: &wall_drho,
                        drho_prev: &wall_drho_prev,
                        props: &wall_props,
                        pos_vel: &pos_vel,
                        mass: &mass_s,
                        cell_start,
                        step: &step_prev,
                        mdbc: ghosts.as_ref().map(|g| (rho_seen, g)),
                    },
                );
                Some(DynamicWalls {
                    mdbc: ghosts,
                    passes,
                    group,
                    n: w.len(),
                    walls: wall_buf,
                    drho: wall_drho,
                    _drho_prev: wall_drho_prev,
                    props: wall_props,
                    cell_start: wall_cell_start,
                })
            }
            None => None,
        };

        let density_group = density.bind(
            ctx,
            &params,
            DensityRateBindings {
                pos_vel: &pos_vel,
                rho: rho_seen,
                mass: &mass_s,
                cell_start,
                drho: &drho,
                rho_out: &rho_out,
                walls: walls.as_ref().map(|w| DensityWallBindings { walls: &w.walls, cell_start: &w.cell_start }),
            },
        );
        let advance_group = (!summation && !leapfrog)
            .then(|| integrate.bind_advance_density(ctx, &params, AdvanceDensityBindings { step: &step_prev, rho: &rho_s, drho: &drho }));
        let rho_forces = if summation { &rho_out } else { rho_seen };
        let forces_group = forces.bind(
            ctx,
            &params,
            ForcesBindings {
                pos_vel: &pos_vel,
                rho: rho_forces,
                mass: &mass_s,
                props: &props,
                cell_start,
                acc: &acc,
                mu_max: &mu_max,
                walls: lj_walls.as_ref().map(|(pos, cell_start)| WallBindings { pos, cell_start }),
                dynamic_walls: walls.as_ref().map(|w| DynamicWallForceBindings {
                    walls: &w.walls,
                    props: &w.props,
                    cell_start: &w.cell_start,
                }),
            },
        );
        let xsph_group = xsph_p.bind(ctx, &params, &host, XsphBindings { pos_vel: &pos_vel, props: &props, cell_start, xsph: &xsph });
        let time_group = time_step.bind(
            ctx,
            &params,
            TimeStepBindings { acc: &acc, drho: &drho, mu_max: &mu_max, rho: rho_forces, pos_vel: &pos_vel, step: &step_next },
        )?;
        let kick_group = integrate.bind_kick_drift(
            ctx,
            &params,
            KickDriftBindings { step: &step_prev, pos_vel: &pos_vel, acc: &acc, xsph: xsph_group.enabled.then_some(&xsph) },
        );
        let pack_group = bind_group(
            ctx,
            &pack_pipeline,
            "sph.pack",
            vec![(0, params.binding()), (1, pos_s.binding()), (2, vel_s.binding()), (3, pos_vel.binding())],
        );
        let unpack_group = bind_group(
            ctx,
            &unpack_pipeline,
            "sph.unpack",
            vec![(0, params.binding()), (1, pos.binding()), (2, vel.binding()), (3, pos_vel.binding())],
        );
        // begin_step reads params, step_prev and the clock; end_step also step_next:
        // one layout would not fit both, so each entry point gets its own group.
        let begin_group =
            bind_group(ctx, &begin_pipeline, "sph.begin_step", vec![(0, params.binding()), (4, step_prev.binding()), (5, clock.binding())]);
        let end_group =
            bind_group(ctx, &end_pipeline, "sph.end_step", vec![(4, step_prev.binding()), (5, clock.binding()), (6, step_next.binding())]);
        let commit_group = bind_group(
            ctx,
            &commit_pipeline,
            "sph.commit_step",
            vec![(0, params.binding()), (4, step_prev.binding()), (6, step_next.binding())],
        );

        let leapfrog = match lf_buffers {
            Some((acc_s, drho_s, xsph_s, rho_pred)) => {
                let xsph_stored = xsph_on.then_some(&xsph);
                let kick_drift = integrate.bind_leapfrog_kick_drift(
                    ctx,
                    &params,
                    LeapfrogKickDriftBindings {
                        step: &step_prev,
                        pos: &pos,
                        vel: &vel,
                        rho: &rho,
                        acc: &acc,
                        drho: &drho,
                        xsph: xsph_stored,
                    },
                );
                let kick = integrate.bind_leapfrog_kick(
                    ctx,
                    &params,
                    LeapfrogKickBindings {
                        step: &step_prev,
                        vel_sorted: &vel_s,
                        vel: &vel,
                        acc: &acc,
                        acc_sorted: &acc_s,
                        xsph: xsph_s.as_ref().map(|xs| (&xsph, xs)),
                    },
                );
                let kick_density = (!summation).then(|| {
                    integrate.bind_leapfrog_kick_density(
                        ctx,
                        &params,
                        LeapfrogDensityBindings { step: &step_prev, rho_sorted: &rho_s, rho: &rho, drho: &drho, drho_sorted: &drho_s },
                    )
                });
                let pack_predict_group = bind_group(
                    ctx,
                    &pack_predict_pipeline,
                    "sph.pack_predict",
                    vec![
                        (0, params.binding()),
                        (1, pos_s.binding()),
                        (2, vel_s.binding()),
                        (3, pos_vel.binding()),
                        (4, step_prev.binding()),
                        (7, acc_s.binding()),
                    ],
                );
                let predict_density_group = rho_pred.as_ref().map(|rp| {
                    bind_group(
                        ctx,
                        &predict_density_pipeline,
                        "sph.predict_density",
                        vec![
                            (0, params.binding()),
                            (4, step_prev.binding()),
                            (8, rho_s.binding()),
                            (9, drho_s.binding()),
                            (10, rp.binding()),
                        ],
                    )
                });
                Some(Leapfrog {
                    _acc_s: acc_s,
                    _drho_s: drho_s,
                    _xsph_s: xsph_s,
                    _rho_pred: rho_pred,
                    kick_drift,
                    kick,
                    kick_density,
                    pack_predict_group,
                    predict_density_group,
                })
            }
            None => None,
        };

        let mut backup = Backup { pairs: Vec::new() };
        backup.add(ctx, &pos)?;
        backup.add(ctx, &vel)?;
        backup.add(ctx, &rho)?;
        backup.add(ctx, &mass)?;
        backup.add(ctx, &step_prev)?;
        if let Some(w) = &walls {
            backup.add(ctx, &w.walls)?;
        }
        if leapfrog.is_some() {
            backup.add(ctx, &acc)?;
            backup.add(ctx, &drho)?;
            if xsph_on {
                backup.add(ctx, &xsph)?;
            }
            if let Some(w) = &walls {
                backup.add(ctx, &w.drho)?;
            }
        }

        let scratch = Scratch { _pos_vel: pos_vel, _drho: drho, _props: props, _acc: acc, _mu_max: mu_max, _xsph: xsph, _walls: lj_walls };
        let mut s = Self {
            n: n as u32,
            dispatch: ctx.dispatch_size(n as u32),
            summation,
            integrator,
            bin,
            density,
            forces,
            xsph: xsph_p,
            time_step,
            integrate,
            pack_pipeline,
            pack_predict_pipeline,
            predict_density_pipeline,
            unpack_pipeline,
            begin_pipeline,
            end_pipeline,
            commit_pipeline,
            params,
            host_params: host,
            grid: grid.clone(),
            pos,
            vel,
            rho,
            mass,
            pos_s,
            vel_s,
            rho_s,
            mass_s,
            rho_out,
            step_prev,
            step_next,
            clock,
            backup,
            leapfrog,
            walls,
            _scratch: scratch,
            bin_buffers,
            density_group,
            advance_group,
            forces_group,
            xsph_group,
            time_group,
            kick_group,
            pack_group,
            unpack_group,
            clock_group: begin_group,
            end_group,
            commit_group,
            dt_floor,
            max_batch: (20_000_000 / n.max(1) as u64).clamp(8, 500) as u32,
            last_dt: 0.0,
            last_step: GpuStep::zeroed(),
            fixed_dt: match solver.params.time_step {
                TimeStepMode::Fixed => solver.params.fixed_dt,
                TimeStepMode::Adaptive => None,
            },
            // A solver built from a state carries on its clock (a live rebuild, a
            // switch from the CPU solver, a restore).
            time_secs: solver.time_secs(),
            steps: solver.steps(),
        };
        // The first dt: one plain evaluation at the initial state. Symplectic Euler
        // leaves the state as it is (the next binning sorts it the same way). The
        // leapfrog records its predictor evaluation, with step_prev still zero (dt = 0:
        // nothing is predicted), and then stores the state in that sort's order, the
        // order of the derivatives it reuses (the CPU's `bin` reorders its state too).
        let mut encoder = ctx.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("sph.first_eval") });
        let kind = if s.leapfrog.is_some() { EvalKind::Predict } else { EvalKind::Plain };
        s.record_eval(&mut encoder, kind);
        encoder.copy_buffer_to_buffer(s.step_next.buffer(), 0, s.step_prev.buffer(), 0, s.step_next.size_bytes());
        if s.leapfrog.is_some() {
            let rho_state = if s.summation { &s.rho_out } else { &s.rho_s };
            for (from, to, size) in [
                (s.pos_s.buffer(), s.pos.buffer(), s.pos.size_bytes()),
                (s.vel_s.buffer(), s.vel.buffer(), s.vel.size_bytes()),
                (rho_state.buffer(), s.rho.buffer(), s.rho.size_bytes()),
                (s.mass_s.buffer(), s.mass.buffer(), s.mass.size_bytes()),
            ] {
                encoder.copy_buffer_to_buffer(from, 0, to, 0, size);
            }
        }
        let submission = ctx.queue.submit([encoder.finish()]);
        ctx.wait(Some(submission))?;
        s.last_step = s.step_prev.read_to_vec(ctx)?[0];
        if s.last_step.non_finite != NO_INDEX {
            return Err(SimError::NonFinite {
                field: NON_FINITE_FIELD,
                particle: s.last_step.non_finite,
                step: s.steps,
                time_secs: s.time_secs,
            }
            .into());
        }
        s.last_dt = s.last_step.dt;
        Ok(s)
    }

    fn per_particle(&self, encoder: &mut wgpu::CommandEncoder, label: &str, pipeline: &wgpu::ComputePipeline, group: &wgpu::BindGroup) {
        let mut pass = super::profile::compute_pass(encoder, label);
        pass.set_pipeline(pipeline);
        pass.set_bind_group(0, group, &[]);
        super::profile::dispatch(&mut pass, self.dispatch.0, self.dispatch.1, 1);
    }

    /// The walls take their density from the fluid (mDBC), not by eq 25.
    fn mdbc_walls(&self) -> bool {
        self.walls.as_ref().is_some_and(DynamicWalls::is_mdbc)
    }

    fn record_walls(&self, encoder: &mut wgpu::CommandEncoder, which: WallPass) {
        if let Some(w) = &self.walls {
            w.passes.record(encoder, &w.group, which);
        }
    }

    /// Bin, pack (predicted for [`EvalKind::Predict`]), the walls' density and EOS
    /// terms, the fluid's density (advanced with `step_prev` for [`EvalKind::Advance`]),
    /// EOS, forces, XSPH and the CFL limit into `step_next`: `Solver::eval`.
    fn record_eval(&self, encoder: &mut wgpu::CommandEncoder, kind: EvalKind) {
        self.bin.record(encoder, &self.bin_buffers);
        match (kind, &self.leapfrog) {
            (EvalKind::Predict, Some(lf)) => {
                self.per_particle(encoder, "sph.pack_predict", &self.pack_predict_pipeline, &lf.pack_predict_group);
                if let Some(g) = &lf.predict_density_group {
                    self.per_particle(encoder, "sph.predict_density", &self.predict_density_pipeline, g);
                }
            }
            _ => self.per_particle(encoder, "sph.pack", &self.pack_pipeline, &self.pack_group),
        }
        // The walls' density first, from the fluid as the passes see it (their EOS
        // terms before their rate overwrites the drho the predictor reads).
        if self.mdbc_walls() {
            // mDBC: the walls' density from the fluid at their ghost nodes.
            self.record_walls(encoder, WallPass::Mdbc);
        } else if self.summation {
            self.record_walls(encoder, WallPass::Summation);
        } else {
            match kind {
                EvalKind::Plain => self.record_walls(encoder, WallPass::Eos),
                EvalKind::Predict => self.record_walls(encoder, WallPass::PredictEos),
                EvalKind::Advance => {}
            }
            self.record_walls(encoder, WallPass::DensityRate);
        }
        self.density.record(encoder, &self.density_group);
        if kind == EvalKind::Advance && !self.summation {
            if let Some(g) = &self.advance_group {
                self.integrate.record(encoder, g);
            }
            if !self.mdbc_walls() {
                self.record_walls(encoder, WallPass::AdvanceEos);
            }
        }
        self.forces.record(encoder, &self.forces_group);
        self.xsph.record(encoder, &self.xsph_group);
        self.time_step.record(encoder, &self.time_group);
    }

    fn single(&self, encoder: &mut wgpu::CommandEncoder, label: &str, pipeline: &wgpu::ComputePipeline, group: &wgpu::BindGroup) {
        let mut pass = super::profile::compute_pass(encoder, label);
        pass.set_pipeline(pipeline);
        pass.set_bind_group(0, group, &[]);
        super::profile::dispatch(&mut pass, 1, 1, 1);
    }

    fn copy(encoder: &mut wgpu::CommandEncoder, from: &wgpu::Buffer, to: &wgpu::Buffer, size: u64) {
        encoder.copy_buffer_to_buffer(from, 0, to, 0, size);
    }

    /// The compute passes and dispatches one step records, counted from a recording
    /// of one step (never submitted).
    pub fn recorded_per_step(&self, ctx: &GpuContext) -> super::profile::RecordedCounts {
        let mut encoder = ctx.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("sph.count") });
        super::profile::count(|| self.record_steps(&mut encoder, 1)).1
    }

    /// Encodes `n` whole steps (no host round trip between them), each clamped by and
    /// counted on the clock (see `solver.wgsl`), by the scene's integrator.
    pub fn record_steps(&self, encoder: &mut wgpu::CommandEncoder, n: u32) {
        for _ in 0..n {
            self.single(encoder, "sph.begin_step", &self.begin_pipeline, &self.clock_group);
            match &self.leapfrog {
                None => self.record_symplectic_euler(encoder),
                Some(lf) => self.record_leapfrog(encoder, lf),
            }
            self.single(encoder, "sph.commit_step", &self.commit_pipeline, &self.commit_group);
        }
    }

    /// One symplectic Euler step after "sph.begin_step" (`Solver::step`'s first branch).
    fn record_symplectic_euler(&self, encoder: &mut wgpu::CommandEncoder) {
        let rho_forces = if self.summation { &self.rho_out } else { &self.rho_s };
        self.record_eval(encoder, EvalKind::Advance);
        self.single(encoder, "sph.end_step", &self.end_pipeline, &self.end_group);
        self.integrate.record(encoder, &self.kick_group);
        self.per_particle(encoder, "sph.unpack", &self.unpack_pipeline, &self.unpack_group);
        Self::copy(encoder, rho_forces.buffer(), self.rho.buffer(), self.rho.size_bytes());
        Self::copy(encoder, self.mass_s.buffer(), self.mass.buffer(), self.mass.size_bytes());
    }

    /// One leapfrog step after "sph.begin_step" (`Solver::step`'s second branch).
    fn record_leapfrog(&self, encoder: &mut wgpu::CommandEncoder, lf: &Leapfrog) {
        // Half kick and drift with the stored derivatives.
        self.integrate.record(encoder, &lf.kick_drift);
        if !self.summation && !self.mdbc_walls() {
            self.record_walls(encoder, WallPass::HalfKick);
        }
        // The passes see v + dt/2 a and rho + dt/2 drho; the state holds the half step.
        self.record_eval(encoder, EvalKind::Predict);
        self.single(encoder, "sph.end_step", &self.end_pipeline, &self.end_group);
        // The second half kick with the new derivatives, into the state (this sort's order).
        self.integrate.record(encoder, &lf.kick);
        match &lf.kick_density {
            Some(g) => self.integrate.record(encoder, g),
            None => Self::copy(encoder, self.rho_out.buffer(), self.rho.buffer(), self.rho.size_bytes()),
        }
        Self::copy(encoder, self.pos_s.buffer(), self.pos.buffer(), self.pos.size_bytes());
        Self::copy(encoder, self.mass_s.buffer(), self.mass.buffer(), self.mass.size_bytes());
        if !self.summation && !self.mdbc_walls() {
            self.record_walls(encoder, WallPass::LeapfrogKick);
        }
    }

    fn copy_state(&self, encoder: &mut wgpu::CommandEncoder, to_backup: bool) {
        for (state, backup, size) in &self.backup.pairs {
            if to_backup {
                Self::copy(encoder, state, backup, *size);
            } else {
                Self::copy(encoder, backup, state, *size);
            }
        }
    }

    /// One submission: (backup or restore), `n` steps from a fresh clock; returns the clock.
    fn run_batch(&self, ctx: &GpuContext, remaining: f32, n: u32, restore_first: bool) -> Result<GpuClock, GpuError> {
        self.clock.write(ctx, &[GpuClock::start(remaining, self.dt_floor)]);
        let mut encoder = ctx.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("sph.steps") });
        self.copy_state(&mut encoder, !restore_first);
        self.record_steps(&mut encoder, n);
        let submission = ctx.queue.submit([encoder.finish()]);
        ctx.wait(Some(submission))?;
        Ok(self.clock.read_to_vec(ctx)?[0])
    }

    /// Steps until the simulated time reaches `until_secs` (landing on it exactly: the
    /// last dt is clamped, as `Solver::step`'s `max_dt`) or `max_steps` steps are
    /// taken, whichever comes first, in batches of many steps per submission. The host
    /// reads two small buffers per batch (the clock and the CFL check), nothing per step.
    ///
    /// On a failure (a non-finite derivative, an adaptive dt below 1e-6 h / c0, a
    /// density error past `max_density_error` or a fluid particle out of the region) the
    /// state is the last good one: the batch is replayed from its start up to the
    /// step that failed, and the error names that step and its time.
    pub fn advance(&mut self, ctx: &GpuContext, until_secs: Option<f64>, max_steps: u64) -> Result<Advance, GpuError> {
        let mut done = Advance { steps: 0, dt_min: f64::INFINITY, dt_max: 0.0, last: self.last_step };
        let tol = until_secs.map_or(0.0, |t| 1e-12 * t.abs().max(1.0));
        while done.steps < max_steps {
            let remaining = match until_secs {
                Some(t) if t - self.time_secs <= tol => break,
                Some(t) => (t - self.time_secs) as f32,
                None => f32::MAX,
            };
            let left = (max_steps - done.steps).min(self.max_batch as u64) as u32;
            // Enough steps to reach the target at the last dt, a few spare (any left
            // over once it is reached take dt = 0 and change nothing).
            let wanted = if remaining < f32::MAX && self.last_dt > 0.0 {
                ((remaining / self.last_dt).ceil() as u64 + 2).min(u32::MAX as u64) as u32
            } else {
                left
            };
            let n = wanted.clamp(1, left);
            let clock = self.run_batch(ctx, remaining, n, false)?;
            let clock = if clock.failure != CLOCK_OK {
                // Replay from the batch's start to just before the failed step.
                let replay = self.run_batch(ctx, remaining, clock.failed_step, true)?;
                self.absorb(&replay, until_secs, &mut done, ctx)?;
                clock
            } else {
                self.absorb(&clock, until_secs, &mut done, ctx)?;
                clock
            };
            if let Some(e) = self.clock_error(&clock) {
                return Err(e);
            }
            if clock.steps < n {
                break; // the target was reached inside the batch
            }
        }
        if done.steps == 0 {
            done.dt_min = 0.0;
        }
        Ok(done)
    }

    /// Adds a finished batch's clock to the solver's time and step count.
    fn absorb(&mut self, clock: &GpuClock, until: Option<f64>, done: &mut Advance, ctx: &GpuContext) -> Result<(), GpuError> {
        self.steps += clock.steps as u64;
        done.steps += clock.steps as u64;
        match until {
            // The last dt was clamped to the remaining time: the target exactly.
            Some(t) if clock.remaining == 0.0 && clock.steps > 0 => self.time_secs = t,
            _ => match self.fixed_dt {
                Some(dt) => self.time_secs += clock.steps as f64 * dt,
                None => self.time_secs += clock.elapsed as f64 - clock.compensation as f64,
            },
        }
        if clock.steps > 0 {
            done.dt_min = done.dt_min.min(clock.dt_min as f64);
            done.dt_max = done.dt_max.max(clock.dt_max as f64);
            self.last_dt = clock.dt_max;
        }
        self.last_step = self.step_prev.read_to_vec(ctx)?[0];
        done.last = self.last_step;
        Ok(())
    }

    /// The error a failed clock reports, at the solver's (last good) step and time.
    fn clock_error(&self, clock: &GpuClock) -> Option<GpuError> {
        let (step, time_secs) = (self.steps, self.time_secs);
        Some(GpuError::Sim(match clock.failure {
            CLOCK_NON_FINITE => SimError::NonFinite { field: NON_FINITE_FIELD, particle: clock.failed_particle, step, time_secs },
            CLOCK_DT_COLLAPSED => {
                let limit = if self.last_step.limit == LIMIT_FORCE { DtLimit::Force } else { DtLimit::Acoustic };
                SimError::DtCollapsed { dt_secs: clock.failed_dt as f64, limit, step, time_secs }
            }
            CLOCK_DENSITY => SimError::DensityOutOfBounds {
                error: clock.failed_value,
                bound: self.host_params.max_density_error,
                particle: clock.failed_particle,
                step,
                time_secs,
            },
            CLOCK_ESCAPED => SimError::Escaped { count: clock.failed_count as usize, particle: clock.failed_particle, step, time_secs },
            _ => return None,
        }))
    }

    /// Times every labelled compute pass over `steps` real steps (one submission each,
    /// the state advancing as [`GpuSolver::step`] advances it) with GPU timestamp
    /// queries: (pass label, seconds per step), the passes sharing a label summed
    /// ("sph.bin_count" .. "sph.gather", "sph.density_rate", "sph.forces", "sph.xsph",
    /// "sph.time_step", "sph.integrate", ...), in the order a step first runs them.
    /// Off the normal step path: only this records timestamps. Fails with
    /// [`GpuError::Unsupported`] where the device has no `TIMESTAMP_QUERY`, and as
    /// [`GpuSolver::advance`] on a failed step (the state then the last good one).
    pub fn profile(&mut self, ctx: &GpuContext, steps: u32) -> Result<Vec<(String, f64)>, GpuError> {
        if !ctx.has_timestamps() {
            return Err(GpuError::Unsupported { what: "per-pass timings: the adapter has no timestamp queries".into() });
        }
        let capacity = wgpu::QUERY_SET_MAX_QUERIES;
        let query_set = ctx.device.create_query_set(&wgpu::QuerySetDescriptor {
            label: Some("sph.profile"),
            ty: wgpu::QueryType::Timestamp,
            count: capacity,
        });
        let resolve = ctx.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("sph.profile.resolve"),
            size: capacity as u64 * 8,
            usage: wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC,
            mapped_at_creation: false,
        });
        let ticks = GpuVec::<[u32; 2]>::zeroed(ctx, "sph.profile.ticks", capacity as usize)?;
        // ns per timestamp tick.
        let period_ns = ctx.queue.get_timestamp_period() as f64;
        let mut totals = Vec::new();
        let mut done = Advance { steps: 0, dt_min: f64::INFINITY, dt_max: 0.0, last: self.last_step };
        for _ in 0..steps {
            self.clock.write(ctx, &[GpuClock::start(f32::MAX, self.dt_floor)]);
            let mut encoder = ctx.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("sph.profile") });
            self.copy_state(&mut encoder, true);
            super::profile::start(&query_set, capacity);
            self.record_steps(&mut encoder, 1);
            let labels = super::profile::stop();
            let count = 2 * labels.len() as u32;
            if count > 0 {
                encoder.resolve_query_set(&query_set, 0..count, &resolve, 0);
                encoder.copy_buffer_to_buffer(&resolve, 0, ticks.buffer(), 0, count as u64 * 8);
            }
            let submission = ctx.queue.submit([encoder.finish()]);
            ctx.wait(Some(submission))?;
            let clock = self.clock.read_to_vec(ctx)?[0];
            if clock.failure != CLOCK_OK {
                // The failed step is the batch's only one: restore its start.
                self.run_batch(ctx, f32::MAX, 0, true)?;
                return Err(self.clock_error(&clock).expect("a failed clock"));
            }
            self.absorb(&clock, None, &mut done, ctx)?;
            let t: Vec<u64> = ticks.read_to_vec(ctx)?.into_iter().map(|[lo, hi]| lo as u64 | (hi as u64) << 32).collect();
            super::profile::accumulate(&mut totals, &labels, &t, period_ns);
        }
        for (_, secs) in &mut totals {
            *secs /= steps.max(1) as f64;
        }
        Ok(totals)
    }

    /// Runs `n` steps (in as few submissions as the batch size allows).
    pub fn step(&mut self, ctx: &GpuContext, n: u32) -> Result<Advance, GpuError> {
        self.advance(ctx, None, n as u64)
    }

    /// The CFL check of the current state (limit, the next dt, max density error).
    pub fn last_step(&self) -> GpuStep {
        self.last_step
    }

    /// Simulated seconds after the steps run so far.
    pub fn time_secs(&self) -> f64 {
        self.time_secs
    }

    /// Steps run so far.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    pub fn num_fluid(&self) -> usize {
        self.n as usize
    }

    /// Fluid positions (m), `[f32; 2]` per particle in the last sort's order: what a
    /// render pass draws from (bind as a read-only storage buffer or a vertex buffer).
    pub fn pos_buffer(&self) -> &GpuVec<[f32; 2]> {
        &self.pos
    }

    /// Fluid velocities (m/s), in the order of [`GpuSolver::pos_buffer`].
    pub fn vel_buffer(&self) -> &GpuVec<[f32; 2]> {
        &self.vel
    }

    /// Fluid densities (kg/m^2), in the order of [`GpuSolver::pos_buffer`].
    pub fn rho_buffer(&self) -> &GpuVec<f32> {
        &self.rho
    }

    /// Fluid masses (kg/m), in the order of [`GpuSolver::pos_buffer`].
    pub fn mass_buffer(&self) -> &GpuVec<f32> {
        &self.mass
    }

    /// The uniform the passes read the parameters from (other passes over this
    /// solver's buffers, e.g. `gpu::probe`, bind it too).
    pub fn params_uniform(&self) -> &Uniform<GpuSimParams> {
        &self.params
    }

    /// The parameters the shaders read now.
    pub fn params(&self) -> &GpuSimParams {
        &self.host_params
    }

    /// Changes the parameters live (B or c0, alpha, beta, XSPH eps, delta-SPH, the
    /// fixed dt or the Courant number, gravity, the kernel at the same support): the
    /// next step uses them. A change that alters what is recorded or allocated (the
    /// support and so the grid, density mode, time-step mode, XSPH on/off, the wall
    /// model, integrator) is refused with [`GpuError::Unsupported`], which names it:
    /// rebuild the solver from its state instead ([`GpuSolver::read_fluid`], and
    /// [`GpuSolver::read_walls`] for the dynamic walls' densities; a leapfrog solver
    /// re-evaluates its derivatives when built).
    pub fn set_params(&mut self, ctx: &GpuContext, params: &SimParams) -> Result<(), GpuError> {
        let mut next = GpuSimParams::from_params(params, &self.grid, self.n);
        next.dt = match params.time_step {
            TimeStepMode::Fixed => params.fixed_dt.unwrap_or(0.0) as f32,
            TimeStepMode::Adaptive => 0.0,
        };
        let old = &self.host_params;
        let structural = [
            ("the support (and so the grid)", next.support != old.support || next.num_cells != old.num_cells),
            ("the density mode", next.density_mode != old.density_mode),
            ("the time-step mode", (next.dt > 0.0) != (old.dt > 0.0)),
            ("XSPH on/off", (next.xsph_eps > 0.0) != (old.xsph_eps > 0.0)),
            ("the wall model", (next.flags & !FLAG_GRAVITY) != (old.flags & !FLAG_GRAVITY)),
            ("the integrator", params.integrator != self.integrator),
        ];
        if let Some((what, _)) = structural.iter().find(|(_, changed)| *changed) {
            return Err(GpuError::Unsupported { what: format!("changing {what} needs the GPU solver rebuilt from its state") });
        }
        self.fixed_dt = match params.time_step {
            TimeStepMode::Fixed => params.fixed_dt,
            TimeStepMode::Adaptive => None,
        };
        self.params.write(ctx, &next);
        self.host_params = next;
        Ok(())
    }

    /// The integrator the steps use.
    pub fn integrator(&self) -> Integrator {
        self.integrator
    }

    /// Dynamic wall particles (0 without them).
    pub fn num_walls(&self) -> usize {
        self.walls.as_ref().map_or(0, |w| w.n)
    }

    /// The dynamic wall particles' densities (kg/m^2) and density rates (kg/(m^2 s)),
    /// in the order of `DynamicWalls::pos` (they never move, so never reorder); None
    /// without dynamic walls.
    #[allow(clippy::type_complexity)]
    /// The dynamic wall particles' buffer (None without them).
    pub fn wall_buffer(&self) -> Option<&GpuVec<super::dynamic_walls::GpuWallParticle>> {
        self.walls.as_ref().map(|w| &w.walls)
    }

    pub fn read_walls(&self, ctx: &GpuContext) -> Result<Option<(Vec<f32>, Vec<f32>)>, GpuError> {
        let Some(w) = &self.walls else { return Ok(None) };
        let rho = w.walls.read_to_vec(ctx)?.into_iter().map(|p| p.rho).collect();
        Ok(Some((rho, w.drho.read_to_vec(ctx)?)))
    }

    /// The fluid state (pos m, vel m/s, rho kg/m^2, mass kg/m), in the last sort's order.
    #[allow(clippy::type_complexity)]
    pub fn read_fluid(&self, ctx: &GpuContext) -> Result<(Vec<Vec2>, Vec<Vec2>, Vec<f32>, Vec<f32>), GpuError> {
        let pos = self.pos.read_to_vec(ctx)?.into_iter().map(Vec2::from_array).collect();
        let vel = self.vel.read_to_vec(ctx)?.into_iter().map(Vec2::from_array).collect();
        Ok((pos, vel, self.rho.read_to_vec(ctx)?, self.mass.read_to_vec(ctx)?))
    }
}

// Inflow and outflow (issue 12): built on the merged solver next.
impl GpuSolver {
    pub fn capacity(&self) -> usize {
        self.n as usize
    }
    pub fn with_capacity(ctx: &GpuContext, solver: &Solver, _capacity: usize) -> Result<Self, GpuError> {
        Self::new(ctx, solver)
    }
    pub fn append_fluid(&mut self, _ctx: &GpuContext, _e: &crate::sim::flow::Emission) -> Result<(), GpuError> {
        Err(GpuError::Unsupported { what: "inflow is not built on the GPU solver yet".into() })
    }
    pub fn remove_fluid_in(&mut self, _ctx: &GpuContext, _r: &[crate::sim::flow::Region]) -> Result<(usize, f64), GpuError> {
        Err(GpuError::Unsupported { what: "outflow is not built on the GPU solver yet".into() })
    }
}
