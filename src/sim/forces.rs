//! Momentum equation with Monaghan artificial viscosity, gravity and the walls
//! (eq 32-34 and 41, docs/physics.md "Momentum"):
//! dv_a/dt = - sum_b m_b (P_a/rho_a^2 + P_b/rho_b^2 + Pi_ab) grad_a W_ab + g + f_wall.
//!
//! The XSPH sum (eq 40, `xsph.rs`) and particle shifting's sums (S2-S3,
//! `shifting.rs`) are fused into this loop when they are on: they read the same
//! neighbours and the same pack, so one pass over the pairs serves all three. Their
//! sum, the drift correction, is what the integrator adds to v in the drift.

use super::bin::{optional, CellGrid, NeighbourList, Neighbours, PAR_MIN_LEN};
use super::boundary::WallSet;
use super::dynamic_boundary::WallGeometry;
use super::kernel::x4::F4;
use super::kernel::Kernel;
use super::params::LennardJones;
use super::riemann::Riemann;
use super::shifting::{self, Concentration, ShiftParams};
use super::tensile::Tensile;
use super::time_step::{CflReduce, GuardBounds, GuardScan};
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
    /// The app's push/pull tool, while it is held (`pointer.rs`).
    pub pointer: Option<super::pointer::PointerForce>,
    /// Monaghan's (2000) artificial pressure (`tensile.rs`, T1-T3); None = off.
    pub tensile: Option<Tensile>,
    /// Zhang, Hu & Adams' (2017) Riemann-solver pressure (`riemann.rs`, R1-R3) in
    /// place of P_a/rho_a^2 + P_b/rho_b^2; None = off.
    pub riemann: Option<Riemann>,
}

/// What the force pass writes for one particle.
struct Derivs {
    acc: Vec2,
    /// The Lennard-Jones walls' part of `acc` (eq 41), m/s^2.
    lj_walls: Vec2,
    mu_max: f32,
    /// eps sum_b (...) of eq 40 (zero without XSPH), m/s.
    xsph: Vec2,
    /// The fluid's part of the shifting sums (zero without shifting).
    concentration: Concentration,
}

/// The corrections the drift adds to v: XSPH (eq 40) and particle shifting (S1).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DriftCorrection {
    /// XSPH epsilon; 0 = off.
    pub xsph_eps: f32,
    pub shifting: Option<ShiftParams>,
}

/// The momentum equation (and, with `XSPH`, the XSPH sum; with `SHIFT`, the shifting
/// sums) of particle a: four pairs at a time from the list ([`pair_sums_x4`]), one at
/// a time when the list overflowed ([`pair_sums_scalar`]); then gravity and the walls.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn derivs_at<K: Kernel, const XSPH: bool, const SHIFT: bool, const TENSILE: bool, const RIEMANN: bool>(
    k: K,
    a: usize,
    grid: &CellGrid,
    list: &NeighbourList,
    pack: &[NeighbourData],
    pos: &[Vec2],
    fp: ForceParams,
    walls: Option<LjWalls>,
    xsph_eps: f32,
) -> Derivs {
    let support2 = k.support() * k.support();
    let pa = pack[a];
    let neighbours = list.of(a, grid, pos, support2);
    let PairSums { mut acc, mu_abs_max, xsph_sum, concentration } = if neighbours.is_list() {
        pair_sums_x4::<K, XSPH, SHIFT, TENSILE, RIEMANN>(k, &pa, pack, fp, neighbours)
    } else {
        pair_sums_scalar::<K, XSPH, SHIFT, TENSILE, RIEMANN>(k, &pa, pack, fp, neighbours)
    };
    acc += fp.gravity;
    if let Some(pf) = fp.pointer {
        acc += pf.accel(pa.pos, pa.vel);
    }
    let mut lj_walls = Vec2::ZERO;
    if let Some(w) = walls {
        let cell = if w.same_cells { grid.cell_of[a] } else { w.set.grid.cell_index(pa.pos) };
        lj_walls = w.set.lennard_jones_in_cell(pa.pos, cell, w.lj);
        acc += lj_walls;
    }
    Derivs { acc, lj_walls, mu_max: mu_abs_max, xsph: xsph::correction(xsph_sum, xsph_eps), concentration }
}

/// The sums over the neighbours b of particle a.
struct PairSums {
    /// - sum_b m_b (P_a/rho_a^2 + P_b/rho_b^2 + Pi_ab) grad_a W_ab (eq 32), m/s^2.
    acc: Vec2,
    /// max_b |mu_ab| (eq 34), m/s.
    mu_abs_max: f32,
    /// sum_b (m_b / rhobar_ab) (v_b - v_a) W_ab (eq 40, without eps), m/s; zero without `XSPH`.
    xsph_sum: Vec2,
    /// grad C and div r over the fluid (S2-S3); zero without `SHIFT`.
    concentration: Concentration,
}

/// One pair's part of the momentum equation (eq 32, with Pi_ab of eq 33 and mu_ab of
/// eq 34, and with `fp.tensile` the artificial pressure R_ab f_ab^4 of T1): returns
/// (-m_b (P_a/rho_a^2 + P_b/rho_b^2 + Pi_ab [+ R_ab f_ab^4]) grad_a W_ab, |mu_ab|), in
/// m/s^2 and m/s. `grad_factor` is (dW/dr)/r at r = sqrt(r2), `w` is W_ab (read only
/// with `fp.tensile`). Shared by the scalar fluid loop and the dynamic walls; the
/// four-lane loop does the same operations.
#[inline(always)]
pub(crate) fn momentum_pair(
    pa: &NeighbourData,
    pb: &NeighbourData,
    r_ab: Vec2,
    r2: f32,
    grad_factor: f32,
    w: f32,
    fp: &ForceParams,
) -> (Vec2, f32) {
    let grad = r_ab * grad_factor;
    let v_ab = pa.vel - pb.vel;
    let vr = v_ab.dot(r_ab);
    // mu_ab = h v_ab . r_ab / (|r_ab|^2 + eta^2)                      (eq 34)
    let mu = fp.h * vr / (r2 + fp.eta2);
    // Pi_ab = (-alpha cbar mu + beta mu^2) / rhobar, approaching pairs only (eq 33).
    // Evaluated for every pair and selected, so the loop has no branch on the sign of
    // v_ab . r_ab (which is close to random, and a mispredicted branch per other pair).
    let c_bar = 0.5 * (pa.sound_speed + pb.sound_speed);
    let rho_bar = 0.5 * (pa.rho + pb.rho);
    let pi_approach = (-fp.alpha * c_bar * mu + fp.beta * mu * mu) / rho_bar;
    let pi = if vr < 0.0 { pi_approach } else { 0.0 };
    // P_a/rho_a^2 + P_b/rho_b^2 (eq 32), or the Riemann solver's 2 P* / (rho_a rho_b) (R3).
    let pressure = match &fp.riemann {
        Some(rm) => rm.momentum_term(pa, pb, vr, r2.sqrt()),
        None => pa.p_over_rho2 + pb.p_over_rho2,
    };
    let mut s = pressure + pi;
    if let Some(t) = &fp.tensile {
        s += t.term(pa.p_over_rho2, pb.p_over_rho2, w);
    }
    (-(grad * (pb.mass * s)), mu.abs())
}

/// The pair sums one pair at a time.
#[inline(always)]
fn pair_sums_scalar<K: Kernel, const XSPH: bool, const SHIFT: bool, const TENSILE: bool, const RIEMANN: bool>(
    k: K,
    pa: &NeighbourData,
    pack: &[NeighbourData],
    fp: ForceParams,
    neighbours: Neighbours,
) -> PairSums {
    let mut sum = Vec2::ZERO;
    let mut xsph_sum = Vec2::ZERO;
    let mut concentration = Concentration::default();
    let mut mu_abs_max = 0.0f32;
    neighbours.for_each(|b| {
        let pb = &pack[b];
        let r_ab = pa.pos - pb.pos;
        let r2 = r_ab.length_squared();
        let (w, grad_factor) = if XSPH || TENSILE { k.w_and_grad_factor(r2.sqrt()) } else { (0.0, k.grad_factor(r2.sqrt())) };
        let (acc_ab, mu_abs) = momentum_pair(pa, pb, r_ab, r2, grad_factor, w, &fp);
        sum += acc_ab;
        mu_abs_max = mu_abs_max.max(mu_abs);
        if XSPH {
            xsph_sum += xsph::pair_term(pa, pb, w);
        }
        if SHIFT {
            concentration.add(r_ab, r2, grad_factor, pb.mass / pb.rho);
        }
    });
    PairSums { acc: sum, mu_abs_max, xsph_sum, concentration }
}

/// The pair sums four neighbours b at a time. Lane i evaluates the scalar pair terms
/// with the same f32 operations in the same order (exact sqrt and division), so bit
/// for bit: grad_a W_ab, mu_ab (eq 34), Pi_ab (eq 33, approaching pairs selected),
/// the momentum term m_b (P_a/rho_a^2 + P_b/rho_b^2 + Pi_ab) grad_a W_ab (eq 32) and
/// the XSPH term (m_b / rhobar_ab) (v_b - v_a) W_ab (eq 40), the shifting terms
/// (m_b / rho_b) grad_a W_ab and its r_ab . (S2-S3). They are summed per
/// lane and the four lane sums added at the end (only the summation order differs
/// from the scalar loop). The padding lanes of the last group are masked off.
#[inline(always)]
fn pair_sums_x4<K: Kernel, const XSPH: bool, const SHIFT: bool, const TENSILE: bool, const RIEMANN: bool>(
    k: K,
    pa: &NeighbourData,
    pack: &[NeighbourData],
    fp: ForceParams,
    neighbours: Neighbours,
) -> PairSums {
    let (pax, pay) = (F4::splat(pa.pos.x), F4::splat(pa.pos.y));
    let (vax, vay) = (F4::splat(pa.vel.x), F4::splat(pa.vel.y));
    let (rho_a, c_a, p_a) = (F4::splat(pa.rho), F4::splat(pa.sound_speed), F4::splat(pa.p_over_rho2));
    let (h, eta2, neg_alpha, beta, half) = (F4::splat(fp.h), F4::splat(fp.eta2), F4::splat(-fp.alpha), F4::splat(fp.beta), F4::splat(0.5));
    let (mut sum_x, mut sum_y) = (F4::zero(), F4::zero());
    let (mut xsph_x, mut xsph_y) = (F4::zero(), F4::zero());
    let (mut grad_c_x, mut grad_c_y, mut div_r) = (F4::zero(), F4::zero(), F4::zero());
    let mut mu_abs_max = F4::zero();
    let tensile = fp.tensile.unwrap_or(Tensile::OFF);
    let riemann = fp.riemann.unwrap_or(Riemann::OFF);
    neighbours.for_each4(pack, |pb| {
        let (rx, ry) = (pax - pb.pos_x, pay - pb.pos_y);
        let r2 = rx * rx + ry * ry;
        let r = r2.sqrt();
        let (w, grad_factor) = if XSPH || TENSILE { k.w_and_grad_factor_x4(r) } else { (F4::zero(), k.grad_factor_x4(r)) };
        let (gx, gy) = (rx * grad_factor, ry * grad_factor);
        let (vx, vy) = (vax - pb.vel_x, vay - pb.vel_y);
        let vr = vx * rx + vy * ry;
        // mu_ab = h v_ab . r_ab / (|r_ab|^2 + eta^2)                      (eq 34)
        let mu = h * vr / (r2 + eta2);
        mu_abs_max = pb.valid.keep(mu.abs()).max_into(mu_abs_max);
        // Pi_ab = (-alpha cbar mu + beta mu^2) / rhobar for v_ab . r_ab < 0, else 0 (eq 33).
        let c_bar = half * (c_a + pb.sound_speed);
        let rho_bar = half * (rho_a + pb.rho);
        let pi_approach = (neg_alpha * c_bar * mu + beta * mu * mu) / rho_bar;
        let pi = vr.lt(F4::zero()).keep(pi_approach);
        // - m_b (P_a/rho_a^2 + P_b/rho_b^2 + Pi_ab [+ R_ab f_ab^4]) grad_a W_ab  (eq 32, T1)
        // P_a/rho_a^2 + P_b/rho_b^2, or the Riemann solver's (R3) as Riemann::momentum_term.
        let pressure = if RIEMANN { riemann.momentum_term_x4(p_a, rho_a, pb.p_over_rho2, pb.rho, vr, r) } else { p_a + pb.p_over_rho2 };
        let mut p_sum = pressure + pi;
        if TENSILE {
            p_sum = p_sum + tensile.term_x4(p_a, pb.p_over_rho2, w);
        }
        let s = pb.valid.keep(pb.mass * p_sum);
        sum_x = sum_x - gx * s;
        sum_y = sum_y - gy * s;
        if XSPH {
            // (m_b / rhobar_ab) (v_b - v_a) W_ab, as xsph::pair_term         (eq 40)
            let f = pb.valid.keep(pb.mass / rho_bar * w);
            xsph_x = xsph_x + (pb.vel_x - vax) * f;
            xsph_y = xsph_y + (pb.vel_y - vay) * f;
        }
        if SHIFT {
            // grad_factor (m_b / rho_b), as Concentration::add                 (S2-S3)
            let g = pb.valid.keep(grad_factor * (pb.mass / pb.rho));
            grad_c_x = grad_c_x + rx * g;
            grad_c_y = grad_c_y + ry * g;
            div_r = div_r - r2 * g;
        }
    });
    PairSums {
        acc: Vec2::new(sum_x.sum(), sum_y.sum()),
        mu_abs_max: mu_abs_max.max_lane(),
        xsph_sum: if XSPH { Vec2::new(xsph_x.sum(), xsph_y.sum()) } else { Vec2::ZERO },
        concentration: if SHIFT {
            Concentration { grad: Vec2::new(grad_c_x.sum(), grad_c_y.sum()), div_r: div_r.sum(), near_wall: false }
        } else {
            Concentration::default()
        },
    }
}

/// Monaghan's repulsive walls (eq 41) as the force pass reads them.
#[derive(Clone, Copy)]
pub struct LjWalls<'a> {
    pub set: &'a WallSet,
    pub lj: &'a LennardJones,
    /// The walls' grid has the fluid grid's cells: a fluid particle's cell from the bin
    /// is its cell of the walls' grid.
    pub same_cells: bool,
}

impl<'a> LjWalls<'a> {
    pub fn new(set: &'a WallSet, lj: &'a LennardJones, fluid_grid: &CellGrid) -> Self {
        Self { set, lj, same_cells: set.grid.same_cells(fluid_grid) }
    }
}

/// The walls the force pass adds: repulsive lines (eq 41) or dynamic wall particles
/// (their part of eq 32-34, with the walls' own viscosity parameters).
#[derive(Clone, Copy, Default)]
pub struct ForceWalls<'a> {
    pub lj: Option<LjWalls<'a>>,
    /// The walls' geometry, their pack (final for this evaluation) and parameters.
    pub dynamic: Option<(WallGeometry<'a>, &'a [NeighbourData], ForceParams)>,
}

/// What the force pass does with a particle once its derivatives are final: the step's
/// update of that particle, which reads nothing of any other particle, so it runs in
/// the same loop instead of passes of its own over the arrays.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Finish {
    /// Only the derivatives (a plain evaluation, or one whose kicks come later).
    Store,
    /// v += dt a, then r += dt (v + correction) into `pos_next` (the symplectic Euler step,
    /// eq 49, as `integrate::kick` then `integrate::drift`).
    KickDrift { dt: f32 },
    /// v += dt a and, with `density`, rho += dt drho (the leapfrog's closing half kick).
    Kick { dt: f32, density: bool },
}

/// The per-particle arrays the force pass writes.
pub struct ForceOut<'a> {
    /// m/s^2
    pub acc: &'a mut [Vec2],
    /// max_b |mu_ab|, m/s
    pub mu_max: &'a mut [f32],
    /// The drift correction: XSPH (eq 40) plus the shifting velocity (S1), m/s;
    /// empty: both off.
    pub xsph: &'a mut [Vec2],
    /// Kicked by [`Finish::KickDrift`] and [`Finish::Kick`], m/s.
    pub vel: &'a mut [Vec2],
    /// Read by the guard; kicked by [`Finish::Kick`] with `density`, kg/m^2.
    pub rho: &'a mut [f32],
    /// The drifted positions of [`Finish::KickDrift`] (m); may be empty otherwise.
    pub pos_next: &'a mut [Vec2],
    /// The walls' part of `acc` (m/s^2): their push on each particle, which the
    /// wall-face gauges read (`probe::point`); empty: not recorded.
    pub wall_push: &'a mut [Vec2],
}

/// What the CFL reduction and the blow-up guard found over the pass: the stored
/// derivatives' limit (`cfl_limit` of them) and the guard's scan of the positions
/// before any drift and the densities before any kick (`guard_scan` of them).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PassChecks {
    pub cfl: CflReduce,
    pub guard: GuardScan,
}

impl PassChecks {
    const EMPTY: Self = Self { cfl: CflReduce::EMPTY, guard: GuardScan::EMPTY };
    fn merge(self, b: Self) -> Self {
        Self { cfl: self.cfl.merge(b.cfl), guard: self.guard.merge(b.guard) }
    }
}

/// The force pass, one loop over the particles: each particle's acceleration (m/s^2)
/// and max_b |mu_ab| (m/s), the latter for the viscous time-step limit dt_cv, over
/// the neighbour lists the density pass built (`pos` are the positions they were
/// built from), with the walls' terms; with `out.xsph` non-empty (one entry per
/// particle) also the drift correction (m/s): the XSPH term eps sum_b (...) (eq 40)
/// and the shifting velocity (S1, fluid and particle walls). In the same loop:
/// the CFL reduction of the derivatives (with `drho`, the density pass's rates), the
/// guard's scan of `pos` and `out.rho`, then `finish`.
#[allow(clippy::too_many_arguments)]
pub fn forces<K: Kernel>(
    k: K,
    grid: &CellGrid,
    list: &NeighbourList,
    pos: &[Vec2],
    pack: &[NeighbourData],
    drho: &[f32],
    fp: ForceParams,
    walls: ForceWalls,
    drift: DriftCorrection,
    bounds: &GuardBounds,
    finish: Finish,
    out: ForceOut,
) -> PassChecks {
    // Each switch a const parameter of the loop, so a pass off costs nothing per pair.
    // A correction array with neither XSPH nor shifting on is written with zeros.
    let corrected = !out.xsph.is_empty();
    let shift = corrected && drift.shifting.is_some();
    let xsph = corrected && (drift.xsph_eps > 0.0 || !shift);
    macro_rules! run {
        ($($x:literal, $s:literal, $t:literal, $r:literal);*) => {
            match (xsph, shift, fp.tensile.is_some(), fp.riemann.is_some()) {
                $(($x, $s, $t, $r) => force_loop::<K, $x, $s, $t, $r>(k, grid, list, pos, pack, drho, fp, walls, drift, bounds, finish, out),)*
            }
        };
    }
    run!(false, false, false, false; true, false, false, false; false, true, false, false; true, true, false, false;
         false, false, true, false; true, false, true, false; false, true, true, false; true, true, true, false;
         false, false, false, true; true, false, false, true; false, true, false, true; true, true, false, true;
         false, false, true, true; true, false, true, true; false, true, true, true; true, true, true, true)
}

#[allow(clippy::too_many_arguments)]
fn force_loop<K: Kernel, const XSPH: bool, const SHIFT: bool, const TENSILE: bool, const RIEMANN: bool>(
    k: K,
    grid: &CellGrid,
    list: &NeighbourList,
    pos: &[Vec2],
    pack: &[NeighbourData],
    drho: &[f32],
    fp: ForceParams,
    walls: ForceWalls,
    drift: DriftCorrection,
    bounds: &GuardBounds,
    finish: Finish,
    out: ForceOut,
) -> PassChecks {
    let n = out.acc.len();
    assert!(out.mu_max.len() == n && out.vel.len() == n && out.rho.len() == n && pos.len() == n && drho.len() == n);
    if let Finish::KickDrift { .. } = finish {
        assert_eq!(out.pos_next.len(), n, "a drift needs pos_next");
    }
    (
        out.acc.par_iter_mut(),
        out.mu_max.par_iter_mut(),
        optional(out.xsph, n),
        out.vel.par_iter_mut(),
        out.rho.par_iter_mut(),
        optional(out.pos_next, n),
        optional(out.wall_push, n),
    )
        .into_par_iter()
        .enumerate()
        .with_min_len(PAR_MIN_LEN)
        .fold(
            || PassChecks::EMPTY,
            |mut checks, (a, (acc_a, mu_a, xsph_a, vel_a, rho_a, pos_next_a, wall_push_a))| {
                let d = derivs_at::<K, XSPH, SHIFT, TENSILE, RIEMANN>(k, a, grid, list, pack, pos, fp, walls.lj, drift.xsph_eps);
                let (mut acc, mut mu) = (d.acc, d.mu_max);
                let pa = &pack[a];
                let mut concentration = d.concentration;
                let mut push = d.lj_walls;
                if let Some((w, wall_pack, wall_fp)) = &walls.dynamic {
                    let cell = w.cell(grid.cell_of[a], pa.pos);
                    let wall_acc = w.force_term(k, cell, pa, wall_pack, wall_fp, &mut mu);
                    acc += wall_acc;
                    push += wall_acc;
                    if SHIFT {
                        concentration = concentration.merge(w.concentration_term(k, cell, pa, wall_pack));
                    }
                }
                let mut correction = d.xsph;
                if SHIFT {
                    correction += shifting::velocity(concentration, pa.vel, drift.shifting.expect("SHIFT is set with shifting"));
                }
                *acc_a = acc;
                *mu_a = mu;
                if let Some(w) = wall_push_a {
                    *w = push;
                }
                if let Some(x) = xsph_a {
                    *x = correction;
                }
                checks.cfl.add(a, acc, drho[a], mu);
                checks.guard.add(a, pos[a], *rho_a, bounds);
                match finish {
                    Finish::Store => {}
                    Finish::KickDrift { dt } => {
                        *vel_a += acc * dt;
                        let p = pos_next_a.expect("checked above");
                        *p = pos[a];
                        if XSPH || SHIFT {
                            *p += (*vel_a + correction) * dt;
                        } else {
                            *p += *vel_a * dt;
                        }
                    }
                    Finish::Kick { dt, density } => {
                        *vel_a += acc * dt;
                        if density {
                            *rho_a += drho[a] * dt;
                        }
                    }
                }
                checks
            },
        )
        .reduce(|| PassChecks::EMPTY, PassChecks::merge)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::bin::{test_state, NEIGHBOUR_CAP};
    use crate::sim::kernel::{CubicSpline, Gaussian, WendlandC2};

    /// The four-lane loop gives the scalar loop's sums up to the summation order
    /// (within a few f32 roundings of the sum of the terms' magnitudes), and the same
    /// max |mu_ab| exactly (the lanes' mu are the scalar mu bit for bit).
    fn check<K: Kernel, const XSPH: bool>(k: K) {
        let (grid, pos, pack, list) = test_state(k.support());
        let support2 = k.support() * k.support();
        let tensile = XSPH.then_some(Tensile { negative: 0.2, positive: 0.01, inv_w_dx: 1.0 / k.w(0.1) });
        let riemann = XSPH.then_some(Riemann { limiter: 3.0, rest_density: 1000.0, c0: 30.0, hydro: Vec2::ZERO, approaching: true });
        let fp =
            ForceParams { alpha: 0.1, beta: 0.2, h: k.support() / 2.0, eta2: 1e-4, gravity: Vec2::ZERO, pointer: None, tensile, riemann };
        let mut lists = 0;
        for a in 0..pack.len() {
            let nb = list.of(a, &grid, &pos, support2);
            if !nb.is_list() {
                continue;
            }
            lists += 1;
            let s = pair_sums_scalar::<K, XSPH, XSPH, XSPH, XSPH>(k, &pack[a], &pack, fp, nb);
            let v = pair_sums_x4::<K, XSPH, XSPH, XSPH, XSPH>(k, &pack[a], &pack, fp, nb);
            // Scales: the sums of the pair terms' magnitudes (the terms themselves, as
            // one-pair scalar sums).
            let (mut acc_scale, mut xsph_scale, mut grad_c_scale, mut div_scale) = (0.0f32, 0.0f32, 0.0f32, 0.0f32);
            nb.for_each(|b| {
                let one = Neighbours { list: &[b as u32], count: 1, ..nb };
                let t = pair_sums_scalar::<K, XSPH, XSPH, XSPH, XSPH>(k, &pack[a], &pack, fp, one);
                acc_scale += t.acc.abs().max_element();
                xsph_scale += t.xsph_sum.abs().max_element();
                grad_c_scale += t.concentration.grad.abs().max_element();
                div_scale += t.concentration.div_r.abs();
            });
            let tol = |scale: f32| 8.0 * f32::EPSILON * scale * NEIGHBOUR_CAP as f32 + f32::MIN_POSITIVE;
            assert!((s.acc - v.acc).abs().max_element() <= tol(acc_scale), "particle {a}: scalar {}, x4 {}", s.acc, v.acc);
            assert!((s.xsph_sum - v.xsph_sum).abs().max_element() <= tol(xsph_scale), "particle {a}: {} vs {}", s.xsph_sum, v.xsph_sum);
            let (cs, cv) = (s.concentration, v.concentration);
            assert!((cs.grad - cv.grad).abs().max_element() <= tol(grad_c_scale), "particle {a}: grad C {} vs {}", cs.grad, cv.grad);
            assert!((cs.div_r - cv.div_r).abs() <= tol(div_scale), "particle {a}: div r {} vs {}", cs.div_r, cv.div_r);
            assert_eq!(s.mu_abs_max, v.mu_abs_max, "particle {a}");
        }
        assert!(lists > 1000, "{lists} lists");
    }

    #[test]
    fn four_lane_and_scalar_force_loops_agree() {
        check::<_, true>(WendlandC2::new(0.1));
        check::<_, false>(WendlandC2::new(0.1));
        check::<_, true>(CubicSpline::new(0.1));
        check::<_, false>(Gaussian::new(0.1));
    }
}
