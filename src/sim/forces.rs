//! Momentum equation with Monaghan artificial viscosity, gravity and the walls
//! (eq 32-34 and 41, PHYSICS.md "Momentum"):
//! dv_a/dt = - sum_b m_b (P_a/rho_a^2 + P_b/rho_b^2 + Pi_ab) grad_a W_ab + g + f_wall.

use super::bin::{CellGrid, PAR_MIN_LEN};
use super::boundary::WallSet;
use super::kernel::Kernel;
use super::params::LennardJones;
use super::NeighbourData;
use glam::Vec2;
use rayon::prelude::*;

#[derive(Debug, Clone, Copy)]
pub struct ForceParams {
    /// Monaghan viscosity alpha, beta (dimensionless).
    pub alpha: f32,
    pub beta: f32,
    /// Smoothing length h, m.
    pub h: f32,
    /// eta^2 = 0.01 h^2, m^2.
    pub eta2: f32,
    /// Body acceleration, m/s^2 (zero when the scene has none).
    pub gravity: Vec2,
}

/// Writes each particle's acceleration (m/s^2) and max_b |mu_ab| (m/s), the latter
/// for the viscous time-step limit dt_cv.
pub fn forces<K: Kernel>(
    k: K,
    grid: &CellGrid,
    pack: &[NeighbourData],
    fp: ForceParams,
    walls: Option<(&WallSet, &LennardJones)>,
    acc: &mut [Vec2],
    mu_max: &mut [f32],
) {
    let support2 = k.support() * k.support();
    acc.par_iter_mut().zip(mu_max.par_iter_mut()).enumerate().with_min_len(PAR_MIN_LEN).for_each(|(a, (acc_a, mu_a))| {
        let pa = pack[a];
        let mut sum = Vec2::ZERO;
        let mut mu_abs_max = 0.0f32;
        for range in grid.neighbour_ranges(grid.cell_of[a]) {
            for pb in &pack[range] {
                let r_ab = pa.pos - pb.pos;
                let r2 = r_ab.length_squared();
                if r2 >= support2 {
                    continue;
                }
                let grad = r_ab * k.grad_factor(r2.sqrt());
                let v_ab = pa.vel - pb.vel;
                let vr = v_ab.dot(r_ab);
                // mu_ab = h v_ab . r_ab / (|r_ab|^2 + eta^2)                      (eq 34)
                let mu = fp.h * vr / (r2 + fp.eta2);
                mu_abs_max = mu_abs_max.max(mu.abs());
                // Pi_ab = (-alpha cbar mu + beta mu^2) / rhobar, approaching pairs only (eq 33)
                let pi = if vr < 0.0 {
                    let c_bar = 0.5 * (pa.sound_speed + pb.sound_speed);
                    let rho_bar = 0.5 * (pa.rho + pb.rho);
                    (-fp.alpha * c_bar * mu + fp.beta * mu * mu) / rho_bar
                } else {
                    0.0
                };
                sum -= grad * (pb.mass * (pa.p_over_rho2 + pb.p_over_rho2 + pi));
            }
        }
        sum += fp.gravity;
        if let Some((walls, lj)) = walls {
            sum += walls.lennard_jones(pa.pos, lj);
        }
        *acc_a = sum;
        *mu_a = mu_abs_max;
    });
}
