//! The simulation behind the window, with no window: which solver runs (the GPU's,
//! or the CPU's where the GPU cannot), applying the panel's [`UiCommand`]s, how many
//! steps a frame runs, the probes and the blow-up guard. `sphlab render` and the unit
//! tests drive it directly.

use crate::gpu::solver::GpuSolver;
use crate::gpu::time_step::LIMIT_FORCE;
use crate::gpu::{GpuContext, GpuError};
use crate::probe::{ParticleView, Probes, WallView};
use crate::render::{ColorField, ColorRange, FluidInstances};
use crate::scene::{self, BoundaryModel, Scene};
use crate::sim::dynamic_boundary::DynamicWalls;
use crate::sim::{DtLimit, Fluid, SimParams, Solver};
use crate::ui::plots::ProbeHistory;
use crate::ui::{LiveSettings, ResetSettings, StepsPerFrame, TimeStepReadout, UiCommand, DEFAULT_GUARD_BOUND};
use anyhow::Context as _;
use glam::Vec2;
use std::time::{Duration, Instant};

/// Frames between probe measurements while running. Each reads the GPU solver's
/// particles back to the host (the drawing never does), so not every frame: at 60
/// frames/s this is 12 plot rows a second.
pub const PROBE_EVERY_FRAMES: u32 = 5;

/// Where the steps run.
#[allow(clippy::large_enum_variant)]
enum Backend {
    Gpu(GpuSolver),
    Cpu(Box<Solver>),
}

/// A state to go back to when the guard trips: the fluid as measured and found sound.
#[derive(Clone)]
struct Snapshot {
    pos: Vec<Vec2>,
    vel: Vec<Vec2>,
    rho: Vec<f32>,
    mass: Vec<f32>,
    /// The dynamic walls' densities evolve too (CPU only).
    dynamic_walls: Option<DynamicWalls>,
    time_secs: f64,
    steps: u64,
    escaped: usize,
}

/// What one call of the stepping did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BatchReport {
    pub steps: u64,
    pub time_step: Option<TimeStepReadout>,
    /// max |rho/rho0 - 1| the solver saw in its last step, when it reports one.
    pub max_density_error: Option<f32>,
}

/// Decides how many steps the next frame runs (STYLE.md: "simulation time is not
/// frame time"): a fixed count, or as many as fit a time budget, adapted from the
/// measured cost of the last batch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepController {
    pub mode: StepsPerFrame,
    /// The next batch in budget mode.
    next: u32,
}

/// The most steps one frame runs in budget mode.
const MAX_STEPS_PER_FRAME: u32 = 100_000;

impl StepController {
    pub fn new(mode: StepsPerFrame) -> Self {
        Self { mode, next: 1 }
    }

    /// Steps for the next frame.
    pub fn batch(&self) -> u32 {
        match self.mode {
            StepsPerFrame::Fixed(n) => n.max(1),
            StepsPerFrame::Budget { .. } => self.next,
        }
    }

    /// The time budget of a frame's steps, in budget mode.
    pub fn budget(&self) -> Option<Duration> {
        match self.mode {
            StepsPerFrame::Fixed(_) => None,
            StepsPerFrame::Budget { millis } => Some(Duration::from_secs_f32(millis.max(0.1) / 1e3)),
        }
    }

    /// Learns from a batch of `steps` that took `elapsed`: the next batch is what fits
    /// the budget at that cost, changing by at most a factor of 2 per frame.
    pub fn record(&mut self, steps: u64, elapsed: Duration) {
        let Some(budget) = self.budget() else { return };
        if steps == 0 {
            return;
        }
        let per_step = elapsed.as_secs_f64().max(1e-9) / steps as f64;
        let fit = (budget.as_secs_f64() / per_step).floor().max(1.0);
        let lo = (self.next / 2).max(1) as f64;
        let hi = (self.next as f64 * 2.0).min(MAX_STEPS_PER_FRAME as f64);
        self.next = fit.clamp(lo, hi) as u32;
    }
}

/// Steps per second over a sliding window of about half a second.
#[derive(Debug, Clone)]
struct Throughput {
    window_start: Instant,
    window_steps: u64,
    steps_per_sec: f64,
}

impl Throughput {
    fn new() -> Self {
        Self { window_start: Instant::now(), window_steps: 0, steps_per_sec: 0.0 }
    }

    fn add(&mut self, steps: u64) {
        self.window_steps += steps;
        let secs = self.window_start.elapsed().as_secs_f64();
        if secs >= 0.5 {
            self.steps_per_sec = self.window_steps as f64 / secs;
            self.window_steps = 0;
            self.window_start = Instant::now();
        }
    }
}

/// The simulation the app shows.
pub struct Lab {
    /// The scene as given: a built-in name or a path.
    source: String,
    /// The scene file as loaded (what "scene defaults" and resets start from).
    base_scene: Scene,
    /// The scene the solver runs: the file with the panel's settings applied.
    running_scene: Scene,
    params: SimParams,
    backend: Backend,
    gpu: Option<GpuContext>,
    /// Why the CPU runs the steps, when it does.
    cpu_reason: Option<String>,
    probes: Probes,
    pub history: ProbeHistory,
    /// Wall particle positions (LJ or dynamic), for drawing, m.
    wall_pos: Vec<Vec2>,
    /// The scene's dynamic walls as built (positions, masses, grid): a GPU snapshot
    /// fills in the densities the GPU evolved, so a rebuild carries them over.
    wall_template: Option<DynamicWalls>,
    /// The last state found sound.
    good: Snapshot,
    /// Simulated time and steps before the solver now running was built (a GPU
    /// solver rebuilt for a structural change, or a restore, starts again from 0).
    time_base_secs: f64,
    steps_base: u64,
    pub paused: bool,
    /// Why the guard paused, and what to try.
    pub blow_up: Option<String>,
    /// The last message for the user.
    pub message: Option<String>,
    guard_bound: f32,
    pub controller: StepController,
    frames_since_probe: u32,
    last_time_step: Option<TimeStepReadout>,
    max_density_error: Option<f32>,
    /// Velocities and densities of the latest measurement, for the colour range.
    measured_vel: Vec<Vec2>,
    measured_rho: Vec<f32>,
    measurement: u64,
    range_cache: Option<(ColorField, u64, Option<ColorRange>)>,
    throughput: Throughput,
    steps_last_frame: u32,
    /// Increases whenever the solver is rebuilt (the walls to draw may change).
    pub generation: u64,
}

/// The solver for `scene` starting from a given fluid state (the walls come from the
/// scene; dynamic walls from `dynamic_walls` where given).
fn solver_with_state(scene: &Scene, state: &Snapshot) -> Result<Solver, scene::SceneError> {
    let mut solver = Solver::new(scene)?;
    let n = state.pos.len();
    solver.fluid = Fluid {
        pos: state.pos.clone(),
        vel: state.vel.clone(),
        rho: state.rho.clone(),
        mass: state.mass.clone(),
        id: (0..n as u32).collect(),
        acc: vec![Vec2::ZERO; n],
        drho: vec![0.0; n],
        xsph: Vec::new(),
        mu_max: vec![0.0; n],
    };
    if let (Some(walls), Some(_)) = (&state.dynamic_walls, &solver.dynamic_walls) {
        solver.dynamic_walls = Some(walls.clone());
    }
    Ok(solver)
}

impl Lab {
    /// Loads a scene (a built-in name or a path) and builds its solver: on the GPU of
    /// `gpu` where it can run there, else on the CPU.
    pub fn new(source: &str, gpu: Option<GpuContext>) -> anyhow::Result<Self> {
        let scene = scene::load(source, &[])?;
        Self::with_scene(source, scene, gpu)
    }

    /// As [`Lab::new`], for a scene already loaded (with `--set` overrides).
    pub fn with_scene(source: &str, scene: Scene, gpu: Option<GpuContext>) -> anyhow::Result<Self> {
        let params = SimParams::from_scene(&scene)?;
        // A particle-free stand-in until `build` makes the real one.
        let solver = Solver::from_parts(params.clone(), Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
        let probes = Probes::new(&scene, &params);
        let placeholder = Snapshot {
            pos: Vec::new(),
            vel: Vec::new(),
            rho: Vec::new(),
            mass: Vec::new(),
            dynamic_walls: None,
            time_secs: 0.0,
            steps: 0,
            escaped: 0,
        };
        let mut lab = Self {
            source: source.to_string(),
            base_scene: scene.clone(),
            running_scene: scene.clone(),
            history: ProbeHistory::for_probes(scene.case, &probes),
            probes,
            params,
            backend: Backend::Cpu(Box::new(solver)),
            gpu,
            cpu_reason: None,
            wall_pos: Vec::new(),
            wall_template: None,
            good: placeholder,
            time_base_secs: 0.0,
            steps_base: 0,
            paused: false,
            blow_up: None,
            message: None,
            guard_bound: DEFAULT_GUARD_BOUND,
            controller: StepController::new(StepsPerFrame::default()),
            frames_since_probe: 0,
            last_time_step: None,
            max_density_error: None,
            measured_vel: Vec::new(),
            measured_rho: Vec::new(),
            measurement: 0,
            range_cache: None,
            throughput: Throughput::new(),
            steps_last_frame: 0,
            generation: 0,
        };
        lab.build(scene, None)?;
        Ok(lab)
    }

    /// (Re)builds the solver for `scene`, from its initial state or from `state`.
    fn build(&mut self, scene: Scene, state: Option<Snapshot>) -> anyhow::Result<()> {
        let params = SimParams::from_scene(&scene)?;
        let solver = match &state {
            Some(s) => solver_with_state(&scene, s)?,
            None => Solver::new(&scene)?,
        };
        self.wall_template = solver.dynamic_walls.clone();
        self.wall_pos = match (&solver.walls, &solver.dynamic_walls) {
            (_, Some(d)) => d.pos.clone(),
            (Some(w), None) => w.pos.clone(),
            (None, None) => Vec::new(),
        };
        let (backend, cpu_reason) = match &self.gpu {
            None => (Backend::Cpu(Box::new(solver)), Some("no GPU compute adapter: the CPU solver runs the steps".to_string())),
            Some(ctx) => match GpuSolver::new(ctx, &solver) {
                Ok(g) => (Backend::Gpu(g), None),
                Err(e) => (Backend::Cpu(Box::new(solver)), Some(format!("GPU solver: {e}; the CPU solver runs this scene"))),
            },
        };
        self.backend = backend;
        self.cpu_reason = cpu_reason;
        self.probes = Probes::new(&scene, &params);
        self.params = params;
        self.running_scene = scene;
        let (time, steps) = state.as_ref().map_or((0.0, 0), |s| (s.time_secs, s.steps));
        self.time_base_secs = time;
        self.steps_base = steps;
        self.last_time_step = self.initial_time_step();
        self.generation += 1;
        if state.is_none() {
            self.history = ProbeHistory::for_probes(self.running_scene.case, &self.probes);
        }
        // A fresh, rebuilt or restored state is the last good one by definition.
        self.measure_and_guard(false)?;
        Ok(())
    }

    fn initial_time_step(&self) -> Option<TimeStepReadout> {
        match &self.backend {
            Backend::Gpu(g) => Some(gpu_time_step(&g.last_step())),
            Backend::Cpu(s) => s.last_cfl().map(|c| TimeStepReadout { cfl_dt_secs: c.dt, limit: c.limit, dt_secs: c.dt }),
        }
    }

    pub fn scene(&self) -> &Scene {
        &self.running_scene
    }

    pub fn source(&self) -> &str {
        &self.source
    }

    pub fn params(&self) -> &SimParams {
        &self.params
    }

    pub fn time_secs(&self) -> f64 {
        self.time_base_secs
            + match &self.backend {
                Backend::Gpu(g) => g.time_secs(),
                Backend::Cpu(s) => s.time_secs(),
            }
    }

    pub fn steps(&self) -> u64 {
        self.steps_base
            + match &self.backend {
                Backend::Gpu(g) => g.steps(),
                Backend::Cpu(s) => s.steps(),
            }
    }

    pub fn num_fluid(&self) -> usize {
        match &self.backend {
            Backend::Gpu(g) => g.num_fluid(),
            Backend::Cpu(s) => s.num_fluid(),
        }
    }

    pub fn on_gpu(&self) -> bool {
        matches!(self.backend, Backend::Gpu(_))
    }

    /// Why the CPU runs the steps, when it does.
    pub fn cpu_reason(&self) -> Option<&str> {
        self.cpu_reason.as_deref()
    }

    pub fn adapter(&self) -> Option<String> {
        self.gpu.as_ref().map(|g| g.describe())
    }

    pub fn wall_positions(&self) -> &[Vec2] {
        &self.wall_pos
    }

    /// Fluid positions of the latest measurement (the host's copy), m.
    pub fn fluid_positions(&self) -> &[Vec2] {
        &self.good.pos
    }

    pub fn time_step(&self) -> Option<TimeStepReadout> {
        self.last_time_step
    }

    pub fn max_density_error(&self) -> Option<f32> {
        self.max_density_error
    }

    pub fn steps_per_sec(&self) -> f64 {
        self.throughput.steps_per_sec
    }

    pub fn steps_last_frame(&self) -> u32 {
        self.steps_last_frame
    }

    /// The settings the solver runs with, as the panel shows them.
    pub fn live_settings(&self) -> LiveSettings {
        LiveSettings::from_scene(&self.running_scene, &self.params)
    }

    pub fn reset_settings(&self) -> ResetSettings {
        ResetSettings::from_scene(&self.running_scene)
    }

    /// Fluid particles of the scene file at its dx (for the panel's estimate at another dx).
    pub fn particles_at_dx(&self) -> (usize, f32) {
        (self.num_fluid(), self.running_scene.dx)
    }

    /// Disc radii to draw (fluid, walls), m: half the spacing of each.
    pub fn particle_radii(&self) -> (f32, f32) {
        let dx = self.running_scene.dx;
        let wall = match self.running_scene.boundary.model {
            BoundaryModel::Dynamic | BoundaryModel::Mdbc => 0.5 * dx,
            BoundaryModel::LennardJones => 0.5 * self.running_scene.boundary.spacing_over_dx * dx,
        };
        (0.5 * dx, wall)
    }

    /// The fluid to draw, straight from the GPU solver's buffers (None on the CPU:
    /// draw [`Lab::host_fluid`] instead).
    pub fn gpu_fluid(&self) -> Option<FluidInstances<'_>> {
        match &self.backend {
            Backend::Gpu(g) => Some(FluidInstances {
                pos: g.pos_buffer().buffer(),
                vel: g.vel_buffer().buffer(),
                rho: g.rho_buffer().buffer(),
                count: g.num_fluid() as u32,
            }),
            Backend::Cpu(_) => None,
        }
    }

    /// The CPU solver's fluid (positions, velocities, densities) to upload for drawing.
    pub fn host_fluid(&self) -> Option<(&[Vec2], &[Vec2], &[f32])> {
        match &self.backend {
            Backend::Cpu(s) => Some((&s.fluid.pos, &s.fluid.vel, &s.fluid.rho)),
            Backend::Gpu(_) => None,
        }
    }

    /// The colour range `field` spans in the latest measurement (cached per measurement).
    pub fn auto_color_range(&mut self, field: ColorField) -> Option<ColorRange> {
        if let Some((f, m, r)) = self.range_cache {
            if f == field && m == self.measurement {
                return r;
            }
        }
        let eos = self.params.eos;
        let mut values: Vec<f32> = self.measured_vel.iter().zip(&self.measured_rho).map(|(v, r)| field.value(&eos, *v, *r)).collect();
        let range = ColorRange::auto(&mut values);
        self.range_cache = Some((field, self.measurement, range));
        range
    }

    /// The exact drop's semi-axes (a along x, b along y) and centre now, for drawing.
    pub fn exact_ellipse(&self) -> Option<(f32, f32, Vec2)> {
        let (a, b) = (self.history.last("semi_minor_exact")?, self.history.last("semi_major_exact")?);
        let centre = match self.running_scene.fluid.first()? {
            scene::FluidBlock::Circle { centre, .. } => Vec2::from(*centre),
            _ => return None,
        };
        Some((a as f32, b as f32, centre))
    }

    /// Applies one panel command. Returns true when a new scene (or a reset one) was
    /// built, so the app refits the view and the panel shows the scene's settings.
    pub fn apply(&mut self, command: UiCommand) -> bool {
        match command {
            UiCommand::SetLive(live) => {
                self.set_live(live);
                false
            }
            UiCommand::Reset(on_reset) => {
                let mut scene = self.base_scene.clone();
                self.live_settings().apply_to(&mut scene);
                on_reset.apply_to(&mut scene);
                match scene.validate().map_err(anyhow::Error::from).and_then(|_| self.build(scene, None)) {
                    Ok(()) => {
                        self.blow_up = None;
                        self.message = None;
                        true
                    }
                    Err(e) => {
                        self.message = Some(format!("reset refused: {e:#}"));
                        false
                    }
                }
            }
            UiCommand::LoadScene(source) => self.load(source, &[], None),
            UiCommand::LoadPreset { scene, preset } => match crate::scene::presets::preset(&scene, &preset) {
                Ok(p) => {
                    let sets: Vec<String> = p.sets.iter().map(|s| s.to_string()).collect();
                    let note = format!("preset {}: {}; measured {}", p.name, p.cost, p.error);
                    self.load(scene, &sets, Some(note))
                }
                Err(e) => {
                    self.message = Some(e.to_string());
                    false
                }
            },
            UiCommand::SetPaused(paused) => {
                self.paused = paused;
                if !paused {
                    self.blow_up = None;
                }
                false
            }
            UiCommand::Step => {
                self.paused = true;
                if self.run_frame_steps(1, None) > 0 && self.blow_up.is_none() {
                    self.measure_or_trip();
                }
                false
            }
            UiCommand::SetStepsPerFrame(mode) => {
                self.controller = StepController::new(mode);
                false
            }
            UiCommand::SetGuardBound(bound) => {
                self.guard_bound = bound;
                false
            }
            UiCommand::Screenshot | UiCommand::FitView => false,
        }
    }

    /// Applies live settings to the running solver; a change the GPU solver cannot take
    /// live (XSPH or the time-step mode switched on or off) rebuilds it from its state.
    fn set_live(&mut self, live: LiveSettings) {
        let mut scene = self.running_scene.clone();
        live.apply_to(&mut scene);
        let params = match scene.validate().and_then(|_| SimParams::from_scene(&scene)) {
            Ok(p) => p,
            Err(e) => {
                self.message = Some(format!("setting refused: {e}"));
                return;
            }
        };
        let rebuild = match (&mut self.backend, &self.gpu) {
            (Backend::Cpu(solver), _) => {
                // Same kernel, h and walls: the CPU passes read the new values next step.
                solver.params = params.clone();
                false
            }
            (Backend::Gpu(g), Some(ctx)) => match g.set_params(ctx, &params) {
                Ok(()) => false,
                Err(GpuError::Unsupported { .. }) => true,
                Err(e) => {
                    self.message = Some(format!("setting refused by the GPU solver: {e}"));
                    return;
                }
            },
            (Backend::Gpu(_), None) => unreachable!("a GPU solver always has its context"),
        };
        if rebuild {
            match self.current_state() {
                Ok(state) => {
                    if let Err(e) = self.build(scene, Some(state)) {
                        self.message = Some(format!("rebuilding the GPU solver failed: {e:#}"));
                    }
                    return;
                }
                Err(e) => {
                    self.message = Some(format!("reading the GPU state failed: {e:#}"));
                    return;
                }
            }
        }
        self.params = params;
        self.running_scene = scene;
        self.probes = Probes::new(&self.running_scene, &self.params);
    }

    /// The fluid state now, on the host.
    fn current_state(&self) -> anyhow::Result<Snapshot> {
        let (pos, vel, rho, mass, dynamic_walls) = match (&self.backend, &self.gpu) {
            (Backend::Gpu(g), Some(ctx)) => {
                let (pos, vel, rho, mass) = g.read_fluid(ctx).context("reading the GPU fluid")?;
                let walls = match (g.read_walls(ctx).context("reading the GPU walls")?, &self.wall_template) {
                    (Some((rho, drho)), Some(template)) => {
                        let mut w = template.clone();
                        (w.rho, w.drho) = (rho, drho);
                        Some(w)
                    }
                    _ => None,
                };
                (pos, vel, rho, mass, walls)
            }
            (Backend::Gpu(_), None) => unreachable!("a GPU solver always has its context"),
            (Backend::Cpu(s), _) => {
                let f = &s.fluid;
                (f.pos.clone(), f.vel.clone(), f.rho.clone(), f.mass.clone(), s.dynamic_walls.clone())
            }
        };
        Ok(Snapshot { pos, vel, rho, mass, dynamic_walls, time_secs: self.time_secs(), steps: self.steps(), escaped: 0 })
    }

    /// One frame: the steps the controller allows (unless paused), then every
    /// [`PROBE_EVERY_FRAMES`] frames a measurement (probes, colour range, guard).
    pub fn frame(&mut self) {
        self.steps_last_frame = 0;
        if self.paused {
            self.throughput.add(0);
            return;
        }
        let n = self.controller.batch();
        let budget = self.controller.budget();
        let started = Instant::now();
        let steps = self.run_frame_steps(n, budget.map(|b| started + b));
        self.controller.record(steps, started.elapsed());
        self.frames_since_probe += 1;
        if self.frames_since_probe >= PROBE_EVERY_FRAMES && !self.paused {
            self.measure_or_trip();
        }
    }

    /// Measures the probes and the colour range on the state as it is (no guard):
    /// after driving the solver with [`Lab::advance`] directly.
    pub fn remeasure(&mut self) -> anyhow::Result<()> {
        self.measure_and_guard(false)
    }

    /// A guarded measurement; a failed read-back pauses with its error.
    fn measure_or_trip(&mut self) {
        if let Err(e) = self.measure_and_guard(true) {
            self.trip(format!("measuring the state failed: {e:#}"));
        }
    }

    /// Runs up to `n` steps (the CPU stops early at `deadline`), then checks the
    /// solver's report. Returns the steps run.
    fn run_frame_steps(&mut self, n: u32, deadline: Option<Instant>) -> u64 {
        let report = self.advance(None, n as u64, deadline);
        match report {
            Ok(r) => {
                self.steps_last_frame = r.steps as u32;
                self.throughput.add(r.steps);
                if r.time_step.is_some() {
                    self.last_time_step = r.time_step;
                }
                if let Some(e) = r.max_density_error {
                    self.max_density_error = Some(e);
                    if e > self.guard_bound {
                        self.restore_good(format!(
                            "max |rho/rho0 - 1| reached {:.1} %, past the guard's {:.1} %",
                            100.0 * e,
                            100.0 * self.guard_bound
                        ));
                        return r.steps;
                    }
                }
                r.steps
            }
            Err(why) => {
                // Both solvers leave their state at the last step with finite
                // derivatives; the guard then keeps it or goes back to the last
                // measured good state.
                self.measure_or_trip();
                self.trip(why);
                0
            }
        }
    }

    /// Advances the solver: until the simulated time `until_secs` (landing on it) or
    /// `max_steps` steps, whichever first; the CPU also stops at `deadline`. The one
    /// place the solvers' step functions are called.
    pub fn advance(&mut self, until_secs: Option<f64>, max_steps: u64, deadline: Option<Instant>) -> Result<BatchReport, String> {
        let base = self.time_base_secs;
        match (&mut self.backend, &self.gpu) {
            (Backend::Gpu(g), Some(ctx)) => {
                let until = until_secs.map(|t| t - base);
                let done = g.advance(ctx, until, max_steps).map_err(|e| e.to_string())?;
                let time_step = (done.steps > 0).then(|| gpu_time_step(&done.last));
                Ok(BatchReport { steps: done.steps, time_step, max_density_error: Some(done.last.max_density_error) })
            }
            (Backend::Gpu(_), None) => unreachable!("a GPU solver always has its context"),
            (Backend::Cpu(solver), _) => {
                let mut steps = 0;
                let mut info = None;
                while steps < max_steps {
                    let max_dt = match until_secs {
                        Some(t) => {
                            let left = t - (base + solver.time_secs());
                            if left <= 1e-12 * t.abs().max(1.0) {
                                break;
                            }
                            Some(left)
                        }
                        None => None,
                    };
                    let step = solver.step(max_dt).map_err(|e| e.to_string())?;
                    info = Some(step);
                    steps += 1;
                    if deadline.is_some_and(|d| Instant::now() >= d) {
                        break;
                    }
                }
                let time_step = info.map(|i| TimeStepReadout { cfl_dt_secs: i.cfl.dt, limit: i.cfl.limit, dt_secs: i.dt_secs });
                let rho0 = solver.params.rest_density;
                let max_err = solver.fluid.rho.iter().map(|r| (r / rho0 - 1.0).abs()).fold(0.0f32, f32::max);
                Ok(BatchReport { steps, time_step, max_density_error: Some(max_err) })
            }
        }
    }

    /// Measures the probes on the current state and, with `check`, checks it (finite,
    /// density error within the guard's bound, no new escapes): a sound state becomes
    /// the last good one, an unsound one is replaced by it (and the run pauses).
    fn measure_and_guard(&mut self, check: bool) -> anyhow::Result<()> {
        self.frames_since_probe = 0;
        let state = self.current_state()?;
        let finite = state.pos.iter().chain(&state.vel).all(|v| v.is_finite()) && state.rho.iter().all(|r| r.is_finite());
        let t = state.time_secs;
        // The point probes read the particle walls too, as the headless runs' do.
        let walls = state.dynamic_walls.as_ref().map(|w| WallView { pos: &w.pos, rho: &w.rho, mass: &w.mass });
        let row = self.probes.measure(t, ParticleView { pos: &state.pos, vel: &state.vel, rho: &state.rho, mass: &state.mass }, walls);
        let names = self.probes.names();
        let value = |name: &str| names.iter().position(|n| *n == name).map_or(0.0, |i| row[i]);
        let (density_error, escaped) = (value("max_density_error") as f32, value("escaped") as usize);
        if check {
            let problem = if !finite {
                Some("a particle's position, velocity or density became non-finite".to_string())
            } else if density_error > self.guard_bound {
                Some(format!(
                    "max |rho/rho0 - 1| reached {:.1} %, past the guard's {:.1} %",
                    100.0 * density_error,
                    100.0 * self.guard_bound
                ))
            } else if escaped > self.good.escaped {
                Some(format!("{} fluid particle(s) left the domain", escaped - self.good.escaped))
            } else {
                None
            };
            if let Some(problem) = problem {
                self.restore_good(problem);
                return Ok(());
            }
        }
        self.max_density_error = Some(density_error);
        self.history.push(t, &row);
        self.measured_vel = state.vel.clone();
        self.measured_rho = state.rho.clone();
        self.measurement += 1;
        self.good = Snapshot { escaped, ..state };
        Ok(())
    }

    /// Pauses with `problem` explained (the solver's state is already the last good one).
    fn trip(&mut self, problem: String) {
        self.paused = true;
        self.blow_up = Some(format!("Paused on the last good state (t = {:.6} s): {problem}. {}", self.time_secs(), ADVICE));
    }

    /// Loads `source` with `sets` applied, at t = 0; `note` becomes the message.
    fn load(&mut self, source: String, sets: &[String], note: Option<String>) -> bool {
        match scene::load(&source, sets) {
            Ok(scene) => {
                let old = (self.source.clone(), self.base_scene.clone());
                self.source = source;
                self.base_scene = scene.clone();
                match self.build(scene, None) {
                    Ok(()) => {
                        self.blow_up = None;
                        self.message = note;
                        true
                    }
                    Err(e) => {
                        (self.source, self.base_scene) = old;
                        self.message = Some(format!("cannot build `{}`: {e:#}", self.source));
                        false
                    }
                }
            }
            Err(e) => {
                self.message = Some(format!("cannot load `{source}`: {e}"));
                false
            }
        }
    }

    /// Moves the simulation to another GPU context (a new device after the old one was
    /// lost; None: the CPU), from the last good state, saying why.
    pub fn replace_gpu(&mut self, gpu: Option<GpuContext>, why: String) -> anyhow::Result<()> {
        self.gpu = gpu;
        let good = self.good.clone();
        let scene = self.running_scene.clone();
        self.build(scene, Some(good))?;
        self.history.truncate_after(self.time_secs());
        self.message = Some(why);
        Ok(())
    }

    /// Goes back to the last good snapshot and pauses, saying why.
    fn restore_good(&mut self, problem: String) {
        let good = self.good.clone();
        let scene = self.running_scene.clone();
        if let Err(e) = self.build(scene, Some(good)) {
            self.message = Some(format!("restoring the last good state failed: {e:#}"));
        }
        self.history.truncate_after(self.time_secs());
        self.trip(problem);
    }
}

/// What to try after a blow-up.
pub const ADVICE: &str =
    "Try: a smaller fixed dt, or adaptive dt with a lower Courant number; a larger B (c0); more viscosity (alpha); then Reset or Resume.";

fn gpu_time_step(s: &crate::gpu::time_step::GpuStep) -> TimeStepReadout {
    TimeStepReadout {
        cfl_dt_secs: s.cfl_dt as f64,
        limit: if s.limit == LIMIT_FORCE { DtLimit::Force } else { DtLimit::Acoustic },
        dt_secs: s.dt as f64,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{DensityMode, TimeStepMode};
    use crate::sim::kernel::KernelKind;

    fn cpu_lab(name: &str) -> Lab {
        Lab::new(name, None).expect("lab")
    }

    #[test]
    fn reset_applies_the_pending_settings() {
        let mut lab = cpu_lab("dam-break");
        for _ in 0..3 {
            lab.frame();
        }
        assert!(lab.steps() > 0);
        let mut on_reset = lab.reset_settings();
        on_reset.kernel = KernelKind::CubicSpline;
        on_reset.density_mode = DensityMode::Summation;
        on_reset.dx = 1.0;
        assert!(lab.apply(UiCommand::Reset(on_reset)));
        assert_eq!(lab.params().kernel, KernelKind::CubicSpline);
        assert_eq!(lab.params().density_mode, DensityMode::Summation);
        assert_eq!(lab.scene().dx, 1.0);
        // 20 m x 40 m at dx = 1 m.
        assert_eq!(lab.num_fluid(), 800);
        assert_eq!((lab.steps(), lab.time_secs()), (0, 0.0));
    }

    #[test]
    fn reset_keeps_the_live_settings_and_the_scene_defaults_come_back_on_load() {
        let mut lab = cpu_lab("dam-break");
        let mut live = lab.live_settings();
        live.alpha = 0.42;
        live.c0 = 150.0;
        lab.apply(UiCommand::SetLive(live));
        assert_eq!(lab.params().alpha, 0.42);
        assert_eq!(lab.params().eos.c0, 150.0);
        lab.apply(UiCommand::Reset(lab.reset_settings()));
        assert_eq!(lab.params().alpha, 0.42);
        assert!(lab.apply(UiCommand::LoadScene("dam-break".into())));
        assert_eq!(lab.params().alpha, 0.1);
    }

    #[test]
    fn a_preset_loads_its_measured_settings_and_says_what_they_cost() {
        let mut lab = cpu_lab("dam-break");
        assert!(lab.apply(UiCommand::LoadPreset { scene: "dam-break".into(), preset: "fast".into() }));
        assert_eq!(lab.scene().dx, 1.0);
        assert_eq!(lab.params().courant, 0.4);
        let m = lab.message.clone().expect("the preset's measured cost and error");
        assert!(m.contains("fast") && m.contains("front rms"), "{m}");
        // An unknown preset changes nothing and says why.
        assert!(!lab.apply(UiCommand::LoadPreset { scene: "dam-break".into(), preset: "ultra".into() }));
        assert_eq!(lab.scene().dx, 1.0);
        assert!(lab.message.as_deref().is_some_and(|m| m.contains("--preset")));
    }

    #[test]
    fn live_settings_reach_the_running_solver() {
        let mut lab = cpu_lab("dam-break");
        lab.frame();
        let t = lab.time_secs();
        let mut live = lab.live_settings();
        live.time_mode = TimeStepMode::Fixed;
        live.fixed_dt_secs = 1e-4;
        live.xsph_eps = 0.0;
        lab.apply(UiCommand::SetLive(live));
        assert_eq!(lab.time_secs(), t, "a live change keeps the run going");
        lab.apply(UiCommand::Step);
        assert!(lab.paused);
        assert!((lab.time_secs() - t - 1e-4).abs() < 1e-12);
        assert_eq!(lab.time_step().map(|s| s.dt_secs), Some(1e-4));
    }

    #[test]
    fn the_guard_pauses_on_the_last_good_state_when_the_density_error_passes_its_bound() {
        let mut lab = cpu_lab("dam-break");
        // A fixed dt 30 times the CFL limit of the collapse.
        let mut live = lab.live_settings();
        live.time_mode = TimeStepMode::Fixed;
        live.fixed_dt_secs = 0.05;
        lab.apply(UiCommand::SetLive(live));
        lab.apply(UiCommand::SetStepsPerFrame(StepsPerFrame::Fixed(5)));
        for _ in 0..200 {
            lab.frame();
            if lab.paused {
                break;
            }
        }
        assert!(lab.paused, "the guard tripped");
        let why = lab.blow_up.clone().expect("a reason");
        assert!(why.contains("last good state") && why.contains("Try:"), "{why}");
        let (pos, vel, rho) = lab.host_fluid().expect("CPU");
        assert!(pos.iter().chain(vel).all(|v| v.is_finite()) && rho.iter().all(|r| r.is_finite()));
        let err = lab.max_density_error().expect("measured");
        assert!(err <= DEFAULT_GUARD_BOUND, "the state shown is within the bound: {err}");
    }

    #[test]
    fn the_controller_fits_the_budget_within_a_factor_of_two_per_frame() {
        let mut c = StepController::new(StepsPerFrame::Budget { millis: 10.0 });
        assert_eq!(c.batch(), 1);
        c.record(1, Duration::from_micros(100));
        assert_eq!(c.batch(), 2);
        for _ in 0..20 {
            let n = c.batch() as u64;
            c.record(n, Duration::from_micros(100 * n));
        }
        assert_eq!(c.batch(), 100);
        c.record(100, Duration::from_millis(100));
        assert_eq!(c.batch(), 50);
        let fixed = StepController::new(StepsPerFrame::Fixed(7));
        assert_eq!(fixed.batch(), 7);
    }

    #[test]
    fn probes_are_recorded_every_few_frames() {
        let mut lab = cpu_lab("drop");
        lab.apply(UiCommand::SetStepsPerFrame(StepsPerFrame::Fixed(2)));
        let rows0 = lab.history.rows.len();
        for _ in 0..(2 * PROBE_EVERY_FRAMES) {
            lab.frame();
        }
        assert_eq!(lab.history.rows.len(), rows0 + 2);
        let (a, b, centre) = lab.exact_ellipse().expect("drop");
        assert!(a < 1.0 && b > 1.0 && centre == Vec2::ZERO, "{a} {b}");
        assert!(lab.auto_color_range(ColorField::Pressure).is_some());
    }
}
