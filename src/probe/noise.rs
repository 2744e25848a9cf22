//! The pressure-noise measure: how far each particle's pressure stands from what its
//! neighbours say the pressure there is.
//!
//! For each fluid particle a, the linear moving-least-squares fit of its neighbours'
//! pressures (b != a, within the support, weights V_b W_ab: the point-probe fit of
//! `probe::point`) gives the smooth field's value at x_a; the noise is the rms over the
//! particles of P_a minus that value, Pa. A linear field (hydrostatic pressure, even at
//! the free surface and the walls, where the support is cut) reads 0, so what remains
//! is the particle-to-particle scatter (the checkerboard of WCSPH), not the field's own
//! gradient. Particles with no neighbour (spray) take no part. The colours in the app
//! stay each particle's own pressure: this only measures the scatter.
//!
//! The same loop finds the lowest pressure of the particles away from the free surface
//! (and the walls): those whose kernel sum C_a = sum_b V_b W_ab over the fluid, self
//! included, is at least [`INTERIOR_KERNEL_SUM`] (1 with a full support, about 0.5 at a
//! free surface or a wall). Suction there is the tensile-instability signature the
//! pressure treatments are measured against (docs/pressure.md).
//!
//! It is a neighbour loop of its own over a grid of cells of one support, built per
//! probe row, so it costs about one density pass per row (nothing per step).

/// The kernel sum from which a particle counts as interior (see the module's text).
pub const INTERIOR_KERNEL_SUM: f64 = 0.95;

/// What one pass over the particles' neighbourhoods measures.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PressureField {
    /// rms of P_a minus its neighbours' linear fit at x_a, Pa.
    pub noise: f64,
    /// The lowest pressure of an interior particle, Pa (0 when none is interior).
    pub min_interior: f64,
}

use super::ParticleView;
use crate::sim::bin::CellGrid;
use crate::sim::eos::Eos;
use crate::sim::kernel::{Kernel, KernelKind};
use crate::sim::mls::MlsSums;
use crate::with_kernel;
use glam::Vec2;
use rayon::prelude::*;

/// The pressure noise and the lowest interior pressure of the particles in `view`
/// inside [lo, hi].
pub fn pressure_field(view: ParticleView, eos: &Eos, kernel: KernelKind, h: f32, lo: Vec2, hi: Vec2) -> PressureField {
    let support = kernel.support_over_h() * h;
    let inside = |p: Vec2| p.x >= lo.x && p.y >= lo.y && p.x <= hi.x && p.y <= hi.y;
    // The solver's counting sort on cells of one support: a particle's neighbours lie in
    // the 3x3 cells around it. Particles outside [lo, hi] (escaped, or non-finite) are
    // binned at the grid's edge by the sort; they take no part, as centre or neighbour.
    let mut grid = CellGrid::new(lo, hi, support);
    grid.sort(view.pos);
    let order = &grid.perm;
    let pressure: Vec<f64> = view.rho.iter().map(|&r| eos.pressure(r) as f64).collect();
    let support2 = support * support;
    let inv_h = 1.0 / h as f64;
    let (sum2, count, min_interior) = with_kernel!(kernel, h, |k| {
        let w0 = k.w(0.0) as f64;
        order
            .par_iter()
            .with_min_len(256)
            .filter(|&&a| inside(view.pos[a as usize]))
            .map(|&a| {
                let a = a as usize;
                let pa = view.pos[a];
                let mut s = MlsSums::default();
                for range in grid.ranges_around(pa) {
                    for &b in &order[range] {
                        let b = b as usize;
                        let d = view.pos[b] - pa;
                        let r2 = d.length_squared();
                        if b == a || r2 >= support2 || !inside(view.pos[b]) {
                            continue;
                        }
                        let w = (view.mass[b] / view.rho[b] * k.w(r2.sqrt())) as f64;
                        s.add([d.x as f64 * inv_h, d.y as f64 * inv_h], w, pressure[b]);
                    }
                }
                let kernel_sum = s.w + (view.mass[a] / view.rho[a]) as f64 * w0;
                let interior = if kernel_sum >= INTERIOR_KERNEL_SUM { pressure[a] } else { f64::INFINITY };
                if s.count < 1.0 {
                    (0.0, 0.0, interior)
                } else {
                    ((pressure[a] - s.value()).powi(2), 1.0, interior)
                }
            })
            .reduce(|| (0.0, 0.0, f64::INFINITY), |x, y| (x.0 + y.0, x.1 + y.1, x.2.min(y.2)))
    });
    PressureField {
        noise: if count > 0.0 { (sum2 / count).sqrt() } else { 0.0 },
        min_interior: if min_interior.is_finite() { min_interior } else { 0.0 },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::eos::EosKind;

    fn column(dx: f32, noise: f32) -> (Vec<Vec2>, Vec<Vec2>, Vec<f32>, Vec<f32>, Eos) {
        let eos = Eos { kind: EosKind::Linear, rest_density: 1000.0, c0: 30.0, gamma: 7.0, floor: Eos::NO_FLOOR };
        let (mut pos, mut rho) = (Vec::new(), Vec::new());
        for j in 0..50 {
            for i in 0..40 {
                let p = Vec2::new((i as f32 + 0.5) * dx, (j as f32 + 0.5) * dx);
                // Hydrostatic: P = rho0 g (1 - y) with the linear EOS; plus a checkerboard.
                let sign = if (i + j) % 2 == 0 { 1.0 } else { -1.0 };
                let p_hydro = 1000.0 * 9.81 * (50.0 * dx - p.y) + sign * noise;
                rho.push(1000.0 + p_hydro / (30.0 * 30.0));
                pos.push(p);
            }
        }
        let n = pos.len();
        (pos, vec![Vec2::ZERO; n], rho, vec![1000.0 * dx * dx; n], eos)
    }

    #[test]
    fn a_hydrostatic_field_has_no_noise_and_a_checkerboard_does() {
        let dx = 0.02;
        let (lo, hi) = (Vec2::ZERO, Vec2::new(0.8, 1.0));
        let (pos, vel, rho, mass, eos) = column(dx, 0.0);
        let view = ParticleView { pos: &pos, vel: &vel, rho: &rho, mass: &mass };
        let field = pressure_field(view, &eos, KernelKind::WendlandC2, 1.3 * dx, lo, hi);
        let quiet = field.noise;
        // f32 densities carry the pressure to about 1e-7 x 1000 x 900 Pa.
        assert!(quiet < 0.5, "a linear field reads {quiet} Pa of noise");
        // The interior starts a little under the surface (measured: 1.5 dx): its lowest
        // pressure lies between rho0 g dx/2 and rho0 g (2h + dx/2), far above the
        // surface particles' (dx/2 deep, C about 0.6).
        let (lo_p, hi_p) = (1000.0 * 9.81 * 0.5 * dx as f64, 1000.0 * 9.81 * (2.0 * 1.3 * dx + 0.5 * dx) as f64);
        assert!(
            field.min_interior > lo_p * 1.5 && field.min_interior < hi_p,
            "lowest interior pressure {} outside ({lo_p}, {hi_p})",
            field.min_interior
        );
        let (pos, vel, rho, mass, eos) = column(dx, 100.0);
        let view = ParticleView { pos: &pos, vel: &vel, rho: &rho, mass: &mass };
        let loud = pressure_field(view, &eos, KernelKind::WendlandC2, 1.3 * dx, lo, hi).noise;
        // +-100 Pa against a neighbourhood mean of nearly the opposite sign.
        assert!(loud > 100.0 && loud < 250.0, "a +-100 Pa checkerboard reads {loud} Pa");
    }
}
