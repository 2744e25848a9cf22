//! The hydrostatic column (the seed's calm-water test): after settling, the mean
//! pressure of the bottom band (depth 3.7-4.0 m) equals rho0 g x its mean depth, and
//! the seed's start (at rest, no pressure) rings with an oscillation that decays.
//! Reproduce: `cargo run --release -- run hydrostatic [--set fluid.0.initial.kind=hydrostatic]`.

use sphlab::run::{run, RunOptions, RunResult};
use sphlab::scene;

fn run_column(sets: &[&str], end: f64, every: f64) -> RunResult {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    let scene = scene::load("hydrostatic", &sets).expect("hydrostatic scene");
    let result = run(&scene, &RunOptions { end_secs: Some(end), every_secs: Some(every), ..Default::default() }).expect("run");
    assert!(result.error.is_none(), "{sets:?}: {:?}", result.error);
    assert!(result.column("escaped").iter().all(|&e| e == 0.0), "{sets:?}: water left the tank");
    result
}

/// Mean of `column` over rows with t in [t0, t1].
fn window_mean(r: &RunResult, column: &str, t0: f64, t1: f64) -> f64 {
    let v: Vec<f64> = r.column("t").iter().zip(r.column(column)).filter(|(t, _)| **t >= t0 && **t <= t1).map(|(_, v)| v).collect();
    v.iter().sum::<f64>() / v.len() as f64
}

/// Peak-to-peak of `column` over rows with t in [t0, t1).
fn window_range(r: &RunResult, column: &str, t0: f64, t1: f64) -> f64 {
    let v: Vec<f64> = r.column("t").iter().zip(r.column(column)).filter(|(t, _)| **t >= t0 && **t < t1).map(|(_, v)| v).collect();
    v.iter().cloned().fold(f64::MIN, f64::max) - v.iter().cloned().fold(f64::MAX, f64::min)
}

#[test]
fn pre_pressurised_column_holds_hydrostatic_pressure_within_2_percent() {
    let r = run_column(&["dx=0.1", "fluid.0.initial.kind=hydrostatic"], 2.0, 0.01);
    let p = window_mean(&r, "band_pressure", 1.0, 2.0);
    let reference = window_mean(&r, "band_pressure_ref", 1.0, 2.0);
    let err = (p - reference).abs() / reference;
    println!("pre-pressurised: band pressure {p:.0} Pa vs rho0 g depth {reference:.0} Pa: {:.2} %", err * 100.0);
    assert!(err < 0.02, "band pressure {p} vs {reference}: {:.2} % > 2 %", err * 100.0);
    let last = r.summary.errors["band_pressure_rel_err"];
    assert!(last < 0.02, "final band pressure error {:.2} %", last * 100.0);
    // It starts in equilibrium: the residual oscillation is small.
    let osc = r.summary.errors["band_pressure_osc_rel"];
    assert!(osc < 0.01, "residual oscillation {:.2} % of rho0 g depth", osc * 100.0);
}

#[test]
fn seed_start_at_rest_rings_and_the_oscillation_decays() {
    // At rest with no pressure: the column falls onto the floor and rings (the seed's
    // Figures 18-19). Sampled every 5 ms, well inside the ~0.2 s acoustic period.
    let r = run_column(&["dx=0.1"], 6.0, 0.005);
    let ranges: Vec<f64> = (0..6).map(|w| window_range(&r, "band_pressure", w as f64, w as f64 + 1.0)).collect();
    println!("band pressure peak-to-peak per second: {:?}", ranges.iter().map(|x| x.round()).collect::<Vec<_>>());
    for w in 1..6 {
        assert!(ranges[w] < ranges[w - 1], "oscillation grew in second {w}: {ranges:?}");
    }
    assert!(ranges[5] < 0.3 * ranges[0], "oscillation did not decay enough: {ranges:?}");
    // The oscillation is about the hydrostatic value.
    let p = window_mean(&r, "band_pressure", 5.0, 6.0);
    let reference = window_mean(&r, "band_pressure_ref", 5.0, 6.0);
    println!("seed start, mean over 5-6 s: {p:.0} Pa vs {reference:.0} Pa");
    assert!((p - reference).abs() / reference < 0.02, "mean band pressure {p} vs {reference}");
}

#[test]
fn seed_lennard_jones_walls_hold_the_water_with_a_known_pressure_bias() {
    // The seed's repulsive walls take no part in the kernel sums, so fluid next to the
    // floor has a truncated kernel; its pressure reads high. Measured, not hidden:
    // the band reads 8-15 % above rho0 g depth, more at coarse dx, where the few
    // layers by the wall are a larger share of the 0.3 m band (docs/accuracy.md,
    // "Hydrostatic column (reference: rho0 g depth)").
    let r = run_column(
        &["dx=0.1", "boundary.model=lennard-jones", "h_over_dx=1.3", "fluid.0.initial.kind=hydrostatic", "viscosity.alpha=0.5"],
        2.0,
        0.01,
    );
    let p = window_mean(&r, "band_pressure", 1.0, 2.0);
    let reference = window_mean(&r, "band_pressure_ref", 1.0, 2.0);
    let bias = (p - reference) / reference;
    println!("LJ walls: band pressure {p:.0} Pa vs {reference:.0} Pa: {:+.2} %", bias * 100.0);
    assert!(bias > 0.0 && bias < 0.2, "LJ band-pressure bias {:+.2} %", bias * 100.0);
}
