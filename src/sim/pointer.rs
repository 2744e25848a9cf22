//! The app's push/pull tool: a body force on the fluid within a
//! radius of the pointer. Not a physical model but a handle, as in Sebastian Lague's
//! "Coding Adventure: Simulating Fluids" (2023): inside radius R of the centre c, at
//! distance r, with w = 1 - r / R,
//!
//!   a = w (S (c - x) / r - gamma v),   gamma = sqrt(|S| / R)
//!
//! S (m/s^2) > 0 pulls towards the centre, S < 0 pushes away; the drag gamma v (gamma
//! the rate at which S moves fluid across R, 1/s) makes the fluid follow the pointer
//! instead of oscillating through it. It adds to the force pass's acceleration like
//! gravity (eq 32's body term), so the CFL force limit bounds dt under it (dt_f =
//! sqrt(h / |f|), docs/physics.md "Time stepping", Monaghan 1992).

use glam::Vec2;

/// A pointer's push or pull.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PointerForce {
    /// m
    pub centre: Vec2,
    /// m, > 0
    pub radius: f32,
    /// S, m/s^2: > 0 pulls, < 0 pushes.
    pub strength: f32,
}

impl PointerForce {
    /// The acceleration of fluid at `pos` (m) moving at `vel` (m/s), m/s^2.
    #[inline(always)]
    pub fn accel(&self, pos: Vec2, vel: Vec2) -> Vec2 {
        let d = self.centre - pos;
        let r2 = d.length_squared();
        if r2 >= self.radius * self.radius {
            return Vec2::ZERO;
        }
        let r = r2.sqrt();
        let w = 1.0 - r / self.radius;
        let towards = if r > 0.0 { d / r } else { Vec2::ZERO };
        let gamma = (self.strength.abs() / self.radius).sqrt();
        w * (self.strength * towards - gamma * vel)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pull_points_in_push_points_out_and_nothing_outside() {
        let pull = PointerForce { centre: Vec2::ZERO, radius: 1.0, strength: 10.0 };
        let a = pull.accel(Vec2::new(0.5, 0.0), Vec2::ZERO);
        assert!((a - Vec2::new(-5.0, 0.0)).length() < 1e-6, "{a}");
        let push = PointerForce { strength: -10.0, ..pull };
        assert!(push.accel(Vec2::new(0.5, 0.0), Vec2::ZERO).x > 0.0);
        assert_eq!(pull.accel(Vec2::new(1.5, 0.0), Vec2::ZERO), Vec2::ZERO);
        // The drag opposes the motion.
        assert!(pull.accel(Vec2::new(0.0, 0.5), Vec2::new(3.0, 0.0)).x < 0.0);
    }
}
