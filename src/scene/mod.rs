//! Scene files: the TOML schema, `--set` overrides, and validation whose errors
//! name the field and the allowed range. The README documents every key.

mod de;
pub mod flow;
mod locate;
pub mod obstacle;
pub mod presets;
pub mod reference;
pub mod settings;
pub mod validate;

pub use validate::{
    SceneSizes, DX_PRECISION, MAX_COORD, MAX_GRAVITY, MAX_INITIAL_SPEED, MAX_OUTPUT_ROWS, MAX_POINT_PROBES, MAX_STRENGTH, MIN_DX,
    RESERVED_COLUMNS, REST_DENSITY_RANGE, SOUND_SPEED_RANGE,
};

use crate::sim::eos::EosKind;
use crate::sim::kernel::KernelKind;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Built-in scenes, embedded so the binary works from any directory.
pub const BUILTIN_SCENES: [(&str, &str); 8] = [
    ("drop", include_str!("../../assets/scenes/drop.toml")),
    ("hydrostatic", include_str!("../../assets/scenes/hydrostatic.toml")),
    ("dam-break", include_str!("../../assets/scenes/dam-break.toml")),
    ("dam-break-square", include_str!("../../assets/scenes/dam-break-square.toml")),
    ("dam-break-lobovsky", include_str!("../../assets/scenes/dam-break-lobovsky.toml")),
    ("dam-break-obstacle", include_str!("../../assets/scenes/dam-break-obstacle.toml")),
    ("pour-and-drain", include_str!("../../assets/scenes/pour-and-drain.toml")),
    ("wave-tank", include_str!("../../assets/scenes/wave-tank.toml")),
];

/// The most particles a scene may ask for on the CPU (fluid + boundary). Each
/// particle costs about 150 bytes of solver state, so this is ~3 GB.
pub const MAX_PARTICLES: usize = 20_000_000;
/// The most cells the neighbour grid may have (4 bytes each, twice).
pub const MAX_GRID_CELLS: usize = 64_000_000;

#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    #[error("unknown scene `{0}`: give a built-in name (drop, hydrostatic, dam-break, dam-break-square, dam-break-lobovsky, dam-break-obstacle, pour-and-drain, wave-tank) or a path to a .toml file")]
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
    /// The same layers with the modified dynamic boundary condition (mDBC, English et
    /// al. 2022): each wall particle's density is extrapolated from the fluid at its
    /// ghost node mirrored into the tank, instead of evolved by eq 25 (docs/pressure.md).
    Mdbc,
}

impl BoundaryModel {
    /// Walls made of particle layers (dynamic or mDBC), as opposed to a repulsive line.
    pub fn is_dynamic(self) -> bool {
        matches!(self, BoundaryModel::Dynamic | BoundaryModel::Mdbc)
    }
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
    /// delta of the density diffusion term (delta-SPH); 0 = off.
    #[serde(default)]
    pub diffusion: f32,
    /// Which density diffusion term `diffusion` scales (docs/pressure.md).
    #[serde(default)]
    pub diffusion_kind: DiffusionKind,
    /// With a drift correction (XSPH, shifting) and `mode = "continuity"`: eq 25 reads
    /// the velocity the particles move with, v + dv, in every pair, fluid and walls
    /// (`sim::transport_continuity`). `false` reads v (the seed's method).
    #[serde(default = "yes")]
    pub transport_velocity: bool,
    /// With `mode = "summation"`: rho = max(sum_b m_b W_ab, rho0), the free-surface
    /// summation of SPHinXsys (docs/physics.md, "Density"): a particle whose support the
    /// free surface cuts reads rho0, not the deficit that pulls a surface into clumps.
    /// `false` is the plain sum, for a flow with no free surface.
    #[serde(default = "yes")]
    pub free_surface: bool,
}

impl Default for DensitySection {
    fn default() -> Self {
        Self {
            mode: DensityMode::Continuity,
            diffusion: 0.0,
            diffusion_kind: DiffusionKind::Molteni,
            transport_velocity: true,
            free_surface: true,
        }
    }
}

/// The density diffusion term of the continuity equation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum DiffusionKind {
    /// Molteni & Colagrossi (2009): psi_ab = 2 (rho_a - rho_b) r_ab / (|r_ab|^2 + eta^2).
    /// Under gravity it diffuses the hydrostatic density gradient too (the column sags).
    #[default]
    Molteni,
    /// Fourtakas et al. (2019, Comput. Fluids 190), DualSPHysics' DDT2: the same term on
    /// the dynamic density only, rho_ab - rho_ab^H, rho_ab^H the hydrostatic difference.
    Fourtakas,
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
    /// A floor on the pressure, Pa, <= 0 (F1, docs/pressure.md "Pressure floor"):
    /// P = max(P_EOS, floor). 0 is the free-surface flow's "no tension" (what
    /// SPHinXsys' free-surface density reinitialisation, rho = max(rho_sum, rho0),
    /// amounts to); none (the default) lets the EOS pull.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pressure_floor: Option<f32>,
}

fn default_gamma() -> f32 {
    7.0
}

impl Default for EosSection {
    fn default() -> Self {
        Self { kind: EosKind::Tait, gamma: 7.0, c0: None, b: None, pressure_floor: None }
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

/// Particle shifting (Lind et al. 2012, J. Comput. Phys. 231; the diffusion coefficient
/// of Skillen et al. 2013, CMAME 265; the free-surface ramp of DualSPHysics, Crespo et
/// al. 2015): each fluid particle drifts by dr = -A h |v| dt grad C, down its
/// neighbours' concentration gradient (docs/pressure.md "Particle shifting").
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ShiftingSection {
    /// A, dimensionless (Skillen et al.: 1-6; DualSPHysics recommends 2); 0 = off.
    #[serde(default)]
    pub coefficient: f32,
    /// The particle-position divergence div r below which a particle is at the free
    /// surface and is not shifted (2 inside a 2D fluid; DualSPHysics' ShiftTFS, 1.5 in 2D).
    #[serde(default = "default_free_surface")]
    pub free_surface: f32,
    /// Shift the fluid within a support of the walls too (DualSPHysics' ShiftMode
    /// "full"); false (default): it stays in place there ("nobound").
    #[serde(default)]
    pub near_walls: bool,
}

fn default_free_surface() -> f32 {
    1.5
}

impl Default for ShiftingSection {
    fn default() -> Self {
        Self { coefficient: 0.0, free_surface: default_free_surface(), near_walls: false }
    }
}

/// Artificial pressure against the tensile instability (Monaghan 2000; Gray, Monaghan &
/// Swift 2001): a repulsion R_ab (W_ab / W(dx))^4 in the momentum equation's pressure
/// term (docs/pressure.md "Artificial pressure").
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct TensileSection {
    /// eps of R_a = eps |P_a| / rho_a^2 where P_a < 0 (Monaghan: 0.2); 0 = off.
    #[serde(default)]
    pub epsilon: f32,
    /// eps+ of R_a = eps+ P_a / rho_a^2 where P_a > 0 (Gray et al.: 0.01); read only
    /// when `epsilon` > 0.
    #[serde(default = "default_epsilon_positive")]
    pub epsilon_positive: f32,
}

fn default_epsilon_positive() -> f32 {
    0.01
}

impl Default for TensileSection {
    fn default() -> Self {
        Self { epsilon: 0.0, epsilon_positive: default_epsilon_positive() }
    }
}

/// A Riemann-solver pressure (Zhang, Hu & Adams 2017, J. Comput. Phys. 335, in the
/// form of its authors' SPHinXsys): each pair's pressure sum becomes the acoustic
/// Riemann solution 2 P* with a low-dissipation limiter, and the continuity equation
/// gains the pressure jump's density diffusion (docs/pressure.md "Riemann solver").
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RiemannSection {
    /// Switches the solver on (default off).
    #[serde(default)]
    pub enabled: bool,
    /// eta of the limiter min(eta max(u_ab / c0, 0), 1) on the pressure dissipation
    /// (the paper's and SPHinXsys' 3); 0 keeps only the continuity term.
    #[serde(default = "default_riemann_limiter")]
    pub limiter: f32,
    /// Leave the hydrostatic pressure difference rho0 g . r_ab out of the density term
    /// (R5, after Fourtakas et al. 2019; default true; false is the paper's form).
    #[serde(default = "default_hydrostatic_correction")]
    pub hydrostatic_correction: bool,
    /// Which pairs the limited dissipation of (R2) acts on: "separating" (the default:
    /// sphlab's first reading of the paper, which every figure here was measured with)
    /// or "approaching" (the paper's and SPHinXsys' form; README "Pressure" compares them).
    #[serde(default)]
    pub dissipation: RiemannDissipation,
}

/// `riemann.dissipation`: the pairs whose pressure the limiter (R2) changes.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "kebab-case")]
pub enum RiemannDissipation {
    /// Pairs closing in (u_ab < 0): their pressure is raised by rho0 c0 |u_ab| times the
    /// limiter, a repulsion like the artificial viscosity's (Zhang, Hu & Adams 2017;
    /// SPHinXsys' `AcousticRiemannSolver`).
    Approaching,
    /// Pairs moving apart (u_ab > 0): their pressure is lowered, an attraction that
    /// resists the separation (sphlab's default).
    #[default]
    Separating,
}

impl RiemannDissipation {
    /// The setting whose limiter acts on approaching pairs when `approaching`
    /// (`Riemann::approaching`, the panel's checkbox), else on separating ones.
    pub fn from_approaching(approaching: bool) -> Self {
        if approaching {
            Self::Approaching
        } else {
            Self::Separating
        }
    }
}

fn default_hydrostatic_correction() -> bool {
    true
}

fn default_riemann_limiter() -> f32 {
    3.0
}

impl Default for RiemannSection {
    fn default() -> Self {
        Self {
            enabled: false,
            limiter: default_riemann_limiter(),
            hydrostatic_correction: true,
            dissipation: RiemannDissipation::default(),
        }
    }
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
    /// The blow-up guard: a run stops (a typed error, the last good state kept) when
    /// max |rho / rho0 - 1| passes this (in summation mode, compression only: an
    /// isolated particle's summed density is legitimately far below rho0).
    #[serde(default = "default_max_density_error")]
    pub max_density_error: f32,
}

fn default_courant() -> f32 {
    0.25
}

fn default_max_density_error() -> f32 {
    0.5
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Rect {
    #[serde(deserialize_with = "de::pair")]
    pub min: [f32; 2],
    #[serde(deserialize_with = "de::pair")]
    pub max: [f32; 2],
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Tank {
    /// The inside of the tank (the water may fill up to these lines), m.
    #[serde(deserialize_with = "de::pair")]
    pub min: [f32; 2],
    #[serde(deserialize_with = "de::pair")]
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
    /// Particle walls (dynamic, mDBC): the factor on the artificial viscosity (alpha,
    /// beta) of fluid-wall pairs (DualSPHysics' ViscoBoundFactor): 1 as fluid pairs, 0
    /// a wall without viscous friction (free slip for the viscous term). Lennard-Jones
    /// walls have no viscous term, so there it scales nothing (as `p1` and `p2` do
    /// nothing for particle walls).
    #[serde(default = "one")]
    pub viscosity_factor: f32,
}

fn default_wall_spacing() -> f32 {
    0.5
}
fn one() -> f32 {
    1.0
}
fn yes() -> bool {
    true
}
fn default_p1() -> f32 {
    4.0
}
fn default_p2() -> f32 {
    2.0
}

impl Default for BoundarySection {
    fn default() -> Self {
        Self {
            model: BoundaryModel::LennardJones,
            spacing_over_dx: 0.5,
            r0_over_dx: 1.0,
            strength: None,
            p1: 4.0,
            p2: 2.0,
            viscosity_factor: 1.0,
        }
    }
}

/// How a fluid block starts. Deserialised strictly (`de.rs`): a key of another kind is
/// an error, not silently dropped.
#[derive(Debug, Clone, Serialize, PartialEq, Default)]
#[serde(tag = "kind", rename_all = "kebab-case")]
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

/// A block of fluid. Deserialised strictly (`de.rs`): a key of the other shape is an error.
#[derive(Debug, Clone, Serialize, PartialEq)]
#[serde(tag = "shape", rename_all = "kebab-case")]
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
    #[serde(default = "default_band", deserialize_with = "de::pair")]
    pub band_depth: [f32; 2],
    /// Point probes (`[[probes.point]]`): a field interpolated from the fluid at a point,
    /// one `probes.csv` column each (`probe::point`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub point: Vec<PointProbe>,
}

fn default_band() -> [f32; 2] {
    [3.7, 4.0]
}

impl Default for ProbeSection {
    fn default() -> Self {
        Self { band_depth: default_band(), point: Vec::new() }
    }
}

/// What a point probe reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum PointQuantity {
    /// Pa, from each particle's density through the scene's EOS.
    #[default]
    Pressure,
    /// kg/m^2
    Density,
    /// |v|, m/s
    Speed,
    /// m/s
    #[serde(rename = "velocity_x")]
    VelocityX,
    /// m/s
    #[serde(rename = "velocity_y")]
    VelocityY,
}

impl PointQuantity {
    pub fn name(self) -> &'static str {
        match self {
            PointQuantity::Pressure => "pressure",
            PointQuantity::Density => "density",
            PointQuantity::Speed => "speed",
            PointQuantity::VelocityX => "velocity_x",
            PointQuantity::VelocityY => "velocity_y",
        }
    }
}

/// A measured curve a point probe can be compared with (`scene::reference`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum PointReference {
    /// Lobovsky et al. (2014), sensor 1 (3 mm), p / (rho0 g H) against t sqrt(g/H).
    #[serde(rename = "lobovsky2014-P1")]
    Lobovsky2014P1,
    /// Lobovsky et al. (2014), sensor 3 (30 mm).
    #[serde(rename = "lobovsky2014-P3")]
    Lobovsky2014P3,
    /// Lobovsky et al. (2014), sensor 4 (80 mm).
    #[serde(rename = "lobovsky2014-P4")]
    Lobovsky2014P4,
}

/// One point probe, `[[probes.point]]`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PointProbe {
    /// The probes.csv column: [A-Za-z][A-Za-z0-9_]*, unique among the scene's columns.
    pub name: String,
    /// m; inside the tank or domain, and may lie on a wall face.
    #[serde(deserialize_with = "de::pair")]
    pub at: [f32; 2],
    #[serde(default)]
    pub quantity: PointQuantity,
    /// A measured curve to compare with: its errors go into summary.json. Pressure only;
    /// the curve is made dimensional with rho0, |g| and the height of the first fluid block.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reference: Option<PointReference>,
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
    #[serde(default, deserialize_with = "de::pair")]
    pub gravity: [f32; 2],
    #[serde(default)]
    pub kernel: KernelKind,
    #[serde(default, deserialize_with = "de::table")]
    pub density: DensitySection,
    #[serde(default, deserialize_with = "de::table")]
    pub eos: EosSection,
    #[serde(default, deserialize_with = "de::table")]
    pub viscosity: ViscositySection,
    #[serde(default, deserialize_with = "de::table")]
    pub xsph: XsphSection,
    #[serde(default, deserialize_with = "de::table")]
    pub shifting: ShiftingSection,
    #[serde(default, deserialize_with = "de::table")]
    pub tensile: TensileSection,
    #[serde(default, deserialize_with = "de::table")]
    pub riemann: RiemannSection,
    #[serde(deserialize_with = "de::table")]
    pub time: TimeSection,
    /// Walls; absent means the scene has none (and no wall pass).
    #[serde(default, skip_serializing_if = "Option::is_none", deserialize_with = "de::opt_table")]
    pub tank: Option<Tank>,
    /// Region outside which a particle counts as escaped (required without a tank).
    #[serde(default, skip_serializing_if = "Option::is_none", deserialize_with = "de::opt_table")]
    pub domain: Option<Rect>,
    #[serde(default, deserialize_with = "de::table")]
    pub boundary: BoundarySection,
    #[serde(default, deserialize_with = "de::table")]
    pub probes: ProbeSection,
    pub fluid: Vec<FluidBlock>,
    /// Solid obstacles inside the tank, walls of the scene's boundary model.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub obstacle: Vec<obstacle::Obstacle>,
    /// Inflow across segments (`flow.rs`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub emitter: Vec<flow::Emitter>,
    /// Outflow: fluid entering these boxes is removed.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub sink: Vec<flow::Sink>,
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
            // A path (a folder in it, or a .toml name) that is not there is a missing
            // file, not an unknown built-in name.
            if name_or_path.contains(std::path::MAIN_SEPARATOR) || name_or_path.ends_with(".toml") {
                return Err(SceneError::Io {
                    path: name_or_path.to_string(),
                    source: std::io::Error::new(std::io::ErrorKind::NotFound, "no such file"),
                });
            }
            return Err(SceneError::UnknownScene(name_or_path.to_string()));
        }
        let text = std::fs::read_to_string(path).map_err(|source| SceneError::Io { path: path.display().to_string(), source })?;
        (path.display().to_string(), text)
    };
    from_toml(&origin, &text, overrides)
}

/// Parses scene text, applies overrides and validates.
pub fn from_toml(origin: &str, text: &str, overrides: &[String]) -> Result<Scene, SceneError> {
    let parse_err = |e: toml::de::Error| SceneError::Parse { origin: origin.to_string(), message: locate::describe(text, &e) };
    let scene: Scene = if overrides.is_empty() {
        toml::from_str(text).map_err(parse_err)?
    } else {
        let mut table: toml::Table = toml::from_str(text).map_err(parse_err)?;
        for assignment in overrides {
            apply_override(&mut table, assignment)?;
        }
        // Re-deserialise through text so errors keep toml's spans, mapped back to key paths.
        let generated = toml::to_string(&table).map_err(|e| SceneError::BadOverride {
            assignment: overrides.join(" "),
            message: format!("cannot write the result as TOML: {e}"),
        })?;
        match toml::from_str(&generated) {
            Ok(scene) => scene,
            Err(e) => {
                let (path, message) = locate::describe_generated(&generated, &e);
                return Err(match blame(overrides, path.as_deref()) {
                    Some(assignment) => SceneError::BadOverride { assignment: assignment.to_string(), message },
                    // No override touched the key: the file itself is wrong; say where in it.
                    None => match toml::from_str::<Scene>(text) {
                        Err(e) => parse_err(e),
                        Ok(_) => SceneError::BadOverride { assignment: overrides.join(" "), message },
                    },
                });
            }
        }
    };
    scene.validate()?;
    Ok(scene)
}

/// The last override whose key is, or is inside or above, the dotted `path`.
fn blame<'a>(overrides: &'a [String], path: Option<&str>) -> Option<&'a str> {
    let path = path?;
    let within = |a: &str, b: &str| a == b || a.starts_with(&format!("{b}."));
    overrides
        .iter()
        .rev()
        .find(|o| {
            let key = o.split_once('=').map_or(o.as_str(), |(k, _)| k).trim();
            within(path, key) || within(key, path)
        })
        .map(String::as_str)
}

/// The most dot-separated segments an override key may have.
const MAX_KEY_SEGMENTS: usize = 8;

/// Whether `raw` looks like a number (so a failed TOML parse is an error, not a string).
fn looks_numeric(raw: &str) -> bool {
    raw.chars().any(|c| c.is_ascii_digit()) && raw.chars().all(|c| c.is_ascii_hexdigit() || "+-._xXoO".contains(c))
}

/// Applies one `KEY=VALUE` (dotted key; numeric segments index arrays) to a TOML table.
pub fn apply_override(table: &mut toml::Table, assignment: &str) -> Result<(), SceneError> {
    let bad = |message: String| SceneError::BadOverride { assignment: assignment.to_string(), message };
    let (key, raw) = assignment.split_once('=').ok_or_else(|| bad("expected KEY=VALUE, e.g. dx=0.05".into()))?;
    let key = key.trim();
    let raw = raw.trim();
    if key.is_empty() {
        return Err(bad("empty key: expected KEY=VALUE, e.g. dx=0.05".into()));
    }
    let segments: Vec<&str> = key.split('.').map(str::trim).collect();
    // The deepest scene key is fluid.0.initial.velocity.0; a key thousands of segments
    // deep would build tables nested deep enough to overflow the stack when written.
    if segments.len() > MAX_KEY_SEGMENTS {
        return Err(bad(format!("the key has {} segments; scene keys have at most 5 (e.g. fluid.0.initial.velocity.0)", segments.len())));
    }
    if segments.iter().any(|s| s.is_empty()) {
        return Err(bad(format!("`{key}` has an empty segment: expected a dotted key such as viscosity.alpha or fluid.0.max")));
    }
    // A TOML literal when it parses as one (numbers, booleans, arrays, nan, inf), else a bare string.
    let value: toml::Value = match toml::from_str::<toml::Table>(&format!("v = {raw}")) {
        Ok(mut t) => t.remove("v").unwrap_or_else(|| toml::Value::String(raw.to_string())),
        Err(_) if looks_numeric(raw) => {
            let digits = raw.trim_start_matches(['+', '-']);
            let hint = if !digits.is_empty() && digits.chars().all(|c| c.is_ascii_digit()) {
                "integers must fit in 64 bits; write a large number as a float, e.g. 1.5e27"
            } else {
                "write e.g. 0.05, 1e-3, 20, -inf or nan"
            };
            return Err(bad(format!("`{raw}` is not a number TOML can read: {hint}")));
        }
        Err(_) => toml::Value::String(raw.to_string()),
    };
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
                if !t.contains_key(*seg) && segments[i + 1].parse::<usize>().is_ok() {
                    return Err(bad(format!(
                        "`{path}` is not in the scene, so it has no element {}: set it whole, e.g. {path}=[0.0, 0.0]",
                        segments[i + 1]
                    )));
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

impl Scene {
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
        // Emitted fluid: its speed, and what it gains falling from the emitter to the floor.
        let floor = self.tank.as_ref().map(|t| t.min[1]).or(self.domain.as_ref().map(|d| d.min[1])).unwrap_or(0.0);
        for e in &self.emitter {
            let drop = (e.at[1] - floor).max(0.0);
            v = v.max((e.speed * e.speed + 2.0 * g * drop).sqrt());
        }
        // A moving obstacle drives the fluid at its own speed.
        for o in &self.obstacle {
            v = v.max(o.motion().max_speed());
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
