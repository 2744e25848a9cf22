//! Density: the continuity equation (eq 25) with optional delta-SPH diffusion
//! (Molteni & Colagrossi 2009), or summation (eq 8). docs/physics.md, "Density".
//!
//! The density pass is the first neighbour loop of an evaluation, so it also builds
//! the neighbour lists the force pass reuses, and it finishes each particle's
//! per-particle work in the same loop: the symplectic-Euler density commit and the
//! EOS (eq 35/36), written into a second pack for the force pass. (They cannot go
//! into the pack this pass reads: a neighbour's old rho is read by the diffusion
//! term while the pass runs.)

use super::bin::{build_neighbours, CellGrid, NeighbourList, Neighbours, NEIGHBOUR_STRIDE, PAR_MIN_LEN};
use super::dynamic_boundary::WallGeometry;
use super::eos::Eos;
use super::kernel::x4::F4;
use super::kernel::Kernel;
use super::riemann::Riemann;
use super::NeighbourData;
use glam::Vec2;
use rayon::prelude::*;

/// How the density pass runs.
#[derive(Debug, Clone, Copy)]
pub struct DensityParams {
    /// Summation (eq 8) instead of the continuity equation (eq 25).
    pub summation: bool,
    /// With `summation`: rho = max(scale sum m W, rho0) (eq 8a, the free-surface
    /// summation), `scale` = `summation_scale`.
    pub free_surface: bool,
    /// 1 / (dx^2 sum_lattice W): the kernel sum over the initial square lattice, which
    /// eq 8 reads as rho0 (`kernel::lattice_sum`).
    pub summation_scale: f32,
    /// delta h c0 (m^2/s), 0 to switch the delta-SPH term off.
    pub diffusion: f32,
    /// Fourtakas et al. (2019): rho0 g / c0^2, so the diffused difference is
    /// rho_a - rho_b - hydro . r_ab (`SimParams::ddt_hydro`); zero for Molteni-Colagrossi.
    pub hydro: Vec2,
    /// eta^2 = 0.01 h^2, m^2.
    pub eta2: f32,
    /// Commit rho += dt drho before the forces see it (the symplectic Euler step).
    pub advance_dt: Option<f32>,
    pub eos: Eos,
    /// The Riemann solver's pressure-jump term (R4, `riemann.rs`); None = off. It reads
    /// the pack's P/rho^2.
    pub riemann: Option<Riemann>,
}

/// d rho_a / dt = sum_b m_b v_ab . grad_a W_ab                              (eq 25)
///              + delta h c0 sum_b psi_ab . grad_a W_ab m_b / rho_b,       (delta-SPH)
/// psi_ab = 2 (rho_a - rho_b) r_ab / (|r_ab|^2 + eta^2) (Molteni & Colagrossi 2009), or
/// with Fourtakas et al. (2019) psi_ab = 2 (rho_ab - rho_ab^H) r_ab / (|r_ab|^2 + eta^2),
/// rho_ab^H = `hydro` . r_ab the hydrostatic part (zero `hydro`: Molteni). Units
/// kg/(m^2 s). `diffusion` is delta h c0 (m^2/s), 0 to switch the term off.
/// Four pairs at a time from the list ([`continuity_rate_x4`]), one at a time when
/// the list overflowed ([`continuity_rate_scalar`]).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn continuity_rate<K: Kernel>(
    k: K,
    pa: &NeighbourData,
    pack: &[NeighbourData],
    diffusion: f32,
    eta2: f32,
    hydro: Vec2,
    riemann: Option<Riemann>,
    neighbours: Neighbours,
) -> f32 {
    if neighbours.is_list() {
        continuity_rate_x4(k, pa, pack, diffusion, eta2, hydro, riemann, neighbours)
    } else {
        continuity_rate_scalar(k, pa, pack, diffusion, eta2, hydro, riemann, neighbours)
    }
}

/// The continuity rate (eq 25, with the delta-SPH term), one pair at a time.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn continuity_rate_scalar<K: Kernel>(
    k: K,
    pa: &NeighbourData,
    pack: &[NeighbourData],
    diffusion: f32,
    eta2: f32,
    hydro: Vec2,
    riemann: Option<Riemann>,
    neighbours: Neighbours,
) -> f32 {
    let mut sum = 0.0f32;
    let mut diff = 0.0f32;
    let mut jump = 0.0f32;
    neighbours.for_each(|b| {
        let pb = &pack[b];
        let r_ab = pa.pos - pb.pos;
        let r2 = r_ab.length_squared();
        let r = r2.sqrt();
        let grad_factor = k.grad_factor(r);
        let grad = r_ab * grad_factor;
        sum += pb.mass * (pa.vel - pb.vel).dot(grad);
        if diffusion > 0.0 {
            // Fourtakas et al. (2019) eq 14: the dynamic part rho_ab - rho_ab^H.
            let rho_ab = (pa.rho - pb.rho) - hydro.dot(r_ab);
            let psi_dot_grad = 2.0 * rho_ab * r_ab.dot(grad) / (r2 + eta2);
            diff += psi_dot_grad * pb.mass / pb.rho;
        }
        if let Some(rm) = &riemann {
            jump += rm.continuity_pair(pa, pb, r_ab, r, grad_factor);
        }
    });
    sum + diffusion * diff + riemann.map_or(0.0, |rm| rm.continuity_scale(pa.rho) * jump)
}

/// The continuity rate (eq 25, with the delta-SPH term) four neighbours b at a
/// time: lane i evaluates the scalar pair terms m_b v_ab . grad_a W_ab and
/// psi_ab . grad_a W_ab m_b / rho_b with the same f32 operations in the same order
/// (so bit for bit), summed per lane; the four lane sums are added at the end.
/// The padding lanes of the last group are masked off.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn continuity_rate_x4<K: Kernel>(
    k: K,
    pa: &NeighbourData,
    pack: &[NeighbourData],
    diffusion: f32,
    eta2: f32,
    hydro: Vec2,
    riemann: Option<Riemann>,
    neighbours: Neighbours,
) -> f32 {
    let (pax, pay) = (F4::splat(pa.pos.x), F4::splat(pa.pos.y));
    let (vax, vay) = (F4::splat(pa.vel.x), F4::splat(pa.vel.y));
    let (rho_a, eta2) = (F4::splat(pa.rho), F4::splat(eta2));
    let (hx, hy) = (F4::splat(hydro.x), F4::splat(hydro.y));
    let p_a = F4::splat(pa.p_over_rho2);
    let mut sum = F4::zero();
    let mut diff = F4::zero();
    let mut jump = F4::zero();
    neighbours.for_each4(pack, |pb| {
        // r_ab, |r_ab|^2 and grad_a W_ab = r_ab (dW/dr)/r.
        let (rx, ry) = (pax - pb.pos_x, pay - pb.pos_y);
        let r2 = rx * rx + ry * ry;
        let r = r2.sqrt();
        let gf = k.grad_factor_x4(r);
        let (gx, gy) = (rx * gf, ry * gf);
        // m_b v_ab . grad_a W_ab (eq 25).
        let v_dot_grad = (vax - pb.vel_x) * gx + (vay - pb.vel_y) * gy;
        sum = sum + pb.valid.keep(pb.mass * v_dot_grad);
        if diffusion > 0.0 {
            // psi_ab . grad_a W_ab m_b / rho_b (delta-SPH).
            // Fourtakas et al. (2019) eq 14: the dynamic part rho_ab - rho_ab^H.
            let rho_ab = (rho_a - pb.rho) - (hx * rx + hy * ry);
            let psi_dot_grad = F4::splat(2.0) * rho_ab * (rx * gx + ry * gy) / (r2 + eta2);
            diff = diff + pb.valid.keep(psi_dot_grad * pb.mass / pb.rho);
        }
        if let Some(rm) = &riemann {
            // (m_b / rho_b) (P_a - P_b - P_ab^H) dW/dr, as Riemann::continuity_pair  (R4-R5)
            jump = jump + pb.valid.keep(rm.continuity_pair_x4(p_a, rho_a, pb.p_over_rho2, pb.rho, pb.mass, (rx, ry), r, gf));
        }
    });
    sum.sum() + diffusion * diff.sum() + riemann.map_or(0.0, |rm| rm.continuity_scale(pa.rho) * jump.sum())
}

/// rho_a = sum_b m_b W_ab, self included (eq 8). Units kg/m^2. Four pairs at a
/// time from the list, one at a time when it overflowed.
#[inline(always)]
fn summation_density<K: Kernel>(k: K, pa: &NeighbourData, pack: &[NeighbourData], neighbours: Neighbours) -> f32 {
    if neighbours.is_list() {
        summation_density_x4(k, pa, pack, neighbours)
    } else {
        summation_density_scalar(k, pa, pack, neighbours)
    }
}

/// The summation density (eq 8), one pair at a time.
#[inline(always)]
fn summation_density_scalar<K: Kernel>(k: K, pa: &NeighbourData, pack: &[NeighbourData], neighbours: Neighbours) -> f32 {
    let mut sum = 0.0f32;
    neighbours.for_each(|b| {
        let pb = &pack[b];
        let r2 = (pa.pos - pb.pos).length_squared();
        sum += pb.mass * k.w(r2.sqrt());
    });
    sum
}

/// The summation density (eq 8) four neighbours b at a time: lane i is the scalar
/// m_b W_ab bit for bit, summed per lane, the lane sums added at the end. The padding
/// lanes (particle a itself, W(0) != 0) are masked off.
#[inline(always)]
fn summation_density_x4<K: Kernel>(k: K, pa: &NeighbourData, pack: &[NeighbourData], neighbours: Neighbours) -> f32 {
    let (pax, pay) = (F4::splat(pa.pos.x), F4::splat(pa.pos.y));
    let mut sum = F4::zero();
    neighbours.for_each4(pack, |pb| {
        let (rx, ry) = (pax - pb.pos_x, pay - pb.pos_y);
        let r2 = rx * rx + ry * ry;
        sum = sum + pb.valid.keep(pb.mass * k.w_x4(r2.sqrt()));
    });
    sum.sum()
}

/// The density pass. For each particle a: builds its neighbour list (into `list`),
/// evaluates the continuity rate (eq 25, into `drho`; committed into `rho` when
/// `advance_dt` is set) or the summation density (eq 8, into `rho`, `drho` = 0), and
/// writes `out[a]`: `pack[a]` with the density the forces see and its EOS terms
/// P/rho^2 (eq 35/36, for eq 32) and c. With `walls` (dynamic boundaries) the wall
/// particles' part of the same sum is added before the commit
/// ([`WallGeometry::fluid_term`]). The continuity's velocity terms read `moving`:
/// `pack`, or its copy at the transport velocity v + dv (`sim::transport_continuity`).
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
    walls: Option<&WallGeometry>,
    moving: &[NeighbourData],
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
            let va = moving[a].vel;
            let wall_term = walls.map_or(0.0, |w| w.fluid_term(k, w.cell(grid.cell_of[a], pa.pos), pa.pos, va, dp.summation));
            let rho_seen = if dp.summation {
                let sum = summation_density(k, pa, pack, neighbours) + wall_term;
                // Eq 8a: a support the free surface cuts reads rho0, not its deficit.
                let s = if dp.free_surface { (sum * dp.summation_scale).max(dp.eos.rest_density) } else { sum };
                *rho_a = s;
                *drho_a = 0.0;
                s
            } else {
                let rate = continuity_rate(k, &moving[a], moving, dp.diffusion, dp.eta2, dp.hydro, dp.riemann, neighbours) + wall_term;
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::bin::{test_state, NEIGHBOUR_CAP};
    use crate::sim::kernel::{CubicSpline, Gaussian, WendlandC2};

    /// The four-lane loops give the scalar loops' sums up to the summation order:
    /// within a few f32 roundings of the sum of the terms' magnitudes.
    fn check<K: Kernel>(k: K) {
        let (grid, pos, pack, list) = test_state(k.support());
        let support2 = k.support() * k.support();
        let (mut lists, mut overflowed) = (0, 0);
        for a in 0..pack.len() {
            let nb = list.of(a, &grid, &pos, support2);
            if !nb.is_list() {
                overflowed += 1;
                continue;
            }
            lists += 1;
            let tol = |scale: f32| 8.0 * f32::EPSILON * scale * NEIGHBOUR_CAP as f32;
            // Molteni (hydro = 0) and Fourtakas (rho0 g / c0^2 of water at c0 = 30 m/s).
            // With and without the Riemann solver's pressure-jump term (R4).
            let rm = Riemann { limiter: 3.0, rest_density: 1000.0, c0: 30.0, hydro: Vec2::new(0.0, -9810.0), approaching: true };
            for (diffusion, hydro, riemann) in
                [(0.0f32, Vec2::ZERO, None), (0.3, Vec2::ZERO, None), (0.3, Vec2::new(0.0, -10.9), None), (0.0, Vec2::ZERO, Some(rm))]
            {
                let s = continuity_rate_scalar(k, &pack[a], &pack, diffusion, 1e-4, hydro, riemann, nb);
                let v = continuity_rate_x4(k, &pack[a], &pack, diffusion, 1e-4, hydro, riemann, nb);
                // The scale: the same sum of absolute pair terms.
                let mut scale = 0.0f32;
                nb.for_each(|b| {
                    let pb = &pack[b];
                    let r = pack[a].pos - pb.pos;
                    let g = r * k.grad_factor(r.length());
                    scale += (pb.mass * (pack[a].vel - pb.vel).dot(g)).abs();
                    scale += diffusion * (2.0 * (pack[a].rho - pb.rho) * r.dot(g) / (r.length_squared() + 1e-4) * pb.mass / pb.rho).abs();
                    if let Some(rm) = riemann {
                        scale += (rm.continuity_scale(pack[a].rho)
                            * rm.continuity_pair(&pack[a], pb, r, r.length(), k.grad_factor(r.length())))
                        .abs();
                    }
                });
                assert!((s - v).abs() <= tol(scale) + f32::MIN_POSITIVE, "particle {a}, diffusion {diffusion}: scalar {s}, x4 {v}");
            }
            let s = summation_density_scalar(k, &pack[a], &pack, nb);
            let v = summation_density_x4(k, &pack[a], &pack, nb);
            assert!((s - v).abs() <= tol(s), "particle {a}: scalar {s}, x4 {v}");
        }
        assert!(lists > 1000 && overflowed > 0, "{lists} lists, {overflowed} overflowed");
    }

    #[test]
    fn four_lane_and_scalar_density_loops_agree() {
        check(WendlandC2::new(0.1));
        check(CubicSpline::new(0.1));
        check(Gaussian::new(0.1));
    }
}
