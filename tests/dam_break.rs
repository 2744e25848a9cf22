//! The dam break against Martin & Moyce (1952), height/width = 2 (docs/physics.md
//! "Validation"; data: `scene::reference::MARTIN_MOYCE_N2_2`, their Figure 3 for
//! a = 2.25 in as digitised by PySPH). Reproduce: `cargo run --release -- run dam-break`.

use sphlab::run::{run, RunOptions};
use sphlab::scene::{self, reference};

#[test]
fn surge_front_tracks_martin_and_moyce_and_no_particle_leaves_the_tank() {
    let scene = scene::load("dam-break", &[]).unwrap();
    // T = t sqrt(2 g / a) = 3 at t = 3.03 s for a = 20 m; the scene ends at t = 3 s.
    let result = run(&scene, &RunOptions::default()).expect("run");
    assert!(result.error.is_none(), "{:?}", result.error);
    for (t, esc) in result.column("t").iter().zip(result.column("escaped")) {
        assert_eq!(esc, 0.0, "{esc} particles left the tank by t = {t} s");
    }
    let big_t = result.column("T");
    let z = result.column("front_over_width");
    assert_eq!(z[0], 1.0, "the front starts at the column's width");
    // The front never runs backwards.
    for w in z.windows(2) {
        assert!(w[1] >= w[0] - 1e-3, "front went back: {} -> {}", w[0], w[1]);
    }
    let table: Vec<(f64, f64)> = big_t.iter().copied().zip(z.iter().copied()).collect();
    let mut compared = 0;
    for &(te, ze) in &reference::MARTIN_MOYCE_N2_2 {
        let Some(zs) = reference::interpolate(&table, te) else { continue };
        compared += 1;
        let rel = (zs - ze) / ze;
        println!("T = {te:.3}: front x/a = {zs:.3}, Martin & Moyce {ze:.3} ({:+.1} %)", rel * 100.0);
        // WCSPH (like every inviscid model) leads the experiment, whose gate took time
        // to release (Colagrossi & Landrini 2003 see the same); within 20 % here.
        assert!(rel.abs() < 0.20, "front at T = {te}: {zs} vs experiment {ze}");
    }
    assert!(compared >= 3, "only {compared} experimental points inside the run");
    let rms = result.summary.errors["front_rms_err"];
    println!("front rms error (x/a) = {rms:.3}");
    // The target: no suction below -0.2 rho g H away from the free surface and the
    // walls (measured -0.063 with the scene's Riemann solver; -0.26 without it).
    let suction = result.summary.errors["min_interior_pressure_rel"];
    assert!(suction > -0.2, "interior suction {suction} rho g H");
    // The column's height at the wall falls as it collapses.
    let h = result.column("column_height");
    assert!(h[h.len() - 1] < 0.75 * h[0], "column height {} -> {}", h[0], h[h.len() - 1]);
}

/// Martin & Moyce's square column (n^2 = 1): the residual column at the left wall
/// within 5 % of their measurement on average over tau = t sqrt(g/a) = 0.56-3.06
/// (measured 2.5 %; docs/accuracy.md, "Square dam break (Martin & Moyce 1952,
/// height/width = 1): the residual column"), and the front within 20 % as above.
/// Reproduce: `cargo run --release -- run dam-break-square`.
#[test]
fn square_column_drains_as_martin_and_moyce_measured() {
    let scene = scene::load("dam-break-square", &[]).unwrap();
    let result = run(&scene, &RunOptions::default()).expect("run");
    assert!(result.error.is_none(), "{:?}", result.error);
    assert!(result.column("escaped").iter().all(|&e| e == 0.0), "a particle left the tank");
    let (tau, h) = (result.column("tau"), result.column("column_over_height"));
    let table: Vec<(f64, f64)> = tau.iter().copied().zip(h.iter().copied()).collect();
    for &(te, he) in &reference::MARTIN_MOYCE_N2_1_COLUMN {
        if let Some(hs) = reference::interpolate(&table, te) {
            println!("tau = {te:.2}: column eta/a = {hs:.3}, Martin & Moyce {he:.3} ({:+.1} %)", (hs / he - 1.0) * 100.0);
        }
    }
    let e = &result.summary.errors;
    assert_eq!(e["column_height_points_compared"], 5.0, "the run covers tau = 0.56-3.06");
    let mean = e["column_height_mean_rel_err"];
    assert!(mean < 0.05, "column height {:.1} % off Martin & Moyce on average", mean * 100.0);
    assert!(e["column_height_max_rel_err"] < 0.15, "{}", e["column_height_max_rel_err"]);
    // The front leads the experiment as for n^2 = 2 (its gate's release time).
    assert!(e["front_max_rel_err"] < 0.20, "front {} off", e["front_max_rel_err"]);
    assert_eq!(e["front_points_compared"], 20.0);
}
