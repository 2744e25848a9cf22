//! Initial particles of a scene: fluid lattices and wall lines.

use super::params::{has_side, wall_offset, SimParams};
use crate::scene::{FluidBlock, Initial, Scene, Side};
use glam::Vec2;

/// Fluid particles as generated (unsorted), SoA.
#[derive(Debug, Clone, Default)]
pub struct FluidInit {
    pub pos: Vec<Vec2>,
    pub vel: Vec<Vec2>,
    /// kg/m^2
    pub rho: Vec<f32>,
    /// kg/m (2D mass per unit depth)
    pub mass: Vec<f32>,
}

/// Generates the fluid of every block. Mass = rho0 x the area the particle stands for,
/// so the total mass equals rho0 x the fluid area exactly.
pub fn fluid_particles(scene: &Scene, params: &SimParams) -> FluidInit {
    let mut out = FluidInit::default();
    let dx = scene.dx;
    let rho0 = scene.rest_density;
    let g = params.gravity.map_or(0.0, |g| g.length());
    for block in &scene.fluid {
        let start = out.pos.len();
        match block {
            FluidBlock::Box { min, max, .. } => {
                let (w, ht) = (max[0] - min[0], max[1] - min[1]);
                let nx = ((w / dx).round() as usize).max(1);
                let ny = ((ht / dx).round() as usize).max(1);
                let (sx, sy) = (w / nx as f32, ht / ny as f32);
                for j in 0..ny {
                    for i in 0..nx {
                        out.pos.push(Vec2::new(min[0] + (i as f32 + 0.5) * sx, min[1] + (j as f32 + 0.5) * sy));
                        out.mass.push(rho0 * sx * sy);
                    }
                }
            }
            FluidBlock::Circle { centre, radius, .. } => {
                // Concentric rings: a smooth circular free surface, unlike a square lattice.
                let rings = ((radius / dx).round() as usize).max(1);
                let dr = radius / rings as f32;
                for k in 0..rings {
                    let r = (k as f32 + 0.5) * dr;
                    let n = ((2.0 * std::f32::consts::PI * r / dr).round() as usize).max(1);
                    let ring_area = std::f32::consts::PI * ((r + 0.5 * dr).powi(2) - (r - 0.5 * dr).powi(2));
                    let phase = if k % 2 == 0 { 0.0 } else { 0.5 };
                    for i in 0..n {
                        let theta = 2.0 * std::f32::consts::PI * (i as f32 + phase) / n as f32;
                        out.pos.push(Vec2::new(centre[0] + r * theta.cos(), centre[1] + r * theta.sin()));
                        out.mass.push(rho0 * ring_area / n as f32);
                    }
                }
            }
        }
        let (lo, hi) = block.bounds();
        let top = hi[1];
        let _ = lo;
        for p in &out.pos[start..] {
            let (vel, pressure) = match (block, block.initial()) {
                (_, Initial::Rest) => (Vec2::ZERO, 0.0),
                // P = rho0 g depth below the block's top, through the inverse EOS.
                (_, Initial::Hydrostatic) => (Vec2::ZERO, rho0 * g * (top - p.y)),
                (_, Initial::Uniform { velocity }) => (Vec2::from(*velocity), 0.0),
                (FluidBlock::Circle { centre, radius, .. }, Initial::EllipticDrop { a0 }) => {
                    let d = *p - Vec2::from(*centre);
                    // Monaghan (1994): v = (-A0 x, A0 y), P = 0.5 rho0 A0^2 (R^2 - r^2).
                    (Vec2::new(-a0 * d.x, a0 * d.y), 0.5 * rho0 * a0 * a0 * (radius * radius - d.length_squared()))
                }
                (FluidBlock::Box { min, max, .. }, Initial::EllipticDrop { a0 }) => {
                    let c = 0.5 * (Vec2::from(*min) + Vec2::from(*max));
                    let d = *p - c;
                    (Vec2::new(-a0 * d.x, a0 * d.y), 0.0)
                }
            };
            out.vel.push(vel);
            out.rho.push(params.eos.density_for_pressure(pressure));
        }
    }
    // No fluid inside an obstacle: its walls take that space.
    if !scene.obstacle.is_empty() {
        let keep: Vec<bool> = out.pos.iter().map(|p| !scene.obstacle.iter().any(|o| o.contains(*p))).collect();
        let filter = |v: &mut Vec<_>| {
            let mut k = keep.iter();
            v.retain(|_| *k.next().expect("one flag per particle"));
        };
        filter(&mut out.pos);
        filter(&mut out.vel);
        let mut k = keep.iter();
        out.rho.retain(|_| *k.next().expect("one flag per particle"));
        let mut k = keep.iter();
        out.mass.retain(|_| *k.next().expect("one flag per particle"));
    }
    out
}

/// Wall particles of a scene's tank: a line per side at `wall_offset` outside the
/// tank's edge, spaced `spacing_over_dx * dx`, corners shared (no doubled particle).
pub fn wall_particles(scene: &Scene, params: &SimParams) -> Vec<Vec2> {
    let Some(tank) = &scene.tank else { return Vec::new() };
    let Some(lj) = params.walls else { return Vec::new() };
    let off = wall_offset(scene.dx, lj.r0);
    let lo = Vec2::from(tank.min) - Vec2::splat(off);
    let hi = Vec2::from(tank.max) + Vec2::splat(off);
    let spacing = scene.boundary.spacing_over_dx * scene.dx;
    let mut out = Vec::new();
    let mut line = |a: Vec2, b: Vec2, skip_first: bool, skip_last: bool| {
        let n = (((b - a).length() / spacing).ceil() as usize).max(1);
        for i in 0..=n {
            if (i == 0 && skip_first) || (i == n && skip_last) {
                continue;
            }
            out.push(a + (b - a) * (i as f32 / n as f32));
        }
    };
    let walls = &tank.walls;
    let (bottom, top) = (has_side(walls, Side::Bottom), has_side(walls, Side::Top));
    if bottom {
        line(lo, Vec2::new(hi.x, lo.y), false, false);
    }
    if top {
        line(Vec2::new(lo.x, hi.y), hi, false, false);
    }
    if has_side(walls, Side::Left) {
        line(lo, Vec2::new(lo.x, hi.y), bottom, top);
    }
    if has_side(walls, Side::Right) {
        line(Vec2::new(hi.x, lo.y), hi, bottom, top);
    }
    out
}

/// Dynamic wall particles: the fluid lattice continued outward for ceil(support/dx)
/// layers behind every wall the tank has (corners filled where both walls exist).
/// Mass rho0 dx^2; density rho0, or for a pre-pressurised (hydrostatic) fluid the
/// hydrostatic density at the particle's depth below the highest such block's top.
/// Each obstacle's particles follow the tank's, tagged with the obstacle's index.
pub fn dynamic_wall_particles(scene: &Scene, params: &SimParams) -> WallInit {
    let mut out = WallInit::default();
    let Some(tank) = &scene.tank else { return out };
    if !params.dynamic_walls {
        return out;
    }
    let WallInit { pos, mass, rho, body } = &mut out;
    let dx = scene.dx;
    let layers = (params.support() / dx).ceil() as i64;
    let (lo, hi) = (Vec2::from(tank.min), Vec2::from(tank.max));
    let nx = ((hi.x - lo.x) / dx).round() as i64;
    let ny = ((hi.y - lo.y) / dx).round() as i64;
    let (sx, sy) = ((hi.x - lo.x) / nx.max(1) as f32, (hi.y - lo.y) / ny.max(1) as f32);
    let g = params.gravity.map_or(0.0, |g| g.length());
    let surface = scene
        .fluid
        .iter()
        .filter(|b| matches!(b.initial(), Initial::Hydrostatic))
        .map(|b| b.bounds().1[1])
        .fold(f32::NEG_INFINITY, f32::max);
    let walls = &tank.walls;
    for j in -layers..ny + layers {
        for i in -layers..nx + layers {
            let p = Vec2::new(lo.x + (i as f32 + 0.5) * sx, lo.y + (j as f32 + 0.5) * sy);
            let left = i < 0;
            let right = i >= nx;
            let bottom = j < 0;
            let top = j >= ny;
            if !(left || right || bottom || top) {
                continue; // inside the tank
            }
            let keep = (!left || has_side(walls, Side::Left))
                && (!right || has_side(walls, Side::Right))
                && (!bottom || has_side(walls, Side::Bottom))
                && (!top || has_side(walls, Side::Top));
            if !keep {
                continue;
            }
            let pressure = if surface.is_finite() { scene.rest_density * g * (surface - p.y).max(0.0) } else { 0.0 };
            pos.push(p);
            mass.push(scene.rest_density * sx * sy);
            rho.push(params.eos.density_for_pressure(pressure));
            body.push(TANK_BODY);
        }
    }
    // Obstacles: the same lattice inside each, to the support's depth below its
    // surface (deeper particles have no fluid within reach); a lattice point inside
    // two overlapping obstacles is one particle.
    let depth = layers as f32 * dx;
    for (p, k) in crate::scene::obstacle::lattice_inside_owned(&scene.obstacle, lo, Vec2::new(sx, sy), (nx, ny), depth) {
        let pressure = if surface.is_finite() { scene.rest_density * g * (surface - p.y).max(0.0) } else { 0.0 };
        pos.push(p);
        mass.push(scene.rest_density * sx * sy);
        rho.push(params.eos.density_for_pressure(pressure));
        body.push(k as u32);
    }
    out
}

/// The body of a tank wall particle ([`WallInit::body`]): it never moves.
pub const TANK_BODY: u32 = u32::MAX;

/// Dynamic wall particles as generated (unsorted), SoA.
#[derive(Debug, Clone, Default)]
pub struct WallInit {
    pub pos: Vec<Vec2>,
    /// kg/m
    pub mass: Vec<f32>,
    /// kg/m^2
    pub rho: Vec<f32>,
    /// The obstacle (index into `scene.obstacle`) each particle belongs to, or
    /// [`TANK_BODY`].
    pub body: Vec<u32>,
}

/// The mDBC ghost node of the wall particle at `p` (English et al. 2022): its mirror
/// image across the nearest boundary, 2 q - p with q the boundary's nearest point. For
/// a tank wall particle (outside [lo, hi]) q is `p` clamped to the tank; for an
/// obstacle's, the nearest point of that obstacle's surface.
pub fn mdbc_ghost(p: Vec2, lo: Vec2, hi: Vec2, obstacles: &[crate::scene::obstacle::Obstacle]) -> Vec2 {
    let inside_tank = p.x > lo.x && p.y > lo.y && p.x < hi.x && p.y < hi.y;
    let q = match obstacles
        .iter()
        .filter(|o| inside_tank && o.contains(p))
        .map(|o| o.nearest_surface(p))
        .min_by(|a, b| a.distance_squared(p).total_cmp(&b.distance_squared(p)))
    {
        Some(q) => q,
        None => p.clamp(lo, hi),
    };
    2.0 * q - p
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene;

    #[test]
    fn dynamic_walls_fill_the_support_behind_each_wall_and_leave_the_top_open() {
        let s = scene::load("hydrostatic", &["dx=0.1".into()]).unwrap();
        let p = SimParams::from_scene(&s).unwrap();
        assert!(p.dynamic_walls && p.walls.is_none());
        let WallInit { pos, mass, rho, .. } = dynamic_wall_particles(&s, &p);
        let layers = (p.support() / s.dx).ceil() as usize; // 3 at h = 1.5 dx
        assert_eq!(layers, 3);
        // Bottom: (20 + 2 * 3) x 3; left and right: 50 x 3 each (open top).
        assert_eq!(pos.len(), 26 * 3 + 2 * 50 * 3);
        assert!(pos.iter().all(|q| q.x < 0.0 || q.x > 2.0 || q.y < 0.0), "a wall particle inside the tank");
        assert!(pos.iter().all(|q| q.y < 5.0), "the open top has no wall");
        let deepest = pos.iter().map(|q| q.y).fold(f32::MAX, f32::min);
        assert!((deepest + 2.5 * 0.1).abs() < 1e-5, "layers continue the lattice: {deepest}");
        assert!(mass.iter().all(|&m| (m - 1000.0 * 0.01).abs() < 1e-3));
        assert!(rho.iter().all(|&r| r == 1000.0), "the seed's start: walls at rest density");
    }

    #[test]
    fn lennard_jones_walls_sit_at_r0_from_the_first_fluid_layer() {
        let s = scene::load("dam-break", &["boundary.model=lennard-jones".into()]).unwrap();
        let p = SimParams::from_scene(&s).unwrap();
        let walls = wall_particles(&s, &p);
        let fluid = fluid_particles(&s, &p);
        let nearest = fluid.pos.iter().flat_map(|f| walls.iter().map(move |w| f.distance(*w))).fold(f32::MAX, f32::min);
        assert!((nearest - p.walls.unwrap().r0).abs() < 1e-4, "nearest wall particle at {nearest}, r0 = {}", p.walls.unwrap().r0);
        // Corners are not doubled.
        for (i, a) in walls.iter().enumerate() {
            assert!(walls[i + 1..].iter().all(|b| a.distance(*b) > 1e-4), "duplicate wall particle at {a}");
        }
    }
}
