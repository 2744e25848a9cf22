//! Inflow and outflow (`[[emitter]]`, `[[sink]]`): validated by
//! name, the emitted count as width x speed / dx^2 per second, a sink removing only
//! what is inside it, and the mass bookkeeping (initial + emitted - removed) holding
//! at every probe row of `pour-and-drain`, on the CPU and (where an adapter exists)
//! the GPU. The mass invariant means something here: particles come and go.

use glam::Vec2;
use sphlab::run::{run, Backend, RunOptions, RunResult};
use sphlab::scene::{self, Scene};
use sphlab::sim::flow::FlowSchedule;
use sphlab::sim::Solver;
use sphlab::stepper::Stepper;

fn load(name: &str, sets: &[&str]) -> Result<Scene, String> {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    scene::load(name, &sets).map_err(|e| e.to_string())
}

fn refused(sets: &[&str], needles: &[&str]) {
    let m = load("pour-and-drain", sets).expect_err(&format!("{sets:?} was accepted"));
    for n in needles {
        assert!(m.contains(n), "error `{m}` does not mention `{n}`");
    }
}

#[test]
fn bad_emitters_and_sinks_are_refused_naming_the_field() {
    refused(&["emitter.0.width=0.01"], &["emitter.0.width", "at least dx"]);
    refused(&["emitter.0.width=-1.0"], &["emitter.0.width", "> 0"]);
    refused(&["emitter.0.speed=nan"], &["emitter.0.speed"]);
    refused(&["emitter.0.speed=0.0"], &["emitter.0.speed", "> 0"]);
    refused(&["emitter.0.direction=[0.0, 0.0]"], &["emitter.0.direction", "[0, 0]"]);
    refused(&["emitter.0.at=[3.0, 1.0]"], &["emitter.0.at", "outside the region"]);
    refused(&["emitter.0.at=[0.01, 1.0]"], &["emitter.0.at", "outside the region"]);
    refused(&["emitter.0.stop=-1.0"], &["emitter.0.stop", "after start"]);
    refused(&["emitter.0.start=inf"], &["emitter.0.start", "finite"]);
    refused(&["emitter.0.rate=3.0"], &["rate"]);
    refused(&["emitter.0.at=[1.9, 0.05]"], &["emitter.0.at", "sink.0"]);
    refused(&["sink.0.max=[1.5, 0.08]"], &["sink.0.max", "must exceed"]);
    refused(&["sink.0.min=[5.0, 5.0]", "sink.0.max=[6.0, 6.0]"], &["sink.0.min", "outside the region"]);
    refused(&["emitter.0.speed=1e5", "emitter.0.stop=1e3"], &["emitter.0.speed", "20000000"]);
    refused(
        &["obstacle=[{ shape = \"box\", min = [0.2, 1.0], max = [0.6, 1.4] }]", "boundary.model=\"dynamic\""],
        &["emitter.0.at", "obstacle.0"],
    );
}

fn run_cpu(scene: &Scene, end: f64) -> RunResult {
    let r = run(scene, &RunOptions { backend: Backend::Cpu, end_secs: Some(end), ..Default::default() }).expect("run");
    assert!(r.error.is_none(), "{:?}", r.error);
    r
}

fn col(r: &RunResult, name: &str) -> Vec<f64> {
    r.column(name)
}

/// At every row: fluid_mass = initial + emitted - removed (to `rel`: 1e-9 for the
/// CPU's f64 sum, 1e-6 for the GPU's f32 partial sums), and the count x the one
/// particle mass (pool and jet share rho0 dx^2) is that mass.
fn bookkeeping_holds(r: &RunResult, particle_mass: f64, rel: f64) {
    let initial = r.summary.flows.expect("the ledger").initial_mass;
    let (mass, emitted, removed, count) = (col(r, "fluid_mass"), col(r, "emitted_mass"), col(r, "removed_mass"), col(r, "fluid_particles"));
    assert!(!mass.is_empty());
    for k in 0..mass.len() {
        let expected = initial + emitted[k] - removed[k];
        assert!((mass[k] - expected).abs() <= rel * initial, "row {k}: fluid mass {} but the ledger says {expected}", mass[k]);
        assert!((count[k] * particle_mass - mass[k]).abs() <= 1e-4 * initial, "row {k}: {} particles do not weigh {}", count[k], mass[k]);
    }
    let l = r.summary.flows.unwrap();
    assert_eq!(r.summary.final_particles as i64, l.expected_particles());
    assert_eq!(*count.last().unwrap() as usize, r.summary.final_particles);
}

#[test]
fn pour_and_drain_keeps_its_books_at_every_row() {
    let s = load("pour-and-drain", &[]).unwrap();
    let r = run_cpu(&s, s.time.end);
    bookkeeping_holds(&r, (s.rest_density * s.dx * s.dx) as f64, 1e-9);
    let l = r.summary.flows.unwrap();
    // 125 rows of 6 (0.12 m / 0.02 m), one each 0.02 s over 2.5 s: 300 per second.
    assert_eq!(l.emitted_particles, 750);
    assert!(l.removed_particles > 0, "the drain removed nothing");
    assert_eq!(r.summary.particles, 1500);
    // The jet fills, the drain empties: both change the count.
    let count = col(&r, "fluid_particles");
    assert!(count.iter().any(|&c| c != 1500.0));
}

#[test]
fn an_emitter_adds_width_times_speed_over_dx_squared_per_second() {
    // No sink: a closed tank fills.
    let s = load("pour-and-drain", &["sink=[]", "emitter.0.speed=0.5", "emitter.0.width=0.2"]).unwrap();
    let r = run_cpu(&s, 1.0);
    let (t, count) = (col(&r, "t"), col(&r, "fluid_particles"));
    let per_row = 10.0; // 0.2 m / 0.02 m
    let interval = 0.02 / 0.5;
    for k in 0..t.len() {
        // Rows at 0, interval, 2 interval, ... <= t.
        let rows = (t[k] / interval + 1e-6).floor() + 1.0;
        assert_eq!(count[k], 1500.0 + per_row * rows, "t = {}", t[k]);
    }
    // 0.2 x 0.5 / 0.02^2 = 250 per second.
    let rate = (count.last().unwrap() - count[0]) / (t.last().unwrap() - t[0]);
    assert!((rate - 250.0).abs() <= per_row / 1.0, "rate {rate}");
    assert_eq!(r.summary.flows.unwrap().removed_particles, 0);
}

#[test]
fn a_sweep_removes_exactly_the_particles_inside_a_sink() {
    let s = load("pour-and-drain", &[]).unwrap();
    let mut solver = Solver::new(&s).unwrap();
    let before: Vec<(u32, Vec2)> = solver.fluid.id.iter().copied().zip(solver.fluid.pos.iter().copied()).collect();
    let sink = &s.sink[0];
    let inside = before.iter().filter(|(_, p)| sink.contains(*p)).count();
    assert!(inside > 0, "the drain starts under water");
    let (gone, mass) = solver.remove_fluid(|p| sink.contains(p));
    assert_eq!(gone, inside);
    assert!((mass - inside as f64 * 0.4).abs() < 1e-4);
    let after: Vec<(u32, Vec2)> = solver.fluid.id.iter().copied().zip(solver.fluid.pos.iter().copied()).collect();
    let kept: Vec<(u32, Vec2)> = before.into_iter().filter(|(_, p)| !sink.contains(*p)).collect();
    assert_eq!(after, kept, "the particles outside the sink, in order, with their ids");
    // New particles take new ids.
    solver.add_fluid(&[Vec2::new(1.0, 1.0)], &[Vec2::ZERO], 1000.0, 0.4);
    let max_before = kept.iter().map(|(id, _)| *id).max().unwrap();
    assert!(*solver.fluid.id.last().unwrap() > max_before);
    solver.step(None).expect("a step after adding and removing");
}

#[test]
fn a_saved_state_brings_the_books_back() {
    let s = load("pour-and-drain", &[]).unwrap();
    let solver = Solver::new(&s).unwrap();
    let flows = FlowSchedule::new(&s, solver.num_fluid(), solver.fluid.total_mass());
    let mut stepper = Stepper::cpu(solver);
    stepper.set_flows(flows).unwrap();
    stepper.advance(Some(0.1), u64::MAX, None).unwrap();
    let saved = stepper.save().unwrap();
    let ledger = *stepper.ledger().unwrap();
    assert!(ledger.emitted_particles > 0);
    stepper.advance(Some(0.3), u64::MAX, None).unwrap();
    assert_ne!(*stepper.ledger().unwrap(), ledger);
    stepper.restore(&saved).unwrap();
    assert_eq!(*stepper.ledger().unwrap(), ledger);
    assert_eq!(stepper.num_fluid() as i64, ledger.expected_particles());
}

#[cfg(feature = "gpu")]
#[test]
fn the_gpu_keeps_the_same_books() {
    if sphlab::gpu::gpu_for_tests().is_none() {
        return;
    }
    let s = load("pour-and-drain", &[]).unwrap();
    // 0.4 s: 120 particles poured, the drain's first sweeps (lavapipe steps it slowly).
    let end = 0.4;
    let cpu = run_cpu(&s, end);
    let gpu = run(&s, &RunOptions { backend: Backend::Gpu, end_secs: Some(end), ..Default::default() }).expect("GPU run");
    assert!(gpu.error.is_none(), "{:?}", gpu.error);
    bookkeeping_holds(&gpu, (s.rest_density * s.dx * s.dx) as f64, 1e-6);
    let (lc, lg) = (cpu.summary.flows.unwrap(), gpu.summary.flows.unwrap());
    // Emission is a schedule: the same rows at the same times.
    assert_eq!(lc.emitted_particles, lg.emitted_particles);
    // Removal follows the flow, which the two solvers round differently.
    let (rc, rg) = (lc.removed_particles as f64, lg.removed_particles as f64);
    println!("removed by {end} s: CPU {rc}, GPU {rg}");
    assert!((rc - rg).abs() <= 0.05 * rc.max(20.0), "removed: CPU {rc}, GPU {rg}");
}

/// The leapfrog's GPU state goes through the host at each event (its stored
/// derivatives of the new particle set need an evaluation of their own): slower, the
/// same books, the same rows as the CPU's.
#[cfg(feature = "gpu")]
#[test]
fn the_gpu_leapfrog_keeps_the_books_through_the_host() {
    if sphlab::gpu::gpu_for_tests().is_none() {
        return;
    }
    let s = load("pour-and-drain", &["time.integrator=\"leapfrog\""]).unwrap();
    let end = 0.1;
    let cpu = run_cpu(&s, end);
    let gpu = run(&s, &RunOptions { backend: Backend::Gpu, end_secs: Some(end), ..Default::default() }).expect("GPU run");
    assert!(gpu.error.is_none(), "{:?}", gpu.error);
    bookkeeping_holds(&gpu, (s.rest_density * s.dx * s.dx) as f64, 1e-6);
    assert_eq!(cpu.summary.flows.unwrap().emitted_particles, gpu.summary.flows.unwrap().emitted_particles);
    assert!(gpu.summary.flows.unwrap().removed_particles > 0, "the drain starts under water");
}
