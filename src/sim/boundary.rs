//! Walls. The seed's model: Monaghan's (1994) repulsive boundary particles, a line of
//! fixed particles exerting eq 41 on fluid particles closer than r0 (PHYSICS.md,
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
}

impl WallSet {
    pub fn new(pos: Vec<Vec2>, grid_template: &CellGrid) -> Self {
        let mut grid = grid_template.clone();
        grid.sort(&pos);
        let sorted = grid.perm.iter().map(|&o| pos[o as usize]).collect();
        Self { pos: sorted, grid }
    }

    /// Sum of eq 41 over the wall particles near `p`, m/s^2:
    /// f = D ((r0/r)^p1 - (r0/r)^p2) r_vec / r^2 for r < r0.
    #[inline]
    pub fn lennard_jones(&self, p: Vec2, lj: &LennardJones) -> Vec2 {
        let r0_2 = lj.r0 * lj.r0;
        let mut f = Vec2::ZERO;
        for range in self.grid.ranges_around(p) {
            for w in &self.pos[range] {
                let r_vec = p - *w;
                let r2 = r_vec.length_squared();
                // r2 > 0 guard: a particle exactly on a wall particle has no direction.
                if r2 < r0_2 && r2 > 1e-12 * r0_2 {
                    let ratio = lj.r0 / r2.sqrt();
                    f += r_vec * (lj.strength * (ratio.powf(lj.p1) - ratio.powf(lj.p2)) / r2);
                }
            }
        }
        f
    }
}
