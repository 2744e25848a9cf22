//! XSPH velocity smoothing (eq 40, Monaghan 1989; PHYSICS.md "XSPH"):
//! dr_a/dt = v_a + eps sum_b (m_b / rhobar_ab) (v_b - v_a) W_ab.
//! Only positions move with the smoothed velocity; the momentum equation keeps v.

use super::bin::{CellGrid, PAR_MIN_LEN};
use super::kernel::Kernel;
use super::NeighbourData;
use glam::Vec2;
use rayon::prelude::*;

/// Writes the XSPH correction eps sum_b (m_b / rhobar_ab) (v_b - v_a) W_ab, m/s.
pub fn xsph<K: Kernel>(k: K, grid: &CellGrid, pack: &[NeighbourData], eps: f32, correction: &mut [Vec2]) {
    let support2 = k.support() * k.support();
    correction.par_iter_mut().enumerate().with_min_len(PAR_MIN_LEN).for_each(|(a, out)| {
        let pa = pack[a];
        let mut sum = Vec2::ZERO;
        for range in grid.neighbour_ranges(grid.cell_of[a]) {
            for pb in &pack[range] {
                let r2 = (pa.pos - pb.pos).length_squared();
                if r2 >= support2 {
                    continue;
                }
                let rho_bar = 0.5 * (pa.rho + pb.rho);
                sum += (pb.vel - pa.vel) * (pb.mass / rho_bar * k.w(r2.sqrt()));
            }
        }
        *out = sum * eps;
    });
}
