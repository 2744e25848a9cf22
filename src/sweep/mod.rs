//! Speed/accuracy sweeps: `sphlab sweep SCENE --vary KEY=V1,V2,... --out DIR`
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
    #[error("--end {} with {combination}'s time.output_every = {every} s asks for more than {max_rows} probe rows a run: give a shorter --end, or vary time.output_every", crate::scene::validate::fmt_num(*end))]
    EndPastRows { end: f64, every: f64, max_rows: f64, combination: String },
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

/// Refuses a key varied twice or also given with --set, and an --end that is not a
/// finite number > 0 or comes with a varied time.end.
fn check_varies(varies: &[Vary], set: &[String], end_secs: Option<f64>) -> Result<(), SweepError> {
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
        if let Some(v) = varies.iter().find(|v| v.key == "time.end") {
            return Err(SweepError::BadVary {
                arg: format!("{}={}", v.key, v.values.join(",")),
                message: "--end sets every run's end: vary time.end without --end, or give --end alone".into(),
            });
        }
    }
    Ok(())
}

/// Loads the scene with each varied value and the other keys at their first values, so
/// a bad key or value is named by itself (the scene with --set alone need not be valid:
/// --vary time.dt=... --set time.mode=fixed).
fn check_each_value(scene_name: &str, varies: &[Vary], set: &[String]) -> Result<(), SweepError> {
    for (k, v) in varies.iter().enumerate() {
        for value in &v.values {
            let mut overrides = set.to_vec();
            overrides.extend(varies.iter().enumerate().filter(|(j, _)| *j != k).map(|(_, w)| format!("{}={}", w.key, w.values[0])));
            overrides.push(format!("{}={value}", v.key));
            scene::load(scene_name, &overrides).map_err(|e| value_error(e, &v.key, value, set, &overrides))?;
        }
    }
    Ok(())
}

/// The backends asked for, each once in the order given (none: the CPU).
fn unique_backends(backends: &[Backend]) -> Vec<Backend> {
    let mut backends_unique: Vec<Backend> = Vec::new();
    for b in backends {
        if !backends_unique.contains(b) {
            backends_unique.push(*b);
        }
    }
    if backends_unique.is_empty() {
        backends_unique.push(Backend::Cpu);
    }
    backends_unique
}

/// The values of combination `index` of `varies`: mixed radix, the last --vary fastest.
fn combination_values(varies: &[Vary], index: usize) -> Vec<String> {
    let mut rest = index;
    let mut values = vec![String::new(); varies.len()];
    for (k, v) in varies.iter().enumerate().rev() {
        values[k] = v.values[rest % v.values.len()].clone();
        rest /= v.values.len();
    }
    values
}

/// Loads and validates each of the `count` combinations, refusing one whose runs would
/// write more probe rows to `end_secs` than a run may.
fn load_combinations(
    scene_name: &str,
    varies: &[Vary],
    set: &[String],
    count: usize,
    end_secs: Option<f64>,
) -> Result<Vec<(Vec<String>, Scene)>, SweepError> {
    let mut combinations = Vec::with_capacity(count);
    for index in 0..count {
        let values = combination_values(varies, index);
        let mut overrides = set.to_vec();
        overrides.extend(varies.iter().zip(&values).map(|(v, value)| format!("{}={value}", v.key)));
        let scene = scene::load(scene_name, &overrides).map_err(|e| SweepError::BadCombination {
            combination: describe(&varies.iter().map(|v| v.key.clone()).collect::<Vec<_>>(), &values),
            message: e.to_string(),
        })?;
        // The row limit each run would refuse at its start (run's own check), refused
        // here once.
        if let Some(end) = end_secs.filter(|e| crate::run::check_output_counts(*e, scene.time.output_every, None).is_err()) {
            return Err(SweepError::EndPastRows {
                end,
                every: scene.time.output_every,
                max_rows: crate::scene::validate::MAX_OUTPUT_ROWS,
                combination: describe(&varies.iter().map(|v| v.key.clone()).collect::<Vec<_>>(), &values),
            });
        }
        combinations.push((values, scene));
    }
    Ok(combinations)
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
    check_varies(&varies, set, end_secs)?;
    check_each_value(scene_name, &varies, set)?;
    let count = varies.iter().map(|v| v.values.len()).try_fold(1usize, |n, m| n.checked_mul(m)).unwrap_or(usize::MAX);
    let backends_unique = unique_backends(backends);
    if count.saturating_mul(backends_unique.len()) > MAX_RUNS {
        return Err(SweepError::TooManyRuns { count: count.saturating_mul(backends_unique.len()) });
    }
    let combinations = load_combinations(scene_name, &varies, set, count, end_secs)?;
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

/// Makes `dir` ready for a sweep: refuses an earlier sweep's sweep.csv without --force,
/// and removes its outputs (no stale plot, front or fit beside the new sweep.csv).
fn clear_out_dir(dir: &Path, force: bool) -> Result<[PathBuf; 4], SweepError> {
    std::fs::create_dir_all(dir).map_err(io_err(dir))?;
    let paths = output_paths(dir);
    if paths[0].exists() && !force {
        return Err(SweepError::OutputExists { path: dir.display().to_string() });
    }
    for p in &paths {
        if p.exists() {
            std::fs::remove_file(p).map_err(io_err(p))?;
        }
    }
    Ok(paths)
}

/// Creates `sweep.csv` at `path` with its header written and flushed.
fn create_sweep_csv(path: &Path, keys: &[String], errors: &[&str]) -> Result<std::io::BufWriter<std::fs::File>, SweepError> {
    let file = std::fs::File::create(path).map_err(io_err(path))?;
    let mut csv = std::io::BufWriter::new(file);
    writeln!(csv, "{}", csv_header(keys, errors)).and_then(|_| csv.flush()).map_err(io_err(path))?;
    Ok(csv)
}

/// Runs `scene` with `run_opts` and gives its row: the run's summary, or why it could not
/// start. `given_dx` is dx as varied (0.1, not the f32 0.10000000149 the solver holds);
/// an error without a column in `errors` is noted once (`warned`), and an interrupted
/// run's reason is put in `interrupted`.
fn run_row(
    values: &[String],
    scene: &Scene,
    run_opts: &RunOptions,
    given_dx: Option<f64>,
    errors: &[&str],
    warned: &mut Vec<String>,
    interrupted: &mut Option<String>,
) -> SweepRow {
    let run_started = Instant::now();
    match run(scene, run_opts) {
        Ok(result) => {
            if let Some(why) = &result.interrupted {
                *interrupted = Some(why.clone());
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
                values: values.to_vec(),
                // The solver that ran (`--backend auto` picks one per run).
                backend: s.backend.into(),
                particles: Some(s.particles),
                wall_particles: Some(s.wall_particles),
                steps: Some(s.steps),
                sim_time: Some(s.sim_time),
                wall_secs: s.wall_secs,
                particle_steps_per_sec: Some(s.particle_steps_per_sec),
                dx: given_dx.unwrap_or(s.settings.dx as f64),
                errors: if finished { s.errors.into_iter().filter(|(_, v)| v.is_finite()).collect() } else { BTreeMap::new() },
                stopped_early: s.stopped_early,
            }
        }
        Err(e) => SweepRow {
            values: values.to_vec(),
            backend: run_opts.backend,
            particles: None,
            wall_particles: None,
            steps: None,
            sim_time: None,
            wall_secs: run_started.elapsed().as_secs_f64(),
            particle_steps_per_sec: None,
            dx: given_dx.unwrap_or(scene.dx as f64),
            errors: BTreeMap::new(),
            stopped_early: Some(e.to_string()),
        },
    }
}

/// Runs a planned sweep and writes its outputs.
pub fn sweep(plan: &Plan, opts: &SweepOptions) -> Result<SweepResult, SweepError> {
    let paths = clear_out_dir(&opts.out_dir, opts.force)?;
    let errors = &plan.error_names()[..];
    let mut csv = create_sweep_csv(&paths[0], &plan.keys, errors)?;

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
            let row = run_row(values, scene, &run_opts, dx_of(values), errors, &mut warned, &mut interrupted);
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

/// A number in four significant figures (plain from 1e-3 to 1e5), for tables and messages.
pub(crate) fn short(v: f64) -> String {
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
pub(crate) fn table(header: &[String], rows: &[Vec<String>]) -> String {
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
    crate::cli::start_thread_pool(args.threads)?;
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

pub mod plot;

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
