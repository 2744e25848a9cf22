//! Point probes (`[[probes.point]]`): a field read at a point, on every backend (the
//! GPU's twin is the `points` entry of `shaders/probe.wgsl`). docs/accuracy.md,
//! "Wall-face gauges", has the measurements behind the two rules below.
//!
//! **A pressure probe on a wall face is a gauge**: it reads the force the water pushes
//! the wall with, per unit length of wall, as a pressure transducer's membrane does.
//! The force pass records each fluid particle's acceleration from the walls (eq 41 for
//! Monaghan's repulsive walls, the wall particles' part of eq 32-34 for dynamic and
//! mDBC walls: `Solver::wall_push`); by Newton's third law the water pushes the wall
//! back with -m_a times it. The gauge at x0, with n the face's unit normal into the
//! water and t the offset along the face, sums
//!   p(x0) = sum_a m_a (a_wall,a . n) W1(t_a) / integral of W1 over the face,
//! (G1) over the fluid particles within two supports of the face (N/m / m = Pa; W1 the
//! one-dimensional Wendland C2 kernel spanning +-3h, its integral over the part of the
//! window the face spans making a gauge by a corner read the mean over the face, not a
//! share of it). Whatever the wall model, this is the pressure the wall holds the
//! water back with: the near-wall particles' own pressure is not, since every wall
//! model leaves them in a layer that balances the wall's push (Monaghan's walls
//! squeeze it, +10 % at 1 dx from the face in still water 0.7 m deep; dynamic walls
//! after an impact hold it at 0.8 times the water's 3 dx in, while their own
//! particles' EOS pressure reads six times it). A point is on a face when it lies
//! within half a particle spacing of one (or inside the solid); the faces are the
//! tank's walls and the obstacles' surfaces where they are at the time of the reading.
//!
//! **Anywhere else, and for the other quantities**, the probe fits the fluid particles
//! (never the walls: they are not water) with a first-order (linear) moving-least-
//! squares fit, the corrected kernel interpolation of Liu & Liu (2006) and of the mDBC
//! ghost nodes (English et al. 2022, eq 8-10): around x0, fit
//! f(x) ~ f0 + g . (x - x0) to the fluid particles b within the kernel support,
//! weighted by V_b W(|x_b - x0|) with V_b = m_b / rho_b, and read f0. Against the
//! Shepard sum (f0 = sum V W f / sum V W, DualSPHysics' MeasureTool) the linear fit
//! reproduces a linear field exactly where the free surface cuts the support. Where
//! the fit is singular (fewer than three particles, or all on a line) the probe falls
//! back to the Shepard sum; a point with no fluid particle within the support reads 0.
//!
//! Cost: O(N) per probe per probe row (a reduction, as the other probes).

use super::ParticleView;
use crate::scene::obstacle::Obstacle;
use crate::scene::{PointProbe, PointQuantity, Scene, Side};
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

/// The gauge window's smoothing length over the kernel's h: W1 spans +-3h (about
/// +-4 dx) along the face. At +-2h the mean of Monaghan's walls kept a lattice-locked
/// row's noise (still water 1 m deep: +3.9 % at the floor's middle where points 5 cm
/// either side read +1.6 and +0.8 %); at +-3h the same points read +1.1, +1.5 and 0.0 %,
/// and dynamic and mDBC walls read the same to 0.2 %. The GPU's copy is
/// `GAUGE_H_OVER_H` in shaders/probe.wgsl.
pub const GAUGE_H_OVER_H: f32 = 1.5;

/// The one-dimensional Wendland C2 kernel of support 2 `h` (G1), 1/m: integrates to 1.
/// The gauges call it with h = GAUGE_H_OVER_H times the kernel's. The GPU's copy is
/// `gauge_w1` in shaders/probe.wgsl.
#[inline]
pub fn gauge_w1(t: f32, h: f32) -> f32 {
    let q = t.abs() / h;
    if q >= 2.0 {
        return 0.0;
    }
    let s = 1.0 - 0.5 * q;
    5.0 / (8.0 * h) * s * s * s * (1.5 * q + 1.0)
}

/// The integral of [`gauge_w1`] over [lo, hi] (m), in [0, 1].
pub fn gauge_w1_integral(lo: f32, hi: f32, h: f32) -> f64 {
    let (a, b) = (lo.max(-2.0 * h) as f64, hi.min(2.0 * h) as f64);
    if b <= a {
        return 0.0;
    }
    // The antiderivative of (1 - u)^3 (3u + 1) is 2/5 - (1 - u)^4 (12u + 8) / 20 up
    // to a constant (u = |t| / 2h); W1 dt = (5/4) (1 - u)^3 (3u + 1) du.
    let cdf = |t: f64| {
        let u = (t.abs() / (2.0 * h as f64)).min(1.0);
        let half = 1.25 * (0.4 - (1.0 - u).powi(4) * (12.0 * u + 8.0) / 20.0);
        0.5 + t.signum() * half
    };
    (cdf(b) - cdf(a)).clamp(0.0, 1.0)
}

/// A wall face a pressure gauge sits on, at the time of a reading.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Face {
    /// Unit normal into the water.
    pub normal: Vec2,
    /// The integral of W1 over the part of the gauge's window the face spans (1 away
    /// from a corner).
    pub coverage: f64,
}

/// A straight piece of solid surface: a tank wall's face or an obstacle's edge.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Segment {
    a: Vec2,
    b: Vec2,
    /// Unit normal into the water.
    normal: Vec2,
}

impl Segment {
    fn new(a: Vec2, b: Vec2, normal: Vec2) -> Self {
        Self { a, b, normal }
    }

    /// Distance from `p` (m), and whether `p` lies behind the face (inside the solid).
    fn distance(&self, p: Vec2) -> (f32, bool) {
        let ab = self.b - self.a;
        let t = ((p - self.a).dot(ab) / ab.length_squared().max(f32::MIN_POSITIVE)).clamp(0.0, 1.0);
        let d = (p - (self.a + t * ab)).length();
        (d, (p - self.a).dot(self.normal) < 0.0)
    }
}

/// The solid surfaces a point probe can sit on: the tank's walls and the obstacles'
/// surfaces, the moving ones where their motion has them.
#[derive(Debug, Clone, Default)]
pub struct Solids {
    tank: Vec<Segment>,
    obstacles: Vec<Obstacle>,
    /// s: what a linear motion without `stop` stops at (the scene's time.end).
    end_secs: f64,
    /// How far off a face a point still reads it, m: half the particle spacing.
    tolerance: f32,
}

impl Solids {
    pub fn of(scene: &Scene) -> Self {
        let mut tank = Vec::new();
        if let Some(t) = &scene.tank {
            let (lo, hi) = (Vec2::from(t.min), Vec2::from(t.max));
            for side in &t.walls {
                tank.push(match side {
                    Side::Left => Segment::new(lo, Vec2::new(lo.x, hi.y), Vec2::X),
                    Side::Right => Segment::new(Vec2::new(hi.x, lo.y), hi, -Vec2::X),
                    Side::Bottom => Segment::new(lo, Vec2::new(hi.x, lo.y), Vec2::Y),
                    Side::Top => Segment::new(Vec2::new(lo.x, hi.y), hi, -Vec2::Y),
                });
            }
        }
        Solids { tank, obstacles: scene.obstacle.clone(), end_secs: scene.time.end, tolerance: 0.5 * scene.dx }
    }

    /// The face a point at `p` sits on at `t_secs` (within the tolerance or behind
    /// it), with the gauge window's coverage for smoothing length `h`; the nearest
    /// where several qualify. None: `p` is in the water or the air.
    pub fn face_at(&self, p: Vec2, t_secs: f64, h: f32) -> Option<Face> {
        let mut best: Option<(f32, Segment, bool)> = None;
        let mut consider = |seg: Segment, curved: bool| {
            let (d, behind) = seg.distance(p);
            if (d <= self.tolerance || behind && d <= 2.0 * h) && best.is_none_or(|(bd, _, _)| d < bd) {
                best = Some((d, seg, curved));
            }
        };
        for s in &self.tank {
            consider(*s, false);
        }
        for o in &self.obstacles {
            let offset = o.motion().offset(t_secs, self.end_secs);
            match (o, o.corners()) {
                (Obstacle::Circle { centre, radius, .. }, _) => {
                    let c = Vec2::from(*centre) + offset;
                    let n = (p - c).try_normalize().unwrap_or(Vec2::Y);
                    let foot = c + *radius * n;
                    // The tangent line at the foot: a circle much larger than h.
                    let tangent = n.perp();
                    consider(Segment::new(foot - 4.0 * h * tangent, foot + 4.0 * h * tangent, n), true);
                }
                (_, Some(corners)) => {
                    // Counter-clockwise corners: the outward normal of edge a -> b is
                    // (b - a) turned clockwise.
                    for k in 0..corners.len() {
                        let (a, b) = (corners[k] + offset, corners[(k + 1) % corners.len()] + offset);
                        let Some(normal) = Vec2::new(b.y - a.y, a.x - b.x).try_normalize() else { continue };
                        consider(Segment::new(a, b, normal), false);
                    }
                }
                _ => {}
            }
        }
        let (_, seg, curved) = best?;
        let tangent = seg.normal.perp();
        let coverage = if curved {
            1.0
        } else {
            let (lo, hi) = ((seg.a - p).dot(tangent), (seg.b - p).dot(tangent));
            gauge_w1_integral(lo.min(hi), lo.max(hi), h)
        };
        (coverage > 0.0).then_some(Face { normal: seg.normal, coverage })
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
    /// The faces the pressure gauges sit on.
    pub solids: Solids,
}

/// What a probe reads at one time: a gauge on a face, or a fit of the fluid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Reading {
    Gauge(Face),
    Fit,
}

impl PointProbes {
    /// `probes` read with the solver's EOS, kernel and h, on the scene's solids.
    pub fn new(probes: Vec<PointProbe>, params: &crate::sim::params::SimParams, solids: Solids) -> Self {
        PointProbes { probes, eos: params.eos, kernel: params.kernel, h: params.h, solids }
    }

    pub fn is_empty(&self) -> bool {
        self.probes.is_empty()
    }

    /// How each probe reads at `t_secs`: a pressure probe on a wall face is a gauge.
    pub fn readings(&self, t_secs: f64) -> Vec<Reading> {
        self.probes
            .iter()
            .map(|p| match (p.quantity, self.solids.face_at(Vec2::from(p.at), t_secs, self.gauge_h())) {
                (PointQuantity::Pressure, Some(face)) => Reading::Gauge(face),
                _ => Reading::Fit,
            })
            .collect()
    }

    /// The gauge window's smoothing length, m ([`GAUGE_H_OVER_H`]).
    pub fn gauge_h(&self) -> f32 {
        GAUGE_H_OVER_H * self.h
    }

    /// The band of fluid particles a gauge on a face sums (G1): within two supports
    /// of the face on the water's side, and within the window along it. The offset `d`
    /// is the particle's from the probe, m.
    #[inline]
    pub fn in_gauge_band(&self, d: Vec2, normal: Vec2) -> bool {
        let support = self.kernel.support_over_h() * self.h;
        let dn = d.dot(normal);
        dn > -support && dn < 2.0 * support && d.perp_dot(normal).abs() < 2.0 * self.gauge_h()
    }

    /// Each probe's sums at `t_secs` (the CPU's reduction): a gauge's sum of G1 in
    /// `f` (before its coverage), a fit's moments. `push`: the walls' acceleration of
    /// each fluid particle (`Solver::wall_push`; None or short: no push recorded).
    pub fn sums(&self, view: ParticleView, push: Option<&[Vec2]>, readings: &[Reading]) -> Vec<MlsSums> {
        use crate::sim::kernel::Kernel;
        let support = self.kernel.support_over_h() * self.h;
        let support2 = support * support;
        let inv_h = 1.0 / self.h as f64;
        with_kernel!(self.kernel, self.h, |k| {
            self.probes
                .iter()
                .zip(readings)
                .map(|(probe, reading)| {
                    let x0 = Vec2::from(probe.at);
                    let mut s = MlsSums::default();
                    match reading {
                        Reading::Gauge(face) => {
                            let push = push.unwrap_or(&[]);
                            for (i, &p) in view.pos.iter().enumerate() {
                                let d = p - x0;
                                if self.in_gauge_band(d, face.normal) {
                                    let a = push.get(i).copied().unwrap_or(Vec2::ZERO);
                                    s.f += (view.mass[i] * a.dot(face.normal) * gauge_w1(d.perp_dot(face.normal), self.gauge_h())) as f64;
                                    s.count += 1.0;
                                }
                            }
                        }
                        Reading::Fit => {
                            for i in 0..view.pos.len() {
                                let d = view.pos[i] - x0;
                                let r2 = d.length_squared();
                                if r2 < support2 {
                                    let w = (view.mass[i] / view.rho[i] * k.w(r2.sqrt())) as f64;
                                    let f = particle_value(probe.quantity, &self.eos, view.vel[i], view.rho[i]);
                                    s.add([d.x as f64 * inv_h, d.y as f64 * inv_h], w, f);
                                }
                            }
                        }
                    }
                    s
                })
                .collect()
        })
    }

    /// A probe's value from its sums: a gauge's G1, or the fit's f0.
    pub fn value(reading: Reading, sums: &MlsSums) -> f64 {
        match reading {
            Reading::Gauge(face) => sums.f / face.coverage,
            Reading::Fit => sums.value(),
        }
    }

    /// Every probe's value at `t_secs` (the order of the scene's `[[probes.point]]`).
    pub fn measure(&self, t_secs: f64, view: ParticleView, push: Option<&[Vec2]>) -> Vec<f64> {
        let readings = self.readings(t_secs);
        self.sums(view, push, &readings).iter().zip(&readings).map(|(s, r)| Self::value(*r, s)).collect()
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

    #[test]
    fn the_gauge_kernel_integrates_to_one_and_its_integral_is_exact() {
        let h = 0.013;
        let n = 20_000;
        let dt = 4.0 * h / n as f32;
        let sum: f64 = (0..n).map(|i| gauge_w1(-2.0 * h + (i as f32 + 0.5) * dt, h) as f64 * dt as f64).sum();
        assert!((sum - 1.0).abs() < 1e-4, "{sum}");
        assert!((gauge_w1_integral(-1.0, 1.0, h) - 1.0).abs() < 1e-12);
        assert!((gauge_w1_integral(0.0, 1.0, h) - 0.5).abs() < 1e-12);
        // A part of the window, against the midpoint sum.
        let (lo, hi) = (-0.3 * h, 1.1 * h);
        let m = 20_000;
        let part: f64 =
            (0..m).map(|i| gauge_w1(lo + (i as f32 + 0.5) * (hi - lo) / m as f32, h) as f64 * ((hi - lo) / m as f32) as f64).sum();
        assert!((gauge_w1_integral(lo, hi, h) - part).abs() < 1e-4, "{} vs {part}", gauge_w1_integral(lo, hi, h));
        assert_eq!(gauge_w1_integral(3.0 * h, 4.0 * h, h), 0.0);
    }

    fn tank_scene() -> Scene {
        let mut s = crate::scene::load("dam-break-obstacle", &[]).unwrap();
        s.dx = 0.01;
        s
    }

    #[test]
    fn faces_are_found_on_walls_and_obstacles_and_not_in_the_water() {
        let scene = tank_scene();
        let solids = Solids::of(&scene);
        let h = 0.013;
        let t = scene.tank.as_ref().unwrap();
        let (lo, hi) = (Vec2::from(t.min), Vec2::from(t.max));
        // The right wall's face, mid-height: normal -x, a full window.
        let mid = Vec2::new(hi.x, 0.5 * (lo.y + hi.y));
        let f = solids.face_at(mid, 0.0, h).unwrap();
        assert_eq!(f.normal, -Vec2::X);
        assert!((f.coverage - 1.0).abs() < 1e-12);
        // Behind the face, and a quarter spacing off it: the same face.
        assert_eq!(solids.face_at(mid + Vec2::new(0.002, 0.0), 0.0, h).unwrap().normal, -Vec2::X);
        assert_eq!(solids.face_at(mid - Vec2::new(0.0025, 0.0), 0.0, h).unwrap().normal, -Vec2::X);
        // One spacing into the water: no face.
        assert!(solids.face_at(mid - Vec2::new(0.01, 0.0), 0.0, h).is_none());
        // On the floor by the right corner: the floor's window is cut at the corner.
        let corner = solids.face_at(Vec2::new(hi.x - 0.3 * h, lo.y), 0.0, h).unwrap();
        assert!(corner.coverage < 0.9 && corner.coverage > 0.5, "{corner:?}");
        // The obstacle's top face.
        let (olo, ohi) = scene.obstacle[0].bounds();
        let top = Vec2::new(0.5 * (olo.x + ohi.x), ohi.y);
        assert_eq!(solids.face_at(top, 0.0, h).unwrap().normal, Vec2::Y);
    }

    #[test]
    fn a_gauge_on_a_moving_paddle_follows_its_face() {
        // The wave tank's paddle oscillates 2.5 cm in x with a 1 s period: a point on its
        // right face at rest is on the face at t = 0 and 0.5 s, not a quarter period on.
        let scene = crate::scene::load("wave-tank", &[]).unwrap();
        let solids = Solids::of(&scene);
        let paddle = scene.obstacle.iter().find(|o| !o.motion().is_fixed()).expect("the paddle");
        let (lo, hi) = paddle.bounds();
        let on_face = Vec2::new(hi.x, lo.y + 0.1);
        let h = 1.3 * scene.dx;
        assert_eq!(solids.face_at(on_face, 0.0, h).map(|f| f.normal), Some(Vec2::X));
        assert_eq!(solids.face_at(on_face, 0.5, h).map(|f| f.normal), Some(Vec2::X));
        // At t = 0.25 s the face is 2.5 cm downstream, past the point: the point is
        // inside the paddle, within its support, and still reads that face.
        assert_eq!(solids.face_at(on_face, 0.25, h).map(|f| f.normal), Some(Vec2::X));
        // At t = 0.75 s the face is 2.5 cm upstream: the point is in the water.
        assert_eq!(solids.face_at(on_face, 0.75, h), None);
    }

    #[test]
    fn a_gauge_reads_the_walls_push_per_length() {
        // A row of fluid particles at spacing dx along the floor, each pushed up with
        // acceleration a: the floor holds m a per particle over dx, p = m a / dx.
        let scene = tank_scene();
        let params = crate::sim::params::SimParams::from_scene(&scene).unwrap();
        let probe = PointProbe { name: "g".into(), at: [0.5, 0.0], quantity: PointQuantity::Pressure, reference: None };
        let probes = PointProbes::new(vec![probe], &params, Solids::of(&scene));
        let dx = 0.01f32;
        let pos: Vec<Vec2> = (0..100).map(|i| Vec2::new((i as f32 + 0.5) * dx, 0.5 * dx)).collect();
        let (m, a) = (0.1f32, 50.0f32);
        let mass = vec![m; pos.len()];
        let rho = vec![1000.0; pos.len()];
        let vel = vec![Vec2::ZERO; pos.len()];
        let push = vec![Vec2::new(0.0, a); pos.len()];
        let view = ParticleView { pos: &pos, vel: &vel, rho: &rho, mass: &mass };
        assert!(matches!(probes.readings(0.0)[0], Reading::Gauge(_)));
        let p = probes.measure(0.0, view, Some(&push))[0];
        assert!((p / (m * a / dx) as f64 - 1.0).abs() < 0.02, "{p} vs {}", m * a / dx);
        // A push along the face is no pressure; no push recorded reads 0.
        let along = vec![Vec2::new(a, 0.0); pos.len()];
        assert!(probes.measure(0.0, view, Some(&along))[0].abs() < 1e-3);
        assert_eq!(probes.measure(0.0, view, None)[0], 0.0);
    }
}
