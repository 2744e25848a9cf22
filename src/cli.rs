//! The command line. The `run` contract (flags and outputs) is documented in the
//! README and kept stable: scripts depend on it.

use crate::run::{run, Backend, RunOptions};
use crate::scene;
use anyhow::{bail, Context};
use clap::{Args, Parser, Subcommand};
use std::path::PathBuf;

#[derive(Debug, Parser)]
#[command(name = "sphlab", version, about = "A 2D weakly compressible SPH laboratory (Monaghan 1994)", arg_required_else_help = true)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run a scene headless; writes DIR/probes.csv and DIR/summary.json.
    Run(RunArgs),
    /// List the built-in scenes.
    Scenes,
    /// Print a scene as resolved (after --set), as TOML.
    Show {
        /// A built-in name (drop, hydrostatic, dam-break) or a path to a TOML file.
        scene: String,
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
    },
}

#[derive(Debug, Args)]
pub struct RunArgs {
    /// A built-in name (drop, hydrostatic, dam-break) or a path to a TOML scene file.
    pub scene: String,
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
}

pub fn main_with(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Scenes => {
            for (name, text) in scene::BUILTIN_SCENES {
                let s = scene::from_toml(name, text, &[])?;
                println!("{name:<12} {}", s.description);
            }
            Ok(())
        }
        Command::Show { scene, set } => {
            let s = scene::load(&scene, &set)?;
            print!("{}", toml::to_string(&s).context("serialising the scene")?);
            Ok(())
        }
        Command::Run(args) => run_command(args),
    }
}

fn run_command(args: RunArgs) -> anyhow::Result<()> {
    if let Some(n) = args.threads {
        if n == 0 {
            bail!("--threads 0: must be at least 1");
        }
        rayon::ThreadPoolBuilder::new().num_threads(n).build_global().context("starting the thread pool")?;
    }
    let scene = scene::load(&args.scene, &args.set)?;
    let out = args.out.unwrap_or_else(|| PathBuf::from("out").join(&scene.name));
    let opts = RunOptions {
        backend: args.backend,
        end_secs: args.end,
        steps: args.steps,
        every_secs: args.every,
        out_dir: Some(out.clone()),
        force: args.force,
        snapshot_every_secs: args.snapshots,
        progress: std::io::IsTerminal::is_terminal(&std::io::stderr()),
    };
    let result = run(&scene, &opts)?;
    let s = &result.summary;
    println!(
        "{}: {} fluid + {} wall particles, {} steps to t = {:.6} s in {:.2} s ({:.3} M particle-steps/s, backend {})",
        s.scene,
        s.particles,
        s.wall_particles,
        s.steps,
        s.sim_time,
        s.wall_secs,
        s.particle_steps_per_sec / 1e6,
        s.backend.name()
    );
    for (name, value) in &s.errors {
        println!("  {name:<28} {value:.6}");
    }
    println!("wrote {}/probes.csv and {}/summary.json", out.display(), out.display());
    if let Some(e) = result.error {
        bail!("the run stopped early: {e}");
    }
    Ok(())
}
