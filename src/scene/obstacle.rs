//! Solid obstacles inside the tank (`[[obstacle]]`): their shapes, and the
//! geometry the wall set-up needs (whether a point is inside, the nearest point of the
//! surface). An obstacle is walls of the scene's boundary model: dynamic or mDBC
//! boundary particles filling it to the kernel's support below its surface
//! (`sim::setup::dynamic_wall_particles`), the mDBC ghost node of each mirrored across
//! that surface.

use glam::Vec2;
use serde::{Deserialize, Serialize};

/// A solid obstacle. Deserialised strictly (`de.rs`): a key of another shape is an error.
#[derive(Debug, Clone, Serialize, PartialEq)]
#[serde(tag = "shape", rename_all = "kebab-case")]
pub enum Obstacle {
    /// The box [min, max], m.
    Box {
        min: [f32; 2],
        max: [f32; 2],
        #[serde(default)]
        motion: Motion,
    },
    /// The disc of `radius` about `centre`, m.
    Circle {
        centre: [f32; 2],
        radius: f32,
        #[serde(default)]
        motion: Motion,
    },
    /// A simple polygon, its corners counter-clockwise, m.
    Polygon {
        points: Vec<[f32; 2]>,
        #[serde(default)]
        motion: Motion,
    },
}

/// How an obstacle moves: a rigid translation of its wall particles, whose velocity
/// enters the viscous and wall terms (the walls' eq 25 reads v_w - v_b, the fluid's
/// v_a - v_w, and the wall pressure's pair term the relative velocity). Positions are a
/// function of time, evaluated at each evaluation's time (`sim::dynamic_boundary`).
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize, PartialEq)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Motion {
    #[default]
    Fixed,
    /// Moves at `velocity` (m/s) from `start` to `stop` (s; `stop` defaults to the
    /// scene's `time.end`), at rest before and after.
    Linear {
        velocity: [f32; 2],
        #[serde(default)]
        start: f64,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        stop: Option<f64>,
    },
    /// Offset a sin(2 pi t / period) from its place: `amplitude` = a (m), `period` (s);
    /// it starts at its place moving at 2 pi a / period (a piston or paddle).
    Oscillate { amplitude: [f32; 2], period: f64 },
}

impl Motion {
    pub fn is_fixed(&self) -> bool {
        matches!(self, Motion::Fixed)
    }

    /// The offset from its place at t = `t` s, m; `end` stands for a linear motion's
    /// missing `stop`.
    pub fn offset(&self, t: f64, end: f64) -> Vec2 {
        match *self {
            Motion::Fixed => Vec2::ZERO,
            Motion::Linear { velocity, start, stop } => {
                let moving = (t.min(stop.unwrap_or(end)) - start).max(0.0);
                Vec2::from(velocity) * moving as f32
            }
            Motion::Oscillate { amplitude, period } => Vec2::from(amplitude) * (std::f64::consts::TAU * t / period).sin() as f32,
        }
    }

    /// The velocity at t = `t` s, m/s (the derivative of [`Motion::offset`]).
    pub fn velocity(&self, t: f64, end: f64) -> Vec2 {
        match *self {
            Motion::Fixed => Vec2::ZERO,
            Motion::Linear { velocity, start, stop } => {
                if t >= start && t < stop.unwrap_or(end) {
                    Vec2::from(velocity)
                } else {
                    Vec2::ZERO
                }
            }
            Motion::Oscillate { amplitude, period } => {
                let w = std::f64::consts::TAU / period;
                Vec2::from(amplitude) * (w * (w * t).cos()) as f32
            }
        }
    }

    /// The smallest and largest offsets over t in [0, end] (per axis), m: where
    /// validation checks that the obstacle stays inside the tank.
    pub fn offset_range(&self, end: f64) -> (Vec2, Vec2) {
        match *self {
            Motion::Fixed => (Vec2::ZERO, Vec2::ZERO),
            Motion::Linear { .. } => {
                let last = self.offset(end, end);
                (last.min(Vec2::ZERO), last.max(Vec2::ZERO))
            }
            Motion::Oscillate { amplitude, .. } => {
                let a = Vec2::from(amplitude).abs();
                (-a, a)
            }
        }
    }

    /// The largest speed it reaches, m/s (for the sound speed and the CFL limit).
    pub fn max_speed(&self) -> f32 {
        match *self {
            Motion::Fixed => 0.0,
            Motion::Linear { velocity, .. } => Vec2::from(velocity).length(),
            Motion::Oscillate { amplitude, period } => Vec2::from(amplitude).length() * (std::f64::consts::TAU / period) as f32,
        }
    }
}

impl Obstacle {
    pub fn motion(&self) -> &Motion {
        match self {
            Obstacle::Box { motion, .. } | Obstacle::Circle { motion, .. } | Obstacle::Polygon { motion, .. } => motion,
        }
    }

    pub fn motion_mut(&mut self) -> &mut Motion {
        match self {
            Obstacle::Box { motion, .. } | Obstacle::Circle { motion, .. } | Obstacle::Polygon { motion, .. } => motion,
        }
    }

    pub fn shape_name(&self) -> &'static str {
        match self {
            Obstacle::Box { .. } => "box",
            Obstacle::Circle { .. } => "circle",
            Obstacle::Polygon { .. } => "polygon",
        }
    }

    /// The corners, counter-clockwise, of a box or polygon (None: a circle).
    pub fn corners(&self) -> Option<Vec<Vec2>> {
        match self {
            Obstacle::Box { min, max, .. } => {
                let (a, b) = (Vec2::from(*min), Vec2::from(*max));
                Some(vec![a, Vec2::new(b.x, a.y), b, Vec2::new(a.x, b.y)])
            }
            Obstacle::Polygon { points, .. } => Some(points.iter().map(|p| Vec2::from(*p)).collect()),
            Obstacle::Circle { .. } => None,
        }
    }

    /// Whether its bounding box and `other`'s overlap (a moving obstacle must stand
    /// clear of the others: their shared wall particles would be one body).
    pub fn bounds_overlap(&self, other: &Obstacle) -> bool {
        let ((lo, hi), (olo, ohi)) = (self.bounds(), other.bounds());
        lo.x < ohi.x && olo.x < hi.x && lo.y < ohi.y && olo.y < hi.y
    }

    /// The bounding box its motion sweeps up to `end` s (its `bounds` for a fixed one), m.
    pub fn swept_bounds(&self, end: f64) -> (Vec2, Vec2) {
        let ((lo, hi), (dlo, dhi)) = (self.bounds(), self.motion().offset_range(end));
        (lo + dlo, hi + dhi)
    }

    /// The bounding box (min, max), m.
    pub fn bounds(&self) -> (Vec2, Vec2) {
        match self {
            Obstacle::Circle { centre, radius, .. } => {
                (Vec2::from(*centre) - Vec2::splat(*radius), Vec2::from(*centre) + Vec2::splat(*radius))
            }
            _ => self
                .corners()
                .unwrap_or_default()
                .iter()
                .fold((Vec2::splat(f32::INFINITY), Vec2::splat(f32::NEG_INFINITY)), |(lo, hi), p| (lo.min(*p), hi.max(*p))),
        }
    }

    /// Whether `p` is inside (or on) the obstacle.
    pub fn contains(&self, p: Vec2) -> bool {
        match (self, self.corners()) {
            (Obstacle::Circle { centre, radius, .. }, _) => p.distance_squared(Vec2::from(*centre)) <= radius * radius,
            (_, Some(c)) => {
                // Crossing number; a point on an edge counts as inside.
                if polygon_nearest(&c, p).distance(p) <= 1e-6 * (1.0 + p.abs().max_element()) {
                    return true;
                }
                let mut inside = false;
                for k in 0..c.len() {
                    let (a, b) = (c[k], c[(k + 1) % c.len()]);
                    if (a.y > p.y) != (b.y > p.y) && p.x < a.x + (p.y - a.y) / (b.y - a.y) * (b.x - a.x) {
                        inside = !inside;
                    }
                }
                inside
            }
            (_, None) => false,
        }
    }

    /// The point of the surface nearest to `p`, m.
    pub fn nearest_surface(&self, p: Vec2) -> Vec2 {
        match (self, self.corners()) {
            (Obstacle::Circle { centre, radius, .. }, _) => {
                let c = Vec2::from(*centre);
                let d = p - c;
                c + *radius * if d.length_squared() > 0.0 { d.normalize() } else { Vec2::X }
            }
            (_, Some(c)) => polygon_nearest(&c, p),
            (_, None) => p,
        }
    }

    /// Twice the signed area of a polygon's corners (> 0: counter-clockwise).
    pub fn signed_area2(corners: &[Vec2]) -> f32 {
        (0..corners.len()).map(|k| corners[k].perp_dot(corners[(k + 1) % corners.len()])).sum()
    }

    /// Whether two non-adjacent edges of the closed polygon cross.
    pub fn self_intersects(corners: &[Vec2]) -> bool {
        let n = corners.len();
        let cross = |a: Vec2, b: Vec2, c: Vec2, d: Vec2| {
            let (d1, d2) = ((b - a).perp_dot(c - a), (b - a).perp_dot(d - a));
            let (d3, d4) = ((d - c).perp_dot(a - c), (d - c).perp_dot(b - c));
            d1 * d2 < 0.0 && d3 * d4 < 0.0
        };
        (0..n).any(|i| {
            (i + 2..n)
                .any(|j| (i + 1) % n != j && (j + 1) % n != i && cross(corners[i], corners[(i + 1) % n], corners[j], corners[(j + 1) % n]))
        })
    }
}

/// The points of the lattice `origin + ((i + 1/2) sx, (j + 1/2) sy)`, 0 <= i < nx,
/// 0 <= j < ny, inside any of `obstacles` and no deeper than `depth` below its surface
/// (`f32::INFINITY`: all inside), each once, with the index of the first obstacle
/// holding it (the body its wall particle moves with). Only the obstacles' bounding
/// boxes are visited. The wall set-up (`sim::setup`) makes them; the size estimate
/// (`Scene::sizes`) counts them ([`lattice_count_inside`]).
pub fn lattice_inside_owned(obstacles: &[Obstacle], origin: Vec2, step: Vec2, n: (i64, i64), depth: f32) -> Vec<(Vec2, usize)> {
    let mut out = Vec::new();
    for_each_lattice_inside(obstacles, origin, step, n, depth, |p, k| out.push((p, k)));
    out
}

/// How many points [`lattice_inside_owned`] finds, counted without storing them (the size
/// check before a scene's particles are made).
pub fn lattice_count_inside(obstacles: &[Obstacle], origin: Vec2, step: Vec2, n: (i64, i64), depth: f32) -> usize {
    let mut count = 0;
    for_each_lattice_inside(obstacles, origin, step, n, depth, |_, _| count += 1);
    count
}

/// Calls `f(point, obstacle)` for each point of [`lattice_inside_owned`], in its order.
fn for_each_lattice_inside(obstacles: &[Obstacle], origin: Vec2, step: Vec2, n: (i64, i64), depth: f32, mut f: impl FnMut(Vec2, usize)) {
    let (mut ilo, mut jlo, mut ihi, mut jhi) = (i64::MAX, i64::MAX, i64::MIN, i64::MIN);
    for o in obstacles {
        let (lo, hi) = o.bounds();
        ilo = ilo.min(((lo.x - origin.x) / step.x - 0.5).floor() as i64);
        jlo = jlo.min(((lo.y - origin.y) / step.y - 0.5).floor() as i64);
        ihi = ihi.max(((hi.x - origin.x) / step.x - 0.5).ceil() as i64);
        jhi = jhi.max(((hi.y - origin.y) / step.y - 0.5).ceil() as i64);
    }
    for j in jlo.max(0)..=jhi.min(n.1 - 1) {
        for i in ilo.max(0)..=ihi.min(n.0 - 1) {
            let p = origin + Vec2::new((i as f32 + 0.5) * step.x, (j as f32 + 0.5) * step.y);
            if let Some(k) =
                obstacles.iter().position(|o| o.contains(p) && (depth.is_infinite() || o.nearest_surface(p).distance(p) <= depth))
            {
                f(p, k);
            }
        }
    }
}

/// The nearest point to `p` on the closed polygon `c`'s edges.
fn polygon_nearest(c: &[Vec2], p: Vec2) -> Vec2 {
    let mut best = c[0];
    for k in 0..c.len() {
        let (a, b) = (c[k], c[(k + 1) % c.len()]);
        let ab = b - a;
        let t = if ab.length_squared() > 0.0 { ((p - a).dot(ab) / ab.length_squared()).clamp(0.0, 1.0) } else { 0.0 };
        let q = a + t * ab;
        if q.distance_squared(p) < best.distance_squared(p) {
            best = q;
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_box_a_circle_and_a_triangle_know_their_inside_and_surface() {
        let b = Obstacle::Box { min: [1.0, 0.0], max: [3.0, 1.0], motion: Motion::Fixed };
        assert!(b.contains(Vec2::new(2.0, 0.5)) && !b.contains(Vec2::new(3.5, 0.5)));
        assert_eq!(b.nearest_surface(Vec2::new(2.0, 0.8)), Vec2::new(2.0, 1.0));
        assert_eq!(b.nearest_surface(Vec2::new(1.1, 0.5)), Vec2::new(1.0, 0.5));
        let c = Obstacle::Circle { centre: [0.0, 0.0], radius: 2.0, motion: Motion::Fixed };
        assert!(c.contains(Vec2::new(1.0, 1.0)) && !c.contains(Vec2::new(1.5, 1.5)));
        assert!((c.nearest_surface(Vec2::new(0.5, 0.0)) - Vec2::new(2.0, 0.0)).length() < 1e-6);
        let t = Obstacle::Polygon { points: vec![[0.0, 0.0], [4.0, 0.0], [0.0, 4.0]], motion: Motion::Fixed };
        assert!(t.contains(Vec2::new(1.0, 1.0)) && !t.contains(Vec2::new(3.0, 3.0)));
        assert!((t.nearest_surface(Vec2::new(1.0, 2.5)) - Vec2::new(1.25, 2.75)).length() < 1e-5);
        let corners = t.corners().unwrap();
        assert!(Obstacle::signed_area2(&corners) > 0.0);
        let reversed: Vec<Vec2> = corners.iter().rev().copied().collect();
        assert!(Obstacle::signed_area2(&reversed) < 0.0);
        let bow = [Vec2::new(0.0, 0.0), Vec2::new(2.0, 2.0), Vec2::new(2.0, 0.0), Vec2::new(0.0, 2.0)];
        assert!(Obstacle::self_intersects(&bow) && !Obstacle::self_intersects(&corners));
    }
}
