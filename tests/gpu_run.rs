//! `--backend gpu` end to end: the GPU solver driven by `run::run` (the CLI's path)
//! against the CPU run of the same scene, and the GPU clock's guarantees: output
//! times hit exactly, failures stopped with the last good state kept, scenes too large
//! for the device refused before allocating. On lavapipe where present; skipped with
//! a printed reason where no adapter exists, failing under `SPHLAB_REQUIRE_GPU=1`.
//!
//! Tolerances of the whole-scene comparisons are the (drop 0.5 %, hydrostatic
//! 1 %, dam break 2 %): the two backends take the same steps with f32 sums in different
//! orders, and a run amplifies those roundings.

#![cfg(feature = "gpu")]

use sphlab::gpu::solver::{max_particles, GpuSolver};
use sphlab::gpu::{gpu_for_tests, GpuError};
use sphlab::run::{run, Backend, RunOptions, RunResult};
use sphlab::scene::{self, Scene};
use sphlab::sim::Solver;

fn load(name: &str, sets: &[&str]) -> Scene {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    scene::load(name, &sets).expect("scene")
}

fn run_on(scene: &Scene, backend: Backend, end: f64, every: f64) -> RunResult {
    let opts = RunOptions { backend, end_secs: Some(end), every_secs: Some(every), ..Default::default() };
    let r = run(scene, &opts).expect("run");
    assert!(r.error.is_none(), "{backend:?} run failed: {:?}", r.error);
    r
}

/// Both backends; None (test skipped) without an adapter.
fn both(scene: &Scene, end: f64, every: f64) -> Option<(RunResult, RunResult)> {
    gpu_for_tests()?;
    Some((run_on(scene, Backend::Cpu, end, every), run_on(scene, Backend::Gpu, end, every)))
}

fn compare_at(what: &str, cpu: &RunResult, gpu: &RunResult, column: &str, t: f64, tol: f64) {
    let c = cpu.value_at(column, t).unwrap_or_else(|| panic!("{what}: CPU has no {column} row at t = {t}"));
    let g = gpu.value_at(column, t).unwrap_or_else(|| panic!("{what}: GPU has no {column} row at t = {t}"));
    let rel = (c - g).abs() / c.abs().max(f64::MIN_POSITIVE);
    println!("{what}: {column} at t = {t}: CPU {c:.6e}, GPU {g:.6e}, relative {rel:.2e}");
    assert!(rel <= tol, "{what}: {column} at t = {t}: CPU {c}, GPU {g} (relative {rel:e} > {tol:e})");
}

#[test]
fn drop_semi_major_at_3_8_ms_matches_the_cpu() {
    let scene = load("drop", &["dx=0.05"]);
    let Some((cpu, gpu)) = both(&scene, 0.0038, 0.0002) else { return };
    // Adaptive dt, landing on every output time on both backends.
    let times = |r: &RunResult| r.rows.iter().map(|row| row[0]).collect::<Vec<_>>();
    assert_eq!(times(&cpu).len(), 20, "rows at 0, 0.2, ..., 3.8 ms");
    for (c, g) in times(&cpu).iter().zip(times(&gpu)) {
        assert!((c - g).abs() < 1e-12, "output times: CPU {c}, GPU {g}");
    }
    assert_eq!(gpu.summary.backend, Backend::Gpu);
    let steps = (cpu.summary.steps as f64, gpu.summary.steps as f64);
    assert!((steps.0 - steps.1).abs() <= 0.01 * steps.0 + 2.0, "steps CPU {} GPU {}", steps.0, steps.1);
    compare_at("drop", &cpu, &gpu, "semi_major", 0.0038, 5e-3);
    compare_at("drop", &cpu, &gpu, "semi_minor", 0.0038, 5e-3);
    let e = |r: &RunResult| r.summary.errors["semi_major_rel_err_at_3.8ms"];
    println!("drop: semi-major error vs exact at 3.8 ms: CPU {:.3e}, GPU {:.3e}", e(&cpu), e(&gpu));
    assert!(e(&gpu) < 0.01, "GPU drop semi-major error {}", e(&gpu));
}

#[test]
fn dam_break_front_at_t_2_matches_the_cpu() {
    // T = t sqrt(2 g / W) = 2 with W = 20 m, g = 9.81: t = 2 / sqrt(0.981) s.
    let scene = load("dam-break", &["dx=1.0"]);
    let t2 = 2.0 / (2.0f64 * 9.81 / 20.0).sqrt();
    let Some((cpu, gpu)) = both(&scene, t2, t2 / 4.0) else { return };
    compare_at("dam-break", &cpu, &gpu, "front", t2, 2e-2);
    assert!(gpu.summary.final_probes["escaped"] == 0.0, "GPU: particles escaped");
}

#[test]
fn hydrostatic_band_pressure_matches_the_cpu() {
    // The scene's default dynamic boundary particles and its start at rest, at dx = 0.1:
    // the column falls onto the floor layers and rings. Every output time on the way.
    let scene = load("hydrostatic", &["dx=0.1"]);
    assert_eq!(scene.boundary.model, sphlab::scene::BoundaryModel::Dynamic);
    let Some((cpu, gpu)) = both(&scene, 0.5, 0.1) else { return };
    for t in [0.1, 0.2, 0.3, 0.4, 0.5] {
        compare_at("hydrostatic", &cpu, &gpu, "band_pressure", t, 1e-2);
    }
}

#[test]
fn leapfrog_hydrostatic_band_pressure_matches_the_cpu() {
    // The leapfrog with dynamic walls, from the pre-pressurised start, through five
    // output times (each the target of a batch that records steps past it).
    let scene = load("hydrostatic", &["dx=0.1", "time.integrator=leapfrog", "fluid.0.initial.kind=hydrostatic"]);
    let Some((cpu, gpu)) = both(&scene, 0.25, 0.05) else { return };
    assert_eq!(gpu.summary.steps, cpu.summary.steps, "the same adaptive steps");
    compare_at("hydrostatic leapfrog", &cpu, &gpu, "band_pressure", 0.25, 1e-2);
}

#[test]
fn leapfrog_drop_semi_major_at_3_8_ms_matches_the_cpu() {
    let scene = load("drop", &["dx=0.05", "time.integrator=leapfrog"]);
    let Some((cpu, gpu)) = both(&scene, 0.0038, 0.0002) else { return };
    compare_at("drop leapfrog", &cpu, &gpu, "semi_major", 0.0038, 5e-3);
}

#[test]
fn a_non_finite_derivative_stops_with_the_last_good_state() {
    let Some(ctx) = gpu_for_tests() else { return };
    let scene = load("dam-break", &["dx=1.0"]);
    let solver = Solver::new(&scene).unwrap();
    let mut gpu = GpuSolver::new(&ctx, &solver).unwrap();
    gpu.step(&ctx, 20).unwrap();
    let (t, steps) = (gpu.time_secs(), gpu.steps());
    // A NaN density: the next step's density rate is NaN around it.
    let mut rho = gpu.rho_buffer().read_to_vec(&ctx).unwrap();
    let mid = rho.len() / 2;
    rho[mid] = f32::NAN;
    gpu.rho_buffer().write(&ctx, &rho);
    let before = gpu.read_fluid(&ctx).unwrap();
    let err = gpu.step(&ctx, 30).expect_err("NaN density");
    assert!(matches!(err, GpuError::NonFinite { step, .. } if step == steps), "{err}");
    assert!(err.to_string().contains("non-finite") && err.to_string().contains(&format!("step {steps}")), "{err}");
    assert_eq!((gpu.time_secs(), gpu.steps()), (t, steps), "time and steps are the last good state's");
    let after = gpu.read_fluid(&ctx).unwrap();
    assert_eq!(before.0, after.0, "positions restored");
    assert_eq!(before.1, after.1, "velocities restored");
}

#[test]
fn a_collapsing_time_step_stops_with_a_typed_error() {
    let Some(ctx) = gpu_for_tests() else { return };
    let scene = load("dam-break", &["dx=1.0"]);
    let solver = Solver::new(&scene).unwrap();
    let mut gpu = GpuSolver::new(&ctx, &solver).unwrap();
    gpu.step(&ctx, 10).unwrap();
    let steps = gpu.steps();
    // One particle at 1e6 m/s. The step after it still takes the dt of the state
    // before (symplectic Euler's one-step lag, as on the CPU) and compresses its
    // neighbours 260-fold; the CFL step of that state collapses below 1e-6 h / c0.
    // (At 1e7 m/s the Tait pressure of that compression overflows f32 instead: a
    // non-finite derivative.)
    let floor = 1e-6 * (solver.params.h / solver.params.eos.c0) as f64;
    let mut vel = gpu.vel_buffer().read_to_vec(&ctx).unwrap();
    let i = vel.len() / 3;
    vel[i] = [1e6, 0.0];
    gpu.vel_buffer().write(&ctx, &vel);
    let err = gpu.step(&ctx, 50).expect_err("collapse");
    match err {
        GpuError::DtCollapsed { dt_secs, step, .. } => {
            assert!(dt_secs < floor, "dt {dt_secs} >= floor {floor}");
            // The step with the fast particle is taken (its dt came from the state
            // before); the next one collapses.
            assert_eq!(step, steps + 1);
        }
        e => panic!("unexpected {e}"),
    }
    let (pos, ..) = gpu.read_fluid(&ctx).unwrap();
    assert!(pos.iter().all(|p| p.is_finite()), "the kept state is finite");
}

#[test]
fn a_scene_too_large_for_the_device_is_refused_with_the_numbers() {
    let Some(mut ctx) = gpu_for_tests() else { return };
    let scene = load("dam-break", &["dx=1.0"]);
    let solver = Solver::new(&scene).unwrap();
    let n = solver.num_fluid() as u64;
    // Pretend the device binds only 16 (n - 1) bytes: one particle too many.
    ctx.limits.max_storage_buffer_binding_size = (16 * (n - 1)) as _;
    assert_eq!(max_particles(&ctx.limits).0, n - 1);
    let err = GpuSolver::new(&ctx, &solver).expect_err("too large");
    let msg = err.to_string();
    println!("{msg}");
    assert!(matches!(err, GpuError::TooManyParticles { particles, max_particles, .. } if particles == n && max_particles == n - 1));
    assert!(msg.contains(&n.to_string()) && msg.contains(&(n - 1).to_string()) && msg.contains("max_storage_buffer_binding_size"), "{msg}");
}
