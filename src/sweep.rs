//! Speed/accuracy sweeps (issue 5): `sphlab sweep SCENE --vary KEY=V1,V2,... --out DIR`
//! runs every combination of the varied scene keys (and backends) in memory and writes
//!
//! - `DIR/sweep.csv`: one row per run, flushed row by row: every varied key, `backend`,
//!   `particles`, `wall_particles`, `steps`, `sim_time`, `wall_secs`,
//!   `particle_steps_per_sec`, each error and measured value of the scene
//!   ([`error_columns`]: the case's, each point probe's with a reference curve, the
//!   pressure noise), `stopped_early`. Only finite numbers: a run that failed has its
//!   reason in `stopped_early` and empty error cells;
//! - `DIR/sweep.png`: the plotted error (log; `--error`: an error, never a measured
//!   value) against wall time (log), one point per run, the Pareto front (no other run
//!   is both faster and more accurate) marked and joined;
//! - `DIR/pareto.csv`: the front's rows, fastest first;
//! - `DIR/convergence.csv` (when `dx` is varied): for each error and each group of runs
//!   that differ only in dx, the slope of log(error) against log(dx) (errors only).
//!
//! The varied values go through the same override path as `--set`, so a bad key or
//! value is reported by the scene's own validation, naming the key; every combination
//! is loaded and validated before the first run starts.

use crate::probe::{ErrorKind, Probes};
use crate::run::{run, Backend, RunOptions};
use crate::scene::{self, Case, Scene, SceneError};
use crate::sim::SimParams;
use anyhow::Context;
use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// `sphlab sweep`'s arguments.
#[derive(Debug, clap::Args)]
pub struct SweepArgs {
    /// A built-in name (drop, hydrostatic, dam-break, dam-break-square, dam-break-lobovsky, dam-break-obstacle, pour-and-drain, wave-tank) or a path to a TOML scene file.
    pub scene: String,
    /// A scene key (dotted, as for --set) and its values: --vary dx=0.1,0.05 --vary kernel=wendland-c2,cubic-spline.
    /// Every combination of the varied keys runs.
    #[arg(long = "vary", value_name = "KEY=V1,V2,...", required = true)]
    pub vary: Vec<String>,
    /// The backends each combination runs on, comma-separated.
    /// `auto` runs each combination on the faster solver, measured on it.
    #[arg(long, value_enum, value_delimiter = ',', default_value = "cpu", value_name = "cpu,gpu,auto")]
    pub backend: Vec<Backend>,
    /// Simulated end time of every run, s (default: the scene's time.end).
    #[arg(long, value_name = "SECONDS")]
    pub end: Option<f64>,
    /// Override a scene key for every run, as for `run`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// The error plotted and used for the Pareto front (default: the scene's primary error:
    /// drop semi_major_rel_err_at_3.8ms, hydrostatic band_pressure_rel_err, dam-break front_rms_err,
    /// else the first point probe's, else pressure_noise_mean). Any error of the scene: also each
    /// point probe's with a reference curve (NAME_plateau_rel_err, NAME_onset_rel_err,
    /// NAME_rms_err, e.g. P3_rms_err of dam-break-lobovsky) and the pressure noise
    /// (pressure_noise_rel, pressure_noise_mean). Measured values (NAME_plateau, NAME_onset,
    /// min_interior_pressure, ...) are columns of sweep.csv only.
    #[arg(long, value_name = "NAME")]
    pub error: Option<String>,
    /// Output folder: sweep.csv, sweep.png, pareto.csv and (with dx varied) convergence.csv.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Replace the outputs of an earlier sweep in DIR.
    #[arg(long)]
    pub force: bool,
    /// Run nothing: redraw sweep.png, pareto.csv and convergence.csv from DIR/sweep.csv of an
    /// earlier sweep with the same scene and --vary keys (e.g. to plot another --error).
    #[arg(long, conflicts_with = "force")]
    pub replot: bool,
    /// Worker threads for the CPU solver (default: all cores).
    #[arg(long, value_name = "N")]
    pub threads: Option<usize>,
}

#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    #[error("--vary {arg}: {message}")]
    BadVary { arg: String, message: String },
    #[error("--vary {key}={value}: {message}")]
    BadValue { key: String, value: String, message: String },
    #[error("the combination {combination}: {message}")]
    BadCombination { combination: String, message: String },
    #[error(transparent)]
    Scene(#[from] SceneError),
    #[error("--end {0}: must be a finite number > 0")]
    BadEnd(f64),
    #[error("--error {name}: the {scene} scene has no such error; choose one of {allowed}")]
    UnknownError { name: String, scene: String, allowed: String },
    #[error("--error {name}: a measured value of the {scene} scene, not an error (it is written to sweep.csv, never plotted or fitted); choose one of {allowed}")]
    NotAnError { name: String, scene: String, allowed: String },
    #[error("--error {name}: no run measured it{hint}; sweep.csv is written, the plot and the Pareto front are not")]
    NotMeasured { name: String, hint: String },
    #[error("{path} already holds a sweep (sweep.csv); pass --force to replace it or choose another --out")]
    OutputExists { path: String },
    #[error("{count} runs: a sweep may have at most {MAX_RUNS}; vary fewer keys or values")]
    TooManyRuns { count: usize },
    #[error("{path}: {source}")]
    Io { path: String, source: std::io::Error },
    #[error("--replot: {path}: {message}")]
    BadReplot { path: String, message: String },
}

/// The most runs one sweep may ask for.
pub const MAX_RUNS: usize = 10_000;

/// One `--vary KEY=V1,V2,...`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Vary {
    pub key: String,
    pub values: Vec<String>,
}

/// Parses `KEY=V1,V2,...` (the values are checked against the scene later, by [`plan`]).
pub fn parse_vary(arg: &str) -> Result<Vary, SweepError> {
    let bad = |message: String| SweepError::BadVary { arg: arg.to_string(), message };
    let (key, list) = arg.split_once('=').ok_or_else(|| bad("expected KEY=V1,V2,..., e.g. dx=0.1,0.05".into()))?;
    let key = key.trim();
    if key.is_empty() {
        return Err(bad("empty key: expected KEY=V1,V2,..., e.g. dx=0.1,0.05".into()));
    }
    if key == "backend" {
        return Err(bad("`backend` is not a scene key: give the backends with --backend cpu,gpu".into()));
    }
    if list.trim().is_empty() {
        return Err(bad(format!("`{key}` has no values: give at least one, e.g. {key}=V1,V2")));
    }
    let values: Vec<String> = list.split(',').map(|v| v.trim().to_string()).collect();
    if let Some(i) = values.iter().position(String::is_empty) {
        return Err(bad(format!(
            "`{key}` has an empty value (value {} of {}): write {key}=V1,V2,... without empty entries",
            i + 1,
            values.len()
        )));
    }
    for (i, v) in values.iter().enumerate() {
        if values[..i].contains(v) {
            return Err(bad(format!("`{key}` lists `{v}` twice")));
        }
    }
    Ok(Vary { key: key.to_string(), values })
}

/// Every name `probe::Probes::errors` can report for `scene`, in the column order of
/// `sweep.csv` (the case's errors first, its primary one leading; then each point probe's
/// with a reference curve; then the pressure-noise measures), each with its kind: an
/// error (plotted and fitted) or a measured value (a column of `sweep.csv` only).
/// Err when the scene's solver parameters cannot be built (no `eos.c0` to derive), as
/// `run` would fail on it.
pub fn error_columns(scene: &Scene) -> Result<Vec<(String, ErrorKind)>, SceneError> {
    Ok(Probes::new(scene, &SimParams::from_scene(scene)?).error_names())
}

/// Every error and measured value a run of `scene` can report: the error columns of
/// `sweep.csv`, in order. `tests/sweep.rs` checks this list against what real runs report.
pub fn error_names(scene: &Scene) -> Result<Vec<String>, SceneError> {
    Ok(error_columns(scene)?.into_iter().map(|(n, _)| n).collect())
}

/// The errors a sweep of `scene` may plot and fit (`--error`): the names of
/// [`error_names`] that are errors, not measured values.
pub fn plottable_errors(scene: &Scene) -> Result<Vec<String>, SceneError> {
    Ok(error_columns(scene)?.into_iter().filter(|(_, k)| *k == ErrorKind::Error).map(|(n, _)| n).collect())
}

/// What a sweep runs, validated: the scenes of every combination, in order (the first
/// `--vary` varies slowest), each to run on every backend.
#[derive(Debug, Clone)]
pub struct Plan {
    pub scene_name: String,
    pub case: Case,
    pub keys: Vec<String>,
    /// One entry per combination: the value of each key, and the scene it gives.
    pub combinations: Vec<(Vec<String>, Scene)>,
    pub backends: Vec<Backend>,
    pub end_secs: Option<f64>,
    /// The error columns of `sweep.csv`: [`error_columns`] of the first combination (all
    /// combinations share the scene's probes).
    pub errors: Vec<(String, ErrorKind)>,
    /// The error plotted and fitted for the front, and whether the user chose it.
    pub primary: Option<String>,
    pub primary_chosen: bool,
}

impl Plan {
    pub fn runs(&self) -> usize {
        self.combinations.len() * self.backends.len()
    }

    /// Every error column of `sweep.csv`, errors and measured values, in order.
    pub fn error_names(&self) -> Vec<&str> {
        self.errors.iter().map(|(n, _)| n.as_str()).collect()
    }

    /// The columns that are errors: those a sweep may plot and fit.
    pub fn plottable(&self) -> Vec<&str> {
        self.errors.iter().filter(|(_, k)| *k == ErrorKind::Error).map(|(n, _)| n.as_str()).collect()
    }
}

/// The error of loading the scene with `overrides`, the last of which is the varied
/// `key=value`: a `--vary` error naming the key when the scene blames that value, else
/// the error of the scene (a bad --set) or of the combination.
fn value_error(e: SceneError, key: &str, value: &str, set: &[String], overrides: &[String]) -> SweepError {
    let assignment = format!("{key}={value}");
    let within = |field: &str| field == key || field.starts_with(&format!("{key}.")) || key.starts_with(&format!("{field}."));
    match e {
        SceneError::BadOverride { assignment: a, message } if a == assignment => {
            SweepError::BadValue { key: key.to_string(), value: value.to_string(), message }
        }
        SceneError::Invalid { ref field, .. } if within(field) => {
            SweepError::BadValue { key: key.to_string(), value: value.to_string(), message: e.to_string() }
        }
        SceneError::BadOverride { ref assignment, .. } if set.contains(assignment) => SweepError::Scene(e),
        SceneError::UnknownScene(_) | SceneError::Io { .. } | SceneError::Parse { .. } => SweepError::Scene(e),
        other => SweepError::BadCombination { combination: overrides[set.len()..].join(" "), message: other.to_string() },
    }
}

/// Loads and validates every combination before anything runs.
pub fn plan(
    scene_name: &str,
    varies: &[String],
    set: &[String],
    backends: &[Backend],
    end_secs: Option<f64>,
    error: Option<&str>,
) -> Result<Plan, SweepError> {
    let varies: Vec<Vary> = varies.iter().map(|v| parse_vary(v)).collect::<Result<_, _>>()?;
    if varies.is_empty() {
        return Err(SweepError::BadVary { arg: String::new(), message: "give at least one --vary KEY=V1,V2,...".into() });
    }
    for (i, v) in varies.iter().enumerate() {
        if varies[..i].iter().any(|w| w.key == v.key) {
            return Err(SweepError::BadVary {
                arg: format!("{}={}", v.key, v.values.join(",")),
                message: format!("`{}` is varied twice: give all its values in one --vary", v.key),
            });
        }
        let set_keys = set.iter().map(|s| s.split_once('=').map_or(s.as_str(), |(k, _)| k).trim());
        if set_keys.clone().any(|k| k == v.key) {
            return Err(SweepError::BadVary {
                arg: format!("{}={}", v.key, v.values.join(",")),
                message: format!("`{}` is also given with --set: give it one way", v.key),
            });
        }
    }
    if let Some(e) = end_secs {
        if !(e.is_finite() && e > 0.0) {
            return Err(SweepError::BadEnd(e));
        }
    }
    // Each value with the other keys at their first values, so a bad key or value is
    // named by itself (the scene with --set alone need not be valid: --vary time.dt=...
    // --set time.mode=fixed).
    for (k, v) in varies.iter().enumerate() {
        for value in &v.values {
            let mut overrides = set.to_vec();
            overrides.extend(varies.iter().enumerate().filter(|(j, _)| *j != k).map(|(_, w)| format!("{}={}", w.key, w.values[0])));
            overrides.push(format!("{}={value}", v.key));
            scene::load(scene_name, &overrides).map_err(|e| value_error(e, &v.key, value, set, &overrides))?;
        }
    }
    let count = varies.iter().map(|v| v.values.len()).try_fold(1usize, |n, m| n.checked_mul(m)).unwrap_or(usize::MAX);
    let mut backends_unique: Vec<Backend> = Vec::new();
    for b in backends {
        if !backends_unique.contains(b) {
            backends_unique.push(*b);
        }
    }
    if backends_unique.is_empty() {
        backends_unique.push(Backend::Cpu);
    }
    if count.saturating_mul(backends_unique.len()) > MAX_RUNS {
        return Err(SweepError::TooManyRuns { count: count.saturating_mul(backends_unique.len()) });
    }
    let mut combinations = Vec::with_capacity(count);
    for index in 0..count {
        // Mixed radix, the last --vary fastest.
        let mut rest = index;
        let mut values = vec![String::new(); varies.len()];
        for (k, v) in varies.iter().enumerate().rev() {
            values[k] = v.values[rest % v.values.len()].clone();
            rest /= v.values.len();
        }
        let mut overrides = set.to_vec();
        overrides.extend(varies.iter().zip(&values).map(|(v, value)| format!("{}={value}", v.key)));
        let scene = scene::load(scene_name, &overrides).map_err(|e| SweepError::BadCombination {
            combination: describe(&varies.iter().map(|v| v.key.clone()).collect::<Vec<_>>(), &values),
            message: e.to_string(),
        })?;
        combinations.push((values, scene));
    }
    let errors = error_columns(&combinations[0].1).map_err(|e| SweepError::BadCombination {
        combination: describe(&varies.iter().map(|v| v.key.clone()).collect::<Vec<_>>(), &combinations[0].0),
        message: e.to_string(),
    })?;
    let scene_name = combinations[0].1.name.clone();
    let (primary, primary_chosen) = match error {
        Some(name) => (Some(choose_error(name, &errors, &scene_name)?), true),
        None => (errors.iter().find(|(_, k)| *k == ErrorKind::Error).map(|(n, _)| n.clone()), false),
    };
    Ok(Plan {
        scene_name,
        case: combinations[0].1.case,
        keys: varies.into_iter().map(|v| v.key).collect(),
        combinations,
        backends: backends_unique,
        end_secs,
        errors,
        primary,
        primary_chosen,
    })
}

/// `--error NAME`: NAME if it is one of the scene's errors, else the refusal naming them.
fn choose_error(name: &str, errors: &[(String, ErrorKind)], scene: &str) -> Result<String, SweepError> {
    let allowed: Vec<&str> = errors.iter().filter(|(_, k)| *k == ErrorKind::Error).map(|(n, _)| n.as_str()).collect();
    let list = if allowed.is_empty() { "(none: this scene has no reference)".into() } else { allowed.join(", ") };
    match errors.iter().find(|(n, _)| n == name) {
        Some((n, ErrorKind::Error)) => Ok(n.clone()),
        Some((_, ErrorKind::Value)) => Err(SweepError::NotAnError { name: name.to_string(), scene: scene.to_string(), allowed: list }),
        None => Err(SweepError::UnknownError { name: name.to_string(), scene: scene.to_string(), allowed: list }),
    }
}

/// `key=value key=value` of a combination.
fn describe(keys: &[String], values: &[String]) -> String {
    keys.iter().zip(values).map(|(k, v)| format!("{k}={v}")).collect::<Vec<_>>().join(" ")
}

/// One run of a sweep.
#[derive(Debug, Clone)]
pub struct SweepRow {
    /// The value of each varied key, as given.
    pub values: Vec<String>,
    pub backend: Backend,
    /// None when the run could not start (then `stopped_early` says why).
    pub particles: Option<usize>,
    pub wall_particles: Option<usize>,
    pub steps: Option<u64>,
    pub sim_time: Option<f64>,
    pub wall_secs: f64,
    pub particle_steps_per_sec: Option<f64>,
    /// The particle spacing the run used, m.
    pub dx: f64,
    /// The scene's errors: empty when the run stopped early; finite values only.
    pub errors: BTreeMap<String, f64>,
    pub stopped_early: Option<String>,
}

impl SweepRow {
    pub fn error(&self, name: &str) -> Option<f64> {
        self.errors.get(name).copied()
    }
}

/// The result of a sweep.
#[derive(Debug, Clone)]
pub struct SweepResult {
    pub keys: Vec<String>,
    pub rows: Vec<SweepRow>,
    /// The error plotted and used for the front (None: nothing to plot).
    pub primary: Option<String>,
    /// Indices into `rows` of the Pareto front, fastest first.
    pub pareto: Vec<usize>,
    /// Convergence fits, when dx was varied.
    pub convergence: Vec<Convergence>,
    /// The files written.
    pub files: Vec<PathBuf>,
    /// The sweep stopped on Ctrl-C / SIGTERM: the rows run so far were written, the
    /// interrupted run's row marked.
    pub interrupted: Option<String>,
}

/// How an error falls with dx over runs that differ only in dx.
#[derive(Debug, Clone)]
pub struct Convergence {
    /// The other varied keys' values (dx's slot is empty), and the backend.
    pub values: Vec<String>,
    pub backend: Backend,
    pub error: String,
    /// (dx, error) of the runs fitted, dx descending.
    pub points: Vec<(f64, f64)>,
    /// Least-squares slope of ln(error) against ln(dx) over all points.
    pub order: f64,
    /// The slope between the two finest spacings (where a plateau shows).
    pub order_finest: f64,
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> SweepError + '_ {
    move |source| SweepError::Io { path: path.display().to_string(), source }
}

/// A CSV cell: a finite number (shortest round-trip form, exponent below 1e-3) or empty.
fn num(v: f64) -> String {
    if !v.is_finite() {
        String::new()
    } else if v != 0.0 && v.abs() < 1e-3 {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// A CSV text cell, quoted when it must be (RFC 4180).
fn text(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

fn csv_header(keys: &[String], errors: &[&str]) -> String {
    let mut cols: Vec<String> = keys.iter().map(|k| text(k)).collect();
    cols.extend(
        ["backend", "particles", "wall_particles", "steps", "sim_time", "wall_secs", "particle_steps_per_sec"]
            .iter()
            .map(|s| s.to_string()),
    );
    cols.extend(errors.iter().map(|s| s.to_string()));
    cols.push("stopped_early".into());
    cols.join(",")
}

fn csv_row(row: &SweepRow, errors: &[&str]) -> String {
    let opt = |v: Option<f64>| v.map_or(String::new(), num);
    let mut cells: Vec<String> = row.values.iter().map(|v| text(v)).collect();
    cells.push(row.backend.name().into());
    cells.push(row.particles.map_or(String::new(), |p| p.to_string()));
    cells.push(row.wall_particles.map_or(String::new(), |p| p.to_string()));
    cells.push(row.steps.map_or(String::new(), |p| p.to_string()));
    cells.push(opt(row.sim_time));
    cells.push(num(row.wall_secs));
    cells.push(opt(row.particle_steps_per_sec));
    cells.extend(errors.iter().map(|e| opt(row.error(e))));
    cells.push(row.stopped_early.as_deref().map_or(String::new(), text));
    cells.join(",")
}

/// Writes `contents` to `path` via a temporary file and a rename.
fn write_atomic(path: &Path, contents: &[u8]) -> Result<(), SweepError> {
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = PathBuf::from(tmp);
    std::fs::write(&tmp, contents).map_err(io_err(&tmp))?;
    std::fs::rename(&tmp, path).map_err(io_err(path))
}

/// Indices of the Pareto front over `(wall_secs, error)` points (None: not a candidate),
/// fastest first: a run is on it when no other run is at least as fast and at least as
/// accurate and better in one (of equal runs, the first).
pub fn pareto_front(points: &[Option<(f64, f64)>]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..points.len()).filter(|&i| points[i].is_some_and(|(t, e)| t.is_finite() && e.is_finite())).collect();
    order.sort_by(|&a, &b| {
        let (pa, pb) = (points[a].unwrap(), points[b].unwrap());
        pa.0.total_cmp(&pb.0).then(pa.1.total_cmp(&pb.1)).then(a.cmp(&b))
    });
    let mut front = Vec::new();
    let mut best = f64::INFINITY;
    for i in order {
        let e = points[i].unwrap().1;
        if e < best {
            best = e;
            front.push(i);
        }
    }
    front
}

/// Least-squares slope of y against x.
fn slope(points: &[(f64, f64)]) -> f64 {
    let n = points.len() as f64;
    let mx = points.iter().map(|p| p.0).sum::<f64>() / n;
    let my = points.iter().map(|p| p.1).sum::<f64>() / n;
    let sxy: f64 = points.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let sxx: f64 = points.iter().map(|p| (p.0 - mx).powi(2)).sum();
    sxy / sxx
}

/// Convergence fits over the runs that differ only in dx (the key `dx` at `dx_index`).
pub fn convergence(rows: &[SweepRow], dx_index: usize, errors: &[&str]) -> Vec<Convergence> {
    // Groups: the other keys' values and the backend, in order of first appearance.
    type Group = (Vec<String>, Backend);
    let mut groups: Vec<(Group, Vec<usize>)> = Vec::new();
    for (i, row) in rows.iter().enumerate() {
        if row.stopped_early.is_some() {
            continue;
        }
        let mut values = row.values.clone();
        values[dx_index] = String::new();
        let key = (values, row.backend);
        match groups.iter_mut().find(|(k, _)| *k == key) {
            Some((_, members)) => members.push(i),
            None => groups.push((key, vec![i])),
        }
    }
    let mut out = Vec::new();
    for &error in errors {
        for ((values, backend), members) in &groups {
            let mut points: Vec<(f64, f64)> = members
                .iter()
                .filter_map(|&i| rows[i].error(error).filter(|e| *e > 0.0 && e.is_finite()).map(|e| (rows[i].dx, e)))
                .collect();
            points.sort_by(|a, b| b.0.total_cmp(&a.0));
            points.dedup_by(|a, b| a.0 == b.0);
            if points.len() < 2 {
                continue;
            }
            let logs: Vec<(f64, f64)> = points.iter().map(|(d, e)| (d.ln(), e.ln())).collect();
            let [.., (d1, e1), (d0, e0)] = points[..] else { unreachable!("two points or more") };
            out.push(Convergence {
                values: values.clone(),
                backend: *backend,
                error: error.to_string(),
                order: slope(&logs),
                order_finest: (e1 / e0).ln() / (d1 / d0).ln(),
                points,
            });
        }
    }
    out
}

/// The output files of a sweep in `dir`.
fn output_paths(dir: &Path) -> [PathBuf; 4] {
    ["sweep.csv", "sweep.png", "pareto.csv", "convergence.csv"].map(|f| dir.join(f))
}

/// Options of [`sweep`] beyond the plan.
#[derive(Debug, Clone, Default)]
pub struct SweepOptions {
    pub out_dir: PathBuf,
    pub force: bool,
    /// Progress bars (the sweep's runs, and each run's time) on stderr: set when it is
    /// a terminal.
    pub run_progress: bool,
    /// A line per run on stderr.
    pub quiet: bool,
}

/// Runs a planned sweep and writes its outputs.
pub fn sweep(plan: &Plan, opts: &SweepOptions) -> Result<SweepResult, SweepError> {
    let dir = &opts.out_dir;
    std::fs::create_dir_all(dir).map_err(io_err(dir))?;
    let paths = output_paths(dir);
    if paths[0].exists() && !opts.force {
        return Err(SweepError::OutputExists { path: dir.display().to_string() });
    }
    // No stale plot, front or fit from an earlier sweep beside the new sweep.csv.
    for p in &paths {
        if p.exists() {
            std::fs::remove_file(p).map_err(io_err(p))?;
        }
    }
    let errors = &plan.error_names()[..];
    let file = std::fs::File::create(&paths[0]).map_err(io_err(&paths[0]))?;
    let mut csv = std::io::BufWriter::new(file);
    writeln!(csv, "{}", csv_header(&plan.keys, errors)).and_then(|_| csv.flush()).map_err(io_err(&paths[0]))?;

    let total = plan.runs();
    let started = Instant::now();
    let mut rows: Vec<SweepRow> = Vec::with_capacity(total);
    let mut warned = Vec::new();
    // dx as given (0.1, not the f32 0.10000000149 the solver holds), for the fits.
    let dx_index = plan.keys.iter().position(|k| k == "dx");
    let dx_of = |values: &[String]| dx_index.and_then(|i| values[i].parse::<f64>().ok());
    let (bars, runs_bar) = crate::progress::count_bar(opts.run_progress, total as u64, "runs");
    let mut interrupted = None;
    'runs: for (values, scene) in &plan.combinations {
        for &backend in &plan.backends {
            if crate::progress::interrupt::requested() {
                interrupted.get_or_insert_with(|| "interrupted before the next run".to_string());
                break 'runs;
            }
            runs_bar.set_message(format!("{} {}", describe(&plan.keys, values), backend.name()));
            let run_opts = RunOptions {
                backend,
                end_secs: plan.end_secs,
                progress: opts.run_progress,
                progress_parent: Some(bars.clone()),
                ..RunOptions::default()
            };
            let run_started = Instant::now();
            let row = match run(scene, &run_opts) {
                Ok(result) => {
                    if let Some(why) = &result.interrupted {
                        interrupted = Some(why.clone());
                    }
                    let s = result.summary;
                    for name in s.errors.keys() {
                        if !errors.contains(&name.as_str()) && !warned.contains(name) {
                            eprintln!("note: the run reports an error `{name}` that sweep.csv has no column for");
                            warned.push(name.clone());
                        }
                    }
                    let finished = s.stopped_early.is_none();
                    SweepRow {
                        values: values.clone(),
                        // The solver that ran (`--backend auto` picks one per run).
                        backend: s.backend.into(),
                        particles: Some(s.particles),
                        wall_particles: Some(s.wall_particles),
                        steps: Some(s.steps),
                        sim_time: Some(s.sim_time),
                        wall_secs: s.wall_secs,
                        particle_steps_per_sec: Some(s.particle_steps_per_sec),
                        dx: dx_of(values).unwrap_or(s.settings.dx as f64),
                        errors: if finished { s.errors.into_iter().filter(|(_, v)| v.is_finite()).collect() } else { BTreeMap::new() },
                        stopped_early: s.stopped_early,
                    }
                }
                Err(e) => SweepRow {
                    values: values.clone(),
                    backend,
                    particles: None,
                    wall_particles: None,
                    steps: None,
                    sim_time: None,
                    wall_secs: run_started.elapsed().as_secs_f64(),
                    particle_steps_per_sec: None,
                    dx: dx_of(values).unwrap_or(scene.dx as f64),
                    errors: BTreeMap::new(),
                    stopped_early: Some(e.to_string()),
                },
            };
            writeln!(csv, "{}", csv_row(&row, errors)).and_then(|_| csv.flush()).map_err(io_err(&paths[0]))?;
            rows.push(row);
            runs_bar.inc(1);
            if !opts.quiet {
                let line = progress_line(plan, &rows, total, started.elapsed().as_secs_f64());
                match opts.run_progress {
                    true => runs_bar.println(line),
                    false => eprintln!("{line}"),
                }
            }
            if interrupted.is_some() {
                break 'runs;
            }
        }
    }
    runs_bar.finish_and_clear();
    drop(csv);
    let mut result = finish(plan, rows, &paths)?;
    result.interrupted = interrupted;
    Ok(result)
}

/// Redraws `sweep.png`, `pareto.csv` and `convergence.csv` from the `sweep.csv` in
/// `opts.out_dir` (written by a sweep of the same scene and keys; a partial one too),
/// without running anything: another `--error`, or a sweep that was interrupted.
pub fn replot(plan: &Plan, opts: &SweepOptions) -> Result<SweepResult, SweepError> {
    let paths = output_paths(&opts.out_dir);
    let text = std::fs::read_to_string(&paths[0]).map_err(io_err(&paths[0]))?;
    let errors = &plan.error_names()[..];
    let expected = csv_header(&plan.keys, errors);
    let mut lines = text.lines();
    let header = lines.next().unwrap_or_default();
    let bad = |message: String| SweepError::BadReplot { path: paths[0].display().to_string(), message };
    if header != expected {
        return Err(bad(format!(
            "its header is `{header}`, a sweep of {} over {} has `{expected}`",
            plan.scene_name,
            plan.keys.join(", ")
        )));
    }
    let dx_index = plan.keys.iter().position(|k| k == "dx");
    let mut rows = Vec::new();
    for (n, line) in lines.enumerate() {
        let cells = split_csv(line);
        let line_no = n + 2;
        if cells.len() != expected.split(',').count() {
            return Err(bad(format!("line {line_no} has {} cells, the header {}", cells.len(), expected.split(',').count())));
        }
        let k = plan.keys.len();
        let number = |i: usize| -> Result<Option<f64>, SweepError> {
            match cells[i].as_str() {
                "" => Ok(None),
                v => v.parse::<f64>().map(Some).map_err(|_| bad(format!("line {line_no}: `{v}` is not a number"))),
            }
        };
        let values = cells[..k].to_vec();
        let backend = match cells[k].as_str() {
            "cpu" => Backend::Cpu,
            "gpu" => Backend::Gpu,
            // A run asked of `auto` that failed before it chose.
            "auto" => Backend::Auto,
            other => return Err(bad(format!("line {line_no}: unknown backend `{other}`"))),
        };
        let scene_dx = plan.combinations.iter().find(|(v, _)| *v == values).map_or(f64::NAN, |(_, s)| s.dx as f64);
        let mut row = SweepRow {
            backend,
            particles: number(k + 1)?.map(|v| v as usize),
            wall_particles: number(k + 2)?.map(|v| v as usize),
            steps: number(k + 3)?.map(|v| v as u64),
            sim_time: number(k + 4)?,
            wall_secs: number(k + 5)?.unwrap_or(0.0),
            particle_steps_per_sec: number(k + 6)?,
            dx: dx_index.and_then(|i| values[i].parse::<f64>().ok()).unwrap_or(scene_dx),
            errors: BTreeMap::new(),
            stopped_early: Some(cells[cells.len() - 1].clone()).filter(|s| !s.is_empty()),
            values,
        };
        for (j, name) in errors.iter().enumerate() {
            if let Some(v) = number(k + 7 + j)? {
                row.errors.insert(name.to_string(), v);
            }
        }
        rows.push(row);
    }
    for p in &paths[1..] {
        if p.exists() {
            std::fs::remove_file(p).map_err(io_err(p))?;
        }
    }
    finish(plan, rows, &paths)
}

/// Splits one CSV line as [`text`] quotes it.
fn split_csv(line: &str) -> Vec<String> {
    let (mut out, mut cell, mut quoted) = (Vec::new(), String::new(), false);
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match (c, quoted) {
            ('"', true) if chars.peek() == Some(&'"') => {
                cell.push('"');
                chars.next();
            }
            ('"', _) => quoted = !quoted,
            (',', false) => out.push(std::mem::take(&mut cell)),
            _ => cell.push(c),
        }
    }
    out.push(cell);
    out
}

/// The plot, the front and the fits of a sweep's rows; `sweep.csv` is written already.
fn finish(plan: &Plan, rows: Vec<SweepRow>, paths: &[PathBuf; 4]) -> Result<SweepResult, SweepError> {
    let errors = &plan.error_names()[..];
    let plottable = plan.plottable();
    let mut files = vec![paths[0].clone()];

    // The plotted error: the chosen one, else the scene's first that some run measured
    // (the drop's 3.8 ms check point needs --end >= 0.0038).
    let measured = |name: &str| rows.iter().any(|r| r.error(name).is_some());
    let primary: Option<&str> = match plan.primary.as_deref() {
        Some(name) if measured(name) => Some(name),
        Some(name) if plan.primary_chosen => {
            let hint = if rows.iter().all(|r| r.stopped_early.is_some()) {
                " (every run stopped early)".to_string()
            } else if name.starts_with("semi_major_rel_err_at_") {
                " (a run measures it only when a probe row lands on its check time: --end must reach it)".to_string()
            } else if name.ends_with("_plateau_rel_err") || name.ends_with("_onset_rel_err") {
                let (a, b) = crate::scene::reference::PLATEAU_WINDOW;
                format!(
                    " (a point probe's plateau needs the runs to cover t sqrt(g/H) = {a} to {b}, its onset the pressure to reach {} rho0 g H: check --end)",
                    crate::scene::reference::ONSET_LEVEL
                )
            } else {
                String::new()
            };
            return Err(SweepError::NotMeasured { name: name.to_string(), hint });
        }
        Some(name) => {
            let fallback = plottable.iter().copied().find(|n| measured(n));
            if let Some(f) = fallback {
                eprintln!("note: no run measured {name}; plotting {f} instead");
            }
            fallback
        }
        None => None,
    };
    let mut pareto = Vec::new();
    if let Some(name) = primary {
        let points: Vec<Option<(f64, f64)>> =
            rows.iter().map(|r| r.error(name).filter(|_| r.stopped_early.is_none()).map(|e| (r.wall_secs, e))).collect();
        pareto = pareto_front(&points);
        let mut text = csv_header(&plan.keys, errors);
        text.push('\n');
        for &i in &pareto {
            text.push_str(&csv_row(&rows[i], errors));
            text.push('\n');
        }
        write_atomic(&paths[2], text.as_bytes())?;
        files.push(paths[2].clone());
        let png = plot::sweep_png(plan, &rows, name, &pareto);
        write_atomic(&paths[1], &png)?;
        files.push(paths[1].clone());
    } else {
        eprintln!("note: the {} scene has no reference, so no error: sweep.csv only (no plot, front or fit)", plan.scene_name);
    }

    let mut fits = Vec::new();
    if let Some(dx_index) = plan.keys.iter().position(|k| k == "dx") {
        fits = convergence(&rows, dx_index, &plottable);
        let mut text = String::new();
        let other_keys: Vec<String> = plan.keys.iter().filter(|k| *k != "dx").map(|k| text_cell(k)).collect();
        let mut header = other_keys.clone();
        header.extend(
            ["backend", "error", "runs", "dx_max", "dx_min", "error_at_dx_max", "error_at_dx_min", "order", "order_finest"]
                .map(String::from),
        );
        text.push_str(&header.join(","));
        text.push('\n');
        for c in &fits {
            let mut cells: Vec<String> = c.values.iter().enumerate().filter(|(i, _)| *i != dx_index).map(|(_, v)| text_cell(v)).collect();
            let (first, last) = (c.points[0], c.points[c.points.len() - 1]);
            cells.extend([
                c.backend.name().to_string(),
                c.error.clone(),
                c.points.len().to_string(),
                num(first.0),
                num(last.0),
                num(first.1),
                num(last.1),
                num(c.order),
                num(c.order_finest),
            ]);
            text.push_str(&cells.join(","));
            text.push('\n');
        }
        write_atomic(&paths[3], text.as_bytes())?;
        files.push(paths[3].clone());
    }
    Ok(SweepResult {
        keys: plan.keys.clone(),
        rows,
        primary: primary.map(String::from),
        pareto,
        convergence: fits,
        files,
        interrupted: None,
    })
}

fn text_cell(s: &str) -> String {
    text(s)
}

/// `[3/9] dx=0.05 kernel=gaussian cpu: 1257 particles, 210 steps, 0.31 s, <error> = 1.2e-3 (8 s so far, about 16 s left)`.
fn progress_line(plan: &Plan, rows: &[SweepRow], total: usize, elapsed: f64) -> String {
    let row = rows.last().expect("a row was just pushed");
    let done = rows.len();
    let mut line = format!("[{done}/{total}] {} {}: ", describe(&plan.keys, &row.values), row.backend.name());
    match (&row.stopped_early, row.particles) {
        (Some(reason), _) => line.push_str(&format!("stopped early after {:.2} s: {reason}", row.wall_secs)),
        (None, particles) => {
            line.push_str(&format!("{} particles, {} steps, {:.2} s", particles.unwrap_or(0), row.steps.unwrap_or(0), row.wall_secs));
            if let Some(name) = plan.primary.as_deref() {
                if let Some(e) = row.error(name) {
                    line.push_str(&format!(", {name} = {}", short(e)));
                }
            }
        }
    }
    let left = elapsed / done as f64 * (total - done) as f64;
    if done < total {
        line.push_str(&format!(" ({elapsed:.0} s so far, about {left:.0} s left)"));
    } else {
        line.push_str(&format!(" ({elapsed:.0} s in all)"));
    }
    line
}

/// A number in four significant figures, for tables.
/// `text` broken at spaces into lines of at most `max` characters (a word longer than
/// that gets a line of its own, clipped by the caller); continuation lines indented.
fn wrap_words(text: &str, max: usize) -> Vec<String> {
    let mut lines: Vec<String> = Vec::new();
    let mut line = String::new();
    for word in text.split(' ') {
        let len = line.chars().count();
        if len > 0 && len + 1 + word.chars().count() > max {
            lines.push(std::mem::take(&mut line));
            line.push_str("   ");
        } else if len > 0 {
            line.push(' ');
        }
        line.push_str(word);
    }
    lines.push(line);
    lines
}

fn short(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else if v.abs() >= 1e-3 && v.abs() < 1e5 {
        let digits = (3 - v.abs().log10().floor() as i32).max(0) as usize;
        format!("{v:.digits$}")
    } else {
        format!("{v:.3e}")
    }
}

/// A plain text table, columns padded.
fn table(header: &[String], rows: &[Vec<String>]) -> String {
    let mut widths: Vec<usize> = header.iter().map(|h| h.len()).collect();
    for r in rows {
        for (w, c) in widths.iter_mut().zip(r) {
            *w = (*w).max(c.len());
        }
    }
    let line =
        |cells: &[String]| cells.iter().zip(&widths).map(|(c, w)| format!("{c:<w$}")).collect::<Vec<_>>().join("  ").trim_end().to_string();
    let mut out = line(header);
    out.push('\n');
    out.push_str(&widths.iter().map(|w| "-".repeat(*w)).collect::<Vec<_>>().join("  "));
    out.push('\n');
    for r in rows {
        out.push_str(&line(r));
        out.push('\n');
    }
    out
}

/// The Pareto front as a table: the settings, cost and error of each run on it.
pub fn front_table(result: &SweepResult) -> String {
    let Some(primary) = result.primary.as_deref() else { return String::new() };
    let mut header = result.keys.clone();
    header.extend(["backend", "particles", "steps", "wall s", primary].map(String::from));
    let rows: Vec<Vec<String>> = result
        .pareto
        .iter()
        .map(|&i| {
            let r = &result.rows[i];
            let mut cells = r.values.clone();
            cells.extend([
                r.backend.name().to_string(),
                r.particles.map_or(String::new(), |p| p.to_string()),
                r.steps.map_or(String::new(), |p| p.to_string()),
                format!("{:.2}", r.wall_secs),
                r.error(primary).map_or(String::new(), short),
            ]);
            cells
        })
        .collect();
    table(&header, &rows)
}

/// The convergence fits as a table.
pub fn convergence_table(result: &SweepResult) -> String {
    let Some(dx_index) = result.keys.iter().position(|k| k == "dx") else { return String::new() };
    let mut header: Vec<String> = result.keys.iter().filter(|k| *k != "dx").cloned().collect();
    header.extend(["backend", "error", "dx", "error at each dx", "order", "finest"].map(String::from));
    let rows: Vec<Vec<String>> = result
        .convergence
        .iter()
        .map(|c| {
            let mut cells: Vec<String> = c.values.iter().enumerate().filter(|(i, _)| *i != dx_index).map(|(_, v)| v.clone()).collect();
            cells.extend([
                c.backend.name().to_string(),
                c.error.to_string(),
                c.points.iter().map(|p| p.0.to_string()).collect::<Vec<_>>().join(" "),
                c.points.iter().map(|p| short(p.1)).collect::<Vec<_>>().join(" "),
                format!("{:.2}", c.order),
                format!("{:.2}", c.order_finest),
            ]);
            cells
        })
        .collect();
    table(&header, &rows)
}

fn plural(n: usize) -> &'static str {
    if n == 1 {
        ""
    } else {
        "s"
    }
}

/// `sphlab sweep`.
pub fn command(args: SweepArgs) -> anyhow::Result<()> {
    if let Some(n) = args.threads {
        if n == 0 {
            anyhow::bail!("--threads 0: must be at least 1");
        }
        rayon::ThreadPoolBuilder::new().num_threads(n).build_global().context("starting the thread pool")?;
    }
    let plan = plan(&args.scene, &args.vary, &args.set, &args.backend, args.end, args.error.as_deref())?;
    if !args.replot {
        eprintln!(
            "sweep {}: {} combination{} x {} backend{} = {} run{}, to {}",
            plan.scene_name,
            plan.combinations.len(),
            plural(plan.combinations.len()),
            plan.backends.len(),
            plural(plan.backends.len()),
            plan.runs(),
            plural(plan.runs()),
            match plan.end_secs {
                Some(e) => format!("t = {e} s"),
                None => "each scene's time.end".into(),
            }
        );
    }
    let opts = SweepOptions {
        out_dir: args.out.clone(),
        force: args.force,
        run_progress: std::io::IsTerminal::is_terminal(&std::io::stderr()),
        quiet: false,
    };
    crate::progress::interrupt::install().context("catching Ctrl-C")?;
    let result = if args.replot { replot(&plan, &opts)? } else { sweep(&plan, &opts)? };
    if let Some(primary) = &result.primary {
        println!("Pareto front ({primary} against wall time; no other run is both faster and more accurate):");
        print!("{}", front_table(&result));
    }
    if !result.convergence.is_empty() {
        println!();
        println!("Convergence order (slope of log error against log dx; `finest`: between the two finest dx):");
        print!("{}", convergence_table(&result));
    }
    let failed = result.rows.iter().filter(|r| r.stopped_early.is_some()).count();
    if failed > 0 {
        println!("{failed} of {} runs stopped early (see the stopped_early column)", result.rows.len());
    }
    let files: Vec<String> = result.files.iter().map(|f| f.display().to_string()).collect();
    println!("wrote {}", files.join(", "));
    if let Some(why) = result.interrupted {
        return Err(crate::progress::interrupt::Interrupted(format!("{why}; the runs so far are in sweep.csv")).into());
    }
    Ok(())
}

/// The sweep plot, drawn into an RGB buffer and encoded with the `png` crate (plotters
/// is not in this build's offline registry): log-log axes, one marker per run coloured
/// by a varied key, the Pareto front ringed and joined, a legend on the right.
pub mod plot {
    use super::{describe, short, wrap_words, Plan, SweepRow};
    use crate::run::Backend;

    const W: usize = 1120;
    const H: usize = 660;
    const LEFT: f64 = 78.0;
    const RIGHT: f64 = 760.0;
    const TOP: f64 = 52.0;
    const BOTTOM: f64 = 600.0;
    const LEGEND_X: f64 = 782.0;

    /// Tableau 10.
    const PALETTE: [[u8; 3]; 10] = [
        [31, 119, 180],
        [255, 127, 14],
        [44, 160, 44],
        [214, 39, 40],
        [148, 103, 189],
        [140, 86, 75],
        [227, 119, 194],
        [127, 127, 127],
        [188, 189, 34],
        [23, 190, 207],
    ];
    const INK: [u8; 3] = [30, 30, 30];
    const GRID: [u8; 3] = [225, 225, 225];
    const FAINT: [u8; 3] = [110, 110, 110];

    pub struct Canvas {
        pub width: usize,
        pub height: usize,
        pub rgb: Vec<u8>,
    }

    impl Canvas {
        pub fn new(width: usize, height: usize) -> Self {
            Self { width, height, rgb: vec![255; width * height * 3] }
        }

        /// Blends `color` into pixel (x, y) with coverage `a` in 0..=1.
        fn blend(&mut self, x: i64, y: i64, color: [u8; 3], a: f64) {
            if x < 0 || y < 0 || x as usize >= self.width || y as usize >= self.height || a <= 0.0 {
                return;
            }
            let a = a.min(1.0);
            let i = (y as usize * self.width + x as usize) * 3;
            for (px, &c) in self.rgb[i..i + 3].iter_mut().zip(&color) {
                let old = *px as f64;
                *px = (old + (c as f64 - old) * a).round() as u8;
            }
        }

        /// An anti-aliased segment of width `w` px.
        pub fn line(&mut self, (x0, y0): (f64, f64), (x1, y1): (f64, f64), w: f64, color: [u8; 3]) {
            let r = 0.5 * w;
            let (dx, dy) = (x1 - x0, y1 - y0);
            let len2 = dx * dx + dy * dy;
            let (xa, xb) = ((x0.min(x1) - r - 1.0).floor() as i64, (x0.max(x1) + r + 1.0).ceil() as i64);
            let (ya, yb) = ((y0.min(y1) - r - 1.0).floor() as i64, (y0.max(y1) + r + 1.0).ceil() as i64);
            for y in ya..=yb {
                for x in xa..=xb {
                    let (px, py) = (x as f64 + 0.5, y as f64 + 0.5);
                    let t = if len2 > 0.0 { (((px - x0) * dx + (py - y0) * dy) / len2).clamp(0.0, 1.0) } else { 0.0 };
                    let d = ((px - x0 - t * dx).powi(2) + (py - y0 - t * dy).powi(2)).sqrt();
                    self.blend(x, y, color, (r + 0.5 - d).clamp(0.0, 1.0));
                }
            }
        }

        /// A disc of radius `r`, or a ring of width `ring` when `ring` > 0.
        pub fn disc(&mut self, (cx, cy): (f64, f64), r: f64, ring: f64, color: [u8; 3]) {
            for y in (cy - r - 1.0).floor() as i64..=(cy + r + 1.0).ceil() as i64 {
                for x in (cx - r - 1.0).floor() as i64..=(cx + r + 1.0).ceil() as i64 {
                    let d = ((x as f64 + 0.5 - cx).powi(2) + (y as f64 + 0.5 - cy).powi(2)).sqrt();
                    let outer = (r + 0.5 - d).clamp(0.0, 1.0);
                    let a = if ring > 0.0 { outer.min((d - (r - ring) + 0.5).clamp(0.0, 1.0)) } else { outer };
                    self.blend(x, y, color, a);
                }
            }
        }

        /// A filled square of half side `r`.
        pub fn square(&mut self, (cx, cy): (f64, f64), r: f64, color: [u8; 3]) {
            for y in (cy - r - 1.0).floor() as i64..=(cy + r + 1.0).ceil() as i64 {
                for x in (cx - r - 1.0).floor() as i64..=(cx + r + 1.0).ceil() as i64 {
                    let ax = (r + 0.5 - (x as f64 + 0.5 - cx).abs()).clamp(0.0, 1.0);
                    let ay = (r + 0.5 - (y as f64 + 0.5 - cy).abs()).clamp(0.0, 1.0);
                    self.blend(x, y, color, ax * ay);
                }
            }
        }

        /// Text with its top-left corner at (x, y); returns its width in px.
        pub fn text(&mut self, x: f64, y: f64, s: &str, color: [u8; 3]) -> f64 {
            let (x0, y0) = (x.round() as i64, y.round() as i64);
            for (k, ch) in s.chars().enumerate() {
                let code = ch as u32;
                let glyph = if (32..=126).contains(&code) { GLYPHS[(code - 32) as usize] } else { GLYPHS[(b'?' - 32) as usize] };
                for (i, c) in glyph.bytes().enumerate() {
                    let level = (c as char).to_digit(16).unwrap_or(0);
                    if level > 0 {
                        let (gx, gy) = ((i % GLYPH_W) as i64, (i / GLYPH_W) as i64);
                        self.blend(x0 + (k * GLYPH_W) as i64 + gx, y0 + gy, color, level as f64 / 15.0);
                    }
                }
            }
            text_width(s)
        }

        pub fn png(&self) -> Vec<u8> {
            let mut out = Vec::new();
            {
                let mut encoder = png::Encoder::new(&mut out, self.width as u32, self.height as u32);
                encoder.set_color(png::ColorType::Rgb);
                encoder.set_depth(png::BitDepth::Eight);
                let mut writer = encoder.write_header().expect("writing a PNG header to memory");
                writer.write_image_data(&self.rgb).expect("writing PNG data to memory");
                writer.finish().expect("finishing a PNG in memory");
            }
            out
        }
    }

    pub fn text_width(s: &str) -> f64 {
        (s.chars().count() * GLYPH_W) as f64
    }

    /// A log axis from `lo` to `hi` (both > 0), mapped onto pixels `p0..p1`.
    struct LogAxis {
        lo: f64,
        hi: f64,
        p0: f64,
        p1: f64,
    }

    impl LogAxis {
        /// Spans `values` with a margin of 6 % of the span each side (a factor 2 when
        /// every value is the same).
        fn fit(values: impl Iterator<Item = f64>, p0: f64, p1: f64) -> Self {
            let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
            for v in values.filter(|v| *v > 0.0 && v.is_finite()) {
                lo = lo.min(v);
                hi = hi.max(v);
            }
            if !lo.is_finite() {
                (lo, hi) = (0.1, 10.0);
            }
            let (l, h) = (lo.log10(), hi.log10());
            let pad = if h - l < 1e-9 { 0.3 } else { 0.06 * (h - l) };
            Self { lo: 10f64.powf(l - pad), hi: 10f64.powf(h + pad), p0, p1 }
        }

        fn px(&self, v: f64) -> f64 {
            let v = v.max(self.lo * 1e-3);
            self.p0 + (v.log10() - self.lo.log10()) / (self.hi.log10() - self.lo.log10()) * (self.p1 - self.p0)
        }

        /// (value, label) ticks: decades labelled, with 2 and 5 labelled too when the
        /// axis spans under two decades, and 1-9 unlabelled minors; an axis too narrow
        /// for two of those gets evenly spaced labelled ticks (0.23, 0.24, ...).
        fn ticks(&self) -> Vec<(f64, Option<String>)> {
            let span = self.hi.log10() - self.lo.log10();
            let mut out = Vec::new();
            for k in (self.lo.log10().floor() as i32)..=(self.hi.log10().ceil() as i32) {
                for m in 1..=9 {
                    let v = m as f64 * 10f64.powi(k);
                    if v >= self.lo && v <= self.hi {
                        let labelled = m == 1 || (span < 2.0 && (m == 2 || m == 5)) || (span < 0.7);
                        out.push((v, labelled.then(|| tick_label(v))));
                    }
                }
            }
            if out.iter().filter(|t| t.1.is_some()).count() >= 2 {
                return out;
            }
            // A 1-2-5 step giving four to ten ticks.
            let raw = (self.hi - self.lo) / 5.0;
            let k = raw.log10().floor();
            let step = [1.0, 2.0, 5.0, 10.0].iter().map(|m| m * 10f64.powf(k)).find(|s| *s >= raw).unwrap_or(10f64.powf(k + 1.0));
            let digits = (-(step.log10().floor() as i32)).max(0) as usize;
            let mut v = (self.lo / step).ceil() * step;
            let mut linear = Vec::new();
            while v <= self.hi && linear.len() < 20 {
                linear.push((v, Some(format!("{v:.digits$}"))));
                v += step;
            }
            linear
        }
    }

    /// A tick label: plain decimals from 0.001 to 1e4, else 2e-5 style.
    fn tick_label(v: f64) -> String {
        let k = v.log10().floor() as i32;
        if (-3..=4).contains(&k) {
            let digits = (-k).max(0) as usize;
            format!("{v:.digits$}")
        } else {
            let m = v / 10f64.powi(k);
            format!("{}e{k}", (m * 10.0).round() / 10.0)
        }
    }

    /// Draws `sweep.png`: `error` of every run that finished against its wall time.
    pub fn sweep_png(plan: &Plan, rows: &[SweepRow], error: &str, front: &[usize]) -> Vec<u8> {
        let mut c = Canvas::new(W, H);
        let ok: Vec<(usize, f64, f64)> = rows
            .iter()
            .enumerate()
            .filter(|(_, r)| r.stopped_early.is_none())
            .filter_map(|(i, r)| r.error(error).map(|e| (i, r.wall_secs, e)))
            .collect();
        let x = LogAxis::fit(ok.iter().map(|p| p.1), LEFT, RIGHT);
        // Zero errors sit on the axis floor: a log axis cannot show them.
        let y = LogAxis::fit(ok.iter().map(|p| p.2), BOTTOM, TOP);

        // Colour key: the first varied key other than dx (dx shows as the x spread).
        let colour_key = plan.keys.iter().position(|k| k != "dx").unwrap_or(0);
        let mut colour_values: Vec<&str> = Vec::new();
        for r in rows {
            if !colour_values.contains(&r.values[colour_key].as_str()) {
                colour_values.push(&r.values[colour_key]);
            }
        }
        let colour_of = |r: &SweepRow| PALETTE[colour_values.iter().position(|v| *v == r.values[colour_key]).unwrap_or(0) % PALETTE.len()];

        // Grid, axes, ticks.
        for (v, label) in x.ticks() {
            let px = x.px(v);
            if let Some(label) = &label {
                c.line((px, TOP), (px, BOTTOM), 1.0, GRID);
                c.text(px - 0.5 * text_width(label), BOTTOM + 8.0, label, INK);
            }
            c.line((px, BOTTOM), (px, BOTTOM - if label.is_some() { 7.0 } else { 4.0 }), 1.0, INK);
        }
        for (v, label) in y.ticks() {
            let py = y.px(v);
            if let Some(label) = &label {
                c.line((LEFT, py), (RIGHT, py), 1.0, GRID);
                c.text(LEFT - 8.0 - text_width(label), py - 7.0, label, INK);
            }
            c.line((LEFT, py), (LEFT + if label.is_some() { 7.0 } else { 4.0 }, py), 1.0, INK);
        }
        c.line((LEFT, TOP), (LEFT, BOTTOM), 1.2, INK);
        c.line((LEFT, BOTTOM), (RIGHT, BOTTOM), 1.2, INK);
        c.line((LEFT, TOP), (RIGHT, TOP), 1.0, FAINT);
        c.line((RIGHT, TOP), (RIGHT, BOTTOM), 1.0, FAINT);
        let xlabel = "wall time per run, s (log)";
        c.text(0.5 * (LEFT + RIGHT - text_width(xlabel)), BOTTOM + 30.0, xlabel, INK);
        c.text(LEFT, TOP - 20.0, &format!("{error} (log)"), INK);
        let title = format!("sweep of {}: {} runs, error against wall time", plan.scene_name, rows.len());
        c.text(0.5 * (W as f64 - text_width(&title)), 10.0, &title, INK);

        // The front, joined fastest to slowest, under the markers.
        let at = |i: usize| (x.px(rows[i].wall_secs), y.px(rows[i].error(error).unwrap_or(0.0)));
        for pair in front.windows(2) {
            c.line(at(pair[0]), at(pair[1]), 2.0, INK);
        }
        for &(i, _, _) in &ok {
            let r = &rows[i];
            match r.backend {
                Backend::Cpu | Backend::Auto => c.disc(at(i), 5.0, 0.0, colour_of(r)),
                Backend::Gpu => c.square(at(i), 4.5, colour_of(r)),
            }
        }
        for (n, &i) in front.iter().enumerate() {
            let p = at(i);
            c.disc(p, 9.0, 2.0, INK);
            c.text(p.0 + 10.0, p.1 - 16.0, &format!("P{}", n + 1), INK);
        }

        // Legend.
        let mut ly = TOP;
        let max_chars = ((W as f64 - LEGEND_X - 8.0) / GLYPH_W as f64) as usize;
        let clip =
            |s: String| if s.chars().count() > max_chars { format!("{}..", s.chars().take(max_chars - 2).collect::<String>()) } else { s };
        c.text(LEGEND_X, ly, &clip(format!("colour: {}", plan.keys[colour_key])), INK);
        ly += 20.0;
        for (k, v) in colour_values.iter().enumerate() {
            c.disc((LEGEND_X + 8.0, ly + 7.0), 5.0, 0.0, PALETTE[k % PALETTE.len()]);
            c.text(LEGEND_X + 22.0, ly, &clip(v.to_string()), INK);
            ly += 18.0;
        }
        if plan.backends.len() > 1 || plan.backends.contains(&Backend::Gpu) {
            ly += 4.0;
            c.disc((LEGEND_X + 8.0, ly + 7.0), 5.0, 0.0, FAINT);
            c.text(LEGEND_X + 22.0, ly, "cpu", INK);
            c.square((LEGEND_X + 78.0, ly + 7.0), 4.5, FAINT);
            c.text(LEGEND_X + 92.0, ly, "gpu", INK);
            ly += 18.0;
        }
        ly += 12.0;
        c.line((LEGEND_X, ly + 7.0), (LEGEND_X + 16.0, ly + 7.0), 2.0, INK);
        c.disc((LEGEND_X + 8.0, ly + 7.0), 9.0, 2.0, INK);
        c.text(LEGEND_X + 22.0, ly, "Pareto front: no other run", INK);
        ly += 16.0;
        c.text(LEGEND_X + 22.0, ly, "is both faster and more accurate", INK);
        ly += 22.0;
        // Each front point's settings, wrapped at the legend's width (a long key list
        // would lose its last values to a clip), then its cost and error.
        let bottom = H as f64 - 40.0;
        for (n, &i) in front.iter().enumerate() {
            let r = &rows[i];
            let mut what = describe(&plan.keys, &r.values);
            if plan.backends.len() > 1 {
                what.push(' ');
                what.push_str(r.backend.name());
            }
            let lines = wrap_words(&format!("P{} {what}", n + 1), max_chars);
            let height = 15.0 * lines.len() as f64 + 19.0;
            // Room for this entry and, unless it is the last, the "more" line after it.
            let needed = if n + 1 == front.len() { height } else { height + 16.0 };
            if ly + needed > bottom {
                c.text(LEGEND_X, ly, &format!("... and {} more: see pareto.csv", front.len() - n), INK);
                break;
            }
            for line in &lines {
                c.text(LEGEND_X, ly, &clip(line.clone()), INK);
                ly += 15.0;
            }
            let cost = format!("   {:.2} s, error {}", r.wall_secs, short(r.error(error).unwrap_or(0.0)));
            c.text(LEGEND_X, ly, &clip(cost), FAINT);
            ly += 19.0;
        }
        let failed = rows.len() - ok.len();
        if failed > 0 {
            c.text(LEGEND_X, H as f64 - 34.0, &clip(format!("{failed} run(s) stopped early: not plotted")), [190, 30, 30]);
        }
        c.png()
    }

    const GLYPH_W: usize = 7;

    /// ASCII 32..=126, 7 x 14 px cells, one hex digit of coverage per pixel, row by
    /// row: Hack Regular (MIT / Bitstream Vera licence, as shipped in
    /// epaint_default_fonts) rasterised at 13 px with ab_glyph.
    #[rustfmt::skip]
    const GLYPHS: [&str; 95] = [
        "00000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000",
        "00000000013000006f100006f100005f100003e000001c00000040000027000006f2000013000000000000000000000000",
        "0000000002020002c1d0002c1d0002b1c00000000000000000000000000000000000000000000000000000000000000000",
        "0000000000000000491c000855804becdd802d1c2115a2c10becddb10c185001c0c1000000000000000000000000000000",
        "00000000007000001f20006cda700e2a0000b9b000018ed50000a3e0030a2e009ceb40000f000000900000000000000000",
        "000000000000002aa1000a258000946701319859822895630410a6a5000b0570005ba20000000000000000000000000000",
        "0000000002420006d99000a5000007900000ad5011692d257a505c857a00ad01adbbc40012000000000000000000000000",
        "00000000002000002c000002c000002b000000000000000000000000000000000000000000000000000000000000000000",
        "00000000006000005900000b300001e000003c000005b000003c000001e000000b4000003a000000600000000000000000",
        "00000000024000000c10000077000004c000001e000000f100000e000003c000008700001d100002400000000000000000",
        "000000000000000007000000a0002b9da90009e40002b3b000520520000000000000000000000000000000000000000000",
        "0000000000000000000000015000001c000001c0007eefee3001c000001c00000150000000000000000000000000000000",
        "00000000000000000000000000000000000000000000000000000000005c100003d400000b100008500000000000000000",
        "0000000000000000000000000000000000000000000abbb700233320000000000000000000000000000000000000000000",
        "000000000000000000000000000000000000000000000000000000000039000006f2000001000000000000000000000000",
        "0000000000002000007900000d200006a00000d300005b00000c400004c00000b500003d00000000000000000000000000",
        "0000000001310005dad200d308902e093d04d2d2e03d2d2e02e074d00c4098004dcc100001000000000000000000000000",
        "00000000002100006f40005dd400042c400000c400000c400000c400000c40007efed00000000000000000000000000000",
        "000000000331001ebcd20120099000008900001d30000b60000a800009800002feeeb00000000000000000000000000000",
        "000000001341000dbbe3000008a00000990009eb100014b7000004e011007c02ecdd300022000000000000000000000000",
        "000000000002000009f200039f2000b1f200760f202c00f207eddfd20111f200000f200000000000000000000000000000",
        "000000002222100dccc300d200000d651000a9ae3000008a000005c01100a903ecdb100121000000000000000000000000",
        "0000000001330003dbb600c500002d153003db8d604f204d02e002e00d305c004dbd400002000000000000000000000000",
        "000000012222203cccdc000009700001e100006a00000c500003e000009800001e20000000000000000000000000000000",
        "0000000002410008dae501f206b00e3079003dcb100b83a703e002e02f206d008ece400012000000000000000000000000",
        "0000000002310009cad202e108904c005d02e108e009cabd000224c00100b700ace9000021000000000000000000000000",
        "0000000000000000000000000000005e200003a10000000000001000006f20000281000000000000000000000000000000",
        "0000000000000000000000000000004a100007f200000100000000000028100006f5000009500004b00000400000000000",
        "000000000000000000000000000100028d305bc6108e5000005bc61000028d300000010000000000000000000000000000",
        "000000000000000000000000000011111107ddddd300000007ddddd3111111000000000000000000000000000000000000",
        "00000000000000000000010000007c71000028da4000008f4028da407c6100010000000000000000000000000000000000",
        "0000000003420009bae4001008900001c50000b800004c00000250000024000007e0000001000000000000000000000000",
        "00000000000000004882009945c14902475a34d9d6c0a4086c0a4076934c8d64a0352209931200049b6000000000000000",
        "00000000012000008f30000c980002d3d000690d200b509701eddeb05b001f1a7000b60000000000000000000000000000",
        "000000002220001fcce401f006c01f006c01fcdd301f227b01f000e21f003f11feec500000000000000000000000000000",
        "0000000000341001dbac00a700100f100002e000003f000001f200000a9002001bdcb00001200000000000000000000000",
        "000000012200004ece9104d01b704d004d04d003f04d003e04d005c04d02c604fec7000000000000000000000000000000",
        "000000002222200ecccb00e300000e300000edcc900e422100e300000e300000eeeee00000000000000000000000000000",
        "000000002222200bdccc10b600000b600000bcbb800b833200b600000b600000b600000000000000000000000000000000",
        "0000000001330004daba00d400204d000006b013306b02bf04d000f00d501f003ccda00001100000000000000000000000",
        "000000012000204d002f04d002f04d002f04fcccf04d224f04d002f04d002f04d002f00000000000000000000000000000",
        "000000002222100bcfc70003e000003e000003e000003e000003e000003e0000defe900000000000000000000000000000",
        "0000000002220000bcf300000d300000d300000d300000d300000e303101f104ecd7000020000000000000000000000000",
        "000000012000214d005d24d04d204d4d2004eea0004e4d5004d04e104d009a04d001e50000000000000000000000000000",
        "000000002100000c400000c400000c400000c400000c400000c400000c400000ceeee30000000000000000000000000000",
        "000000012001218f207f48b70bc488b2ac4879a5c4874e0c487010c487000c487000c40000000000000000000000000000",
        "000000012000204f601e04ec01e04ca41e04c4a1e04c0c3e04c078e04c01ee04c00ae00000000000000000000000000000",
        "0000000001310006dad301e207a03d002e05c001f15c001f13e003e00e408a005ecd200002000000000000000000000000",
        "000000002220001fcde501f106e01f103f11f33ac01fba8101f100001f100001f100000000000000000000000000000000",
        "0000000001310006dad301e207a03d002e05c001f15c001f13e003e00e408a004ecd200004d3000003c200000000000000",
        "000000002210003fbdd203d009a03d007c03e57c503e8aa003d00a703d003e13d000a70000000000000000000000000000",
        "0000000002420008dac702e100103e1000009fa6000026c9000003e013006d01ddde400012000000000000000000000000",
        "000000022222219ccfcc6003e000003e000003e000003e000003e000003e000003e0000000000000000000000000000000",
        "000000002000203e003e03e003e03e003e03e003e03e003e03e003d01e205b007ecd300012000000000000000000000000",
        "0000000110002189000d33d002e00e206a00960a5005a0e1001e4b0000ba700007f3000000000000000000000000000000",
        "00000002000012e200069b400087964d1a5788d3c359b67d12bb2ad00e90db00d60a900000000000000000000000000000",
        "000000011000212e102e10890b6001d8b00005f30000ad80005c1d201d306b099000c50000000000000000000000000000",
        "000000021000116b001e20c4088004c2d1000ad600003e000003e000003e000003e0000000000000000000000000000000",
        "000000012222203cccdf00000b700006c00001e20000a700005c00001d200006feeee20000000000000000000000000000",
        "000000003dcc2004b000004b000004b000004b000004b000004b000004b000004b000004d5510027771000000000000000",
        "000000012000001e10000088000001d10000097000002d000000a6000003d000000b5000004c0000001000000000000000",
        "000000005ccd000001e000001e000001e000001e000001e000001e000001e000001e000255e00037770000000000000000",
        "0000000000200000ae60007a1c303a002b1000000000000000000000000000000000000000000000000000000000000000",
        "000000000000000000000000000000000000000000000000000000000000000000000000000005aaaaa200000000000000",
        "000000002b1000004a00000010000000000000000000000000000000000000000000000000000000000000000000000000",
        "00000000000000000000000231000bbad4001005a004bccc01e204c03d009c00bdc7e00020000000000000000000000000",
        "000000007000000e100000e131000ebae400e504c00e100f00e201f00e605c00eabd300001000000000000000000000000",
        "000000000000000000000000220002dbb800c500100f100000f100000b6001002ccb700001000000000000000000000000",
        "0000000000025000005a000225a008daca02e109a04b005a04c006a01e10aa007dcaa00011000000000000000000000000",
        "000000000000000000000000310005dad501e202d03e999f14c333301d2002004dbca00002100000000000000000000000",
        "00000000004750004d63002892101acda60007800000780000078000007800000780000000000000000000000000000000",
        "000000000000000000000001301006daad00e206d02e003d02e003d00d408d003dc9c000004b00687d4001552000000000",
        "000000007000000e100000e121000eabe400e507a00e104b00e104b00e104b00e104b00000000000000000000000000000",
        "000000000260000039000012100005bc000003c000003c000003c000002e1000008ec00000010000000000000000000000",
        "000000000043000007600002210002ac800000780000078000007800000780000078000008800069e30003520000000000",
        "000000006200000c400000c400200c40a700c5b7000cde1000c68a000c40c600c402e30000000000000000000000000000",
        "00000000774000059900000690000069000006900000690000069000005c000000bd900000000000000000000000000000",
        "00000000000000000000011302106dccbd0682e0c2681d0b3681d0b3681d0b3681d0b30000000000000000000000000000",
        "00000000000000000000001021000e9ae400e507900e204b00e104b00e104b00e104b00000000000000000000000000000",
        "000000000000000000000001310006dad301e206b03d002e03d002e01e307b005dbd300002000000000000000000000000",
        "00000000000000000000001031000ebad400e504c00e101f00e101f00e605b00eabd300e110000e1000005000000000000",
        "000000000000000000000001201006dabb01e208b03d005b03d005b01e209b006dbbb000114b000004b000001400000000",
        "000000000000000000000011031005abbd005e201005b000005a000005a000005a00000000000000000000000000000000",
        "000000000000000000000002310006dad400b4000006d94000026d5001008800bccd200012000000000000000000000000",
        "00000000000000008500002a62103adca6000a500000a500000a50000097000003dc700000000000000000000000000000",
        "00000000000000000000001000100e104b00e104b00e104b00e105b00c409b006eb9b00011000000000000000000000000",
        "00000000000000000000011000104c001e00d206900870c4003d2d0000ca800007f3000000000000000000000000000000",
        "0000000000000000000002000001d2000699514095684e1c22c985d00da2ca00a80c600000000000000000000000000000",
        "00000000000000000000011000201d307a003d4c10007f30000ad60007a1d303d103d10000000000000000000000000000",
        "00000000000000000000011000103d001e10c406a00690b4001e3d00009c700004f200005b00008d400005200000000000",
        "000000000000000000000012221008aada00002d20001c50000a800007b00000ddcc800000000000000000000000000000",
        "0000000000ac40004c000005a000006a00014b60003ad30000079000005a000005b000002e720000252000000000000000",
        "00000000017000002c000002c000002c000002c000002c000002c000002c000002c000002c000002c00000180000000000",
        "000000007c6000002e000000f100000e100000b8200005eb1000d300000f100000f000038d000045100000000000000000",
        "0000000000000000000000000000000000006710523b7a0b27607ea0000000000000000000000000000000000000000000",
    ];
}

#[cfg(test)]
mod legend_tests {
    use super::wrap_words;

    #[test]
    fn legend_labels_wrap_at_spaces_and_keep_every_value() {
        let text = "P1 dx=0.02 shifting.coefficient=0 tensile.epsilon=0.2";
        let lines = wrap_words(text, 36);
        assert_eq!(lines, ["P1 dx=0.02 shifting.coefficient=0", "   tensile.epsilon=0.2"]);
        assert!(lines.iter().all(|l| l.chars().count() <= 36));
        assert_eq!(wrap_words("P2 dx=0.1", 36), ["P2 dx=0.1"]);
    }
}
