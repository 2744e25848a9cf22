//! The whole symplectic-Euler step on the GPU: [`GpuSolver`] owns the particle
//! buffers and the pipelines of every pass and chains them as `Solver::step` does
//! (src/sim/mod.rs), with no value coming back to the host between steps:
//!
//! 0. "sph.begin_step": the dt-collapse check, then dt = min(dt, time left to the
//!    target) (the CPU's `max_dt`, so a batch lands on an output time exactly);
//! 1. "sph.bin_count" .. "sph.gather": sort the state (`pos`, `vel`, `rho`, `mass`)
//!    by cell into the sorted copies;
//! 2. "sph.pack": the sorted pos and vel into `pos_vel`;
//! 3. "sph.density_rate", then "sph.advance_density" (continuity: rho += dt drho with
//!    the previous step's dt, before the forces see it);
//! 4. "sph.eos", "sph.forces" (with the LJ walls and gravity), "sph.xsph" (eps > 0);
//! 5. "sph.time_step": the new CFL limit (and the non-finite check, the max density
//!    error) into `step_next`;
//! 6. "sph.end_step": a non-finite derivative fails the batch at this step; else the
//!    dt joins the batch's clock (time, steps, dt range);
//! 7. "sph.integrate" with the previous step's dt (`step_prev`): v += dt a,
//!    x += dt (v + xsph);
//! 8. "sph.unpack" and buffer copies: the sorted, advanced arrays become the state
//!    the next binning sorts, and `step_next` becomes `step_prev`.
//!
//! As on the CPU, the first dt comes from one plain evaluation at the initial state
//! (recorded once by [`GpuSolver::new`]). [`GpuSolver::advance`] runs batches of
//! steps, one submission each, and reads back the clock and the CFL check once per
//! batch. Each batch begins by copying the state aside on the GPU; after a failure
//! the batch is replayed from that copy up to the failed step (every pass is
//! deterministic: the sort's in-cell order is stable, the reductions are trees), so
//! the state kept is the last good one, as the CPU's. With a fixed dt the time is
//! counted on the host in f64 (steps x dt) as the CPU counts it; with an adaptive dt
//! it is the batch's compensated f32 sum added to an f64.

use super::buffers::{GpuVec, Uniform};
use super::density_rate::{DensityRateBindings, DensityRateGroup, GpuDensityRate};
use super::forces::{ForcesBindings, ForcesGroup, GpuForces, WallBindings};
use super::integrate::{AdvanceDensityBindings, GpuIntegrate, IntegrateGroup, KickDriftBindings};
use super::params::{GpuSimParams, FLAG_GRAVITY};
use super::time_step::{GpuStep, GpuTimeStep, TimeStepBindings, TimeStepGroup, NO_INDEX};
use super::xsph::{GpuXsph, XsphBindings, XsphGroup};
use super::{GpuContext, GpuError, ShaderFile, WORKGROUP_SIZE};
use crate::gpu::bin::{BinBuffers, GpuBin};
use crate::scene::{DensityMode, Integrator, TimeStepMode};
use crate::sim::bin::CellGrid;
use crate::sim::{SimParams, Solver};
use bytemuck::Zeroable;
use glam::Vec2;

pub const SOLVER_WGSL: ShaderFile = ShaderFile {
    file: "solver.wgsl",
    source: include_str!("../../shaders/solver.wgsl"),
    entry_points: &[
        ("pack", [WORKGROUP_SIZE, 1, 1]),
        ("unpack", [WORKGROUP_SIZE, 1, 1]),
        ("begin_step", [1, 1, 1]),
        ("end_step", [1, 1, 1]),
    ],
};

/// A GPU simulation of one scene: buffers, pipelines and bound passes.
#[derive(Debug)]
pub struct GpuSolver {
    n: u32,
    dispatch: (u32, u32),
    summation: bool,
    bin: GpuBin,
    density: GpuDensityRate,
    forces: GpuForces,
    xsph: GpuXsph,
    time_step: GpuTimeStep,
    integrate: GpuIntegrate,
    pack_pipeline: wgpu::ComputePipeline,
    unpack_pipeline: wgpu::ComputePipeline,
    begin_pipeline: wgpu::ComputePipeline,
    end_pipeline: wgpu::ComputePipeline,
    params: Uniform<GpuSimParams>,
    host_params: GpuSimParams,
    grid: CellGrid,
    // The state, in the order of the previous step's sort.
    pos: GpuVec<[f32; 2]>,
    vel: GpuVec<[f32; 2]>,
    rho: GpuVec<f32>,
    mass: GpuVec<f32>,
    // Sorted copies and derivatives.
    rho_s: GpuVec<f32>,
    mass_s: GpuVec<f32>,
    rho_out: GpuVec<f32>,
    step_prev: GpuVec<GpuStep>,
    step_next: GpuVec<GpuStep>,
    clock: GpuVec<GpuClock>,
    /// The state at the start of the batch in flight: restored on a failure.
    backup: Backup,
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
    /// [`CLOCK_OK`], [`CLOCK_NON_FINITE`] or [`CLOCK_DT_COLLAPSED`]
    pub failure: u32,
    /// index in the batch of the step that failed, or [`NO_INDEX`]
    pub failed_step: u32,
    /// sorted index of the first non-finite particle
    pub failed_particle: u32,
    /// steps recorded so far in the batch
    pub index: u32,
    /// s: the collapsed CFL step
    pub failed_dt: f32,
}

const _: () = assert!(std::mem::size_of::<GpuClock>() == 48);

pub const CLOCK_OK: u32 = 0;
pub const CLOCK_NON_FINITE: u32 = 1;
pub const CLOCK_DT_COLLAPSED: u32 = 2;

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

#[derive(Debug)]
struct Backup {
    pos: GpuVec<[f32; 2]>,
    vel: GpuVec<[f32; 2]>,
    rho: GpuVec<f32>,
    mass: GpuVec<f32>,
    step_prev: GpuVec<GpuStep>,
}

#[derive(Debug)]
struct Scratch {
    _pos_s: GpuVec<[f32; 2]>,
    _vel_s: GpuVec<[f32; 2]>,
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

/// GPU memory per fluid particle, bytes: the state (24), its sorted copies (24),
/// pos_vel (16), drho and the summation density (8), the EOS terms (16), acc, mu_max
/// and XSPH (20), the batch backup (24) and the sort's five index arrays (20).
pub const BYTES_PER_PARTICLE: u64 = 152;
/// The widest per-particle array (pos_vel, props: `vec4<f32>`), bytes per particle.
pub const WIDEST_ARRAY_BYTES: u64 = 16;

/// The most fluid particles `limits` allow: the widest per-particle array must fit one
/// storage binding and one buffer. Returns the count and the limit that sets it.
pub fn max_particles(limits: &wgpu::Limits) -> (u64, &'static str, u64) {
    let binding = limits.max_storage_buffer_binding_size as u64;
    let buffer = limits.max_buffer_size;
    if binding <= buffer {
        (binding / WIDEST_ARRAY_BYTES, "max_storage_buffer_binding_size", binding)
    } else {
        (buffer / WIDEST_ARRAY_BYTES, "max_buffer_size", buffer)
    }
}

impl GpuSolver {
    /// Uploads `solver`'s particles, parameters, grid and LJ walls. Dynamic walls and the
    /// leapfrog integrator are refused ([`GpuError::Unsupported`]).
    pub fn new(ctx: &GpuContext, solver: &Solver) -> Result<Self, GpuError> {
        if solver.dynamic_walls.is_some() {
            return Err(GpuError::Unsupported { what: "dynamic walls".into() });
        }
        if solver.params.integrator != Integrator::SymplecticEuler {
            return Err(GpuError::Unsupported { what: format!("the {:?} integrator", solver.params.integrator) });
        }
        let f = &solver.fluid;
        let n = f.len();
        let grid = solver.grid();
        // Refuse before allocating anything: the particle count against the device.
        let (max, limit, limit_bytes) = max_particles(&ctx.limits);
        if n as u64 > max {
            return Err(GpuError::TooManyParticles { particles: n as u64, max_particles: max, limit, limit_bytes });
        }
        let cells = grid.nx as u64 * grid.ny as u64 + 1;
        if cells * 4 > limit_bytes.min(ctx.limits.max_storage_buffer_binding_size as u64) {
            return Err(GpuError::TooLarge {
                label: "sph.bin.cell_start".into(),
                bytes: cells * 4,
                limit: ctx.limits.max_storage_buffer_binding_size as u64,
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

        let bin = GpuBin::new(ctx)?;
        let density = GpuDensityRate::new(ctx)?;
        let forces = GpuForces::new(ctx)?;
        let xsph_p = GpuXsph::new(ctx)?;
        let time_step = GpuTimeStep::new(ctx)?;
        let integrate = GpuIntegrate::new(ctx)?;
        let module = ctx.shader_module(&SOLVER_WGSL)?;
        let pack_pipeline = ctx.compute_pipeline("sph.pack", &module, "pack")?;
        let unpack_pipeline = ctx.compute_pipeline("sph.unpack", &module, "unpack")?;
        let begin_pipeline = ctx.compute_pipeline("sph.begin_step", &module, "begin_step")?;
        let end_pipeline = ctx.compute_pipeline("sph.end_step", &module, "end_step")?;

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
        let backup = Backup {
            pos: GpuVec::zeroed(ctx, "sph.backup.pos", n)?,
            vel: GpuVec::zeroed(ctx, "sph.backup.vel", n)?,
            rho: GpuVec::zeroed(ctx, "sph.backup.rho", n)?,
            mass: GpuVec::zeroed(ctx, "sph.backup.mass", n)?,
            step_prev: GpuVec::zeroed(ctx, "sph.backup.step_prev", 1)?,
        };
        let walls = match solver.walls.as_ref() {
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
        let cell_start = &bin_buffers.cell_start;
        let density_group = density.bind(
            ctx,
            &params,
            DensityRateBindings { pos_vel: &pos_vel, rho: &rho_s, mass: &mass_s, cell_start, drho: &drho, rho_out: &rho_out },
        );
        let advance_group = (!summation)
            .then(|| integrate.bind_advance_density(ctx, &params, AdvanceDensityBindings { step: &step_prev, rho: &rho_s, drho: &drho }));
        let rho_forces = if summation { &rho_out } else { &rho_s };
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
                walls: walls.as_ref().map(|(pos, cell_start)| WallBindings { pos, cell_start }),
            },
        );
        let xsph_group = xsph_p.bind(ctx, &params, &host, XsphBindings { pos_vel: &pos_vel, props: &props, cell_start, xsph: &xsph });
        let time_group = time_step.bind(
            ctx,
            &params,
            TimeStepBindings { acc: &acc, drho: &drho, mu_max: &mu_max, rho: rho_forces, step: &step_next },
        )?;
        let kick_group = integrate.bind_kick_drift(
            ctx,
            &params,
            KickDriftBindings { step: &step_prev, pos_vel: &pos_vel, acc: &acc, xsph: xsph_group.enabled.then_some(&xsph) },
        );
        let group = |pipeline: &wgpu::ComputePipeline, label: &str, entries: Vec<(u32, wgpu::BindingResource<'_>)>| {
            let entries: Vec<_> = entries.into_iter().map(|(binding, resource)| wgpu::BindGroupEntry { binding, resource }).collect();
            ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some(label),
                layout: &pipeline.get_bind_group_layout(0),
                entries: &entries,
            })
        };
        let pack_group = group(
            &pack_pipeline,
            "sph.pack",
            vec![(0, params.binding()), (1, pos_s.binding()), (2, vel_s.binding()), (3, pos_vel.binding())],
        );
        let unpack_group = group(
            &unpack_pipeline,
            "sph.unpack",
            vec![(0, params.binding()), (1, pos.binding()), (2, vel.binding()), (3, pos_vel.binding())],
        );
        // begin_step reads params, step_prev and the clock; end_step also step_next:
        // one layout would not fit both, so each entry point gets its own group.
        let begin_group =
            group(&begin_pipeline, "sph.begin_step", vec![(0, params.binding()), (4, step_prev.binding()), (5, clock.binding())]);
        let end_group =
            group(&end_pipeline, "sph.end_step", vec![(4, step_prev.binding()), (5, clock.binding()), (6, step_next.binding())]);

        let scratch = Scratch {
            _pos_s: pos_s,
            _vel_s: vel_s,
            _pos_vel: pos_vel,
            _drho: drho,
            _props: props,
            _acc: acc,
            _mu_max: mu_max,
            _xsph: xsph,
            _walls: walls,
        };
        let s = Self {
            n: n as u32,
            dispatch: ctx.dispatch_size(n as u32),
            summation,
            bin,
            density,
            forces,
            xsph: xsph_p,
            time_step,
            integrate,
            pack_pipeline,
            unpack_pipeline,
            begin_pipeline,
            end_pipeline,
            params,
            host_params: host,
            grid: grid.clone(),
            pos,
            vel,
            rho,
            mass,
            rho_s,
            mass_s,
            rho_out,
            step_prev,
            step_next,
            clock,
            backup,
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
            dt_floor,
            max_batch: (20_000_000 / n.max(1) as u64).clamp(8, 500) as u32,
            last_dt: 0.0,
            last_step: GpuStep::zeroed(),
            fixed_dt: match solver.params.time_step {
                TimeStepMode::Fixed => solver.params.fixed_dt,
                TimeStepMode::Adaptive => None,
            },
            time_secs: 0.0,
            steps: 0,
        };
        // The first dt: one plain evaluation at the initial state (the state itself
        // is left as it is; the next binning sorts it the same way).
        let mut s = s;
        let mut encoder = ctx.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("sph.first_eval") });
        s.record_eval(&mut encoder, false);
        encoder.copy_buffer_to_buffer(s.step_next.buffer(), 0, s.step_prev.buffer(), 0, s.step_next.size_bytes());
        let submission = ctx.queue.submit([encoder.finish()]);
        ctx.wait(Some(submission))?;
        s.last_step = s.step_prev.read_to_vec(ctx)?[0];
        if s.last_step.non_finite != NO_INDEX {
            return Err(GpuError::NonFinite { particle: s.last_step.non_finite, step: 0, time_secs: 0.0 });
        }
        s.last_dt = s.last_step.dt;
        Ok(s)
    }

    fn per_particle(&self, encoder: &mut wgpu::CommandEncoder, label: &str, pipeline: &wgpu::ComputePipeline, group: &wgpu::BindGroup) {
        let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some(label), timestamp_writes: None });
        pass.set_pipeline(pipeline);
        pass.set_bind_group(0, group, &[]);
        pass.dispatch_workgroups(self.dispatch.0, self.dispatch.1, 1);
    }

    /// Bin, pack, density (advanced with `step_prev` when `advance`), EOS, forces,
    /// XSPH and the CFL limit into `step_next`.
    fn record_eval(&self, encoder: &mut wgpu::CommandEncoder, advance: bool) {
        self.bin.record(encoder, &self.bin_buffers);
        self.per_particle(encoder, "sph.pack", &self.pack_pipeline, &self.pack_group);
        self.density.record(encoder, &self.density_group);
        if advance {
            if let Some(g) = &self.advance_group {
                self.integrate.record(encoder, g);
            }
        }
        self.forces.record(encoder, &self.forces_group);
        self.xsph.record(encoder, &self.xsph_group);
        self.time_step.record(encoder, &self.time_group);
    }

    fn single(&self, encoder: &mut wgpu::CommandEncoder, label: &str, pipeline: &wgpu::ComputePipeline, group: &wgpu::BindGroup) {
        let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some(label), timestamp_writes: None });
        pass.set_pipeline(pipeline);
        pass.set_bind_group(0, group, &[]);
        pass.dispatch_workgroups(1, 1, 1);
    }

    /// Encodes `n` whole steps (no host round trip between them), each clamped by and
    /// counted on the clock (see `solver.wgsl`).
    pub fn record_steps(&self, encoder: &mut wgpu::CommandEncoder, n: u32) {
        let rho_forces = if self.summation { &self.rho_out } else { &self.rho_s };
        for _ in 0..n {
            self.single(encoder, "sph.begin_step", &self.begin_pipeline, &self.clock_group);
            self.record_eval(encoder, true);
            self.single(encoder, "sph.end_step", &self.end_pipeline, &self.end_group);
            self.integrate.record(encoder, &self.kick_group);
            self.per_particle(encoder, "sph.unpack", &self.unpack_pipeline, &self.unpack_group);
            encoder.copy_buffer_to_buffer(rho_forces.buffer(), 0, self.rho.buffer(), 0, self.rho.size_bytes());
            encoder.copy_buffer_to_buffer(self.mass_s.buffer(), 0, self.mass.buffer(), 0, self.mass.size_bytes());
            encoder.copy_buffer_to_buffer(self.step_next.buffer(), 0, self.step_prev.buffer(), 0, self.step_next.size_bytes());
        }
    }

    fn copy_state(&self, encoder: &mut wgpu::CommandEncoder, to_backup: bool) {
        let b = &self.backup;
        let pairs: [(&wgpu::Buffer, &wgpu::Buffer, u64); 5] = [
            (self.pos.buffer(), b.pos.buffer(), self.pos.size_bytes()),
            (self.vel.buffer(), b.vel.buffer(), self.vel.size_bytes()),
            (self.rho.buffer(), b.rho.buffer(), self.rho.size_bytes()),
            (self.mass.buffer(), b.mass.buffer(), self.mass.size_bytes()),
            (self.step_prev.buffer(), b.step_prev.buffer(), self.step_prev.size_bytes()),
        ];
        for (state, backup, size) in pairs {
            if to_backup {
                encoder.copy_buffer_to_buffer(state, 0, backup, 0, size);
            } else {
                encoder.copy_buffer_to_buffer(backup, 0, state, 0, size);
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
    /// On a failure (a non-finite derivative, or an adaptive dt below 1e-6 h / c0) the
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
            match clock.failure {
                CLOCK_NON_FINITE => {
                    return Err(GpuError::NonFinite { particle: clock.failed_particle, step: self.steps, time_secs: self.time_secs })
                }
                CLOCK_DT_COLLAPSED => {
                    return Err(GpuError::DtCollapsed { dt_secs: clock.failed_dt as f64, step: self.steps, time_secs: self.time_secs })
                }
                _ => {}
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

    /// The parameters the shaders read now.
    pub fn params(&self) -> &GpuSimParams {
        &self.host_params
    }

    /// Changes the parameters live (B or c0, alpha, beta, XSPH eps, delta-SPH, the
    /// fixed dt or the Courant number, gravity, the kernel at the same support): the
    /// next step uses them. A change that alters what is recorded or allocated (the
    /// support and so the grid, density mode, time-step mode, XSPH on/off, the wall
    /// model, integrator) is refused with [`GpuError::Unsupported`]: rebuild the
    /// solver from [`GpuSolver::read_fluid`]'s state instead.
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
            ("the integrator", params.integrator != Integrator::SymplecticEuler),
        ];
        if let Some((what, _)) = structural.iter().find(|(_, changed)| *changed) {
            return Err(GpuError::Unsupported { what: format!("changing {what} on a running GPU solver (rebuild it)") });
        }
        self.fixed_dt = match params.time_step {
            TimeStepMode::Fixed => params.fixed_dt,
            TimeStepMode::Adaptive => None,
        };
        self.params.write(ctx, &next);
        self.host_params = next;
        Ok(())
    }

    /// The fluid state (pos m, vel m/s, rho kg/m^2, mass kg/m), in the last sort's order.
    #[allow(clippy::type_complexity)]
    pub fn read_fluid(&self, ctx: &GpuContext) -> Result<(Vec<Vec2>, Vec<Vec2>, Vec<f32>, Vec<f32>), GpuError> {
        let pos = self.pos.read_to_vec(ctx)?.into_iter().map(Vec2::from_array).collect();
        let vel = self.vel.read_to_vec(ctx)?.into_iter().map(Vec2::from_array).collect();
        Ok((pos, vel, self.rho.read_to_vec(ctx)?, self.mass.read_to_vec(ctx)?))
    }
}
