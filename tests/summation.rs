//! Summation density on a free surface (eq 8a, docs/physics.md "Density"): the sum over
//! the scene's starting lattice reads rho0, a support the free surface cuts reads
//! rho0 rather than a deficit, so the elliptical drop runs without tension, where the
//! plain sum (the seed's) pulls its surface apart and trips the app's guard.
//! Reproduce: `cargo run --release -- show drop --set density.mode=summation > d.toml`,
//! then `cargo run --release -- run d.toml --end 0.008 [--set density.free_surface=false]`.

use sphlab::app::lab::Lab;
use sphlab::run::{run, RunOptions};
use sphlab::scene;
use sphlab::sim::{Eval, Solver};
use sphlab::stepper::Backend;
use sphlab::ui::UiCommand;

fn load(name: &str, sets: &[&str]) -> scene::Scene {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    scene::load(name, &sets).unwrap_or_else(|e| panic!("{name} {sets:?}: {e}"))
}

#[test]
fn the_free_surface_sum_reads_rho0_inside_and_at_the_surface() {
    // The square column at rest on its lattice (Wendland C2, h = 1.3 dx: the plain sum
    // reads 1.0105 rho0 inside and down to about half at a corner).
    for (free, inside_lo, inside_hi) in [(true, 0.9999, 1.0001), (false, 1.009, 1.012)] {
        let scene = load("dam-break-square", &["density.mode=summation", &format!("density.free_surface={free}"), "dx=2.0"]);
        let mut solver = Solver::new(&scene).unwrap();
        solver.eval(Eval::Plain);
        let rho0 = solver.params.eos.rest_density;
        let rho = &solver.fluid.rho;
        let (lo, hi) = rho.iter().fold((f32::MAX, f32::MIN), |(a, b), &r| (a.min(r / rho0), b.max(r / rho0)));
        // The particle nearest the block's centre has a full support.
        let (min, max) = (scene.fluid[0].bounds().0, scene.fluid[0].bounds().1);
        let centre = glam::Vec2::new(0.5 * (min[0] + max[0]), 0.5 * (min[1] + max[1]));
        let inner = (0..rho.len()).min_by(|&a, &b| solver.fluid.pos[a].distance(centre).total_cmp(&solver.fluid.pos[b].distance(centre)));
        let inside = rho[inner.unwrap()] / rho0;
        println!("free_surface = {free}: rho/rho0 inside {inside:.5}, range {lo:.4}..{hi:.4}");
        assert!(inside > inside_lo && inside < inside_hi, "free_surface = {free}: inside reads {inside} rho0");
        if free {
            assert!(lo >= 1.0, "the free-surface sum reads {lo} rho0 somewhere: below rho0");
        } else {
            assert!(lo < 0.8, "the plain sum should read a corner's deficit, read {lo}");
        }
    }
}

#[test]
fn the_drop_runs_without_tension_under_the_free_surface_sum() {
    // Measured (the commands above, to 8 ms): free surface noise 0.71 MPa, lowest
    // interior pressure 0, area within 0.56 %; plain noise 7.3 MPa, interior down to
    // -61 MPa, area 3.1 %. p_c(0) = 5 MPa.
    let mut results = Vec::new();
    for free in [true, false] {
        let scene = load("drop", &["density.mode=summation", &format!("density.free_surface={free}")]);
        let r = run(&scene, &RunOptions { end_secs: Some(0.008), ..RunOptions::default() }).expect("run");
        assert!(r.error.is_none(), "free_surface = {free}: {:?}", r.error);
        let e = &r.summary.errors;
        println!(
            "free_surface = {free}: noise {:.3e} Pa, min interior {:.3e} Pa, area {:.4}",
            e["pressure_noise_mean"], e["min_interior_pressure"], e["area_max_rel_err"]
        );
        results.push((e["pressure_noise_mean"], e["min_interior_pressure"], e["area_max_rel_err"]));
    }
    let (free, plain) = (results[0], results[1]);
    assert!(free.0 < 1.1e6, "free-surface noise {} Pa", free.0);
    assert!(free.1 >= 0.0, "free-surface interior suction {} Pa", free.1);
    assert!(free.2 < 0.01, "free-surface area error {}", free.2);
    assert!(plain.0 > 5.0 * free.0 && plain.1 < -1e7, "the plain sum's noise {} and suction {} Pa", plain.0, plain.1);
}

/// The drop in summation mode stepped as the app steps it (one measured, guarded step
/// at a time); returns the steps run and the pause message, if it paused.
fn app_drop(free_surface: bool, steps: usize) -> (u64, Option<String>) {
    let scene = load("drop", &["density.mode=summation", &format!("density.free_surface={free_surface}")]);
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("drop.toml");
    std::fs::write(&path, toml::to_string(&scene).expect("toml")).expect("write");
    let mut lab = Lab::new(path.to_str().unwrap(), None, Backend::Cpu).expect("lab");
    for _ in 0..steps {
        lab.apply(UiCommand::Step);
        if lab.blow_up.is_some() {
            break;
        }
    }
    (lab.steps(), lab.blow_up.clone())
}

#[test]
fn the_app_runs_the_summation_drop_and_names_the_plain_sums_flaw() {
    let (steps, paused) = app_drop(true, 150);
    assert_eq!((steps, paused.as_deref()), (150, None), "the free-surface sum");
    let (steps, paused) = app_drop(false, 150);
    let why = paused.unwrap_or_else(|| panic!("the plain sum ran {steps} steps without a pause"));
    println!("plain: paused after {steps} steps: {why}");
    assert!(why.contains("free surface") && why.contains("continuity"), "{why}");
}
