//! `sphlab --script FILE.toml`: timed panel and pointer actions, replayed
//! through the same [`UiCommand`]s the panel and the pointer send.
//!
//! ```toml
//! [[action]]
//! at = 0.0                 # simulated seconds
//! probe = [10.0, 5.0]      # pin a probe (m), as a click with the probe tool
//! [[action]]
//! at = 0.5
//! set = { b = 2.0e5, alpha = 0.2 }
//! [[action]]
//! at = 1.0
//! export_probes = "probes.csv"
//! [[action]]
//! at = 1.0
//! quit = true
//! ```
//!
//! Each `[[action]]` has `at` (s, finite, >= 0, not before the action above it) and
//! exactly one action key (see [`ACTION_KEYS`] and docs/app.md, Scripts). An action
//! fires at the first frame boundary (before that frame's steps) whose simulated time
//! is at least `at`; actions due together fire in the file's order. A script is checked whole
//! before the window opens: an error names the action (`action[2]`, counted from 0) and
//! the field.

use super::lab::Lab;
use crate::scene::{DensityMode, TimeStepMode};
use crate::sim::eos::Eos;
use crate::sim::kernel::KernelKind;
use crate::stepper::Backend;
use crate::ui::tools::{PointerTool, ToolSettings};
use crate::ui::{StepsPerFrame, UiCommand};
use glam::Vec2;
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// The keys of an action besides `at`: exactly one per `[[action]]`.
pub const ACTION_KEYS: [&str; 19] = [
    "set",
    "step",
    "reset",
    "load",
    "preset",
    "probe",
    "remove_probe",
    "clear_probes",
    "export_probes",
    "screenshot",
    "push",
    "pull",
    "release",
    "pour",
    "stop_pour",
    "erase",
    "drag",
    "drop",
    "quit",
];

/// A held tool's action: `[x, y]`, or `{ at = [x, y], radius = .., strength = .. }`
/// (`speed` for a pour; absent fields take the panel's defaults for the scene,
/// `ToolSettings::for_scene`).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ToolAction {
    #[serde(deserialize_with = "point")]
    pub at: Vec2,
    /// m
    pub radius: Option<f32>,
    /// m/s^2 (push, pull)
    pub strength: Option<f32>,
    /// m/s (pour)
    pub speed: Option<f32>,
}

fn point<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Vec2, D::Error> {
    let v = <[f64; 2]>::deserialize(d)?;
    let p = Vec2::new(v[0] as f32, v[1] as f32);
    if !p.is_finite() {
        return Err(serde::de::Error::custom("expected [x, y] in m, two finite numbers"));
    }
    Ok(p)
}

/// A script that cannot be read or is not valid: the file, and what is wrong where.
#[derive(Debug, thiserror::Error)]
#[error("script {file}: {what}")]
pub struct ScriptError {
    pub file: String,
    pub what: String,
}

/// `set = { ... }`: settings of the panel, applied together. Live settings (c0 or B,
/// alpha, the time step, XSPH, delta-SPH) go to the running solver as one change.
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SetAction {
    /// Sound speed c0, m/s (B follows, eq 48).
    pub c0: Option<f32>,
    /// Tait stiffness B, Pa (c0 follows).
    pub b: Option<f32>,
    pub alpha: Option<f32>,
    /// A fixed time step, s (switches the step to fixed).
    pub dt: Option<f64>,
    /// "adaptive" or "fixed".
    pub time_step: Option<TimeStepMode>,
    /// Courant number of the adaptive step.
    pub courant: Option<f32>,
    pub xsph_eps: Option<f32>,
    /// Particle shifting's A (`shifting.coefficient`; 0 = off).
    pub shifting: Option<f32>,
    /// The artificial pressure's eps (`tensile.epsilon`; 0 = off).
    pub tensile: Option<f32>,
    /// The Riemann-solver pressure (`riemann.enabled`).
    pub riemann: Option<bool>,
    /// Eq 25 at v + dv with XSPH or shifting (`density.transport_velocity`).
    pub transport_velocity: Option<bool>,
    pub delta_sph: Option<bool>,
    /// delta-SPH's delta (switches it on unless `delta_sph = false`).
    pub delta: Option<f32>,
    pub paused: Option<bool>,
    pub solver: Option<SolverName>,
    /// A fixed number of steps per frame ...
    pub steps_per_frame: Option<u32>,
    /// ... or as many as fit this many ms of the frame.
    pub frame_budget_ms: Option<f32>,
    /// The blow-up guard's bound on |rho/rho0 - 1| (0.1 = 10 %).
    pub guard: Option<f32>,
}

/// `solver = "auto" | "cpu" | "gpu"`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SolverName {
    Auto,
    Cpu,
    Gpu,
}

impl From<SolverName> for Backend {
    fn from(s: SolverName) -> Self {
        match s {
            SolverName::Auto => Backend::Auto,
            SolverName::Cpu => Backend::Cpu,
            SolverName::Gpu => Backend::Gpu,
        }
    }
}

/// `reset = { ... }` (or `reset = true`): the reset-only settings to rebuild with.
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ResetAction {
    /// m
    pub dx: Option<f32>,
    pub kernel: Option<KernelKind>,
    pub density: Option<DensityMode>,
}

/// What one `[[action]]` does.
#[derive(Debug, Clone, PartialEq)]
pub enum Action {
    Set(SetAction),
    /// Run this many single steps, then stay paused (the Step button).
    Step(u32),
    Reset(ResetAction),
    /// Load a scene (a built-in name or a file) at t = 0.
    Load(String),
    /// Load the running built-in scene with a measured preset.
    Preset(String),
    /// Pin a probe at this world point, m.
    Probe(Vec2),
    RemoveProbe(u32),
    ClearProbes,
    /// Export the pinned probes to this CSV (None: beside the screenshots).
    ExportProbes(Option<PathBuf>),
    /// Save a screenshot of this frame to this PNG (None: `sphlab-SCENE-TIME.png`); the
    /// lab alone, without a window, ignores it.
    Screenshot(Option<PathBuf>),
    /// Hold the push tool (pull: `Pull`) at a point until `Release`.
    Push(ToolAction),
    Pull(ToolAction),
    /// Let go of push or pull.
    Release,
    /// Pour under a point until `StopPour` (a later `pour` moves it).
    Pour(ToolAction),
    StopPour,
    /// Erase the fluid within the radius of a point, once.
    Erase(ToolAction),
    /// Hold the drag tool at a point: the first grabs the obstacle there, later ones
    /// move it (until `Drop`).
    Drag(Vec2),
    /// Let go of the dragged obstacle.
    Drop,
    /// Close the app (after drawing this frame).
    Quit,
}

/// An action and the simulated time it fires at.
#[derive(Debug, Clone, PartialEq)]
pub struct TimedAction {
    /// s
    pub at_secs: f64,
    pub action: Action,
    /// The action as written (`set = { alpha = 0.2 }`), for the log.
    pub text: String,
}

/// A checked script.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Script {
    /// The file it came from, for messages.
    pub file: String,
    /// In time order.
    pub actions: Vec<TimedAction>,
}

impl Script {
    /// Reads and checks a script file.
    pub fn load(path: &Path) -> Result<Self, ScriptError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| ScriptError { file: file.clone(), what: format!("cannot read it: {e}") })?;
        Self::parse(&text, &file)
    }

    /// Checks a script's text (`file` names it in errors).
    pub fn parse(text: &str, file: &str) -> Result<Self, ScriptError> {
        let error = |what: String| ScriptError { file: file.to_string(), what };
        let doc: toml::Table = text.parse().map_err(|e: toml::de::Error| error(format!("not valid TOML: {e}")))?;
        let mut actions = Vec::new();
        for (key, value) in doc {
            if key != "action" {
                return Err(error(format!("unknown field `{key}`: a script holds only [[action]] tables")));
            }
            let toml::Value::Array(list) = value else {
                return Err(error("`action` must be a list of tables: write each as [[action]]".into()));
            };
            for (index, value) in list.into_iter().enumerate() {
                let action = parse_action(index, value).map_err(error)?;
                if let Some(before) = actions.last().map(|a: &TimedAction| a.at_secs).filter(|t| *t > action.at_secs) {
                    return Err(error(format!(
                        "action[{index}].at = {} s comes before action[{}]'s {before} s: list the actions in time order",
                        action.at_secs,
                        index - 1
                    )));
                }
                actions.push(action);
            }
        }
        Ok(Self { file: file.to_string(), actions })
    }
}

/// One `[[action]]` table: `at` and exactly one action key. Errors name `action[index]`
/// and the field.
fn parse_action(index: usize, value: toml::Value) -> Result<TimedAction, String> {
    let here = format!("action[{index}]");
    let toml::Value::Table(table) = value else { return Err(format!("{here}: must be a table ([[action]])")) };
    let mut at = None;
    let mut kind = None;
    for (key, value) in table {
        if key == "at" {
            at = Some(value);
        } else if ACTION_KEYS.contains(&key.as_str()) {
            if let Some((first, _)) = &kind {
                return Err(format!("{here}: `{first}` and `{key}` in one action: give one per [[action]]"));
            }
            kind = Some((key, value));
        } else {
            return Err(format!("{here}: unknown field `{key}`, expected `at` and one of {}", list(&ACTION_KEYS)));
        }
    }
    let at_secs = match at {
        Some(v) => number(&v)
            .filter(|t| t.is_finite() && *t >= 0.0)
            .ok_or_else(|| format!("{here}.at = {v}: must be a finite simulated time >= 0 s"))?,
        None => return Err(format!("{here}.at: missing: the simulated time (s) the action fires at")),
    };
    let Some((key, value)) = kind else { return Err(format!("{here}: no action: give one of {}", list(&ACTION_KEYS))) };
    let text = format!("{key} = {value}");
    let action = parse_kind(&key, value).map_err(|e| format!("{here}.{key}{e}"))?;
    Ok(TimedAction { at_secs, action, text })
}

/// The action under `key`. Errors start with what follows `action[i].key` (`.field: ...`
/// or `: ...`).
fn parse_kind(key: &str, value: toml::Value) -> Result<Action, String> {
    let flag = |what: &str| match value.as_bool() {
        Some(true) => Ok(()),
        _ => Err(format!(" = {value}: write `{key} = true` to {what}")),
    };
    let count = |what: &str| match value.as_integer() {
        Some(n) if n >= 1 && n <= u32::MAX as i64 => Ok(n as u32),
        _ => Err(format!(" = {value}: expected {what} (an integer >= 1)")),
    };
    let text = |what: &str| match value.as_str() {
        Some(s) if !s.is_empty() => Ok(s.to_string()),
        _ => Err(format!(" = {value}: expected {what} (a non-empty string)")),
    };
    Ok(match key {
        "set" => Action::Set(parse_set(value.clone())?),
        "step" => Action::Step(count("a number of steps")?),
        "reset" => Action::Reset(parse_reset(value.clone())?),
        "load" => Action::Load(text("a built-in scene name or a scene file")?),
        "preset" => Action::Preset(text("a preset name (fast, balanced, accurate)")?),
        "probe" => Action::Probe(parse_point(&value).ok_or_else(|| format!(" = {value}: expected [x, y] in m (two finite numbers)"))?),
        "remove_probe" => Action::RemoveProbe(count("a probe's number (its #)")?),
        "clear_probes" => {
            flag("remove every probe")?;
            Action::ClearProbes
        }
        "export_probes" => match value.as_bool() {
            Some(true) => Action::ExportProbes(None),
            _ => Action::ExportProbes(Some(PathBuf::from(text("a CSV file to write (or true: beside the screenshots)")?))),
        },
        "screenshot" => match value.as_bool() {
            Some(true) => Action::Screenshot(None),
            _ => Action::Screenshot(Some(PathBuf::from(text("a PNG file to write (or true: sphlab-SCENE-TIME.png)")?))),
        },
        "push" | "pull" | "pour" | "erase" => {
            let tool = parse_tool(value.clone())?;
            let positive = |v: Option<f32>, name: &str| match v {
                Some(x) if !(x.is_finite() && x > 0.0) => Err(format!(".{name} = {x}: must be a finite number > 0")),
                _ => Ok(()),
            };
            positive(tool.radius, "radius")?;
            positive(tool.strength, "strength")?;
            positive(tool.speed, "speed")?;
            // One table for the four tools: a field of another tool's is refused, not ignored.
            let (strength, speed) = match key {
                "push" | "pull" => (true, false),
                "pour" => (false, true),
                _ => (false, false),
            };
            let takes = match key {
                "push" | "pull" => "at, radius and strength",
                "pour" => "at, radius and speed",
                _ => "at and radius",
            };
            if tool.strength.is_some() && !strength {
                return Err(format!(".strength: {key} has no strength (it takes {takes})"));
            }
            if tool.speed.is_some() && !speed {
                return Err(format!(".speed: {key} has no speed (it takes {takes})"));
            }
            match key {
                "push" => Action::Push(tool),
                "pull" => Action::Pull(tool),
                "pour" => Action::Pour(tool),
                _ => Action::Erase(tool),
            }
        }
        "release" => {
            flag("let go of push or pull")?;
            Action::Release
        }
        "stop_pour" => {
            flag("stop pouring")?;
            Action::StopPour
        }
        "drag" => Action::Drag(parse_point(&value).ok_or_else(|| format!(" = {value}: expected [x, y] in m (two finite numbers)"))?),
        "drop" => {
            flag("let go of the dragged obstacle")?;
            Action::Drop
        }
        "quit" => {
            flag("close the app")?;
            Action::Quit
        }
        _ => unreachable!("parse_action passes only ACTION_KEYS"),
    })
}

/// `[x, y]`, or a table of [`ToolAction`].
fn parse_tool(value: toml::Value) -> Result<ToolAction, String> {
    if let Some(at) = parse_point(&value) {
        return Ok(ToolAction { at, radius: None, strength: None, speed: None });
    }
    let toml::Value::Table(table) = &value else {
        return Err(format!(" = {value}: expected [x, y] in m (two finite numbers) or {{ at = [x, y], radius = .. }}"));
    };
    if !table.contains_key("at") {
        return Err(".at: missing: the point [x, y] in m the tool acts at".into());
    }
    table_into_beside(value, &["at"])
}

fn parse_set(value: toml::Value) -> Result<SetAction, String> {
    let s: SetAction = table_into(value)?;
    if s == SetAction::default() {
        return Err(": empty: give at least one setting".into());
    }
    let positive = |name: &str, v: Option<f64>| match v {
        Some(v) if !(v.is_finite() && v > 0.0) => Err(format!(".{name} = {v}: must be a finite number > 0")),
        _ => Ok(()),
    };
    // The scene file's ranges (the settings registry, `scene::settings`), so a script is refused before the
    // window opens where the panel would refuse it later; what depends on the scene
    // (B's range, dt's floor) is checked when the action fires.
    let in_range = |name: &str, v: Option<f32>, (lo, hi): (f64, f64)| match v {
        Some(v) if !(v.is_finite() && (lo..=hi).contains(&f64::from(v))) => Err(format!(".{name} = {v}: must be in [{lo}, {hi}]")),
        _ => Ok(()),
    };
    positive("b", s.b.map(f64::from))?;
    positive("dt", s.dt)?;
    positive("c0", s.c0.map(f64::from))?;
    // The scene settings' ranges come from the registry, under their live names.
    let live_range =
        |name: &str| crate::scene::settings::live(name).map(|s| crate::scene::settings::range(s.key)).expect("a registered live setting");
    for (name, v) in [
        ("c0", s.c0),
        ("courant", s.courant),
        ("guard", s.guard),
        ("alpha", s.alpha),
        ("xsph_eps", s.xsph_eps),
        ("shifting", s.shifting),
        ("tensile", s.tensile),
        ("delta", s.delta),
    ] {
        in_range(name, v, live_range(name))?;
    }
    let (lo, hi) = crate::ui::FRAME_BUDGET_MS_RANGE;
    in_range("frame_budget_ms", s.frame_budget_ms, (lo.into(), hi.into()))?;
    if s.steps_per_frame == Some(0) {
        return Err(".steps_per_frame = 0: must be at least 1".into());
    }
    let both = |a: bool, b: bool, what: &str| if a && b { Err(format!(": {what}")) } else { Ok(()) };
    both(s.c0.is_some(), s.b.is_some(), "c0 and b both given: they are one parameter (eq 48), give one")?;
    both(s.dt.is_some(), s.time_step == Some(TimeStepMode::Adaptive), "dt with time_step = \"adaptive\": dt sets a fixed step")?;
    both(s.steps_per_frame.is_some(), s.frame_budget_ms.is_some(), "steps_per_frame and frame_budget_ms both given: give one")?;
    both(s.delta.is_some(), s.delta_sph == Some(false), "delta with delta_sph = false: delta turns delta-SPH on")?;
    Ok(s)
}

fn parse_reset(value: toml::Value) -> Result<ResetAction, String> {
    if value.as_bool() == Some(true) {
        return Ok(ResetAction::default());
    }
    if !value.is_table() {
        return Err(format!(" = {value}: expected true or a table of dx, kernel, density"));
    }
    let r: ResetAction = table_into(value)?;
    match r.dx {
        Some(dx) if !(dx.is_finite() && dx > 0.0) => Err(format!(".dx = {dx}: must be a finite number > 0")),
        _ => Ok(r),
    }
}

/// A table as `T`, an error naming the field that does not fit (`.alpha: invalid type ...`).
fn table_into<T: serde::de::DeserializeOwned>(value: toml::Value) -> Result<T, String> {
    table_into_beside(value, &[])
}

/// [`table_into`] for a table whose `required` fields (present: the caller checked)
/// go with each field checked alone.
fn table_into_beside<T: serde::de::DeserializeOwned>(value: toml::Value, required: &[&str]) -> Result<T, String> {
    let message = |e: toml::de::Error| e.message().to_string();
    let toml::Value::Table(table) = value else { return Err(format!(" = {value}: expected a table {{ key = value, ... }}")) };
    // Field by field first (each beside the required ones), so that the error says which.
    for (key, v) in &table {
        let mut one: toml::Table = required.iter().filter_map(|r| Some((r.to_string(), table.get(*r)?.clone()))).collect();
        one.insert(key.clone(), v.clone());
        toml::Value::Table(one).try_into::<T>().map_err(|e| format!(".{key}: {}", message(e)))?;
    }
    toml::Value::Table(table).try_into().map_err(|e| format!(": {}", message(e)))
}

fn parse_point(value: &toml::Value) -> Option<Vec2> {
    match value.as_array()?.as_slice() {
        [x, y] => Some(Vec2::new(number(x)? as f32, number(y)? as f32)).filter(|p| p.is_finite()),
        _ => None,
    }
}

/// A TOML float or integer.
fn number(v: &toml::Value) -> Option<f64> {
    v.as_float().or_else(|| v.as_integer().map(|i| i as f64))
}

fn list(keys: &[&str]) -> String {
    keys.iter().map(|k| format!("`{k}`")).collect::<Vec<_>>().join(", ")
}

impl Action {
    /// The commands the panel (or the pointer) would send for this action, on the lab
    /// as it is now. `Quit` sends none.
    pub fn commands(&self, lab: &Lab) -> Vec<UiCommand> {
        match self {
            Action::Set(s) => set_commands(s, lab),
            Action::Step(n) => vec![UiCommand::Step; *n as usize],
            Action::Reset(r) => {
                let mut on_reset = lab.reset_settings();
                on_reset.dx = r.dx.unwrap_or(on_reset.dx);
                on_reset.kernel = r.kernel.unwrap_or(on_reset.kernel);
                on_reset.density_mode = r.density.unwrap_or(on_reset.density_mode);
                vec![UiCommand::Reset(on_reset)]
            }
            Action::Load(scene) => vec![UiCommand::LoadScene(scene.clone())],
            Action::Preset(preset) => vec![UiCommand::LoadPreset { scene: lab.source().to_string(), preset: preset.clone() }],
            Action::Probe(at) => PointerTool::Probe.click(*at).into_iter().collect(),
            Action::RemoveProbe(id) => vec![UiCommand::RemoveProbe(*id)],
            Action::ClearProbes => vec![UiCommand::ClearProbes],
            Action::ExportProbes(path) => vec![UiCommand::ExportProbes(path.clone())],
            Action::Screenshot(path) => vec![UiCommand::Screenshot(path.clone())],
            Action::Push(t) | Action::Pull(t) | Action::Pour(t) | Action::Erase(t) => {
                let mut settings = ToolSettings::for_scene(lab.scene());
                settings.radius = t.radius.unwrap_or(settings.radius);
                settings.strength = t.strength.unwrap_or(settings.strength);
                settings.pour_speed = t.speed.unwrap_or(settings.pour_speed);
                let tool = match self {
                    Action::Push(_) => PointerTool::Push,
                    Action::Pull(_) => PointerTool::Pull,
                    Action::Pour(_) => PointerTool::Pour,
                    _ => PointerTool::Erase,
                };
                tool.held(t.at, &settings).into_iter().collect()
            }
            Action::Release => vec![UiCommand::HoldPointer(None)],
            Action::StopPour => vec![UiCommand::Pour(None)],
            Action::Drag(at) => PointerTool::Drag.held(*at, &ToolSettings::for_scene(lab.scene())).into_iter().collect(),
            Action::Drop => PointerTool::Drag.released().into_iter().collect(),
            Action::Quit => Vec::new(),
        }
    }
}

/// A `set`: one live change (as the panel's sliders send), then the run settings.
fn set_commands(s: &SetAction, lab: &Lab) -> Vec<UiCommand> {
    let before = lab.live_settings();
    let mut live = before;
    let eos = lab.params().eos;
    live.c0 = s.b.map_or(s.c0.unwrap_or(live.c0), |b| Eos::c0_from_b(eos.kind, b, eos.rest_density, eos.gamma));
    live.alpha = s.alpha.unwrap_or(live.alpha);
    live.courant = s.courant.unwrap_or(live.courant);
    live.xsph_eps = s.xsph_eps.unwrap_or(live.xsph_eps);
    live.shifting = s.shifting.unwrap_or(live.shifting);
    live.tensile = s.tensile.unwrap_or(live.tensile);
    live.riemann = s.riemann.unwrap_or(live.riemann);
    live.transport_velocity = s.transport_velocity.unwrap_or(live.transport_velocity);
    if let Some(dt) = s.dt {
        live.fixed_dt_secs = dt;
        live.time_mode = TimeStepMode::Fixed;
    }
    live.time_mode = s.time_step.unwrap_or(live.time_mode);
    if let Some(delta) = s.delta {
        live.delta = delta;
        live.delta_sph = true;
    }
    live.delta_sph = s.delta_sph.unwrap_or(live.delta_sph);
    let mut out = Vec::new();
    if live != before {
        out.push(UiCommand::SetLive(live));
    }
    out.extend(s.solver.map(|b| UiCommand::SetSolver(b.into())));
    out.extend(s.steps_per_frame.map(|n| UiCommand::SetStepsPerFrame(StepsPerFrame::Fixed(n))));
    out.extend(s.frame_budget_ms.map(|millis| UiCommand::SetStepsPerFrame(StepsPerFrame::Budget { millis })));
    out.extend(s.guard.map(UiCommand::SetGuardBound));
    out.extend(s.paused.map(UiCommand::SetPaused));
    out
}

/// What a script's commands are applied to: the lab alone (tests, headless), or the
/// app's window, which also handles the view's commands and shows the new settings in
/// the panel.
pub trait ScriptTarget {
    fn lab(&self) -> &Lab;
    fn apply(&mut self, command: UiCommand);
}

impl ScriptTarget for Lab {
    fn lab(&self) -> &Lab {
        self
    }

    fn apply(&mut self, command: UiCommand) {
        Lab::apply(self, command);
    }
}

/// A script being replayed: the actions not yet fired.
#[derive(Debug, Clone)]
pub struct ScriptRunner {
    script: Script,
    next: usize,
}

impl ScriptRunner {
    pub fn new(script: Script) -> Self {
        Self { script, next: 0 }
    }

    /// Every action has fired.
    pub fn finished(&self) -> bool {
        self.next >= self.script.actions.len()
    }

    /// At a frame boundary: fires, in order, the actions due at the lab's simulated time
    /// (`at` <= t), each on the lab as the one before left it, logging each (and any
    /// refusal) to the terminal. Returns true when one of them is `quit`.
    pub fn fire(&mut self, target: &mut impl ScriptTarget) -> bool {
        let mut quit = false;
        while let Some(timed) = self.script.actions.get(self.next) {
            let t = target.lab().time_secs();
            if timed.at_secs > t {
                break;
            }
            let index = self.next;
            self.next += 1;
            println!("script: t = {t:.6} s: action[{index}] (at = {} s): {}", timed.at_secs, timed.text);
            quit |= timed.action == Action::Quit;
            let before = target.lab().message.clone();
            for command in timed.action.commands(target.lab()) {
                target.apply(command);
            }
            if let Some(m) = target.lab().message.as_ref().filter(|m| Some(*m) != before.as_ref()) {
                eprintln!("script: action[{index}]: {m}");
            }
        }
        quit
    }
}
