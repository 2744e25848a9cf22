//! Physics invariants: a lattice at rest stays at rest without
//! gravity; total momentum is conserved without walls; each particle keeps its mass
//! through the re-sorts.

use sphlab::scene;
use sphlab::sim::Solver;

mod common;
use common::{mass_kept_by_id, masses_by_id};

/// A box of water at rest, no gravity, with a tank of the given wall model or none.
fn resting_box(kernel: &str, walls: Option<&str>) -> scene::Scene {
    let text = format!(
        r#"
name = "rest"
dx = 0.1
kernel = "{kernel}"
gravity = [0.0, 0.0]
eos = {{ c0 = 20.0 }}
xsph = {{ eps = 0.5 }}
time = {{ end = 1.0, output_every = 0.1 }}
{region}
[[fluid]]
shape = "box"
min = [0.0, 0.0]
max = [2.0, 1.0]
"#,
        region = match walls {
            Some(model) => format!("[boundary]\nmodel = \"{model}\"\n[tank]\nmin = [0.0, 0.0]\nmax = [2.0, 1.0]\n"),
            None => "[domain]\nmin = [-1.0, -1.0]\nmax = [3.0, 2.0]\n".to_string(),
        }
    );
    scene::from_toml("rest", &text, &[]).expect("valid scene")
}

#[test]
fn lattice_at_rest_stays_at_rest_without_gravity() {
    for kernel in ["gaussian", "cubic-spline", "wendland-c2"] {
        for walls in [None, Some("lennard-jones"), Some("dynamic")] {
            for integrator in ["symplectic-euler", "leapfrog"] {
                let mut s = resting_box(kernel, walls);
                s.time.integrator = toml::Value::String(integrator.into()).try_into().unwrap();
                let mut solver = Solver::new(&s).unwrap();
                let start = solver.fluid.pos.clone();
                let start_ids = solver.fluid.id.clone();
                for _ in 0..200 {
                    solver.step(None).expect("step");
                }
                let max_speed = solver.fluid.vel.iter().map(|v| v.length()).fold(0.0f32, f32::max);
                let mut max_shift = 0.0f32;
                for (p, id) in solver.fluid.pos.iter().zip(&solver.fluid.id) {
                    let i = start_ids.iter().position(|x| x == id).unwrap();
                    max_shift = max_shift.max(p.distance(start[i]));
                }
                let max_drho = solver.fluid.rho.iter().map(|r| (r / 1000.0 - 1.0).abs()).fold(0.0f32, f32::max);
                assert!(
                    max_speed < 1e-6 && max_shift < 1e-7 && max_drho < 1e-6,
                    "{kernel}, walls {walls:?}, {integrator}: speed {max_speed}, shift {max_shift}, density error {max_drho}"
                );
            }
        }
    }
}

#[test]
fn momentum_is_conserved_without_walls() {
    // The drop (no walls, no gravity) with every kernel and both density modes:
    // pairwise antisymmetric forces (eq 32) conserve total momentum to round-off.
    for sets in [
        vec!["kernel=wendland-c2"],
        vec!["kernel=gaussian", "viscosity.alpha=1.0", "viscosity.beta=1.0"],
        vec!["kernel=cubic-spline", "density.mode=summation", "xsph.eps=0.5"],
        vec!["density.diffusion=0.1", "time.integrator=leapfrog"],
        // The pressure treatments' pair terms are antisymmetric too: the Riemann solver's
        // 2 P* (R3, in place of the viscosity) and the artificial pressure (T1).
        vec!["riemann.enabled=true", "viscosity.alpha=0", "riemann.limiter=10"],
        vec!["tensile.epsilon=0.2"],
    ] {
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        let mut scene = scene::load("drop", &sets).unwrap();
        scene.dx = 0.05;
        let mut solver = Solver::new(&scene).unwrap();
        let mass = solver.fluid.total_mass();
        let mass0 = masses_by_id(&solver.fluid);
        let p0 = solver.fluid.momentum();
        // The scale: total mass times the largest speed (100 m/s at the rim).
        let scale = mass * 100.0;
        for _ in 0..200 {
            solver.step(None).expect("step");
        }
        let p1 = solver.fluid.momentum();
        let drift = (p1 - p0).length() / scale;
        assert!(drift < 1e-5, "{sets:?}: momentum changed by {drift:e} of M v_max ({p0:?} -> {p1:?})");
        mass_kept_by_id(&solver.fluid, &mass0).unwrap_or_else(|e| panic!("{sets:?}: {e}"));
    }
}

/// Masses that differ from particle to particle (the drop's lattice with every mass
/// scaled by 1 + 0.05 (id mod 7)), so a mass left behind by a re-sort shows: after each
/// of 100 steps every particle, found by id, still has its own mass.
#[test]
fn each_particle_keeps_its_mass_through_re_sorts() {
    let mut scene = scene::load("drop", &[]).unwrap();
    scene.dx = 0.1;
    let s = Solver::new(&scene).unwrap();
    let f = &s.fluid;
    let mass: Vec<f32> = f.mass.iter().enumerate().map(|(i, &m)| m * (1.0 + 0.05 * (i % 7) as f32)).collect();
    let mut solver = Solver::from_parts(s.params.clone(), f.pos.clone(), f.vel.clone(), f.rho.clone(), mass, vec![]);
    let mass0 = masses_by_id(&solver.fluid);
    let mut moved = 0;
    for step in 1..=100 {
        let before = solver.fluid.id.clone();
        solver.step(None).expect("step");
        moved += solver.fluid.id.iter().zip(&before).filter(|(a, b)| a != b).count();
        mass_kept_by_id(&solver.fluid, &mass0).unwrap_or_else(|e| panic!("step {step}: {e}"));
    }
    // The check means something only if the re-sorts moved particles between slots.
    assert!(moved > 0, "no re-sort changed the order");
}
