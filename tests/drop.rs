//! The elliptical drop (Monaghan 1994) against its exact ODE (docs/physics.md "Validation").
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
    // The picture is pressure colour: particle-to-particle noise and interior suction
    // (the exact pressure is >= 0 everywhere inside) in % of p_c(0) = 5 MPa. The scene's
    // Riemann-solver pressure reads 0.5 % and none; the seed's method (alpha = 0.1, no
    // Riemann solver) 18 % and -97 % (docs/accuracy.md, "Drop (exact answer: the
    // ellipse ODE)").
    let p0 = 0.5 * 1000.0 * 100.0f64.powi(2);
    let noise = result.summary.errors["pressure_noise_mean"] / p0;
    let suction = result.summary.errors["min_interior_pressure"] / p0;
    println!("pressure noise {:.2} %, lowest interior pressure {:.1} % of p_c(0)", noise * 100.0, suction * 100.0);
    assert!(noise < 0.02, "pressure noise {:.1} % of p_c(0) (> 2 %)", noise * 100.0);
    assert!(suction > -0.05, "interior suction to {:.1} % of p_c(0) (< -5 %)", suction * 100.0);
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

#[test]
fn the_axis_probe_reads_the_exact_semi_axes_at_t0_and_under_the_exact_linear_flow() {
    // The semi-axes are the lattice's second moments referred to
    // those at t = 0 (`Probes::drop_ellipse`), so the probe reads R at t = 0 on the ring
    // lattice at any dx (the uniform-ellipse formula a = 2 sqrt(<x^2>) reads
    // R (1 - dr^2 / 4R^2): 0.25 % short at dx = 0.1), and it reads the exact a, b of
    // the lattice carried by the exact flow x -> x a/R, y -> y b/R.
    use sphlab::probe::{ParticleView, Probes};
    for dx in ["0.1", "0.07", "0.05", "0.03", "0.025", "0.0125"] {
        let scene = scene::load("drop", &[format!("dx={dx}")]).unwrap();
        let solver = sphlab::sim::Solver::new(&scene).unwrap();
        let probes = Probes::new(&scene, &solver.params);
        let names = probes.names();
        let col = |name: &str| names.iter().position(|n| n == name).unwrap();
        let f = &solver.fluid;
        let r = 1.0; // the scene's radius, m
        let row = probes.measure(0.0, ParticleView { pos: &f.pos, vel: &f.vel, rho: &f.rho, mass: &f.mass }, None);
        let (a, b) = (row[col("semi_minor")], row[col("semi_major")]);
        println!("dx = {dx}: t = 0: a - R = {:.2e}, b - R = {:.2e}", a - r, b - r);
        assert!(((a - r) / r).abs() < 1e-6 && ((b - r) / r).abs() < 1e-6, "dx = {dx}: at t = 0 a = {a}, b = {b}, R = {r}");
        // The exact ellipse at 3.8 ms (b = 1.4392 m), the lattice carried there exactly.
        let stretch = 1.4392f32;
        let pos: Vec<_> = f.pos.iter().map(|p| glam::Vec2::new(p.x / stretch, p.y * stretch)).collect();
        let row = probes.measure(0.0038, ParticleView { pos: &pos, vel: &f.vel, rho: &f.rho, mass: &f.mass }, None);
        let (a, b) = (row[col("semi_minor")], row[col("semi_major")]);
        let (ea, eb) = (r / stretch as f64, r * stretch as f64);
        println!("dx = {dx}: stretched: a/a_exact - 1 = {:.2e}, b/b_exact - 1 = {:.2e}", a / ea - 1.0, b / eb - 1.0);
        assert!((a / ea - 1.0).abs() < 1e-6 && (b / eb - 1.0).abs() < 1e-6, "dx = {dx}: stretched a = {a} ({ea}), b = {b} ({eb})");
    }
}

/// The mean pressure (Pa) of the drop's particles in bands of |y - y_c| a quarter of its
/// semi-major axis / 40 wide, over the middle half of its width, at `t_secs`.
fn axis_bands(t_secs: f64) -> Vec<f64> {
    let scene = scene::load("drop", &[]).unwrap();
    let mut s = sphlab::sim::Solver::new(&scene).unwrap();
    while s.time_secs() < t_secs {
        s.step(Some(t_secs - s.time_secs())).unwrap();
    }
    let f = &s.fluid;
    let n = f.len() as f32;
    let c = f.pos.iter().fold(glam::Vec2::ZERO, |a, p| a + *p) / n;
    let (xmax, ymax) = f.pos.iter().fold((0f32, 0f32), |(a, b), p| (a.max((p.x - c.x).abs()), b.max((p.y - c.y).abs())));
    let band = 0.25 * ymax / 40.0;
    let mut sums = vec![(0.0f64, 0usize); 12];
    for (p, r) in f.pos.iter().zip(&f.rho) {
        let k = ((p.y - c.y).abs() / band) as usize;
        if (p.x - c.x).abs() < 0.5 * xmax && k < sums.len() {
            sums[k].0 += s.params.eos.pressure(*r) as f64;
            sums[k].1 += 1;
        }
    }
    sums.iter().map(|(p, k)| p / (*k).max(1) as f64).collect()
}

#[test]
fn the_drops_axis_row_is_the_ring_lattices_aligned_row() {
    // docs/accuracy.md, "The drop's axis row": the disc's rings put a particle at
    // theta = 0 and pi on every other ring, a radial row on the x axis that the flow's
    // symmetry keeps there; stretched 13-fold by t = 20 ms it reads 171 kPa where the
    // bands beside it average 125 (a throwaway build with each ring's phase at k times
    // the golden ratio read 117 against 113-129). When the lattice is changed, this
    // fails: then the docs' explanation and the drop's figures go with it.
    let p = axis_bands(0.02);
    let beside = p[1..7].iter().sum::<f64>() / 6.0;
    println!("bands' mean pressure, kPa: {:?}", p.iter().map(|v| (v / 100.0).round() / 10.0).collect::<Vec<_>>());
    assert!(p[0] > 1.2 * beside, "the axis band reads {} Pa against {beside} beside it", p[0]);
}
