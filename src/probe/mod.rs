//! Probes (what a run measures at each output time) and errors against the scene's
//! reference. Shared by every backend: probes read plain particle arrays.
//! `point`: the point probes (`[[probes.point]]`); `noise`: the pressure-noise measure.

pub mod measures;
pub mod noise;
pub mod point;

use crate::scene::reference::{interpolate, martin_moyce, point_reference, DropCursor, DropExact, MartinMoyce, COLUMN_HEIGHT_WINDOW};
use crate::scene::{Case, FluidBlock, Initial, Scene};
use crate::sim::eos::Eos;
use crate::sim::flow::Ledger;
use crate::sim::SimParams;
use glam::Vec2;
use point::PointProbes;
use std::collections::BTreeMap;
use std::sync::{Arc, Mutex};

/// A read-only view of the fluid particles (any order).
#[derive(Clone, Copy)]
pub struct ParticleView<'a> {
    /// m
    pub pos: &'a [Vec2],
    /// m/s
    pub vel: &'a [Vec2],
    /// kg/m^2
    pub rho: &'a [f32],
    /// kg/m
    pub mass: &'a [f32],
}

/// The walls' push on each fluid particle of a CPU solver, m/s^2 (`Solver::wall_push`,
/// in the fluid's order): what the wall-face gauges read. None: the scene has no walls.
pub fn wall_push(solver: &crate::sim::Solver) -> Option<&[glam::Vec2]> {
    recorded_push(&solver.wall_push)
}

/// A recorded push (`Solver::wall_push`, `SavedState::wall_push`) as the probes take
/// it: None where none was recorded (a scene without walls keeps it empty).
pub fn recorded_push(push: &[glam::Vec2]) -> Option<&[glam::Vec2]> {
    (!push.is_empty()).then_some(push)
}

/// What a reduction over the fluid needs: the bounds and selections of the probes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProbeSetup {
    /// kg/m^2
    pub rest_density: f32,
    /// m: moments are taken about this point (the drop's centre; else the origin)
    pub reference: Vec2,
    /// m: a particle outside has escaped
    pub region_min: Vec2,
    pub region_max: Vec2,
    /// m: the dam's first column is x < column_x (-inf without a dam)
    pub column_x: f32,
    /// hydrostatic: (surface y, band depths), m
    pub band: Option<(f32, f32, f32)>,
    pub drop: bool,
}

/// Sums and extrema over the fluid particles, in f64 (a GPU reduction's partials are
/// summed on the host). Units: kg/m, J/m, m^2/s^2, 1, count, kg, kg m^2 per m, m, Pa.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProbeSums {
    pub mass: f64,
    pub kinetic: f64,
    pub max_speed2: f64,
    pub max_density_error: f64,
    pub escaped: f64,
    /// sum m (x - ref), sum m (y - ref), sum m (x - ref)^2, sum m (y - ref)^2
    pub mx: f64,
    pub my: f64,
    pub mxx: f64,
    pub myy: f64,
    /// max x; max y over the dam's first column (-inf when empty)
    pub front_x: f64,
    pub column_y: f64,
    /// sum of P, of depth, and the count over the hydrostatic band
    pub band_pressure: f64,
    pub band_depth: f64,
    pub band_count: f64,
}

impl ProbeSums {
    pub fn empty() -> Self {
        Self {
            mass: 0.0,
            kinetic: 0.0,
            max_speed2: 0.0,
            max_density_error: 0.0,
            escaped: 0.0,
            mx: 0.0,
            my: 0.0,
            mxx: 0.0,
            myy: 0.0,
            front_x: f64::NEG_INFINITY,
            column_y: f64::NEG_INFINITY,
            band_pressure: 0.0,
            band_depth: 0.0,
            band_count: 0.0,
        }
    }

    /// One particle (pos m, vel m/s, rho kg/m^2, mass kg/m, its pressure Pa).
    pub fn add_particle(&mut self, setup: &ProbeSetup, p: Vec2, v: Vec2, rho: f32, m: f64, pressure: f64) {
        let v2 = v.length_squared() as f64;
        self.mass += m;
        self.kinetic += 0.5 * m * v2;
        self.max_speed2 = self.max_speed2.max(v2);
        self.max_density_error = self.max_density_error.max((rho as f64 / setup.rest_density as f64 - 1.0).abs());
        let (lo, hi) = (setup.region_min, setup.region_max);
        if !(p.x >= lo.x && p.y >= lo.y && p.x <= hi.x && p.y <= hi.y) {
            self.escaped += 1.0;
        }
        let (dx, dy) = ((p.x - setup.reference.x) as f64, (p.y - setup.reference.y) as f64);
        self.mx += m * dx;
        self.my += m * dy;
        self.mxx += m * dx * dx;
        self.myy += m * dy * dy;
        self.front_x = self.front_x.max(p.x as f64);
        if p.x < setup.column_x {
            self.column_y = self.column_y.max(p.y as f64);
        }
        if let Some((surface, d0, d1)) = setup.band {
            let d = surface as f64 - p.y as f64;
            if d >= d0 as f64 && d <= d1 as f64 {
                self.band_pressure += pressure;
                self.band_depth += d;
                self.band_count += 1.0;
            }
        }
    }
}

/// The mass-weighted central second moments (<(x - cx)^2>, <(y - cy)^2>) of the sums
/// (taken about the probes' reference point), m^2.
fn central_moments(s: &ProbeSums) -> [f64; 2] {
    let m = s.mass;
    let (dx, dy) = (s.mx / m, s.my / m);
    [s.mxx / m - dx * dx, s.myy / m - dy * dy]
}

/// What a name of [`Probes::error_names`] is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ErrorKind {
    /// An error against the reference: >= 0, smaller is better.
    Error,
    /// A measured value reported beside the errors (not an error: never plotted or fitted).
    Value,
}

/// The parts of a probe row a backend measures apart from [`ProbeSums`].
#[derive(Debug, Clone, PartialEq)]
pub struct RowExtras {
    /// The pressure noise and the lowest interior pressure, Pa (`noise`).
    pub field: noise::PressureField,
    /// Each point probe's value, in the scene's order.
    pub points: Vec<f64>,
    /// Fluid particles in the state (`fluid_particles`).
    pub particles: usize,
    /// The inflow and outflow's ledger (`emitted_mass`, `removed_mass`), where the
    /// scene has them.
    pub ledger: Option<Ledger>,
}

/// What the probes of a scene need to know about it.
#[derive(Debug, Clone)]
pub struct Probes {
    case: Case,
    eos: Eos,
    dx: f64,
    region_min: Vec2,
    region_max: Vec2,
    drop: Option<(DropExact, Vec2)>,
    /// The drop: the central second moments <(x - cx)^2>, <(y - cy)^2> of the initial
    /// lattice, m^2 (`drop_ellipse` divides by them).
    drop_moments0: Option<[f64; 2]>,
    /// The drop's exact answer integrated forward row by row (shared by clones; it
    /// restarts by itself when asked for an earlier time).
    drop_cursor: Option<Arc<Mutex<DropCursor>>>,
    /// Hydrostatic: floor y, free-surface y, band depths, |g|.
    hydrostatic: Option<(f64, f64, [f64; 2], f64)>,
    /// Dam break: the column's geometry and its Martin & Moyce data.
    dam: Option<DamColumn>,
    pub points: PointProbes,
    /// The pressure scale rho0 |g| H (H: the first fluid block's height), Pa; 0 without
    /// gravity. Point-probe references and the noise measure are made relative to it.
    pressure_scale: f64,
    /// sqrt(H / |g|), s: the time scale of the point-probe references (0 without gravity).
    time_scale: f64,
    /// The scene has emitters or sinks: the rows carry the mass bookkeeping.
    flows: bool,
}

/// A dam-break column: left wall x and floor y (m), the column's width a and height
/// n^2 a (m), |g| (m/s^2), and Martin & Moyce's measurements for its shape (None for a
/// shape they did not measure or this project does not hold).
#[derive(Debug, Clone, Copy)]
struct DamColumn {
    left: f64,
    floor: f64,
    width: f64,
    height: f64,
    g: f64,
    data: Option<MartinMoyce>,
}

impl DamColumn {
    /// n = sqrt(height / width): Martin & Moyce's front time is T = n t sqrt(g/a).
    fn n(&self) -> f64 {
        (self.height / self.width).sqrt()
    }
}

/// (sim - experiment, experiment) at each experimental point (x, y) with x inside
/// `window` that the simulated table covers.
pub fn compare(experiment: &[(f64, f64)], sim: &[(f64, f64)], window: (f64, f64)) -> Vec<(f64, f64)> {
    experiment
        .iter()
        .filter(|(x, _)| *x >= window.0 && *x <= window.1)
        .filter_map(|&(x, y)| interpolate(sim, x).map(|s| (s - y, y)))
        .collect()
}

/// The rms of the differences `compare` found (None without any).
pub fn rms_difference(diffs: &[(f64, f64)]) -> Option<f64> {
    (!diffs.is_empty()).then(|| (diffs.iter().map(|(d, _)| d * d).sum::<f64>() / diffs.len() as f64).sqrt())
}

impl Probes {
    pub fn new(scene: &Scene, params: &SimParams) -> Self {
        let g = params.gravity.map_or(0.0, |g| g.length()) as f64;
        let mut probes = Probes {
            case: scene.case,
            eos: params.eos,
            dx: scene.dx as f64,
            region_min: params.region_min,
            region_max: params.region_max,
            drop: None,
            drop_moments0: None,
            drop_cursor: None,
            hydrostatic: None,
            dam: None,
            points: PointProbes::new(scene.probes.point.clone(), params, point::Solids::of(scene)),
            pressure_scale: 0.0,
            time_scale: 0.0,
            flows: scene.has_flows(),
        };
        let height = scene.fluid.first().map_or(0.0, |b| {
            let (lo, hi) = b.bounds();
            (hi[1] - lo[1]) as f64
        });
        if g > 0.0 && height > 0.0 {
            probes.pressure_scale = params.eos.rest_density as f64 * g * height;
            probes.time_scale = (height / g).sqrt();
        }
        match (scene.case, scene.fluid.first(), &scene.tank) {
            (Case::Drop, Some(FluidBlock::Circle { centre, radius, initial: Initial::EllipticDrop { a0 } }), _) => {
                let exact = DropExact { radius: *radius as f64, a0: *a0 as f64, rest_density: scene.rest_density as f64 };
                probes.drop = Some((exact, Vec2::from(*centre)));
                probes.drop_cursor = Some(Arc::new(Mutex::new(DropCursor::new(exact))));
                // The moments of the lattice the solvers start from (`setup`), to which
                // `drop_ellipse` refers the moments of each state.
                let init = crate::sim::setup::fluid_particles(scene, params);
                let view = ParticleView { pos: &init.pos, vel: &init.vel, rho: &init.rho, mass: &init.mass };
                probes.drop_moments0 = Some(central_moments(&probes.sums(view)));
            }
            (Case::Hydrostatic, Some(FluidBlock::Box { min, max, .. }), Some(tank)) => {
                let band = scene.probes.band_depth;
                probes.hydrostatic = Some((tank.min[1] as f64, max[1] as f64, [band[0] as f64, band[1] as f64], g));
                let _ = min;
            }
            (Case::DamBreak, Some(FluidBlock::Box { max, .. }), Some(tank)) => {
                let (left, floor) = (tank.min[0] as f64, tank.min[1] as f64);
                let (width, height) = (max[0] as f64 - left, max[1] as f64 - floor);
                let data = martin_moyce(height / width);
                probes.dam = Some(DamColumn { left, floor, width, height, g, data });
            }
            _ => {}
        }
        probes
    }

    /// Column names, in order (after `t`): the common probes, the case's, then the
    /// point probes by their names.
    /// The particle count and mass (and, with flows, the books) come last, after the
    /// point probes, so that the columns scripts know keep their places.
    pub fn names(&self) -> Vec<String> {
        let mut n: Vec<String> = self.builtin_names().into_iter().map(String::from).collect();
        n.extend(self.points.probes.iter().map(|p| p.name.clone()));
        n.extend(self.count_names().into_iter().map(String::from));
        n
    }

    /// The last columns: the fluid's count and mass, and the books with flows.
    fn count_names(&self) -> Vec<&'static str> {
        let mut n = vec!["fluid_particles", "fluid_mass"];
        if self.flows {
            n.extend(["emitted_mass", "removed_mass"]);
        }
        n
    }

    fn builtin_names(&self) -> Vec<&'static str> {
        let mut n = vec!["kinetic_energy", "max_speed", "max_density_error", "escaped", "pressure_noise", "min_interior_pressure"];
        match self.case {
            Case::Drop => {
                n.extend(["semi_major", "semi_minor", "centre_pressure", "semi_major_exact", "semi_minor_exact", "centre_pressure_exact"])
            }
            Case::Hydrostatic => n.extend(["band_pressure", "band_pressure_ref"]),
            Case::DamBreak => n.extend(["front", "column_height", "T", "front_over_width", "tau", "column_over_height"]),
            Case::Custom => {}
        }
        n
    }

    /// What a backend's reduction needs to know (the GPU's `probe.wgsl` reads this).
    pub fn setup(&self) -> ProbeSetup {
        ProbeSetup {
            rest_density: self.eos.rest_density,
            reference: self.drop.map_or(Vec2::ZERO, |(_, c)| c),
            region_min: self.region_min,
            region_max: self.region_max,
            column_x: self.dam.map_or(f32::NEG_INFINITY, |d| (d.left + self.dx) as f32),
            band: self.hydrostatic.map(|(_, surface, band, _)| (surface as f32, band[0] as f32, band[1] as f32)),
            drop: self.drop.is_some(),
        }
    }

    /// The sums and extrema of the state (the CPU's reduction; the GPU's is
    /// `gpu::probe`), in f64.
    pub fn sums(&self, view: ParticleView) -> ProbeSums {
        let setup = self.setup();
        let mut s = ProbeSums::empty();
        for i in 0..view.pos.len() {
            let (p, v, rho, m) = (view.pos[i], view.vel[i], view.rho[i], view.mass[i] as f64);
            s.add_particle(&setup, p, v, rho, m, self.eos.pressure(rho) as f64);
        }
        s
    }

    /// The drop's ellipse from the sums: centroid and semi-axes (cx, cy, a, b), m.
    ///
    /// Semi-axes from the mass-weighted central second moments Sxx = <(x - cx)^2>,
    /// Syy = <(y - cy)^2>, referred to those of the initial lattice:
    ///   a(t) = R sqrt(Sxx(t) / Sxx(0)),  b(t) = R sqrt(Syy(t) / Syy(0))  (R: the radius).
    /// The exact flow (docs/physics.md, "Validation cases": da/dt = -A a, db/dt = A b) is
    /// linear, x(t) = x(0) a/R, y(t) = y(0) b/R, so it scales the moments of any set
    /// of particles by exactly (a/R)^2 and (b/R)^2: this reads R at t = 0 and the exact
    /// a, b for as long as the particles follow the exact flow, whatever the lattice.
    /// What is left is the particles' departure from the exact flow, the SPH error.
    /// (The uniform-ellipse formula a = 2 sqrt(Sxx) is biased by the lattice: on the
    /// ring lattice Sxx(0) = R^2/4 - dr^2/8, so it read a = R (1 - dr^2/(4 R^2)) at
    /// t = 0, 0.25 % short at dx = 0.1 m.)
    pub fn drop_ellipse(&self, s: &ProbeSums) -> Option<[f64; 4]> {
        let (exact, centre) = self.drop?;
        let [sxx0, syy0] = self.drop_moments0?;
        let (rx, ry) = (centre.x as f64, centre.y as f64);
        let m = s.mass;
        // Moments taken about the reference point (the drop's centre), so the shift to
        // the centroid cancels nothing large.
        let (dx, dy) = (s.mx / m, s.my / m);
        let [sxx, syy] = central_moments(s);
        let r = exact.radius;
        Some([rx + dx, ry + dy, r * (sxx / sxx0).max(0.0).sqrt(), r * (syy / syy0).max(0.0).sqrt()])
    }

    /// Centre pressure sums for the drop (CPU): P / (1 - s) and the count over particles
    /// with s = ((x - cx)/a)^2 + ((y - cy)/b)^2 < 0.04.
    pub fn centre_sums(&self, view: ParticleView, ellipse: [f64; 4]) -> (f64, f64) {
        let [cx, cy, a, b] = ellipse;
        let (mut sum, mut count) = (0.0f64, 0.0f64);
        for (p, &rho) in view.pos.iter().zip(view.rho) {
            let s = ((p.x as f64 - cx) / a).powi(2) + ((p.y as f64 - cy) / b).powi(2);
            if s < 0.04 {
                sum += self.eos.pressure(rho) as f64 / (1.0 - s);
                count += 1.0;
            }
        }
        (sum, count)
    }

    /// rho0 |g| H (Pa) and sqrt(H / |g|) (s): the scales of the point-probe references
    /// and of the noise measure (0 without gravity).
    pub fn scales(&self) -> (f64, f64) {
        (self.pressure_scale, self.time_scale)
    }

    /// Martin & Moyce's measurements for a dam-break scene's column shape, if held.
    pub fn martin_moyce(&self) -> Option<MartinMoyce> {
        self.dam.and_then(|d| d.data)
    }

    /// The pressure noise and lowest interior pressure of the state (`noise`), Pa.
    pub fn noise(&self, view: ParticleView) -> noise::PressureField {
        // The point probes hold the kernel and h they share with the noise measure.
        noise::pressure_field(view, &self.eos, self.points.kernel, self.points.h, self.region_min, self.region_max)
    }

    /// Measures every probe at time `t_secs`; values in the order of [`Probes::names`].
    /// Units: J/m, m/s, 1, count, Pa, Pa, then m, m, Pa (drop); Pa (hydrostatic); m, m, 1,
    /// 1 (dam); then each point probe in its quantity's unit; then count, kg/m (the fluid), and
    /// kg/m, kg/m (emitted, removed) with inflow or outflow.
    /// `push`: the walls' push on each particle of `view` ([`wall_push`]), which the
    /// wall-face gauges read.
    pub fn measure(&self, t_secs: f64, view: ParticleView, push: Option<&[glam::Vec2]>) -> Vec<f64> {
        self.measure_with(t_secs, view, push, None)
    }

    /// [`Probes::measure`] with the inflow and outflow's ledger (a run's stepper has it).
    pub fn measure_with(&self, t_secs: f64, view: ParticleView, push: Option<&[glam::Vec2]>, ledger: Option<&Ledger>) -> Vec<f64> {
        let sums = self.sums(view);
        let centre = self.drop_ellipse(&sums).map_or((0.0, 0.0), |e| self.centre_sums(view, e));
        let extra = RowExtras {
            field: self.noise(view),
            points: self.points.measure(t_secs, view, push),
            particles: view.pos.len(),
            ledger: ledger.copied(),
        };
        self.finish(t_secs, &sums, centre, &extra)
    }

    /// The probe row from a backend's sums, (for the drop) centre-pressure sums and the
    /// values measured apart (noise, point probes).
    /// Centre pressure: the mean of P / (1 - x^2/a^2 - y^2/b^2) over particles within
    /// 0.2 of the centre in the ellipse's normalised radius; the exact field is
    /// p_c (1 - x^2/a^2 - y^2/b^2), so this is unbiased where a plain mean would read low.
    pub fn finish(&self, t_secs: f64, s: &ProbeSums, centre: (f64, f64), extra: &RowExtras) -> Vec<f64> {
        let mut out = vec![s.kinetic, s.max_speed2.sqrt(), s.max_density_error, s.escaped, extra.field.noise, extra.field.min_interior];
        if let (Some((exact, _)), Some([_, _, a, b])) = (&self.drop, self.drop_ellipse(s)) {
            let pc = if centre.1 > 0.0 { centre.0 / centre.1 } else { 0.0 };
            let e = match &self.drop_cursor {
                Some(cursor) => cursor.lock().map_or_else(|_| exact.at(t_secs), |mut c| c.at(t_secs)),
                None => exact.at(t_secs),
            };
            out.extend([b, a, pc, e.b, e.a, e.centre_pressure]);
        }
        if let Some((_, _, _, g)) = self.hydrostatic {
            let (p, p_ref) = if s.band_count > 0.0 {
                (s.band_pressure / s.band_count, self.eos.rest_density as f64 * g * s.band_depth / s.band_count)
            } else {
                (0.0, 0.0)
            };
            out.extend([p, p_ref]);
        }
        if let Some(d) = self.dam {
            let half = 0.5 * self.dx;
            let front = s.front_x + half - d.left;
            let column = if s.column_y.is_finite() { (s.column_y + half - d.floor).max(0.0) } else { 0.0 };
            let tau = t_secs * (d.g / d.width).sqrt();
            out.extend([front, column, d.n() * tau, front / d.width, tau, column / d.height]);
        }
        assert_eq!(extra.points.len(), self.points.probes.len(), "one value per point probe");
        out.extend(&extra.points);
        out.extend([extra.particles as f64, s.mass]);
        if self.flows {
            let l = extra.ledger.unwrap_or_default();
            out.extend([l.emitted_mass, l.removed_mass]);
        }
        // Never write NaN: an empty selection reads as 0 (the escape and finiteness
        // probes say what happened).
        out.iter_mut().for_each(|v| {
            if !v.is_finite() {
                *v = 0.0
            }
        });
        out
    }

    /// Every name [`Probes::errors`] can report for this scene, in a fixed order (the
    /// case's errors first, its primary one leading), each with whether it is an
    /// error (>= 0, smaller is better: plotted and fitted by `sweep`) or a measured
    /// value (a plateau, an onset time, the lowest pressure, a count).
    pub fn error_names(&self) -> Vec<(String, ErrorKind)> {
        use ErrorKind::{Error, Value};
        let mut n: Vec<(String, ErrorKind)> = Vec::new();
        let mut add = |name: &str, kind| n.push((name.to_string(), kind));
        match self.case {
            Case::Drop => {
                for name in [
                    "semi_major_rel_err_at_3.8ms",
                    "semi_major_rel_err_at_0.8ms",
                    "semi_major_max_rel_err",
                    "semi_minor_max_rel_err",
                    "semi_major_final_rel_err",
                    "area_max_rel_err",
                    "centre_pressure_rms_rel_err",
                ] {
                    add(name, Error);
                }
            }
            Case::Hydrostatic => {
                for name in
                    ["band_pressure_rel_err", "band_pressure_tail_mean_rel_err", "band_pressure_osc_rel", "band_pressure_tail_swing_rel"]
                {
                    add(name, Error);
                }
            }
            Case::DamBreak => {
                // Martin & Moyce's errors where their data for this column's shape are held.
                let data = self.dam.and_then(|d| d.data);
                if data.is_some() {
                    add("front_rms_err", Error);
                    add("front_max_rel_err", Error);
                    add("front_points_compared", Value);
                }
                if data.is_some_and(|m| m.column.is_some()) {
                    add("column_height_mean_rel_err", Error);
                    add("column_height_max_rel_err", Error);
                    add("column_height_points_compared", Value);
                }
            }
            Case::Custom => {}
        }
        for probe in self.points.probes.iter().filter(|p| p.reference.is_some()) {
            let name = &probe.name;
            add(&format!("{name}_plateau_rel_err"), Error);
            add(&format!("{name}_onset_rel_err"), Error);
            add(&format!("{name}_rms_err"), Error);
            add(&format!("{name}_plateau"), Value);
            add(&format!("{name}_onset"), Value);
        }
        add("pressure_noise_mean", Error);
        if self.pressure_scale > 0.0 {
            add("pressure_noise_rel", Error);
        }
        add("min_interior_pressure", Value);
        if self.pressure_scale > 0.0 {
            add("min_interior_pressure_rel", Value);
        }
        n
    }

    /// Errors of a whole run against the reference, by name. `rows` are the probe rows
    /// as written: `[t, probes...]`.
    pub fn errors(&self, rows: &[Vec<f64>]) -> BTreeMap<String, f64> {
        let names = self.names();
        let col = |name: &str| names.iter().position(|n| *n == name).map(|i| i + 1);
        let series = |name: &str| -> Vec<f64> { col(name).map(|c| rows.iter().map(|r| r[c]).collect()).unwrap_or_default() };
        let mut e = BTreeMap::new();
        if rows.is_empty() {
            return e;
        }
        match self.case {
            Case::Drop => {
                let (b, a, pc) = (series("semi_major"), series("semi_minor"), series("centre_pressure"));
                let (be, ae, pce) = (series("semi_major_exact"), series("semi_minor_exact"), series("centre_pressure_exact"));
                let r2 = self.drop.map_or(1.0, |(x, _)| x.radius * x.radius);
                let max_rel = |s: &[f64], r: &[f64]| s.iter().zip(r).map(|(x, y)| ((x - y) / y).abs()).fold(0.0, f64::max);
                e.insert("semi_major_max_rel_err".into(), max_rel(&b, &be));
                e.insert("semi_minor_max_rel_err".into(), max_rel(&a, &ae));
                e.insert("area_max_rel_err".into(), a.iter().zip(&b).map(|(x, y)| (x * y / r2 - 1.0).abs()).fold(0.0, f64::max));
                let pc0 = pce[0].abs().max(f64::MIN_POSITIVE);
                let rms = (pc.iter().zip(&pce).map(|(x, y)| (x - y).powi(2)).sum::<f64>() / pc.len() as f64).sqrt();
                e.insert("centre_pressure_rms_rel_err".into(), rms / pc0);
                // The seed's check points (Monaghan 1994's quoted b), when a row lands on them.
                for (label, t_check) in [("0.8ms", 0.0008), ("3.8ms", 0.0038)] {
                    if let Some(i) = rows.iter().position(|r| (r[0] - t_check).abs() < 1e-9) {
                        e.insert(format!("semi_major_rel_err_at_{label}"), ((b[i] - be[i]) / be[i]).abs());
                    }
                }
                e.insert("semi_major_final_rel_err".into(), ((b[b.len() - 1] - be[be.len() - 1]) / be[be.len() - 1]).abs());
            }
            Case::Hydrostatic => {
                let (p, r) = (series("band_pressure"), series("band_pressure_ref"));
                let last = p.len() - 1;
                if r[last] > 0.0 {
                    e.insert("band_pressure_rel_err".into(), ((p[last] - r[last]) / r[last]).abs());
                    // Residual oscillation: the standard deviation over the last quarter.
                    let tail = &p[p.len() * 3 / 4..];
                    let mean = tail.iter().sum::<f64>() / tail.len() as f64;
                    let var = tail.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / tail.len() as f64;
                    e.insert("band_pressure_osc_rel".into(), var.sqrt() / r[last]);
                    // The mean over the same quarter: the level the oscillation rings about.
                    e.insert("band_pressure_tail_mean_rel_err".into(), ((mean - r[last]) / r[last]).abs());
                    // The swing (max - min) over the last fifth of the run (t = 8-10 s of a
                    // 10 s run), against rho0 g depth.
                    let fifth = &p[p.len() * 4 / 5..];
                    let (lo, hi) = fifth.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| (a.min(x), b.max(x)));
                    e.insert("band_pressure_tail_swing_rel".into(), (hi - lo) / r[last]);
                }
            }
            Case::DamBreak => {
                let data = self.dam.and_then(|d| d.data);
                let table = |x: &str, y: &str| -> Vec<(f64, f64)> { series(x).into_iter().zip(series(y)).collect() };
                if let Some(m) = data {
                    let diffs = compare(m.front, &table("T", "front_over_width"), (f64::NEG_INFINITY, f64::INFINITY));
                    if let Some(rms) = rms_difference(&diffs) {
                        e.insert("front_rms_err".into(), rms);
                        e.insert("front_max_rel_err".into(), diffs.iter().map(|(d, z)| (d / z).abs()).fold(0.0, f64::max));
                        e.insert("front_points_compared".into(), diffs.len() as f64);
                    }
                }
                if let Some(column) = data.and_then(|m| m.column) {
                    let rel: Vec<f64> = compare(column, &table("tau", "column_over_height"), COLUMN_HEIGHT_WINDOW)
                        .into_iter()
                        .map(|(d, h)| (d / h).abs())
                        .collect();
                    if !rel.is_empty() {
                        e.insert("column_height_mean_rel_err".into(), rel.iter().sum::<f64>() / rel.len() as f64);
                        e.insert("column_height_max_rel_err".into(), rel.iter().copied().fold(0.0, f64::max));
                        e.insert("column_height_points_compared".into(), rel.len() as f64);
                    }
                }
            }
            Case::Custom => {}
        }
        let noise = series("pressure_noise");
        let mean_noise = noise.iter().sum::<f64>() / noise.len() as f64;
        e.insert("pressure_noise_mean".into(), mean_noise);
        if self.pressure_scale > 0.0 {
            // In units of rho0 |g| H: the scale of the dam break's and the column's pressure.
            e.insert("pressure_noise_rel".into(), mean_noise / self.pressure_scale);
        }
        let min_p = series("min_interior_pressure").into_iter().fold(f64::INFINITY, f64::min);
        e.insert("min_interior_pressure".into(), min_p);
        if self.pressure_scale > 0.0 {
            e.insert("min_interior_pressure_rel".into(), min_p / self.pressure_scale);
        }
        let times: Vec<f64> = rows.iter().map(|r| r[0]).collect();
        for probe in &self.points.probes {
            if let Some(reference) = probe.reference {
                self.point_errors(&probe.name, point_reference(reference), &times, &series(&probe.name), &mut e);
            }
        }
        e
    }

    /// The references' own values of the measures that have one: each referenced point
    /// probe's `NAME_plateau` and `NAME_onset`, as [`Probes::errors`] compares them.
    pub fn reference_values(&self) -> BTreeMap<String, f64> {
        use crate::scene::reference::{first_crossing, mean_over, ONSET_LEVEL, PLATEAU_WINDOW};
        let mut out = BTreeMap::new();
        for probe in &self.points.probes {
            let Some(reference) = probe.reference else { continue };
            let curve = point_reference(reference);
            if let Some(v) = mean_over(curve, PLATEAU_WINDOW.0, PLATEAU_WINDOW.1) {
                out.insert(format!("{}_plateau", probe.name), v);
            }
            if let Some(v) = first_crossing(curve, ONSET_LEVEL) {
                out.insert(format!("{}_onset", probe.name), v);
            }
        }
        out
    }

    /// A point probe's errors against its measured curve (pairs (t sqrt(g/H),
    /// p / (rho0 g H))): `NAME_plateau` (the mean over `PLATEAU_WINDOW`, in rho0 g H)
    /// and its `_rel_err`, `NAME_onset` (the first t sqrt(g/H) reaching `ONSET_LEVEL`)
    /// and its `_rel_err`, and `NAME_rms_err`, the rms difference over the rows the
    /// curve covers (in rho0 g H).
    fn point_errors(&self, name: &str, curve: &[(f64, f64)], times: &[f64], values: &[f64], e: &mut BTreeMap<String, f64>) {
        use crate::scene::reference::{first_crossing, mean_over, ONSET_LEVEL, PLATEAU_WINDOW};
        if self.pressure_scale <= 0.0 || self.time_scale <= 0.0 {
            return;
        }
        let sim: Vec<(f64, f64)> = times.iter().zip(values).map(|(t, p)| (t / self.time_scale, p / self.pressure_scale)).collect();
        let (a, b) = PLATEAU_WINDOW;
        let window: Vec<f64> = sim.iter().filter(|(t, _)| *t >= a && *t <= b).map(|(_, p)| *p).collect();
        if let (false, Some(reference)) = (window.is_empty(), mean_over(curve, a, b)) {
            let plateau = window.iter().sum::<f64>() / window.len() as f64;
            e.insert(format!("{name}_plateau"), plateau);
            e.insert(format!("{name}_plateau_rel_err"), ((plateau - reference) / reference).abs());
        }
        if let (Some(onset), Some(reference)) = (first_crossing(&sim, ONSET_LEVEL), first_crossing(curve, ONSET_LEVEL)) {
            e.insert(format!("{name}_onset"), onset);
            e.insert(format!("{name}_onset_rel_err"), ((onset - reference) / reference).abs());
        }
        let diffs: Vec<f64> = sim.iter().filter_map(|&(t, p)| interpolate(curve, t).map(|r| p - r)).collect();
        if !diffs.is_empty() {
            e.insert(format!("{name}_rms_err"), (diffs.iter().map(|d| d * d).sum::<f64>() / diffs.len() as f64).sqrt());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn error_names_list_what_errors_reports() {
        // Rows of a fake Lobovsky run covering t sqrt(g/H) = 0..7: every listed name is
        // reported and nothing else.
        let scene = crate::scene::load("dam-break-lobovsky", &[]).unwrap();
        let probes = Probes::new(&scene, &SimParams::from_scene(&scene).unwrap());
        let width = probes.names().len();
        let rows: Vec<Vec<f64>> = (0..700)
            .map(|i| {
                let mut r = vec![i as f64 * 0.002];
                r.extend((0..width).map(|c| 1000.0 * (1.0 + c as f64) * (i as f64 / 700.0)));
                r
            })
            .collect();
        let errors = probes.errors(&rows);
        let listed: Vec<String> = probes.error_names().into_iter().map(|(n, _)| n).collect();
        let reported: Vec<String> = errors.keys().cloned().collect();
        let mut sorted = listed.clone();
        sorted.sort();
        assert_eq!(sorted, reported, "error_names and errors disagree");
        assert!(listed.contains(&"P1_plateau_rel_err".to_string()));
    }

    #[test]
    fn column_height_errors_score_the_window_only() {
        // A fake square-column run whose column stands 10 % above Martin & Moyce inside
        // tau = 0.56-3.06 and 50 % below outside it: the errors see the 10 % only.
        let scene = crate::scene::load("dam-break-square", &[]).unwrap();
        let probes = Probes::new(&scene, &SimParams::from_scene(&scene).unwrap());
        let names = probes.names();
        let (ci, ti) = (names.iter().position(|n| n == "column_over_height").unwrap(), names.iter().position(|n| n == "tau").unwrap());
        let table = crate::scene::reference::MARTIN_MOYCE_N2_1_COLUMN;
        let rows: Vec<Vec<f64>> = (0..=400)
            .map(|i| {
                let tau = i as f64 * 0.01;
                let h = interpolate(&table, tau).unwrap();
                let mut r = vec![0.0; names.len() + 1];
                r[1 + ti] = tau;
                r[1 + ci] = if (0.56..=3.06).contains(&tau) { 1.1 * h } else { 0.5 * h };
                r
            })
            .collect();
        let e = probes.errors(&rows);
        assert_eq!(e["column_height_points_compared"], 5.0);
        assert!((e["column_height_mean_rel_err"] - 0.1).abs() < 1e-9, "{}", e["column_height_mean_rel_err"]);
        assert!((e["column_height_max_rel_err"] - 0.1).abs() < 1e-9);
        // The n^2 = 2 dam break is scored on its own table (Table 6: 13 marks in the window).
        let tall = crate::scene::load("dam-break", &[]).unwrap();
        let tall = Probes::new(&tall, &SimParams::from_scene(&tall).unwrap());
        assert!(tall.error_names().iter().any(|(n, _)| n == "column_height_mean_rel_err"));
        // A column Martin & Moyce did not measure (n^2 = 1.5): no front errors either,
        // listed or reported.
        let odd = crate::scene::load("dam-break", &["fluid.0.max=[20.0, 30.0]".to_string()]).unwrap();
        let odd = Probes::new(&odd, &SimParams::from_scene(&odd).unwrap());
        assert!(odd.martin_moyce().is_none());
        assert!(!odd.error_names().iter().any(|(n, _)| n.starts_with("front")));
        let rows: Vec<Vec<f64>> = (0..50).map(|i| vec![i as f64 * 0.1; odd.names().len() + 1]).collect();
        assert!(!odd.errors(&rows).keys().any(|n| n.starts_with("front")));
    }

    #[test]
    fn every_builtin_column_is_reserved_from_point_probe_names() {
        for (name, _) in crate::scene::BUILTIN_SCENES {
            let scene = crate::scene::load(name, &[]).unwrap();
            let probes = Probes::new(&scene, &SimParams::from_scene(&scene).unwrap());
            for column in probes.builtin_names().into_iter().chain(probes.count_names()) {
                assert!(crate::scene::RESERVED_COLUMNS.contains(&column), "{name}: `{column}` is not in RESERVED_COLUMNS");
            }
        }
    }
}
