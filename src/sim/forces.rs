//! Momentum equation with Monaghan artificial viscosity, gravity and the walls
//! (eq 32-34 and 41, PHYSICS.md "Momentum"):
//! dv_a/dt = - sum_b m_b (P_a/rho_a^2 + P_b/rho_b^2 + Pi_ab) grad_a W_ab + g + f_wall.
//!
//! The XSPH sum (eq 40, `xsph.rs`) is fused into this loop when it is on: it reads
//! the same neighbours and the same pack, so one pass over the pairs serves both.

use super::bin::{CellGrid, NeighbourList, PAR_MIN_LEN};
use super::boundary::WallSet;
use super::kernel::Kernel;
use super::params::LennardJones;
use super::xsph;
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

/// What the force pass writes for one particle.
struct Derivs {
    acc: Vec2,
    mu_max: f32,
    xsph: Vec2,
}

/// The momentum equation (and, with `XSPH`, the XSPH sum) of particle a.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn derivs_at<K: Kernel, const XSPH: bool>(
    k: K,
    a: usize,
    grid: &CellGrid,
    list: &NeighbourList,
    pack: &[NeighbourData],
    pos: &[Vec2],
    fp: ForceParams,
    walls: Option<(&WallSet, &LennardJones)>,
    xsph_eps: f32,
) -> Derivs {
    let support2 = k.support() * k.support();
    let pa = pack[a];
    let mut sum = Vec2::ZERO;
    let mut xsph_sum = Vec2::ZERO;
    let mut mu_abs_max = 0.0f32;
    list.of(a, grid, pos, support2).for_each(|b| {
        let pb = &pack[b];
        let r_ab = pa.pos - pb.pos;
        let r2 = r_ab.length_squared();
        let (w, grad_factor) = if XSPH { k.w_and_grad_factor(r2.sqrt()) } else { (0.0, k.grad_factor(r2.sqrt())) };
        let grad = r_ab * grad_factor;
        let v_ab = pa.vel - pb.vel;
        let vr = v_ab.dot(r_ab);
        // mu_ab = h v_ab . r_ab / (|r_ab|^2 + eta^2)                      (eq 34)
        let mu = fp.h * vr / (r2 + fp.eta2);
        mu_abs_max = mu_abs_max.max(mu.abs());
        // Pi_ab = (-alpha cbar mu + beta mu^2) / rhobar, approaching pairs only (eq 33).
        // Evaluated for every pair and selected, so the loop has no branch on the sign of
        // v_ab . r_ab (which is close to random, and a mispredicted branch per other pair).
        let c_bar = 0.5 * (pa.sound_speed + pb.sound_speed);
        let rho_bar = 0.5 * (pa.rho + pb.rho);
        let pi_approach = (-fp.alpha * c_bar * mu + fp.beta * mu * mu) / rho_bar;
        let pi = if vr < 0.0 { pi_approach } else { 0.0 };
        sum -= grad * (pb.mass * (pa.p_over_rho2 + pb.p_over_rho2 + pi));
        if XSPH {
            xsph_sum += xsph::pair_term(&pa, pb, w);
        }
    });
    sum += fp.gravity;
    if let Some((walls, lj)) = walls {
        sum += walls.lennard_jones(pa.pos, lj);
    }
    Derivs { acc: sum, mu_max: mu_abs_max, xsph: xsph::correction(xsph_sum, xsph_eps) }
}

/// Writes each particle's acceleration (m/s^2) and max_b |mu_ab| (m/s), the latter
/// for the viscous time-step limit dt_cv, over the neighbour lists the density pass
/// built (`pos` are the positions they were built from). With `xsph` non-empty (one
/// entry per particle) also the XSPH correction eps sum_b (...) (eq 40), m/s.
#[allow(clippy::too_many_arguments)]
pub fn forces<K: Kernel>(
    k: K,
    grid: &CellGrid,
    list: &NeighbourList,
    pos: &[Vec2],
    pack: &[NeighbourData],
    fp: ForceParams,
    walls: Option<(&WallSet, &LennardJones)>,
    acc: &mut [Vec2],
    mu_max: &mut [f32],
    xsph_eps: f32,
    xsph: &mut [Vec2],
) {
    if xsph.is_empty() {
        acc.par_iter_mut().zip(mu_max.par_iter_mut()).enumerate().with_min_len(PAR_MIN_LEN).for_each(|(a, (acc_a, mu_a))| {
            let d = derivs_at::<K, false>(k, a, grid, list, pack, pos, fp, walls, 0.0);
            *acc_a = d.acc;
            *mu_a = d.mu_max;
        });
    } else {
        acc.par_iter_mut().zip(mu_max.par_iter_mut()).zip(xsph.par_iter_mut()).enumerate().with_min_len(PAR_MIN_LEN).for_each(
            |(a, ((acc_a, mu_a), xsph_a))| {
                let d = derivs_at::<K, true>(k, a, grid, list, pack, pos, fp, walls, xsph_eps);
                *acc_a = d.acc;
                *mu_a = d.mu_max;
                *xsph_a = d.xsph;
            },
        );
    }
}
