//! Point probes (`[[probes.point]]`): a field read at a point from the fluid particles
//! around it, on every backend (the GPU's twin is the `points` entry of
//! `shaders/probe.wgsl`).
//!
//! The interpolation is a first-order (linear) moving-least-squares fit, the corrected
//! kernel interpolation of Liu & Liu (2006) and of the mDBC ghost nodes (English et
//! al. 2022, eq 8-10): around the point x0, fit f(x) ~ f0 + g . (x - x0) to the fluid
//! particles b within the kernel support, weighted by V_b W(|x_b - x0|) with
//! V_b = m_b / rho_b, and read f0. Against the Shepard-normalised kernel sum that
//! DualSPHysics' MeasureTool and PySPH use (f0 = sum V W f / sum V W), the linear fit
//! reproduces a linear field exactly even where the support is cut by a wall or the
//! free surface, so a point on a wall face reads the wall's pressure (the hydrostatic
//! rho0 g depth at the floor, where Shepard reads the mean of the half-disc above it,
//! about rho0 g 0.4 h too low). Where the fit is singular (fewer than three particles,
//! or all on a line) the probe falls back to the Shepard sum; a point with no fluid
//! particle within the support reads 0.
//!
//! With dynamic boundary particles the wall layers take part in the fit as well, with
//! the pressure they push the fluid with (their EOS pressure, floored at 0 as in
//! `DynamicWalls::pack`) and zero velocity: a point on a wall face then lies inside the
//! cloud of particles and is interpolated, not extrapolated from one side (which
//! multiplies the particles' noise). Walls alone never make a reading: a point with no
//! fluid particle in its support reads 0.
//!
//! Cost: O(N) per probe per probe row (a reduction, as the other probes), so the probe
//! rows of a scene with many point probes cost a few passes over the fluid.

use super::{ParticleView, WallView};
use crate::scene::{PointProbe, PointQuantity};
use crate::sim::eos::Eos;
use crate::sim::kernel::KernelKind;
pub use crate::sim::mls::MlsSums;
use crate::with_kernel;
use glam::Vec2;

/// The value a point probe interpolates from particle b.
#[inline]
pub fn particle_value(quantity: PointQuantity, eos: &Eos, vel: Vec2, rho: f32) -> f64 {
    match quantity {
        PointQuantity::Pressure => eos.pressure(rho) as f64,
        PointQuantity::Density => rho as f64,
        PointQuantity::Speed => vel.length() as f64,
        PointQuantity::VelocityX => vel.x as f64,
        PointQuantity::VelocityY => vel.y as f64,
    }
}

/// The value a point probe interpolates from a dynamic wall particle: its pressure as
/// the fluid feels it (floored at 0, `DynamicWalls::pack`), its density, no velocity.
#[inline]
pub fn wall_value(quantity: PointQuantity, eos: &Eos, rho: f32) -> f64 {
    match quantity {
        PointQuantity::Pressure => eos.pressure(rho).max(0.0) as f64,
        PointQuantity::Density => rho as f64,
        PointQuantity::Speed | PointQuantity::VelocityX | PointQuantity::VelocityY => 0.0,
    }
}

/// The point probes of a scene with what their interpolation needs.
#[derive(Debug, Clone)]
pub struct PointProbes {
    pub probes: Vec<PointProbe>,
    pub eos: Eos,
    pub kernel: KernelKind,
    /// m
    pub h: f32,
}

impl PointProbes {
    pub fn is_empty(&self) -> bool {
        self.probes.is_empty()
    }

    /// The moments of every probe over the fluid and the dynamic wall particles (the
    /// CPU's reduction). `count` counts the fluid particles, `walls` the wall ones.
    pub fn sums(&self, view: ParticleView, walls: Option<WallView>) -> Vec<MlsSums> {
        use crate::sim::kernel::Kernel;
        let support = self.kernel.support_over_h() * self.h;
        let support2 = support * support;
        let inv_h = 1.0 / self.h as f64;
        with_kernel!(self.kernel, self.h, |k| {
            // Particle i at pos[i] with V = mass[i] / rho[i] and value f(i), as `add`.
            let gather =
                |x0: Vec2, pos: &[Vec2], mass: &[f32], rho: &[f32], f: &dyn Fn(usize) -> f64, add: &mut dyn FnMut([f64; 2], f64, f64)| {
                    for i in 0..pos.len() {
                        let d = pos[i] - x0;
                        let r2 = d.length_squared();
                        if r2 < support2 {
                            add([d.x as f64 * inv_h, d.y as f64 * inv_h], (mass[i] / rho[i] * k.w(r2.sqrt())) as f64, f(i));
                        }
                    }
                };
            self.probes
                .iter()
                .map(|probe| {
                    let x0 = Vec2::from(probe.at);
                    let q = probe.quantity;
                    let mut s = MlsSums::default();
                    let fluid_value = |i: usize| particle_value(q, &self.eos, view.vel[i], view.rho[i]);
                    gather(x0, view.pos, view.mass, view.rho, &fluid_value, &mut |d, w, f| s.add(d, w, f));
                    if let Some(walls) = walls {
                        let value = |i: usize| wall_value(q, &self.eos, walls.rho[i]);
                        gather(x0, walls.pos, walls.mass, walls.rho, &value, &mut |d, w, f| s.add_wall(d, w, f));
                    }
                    s
                })
                .collect()
        })
    }

    /// Every probe's value (the order of the scene's `[[probes.point]]`).
    pub fn measure(&self, view: ParticleView, walls: Option<WallView>) -> Vec<f64> {
        self.sums(view, walls).iter().map(MlsSums::value).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A lattice filling y < surface (and x in [0, 2]) at spacing dx.
    fn lattice(dx: f32, surface: f32) -> Vec<Vec2> {
        let mut p = Vec::new();
        let (nx, ny) = ((2.0 / dx) as i32, (surface / dx) as i32);
        for j in 0..ny {
            for i in 0..nx {
                p.push(Vec2::new((i as f32 + 0.5) * dx, (j as f32 + 0.5) * dx));
            }
        }
        p
    }

    #[test]
    fn linear_fit_is_exact_for_a_linear_field_where_shepard_is_not() {
        let dx = 0.02;
        let pos = lattice(dx, 1.0);
        let f = |p: Vec2| 3.0 + 2.0 * p.x as f64 - 5.0 * p.y as f64;
        let h = 1.3 * dx;
        let inv_h = 1.0 / h as f64;
        use crate::sim::kernel::{Kernel, WendlandC2};
        let k = WendlandC2::new(h);
        // On the floor face (y = 0) and inside.
        for x0 in [Vec2::new(1.0, 0.0), Vec2::new(0.51, 0.33)] {
            let mut s = MlsSums::default();
            for &p in &pos {
                let d = p - x0;
                if d.length() < 2.0 * h {
                    s.add([d.x as f64 * inv_h, d.y as f64 * inv_h], (dx * dx * k.w(d.length())) as f64, f(p));
                }
            }
            let exact = f(x0);
            assert!((s.value() - exact).abs() < 1e-4 * exact.abs(), "at {x0}: {} vs {exact}", s.value());
            // The gradient, per h: (2, -5) h.
            let (_, g) = s.fit().unwrap();
            assert!((g[0] - 2.0 * h as f64).abs() < 1e-3 && (g[1] + 5.0 * h as f64).abs() < 1e-3, "gradient {g:?}");
            if x0.y == 0.0 {
                // Shepard reads the mean of the half-disc above the face: too low by ~5 (0.4 h).
                assert!((s.f / s.w - exact).abs() > 0.5 * h as f64, "Shepard {} vs {exact}", s.f / s.w);
            }
        }
    }

    #[test]
    fn empty_and_degenerate_supports() {
        assert_eq!(MlsSums::default().value(), 0.0);
        let mut s = MlsSums::default();
        s.add([0.5, 0.0], 0.2, 7.0);
        s.add([1.0, 0.0], 0.1, 4.0);
        // Two particles: Shepard.
        assert!((s.value() - (0.2 * 7.0 + 0.1 * 4.0) / 0.3).abs() < 1e-12);
        s.add([1.5, 0.0], 0.1, 1.0);
        // Three on a line: singular, still Shepard (finite).
        assert_eq!(s.fit().unwrap().1, [0.0, 0.0]);
        let shepard = s.f / s.w;
        assert!((s.value() - shepard).abs() < 1e-12);
    }
}
