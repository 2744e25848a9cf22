//! A Riemann-solver pressure (docs/pressure.md "Riemann solver"): Zhang, Hu & Adams
//! (2017), "A weakly compressible SPH method based on a low-dissipation Riemann
//! solver", J. Comput. Phys. 335, 605-620, in the form of its authors' code
//! (SPHinXsys' `AcousticRiemannSolver`, its materials/riemann_solver.cpp, with
//! the reference impedance rho0 c0 of both sides). Each pair of particles is a
//! one-dimensional Riemann problem along the line between them; its linearised
//! (acoustic) solution replaces the pair's pressure P_a + P_b by 2 P* and adds a
//! velocity jump to the continuity equation:
//!
//!   u_ab  = (v_a - v_b) . (x_a - x_b) / |x_a - x_b|    (> 0: the pair separates)   (R1)
//!   dP_ab = rho0 c0 u_ab min(eta max(s u_ab / c0, 0), 1)                           (R2)
//!   dv_a/dt = - sum_b m_b (P_a + P_b - dP_ab) / (rho_a rho_b) grad_a W_ab          (R3)
//!   drho_a/dt = sum_b m_b v_ab . grad_a W_ab                                 (eq 25)
//!             + rho_a sum_b (m_b / rho_b) (P_a - P_b - P_ab^H) / (rho0 c0) dW/dr   (R4)
//!   P_ab^H = rho0 g . (x_a - x_b)   (`riemann.hydrostatic_correction`, else 0)     (R5)
//!
//! (R2) is the acoustic solver's dissipation rho0 c0 u_ab with the paper's
//! low-dissipation limiter eta = `riemann.limiter` (3 in the paper and SPHinXsys): it
//! grows as u_ab^2 for slow pairs and reaches the full acoustic value at |u_ab| = c0 /
//! eta. In the paper it acts on approaching pairs only (s = -1: its U_L > U_R;
//! SPHinXsys' `SMAX((ul - ur) / c, 0)` with ul - ur = -u_ab), raising their pressure (a
//! repulsion) and leaving expanding flow undamped, which is what makes it
//! low-dissipation: `riemann.dissipation = "approaching"`. sphlab's default reads it the
//! other way round, on separating pairs (s = +1, lowering their pressure: an attraction
//! that resists the separation), and every figure here is measured with that form,
//! which stays the default (`"separating"`) until the scenes are measured again with
//! the paper's: on the Lobovsky dam break at 2.5 mm the paper's form lets the run-up
//! jet clump and stops at t = 0.68 s where this one runs through (docs/pressure.md,
//! "Riemann solver").
//! The paper uses it in place of the artificial
//! viscosity (eq 33); here both can run (the Lobovsky dam break keeps its alpha = 0.1:
//! without any viscosity its floor is frictionless and P1 reads 54 % high). (R3) is the
//! symmetric form 2 P* / (rho_a rho_b) of the paper's momentum equation, so momentum
//! stays exactly conserved. (R4) is the pressure jump's part of its continuity equation, a density
//! diffusion driven by pressure differences (for the linear EOS, c0 (rho_a - rho_b) /
//! rho0 dW/dr per neighbour volume; about four times delta-SPH's 0.1 at r = dx,
//! h = 1.3 dx); its velocity part stays eq 25 (the paper weights it by rho_a / rho_b,
//! a difference of the density error, about 1 %). (R5) is Fourtakas et al.'s (2019)
//! correction of delta-SPH carried over to (R4): the hydrostatic pressure difference
//! of a pair is not diffused, only the dynamic part. Without it, (R4) diffuses the
//! hydrostatic gradient at the free surface, where the kernel is cut off, and the
//! hydrostatic column settles 9.7 % off rho0 g depth (0.2 % with it).
//!
//! Dynamic walls (the paper's dummy particles, Adami et al. 2012): a fluid-wall pair
//! takes the wall particle's own pressure (DBC or mDBC) in (R3) without the
//! dissipation dP (the limiter set to 0). SPHinXsys dissipates the wall-normal
//! velocity only, 2 (v_a - v_w) . n_w; taken along the pair instead (the walls here
//! carry no normals), the dissipation pulls every particle sliding along the floor
//! back towards the wall particles behind it and slows the Lobovsky surge (P1's onset
//! 49 % late at dx = 10 mm, 12 % without it). The walls take no part in (R4), as in
//! delta-SPH.

use super::kernel::x4::F4;
use super::NeighbourData;

/// The constants of (R1)-(R4).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Riemann {
    /// eta of (R2), dimensionless.
    pub limiter: f32,
    /// rho0, kg/m^2 (2D), and c0, m/s: the reference impedance rho0 c0 of (R2), (R4).
    pub rest_density: f32,
    pub c0: f32,
    /// rho0 g of (R5), Pa/m; zero without the correction or without gravity.
    pub hydro: glam::Vec2,
    /// (R2) acts on approaching pairs (the paper's form), else on separating ones
    /// (`riemann.dissipation`).
    pub approaching: bool,
}

/// P = (P/rho^2) rho^2 of a pack entry, Pa: the pressure the pack's EOS terms hold.
#[inline(always)]
fn pressure(p: &NeighbourData) -> f32 {
    p.p_over_rho2 * (p.rho * p.rho)
}

/// `pressure` of four pack entries from their P/rho^2 and rho.
#[inline(always)]
fn pressure_x4(p_over_rho2: F4, rho: F4) -> F4 {
    p_over_rho2 * (rho * rho)
}

impl Riemann {
    /// A stand-in where the solver is compiled out (never evaluated).
    pub const OFF: Self = Self { limiter: 0.0, rest_density: 1.0, c0: 1.0, hydro: glam::Vec2::ZERO, approaching: true };

    /// The fluid-wall pairs' constants: (R3) without the dissipation dP.
    pub fn for_walls(self) -> Self {
        Self { limiter: 0.0, ..self }
    }

    /// rho0 c0, kg/(m s) in 2D.
    #[inline(always)]
    pub fn impedance(&self) -> f32 {
        self.rest_density * self.c0
    }

    /// dP_ab of (R2) for u_ab (m/s), Pa: the limiter reads -u_ab with `approaching`
    /// (the paper's form), u_ab without.
    #[inline(always)]
    pub fn pressure_jump(&self, u: f32) -> f32 {
        let closing = if self.approaching { -u } else { u };
        self.impedance() * u * (self.limiter * (closing / self.c0).max(0.0)).min(1.0)
    }

    /// (P_a + P_b - dP_ab) / (rho_a rho_b) of (R3), m^4/(kg s^2), for the pair's packs
    /// (P = P/rho^2 rho^2), v_ab . r_ab = `vr` (m^2/s) and |r_ab| = `r` (m); a pair at
    /// r = 0 (a particle and itself) has u_ab = 0.
    #[inline(always)]
    pub fn momentum_term(&self, pa: &NeighbourData, pb: &NeighbourData, vr: f32, r: f32) -> f32 {
        let u = if r > 0.0 { vr / r } else { 0.0 };
        (pressure(pa) + pressure(pb) - self.pressure_jump(u)) / (pa.rho * pb.rho)
    }

    /// `momentum_term` of four pairs, lane by lane with the same operations.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub fn momentum_term_x4(&self, p_a: F4, rho_a: F4, p_b: F4, rho_b: F4, vr: F4, r: F4) -> F4 {
        let u = F4::zero().lt(r).keep(vr / r);
        let (pa, pb) = (pressure_x4(p_a, rho_a), pressure_x4(p_b, rho_b));
        let closing = if self.approaching { F4::zero() - u } else { u };
        let limit = (F4::splat(self.limiter) * (closing / F4::splat(self.c0)).max_into(F4::zero())).min(F4::splat(1.0));
        let jump = F4::splat(self.impedance()) * u * limit;
        (pa + pb - jump) / (rho_a * rho_b)
    }

    /// One pair's part of (R4) before its factor rho_a / (rho0 c0): (m_b / rho_b)
    /// (P_a - P_b - P_ab^H) dW/dr, for r_ab = x_a - x_b, `r` = |r_ab| and `grad_factor`
    /// = (dW/dr) / r.
    #[inline(always)]
    pub fn continuity_pair(&self, pa: &NeighbourData, pb: &NeighbourData, r_ab: glam::Vec2, r: f32, grad_factor: f32) -> f32 {
        let hydrostatic = self.hydro.x * r_ab.x + self.hydro.y * r_ab.y;
        pb.mass / pb.rho * ((pressure(pa) - pressure(pb)) - hydrostatic) * (r * grad_factor)
    }

    /// `continuity_pair` of four pairs (P/rho^2 and rho of each side, r_ab), lane by lane.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub fn continuity_pair_x4(&self, p_a: F4, rho_a: F4, p_b: F4, rho_b: F4, mass_b: F4, r_ab: (F4, F4), r: F4, grad_factor: F4) -> F4 {
        let (pa, pb) = (pressure_x4(p_a, rho_a), pressure_x4(p_b, rho_b));
        let hydrostatic = F4::splat(self.hydro.x) * r_ab.0 + F4::splat(self.hydro.y) * r_ab.1;
        mass_b / rho_b * ((pa - pb) - hydrostatic) * (r * grad_factor)
    }

    /// The factor rho_a / (rho0 c0) of (R4)'s sum, s/m.
    #[inline(always)]
    pub fn continuity_scale(&self, rho_a: f32) -> f32 {
        rho_a / self.impedance()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec2;

    const R: Riemann = Riemann { limiter: 3.0, rest_density: 1000.0, c0: 30.0, hydro: Vec2::ZERO, approaching: true };

    fn pack(rho: f32, p: f32) -> NeighbourData {
        NeighbourData { pos: Vec2::ZERO, vel: Vec2::ZERO, rho, p_over_rho2: p / (rho * rho), mass: 0.1, sound_speed: 30.0 }
    }

    #[test]
    fn dissipation_acts_on_approaching_pairs_and_saturates_at_the_acoustic_value() {
        // Separating pairs (u > 0) and pairs at rest: none.
        assert_eq!(R.pressure_jump(5.0), 0.0);
        assert_eq!(R.pressure_jump(0.0), 0.0);
        // Slow approach: rho0 c0 u (eta |u| / c0) = -rho0 eta u^2, a raised pressure.
        let u = -0.5;
        assert!((R.pressure_jump(u) + 1000.0 * 3.0 * u * u).abs() < 1e-2);
        // From |u| = c0 / eta on: the acoustic rho0 c0 u.
        assert!((R.pressure_jump(-20.0) + 1000.0 * 30.0 * 20.0).abs() < 1.0);
        // sphlab's default form (`riemann.dissipation = "separating"`): the mirror.
        let sep = Riemann { approaching: false, ..R };
        assert_eq!(sep.pressure_jump(-5.0), 0.0);
        assert!((sep.pressure_jump(0.5) - 1000.0 * 3.0 * 0.25).abs() < 1e-2);
        // Fluid-wall pairs: none; an approaching fluid pair repels more than P_a + P_b.
        let (a, w) = (pack(1000.0, 200.0), pack(1000.0, 100.0));
        assert_eq!(R.for_walls().momentum_term(&a, &w, -0.5 * 0.01, 0.01), 300.0 / 1e6);
        assert!(R.momentum_term(&a, &w, -0.5 * 0.01, 0.01) > 300.0 / 1e6);
        assert_eq!(R.momentum_term(&a, &w, 0.5 * 0.01, 0.01), 300.0 / 1e6);
        assert!(sep.momentum_term(&a, &w, 0.5 * 0.01, 0.01) < 300.0 / 1e6);
    }

    #[test]
    fn momentum_term_is_the_symmetric_pressure_sum_without_motion_and_four_lanes_agree() {
        let (a, b) = (pack(1010.0, 3000.0), pack(995.0, -800.0));
        let plain = R.momentum_term(&a, &b, 0.0, 0.01);
        assert!((plain - (3000.0 - 800.0) / (1010.0 * 995.0)).abs() < 1e-9);
        // The self pair (r = 0) stays finite.
        assert!(R.momentum_term(&a, &a, 0.0, 0.0).is_finite());
        for (vr, r, rm) in [(-0.02f32, 0.01f32, R), (0.0, 0.0, R), (0.001, 0.012, R), (0.3, 0.01, R), (-0.3, 0.01, R)]
            .into_iter()
            .chain([(0.3, 0.01, Riemann { approaching: false, ..R }), (-0.3, 0.01, Riemann { approaching: false, ..R })])
        {
            let s = rm.momentum_term(&a, &b, vr, r);
            let v = rm.momentum_term_x4(
                F4::splat(a.p_over_rho2),
                F4::splat(a.rho),
                F4::splat(b.p_over_rho2),
                F4::splat(b.rho),
                F4::splat(vr),
                F4::splat(r),
            );
            assert_eq!(v.to_array(), [s; 4], "vr {vr}, r {r}");
            let g = Riemann { hydro: Vec2::new(0.0, -9810.0), ..R };
            let r_ab = Vec2::new(0.6, 0.8) * r;
            let c = g.continuity_pair(&a, &b, r_ab, r, -2.0e4);
            let cv = g.continuity_pair_x4(
                F4::splat(a.p_over_rho2),
                F4::splat(a.rho),
                F4::splat(b.p_over_rho2),
                F4::splat(b.rho),
                F4::splat(b.mass),
                (F4::splat(r_ab.x), F4::splat(r_ab.y)),
                F4::splat(r),
                F4::splat(-2.0e4),
            );
            assert_eq!(cv.to_array(), [c; 4]);
        }
    }

    #[test]
    fn the_continuity_term_lowers_the_density_of_the_higher_pressure() {
        // dW/dr < 0: a particle at higher pressure than its neighbour loses density.
        let (hi, lo) = (pack(1010.0, 3000.0), pack(1000.0, 0.0));
        let r_ab = Vec2::new(0.01, 0.0);
        assert!(R.continuity_pair(&hi, &lo, r_ab, 0.01, -2.0e4) < 0.0);
        assert!(R.continuity_pair(&lo, &hi, -r_ab, 0.01, -2.0e4) > 0.0);
        // (R5): a hydrostatic difference (P_b = P_a + rho0 |g| dy below a) diffuses nothing.
        let g = Riemann { hydro: Vec2::new(0.0, -9810.0), ..R };
        let (above, below) = (pack(1000.0, 1000.0), pack(1000.0, 1000.0 + 9810.0 * 0.01));
        let (corrected, plain) = (
            g.continuity_pair(&above, &below, Vec2::new(0.0, 0.01), 0.01, -2.0e4),
            R.continuity_pair(&above, &below, Vec2::new(0.0, 0.01), 0.01, -2.0e4),
        );
        assert!(plain > 0.0 && corrected.abs() < 1e-4 * plain, "corrected {corrected}, plain {plain}");
    }
}
