//! Soak: a headless dam break for 100 000 steps on the CPU. No non-finite
//! value, no fluid particle outside the tank, each particle's mass (by id) unchanged,
//! the energy (kinetic + potential) never above its start, and no fluid particle closer
//! to a wall particle than half a spacing at any check; as the scene ships, and with XSPH
//! (0.5). Runs in the default test command (about a minute each in release mode on two
//! cores), so CI runs it.

use glam::Vec2;
use sphlab::scene;
use sphlab::sim::Solver;

mod common;
use common::{mass_kept_by_id, masses_by_id};

#[test]
fn dam_break_100k_steps_stays_bounded() {
    soak(&["dx=1.0"], 100_000);
}

/// With XSPH the particles move at the smoothed velocity v + dv, and so the continuity
/// equation reads it (`density.transport_velocity`; docs/pressure.md, "The continuity at
/// the transport velocity"); with v alone the water settles into the floor and the
/// bottom layer crosses dx/2 from the wall particles (at t = 36.6 s, step 32 000 or so).
#[test]
fn dam_break_with_xsph_100k_steps_stays_bounded() {
    soak(&["dx=1.0", "xsph.eps=0.5"], 100_000);
}

fn soak(sets: &[&str], steps: u64) {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    let scene = scene::load("dam-break", &sets).unwrap();
    let tank = scene.tank.clone().expect("the dam break has a tank");
    let mut solver = Solver::new(&scene).unwrap();
    let g = solver.params.gravity.expect("gravity").length() as f64;
    let floor = tank.min[1] as f64;
    let energy = |s: &Solver| -> (f64, f64) {
        let f = &s.fluid;
        let ke: f64 = f.mass.iter().zip(&f.vel).map(|(&m, v)| 0.5 * m as f64 * v.length_squared() as f64).sum();
        let pe: f64 = f.mass.iter().zip(&f.pos).map(|(&m, p)| m as f64 * g * (p.y as f64 - floor)).sum();
        (ke, pe)
    };
    let mass0 = masses_by_id(&solver.fluid);
    let (ke0, pe0) = energy(&solver);
    let e0 = ke0 + pe0;
    // The scene's walls (mDBC particle layers by default; Lennard-Jones lines with
    // --preset seed).
    let walls: Vec<Vec2> = match (&solver.walls, &solver.dynamic_walls) {
        (Some(lj), _) => lj.pos.clone(),
        (None, Some(layers)) => layers.pos.clone(),
        (None, None) => panic!("the dam break has walls"),
    };
    let half = 0.5 * solver.params.dx;
    let (lo, hi) = (solver.params.region_min, solver.params.region_max);
    let mut close_ever = std::collections::HashSet::new();
    let mut max_e_rel = f64::MIN;
    let mut min_gap = f32::MAX;
    const CHECK_EVERY: u64 = 500;
    for step in 1..=steps {
        if let Err(e) = solver.step(None) {
            panic!("step {step}: {e}");
        }
        if step % CHECK_EVERY == 0 || step == steps {
            let f = &solver.fluid;
            assert!(f.pos.iter().chain(&f.vel).all(|v| v.is_finite()) && f.rho.iter().all(|r| r.is_finite()), "non-finite at step {step}");
            let outside = f.pos.iter().filter(|p| !(p.x >= lo.x && p.y >= lo.y && p.x <= hi.x && p.y <= hi.y)).count();
            assert_eq!(outside, 0, "{outside} fluid particles outside the tank at step {step}");
            mass_kept_by_id(f, &mass0).unwrap_or_else(|e| panic!("step {step}: {e}"));
            let (ke, pe) = energy(&solver);
            let rel = (ke + pe - e0) / e0;
            max_e_rel = max_e_rel.max(rel);
            // Viscosity only takes energy away; 0.5 % of slack for the elastic energy the
            // weakly compressible fluid stores and gives back.
            assert!(rel <= 5e-3, "energy grew by {:.3} % at step {step} (t = {:.2} s)", 100.0 * rel, solver.time_secs());
            for (p, id) in f.pos.iter().zip(&f.id) {
                let gap = walls.iter().map(|w| w.distance(*p)).fold(f32::MAX, f32::min);
                min_gap = min_gap.min(gap);
                if gap < half {
                    close_ever.insert(*id);
                }
            }
            // docs/stability.md's claim (Soak): the walls keep every fluid particle at least dx/2 away.
            assert!(
                close_ever.is_empty(),
                "{} fluid particle(s) within dx/2 of a wall particle by step {step} (t = {:.2} s), ids {:?}",
                close_ever.len(),
                solver.time_secs(),
                close_ever.iter().take(10).collect::<Vec<_>>()
            );
        }
    }
    let (ke, pe) = energy(&solver);
    println!(
        "soak {sets:?}: {} particles, {steps} steps to t = {:.1} s; energy {:.4} of its start (max excursion {:+.3} %), KE now {:.2e} of E0; \
         {} particle(s) came closer than dx/2 to a wall particle at a check (every {CHECK_EVERY} steps), the closest {:.2} dx",
        solver.num_fluid(),
        solver.time_secs(),
        (ke + pe) / e0,
        100.0 * max_e_rel,
        ke / e0,
        close_ever.len(),
        min_gap / solver.params.dx
    );
}
