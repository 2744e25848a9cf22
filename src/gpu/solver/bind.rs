//! The pipelines of every pass a [`GpuSolver`] step records and the bind groups that
//! join them to the buffers (`buffers.rs`).

use super::buffers::*;
use super::*;

/// The pipelines of every pass a step records (immutable; the buffers live apart).
#[derive(Debug)]
pub(super) struct Pipelines {
    pub(super) bin: GpuBin,
    pub(super) density: GpuDensityRate,
    pub(super) forces: GpuForces,
    pub(super) time_step: GpuTimeStep,
    pub(super) integrate: GpuIntegrate,
    // solver.wgsl's glue.
    pub(super) pack_predict: wgpu::ComputePipeline,
    pub(super) predict_density: wgpu::ComputePipeline,
    pub(super) begin: wgpu::ComputePipeline,
    pub(super) commit: wgpu::ComputePipeline,
    pub(super) commit_begin: wgpu::ComputePipeline,
}

impl Pipelines {
    pub(super) fn new(ctx: &GpuContext) -> Result<Self, GpuError> {
        let module = ctx.shader_module(&SOLVER_WGSL)?;
        Ok(Self {
            bin: GpuBin::new(ctx)?,
            density: GpuDensityRate::new(ctx)?,
            forces: GpuForces::new(ctx)?,
            time_step: GpuTimeStep::new(ctx)?,
            integrate: GpuIntegrate::new(ctx)?,
            pack_predict: ctx.compute_pipeline("sph.pack_predict", &module, "pack_predict")?,
            predict_density: ctx.compute_pipeline("sph.predict_density", &module, "predict_density")?,
            begin: ctx.compute_pipeline("sph.begin_step", &module, "begin_step")?,
            commit: ctx.compute_pipeline("sph.commit_step", &module, "commit_step")?,
            commit_begin: ctx.compute_pipeline("sph.commit_begin_step", &module, "commit_begin_step")?,
        })
    }
}

/// The bind groups of the passes every step records.
#[derive(Debug)]
pub(super) struct Groups {
    pub(super) density: DensityRateGroup,
    pub(super) forces: ForcesGroup,
    pub(super) time: TimeStepGroup,
    pub(super) kick: IntegrateGroup,
    pub(super) begin: wgpu::BindGroup,
    pub(super) commit: wgpu::BindGroup,
    pub(super) commit_begin: wgpu::BindGroup,
}

/// The leapfrog's own buffers and bound passes.
#[derive(Debug)]
pub(super) struct Leapfrog {
    pub(super) buffers: LeapfrogBuffers,
    pub(super) kick_drift: IntegrateGroup,
    pub(super) kick: IntegrateGroup,
    pub(super) kick_density: Option<IntegrateGroup>,
    pub(super) pack_predict_group: wgpu::BindGroup,
    pub(super) predict_density_group: Option<wgpu::BindGroup>,
}

/// What the passes read for the fluid's density: the sorted state's, the leapfrog's
/// predicted one (continuity); and what the forces see, `rho_out` as the density pass
/// writes it (the summation's, or the symplectic Euler step's advanced density),
/// else the density read.
pub(super) struct SeenDensity<'a> {
    pub(super) rho_seen: &'a GpuVec<f32>,
    pub(super) rho_forces: &'a GpuVec<f32>,
}

impl<'a> SeenDensity<'a> {
    pub(super) fn new(state: &'a State, lf: Option<&'a LeapfrogBuffers>, summation: bool) -> Self {
        let rho_seen = lf.and_then(|lf| lf.rho_pred.as_ref()).unwrap_or(&state.rho_s);
        Self { rho_seen, rho_forces: if summation || lf.is_none() { &state.rho_out } else { rho_seen } }
    }
}

/// What [`Groups::bind`] binds the passes to.
pub(super) struct StepBuffers<'a> {
    pub(super) params: &'a Uniform<GpuSimParams>,
    pub(super) host: &'a GpuSimParams,
    pub(super) state: &'a State,
    pub(super) scratch: &'a Scratch,
    pub(super) cell_start: &'a GpuVec<u32>,
    pub(super) seen: SeenDensity<'a>,
    pub(super) walls: Option<&'a DynamicWalls>,
    /// The last drift correction, sorted, that the continuity reads.
    pub(super) drift: Option<&'a GpuVec<[f32; 2]>>,
    pub(super) summation: bool,
    pub(super) leapfrog: bool,
}

impl Groups {
    pub(super) fn bind(ctx: &GpuContext, p: &Pipelines, b: &StepBuffers<'_>) -> Result<Self, GpuError> {
        let (params, state, scratch, cell_start) = (b.params, b.state, b.scratch, b.cell_start);
        let density = p.density.bind(
            ctx,
            params,
            b.host,
            DensityRateBindings {
                pos_vel: &scratch.pos_vel,
                rho: b.seen.rho_seen,
                mass: &state.mass_s,
                cell_start,
                drho: &scratch.drho,
                rho_out: &state.rho_out,
                props: &scratch.props,
                taken: &state.step_prev,
                advance: !b.summation && !b.leapfrog,
                walls: b.walls.map(|w| DensityWallBindings { walls: &w.walls, cell_start: &w.cell_start }),
                drift: b.drift,
            },
        )?;
        // The step check's partials come from the force pass, which binds them.
        let time = p.time_step.bind(
            ctx,
            params,
            TimeStepBindings {
                acc: &scratch.acc,
                drho: &scratch.drho,
                mu_max: &scratch.mu_max,
                rho: b.seen.rho_forces,
                pos_vel: &scratch.pos_vel,
                step: &state.step_next,
                end: Some(StepEnd { taken: &state.step_prev, clock: &state.clock }),
            },
        )?;
        let forces = p.forces.bind(
            ctx,
            params,
            b.host,
            ForcesBindings {
                pos_vel: &scratch.pos_vel,
                props: &scratch.props,
                cell_start,
                acc: &scratch.acc,
                mu_max: &scratch.mu_max,
                drho: &scratch.drho,
                partials: time.partials(),
                xsph: &scratch.xsph,
                wall_push: &scratch.wall_push,
                walls: scratch.lj_walls.as_ref().map(|(pos, cell_start)| WallBindings { pos, cell_start }),
                dynamic_walls: b.walls.map(|w| DynamicWallForceBindings { walls: &w.walls, props: &w.props, cell_start: &w.cell_start }),
            },
        )?;
        let kick = p.integrate.bind_kick_drift(
            ctx,
            params,
            KickDriftBindings {
                step: &state.step_prev,
                pos_vel: &scratch.pos_vel,
                pos: &state.pos,
                vel: &state.vel,
                acc: &scratch.acc,
                // The force pass sums the drift correction where the scene has one.
                xsph: b.host.drift_corrected().then_some(&scratch.xsph),
                drift_seen: scratch.drift_seen.as_ref(),
            },
        );
        // begin_step reads params, step_prev and the clock; commit_step step_next
        // instead of the clock: each entry point's derived layout gets its own group.
        let (step_prev, step_next, clock) = (&state.step_prev, &state.step_next, &state.clock);
        let begin = ctx.bind_group("sph.begin_step", &p.begin, &[(0, params.binding()), (4, step_prev.binding()), (5, clock.binding())]);
        let commit =
            ctx.bind_group("sph.commit_step", &p.commit, &[(0, params.binding()), (4, step_prev.binding()), (6, step_next.binding())]);
        let commit_begin = ctx.bind_group(
            "sph.commit_begin_step",
            &p.commit_begin,
            &[(0, params.binding()), (4, step_prev.binding()), (5, clock.binding()), (6, step_next.binding())],
        );
        Ok(Self { density, forces, time, kick, begin, commit, commit_begin })
    }
}

impl Leapfrog {
    /// Binds the leapfrog's kicks and predictor to `lf` and the step's buffers; the
    /// buffers join them in [`Leapfrog::with_buffers`].
    pub(super) fn bind(ctx: &GpuContext, p: &Pipelines, b: &StepBuffers<'_>, lf: &LeapfrogBuffers) -> LeapfrogGroups {
        let (params, state, scratch) = (b.params, b.state, b.scratch);
        let step = &state.step_prev;
        let xsph_stored = lf.xsph_s.is_some().then_some(&scratch.xsph);
        let kick_drift = p.integrate.bind_leapfrog_kick_drift(
            ctx,
            params,
            LeapfrogKickDriftBindings {
                step,
                pos: &state.pos,
                vel: &state.vel,
                rho: &state.rho,
                acc: &scratch.acc,
                drho: &scratch.drho,
                xsph: xsph_stored,
            },
        );
        let kick = p.integrate.bind_leapfrog_kick(
            ctx,
            params,
            LeapfrogKickBindings {
                step,
                vel_sorted: &state.vel_s,
                vel: &state.vel,
                acc: &scratch.acc,
                acc_sorted: &lf.acc_s,
                xsph: lf.xsph_s.as_ref().map(|xs| (&scratch.xsph, xs)),
            },
        );
        let kick_density = (!b.summation).then(|| {
            p.integrate.bind_leapfrog_kick_density(
                ctx,
                params,
                LeapfrogDensityBindings { step, rho_sorted: &state.rho_s, rho: &state.rho, drho: &scratch.drho, drho_sorted: &lf.drho_s },
            )
        });
        let pack_predict_group = ctx.bind_group(
            "sph.pack_predict",
            &p.pack_predict,
            &[
                (0, params.binding()),
                (1, state.pos_s.binding()),
                (2, state.vel_s.binding()),
                (3, scratch.pos_vel.binding()),
                (4, step.binding()),
                (7, lf.acc_s.binding()),
            ],
        );
        let predict_density_group = lf.rho_pred.as_ref().map(|rp| {
            ctx.bind_group(
                "sph.predict_density",
                &p.predict_density,
                &[(0, params.binding()), (4, step.binding()), (8, state.rho_s.binding()), (9, lf.drho_s.binding()), (10, rp.binding())],
            )
        });
        LeapfrogGroups { kick_drift, kick, kick_density, pack_predict_group, predict_density_group }
    }

    pub(super) fn with_buffers(buffers: LeapfrogBuffers, g: LeapfrogGroups) -> Self {
        let LeapfrogGroups { kick_drift, kick, kick_density, pack_predict_group, predict_density_group } = g;
        Self { buffers, kick_drift, kick, kick_density, pack_predict_group, predict_density_group }
    }
}

/// [`Leapfrog`]'s bind groups, bound before its buffers move into it.
pub(super) struct LeapfrogGroups {
    pub(super) kick_drift: IntegrateGroup,
    pub(super) kick: IntegrateGroup,
    pub(super) kick_density: Option<IntegrateGroup>,
    pub(super) pack_predict_group: wgpu::BindGroup,
    pub(super) predict_density_group: Option<wgpu::BindGroup>,
}
