//! The whole symplectic-Euler step on the GPU: [`GpuSolver`] owns the particle
//! buffers and the pipelines of every pass and chains them as `Solver::step` does
//! (src/sim/mod.rs), with no value coming back to the host between steps:
//!
//! 1. "sph.bin_count" .. "sph.gather": sort the state (`pos`, `vel`, `rho`, `mass`)
//!    by cell into the sorted copies;
//! 2. "sph.pack": the sorted pos and vel into `pos_vel`;
//! 3. "sph.density_rate", then "sph.advance_density" (continuity: rho += dt drho with
//!    the previous step's dt, before the forces see it);
//! 4. "sph.eos", "sph.forces" (with the LJ walls and gravity), "sph.xsph" (eps > 0);
//! 5. "sph.time_step": the new CFL limit into `step_next`;
//! 6. "sph.integrate" with the previous step's dt (`step_prev`): v += dt a,
//!    x += dt (v + xsph); "sph.accumulate_time" adds that dt to the simulated time;
//! 7. "sph.unpack" and buffer copies: the sorted, advanced arrays become the state
//!    the next binning sorts, and `step_next` becomes `step_prev`.
//!
//! As on the CPU, the first dt comes from one plain evaluation at the initial state
//! (recorded once by [`GpuSolver::new`]). With a fixed dt (`time.mode=fixed`) the
//! step sequence is the CPU's exactly, and the time is counted on the host in f64.
//! With an adaptive dt the simulated time is a compensated f32 sum on the GPU, read
//! back (with the last step's non-finite check) once per [`GpuSolver::step`].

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
use glam::Vec2;

pub const SOLVER_WGSL: ShaderFile = ShaderFile {
    file: "solver.wgsl",
    source: include_str!("../../shaders/solver.wgsl"),
    entry_points: &[("pack", [WORKGROUP_SIZE, 1, 1]), ("unpack", [WORKGROUP_SIZE, 1, 1]), ("accumulate_time", [1, 1, 1])],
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
    time_pipeline: wgpu::ComputePipeline,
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
    time_acc: GpuVec<f32>,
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
    time_acc_group: wgpu::BindGroup,
    /// The fixed dt (s), when the scene has one: the time is then counted on the host
    /// in f64, as the CPU does.
    fixed_dt: Option<f64>,
    time_secs: f64,
    steps: u64,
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
        let time_pipeline = ctx.compute_pipeline("sph.accumulate_time", &module, "accumulate_time")?;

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
        let time_acc = GpuVec::<f32>::zeroed(ctx, "sph.time_acc", 2)?;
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
        let time_group = time_step.bind(ctx, &params, TimeStepBindings { acc: &acc, drho: &drho, mu_max: &mu_max, step: &step_next })?;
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
        let time_acc_group = group(&time_pipeline, "sph.accumulate_time", vec![(4, step_prev.binding()), (5, time_acc.binding())]);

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
            time_pipeline,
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
            time_acc,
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
            time_acc_group,
            fixed_dt: match solver.params.time_step {
                TimeStepMode::Fixed => solver.params.fixed_dt,
                TimeStepMode::Adaptive => None,
            },
            time_secs: 0.0,
            steps: 0,
        };
        // The first dt: one plain evaluation at the initial state (the state itself
        // is left as it is; the next binning sorts it the same way).
        let mut encoder = ctx.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("sph.first_eval") });
        s.record_eval(&mut encoder, false);
        encoder.copy_buffer_to_buffer(s.step_next.buffer(), 0, s.step_prev.buffer(), 0, s.step_next.size_bytes());
        let submission = ctx.queue.submit([encoder.finish()]);
        ctx.wait(Some(submission))?;
        s.check_step(ctx)?;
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

    /// Encodes `n` whole steps (no host round trip between them).
    pub fn record_steps(&self, encoder: &mut wgpu::CommandEncoder, n: u32) {
        let rho_forces = if self.summation { &self.rho_out } else { &self.rho_s };
        for _ in 0..n {
            self.record_eval(encoder, true);
            self.integrate.record(encoder, &self.kick_group);
            {
                let mut pass =
                    encoder.begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some("sph.accumulate_time"), timestamp_writes: None });
                pass.set_pipeline(&self.time_pipeline);
                pass.set_bind_group(0, &self.time_acc_group, &[]);
                pass.dispatch_workgroups(1, 1, 1);
            }
            self.per_particle(encoder, "sph.unpack", &self.unpack_pipeline, &self.unpack_group);
            encoder.copy_buffer_to_buffer(rho_forces.buffer(), 0, self.rho.buffer(), 0, self.rho.size_bytes());
            encoder.copy_buffer_to_buffer(self.mass_s.buffer(), 0, self.mass.buffer(), 0, self.mass.size_bytes());
            encoder.copy_buffer_to_buffer(self.step_next.buffer(), 0, self.step_prev.buffer(), 0, self.step_next.size_bytes());
        }
    }

    /// Runs `n` steps in one submission, then reads back the simulated time and the
    /// last CFL limit's non-finite check.
    pub fn step(&mut self, ctx: &GpuContext, n: u32) -> Result<(), GpuError> {
        let mut encoder = ctx.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("sph.steps") });
        encoder.clear_buffer(self.time_acc.buffer(), 0, None);
        self.record_steps(&mut encoder, n);
        let submission = ctx.queue.submit([encoder.finish()]);
        ctx.wait(Some(submission))?;
        self.steps += n as u64;
        match self.fixed_dt {
            Some(dt) => self.time_secs += n as f64 * dt,
            None => {
                let t = self.time_acc.read_to_vec(ctx)?;
                self.time_secs += t[0] as f64 - t[1] as f64;
            }
        }
        self.check_step(ctx)
    }

    /// The non-finite check of the last CFL limit.
    fn check_step(&self, ctx: &GpuContext) -> Result<(), GpuError> {
        let s = self.step_prev.read_to_vec(ctx)?[0];
        if s.non_finite != NO_INDEX {
            return Err(GpuError::NonFinite { particle: s.non_finite, step: self.steps });
        }
        Ok(())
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
