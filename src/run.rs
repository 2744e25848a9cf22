//! Headless runs: step a scene to an end time (or a step count), write a probe row at
//! every output time, and summarise the run's errors against its reference.
//!
//! Outputs (the command-line contract, docs/cli.md, "Outputs"): `DIR/probes.csv` (header
//! `t,<probe>,...`, one row per output time, flushed row by row), `DIR/summary.json`
//! (written to a temporary file and renamed, so it is never half written) and, with
//! snapshots on, `DIR/snapshots.pvd` + `DIR/snapshots/*.vtu`.

use crate::probe::{ParticleView, Probes};
use crate::scene::Scene;
use crate::sim::flow::FlowSchedule;
use crate::sim::{SimError, Solver};
use crate::stepper::{SolverChoice, SolverKind, SolverRates, StepError, Stepper};
use crate::vtk::{SnapshotData, SnapshotSeries};
use serde::Serialize;
use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

pub use crate::stepper::Backend;

#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    pub backend: Backend,
    /// Stop at this simulated time, s (default: the scene's `time.end`, unless `steps` is given).
    pub end_secs: Option<f64>,
    /// Stop after this many steps.
    pub steps: Option<u64>,
    /// Interval between probe rows, s (default: the scene's `time.output_every`).
    pub every_secs: Option<f64>,
    /// Where to write outputs; None runs in memory only (tests).
    pub out_dir: Option<PathBuf>,
    /// Replace the outputs of an earlier run in `out_dir`.
    pub force: bool,
    /// Interval between VTK snapshots, s; None writes none.
    pub snapshot_every_secs: Option<f64>,
    /// Draw a progress bar on stderr (the CLI sets it when stderr is a terminal).
    pub progress: bool,
    /// The sweep's bars, under which the run's bar is drawn.
    pub progress_parent: Option<indicatif::MultiProgress>,
}

#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error(transparent)]
    Scene(#[from] crate::scene::SceneError),
    #[error("{path} already holds a run (probes.csv or summary.json); pass --force to replace it or choose another --out")]
    OutputExists { path: String },
    #[error("{option} = {value}: must be a finite number > 0")]
    BadOption { option: &'static str, value: f64 },
    #[error("writing {path}: {source}")]
    Io { path: String, source: std::io::Error },
    #[error("--end {end} / --every {every} asks for more than {max_rows} probe rows: raise --every")]
    TooManyRows { end: f64, every: f64, max_rows: f64 },
    #[error("--end {end} / --snapshots {every} asks for more than {max} snapshot files: raise --snapshots")]
    TooManySnapshots { end: f64, every: f64, max: f64 },
    #[error("--end {} runs past the scene's own end (time.end = {time_end} s), and checked up to it: {why}", crate::scene::validate::fmt_num(*end))]
    PastTimeEnd { end: f64, time_end: f64, why: String },
    #[error("{option} {}: the run wrote the most {what} a run may ({limit}) by t = {t} s (step {steps}): raise {option}", crate::scene::validate::fmt_num(*every))]
    CountPastLimit { what: &'static str, option: &'static str, limit: f64, every: f64, t: f64, steps: u64 },
    #[error("--out {path} is a file, not a folder: give a folder (it is created if missing)")]
    OutIsFile { path: String },
    /// The GPU's own failure outside a step: its context, the probes' buffers.
    #[cfg(feature = "gpu")]
    #[error("the GPU backend: {0}")]
    Gpu(#[source] crate::gpu::GpuError),
    /// The stepper's: a GPU failure, no adapter, or (where a caller did not take the
    /// failed step apart first, as the run loop does) a failed step, each as itself.
    #[error(transparent)]
    Step(#[from] StepError),
}

/// The settings a run used, as resolved (derived values included).
#[derive(Debug, Clone, Serialize)]
pub struct Settings {
    pub kernel: &'static str,
    pub dx: f32,
    pub h: f32,
    pub c0: f32,
    pub b: f32,
    pub density_mode: crate::scene::DensityMode,
    /// Summation mode's free-surface floor (`density.free_surface`; eq 8a).
    pub density_free_surface: bool,
    pub density_diffusion: f32,
    pub alpha: f32,
    pub beta: f32,
    pub xsph_eps: f32,
    /// Particle shifting's A (0: off).
    pub shifting_coefficient: f32,
    /// The artificial pressure's eps (0: off).
    pub tensile_epsilon: f32,
    /// The Riemann solver's limiter eta (null: the solver is off).
    pub riemann_limiter: Option<f32>,
    /// The pairs its limiter acts on ("separating" or "approaching", the scene key's
    /// values; null: the solver is off).
    pub riemann_dissipation: Option<crate::scene::RiemannDissipation>,
    /// The pressure floor, Pa (`eos.pressure_floor`; null: none).
    pub pressure_floor: Option<f32>,
    pub time_step: crate::scene::TimeStepMode,
    pub fixed_dt: Option<f64>,
    pub courant: f32,
    pub integrator: crate::scene::Integrator,
    pub gravity: bool,
    pub walls: bool,
}

#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    pub scene: String,
    /// The solver that ran the steps ("cpu" or "gpu").
    pub backend: SolverKind,
    /// Why that one (asked for, or measured faster with `--backend auto`).
    pub backend_reason: String,
    /// With `--backend auto`: each solver's measured particle-steps/s on the scene.
    pub backend_rates: SolverRates,
    /// Fluid particles at the start.
    pub particles: usize,
    /// Fluid particles at the end (inflow adds them, outflow removes them).
    pub final_particles: usize,
    /// The inflow and outflow's mass bookkeeping, where the scene has them.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub flows: Option<crate::sim::flow::Ledger>,
    pub wall_particles: usize,
    pub steps: u64,
    /// Simulated time reached, s.
    pub sim_time: f64,
    /// Wall-clock time of the whole run, outputs included, s.
    pub wall_secs: f64,
    /// Fluid particles x steps / seconds spent stepping (outputs excluded).
    pub particle_steps_per_sec: f64,
    /// Smallest and largest step taken, s.
    pub dt_min: f64,
    pub dt_max: f64,
    /// Errors against the scene's reference, by name (docs/cli.md, "Outputs").
    pub errors: BTreeMap<String, f64>,
    /// The last probe row, by name.
    pub final_probes: BTreeMap<String, f64>,
    /// Why the run stopped early, if it did.
    pub stopped_early: Option<String>,
    pub settings: Settings,
}

#[derive(Debug)]
pub struct RunResult {
    pub summary: Summary,
    /// `t` then the probes.
    pub columns: Vec<String>,
    pub rows: Vec<Vec<f64>>,
    pub error: Option<SimError>,
    /// The run stopped on Ctrl-C / SIGTERM (`progress::interrupt`), at a step boundary:
    /// its last row is the state it stopped at.
    pub interrupted: Option<String>,
}

impl RunResult {
    /// The value of `column` in the row at time `t_secs` (within 1e-9 s).
    pub fn value_at(&self, column: &str, t_secs: f64) -> Option<f64> {
        let c = self.columns.iter().position(|n| n == column)?;
        self.rows.iter().find(|r| (r[0] - t_secs).abs() < 1e-9).map(|r| r[c])
    }
    pub fn column(&self, column: &str) -> Vec<f64> {
        let Some(c) = self.columns.iter().position(|n| n == column) else { return Vec::new() };
        self.rows.iter().map(|r| r[c]).collect()
    }
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> RunError + '_ {
    move |source| RunError::Io { path: path.display().to_string(), source }
}

/// Writes `contents` to `path` via a temporary file and a rename.
pub fn write_atomic(path: &Path, contents: &[u8]) -> Result<(), RunError> {
    let tmp = path.with_extension("json.tmp");
    std::fs::write(&tmp, contents).map_err(io_err(&tmp))?;
    std::fs::rename(&tmp, path).map_err(io_err(path))
}

struct Outputs {
    dir: PathBuf,
    csv: std::io::BufWriter<std::fs::File>,
    snapshots: Option<SnapshotSeries>,
}

impl Outputs {
    fn open(dir: &Path, force: bool, columns: &[String], snapshots: bool) -> Result<Self, RunError> {
        if dir.exists() && !dir.is_dir() {
            return Err(RunError::OutIsFile { path: dir.display().to_string() });
        }
        std::fs::create_dir_all(dir).map_err(io_err(dir))?;
        let csv_path = dir.join("probes.csv");
        if !force && (csv_path.exists() || dir.join("summary.json").exists()) {
            return Err(RunError::OutputExists { path: dir.display().to_string() });
        }
        let file = std::fs::File::create(&csv_path).map_err(io_err(&csv_path))?;
        let mut csv = std::io::BufWriter::new(file);
        writeln!(csv, "{}", columns.join(",")).and_then(|_| csv.flush()).map_err(io_err(&csv_path))?;
        let snapshots = if snapshots { Some(SnapshotSeries::new(dir).map_err(io_err(dir))?) } else { None };
        Ok(Self { dir: dir.to_path_buf(), csv, snapshots })
    }

    fn row(&mut self, row: &[f64]) -> Result<(), RunError> {
        let line: Vec<String> = row.iter().map(|v| v.to_string()).collect();
        let path = self.dir.join("probes.csv");
        // Flushed per row: an interrupted run leaves every finished row on disk.
        writeln!(self.csv, "{}", line.join(",")).and_then(|_| self.csv.flush()).map_err(io_err(&path))
    }
}

fn check_option(option: &'static str, value: Option<f64>) -> Result<(), RunError> {
    match value {
        Some(v) if !(v.is_finite() && v > 0.0) => Err(RunError::BadOption { option, value: v }),
        _ => Ok(()),
    }
}

/// The solver a run steps, and on the GPU the probes it reduces there.
struct Engine {
    stepper: Stepper,
    choice: SolverChoice,
    /// The probes reduced on the GPU: a row reads back a few KB, not the state.
    #[cfg(feature = "gpu")]
    gpu_probes: Option<crate::gpu::probe::GpuProbes>,
    /// The GPU solver the probes are bound to (`Stepper::gpu_generation`).
    #[cfg(feature = "gpu")]
    probes_generation: u64,
}

impl Engine {
    fn new(scene: &Scene, backend: Backend, probes: &Probes) -> Result<Self, RunError> {
        let solver = Solver::new(scene)?;
        #[cfg(feature = "gpu")]
        {
            use crate::gpu::{AdapterPreference, GpuContext};
            let ctx = match backend {
                Backend::Cpu => None,
                Backend::Gpu => Some(GpuContext::new(AdapterPreference::HighPerformance).map_err(RunError::Gpu)?),
                // No adapter: auto takes the CPU and says so.
                Backend::Auto => GpuContext::new(AdapterPreference::HighPerformance).ok(),
            };
            let flows = FlowSchedule::new(scene, solver.num_fluid(), solver.fluid.total_mass());
            let (mut stepper, choice) = crate::stepper::choose(solver, backend, ctx.as_ref())?;
            stepper.set_flows(flows)?;
            let gpu_probes = gpu_probes_for(&stepper, probes)?;
            let probes_generation = stepper.gpu_generation();
            Ok(Engine { stepper, choice, gpu_probes, probes_generation })
        }
        #[cfg(not(feature = "gpu"))]
        {
            let _ = probes;
            let flows = FlowSchedule::new(scene, solver.num_fluid(), solver.fluid.total_mass());
            let (mut stepper, choice) = crate::stepper::choose(solver, backend, None)?;
            stepper.set_flows(flows)?;
            Ok(Engine { stepper, choice })
        }
    }

    /// Steps to `target` s (landing on it) or until `max_steps` steps in all; widens
    /// the smallest and largest dt taken. A failed step is the `Ok(Err)`.
    fn advance(&mut self, target: f64, tol: f64, max_steps: u64, dt_range: &mut (f64, f64)) -> Result<Result<(), SimError>, RunError> {
        let left = max_steps.saturating_sub(self.stepper.steps());
        if self.stepper.time_secs() >= target - tol || left == 0 {
            return Ok(Ok(()));
        }
        match self.stepper.advance(Some(target), left, None) {
            Ok(a) => {
                dt_range.0 = dt_range.0.min(a.dt_min);
                dt_range.1 = dt_range.1.max(a.dt_max);
                Ok(Ok(()))
            }
            Err(StepError::Sim(e)) => Ok(Err(e)),
            Err(e) => Err(e.into()),
        }
    }

    /// The probe row now: the CPU's reduction over its state, or the GPU's (read back:
    /// the partial sums, and the state for the noise measure, which needs each
    /// particle's neighbours).
    fn probe_row(&mut self, probes: &Probes) -> Result<Vec<f64>, RunError> {
        let t = self.stepper.time_secs();
        #[cfg(feature = "gpu")]
        {
            if self.gpu_probes.is_some() && self.probes_generation != self.stepper.gpu_generation() {
                // The GPU solver was rebuilt (its buffers grew for inflow): bind anew.
                self.gpu_probes = gpu_probes_for(&self.stepper, probes)?;
                self.probes_generation = self.stepper.gpu_generation();
            }
            if let Some(gpu_probes) = &mut self.gpu_probes {
                if let Some((ctx, gpu)) = self.stepper.gpu_solver() {
                    gpu_probes.follow_count(ctx, gpu);
                }
                let noise = probes.noise(view(self.stepper.state()?));
                let ledger = self.stepper.ledger().copied();
                let (ctx, _) = self.stepper.gpu_solver().expect("GPU probes go with the GPU solver");
                return gpu_probes.measure(ctx, t, noise, ledger.as_ref()).map_err(RunError::Gpu);
            }
        }
        let ledger = self.stepper.ledger().copied();
        let s = self.stepper.state()?;
        Ok(probes.measure_with(t, view(s), crate::probe::wall_push(s), ledger.as_ref()))
    }
}

/// The probes reduced on the GPU solver `stepper` runs, bound to its buffers (None: the
/// CPU runs the steps).
#[cfg(feature = "gpu")]
fn gpu_probes_for(stepper: &Stepper, probes: &Probes) -> Result<Option<crate::gpu::probe::GpuProbes>, RunError> {
    match stepper.gpu_solver() {
        Some((ctx, gpu)) => Ok(Some(crate::gpu::probe::GpuProbes::new(ctx, gpu, probes).map_err(RunError::Gpu)?)),
        None => Ok(None),
    }
}

fn view(solver: &Solver) -> ParticleView<'_> {
    let f = &solver.fluid;
    ParticleView { pos: &f.pos, vel: &f.vel, rho: &f.rho, mass: &f.mass }
}

fn snapshot(series: &mut SnapshotSeries, solver: &Solver, time_secs: f64, dir: &Path) -> Result<(), RunError> {
    let f = &solver.fluid;
    let eos = solver.params.eos;
    let pressure: Vec<f32> = f.rho.iter().map(|&r| eos.pressure(r)).collect();
    // Fixed (Lennard-Jones) walls have no density of their own; dynamic ones (DBC, mDBC)
    // do, and push the fluid with their EOS pressure floored at 0 (DynamicWalls::pack).
    let fixed = solver.walls.as_ref().map_or(&[][..], |w| &w.pos[..]);
    let (mut wall_pos, mut wall_rho, mut wall_pressure) = (Vec::new(), Vec::new(), Vec::new());
    if let Some(d) = &solver.dynamic_walls {
        wall_pos.extend_from_slice(fixed);
        wall_rho.extend(std::iter::repeat_n(eos.rest_density, fixed.len()).chain(d.rho.iter().copied()));
        wall_pressure.extend(std::iter::repeat_n(0.0, fixed.len()).chain(d.rho.iter().map(|&r| eos.pressure(r).max(0.0))));
        wall_pos.extend_from_slice(&d.pos);
    }
    let data = SnapshotData {
        fluid_pos: &f.pos,
        fluid_vel: &f.vel,
        fluid_rho: &f.rho,
        fluid_pressure: &pressure,
        wall_pos: if solver.dynamic_walls.is_some() { &wall_pos } else { fixed },
        wall_rho: &wall_rho,
        wall_pressure: &wall_pressure,
        rest_density: eos.rest_density,
    };
    series.write(time_secs, &data).map_err(io_err(dir))
}

/// The most VTK snapshot files one run may write.
pub const MAX_SNAPSHOTS: f64 = 10_000.0;

/// Steps per progress piece: about a second of work at a modest rate.
fn progress_steps(particles: usize) -> u64 {
    (5_000_000 / particles.max(1) as u64).max(1)
}

/// The scene's checks that run "up to time.end" (a moving obstacle's path inside the
/// tank, emitters clear of it, the particles emitters add) checked again up to `end`
/// when `--end` runs past time.end; the error then names --end.
fn check_scene_to(scene: &Scene, end: f64) -> Result<(), RunError> {
    if !end.is_finite() || end <= scene.time.end {
        return Ok(());
    }
    let mut longer = scene.clone();
    // What stops at time.end when no `stop` is given (an emitter, a linear motion: the
    // solver pins them to the scene's time.end) still stops there.
    for e in &mut longer.emitter {
        e.stop.get_or_insert(scene.time.end);
    }
    for o in &mut longer.obstacle {
        if let crate::scene::obstacle::Motion::Linear { stop, .. } = o.motion_mut() {
            stop.get_or_insert(scene.time.end);
        }
    }
    longer.time.end = end;
    // The rows were checked against --end and --every above.
    longer.time.output_every = end;
    longer.validate().map_err(|e| RunError::PastTimeEnd { end, time_end: scene.time.end, why: e.to_string() })
}

/// Bounds the rows and snapshots a run to `end` s writes: every row is kept in memory
/// (the errors need the series), so their number is bounded as the scene's own
/// time.output_every is; one VTK file per snapshot is bounded likewise (a --steps run
/// has no end time to divide: it stops with [`RunError::CountPastLimit`] at the limit).
pub(crate) fn check_output_counts(end: f64, every: f64, snapshot_every: Option<f64>) -> Result<(), RunError> {
    let max_rows = crate::scene::validate::MAX_OUTPUT_ROWS;
    if end.is_finite() && end / every > max_rows {
        return Err(RunError::TooManyRows { end, every, max_rows });
    }
    if let Some(snap) = snapshot_every {
        if end.is_finite() && end / snap > MAX_SNAPSHOTS {
            return Err(RunError::TooManySnapshots { end, every: snap, max: MAX_SNAPSHOTS });
        }
    }
    Ok(())
}

impl Settings {
    /// The settings `solver` runs with.
    pub fn of(solver: &crate::sim::Solver) -> Self {
        let p = &solver.params;
        Self {
            kernel: p.kernel.name(),
            dx: p.dx,
            h: p.h,
            c0: p.eos.c0,
            b: p.eos.stiffness_b(),
            density_mode: p.density_mode,
            density_free_surface: p.free_surface_summation,
            density_diffusion: p.density_diffusion,
            alpha: p.alpha,
            beta: p.beta,
            xsph_eps: p.xsph_eps,
            shifting_coefficient: p.shifting.map_or(0.0, |s| s.coefficient),
            tensile_epsilon: p.tensile.map_or(0.0, |t| t.negative),
            riemann_limiter: p.riemann.map(|r| r.limiter),
            riemann_dissipation: p.riemann.map(|r| crate::scene::RiemannDissipation::from_approaching(r.approaching)),
            pressure_floor: p.eos.has_floor().then_some(p.eos.floor),
            time_step: p.time_step,
            fixed_dt: p.fixed_dt,
            courant: p.courant,
            integrator: p.integrator,
            gravity: p.gravity.is_some(),
            walls: solver.walls.is_some(),
        }
    }
}

/// Where a run stops: at `--end`, else never (a `--steps` run stops on its count), else
/// at the scene's time.end.
fn run_end(scene: &Scene, opts: &RunOptions) -> f64 {
    match (opts.end_secs, opts.steps) {
        (Some(e), _) => e,
        (None, Some(_)) => f64::INFINITY,
        (None, None) => scene.time.end,
    }
}

/// When a run's loop stops and what it lands on, fixed before the loop starts.
#[derive(Clone, Copy)]
struct Schedule {
    end: f64,
    max_steps: u64,
    /// Interval between probe rows, s.
    every: f64,
    /// Interval between snapshots, s (None: no snapshots).
    snap_every: Option<f64>,
    /// Two times closer than this are the same output time.
    tol: f64,
}

/// What the stepping loop measured (for the summary) and why it stopped early, if it did.
struct StepReport {
    /// Seconds spent stepping (outputs excluded).
    step_secs: f64,
    /// Particles x steps, counted piece by piece (inflow and outflow change the count).
    particle_steps: f64,
    /// Smallest and largest dt taken.
    dt_range: (f64, f64),
    error: Option<SimError>,
    interrupted: Option<String>,
}

/// A run in progress: its solver, the probes it measures, where its rows go and the
/// rows so far (every row is kept: the errors need the series).
struct Recording<'a> {
    engine: Engine,
    probes: &'a Probes,
    outputs: Option<Outputs>,
    rows: Vec<Vec<f64>>,
}

impl Recording<'_> {
    /// Measures the probe row of the state now, writes it to probes.csv and keeps it.
    fn record(&mut self) -> Result<(), RunError> {
        let t = self.engine.stepper.time_secs();
        let mut row = vec![t];
        row.extend(self.engine.probe_row(self.probes)?);
        if let Some(o) = self.outputs.as_mut() {
            o.row(&row)?;
        }
        self.rows.push(row);
        Ok(())
    }

    /// Writes the snapshot of the start when snapshots are on; returns the first
    /// snapshot time after it (infinite: none).
    fn first_snapshot(&mut self, snap_every: Option<f64>) -> Result<f64, RunError> {
        let mut next_snap = f64::INFINITY;
        if let (Some(every), Some(o)) = (snap_every, self.outputs.as_mut()) {
            if let Some(series) = o.snapshots.as_mut() {
                let t = self.engine.stepper.time_secs();
                snapshot(series, self.engine.stepper.state()?, t, &o.dir)?;
            }
            next_snap = every;
        }
        Ok(next_snap)
    }

    /// Steps to the schedule's end or step count, writing the rows and snapshots due on
    /// the way; a failed step or Ctrl-C stops it early (the report says which).
    fn step_to_end(
        &mut self,
        schedule: Schedule,
        mut next_snap: f64,
        n_fluid: usize,
        bar: &crate::progress::RunBar,
    ) -> Result<StepReport, RunError> {
        let Schedule { end, max_steps, every, snap_every, tol } = schedule;
        let mut next_row = every;
        let mut report = StepReport { step_secs: 0.0, particle_steps: 0.0, dt_range: (f64::INFINITY, 0.0), error: None, interrupted: None };
        while self.engine.stepper.steps() < max_steps && self.engine.stepper.time_secs() < end - tol {
            // Up to the next output time, in pieces of about a second, so the bar moves and
            // Ctrl-C is heard between them (and never past an output time: dt is clamped
            // to land on it).
            if crate::progress::interrupt::requested() {
                report.interrupted =
                    Some(format!("interrupted at t = {:.6} s (step {})", self.engine.stepper.time_secs(), self.engine.stepper.steps()));
                break;
            }
            let target = next_row.min(next_snap).min(end);
            let piece_steps = max_steps.min(self.engine.stepper.steps().saturating_add(progress_steps(n_fluid)));
            if let Err(e) = self.advance_piece(target, tol, piece_steps, &mut report, bar)? {
                report.error = Some(e);
                break;
            }
            let t = self.engine.stepper.time_secs();
            if t >= next_row - tol {
                self.record_due_row(t, every)?;
                while next_row <= t + tol {
                    next_row += every;
                }
            }
            if t >= next_snap - tol {
                if let (true, Some(every)) = (self.outputs.is_some(), snap_every) {
                    self.write_due_snapshot(t, every)?;
                    while next_snap <= t + tol {
                        next_snap += every;
                    }
                }
            }
        }
        Ok(report)
    }

    /// Steps one piece towards `target`, adds its time and particle steps to `report`
    /// and moves the bar; a failed step is the `Ok(Err)`.
    fn advance_piece(
        &mut self,
        target: f64,
        tol: f64,
        piece_steps: u64,
        report: &mut StepReport,
        bar: &crate::progress::RunBar,
    ) -> Result<Result<(), SimError>, RunError> {
        let step_started = Instant::now();
        let (steps_before, n_before) = (self.engine.stepper.steps(), self.engine.stepper.num_fluid());
        let result = self.engine.advance(target, tol, piece_steps, &mut report.dt_range)?;
        let stepper = &self.engine.stepper;
        report.step_secs += step_started.elapsed().as_secs_f64();
        report.particle_steps += n_before as f64 * (stepper.steps() - steps_before) as f64;
        let rate = report.particle_steps / report.step_secs.max(1e-9);
        bar.update(stepper.time_secs(), stepper.steps(), stepper.steps() as f64 / report.step_secs.max(1e-9), rate);
        Ok(result)
    }

    /// The row due at output time `t`, refused once the run holds the most rows a run
    /// may write (a --steps run has no end to check the count against up front).
    fn record_due_row(&mut self, t: f64, every: f64) -> Result<(), RunError> {
        // (The row at t = 0 and one per interval: MAX_OUTPUT_ROWS intervals, as above.)
        let limit = crate::scene::validate::MAX_OUTPUT_ROWS;
        if self.rows.len() as f64 > limit {
            return Err(RunError::CountPastLimit {
                what: "probe rows",
                option: "--every",
                limit,
                every,
                t,
                steps: self.engine.stepper.steps(),
            });
        }
        self.record()
    }

    /// The snapshot due at time `t` (when the outputs write snapshots), refused once the
    /// run has written the most snapshot files a run may.
    fn write_due_snapshot(&mut self, t: f64, every: f64) -> Result<(), RunError> {
        let Some(o) = self.outputs.as_mut() else { return Ok(()) };
        if let Some(series) = o.snapshots.as_mut() {
            if series.len() as f64 > MAX_SNAPSHOTS {
                return Err(RunError::CountPastLimit {
                    what: "snapshot files",
                    option: "--snapshots",
                    limit: MAX_SNAPSHOTS,
                    every,
                    t,
                    steps: self.engine.stepper.steps(),
                });
            }
            snapshot(series, self.engine.stepper.state()?, t, &o.dir)?;
        }
        Ok(())
    }

    /// The run's summary: the solver that ran, how far and how fast, and the errors of
    /// the rows recorded.
    fn summary(&self, scene: &Scene, columns: &[String], report: &StepReport, n_fluid: usize, started: Instant) -> Summary {
        let engine = &self.engine;
        let (dt_min, dt_max) = report.dt_range;
        let (step_secs, particle_steps) = (report.step_secs, report.particle_steps);
        let time_secs = engine.stepper.time_secs();
        let steps = engine.stepper.steps();
        let solver = engine.stepper.host();
        let settings = Settings::of(solver);
        let last = self.rows.last().expect("the initial row is always recorded");
        let final_probes = columns.iter().skip(1).cloned().zip(last[1..].iter().copied()).collect();
        Summary {
            scene: scene.name.clone(),
            backend: engine.choice.kind,
            backend_reason: engine.choice.reason.clone(),
            backend_rates: engine.choice.rates,
            particles: engine.stepper.ledger().map_or(n_fluid, |l| l.initial_particles),
            final_particles: engine.stepper.num_fluid(),
            flows: engine.stepper.ledger().copied(),
            wall_particles: solver.num_walls(),
            steps,
            sim_time: time_secs,
            wall_secs: started.elapsed().as_secs_f64(),
            particle_steps_per_sec: if step_secs > 0.0 { particle_steps / step_secs } else { 0.0 },
            dt_min: if steps > 0 { dt_min } else { 0.0 },
            dt_max,
            errors: self.probes.errors(&self.rows),
            final_probes,
            stopped_early: report.error.as_ref().map(|e| e.to_string()).or(report.interrupted.clone()),
            settings,
        }
    }
}

/// Runs `scene` headless. A solver failure (blow-up) is not an `Err`: the run stops,
/// the rows of every output time before the failure are written (no row of the failed
/// state), and `RunResult::error` says why.
pub fn run(scene: &Scene, opts: &RunOptions) -> Result<RunResult, RunError> {
    let started = Instant::now();
    check_option("--end", opts.end_secs)?;
    check_option("--every", opts.every_secs)?;
    check_option("--snapshots", opts.snapshot_every_secs)?;
    let probes = Probes::new(scene, &crate::sim::SimParams::from_scene(scene)?);
    let engine = Engine::new(scene, opts.backend, &probes)?;
    let columns: Vec<String> = std::iter::once("t".to_string()).chain(probes.names()).collect();
    let end = run_end(scene, opts);
    let max_steps = opts.steps.unwrap_or(u64::MAX);
    let every = opts.every_secs.unwrap_or(scene.time.output_every);
    check_output_counts(end, every, opts.snapshot_every_secs)?;
    check_scene_to(scene, end)?;
    let outputs = match &opts.out_dir {
        Some(dir) => Some(Outputs::open(dir, opts.force, &columns, opts.snapshot_every_secs.is_some())?),
        None => None,
    };

    let mut recording = Recording { engine, probes: &probes, outputs, rows: Vec::new() };
    recording.record()?;
    let snap_every = opts.snapshot_every_secs;
    let next_snap = recording.first_snapshot(snap_every)?;
    let bar = crate::progress::RunBar::new(opts.progress, end, opts.steps, &scene.name, opts.progress_parent.as_ref());
    let n_fluid = recording.engine.stepper.num_fluid();
    // Two times closer than this are the same output time (dt is clamped to land on them).
    let tol = 1e-9 * every.min(snap_every.unwrap_or(every));
    let schedule = Schedule { end, max_steps, every, snap_every, tol };
    let report = recording.step_to_end(schedule, next_snap, n_fluid, &bar)?;
    bar.finish();
    // The final state gets a row (a --steps run rarely ends on an output time), unless
    // the run failed: then the last row written is the last good output.
    if report.error.is_none() && recording.rows.last().is_some_and(|r| (r[0] - recording.engine.stepper.time_secs()).abs() > tol) {
        recording.record()?;
    }
    let summary = recording.summary(scene, &columns, &report, n_fluid, started);
    if let Some(o) = &recording.outputs {
        let json = serde_json::to_vec_pretty(&summary).expect("summary serialises");
        write_atomic(&o.dir.join("summary.json"), &json)?;
    }
    let StepReport { error, interrupted, .. } = report;
    Ok(RunResult { summary, columns, rows: recording.rows, error, interrupted })
}
