//! Every option of the method is selectable per scene and by `--set`, and each one
//! runs: kernels, density modes, delta-SPH, both EOS, both integrators, fixed and
//! adaptive steps, both wall models.

use sphlab::run::{run, RunOptions};
use sphlab::scene;
use sphlab::sim::Solver;

fn sets(s: &[&str]) -> Vec<String> {
    s.iter().map(|x| x.to_string()).collect()
}

#[test]
fn every_combination_runs_the_dam_break_and_stays_finite() {
    for kernel in ["gaussian", "cubic-spline", "wendland-c2"] {
        for density in ["continuity", "summation"] {
            for eos in ["tait", "linear"] {
                for integrator in ["symplectic-euler", "leapfrog"] {
                    for walls in ["lennard-jones", "dynamic"] {
                        let o = sets(&[
                            "dx=1.0",
                            &format!("kernel={kernel}"),
                            &format!("density.mode={density}"),
                            &format!("eos.kind={eos}"),
                            &format!("time.integrator={integrator}"),
                            &format!("boundary.model={walls}"),
                            "density.diffusion=0.1",
                        ]);
                        let scene = scene::load("dam-break", &o).unwrap();
                        let mut solver = Solver::new(&scene).unwrap();
                        for _ in 0..40 {
                            solver.step(None).unwrap_or_else(|e| panic!("{o:?}: {e}"));
                        }
                        let f = &solver.fluid;
                        assert!(f.pos.iter().chain(&f.vel).all(|v| v.is_finite()) && f.rho.iter().all(|r| r.is_finite()), "{o:?}");
                        assert!(solver.time_secs() > 0.0);
                    }
                }
            }
        }
    }
}

#[test]
fn fixed_step_and_linear_eos_drop_follow_the_ode() {
    for o in [sets(&["time.mode=fixed", "time.dt=5e-6"]), sets(&["eos.kind=linear"]), sets(&["eos.b=1.5e8"])] {
        let scene = scene::load("drop", &o).unwrap();
        let r = run(&scene, &RunOptions { end_secs: Some(0.0038), ..Default::default() }).unwrap();
        assert!(r.error.is_none(), "{o:?}: {:?}", r.error);
        let err = r.summary.errors["semi_major_rel_err_at_3.8ms"];
        assert!(err < 0.01, "{o:?}: semi-major error at 3.8 ms {:.3} %", err * 100.0);
        if o[0] == "time.mode=fixed" {
            assert!((r.summary.dt_min - 5e-6).abs() < 1e-12 && (r.summary.dt_max - 5e-6).abs() < 1e-12);
            assert_eq!(r.summary.steps, 760, "3.8 ms / 5 us");
        }
    }
}

#[test]
fn c0_and_b_are_linked_by_eq_48() {
    let s = scene::load("dam-break", &[]).unwrap();
    let solver = Solver::new(&s).unwrap();
    // c0 = 10 sqrt(2 g H), H = 40 m (eq 37); B = rho0 c0^2 / 7 (eq 48).
    let c0 = 10.0 * (2.0f32 * 9.81 * 40.0).sqrt();
    assert!((solver.params.eos.c0 - c0).abs() < 1e-3, "c0 = {}", solver.params.eos.c0);
    let b = solver.params.eos.stiffness_b();
    let s2 = scene::load("dam-break", &[format!("eos.b={b}")]).unwrap();
    let c0_back = Solver::new(&s2).unwrap().params.eos.c0;
    assert!((c0_back - c0).abs() < 1e-2, "c0 from B: {c0_back} vs {c0}");
    // The LJ strength D = 5 g H (the seed's, Monaghan 1994), with the seed's walls.
    let lj = Solver::new(&scene::load("dam-break", &["boundary.model=lennard-jones".to_string()]).unwrap()).unwrap();
    let d = lj.params.walls.unwrap().strength;
    assert!((d - 5.0 * 9.81 * 40.0).abs() < 0.1, "D = {d}");
}

/// `eos.pressure_floor` (F1, docs/pressure.md) reaches the solver's EOS and sets the
/// density below which the blow-up guard reads a particle at the floor's density.
#[test]
fn the_pressure_floor_reaches_the_eos_and_the_guard() {
    let params = |s: &[&str]| Solver::new(&scene::load("dam-break", &sets(s)).unwrap()).unwrap().params;
    let free = params(&[]);
    assert!(!free.eos.has_floor() && free.guard_floor_density() == f32::MIN);
    let rho0 = free.eos.rest_density;
    let zero = params(&["eos.pressure_floor=0"]);
    assert_eq!((zero.eos.floor, zero.guard_floor_density()), (0.0, rho0));
    assert_eq!(zero.eos.pressure(0.8 * rho0), 0.0);
    let deep = params(&["eos.pressure_floor=-5e4"]);
    let rho_f = deep.guard_floor_density();
    assert!(rho_f > 0.5 * rho0 && rho_f < rho0 && (deep.eos.pressure(rho_f) + 5e4).abs() < 50.0, "floor density {rho_f}");
    assert_eq!(deep.eos.pressure(0.5 * rho0), -5e4);
    // Summation mode guards compression only, with a deeper floor or without.
    assert_eq!(params(&["density.mode=summation"]).guard_floor_density(), rho0);
    assert_eq!(params(&["density.mode=summation", "eos.pressure_floor=-5e4"]).guard_floor_density(), rho0);
}
