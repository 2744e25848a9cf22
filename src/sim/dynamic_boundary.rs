//! Dynamic boundary particles (Crespo, Gomez-Gesteira & Dalrymple 2007; the
//! DualSPHysics default), the second wall model beside Monaghan's repulsive particles
//! (docs/physics.md "Boundaries"). Wall particles fill layers as thick as the kernel
//! support, stay fixed, and evolve their density by the continuity equation (eq 25)
//! from the fluid moving near them; their EOS pressure then pushes the fluid back
//! through the ordinary momentum equation (eq 32). Unlike the repulsive line, they
//! complete the kernel support of fluid near a wall, so pressures there are not
//! biased by a truncated kernel.

use super::bin::{CellGrid, PAR_MIN_LEN};
use super::eos::Eos;
use super::forces::{momentum_pair, ForceParams};
use super::kernel::Kernel;
use super::mls::MlsSums;
use super::setup::TANK_BODY;
use super::shifting::Concentration;
use super::NeighbourData;
use crate::scene::obstacle::Motion;
use glam::Vec2;
use rayon::prelude::*;

#[derive(Debug, Clone)]
pub struct DynamicWalls {
    /// Positions now, sorted by cell of `grid`, m.
    pub pos: Vec<Vec2>,
    /// Velocities now (0 but on a moving obstacle), m/s.
    pub vel: Vec<Vec2>,
    /// kg/m
    pub mass: Vec<f32>,
    /// kg/m^2, evolved by eq 25.
    pub rho: Vec<f32>,
    /// kg/(m^2 s)
    pub drho: Vec<f32>,
    pub grid: CellGrid,
    /// What fluid particles read of walls (their velocity included).
    pub pack: Vec<NeighbourData>,
    /// mDBC: each wall particle's ghost node, its mirror image across the tank's
    /// face (through the corner for corner particles), m; empty for plain DBC.
    pub ghost: Vec<Vec2>,
    /// Per cell of `grid`: whether any wall particle lies in the cells its scan covers.
    /// Most fluid particles are far from every wall and skip the walls on this lookup.
    near: Vec<bool>,
    /// The obstacles' rigid motion (None: a scene without obstacles; its walls never move).
    bodies: Option<Bodies>,
}

/// The obstacles of a scene as rigid bodies of wall particles: each
/// particle's place at t = 0 in generation order ("rest order"), the body it belongs
/// to, and each body's motion. [`DynamicWalls::place`] puts every particle at its
/// body's offset for a time and re-sorts the walls by cell from the rest order, so the
/// order at a time depends on that time alone (a failed step's densities, saved in
/// that order, go back in place).
#[derive(Debug, Clone)]
struct Bodies {
    rest_pos: Vec<Vec2>,
    rest_mass: Vec<f32>,
    /// mDBC ghost nodes at rest (empty for plain DBC).
    rest_ghost: Vec<Vec2>,
    /// Per particle: its obstacle, or `setup::TANK_BODY`.
    body: Vec<u32>,
    /// Per obstacle.
    motion: Vec<BodyMotion>,
    /// Per sorted slot: the rest index of the particle there.
    rest_index: Vec<u32>,
    /// The time the walls stand at (None: to be placed).
    placed_at: Option<f64>,
    /// Scratch: positions in rest order, densities carried through rest order.
    scratch_pos: Vec<Vec2>,
    scratch: Vec<f32>,
}

/// One obstacle's motion: its scene motion, or a drive that overrides it (the app's
/// drag tool: from `since`, offset + velocity (t - since)).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyMotion {
    pub motion: Motion,
    /// The scene's time.end, s: a linear motion's stop where it names none.
    pub end: f64,
    pub drive: Option<Drive>,
}

/// A body moved by hand: from `since` (s) its offset is `offset` (m) + `velocity` (m/s)
/// x the time since, for `duration` s, then it stands (at `offset` before `since`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Drive {
    pub since: f64,
    pub offset: Vec2,
    pub velocity: Vec2,
    pub duration: f64,
}

impl Drive {
    /// A body standing at `offset` from `since`.
    pub fn standing(since: f64, offset: Vec2) -> Self {
        Drive { since, offset, velocity: Vec2::ZERO, duration: 0.0 }
    }
}

impl BodyMotion {
    /// The offset from the body's place at t = 0, m.
    pub fn offset(&self, t: f64) -> Vec2 {
        match self.drive {
            Some(d) => d.offset + d.velocity * (t - d.since).clamp(0.0, d.duration) as f32,
            None => self.motion.offset(t, self.end),
        }
    }

    /// The body's velocity, m/s.
    pub fn velocity(&self, t: f64) -> Vec2 {
        match self.drive {
            Some(d) if t >= d.since && t < d.since + d.duration => d.velocity,
            Some(_) => Vec2::ZERO,
            None => self.motion.velocity(t, self.end),
        }
    }

    /// Whether its offset changes with time.
    pub fn moves(&self) -> bool {
        match self.drive {
            Some(d) => d.velocity != Vec2::ZERO && d.duration > 0.0,
            None => !self.motion.is_fixed(),
        }
    }
}

/// How an evaluation updates the walls' density, beside the fluid's density pass
/// (`Solver::eval`); each ends with the pack the force pass reads.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum WallDensity {
    /// Eq 25 from the fluid into `drho`; the pack sees rho + predict_secs drho of the
    /// rate from before (the leapfrog predictor; 0 for a plain evaluation).
    Rate { predict_secs: f32 },
    /// Eq 25, then rho += dt drho, packed (the symplectic Euler density advance).
    RateAdvance { dt: f32 },
    /// Eq 8 over the fluid and the walls (`drho` = 0).
    Summation,
    /// mDBC's fit at the ghost nodes (`drho` = 0).
    Mdbc,
}

/// The walls' fixed arrays: what the fluid's density and force passes read of them.
#[derive(Clone, Copy)]
pub struct WallGeometry<'a> {
    pub pos: &'a [Vec2],
    /// m/s (0 but on a moving obstacle)
    pub vel: &'a [Vec2],
    pub mass: &'a [f32],
    pub grid: &'a CellGrid,
    near: &'a [bool],
    /// The walls' grid has the fluid grid's cells (`DynamicWalls::new` clones it), so a
    /// fluid particle's cell, known from the bin, is its cell of the walls' grid.
    same_cells: bool,
}

/// The walls' evolving arrays, borrowed for their update while the fluid's density pass
/// reads the geometry (`DynamicWalls::split`).
pub struct WallState<'a> {
    geometry: WallGeometry<'a>,
    ghost: &'a [Vec2],
    rho: &'a mut [f32],
    drho: &'a mut [f32],
    pack: &'a mut [NeighbourData],
}

/// What fluid particles read of wall particle at `pos` (m) moving at `vel` (m/s; 0 but
/// on a moving obstacle) of mass `mass` (kg/m) and density rho + predict_secs drho
/// (kg/m^2): its velocity, the EOS terms. Wall pressure is
/// floored at 0: a wall particle never pulls fluid onto itself. (DualSPHysics instead
/// clamps the stored wall density at rho0 each step, "to prevent absorption of fluid
/// particles by boundaries"; measured here on the dam breaks and the column it was no
/// better: docs/pressure.md, "Wall density floor".)
#[inline(always)]
fn pack_entry(eos: &Eos, pos: Vec2, vel: Vec2, mass: f32, rho: f32, drho: f32, predict_secs: f32) -> NeighbourData {
    let r = rho + predict_secs * drho;
    let p = eos.pressure(r).max(0.0);
    NeighbourData { pos, vel, rho: r, p_over_rho2: p / (r * r), mass, sound_speed: eos.sound_speed(r) }
}

impl DynamicWalls {
    pub fn new(pos: Vec<Vec2>, mass: Vec<f32>, rho: Vec<f32>, grid_template: &CellGrid) -> Self {
        let mut grid = grid_template.clone();
        grid.sort(&pos);
        let perm = grid.perm.clone();
        let pos: Vec<Vec2> = perm.iter().map(|&o| pos[o as usize]).collect();
        let mass = perm.iter().map(|&o| mass[o as usize]).collect();
        let rho: Vec<f32> = perm.iter().map(|&o| rho[o as usize]).collect();
        let n = pos.len();
        let near = grid.occupied_scans();
        Self { pos, vel: vec![Vec2::ZERO; n], mass, rho, drho: vec![0.0; n], grid, pack: Vec::new(), ghost: Vec::new(), near, bodies: None }
    }

    /// Walls with obstacles as rigid bodies: `pos`, `mass`, `rho` and `body` (each
    /// particle's obstacle or `setup::TANK_BODY`) in generation order, `motion` per
    /// obstacle. Placed at t = 0.
    pub fn with_bodies(
        pos: Vec<Vec2>,
        mass: Vec<f32>,
        rho: Vec<f32>,
        body: Vec<u32>,
        motion: Vec<BodyMotion>,
        grid_template: &CellGrid,
    ) -> Self {
        let mut walls = Self::new(pos.clone(), mass.clone(), rho, grid_template);
        let n = pos.len();
        walls.bodies = Some(Bodies {
            rest_pos: pos,
            rest_mass: mass,
            rest_ghost: Vec::new(),
            body,
            motion,
            rest_index: walls.grid.perm.clone(),
            placed_at: None,
            scratch_pos: Vec::with_capacity(n),
            scratch: Vec::with_capacity(n),
        });
        // At t = 0 a body may already move (an oscillation starts at full speed).
        walls.place(0.0, true);
        walls
    }

    /// Switches the walls to mDBC with each wall particle's ghost node `ghost_of(r_w)`:
    /// its mirror across the nearest boundary (`setup::mdbc_ghost`: for a tank wall
    /// 2 clamp(r_w, min, max) - r_w, across the nearest face or through the corner
    /// behind a corner; for an obstacle's, across its surface; English et al. 2022,
    /// section 2.3). Taken at the bodies' places at t = 0; a ghost moves with its body.
    pub fn use_mdbc(&mut self, ghost_of: impl Fn(Vec2) -> Vec2) {
        if let Some(b) = self.bodies.as_mut() {
            b.rest_ghost = b.rest_pos.iter().map(|&p| ghost_of(p)).collect();
            b.placed_at = None;
            self.ghost = vec![Vec2::ZERO; self.pos.len()];
            self.place(0.0, true);
        } else {
            self.ghost = self.pos.iter().map(|&p| ghost_of(p)).collect();
        }
    }

    /// The obstacles' motions (empty without obstacles).
    pub fn body_motions(&self) -> &[BodyMotion] {
        self.bodies.as_ref().map_or(&[], |b| &b.motion)
    }

    /// Obstacle `k`'s offset from its scene place at `t` s, m (0 for no such obstacle).
    pub fn body_offset(&self, k: usize, t: f64) -> Vec2 {
        self.body_motions().get(k).map_or(Vec2::ZERO, |m| m.offset(t))
    }

    /// Sets obstacle `k`'s drive (None: back to its scene motion); the walls are
    /// placed again at the next [`DynamicWalls::place`].
    pub fn set_drive(&mut self, k: usize, drive: Option<Drive>) {
        if let Some(m) = self.bodies.as_mut().and_then(|b| {
            b.placed_at = None;
            b.motion.get_mut(k)
        }) {
            m.drive = drive;
        }
    }

    /// Whether any wall particle moves with time.
    pub fn moving(&self) -> bool {
        self.bodies.as_ref().is_some_and(|b| b.motion.iter().any(BodyMotion::moves))
    }

    /// Puts every obstacle's particles where their body stands at `t` (s), with its
    /// velocity, and re-sorts the walls by cell, the mDBC ghost nodes moved along.
    /// With `carry` the densities and their rates follow their particles; without,
    /// they are taken to be in `t`'s order already (a restored backup). Does nothing
    /// where nothing moves and the walls stand placed.
    pub fn place(&mut self, t: f64, carry: bool) {
        let moving = self.moving();
        let Some(b) = self.bodies.as_mut() else { return };
        if b.placed_at == Some(t) || (!moving && b.placed_at.is_some()) {
            return;
        }
        let offset = |b: &Bodies, r: usize| match b.body[r] {
            TANK_BODY => (Vec2::ZERO, Vec2::ZERO),
            k => (b.motion[k as usize].offset(t), b.motion[k as usize].velocity(t)),
        };
        let mut scratch_pos = std::mem::take(&mut b.scratch_pos);
        scratch_pos.clear();
        scratch_pos.extend((0..b.rest_pos.len()).map(|r| b.rest_pos[r] + offset(b, r).0));
        self.grid.sort(&scratch_pos);
        let perm = &self.grid.perm;
        if carry {
            for v in [&mut self.rho, &mut self.drho] {
                b.scratch.resize(v.len(), 0.0);
                for (i, &r) in b.rest_index.iter().enumerate() {
                    b.scratch[r as usize] = v[i];
                }
                for (i, &r) in perm.iter().enumerate() {
                    v[i] = b.scratch[r as usize];
                }
            }
        }
        let mdbc = !b.rest_ghost.is_empty();
        for (i, &r) in perm.iter().enumerate() {
            let r = r as usize;
            let (d, v) = offset(b, r);
            self.pos[i] = scratch_pos[r];
            self.vel[i] = v;
            self.mass[i] = b.rest_mass[r];
            if mdbc {
                self.ghost[i] = b.rest_ghost[r] + d;
            }
        }
        b.rest_index.clone_from(perm);
        b.scratch_pos = scratch_pos;
        b.placed_at = Some(t);
        self.grid.occupied_scans_into(&mut self.near);
    }

    /// The densities and their rates in generation order (a state to save; the sorted
    /// order changes as obstacles move).
    pub fn densities(&self) -> (Vec<f32>, Vec<f32>) {
        match &self.bodies {
            Some(b) => {
                let (mut rho, mut drho) = (vec![0.0; self.len()], vec![0.0; self.len()]);
                for (i, &r) in b.rest_index.iter().enumerate() {
                    (rho[r as usize], drho[r as usize]) = (self.rho[i], self.drho[i]);
                }
                (rho, drho)
            }
            None => (self.rho.clone(), self.drho.clone()),
        }
    }

    /// Sets the densities and rates from [`DynamicWalls::densities`]' order.
    pub fn set_densities(&mut self, rho: &[f32], drho: &[f32]) {
        match &self.bodies {
            Some(b) => {
                for (i, &r) in b.rest_index.iter().enumerate() {
                    (self.rho[i], self.drho[i]) = (rho[r as usize], drho[r as usize]);
                }
            }
            None => {
                self.rho.copy_from_slice(rho);
                self.drho.copy_from_slice(drho);
            }
        }
    }

    pub fn is_mdbc(&self) -> bool {
        !self.ghost.is_empty()
    }

    pub fn len(&self) -> usize {
        self.pos.len()
    }

    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }

    /// The fixed arrays, for a fluid binned in `fluid_grid`.
    pub fn geometry(&self, fluid_grid: &CellGrid) -> WallGeometry<'_> {
        WallGeometry::of(&self.pos, &self.vel, &self.mass, &self.grid, &self.near, fluid_grid)
    }

    /// The fixed arrays to read and the evolving ones to update, at once (the walls'
    /// update runs beside the fluid's density pass, which reads the geometry).
    pub fn split(&mut self, fluid_grid: &CellGrid) -> (WallGeometry<'_>, WallState<'_>) {
        self.pack.resize(self.pos.len(), NeighbourData::default());
        let geometry = WallGeometry::of(&self.pos, &self.vel, &self.mass, &self.grid, &self.near, fluid_grid);
        (geometry, WallState { geometry, ghost: &self.ghost, rho: &mut self.rho, drho: &mut self.drho, pack: &mut self.pack })
    }

    /// Fills `pack` from the walls' state; `predict_secs` as in `Eval::Predict`.
    /// Wall pressure is floored at 0 (`pack_entry`).
    pub fn pack(&mut self, eos: &Eos, predict_secs: f32) {
        let n = self.len();
        self.pack.resize(n, NeighbourData::default());
        let (pos, vel, mass, rho, drho) = (&self.pos, &self.vel, &self.mass, &self.rho, &self.drho);
        self.pack.par_iter_mut().enumerate().with_min_len(PAR_MIN_LEN).for_each(|(i, d)| {
            *d = pack_entry(eos, pos[i], vel[i], mass[i], rho[i], drho[i], predict_secs);
        });
    }

    /// rho += dt drho (a leapfrog half kick).
    pub fn kick_density(&mut self, dt: f32) {
        self.rho.iter_mut().zip(&self.drho).for_each(|(r, d)| *r += dt * d);
    }
}

impl WallState<'_> {
    /// The walls' density for this evaluation (`mode`) and the pack the force pass
    /// reads, one loop over the wall particles reading the fluid's `fluid` pack
    /// (binned in `fluid_grid`): eq 25, eq 8 or mDBC's fit for each wall particle,
    /// then its EOS terms. Nothing here reads another wall particle's density, so the
    /// loop can run beside the fluid's density pass.
    ///
    /// `moving` is the fluid as the walls' continuity (eq 25) reads it: `fluid`, or its
    /// copy with the transport velocities v + dv (`sim::transport_continuity`).
    #[allow(clippy::too_many_arguments)]
    pub fn update<K: Kernel>(
        self,
        k: K,
        fluid_grid: &CellGrid,
        fluid: &[NeighbourData],
        moving: &[NeighbourData],
        eos: &Eos,
        mode: WallDensity,
    ) {
        let g = self.geometry;
        let ghost = self.ghost;
        (self.rho.par_iter_mut(), self.drho.par_iter_mut(), self.pack.par_iter_mut())
            .into_par_iter()
            .enumerate()
            .with_min_len(PAR_MIN_LEN)
            .for_each(|(w, (rho, drho, pack))| {
                let (pw, vw, mass) = (g.pos[w], g.vel[w], g.mass[w]);
                // The wall particle's cell of the fluid's grid.
                let cell = if g.same_cells { g.grid.cell_of[w] } else { fluid_grid.cell_index(pw) };
                match mode {
                    WallDensity::Rate { predict_secs } => {
                        // The pack first: the predictor reads the rate from before.
                        *pack = pack_entry(eos, pw, vw, mass, *rho, *drho, predict_secs);
                        *drho = continuity_rate(k, pw, vw, fluid_grid, cell, moving);
                    }
                    WallDensity::RateAdvance { dt } => {
                        *drho = continuity_rate(k, pw, vw, fluid_grid, cell, moving);
                        *rho += dt * *drho;
                        *pack = pack_entry(eos, pw, vw, mass, *rho, *drho, 0.0);
                    }
                    WallDensity::Summation => {
                        *rho = summation(k, w, g, fluid_grid, cell, fluid);
                        *drho = 0.0;
                        *pack = pack_entry(eos, pw, vw, mass, *rho, *drho, 0.0);
                    }
                    WallDensity::Mdbc => {
                        *rho = mdbc_density(k, pw, ghost[w], fluid_grid, fluid, eos);
                        *drho = 0.0;
                        *pack = pack_entry(eos, pw, vw, mass, *rho, *drho, 0.0);
                    }
                }
            });
    }
}

/// The walls' own eq 25 at wall particle `pw` moving at `vw` (its cell `cell` of
/// `fluid_grid`): d rho_w/dt = sum_b m_b (v_w - v_b) . grad_w W_wb over fluid b,
/// kg/(m^2 s), v_b as `fluid` has it (the transport velocity where the continuity
/// reads it, `sim::transport_continuity`).
#[inline(always)]
fn continuity_rate<K: Kernel>(k: K, pw: Vec2, vw: Vec2, fluid_grid: &CellGrid, cell: u32, fluid: &[NeighbourData]) -> f32 {
    let support2 = k.support() * k.support();
    let mut sum = 0.0f32;
    for range in fluid_grid.neighbour_ranges(cell) {
        for b in &fluid[range] {
            let r_wb = pw - b.pos;
            let r2 = r_wb.length_squared();
            if r2 < support2 {
                sum += b.mass * (vw - b.vel).dot(r_wb * k.grad_factor(r2.sqrt()));
            }
        }
    }
    sum
}

/// Summation density (eq 8) of wall particle w: sum over fluid and walls of m W, kg/m^2.
#[inline(always)]
fn summation<K: Kernel>(k: K, w: usize, g: WallGeometry, fluid_grid: &CellGrid, cell: u32, fluid: &[NeighbourData]) -> f32 {
    let support2 = k.support() * k.support();
    let pw = g.pos[w];
    let mut sum = 0.0f32;
    for range in fluid_grid.neighbour_ranges(cell) {
        for b in &fluid[range] {
            let r2 = (pw - b.pos).length_squared();
            if r2 < support2 {
                sum += b.mass * k.w(r2.sqrt());
            }
        }
    }
    for range in g.grid.neighbour_ranges(g.grid.cell_of[w]) {
        for (pb, &mb) in g.pos[range.clone()].iter().zip(&g.mass[range]) {
            let r2 = (pw - *pb).length_squared();
            if r2 < support2 {
                sum += mb * k.w(r2.sqrt());
            }
        }
    }
    sum
}

/// mDBC (English et al. 2022, eq 10-13): the density of the wall particle at `pw` from
/// the fluid at its ghost node `g`, by the linear moving-least-squares fit (`sim::mls`)
/// of rho_b - rho0 over the fluid within the support of g,
/// rho_w = rho0 + f0 + grad f . (r_w - r_g); the Shepard sum where the fit is
/// singular; rho0 with no fluid near the ghost node. Replaces eq 25 for the walls
/// (drho_w = 0), so the wall's pressure follows the fluid's instead of drifting.
#[inline(always)]
fn mdbc_density<K: Kernel>(k: K, pw: Vec2, g: Vec2, fluid_grid: &CellGrid, fluid: &[NeighbourData], eos: &Eos) -> f32 {
    let support2 = k.support() * k.support();
    let h = mdbc_unit(k.support());
    let rho0 = eos.rest_density as f64;
    let mut s = MlsSums::default();
    for range in fluid_grid.ranges_around(g) {
        for b in &fluid[range] {
            let d = b.pos - g;
            let r2 = d.length_squared();
            if r2 < support2 {
                let vw = (b.mass / b.rho * k.w(r2.sqrt())) as f64;
                s.add([d.x as f64 / h, d.y as f64 / h], vw, b.rho as f64 - rho0);
            }
        }
    }
    match s.fit() {
        Some((f0, grad)) => {
            let d = pw - g;
            (rho0 + f0 + (grad[0] * d.x as f64 + grad[1] * d.y as f64) / h) as f32
        }
        None => eos.rest_density,
    }
}

impl<'a> WallGeometry<'a> {
    /// The walls' arrays as the fluid's passes read them (binned in `fluid_grid`).
    fn of(pos: &'a [Vec2], vel: &'a [Vec2], mass: &'a [f32], grid: &'a CellGrid, near: &'a [bool], fluid_grid: &CellGrid) -> Self {
        WallGeometry { pos, vel, mass, grid, near, same_cells: grid.same_cells(fluid_grid) }
    }
}

impl WallGeometry<'_> {
    /// The cell of the walls' grid of a fluid particle at `p` whose cell of the fluid's
    /// grid is `fluid_cell`.
    #[inline(always)]
    pub fn cell(&self, fluid_cell: u32, p: Vec2) -> u32 {
        if self.same_cells {
            fluid_cell
        } else {
            self.grid.cell_index(p)
        }
    }

    /// The one scan of the wall particles around a fluid particle at `p` (in `cell` of
    /// the walls' grid): `f(w, r_aw, |r_aw|^2)` for each wall particle w (an index into
    /// the walls' sorted arrays and pack) within the support of kernel `k`, r_aw = p - x_w.
    /// Nothing when no wall particle lies in the cells the scan covers.
    #[inline(always)]
    fn for_each_near<K: Kernel>(&self, k: K, cell: u32, p: Vec2, mut f: impl FnMut(usize, Vec2, f32)) {
        if !self.near[cell as usize] {
            return;
        }
        let support2 = k.support() * k.support();
        for range in self.grid.neighbour_ranges(cell) {
            for w in range {
                let r_aw = p - self.pos[w];
                let r2 = r_aw.length_squared();
                if r2 < support2 {
                    f(w, r_aw, r2);
                }
            }
        }
    }

    /// The walls' part of fluid particle a's density (a at `pa`, in `cell` of the walls'
    /// grid): of eq 25, sum_w m_w (v_a - v_w) . grad_a W_aw (kg/(m^2 s)); or with
    /// `summation`, of eq 8, sum_w m_w W_aw (kg/m^2). The density pass adds it to the
    /// fluid's own sum.
    #[inline(always)]
    pub fn fluid_term<K: Kernel>(&self, k: K, cell: u32, pa: Vec2, va: Vec2, summation: bool) -> f32 {
        let mut sum = 0.0f32;
        self.for_each_near(k, cell, pa, |w, r_aw, r2| {
            let mw = self.mass[w];
            sum += if summation { mw * k.w(r2.sqrt()) } else { mw * (va - self.vel[w]).dot(r_aw * k.grad_factor(r2.sqrt())) };
        });
        sum
    }

    /// The walls' part of eq 32-34 on fluid particle a (at `pa`, in `cell` of the walls'
    /// grid): pressure and artificial viscosity against the wall particles as the walls'
    /// `pack` has them (their velocity 0, or a moving obstacle's). Returns the acceleration, m/s^2, and raises `mu_max` (m/s).
    #[inline(always)]
    pub fn force_term<K: Kernel>(
        &self,
        k: K,
        cell: u32,
        pa: &NeighbourData,
        pack: &[NeighbourData],
        fp: &ForceParams,
        mu_max: &mut f32,
    ) -> Vec2 {
        let mut sum = Vec2::ZERO;
        self.for_each_near(k, cell, pa.pos, |w, r_aw, r2| {
            // The same pair term as fluid pairs, v_aw = v_a - v_w.
            let r = r2.sqrt();
            let (kw, grad_factor) = if fp.tensile.is_some() { k.w_and_grad_factor(r) } else { (0.0, k.grad_factor(r)) };
            let (acc_aw, mu_abs) = momentum_pair(pa, &pack[w], r_aw, r2, grad_factor, kw, fp);
            sum += acc_aw;
            *mu_max = mu_max.max(mu_abs);
        });
        sum
    }

    /// The walls' part of fluid particle a's shifting sums (S2-S3, `shifting.rs`):
    /// sum_w (m_w / rho_w) grad_a W_aw and its div r, with the walls' pack densities
    /// (those the force pass reads). Walls count as fluid does, so a particle beside a
    /// wall sees a full support and is neither pushed into it nor taken for a surface.
    #[inline(always)]
    pub fn concentration_term<K: Kernel>(&self, k: K, cell: u32, pa: &NeighbourData, pack: &[NeighbourData]) -> Concentration {
        let mut c = Concentration::default();
        self.for_each_near(k, cell, pa.pos, |w, r_aw, r2| {
            c.add(r_aw, r2, k.grad_factor(r2.sqrt()), pack[w].mass / pack[w].rho);
            c.near_wall = true;
        });
        c
    }
}

/// The length unit of mDBC's fit offsets, m: half the support (h for the 2h kernels),
/// so the fit's moments are of order 1 for every kernel.
fn mdbc_unit(support: f32) -> f64 {
    0.5 * support as f64
}
