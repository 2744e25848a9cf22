//! Density: the continuity equation (eq 25) with optional delta-SPH diffusion
//! (Molteni & Colagrossi 2009), or summation (eq 8). PHYSICS.md, "Density".

use super::bin::{CellGrid, PAR_MIN_LEN};
use super::kernel::Kernel;
use super::NeighbourData;
use rayon::prelude::*;

/// d rho_a / dt = sum_b m_b v_ab . grad_a W_ab                              (eq 25)
///              + delta h c0 sum_b psi_ab . grad_a W_ab m_b / rho_b,       (delta-SPH)
/// psi_ab = 2 (rho_a - rho_b) r_ab / (|r_ab|^2 + eta^2). Units kg/(m^2 s).
/// `diffusion` is delta h c0 (m^2/s), 0 to switch the term off.
pub fn continuity<K: Kernel>(k: K, grid: &CellGrid, pack: &[NeighbourData], diffusion: f32, eta2: f32, drho: &mut [f32]) {
    let support2 = k.support() * k.support();
    drho.par_iter_mut().enumerate().with_min_len(PAR_MIN_LEN).for_each(|(a, out)| {
        let pa = pack[a];
        let mut sum = 0.0f32;
        let mut diff = 0.0f32;
        for range in grid.neighbour_ranges(grid.cell_of[a]) {
            for pb in &pack[range] {
                let r_ab = pa.pos - pb.pos;
                let r2 = r_ab.length_squared();
                if r2 >= support2 {
                    continue;
                }
                let grad = r_ab * k.grad_factor(r2.sqrt());
                sum += pb.mass * (pa.vel - pb.vel).dot(grad);
                if diffusion > 0.0 {
                    let psi_dot_grad = 2.0 * (pa.rho - pb.rho) * r_ab.dot(grad) / (r2 + eta2);
                    diff += psi_dot_grad * pb.mass / pb.rho;
                }
            }
        }
        *out = sum + diffusion * diff;
    });
}

/// rho_a = sum_b m_b W_ab, self included (eq 8). Units kg/m^2.
pub fn summation<K: Kernel>(k: K, grid: &CellGrid, pack: &[NeighbourData], rho: &mut [f32]) {
    let support2 = k.support() * k.support();
    rho.par_iter_mut().enumerate().with_min_len(PAR_MIN_LEN).for_each(|(a, out)| {
        let pa = pack[a].pos;
        let mut sum = 0.0f32;
        for range in grid.neighbour_ranges(grid.cell_of[a]) {
            for pb in &pack[range] {
                let r2 = (pa - pb.pos).length_squared();
                if r2 < support2 {
                    sum += pb.mass * k.w(r2.sqrt());
                }
            }
        }
        *out = sum;
    });
}
