//! One stepping interface over either solver. A [`Stepper`] owns the CPU solver, or
//! the GPU solver beside the CPU solver it was built from (which keeps the parameters
//! and walls, and receives the GPU's state when asked for it). `run`, `sweep`, `bench`
//! and the app all step through it; it is the one place that knows there are two.
//!
//! [`choose`] picks the faster solver by measurement: it times both on the scene for a
//! bounded moment ([`CHOICE_BUDGET`] together) and says why it took the one it took.

#[cfg(feature = "gpu")]
use crate::gpu::{solver::GpuSolver, GpuContext, GpuError};
use crate::scene::flow::Emitter;
use crate::scene::Scene;
use crate::sim::flow::{Emission, FlowSchedule, Ledger, Region};
use crate::sim::pointer::PointerForce;
use crate::sim::{DtLimit, SimError, SimParams, Solver};
use serde::Serialize;
use std::time::{Duration, Instant};

/// Which solver to use, as asked for (`--backend`, `--solver`, the panel).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Backend {
    /// Time both solvers on the scene (at most 0.5 s together) and take the faster.
    Auto,
    /// The CPU solver (rayon).
    #[default]
    Cpu,
    /// The GPU solver (wgpu compute passes, src/gpu) on the fastest adapter found.
    Gpu,
}

impl Backend {
    pub fn name(self) -> &'static str {
        match self {
            Backend::Auto => "auto",
            Backend::Cpu => "cpu",
            Backend::Gpu => "gpu",
        }
    }
}

/// Which solver runs the steps.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum SolverKind {
    Cpu,
    Gpu,
}

impl SolverKind {
    pub fn name(self) -> &'static str {
        match self {
            SolverKind::Cpu => "cpu",
            SolverKind::Gpu => "gpu",
        }
    }
}

impl From<SolverKind> for Backend {
    fn from(k: SolverKind) -> Self {
        match k {
            SolverKind::Cpu => Backend::Cpu,
            SolverKind::Gpu => Backend::Gpu,
        }
    }
}

/// A run's failures. A failed step is a [`SimError`] from either solver (the state
/// is then the one from before that step); the GPU's own failures (no adapter, a lost
/// device, a buffer above the device's limits) are the other kind.
#[derive(Debug, Clone, thiserror::Error)]
pub enum StepError {
    #[error(transparent)]
    Sim(#[from] SimError),
    /// The GPU solver was asked for and no compute adapter exists.
    #[error("the GPU backend: {NO_ADAPTER}")]
    NoAdapter,
    /// The GPU solver was asked for in a build without it.
    #[error("the GPU backend: {NOT_BUILT}")]
    NotBuilt,
    /// The GPU's own failure (a lost device, a buffer past the device's limits, a
    /// setting it cannot take in place), typed; shared so that the error stays `Clone`.
    #[cfg(feature = "gpu")]
    #[error("the GPU backend: {0}")]
    Gpu(#[source] std::sync::Arc<GpuError>),
}

/// "no GPU compute adapter", written once.
pub const NO_ADAPTER: &str = "no GPU compute adapter";
const NOT_BUILT: &str = "this build has no GPU solver (built without the `gpu` feature)";

impl StepError {
    /// Why the GPU solver cannot run, when that is the failure (not a failed step): the
    /// reason a fallback to the CPU gives.
    pub fn gpu_failure(&self) -> Option<String> {
        match self {
            StepError::Sim(_) => None,
            StepError::NoAdapter => Some(NO_ADAPTER.into()),
            StepError::NotBuilt => Some(NOT_BUILT.into()),
            #[cfg(feature = "gpu")]
            StepError::Gpu(e) => Some(e.to_string()),
        }
    }
}

#[cfg(feature = "gpu")]
impl From<GpuError> for StepError {
    fn from(e: GpuError) -> Self {
        match e {
            GpuError::Sim(e) => StepError::Sim(e),
            e => StepError::Gpu(std::sync::Arc::new(e)),
        }
    }
}

/// The time-step state of the running solver.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimeStepReadout {
    /// The CFL limit C min(dt_f, dt_cv) now, s.
    pub cfl_dt_secs: f64,
    /// Which term sets it.
    pub limit: DtLimit,
    /// The step the solver takes, s.
    pub dt_secs: f64,
}

/// What one [`Stepper::advance`] did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Advanced {
    pub steps: u64,
    /// Smallest and largest step taken, s (infinity and 0 when none was).
    pub dt_min: f64,
    pub dt_max: f64,
    /// The guard's density error after the last step: max (rho/rho0 - 1) in summation
    /// mode (a free surface's deficit is not compression), max |rho/rho0 - 1| else.
    pub max_density_error: f32,
}

/// The guard's density error of `rho` (kg/m^2): what both solvers' guards bound
/// (`time.max_density_error`): `time_step::density_error` of each.
pub fn guard_density_error(params: &SimParams, rho: &[f32]) -> f32 {
    let (rho0, floor) = (params.eos.rest_density, params.guard_floor_density());
    rho.iter().map(|&r| crate::sim::time_step::density_error(r, rho0, floor)).fold(0.0f32, f32::max)
}

#[cfg(feature = "gpu")]
struct GpuRun {
    ctx: GpuContext,
    solver: Box<GpuSolver>,
    /// The host solver's fluid is the GPU's state (nothing stepped since the last read).
    host_current: bool,
}

/// The solver a run steps: the CPU's, or the GPU's beside its host copy.
pub struct Stepper {
    /// The CPU solver: it runs the steps, or on the GPU keeps the parameters, the walls
    /// and the fluid as last read back.
    host: Solver,
    #[cfg(feature = "gpu")]
    gpu: Option<GpuRun>,
    last_time_step: Option<TimeStepReadout>,
    /// The scene's emitters and sinks, applied between steps (`sim::flow`).
    flows: Option<FlowSchedule>,
    /// Counts the GPU solvers built (a rebuild rebinds its buffers: what binds them,
    /// the GPU probes, the renderer, must bind again).
    gpu_generation: u64,
}

impl Stepper {
    /// The CPU solver runs the steps.
    pub fn cpu(solver: Solver) -> Self {
        let last_time_step = solver.last_cfl().map(|c| TimeStepReadout { cfl_dt_secs: c.dt, limit: c.limit, dt_secs: c.dt });
        Self {
            host: solver,
            #[cfg(feature = "gpu")]
            gpu: None,
            last_time_step,
            flows: None,
            gpu_generation: 0,
        }
    }

    /// Gives the run its scene's inflow and outflow (`FlowSchedule::new`): from now on
    /// [`Stepper::advance`] stops at each of their events and applies it. What is
    /// due now (a row at t = start, the first sweep) is applied at once, so a state at
    /// time t holds every row due by t.
    pub fn set_flows(&mut self, flows: Option<FlowSchedule>) -> Result<(), StepError> {
        self.flows = flows;
        // Room on the GPU for all the scene's emitters will add, at once.
        #[cfg(feature = "gpu")]
        if let (Some(g), Some(f)) = (&self.gpu, &self.flows) {
            let need = g.solver.num_fluid() + f.scheduled_particles() as usize;
            if need > g.solver.capacity() && self.gpu_in_place_flows() == Some(true) {
                // A device too small for all of it at once grows as the rows come
                // (`add_fluid`), and says so when it cannot.
                let _ = self.grow_gpu(need);
            }
        }
        let now = self.time_secs();
        if self.flows.as_ref().is_some_and(|f| f.is_due(now)) {
            self.apply_flows(now)?;
        }
        Ok(())
    }

    /// Which GPU solver runs the steps: a new value after every rebuild (growth, a
    /// live change it cannot take in place, a restore), when buffers bound to the old
    /// one must be bound again.
    pub fn gpu_generation(&self) -> u64 {
        self.gpu_generation
    }

    /// The inflow and outflow's schedule (to hand a copy to another stepper: the app's
    /// solver switch).
    pub fn flows(&self) -> Option<&FlowSchedule> {
        self.flows.as_ref()
    }

    /// The mass bookkeeping of the inflow and outflow (None: the scene has none).
    pub fn ledger(&self) -> Option<&Ledger> {
        self.flows.as_ref().map(|f| &f.ledger)
    }

    /// The GPU solver of `ctx` runs the steps, from `solver`'s state and clock.
    #[cfg(feature = "gpu")]
    pub fn gpu(ctx: &GpuContext, solver: Solver) -> Result<Self, StepError> {
        let mut s = Self::cpu(solver);
        s.start_gpu(ctx)?;
        Ok(s)
    }

    /// `kind` runs the steps (the GPU needs `ctx`).
    #[cfg(feature = "gpu")]
    pub fn new(solver: Solver, kind: SolverKind, ctx: Option<&GpuContext>) -> Result<Self, StepError> {
        match (kind, ctx) {
            (SolverKind::Cpu, _) => Ok(Self::cpu(solver)),
            (SolverKind::Gpu, Some(ctx)) => Self::gpu(ctx, solver),
            (SolverKind::Gpu, None) => Err(StepError::NoAdapter),
        }
    }

    #[cfg(not(feature = "gpu"))]
    pub fn new(solver: Solver, kind: SolverKind, _ctx: Option<&()>) -> Result<Self, StepError> {
        match kind {
            SolverKind::Cpu => Ok(Self::cpu(solver)),
            SolverKind::Gpu => Err(StepError::NotBuilt),
        }
    }

    #[cfg(feature = "gpu")]
    fn start_gpu(&mut self, ctx: &GpuContext) -> Result<(), StepError> {
        let solver = GpuSolver::new(ctx, &self.host)?;
        self.last_time_step = Some(gpu_time_step(&solver.last_step()));
        self.gpu = Some(GpuRun { ctx: ctx.clone(), solver: Box::new(solver), host_current: true });
        self.gpu_generation += 1;
        Ok(())
    }

    pub fn kind(&self) -> SolverKind {
        #[cfg(feature = "gpu")]
        if self.gpu.is_some() {
            return SolverKind::Gpu;
        }
        SolverKind::Cpu
    }

    pub fn time_secs(&self) -> f64 {
        #[cfg(feature = "gpu")]
        if let Some(g) = &self.gpu {
            return g.solver.time_secs();
        }
        self.host.time_secs()
    }

    pub fn steps(&self) -> u64 {
        #[cfg(feature = "gpu")]
        if let Some(g) = &self.gpu {
            return g.solver.steps();
        }
        self.host.steps()
    }

    pub fn num_fluid(&self) -> usize {
        #[cfg(feature = "gpu")]
        if let Some(g) = &self.gpu {
            return g.solver.num_fluid();
        }
        self.host.num_fluid()
    }

    pub fn params(&self) -> &SimParams {
        &self.host.params
    }

    /// The CPU solver, or the GPU run's host copy: parameters and walls are current,
    /// the fluid is as last read back ([`Stepper::state`] reads it).
    pub fn host(&self) -> &Solver {
        &self.host
    }

    /// The CPU solver's fluid, when the CPU runs the steps (to draw it).
    pub fn cpu_solver(&self) -> Option<&Solver> {
        (self.kind() == SolverKind::Cpu).then_some(&self.host)
    }

    /// The GPU solver and its context, when the GPU runs the steps.
    #[cfg(feature = "gpu")]
    pub fn gpu_solver(&self) -> Option<(&GpuContext, &GpuSolver)> {
        self.gpu.as_ref().map(|g| (&g.ctx, &*g.solver))
    }

    /// The GPU solver to drive directly (`bench`'s per-pass profile): its state is
    /// taken as changed.
    #[cfg(feature = "gpu")]
    pub fn gpu_solver_mut(&mut self) -> Option<(&GpuContext, &mut GpuSolver)> {
        self.gpu.as_mut().map(|g| {
            g.host_current = false;
            (&g.ctx, &mut *g.solver)
        })
    }

    /// The adapter the GPU solver runs on, when it runs the steps.
    pub fn adapter(&self) -> Option<String> {
        #[cfg(feature = "gpu")]
        if let Some(g) = &self.gpu {
            return Some(g.ctx.describe());
        }
        None
    }

    /// The time step of the last step taken (or the first to come).
    pub fn time_step(&self) -> Option<TimeStepReadout> {
        self.last_time_step
    }

    /// Steps until the simulated time `until_secs` (landing on it) or `max_steps`
    /// steps, whichever first; the CPU also stops at `deadline` (the GPU runs whole
    /// batches). On a failed step the error says why and the state is the last good one.
    /// With inflow or outflow the run stops at each event (an emitter's row, a sink
    /// sweep) and applies it, so either solver sees the same particle set change at
    /// the same simulated time.
    pub fn advance(&mut self, until_secs: Option<f64>, max_steps: u64, deadline: Option<Instant>) -> Result<Advanced, StepError> {
        if self.flows.is_none() {
            return self.advance_solver(until_secs, max_steps, deadline);
        }
        let mut done = Advanced { steps: 0, dt_min: f64::INFINITY, dt_max: 0.0, max_density_error: 0.0 };
        loop {
            let now = self.time_secs();
            if self.flows.as_ref().is_some_and(|f| f.is_due(now)) {
                self.apply_flows(now)?;
            }
            let next = self.flows.as_ref().and_then(FlowSchedule::next_due);
            let target = match (until_secs, next) {
                (Some(u), Some(e)) => Some(u.min(e)),
                (u, e) => u.or(e),
            };
            let left = max_steps - done.steps;
            if left == 0 || until_secs.is_some_and(|u| now >= u - 1e-12 * u.abs().max(1.0)) {
                break;
            }
            let a = self.advance_solver(target, left, deadline)?;
            done.steps += a.steps;
            done.dt_min = done.dt_min.min(a.dt_min);
            done.dt_max = done.dt_max.max(a.dt_max);
            done.max_density_error = a.max_density_error;
            // Reached the event (or cannot get nearer to it): apply it there.
            match next.filter(|&e| target == Some(e)) {
                Some(e) if a.steps == 0 || self.time_secs() >= e - 1e-7 * (1.0 + e) => self.apply_flows(e.max(self.time_secs()))?,
                _ => break,
            }
            if deadline.is_some_and(|d| Instant::now() >= d) {
                break;
            }
        }
        Ok(done)
    }

    /// Applies what the flows have due at `t` s: adds the emitters' rows, sweeps the
    /// sinks, and counts both in the ledger.
    fn apply_flows(&mut self, t: f64) -> Result<(), StepError> {
        let Some(flows) = self.flows.as_mut() else { return Ok(()) };
        let due = flows.take_due(t);
        let regions = if due.sweep { flows.sink_regions() } else { Vec::new() };
        if let Err(e) = self.add_fluid(&due.emission) {
            if let Some(f) = self.flows.as_mut() {
                f.uncount(&due.emission);
            }
            return Err(e);
        }
        let (count, mass) = self.remove_fluid(&regions)?;
        if let Some(flows) = self.flows.as_mut() {
            flows.record_removed(count, mass);
        }
        Ok(())
    }

    /// Adds `e`'s particles to the solver that runs the steps (the GPU's buffers grow
    /// when they are full: see [`Stepper::grow_gpu`]).
    fn add_fluid(&mut self, e: &Emission) -> Result<(), StepError> {
        if e.is_empty() {
            return Ok(());
        }
        #[cfg(feature = "gpu")]
        if self.gpu_in_place_flows() == Some(false) {
            // The leapfrog's GPU state: through the host, rebuilt (see below).
            let ctx = self.gpu.as_ref().expect("the GPU run").ctx.clone();
            self.state()?;
            self.host.add_fluid(&e.pos, &e.vel, e.rho, e.mass);
            return self.start_gpu(&ctx);
        }
        #[cfg(feature = "gpu")]
        if self.gpu.is_some() {
            let need = self.num_fluid() + e.len();
            let g = self.gpu.as_ref().expect("the GPU run");
            let (capacity, device_max) = (g.solver.capacity(), crate::gpu::solver::max_particles(&g.ctx.limits).0 as usize);
            if need > capacity {
                // Twice the room, within what the device holds (need itself is checked).
                self.grow_gpu(need.max((2 * capacity).min(device_max)))?;
            }
            let g = self.gpu.as_mut().expect("the GPU run");
            g.solver.append_fluid(&g.ctx, e)?;
            g.host_current = false;
            return Ok(());
        }
        self.host.add_fluid(&e.pos, &e.vel, e.rho, e.mass);
        Ok(())
    }

    /// Removes the fluid inside any of `regions` from the solver that runs the steps;
    /// returns how many particles and their mass, kg/m.
    fn remove_fluid(&mut self, regions: &[Region]) -> Result<(usize, f64), StepError> {
        if regions.is_empty() {
            return Ok((0, 0.0));
        }
        #[cfg(feature = "gpu")]
        if self.gpu_in_place_flows() == Some(false) {
            let ctx = self.gpu.as_ref().expect("the GPU run").ctx.clone();
            self.state()?;
            let removed = self.host.remove_fluid(|p| regions.iter().any(|r| r.contains(p)));
            if removed.0 > 0 {
                self.start_gpu(&ctx)?;
            }
            return Ok(removed);
        }
        #[cfg(feature = "gpu")]
        if let Some(g) = &mut self.gpu {
            let removed = g.solver.remove_fluid_in(&g.ctx, regions)?;
            if removed.0 > 0 {
                g.host_current = false;
            }
            return Ok(removed);
        }
        Ok(self.host.remove_fluid(|p| regions.iter().any(|r| r.contains(p))))
    }

    /// Whether the GPU run adds and removes particles in its buffers (symplectic
    /// Euler), or (the leapfrog, whose stored derivatives of the new set need an
    /// evaluation of their own, as the CPU's `derivs_current`) is rebuilt from its
    /// state read back through the host at each inflow or outflow event: slower, the
    /// same answer. None: the CPU runs the steps.
    #[cfg(feature = "gpu")]
    fn gpu_in_place_flows(&self) -> Option<bool> {
        self.gpu.as_ref().map(|g| g.solver.integrator() == crate::scene::Integrator::SymplecticEuler)
    }

    /// Rebuilds the GPU solver from its state with room for `capacity` fluid
    /// particles, checked against the device's limits before anything is allocated
    /// ([`GpuError::TooManyParticles`]).
    #[cfg(feature = "gpu")]
    fn grow_gpu(&mut self, capacity: usize) -> Result<(), StepError> {
        let Some(g) = &self.gpu else { return Ok(()) };
        let ctx = g.ctx.clone();
        self.state()?;
        let solver = GpuSolver::with_capacity(&ctx, &self.host, capacity)?;
        self.gpu = Some(GpuRun { ctx, solver: Box::new(solver), host_current: true });
        self.gpu_generation += 1;
        Ok(())
    }

    /// The schedule of the inflow and outflow, begun now (from the state now) where
    /// the run had none: the app's pour and erase tools count in its ledger.
    fn flows_or_begin(&mut self, scene: &Scene) -> Result<&mut FlowSchedule, StepError> {
        if self.flows.is_none() {
            let now = self.time_secs();
            let s = self.state()?;
            self.flows = Some(FlowSchedule::empty(scene, s.num_fluid(), s.fluid.total_mass(), now));
        }
        Ok(self.flows.as_mut().expect("just begun"))
    }

    /// Holds the app's push/pull tool on the fluid (None: lets go); see
    /// `sim::pointer`. Taken by the next step on either solver.
    pub fn set_pointer(&mut self, pointer: Option<PointerForce>) -> Result<(), StepError> {
        if self.host.params.pointer == pointer {
            return Ok(());
        }
        let mut params = self.host.params.clone();
        params.pointer = pointer;
        self.set_params(params)
    }

    /// Starts pouring now (the app's pour tool): `emitter` runs from now until its
    /// `stop`, or until [`Stepper::stop_pour`]; its first row enters at once.
    /// Returns the emitter's index.
    pub fn start_pour(&mut self, scene: &Scene, emitter: Emitter) -> Result<usize, StepError> {
        let now = self.time_secs();
        let index = self.flows_or_begin(scene)?.start_emitter(emitter, now);
        if let Err(e) = self.apply_flows(now) {
            self.stop_pour(index);
            return Err(e);
        }
        Ok(index)
    }

    /// Moves the pour `index` to `at` (m), its rows keeping their cadence.
    pub fn move_pour(&mut self, index: usize, at: glam::Vec2) {
        if let Some(f) = self.flows.as_mut() {
            f.move_emitter(index, at);
        }
    }

    /// Stops the pour `index` started by [`Stepper::start_pour`].
    pub fn stop_pour(&mut self, index: usize) {
        if let Some(f) = self.flows.as_mut() {
            f.stop_emitter(index);
        }
    }

    /// Removes the fluid within `radius` m of `centre` now (the app's erase tool),
    /// counted in the ledger as removed; returns how many particles went.
    pub fn erase(&mut self, scene: &Scene, centre: glam::Vec2, radius: f32) -> Result<usize, StepError> {
        self.flows_or_begin(scene)?;
        let (count, mass) = self.remove_fluid(&[Region::Disc { centre, radius }])?;
        if let Some(f) = self.flows.as_mut() {
            f.record_removed(count, mass);
        }
        Ok(count)
    }

    fn advance_solver(&mut self, until_secs: Option<f64>, max_steps: u64, deadline: Option<Instant>) -> Result<Advanced, StepError> {
        #[cfg(feature = "gpu")]
        if self.gpu.is_some() && self.host.dynamic_walls.as_ref().is_some_and(|w| w.moving()) {
            return self.advance_gpu_moving_walls(until_secs, max_steps, deadline);
        }
        #[cfg(feature = "gpu")]
        if let Some(g) = &mut self.gpu {
            let done = g.solver.advance(&g.ctx, until_secs, max_steps);
            if !matches!(&done, Ok(a) if a.steps == 0) {
                g.host_current = false;
            }
            let done = done?;
            if done.steps > 0 {
                self.last_time_step = Some(gpu_time_step(&done.last));
            }
            let (dt_min, dt_max) = if done.steps > 0 { (done.dt_min, done.dt_max) } else { (f64::INFINITY, 0.0) };
            return Ok(Advanced { steps: done.steps, dt_min, dt_max, max_density_error: done.last.max_density_error });
        }
        let solver = &mut self.host;
        let mut done = Advanced { steps: 0, dt_min: f64::INFINITY, dt_max: 0.0, max_density_error: 0.0 };
        while done.steps < max_steps {
            let max_dt = match until_secs {
                Some(t) => {
                    let left = t - solver.time_secs();
                    if left <= 1e-12 * t.abs().max(1.0) {
                        break;
                    }
                    Some(left)
                }
                None => None,
            };
            let info = solver.step(max_dt)?;
            done.steps += 1;
            done.dt_min = done.dt_min.min(info.dt_secs);
            done.dt_max = done.dt_max.max(info.dt_secs);
            self.last_time_step = Some(TimeStepReadout { cfl_dt_secs: info.cfl.dt, limit: info.cfl.limit, dt_secs: info.dt_secs });
            if deadline.is_some_and(|d| Instant::now() >= d) {
                break;
            }
        }
        done.max_density_error = guard_density_error(&solver.params, &solver.fluid.rho);
        Ok(done)
    }

    /// The GPU run of a scene whose obstacles move: one step a batch, the walls placed
    /// on the host between steps. After each step the walls' densities come back (in
    /// the order they went up), the host places them at the new time (re-sorted, the
    /// densities carried) and they go up again, so every step evaluates with the walls
    /// where the motion has them at its start, as the CPU's symplectic Euler step does.
    /// The leapfrog evaluates at the end of its step: before it the walls go up placed
    /// at t + dt, dt being the one the GPU's clock will take (its last CFL step or the
    /// fixed dt, clamped to the target), as the CPU's leapfrog places them. Costs a wait
    /// and a walls-sized copy each way per step.
    #[cfg(feature = "gpu")]
    fn advance_gpu_moving_walls(
        &mut self,
        until_secs: Option<f64>,
        max_steps: u64,
        deadline: Option<Instant>,
    ) -> Result<Advanced, StepError> {
        let leapfrog = self.host.params.integrator == crate::scene::Integrator::Leapfrog;
        let mut done = Advanced { steps: 0, dt_min: f64::INFINITY, dt_max: 0.0, max_density_error: 0.0 };
        while done.steps < max_steps {
            let g = self.gpu.as_mut().expect("the GPU run");
            if let (true, Some(w)) = (leapfrog, self.host.dynamic_walls.as_mut()) {
                let t = g.solver.time_secs();
                let dt = until_secs.map_or(g.solver.next_dt(), |u| g.solver.next_dt().min(u - t)).max(0.0);
                // The GPU's walls evolved since the host last saw them on the first step
                // (its first evaluation, a rebuild); after a step the host has them.
                let fresh = done.steps > 0;
                resync_gpu_walls(g, w, t + dt, fresh, |_| {})?;
            }
            let a = match g.solver.advance(&g.ctx, until_secs, 1) {
                Ok(a) => a,
                Err(e) => {
                    // The GPU kept the state before the step, its walls as they went up
                    // (the leapfrog's at t + dt): back to its time with their densities.
                    g.host_current = false;
                    if let Some(w) = self.host.dynamic_walls.as_mut() {
                        resync_gpu_walls(g, w, g.solver.time_secs(), false, |_| {})?;
                    }
                    return Err(e.into());
                }
            };
            if a.steps == 0 {
                break;
            }
            g.host_current = false;
            done.steps += a.steps;
            done.dt_min = done.dt_min.min(a.dt_min);
            done.dt_max = done.dt_max.max(a.dt_max);
            done.max_density_error = a.last.max_density_error;
            self.last_time_step = Some(gpu_time_step(&a.last));
            if let Some(w) = self.host.dynamic_walls.as_mut() {
                resync_gpu_walls(g, w, g.solver.time_secs(), false, |_| {})?;
            }
            if deadline.is_some_and(|d| Instant::now() >= d) {
                break;
            }
        }
        Ok(done)
    }

    /// Drives obstacle `k` from now (the app's drag tool; None: its scene motion
    /// again). On the GPU the walls' densities come back first, the host places the
    /// walls and they go up again.
    pub fn drive_obstacle(&mut self, k: usize, drive: Option<crate::sim::dynamic_boundary::Drive>) -> Result<(), StepError> {
        #[cfg(feature = "gpu")]
        if let Some(g) = &self.gpu {
            // The host's walls stand where the GPU's do, at the GPU's time (the host's
            // clock lags until the state is read back).
            if let Some(w) = self.host.dynamic_walls.as_mut() {
                resync_gpu_walls(g, w, g.solver.time_secs(), false, |w| w.set_drive(k, drive))?;
            }
            return Ok(());
        }
        self.host.drive_obstacle(k, drive);
        Ok(())
    }

    /// Obstacle `k`'s offset from its scene place now, m (either solver's clock).
    pub fn obstacle_offset(&self, k: usize) -> glam::Vec2 {
        self.host.dynamic_walls.as_ref().map_or(glam::Vec2::ZERO, |w| w.body_offset(k, self.time_secs()))
    }

    /// The state now, on the host: the GPU run reads its fluid (and its dynamic walls'
    /// densities) back, once per state.
    pub fn state(&mut self) -> Result<&Solver, StepError> {
        #[cfg(feature = "gpu")]
        if let Some(g) = &mut self.gpu {
            if !g.host_current {
                let (pos, vel, rho, mass) = g.solver.read_fluid(&g.ctx)?;
                self.host.replace_state(pos, vel, rho, mass, g.solver.time_secs(), g.solver.steps());
                if let Some(drift) = g.solver.read_drift(&g.ctx)? {
                    // The continuity's next step reads it (a switch or a rebuild carries it).
                    self.host.fluid.xsph = drift;
                }
                if let (Some((rho, drho)), Some(w)) = (g.solver.read_walls(&g.ctx)?, self.host.dynamic_walls.as_mut()) {
                    (w.rho, w.drho) = (rho, drho);
                }
                if let Some(push) = g.solver.read_wall_push(&g.ctx)? {
                    self.host.wall_push = push;
                }
                g.host_current = true;
            }
        }
        Ok(&self.host)
    }

    /// New parameters for the running solver. The CPU's passes read them next step;
    /// the GPU solver takes them in place or, for a change to what it records (XSPH,
    /// particle shifting, the artificial pressure or the time-step mode switched on or
    /// off), is rebuilt from its state. The
    /// kernel, h and walls must be those the solver was built with.
    pub fn set_params(&mut self, params: SimParams) -> Result<(), StepError> {
        #[cfg(feature = "gpu")]
        if let Some(g) = &mut self.gpu {
            match g.solver.set_params(&g.ctx, &params) {
                Ok(()) => {}
                Err(GpuError::Unsupported { .. }) => {
                    let ctx = g.ctx.clone();
                    self.state()?;
                    self.host.set_params(params);
                    return self.start_gpu(&ctx);
                }
                Err(e) => return Err(e.into()),
            }
        }
        self.host.set_params(params);
        Ok(())
    }

    /// Hands the run to `kind` (the GPU needs `ctx`), the state carried over.
    #[cfg(feature = "gpu")]
    pub fn switch_to(&mut self, kind: SolverKind, ctx: Option<&GpuContext>) -> Result<(), StepError> {
        if kind == self.kind() {
            return Ok(());
        }
        self.state()?;
        match kind {
            SolverKind::Cpu => {
                self.gpu = None;
                self.last_time_step = None;
                Ok(())
            }
            SolverKind::Gpu => match ctx {
                Some(ctx) => self.start_gpu(ctx),
                None => Err(StepError::NoAdapter),
            },
        }
    }

    /// Replaces the state (a saved good one): fluid arrays, the dynamic walls'
    /// densities where the scene has them, and the clock.
    pub fn restore(&mut self, state: &SavedState) -> Result<(), StepError> {
        let s = state;
        self.host.replace_state(s.pos.clone(), s.vel.clone(), s.rho.clone(), s.mass.clone(), s.time_secs, s.steps);
        if let (Some((rho, drho)), Some(w)) = (&s.wall_densities, self.host.dynamic_walls.as_mut()) {
            w.set_densities(rho, drho);
        }
        self.last_time_step = None;
        // The books go back with the particles (None: there were no flows then); a pour
        // running then has no one holding it now.
        self.flows = s.flows.clone();
        if let Some(f) = self.flows.as_mut() {
            f.stop_open_emitters();
        }
        #[cfg(feature = "gpu")]
        if let Some(g) = self.gpu.take() {
            return self.start_gpu(&g.ctx);
        }
        Ok(())
    }

    /// The state now, saved (see [`Stepper::restore`]).
    pub fn save(&mut self) -> Result<SavedState, StepError> {
        let mut saved = SavedState::of(self.state()?);
        saved.flows = self.flows.clone();
        Ok(saved)
    }
}

/// A state to go back to (the app's last good one).
#[derive(Debug, Clone, Default)]
pub struct SavedState {
    pub pos: Vec<glam::Vec2>,
    pub vel: Vec<glam::Vec2>,
    pub rho: Vec<f32>,
    pub mass: Vec<f32>,
    /// The dynamic walls' densities and their rates, where the scene has such walls, in
    /// their generation order (`DynamicWalls::densities`: moving obstacles re-sort them).
    pub wall_densities: Option<(Vec<f32>, Vec<f32>)>,
    /// The walls' push on each particle at the last force evaluation, m/s^2, in the
    /// order of `pos` (`Solver::wall_push`; empty without walls): what the wall-face
    /// gauges read. A restore leaves the solver's own.
    pub wall_push: Vec<glam::Vec2>,
    pub time_secs: f64,
    pub steps: u64,
    /// The inflow and outflow's schedule and ledger then (None: none had begun, or a
    /// state taken from a bare solver): [`Stepper::restore`] puts them back too.
    pub flows: Option<FlowSchedule>,
}

impl SavedState {
    /// `solver`'s state now.
    pub fn of(solver: &Solver) -> Self {
        let f = &solver.fluid;
        SavedState {
            pos: f.pos.clone(),
            vel: f.vel.clone(),
            rho: f.rho.clone(),
            mass: f.mass.clone(),
            wall_densities: solver.dynamic_walls.as_ref().map(|w| w.densities()),
            wall_push: solver.wall_push.clone(),
            time_secs: solver.time_secs(),
            steps: solver.steps(),
            flows: None,
        }
    }
}

/// The host's walls `w` brought to the GPU run `g`'s and back: the GPU's densities and
/// rates read into `w` (in the order they went up; skipped with `host_fresh`, where
/// the host has them already), `adjust` applied (a new drive), `w` placed at `t` s with
/// the densities carried, and uploaded again (`GpuSolver::upload_walls`).
#[cfg(feature = "gpu")]
fn resync_gpu_walls(
    g: &GpuRun,
    w: &mut crate::sim::dynamic_boundary::DynamicWalls,
    t: f64,
    host_fresh: bool,
    adjust: impl FnOnce(&mut crate::sim::dynamic_boundary::DynamicWalls),
) -> Result<(), StepError> {
    if !host_fresh {
        if let Some((rho, drho)) = g.solver.read_walls(&g.ctx)? {
            (w.rho, w.drho) = (rho, drho);
        }
    }
    adjust(w);
    w.place(t, true);
    g.solver.upload_walls(&g.ctx, w);
    Ok(())
}

#[cfg(feature = "gpu")]
fn gpu_time_step(s: &crate::gpu::time_step::GpuStep) -> TimeStepReadout {
    use crate::gpu::time_step::LIMIT_FORCE;
    TimeStepReadout {
        cfl_dt_secs: s.cfl_dt as f64,
        limit: if s.limit == LIMIT_FORCE { DtLimit::Force } else { DtLimit::Acoustic },
        dt_secs: s.dt as f64,
    }
}

/// How long [`choose`] may time the two solvers, together.
pub const CHOICE_BUDGET: Duration = Duration::from_millis(500);

/// Measured particle-steps per second of each solver on a scene (None: not measured,
/// or that solver cannot run it).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct SolverRates {
    pub cpu: Option<f64>,
    pub gpu: Option<f64>,
}

impl SolverRates {
    pub fn of(&self, kind: SolverKind) -> Option<f64> {
        match kind {
            SolverKind::Cpu => self.cpu,
            SolverKind::Gpu => self.gpu,
        }
    }
}

/// Which solver runs, and why.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SolverChoice {
    pub requested: Backend,
    pub kind: SolverKind,
    pub reason: String,
    pub rates: SolverRates,
}

/// Times `solver`'s scene on a clone of it for about `budget`: a first step untimed
/// (it sizes the neighbour lists), then whole steps. Particle-steps/s. (Only `auto`
/// with a GPU times the CPU.)
#[cfg(feature = "gpu")]
fn time_cpu(solver: &Solver, budget: Duration) -> Result<f64, StepError> {
    let started = Instant::now();
    let mut s = Stepper::cpu(solver.clone());
    s.advance(None, 1, None)?;
    let timed = Instant::now();
    let mut steps = 0;
    while steps == 0 || started.elapsed() < budget {
        steps += s.advance(None, 1, None)?.steps;
    }
    Ok(s.num_fluid() as f64 * steps as f64 / timed.elapsed().as_secs_f64().max(1e-9))
}

/// As [`time_cpu`] on the GPU solver of `ctx` (each batch waits for the device). The
/// solver's construction (pipelines, upload) is not in the budget.
#[cfg(feature = "gpu")]
fn time_gpu(ctx: &GpuContext, solver: &Solver, budget: Duration) -> Result<f64, StepError> {
    let mut s = Stepper::gpu(ctx, solver.clone())?;
    let started = Instant::now();
    s.advance(None, 1, None)?;
    let first = started.elapsed();
    let timed = Instant::now();
    let mut steps = 0;
    // Batches of a few steps when one is short (fewer waits), never past the budget.
    let per_step = first.as_secs_f64().max(1e-6);
    while steps == 0 || started.elapsed() < budget {
        let left = budget.saturating_sub(started.elapsed()).as_secs_f64();
        let batch = ((0.25 * left / per_step) as u64).clamp(1, 64);
        steps += s.advance(None, batch, None)?.steps;
    }
    Ok(s.num_fluid() as f64 * steps as f64 / timed.elapsed().as_secs_f64().max(1e-9))
}

/// Builds the stepper `requested` asks for on `solver` (its state and clock): with
/// [`Backend::Auto`], times both solvers for at most [`CHOICE_BUDGET`] together (plus
/// the GPU's set-up) and takes the faster. A GPU that cannot run the scene (no adapter,
/// too many particles) leaves the CPU, saying why; an explicit `Gpu` request fails.
#[cfg(feature = "gpu")]
pub fn choose(solver: Solver, requested: Backend, ctx: Option<&GpuContext>) -> Result<(Stepper, SolverChoice), StepError> {
    let n = solver.num_fluid();
    let rate_text = |r: f64| format!("{:.2} M particle-steps/s", r / 1e6);
    match requested {
        Backend::Cpu => {
            let choice =
                SolverChoice { requested, kind: SolverKind::Cpu, reason: "asked for the CPU solver".into(), rates: SolverRates::default() };
            Ok((Stepper::cpu(solver), choice))
        }
        Backend::Gpu => {
            let Some(ctx) = ctx else { return Err(StepError::NoAdapter) };
            let reason = format!("asked for the GPU solver ({})", ctx.describe());
            let choice = SolverChoice { requested, kind: SolverKind::Gpu, reason, rates: SolverRates::default() };
            Ok((Stepper::gpu(ctx, solver)?, choice))
        }
        Backend::Auto => {
            let Some(ctx) = ctx else {
                let reason = format!("{NO_ADAPTER}: the CPU solver runs the steps");
                return Ok((
                    Stepper::cpu(solver),
                    SolverChoice { requested, kind: SolverKind::Cpu, reason, rates: SolverRates::default() },
                ));
            };
            let half = CHOICE_BUDGET / 2;
            let gpu = time_gpu(ctx, &solver, half);
            // A scene that fails its first steps fails on either: let the run say so.
            let cpu = time_cpu(&solver, half).ok();
            let (kind, reason, rates) = match (gpu, cpu) {
                (Err(StepError::Gpu(why)), cpu) => (
                    SolverKind::Cpu,
                    format!("the GPU solver cannot run this scene ({why}): the CPU solver runs it"),
                    SolverRates { cpu, gpu: None },
                ),
                (gpu, cpu) => {
                    let g = gpu.ok();
                    let rates = SolverRates { cpu, gpu: g };
                    match (g, cpu) {
                        (Some(g), Some(c)) if g > c => (
                            SolverKind::Gpu,
                            format!(
                                "measured faster on {n} particles: GPU ({}) {} against CPU {}",
                                ctx.describe(),
                                rate_text(g),
                                rate_text(c)
                            ),
                            rates,
                        ),
                        (Some(g), Some(c)) => (
                            SolverKind::Cpu,
                            format!(
                                "measured faster on {n} particles: CPU {} against GPU ({}) {}",
                                rate_text(c),
                                ctx.describe(),
                                rate_text(g)
                            ),
                            rates,
                        ),
                        _ => (SolverKind::Cpu, "the first steps failed on a solver: the CPU solver runs the scene".into(), rates),
                    }
                }
            };
            let stepper = Stepper::new(solver, kind, Some(ctx))?;
            Ok((stepper, SolverChoice { requested, kind, reason, rates }))
        }
    }
}

#[cfg(not(feature = "gpu"))]
pub fn choose(solver: Solver, requested: Backend, _ctx: Option<&()>) -> Result<(Stepper, SolverChoice), StepError> {
    match requested {
        Backend::Gpu => Err(StepError::NotBuilt),
        _ => {
            let reason = "this build has no GPU solver: the CPU solver runs the steps".to_string();
            Ok((Stepper::cpu(solver), SolverChoice { requested, kind: SolverKind::Cpu, reason, rates: SolverRates::default() }))
        }
    }
}
