//! Physics invariants (STYLE.md "Tests"): a lattice at rest stays at rest without
//! gravity; total momentum is conserved without walls.

use sphlab::scene;
use sphlab::sim::Solver;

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
    ] {
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        let mut scene = scene::load("drop", &sets).unwrap();
        scene.dx = 0.05;
        let mut solver = Solver::new(&scene).unwrap();
        let mass = solver.fluid.total_mass();
        let p0 = solver.fluid.momentum();
        // The scale: total mass times the largest speed (100 m/s at the rim).
        let scale = mass * 100.0;
        for _ in 0..200 {
            solver.step(None).expect("step");
        }
        let p1 = solver.fluid.momentum();
        let drift = (p1 - p0).length() / scale;
        assert!(drift < 1e-5, "{sets:?}: momentum changed by {drift:e} of M v_max ({p0:?} -> {p1:?})");
        assert!((solver.fluid.total_mass() - mass).abs() < 1e-9 * mass, "mass changed");
    }
}
