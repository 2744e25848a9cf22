//! Time integration. The seed's semi-implicit (symplectic) Euler (eq 49):
//!   v^{n+1} = v^n + dt a^n,  rho^{n+1} = rho^n + dt drho^n,  r^{n+1} = r^n + dt (v^{n+1} + xsph^n),
//! and a second-order leapfrog, kick-drift-kick:
//!   v^{n+1/2} = v^n + dt/2 a^n,  r^{n+1} = r^n + dt (v^{n+1/2} + xsph^n),
//!   a^{n+1} = a(r^{n+1}, v^n + dt a^n),  v^{n+1} = v^{n+1/2} + dt/2 a^{n+1}
//! (the velocity a^{n+1} sees is predicted, since viscosity depends on v).

use super::bin::PAR_MIN_LEN;
use glam::Vec2;
use rayon::prelude::*;

/// v += dt a and rho += dt drho (a full kick, or a half kick with dt/2).
pub fn kick(vel: &mut [Vec2], rho: &mut [f32], acc: &[Vec2], drho: &[f32], dt: f32) {
    vel.par_iter_mut().zip(acc.par_iter()).with_min_len(PAR_MIN_LEN).for_each(|(v, a)| *v += *a * dt);
    if !drho.is_empty() {
        rho.par_iter_mut().zip(drho.par_iter()).with_min_len(PAR_MIN_LEN).for_each(|(r, d)| *r += d * dt);
    }
}

/// r += dt (v + xsph); `xsph` is empty when the XSPH pass is off.
pub fn drift(pos: &mut [Vec2], vel: &[Vec2], xsph: &[Vec2], dt: f32) {
    if xsph.is_empty() {
        pos.par_iter_mut().zip(vel.par_iter()).with_min_len(PAR_MIN_LEN).for_each(|(p, v)| *p += *v * dt);
    } else {
        pos.par_iter_mut().zip(vel.par_iter().zip(xsph.par_iter())).with_min_len(PAR_MIN_LEN).for_each(|(p, (v, c))| *p += (*v + *c) * dt);
    }
}
