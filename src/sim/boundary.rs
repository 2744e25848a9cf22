//! Walls. The seed's model: Monaghan's (1994) repulsive boundary particles, a line of
//! fixed particles exerting eq 41 on fluid particles closer than r0 (docs/physics.md,
//! "Boundaries"). Wall particles here take no part in the SPH sums; another model
//! (dynamic boundary particles, which do) would be a second variant of `WallModel`
//! with its own arrays, binned with the fluid.

use super::bin::CellGrid;
use super::params::LennardJones;
use glam::Vec2;

/// Static wall particles, sorted into their own grid once (they never move).
#[derive(Debug, Clone)]
pub struct WallSet {
    pub pos: Vec<Vec2>,
    pub grid: CellGrid,
    /// Per cell: whether any wall particle lies in the cells its scan covers. Most
    /// fluid particles are far from every wall and skip the scan on this one lookup.
    near: Vec<bool>,
}

impl WallSet {
    pub fn new(pos: Vec<Vec2>, grid_template: &CellGrid) -> Self {
        let mut grid = grid_template.clone();
        grid.sort(&pos);
        let sorted = grid.perm.iter().map(|&o| pos[o as usize]).collect();
        let near = grid.occupied_scans();
        Self { pos: sorted, grid, near }
    }

    /// Sum of eq 41 over the wall particles near `p`, m/s^2:
    /// f = D ((r0/r)^p1 - (r0/r)^p2) r_vec / r^2 for r < r0.
    #[inline]
    pub fn lennard_jones(&self, p: Vec2, lj: &LennardJones) -> Vec2 {
        self.lennard_jones_in_cell(p, self.grid.cell_index(p), lj)
    }

    /// [`WallSet::lennard_jones`] for a position whose cell of `self.grid` is known
    /// (the fluid's own cell, where the fluid's grid has the same cells).
    #[inline]
    pub fn lennard_jones_in_cell(&self, p: Vec2, cell: u32, lj: &LennardJones) -> Vec2 {
        debug_assert_eq!(cell, self.grid.cell_index(p));
        if !self.near[cell as usize] {
            return Vec2::ZERO;
        }
        let r0_2 = lj.r0 * lj.r0;
        // Even whole exponents (the default p1 = 4, p2 = 2): (r0/r)^p = ((r0/r)^2)^(p/2),
        // a few multiplies and no square root or powf per wall pair.
        let even = |e: f32| (2.0..=32.0).contains(&e) && (0.5 * e).fract() == 0.0;
        let halves = (even(lj.p1) && even(lj.p2)).then_some(((0.5 * lj.p1) as i32, (0.5 * lj.p2) as i32));
        let mut f = Vec2::ZERO;
        for range in self.grid.neighbour_ranges(cell) {
            for w in &self.pos[range] {
                let r_vec = p - *w;
                let r2 = r_vec.length_squared();
                // r2 > 0 guard: a particle exactly on a wall particle has no direction.
                if r2 < r0_2 && r2 > 1e-12 * r0_2 {
                    let repulsion = match halves {
                        Some((2, 1)) => {
                            let ratio2 = r0_2 / r2;
                            ratio2 * ratio2 - ratio2
                        }
                        Some((n1, n2)) => {
                            let ratio2 = r0_2 / r2;
                            ratio2.powi(n1) - ratio2.powi(n2)
                        }
                        None => {
                            let ratio = lj.r0 / r2.sqrt();
                            ratio.powf(lj.p1) - ratio.powf(lj.p2)
                        }
                    };
                    f += r_vec * (lj.strength * repulsion / r2);
                }
            }
        }
        f
    }
}
