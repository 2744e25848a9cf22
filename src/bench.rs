//! `sphlab bench`: a scene on a chosen backend at several particle counts, printing
//! particle-steps per second for the whole step (and, where the GPU solver can time
//! its passes, per pass). The figures of docs/performance.md ("Overhead per step", "The
//! GPU solver") come from here; its output: docs/performance.md, "What `sphlab bench` prints".
//!
//! A particle count is reached by scaling dx: the fluid's area is fixed, so
//! n ~ 1 / dx^2, and dx = dx_scene sqrt(n_scene / n). Each measurement warms up
//! (the column starts to fall, so the neighbour lists are those of a flow), then times
//! whole steps; a GPU timing ends with the device idle (each batch waits). A run that
//! reaches the scene's end time starts again from the initial state, untimed.
//!
//! Beside the rate, each row reports what the process cost the machine over the timed
//! steps: user and system CPU seconds and context switches (`getrusage`), so the
//! overhead of the thread pool (waking and sleeping workers, syscalls) shows next to
//! the rate it costs.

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
    /// Worker threads for the CPU solver (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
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
    /// GPU rows: the bytes of the buffers bound to each of a step's dispatches, summed
    /// and divided by the fluid particles (`RecordedCounts::bytes_bound`, counted from
    /// the same recording): what one step may read and write per particle, an upper
    /// bound on its memory traffic.
    pub bytes_per_particle_step: Option<f64>,
    /// The process's user-mode CPU seconds over the timed steps, all threads
    /// (`getrusage(RUSAGE_SELF)`; null where the platform has none).
    pub user_secs: Option<f64>,
    /// Its kernel-mode CPU seconds over the timed steps (null where unknown).
    pub sys_secs: Option<f64>,
    /// Its voluntary context switches over the timed steps: a thread gave up the CPU
    /// to wait (a worker sleeping between parallel loops, a wait for the GPU); null
    /// where unknown.
    pub voluntary_context_switches: Option<u64>,
    /// Its involuntary context switches over the timed steps (preempted: another
    /// process wanted the core, or a spinning worker yielded it); null where unknown.
    pub involuntary_context_switches: Option<u64>,
}

/// What the process has used so far: CPU seconds in user and kernel mode and context
/// switches, of all its threads.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct Usage {
    user_secs: f64,
    sys_secs: f64,
    voluntary: u64,
    involuntary: u64,
}

impl Usage {
    /// The process's usage now, or None where it cannot be read. Through the libc
    /// crate's getrusage(RUSAGE_SELF): the standard library reads no CPU times or
    /// context switches, and libc is already in the build (wgpu, clap and others
    /// depend on it) and in the offline crate cache.
    #[cfg(unix)]
    fn now() -> Option<Self> {
        // SAFETY: rusage is plain old data (all-zero is a valid value), and getrusage
        // only writes the struct it is given; RUSAGE_SELF is always a valid target.
        let mut ru: libc::rusage = unsafe { std::mem::zeroed() };
        if unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut ru) } != 0 {
            return None;
        }
        let secs = |t: libc::timeval| t.tv_sec as f64 + 1e-6 * t.tv_usec as f64;
        Some(Self {
            user_secs: secs(ru.ru_utime),
            sys_secs: secs(ru.ru_stime),
            voluntary: ru.ru_nvcsw.max(0) as u64,
            involuntary: ru.ru_nivcsw.max(0) as u64,
        })
    }

    #[cfg(not(unix))]
    fn now() -> Option<Self> {
        None
    }

    /// What was used from `before` to `self`, added to `total`.
    fn add_since(total: Option<Self>, before: Option<Self>, after: Option<Self>) -> Option<Self> {
        let (t, b, a) = (total?, before?, after?);
        Some(Self {
            user_secs: t.user_secs + (a.user_secs - b.user_secs),
            sys_secs: t.sys_secs + (a.sys_secs - b.sys_secs),
            voluntary: t.voluntary + a.voluntary.saturating_sub(b.voluntary),
            involuntary: t.involuntary + a.involuntary.saturating_sub(b.involuntary),
        })
    }
}

/// What one point's timed steps took.
struct Timed {
    steps: u64,
    secs: f64,
    usage: Option<Usage>,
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
    scene::load(scene_name, &sets).with_context(|| format!("--particles {target}: the scene scaled to it (dx = {dx:.4e} m)"))
}

/// The longest `--seconds` a point is timed for, s.
pub const MAX_SECONDS: f64 = 3600.0;

/// Times whole steps of `stepper` (after 20 warm-up steps) for at least `seconds`
/// and `min_steps`, in batches sized from one short timing so the clock is read rarely
/// (a GPU batch ends with the device idle). Past the scene's end (a drop stretches out
/// of its domain) it starts again from `initial`, untimed. The process's usage is read
/// around each batch, as the clock is.
fn time_steps(stepper: &mut Stepper, initial: &Solver, end: f64, seconds: f64, min_steps: u64) -> anyhow::Result<Timed> {
    let start = SavedState::of(initial);
    stepper.advance(Some(end), 20, None).context("warm-up steps")?;
    let probe = Instant::now();
    let probe_steps = stepper.advance(Some(end), 5, None).context("timed steps")?.steps.max(1);
    let per_step = probe.elapsed().as_secs_f64() / probe_steps as f64;
    let chunk = ((0.25 * seconds / per_step.max(1e-9)) as u64).clamp(1, 10_000);
    let (mut steps, mut secs, mut usage) = (0, 0.0, Some(Usage::default()));
    while steps < min_steps || secs < seconds {
        if crate::progress::interrupt::requested() {
            return Err(crate::progress::interrupt::Interrupted("the bench stopped at a step boundary".into()).into());
        }
        if stepper.time_secs() >= end {
            stepper.restore(&start)?;
        }
        let before = Usage::now();
        let started = Instant::now();
        steps += stepper.advance(Some(end), chunk, None).context("timed steps")?.steps;
        secs += started.elapsed().as_secs_f64();
        usage = Usage::add_since(usage, before, Usage::now());
    }
    Ok(Timed { steps, secs, usage })
}

/// A row's usage fields from a point's timing.
fn usage_fields(t: &Timed) -> (Option<f64>, Option<f64>, Option<u64>, Option<u64>) {
    match t.usage {
        Some(u) => (Some(u.user_secs), Some(u.sys_secs), Some(u.voluntary), Some(u.involuntary)),
        None => (None, None, None, None),
    }
}

fn time_cpu(scene: &Scene, seconds: f64, min_steps: u64) -> anyhow::Result<BenchRow> {
    let initial = Solver::new(scene)?;
    let mut stepper = Stepper::cpu(initial.clone());
    let timed = time_steps(&mut stepper, &initial, scene.time.end, seconds, min_steps)?;
    let (steps, secs) = (timed.steps, timed.secs);
    let (user_secs, sys_secs, voluntary_context_switches, involuntary_context_switches) = usage_fields(&timed);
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
        bytes_per_particle_step: None,
        user_secs,
        sys_secs,
        voluntary_context_switches,
        involuntary_context_switches,
    })
}

#[cfg(feature = "gpu")]
fn time_gpu(ctx: &crate::gpu::GpuContext, scene: &Scene, seconds: f64, min_steps: u64) -> anyhow::Result<BenchRow> {
    use crate::gpu::solver::BYTES_PER_PARTICLE;
    let initial = Solver::new(scene)?;
    let mut stepper = Stepper::gpu(ctx, initial.clone())?;
    let timed = time_steps(&mut stepper, &initial, scene.time.end, seconds, min_steps)?;
    let (steps, secs) = (timed.steps, timed.secs);
    let (user_secs, sys_secs, voluntary_context_switches, involuntary_context_switches) = usage_fields(&timed);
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
        bytes_per_particle_step: counts.map(|c| c.bytes_bound as f64 / n.max(1) as f64),
        user_secs,
        sys_secs,
        voluntary_context_switches,
        involuntary_context_switches,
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
    if args.seconds > MAX_SECONDS {
        bail!("--seconds {:e}: at most {MAX_SECONDS} s a point (an hour)", args.seconds);
    }
    if let Some(p) = args.particles.iter().find(|&&p| p == 0) {
        bail!("--particles {p}: each count must be at least 1");
    }
    crate::cli::start_thread_pool(args.threads)?;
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
        "{:<8} {:>10} {:>9} {:>7} {:>9} {:>16} {:>13} {:>8} {:>7} {:>9}  device",
        "backend", "particles", "dx (m)", "steps", "seconds", "particle-steps/s", "ns/particle", "user s", "sys s", "vol. cs"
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
    let or_dash = |v: Option<String>| v.unwrap_or_else(|| "-".into());
    println!(
        "{:<8} {:>10} {:>9.4} {:>7} {:>9.2} {:>16.3e} {:>13.2} {:>8} {:>7} {:>9}  {}{}",
        r.backend.name(),
        r.particles,
        r.dx,
        r.steps,
        r.seconds,
        r.particle_steps_per_sec,
        1e9 / r.particle_steps_per_sec,
        or_dash(r.user_secs.map(|s| format!("{s:.2}"))),
        or_dash(r.sys_secs.map(|s| format!("{s:.2}"))),
        or_dash(r.voluntary_context_switches.map(|c| c.to_string())),
        r.device,
        r.gpu_bytes.map_or(String::new(), |b| format!(", ~{:.1} MB of buffers", b as f64 / 1e6)),
    );
    if r.backend == SolverKind::Gpu {
        if let (Some(d), Some(p)) = (r.dispatches_per_step, r.compute_passes_per_step) {
            let bytes = r.bytes_per_particle_step.map_or(String::new(), |b| format!(", binding {b:.0} bytes per particle"));
            let passes = if p == 1 { "1 compute pass".to_string() } else { format!("{p} compute passes") };
            println!("         {d} dispatches in {passes} per step{bytes} (counted from a recorded step)");
        }
        print_passes(r);
    }
}
