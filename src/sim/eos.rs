//! Equations of state (docs/physics.md, "Equation of state"; seed eq 35-37 and 48).

use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum EosKind {
    /// Tait: P = B ((rho/rho0)^gamma - 1), B = rho0 c0^2 / gamma (eq 35, eq 48).
    #[default]
    Tait,
    /// Linear: P = c0^2 (rho - rho0) (eq 36).
    Linear,
}

/// An equation of state with its constants resolved.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Eos {
    pub kind: EosKind,
    /// Rest density rho0, kg/m^2 (2D).
    pub rest_density: f32,
    /// Reference sound speed c0, m/s.
    pub c0: f32,
    /// Tait exponent gamma (7 for water).
    pub gamma: f32,
    /// The pressure floor P_min of (F1), Pa (`eos.pressure_floor`); [`Eos::NO_FLOOR`]
    /// when the scene sets none.
    pub floor: f32,
}

impl Eos {
    /// No pressure floor: max(P, f32::MIN) is P for every finite P, bit for bit (the
    /// GPU's `eos_pressure` takes the same number, so both stay identical without one).
    pub const NO_FLOOR: f32 = f32::MIN;

    /// Has a pressure floor.
    pub fn has_floor(&self) -> bool {
        self.floor > Self::NO_FLOOR
    }

    /// The density at which the pressure reaches the floor (the inverse EOS at P_min),
    /// kg/m^2; f32::MIN without a floor (no density, a negative one included, is below
    /// it). Below it a particle feels no force from its own pressure, so the blow-up
    /// guard reads its density error at this density (`time_step::density_error`).
    pub fn floor_density(&self) -> f32 {
        if self.has_floor() {
            self.density_for_pressure(self.floor)
        } else {
            f32::MIN
        }
    }

    /// Tait stiffness B = rho0 c0^2 / gamma, Pa (eq 48). For the linear EOS this is
    /// the equivalent bulk modulus rho0 c0^2.
    pub fn stiffness_b(&self) -> f32 {
        match self.kind {
            EosKind::Tait => self.rest_density * self.c0 * self.c0 / self.gamma,
            EosKind::Linear => self.rest_density * self.c0 * self.c0,
        }
    }

    /// c0 from a given Tait stiffness B (eq 48 inverted), m/s.
    pub fn c0_from_b(kind: EosKind, b: f32, rest_density: f32, gamma: f32) -> f32 {
        match kind {
            EosKind::Tait => (b * gamma / rest_density).sqrt(),
            EosKind::Linear => (b / rest_density).sqrt(),
        }
    }

    /// Pressure P(rho), Pa: eq 35/36, raised to the floor P_min where the scene sets
    /// one (F1, docs/pressure.md "Pressure floor").
    #[inline(always)]
    pub fn pressure(&self, rho: f32) -> f32 {
        let p = match self.kind {
            EosKind::Tait => {
                let b = self.rest_density * self.c0 * self.c0 / self.gamma;
                b * (pow_exponent(rho / self.rest_density, self.gamma) - 1.0)
            }
            EosKind::Linear => self.c0 * self.c0 * (rho - self.rest_density),
        };
        // (F1): P = max(P_EOS, P_min), written so that a NaN stays NaN (f32::max would
        // return the floor) and P is P bit for bit where P_min is NO_FLOOR.
        if p < self.floor {
            self.floor
        } else {
            p
        }
    }

    /// Local sound speed c = sqrt(dP/drho), m/s. Tait: c0 (rho/rho0)^((gamma-1)/2).
    #[inline(always)]
    pub fn sound_speed(&self, rho: f32) -> f32 {
        match self.kind {
            EosKind::Tait => self.c0 * pow_exponent((rho / self.rest_density).max(0.0), 0.5 * (self.gamma - 1.0)),
            EosKind::Linear => self.c0,
        }
    }

    /// Density that gives pressure `p` (the inverse EOS without the floor), kg/m^2;
    /// used to start a scene pre-pressurised (hydrostatic start, the drop's initial
    /// pressure).
    pub fn density_for_pressure(&self, p: f32) -> f32 {
        match self.kind {
            EosKind::Tait => {
                let b = self.stiffness_b();
                self.rest_density * (1.0 + p / b).max(0.0).powf(1.0 / self.gamma)
            }
            EosKind::Linear => self.rest_density + p / (self.c0 * self.c0),
        }
    }
}

/// x^e, by multiplication when e is a small whole number (gamma = 7 gives x^7 in P
/// and x^3 in c: a few multiplies instead of a powf per particle), powf otherwise.
#[inline(always)]
fn pow_exponent(x: f32, e: f32) -> f32 {
    if e == 7.0 {
        let x2 = x * x;
        x2 * x2 * x2 * x
    } else if e == 3.0 {
        x * x * x
    } else if e.fract() == 0.0 && e.abs() <= 16.0 {
        x.powi(e as i32)
    } else {
        x.powf(e)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inverse_eos_round_trips() {
        for kind in [EosKind::Tait, EosKind::Linear] {
            let eos = Eos { kind, rest_density: 1000.0, c0: 88.6, gamma: 7.0, floor: Eos::NO_FLOOR };
            for p in [0.0f32, 1.0e3, 3.9e4, -5.0e3] {
                let rho = eos.density_for_pressure(p);
                let back = eos.pressure(rho);
                assert!((back - p).abs() < 1e-3 * eos.stiffness_b() * 1e-3 + 1.0, "{kind:?} p={p} back={back}");
            }
        }
    }

    #[test]
    fn the_floor_raises_tension_to_it_and_leaves_the_rest() {
        for kind in [EosKind::Tait, EosKind::Linear] {
            let free = Eos { kind, rest_density: 1000.0, c0: 20.0, gamma: 7.0, floor: Eos::NO_FLOOR };
            assert!(!free.has_floor() && free.floor_density() == f32::MIN);
            assert!(free.pressure(f32::NAN).is_nan() && Eos { floor: 0.0, ..free }.pressure(f32::NAN).is_nan(), "a NaN stays NaN");
            for floor in [0.0f32, -5.0e3] {
                let eos = Eos { floor, ..free };
                for rho in [500.0f32, 900.0, 990.0, 1000.0, 1010.0, 1200.0] {
                    let (p, p_free) = (eos.pressure(rho), free.pressure(rho));
                    assert_eq!(p, p_free.max(floor), "{kind:?} floor {floor} rho {rho}");
                }
                // The floor's density is where the EOS meets it: rho0 for P_min = 0.
                let rho_f = eos.floor_density();
                assert!((free.pressure(rho_f) - floor).abs() < 1.0, "{kind:?}: P({rho_f}) = {}", free.pressure(rho_f));
                assert!(floor != 0.0 || rho_f == 1000.0);
            }
        }
    }

    #[test]
    fn whole_exponents_match_powf() {
        for e in [1.0f32, 2.0, 3.0, 4.0, 7.0, 2.5, 0.5] {
            for x in [0.0f32, 0.5, 0.97, 1.0, 1.013, 1.2, 2.0] {
                let (fast, slow) = (pow_exponent(x, e), x.powf(e));
                assert!((fast - slow).abs() <= 4.0 * f32::EPSILON * slow.abs(), "{x}^{e}: {fast} vs {slow}");
            }
        }
    }

    #[test]
    fn b_and_c0_are_linked_by_eq_48() {
        let eos = Eos { kind: EosKind::Tait, rest_density: 1000.0, c0: 280.0, gamma: 7.0, floor: Eos::NO_FLOOR };
        let b = eos.stiffness_b();
        assert!((b - 1000.0 * 280.0 * 280.0 / 7.0).abs() < 1.0);
        let c0 = Eos::c0_from_b(EosKind::Tait, b, 1000.0, 7.0);
        assert!((c0 - 280.0).abs() < 1e-3);
    }
}
