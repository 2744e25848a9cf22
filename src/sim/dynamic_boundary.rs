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
        Self { pos, mass, rho, drho: vec![0.0; n], grid, pack: Vec::new(), ghost: Vec::new() }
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

    /// mDBC (English et al. 2022, eq 10-13): each wall particle's density from the fluid
    /// at its ghost node r_g, by the linear moving-least-squares fit (`sim::mls`) of
    /// rho_b - rho0 over the fluid within the support of r_g,
    /// rho_w = rho0 + f0 + grad f . (r_w - r_g); the Shepard sum where the fit is
    /// singular; rho0 with no fluid near the ghost node. Replaces eq 25 for the walls
    /// (drho_w = 0), so the wall's pressure follows the fluid's instead of drifting.
    pub fn mdbc_density<K: Kernel>(&mut self, k: K, fluid_grid: &CellGrid, fluid: &[NeighbourData], eos: &Eos) {
        let support2 = k.support() * k.support();
        let h = mdbc_unit(k.support());
        let rho0 = eos.rest_density as f64;
        let (pos, ghost) = (&self.pos, &self.ghost);
        self.rho.par_iter_mut().enumerate().with_min_len(PAR_MIN_LEN).for_each(|(w, out)| {
            let g = ghost[w];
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
            *out = match s.fit() {
                Some((f0, grad)) => {
                    let d = pos[w] - g;
                    (rho0 + f0 + (grad[0] * d.x as f64 + grad[1] * d.y as f64) / h) as f32
                }
                None => eos.rest_density,
            };
        });
        self.drho.iter_mut().for_each(|d| *d = 0.0);
        self.pack(eos, 0.0);
    }

    pub fn len(&self) -> usize {
        self.pos.len()
    }

    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }

    /// Fills `pack` from the walls' state; `predict_secs` as in `Eval::Predict`.
    /// Wall pressure is floored at 0: a wall particle never pulls fluid onto itself
    /// (DualSPHysics floors the wall density at rho0 for the same reason).
    pub fn pack(&mut self, eos: &Eos, predict_secs: f32) {
        let n = self.len();
        self.pack.resize(n, NeighbourData::default());
        let (pos, mass, rho, drho) = (&self.pos, &self.mass, &self.rho, &self.drho);
        self.pack.par_iter_mut().enumerate().with_min_len(PAR_MIN_LEN).for_each(|(i, d)| {
            let r = rho[i] + predict_secs * drho[i];
            let p = eos.pressure(r).max(0.0);
            *d = NeighbourData {
                pos: pos[i],
                vel: Vec2::ZERO,
                rho: r,
                p_over_rho2: p / (r * r),
                mass: mass[i],
                sound_speed: eos.sound_speed(r),
            };
        });
    }

    /// rho += dt drho (a leapfrog half kick).
    pub fn kick_density(&mut self, dt: f32) {
        self.rho.iter_mut().zip(&self.drho).for_each(|(r, d)| *r += dt * d);
    }

    /// rho += dt drho, then repacks (the symplectic Euler density advance).
    pub fn advance_density(&mut self, eos: &Eos, dt: f32) {
        self.rho.iter_mut().zip(&self.drho).for_each(|(r, d)| *r += dt * d);
        self.pack(eos, 0.0);
    }

    /// The walls' part of the fluid's density, per fluid particle: of eq 25,
    /// sum_w m_w (v_a - 0) . grad_a W_aw (kg/(m^2 s)); or with `summation`, of eq 8,
    /// sum_w m_w W_aw (kg/m^2). The density pass adds it to the fluid's own sum.
    pub fn fluid_terms<K: Kernel>(&self, k: K, fluid: &[NeighbourData], summation: bool, out: &mut Vec<f32>) {
        let support2 = k.support() * k.support();
        out.resize(fluid.len(), 0.0);
        out.par_iter_mut().enumerate().with_min_len(PAR_MIN_LEN).for_each(|(a, out)| {
            let pa = fluid[a];
            let mut sum = 0.0f32;
            for range in self.grid.ranges_around(pa.pos) {
                for w in &self.pack[range] {
                    let r_aw = pa.pos - w.pos;
                    let r2 = r_aw.length_squared();
                    if r2 < support2 {
                        sum += if summation { w.mass * k.w(r2.sqrt()) } else { w.mass * pa.vel.dot(r_aw * k.grad_factor(r2.sqrt())) };
                    }
                }
            }
            *out = sum;
        });
    }

    /// The walls' own eq 25: d rho_w/dt = sum_b m_b (0 - v_b) . grad_w W_wb over fluid b.
    pub fn density_rate<K: Kernel>(&mut self, k: K, fluid_grid: &CellGrid, fluid: &[NeighbourData]) {
        let support2 = k.support() * k.support();
        let pos = &self.pos;
        self.drho.par_iter_mut().enumerate().with_min_len(PAR_MIN_LEN).for_each(|(w, out)| {
            let pw = pos[w];
            let mut sum = 0.0f32;
            for range in fluid_grid.ranges_around(pw) {
                for b in &fluid[range] {
                    let r_wb = pw - b.pos;
                    let r2 = r_wb.length_squared();
                    if r2 < support2 {
                        sum -= b.mass * b.vel.dot(r_wb * k.grad_factor(r2.sqrt()));
                    }
                }
            }
            *out = sum;
        });
    }

    /// Summation density (eq 8) for walls: sum over fluid and walls of m W.
    pub fn summation<K: Kernel>(&mut self, k: K, fluid_grid: &CellGrid, fluid: &[NeighbourData], eos: &Eos) {
        let support2 = k.support() * k.support();
        let (pos, grid, pack) = (&self.pos, &self.grid, &self.pack);
        let rho: Vec<f32> = (0..self.len())
            .into_par_iter()
            .with_min_len(PAR_MIN_LEN)
            .map(|w| {
                let pw = pos[w];
                let mut sum = 0.0f32;
                for range in fluid_grid.ranges_around(pw) {
                    for b in &fluid[range] {
                        let r2 = (pw - b.pos).length_squared();
                        if r2 < support2 {
                            sum += b.mass * k.w(r2.sqrt());
                        }
                    }
                }
                for range in grid.ranges_around(pw) {
                    for b in &pack[range] {
                        let r2 = (pw - b.pos).length_squared();
                        if r2 < support2 {
                            sum += b.mass * k.w(r2.sqrt());
                        }
                    }
                }
                sum
            })
            .collect();
        self.rho = rho;
        self.drho.iter_mut().for_each(|d| *d = 0.0);
        self.pack(eos, 0.0);
    }

    /// Adds the walls' part of eq 32-34 to fluid accelerations (pressure and
    /// artificial viscosity against particles at rest) and to max |mu|.
    pub fn add_forces<K: Kernel>(&self, k: K, fluid: &[NeighbourData], fp: ForceParams, acc: &mut [Vec2], mu_max: &mut [f32]) {
        let support2 = k.support() * k.support();
        acc.par_iter_mut().zip(mu_max.par_iter_mut()).enumerate().with_min_len(PAR_MIN_LEN).for_each(|(a, (acc_a, mu_a))| {
            let pa = fluid[a];
            let mut sum = Vec2::ZERO;
            for range in self.grid.ranges_around(pa.pos) {
                for w in &self.pack[range] {
                    let r_aw = pa.pos - w.pos;
                    let r2 = r_aw.length_squared();
                    if r2 >= support2 {
                        continue;
                    }
                    // Walls are at rest: v_aw = v_a. The same pair term as fluid pairs.
                    let (acc_aw, mu_abs) = momentum_pair(&pa, w, r_aw, r2, k.grad_factor(r2.sqrt()), &fp);
                    sum += acc_aw;
                    *mu_a = mu_a.max(mu_abs);
                }
            }
            *acc_a += sum;
        });
    }
}

/// The length unit of mDBC's fit offsets, m: half the support (h for the 2h kernels),
/// so the fit's moments are of order 1 for every kernel.
fn mdbc_unit(support: f32) -> f64 {
    0.5 * support as f64
}
