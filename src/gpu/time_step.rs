//! The time step on the GPU: the Rust twin of `shaders/time_step.wgsl`, and of the
//! CPU's `cfl_limit` (src/sim/time_step.rs):
//! dt = C min(sqrt(h / max_a |acc_a|), h / (c0 + max_a mu_max_a)), or the fixed dt
//! when the params carry one, with the same non-finite check (acc, drho, mu_max).
//! One partial per workgroup (the force pass writes them as it finishes its
//! particles; "sph.time_step_reduce", [`GpuTimeStep::record_reduction`], from the
//! arrays on their own), then "sph.time_step" (one workgroup folds them and writes
//! [`GpuStep`] into a small storage buffer), so the integrator reads dt on the GPU
//! with no round trip. Every
//! step's reduction (not the first evaluation's) also ends the step being taken in
//! its last pass ([`WITH_END_STEP`]: the failure checks and the batch's clock, once a
//! single-thread pass of their own, "sph.end_step").
//! The same reduction is the CPU's per-step blow-up guard (`guard_scan`): the density
//! error (`time_step::density_error`: |rho' / rho0 - 1|, rho raised to
//! `GpuSimParams::guard_floor_density`) against
//! `GpuSimParams::max_density_error`, and the positions of `pos_vel` against
//! [region_min, region_max], reporting the first (smallest sorted index) offender.

use super::buffers::{assert_per_particle, GpuVec, Uniform};
use super::params::GpuSimParams;
use super::recorder::Recorder;
use super::{GpuContext, GpuError, ShaderFile, WORKGROUP_SIZE};
use bytemuck::{Pod, Zeroable};

pub const TIME_STEP_WGSL: ShaderFile = ShaderFile {
    file: "time_step.wgsl",
    source: include_str!("../../shaders/time_step.wgsl"),
    includes: &[],
    entry_points: &[("cfl_reduce", [WORKGROUP_SIZE, 1, 1]), ("cfl_finish", [WORKGROUP_SIZE, 1, 1])],
    overrides: &[WITH_END_STEP],
};

/// `time_step.wgsl`'s override: "sph.time_step" also ends the step being taken
/// (`end_step`: the failure checks, the batch's clock).
pub const WITH_END_STEP: &str = "WITH_END_STEP";

/// `GpuStep::non_finite` when every derivative is finite.
pub const NO_INDEX: u32 = u32::MAX;
/// `GpuStep::limit` values.
pub const LIMIT_FORCE: u32 = 0;
pub const LIMIT_ACOUSTIC: u32 = 1;

/// Kept in sync with `Step` in `shaders/common.wgsl` (checked by `tests/shader_validation.rs`).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuStep {
    /// s: the step the integrator uses (the fixed dt, else `cfl_dt`)
    pub dt: f32,
    /// s: C min(dt_f, dt_cv)
    pub cfl_dt: f32,
    /// m^2/s^4
    pub max_acc2: f32,
    /// m/s
    pub max_mu: f32,
    /// The first (sorted) particle with a non-finite derivative, or [`NO_INDEX`].
    pub non_finite: u32,
    /// [`LIMIT_FORCE`] or [`LIMIT_ACOUSTIC`]
    pub limit: u32,
    /// max `time_step::density_error` of the density the forces saw (the CPU's guard:
    /// |rho' / rho0 - 1| of rho raised to `GpuSimParams::guard_floor_density`)
    pub max_density_error: f32,
    /// The first (sorted) particle whose density error is not <= the bound, or [`NO_INDEX`].
    pub over_bound: u32,
    /// That particle's density error (0 when none).
    pub over_bound_error: f32,
    /// Fluid particles outside [region_min, region_max] (positions of `pos_vel`).
    pub escaped: u32,
    /// The first (sorted) of them, or [`NO_INDEX`].
    pub first_escaped: u32,
    pub _pad0: u32,
}

const _: () = assert!(std::mem::size_of::<GpuStep>() == 48);

/// The buffers one time-step reduction reads and writes, one value per particle
/// except `step`.
#[derive(Debug, Clone, Copy)]
pub struct TimeStepBindings<'a> {
    /// m/s^2
    pub acc: &'a GpuVec<[f32; 2]>,
    /// kg/(m^2 s) (zeros in summation mode)
    pub drho: &'a GpuVec<f32>,
    /// m/s
    pub mu_max: &'a GpuVec<f32>,
    /// kg/m^2, the density the forces saw (for the density-error readout and guard)
    pub rho: &'a GpuVec<f32>,
    /// (m, m/s) per particle, the positions the escape check reads
    pub pos_vel: &'a GpuVec<[f32; 4]>,
    /// One [`GpuStep`], written by "sph.time_step".
    pub step: &'a GpuVec<GpuStep>,
    /// What the step's end updates, where [`GpuTimeStep::record`] is to end one
    /// (None: one-element stand-ins are bound, never read).
    pub end: Option<StepEnd<'a>>,
}

/// The step being taken (one [`GpuStep`]: its dt is set to 0 where it fails) and the
/// batch's clock, which the step's end updates.
#[derive(Debug, Clone, Copy)]
pub struct StepEnd<'a> {
    pub taken: &'a GpuVec<GpuStep>,
    pub clock: &'a GpuVec<super::solver::GpuClock>,
}

/// A bound time-step reduction for `n` particles, with its partials scratch.
#[derive(Debug)]
pub struct TimeStepGroup {
    pub n: u32,
    partials: GpuVec<[u32; 8]>,
    reduce: wgpu::BindGroup,
    finish: wgpu::BindGroup,
    /// Bound where [`TimeStepBindings::end`] was given.
    finish_end: Option<wgpu::BindGroup>,
}

impl TimeStepGroup {
    /// The partials "sph.time_step" folds, one per workgroup of the particles: the
    /// force pass binds them to write them.
    pub fn partials(&self) -> &GpuVec<[u32; 8]> {
        &self.partials
    }
}

/// The time-step pipelines, built once.
#[derive(Debug)]
pub struct GpuTimeStep {
    reduce: wgpu::ComputePipeline,
    finish: wgpu::ComputePipeline,
    finish_end: wgpu::ComputePipeline,
    /// One-element stand-ins for the step's end bindings of a reduction that ends no
    /// step (in `cfl_finish`'s layout, never read there).
    no_taken: GpuVec<GpuStep>,
    no_clock: GpuVec<super::solver::GpuClock>,
}

impl GpuTimeStep {
    pub fn new(ctx: &GpuContext) -> Result<Self, GpuError> {
        let module = ctx.shader_module(&TIME_STEP_WGSL)?;
        Ok(Self {
            reduce: ctx.compute_pipeline("sph.time_step_reduce", &module, "cfl_reduce")?,
            finish: ctx.compute_pipeline("sph.time_step", &module, "cfl_finish")?,
            finish_end: ctx.specialised_pipeline("sph.time_step_end", &module, "cfl_finish", &[(WITH_END_STEP, 1.0)])?,
            no_taken: GpuVec::zeroed(ctx, "sph.time_step.no_taken", 1)?,
            no_clock: GpuVec::zeroed(ctx, "sph.time_step.no_clock", 1)?,
        })
    }

    /// Binds `b` with `params` (whose `n_particles` must be the arrays' length).
    ///
    /// # Panics
    /// If the per-particle arrays differ in length or `step` does not hold one value.
    pub fn bind(&self, ctx: &GpuContext, params: &Uniform<GpuSimParams>, b: TimeStepBindings<'_>) -> Result<TimeStepGroup, GpuError> {
        let n = b.acc.len();
        assert_per_particle("time step", n, &[b.drho, b.mu_max, b.rho, b.pos_vel]);
        let end = b.end.unwrap_or(StepEnd { taken: &self.no_taken, clock: &self.no_clock });
        for (label, len) in [(b.step.label(), b.step.len()), (end.taken.label(), end.taken.len()), (end.clock.label(), end.clock.len())] {
            assert_eq!(len, 1, "time step: `{label}` must hold one value");
        }
        let groups = (n as u32).div_ceil(WORKGROUP_SIZE).max(1) as usize;
        // One `Partial` (two vec4<u32>) per workgroup.
        let partials = GpuVec::<[u32; 8]>::zeroed(ctx, "sph.time_step.partials", groups)?;
        let entries = [
            (0, params.binding()),
            (1, b.acc.binding()),
            (2, b.drho.binding()),
            (3, b.mu_max.binding()),
            (4, partials.binding()),
            (5, b.step.binding()),
            (6, b.rho.binding()),
            (7, b.pos_vel.binding()),
            (8, end.clock.binding()),
            (9, end.taken.binding()),
        ];
        let make = |pipeline: &wgpu::ComputePipeline, which: &[u32]| ctx.bind_group_of("sph.time_step", pipeline, &entries, which);
        let reduce = make(&self.reduce, &[0, 1, 2, 3, 4, 6, 7]);
        let finish = make(&self.finish, &[0, 4, 5, 8, 9]);
        let finish_end = b.end.map(|_| make(&self.finish_end, &[0, 4, 5, 8, 9]));
        Ok(TimeStepGroup { n: n as u32, partials, reduce, finish, finish_end })
    }

    /// Encodes "sph.time_step_reduce": the partials from the bound arrays (the solver's
    /// steps take them from the force pass instead).
    pub fn record_reduction(&self, rec: &mut Recorder, group: &TimeStepGroup) {
        rec.dispatch_items("sph.time_step_reduce", &self.reduce, &group.reduce, group.n);
    }

    /// Encodes "sph.time_step", the fold of the partials (written by the force pass or
    /// [`GpuTimeStep::record_reduction`]), also ending the step being taken with
    /// `end_step`.
    ///
    /// # Panics
    /// With `end_step` where the group was bound without [`TimeStepBindings::end`].
    pub fn record(&self, rec: &mut Recorder, group: &TimeStepGroup, end_step: bool) {
        let (pipeline, bound) = match end_step {
            true => (&self.finish_end, group.finish_end.as_ref().expect("time step: the step's end recorded on a group bound without it")),
            false => (&self.finish, &group.finish),
        };
        rec.dispatch_one("sph.time_step", pipeline, bound, (1, 1));
    }
}
