//! [`Scene::validate`]: every field against its allowed range, then the sizes the solver
//! will allocate against the limits, all before anything is allocated. Each error names
//! the field (a dotted path, `fluid.0.max`) and what is allowed.
//!
//! The ranges keep every derived constant finite in `f32`: h, h^2, the kernel's 1/h^3,
//! c0, B = rho0 c0^2 / gamma, the particle mass rho0 dx^2, the initial pressures, and
//! positions fine enough to tell neighbouring particles apart.

use super::{invalid, Case, FluidBlock, Initial, PointQuantity, Scene, SceneError, Side, TimeStepMode, MAX_GRID_CELLS, MAX_PARTICLES};
use crate::sim::eos::EosKind;

/// Largest coordinate (tank, domain, fluid), m: f32 positions resolve 0.06 m out there.
pub const MAX_COORD: f64 = 1e6;
/// Smallest particle spacing, m: below it the kernel's 1/h^3 and the masses leave f32.
pub const MIN_DX: f64 = 1e-6;
/// dx must be at least this fraction of the largest coordinate, so that f32 positions
/// resolve the lattice to about 1 % of a spacing (no two particles at one position).
pub const DX_PRECISION: f64 = 1e-5;
/// Range of the rest density, kg/m^2.
pub const REST_DENSITY_RANGE: (f64, f64) = (1e-3, 1e6);
/// Largest gravity component, m/s^2 (10 000 g).
pub const MAX_GRAVITY: f64 = 1e5;
/// Largest initial velocity component and drop rate a0 (m/s, 1/s).
pub const MAX_INITIAL_SPEED: f64 = 1e6;
/// Largest obstacle speed, m/s (of a linear motion's velocity components, or an
/// oscillation's peak).
pub const MAX_OBSTACLE_SPEED: f64 = 1e3;
/// Largest time in a motion (start, stop, period), s.
pub const MAX_TIME_SECS: f64 = 1e6;
/// Range of the sound speed c0, given or derived (m/s).
pub const SOUND_SPEED_RANGE: (f64, f64) = (1e-3, 1e7);
/// Largest Lennard-Jones strength D, m^2/s^2.
pub const MAX_STRENGTH: f64 = 1e15;
/// Most probe rows a run may write (time.end / time.output_every): the run keeps them.
pub const MAX_OUTPUT_ROWS: f64 = 1e6;
/// Range of the artificial viscosity's alpha and beta (eq 33-34; the seed used 0.1).
pub const VISCOSITY_RANGE: (f64, f64) = (0.0, 100.0);
/// Range of XSPH's eps (eq 40): past 1 a particle moves faster than its neighbours' mean.
pub const XSPH_EPS_RANGE: (f64, f64) = (0.0, 1.0);
/// Range of the density diffusion's delta (delta-SPH; 0.1 is the usual value).
pub const DIFFUSION_RANGE: (f64, f64) = (0.0, 1.0);
/// Range of the artificial pressure's eps (Monaghan 2000; 0.2 is his value).
pub const TENSILE_EPSILON_RANGE: (f64, f64) = (0.0, 1.0);
/// Range of the Courant number C of the adaptive step.
pub const COURANT_RANGE: (f64, f64) = (1e-3, 2.0);
/// Range of the blow-up guard's bound on |rho/rho0 - 1| (`time.max_density_error`).
pub const MAX_DENSITY_ERROR_RANGE: (f64, f64) = (1e-4, 100.0);
/// The largest particle-shifting coefficient A (`shifting.coefficient`): Skillen et
/// al. (2013) found 1-6 useful; past 10 a particle moves a large part of dx per step.
pub const MAX_SHIFTING_COEFFICIENT: f64 = 10.0;
/// The largest free-surface threshold T on div r (`shifting.free_surface`): below the
/// 2 of a full 2D support, which the ramp (div r - T) / (2 - T) divides by.
pub const MAX_FREE_SURFACE: f64 = 1.9;
/// The largest limiter eta of the Riemann solver (`riemann.limiter`): at 10 the
/// dissipation is acoustic from u_ab = c0 / 10 on, beyond which a larger eta changes
/// only pairs separating at under a tenth of the sound speed.
pub const MAX_RIEMANN_LIMITER: f64 = 10.0;

/// The smallest W(dx) / W(0) the artificial pressure takes (`tensile.epsilon`): its
/// f = W(r) / W(dx) grows without bound as W(dx) goes to 0 (h / dx down to half the
/// support in units of h).
pub const MIN_TENSILE_W_RATIO: f64 = 1e-2;
/// The deepest pressure floor a scene may set (`eos.pressure_floor`), Pa: below -1 GPa
/// (ten thousand atmospheres of tension) a floor is no longer a model of anything.
pub const MIN_PRESSURE_FLOOR: f64 = -1e9;
/// The most `[[probes.point]]` a scene may have (each is a reduction over the fluid).
pub const MAX_POINT_PROBES: usize = 16;
/// probes.csv columns the built-in probes write (`probe::Probes::names`, pinned by a
/// test there): a point probe may not take one of these names.
pub const RESERVED_COLUMNS: &[&str] = &[
    "t",
    "kinetic_energy",
    "max_speed",
    "max_density_error",
    "escaped",
    "pressure_noise",
    "min_interior_pressure",
    "semi_major",
    "semi_minor",
    "centre_pressure",
    "semi_major_exact",
    "semi_minor_exact",
    "centre_pressure_exact",
    "band_pressure",
    "band_pressure_ref",
    "front",
    "column_height",
    "T",
    "front_over_width",
    "tau",
    "column_over_height",
    "fluid_particles",
    "fluid_mass",
    "emitted_mass",
    "removed_mass",
];

/// What a scene will allocate, counted exactly as `sim::setup` and the neighbour grid
/// count them (f64: an invalid scene may ask for more than any integer holds).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SceneSizes {
    pub fluid_particles: f64,
    /// Lennard-Jones wall lines, or dynamic boundary layers.
    pub wall_particles: f64,
    /// Cells of the solver's neighbour grid (cells of half the kernel support).
    pub grid_cells: f64,
}

impl SceneSizes {
    pub fn particles(&self) -> f64 {
        self.fluid_particles + self.wall_particles
    }
}

/// A scene number: f32 fields are compared with the bounds rounded to f32 (so `dx = 1e-6`
/// meets a bound of 1e-6) and shown as written (`0.1`, not `0.10000000149011612`).
pub(super) trait Num: Copy {
    fn get(self) -> f64;
    fn show(self) -> String;
    fn bound(b: f64) -> f64;
}

impl Num for f32 {
    fn get(self) -> f64 {
        self as f64
    }
    fn show(self) -> String {
        if self.is_nan() {
            "NaN".into()
        } else if self != 0.0 && self.is_finite() && !(1e-2..1e5).contains(&self.abs()) {
            format!("{self:e}")
        } else {
            format!("{self}")
        }
    }
    fn bound(b: f64) -> f64 {
        b as f32 as f64
    }
}

impl Num for f64 {
    fn get(self) -> f64 {
        self
    }
    fn show(self) -> String {
        fmt_num(self)
    }
    fn bound(b: f64) -> f64 {
        b
    }
}

/// A region (min, max), m: the tank or domain a particle must stay in.
type Region = ([f32; 2], [f32; 2]);

pub(super) fn check_positive<T: Num>(field: &str, v: T) -> Result<(), SceneError> {
    let x = v.get();
    if !x.is_finite() || x <= 0.0 {
        return Err(invalid(field, v.show(), "must be a finite number > 0"));
    }
    Ok(())
}

fn check_range<T: Num>(field: &str, v: T, lo: f64, hi: f64) -> Result<(), SceneError> {
    let x = v.get();
    if !x.is_finite() || x < T::bound(lo) || x > T::bound(hi) {
        return Err(invalid(field, v.show(), format!("must be a finite number in [{}, {}]", fmt_num(lo), fmt_num(hi))));
    }
    Ok(())
}

/// `key`'s value against its range in the settings registry (`settings.rs`): the one
/// place a scalar setting's range is declared.
fn check_setting<T: Num>(key: &str, v: T) -> Result<(), SceneError> {
    let (lo, hi) = super::settings::range(key);
    check_range(key, v, lo, hi)
}

/// Two finite numbers, each within +-`limit` (`what` names them and their unit).
pub(super) fn check_pair(field: &str, v: [f32; 2], limit: f64, what: &str) -> Result<(), SceneError> {
    if v.iter().any(|c| !c.is_finite() || (*c as f64).abs() > limit) {
        return Err(invalid(field, format!("{v:?}"), format!("must be {what}, two finite numbers within +-{}", fmt_num(limit))));
    }
    Ok(())
}

pub(super) fn check_rect(field: &str, min: [f32; 2], max: [f32; 2]) -> Result<(), SceneError> {
    check_pair(&format!("{field}.min"), min, MAX_COORD, "[x, y] in m")?;
    check_pair(&format!("{field}.max"), max, MAX_COORD, "[x, y] in m")?;
    if max[0] <= min[0] || max[1] <= min[1] {
        return Err(invalid(
            format!("{field}.max"),
            format!("{max:?}"),
            format!("must exceed {field}.min = {min:?} in x and y (a length must be > 0)"),
        ));
    }
    Ok(())
}

/// A number for a message: NaN as `NaN`, large and small ones in e-notation.
pub(crate) fn fmt_num(v: f64) -> String {
    if v.is_nan() {
        "NaN".into()
    } else if v != 0.0 && v.is_finite() && !(1e-2..1e5).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// Fluid particles of one block, as `sim::setup::fluid_particles` makes them.
fn block_particles(block: &FluidBlock, dx: f32) -> f64 {
    match block {
        FluidBlock::Box { min, max, .. } => {
            let nx = (((max[0] - min[0]) / dx).round() as f64).max(1.0);
            let ny = (((max[1] - min[1]) / dx).round() as f64).max(1.0);
            nx * ny
        }
        FluidBlock::Circle { radius, .. } => {
            // Rings k = 0..n of round(2 pi (k + 1/2)) particles, about pi n^2; counted one
            // by one when that is within the limit (n < 3000), as sim::setup does in f32.
            let rings = ((radius / dx).round() as f64).max(1.0);
            let about = std::f64::consts::PI * rings * rings + rings;
            if about > MAX_PARTICLES as f64 {
                return about;
            }
            let n = rings as usize;
            let dr = radius / n as f32;
            (0..n)
                .map(|k| {
                    let r = (k as f32 + 0.5) * dr;
                    ((2.0 * std::f32::consts::PI * r / dr).round() as f64).max(1.0)
                })
                .sum()
        }
    }
}

impl Scene {
    /// The kernel support kappa h over dx.
    fn support_over_dx(&self) -> f32 {
        self.kernel.support_over_h() * self.h_over_dx
    }

    /// The region particles must stay in: the tank, else the domain.
    fn region(&self) -> Option<([f32; 2], [f32; 2])> {
        match (&self.tank, &self.domain) {
            (Some(t), _) => Some((t.min, t.max)),
            (None, Some(d)) => Some((d.min, d.max)),
            (None, None) => None,
        }
    }

    /// What the solver will allocate for this scene. Meaningful for a scene whose
    /// fields passed their range checks; `validate` compares it with the limits.
    pub fn sizes(&self) -> SceneSizes {
        let dx = self.dx;
        let fluid_particles: f64 = self.fluid.iter().map(|b| block_particles(b, dx)).sum();
        let support = self.support_over_dx() * dx;
        let dynamic = self.boundary.model.is_dynamic();
        let (mut lo, mut hi) = self.region().unwrap_or(([0.0; 2], [0.0; 2]));
        let mut wall_particles = 0.0;
        if let Some(t) = &self.tank {
            // As sim::params: dynamic layers start dx/2 out, LJ lines at r0 - dx/2.
            let off = if dynamic { 0.5 * dx } else { (self.boundary.r0_over_dx * dx - 0.5 * dx).max(0.0) };
            for k in 0..2 {
                lo[k] -= off;
                hi[k] += off;
            }
            let has = |s: Side| t.walls.contains(&s) as u8 as f64;
            if dynamic {
                // sim::setup::dynamic_wall_particles: the lattice continued ceil(support/dx)
                // layers out behind each wall (corners where two walls meet).
                let layers = (support / dx).ceil() as f64;
                let nx = (((t.max[0] - t.min[0]) / dx).round() as f64).max(0.0);
                let ny = (((t.max[1] - t.min[1]) / dx).round() as f64).max(0.0);
                let (l, r, b, tp) = (has(Side::Left), has(Side::Right), has(Side::Bottom), has(Side::Top));
                let wide = nx + (l + r) * layers;
                wall_particles = (b + tp) * layers * wide + (l + r) * layers * ny;
            } else {
                // sim::setup::wall_particles: one line per wall, corners shared.
                let spacing = self.boundary.spacing_over_dx * dx;
                let along = |len: f32| (((len / spacing).ceil() as f64).max(1.0)) + 1.0;
                let (w, h) = (along(hi[0] - lo[0]), along(hi[1] - lo[1]));
                let (bt, lr) = (has(Side::Bottom) + has(Side::Top), has(Side::Left) + has(Side::Right));
                wall_particles = bt * w + lr * (h - bt);
            }
        }
        // Obstacles (dynamic walls only): counted as sim::setup places them, unless
        // their bounding boxes alone pass the particle limit.
        let (wall_particles, fluid_particles) = match (&self.tank, dynamic && !self.obstacle.is_empty()) {
            (Some(t), true) => self.obstacle_counts(t, support, wall_particles, fluid_particles),
            _ => (wall_particles, fluid_particles),
        };
        // sim::bin::CellGrid::with_reach(region, support, 2): cells of support / 2 over
        // the region and a margin of one support on each side.
        let cell = support / 2.0;
        let nx = (((hi[0] - lo[0] + 2.0 * support) / cell).ceil() as f64).max(1.0);
        let ny = (((hi[1] - lo[1] + 2.0 * support) / cell).ceil() as f64).max(1.0);
        SceneSizes { fluid_particles, wall_particles, grid_cells: nx * ny }
    }

    /// (wall, fluid) particles with the obstacles' walls added and the fluid they
    /// displace taken off, as `sim::setup` makes them.
    fn obstacle_counts(&self, t: &super::Tank, support: f32, walls: f64, fluid: f64) -> (f64, f64) {
        use super::obstacle::lattice_count_inside;
        use glam::Vec2;
        let dx = self.dx;
        let boxes: f64 = self
            .obstacle
            .iter()
            .map(|o| {
                let (lo, hi) = o.bounds();
                ((hi.x - lo.x) as f64 / dx as f64 + 2.0) * ((hi.y - lo.y) as f64 / dx as f64 + 2.0)
            })
            .sum();
        if !(boxes <= MAX_PARTICLES as f64) {
            return (walls + boxes, fluid);
        }
        let (lo, hi) = (Vec2::from(t.min), Vec2::from(t.max));
        let nx = ((hi.x - lo.x) / dx).round() as i64;
        let ny = ((hi.y - lo.y) / dx).round() as i64;
        let step = Vec2::new((hi.x - lo.x) / nx.max(1) as f32, (hi.y - lo.y) / ny.max(1) as f32);
        let layers = (support / dx).ceil();
        let walls = walls + lattice_count_inside(&self.obstacle, lo, step, (nx, ny), layers * dx) as f64;
        // The fluid lattice of each box block, less its points inside an obstacle.
        let mut displaced = 0.0;
        for block in &self.fluid {
            if let FluidBlock::Box { min, max, .. } = block {
                let (w, h) = (max[0] - min[0], max[1] - min[1]);
                let bn = (((w / dx).round() as i64).max(1), ((h / dx).round() as i64).max(1));
                let bstep = Vec2::new(w / bn.0 as f32, h / bn.1 as f32);
                displaced += lattice_count_inside(&self.obstacle, Vec2::from(*min), bstep, bn, f32::INFINITY) as f64;
            }
        }
        (walls, fluid - displaced)
    }

    /// Checks every field against its allowed range; the error names the first bad field.
    pub fn validate(&self) -> Result<(), SceneError> {
        self.check_name()?;
        self.check_physics()?;
        self.check_time()?;
        self.check_boundary()?;
        let (region, region_name) = self.check_region()?;
        self.check_point_probes(region, region_name)?;
        self.check_fluid(region, region_name)?;
        // The obstacles first: a moving one's speed enters the derived sound speed.
        self.check_obstacles()?;
        self.check_sound_speed()?;
        self.check_sizes(region, region_name)?;
        self.check_case()
    }

    /// `name`: it names the output folder out/<name>.
    fn check_name(&self) -> Result<(), SceneError> {
        let name_ok = !self.name.is_empty()
            && self.name.len() <= 64
            && self.name.chars().all(|c| c.is_ascii_alphanumeric() || "-_.".contains(c))
            && !self.name.starts_with(['.', '-']);
        if !name_ok {
            return Err(invalid(
                "name",
                format!("{:?}", self.name),
                "must be 1 to 64 of the characters a-z, A-Z, 0-9, `-`, `_` and `.`, not starting with `.` or `-` (it names the output folder out/<name>)",
            ));
        }
        Ok(())
    }

    /// The particle spacing, the kernel, the fluid and its equation of state, viscosity and XSPH.
    fn check_physics(&self) -> Result<(), SceneError> {
        check_positive("dx", self.dx)?;
        if self.dx < MIN_DX as f32 {
            return Err(invalid("dx", self.dx.show(), format!("must be at least {} m", fmt_num(MIN_DX))));
        }
        check_setting("h_over_dx", self.h_over_dx)?;
        check_positive("rest_density", self.rest_density)?;
        check_setting("rest_density", self.rest_density)?;
        check_pair("gravity", self.gravity, MAX_GRAVITY, "[gx, gy] in m/s^2")?;
        check_setting("density.diffusion", self.density.diffusion)?;
        check_setting("eos.gamma", self.eos.gamma)?;
        if let Some(c0) = self.eos.c0 {
            check_positive("eos.c0", c0)?;
            check_setting("eos.c0", c0)?;
        }
        if let Some(b) = self.eos.b {
            check_positive("eos.b", b)?;
        }
        if let (Some(_), Some(b)) = (self.eos.c0, self.eos.b) {
            return Err(invalid("eos.b", b, "give eos.c0 or eos.b, not both (they are linked by B = rho0 c0^2 / gamma)"));
        }
        if let Some(floor) = self.eos.pressure_floor {
            // A floor on tension: above 0 it would be a background pressure, another model.
            check_setting("eos.pressure_floor", floor)?;
        }
        check_setting("viscosity.alpha", self.viscosity.alpha)?;
        check_setting("viscosity.beta", self.viscosity.beta)?;
        check_setting("xsph.eps", self.xsph.eps)?;
        check_setting("shifting.coefficient", self.shifting.coefficient)?;
        // Below 2, div r inside a 2D fluid: the ramp (S4) divides by 2 - T.
        check_setting("shifting.free_surface", self.shifting.free_surface)?;
        check_setting("tensile.epsilon", self.tensile.epsilon)?;
        check_setting("tensile.epsilon_positive", self.tensile.epsilon_positive)?;
        check_setting("riemann.limiter", self.riemann.limiter)?;
        if self.tensile.epsilon > 0.0 {
            let h = self.h_over_dx * self.dx;
            let ratio = (self.kernel.w_at(h, self.dx) / self.kernel.w_at(h, 0.0)) as f64;
            if ratio.is_nan() || ratio < MIN_TENSILE_W_RATIO {
                return Err(invalid(
                    "tensile.epsilon",
                    fmt_num(self.tensile.epsilon as f64),
                    format!(
                        "needs W(dx) / W(0) >= {}: the {} kernel at h_over_dx = {} gives {} (the artificial pressure divides by W(dx)); raise h_over_dx",
                        fmt_num(MIN_TENSILE_W_RATIO),
                        self.kernel.name(),
                        fmt_num(self.h_over_dx as f64),
                        fmt_num(ratio)
                    ),
                ));
            }
        }
        if self.shifting.coefficient > 0.0 && self.tank.is_some() && self.boundary.model == super::BoundaryModel::LennardJones {
            return Err(invalid(
                "shifting.coefficient",
                fmt_num(self.shifting.coefficient as f64),
                "needs particle walls (boundary.model = \"dynamic\" or \"mdbc\"): Lennard-Jones walls are lines, so next to one the shifting would see a free surface and push the fluid into the wall",
            ));
        }
        Ok(())
    }

    /// `[time]`: the step, its guard and the output rows.
    fn check_time(&self) -> Result<(), SceneError> {
        check_setting("time.courant", self.time.courant)?;
        check_setting("time.max_density_error", self.time.max_density_error)?;
        check_positive("time.end", self.time.end)?;
        check_positive("time.output_every", self.time.output_every)?;
        let rows = self.time.end / self.time.output_every;
        if rows.is_nan() || rows > MAX_OUTPUT_ROWS {
            return Err(invalid(
                "time.output_every",
                fmt_num(self.time.output_every),
                format!(
                    "gives {} probe rows over time.end = {} s; the limit is {} rows (must be at least {} s)",
                    fmt_num(rows.ceil()),
                    fmt_num(self.time.end),
                    fmt_num(MAX_OUTPUT_ROWS),
                    fmt_num(self.time.end / MAX_OUTPUT_ROWS)
                ),
            ));
        }
        match (self.time.mode, self.time.dt) {
            (TimeStepMode::Fixed, None) => return Err(invalid("time.dt", "missing", "required when time.mode = \"fixed\" (seconds, > 0)")),
            (_, Some(dt)) => {
                check_positive("time.dt", dt)?;
                self.check_dt_floor(dt)?;
            }
            _ => {}
        }
        Ok(())
    }

    /// A fixed step below `sim::DT_FLOOR` h / c0 (1e-6), the floor under which the adaptive step calls the
    /// flow blown up (`Solver::cfl_dt`), would take a million steps to cross one
    /// particle's acoustic time: a run that never ends, not a more accurate one.
    fn check_dt_floor(&self, dt: f64) -> Result<(), SceneError> {
        let Some(c0) = self.sound_speed().filter(|c| *c > 0.0 && c.is_finite()) else {
            return Ok(()); // no sound speed yet: check_sound_speed / SimParams say what to set
        };
        let h = self.h_over_dx as f64 * self.dx as f64;
        let floor = crate::sim::DT_FLOOR * h / c0;
        if dt < floor {
            return Err(invalid(
                "time.dt",
                fmt_num(dt),
                format!(
                    "must be at least {:e} h / c0 = {:.3e} s (h = {} m, c0 = {} m/s): below that the adaptive step reads a blow-up, and a run to time.end = {} s would take {:.1e} steps",
                    crate::sim::DT_FLOOR,
                    floor,
                    h as f32,
                    c0 as f32,
                    fmt_num(self.time.end),
                    (self.time.end / dt).ceil()
                ),
            ));
        }
        Ok(())
    }

    /// The sound speed the solver will use: eos.c0, from eos.b (eq 48), or 10 v_max (eq
    /// 37); `None` for a scene with no motion and neither key.
    fn sound_speed(&self) -> Option<f64> {
        let c0 = match (self.eos.c0, self.eos.b) {
            (Some(c0), _) => c0 as f64,
            (None, Some(b)) => self.c0_of_b(b as f64),
            (None, None) => 10.0 * self.expected_max_speed() as f64,
        };
        (c0 > 0.0).then_some(c0)
    }

    /// The sound speed that stiffness `b` (Pa) gives: eq 48 for Tait, c0 = sqrt(B / rho0)
    /// for the linear EOS, m/s.
    fn c0_of_b(&self, b: f64) -> f64 {
        let rho0 = self.rest_density as f64;
        match self.eos.kind {
            EosKind::Tait => (b * self.eos.gamma as f64 / rho0).sqrt(),
            EosKind::Linear => (b / rho0).sqrt(),
        }
    }

    /// `[boundary]` and the probes' band.
    fn check_boundary(&self) -> Result<(), SceneError> {
        let b = &self.boundary;
        check_setting("boundary.spacing_over_dx", b.spacing_over_dx)?;
        let support_over_dx = self.support_over_dx();
        // The registry's floor; the ceiling is this scene's kernel support.
        let (r0_lo, _) = super::settings::range("boundary.r0_over_dx");
        check_range("boundary.r0_over_dx", b.r0_over_dx, r0_lo, support_over_dx as f64)?;
        if let Some(d) = b.strength {
            check_positive("boundary.strength", d)?;
            check_setting("boundary.strength", d)?;
        }
        check_setting("boundary.p1", b.p1)?;
        check_setting("boundary.p2", b.p2)?;
        check_setting("boundary.viscosity_factor", b.viscosity_factor)?;
        if b.p2 >= b.p1 {
            return Err(invalid("boundary.p2", b.p2, format!("must be below boundary.p1 = {} (else the force attracts)", b.p1)));
        }
        let band = self.probes.band_depth;
        if !band.iter().all(|d| d.is_finite()) || band[0] < 0.0 || band[1] <= band[0] {
            return Err(invalid(
                "probes.band_depth",
                format!("{band:?}"),
                "must be [top, bottom] depths (m, finite) with 0 <= top < bottom",
            ));
        }
        Ok(())
    }

    /// `[tank]` or `[domain]`: the region a particle must stay in, and its name.
    fn check_region(&self) -> Result<(Region, &'static str), SceneError> {
        let region_name = if self.tank.is_some() { "tank" } else { "domain" };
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
            (None, None) => return Err(invalid(
                "domain",
                "missing",
                "a scene without [tank] needs a [domain] with `min` = [x, y] and `max` = [x, y] (m), the region a particle must stay in",
            )),
        };
        let side = ((region.1[0] - region.0[0]) as f64).min((region.1[1] - region.0[1]) as f64);
        if self.dx as f64 > side {
            return Err(invalid("dx", self.dx.show(), format!("must be at most the {region_name}'s smaller side, {} m", fmt_num(side))));
        }
        Ok((region, region_name))
    }

    /// `[[fluid]]`: each block valid and inside the region; dx resolvable in f32 at the largest coordinate.
    fn check_fluid(&self, region: Region, region_name: &str) -> Result<(), SceneError> {
        if self.fluid.is_empty() {
            return Err(invalid("fluid", "[]", "needs at least 1 [[fluid]] block (shape = \"box\" or \"circle\")"));
        }
        let mut largest_coord = region.0.iter().chain(&region.1).fold(0.0f64, |m, c| m.max((*c as f64).abs()));
        for (i, block) in self.fluid.iter().enumerate() {
            let field = format!("fluid.{i}");
            match block {
                FluidBlock::Box { min, max, .. } => {
                    check_rect(&field, *min, *max)?;
                    // sim::setup rounds each side to whole spacings, at least one: a side
                    // under dx / 2 would get one row of particles along its middle, each
                    // with its mass scaled down to the block's area. (A part in 1e4 of
                    // slack: f32's 1.01 - 1.0 is 9.99999e-3.)
                    for (k, side) in [(0, "wide"), (1, "tall")] {
                        let len = max[k] - min[k];
                        if len < 0.5 * self.dx * (1.0 - 1e-4) {
                            return Err(invalid(
                                format!("{field}.max"),
                                format!("{max:?}"),
                                format!(
                                    "makes the block {} m {side}, under half the particle spacing (dx / 2 = {} m): no row of particles fits; make it at least {} m {side} or remove it",
                                    len.show(),
                                    (0.5 * self.dx).show(),
                                    (0.5 * self.dx).show()
                                ),
                            ));
                        }
                    }
                }
                FluidBlock::Circle { centre, radius, .. } => {
                    check_pair(&format!("{field}.centre"), *centre, MAX_COORD, "[x, y] in m")?;
                    check_positive(&format!("{field}.radius"), *radius)?;
                    check_range(&format!("{field}.radius"), *radius, 0.0, MAX_COORD)?;
                    if *radius < 0.5 * self.dx * (1.0 - 1e-4) {
                        return Err(invalid(
                            format!("{field}.radius"),
                            radius.show(),
                            format!(
                                "is under half the particle spacing (dx / 2 = {} m): the disc holds no ring of particles",
                                (0.5 * self.dx).show()
                            ),
                        ));
                    }
                }
            }
            match block.initial() {
                Initial::Uniform { velocity } => {
                    check_pair(&format!("{field}.initial.velocity"), *velocity, MAX_INITIAL_SPEED, "[vx, vy] in m/s")?
                }
                Initial::EllipticDrop { a0 } => check_range(&format!("{field}.initial.a0"), *a0, -MAX_INITIAL_SPEED, MAX_INITIAL_SPEED)?,
                _ => {}
            }
            let (lo, hi) = block.bounds();
            let eps = 1e-4 * self.dx;
            if lo[0] < region.0[0] - eps || lo[1] < region.0[1] - eps || hi[0] > region.1[0] + eps || hi[1] > region.1[1] + eps {
                return Err(invalid(
                    field,
                    format!("spanning {lo:?}..{hi:?}"),
                    format!("must lie inside the {region_name} {:?}..{:?}", region.0, region.1),
                ));
            }
            largest_coord = lo.iter().chain(&hi).fold(largest_coord, |m, c| m.max((*c as f64).abs()));
        }
        if self.dx < (DX_PRECISION * largest_coord) as f32 {
            return Err(invalid(
                "dx",
                self.dx.show(),
                format!(
                    "must be at least {} x the largest coordinate {} m, i.e. {} m, for f32 positions to resolve the spacing (or move the scene nearer the origin)",
                    fmt_num(DX_PRECISION),
                    fmt_num(largest_coord),
                    fmt_num(DX_PRECISION * largest_coord)
                ),
            ));
        }
        Ok(())
    }

    /// The particle count and the neighbour grid against their limits.
    fn check_sizes(&self, region: Region, region_name: &str) -> Result<(), SceneError> {
        let support_over_dx = self.support_over_dx();
        let sizes = self.sizes();
        if sizes.particles().is_nan() || sizes.particles() > MAX_PARTICLES as f64 {
            return Err(invalid(
                "dx",
                self.dx.show(),
                format!(
                    "gives {} fluid and {} wall particles; the limit is {MAX_PARTICLES} (raise dx)",
                    fmt_num(sizes.fluid_particles),
                    fmt_num(sizes.wall_particles)
                ),
            ));
        }
        if sizes.grid_cells.is_nan() || sizes.grid_cells > MAX_GRID_CELLS as f64 {
            return Err(invalid(
                region_name,
                format!("{:?}..{:?}", region.0, region.1),
                format!(
                    "needs {} neighbour-grid cells of {} m; the limit is {MAX_GRID_CELLS} (shrink the region or raise dx)",
                    fmt_num(sizes.grid_cells),
                    fmt_num(0.5 * (support_over_dx * self.dx) as f64)
                ),
            ));
        }
        self.check_flows(region, sizes.particles())?;
        Ok(())
    }

    /// `case`: the reference cases' shapes.
    fn check_case(&self) -> Result<(), SceneError> {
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
                // Their references (rho0 g depth; Martin & Moyce's Z against t sqrt(2 g / a))
                // take gravity down the -y axis, onto the floor. Without gravity (the
                // stability matrix's g = 0, tests/extremes.rs) there is nothing to compare
                // and the run reports no reference error.
                if !(self.gravity[0] == 0.0 && self.gravity[1] <= 0.0) {
                    return Err(invalid(
                        "gravity",
                        format!("{:?}", self.gravity),
                        format!(
                            "case = \"{}\" compares with a reference that needs gravity down the -y axis, [0, -g] with g > 0, or none (use case = \"custom\" for another direction)",
                            self.case.name()
                        ),
                    ));
                }
                if let (Case::Hydrostatic, FluidBlock::Box { min, max, .. }) = (self.case, &self.fluid[0]) {
                    let depth = max[1] - min[1];
                    let band = self.probes.band_depth;
                    if band[1] > depth + 1e-4 * self.dx {
                        return Err(invalid(
                            "probes.band_depth",
                            format!("{band:?}"),
                            format!(
                                "must lie in the water: its bottom {} m is below the column's depth {} m",
                                band[1].show(),
                                depth.show()
                            ),
                        ));
                    }
                }
            }
            Case::Custom => {}
        }
        Ok(())
    }

    /// `[[obstacle]]`: a shape that makes walls (finite, of positive size, at least dx
    /// across, a polygon simple and counter-clockwise), inside the tank, of a particle
    /// wall model.
    fn check_obstacles(&self) -> Result<(), SceneError> {
        use super::obstacle::Obstacle;
        use glam::Vec2;
        for (i, o) in self.obstacle.iter().enumerate() {
            let field = format!("obstacle.{i}");
            let Some(tank) = &self.tank else {
                return Err(invalid(field, o.shape_name(), "needs a [tank]: obstacles are walls inside one"));
            };
            if self.boundary.model == super::BoundaryModel::LennardJones {
                return Err(invalid(
                    "boundary.model",
                    "\"lennard-jones\"",
                    format!(
                        "cannot make {field}: Lennard-Jones walls line the tank's edges only; use \"dynamic\" or \"mdbc\" with obstacles"
                    ),
                ));
            }
            match o {
                Obstacle::Box { min, max, .. } => check_rect(&field, *min, *max)?,
                Obstacle::Circle { centre, radius, .. } => {
                    check_pair(&format!("{field}.centre"), *centre, MAX_COORD, "[x, y] in m")?;
                    check_positive(&format!("{field}.radius"), *radius)?;
                }
                Obstacle::Polygon { points, .. } => {
                    if points.len() < 3 {
                        return Err(invalid(format!("{field}.points"), format!("{} points", points.len()), "needs at least 3 corners"));
                    }
                    for (k, p) in points.iter().enumerate() {
                        check_pair(&format!("{field}.points.{k}"), *p, MAX_COORD, "[x, y] in m")?;
                    }
                    let corners: Vec<Vec2> = points.iter().map(|p| Vec2::from(*p)).collect();
                    if Obstacle::self_intersects(&corners) {
                        return Err(invalid(
                            format!("{field}.points"),
                            format!("{points:?}"),
                            "make a polygon whose edges cross: give a simple polygon",
                        ));
                    }
                    let area2 = Obstacle::signed_area2(&corners);
                    if !(area2 > 0.0) {
                        return Err(invalid(
                            format!("{field}.points"),
                            format!("{points:?}"),
                            if area2 < 0.0 {
                                format!(
                                    "are clockwise (signed area {} m^2 < 0): give the corners counter-clockwise",
                                    fmt_num(0.5 * area2 as f64)
                                )
                            } else {
                                "enclose no area (signed area 0 m^2): give 3 or more corners around an area".to_string()
                            },
                        ));
                    }
                }
            }
            let (lo, hi) = o.bounds();
            if (hi - lo).min_element() < self.dx {
                return Err(invalid(
                    field,
                    format!("{} spanning {:?}..{:?}", o.shape_name(), lo.to_array(), hi.to_array()),
                    format!("must be at least dx = {} m across to hold wall particles", fmt_num(self.dx as f64)),
                ));
            }
            let eps = 1e-4 * self.dx;
            let (tlo, thi) = (Vec2::from(tank.min), Vec2::from(tank.max));
            if lo.x < tlo.x - eps || lo.y < tlo.y - eps || hi.x > thi.x + eps || hi.y > thi.y + eps {
                return Err(invalid(
                    field,
                    format!("spanning {:?}..{:?}", lo.to_array(), hi.to_array()),
                    format!("must lie inside the tank {:?}..{:?}", tank.min, tank.max),
                ));
            }
            self.check_motion(i, o, (tlo, thi))?;
        }
        Ok(())
    }

    /// `obstacle.N.motion`: finite numbers, a positive period, a stop after the start;
    /// the obstacle inside the tank wherever the motion takes it up to `time.end`; a
    /// moving obstacle clear of every other (their wall particles would be one body).
    fn check_motion(&self, i: usize, o: &super::obstacle::Obstacle, tank: (glam::Vec2, glam::Vec2)) -> Result<(), SceneError> {
        use super::obstacle::Motion;
        let field = format!("obstacle.{i}.motion");
        match *o.motion() {
            Motion::Fixed => return Ok(()),
            Motion::Linear { velocity, start, stop } => {
                check_pair(&format!("{field}.velocity"), velocity, MAX_OBSTACLE_SPEED, "[vx, vy] in m/s")?;
                check_range(&format!("{field}.start"), start, 0.0, MAX_TIME_SECS)?;
                if let Some(stop) = stop {
                    check_range(&format!("{field}.stop"), stop, 0.0, MAX_TIME_SECS)?;
                    if stop <= start {
                        return Err(invalid(
                            format!("{field}.stop"),
                            fmt_num(stop),
                            format!("must come after start = {} s", fmt_num(start)),
                        ));
                    }
                }
            }
            Motion::Oscillate { amplitude, period } => {
                check_pair(&format!("{field}.amplitude"), amplitude, MAX_COORD, "[ax, ay] in m")?;
                check_range(&format!("{field}.period"), period, 1e-4, MAX_TIME_SECS)?;
                let speed = o.motion().max_speed() as f64;
                if speed > MAX_OBSTACLE_SPEED {
                    return Err(invalid(
                        format!("{field}.period"),
                        fmt_num(period),
                        format!(
                            "moves the obstacle at up to {} m/s, past {} m/s: lengthen the period",
                            fmt_num(speed),
                            fmt_num(MAX_OBSTACLE_SPEED)
                        ),
                    ));
                }
            }
        }
        let (slo, shi) = o.swept_bounds(self.time.end);
        let eps = 1e-4 * self.dx;
        if slo.x < tank.0.x - eps || slo.y < tank.0.y - eps || shi.x > tank.1.x + eps || shi.y > tank.1.y + eps {
            return Err(invalid(
                field,
                format!("sweeping {:?}..{:?} up to time.end = {} s", slo.to_array(), shi.to_array(), fmt_num(self.time.end)),
                format!("must keep the obstacle inside the tank {:?}..{:?}", tank.0.to_array(), tank.1.to_array()),
            ));
        }
        for (j, other) in self.obstacle.iter().enumerate().filter(|(j, _)| *j != i) {
            if o.bounds_overlap(other) {
                return Err(invalid(
                    field,
                    format!("{:?}", o.motion()),
                    format!(
                        "moves obstacle.{i}, whose bounding box overlaps obstacle.{j}'s: a moving obstacle must stand clear of the others"
                    ),
                ));
            }
        }
        Ok(())
    }

    /// `[[probes.point]]`: names that make valid, unique CSV columns; points inside the
    /// tank or domain (a wall face counts as inside); at most [`MAX_POINT_PROBES`].
    fn check_point_probes(&self, region: Region, region_name: &str) -> Result<(), SceneError> {
        let points = &self.probes.point;
        if points.len() > MAX_POINT_PROBES {
            return Err(invalid(
                "probes.point",
                format!("{} probes", points.len()),
                format!("at most {MAX_POINT_PROBES} point probes per scene"),
            ));
        }
        for (i, probe) in points.iter().enumerate() {
            let field = format!("probes.point.{i}");
            let name = &probe.name;
            let well_formed = name.len() <= 64
                && name.chars().next().is_some_and(|c| c.is_ascii_alphabetic())
                && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
            if !well_formed {
                return Err(invalid(
                    format!("{field}.name"),
                    format!("{name:?}"),
                    "must be 1 to 64 characters [A-Za-z][A-Za-z0-9_]* (it names a probes.csv column)",
                ));
            }
            if RESERVED_COLUMNS.contains(&name.as_str()) {
                return Err(invalid(format!("{field}.name"), format!("{name:?}"), "is a built-in probes.csv column; pick another name"));
            }
            if let Some(j) = points[..i].iter().position(|q| q.name == *name) {
                return Err(invalid(
                    format!("{field}.name"),
                    format!("{name:?}"),
                    format!("is already the name of probes.point.{j}: names must be unique"),
                ));
            }
            check_pair(&format!("{field}.at"), probe.at, MAX_COORD, "[x, y] in m")?;
            let [x, y] = probe.at;
            let (lo, hi) = region;
            if x < lo[0] || y < lo[1] || x > hi[0] || y > hi[1] {
                return Err(invalid(
                    format!("{field}.at"),
                    format!("{:?}", probe.at),
                    format!("must lie inside the {region_name} {lo:?}..{hi:?} (a point on a wall face is allowed)"),
                ));
            }
            if probe.reference.is_some() && self.gravity == [0.0, 0.0] {
                return Err(invalid(
                    format!("{field}.reference"),
                    format!("{:?}", probe.reference),
                    "the reference curves are p / (rho0 g H) against t sqrt(g / H): they need gravity (it is [0, 0])",
                ));
            }
            if probe.reference.is_some() && probe.quantity != PointQuantity::Pressure {
                return Err(invalid(
                    format!("{field}.reference"),
                    format!("{:?}", probe.reference),
                    format!("the reference curves are pressures: set quantity = \"pressure\" (it is \"{}\")", probe.quantity.name()),
                ));
            }
        }
        Ok(())
    }

    /// The sound speed the solver will use (eos.c0, from eos.b, or 10 v_max by eq 37)
    /// must lie in [`SOUND_SPEED_RANGE`]. A scene with no motion and neither key is left
    /// to `SimParams::from_scene`, which says what to set.
    fn check_sound_speed(&self) -> Result<(), SceneError> {
        let (lo, hi) = SOUND_SPEED_RANGE;
        let range = format!("[{}, {}] m/s", fmt_num(lo), fmt_num(hi));
        let rho0 = self.rest_density as f64;
        let gamma = self.eos.gamma as f64;
        let (c0, field, how) = match (self.eos.c0, self.eos.b) {
            (Some(_), _) => return Ok(()), // range-checked above
            (None, Some(b)) => {
                let b = b as f64;
                let c0 = self.c0_of_b(b);
                let per = if self.eos.kind == EosKind::Tait { rho0 / gamma } else { rho0 };
                let allowed = format!(
                    "gives c0 = {} m/s, outside {range}: eos.b must be in [{}, {}] Pa here",
                    fmt_num(c0),
                    fmt_num(per * lo * lo),
                    fmt_num(per * hi * hi)
                );
                if !(lo..=hi).contains(&c0) {
                    return Err(invalid("eos.b", (b as f32).show(), allowed));
                }
                return Ok(());
            }
            (None, None) => (10.0 * self.expected_max_speed() as f64, "eos.c0", "10 v_max (eq 37)"),
        };
        if c0 == 0.0 || (lo..=hi).contains(&c0) {
            return Ok(());
        }
        Err(invalid(
            field,
            format!("missing (derived as {how} = {} m/s)", fmt_num(c0)),
            format!(
                "the sound speed must be in {range}: set eos.c0, or bring gravity, the fluid's height and its initial speed (v_max = {} m/s) into range",
                fmt_num(c0 / 10.0)
            ),
        ))
    }
}
