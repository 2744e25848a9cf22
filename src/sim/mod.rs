//! The CPU solver: weakly compressible SPH after Monaghan (1994), one file per pass.
//! Knows nothing of windows, wgpu or egui.
//!
//! One derivative evaluation ("eval") reads like the algorithm:
//! bin (counting sort, data gathered by cell) -> density pass (neighbour lists, eq 25
//! or eq 8, then the EOS; the dynamic walls' density beside it) -> force pass (eq
//! 32-34, walls, gravity, and XSPH fused in because it reads the same neighbours);
//! then `time_step` picks dt and `integrate` advances. Passes a scene does not need
//! are not run: no wall pass without a tank, no gravity without g, no XSPH term when
//! eps = 0.
//!
//! A step is few parallel loops (four for the symplectic Euler step: the bin's cells,
//! its gather, the density pass, the force pass), run as one task on the thread pool:
//! whatever reads only a particle's own values rides in the loop that produces them.
//! The gather packs what the density pass reads; the force pass also reduces the CFL
//! limit and the blow-up guard and applies the step's kick and drift. A step
//! allocates nothing once its buffers are sized (tests/step_alloc.rs), and the state
//! a failed step restores is kept by swapping buffers, not copying them.

pub mod bin;
pub mod boundary;
pub mod density_rate;
pub mod dynamic_boundary;
pub mod eos;
pub mod flow;
pub mod forces;
pub mod integrate;
pub mod kernel;
pub mod mls;
pub mod params;
pub mod pointer;
pub mod riemann;
pub mod setup;
pub mod shifting;
pub mod tensile;
pub mod time_step;
pub mod xsph;

use crate::scene::{DensityMode, Integrator, Scene, SceneError, TimeStepMode};
use crate::with_kernel;
use bin::{CellGrid, NeighbourList, PAR_MIN_LEN};
use boundary::WallSet;
use dynamic_boundary::WallDensity;
use forces::{Finish, PassChecks};
use glam::Vec2;
pub use params::SimParams;
use rayon::prelude::*;
pub use time_step::{CflLimit, DtLimit};
use time_step::{GuardBounds, GuardScan};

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

/// The smallest step, in units of the acoustic time h / c0: an adaptive step below it
/// is a blow-up (`SimError::DtCollapsed`), and a fixed one is refused (scene::validate).
pub const DT_FLOOR: f64 = 1e-6;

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
}

/// Where the fluid of the step in progress is kept for a failure to put back.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
enum FluidBackup {
    /// No step in progress (an `eval` or `bin` called from outside keeps no copy).
    #[default]
    Idle,
    /// A step has begun and has not changed the fluid yet. The first pass that does
    /// (the bin, or the leapfrog's opening kick) reads the arrays from the backup's
    /// buffers, swapped in, and writes the fluid's: the old state stays there without
    /// a copy.
    Pending,
    /// `StepBackup::fluid` holds the fluid as the step found it.
    Saved,
}

/// Everything a step reads of the step before, kept aside so that a failed step puts
/// it back (`Solver::step`: on error the state is the one before the step). The fluid
/// is not copied: the step's first pass over it writes its results into other buffers
/// ([`FluidBackup`]), and a failure swaps them back. The walls' densities (about 8 bytes
/// per wall particle, and their pack) are copied. The buffers are kept between steps.
#[derive(Debug, Clone, Default)]
struct StepBackup {
    /// The fluid in its pre-step (previous bin's) order, with the stored derivatives
    /// the leapfrog's first kick reads; valid when `fluid_state` is `Saved`.
    fluid: Fluid,
    fluid_state: FluidBackup,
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
    grid: CellGrid,
    /// What the density pass reads of each particle.
    pack: Vec<NeighbourData>,
    /// What the force pass reads: `pack` with the density it sees and the EOS terms.
    pack_forces: Vec<NeighbourData>,
    /// `pack` with each velocity v + dv, dv the last evaluation's drift correction
    /// (XSPH, shifting) gathered into this one's order: what the continuity equation's
    /// velocity terms read, fluid and walls ([`transport_continuity`]). Empty where they
    /// read v.
    pack_transport: Vec<NeighbourData>,
    neighbours: NeighbourList,
    /// The arrays a bin outside a step's first gathers from (scratch, kept sized).
    bin_src: Fluid,
    /// The positions the symplectic Euler step's drift writes (scratch, swapped in).
    pos_next: Vec<Vec2>,
    /// The walls' push on each fluid particle (m/s^2) at the last force evaluation, in
    /// the fluid's order since: what the wall-face gauges read (`probe::point`). Empty
    /// without walls.
    pub wall_push: Vec<Vec2>,
    time_secs: f64,
    steps: u64,
    /// The stored derivatives belong to the current state (leapfrog reuses them).
    derivs_current: bool,
    last_cfl: Option<CflLimit>,
    /// The state before the step in progress, restored if it fails.
    backup: StepBackup,
    /// The id the next particle added (`add_fluid`) takes.
    next_id: u32,
}

/// Whether the continuity equation (eq 25) reads the transport velocity v~ = v + dv
/// (dv the drift correction: XSPH eq 40, particle shifting) instead of v, in every
/// pair: d rho_a/dt = sum_b m_b (v~_a - v~_b) . grad_a W_ab over fluid and wall
/// particles b, and the walls' own rate likewise (a wall's v~ is its v). The particles
/// move with v~ (x += dt (v + dv), eq 49), so the density then follows the kernel sum
/// of the positions as they move, as it does without a drift correction; with v alone
/// the fluid that drifts at the smoothed velocity compresses nothing: into a wall it
/// settles unresisted (the dam break's bottom layer crossed dx/2 from the wall particles
/// in the soak with XSPH 0.5, README "Pressure"), and beside its neighbours its
/// density strays from its spacing. On where the scene corrects the drift and advances
/// the density by eq 25; `density.transport_velocity = false` (the seed's method) reads
/// v. dv is the last evaluation's (this one's comes from its force pass, after the
/// density pass): one step behind, as the drift it describes (none yet at a run's first
/// evaluation, which reads v; `replace_state` clears it, and a switch from the GPU
/// solver hands the GPU's back, `GpuSolver::read_drift`).
pub fn transport_continuity(p: &SimParams) -> bool {
    p.transport_velocity && p.drift_corrected() && p.density_mode == DensityMode::Continuity
}

impl Solver {
    pub fn new(scene: &Scene) -> Result<Self, SceneError> {
        let params = SimParams::from_scene(scene)?;
        let init = setup::fluid_particles(scene, &params);
        if init.pos.is_empty() && scene.emitter.is_empty() {
            // The obstacles displace every particle of the blocks: a run of walls alone
            // would report zeros for every probe and pass.
            return Err(SceneError::Invalid {
                field: "fluid".into(),
                value: format!("{} block(s)", scene.fluid.len()),
                allowed: "must leave some fluid outside the obstacles: every particle of the blocks lies inside an obstacle (move the obstacles or the blocks, or add an [[emitter]])".into(),
            });
        }
        let wall_pos = setup::wall_particles(scene, &params);
        let mut solver = Self::from_parts(params, init.pos, init.vel, init.rho, init.mass, wall_pos);
        let setup::WallInit { pos, mass, rho, body } = setup::dynamic_wall_particles(scene, &solver.params);
        if !pos.is_empty() {
            // The layers reach at most the support past the region: inside the grid's margin.
            let mut walls = if scene.obstacle.is_empty() {
                dynamic_boundary::DynamicWalls::new(pos, mass, rho, &solver.grid)
            } else {
                let motion = scene
                    .obstacle
                    .iter()
                    .map(|o| dynamic_boundary::BodyMotion { motion: *o.motion(), end: scene.time.end, drive: None })
                    .collect();
                dynamic_boundary::DynamicWalls::with_bodies(pos, mass, rho, body, motion, &solver.grid)
            };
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
            grid,
            pack: Vec::new(),
            pack_forces: Vec::new(),
            pack_transport: Vec::new(),
            neighbours: NeighbourList::default(),
            bin_src: Fluid::default(),
            pos_next: Vec::new(),
            wall_push: Vec::new(),
            time_secs: 0.0,
            steps: 0,
            derivs_current: false,
            last_cfl: None,
            backup: StepBackup::default(),
            next_id: n as u32,
        }
    }

    pub fn time_secs(&self) -> f64 {
        self.time_secs
    }

    /// Takes a fluid state from outside (read back from the GPU solver, or a state
    /// saved earlier) as the state at `time_secs` s after `steps` steps. Particles are
    /// renumbered in the given order; the next step evaluates every derivative afresh.
    /// Moving obstacles are placed at `time_secs` (their densities left as they are);
    /// the dynamic walls' densities, where the scene has them, are the caller's to set
    /// after this.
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
        self.next_id = n as u32;
        self.place_walls(time_secs, false);
    }

    /// Puts moving obstacles where they stand at `t_secs` (`DynamicWalls::place`):
    /// before each evaluation, at the time of the positions it evaluates. With `carry`
    /// their densities follow their particles through the re-sort.
    fn place_walls(&mut self, t_secs: f64, carry: bool) {
        if let Some(w) = self.dynamic_walls.as_mut() {
            w.place(t_secs, carry);
        }
    }

    /// New parameters for the next step. A change to what the stored derivatives hold
    /// (the drift correction switched on or off, the shifting, the artificial
    /// pressure or the Riemann solver changed) makes the next step evaluate afresh, so the leapfrog's opening
    /// kick and drift never use a correction of the old settings.
    pub fn set_params(&mut self, params: SimParams) {
        let old = &self.params;
        if transport_continuity(old) != transport_continuity(&params) || old.drift_corrected() != params.drift_corrected() {
            // The continuity reads the last drift correction only where it was just
            // written under these settings: the next evaluation reads v.
            self.fluid.xsph.clear();
            self.derivs_current = false;
        }
        if old.shifting != params.shifting || old.tensile != params.tensile || old.riemann != params.riemann {
            self.derivs_current = false;
        }
        self.params = params;
    }

    /// Sets obstacle `k`'s drive (`DynamicWalls::set_drive`; the app's drag tool), or
    /// with None gives it back its scene motion; the walls are placed anew. The stored
    /// derivatives (the leapfrog's) saw the walls' old velocity: the next step
    /// evaluates afresh.
    pub fn drive_obstacle(&mut self, k: usize, drive: Option<dynamic_boundary::Drive>) {
        if let Some(w) = self.dynamic_walls.as_mut() {
            w.set_drive(k, drive);
        }
        self.place_walls(self.time_secs, true);
        self.derivs_current = false;
    }

    /// Obstacle `k`'s offset from its scene place now, m (0 without obstacles).
    pub fn obstacle_offset(&self, k: usize) -> Vec2 {
        self.dynamic_walls.as_ref().map_or(Vec2::ZERO, |w| w.body_offset(k, self.time_secs))
    }

    /// Adds fluid particles between steps (an emitter's row, `sim::flow`): positions
    /// m, velocities m/s, all at density `rho` kg/m^2 and mass `mass` kg/m, with new
    /// ids. The next step evaluates every derivative afresh.
    pub fn add_fluid(&mut self, pos: &[Vec2], vel: &[Vec2], rho: f32, mass: f32) {
        assert_eq!(pos.len(), vel.len(), "one velocity per position");
        let f = &mut self.fluid;
        let had_xsph = !f.xsph.is_empty();
        f.pos.extend_from_slice(pos);
        f.vel.extend_from_slice(vel);
        let n = f.pos.len();
        f.rho.resize(n, rho);
        f.mass.resize(n, mass);
        f.id.extend(self.next_id..self.next_id + pos.len() as u32);
        self.next_id += pos.len() as u32;
        f.acc.resize(n, Vec2::ZERO);
        f.drho.resize(n, 0.0);
        f.mu_max.resize(n, 0.0);
        if had_xsph {
            f.xsph.resize(n, Vec2::ZERO);
        }
        self.derivs_current = false;
    }

    /// Removes the fluid particles at positions where `remove` holds (a sink's sweep,
    /// `sim::flow`), between steps; returns how many and their mass, kg/m. The others
    /// keep their order and ids; the next step evaluates every derivative afresh.
    pub fn remove_fluid(&mut self, remove: impl Fn(Vec2) -> bool) -> (usize, f64) {
        let f = &mut self.fluid;
        let keep: Vec<bool> = f.pos.iter().map(|&p| !remove(p)).collect();
        let gone = keep.iter().filter(|k| !**k).count();
        if gone == 0 {
            return (0, 0.0);
        }
        let mass: f64 = f.mass.iter().zip(&keep).filter(|(_, k)| !**k).map(|(&m, _)| m as f64).sum();
        fn retain<T>(v: &mut Vec<T>, keep: &[bool]) {
            if v.len() == keep.len() {
                let mut k = keep.iter();
                v.retain(|_| *k.next().expect("one flag per particle"));
            }
        }
        retain(&mut f.pos, &keep);
        retain(&mut f.vel, &keep);
        retain(&mut f.rho, &keep);
        retain(&mut f.mass, &keep);
        retain(&mut f.id, &keep);
        retain(&mut f.acc, &keep);
        retain(&mut f.drho, &keep);
        retain(&mut f.mu_max, &keep);
        if f.xsph.len() == keep.len() {
            retain(&mut f.xsph, &keep);
        } else {
            f.xsph.clear();
        }
        self.derivs_current = false;
        (gone, mass)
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
        self.bin_and_pack(0.0);
    }

    /// Bin: counting sort by cell, then one parallel pass that gathers every
    /// per-particle array into the sorted order and packs what the density pass reads
    /// (with `predict_secs` as in [`Eval::Predict`]). The arrays are gathered from the
    /// buffers the fluid's are swapped with: the backup's, in a step that has not yet
    /// changed the fluid (so the state before the step stays there), else scratch.
    fn bin_and_pack(&mut self, predict_secs: f32) {
        self.grid.sort(&self.fluid.pos);
        let n = self.fluid.len();
        let saving = self.backup.fluid_state == FluidBackup::Pending;
        let src = if saving {
            self.backup.fluid_state = FluidBackup::Saved;
            &mut self.backup.fluid
        } else {
            &mut self.bin_src
        };
        let f = &mut self.fluid;
        std::mem::swap(&mut f.pos, &mut src.pos);
        std::mem::swap(&mut f.vel, &mut src.vel);
        std::mem::swap(&mut f.acc, &mut src.acc);
        std::mem::swap(&mut f.rho, &mut src.rho);
        std::mem::swap(&mut f.mass, &mut src.mass);
        std::mem::swap(&mut f.drho, &mut src.drho);
        std::mem::swap(&mut f.id, &mut src.id);
        if saving {
            // Not binned: the force pass of this evaluation writes them whole (the
            // previous correction is gathered into `pack_transport` below).
            std::mem::swap(&mut f.xsph, &mut src.xsph);
            std::mem::swap(&mut f.mu_max, &mut src.mu_max);
        }
        // The last evaluation's drift correction, in the order the state had (empty
        // before the first evaluation: no correction yet).
        let drift_old: &[Vec2] = if saving { &src.xsph } else { &f.xsph };
        if transport_continuity(&self.params) {
            self.pack_transport.resize(n, NeighbourData::default());
        } else {
            self.pack_transport.clear();
        }
        f.pos.resize(n, Vec2::ZERO);
        f.vel.resize(n, Vec2::ZERO);
        f.acc.resize(n, Vec2::ZERO);
        f.rho.resize(n, 0.0);
        f.mass.resize(n, 0.0);
        f.drho.resize(n, 0.0);
        f.id.resize(n, 0);
        self.pack.resize(n, NeighbourData::default());
        let continuity = self.params.density_mode == DensityMode::Continuity;
        // The Riemann solver's density term (R4) reads each neighbour's pressure.
        let eos = (continuity && self.params.riemann.is_some()).then_some(self.params.eos);
        let src = &*src;
        (
            f.pos.par_iter_mut(),
            f.vel.par_iter_mut(),
            f.acc.par_iter_mut(),
            f.rho.par_iter_mut(),
            f.mass.par_iter_mut(),
            f.drho.par_iter_mut(),
            f.id.par_iter_mut(),
            self.pack.par_iter_mut(),
            bin::optional(&mut self.pack_transport, n),
        )
            .into_par_iter()
            .zip(self.grid.perm.par_iter())
            .with_min_len(PAR_MIN_LEN)
            .for_each(|((pos, vel, acc, rho, mass, drho, id, pack, transport), &old)| {
                let o = old as usize;
                (*pos, *vel, *acc, *rho, *mass, *drho, *id) =
                    (src.pos[o], src.vel[o], src.acc[o], src.rho[o], src.mass[o], src.drho[o], src.id[o]);
                // What neighbours read (the predictor's v + secs a, rho + secs drho).
                let rho_seen = if continuity { *rho + predict_secs * *drho } else { *rho };
                *pack = NeighbourData {
                    pos: *pos,
                    vel: *vel + *acc * predict_secs,
                    rho: rho_seen,
                    // P / rho^2 (eq 35/36), read only by the Riemann solver's (R4).
                    p_over_rho2: eos.map_or(0.0, |e| e.pressure(rho_seen) / (rho_seen * rho_seen)),
                    mass: *mass,
                    sound_speed: 0.0,
                };
                if let Some(t) = transport {
                    let drift = drift_old.get(o).copied().unwrap_or(Vec2::ZERO);
                    *t = NeighbourData { vel: pack.vel + drift, ..*pack };
                }
            });
    }

    /// One derivative evaluation at the current positions; see [`Eval`].
    ///
    /// Two neighbour passes: the density pass (which also builds the neighbour
    /// lists, commits the symplectic-Euler density and evaluates the EOS; the dynamic
    /// walls' update runs beside it) and the force pass (momentum equation with walls
    /// and gravity, XSPH fused in).
    pub fn eval(&mut self, mode: Eval) {
        self.eval_with(mode, Finish::Store);
    }

    /// [`Solver::eval`], whose force pass also reduces the CFL limit and the guard's
    /// scan and ends with `finish` (the step's kick, or kick and drift). Four parallel
    /// loops: the bin's cells, its gather and pack, the density pass beside the walls'
    /// update, the force pass.
    fn eval_with(&mut self, mode: Eval, finish: Finish) -> PassChecks {
        let predict_secs = match mode {
            Eval::Predict(secs) => secs,
            _ => 0.0,
        };
        self.bin_and_pack(predict_secs);
        let continuity = self.params.density_mode == DensityMode::Continuity;
        let dp = self.density_params(mode, continuity);
        let wall_density = self.wall_density(mode, continuity, predict_secs);
        let drift = matches!(finish, Finish::KickDrift { .. });
        self.size_pass_outputs(drift);
        let bounds = self.guard_bounds();
        let checks = with_kernel!(self.params.kernel, self.params.h, |k| {
            self.density_and_walls_pass(k, dp, wall_density);
            self.force_pass(k, &bounds, finish, drift)
        });
        if drift {
            std::mem::swap(&mut self.fluid.pos, &mut self.pos_next);
        }
        self.derivs_current = true;
        checks
    }

    /// How this evaluation's density pass runs: summation or continuity, the density
    /// diffusion term, and whether it commits the symplectic-Euler density.
    #[inline]
    fn density_params(&self, mode: Eval, continuity: bool) -> density_rate::DensityParams {
        let p = &self.params;
        density_rate::DensityParams {
            summation: !continuity,
            free_surface: !continuity && p.free_surface_summation,
            summation_scale: p.summation_scale,
            // delta h c0 (Molteni & Colagrossi 2009)
            diffusion: p.density_diffusion * p.h * p.eos.c0,
            hydro: p.ddt_hydro(),
            eta2: p.eta2,
            advance_dt: match mode {
                Eval::AdvanceDensity(dt) if continuity => Some(dt),
                _ => None,
            },
            eos: p.eos,
            riemann: p.riemann,
        }
    }

    /// How the dynamic walls' update sets their density this evaluation.
    #[inline]
    fn wall_density(&self, mode: Eval, continuity: bool, predict_secs: f32) -> WallDensity {
        // Dynamic walls: their density (eq 25 from the fluid near them, or eq 8, or
        // mDBC's fit), advanced like the fluid's.
        match (self.dynamic_walls.as_ref().is_some_and(|w| w.is_mdbc()), continuity, mode) {
            (true, _, _) => WallDensity::Mdbc,
            (false, false, _) => WallDensity::Summation,
            (false, true, Eval::AdvanceDensity(dt)) => WallDensity::RateAdvance { dt },
            (false, true, _) => WallDensity::Rate { predict_secs },
        }
    }

    /// Sizes the arrays the two passes write to the fluid's current count (no
    /// allocation once sized); `drift`: the force pass also writes `pos_next`.
    #[inline]
    fn size_pass_outputs(&mut self, drift: bool) {
        let f = &mut self.fluid;
        let n = f.len();
        self.pack_forces.resize(n, NeighbourData::default());
        f.mu_max.resize(n, 0.0);
        if self.params.drift_corrected() {
            f.xsph.resize(n, Vec2::ZERO);
        } else {
            f.xsph.clear();
        }
        if drift {
            self.pos_next.resize(n, Vec2::ZERO);
        }
        if self.walls.is_some() || self.dynamic_walls.is_some() {
            self.wall_push.resize(n, Vec2::ZERO);
        }
    }

    /// What the blow-up guard scans the force pass's results against.
    #[inline]
    fn guard_bounds(&self) -> GuardBounds {
        let p = &self.params;
        GuardBounds {
            rest_density: p.eos.rest_density,
            floor_density: p.guard_floor_density(),
            bound: p.max_density_error,
            region: (p.region_min, p.region_max),
        }
    }

    /// The density pass (neighbour lists, density, EOS, into `pack_forces`) and,
    /// beside it in one parallel region, the dynamic walls' update.
    #[inline]
    fn density_and_walls_pass<K: kernel::Kernel>(&mut self, k: K, dp: density_rate::DensityParams, wall_density: WallDensity) {
        let p = &self.params;
        let f = &mut self.fluid;
        let grid = &self.grid;
        let pack = &self.pack;
        // What the continuity's velocity terms read, fluid and walls: the pack, or
        // its copy at the transport velocity v + dv.
        let moving = if self.pack_transport.is_empty() { pack } else { &self.pack_transport[..] };
        let (geometry, walls_state) = match self.dynamic_walls.as_mut() {
            Some(w) => {
                let (g, s) = w.split(grid);
                (Some(g), Some(s))
            }
            None => (None, None),
        };
        // The walls' update reads only the fluid's pack, the fluid's density pass
        // only the walls' fixed geometry: one parallel region for both.
        rayon::join(
            || {
                density_rate::density_pass(
                    k,
                    grid,
                    &f.pos,
                    pack,
                    dp,
                    &mut self.neighbours,
                    &mut f.rho,
                    &mut f.drho,
                    geometry.as_ref(),
                    moving,
                    &mut self.pack_forces,
                )
            },
            || {
                if let Some(s) = walls_state {
                    s.update(k, grid, pack, moving, &p.eos, wall_density);
                }
            },
        );
    }

    /// The force pass: momentum equation with walls and gravity, XSPH fused in, the
    /// CFL and guard reductions, and `finish` (`drift`: it writes `pos_next`).
    #[inline]
    fn force_pass<K: kernel::Kernel>(&mut self, k: K, bounds: &GuardBounds, finish: Finish, drift: bool) -> PassChecks {
        let p = &self.params;
        let f = &mut self.fluid;
        let grid = &self.grid;
        let fp = forces::ForceParams {
            alpha: p.alpha,
            beta: p.beta,
            h: p.h,
            eta2: p.eta2,
            gravity: p.gravity.unwrap_or(Vec2::ZERO),
            pointer: p.pointer,
            tensile: p.tensile,
            riemann: p.riemann,
        };
        let walls = forces::ForceWalls {
            lj: match (&self.walls, &p.walls) {
                (Some(w), Some(lj)) => Some(forces::LjWalls::new(w, lj, grid)),
                _ => None,
            },
            // DualSPHysics' ViscoBoundFactor: the walls' share of the viscosity.
            dynamic: self.dynamic_walls.as_ref().map(|w| {
                let wall_fp = forces::ForceParams {
                    alpha: fp.alpha * p.wall_viscosity_factor,
                    beta: fp.beta * p.wall_viscosity_factor,
                    riemann: fp.riemann.map(riemann::Riemann::for_walls),
                    ..fp
                };
                (w.geometry(grid), &w.pack[..], wall_fp)
            }),
        };
        let out = forces::ForceOut {
            acc: &mut f.acc,
            mu_max: &mut f.mu_max,
            xsph: &mut f.xsph,
            vel: &mut f.vel,
            rho: &mut f.rho,
            pos_next: if drift { &mut self.pos_next } else { &mut [] },
            wall_push: &mut self.wall_push,
        };
        let drift = forces::DriftCorrection { xsph_eps: p.xsph_eps, shifting: p.shifting };
        forces::forces(k, grid, &self.neighbours, &f.pos, &self.pack_forces, &f.drho, fp, walls, drift, bounds, finish, out)
    }

    /// The CFL limit of the stored derivatives (and the first non-finite one).
    fn cfl_now(&self) -> CflLimit {
        let p = &self.params;
        let f = &self.fluid;
        time_step::cfl_limit(&f.acc, &f.drho, &f.mu_max, p.h, p.eos.c0, p.courant)
    }

    /// The CFL limit of a force pass's reduction.
    fn cfl_of(&self, checks: &PassChecks) -> CflLimit {
        let p = &self.params;
        checks.cfl.finish(p.h, p.eos.c0, p.courant)
    }

    /// The blow-up guard's verdict on a scan of the state (`PassChecks::guard`):
    /// densities against `max_density_error`, positions against the region.
    fn guard(&self, scan: &GuardScan) -> Result<(), SimError> {
        let p = &self.params;
        let f = &self.fluid;
        if let Some(i) = scan.over_bound {
            return Err(SimError::DensityOutOfBounds {
                error: time_step::density_error(scan.over_bound_rho, p.eos.rest_density, p.guard_floor_density()),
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

    /// Picks dt from the CFL limit `cfl` of the stored derivatives (fixed mode: the fixed dt).
    fn choose_dt(&mut self, cfl: CflLimit, max_dt_secs: Option<f64>) -> Result<StepInfo, SimError> {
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
        // A CFL step below DT_FLOOR of its start-of-run scale h / c0 means the flow has blown up.
        let floor = DT_FLOOR * (p.h / p.eos.c0) as f64;
        if p.time_step == TimeStepMode::Adaptive && cfl.dt < floor {
            return Err(SimError::DtCollapsed { dt_secs: cfl.dt, limit: cfl.limit, step: self.steps, time_secs: self.time_secs });
        }
        Ok(StepInfo { dt_secs: dt, cfl })
    }

    /// The checks after an evaluation: every derivative finite, then the guard.
    /// Returns the derivatives' CFL limit.
    fn check(&self, checks: &PassChecks) -> Result<CflLimit, SimError> {
        let cfl = self.cfl_of(checks);
        if let Some(i) = cfl.non_finite {
            return Err(self.non_finite(i));
        }
        self.guard(&checks.guard)?;
        Ok(cfl)
    }

    /// Advances one step, never past `max_dt_secs` when given (so output times are hit
    /// exactly). On error the state is the last good one, the one before this step, bit
    /// for bit: fluid arrays (in their order), stored derivatives, the walls' densities,
    /// time, step count and the CFL limit the next step starts from (as the GPU solver
    /// restores its batch's copy). The grid and neighbour lists are scratch, rebuilt by
    /// the next evaluation.
    ///
    /// The step runs on the thread pool as one task (`rayon::scope`), so its parallel
    /// loops are forked from a worker instead of each being sent to the pool from the
    /// calling thread, which would sleep and wake once per loop.
    pub fn step(&mut self, max_dt_secs: Option<f64>) -> Result<StepInfo, SimError> {
        self.save_backup();
        let result = rayon::scope(|_| self.advance(max_dt_secs));
        let state = std::mem::take(&mut self.backup.fluid_state);
        match result {
            Ok(info) => {
                self.time_secs += info.dt_secs;
                self.steps += 1;
                // The state is at the new time; so are the walls (probes and the picture
                // read them).
                self.place_walls(self.time_secs, true);
                Ok(info)
            }
            Err(e) => {
                self.restore_backup(state == FluidBackup::Saved);
                // The walls' densities are back in the order of the step's start, where
                // the walls stood when it began (the leapfrog's had gone on to t + dt).
                self.place_walls(self.time_secs, false);
                Err(e)
            }
        }
    }

    /// Copies what the step reads of the walls' state before it into `backup`; the
    /// fluid's is kept by the step's first pass over it ([`FluidBackup::Pending`]).
    fn save_backup(&mut self) {
        let b = &mut self.backup;
        b.fluid_state = FluidBackup::Pending;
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

    /// Puts the state saved by `save_backup` back (swaps: no copy). Without
    /// `fluid_saved` the step failed before it changed the fluid.
    fn restore_backup(&mut self, fluid_saved: bool) {
        let b = &mut self.backup;
        if fluid_saved {
            std::mem::swap(&mut self.fluid, &mut b.fluid);
        }
        if let Some(w) = self.dynamic_walls.as_mut() {
            std::mem::swap(&mut w.rho, &mut b.wall_rho);
            std::mem::swap(&mut w.drho, &mut b.wall_drho);
            std::mem::swap(&mut w.pack, &mut b.wall_pack);
        }
        (self.time_secs, self.steps, self.derivs_current, self.last_cfl) = (b.time_secs, b.steps, b.derivs_current, b.last_cfl);
    }

    /// The leapfrog's opening half kick and drift, v += dt/2 a, rho += dt/2 drho (with
    /// `density`), r += dt (v + xsph), in one pass that also keeps the state before it:
    /// the fluid's arrays are swapped into the backup (where none is pending, into
    /// scratch) and the new state is written from them.
    fn open_kick_drift(&mut self, half: f32, dt: f32, density: bool) {
        let saving = self.backup.fluid_state == FluidBackup::Pending;
        let src = if saving {
            self.backup.fluid_state = FluidBackup::Saved;
            &mut self.backup.fluid
        } else {
            &mut self.bin_src
        };
        let f = &mut self.fluid;
        std::mem::swap(f, src);
        let n = src.len();
        f.pos.resize(n, Vec2::ZERO);
        f.vel.resize(n, Vec2::ZERO);
        f.rho.resize(n, 0.0);
        f.mass.resize(n, 0.0);
        f.id.resize(n, 0);
        f.acc.resize(n, Vec2::ZERO);
        f.drho.resize(n, 0.0);
        f.mu_max.resize(n, 0.0);
        f.xsph.resize(src.xsph.len(), Vec2::ZERO);
        let src = &*src;
        (
            f.pos.par_iter_mut(),
            f.vel.par_iter_mut(),
            f.rho.par_iter_mut(),
            f.mass.par_iter_mut(),
            f.id.par_iter_mut(),
            f.acc.par_iter_mut(),
            f.drho.par_iter_mut(),
            f.mu_max.par_iter_mut(),
            bin::optional(&mut f.xsph, n),
        )
            .into_par_iter()
            .enumerate()
            .with_min_len(PAR_MIN_LEN)
            .for_each(|(i, (pos, vel, rho, mass, id, acc, drho, mu_max, xsph))| {
                (*mass, *id, *acc, *drho, *mu_max) = (src.mass[i], src.id[i], src.acc[i], src.drho[i], src.mu_max[i]);
                // As integrate::kick and integrate::drift.
                *vel = src.vel[i];
                *vel += *acc * half;
                *rho = src.rho[i];
                if density {
                    *rho += *drho * half;
                }
                *pos = src.pos[i];
                match xsph {
                    Some(x) => {
                        *x = src.xsph[i];
                        *pos += (*vel + *x) * dt;
                    }
                    None => *pos += *vel * dt,
                }
            });
    }

    /// One step of the scene's integrator; `step` commits its time or, on error,
    /// restores the state before it.
    fn advance(&mut self, max_dt_secs: Option<f64>) -> Result<StepInfo, SimError> {
        self.place_walls(self.time_secs, true);
        let info = match self.params.integrator {
            Integrator::SymplecticEuler => {
                // dt comes from the CFL limit of the previous step's forces (the first
                // step evaluates once to get it), because the density is advanced inside
                // the evaluation, before the forces that set the limit are known.
                let cfl = match self.last_cfl {
                    Some(cfl) => cfl,
                    None => {
                        let checks = self.eval_with(Eval::Plain, Finish::Store);
                        self.cfl_of(&checks)
                    }
                };
                let info = self.choose_dt(cfl, max_dt_secs)?;
                let dt = info.dt_secs as f32;
                // The density advance, the forces, then v += dt a and r += dt (v + xsph)
                // in the force pass (the checks read the state before the kick).
                let checks = self.eval_with(Eval::AdvanceDensity(dt), Finish::KickDrift { dt });
                self.last_cfl = Some(self.check(&checks)?);
                self.derivs_current = false;
                info
            }
            Integrator::Leapfrog => {
                if !self.derivs_current {
                    self.eval_with(Eval::Plain, Finish::Store);
                }
                let info = self.choose_dt(self.cfl_now(), max_dt_secs)?;
                let dt = info.dt_secs as f32;
                let half = 0.5 * dt;
                let continuity = self.params.density_mode == DensityMode::Continuity;
                self.open_kick_drift(half, dt, continuity);
                if let (Some(w), true) = (self.dynamic_walls.as_mut(), continuity) {
                    w.kick_density(half);
                }
                // The drift put the fluid at t + dt: the walls go there too.
                self.place_walls(self.time_secs + info.dt_secs, true);
                // vel and rho hold the half-step values; the passes see v^n + dt a^n,
                // and the force pass ends with the closing half kick.
                let checks = self.eval_with(Eval::Predict(half), Finish::Kick { dt: half, density: continuity });
                self.check(&checks)?;
                if let (Some(w), true) = (self.dynamic_walls.as_mut(), continuity) {
                    w.kick_density(half);
                }
                info
            }
        };
        Ok(info)
    }
}
