//! The command line. The `run` contract (flags and outputs) is documented in the
//! README and kept stable: scripts depend on it.

use crate::run::{run, Backend, RunOptions};
use crate::scene;
use anyhow::{bail, Context};
use clap::{Args, Parser, Subcommand};
use std::path::PathBuf;

#[derive(Debug, Parser)]
#[command(
    name = "sphlab",
    version,
    about = "A 2D weakly compressible SPH laboratory (Monaghan 1994); without a subcommand it opens the desktop app",
    args_conflicts_with_subcommands = true
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Option<Command>,
    #[command(flatten)]
    pub app: AppArgs,
}

/// The desktop app's options (`sphlab` without a subcommand).
#[derive(Debug, Args)]
pub struct AppArgs {
    /// The scene to open: a built-in name (drop, hydrostatic, dam-break, dam-break-square, dam-break-lobovsky, dam-break-obstacle, pour-and-drain, wave-tank) or a TOML file (default: dam-break).
    #[arg(long, value_name = "NAME|FILE")]
    pub scene: Option<String>,
    /// Quit after N frames.
    #[arg(long, value_name = "N")]
    pub frames: Option<u64>,
    /// Save the last frame (panel included) as a PNG.
    #[arg(long, value_name = "FILE.png")]
    pub screenshot: Option<PathBuf>,
    /// Run exactly N steps per frame (default: as many as fit 12 ms of the frame).
    #[arg(long, value_name = "N")]
    pub steps_per_frame: Option<u32>,
    /// A measured speed/accuracy preset of a built-in scene: fast, balanced or accurate.
    #[arg(long, value_name = "NAME")]
    pub preset: Option<String>,
    /// Which solver runs the steps: auto times both on the scene (at most 0.5 s) and
    /// takes the faster; the panel switches live.
    #[arg(long, value_enum, default_value_t = Backend::Auto)]
    pub solver: Backend,
    /// At exit, write what ran (solver and why, measured rates, frames, steps, times,
    /// pause) to this JSON file.
    #[arg(long, value_name = "FILE.json")]
    pub report: Option<PathBuf>,
    /// Replay timed panel and pointer actions from this TOML file (checked before the
    /// window opens; see the README's app section).
    #[arg(long, value_name = "FILE.toml")]
    pub script: Option<PathBuf>,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run a scene headless; writes DIR/probes.csv and DIR/summary.json.
    Run(RunArgs),
    /// Particle-steps per second of a scene on each backend at several particle counts.
    Bench(crate::bench::BenchArgs),
    /// List the built-in scenes.
    Scenes,
    /// Print a scene as resolved (after --set), as TOML.
    Show {
        /// A built-in name (drop, hydrostatic, dam-break, dam-break-square, dam-break-lobovsky, dam-break-obstacle, pour-and-drain, wave-tank) or a path to a TOML file.
        scene: String,
        /// A preset of a built-in scene (fast, balanced, accurate; seed for a tank scene),
        /// applied before --set.
        #[arg(long, value_name = "NAME")]
        preset: Option<String>,
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
    },
    /// List every scene setting from the one registry: key, unit, range or choices,
    /// default, whether the app changes it live, and a line of doc.
    Settings {
        /// Print a JSON list of objects (key, unit, range or choices, default, live, doc).
        #[arg(long)]
        json: bool,
    },
    /// Run a scene headless and draw its final state to a PNG with the app's render pass.
    #[cfg(feature = "app")]
    Render(RenderArgs),
    /// Run every combination of the varied scene keys; writes DIR/sweep.csv, sweep.png (error
    /// against wall time, the Pareto front marked), pareto.csv and, with dx varied, convergence.csv.
    Sweep(crate::sweep::SweepArgs),
    /// Run a scene at dx, dx / r, dx / r^2 and report, for every measure, the observed
    /// order, the Richardson-extrapolated value and the grid convergence index (GCI).
    Converge(crate::converge::ConvergeArgs),
}

#[cfg(feature = "app")]
#[derive(Debug, Args)]
pub struct RenderArgs {
    /// A built-in name (drop, hydrostatic, dam-break, dam-break-square, dam-break-lobovsky, dam-break-obstacle, pour-and-drain, wave-tank) or a path to a TOML scene file.
    pub scene: String,
    /// Simulated end time, s (default: the scene's time.end).
    #[arg(long, value_name = "SECONDS")]
    pub end: Option<f64>,
    /// The PNG to write.
    #[arg(long, value_name = "FILE.png")]
    pub out: PathBuf,
    /// Override any scene key by its dotted path, as for `run`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Image size, px.
    #[arg(long, value_name = "WxH", default_value = "1280x720", value_parser = parse_size)]
    pub size: (u32, u32),
    /// The field the particles are coloured by.
    #[arg(long, value_enum, default_value_t = ColorBy::Pressure)]
    pub color: ColorBy,
}

/// `--color` of `sphlab render`.
#[cfg(feature = "app")]
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ColorBy {
    Pressure,
    DensityError,
    Speed,
}

#[cfg(feature = "app")]
fn parse_size(text: &str) -> Result<(u32, u32), String> {
    let (w, h) = text.split_once('x').ok_or_else(|| format!("`{text}`: expected WIDTHxHEIGHT, e.g. 1280x720"))?;
    let parse = |v: &str| v.trim().parse::<u32>().map_err(|e| format!("`{text}`: {e}"));
    Ok((parse(w)?, parse(h)?))
}

#[derive(Debug, Args)]
pub struct RunArgs {
    /// A built-in name (drop, hydrostatic, dam-break, dam-break-square, dam-break-lobovsky, dam-break-obstacle, pour-and-drain, wave-tank) or a path to a TOML scene file.
    pub scene: String,
    /// The solver: cpu, gpu, or auto (times both on the scene for at most 0.5 s and
    /// takes the faster; summary.json says which ran and why).
    #[arg(long, value_enum, default_value_t = Backend::Cpu)]
    pub backend: Backend,
    /// Simulated end time, s (default: the scene's time.end).
    #[arg(long, value_name = "SECONDS", conflicts_with = "steps")]
    pub end: Option<f64>,
    /// Stop after N steps instead of at an end time.
    #[arg(long, value_name = "N")]
    pub steps: Option<u64>,
    /// Output folder (default: out/<scene name>).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Interval between probe rows, s (default: the scene's time.output_every).
    #[arg(long, value_name = "SECONDS")]
    pub every: Option<f64>,
    /// Override any scene key by its dotted path: --set dx=0.05 --set viscosity.alpha=0.02.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Also write VTK snapshots (DIR/snapshots.pvd) at this interval, s.
    #[arg(long, value_name = "SECONDS")]
    pub snapshots: Option<f64>,
    /// Replace the outputs of an earlier run in DIR.
    #[arg(long)]
    pub force: bool,
    /// Worker threads for the CPU solver (default: all cores).
    #[arg(long, value_name = "N")]
    pub threads: Option<usize>,
    /// A measured speed/accuracy preset of a built-in scene (fast, balanced, accurate),
    /// applied before --set.
    #[arg(long, value_name = "NAME")]
    pub preset: Option<String>,
}

pub fn main_with(cli: Cli) -> anyhow::Result<()> {
    let Some(command) = cli.command else { return open_app(cli.app) };
    match command {
        Command::Scenes => {
            let width = scene::BUILTIN_SCENES.iter().map(|(name, _)| name.len()).max().unwrap_or(0);
            for (name, text) in scene::BUILTIN_SCENES {
                let s = scene::from_toml(name, text, &[])?;
                println!("{name:<width$}  {}", s.description);
            }
            Ok(())
        }
        Command::Settings { json } => {
            if json {
                println!("{}", serde_json::to_string_pretty(&scene::settings::to_json())?);
            } else {
                print!("{}", scene::settings::to_text());
            }
            Ok(())
        }
        Command::Show { scene, preset, set } => {
            let s = scene::load(&scene, &scene::presets::with_preset(&scene, preset.as_deref(), &set)?)?;
            print!("{}", toml::to_string(&s).context("serialising the scene")?);
            print!("{}", derived_comments(&s));
            Ok(())
        }
        Command::Run(args) => run_command(args),
        Command::Bench(args) => crate::bench::command(args),
        #[cfg(feature = "app")]
        Command::Render(args) => render_command(args),
        Command::Sweep(args) => crate::sweep::command(args),
        Command::Converge(args) => crate::converge::command(args),
    }
}

/// What the solver derives from a scene, as TOML comments after it (`sphlab show`): c0
/// and B, h and the support, the wall model's numbers, the particle and cell counts and
/// the memory each backend would take.
fn derived_comments(s: &scene::Scene) -> String {
    use std::fmt::Write;
    let mut out = String::from("\n# Derived (not scene keys):\n");
    let sizes = s.sizes();
    match crate::sim::SimParams::from_scene(s) {
        Ok(p) => {
            let how = match (s.eos.c0, s.eos.b) {
                (Some(_), _) => "eos.c0",
                (None, Some(_)) => "from eos.b, eq 48",
                (None, None) => "10 v_max, eq 37",
            };
            let _ = writeln!(out, "# c0 = {} m/s ({how}); B = {} Pa (rho0 c0^2 / gamma, eq 48)", p.eos.c0, p.eos.stiffness_b());
            let _ = writeln!(out, "# h = {} m (h_over_dx x dx); kernel support = {} m", p.h, p.support());
            if let Some(lj) = p.walls {
                let _ = writeln!(out, "# Lennard-Jones walls: D = {} m^2/s^2 (eq 41), r0 = {} m", lj.strength, lj.r0);
            }
            if p.density_diffusion > 0.0 && p.ddt_hydro() != glam::Vec2::ZERO {
                let _ = writeln!(out, "# Fourtakas diffusion: rho0 g / c0^2 = {:?} kg/m^3", p.ddt_hydro().to_array());
            }
        }
        Err(e) => {
            let _ = writeln!(out, "# c0, B, h: not derivable: {e}");
        }
    }
    let _ = writeln!(
        out,
        "# particles: {} fluid, {} wall; neighbour grid: {} cells",
        sizes.fluid_particles, sizes.wall_particles, sizes.grid_cells
    );
    // The CPU solver keeps about 150 B per particle (scene::MAX_PARTICLES) and two u32 per
    // cell; the GPU solver's buffers are counted in gpu::solver.
    let cpu = 150.0 * sizes.particles() + 8.0 * sizes.grid_cells;
    let _ = write!(out, "# memory: CPU about {:.1} MB", cpu / 1e6);
    #[cfg(feature = "gpu")]
    {
        use crate::gpu::solver::{BYTES_PER_PARTICLE, BYTES_PER_WALL_PARTICLE, LEAPFROG_BYTES_PER_PARTICLE, TRANSPORT_BYTES_PER_PARTICLE};
        let per = BYTES_PER_PARTICLE
            + if s.time.integrator == scene::Integrator::Leapfrog {
                LEAPFROG_BYTES_PER_PARTICLE
            } else if crate::sim::SimParams::from_scene(s).is_ok_and(|p| crate::sim::transport_continuity(&p)) {
                TRANSPORT_BYTES_PER_PARTICLE
            } else {
                0
            };
        let gpu = per as f64 * sizes.fluid_particles + BYTES_PER_WALL_PARTICLE as f64 * sizes.wall_particles + 8.0 * sizes.grid_cells;
        let _ = write!(out, ", GPU about {:.1} MB", gpu / 1e6);
    }
    out.push('\n');
    out
}

#[cfg(feature = "app")]
fn open_app(args: AppArgs) -> anyhow::Result<()> {
    let source = args.scene.clone().unwrap_or_else(|| crate::app::DEFAULT_SCENE.to_string());
    // Fail before a window opens on a scene (or preset) that does not load.
    scene::load(&source, &scene::presets::with_preset(&source, args.preset.as_deref(), &[])?)?;
    if args.steps_per_frame == Some(0) {
        bail!("--steps-per-frame 0: must be at least 1");
    }
    let script = args.script.as_deref().map(crate::app::script::Script::load).transpose()?;
    crate::app::run(crate::app::AppOptions {
        scene: args.scene,
        frames: args.frames,
        screenshot: args.screenshot,
        steps_per_frame: args.steps_per_frame,
        preset: args.preset,
        solver: args.solver,
        report: args.report,
        script,
    })
}

#[cfg(not(feature = "app"))]
fn open_app(_args: AppArgs) -> anyhow::Result<()> {
    bail!("this sphlab was built without the desktop app (cargo feature `app`); give a subcommand (see `sphlab --help`)")
}

#[cfg(feature = "app")]
fn render_command(args: RenderArgs) -> anyhow::Result<()> {
    use crate::render::ColorField;
    let field = match args.color {
        ColorBy::Pressure => ColorField::Pressure,
        ColorBy::DensityError => ColorField::DensityError,
        ColorBy::Speed => ColorField::Speed,
    };
    let options = crate::app::RenderOptions {
        scene: args.scene,
        set: args.set,
        end_secs: args.end,
        out: args.out,
        width: args.size.0,
        height: args.size.1,
        field,
    };
    println!("{}", crate::app::render_scene(&options)?);
    Ok(())
}

/// `--threads N` of run, bench and sweep: the CPU solver's pool, at least 1 and at most
/// 8 threads a core (64 at least): past that more threads only add switching, and a
/// pool of 100 000 took minutes to start.
pub(crate) fn start_thread_pool(threads: Option<usize>) -> anyhow::Result<()> {
    let Some(n) = threads else { return Ok(()) };
    let cores = std::thread::available_parallelism().map_or(1, |c| c.get());
    let most = (8 * cores).max(64);
    if n == 0 {
        bail!("--threads 0: must be at least 1");
    }
    if n > most {
        bail!(
            "--threads {n}: at most {most} here (the larger of 8 a core, {} on {cores} cores, and 64; more only adds switching)",
            8 * cores
        );
    }
    rayon::ThreadPoolBuilder::new().num_threads(n).build_global().context("starting the thread pool")
}

/// The pressure noise (rms, in rho0 g H) past which `run` warns: about twice the noisiest
/// built-in scene at its defaults (the square dam break, which keeps the seed's
/// pressure: 0.066; the others 0.018 at most).
pub const NOISE_WARNING: f64 = 0.15;
/// The interior suction (lowest interior pressure, in rho0 g H) past which `run` warns:
/// 1.5 times the deepest a built-in scene reaches at its defaults (the square dam
/// break, -3.4; the others -0.7 at most).
pub const SUCTION_WARNING: f64 = -5.0;

/// A warning for a run whose pressure noise or interior suction is far past what the
/// built-in scenes reach, naming the settings that bring them down (docs/pressure.md).
pub fn pressure_warning(errors: &std::collections::BTreeMap<String, f64>) -> Option<String> {
    let noise = errors.get("pressure_noise_rel").copied().filter(|v| *v > NOISE_WARNING);
    let suction = errors.get("min_interior_pressure_rel").copied().filter(|v| *v < SUCTION_WARNING);
    if noise.is_none() && suction.is_none() {
        return None;
    }
    let mut what = Vec::new();
    if let Some(n) = noise {
        what.push(format!("pressure noise {n:.3} rho0 g H (the built-in scenes reach {NOISE_WARNING} at most)"));
    }
    if let Some(p) = suction {
        what.push(format!("interior suction down to {p:.2} rho0 g H (the built-in scenes {SUCTION_WARNING})"));
    }
    Some(format!(
        "{}: try --set riemann.enabled=true (the Riemann-solver pressure), --set boundary.model=mdbc with walls, \
         --set density.diffusion=0.1, or a smaller dx; docs/pressure.md measures each",
        what.join(" and ")
    ))
}

fn run_command(args: RunArgs) -> anyhow::Result<()> {
    start_thread_pool(args.threads)?;
    let sets = scene::presets::with_preset(&args.scene, args.preset.as_deref(), &args.set)?;
    let scene = scene::load(&args.scene, &sets)?;
    let out = args.out.unwrap_or_else(|| PathBuf::from("out").join(&scene.name));
    let opts = RunOptions {
        backend: args.backend,
        end_secs: args.end,
        steps: args.steps,
        every_secs: args.every,
        out_dir: Some(out.clone()),
        force: args.force,
        snapshot_every_secs: args.snapshots,
        progress: crate::progress::on_terminal(),
        progress_parent: None,
    };
    crate::progress::interrupt::install().context("catching Ctrl-C")?;
    let result = run(&scene, &opts)?;
    let s = &result.summary;
    println!(
        "{}: {} fluid + {} wall particles, {} steps to t = {:.6} s in {:.2} s ({:.3} M particle-steps/s, backend {}: {})",
        s.scene,
        s.particles,
        s.wall_particles,
        s.steps,
        s.sim_time,
        s.wall_secs,
        s.particle_steps_per_sec / 1e6,
        s.backend.name(),
        s.backend_reason
    );
    // Each measure in its unit, with its target where the docs hold it to one.
    let width = s.errors.keys().map(|n| n.len()).max().unwrap_or(0);
    for (name, value) in &s.errors {
        let shown = crate::probe::measures::format_value(name, *value);
        match crate::probe::measures::format_target(name, *value) {
            Some(target) => println!("  {name:<width$}  {shown:<18} ({target})"),
            None => println!("  {name:<width$}  {shown}"),
        }
    }
    println!("wrote {}/probes.csv and {}/summary.json", out.display(), out.display());
    if let Some(warning) = pressure_warning(&s.errors) {
        eprintln!("warning: {warning}");
    }
    if let Some(e) = result.error {
        bail!("the run stopped early: {e}");
    }
    if let Some(why) = result.interrupted {
        return Err(crate::progress::interrupt::Interrupted(format!("{why}; summary.json says so (stopped_early)")).into());
    }
    Ok(())
}
