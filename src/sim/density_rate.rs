//! Density: the continuity equation (eq 25) with optional delta-SPH diffusion
//! (Molteni & Colagrossi 2009), or summation (eq 8). PHYSICS.md, "Density".
//!
//! The density pass is the first neighbour loop of an evaluation, so it also builds
//! the neighbour lists the force pass reuses, and it finishes each particle's
//! per-particle work in the same loop: the symplectic-Euler density commit and the
//! EOS (eq 35/36), written into a second pack for the force pass. (They cannot go
//! into the pack this pass reads: a neighbour's old rho is read by the diffusion
//! term while the pass runs.)

use super::bin::{build_neighbours, CellGrid, NeighbourList, Neighbours, NEIGHBOUR_STRIDE, PAR_MIN_LEN};
use super::eos::Eos;
use super::kernel::Kernel;
use super::NeighbourData;
use glam::Vec2;
use rayon::prelude::*;

/// How the density pass runs.
#[derive(Debug, Clone, Copy)]
pub struct DensityParams {
    /// Summation (eq 8) instead of the continuity equation (eq 25).
    pub summation: bool,
    /// delta h c0 (m^2/s), 0 to switch the delta-SPH term off.
    pub diffusion: f32,
    /// eta^2 = 0.01 h^2, m^2.
    pub eta2: f32,
    /// Commit rho += dt drho before the forces see it (the symplectic Euler step).
    pub advance_dt: Option<f32>,
    pub eos: Eos,
}

/// d rho_a / dt = sum_b m_b v_ab . grad_a W_ab                              (eq 25)
///              + delta h c0 sum_b psi_ab . grad_a W_ab m_b / rho_b,       (delta-SPH)
/// psi_ab = 2 (rho_a - rho_b) r_ab / (|r_ab|^2 + eta^2). Units kg/(m^2 s).
/// `diffusion` is delta h c0 (m^2/s), 0 to switch the term off.
#[inline(always)]
fn continuity_rate<K: Kernel>(k: K, pa: &NeighbourData, pack: &[NeighbourData], diffusion: f32, eta2: f32, neighbours: Neighbours) -> f32 {
    let mut sum = 0.0f32;
    let mut diff = 0.0f32;
    neighbours.for_each(|b| {
        let pb = &pack[b];
        let r_ab = pa.pos - pb.pos;
        let r2 = r_ab.length_squared();
        let grad = r_ab * k.grad_factor(r2.sqrt());
        sum += pb.mass * (pa.vel - pb.vel).dot(grad);
        if diffusion > 0.0 {
            let psi_dot_grad = 2.0 * (pa.rho - pb.rho) * r_ab.dot(grad) / (r2 + eta2);
            diff += psi_dot_grad * pb.mass / pb.rho;
        }
    });
    sum + diffusion * diff
}

/// rho_a = sum_b m_b W_ab, self included (eq 8). Units kg/m^2.
#[inline(always)]
fn summation_density<K: Kernel>(k: K, pa: &NeighbourData, pack: &[NeighbourData], neighbours: Neighbours) -> f32 {
    let mut sum = 0.0f32;
    neighbours.for_each(|b| {
        let pb = &pack[b];
        let r2 = (pa.pos - pb.pos).length_squared();
        sum += pb.mass * k.w(r2.sqrt());
    });
    sum
}

/// The density pass. For each particle a: builds its neighbour list (into `list`),
/// evaluates the continuity rate (eq 25, into `drho`; committed into `rho` when
/// `advance_dt` is set) or the summation density (eq 8, into `rho`, `drho` = 0), and
/// writes `out[a]`: `pack[a]` with the density the forces see and its EOS terms
/// P/rho^2 (eq 35/36, for eq 32) and c. `wall_terms` (empty: none) are the wall
/// particles' part of the same sum (dynamic boundaries), added before the commit.
#[allow(clippy::too_many_arguments)]
pub fn density_pass<K: Kernel>(
    k: K,
    grid: &CellGrid,
    pos: &[Vec2],
    pack: &[NeighbourData],
    dp: DensityParams,
    list: &mut NeighbourList,
    rho: &mut [f32],
    drho: &mut [f32],
    wall_terms: &[f32],
    out: &mut [NeighbourData],
) {
    let support2 = k.support() * k.support();
    list.resize(pack.len());
    let NeighbourList { count, idx } = list;
    out.par_iter_mut()
        .zip(rho.par_iter_mut())
        .zip(drho.par_iter_mut())
        .zip(count.par_iter_mut())
        .zip(idx.par_chunks_mut(NEIGHBOUR_STRIDE))
        .enumerate()
        .with_min_len(PAR_MIN_LEN)
        .for_each(|(a, ((((out_a, rho_a), drho_a), count_a), list_a))| {
            let nb = build_neighbours(grid, a, pos, support2, list_a);
            *count_a = nb as u32;
            let neighbours = Neighbours { list: list_a, count: nb, grid, a, pos, support2 };
            let pa = &pack[a];
            let rho_seen = if dp.summation {
                let s = summation_density(k, pa, pack, neighbours) + wall_terms.get(a).copied().unwrap_or(0.0);
                *rho_a = s;
                *drho_a = 0.0;
                s
            } else {
                let rate = continuity_rate(k, pa, pack, dp.diffusion, dp.eta2, neighbours) + wall_terms.get(a).copied().unwrap_or(0.0);
                *drho_a = rate;
                match dp.advance_dt {
                    // rho^{n+1} = rho^n + dt drho^n before the forces see it: with the
                    // velocity kick after, (rho, v) step as a symplectic Euler pair.
                    Some(dt) => {
                        *rho_a += dt * rate;
                        *rho_a
                    }
                    None => pa.rho,
                }
            };
            // Pressure from the EOS (eq 35/36), stored as P / rho^2 for eq 32.
            *out_a = NeighbourData {
                pos: pa.pos,
                vel: pa.vel,
                rho: rho_seen,
                p_over_rho2: dp.eos.pressure(rho_seen) / (rho_seen * rho_seen),
                mass: pa.mass,
                sound_speed: dp.eos.sound_speed(rho_seen),
            };
        });
}
