//! XSPH velocity smoothing (eq 40, Monaghan 1989; docs/physics.md "XSPH"):
//! dr_a/dt = v_a + eps sum_b (m_b / rhobar_ab) (v_b - v_a) W_ab.
//! Only positions move with the smoothed velocity; the momentum equation keeps v.
//!
//! The sum runs in the force pass (`forces::forces`), fused with the momentum
//! equation: it reads the same neighbours and the same pack (the densities the
//! forces see), so one neighbour loop serves both instead of two.

use super::NeighbourData;
use glam::Vec2;

/// One pair's term of the XSPH sum (eq 40), without eps: (m_b / rhobar_ab) (v_b - v_a) W_ab, m/s.
/// `w` is W_ab (0 outside the support).
#[inline(always)]
pub fn pair_term(pa: &NeighbourData, pb: &NeighbourData, w: f32) -> Vec2 {
    let rho_bar = 0.5 * (pa.rho + pb.rho);
    (pb.vel - pa.vel) * (pb.mass / rho_bar * w)
}

/// The correction eps sum_b (...) from the summed pair terms, m/s.
#[inline(always)]
pub fn correction(sum: Vec2, eps: f32) -> Vec2 {
    sum * eps
}
