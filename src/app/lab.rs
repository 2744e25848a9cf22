//! The simulation behind the window, with no window: which solver runs (the faster
//! by measurement, or the one asked for; `stepper::choose`), applying the panel's [`UiCommand`]s, how many
//! steps a frame runs, the probes and the blow-up guard. `sphlab render` and the unit
//! tests drive it directly.

use super::pinned::{self, PinnedProbes, MAX_PINNED};
use crate::gpu::GpuContext;
use crate::probe::{ParticleView, Probes};
use crate::render::{ColorField, ColorRange, FluidInstances};
use crate::scene::flow::Emitter;
use crate::scene::{self, BoundaryModel, Scene, TimeStepMode};
use crate::sim::dynamic_boundary::Drive;
use crate::sim::flow::FlowSchedule;
use crate::sim::{SimParams, Solver};
use crate::stepper::{self, Backend, SavedState, SolverChoice, SolverKind, SolverRates, Stepper};
use crate::ui::plots::ProbeHistory;
use crate::ui::{LiveSettings, ResetSettings, StepsPerFrame, TimeStepReadout, UiCommand, DEFAULT_GUARD_BOUND};
use glam::Vec2;
use std::time::{Duration, Instant};

/// Frames between probe measurements while running. Each reads the GPU solver's
/// particles back to the host (the drawing never does), so not every frame: at 60
/// frames/s this is 12 plot rows a second.
pub const PROBE_EVERY_FRAMES: u32 = 5;

/// A state to go back to when the guard trips: the fluid as measured and found sound.
#[derive(Clone, Default)]
struct Good {
    state: SavedState,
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

/// Decides how many steps the next frame runs (simulation time is not
/// frame time): a fixed count, or as many as fit a time budget, adapted from the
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
    stepper: Stepper,
    /// The GPU device a GPU solver runs on (None: the CPU solver only).
    gpu: Option<GpuContext>,
    /// The solver asked for (the panel's choice, `--solver`).
    requested: Backend,
    /// The solver running, why, and the rates measured at the last load or reset.
    choice: SolverChoice,
    probes: Probes,
    pub history: ProbeHistory,
    /// The probes pinned with the pointer (or a script), read at each measurement.
    pub pinned: PinnedProbes,
    /// The last state found sound.
    good: Good,
    pub paused: bool,
    /// Why the guard paused, and what to try.
    pub blow_up: Option<String>,
    /// The last message for the user.
    pub message: Option<String>,
    guard_bound: f32,
    pub controller: StepController,
    frames_since_probe: u32,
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
    /// The pour tool's emitter (the stepper's index) and where it stands, while poured.
    pouring: Option<(usize, Vec2)>,
    /// The obstacle the drag tool holds, while held.
    drag: Option<Drag>,
}

/// The drag tool's hold on an obstacle: which, the pointer's point in the obstacle's
/// scene frame, and where the pointer is now (m).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Drag {
    obstacle: usize,
    anchor: Vec2,
    target: Vec2,
}

/// How fast a dragged obstacle closes on the pointer: the simulated time it takes to
/// cover the distance (s), at most c0/10 (eq 37: the flow speed the sound speed is
/// sized for).
const DRAG_RESPONSE_SECS: f64 = 0.05;

impl Lab {
    /// Loads a scene (a built-in name or a path) and builds the solver `requested`
    /// names (auto: the faster on this scene, timed for at most 0.5 s; a GPU solver
    /// needs `gpu`).
    pub fn new(source: &str, gpu: Option<GpuContext>, requested: Backend) -> anyhow::Result<Self> {
        let scene = scene::load(source, &[])?;
        Self::with_scene(source, scene, gpu, requested)
    }

    /// As [`Lab::new`], for a scene already loaded (with `--set` overrides).
    pub fn with_scene(source: &str, scene: Scene, gpu: Option<GpuContext>, requested: Backend) -> anyhow::Result<Self> {
        let params = SimParams::from_scene(&scene)?;
        // A particle-free stand-in until `build` makes the real one.
        let solver = Solver::from_parts(params.clone(), Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
        let probes = Probes::new(&scene, &params);
        let mut lab = Self {
            source: source.to_string(),
            base_scene: scene.clone(),
            running_scene: scene.clone(),
            history: ProbeHistory::for_probes(scene.case, &probes),
            probes,
            pinned: PinnedProbes::default(),
            params,
            stepper: Stepper::cpu(solver),
            gpu,
            requested,
            choice: SolverChoice { requested, kind: SolverKind::Cpu, reason: String::new(), rates: SolverRates::default() },
            good: Good::default(),
            paused: false,
            blow_up: None,
            message: None,
            guard_bound: DEFAULT_GUARD_BOUND,
            controller: StepController::new(StepsPerFrame::default()),
            frames_since_probe: 0,
            max_density_error: None,
            measured_vel: Vec::new(),
            measured_rho: Vec::new(),
            measurement: 0,
            range_cache: None,
            throughput: Throughput::new(),
            steps_last_frame: 0,
            generation: 0,
            pouring: None,
            drag: None,
        };
        lab.build(scene)?;
        Ok(lab)
    }

    /// (Re)builds the solver for `scene` at its initial state, choosing the solver as
    /// asked (auto: timed on this scene).
    fn build(&mut self, scene: Scene) -> anyhow::Result<()> {
        let params = SimParams::from_scene(&scene)?;
        let solver = Solver::new(&scene)?;
        let flows = FlowSchedule::new(&scene, solver.num_fluid(), solver.fluid.total_mass());
        let (stepper, choice) = choose_solver(solver, self.requested, self.gpu.as_ref())?;
        self.stepper = stepper;
        self.stepper.set_flows(flows)?;
        self.pouring = None;
        self.drag = None;
        self.choice = choice;
        self.probes = Probes::new(&scene, &params);
        self.params = params;
        self.running_scene = scene;
        self.generation += 1;
        self.history = ProbeHistory::for_probes(self.running_scene.case, &self.probes);
        // The probes stay where they are pinned; their readings start again at t = 0.
        self.pinned.clear_rows();
        self.good = Good::default();
        // A fresh state is the last good one by definition.
        self.measure_and_guard(false)?;
        Ok(())
    }

    /// Hands the run to the solver `requested` names, from the state now (auto times
    /// both on it first).
    pub fn set_solver(&mut self, requested: Backend) -> anyhow::Result<()> {
        let solver = self.stepper.state()?.clone();
        let flows = self.stepper.flows().cloned();
        let pointer = solver.params.pointer;
        let old_rates = self.choice.rates;
        let (mut stepper, mut choice) = choose_solver(solver, requested, self.gpu.as_ref())?;
        // The inflow and outflow, their books and the push/pull tool go on as they were.
        stepper.set_flows(flows)?;
        stepper.set_pointer(pointer)?;
        if choice.rates == SolverRates::default() {
            // An explicit choice measures nothing: the last measurement still stands.
            choice.rates = old_rates;
        }
        self.requested = requested;
        self.stepper = stepper;
        self.choice = choice;
        self.generation += 1;
        Ok(())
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
        self.stepper.time_secs()
    }

    pub fn steps(&self) -> u64 {
        self.stepper.steps()
    }

    /// The state now, read back from the GPU where it runs (tests and tools).
    pub fn state_now(&mut self) -> anyhow::Result<&Solver> {
        Ok(self.stepper.state()?)
    }

    /// The inflow and outflow's books (the scene's emitters and sinks, the pour and
    /// erase tools), once there are any.
    pub fn ledger(&self) -> Option<&crate::sim::flow::Ledger> {
        self.stepper.ledger()
    }

    pub fn num_fluid(&self) -> usize {
        self.stepper.num_fluid()
    }

    pub fn on_gpu(&self) -> bool {
        self.stepper.kind() == SolverKind::Gpu
    }

    /// The solver running, why, and each solver's measured rate.
    pub fn solver_choice(&self) -> &SolverChoice {
        &self.choice
    }

    /// The solver asked for (auto, cpu or gpu).
    pub fn requested_solver(&self) -> Backend {
        self.requested
    }

    /// Why the CPU runs the steps, when it does.
    pub fn cpu_reason(&self) -> Option<&str> {
        (!self.on_gpu()).then_some(self.choice.reason.as_str())
    }

    /// The GPU adapter the app has (the solver may run on the CPU).
    pub fn adapter(&self) -> Option<String> {
        self.gpu.as_ref().map(|g| g.describe())
    }

    /// Wall particle positions (LJ or dynamic) now, for drawing, m: the solver's own
    /// (the host's copy on the GPU, where the stepper places moving obstacles too).
    pub fn wall_positions(&self) -> &[Vec2] {
        let host = self.stepper.host();
        match (&host.walls, &host.dynamic_walls) {
            (_, Some(d)) => &d.pos,
            (Some(w), None) => &w.pos,
            (None, None) => &[],
        }
    }

    /// Changes whenever the walls to draw change: a rebuilt solver, or a step while an
    /// obstacle moves (the app uploads them again).
    pub fn walls_key(&self) -> (u64, u64) {
        let moving = self.stepper.host().dynamic_walls.as_ref().is_some_and(|w| w.moving());
        (self.generation, if moving { self.stepper.steps() } else { 0 })
    }

    /// Fluid positions of the latest measurement (the host's copy), m.
    pub fn fluid_positions(&self) -> &[Vec2] {
        &self.good.state.pos
    }

    pub fn time_step(&self) -> Option<TimeStepReadout> {
        self.stepper.time_step()
    }

    /// The state of the latest measurement (what the probes and plots read), on the host.
    pub fn measured_state(&self) -> &SavedState {
        &self.good.state
    }

    /// The walls' push on each particle of [`Lab::measured_state`] (None without
    /// walls): what the wall-face gauges read.
    pub fn measured_push(&self) -> Option<&[glam::Vec2]> {
        crate::probe::recorded_push(&self.good.state.wall_push)
    }

    /// The density error bound of the blow-up guard.
    pub fn guard_bound(&self) -> f32 {
        self.guard_bound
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

    /// The fluid particles and the expected real-time factor (simulated seconds per
    /// wall second) at another dx, before a reset: the count scales as 1/dx^2 (the
    /// fluid fills an area), the adaptive step as dx (h / c0 and sqrt(h / a) both
    /// shrink with h), and the rate in particle-steps/s is the one measured now (the
    /// running solver's, else the choice's). None before any rate is known.
    pub fn expected_at_dx(&self, dx: f32) -> (usize, Option<f64>) {
        let (n, dx0) = (self.num_fluid() as f64, self.running_scene.dx as f64);
        let ratio = dx as f64 / dx0;
        let count = n / (ratio * ratio);
        let rate = Some(self.throughput.steps_per_sec * n).filter(|r| *r > 0.0).or(self.choice.rates.of(self.stepper.kind()));
        let dt = match self.params.time_step {
            TimeStepMode::Fixed => self.params.fixed_dt,
            TimeStepMode::Adaptive => self.time_step().map(|t| t.dt_secs * ratio),
        };
        let factor = match (rate, dt) {
            (Some(rate), Some(dt)) if count >= 1.0 => Some(rate / count * dt),
            _ => None,
        };
        (count.round() as usize, factor)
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
        let (_, g) = self.stepper.gpu_solver()?;
        Some(FluidInstances {
            pos: g.pos_buffer().buffer(),
            vel: g.vel_buffer().buffer(),
            rho: g.rho_buffer().buffer(),
            count: g.num_fluid() as u32,
        })
    }

    /// The CPU solver's fluid (positions, velocities, densities) to upload for drawing.
    pub fn host_fluid(&self) -> Option<(&[Vec2], &[Vec2], &[f32])> {
        let s = self.stepper.cpu_solver()?;
        Some((&s.fluid.pos, &s.fluid.vel, &s.fluid.rho))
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
            UiCommand::Reset(on_reset) => self.reset(on_reset),
            UiCommand::LoadScene(source) => self.load(source, &[], None),
            UiCommand::LoadPreset { scene, preset } => self.load_preset(scene, &preset),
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
            UiCommand::SetSolver(requested) => {
                if let Err(e) = self.set_solver(requested) {
                    self.message = Some(format!("switching the solver failed: {e:#}"));
                }
                false
            }
            UiCommand::PinProbe(at) => {
                self.pin_probe(at);
                false
            }
            UiCommand::RemoveProbe(id) => {
                if !self.pinned.remove(id) {
                    self.message = Some(format!("no probe #{id} to remove"));
                }
                false
            }
            UiCommand::ClearProbes => {
                self.pinned.clear();
                false
            }
            UiCommand::ExportProbes(path) => {
                self.export_probes(path.unwrap_or_else(|| pinned::default_export_path(&self.source)));
                false
            }
            UiCommand::HoldPointer(pointer) => {
                if let Err(e) = self.stepper.set_pointer(pointer) {
                    self.message = Some(format!("push/pull: {e}"));
                }
                false
            }
            UiCommand::Pour(pour) => {
                self.pour(pour);
                false
            }
            UiCommand::Drag(at) => {
                self.drag(at);
                false
            }
            UiCommand::Erase { centre, radius } => {
                self.erase(centre, radius);
                false
            }
            UiCommand::Screenshot(_) | UiCommand::FitView => false,
        }
    }

    /// Rebuilds the scene from its file with the live settings and `on_reset`; true when built.
    fn reset(&mut self, on_reset: ResetSettings) -> bool {
        let mut scene = self.base_scene.clone();
        self.live_settings().apply_to(&mut scene);
        on_reset.apply_to(&mut scene);
        match scene.validate().map_err(anyhow::Error::from).and_then(|_| self.build(scene)) {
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

    /// Loads a built-in scene with one of its measured presets, noting what it costs; true when loaded.
    fn load_preset(&mut self, scene: String, preset: &str) -> bool {
        match crate::scene::presets::preset(&scene, preset) {
            Ok(p) => {
                let sets: Vec<String> = p.sets.iter().map(|s| s.to_string()).collect();
                let note = format!("preset {}: {}; measured {}", p.name, p.cost, p.error);
                self.load(scene, &sets, Some(note))
            }
            Err(e) => {
                self.message = Some(e.to_string());
                false
            }
        }
    }

    /// Removes the fluid within `radius` m of `centre` (the erase tool), saying why when it cannot.
    fn erase(&mut self, centre: Vec2, radius: f32) {
        match self.stepper.erase(&self.running_scene, centre, radius) {
            Ok(0) => {}
            Ok(_) => self.measured_state_changed(),
            Err(e) => self.message = Some(format!("erase: {e}")),
        }
    }

    /// Starts, moves or stops the pour tool's emitter. It moves by stopping and
    /// starting again once the pointer is a spacing away. A pour whose segment leaves
    /// the region or enters an obstacle is refused, saying why.
    fn pour(&mut self, pour: Option<crate::ui::tools::Pour>) {
        let dx = self.running_scene.dx;
        if let (Some(p), Some((index, at))) = (pour, self.pouring) {
            // Dragged: the emitter moves, its rows keep their cadence.
            if p.at.distance(at) >= dx && self.pour_blocked(&p.emitter(dx)).is_none() {
                self.stepper.move_pour(index, p.at);
                self.pouring = Some((index, p.at));
            }
            return;
        }
        if let Some((index, _)) = self.pouring.take() {
            self.stepper.stop_pour(index);
        }
        let Some(p) = pour else { return };
        let emitter = p.emitter(dx);
        if let Some(why) = self.pour_blocked(&emitter) {
            self.message = Some(format!("pour at ({:.3}, {:.3}) m refused: {why}", p.at.x, p.at.y));
            return;
        }
        match self.stepper.start_pour(&self.running_scene, emitter) {
            Ok(index) => {
                self.pouring = Some((index, p.at));
                self.measured_state_changed();
            }
            Err(e) => self.message = Some(format!("pour: {e}")),
        }
    }

    /// Why the pour tool's `emitter` cannot work (its segment leaves the region or
    /// enters an obstacle), or None.
    fn pour_blocked(&self, emitter: &Emitter) -> Option<String> {
        let (lo, hi) = (self.params.region_min, self.params.region_max);
        emitter.row_positions(self.running_scene.dx).find_map(|q| {
            if !(q.cmpge(lo).all() && q.cmple(hi).all()) {
                Some("it leaves the tank".to_string())
            } else {
                self.obstacle_at(q).map(|k| format!("it enters obstacle.{k}"))
            }
        })
    }

    /// The obstacle covering the world point `q` (m) where it stands now, if any.
    pub fn obstacle_at(&self, q: Vec2) -> Option<usize> {
        self.running_scene.obstacle.iter().enumerate().position(|(k, o)| o.contains(q - self.stepper.obstacle_offset(k)))
    }

    /// The drag tool: grabs the obstacle under `at` (m), moves its target, or with None
    /// lets go (the obstacle stands where it is), on either solver.
    fn drag(&mut self, at: Option<Vec2>) {
        let Some(at) = at else {
            if let Some(d) = self.drag.take() {
                let now = self.time_secs();
                let offset = self.stepper.obstacle_offset(d.obstacle);
                if let Err(e) = self.stepper.drive_obstacle(d.obstacle, Some(Drive::standing(now, offset))) {
                    self.message = Some(format!("drag: {e}"));
                }
            }
            return;
        };
        if let Some(d) = self.drag.as_mut() {
            d.target = at;
            return;
        }
        let Some(k) = self.obstacle_at(at) else {
            self.message = Some(format!("nothing to drag at ({:.3}, {:.3}) m: no obstacle there", at.x, at.y));
            return;
        };
        let held = &self.running_scene.obstacle[k];
        if self.running_scene.obstacle.iter().enumerate().any(|(j, o)| j != k && held.bounds_overlap(o)) {
            self.message = Some(format!("obstacle.{k} overlaps another obstacle: their shared wall particles cannot move apart"));
            return;
        }
        let offset = self.stepper.obstacle_offset(k);
        self.drag = Some(Drag { obstacle: k, anchor: at - offset, target: at });
    }

    /// Each frame while an obstacle is dragged: its velocity towards the pointer,
    /// covering the distance in [`DRAG_RESPONSE_SECS`] at up to c0/10, for as long as
    /// it takes to get there (so it never passes the pointer or leaves the tank).
    fn steer_drag(&mut self) {
        let Some(d) = self.drag else { return };
        let Some(tank) = &self.running_scene.tank else { return };
        let (lo, hi) = self.running_scene.obstacle[d.obstacle].bounds();
        // The offsets that keep the obstacle inside the tank.
        let (min_offset, max_offset) = (Vec2::from(tank.min) - lo, Vec2::from(tank.max) - hi);
        let target = (d.target - d.anchor).clamp(min_offset, max_offset);
        let now = self.time_secs();
        let offset = self.stepper.obstacle_offset(d.obstacle);
        let gap = target - offset;
        let distance = gap.length() as f64;
        let cap = 0.1 * self.params.eos.c0 as f64;
        let speed = (distance / DRAG_RESPONSE_SECS).min(cap);
        let drive = if distance < 1e-6 || speed <= 0.0 {
            Drive::standing(now, offset)
        } else {
            Drive { since: now, offset, velocity: gap / distance as f32 * speed as f32, duration: distance / speed }
        };
        if let Err(e) = self.stepper.drive_obstacle(d.obstacle, Some(drive)) {
            self.message = Some(format!("drag: {e}"));
            self.drag = None;
        }
    }

    /// The particle set changed between steps (pour, erase): what was measured of the
    /// old one is stale.
    fn measured_state_changed(&mut self) {
        self.frames_since_probe = u32::MAX / 2;
    }

    /// Pins a probe at `at` (m), inside the domain, and reads it at once on the state now.
    fn pin_probe(&mut self, at: Vec2) {
        let (lo, hi) = (self.params.region_min, self.params.region_max);
        let inside = at.is_finite() && at.cmpge(lo).all() && at.cmple(hi).all();
        if !inside {
            self.message =
                Some(format!("probe at ({}, {}) m refused: outside the domain [{}, {}]..[{}, {}] m", at.x, at.y, lo.x, lo.y, hi.x, hi.y));
        } else if self.pinned.len() >= MAX_PINNED {
            self.message = Some(format!("probe refused: {MAX_PINNED} are pinned already (remove one first)"));
        } else if self.pinned.probes.iter().any(|p| p.at == at) {
            // A double-click pins once.
        } else {
            self.pinned.pin(at);
            self.measure_or_trip();
        }
    }

    /// Writes the pinned probes' readings, to the state now, as CSV to `path`, saying
    /// where (and printing it).
    fn export_probes(&mut self, path: std::path::PathBuf) {
        if !self.pinned.is_empty() && self.good.state.time_secs < self.time_secs() {
            // The file ends with what the probes read now.
            self.measure_or_trip();
        }
        self.message = Some(match self.pinned.write_csv(&path) {
            Ok(rows) => {
                println!("wrote {} ({rows} rows of {} probes)", path.display(), self.pinned.len());
                format!("probes exported: {} ({rows} rows)", path.display())
            }
            Err(e) => {
                eprintln!("cannot write {}: {e}", path.display());
                format!("cannot write {}: {e}", path.display())
            }
        });
    }

    /// Applies live settings to the running solver (a GPU solver that cannot take a
    /// change in place is rebuilt from its state by the stepper).
    fn set_live(&mut self, live: LiveSettings) {
        let mut scene = self.running_scene.clone();
        live.apply_to(&mut scene);
        let mut params = match scene.validate().and_then(|_| SimParams::from_scene(&scene)) {
            Ok(p) => p,
            Err(e) => {
                self.message = Some(format!("setting refused: {e}"));
                return;
            }
        };
        // A push or pull held (a script's, until its release) stays held.
        params.pointer = self.stepper.params().pointer;
        if let Err(e) = self.stepper.set_params(params.clone()) {
            self.message = Some(format!("setting refused by the {} solver: {e}", self.stepper.kind().name()));
            return;
        }
        self.params = params;
        self.running_scene = scene;
        self.probes = Probes::new(&self.running_scene, &self.params);
    }

    /// One frame: the steps the controller allows (unless paused), then every
    /// [`PROBE_EVERY_FRAMES`] frames a measurement (probes, colour range, guard).
    pub fn frame(&mut self) {
        self.steps_last_frame = 0;
        if self.paused {
            self.throughput.add(0);
            return;
        }
        self.steer_drag();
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
    /// `max_steps` steps, whichever first; the CPU also stops at `deadline`.
    pub fn advance(&mut self, until_secs: Option<f64>, max_steps: u64, deadline: Option<Instant>) -> Result<BatchReport, String> {
        let done = self.stepper.advance(until_secs, max_steps, deadline).map_err(|e| e.to_string())?;
        let time_step = (done.steps > 0).then(|| self.stepper.time_step()).flatten();
        Ok(BatchReport { steps: done.steps, time_step, max_density_error: Some(done.max_density_error) })
    }

    /// Measures the probes on the current state and, with `check`, checks it (finite,
    /// density error within the guard's bound, no new escapes): a sound state becomes
    /// the last good one, an unsound one is replaced by it (and the run pauses).
    fn measure_and_guard(&mut self, check: bool) -> anyhow::Result<()> {
        self.frames_since_probe = 0;
        let state = self.stepper.save()?;
        let finite = state.pos.iter().chain(&state.vel).all(|v| v.is_finite()) && state.rho.iter().all(|r| r.is_finite());
        let t = state.time_secs;
        // The wall-face gauges read the walls' push, as the headless runs' do (`save`
        // read it with the state).
        let push = crate::probe::recorded_push(&state.wall_push);
        let row = self.probes.measure(t, ParticleView { pos: &state.pos, vel: &state.vel, rho: &state.rho, mass: &state.mass }, push);
        let names = self.probes.names();
        let value = |name: &str| names.iter().position(|n| *n == name).map_or(0.0, |i| row[i]);
        let escaped = value("escaped") as usize;
        // What the solvers' guards bound: compression only in summation mode, where a
        // free surface's density deficit is no blow-up.
        let density_error = stepper::guard_density_error(&self.params, &state.rho);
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
        let view = ParticleView { pos: &state.pos, vel: &state.vel, rho: &state.rho, mass: &state.mass };
        self.pinned.measure(t, &self.params, &self.probes.points.solids, view, push);
        self.measured_vel = state.vel.clone();
        self.measured_rho = state.rho.clone();
        self.measurement += 1;
        self.good = Good { state, escaped };
        Ok(())
    }

    /// Pauses with `problem` explained (the solver's state is already the last good one).
    fn trip(&mut self, problem: String) {
        self.paused = true;
        self.blow_up = Some(format!("Paused on the last good state (t = {:.6} s): {problem}. {}", self.time_secs(), advice(&self.params)));
    }

    /// Loads `source` with `sets` applied, at t = 0; `note` becomes the message.
    fn load(&mut self, source: String, sets: &[String], note: Option<String>) -> bool {
        match scene::load(&source, sets) {
            Ok(scene) => {
                let old = (self.source.clone(), self.base_scene.clone());
                if source != self.source {
                    // Another scene: its domain is another one.
                    self.pinned.clear();
                }
                self.source = source;
                self.base_scene = scene.clone();
                match self.build(scene) {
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
        // The old device is gone: its state cannot be read, the last good one can.
        let kind = if self.gpu.is_some() { self.stepper.kind() } else { SolverKind::Cpu };
        self.stepper = Stepper::new(Solver::new(&self.running_scene)?, kind, self.gpu.as_ref())?;
        self.stepper.restore(&self.good.state)?;
        self.pouring = None;
        self.drag = None;
        self.choice.kind = kind;
        self.generation += 1;
        self.history.truncate_after(self.time_secs());
        self.pinned.truncate_after(self.time_secs());
        self.message = Some(why);
        Ok(())
    }

    /// Goes back to the last good state and pauses, saying why.
    fn restore_good(&mut self, problem: String) {
        // The pour in progress went with the state (its books too): a held pour starts again.
        self.pouring = None;
        if let Err(e) = self.stepper.restore(&self.good.state) {
            self.message = Some(format!("restoring the last good state failed: {e:#}"));
        }
        self.history.truncate_after(self.time_secs());
        self.pinned.truncate_after(self.time_secs());
        self.trip(problem);
    }
}

/// The stepper `requested` names on `solver`: an explicit GPU request the GPU cannot
/// take (too many particles, no adapter) leaves the CPU, saying why.
fn choose_solver(solver: Solver, requested: Backend, gpu: Option<&GpuContext>) -> anyhow::Result<(Stepper, SolverChoice)> {
    match requested {
        Backend::Gpu => {
            let fallback = solver.clone();
            match stepper::choose(solver, requested, gpu) {
                Ok(c) => Ok(c),
                Err(e) => match e.gpu_failure() {
                    Some(why) => {
                        let reason = format!("the GPU solver cannot run this scene ({why}): the CPU solver runs it");
                        Ok((
                            Stepper::cpu(fallback),
                            SolverChoice { requested, kind: SolverKind::Cpu, reason, rates: SolverRates::default() },
                        ))
                    }
                    None => Err(e.into()),
                },
            }
        }
        _ => Ok(stepper::choose(solver, requested, gpu)?),
    }
}

/// What to try after a blow-up.
pub const ADVICE: &str =
    "Try: a smaller fixed dt, or adaptive dt with a lower Courant number; a larger B (c0); more viscosity (alpha); then Reset or Resume.";

/// What to try after a blow-up in summation mode with the plain sum: a support the free
/// surface cuts sums low, which the plain sum reads as tension that pulls the surface
/// into clumps.
pub const PLAIN_SUMMATION_ADVICE: &str = "Summation density reads a free surface's cut support as a density deficit (tension): \
    set density.free_surface = true (rho = max(sum m W, rho0)) or use the continuity equation (density.mode = \"continuity\"); \
    then Reset or Resume.";

/// What to try after a blow-up with the free-surface summation: its density follows
/// the particles' disorder, which a stiff EOS turns into pressure noise.
pub const SUMMATION_ADVICE: &str = "Summation density follows the particles' disorder, and a stiff EOS turns that into \
    pressure noise: use the continuity equation (density.mode = \"continuity\"), or a smaller dt; then Reset or Resume.";

/// The advice for a blow-up under `params`.
pub fn advice(params: &SimParams) -> &'static str {
    match (params.density_mode, params.free_surface_summation) {
        (crate::scene::DensityMode::Summation, false) => PLAIN_SUMMATION_ADVICE,
        (crate::scene::DensityMode::Summation, true) => SUMMATION_ADVICE,
        (crate::scene::DensityMode::Continuity, _) => ADVICE,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{DensityMode, TimeStepMode};
    use crate::sim::kernel::KernelKind;

    fn cpu_lab(name: &str) -> Lab {
        Lab::new(name, None, Backend::Auto).expect("lab")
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
    fn the_shifting_slider_reaches_the_solver_and_is_refused_by_name_with_lj_walls() {
        let mut lab = cpu_lab("dam-break");
        lab.frame();
        let mut live = lab.live_settings();
        live.shifting = 2.0;
        lab.apply(UiCommand::SetLive(live));
        assert_eq!(lab.params().shifting.map(|s| s.coefficient), Some(2.0));
        lab.apply(UiCommand::Step);
        assert_eq!(lab.stepper.host().fluid.xsph.len(), lab.stepper.host().fluid.len(), "the drift carries the shift");
        // Lennard-Jones walls are lines: shifting there is refused, the run unchanged.
        assert!(lab.apply(UiCommand::LoadPreset { scene: "dam-break".into(), preset: "seed".into() }));
        let mut live = lab.live_settings();
        live.shifting = 2.0;
        lab.apply(UiCommand::SetLive(live));
        assert!(lab.params().shifting.is_none());
        assert!(lab.message.as_deref().is_some_and(|m| m.contains("shifting.coefficient")), "{:?}", lab.message);
    }

    #[test]
    fn the_transport_velocity_checkbox_reaches_the_solver() {
        let mut lab = cpu_lab("dam-break-square");
        lab.frame();
        assert!(crate::sim::transport_continuity(lab.params()), "the square column's XSPH reads v + dv by default");
        let mut live = lab.live_settings();
        live.transport_velocity = false;
        lab.apply(UiCommand::SetLive(live));
        assert!(!lab.params().transport_velocity && !crate::sim::transport_continuity(lab.params()));
        lab.apply(UiCommand::Step);
        assert!(lab.live_settings().xsph_eps > 0.0 && !lab.live_settings().transport_velocity);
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
    fn the_guard_in_summation_mode_reads_compression_only_as_the_solvers_do() {
        // A plain summation-mode drop's free surface has rho < rho0 (a truncated kernel sum,
        // 25 % below rest after the first step): no compression, no blow-up, as both
        // solvers' guards see it. Its compression peaks near 11 % early on.
        let scene =
            scene::load("drop", &["density.mode=\"summation\"".to_string(), "density.free_surface=false".to_string()]).expect("scene");
        let mut lab = Lab::with_scene("drop", scene, None, Backend::Cpu).expect("lab");
        lab.apply(UiCommand::SetGuardBound(0.2));
        // One step, then a guarded measurement.
        lab.apply(UiCommand::Step);
        assert!(lab.blow_up.is_none(), "{:?}", lab.blow_up);
        assert_eq!(lab.steps(), 1);
        let rho0 = lab.params().eos.rest_density;
        let deficit = lab.measured_rho.iter().map(|r| 1.0 - r / rho0).fold(0.0f32, f32::max);
        assert!(deficit > 0.2, "the surface deficit, past the bound, this test is about: {deficit}");
        assert!(lab.max_density_error().is_some_and(|e| e < 0.2), "{:?}", lab.max_density_error());
    }

    #[test]
    fn the_expected_real_time_factor_scales_with_the_particle_count_and_the_step() {
        let mut lab = cpu_lab("dam-break");
        lab.apply(UiCommand::SetStepsPerFrame(StepsPerFrame::Fixed(20)));
        let started = Instant::now();
        while started.elapsed() < Duration::from_millis(700) {
            lab.frame();
        }
        let n = lab.num_fluid();
        let (same, f1) = lab.expected_at_dx(lab.scene().dx);
        assert_eq!(same, n);
        let f1 = f1.expect("a rate and a dt are known");
        let rate = lab.steps_per_sec() * n as f64;
        let dt = lab.time_step().expect("dt").dt_secs;
        assert!((f1 - rate / n as f64 * dt).abs() <= 1e-9 * f1, "{f1}");
        // Half the dx: four times the particles, half the step: an eighth of the speed.
        let (quad, f2) = lab.expected_at_dx(0.5 * lab.scene().dx);
        assert_eq!(quad, 4 * n);
        assert!((f2.expect("known") / f1 - 0.125).abs() < 1e-9);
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
