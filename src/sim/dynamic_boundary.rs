//! Dynamic boundary particles (Crespo, Gomez-Gesteira & Dalrymple 2007; the
//! DualSPHysics default), the second wall model beside Monaghan's repulsive particles
//! (PHYSICS.md "Boundaries"). Wall particles fill layers as thick as the kernel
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
use super::NeighbourData;
use glam::Vec2;
use rayon::prelude::*;

#[derive(Debug, Clone)]
pub struct DynamicWalls {
    /// Fixed positions, sorted by cell of `grid`, m.
    pub pos: Vec<Vec2>,
    /// kg/m
    pub mass: Vec<f32>,
    /// kg/m^2, evolved by eq 25.
    pub rho: Vec<f32>,
    /// kg/(m^2 s)
    pub drho: Vec<f32>,
    pub grid: CellGrid,
    /// What fluid particles read of walls (velocity 0).
    pub pack: Vec<NeighbourData>,
    /// mDBC: each wall particle's ghost node, its mirror image across the tank's
    /// face (through the corner for corner particles), m; empty for plain DBC.
    pub ghost: Vec<Vec2>,
    /// Per cell of `grid`: whether any wall particle lies in the cells its scan covers.
    /// Most fluid particles are far from every wall and skip the walls on this lookup.
    near: Vec<bool>,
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

/// What fluid particles read of wall particle at `pos` (m) of mass `mass` (kg/m) and
/// density rho + predict_secs drho (kg/m^2): velocity 0, the EOS terms. Wall pressure is
/// floored at 0: a wall particle never pulls fluid onto itself (DualSPHysics floors the
/// wall density at rho0 for the same reason).
#[inline(always)]
fn pack_entry(eos: &Eos, pos: Vec2, mass: f32, rho: f32, drho: f32, predict_secs: f32) -> NeighbourData {
    let r = rho + predict_secs * drho;
    let p = eos.pressure(r).max(0.0);
    NeighbourData { pos, vel: Vec2::ZERO, rho: r, p_over_rho2: p / (r * r), mass, sound_speed: eos.sound_speed(r) }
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
        Self { pos, mass, rho, drho: vec![0.0; n], grid, pack: Vec::new(), ghost: Vec::new(), near }
    }

    /// Switches the walls to mDBC with each wall particle's ghost node `ghost_of(r_w)`:
    /// its mirror across the nearest boundary (`setup::mdbc_ghost`: for a tank wall
    /// 2 clamp(r_w, min, max) - r_w, across the nearest face or through the corner
    /// behind a corner; for an obstacle's, across its surface; English et al. 2022,
    /// section 2.3).
    pub fn use_mdbc(&mut self, ghost_of: impl Fn(Vec2) -> Vec2) {
        self.ghost = self.pos.iter().map(|&p| ghost_of(p)).collect();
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
        WallGeometry { pos: &self.pos, mass: &self.mass, grid: &self.grid, near: &self.near, same_cells: self.grid.same_cells(fluid_grid) }
    }

    /// The fixed arrays to read and the evolving ones to update, at once (the walls'
    /// update runs beside the fluid's density pass, which reads the geometry).
    pub fn split(&mut self, fluid_grid: &CellGrid) -> (WallGeometry<'_>, WallState<'_>) {
        self.pack.resize(self.pos.len(), NeighbourData::default());
        let geometry = WallGeometry {
            pos: &self.pos,
            mass: &self.mass,
            grid: &self.grid,
            near: &self.near,
            same_cells: self.grid.same_cells(fluid_grid),
        };
        (geometry, WallState { geometry, ghost: &self.ghost, rho: &mut self.rho, drho: &mut self.drho, pack: &mut self.pack })
    }

    /// Fills `pack` from the walls' state; `predict_secs` as in `Eval::Predict`.
    /// Wall pressure is floored at 0 (`pack_entry`).
    pub fn pack(&mut self, eos: &Eos, predict_secs: f32) {
        let n = self.len();
        self.pack.resize(n, NeighbourData::default());
        let (pos, mass, rho, drho) = (&self.pos, &self.mass, &self.rho, &self.drho);
        self.pack.par_iter_mut().enumerate().with_min_len(PAR_MIN_LEN).for_each(|(i, d)| {
            *d = pack_entry(eos, pos[i], mass[i], rho[i], drho[i], predict_secs);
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
    pub fn update<K: Kernel>(self, k: K, fluid_grid: &CellGrid, fluid: &[NeighbourData], eos: &Eos, mode: WallDensity) {
        let g = self.geometry;
        let ghost = self.ghost;
        (self.rho.par_iter_mut(), self.drho.par_iter_mut(), self.pack.par_iter_mut())
            .into_par_iter()
            .enumerate()
            .with_min_len(PAR_MIN_LEN)
            .for_each(|(w, (rho, drho, pack))| {
                let (pw, mass) = (g.pos[w], g.mass[w]);
                // The wall particle's cell of the fluid's grid.
                let cell = if g.same_cells { g.grid.cell_of[w] } else { fluid_grid.cell_index(pw) };
                match mode {
                    WallDensity::Rate { predict_secs } => {
                        // The pack first: the predictor reads the rate from before.
                        *pack = pack_entry(eos, pw, mass, *rho, *drho, predict_secs);
                        *drho = continuity_rate(k, pw, fluid_grid, cell, fluid);
                    }
                    WallDensity::RateAdvance { dt } => {
                        *drho = continuity_rate(k, pw, fluid_grid, cell, fluid);
                        *rho += dt * *drho;
                        *pack = pack_entry(eos, pw, mass, *rho, *drho, 0.0);
                    }
                    WallDensity::Summation => {
                        *rho = summation(k, w, g, fluid_grid, cell, fluid);
                        *drho = 0.0;
                        *pack = pack_entry(eos, pw, mass, *rho, *drho, 0.0);
                    }
                    WallDensity::Mdbc => {
                        *rho = mdbc_density(k, pw, ghost[w], fluid_grid, fluid, eos);
                        *drho = 0.0;
                        *pack = pack_entry(eos, pw, mass, *rho, *drho, 0.0);
                    }
                }
            });
    }
}

/// The walls' own eq 25 at wall particle `pw` (its cell `cell` of `fluid_grid`):
/// d rho_w/dt = sum_b m_b (0 - v_b) . grad_w W_wb over fluid b, kg/(m^2 s).
#[inline(always)]
fn continuity_rate<K: Kernel>(k: K, pw: Vec2, fluid_grid: &CellGrid, cell: u32, fluid: &[NeighbourData]) -> f32 {
    let support2 = k.support() * k.support();
    let mut sum = 0.0f32;
    for range in fluid_grid.neighbour_ranges(cell) {
        for b in &fluid[range] {
            let r_wb = pw - b.pos;
            let r2 = r_wb.length_squared();
            if r2 < support2 {
                sum -= b.mass * b.vel.dot(r_wb * k.grad_factor(r2.sqrt()));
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

    /// The walls' part of fluid particle a's density (a at `pa`, in `cell` of the walls'
    /// grid): of eq 25, sum_w m_w (v_a - 0) . grad_a W_aw (kg/(m^2 s)); or with
    /// `summation`, of eq 8, sum_w m_w W_aw (kg/m^2). The density pass adds it to the
    /// fluid's own sum.
    #[inline(always)]
    pub fn fluid_term<K: Kernel>(&self, k: K, cell: u32, pa: &NeighbourData, summation: bool) -> f32 {
        let mut sum = 0.0f32;
        if !self.near[cell as usize] {
            return sum;
        }
        let support2 = k.support() * k.support();
        for range in self.grid.neighbour_ranges(cell) {
            for (pw, &mw) in self.pos[range.clone()].iter().zip(&self.mass[range]) {
                let r_aw = pa.pos - *pw;
                let r2 = r_aw.length_squared();
                if r2 < support2 {
                    sum += if summation { mw * k.w(r2.sqrt()) } else { mw * pa.vel.dot(r_aw * k.grad_factor(r2.sqrt())) };
                }
            }
        }
        sum
    }

    /// The walls' part of eq 32-34 on fluid particle a (at `pa`, in `cell` of the walls'
    /// grid): pressure and artificial viscosity against particles at rest, read from
    /// the walls' `pack`. Returns the acceleration, m/s^2, and raises `mu_max` (m/s).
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
        if !self.near[cell as usize] {
            return sum;
        }
        let support2 = k.support() * k.support();
        for range in self.grid.neighbour_ranges(cell) {
            for w in &pack[range] {
                let r_aw = pa.pos - w.pos;
                let r2 = r_aw.length_squared();
                if r2 >= support2 {
                    continue;
                }
                // Walls are at rest: v_aw = v_a. The same pair term as fluid pairs.
                let (acc_aw, mu_abs) = momentum_pair(pa, w, r_aw, r2, k.grad_factor(r2.sqrt()), fp);
                sum += acc_aw;
                *mu_max = mu_max.max(mu_abs);
            }
        }
        sum
    }
}

/// The length unit of mDBC's fit offsets, m: half the support (h for the 2h kernels),
/// so the fit's moments are of order 1 for every kernel.
fn mdbc_unit(support: f32) -> f64 {
    0.5 * support as f64
}
