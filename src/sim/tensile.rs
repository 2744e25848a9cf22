//! Artificial pressure against the tensile instability (docs/pressure.md "Artificial
//! pressure"): Monaghan (2000), "SPH without a tensile instability", J. Comput. Phys.
//! 159, 290-311, section 4 and its fluid tests, with the small positive-pressure part
//! of Gray, Monaghan & Swift (2001), Comput. Methods Appl. Mech. Engrg. 190, 6641-6662
//! (the form of PySPH's `MomentumEquation(tensile_correction=True)`). The pressure
//! term of the momentum equation (eq 32) gains a short-range repulsion
//!
//!   P_a/rho_a^2 + P_b/rho_b^2  ->  P_a/rho_a^2 + P_b/rho_b^2 + R_ab f_ab^n      (T1)
//!   f_ab = W(r_ab) / W(dx),  n = 4                                               (T2)
//!   R_ab = R_a + R_b,  R_a = eps |P_a| / rho_a^2 for P_a < 0,
//!                      R_a = eps+ P_a / rho_a^2  for P_a > 0                     (T3)
//!
//! Under tension (P < 0) the pressure term pulls neighbours together, and the SPH
//! pair force then clumps particles into pairs and strings (the tensile instability:
//! the suction pockets and voids of a WCSPH impact or free surface). R f^n grows
//! steeply as a pair closes below the initial spacing dx (f = 1 there, n = 4) and
//! pushes it apart, with no effect on pairs at dx or beyond; the pair term stays
//! antisymmetric, so momentum is still conserved exactly. eps = `tensile.epsilon`
//! (Monaghan: 0.2 for fluids), eps+ = `tensile.epsilon_positive` (Gray et al.: 0.01).
//! Fluid-fluid and fluid-wall pairs alike (the walls' P from their own density).

use super::kernel::x4::{F4, M4};

/// The constants of (T1)-(T3).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tensile {
    /// eps for P < 0.
    pub negative: f32,
    /// eps+ for P > 0.
    pub positive: f32,
    /// 1 / W(dx), m^2.
    pub inv_w_dx: f32,
}

impl Tensile {
    /// All zero: adds nothing (a stand-in where the term is compiled out).
    pub const OFF: Self = Self { negative: 0.0, positive: 0.0, inv_w_dx: 0.0 };

    /// R_a of (T3) from P_a / rho_a^2 (m^4/(kg s^2)).
    #[inline(always)]
    pub fn r(&self, p_over_rho2: f32) -> f32 {
        if p_over_rho2 > 0.0 {
            self.positive * p_over_rho2
        } else {
            (-self.negative) * p_over_rho2
        }
    }

    /// R_ab f_ab^4 of (T1)-(T2) for the pair's P/rho^2 and W_ab (1/m^2).
    #[inline(always)]
    pub fn term(&self, p_a: f32, p_b: f32, w: f32) -> f32 {
        let f = w * self.inv_w_dx;
        let f2 = f * f;
        (self.r(p_a) + self.r(p_b)) * (f2 * f2)
    }

    /// `term` of four pairs, lane by lane with the same operations.
    #[inline(always)]
    pub fn term_x4(&self, p_a: F4, p_b: F4, w: F4) -> F4 {
        let r = |p: F4| -> F4 {
            let positive: M4 = F4::zero().lt(p);
            positive.select(F4::splat(self.positive) * p, F4::splat(-self.negative) * p)
        };
        let f = w * F4::splat(self.inv_w_dx);
        let f2 = f * f;
        (r(p_a) + r(p_b)) * (f2 * f2)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_term_repels_only_below_the_spacing_and_mostly_under_tension() {
        let t = Tensile { negative: 0.2, positive: 0.01, inv_w_dx: 0.5 };
        // At W = W(dx): f = 1, R_ab = 0.2 * 3 + 0.01 * 1.
        assert!((t.term(-3.0, 1.0, 2.0) - 0.61).abs() < 1e-6);
        // Farther than dx (W below W(dx)) it fades as f^4.
        assert!((t.term(-3.0, 1.0, 1.0) - 0.61 / 16.0).abs() < 1e-6);
        // Always a repulsion (R >= 0), twenty times weaker for compression.
        let (compressed, tension) = (t.term(1.0, 1.0, 2.0), t.term(-1.0, -1.0, 2.0));
        assert!(compressed > 0.0 && (tension - 20.0 * compressed).abs() < 1e-6, "{compressed} {tension}");
        let lanes = t.term_x4(F4::from_array([-3.0, 1.0, 0.0, -1.0]), F4::from_array([1.0, 1.0, 0.0, -1.0]), F4::splat(2.0));
        let scalar = [t.term(-3.0, 1.0, 2.0), t.term(1.0, 1.0, 2.0), t.term(0.0, 0.0, 2.0), t.term(-1.0, -1.0, 2.0)];
        assert_eq!(lanes.to_array(), scalar);
    }
}
