//! Scene files: the TOML schema, `--set` overrides, and validation whose errors
//! name the field and the allowed range. The README documents every key.

pub mod reference;

use crate::sim::eos::EosKind;
use crate::sim::kernel::KernelKind;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Built-in scenes, embedded so the binary works from any directory.
pub const BUILTIN_SCENES: [(&str, &str); 3] = [
    ("drop", include_str!("../../assets/scenes/drop.toml")),
    ("hydrostatic", include_str!("../../assets/scenes/hydrostatic.toml")),
    ("dam-break", include_str!("../../assets/scenes/dam-break.toml")),
];

/// The most particles a scene may ask for on the CPU (fluid + boundary). Each
/// particle costs about 150 bytes of solver state, so this is ~3 GB.
pub const MAX_PARTICLES: usize = 20_000_000;
/// The most cells the neighbour grid may have (4 bytes each, twice).
pub const MAX_GRID_CELLS: usize = 64_000_000;

#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    #[error("unknown scene `{0}`: give a built-in name (drop, hydrostatic, dam-break) or a path to a .toml file")]
    UnknownScene(String),
    #[error("cannot read scene file {path}: {source}")]
    Io { path: String, source: std::io::Error },
    #[error("scene {origin}: {message}")]
    Parse { origin: String, message: String },
    #[error("--set {assignment}: {message}")]
    BadOverride { assignment: String, message: String },
    #[error("scene field `{field}` = {value}: {allowed}")]
    Invalid { field: String, value: String, allowed: String },
}

fn invalid(field: impl Into<String>, value: impl std::fmt::Display, allowed: impl Into<String>) -> SceneError {
    SceneError::Invalid { field: field.into(), value: value.to_string(), allowed: allowed.into() }
}

/// Which validation case (probes and reference answer) a scene belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Case {
    /// Elliptical drop (Monaghan 1994): exact ODE reference.
    Drop,
    /// Water at rest in a tank: rho0 g depth reference.
    Hydrostatic,
    /// Collapsing column: Martin & Moyce (1952) reference.
    DamBreak,
    /// A user's scene: the common probes only.
    #[default]
    Custom,
}

impl Case {
    pub fn name(self) -> &'static str {
        match self {
            Case::Drop => "drop",
            Case::Hydrostatic => "hydrostatic",
            Case::DamBreak => "dam-break",
            Case::Custom => "custom",
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum DensityMode {
    /// d rho/dt = sum_b m_b v_ab . grad_a W_ab (eq 25).
    #[default]
    Continuity,
    /// rho_a = sum_b m_b W_ab (eq 8).
    Summation,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum TimeStepMode {
    Fixed,
    #[default]
    Adaptive,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Integrator {
    /// The seed's semi-implicit (symplectic) Euler, eq 49. First order.
    #[default]
    SymplecticEuler,
    /// Leapfrog kick-drift-kick. Second order.
    Leapfrog,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum BoundaryModel {
    /// Monaghan (1994) repulsive boundary particles, eq 41: one line per wall.
    #[default]
    LennardJones,
    /// Dynamic boundary particles (Crespo et al. 2007): fixed layers, as thick as the
    /// kernel support, that evolve density by eq 25 and push back by their pressure.
    Dynamic,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Side {
    Left,
    Right,
    Bottom,
    Top,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct DensitySection {
    #[serde(default)]
    pub mode: DensityMode,
    /// delta of the delta-SPH density diffusion (Molteni & Colagrossi 2009); 0 = off.
    #[serde(default)]
    pub diffusion: f32,
}

impl Default for DensitySection {
    fn default() -> Self {
        Self { mode: DensityMode::Continuity, diffusion: 0.0 }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct EosSection {
    #[serde(default)]
    pub kind: EosKind,
    #[serde(default = "default_gamma")]
    pub gamma: f32,
    /// Sound speed c0, m/s. When neither c0 nor b is given: 10 v_max (eq 37).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub c0: Option<f32>,
    /// Tait stiffness B, Pa (eq 48); an alternative to c0.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub b: Option<f32>,
}

fn default_gamma() -> f32 {
    7.0
}

impl Default for EosSection {
    fn default() -> Self {
        Self { kind: EosKind::Tait, gamma: 7.0, c0: None, b: None }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ViscositySection {
    #[serde(default = "default_alpha")]
    pub alpha: f32,
    #[serde(default)]
    pub beta: f32,
}

fn default_alpha() -> f32 {
    0.1
}

impl Default for ViscositySection {
    fn default() -> Self {
        Self { alpha: 0.1, beta: 0.0 }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, Default)]
#[serde(deny_unknown_fields)]
pub struct XsphSection {
    /// XSPH epsilon (eq 40); 0 = off.
    #[serde(default)]
    pub eps: f32,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct TimeSection {
    #[serde(default)]
    pub mode: TimeStepMode,
    /// Fixed step, s (required when mode = "fixed").
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dt: Option<f64>,
    /// Courant number C of the adaptive step.
    #[serde(default = "default_courant")]
    pub courant: f32,
    #[serde(default)]
    pub integrator: Integrator,
    /// Default end time of a run, s.
    pub end: f64,
    /// Default interval between probe rows, s.
    pub output_every: f64,
}

fn default_courant() -> f32 {
    0.25
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Rect {
    pub min: [f32; 2],
    pub max: [f32; 2],
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Tank {
    /// The inside of the tank (the water may fill up to these lines), m.
    pub min: [f32; 2],
    pub max: [f32; 2],
    #[serde(default = "all_sides")]
    pub walls: Vec<Side>,
}

fn all_sides() -> Vec<Side> {
    vec![Side::Left, Side::Right, Side::Bottom, Side::Top]
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct BoundarySection {
    #[serde(default)]
    pub model: BoundaryModel,
    /// Spacing of wall particles along a wall, in units of dx.
    #[serde(default = "default_wall_spacing")]
    pub spacing_over_dx: f32,
    /// LJ range r0 in units of dx (eq 41; the seed: the initial spacing).
    #[serde(default = "one")]
    pub r0_over_dx: f32,
    /// LJ strength D, m^2/s^2 (eq 41). Default 2.5 v_max^2, which is 5 g H for a column of depth H.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub strength: Option<f32>,
    #[serde(default = "default_p1")]
    pub p1: f32,
    #[serde(default = "default_p2")]
    pub p2: f32,
}

fn default_wall_spacing() -> f32 {
    0.5
}
fn one() -> f32 {
    1.0
}
fn default_p1() -> f32 {
    4.0
}
fn default_p2() -> f32 {
    2.0
}

impl Default for BoundarySection {
    fn default() -> Self {
        Self { model: BoundaryModel::LennardJones, spacing_over_dx: 0.5, r0_over_dx: 1.0, strength: None, p1: 4.0, p2: 2.0 }
    }
}

/// How a fluid block starts.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, Default)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Initial {
    /// At rest, at rest density, no pressure (the seed's start).
    #[default]
    Rest,
    /// At rest with the hydrostatic density rho(P = rho0 |g| depth): pre-pressurised.
    Hydrostatic,
    /// Uniform velocity, m/s.
    Uniform { velocity: [f32; 2] },
    /// Monaghan's elliptical drop: v = (-a0 x, a0 y) about the centre,
    /// P = 0.5 rho0 a0^2 (R^2 - r^2). a0 in 1/s.
    EllipticDrop { a0: f32 },
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(tag = "shape", rename_all = "kebab-case", deny_unknown_fields)]
pub enum FluidBlock {
    /// Particles on a square lattice of spacing dx filling [min, max].
    Box {
        min: [f32; 2],
        max: [f32; 2],
        #[serde(default)]
        initial: Initial,
    },
    /// Particles on concentric rings of spacing dx filling a disc.
    Circle {
        centre: [f32; 2],
        radius: f32,
        #[serde(default)]
        initial: Initial,
    },
}

impl FluidBlock {
    pub fn initial(&self) -> &Initial {
        match self {
            FluidBlock::Box { initial, .. } | FluidBlock::Circle { initial, .. } => initial,
        }
    }

    /// Bounding box (min, max), m.
    pub fn bounds(&self) -> ([f32; 2], [f32; 2]) {
        match self {
            FluidBlock::Box { min, max, .. } => (*min, *max),
            FluidBlock::Circle { centre, radius, .. } => {
                ([centre[0] - radius, centre[1] - radius], [centre[0] + radius, centre[1] + radius])
            }
        }
    }

    pub fn area(&self) -> f64 {
        match self {
            FluidBlock::Box { min, max, .. } => (max[0] - min[0]) as f64 * (max[1] - min[1]) as f64,
            FluidBlock::Circle { radius, .. } => std::f64::consts::PI * (*radius as f64).powi(2),
        }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ProbeSection {
    /// Depth range (m below the initial free surface) of the hydrostatic band probe.
    #[serde(default = "default_band")]
    pub band_depth: [f32; 2],
}

fn default_band() -> [f32; 2] {
    [3.7, 4.0]
}

impl Default for ProbeSection {
    fn default() -> Self {
        Self { band_depth: default_band() }
    }
}

/// A scene file, as written.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    pub name: String,
    #[serde(default)]
    pub description: String,
    #[serde(default)]
    pub case: Case,
    /// Initial particle spacing, m.
    pub dx: f32,
    /// Smoothing length over spacing, h / dx.
    #[serde(default = "default_h_over_dx")]
    pub h_over_dx: f32,
    /// rho0, kg/m^2 (2D: mass per unit area; the seed's 1000).
    #[serde(default = "default_rest_density")]
    pub rest_density: f32,
    /// Body acceleration, m/s^2. [0, 0] means the scene has no gravity pass.
    #[serde(default)]
    pub gravity: [f32; 2],
    #[serde(default)]
    pub kernel: KernelKind,
    #[serde(default)]
    pub density: DensitySection,
    #[serde(default)]
    pub eos: EosSection,
    #[serde(default)]
    pub viscosity: ViscositySection,
    #[serde(default)]
    pub xsph: XsphSection,
    pub time: TimeSection,
    /// Walls; absent means the scene has none (and no wall pass).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tank: Option<Tank>,
    /// Region outside which a particle counts as escaped (required without a tank).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub domain: Option<Rect>,
    #[serde(default)]
    pub boundary: BoundarySection,
    #[serde(default)]
    pub probes: ProbeSection,
    pub fluid: Vec<FluidBlock>,
}

fn default_h_over_dx() -> f32 {
    1.3
}
fn default_rest_density() -> f32 {
    1000.0
}

/// Loads a scene by built-in name or path, applies `--set KEY=VALUE` overrides, and validates it.
pub fn load(name_or_path: &str, overrides: &[String]) -> Result<Scene, SceneError> {
    let (origin, text) = if let Some((_, text)) = BUILTIN_SCENES.iter().find(|(n, _)| *n == name_or_path) {
        (format!("`{name_or_path}` (built-in)"), text.to_string())
    } else {
        let path = Path::new(name_or_path);
        if !path.exists() {
            return Err(SceneError::UnknownScene(name_or_path.to_string()));
        }
        let text = std::fs::read_to_string(path).map_err(|source| SceneError::Io { path: path.display().to_string(), source })?;
        (path.display().to_string(), text)
    };
    from_toml(&origin, &text, overrides)
}

/// Parses scene text, applies overrides and validates.
pub fn from_toml(origin: &str, text: &str, overrides: &[String]) -> Result<Scene, SceneError> {
    let parse_err = |e: toml::de::Error| SceneError::Parse { origin: origin.to_string(), message: e.to_string() };
    let scene: Scene = if overrides.is_empty() {
        toml::from_str(text).map_err(parse_err)?
    } else {
        let mut table: toml::Table = toml::from_str(text).map_err(parse_err)?;
        for assignment in overrides {
            apply_override(&mut table, assignment)?;
        }
        // Re-deserialise through text so errors keep toml's key names and context.
        let text = toml::to_string(&table).map_err(|e| SceneError::Parse { origin: origin.to_string(), message: e.to_string() })?;
        toml::from_str(&text).map_err(|e| SceneError::BadOverride { assignment: overrides.join(" "), message: e.to_string() })?
    };
    scene.validate()?;
    Ok(scene)
}

/// Applies one `KEY=VALUE` (dotted key; numeric segments index arrays) to a TOML table.
pub fn apply_override(table: &mut toml::Table, assignment: &str) -> Result<(), SceneError> {
    let bad = |message: String| SceneError::BadOverride { assignment: assignment.to_string(), message };
    let (key, raw) = assignment.split_once('=').ok_or_else(|| bad("expected KEY=VALUE, e.g. dx=0.05".into()))?;
    let key = key.trim();
    let raw = raw.trim();
    if key.is_empty() {
        return Err(bad("empty key".into()));
    }
    // A TOML literal when it parses as one (numbers, booleans, arrays, nan, inf), else a bare string.
    let value: toml::Value = match toml::from_str::<toml::Table>(&format!("v = {raw}")) {
        Ok(mut t) => t.remove("v").expect("parsed table has key v"),
        Err(_) => toml::Value::String(raw.to_string()),
    };
    let segments: Vec<&str> = key.split('.').collect();
    let mut node = TomlNode::Table(table);
    for (i, seg) in segments.iter().enumerate() {
        let last = i + 1 == segments.len();
        let path = segments[..=i].join(".");
        node = match node {
            TomlNode::Table(t) => {
                if last {
                    t.insert(seg.to_string(), value);
                    return Ok(());
                }
                let entry = t.entry(seg.to_string()).or_insert_with(|| toml::Value::Table(toml::Table::new()));
                TomlNode::from_value(entry).ok_or_else(|| bad(format!("`{path}` is a value, not a section")))?
            }
            TomlNode::Array(a) => {
                let len = a.len();
                let index: usize = seg.parse().map_err(|_| bad(format!("`{path}`: expected an index 0..{len}")))?;
                let entry = a.get_mut(index).ok_or_else(|| bad(format!("`{path}`: index out of range, the scene has {len}")))?;
                if last {
                    *entry = value;
                    return Ok(());
                }
                TomlNode::from_value(entry).ok_or_else(|| bad(format!("`{path}` is a value, not a section")))?
            }
        };
    }
    Ok(())
}

enum TomlNode<'a> {
    Table(&'a mut toml::Table),
    Array(&'a mut Vec<toml::Value>),
}

impl<'a> TomlNode<'a> {
    fn from_value(v: &'a mut toml::Value) -> Option<Self> {
        match v {
            toml::Value::Table(t) => Some(TomlNode::Table(t)),
            toml::Value::Array(a) => Some(TomlNode::Array(a)),
            _ => None,
        }
    }
}

fn check_positive(field: &str, v: f64) -> Result<(), SceneError> {
    if !v.is_finite() || v <= 0.0 {
        return Err(invalid(field, fmt_num(v), "must be a finite number > 0"));
    }
    Ok(())
}

fn check_range(field: &str, v: f64, lo: f64, hi: f64) -> Result<(), SceneError> {
    if !v.is_finite() || v < lo || v > hi {
        return Err(invalid(field, fmt_num(v), format!("must be a finite number in [{lo}, {hi}]")));
    }
    Ok(())
}

fn check_finite2(field: &str, v: [f32; 2]) -> Result<(), SceneError> {
    if !v[0].is_finite() || !v[1].is_finite() {
        return Err(invalid(field, format!("{v:?}"), "must be two finite numbers"));
    }
    Ok(())
}

fn check_rect(field: &str, min: [f32; 2], max: [f32; 2]) -> Result<(), SceneError> {
    check_finite2(&format!("{field}.min"), min)?;
    check_finite2(&format!("{field}.max"), max)?;
    if max[0] <= min[0] || max[1] <= min[1] {
        return Err(invalid(
            format!("{field}.max"),
            format!("{max:?}"),
            format!("must exceed {field}.min = {min:?} in x and y (a length must be > 0)"),
        ));
    }
    Ok(())
}

fn fmt_num(v: f64) -> String {
    if v.is_nan() {
        "NaN".into()
    } else {
        format!("{v}")
    }
}

impl Scene {
    /// Checks every field against its allowed range; the error names the first bad field.
    pub fn validate(&self) -> Result<(), SceneError> {
        check_positive("dx", self.dx as f64)?;
        check_range("h_over_dx", self.h_over_dx as f64, 0.5, 4.0)?;
        check_positive("rest_density", self.rest_density as f64)?;
        check_finite2("gravity", self.gravity)?;
        check_range("density.diffusion", self.density.diffusion as f64, 0.0, 1.0)?;
        check_range("eos.gamma", self.eos.gamma as f64, 1.0, 10.0)?;
        if let Some(c0) = self.eos.c0 {
            check_positive("eos.c0", c0 as f64)?;
        }
        if let Some(b) = self.eos.b {
            check_positive("eos.b", b as f64)?;
        }
        if let (Some(_), Some(b)) = (self.eos.c0, self.eos.b) {
            return Err(invalid("eos.b", b, "give eos.c0 or eos.b, not both (they are linked by B = rho0 c0^2 / gamma)"));
        }
        check_range("viscosity.alpha", self.viscosity.alpha as f64, 0.0, 100.0)?;
        check_range("viscosity.beta", self.viscosity.beta as f64, 0.0, 100.0)?;
        check_range("xsph.eps", self.xsph.eps as f64, 0.0, 1.0)?;
        check_range("time.courant", self.time.courant as f64, 1e-3, 2.0)?;
        check_positive("time.end", self.time.end)?;
        check_positive("time.output_every", self.time.output_every)?;
        match (self.time.mode, self.time.dt) {
            (TimeStepMode::Fixed, None) => return Err(invalid("time.dt", "missing", "required when time.mode = \"fixed\" (seconds, > 0)")),
            (_, Some(dt)) => check_positive("time.dt", dt)?,
            _ => {}
        }
        let b = &self.boundary;
        check_range("boundary.spacing_over_dx", b.spacing_over_dx as f64, 0.05, 2.0)?;
        let support_over_dx = self.kernel.support_over_h() * self.h_over_dx;
        check_range("boundary.r0_over_dx", b.r0_over_dx as f64, 0.1, support_over_dx as f64)?;
        if let Some(d) = b.strength {
            check_positive("boundary.strength", d as f64)?;
        }
        check_range("boundary.p1", b.p1 as f64, 1.0, 24.0)?;
        check_range("boundary.p2", b.p2 as f64, 0.0, 24.0)?;
        if b.p2 >= b.p1 {
            return Err(invalid("boundary.p2", b.p2, format!("must be below boundary.p1 = {} (else the force attracts)", b.p1)));
        }
        let band = self.probes.band_depth;
        check_finite2("probes.band_depth", band)?;
        if band[0] < 0.0 || band[1] <= band[0] {
            return Err(invalid("probes.band_depth", format!("{band:?}"), "must be [top, bottom] depths with 0 <= top < bottom"));
        }

        let region = match (&self.tank, &self.domain) {
            (Some(t), _) => {
                check_rect("tank", t.min, t.max)?;
                if t.walls.is_empty() {
                    return Err(invalid(
                        "tank.walls",
                        "[]",
                        "list at least one of \"left\", \"right\", \"bottom\", \"top\" (or drop [tank] and give [domain])",
                    ));
                }
                if let Some(d) = &self.domain {
                    check_rect("domain", d.min, d.max)?;
                }
                (t.min, t.max)
            }
            (None, Some(d)) => {
                check_rect("domain", d.min, d.max)?;
                (d.min, d.max)
            }
            (None, None) => {
                return Err(invalid(
                    "domain",
                    "missing",
                    "a scene without [tank] needs [domain] with min and max (m), the region a particle must stay in",
                ))
            }
        };

        if self.fluid.is_empty() {
            return Err(invalid("fluid", "[]", "needs at least one [[fluid]] block"));
        }
        let mut estimated = 0.0f64;
        for (i, block) in self.fluid.iter().enumerate() {
            let field = format!("fluid.{i}");
            match block {
                FluidBlock::Box { min, max, .. } => check_rect(&field, *min, *max)?,
                FluidBlock::Circle { centre, radius, .. } => {
                    check_finite2(&format!("{field}.centre"), *centre)?;
                    check_positive(&format!("{field}.radius"), *radius as f64)?;
                }
            }
            match block.initial() {
                Initial::Uniform { velocity } => check_finite2(&format!("{field}.initial.velocity"), *velocity)?,
                Initial::EllipticDrop { a0 } if !a0.is_finite() => {
                    return Err(invalid(format!("{field}.initial.a0"), a0, "must be a finite number (1/s)"));
                }
                _ => {}
            }
            let (lo, hi) = block.bounds();
            let eps = 1e-4 * self.dx;
            if lo[0] < region.0[0] - eps || lo[1] < region.0[1] - eps || hi[0] > region.1[0] + eps || hi[1] > region.1[1] + eps {
                let what = if self.tank.is_some() { "tank" } else { "domain" };
                return Err(invalid(
                    field,
                    format!("spanning {lo:?}..{hi:?}"),
                    format!("must lie inside the {what} {:?}..{:?}", region.0, region.1),
                ));
            }
            estimated += block.area() / (self.dx as f64 * self.dx as f64);
        }
        if let Some(t) = &self.tank {
            let perimeter = 2.0 * ((t.max[0] - t.min[0]) + (t.max[1] - t.min[1])) as f64;
            estimated += perimeter / (self.dx as f64 * b.spacing_over_dx as f64);
        }
        if estimated > MAX_PARTICLES as f64 {
            return Err(invalid("dx", self.dx, format!("gives about {estimated:.3e} particles; the limit is {MAX_PARTICLES} (raise dx)")));
        }
        let cell = (support_over_dx * self.dx) as f64;
        let cells = ((region.1[0] - region.0[0]) as f64 / cell + 3.0) * ((region.1[1] - region.0[1]) as f64 / cell + 3.0);
        if cells > MAX_GRID_CELLS as f64 {
            return Err(invalid(
                if self.tank.is_some() { "tank" } else { "domain" },
                format!("{:?}..{:?}", region.0, region.1),
                format!("needs {cells:.3e} grid cells of {cell} m; the limit is {MAX_GRID_CELLS} (shrink the region or raise dx)"),
            ));
        }

        match self.case {
            Case::Drop => {
                let ok = self.fluid.len() == 1 && matches!(self.fluid[0], FluidBlock::Circle { initial: Initial::EllipticDrop { .. }, .. });
                if !ok {
                    return Err(invalid(
                        "case",
                        "\"drop\"",
                        "needs exactly one [[fluid]] with shape = \"circle\" and initial.kind = \"elliptic-drop\"",
                    ));
                }
            }
            Case::Hydrostatic | Case::DamBreak => {
                let ok = self.tank.as_ref().is_some_and(|t| t.walls.contains(&Side::Bottom) && t.walls.contains(&Side::Left))
                    && self.fluid.len() == 1
                    && matches!(self.fluid[0], FluidBlock::Box { .. });
                if !ok {
                    return Err(invalid(
                        "case",
                        format!("\"{}\"", self.case.name()),
                        "needs a [tank] with left and bottom walls and exactly one [[fluid]] with shape = \"box\"",
                    ));
                }
            }
            Case::Custom => {}
        }
        Ok(())
    }

    /// Height of the tallest fluid block, m (sets v_max = sqrt(2 g H)).
    pub fn fluid_height(&self) -> f32 {
        self.fluid
            .iter()
            .map(|b| {
                let (lo, hi) = b.bounds();
                hi[1] - lo[1]
            })
            .fold(0.0, f32::max)
    }

    /// The largest expected speed, m/s: sqrt(2 |g| H) for falling water, or the initial speed.
    pub fn expected_max_speed(&self) -> f32 {
        let g = (self.gravity[0].powi(2) + self.gravity[1].powi(2)).sqrt();
        let mut v = (2.0 * g * self.fluid_height()).sqrt();
        for block in &self.fluid {
            let initial = match (block, block.initial()) {
                (FluidBlock::Circle { radius, .. }, Initial::EllipticDrop { a0 }) => a0.abs() * radius,
                (FluidBlock::Box { min, max, .. }, Initial::EllipticDrop { a0 }) => {
                    a0.abs() * 0.5 * ((max[0] - min[0]).powi(2) + (max[1] - min[1]).powi(2)).sqrt()
                }
                (_, Initial::Uniform { velocity }) => (velocity[0].powi(2) + velocity[1].powi(2)).sqrt(),
                _ => 0.0,
            };
            v = v.max(initial);
        }
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtin_scenes_parse_and_validate() {
        for (name, _) in BUILTIN_SCENES {
            load(name, &[]).unwrap_or_else(|e| panic!("{name}: {e}"));
        }
    }

    #[test]
    fn override_sets_nested_and_indexed_keys() {
        let s = load(
            "dam-break",
            &["dx=0.8".into(), "viscosity.alpha=0.02".into(), "kernel=cubic-spline".into(), "fluid.0.max=[10.0, 20.0]".into()],
        )
        .unwrap();
        assert_eq!(s.dx, 0.8);
        assert_eq!(s.viscosity.alpha, 0.02);
        assert_eq!(s.kernel, KernelKind::CubicSpline);
        assert_eq!(s.fluid[0].bounds().1, [10.0, 20.0]);
    }
}
