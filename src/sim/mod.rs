//! The CPU solver: weakly compressible SPH after Monaghan (1994), one file per pass.
//! Knows nothing of windows, wgpu or egui.
//!
//! One derivative evaluation ("eval") reads like the algorithm:
//! bin (counting sort, data reordered by cell) -> density pass (neighbour lists, eq 25
//! or eq 8, then the EOS) -> force pass (eq 32-34, walls, gravity, and XSPH fused in
//! because it reads the same neighbours); then `time_step` picks dt and `integrate`
//! advances. Passes a scene does not need are not run: no wall pass without a tank,
//! no gravity without g, no XSPH term when eps = 0.

pub mod bin;
pub mod boundary;
pub mod density_rate;
pub mod dynamic_boundary;
pub mod eos;
pub mod forces;
pub mod integrate;
pub mod kernel;
pub mod mls;
pub mod params;
pub mod setup;
pub mod time_step;
pub mod xsph;

use crate::scene::{DensityMode, Integrator, Scene, SceneError, TimeStepMode};
use crate::with_kernel;
use bin::{reorder, CellGrid, NeighbourList, PAR_MIN_LEN};
use boundary::WallSet;
use glam::Vec2;
pub use params::SimParams;
use rayon::prelude::*;
pub use time_step::{CflLimit, DtLimit};

/// Cells scanned on each side of a particle's cell (cells of support / GRID_REACH).
const GRID_REACH: u32 = 2;

/// What a neighbour loop reads of particle b, packed into 32 bytes (two per cache
/// line) so each pass streams one array instead of six.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
#[repr(C)]
pub struct NeighbourData {
    /// m
    pub pos: Vec2,
    /// m/s
    pub vel: Vec2,
    /// kg/m^2
    pub rho: f32,
    /// P / rho^2, m^4/(kg s^2) (precomputed: the momentum equation's per-particle term)
    pub p_over_rho2: f32,
    /// kg/m
    pub mass: f32,
    /// local sound speed, m/s
    pub sound_speed: f32,
}

/// Why a run stopped early. Each names the step and the simulated time.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    #[error("non-finite {field} of particle {particle} at step {step}, t = {time_secs:.6} s: the solution diverged (try a smaller or adaptive time step, or a larger B / c0)")]
    NonFinite { field: &'static str, particle: u32, step: u64, time_secs: f64 },
    #[error("the time step collapsed to {dt_secs:.3e} s at step {step}, t = {time_secs:.6} s (limit {limit:?})")]
    DtCollapsed { dt_secs: f64, limit: DtLimit, step: u64, time_secs: f64 },
    #[error("density {error:.3} from rest (|rho/rho0 - 1|) at particle {particle}, step {step}, t = {time_secs:.6} s, past the guard's {bound} (time.max_density_error): the flow is far more compressed than weakly compressible SPH allows (try a larger B / c0, a smaller or adaptive time step)")]
    DensityOutOfBounds { error: f32, bound: f32, particle: u32, step: u64, time_secs: f64 },
    #[error("{count} fluid particle(s) left the domain (first: particle {particle}) at step {step}, t = {time_secs:.6} s: through a wall, or the flow diverged (try a smaller or adaptive time step, a larger B / c0)")]
    Escaped { count: usize, particle: u32, step: u64, time_secs: f64 },
}

/// How an evaluation treats the state it reads.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Eval {
    /// The state as it is.
    Plain,
    /// The passes see v + secs a and rho + secs drho of the stored derivatives (the
    /// leapfrog predictor); the state is not changed.
    Predict(f32),
    /// After the density rate, commit rho += secs drho and let the forces see it
    /// (the symplectic Euler step).
    AdvanceDensity(f32),
}

/// What one step did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepInfo {
    /// The step taken, s.
    pub dt_secs: f64,
    /// The CFL limit C min(dt_f, dt_cv) at this step, s.
    pub cfl: CflLimit,
}

/// Fluid particle state, structure of arrays, in cell order after each bin.
#[derive(Debug, Clone, Default)]
pub struct Fluid {
    /// m
    pub pos: Vec<Vec2>,
    /// m/s
    pub vel: Vec<Vec2>,
    /// kg/m^2
    pub rho: Vec<f32>,
    /// kg/m
    pub mass: Vec<f32>,
    /// Index at generation, so outputs can be matched across reorders.
    pub id: Vec<u32>,
    /// Derivatives of the last eval: m/s^2, kg/(m^2 s), m/s.
    pub acc: Vec<Vec2>,
    pub drho: Vec<f32>,
    pub xsph: Vec<Vec2>,
    /// max_b |mu_ab| of the last eval, m/s.
    pub mu_max: Vec<f32>,
}

impl Fluid {
    pub fn len(&self) -> usize {
        self.pos.len()
    }
    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }
    /// Total mass, kg/m.
    pub fn total_mass(&self) -> f64 {
        self.mass.iter().map(|&m| m as f64).sum()
    }
    /// Total momentum, kg m/s per m.
    pub fn momentum(&self) -> glam::DVec2 {
        self.mass.iter().zip(&self.vel).map(|(&m, v)| v.as_dvec2() * m as f64).sum()
    }
    /// Copies `src` into `self`, reusing `self`'s buffers (no allocation once they
    /// are as long as `src`'s).
    fn copy_from(&mut self, src: &Fluid) {
        self.pos.clone_from(&src.pos);
        self.vel.clone_from(&src.vel);
        self.rho.clone_from(&src.rho);
        self.mass.clone_from(&src.mass);
        self.id.clone_from(&src.id);
        self.acc.clone_from(&src.acc);
        self.drho.clone_from(&src.drho);
        self.xsph.clone_from(&src.xsph);
        self.mu_max.clone_from(&src.mu_max);
    }
}

/// Everything a step reads of the step before, copied aside at the start of each
/// step so that a failed step puts it back (`Solver::step`: on error the state is the
/// one before the step). The buffers are kept between steps, so the normal path only
/// copies (about 52 bytes per fluid particle, and the walls' densities); a failure
/// swaps them in.
#[derive(Debug, Clone, Default)]
struct StepBackup {
    /// The fluid in its pre-step (previous bin's) order, with the stored derivatives
    /// the leapfrog's first kick reads.
    fluid: Fluid,
    /// Dynamic or mDBC walls: density, its rate (the leapfrog's wall kick) and pack.
    wall_rho: Vec<f32>,
    wall_drho: Vec<f32>,
    wall_pack: Vec<NeighbourData>,
    time_secs: f64,
    steps: u64,
    derivs_current: bool,
    last_cfl: Option<CflLimit>,
}

#[derive(Clone)]
pub struct Solver {
    pub params: SimParams,
    pub fluid: Fluid,
    pub walls: Option<WallSet>,
    /// Dynamic boundary particles, when the scene's walls are of that model.
    pub dynamic_walls: Option<dynamic_boundary::DynamicWalls>,
    /// Their part of each fluid particle's density sum (scratch).
    wall_terms: Vec<f32>,
    grid: CellGrid,
    /// What the density pass reads of each particle.
    pack: Vec<NeighbourData>,
    /// What the force pass reads: `pack` with the density it sees and the EOS terms.
    pack_forces: Vec<NeighbourData>,
    neighbours: NeighbourList,
    scratch_vec2: Vec<Vec2>,
    scratch_f32: Vec<f32>,
    scratch_u32: Vec<u32>,
    time_secs: f64,
    steps: u64,
    /// The stored derivatives belong to the current state (leapfrog reuses them).
    derivs_current: bool,
    last_cfl: Option<CflLimit>,
    /// The state before the step in progress, restored if it fails.
    backup: StepBackup,
}

impl Solver {
    pub fn new(scene: &Scene) -> Result<Self, SceneError> {
        let params = SimParams::from_scene(scene)?;
        let init = setup::fluid_particles(scene, &params);
        let wall_pos = setup::wall_particles(scene, &params);
        let mut solver = Self::from_parts(params, init.pos, init.vel, init.rho, init.mass, wall_pos);
        let (pos, mass, rho) = setup::dynamic_wall_particles(scene, &solver.params);
        if !pos.is_empty() {
            // The layers reach at most the support past the region: inside the grid's margin.
            let mut walls = dynamic_boundary::DynamicWalls::new(pos, mass, rho, &solver.grid);
            if let Some((lo, hi)) = solver.params.mdbc {
                walls.use_mdbc(|p| setup::mdbc_ghost(p, lo, hi, &scene.obstacle));
            }
            solver.dynamic_walls = Some(walls);
        }
        Ok(solver)
    }

    /// A solver from explicit particle arrays (tests and tools build states by hand).
    pub fn from_parts(params: SimParams, pos: Vec<Vec2>, vel: Vec<Vec2>, rho: Vec<f32>, mass: Vec<f32>, wall_pos: Vec<Vec2>) -> Self {
        let n = pos.len();
        assert!(vel.len() == n && rho.len() == n && mass.len() == n, "particle arrays differ in length");
        // Cells of half the support, a 5x5 scan (see bin.rs): fewer candidates per neighbour.
        let grid = CellGrid::with_reach(params.region_min, params.region_max, params.support(), GRID_REACH);
        let walls = (params.walls.is_some() && !wall_pos.is_empty()).then(|| WallSet::new(wall_pos, &grid));
        let fluid = Fluid {
            pos,
            vel,
            rho,
            mass,
            id: (0..n as u32).collect(),
            acc: vec![Vec2::ZERO; n],
            drho: vec![0.0; n],
            xsph: Vec::new(),
            mu_max: vec![0.0; n],
        };
        Self {
            params,
            fluid,
            walls,
            dynamic_walls: None,
            wall_terms: Vec::new(),
            grid,
            pack: Vec::new(),
            pack_forces: Vec::new(),
            neighbours: NeighbourList::default(),
            scratch_vec2: Vec::new(),
            scratch_f32: Vec::new(),
            scratch_u32: Vec::new(),
            time_secs: 0.0,
            steps: 0,
            derivs_current: false,
            last_cfl: None,
            backup: StepBackup::default(),
        }
    }

    pub fn time_secs(&self) -> f64 {
        self.time_secs
    }

    /// Takes a fluid state from outside (read back from the GPU solver, or a state
    /// saved earlier) as the state at `time_secs` s after `steps` steps. Particles are
    /// renumbered in the given order; the next step evaluates every derivative afresh.
    /// The dynamic walls' densities, where the scene has them, are the caller's to set.
    pub fn replace_state(&mut self, pos: Vec<Vec2>, vel: Vec<Vec2>, rho: Vec<f32>, mass: Vec<f32>, time_secs: f64, steps: u64) {
        let n = pos.len();
        assert!(vel.len() == n && rho.len() == n && mass.len() == n, "particle arrays differ in length");
        let f = &mut self.fluid;
        (f.pos, f.vel, f.rho, f.mass) = (pos, vel, rho, mass);
        f.id = (0..n as u32).collect();
        f.acc = vec![Vec2::ZERO; n];
        f.drho = vec![0.0; n];
        f.mu_max = vec![0.0; n];
        f.xsph.clear();
        (self.time_secs, self.steps) = (time_secs, steps);
        self.derivs_current = false;
        self.last_cfl = None;
    }
    pub fn steps(&self) -> u64 {
        self.steps
    }
    pub fn num_fluid(&self) -> usize {
        self.fluid.len()
    }
    pub fn num_walls(&self) -> usize {
        self.walls.as_ref().map_or(0, |w| w.pos.len()) + self.dynamic_walls.as_ref().map_or(0, |w| w.len())
    }
    pub fn grid(&self) -> &CellGrid {
        &self.grid
    }
    /// The CFL limit at the last step (None before the first).
    pub fn last_cfl(&self) -> Option<CflLimit> {
        self.last_cfl
    }

    /// Bin: counting sort by cell, then reorder every per-particle array.
    pub fn bin(&mut self) {
        self.grid.sort(&self.fluid.pos);
        let perm = &self.grid.perm;
        let f = &mut self.fluid;
        reorder(&mut f.pos, perm, &mut self.scratch_vec2);
        reorder(&mut f.vel, perm, &mut self.scratch_vec2);
        reorder(&mut f.acc, perm, &mut self.scratch_vec2);
        reorder(&mut f.rho, perm, &mut self.scratch_f32);
        reorder(&mut f.mass, perm, &mut self.scratch_f32);
        reorder(&mut f.drho, perm, &mut self.scratch_f32);
        reorder(&mut f.id, perm, &mut self.scratch_u32);
    }

    /// One derivative evaluation at the current positions; see [`Eval`].
    ///
    /// Two neighbour passes: the density pass (which also builds the neighbour
    /// lists, commits the symplectic-Euler density and evaluates the EOS) and the
    /// force pass (momentum equation with walls and gravity, XSPH fused in).
    pub fn eval(&mut self, mode: Eval) {
        let predict_secs = match mode {
            Eval::Predict(secs) => secs,
            _ => 0.0,
        };
        self.bin();
        let p = &self.params;
        let f = &mut self.fluid;
        let n = f.len();
        let continuity = p.density_mode == DensityMode::Continuity;
        // Pack what neighbours read.
        self.pack.resize(n, NeighbourData::default());
        self.pack.par_iter_mut().enumerate().with_min_len(PAR_MIN_LEN).for_each(|(i, d)| {
            let rho = if continuity { f.rho[i] + predict_secs * f.drho[i] } else { f.rho[i] };
            *d = NeighbourData {
                pos: f.pos[i],
                vel: f.vel[i] + f.acc[i] * predict_secs,
                rho,
                p_over_rho2: 0.0,
                mass: f.mass[i],
                sound_speed: 0.0,
            };
        });
        let grid = &self.grid;
        let dp = density_rate::DensityParams {
            summation: !continuity,
            // delta h c0 (Molteni & Colagrossi 2009)
            diffusion: p.density_diffusion * p.h * p.eos.c0,
            hydro: p.ddt_hydro(),
            eta2: p.eta2,
            advance_dt: match mode {
                Eval::AdvanceDensity(dt) if continuity => Some(dt),
                _ => None,
            },
            eos: p.eos,
        };
        self.pack_forces.resize(n, NeighbourData::default());
        with_kernel!(p.kernel, p.h, |k| {
            // Dynamic walls: their density (eq 25 from the fluid near them, or eq 8),
            // advanced like the fluid's, and their part of the fluid's density sum.
            self.wall_terms.clear();
            if let Some(w) = self.dynamic_walls.as_mut().filter(|w| w.is_mdbc()) {
                // mDBC: the walls' density from the fluid's at their ghost nodes.
                w.mdbc_density(k, grid, &self.pack, &p.eos);
                w.fluid_terms(k, &self.pack, !continuity, &mut self.wall_terms);
            } else if let Some(w) = self.dynamic_walls.as_mut() {
                w.pack(&p.eos, predict_secs);
                w.fluid_terms(k, &self.pack, !continuity, &mut self.wall_terms);
                if continuity {
                    w.density_rate(k, grid, &self.pack);
                    if let Eval::AdvanceDensity(dt) = mode {
                        w.advance_density(&p.eos, dt);
                    }
                } else {
                    w.summation(k, grid, &self.pack, &p.eos);
                }
            }
            density_rate::density_pass(
                k,
                grid,
                &f.pos,
                &self.pack,
                dp,
                &mut self.neighbours,
                &mut f.rho,
                &mut f.drho,
                &self.wall_terms,
                &mut self.pack_forces,
            );
            let fp = forces::ForceParams { alpha: p.alpha, beta: p.beta, h: p.h, eta2: p.eta2, gravity: p.gravity.unwrap_or(Vec2::ZERO) };
            let walls = match (&self.walls, &p.walls) {
                (Some(w), Some(lj)) => Some((w, lj)),
                _ => None,
            };
            f.mu_max.resize(n, 0.0);
            if p.xsph_eps > 0.0 {
                f.xsph.resize(n, Vec2::ZERO);
            } else {
                f.xsph.clear();
            }
            forces::forces(
                k,
                grid,
                &self.neighbours,
                &f.pos,
                &self.pack_forces,
                fp,
                walls,
                &mut f.acc,
                &mut f.mu_max,
                p.xsph_eps,
                &mut f.xsph,
            );
            if let Some(w) = self.dynamic_walls.as_ref() {
                // DualSPHysics' ViscoBoundFactor: the walls' share of the viscosity.
                let wall_fp =
                    forces::ForceParams { alpha: fp.alpha * p.wall_viscosity_factor, beta: fp.beta * p.wall_viscosity_factor, ..fp };
                w.add_forces(k, &self.pack_forces, wall_fp, &mut f.acc, &mut f.mu_max);
            }
        });
        self.derivs_current = true;
    }

    /// The CFL limit of the stored derivatives (and the first non-finite one).
    fn cfl_now(&self) -> CflLimit {
        let p = &self.params;
        let f = &self.fluid;
        time_step::cfl_limit(&f.acc, &f.drho, &f.mu_max, p.h, p.eos.c0, p.courant)
    }

    /// The blow-up guard on the current state: densities against
    /// `max_density_error`, positions against the region.
    fn guard(&self) -> Result<(), SimError> {
        let p = &self.params;
        let f = &self.fluid;
        let compression_only = p.density_mode == DensityMode::Summation;
        let scan =
            time_step::guard_scan(&f.pos, &f.rho, p.eos.rest_density, compression_only, p.max_density_error, (p.region_min, p.region_max));
        if let Some(i) = scan.over_bound {
            let e = f.rho[i] / p.eos.rest_density - 1.0;
            return Err(SimError::DensityOutOfBounds {
                error: if compression_only { e } else { e.abs() },
                bound: p.max_density_error,
                particle: f.id[i],
                step: self.steps,
                time_secs: self.time_secs,
            });
        }
        if let Some(i) = scan.first_escaped {
            return Err(SimError::Escaped { count: scan.escaped, particle: f.id[i], step: self.steps, time_secs: self.time_secs });
        }
        Ok(())
    }

    fn non_finite(&self, i: usize) -> SimError {
        let f = &self.fluid;
        let field = if !f.acc[i].is_finite() {
            "acceleration"
        } else if !f.drho[i].is_finite() {
            "density rate"
        } else {
            "viscous rate"
        };
        SimError::NonFinite { field, particle: f.id[i], step: self.steps, time_secs: self.time_secs }
    }

    /// Picks dt from the CFL limit of the stored derivatives (fixed mode: the fixed dt).
    fn choose_dt(&mut self, max_dt_secs: Option<f64>) -> Result<StepInfo, SimError> {
        let cfl = match (self.params.integrator, self.last_cfl) {
            (Integrator::SymplecticEuler, Some(cfl)) => cfl,
            _ => self.cfl_now(),
        };
        self.last_cfl = Some(cfl);
        if let Some(i) = cfl.non_finite {
            return Err(self.non_finite(i));
        }
        let p = &self.params;
        let mut dt = match p.time_step {
            TimeStepMode::Adaptive => cfl.dt,
            TimeStepMode::Fixed => p.fixed_dt.expect("validated: fixed mode has dt"),
        };
        if let Some(max) = max_dt_secs {
            dt = dt.min(max);
        }
        // A CFL step below 1e-6 of its start-of-run scale h / c0 means the flow has blown up.
        let floor = 1e-6 * (p.h / p.eos.c0) as f64;
        if p.time_step == TimeStepMode::Adaptive && cfl.dt < floor {
            return Err(SimError::DtCollapsed { dt_secs: cfl.dt, limit: cfl.limit, step: self.steps, time_secs: self.time_secs });
        }
        Ok(StepInfo { dt_secs: dt, cfl })
    }

    /// Advances one step, never past `max_dt_secs` when given (so output times are hit
    /// exactly). On error the state is the last good one, the one before this step, bit
    /// for bit: fluid arrays (in their order), stored derivatives, the walls' densities,
    /// time, step count and the CFL limit the next step starts from (as the GPU solver
    /// restores its batch's copy). The grid and neighbour lists are scratch, rebuilt by
    /// the next evaluation.
    pub fn step(&mut self, max_dt_secs: Option<f64>) -> Result<StepInfo, SimError> {
        self.save_backup();
        match self.advance(max_dt_secs) {
            Ok(info) => {
                self.time_secs += info.dt_secs;
                self.steps += 1;
                Ok(info)
            }
            Err(e) => {
                self.restore_backup();
                Err(e)
            }
        }
    }

    /// Copies what the step reads of the state before it into `backup`.
    fn save_backup(&mut self) {
        let b = &mut self.backup;
        b.fluid.copy_from(&self.fluid);
        match &self.dynamic_walls {
            Some(w) => {
                b.wall_rho.clone_from(&w.rho);
                b.wall_drho.clone_from(&w.drho);
                b.wall_pack.clone_from(&w.pack);
            }
            None => {
                b.wall_rho.clear();
                b.wall_drho.clear();
                b.wall_pack.clear();
            }
        }
        (b.time_secs, b.steps, b.derivs_current, b.last_cfl) = (self.time_secs, self.steps, self.derivs_current, self.last_cfl);
    }

    /// Puts the state saved by `save_backup` back (swaps: no copy).
    fn restore_backup(&mut self) {
        let b = &mut self.backup;
        std::mem::swap(&mut self.fluid, &mut b.fluid);
        if let Some(w) = self.dynamic_walls.as_mut() {
            std::mem::swap(&mut w.rho, &mut b.wall_rho);
            std::mem::swap(&mut w.drho, &mut b.wall_drho);
            std::mem::swap(&mut w.pack, &mut b.wall_pack);
        }
        (self.time_secs, self.steps, self.derivs_current, self.last_cfl) = (b.time_secs, b.steps, b.derivs_current, b.last_cfl);
    }

    /// One step of the scene's integrator; `step` commits its time or, on error,
    /// restores the state before it.
    fn advance(&mut self, max_dt_secs: Option<f64>) -> Result<StepInfo, SimError> {
        let info = match self.params.integrator {
            Integrator::SymplecticEuler => {
                // dt comes from the CFL limit of the previous step's forces (the first
                // step evaluates once to get it), because the density is advanced inside
                // the evaluation, before the forces that set the limit are known.
                if self.last_cfl.is_none() {
                    self.eval(Eval::Plain);
                }
                let info = self.choose_dt(max_dt_secs)?;
                let dt = info.dt_secs as f32;
                self.eval(Eval::AdvanceDensity(dt));
                let cfl = self.cfl_now();
                if let Some(i) = cfl.non_finite {
                    return Err(self.non_finite(i));
                }
                self.guard()?;
                self.last_cfl = Some(cfl);
                let f = &mut self.fluid;
                integrate::kick(&mut f.vel, &mut f.rho, &f.acc, &[], dt);
                integrate::drift(&mut f.pos, &f.vel, &f.xsph, dt);
                self.derivs_current = false;
                info
            }
            Integrator::Leapfrog => {
                if !self.derivs_current {
                    self.eval(Eval::Plain);
                }
                let info = self.choose_dt(max_dt_secs)?;
                let dt = info.dt_secs as f32;
                let half = 0.5 * dt;
                let continuity = self.params.density_mode == DensityMode::Continuity;
                {
                    let f = &mut self.fluid;
                    let drho: &[f32] = if continuity { &f.drho } else { &[] };
                    integrate::kick(&mut f.vel, &mut f.rho, &f.acc, drho, half);
                    if let (Some(w), true) = (self.dynamic_walls.as_mut(), continuity) {
                        w.kick_density(half);
                    }
                    integrate::drift(&mut f.pos, &f.vel, &f.xsph, dt);
                }
                // vel and rho hold the half-step values; the passes see v^n + dt a^n.
                self.eval(Eval::Predict(half));
                let cfl = self.cfl_now();
                if let Some(i) = cfl.non_finite {
                    return Err(self.non_finite(i));
                }
                self.guard()?;
                let f = &mut self.fluid;
                let drho: &[f32] = if continuity { &f.drho } else { &[] };
                integrate::kick(&mut f.vel, &mut f.rho, &f.acc, drho, half);
                if let (Some(w), true) = (self.dynamic_walls.as_mut(), continuity) {
                    w.kick_density(half);
                }
                info
            }
        };
        Ok(info)
    }
}
