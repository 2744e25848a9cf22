//! `sphlab bench`: a scene on a chosen backend at several particle counts, printing
//! particle-steps per second for the whole step (and, where the GPU solver can time
//! its passes, per pass). The figures the README quotes come from here.
//!
//! A particle count is reached by scaling dx: the fluid's area is fixed, so
//! n ~ 1 / dx^2, and dx = dx_scene sqrt(n_scene / n). Each measurement warms up
//! (the column starts to fall, so the neighbour lists are those of a flow), then times
//! whole steps; a GPU timing ends with the device idle (each batch waits). A run that
//! reaches the scene's end time starts again from the initial state, untimed.

use crate::scene::{self, Scene};
use crate::sim::Solver;
use crate::stepper::{SavedState, SolverKind, Stepper};
use anyhow::{bail, Context};
use serde::Serialize;
use std::time::Instant;

#[derive(Debug, Clone, clap::Args)]
pub struct BenchArgs {
    /// A built-in name or a scene file (default: the dam break).
    #[arg(default_value = "dam-break")]
    pub scene: String,
    /// Backends to measure, comma separated.
    #[arg(long, value_enum, value_delimiter = ',', default_values_t = [SolverKind::Cpu, SolverKind::Gpu])]
    pub backend: Vec<SolverKind>,
    /// Target fluid particle counts, comma separated (each is reached within a few %).
    #[arg(long, value_delimiter = ',', default_values_t = [10_000u64, 100_000, 1_000_000])]
    pub particles: Vec<u64>,
    /// Wall-clock seconds to spend timing each point (at least `--min-steps` steps).
    #[arg(long, default_value_t = 3.0)]
    pub seconds: f64,
    /// Fewest timed steps per point.
    #[arg(long, default_value_t = 5)]
    pub min_steps: u64,
    /// Override any scene key, as for `run`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Also write the rows as JSON to this file.
    #[arg(long, value_name = "FILE")]
    pub json: Option<std::path::PathBuf>,
}

/// One measurement.
#[derive(Debug, Clone, Serialize)]
pub struct BenchRow {
    pub backend: SolverKind,
    pub device: String,
    pub particles: usize,
    pub dx: f32,
    pub steps: u64,
    pub seconds: f64,
    pub particle_steps_per_sec: f64,
    /// Estimated GPU memory of the solver's buffers, bytes (GPU rows only).
    pub gpu_bytes: Option<u64>,
    /// GPU rows on a device with timestamp queries: each labelled pass's time.
    pub passes: Option<Vec<PassTime>>,
    /// GPU rows: the dispatches and compute passes one step records, counted from a
    /// recording of a step (`GpuSolver::recorded_per_step`), not written down by hand.
    pub dispatches_per_step: Option<u32>,
    pub compute_passes_per_step: Option<u32>,
}

/// One labelled GPU pass's share of a step (`GpuSolver::profile`).
#[derive(Debug, Clone, Serialize)]
pub struct PassTime {
    pub label: String,
    /// GPU seconds per step, the passes sharing the label summed.
    pub seconds_per_step: f64,
}

/// Steps `GpuSolver::profile` times after a GPU row (one submission each).
const PROFILE_STEPS: u32 = 10;

fn scaled(scene_name: &str, sets: &[String], target: u64) -> anyhow::Result<Scene> {
    let base = scene::load(scene_name, sets)?;
    let n0 = Solver::new(&base)?.num_fluid() as f64;
    let dx = base.dx as f64 * (n0 / target as f64).sqrt();
    let mut sets = sets.to_vec();
    sets.push(format!("dx={dx}"));
    Ok(scene::load(scene_name, &sets)?)
}

/// Times whole steps of `stepper` (after 20 warm-up steps) for at least `seconds`
/// and `min_steps`, in batches sized from one short timing so the clock is read rarely
/// (a GPU batch ends with the device idle). Past the scene's end (a drop stretches out
/// of its domain) it starts again from `initial`, untimed. (steps, seconds)
fn time_steps(stepper: &mut Stepper, initial: &Solver, end: f64, seconds: f64, min_steps: u64) -> anyhow::Result<(u64, f64)> {
    let start = SavedState::of(initial);
    stepper.advance(Some(end), 20, None).context("warm-up steps")?;
    let probe = Instant::now();
    let probe_steps = stepper.advance(Some(end), 5, None).context("timed steps")?.steps.max(1);
    let per_step = probe.elapsed().as_secs_f64() / probe_steps as f64;
    let chunk = ((0.25 * seconds / per_step.max(1e-9)) as u64).clamp(1, 10_000);
    let (mut steps, mut secs) = (0, 0.0);
    while steps < min_steps || secs < seconds {
        if crate::progress::interrupt::requested() {
            return Err(crate::progress::interrupt::Interrupted("the bench stopped at a step boundary".into()).into());
        }
        if stepper.time_secs() >= end {
            stepper.restore(&start)?;
        }
        let started = Instant::now();
        steps += stepper.advance(Some(end), chunk, None).context("timed steps")?.steps;
        secs += started.elapsed().as_secs_f64();
    }
    Ok((steps, secs))
}

fn time_cpu(scene: &Scene, seconds: f64, min_steps: u64) -> anyhow::Result<BenchRow> {
    let initial = Solver::new(scene)?;
    let mut stepper = Stepper::cpu(initial.clone());
    let (steps, secs) = time_steps(&mut stepper, &initial, scene.time.end, seconds, min_steps)?;
    let n = stepper.num_fluid();
    Ok(BenchRow {
        backend: SolverKind::Cpu,
        device: format!("CPU, {} threads", rayon::current_num_threads()),
        particles: n,
        dx: initial.params.dx,
        steps,
        seconds: secs,
        particle_steps_per_sec: n as f64 * steps as f64 / secs,
        gpu_bytes: None,
        passes: None,
        dispatches_per_step: None,
        compute_passes_per_step: None,
    })
}

#[cfg(feature = "gpu")]
fn time_gpu(ctx: &crate::gpu::GpuContext, scene: &Scene, seconds: f64, min_steps: u64) -> anyhow::Result<BenchRow> {
    use crate::gpu::solver::BYTES_PER_PARTICLE;
    let initial = Solver::new(scene)?;
    let mut stepper = Stepper::gpu(ctx, initial.clone())?;
    let (steps, secs) = time_steps(&mut stepper, &initial, scene.time.end, seconds, min_steps)?;
    let n = stepper.num_fluid();
    let counts = stepper.gpu_solver().map(|(ctx, gpu)| gpu.recorded_per_step(ctx));
    // Per-pass timings where the device has timestamp queries (untimed above).
    let passes = if ctx.has_timestamps() {
        if stepper.time_secs() >= scene.time.end {
            stepper = Stepper::gpu(ctx, initial.clone())?;
        }
        let (ctx, gpu) = stepper.gpu_solver_mut().expect("a GPU stepper");
        let times = gpu.profile(ctx, PROFILE_STEPS).context("per-pass timings")?;
        Some(times.into_iter().map(|(label, seconds_per_step)| PassTime { label, seconds_per_step }).collect())
    } else {
        None
    };
    Ok(BenchRow {
        backend: SolverKind::Gpu,
        device: ctx.describe(),
        particles: n,
        dx: initial.params.dx,
        steps,
        seconds: secs,
        particle_steps_per_sec: n as f64 * steps as f64 / secs,
        gpu_bytes: Some(n as u64 * BYTES_PER_PARTICLE),
        passes,
        dispatches_per_step: counts.map(|c| c.dispatches),
        compute_passes_per_step: counts.map(|c| c.compute_passes),
    })
}

/// The per-pass breakdown under a GPU row: ms per step and the share of the row's
/// wall-clock step (seconds / steps), then the passes' sum.
fn print_passes(r: &BenchRow) {
    let Some(passes) = &r.passes else {
        println!("         per-pass timings: the adapter has no timestamp queries");
        return;
    };
    let step_secs = r.seconds / r.steps.max(1) as f64;
    println!("         per-pass GPU time ({PROFILE_STEPS} steps; % of the {:.3} ms step):", 1e3 * step_secs);
    for p in passes {
        println!("         {:<28} {:>10.4} ms/step {:>6.1} %", p.label, 1e3 * p.seconds_per_step, 100.0 * p.seconds_per_step / step_secs);
    }
    let total: f64 = passes.iter().map(|p| p.seconds_per_step).sum();
    println!("         {:<28} {:>10.4} ms/step {:>6.1} %", "(all passes)", 1e3 * total, 100.0 * total / step_secs);
}

/// Runs the measurements, printing a row as each finishes.
pub fn command(args: BenchArgs) -> anyhow::Result<()> {
    if !(args.seconds.is_finite() && args.seconds > 0.0) {
        bail!("--seconds {}: must be a finite number > 0", args.seconds);
    }
    if let Some(p) = args.particles.iter().find(|&&p| p == 0) {
        bail!("--particles {p}: each count must be at least 1");
    }
    #[cfg(feature = "gpu")]
    let ctx = if args.backend.contains(&SolverKind::Gpu) {
        Some(crate::gpu::GpuContext::new(crate::gpu::AdapterPreference::HighPerformance)?)
    } else {
        None
    };
    crate::progress::interrupt::install().context("catching Ctrl-C")?;
    let (_bars, points_bar) =
        crate::progress::count_bar(crate::progress::on_terminal(), (args.particles.len() * args.backend.len()) as u64, "points");
    println!(
        "{:<8} {:>10} {:>9} {:>7} {:>9} {:>16} {:>13}  device",
        "backend", "particles", "dx (m)", "steps", "seconds", "particle-steps/s", "ns/particle"
    );
    let mut rows = Vec::new();
    for &target in &args.particles {
        let scene = scaled(&args.scene, &args.set, target)?;
        for &backend in &args.backend {
            points_bar.set_message(format!("{} at {target} particles, {:.1} s each", backend.name(), args.seconds));
            let row = match backend {
                SolverKind::Cpu => time_cpu(&scene, args.seconds, args.min_steps),
                #[cfg(feature = "gpu")]
                SolverKind::Gpu => time_gpu(ctx.as_ref().expect("created above"), &scene, args.seconds, args.min_steps),
                #[cfg(not(feature = "gpu"))]
                SolverKind::Gpu => bail!("this build has no GPU solver (built without the `gpu` feature)"),
            };
            points_bar.inc(1);
            match row {
                Ok(r) => {
                    points_bar.suspend(|| print_row(&r));
                    rows.push(r);
                }
                Err(e) if e.downcast_ref::<crate::progress::interrupt::Interrupted>().is_some() => {
                    points_bar.finish_and_clear();
                    write_json(args.json.as_deref(), &rows)?;
                    return Err(e.context(format!(
                        "{} finished row(s) printed{}",
                        rows.len(),
                        if args.json.is_some() { " and written" } else { "" }
                    )));
                }
                // A count the device cannot hold is a row of its own, not the end.
                Err(e) => points_bar.suspend(|| println!("{:<8} {:>10} {e:#}", backend.name(), target)),
            }
        }
    }
    points_bar.finish_and_clear();
    write_json(args.json.as_deref(), &rows)
}

fn write_json(path: Option<&std::path::Path>, rows: &[BenchRow]) -> anyhow::Result<()> {
    if let Some(path) = path {
        std::fs::write(path, serde_json::to_vec_pretty(rows)?).with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}

/// One row of the table, and the per-pass breakdown under a GPU row.
fn print_row(r: &BenchRow) {
    println!(
        "{:<8} {:>10} {:>9.4} {:>7} {:>9.2} {:>16.3e} {:>13.2}  {}{}",
        r.backend.name(),
        r.particles,
        r.dx,
        r.steps,
        r.seconds,
        r.particle_steps_per_sec,
        1e9 / r.particle_steps_per_sec,
        r.device,
        r.gpu_bytes.map_or(String::new(), |b| format!(", ~{:.1} MB of buffers", b as f64 / 1e6)),
    );
    if r.backend == SolverKind::Gpu {
        if let (Some(d), Some(p)) = (r.dispatches_per_step, r.compute_passes_per_step) {
            println!("         {d} dispatches in {p} compute passes per step (counted from a recorded step)");
        }
        print_passes(r);
    }
}
