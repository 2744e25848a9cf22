//! The whole step on the GPU: [`GpuSolver`] owns the particle buffers and the pipelines
//! of every pass and chains them as `Solver::step` does (src/sim/mod.rs), for both
//! integrators, with no value coming back to the host between steps.
//!
//! The symplectic Euler step (eq 49):
//!
//! Recorded before it, with the last step's buffer copies (8.), the clear of the cell
//! counts the binning (1.) starts from, so the step's dispatches share one compute pass
//! (`Recorder`; each its own while a profile times them).
//!
//! 0. "sph.begin_step" (between two steps of a batch "sph.commit_begin_step", the
//!    last step's 9. and this one's 0. in one dispatch): the dt-collapse check, then
//!    dt = min(dt, time left to the target) (the CPU's `max_dt`, so a batch lands on
//!    an output time exactly);
//! 1. "sph.bin_count" .. "sph.scatter": bin the particles by cell;
//! 2. "sph.sort_gather": the stable in-cell sort, which moves the state (`pos`, `vel`,
//!    `rho`, `mass`) to its sorted slots as it goes, pos and vel into `pos_vel`, rho
//!    and mass into their sorted copies (one pass where the sort, a gather per array
//!    and a pack were six);
//! 3. the dynamic walls' density ("sph.wall_density_rate", or "sph.wall_summation"),
//!    "sph.density_rate" (with the walls' part of the sum; in continuity mode it also
//!    advances the density, rho_out = rho + dt drho with the previous step's dt, before
//!    the forces see it, and packs the EOS terms the forces read; the walls' pass
//!    advances theirs likewise);
//! 4. "sph.forces" (with the LJ or dynamic walls and gravity; each workgroup also
//!    writes its partial of the step check, and sums the drift correction, XSPH and
//!    shifting, where the scene has one);
//! 5. "sph.time_step": the partials folded into the new CFL limit (and the non-finite
//!    check, the max density error) into `step_next`;
//! 6. in "sph.time_step"'s thread 0, the step's end: a non-finite derivative, then
//!    the blow-up guard (a density error past `max_density_error`, a fluid particle
//!    out of the region, both just reduced) fails the batch at this step; else the dt
//!    joins the batch's clock (time, steps, dt range);
//! 7. "sph.integrate" with the previous step's dt (`step_prev`): v += dt a,
//!    x += dt (v + xsph), from `pos_vel` into the state's pos and vel (sorted order);
//! 8. buffer copies: the advanced (or summed) density `rho_out` and the sorted mass
//!    become the state the next binning sorts;
//! 9. "sph.commit_step": `step_next` becomes `step_prev` (for a step taken).
//!
//! The leapfrog (kick-drift-kick), whose dt comes from the CFL limit of the stored
//! derivatives, those of the state (no lag):
//!
//! 0. "sph.begin_step" as above (the clear of the cell counts before it);
//! 1. "sph.leapfrog_kick_drift" (and "sph.wall_half_kick"): v += dt/2 a,
//!    rho += dt/2 drho (continuity), x += dt (v + xsph), on the state with the stored
//!    derivatives; both are in the last sort's order;
//! 2. the binning, which also gathers the state and the stored acc, drho (and xsph)
//!    into sorted copies ("sph.gather");
//! 3. "sph.pack_predict" and "sph.predict_density": the passes see v + dt/2 a and
//!    rho + dt/2 drho (`Eval::Predict`), the state is not changed;
//!    "sph.wall_predict_eos" likewise for the walls;
//! 4. the density, force, XSPH and time-step passes as above, writing the new
//!    derivatives (in the new sort's order) and their CFL limit;
//! 5. the step's end, in "sph.time_step" as above;
//! 6. "sph.leapfrog_kick", "sph.wall_leapfrog_kick", "sph.leapfrog_kick_density": the
//!    second half kick from the sorted arrays into the state (positions and masses
//!    copied, after the walls' kick, which binds none of them), which is now in this
//!    sort's order, as the new derivatives are;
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
    GpuIntegrate, IntegrateGroup, KickDriftBindings, LeapfrogDensityBindings, LeapfrogKickBindings, LeapfrogKickDriftBindings,
};
use super::params::{GpuSimParams, FLAG_GRAVITY, FLAG_RIEMANN_SEPARATING, FLAG_SHIFT_NEAR_WALLS};
use super::recorder::Recorder;
use super::time_step::{GpuStep, GpuTimeStep, StepEnd, TimeStepBindings, TimeStepGroup, LIMIT_FORCE, NO_INDEX};
use super::{GpuContext, GpuError, ShaderFile, WORKGROUP_SIZE};
use crate::gpu::bin::{BinBuffers, CountsCleared, GpuBin, PackedGather};
use crate::scene::{DensityMode, Integrator, TimeStepMode};
use crate::sim::bin::CellGrid;
use crate::sim::{DtLimit, SimError, SimParams, Solver};

/// What a GPU non-finite failure names: the force pass's derivatives, of a particle
/// in the last sort's order.
pub const NON_FINITE_FIELD: &str = "derivative (GPU; particle in sorted order)";
use bytemuck::{Pod, Zeroable};
use glam::Vec2;

mod bind;
mod buffers;
use bind::*;
use buffers::*;
pub use buffers::{
    max_particles, BYTES_PER_PARTICLE, BYTES_PER_WALL_PARTICLE, LEAPFROG_BYTES_PER_PARTICLE, TRANSPORT_BYTES_PER_PARTICLE,
    WIDEST_ARRAY_BYTES,
};

pub const SOLVER_WGSL: ShaderFile = ShaderFile {
    file: "solver.wgsl",
    source: include_str!("../../../shaders/solver.wgsl"),
    includes: &[],
    entry_points: &[
        ("pack_predict", [WORKGROUP_SIZE, 1, 1]),
        ("predict_density", [WORKGROUP_SIZE, 1, 1]),
        ("begin_step", [1, 1, 1]),
        ("commit_step", [1, 1, 1]),
        ("commit_begin_step", [1, 1, 1]),
    ],
    overrides: &[],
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

/// The most steps one submission holds for `n` fluid particles: about 2e7
/// particle-steps, 8 to 500 steps (bounds a submission's length).
fn max_batch(n: u32) -> u32 {
    (20_000_000 / n.max(1) as u64).clamp(8, 500) as u32
}

/// A GPU simulation of one scene: buffers, pipelines and bound passes.
#[derive(Debug)]
pub struct GpuSolver {
    n: u32,
    dispatch: (u32, u32),
    summation: bool,
    integrator: Integrator,
    pipelines: Pipelines,
    params: Uniform<GpuSimParams>,
    host_params: GpuSimParams,
    grid: CellGrid,
    state: State,
    /// What a step reads from the step before, copied aside at the start of the batch
    /// in flight: restored on a failure.
    backup: Backup,
    /// The leapfrog's buffers and passes (None for symplectic Euler).
    leapfrog: Option<Leapfrog>,
    /// The dynamic boundary particles (None without them).
    walls: Option<DynamicWalls>,
    // Bound to the passes; the host reads none of it (it writes the drift correction
    // of particles it adds, and the compaction binds it).
    scratch: Scratch,
    bin_buffers: BinBuffers,
    groups: Groups,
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
    /// The outflow's compaction, built at the first removal (`flow.rs`).
    compaction: Option<super::flow::GpuCompaction>,
    /// Whether the continuity reads v + dv (`sim::transport_continuity`): what the
    /// passes were bound for.
    transport: bool,
}

/// The buffers and pipelines of a [`GpuSolver`] before its passes are bound: what
/// [`GpuSolver::build_buffers`] creates and [`GpuSolver::bind_passes`] binds.
struct BuiltBuffers {
    host: GpuSimParams,
    params: Uniform<GpuSimParams>,
    pipelines: Pipelines,
    /// s: see [`GpuSolver`]'s `dt_floor`.
    dt_floor: f32,
    state: State,
    scratch: Scratch,
    bin_buffers: BinBuffers,
    lf_buffers: Option<LeapfrogBuffers>,
    summation: bool,
    /// Whether the continuity reads v + dv (`sim::transport_continuity`).
    transport: bool,
}

impl BuiltBuffers {
    /// Binds the binning's gathers: the leapfrog's of the state and stored
    /// derivatives, or symplectic Euler's packed gather into `pos_vel`.
    fn bind_gathers(&mut self, ctx: &GpuContext) {
        let Self { params, pipelines, state, scratch, bin_buffers, lf_buffers, .. } = self;
        if let Some(lf) = lf_buffers {
            state.add_gathers(ctx, &pipelines.bin, params, bin_buffers);
            lf.add_gathers(ctx, &pipelines.bin, params, scratch, bin_buffers);
        } else {
            let packed = PackedGather {
                pos: &state.pos,
                vel: &state.vel,
                rho: &state.rho,
                mass: &state.mass,
                pos_vel: &scratch.pos_vel,
                rho_sorted: &state.rho_s,
                mass_sorted: &state.mass_s,
                drift: scratch.drift_seen.as_ref().map(|d| (&scratch.xsph, d)),
            };
            bin_buffers.gather_packed(ctx, &pipelines.bin, params, packed);
        }
    }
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

impl GpuSolver {
    /// Uploads `solver`'s particles, parameters, grid and walls (LJ or dynamic), for
    /// either integrator and density mode. Fails only where the device cannot hold the
    /// scene ([`GpuError::TooManyParticles`], [`GpuError::TooLarge`]), a pipeline does
    /// not build, or the initial state has a non-finite derivative.
    pub fn new(ctx: &GpuContext, solver: &Solver) -> Result<Self, GpuError> {
        Self::with_capacity(ctx, solver, solver.fluid.len())
    }

    /// [`GpuSolver::new`] with buffers for `capacity` fluid particles (at least the
    /// solver's): room for inflow ([`GpuSolver::append_fluid`]). Every per-particle
    /// pass is dispatched over the capacity and skips the slots past the count in
    /// `params.n_particles`.
    pub fn with_capacity(ctx: &GpuContext, solver: &Solver, capacity: usize) -> Result<Self, GpuError> {
        let n = solver.fluid.len();
        let capacity = capacity.max(n).max(1);
        let grid = solver.grid();
        check_capacity(ctx, capacity, grid)?;
        let built = Self::build_buffers(ctx, solver, grid, capacity)?;
        let (walls, groups, lf_groups) = Self::bind_passes(ctx, solver, &built)?;
        let BuiltBuffers { host, params, pipelines, dt_floor, state, scratch, bin_buffers, lf_buffers, summation, transport } = built;
        let leapfrog = lf_buffers.zip(lf_groups).map(|(lf, g)| Leapfrog::with_buffers(lf, g));
        let backup = Backup::new(ctx, &state, &scratch, walls.as_ref(), leapfrog.as_ref())?;

        let mut s = Self {
            n: n as u32,
            dispatch: ctx.dispatch_size(capacity as u32),
            summation,
            integrator: solver.params.integrator,
            pipelines,
            params,
            host_params: host,
            grid: grid.clone(),
            state,
            backup,
            leapfrog,
            walls,
            scratch,
            bin_buffers,
            groups,
            dt_floor,
            max_batch: max_batch(n as u32),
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
            compaction: None,
            transport,
        };
        s.first_eval(ctx)?;
        s.drift_to_state_order(ctx, n)?;
        Ok(s)
    }

    /// The buffer stage of [`GpuSolver::with_capacity`]: the parameters, pipelines,
    /// state, scratch, binning and leapfrog buffers, created in that order, with the
    /// binning's gathers bound.
    fn build_buffers(ctx: &GpuContext, solver: &Solver, grid: &CellGrid, capacity: usize) -> Result<BuiltBuffers, GpuError> {
        let n = solver.fluid.len();
        let mut host = GpuSimParams::from_params(&solver.params, grid, n as u32);
        host.dt = match solver.params.time_step {
            TimeStepMode::Fixed => solver.params.fixed_dt.unwrap_or(0.0) as f32,
            TimeStepMode::Adaptive => 0.0,
        };
        let params = Uniform::new(ctx, "sph.params", &host);
        let summation = solver.params.density_mode == DensityMode::Summation;
        let integrator = solver.params.integrator;
        let xsph_on = host.drift_corrected();
        let transport = crate::sim::transport_continuity(&solver.params);

        let pipelines = Pipelines::new(ctx)?;
        let dt_floor = 1e-6 * solver.params.h / solver.params.eos.c0;
        let state = State::new(ctx, &solver.fluid, capacity, dt_floor)?;
        let scratch = Scratch::new(ctx, capacity, solver.walls.as_ref(), transport && integrator == Integrator::SymplecticEuler)?;
        if transport && solver.fluid.xsph.len() == n && n > 0 {
            // Carried over from the solver (its last correction, in the state's order):
            // the first evaluation's continuity reads it, as the CPU's does.
            scratch.xsph.write_at(ctx, 0, &v2(&solver.fluid.xsph));
        }
        let bin_buffers = BinBuffers::new(ctx, &pipelines.bin, &params, &state.pos, host.num_cells)?;
        let lf_buffers = match integrator {
            Integrator::Leapfrog => Some(LeapfrogBuffers::new(ctx, capacity, xsph_on, summation)?),
            Integrator::SymplecticEuler => None,
        };
        let mut built = BuiltBuffers { host, params, pipelines, dt_floor, state, scratch, bin_buffers, lf_buffers, summation, transport };
        built.bind_gathers(ctx);
        Ok(built)
    }

    /// The binding stage of [`GpuSolver::with_capacity`]: the dynamic walls (their
    /// buffers and passes), then every pass's bind groups, then the leapfrog's.
    fn bind_passes(
        ctx: &GpuContext,
        solver: &Solver,
        built: &BuiltBuffers,
    ) -> Result<(Option<DynamicWalls>, Groups, Option<LeapfrogGroups>), GpuError> {
        let BuiltBuffers { host, params, pipelines, state, scratch, bin_buffers, lf_buffers, summation, transport, .. } = built;
        let cell_start = &bin_buffers.cell_start;
        let seen = SeenDensity::new(state, lf_buffers.as_ref(), *summation);
        let drift = match lf_buffers {
            Some(lf) => lf.xsph_s.as_ref(),
            None => scratch.drift_seen.as_ref(),
        }
        .filter(|_| *transport);
        let walls = match solver.dynamic_walls.as_ref().filter(|w| !w.is_empty()) {
            Some(w) => Some(DynamicWalls::new(ctx, w, params, state, scratch, cell_start, seen.rho_seen, drift)?),
            None => None,
        };
        let b = StepBuffers {
            params,
            host,
            state,
            scratch,
            cell_start,
            seen,
            walls: walls.as_ref(),
            drift,
            summation: *summation,
            leapfrog: lf_buffers.is_some(),
        };
        let groups = Groups::bind(ctx, pipelines, &b)?;
        let lf_groups = lf_buffers.as_ref().map(|lf| Leapfrog::bind(ctx, pipelines, &b, lf));
        Ok((walls, groups, lf_groups))
    }

    /// After the first evaluation, the drift correction it wrote (in its sort's order)
    /// put into the state's order, which symplectic Euler's first step gathers it from.
    fn drift_to_state_order(&mut self, ctx: &GpuContext, n: usize) -> Result<(), GpuError> {
        if self.scratch.drift_seen.is_some() && n > 0 {
            // The first evaluation's force pass wrote its drift correction in its sort's
            // order, but symplectic Euler leaves the state in its own, from which the
            // first step gathers the drift: put it in the state's order (the CPU's first
            // evaluation reorders its state with it). Once, at the build.
            let sorted = self.scratch.xsph.read_first(ctx, n)?;
            let perm = self.bin_buffers.perm.read_first(ctx, n)?;
            let mut drift = vec![[0.0f32; 2]; n];
            for (slot, &i) in perm.iter().enumerate() {
                drift[i as usize] = sorted[slot];
            }
            self.scratch.xsph.write_at(ctx, 0, &drift);
        }
        Ok(())
    }

    /// The first dt: one plain evaluation at the initial state. Symplectic Euler
    /// leaves the state as it is (the next binning sorts it the same way); its density
    /// pass, specialised with the advance, reads step_prev's dt = 0 (still zero) and
    /// so hands the forces the state's density unchanged. The
    /// leapfrog records its predictor evaluation, with step_prev still zero (dt = 0:
    /// nothing is predicted), and then stores the state in that sort's order, the
    /// order of the derivatives it reuses (the CPU's `bin` reorders its state too).
    fn first_eval(&mut self, ctx: &GpuContext) -> Result<(), GpuError> {
        let mut rec = Recorder::new(ctx, "sph.first_eval");
        let kind = if self.leapfrog.is_some() { EvalKind::Predict } else { EvalKind::Plain };
        let cleared = self.pipelines.bin.record_clear(&mut rec, &self.bin_buffers);
        self.record_eval(&mut rec, kind, false, cleared);
        let s = &self.state;
        let encoder = rec.encoder();
        encoder.copy_buffer_to_buffer(s.step_next.buffer(), 0, s.step_prev.buffer(), 0, s.step_next.size_bytes());
        if self.leapfrog.is_some() {
            let rho_state = if self.summation { &s.rho_out } else { &s.rho_s };
            for (from, to, size) in [
                (s.pos_s.buffer(), s.pos.buffer(), s.pos.size_bytes()),
                (s.vel_s.buffer(), s.vel.buffer(), s.vel.size_bytes()),
                (rho_state.buffer(), s.rho.buffer(), s.rho.size_bytes()),
                (s.mass_s.buffer(), s.mass.buffer(), s.mass.size_bytes()),
            ] {
                encoder.copy_buffer_to_buffer(from, 0, to, 0, size);
            }
        }
        let submission = ctx.queue.submit([rec.finish()]);
        ctx.wait(Some(submission))?;
        self.last_step = self.state.step_prev.read_to_vec(ctx)?[0];
        if self.last_step.non_finite != NO_INDEX {
            return Err(SimError::NonFinite {
                field: NON_FINITE_FIELD,
                particle: self.last_step.non_finite,
                step: self.steps,
                time_secs: self.time_secs,
            }
            .into());
        }
        self.last_dt = self.last_step.dt;
        Ok(())
    }
    fn per_particle(&self, rec: &mut Recorder, label: &str, pipeline: &wgpu::ComputePipeline, group: &wgpu::BindGroup) {
        rec.dispatch_one(label, pipeline, group, self.dispatch);
    }

    /// The walls take their density from the fluid (mDBC), not by eq 25.
    fn mdbc_walls(&self) -> bool {
        self.walls.as_ref().is_some_and(DynamicWalls::is_mdbc)
    }

    fn record_walls(&self, rec: &mut Recorder, which: WallPass) {
        if let Some(w) = &self.walls {
            w.passes.record(rec, &w.group, which);
        }
    }

    /// Bin (the cell counts cleared before: `GpuBin::record_clear`, its token) and pack
    /// (predicted for [`EvalKind::Predict`]), the walls' density and EOS
    /// terms, the fluid's density (advanced with `step_prev` for [`EvalKind::Advance`])
    /// and EOS, forces, XSPH and the CFL limit into `step_next`: `Solver::eval`.
    /// With `end_step` the time step's last pass also ends the step being taken (every
    /// step's evaluation; the first evaluation's takes no step).
    fn record_eval(&self, rec: &mut Recorder, kind: EvalKind, end_step: bool, cleared: CountsCleared) {
        self.pipelines.bin.record_cleared(rec, &self.bin_buffers, cleared);
        // The symplectic Euler step's sort wrote pos_vel and the sorted rho and mass; the
        // leapfrog's predictor packs its own.
        if let (EvalKind::Predict, Some(lf)) = (kind, &self.leapfrog) {
            self.per_particle(rec, "sph.pack_predict", &self.pipelines.pack_predict, &lf.pack_predict_group);
            if let Some(g) = &lf.predict_density_group {
                self.per_particle(rec, "sph.predict_density", &self.pipelines.predict_density, g);
            }
        }
        // The walls' density first, from the fluid as the passes see it (their EOS
        // terms before their rate overwrites the drho the predictor reads).
        if self.mdbc_walls() {
            // mDBC: the walls' density from the fluid at their ghost nodes.
            self.record_walls(rec, WallPass::Mdbc);
        } else if self.summation {
            self.record_walls(rec, WallPass::Summation);
        } else {
            match kind {
                EvalKind::Plain => self.record_walls(rec, WallPass::Eos),
                EvalKind::Predict => self.record_walls(rec, WallPass::PredictEos),
                EvalKind::Advance => {}
            }
            // The symplectic Euler step advances the walls' density with their new rate
            // in the same pass (the fluid's density pass does not read it).
            let rate = if kind == EvalKind::Advance { WallPass::DensityRateAdvance } else { WallPass::DensityRate };
            self.record_walls(rec, rate);
        }
        // With the symplectic Euler step's advance (continuity), in the density pass.
        self.pipelines.density.record(rec, &self.groups.density);
        self.pipelines.forces.record(rec, &self.groups.forces);
        self.pipelines.time_step.record(rec, &self.groups.time, end_step);
    }

    fn single(&self, rec: &mut Recorder, label: &str, pipeline: &wgpu::ComputePipeline, group: &wgpu::BindGroup) {
        rec.dispatch_one(label, pipeline, group, (1, 1));
    }

    fn copy(rec: &mut Recorder, from: &wgpu::Buffer, to: &wgpu::Buffer, size: u64) {
        rec.encoder().copy_buffer_to_buffer(from, 0, to, 0, size);
    }

    /// The compute passes and dispatches one step adds to a batch, counted from
    /// recordings of two steps and of one (never submitted): a batch of n steps
    /// records n times this, and one single-thread dispatch more (its last commit).
    pub fn recorded_per_step(&self, ctx: &GpuContext) -> super::profile::RecordedCounts {
        let counted = |n| {
            let mut rec = Recorder::new(ctx, "sph.count");
            super::profile::count(|| self.record_steps(&mut rec, n)).1
        };
        let (one, two) = (counted(1), counted(2));
        super::profile::RecordedCounts {
            compute_passes: two.compute_passes - one.compute_passes,
            dispatches: two.dispatches - one.dispatches,
            bytes_bound: two.bytes_bound - one.bytes_bound,
        }
    }

    /// Encodes `n` whole steps (no host round trip between them), each clamped by and
    /// counted on the clock (see `solver.wgsl`), by the scene's integrator. Between two
    /// steps one single-thread dispatch commits the first and begins the second.
    pub fn record_steps(&self, rec: &mut Recorder, n: u32) {
        for k in 0..n {
            // First, with the last step's copies: the step's dispatches then share one
            // compute pass.
            let cleared = self.pipelines.bin.record_clear(rec, &self.bin_buffers);
            match k {
                0 => self.single(rec, "sph.begin_step", &self.pipelines.begin, &self.groups.begin),
                _ => self.single(rec, "sph.commit_begin_step", &self.pipelines.commit_begin, &self.groups.commit_begin),
            }
            match &self.leapfrog {
                None => self.record_symplectic_euler(rec, cleared),
                Some(lf) => self.record_leapfrog(rec, lf, cleared),
            }
        }
        if n > 0 {
            self.single(rec, "sph.commit_step", &self.pipelines.commit, &self.groups.commit);
        }
    }

    /// One symplectic Euler step after "sph.begin_step" (`Solver::step`'s first branch).
    fn record_symplectic_euler(&self, rec: &mut Recorder, cleared: CountsCleared) {
        // What the forces saw: the summation density or the advanced one.
        let rho_forces = &self.state.rho_out;
        self.record_eval(rec, EvalKind::Advance, true, cleared);
        self.pipelines.integrate.record(rec, &self.groups.kick);
        Self::copy(rec, rho_forces.buffer(), self.state.rho.buffer(), self.state.rho.size_bytes());
        Self::copy(rec, self.state.mass_s.buffer(), self.state.mass.buffer(), self.state.mass.size_bytes());
    }

    /// One leapfrog step after "sph.begin_step" (`Solver::step`'s second branch).
    fn record_leapfrog(&self, rec: &mut Recorder, lf: &Leapfrog, cleared: CountsCleared) {
        // Half kick and drift with the stored derivatives.
        self.pipelines.integrate.record(rec, &lf.kick_drift);
        if !self.summation && !self.mdbc_walls() {
            self.record_walls(rec, WallPass::HalfKick);
        }
        // The passes see v + dt/2 a and rho + dt/2 drho; the state holds the half step.
        self.record_eval(rec, EvalKind::Predict, true, cleared);
        // The second half kick with the new derivatives, into the state (this sort's order).
        self.pipelines.integrate.record(rec, &lf.kick);
        // The walls' second kick before the fluid's copies (it binds none of their
        // buffers), so the step's dispatches share one compute pass.
        if !self.summation && !self.mdbc_walls() {
            self.record_walls(rec, WallPass::LeapfrogKick);
        }
        match &lf.kick_density {
            Some(g) => self.pipelines.integrate.record(rec, g),
            None => Self::copy(rec, self.state.rho_out.buffer(), self.state.rho.buffer(), self.state.rho.size_bytes()),
        }
        Self::copy(rec, self.state.pos_s.buffer(), self.state.pos.buffer(), self.state.pos.size_bytes());
        Self::copy(rec, self.state.mass_s.buffer(), self.state.mass.buffer(), self.state.mass.size_bytes());
    }

    fn copy_state(&self, rec: &mut Recorder, to_backup: bool) {
        for (state, backup, size) in &self.backup.pairs {
            if to_backup {
                Self::copy(rec, state, backup, *size);
            } else {
                Self::copy(rec, backup, state, *size);
            }
        }
    }

    /// One submission: (backup or restore), `n` steps from a fresh clock; returns the clock.
    fn run_batch(&self, ctx: &GpuContext, remaining: f32, n: u32, restore_first: bool) -> Result<GpuClock, GpuError> {
        self.state.clock.write(ctx, &[GpuClock::start(remaining, self.dt_floor)]);
        let mut rec = Recorder::new(ctx, "sph.steps");
        self.copy_state(&mut rec, !restore_first);
        self.record_steps(&mut rec, n);
        let submission = ctx.queue.submit([rec.finish()]);
        ctx.wait(Some(submission))?;
        Ok(self.state.clock.read_to_vec(ctx)?[0])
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
        self.last_step = self.state.step_prev.read_to_vec(ctx)?[0];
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
    /// ("sph.bin_count" .. "sph.sort_gather" (the leapfrog's "sph.sort_cells" and
    /// "sph.gather"), "sph.density_rate", "sph.forces", "sph.time_step",
    /// "sph.integrate", ...), in the order a step first runs them.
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
            self.state.clock.write(ctx, &[GpuClock::start(f32::MAX, self.dt_floor)]);
            let mut rec = Recorder::new(ctx, "sph.profile");
            self.copy_state(&mut rec, true);
            super::profile::start(&query_set, capacity);
            self.record_steps(&mut rec, 1);
            let labels = super::profile::stop();
            let count = 2 * labels.len() as u32;
            if count > 0 {
                let encoder = rec.encoder();
                encoder.resolve_query_set(&query_set, 0..count, &resolve, 0);
                encoder.copy_buffer_to_buffer(&resolve, 0, ticks.buffer(), 0, count as u64 * 8);
            }
            let submission = ctx.queue.submit([rec.finish()]);
            ctx.wait(Some(submission))?;
            let clock = self.state.clock.read_to_vec(ctx)?[0];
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
        &self.state.pos
    }

    /// Fluid velocities (m/s), in the order of [`GpuSolver::pos_buffer`].
    pub fn vel_buffer(&self) -> &GpuVec<[f32; 2]> {
        &self.state.vel
    }

    /// Fluid densities (kg/m^2), in the order of [`GpuSolver::pos_buffer`].
    pub fn rho_buffer(&self) -> &GpuVec<f32> {
        &self.state.rho
    }

    /// Fluid masses (kg/m), in the order of [`GpuSolver::pos_buffer`].
    pub fn mass_buffer(&self) -> &GpuVec<f32> {
        &self.state.mass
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
        // Flags the shaders read per step: changing them records nothing new.
        const LIVE_FLAGS: u32 = FLAG_GRAVITY | FLAG_SHIFT_NEAR_WALLS | FLAG_RIEMANN_SEPARATING;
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
            ("particle shifting on/off", (next.shift_coefficient > 0.0) != (old.shift_coefficient > 0.0)),
            ("the artificial pressure on/off", (next.tensile_negative > 0.0) != (old.tensile_negative > 0.0)),
            ("the Riemann solver on/off", next.riemann_on != old.riemann_on),
            ("the wall model", (next.flags & !LIVE_FLAGS) != (old.flags & !LIVE_FLAGS)),
            ("the integrator", params.integrator != self.integrator),
            ("the continuity's transport velocity", crate::sim::transport_continuity(params) != self.transport),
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

    /// The walls' push on each fluid particle at the last force evaluation (m/s^2, in
    /// the order of [`GpuSolver::pos_buffer`]): what the wall-face gauges read; zeros
    /// without walls.
    pub fn wall_push_buffer(&self) -> &GpuVec<[f32; 2]> {
        &self.scratch.wall_push
    }

    /// [`GpuSolver::wall_push_buffer`] read back (None: the scene has no walls).
    pub fn read_wall_push(&self, ctx: &GpuContext) -> Result<Option<Vec<Vec2>>, GpuError> {
        if self.walls.is_none() && self.scratch.lj_walls.is_none() {
            return Ok(None);
        }
        Ok(Some(self.scratch.wall_push.read_first(ctx, self.n as usize)?.into_iter().map(Vec2::from_array).collect()))
    }

    /// The dynamic wall particles' buffer (None without them).
    pub fn wall_buffer(&self) -> Option<&GpuVec<super::dynamic_walls::GpuWallParticle>> {
        self.walls.as_ref().map(|w| &w.walls)
    }

    /// The dynamic wall particles' densities (kg/m^2) and density rates (kg/(m^2 s)),
    /// in the order they last went up (the host's `DynamicWalls` then); None without
    /// dynamic walls.
    #[allow(clippy::type_complexity)]
    pub fn read_walls(&self, ctx: &GpuContext) -> Result<Option<(Vec<f32>, Vec<f32>)>, GpuError> {
        let Some(w) = &self.walls else { return Ok(None) };
        let rho = w.walls.read_to_vec(ctx)?.into_iter().map(|p| p.rho).collect();
        Ok(Some((rho, w.drho.read_to_vec(ctx)?)))
    }

    /// The dt the next step takes before the clamp to a target, s: the fixed dt, else
    /// the CFL step of the last evaluation (what "sph.begin_step" reads).
    pub fn next_dt(&self) -> f64 {
        self.last_step.dt as f64
    }

    /// Replaces the dynamic walls' state with `w`'s as it stands (positions,
    /// velocities, densities and rates, mDBC ghost nodes, cell starts): a moving
    /// obstacle placed and re-sorted on the host before a step (`Stepper`). The count
    /// and the grid are the ones the solver was built with.
    pub fn upload_walls(&self, ctx: &GpuContext, w: &crate::sim::dynamic_boundary::DynamicWalls) {
        let Some(g) = &self.walls else { return };
        assert_eq!(g.n, w.len(), "the walls' count is fixed");
        g.walls.write(ctx, &GpuWallParticle::all(w));
        g.drho.write(ctx, &w.drho);
        g.cell_start.write(ctx, &w.grid.cell_start);
        if let Some(ghosts) = &g.mdbc {
            ghosts.write(ctx, &v2(&w.ghost));
        }
    }

    /// The last drift correction, m/s, in the order of [`GpuSolver::read_fluid`], where
    /// the continuity reads it (`sim::transport_continuity`); None elsewhere. A solver
    /// built from the state carries it on.
    pub fn read_drift(&self, ctx: &GpuContext) -> Result<Option<Vec<Vec2>>, GpuError> {
        if !self.transport {
            return Ok(None);
        }
        Ok(Some(self.scratch.xsph.read_first(ctx, self.n as usize)?.into_iter().map(Vec2::from_array).collect()))
    }

    /// The fluid state (pos m, vel m/s, rho kg/m^2, mass kg/m), in the last sort's order.
    #[allow(clippy::type_complexity)]
    pub fn read_fluid(&self, ctx: &GpuContext) -> Result<(Vec<Vec2>, Vec<Vec2>, Vec<f32>, Vec<f32>), GpuError> {
        // The count's worth, not the capacity's.
        let (s, n) = (&self.state, self.n as usize);
        let pos = s.pos.read_first(ctx, n)?.into_iter().map(Vec2::from_array).collect();
        let vel = s.vel.read_first(ctx, n)?.into_iter().map(Vec2::from_array).collect();
        Ok((pos, vel, s.rho.read_first(ctx, n)?, s.mass.read_first(ctx, n)?))
    }
}

// Inflow and outflow (`sim::flow`; the compaction in `flow.rs`).
impl GpuSolver {
    /// Fluid particles the buffers hold room for.
    pub fn capacity(&self) -> usize {
        self.state.pos.len()
    }

    /// A new particle count: the passes' uniform and the batch length follow it.
    fn set_count(&mut self, ctx: &GpuContext, n: u32) {
        self.n = n;
        self.host_params.n_particles = n;
        self.params.write(ctx, &self.host_params);
        self.max_batch = max_batch(n);
    }

    /// Appends `e`'s particles after the last, between steps (the caller makes room:
    /// [`GpuSolver::capacity`]). Symplectic Euler only: the leapfrog's stored
    /// derivatives would need an evaluation of their own (the stepper rebuilds it).
    pub fn append_fluid(&mut self, ctx: &GpuContext, e: &crate::sim::flow::Emission) -> Result<(), GpuError> {
        let (n, k) = (self.n as usize, e.len());
        if n + k > self.capacity() {
            return Err(GpuError::Unsupported {
                what: format!("{k} particles more than the {} the GPU buffers hold room for", self.capacity() - n),
            });
        }
        if self.leapfrog.is_some() {
            return Err(GpuError::Unsupported { what: "adding particles in place to the leapfrog's GPU state".into() });
        }
        let s = &self.state;
        s.pos.write_at(ctx, n, &v2(&e.pos));
        s.vel.write_at(ctx, n, &v2(&e.vel));
        s.rho.write_at(ctx, n, &vec![e.rho; k]);
        s.mass.write_at(ctx, n, &vec![e.mass; k]);
        if self.scratch.drift_seen.is_some() {
            // No drift correction yet for the new particles (the CPU's `add_fluid`).
            self.scratch.xsph.write_at(ctx, n, &vec![[0.0f32; 2]; k]);
        }
        self.set_count(ctx, (n + k) as u32);
        Ok(())
    }

    /// Removes the fluid inside any of `regions`, between steps, keeping the others'
    /// order; returns how many went and their mass, kg/m.
    pub fn remove_fluid_in(&mut self, ctx: &GpuContext, regions: &[crate::sim::flow::Region]) -> Result<(usize, f64), GpuError> {
        if self.leapfrog.is_some() {
            return Err(GpuError::Unsupported { what: "removing particles in place from the leapfrog's GPU state".into() });
        }
        let s = &self.state;
        let b = super::flow::FlowBindings {
            pos: &s.pos,
            vel: &s.vel,
            rho: &s.rho,
            mass: &s.mass,
            pos_out: &s.pos_s,
            vel_out: &s.vel_s,
            rho_out: &s.rho_s,
            mass_out: &s.mass_s,
            drift: self.scratch.drift_seen.as_ref().map(|_| &self.scratch.xsph),
        };
        if self.compaction.is_none() {
            let c = super::flow::GpuCompaction::new(ctx, &b, self.capacity() as u32)?;
            self.compaction = Some(c);
        }
        let (kept, gone) = self.compaction.as_ref().expect("just built").remove(ctx, &b, self.n, regions)?;
        let removed = (self.n - kept) as usize;
        if removed > 0 {
            self.set_count(ctx, kept);
        }
        Ok((removed, gone.iter().map(|&m| m as f64).sum()))
    }
}
