//! `sphlab converge`: a grid-convergence study of one scene. It runs the scene at
//! dx, dx / r, dx / r^2 (and further levels if asked), h / dx fixed and everything else
//! as the scene derives it, and for every scalar measure the runs write (summary.json's
//! errors and values, the last probe row) reports the observed order of convergence,
//! the Richardson-extrapolated value and the fine level's grid convergence index
//! (Roache 1994; the procedure of Celik et al. 2008, "Procedure for estimation and
//! reporting of uncertainty due to discretization in CFD applications", J. Fluids Eng.
//! 130, 078001, with a constant refinement ratio). docs/accuracy.md, "Convergence".
//!
//! Outputs in `--out DIR`: `DIR/level-K/` (each level's probes.csv and summary.json,
//! K = 0 the coarsest), `DIR/converge.json` (and `--json FILE`), `DIR/converge.csv`
//! and `DIR/converge.png`.

use crate::probe::ErrorKind;
use crate::run::{run, Backend, RunOptions};
use crate::scene::{self, Scene};
use crate::sweep::{short, table as text_table};
use anyhow::{bail, Context};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Celik et al.'s (2008) factor of safety for a three-grid study.
pub const SAFETY_FACTOR: f64 = 1.25;

/// The most levels a study runs: each level costs about r^3 times the one before it
/// (r^2 the particles, r the steps), so a fifth level at r = 2 is already 4 096 times
/// the first.
pub const MAX_LEVELS: usize = 5;

#[derive(Debug, clap::Args)]
pub struct ConvergeArgs {
    /// A built-in name or a path to a TOML scene file.
    pub scene: String,
    /// How many resolutions: dx, dx / r, ..., dx / r^(levels - 1) (3 to 5).
    #[arg(long, default_value_t = 3)]
    pub levels: usize,
    /// The refinement ratio r between levels (in (1, 4]).
    #[arg(long, default_value_t = 2.0)]
    pub ratio: f64,
    /// A measured speed/accuracy preset of a built-in scene, applied before --set.
    #[arg(long, value_name = "NAME")]
    pub preset: Option<String>,
    /// Override any scene key, as for `run` (a `dx` given here is the coarsest level's).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// The solver: cpu or gpu (auto times both per level).
    #[arg(long, value_enum, default_value_t = Backend::Cpu)]
    pub backend: Backend,
    /// Simulated end time of every level, s (default: the scene's time.end).
    #[arg(long, value_name = "SECONDS")]
    pub end: Option<f64>,
    /// Also write the study's JSON to this file.
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
    /// Output folder: level-K/ for each level, converge.json, converge.csv, converge.png.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Replace the outputs of an earlier study in DIR.
    #[arg(long)]
    pub force: bool,
    /// Worker threads for the CPU solver (default: all cores).
    #[arg(long, value_name = "N")]
    pub threads: Option<usize>,
}

/// One resolution of the study.
#[derive(Debug, Clone, Serialize)]
pub struct Level {
    /// m
    pub dx: f64,
    pub particles: usize,
    /// Wall-clock time of the level's run, outputs included, s.
    pub wall_secs: f64,
    pub steps: u64,
    /// Why the run stopped before its end, if it did (its measures are then left out).
    pub stopped_early: Option<String>,
    /// The folder holding the level's probes.csv and summary.json.
    pub dir: String,
}

/// How a measure's three finest values behave as dx shrinks (Celik et al. 2008, with
/// e21 = f2 - f1 and e32 = f3 - f2, f1 the finest).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Behaviour {
    /// 0 < e21 / e32 < 1: the change shrinks with dx, an order follows.
    Monotone { order: f64 },
    /// Both changes are at round-off: the value no longer moves.
    Converged,
    /// e21 / e32 < 0: the change flips sign between levels.
    Oscillatory,
    /// |e21| >= |e32|: the change does not shrink.
    Divergent,
}

/// Classifies three values, coarse to fine, refined by `ratio`.
pub fn behaviour(coarse: f64, mid: f64, fine: f64, ratio: f64) -> Behaviour {
    let (e32, e21) = (mid - coarse, fine - mid);
    let scale = coarse.abs().max(mid.abs()).max(fine.abs());
    // Changes below a few f32 ulps of the values' scale are round-off.
    let tiny = 1e-6 * scale + f64::MIN_POSITIVE;
    if e21.abs() <= tiny && e32.abs() <= tiny {
        return Behaviour::Converged;
    }
    if e21.abs() <= tiny {
        // The fine pair agree while the coarse pair did not: converged at least as fast
        // as the coarse change suggests; no finite order can be read.
        return Behaviour::Converged;
    }
    let q = e21 / e32;
    if !q.is_finite() || q < 0.0 {
        return Behaviour::Oscillatory;
    }
    if q >= 1.0 {
        return Behaviour::Divergent;
    }
    Behaviour::Monotone { order: (1.0 / q).ln() / ratio.ln() }
}

/// One measure of the study.
#[derive(Debug, Clone, Serialize)]
pub struct Measure {
    /// Coarse to fine; null where a level did not report it.
    pub values: Vec<Option<f64>>,
    /// The observed order p from the three finest levels.
    pub observed_order: Option<f64>,
    /// Richardson's extrapolation f1 + (f1 - f2) / (r^p - 1).
    pub extrapolated: Option<f64>,
    /// GCI_fine = 1.25 |f1 - f2| / (r^p - 1), in the measure's units.
    pub gci_fine: Option<f64>,
    /// GCI_fine relative to |f1| (Celik et al.'s form).
    pub gci_fine_rel: Option<f64>,
    /// Where the scene has a reference: the extrapolated value's error against it (the
    /// model's error apart from the discretisation's). For an error measure this is the
    /// extrapolated error itself; for a value with a reference value, (f_ext - ref) / ref.
    pub reference_error: Option<f64>,
    /// "monotone", "converged", "oscillatory", "divergent" or "missing".
    pub behaviour: &'static str,
    /// Why the order, extrapolation or GCI is null, where it is.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
}

impl Measure {
    /// The study of one measure's values (coarse to fine) at refinement `ratio`.
    /// `reference`: what the extrapolated value is compared with (None: no reference;
    /// `Reference::Error` for a measure that is itself an error).
    pub fn new(values: Vec<Option<f64>>, ratio: f64, reference: Reference) -> Self {
        let mut m = Measure {
            values,
            observed_order: None,
            extrapolated: None,
            gci_fine: None,
            gci_fine_rel: None,
            reference_error: None,
            behaviour: "missing",
            reason: None,
        };
        let n = m.values.len();
        let finest: Option<Vec<f64>> = m.values[n.saturating_sub(3)..].iter().copied().collect();
        let Some([f3, f2, f1]) = finest.as_deref().filter(|v| v.len() == 3).map(|v| [v[0], v[1], v[2]]) else {
            m.reason = Some("fewer than three finished levels report it".into());
            return m;
        };
        match behaviour(f3, f2, f1, ratio) {
            Behaviour::Monotone { order } => {
                let denom = ratio.powf(order) - 1.0;
                m.behaviour = "monotone";
                m.observed_order = Some(order);
                m.extrapolated = Some(f1 + (f1 - f2) / denom);
                let gci = SAFETY_FACTOR * (f1 - f2).abs() / denom;
                m.gci_fine = Some(gci);
                m.gci_fine_rel = (f1 != 0.0).then(|| gci / f1.abs());
            }
            Behaviour::Converged => {
                m.behaviour = "converged";
                m.extrapolated = Some(f1);
                m.gci_fine = Some(0.0);
                m.gci_fine_rel = (f1 != 0.0).then_some(0.0);
                m.reason = Some("the finest values agree to round-off: no order can be read".into());
            }
            Behaviour::Oscillatory => {
                m.behaviour = "oscillatory";
                m.reason = Some(format!(
                    "oscillatory convergence: the change flips sign between levels ({}); refine further or use more levels",
                    trail(f3, f2, f1)
                ));
            }
            Behaviour::Divergent => {
                m.behaviour = "divergent";
                m.reason = Some(format!(
                    "not converging: the change does not shrink with dx ({}); the coarse levels are outside the asymptotic range",
                    trail(f3, f2, f1)
                ));
            }
        }
        m.reference_error = match (reference, m.extrapolated) {
            (Reference::Error, Some(e)) => Some(e),
            (Reference::Value(r), Some(e)) if r != 0.0 => Some((e - r) / r.abs()),
            _ => None,
        };
        m
    }
}

/// Three values, coarse to fine, as a reason quotes them.
fn trail(coarse: f64, mid: f64, fine: f64) -> String {
    format!("{} -> {} -> {}", short(coarse), short(mid), short(fine))
}

/// What a measure's extrapolated value is compared with.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Reference {
    None,
    /// The measure is an error against the scene's reference: its limit is the model error.
    Error,
    /// The reference's own value of the measure.
    Value(f64),
}

/// The whole study, as converge.json holds it.
#[derive(Debug, Clone, Serialize)]
pub struct Study {
    pub scene: String,
    pub ratio: f64,
    pub levels: Vec<Level>,
    pub measures: BTreeMap<String, Measure>,
}

/// The scene at each level's dx (m), coarse to fine, with h / dx as the scene has it.
pub fn level_scenes(name: &str, sets: &[String], levels: usize, ratio: f64) -> anyhow::Result<Vec<(f64, Scene)>> {
    if !(3..=MAX_LEVELS).contains(&levels) {
        bail!("--levels {levels}: give 3 to {MAX_LEVELS} (three for an order, each more costs about r^3 times the last)");
    }
    if !(ratio.is_finite() && ratio > 1.0 && ratio <= 4.0) {
        bail!("--ratio {ratio}: must be a number in (1, 4] (2 halves dx at each level)");
    }
    let base = scene::load(name, sets)?;
    // dx as the file gives it (0.01, not the f32's 0.009999999776).
    let dx0: f64 = base.dx.to_string().parse().unwrap_or(base.dx as f64);
    (0..levels)
        .map(|k| {
            let dx = dx0 / ratio.powi(k as i32);
            let mut overrides = sets.to_vec();
            overrides.push(format!("dx={dx}"));
            Ok((dx, scene::load(name, &overrides).with_context(|| format!("level {k} (dx = {} m)", short(dx)))?))
        })
        .collect()
}

/// Every scalar a finished run reports: its summary's errors and values, then its last
/// probe row as `final_<column>`. Counts of compared points (they measure the
/// reference's table) and of particles (the discretisation itself) are left out.
fn scalars(summary: &crate::run::Summary) -> BTreeMap<String, f64> {
    let mut out: BTreeMap<String, f64> =
        summary.errors.iter().filter(|(k, _)| !k.ends_with("_points_compared")).map(|(k, v)| (k.clone(), *v)).collect();
    for (k, v) in summary.final_probes.iter().filter(|(k, _)| !k.ends_with("particles")) {
        out.insert(format!("final_{k}"), *v);
    }
    out.retain(|_, v| v.is_finite());
    out
}

/// Runs the study and writes its outputs.
pub fn study(args: &ConvergeArgs) -> anyhow::Result<Study> {
    let sets = scene::presets::with_preset(&args.scene, args.preset.as_deref(), &args.set)?;
    let scenes = level_scenes(&args.scene, &sets, args.levels, args.ratio)?;
    let out = &args.out;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let json_path = out.join("converge.json");
    if json_path.exists() && !args.force {
        bail!("{} already holds a study (converge.json); pass --force to replace it or choose another --out", out.display());
    }
    let first = &scenes[0].1;
    let kinds: BTreeMap<String, ErrorKind> = crate::sweep::error_columns(first)?.into_iter().collect();
    let probes = crate::probe::Probes::new(first, &crate::sim::params::SimParams::from_scene(first)?);
    let reference_values = probes.reference_values();

    let shown = crate::progress::on_terminal();
    let (bars, bar) = crate::progress::count_bar(shown, scenes.len() as u64, "levels");
    let mut levels = Vec::new();
    let mut per_level: Vec<Option<BTreeMap<String, f64>>> = Vec::new();
    for (k, (dx, scene)) in scenes.iter().enumerate() {
        let dx = *dx;
        if crate::progress::interrupt::requested() {
            bail!(crate::progress::interrupt::Interrupted(format!(
                "interrupted before level {k}; the levels so far are in {}",
                out.display()
            )));
        }
        bar.set_message(format!("dx = {} m", short(dx)));
        let dir = out.join(format!("level-{k}"));
        let opts = RunOptions {
            backend: args.backend,
            end_secs: args.end,
            out_dir: Some(dir.clone()),
            force: args.force,
            progress: shown,
            progress_parent: Some(bars.clone()),
            ..RunOptions::default()
        };
        let result = run(scene, &opts).with_context(|| format!("level {k} (dx = {} m)", short(dx)))?;
        let s = &result.summary;
        let finished = s.stopped_early.is_none() && result.interrupted.is_none();
        let line = format!(
            "level {k}: dx = {} m, {} particles, {} steps in {:.1} s{}",
            short(dx),
            s.particles,
            s.steps,
            s.wall_secs,
            s.stopped_early.as_deref().map(|w| format!(" (stopped early: {w})")).unwrap_or_default()
        );
        if shown {
            bar.println(line);
        } else {
            eprintln!("{line}");
        }
        per_level.push(finished.then(|| scalars(s)));
        levels.push(Level {
            dx,
            particles: s.particles,
            wall_secs: s.wall_secs,
            steps: s.steps,
            stopped_early: s.stopped_early.clone(),
            dir: dir.display().to_string(),
        });
        bar.inc(1);
        if let Some(why) = result.interrupted {
            bail!(crate::progress::interrupt::Interrupted(format!("{why}; the levels so far are in {}", out.display())));
        }
    }
    bar.finish_and_clear();

    let mut names: Vec<String> = per_level.iter().flatten().flat_map(|m| m.keys().cloned()).collect();
    names.sort();
    names.dedup();
    let measures = names
        .into_iter()
        .map(|name| {
            let values = per_level.iter().map(|m| m.as_ref().and_then(|m| m.get(&name).copied())).collect();
            let reference = match (kinds.get(&name), reference_values.get(&name)) {
                (_, Some(r)) => Reference::Value(*r),
                (Some(ErrorKind::Error), _) if is_reference_error(&name) => Reference::Error,
                _ => Reference::None,
            };
            let m = Measure::new(values, args.ratio, reference);
            (name, m)
        })
        .collect();
    let study = Study { scene: first.name.clone(), ratio: args.ratio, levels, measures };
    write_outputs(&study, out, args.json.as_deref())?;
    Ok(study)
}

/// An error measure against the scene's reference (not a noise or suction measure,
/// which have no reference: their limit is not a model error).
fn is_reference_error(name: &str) -> bool {
    !(name.starts_with("pressure_noise") || name.starts_with("min_interior_pressure"))
}

fn write_outputs(study: &Study, out: &Path, json: Option<&Path>) -> anyhow::Result<()> {
    let text = serde_json::to_string_pretty(study).context("serialising the study")?;
    let mut paths = vec![out.join("converge.json")];
    paths.extend(json.map(Path::to_path_buf));
    for p in &paths {
        if let Some(parent) = p.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(parent).with_context(|| format!("creating {}", parent.display()))?;
        }
        crate::run::write_atomic(p, text.as_bytes())?;
    }
    crate::run::write_atomic(&out.join("converge.csv"), csv(study).as_bytes())?;
    crate::run::write_atomic(&out.join("converge.png"), &plot::converge_png(study))?;
    Ok(())
}

fn cell(v: Option<f64>) -> String {
    v.map_or(String::new(), |v| format!("{v}"))
}

/// converge.csv: a row per measure.
pub fn csv(study: &Study) -> String {
    let n = study.levels.len();
    let mut s = String::from("measure");
    for k in 0..n {
        s += &format!(",value_{k}");
    }
    s += ",behaviour,observed_order,extrapolated,gci_fine,gci_fine_rel,reference_error\n";
    for (name, m) in &study.measures {
        s += name;
        for v in &m.values {
            s += &format!(",{}", cell(*v));
        }
        s += &format!(
            ",{},{},{},{},{},{}\n",
            m.behaviour,
            cell(m.observed_order),
            cell(m.extrapolated),
            cell(m.gci_fine),
            cell(m.gci_fine_rel),
            cell(m.reference_error)
        );
    }
    s
}

/// The table `sphlab converge` prints.
pub fn table(study: &Study) -> String {
    let mut header = vec!["measure".to_string()];
    header.extend(study.levels.iter().map(|l| format!("dx={}", short(l.dx))));
    header.extend(["order", "extrapolated", "GCI_fine", "GCI %", "vs reference"].map(String::from));
    let rows: Vec<Vec<String>> = study
        .measures
        .iter()
        .map(|(name, m)| {
            let mut r = vec![name.clone()];
            r.extend(m.values.iter().map(|v| v.map_or("-".into(), short)));
            r.push(m.observed_order.map_or_else(|| m.behaviour.to_string(), |p| format!("{p:.2}")));
            r.push(m.extrapolated.map_or("-".into(), short));
            r.push(m.gci_fine.map_or("-".into(), short));
            r.push(m.gci_fine_rel.map_or("-".into(), |g| format!("{:.2}", 100.0 * g)));
            r.push(m.reference_error.map_or("-".into(), short));
            r
        })
        .collect();
    text_table(&header, &rows)
}

/// `sphlab converge`.
pub fn command(args: ConvergeArgs) -> anyhow::Result<()> {
    crate::cli::start_thread_pool(args.threads)?;
    crate::progress::interrupt::install().context("catching Ctrl-C")?;
    let study = study(&args)?;
    println!("{}: grid convergence, r = {}", study.scene, short(study.ratio));
    for (k, l) in study.levels.iter().enumerate() {
        println!("  level {k}: dx = {} m, {} particles, {:.1} s", short(l.dx), l.particles, l.wall_secs);
    }
    print!("{}", table(&study));
    let unresolved: Vec<&str> = study.measures.iter().filter(|(_, m)| m.observed_order.is_none()).map(|(_, m)| m.behaviour).collect();
    if !unresolved.is_empty() {
        println!("{} measure(s) without an order: converge.json gives each one's reason", unresolved.len());
    }
    let mut wrote = vec![args.out.join("converge.json"), args.out.join("converge.csv"), args.out.join("converge.png")];
    wrote.extend(args.json.clone());
    println!("wrote {}", wrote.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", "));
    Ok(())
}

pub mod plot;

#[cfg(test)]
mod tests {
    use super::*;

    /// f(dx) = 1 + 0.3 dx^2 sampled at dx = 0.4, 0.2, 0.1: order 2, limit 1.
    #[test]
    fn richardson_recovers_a_known_order_and_limit() {
        let f = |dx: f64| 1.0 + 0.3 * dx * dx;
        let m = Measure::new(vec![Some(f(0.4)), Some(f(0.2)), Some(f(0.1))], 2.0, Reference::Value(1.0));
        assert_eq!(m.behaviour, "monotone");
        assert!((m.observed_order.unwrap() - 2.0).abs() < 1e-9);
        assert!((m.extrapolated.unwrap() - 1.0).abs() < 1e-12);
        // GCI = 1.25 |f1 - f2| / (2^2 - 1) = 1.25 * 0.3 * (0.04 - 0.01) / 3.
        assert!((m.gci_fine.unwrap() - 1.25 * 0.3 * 0.03 / 3.0).abs() < 1e-12);
        assert!(m.reference_error.unwrap().abs() < 1e-12);
    }

    #[test]
    fn a_ratio_other_than_two_and_a_model_error() {
        // f = 2 + dx^1.5 at r = 1.5: the limit is 2, 5 % off a reference of 2/1.05.
        let f = |dx: f64| 2.0 + dx.powf(1.5);
        let dx = [0.09, 0.06, 0.04];
        let m = Measure::new(dx.iter().map(|d| Some(f(*d))).collect(), 1.5, Reference::Value(2.0 / 1.05));
        assert!((m.observed_order.unwrap() - 1.5).abs() < 1e-9);
        assert!((m.reference_error.unwrap() - 0.05).abs() < 1e-9);
    }

    #[test]
    fn oscillatory_divergent_and_converged_are_named_and_null() {
        let osc = Measure::new(vec![Some(1.0), Some(1.2), Some(1.1)], 2.0, Reference::Error);
        assert_eq!(osc.behaviour, "oscillatory");
        assert!(osc.observed_order.is_none() && osc.extrapolated.is_none() && osc.gci_fine.is_none());
        assert!(osc.reason.as_deref().unwrap().contains("oscillatory"));
        let div = Measure::new(vec![Some(1.0), Some(1.1), Some(1.3)], 2.0, Reference::Error);
        assert_eq!(div.behaviour, "divergent");
        assert!(div.observed_order.is_none() && div.reason.is_some());
        let same = Measure::new(vec![Some(0.5), Some(0.5), Some(0.5)], 2.0, Reference::Error);
        assert_eq!(same.behaviour, "converged");
        assert_eq!((same.extrapolated, same.gci_fine), (Some(0.5), Some(0.0)));
        // An error measure's limit is the model error.
        assert_eq!(same.reference_error, Some(0.5));
    }

    #[test]
    fn a_missing_level_leaves_the_measure_without_an_order() {
        let m = Measure::new(vec![Some(1.0), None, Some(1.1)], 2.0, Reference::None);
        assert_eq!(m.behaviour, "missing");
        assert!(m.observed_order.is_none() && m.reason.is_some());
        // With four levels the three finest decide.
        let f = |dx: f64| 3.0 - dx;
        let m = Measure::new(vec![None, Some(f(0.4)), Some(f(0.2)), Some(f(0.1))], 2.0, Reference::None);
        assert!((m.observed_order.unwrap() - 1.0).abs() < 1e-9);
        assert!(m.reference_error.is_none());
    }

    #[test]
    fn levels_refine_dx_and_keep_h_over_dx() {
        let scenes = level_scenes("dam-break", &[], 3, 2.0).unwrap();
        let dx: Vec<f32> = scenes.iter().map(|(_, s)| s.dx).collect();
        assert!((dx[0] / dx[1] - 2.0).abs() < 1e-5 && (dx[1] / dx[2] - 2.0).abs() < 1e-5, "{dx:?}");
        assert!(scenes.iter().all(|(d, s)| s.h_over_dx == scenes[0].1.h_over_dx && (*d as f32 - s.dx).abs() < 1e-9));
        assert!(level_scenes("dam-break", &[], 2, 2.0).unwrap_err().to_string().contains("--levels 2"));
        assert!(level_scenes("dam-break", &[], 3, 1.0).unwrap_err().to_string().contains("--ratio 1"));
        assert!(level_scenes("dam-break", &[], 3, f64::NAN).is_err());
    }
}
