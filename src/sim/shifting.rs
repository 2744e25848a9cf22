//! Particle shifting (docs/pressure.md "Particle shifting"): Fickian shifting after Lind
//! et al. (2012, J. Comput. Phys. 231, eq 9-11), with the diffusion coefficient of
//! Skillen et al. (2013, Comput. Methods Appl. Mech. Engrg. 265) and the free-surface
//! treatment of DualSPHysics (Crespo et al. 2015, Comput. Phys. Commun. 187;
//! `JSphCpu::RunShifting`). A fluid particle a drifts, besides v dt, by
//!
//!   dr_a = -A h |v_a| dt f_a grad C_a                                       (S1)
//!   grad C_a = sum_b (m_b / rho_b) grad_a W_ab                              (S2)
//!   div r_a = - sum_b (m_b / rho_b) r_ab . grad_a W_ab                      (S3)
//!   f_a = 0 for div r_a < T, else min(1, (div r_a - T) / (2 - T))           (S4)
//!
//! over the fluid and the particle walls within the support (b = a adds nothing).
//! A particle with a wall particle within its support is shifted only with
//! `shifting.near_walls = true` (DualSPHysics' ShiftMode "full"); by default it is
//! kept in place (its "nobound": near any wall particle, a moving obstacle's too):
//! the walls' density, and so their volume m / rho, follows the fluid's pressure
//! rather than its spacing, so near a wall grad C reads the walls' compression as a
//! gap and pulls the fluid against the wall under an impact (measured on the Lobovsky
//! dam break at dx = 5 mm: P1's plateau 30 % high shifted there, 11 % kept in place).
//! grad C (1/m) points up the particles' concentration: the shift moves a particle
//! out of clusters and into gaps, which keeps the distribution regular where the flow
//! stretches it (the disorder behind WCSPH's pressure noise and its tensile clumping).
//! div r (S3, Lee et al. 2008) is 2 inside a 2D fluid and falls towards 1 at a free
//! surface, where grad C points into the fluid and a shift would pull the surface
//! outwards: (S4) switches it off below T (`shifting.free_surface`, 1.5) and ramps
//! it in above (capped at 1 where compression takes div r past 2). A =
//! `shifting.coefficient` (Skillen et al.: 1-6; DualSPHysics recommends 2), h the
//! smoothing length.
//!
//! The shift rides as a velocity, u_s = dr / dt = -A h |v_a| f_a grad C_a (m/s), added
//! to the XSPH correction: the drift is r += dt (v + xsph + u_s) and the momentum
//! equation keeps v, as with XSPH. Like DualSPHysics, the fields are not corrected by
//! a Taylor expansion for the move (Lind et al.'s optional step). The sums run in the
//! force pass, fused with the momentum equation (`forces::forces`), over the force
//! pack's densities.

use glam::Vec2;

/// The parameters of (S1)-(S4).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShiftParams {
    /// A, dimensionless.
    pub coefficient: f32,
    /// T, the free-surface threshold on div r.
    pub free_surface: f32,
    /// Whether a particle with a wall particle within its support is shifted
    /// (`shifting.near_walls`; DualSPHysics' ShiftMode full) or kept in place (its
    /// ShiftMode nobound).
    pub near_walls: bool,
    /// h, m.
    pub h: f32,
}

/// div r of a particle inside a 2D fluid: the top of the ramp (S4).
pub const INTERIOR_DIV_R: f32 = 2.0;

/// The running sums (S2) and (S3) of one particle.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Concentration {
    /// grad C, 1/m.
    pub grad: Vec2,
    /// div r, dimensionless.
    pub div_r: f32,
    /// A wall particle lies within the support.
    pub near_wall: bool,
}

impl Concentration {
    /// Adds neighbour b: `r_ab` = x_a - x_b, `r2` = |r_ab|^2, `grad_factor` = (dW/dr)/r
    /// at r = |r_ab| (so grad_a W_ab = r_ab grad_factor), `volume` = m_b / rho_b (m^2).
    #[inline(always)]
    pub fn add(&mut self, r_ab: Vec2, r2: f32, grad_factor: f32, volume: f32) {
        let g = grad_factor * volume;
        self.grad += r_ab * g;
        self.div_r -= r2 * g;
    }

    pub fn merge(self, o: Self) -> Self {
        Self { grad: self.grad + o.grad, div_r: self.div_r + o.div_r, near_wall: self.near_wall || o.near_wall }
    }
}

/// The free-surface factor f_a of (S4).
#[inline(always)]
pub fn surface_factor(div_r: f32, free_surface: f32) -> f32 {
    if div_r < free_surface {
        0.0
    } else {
        ((div_r - free_surface) / (INTERIOR_DIV_R - free_surface)).min(1.0)
    }
}

/// The shifting velocity u_s = -A h |v_a| f_a grad C_a (S1 over dt), m/s, of a particle
/// moving at `vel` (m/s) with the sums `c`.
#[inline(always)]
pub fn velocity(c: Concentration, vel: Vec2, p: ShiftParams) -> Vec2 {
    if c.near_wall && !p.near_walls {
        return Vec2::ZERO;
    }
    let f = surface_factor(c.div_r, p.free_surface);
    c.grad * (-p.coefficient * p.h * vel.length() * f)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::kernel::{Kernel, WendlandC2};

    /// Sums (S2)-(S3) at the origin over a square lattice of spacing dx, with the
    /// particles inside `keep`.
    fn lattice_sums(dx: f32, h: f32, keep: impl Fn(Vec2) -> bool, nudge: Vec2) -> Concentration {
        let k = WendlandC2::new(h);
        let mut c = Concentration::default();
        let volume = dx * dx;
        for i in -6..=6 {
            for j in -6..=6 {
                let b = Vec2::new(i as f32, j as f32) * dx + if (i, j) == (1, 0) { nudge } else { Vec2::ZERO };
                if !keep(b) {
                    continue;
                }
                let r_ab = -b;
                let r2 = r_ab.length_squared();
                if r2 < k.support() * k.support() {
                    c.add(r_ab, r2, k.grad_factor(r2.sqrt()), volume);
                }
            }
        }
        c
    }

    #[test]
    fn a_regular_lattice_is_not_shifted_and_reads_div_r_two() {
        let c = lattice_sums(0.1, 0.13, |_| true, Vec2::ZERO);
        assert!(c.grad.length() < 1e-4, "{:?}", c.grad);
        // 2 up to the lattice sum's quadrature error (1.948 for Wendland at h = 1.3 dx).
        assert!((c.div_r - 2.0).abs() < 0.06, "div r = {}", c.div_r);
        let p = ShiftParams { coefficient: 2.0, free_surface: 1.5, h: 0.13, near_walls: true };
        assert!(velocity(c, Vec2::new(1.0, 0.0), p).length() < 1e-4);
    }

    #[test]
    fn a_crowded_side_pushes_the_particle_away() {
        // Neighbour (1, 0) moved halfway towards a: the shift points to -x.
        let c = lattice_sums(0.1, 0.13, |_| true, Vec2::new(-0.05, 0.0));
        let p = ShiftParams { coefficient: 2.0, free_surface: 1.5, h: 0.13, near_walls: true };
        let u = velocity(c, Vec2::new(0.0, 3.0), p);
        assert!(u.x < 0.0 && u.y.abs() < 1e-3 * u.x.abs(), "{u}");
        // Proportional to |v| and A; nothing at rest.
        let u2 = velocity(c, Vec2::new(0.0, 6.0), ShiftParams { coefficient: 1.0, ..p });
        assert!((u2 - u).length() < 1e-5 * u.length(), "{u2} vs {u}");
        assert_eq!(velocity(c, Vec2::ZERO, p), Vec2::ZERO);
    }

    #[test]
    fn near_a_wall_the_particle_is_kept_unless_near_walls_is_set() {
        let mut c = lattice_sums(0.1, 0.13, |_| true, Vec2::new(-0.05, 0.0));
        c.near_wall = true;
        let p = ShiftParams { coefficient: 2.0, free_surface: 1.5, h: 0.13, near_walls: false };
        assert_eq!(velocity(c, Vec2::new(1.0, 0.0), p), Vec2::ZERO);
        assert!(velocity(c, Vec2::new(1.0, 0.0), ShiftParams { near_walls: true, ..p }).x < 0.0);
    }

    #[test]
    fn a_free_surface_particle_is_not_shifted() {
        // Only the half plane y <= 0: a sits on the surface, grad C points down (into
        // the fluid) and div r is near 1: below T, no shift.
        let c = lattice_sums(0.1, 0.13, |b| b.y <= 0.0, Vec2::ZERO);
        assert!(c.grad.y < 0.0 && c.div_r < 1.5, "{c:?}");
        let p = ShiftParams { coefficient: 2.0, free_surface: 1.5, h: 0.13, near_walls: true };
        assert_eq!(velocity(c, Vec2::new(1.0, 0.0), p), Vec2::ZERO);
        // One layer under the surface the ramp lets part of it through.
        let c1 = lattice_sums(0.1, 0.13, |b| b.y <= 0.1 + 1e-4, Vec2::ZERO);
        let f = surface_factor(c1.div_r, 1.5);
        assert!(f > 0.0 && f < 1.0, "div r {} -> f {f}", c1.div_r);
    }
}
