//! The elliptical drop (Monaghan 1994) against its exact ODE (PHYSICS.md "Validation").
//! Reproduce: `cargo run --release -- run drop` (errors in out/drop/summary.json).

use sphlab::run::{run, RunOptions, RunResult};
use sphlab::scene;

fn run_drop(sets: &[&str], end: f64) -> RunResult {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    let scene = scene::load("drop", &sets).expect("drop scene");
    let result = run(&scene, &RunOptions { end_secs: Some(end), ..Default::default() }).expect("run");
    assert!(result.error.is_none(), "the drop blew up: {:?}", result.error);
    result
}

fn check_axes(result: &RunResult, label: &str) {
    // Monaghan (1994) / the seed: b = 1.0831 at 0.8 ms and 1.4392 at 3.8 ms.
    for (t, quoted) in [(0.0008, 1.0831), (0.0038, 1.4392)] {
        let b = result.value_at("semi_major", t).expect("a row at the check time");
        let exact = result.value_at("semi_major_exact", t).unwrap();
        assert!((exact - quoted).abs() < 2e-4, "exact ODE {exact} vs the quoted {quoted}");
        let err = (b - exact).abs() / exact;
        println!("{label}: semi-major at {:.1} ms = {b:.5} (exact {exact:.5}), error {:.3} %", t * 1e3, err * 100.0);
        assert!(err < 0.01, "{label}: semi-major axis at {t} s is {b}, exact {exact}: error {:.2} % > 1 %", err * 100.0);
    }
    // Incompressibility: a b = R^2 within 1 % at every output time.
    for (a, b) in result.column("semi_minor").iter().zip(result.column("semi_major")) {
        assert!((a * b - 1.0).abs() < 0.01, "{label}: a b = {} (R^2 = 1)", a * b);
    }
}

#[test]
fn drop_semi_major_axis_follows_the_exact_ode() {
    let result = run_drop(&[], 0.0038);
    check_axes(&result, "symplectic Euler");
    // Centre pressure: WCSPH rings acoustically about the exact value (the seed found
    // the same). Report the error; bound it so a regression to the seed's "hardly
    // useful" pressure fails.
    let rms = result.summary.errors["centre_pressure_rms_rel_err"];
    println!("centre pressure rms error / p_c(0) = {:.1} %", rms * 100.0);
    assert!(rms < 0.06, "centre pressure rms error {:.1} % of p_c(0)", rms * 100.0);
}

#[test]
fn drop_with_leapfrog_and_cubic_spline_also_follows_the_ode() {
    let result = run_drop(&["time.integrator=leapfrog", "kernel=cubic-spline"], 0.0038);
    check_axes(&result, "leapfrog + cubic spline");
}

#[test]
fn drop_with_the_seed_gaussian_kernel_follows_the_ode() {
    let result = run_drop(&["kernel=gaussian"], 0.0038);
    check_axes(&result, "Gaussian");
}

#[test]
fn drop_runs_no_wall_or_gravity_pass() {
    let scene = scene::load("drop", &[]).unwrap();
    let solver = sphlab::sim::Solver::new(&scene).unwrap();
    assert!(solver.walls.is_none() && solver.params.walls.is_none(), "the drop has no walls");
    assert!(solver.params.gravity.is_none(), "the drop has no gravity");
    assert_eq!(solver.params.xsph_eps, 0.0, "the drop scene runs no XSPH pass");
}
