//! The whole GPU step (`gpu::solver::GpuSolver`) against the CPU's `Solver::step`, on
//! a real adapter (lavapipe where present; skipped with a printed reason where no
//! adapter exists, failing instead under `SPHLAB_REQUIRE_GPU=1`).
//!
//! With `time.mode=fixed` both run the same steps, so the probes at the same step
//! count compare directly; the differences are the passes' f32 roundings (summation
//! order, fused multiply-adds), amplified by the run.

#![cfg(feature = "gpu")]

use sphlab::gpu::solver::GpuSolver;
use sphlab::gpu::{gpu_for_tests, GpuError};
use sphlab::probe::{ParticleView, Probes};
use sphlab::scene::{self, Scene};
use sphlab::sim::Solver;

fn load(name: &str, sets: &[&str]) -> Scene {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    scene::load(name, &sets).expect("scene")
}

/// Probe names, CPU row, GPU row, CPU time (s), GPU time (s).
type Rows = (Vec<&'static str>, Vec<f64>, Vec<f64>, f64, f64);

/// The probes of the CPU and the GPU run after `steps` steps (the GPU's in
/// submissions of `per_submit`), with their names and times.
fn run_both(scene: &Scene, steps: u32, per_submit: u32) -> Option<Rows> {
    let ctx = gpu_for_tests()?;
    let mut cpu = Solver::new(scene).expect("solver");
    let mut gpu = GpuSolver::new(&ctx, &cpu).expect("GPU solver");
    for _ in 0..steps {
        cpu.step(None).expect("CPU step");
    }
    let mut done = 0;
    while done < steps {
        let k = per_submit.min(steps - done);
        gpu.step(&ctx, k).expect("GPU steps");
        done += k;
    }
    assert_eq!(gpu.steps(), steps as u64);
    let probes = Probes::new(scene, &cpu.params);
    let f = &cpu.fluid;
    let cpu_row = probes.measure(cpu.time_secs(), ParticleView { pos: &f.pos, vel: &f.vel, rho: &f.rho, mass: &f.mass });
    let (pos, vel, rho, mass) = gpu.read_fluid(&ctx).expect("read back");
    assert_eq!(pos.len(), f.len());
    assert!(pos.iter().chain(&vel).all(|v| v.is_finite()), "non-finite GPU state");
    let gpu_row = probes.measure(gpu.time_secs(), ParticleView { pos: &pos, vel: &vel, rho: &rho, mass: &mass });
    Some((probes.names(), cpu_row, gpu_row, cpu.time_secs(), gpu.time_secs()))
}

fn check(what: &str, names: &[&str], cpu: &[f64], gpu: &[f64], name: &str, tol: f64) {
    let i = names.iter().position(|n| *n == name).unwrap_or_else(|| panic!("no probe `{name}` in {names:?}"));
    let (c, g) = (cpu[i], gpu[i]);
    let rel = (c - g).abs() / c.abs().max(f64::MIN_POSITIVE);
    println!("{what}: {name}: CPU {c:.6e}, GPU {g:.6e}, relative diff {rel:.3e}");
    assert!(rel <= tol, "{what}: {name}: CPU {c}, GPU {g} (relative {rel:e} > {tol:e})");
}

#[test]
fn drop_matches_the_cpu_at_0_8_ms() {
    let scene = load("drop", &["dx=0.05", "time.mode=fixed", "time.dt=5e-6"]);
    let Some((names, cpu, gpu, t_cpu, t_gpu)) = run_both(&scene, 160, 50) else { return };
    assert!((t_cpu - 8e-4).abs() < 1e-9, "CPU time {t_cpu}");
    assert!((t_gpu - t_cpu).abs() < 1e-9, "GPU time {t_gpu}, CPU {t_cpu}");
    check("drop", &names, &cpu, &gpu, "semi_major", 5e-3);
    check("drop", &names, &cpu, &gpu, "kinetic_energy", 1e-2);
    // The drop moved: not a trivial comparison.
    let i = names.iter().position(|n| *n == "kinetic_energy").unwrap();
    assert!(cpu[i] > 0.0);
}

#[test]
fn dam_break_matches_the_cpu_after_200_steps() {
    let scene = load("dam-break", &["dx=1.0", "time.mode=fixed", "time.dt=1e-3"]);
    let Some((names, cpu, gpu, t_cpu, t_gpu)) = run_both(&scene, 200, 64) else { return };
    assert!((t_gpu - t_cpu).abs() < 1e-7, "GPU time {t_gpu}, CPU {t_cpu}");
    check("dam-break", &names, &cpu, &gpu, "front", 2e-2);
    check("dam-break", &names, &cpu, &gpu, "kinetic_energy", 5e-2);
}

#[test]
fn dam_break_adaptive_time_matches_the_cpu() {
    // Adaptive dt: the step chosen from the previous step's CFL limit, on the GPU.
    let scene = load("dam-break", &["dx=1.0"]);
    let Some((names, cpu, gpu, t_cpu, t_gpu)) = run_both(&scene, 100, 100) else { return };
    let rel = (t_gpu - t_cpu).abs() / t_cpu;
    println!("dam-break adaptive: time CPU {t_cpu:.6e} s, GPU {t_gpu:.6e} s, relative {rel:.2e}");
    assert!(rel < 1e-3, "time after 100 adaptive steps: CPU {t_cpu}, GPU {t_gpu}");
    check("dam-break adaptive", &names, &cpu, &gpu, "front", 2e-2);
}

#[test]
fn unsupported_scenes_are_refused() {
    let Some(ctx) = gpu_for_tests() else { return };
    let scene = load("drop", &["dx=0.1", "time.integrator=leapfrog"]);
    let solver = Solver::new(&scene).expect("solver");
    let err = GpuSolver::new(&ctx, &solver).expect_err("leapfrog on the GPU");
    assert!(matches!(err, GpuError::Unsupported { .. }), "{err}");
    assert!(err.to_string().contains("not on the GPU yet"), "{err}");
}
