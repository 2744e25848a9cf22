//! The whole GPU step (`gpu::solver::GpuSolver`) against the CPU's `Solver::step`, on
//! a real adapter (lavapipe where present; skipped with a printed reason where no
//! adapter exists, failing instead under `SPHLAB_REQUIRE_GPU=1`), for both integrators
//! and both wall models.
//!
//! With `time.mode=fixed` both run the same steps, so the probes at the same step
//! count compare directly; the differences are the passes' f32 roundings (summation
//! order, fused multiply-adds), amplified by the run. Beside the probes, the states are
//! compared particle by particle: each GPU particle with the CPU particle nearest to it
//! (the two are sorted by cell of slightly different positions, so their orders may
//! differ), and the dynamic walls' densities wall by wall (walls never reorder).
//!
//! Bounds: about 10x the difference observed (printed), measured on
//! lavapipe at main 51637c2 (2026-12-15), where every run gives the same differences
//! to the bit; 10x the observed value rounded up to one significant figure, or the
//! bound before where that was already 5x-20x the observed. Never below one f32
//! rounding of the value compared ([`ONE_ROUNDING`]); where the observed difference
//! is 0 (the same particle at the maximum on both), one f32 rounding per step
//! ([`rounding_per_step`]). A real GPU's `exp`, `pow` and fused multiply-adds round
//! differently from lavapipe's: these bounds are lavapipe's until one is measured.

#![cfg(feature = "gpu")]

use glam::Vec2;
use sphlab::gpu::solver::GpuSolver;
use sphlab::gpu::{gpu_for_tests, GpuContext, GpuError};
use sphlab::probe::{ParticleView, Probes};
use sphlab::scene::{self, DensityMode, Integrator, Scene};
use sphlab::sim::{SimError, SimParams, Solver};

/// The dam break's earlier default (XSPH, no Riemann solver), which the whole-run bounds
/// below were measured on; the tests written for it pin it (the scene now runs the
/// Riemann solver without XSPH, `dam_break_adaptive_time_matches_the_cpu` runs both).
const EARLIER_DAM_BREAK: [&str; 2] = ["xsph.eps=0.5", "riemann.enabled=false"];

/// `load("dam-break", sets)` with [`EARLIER_DAM_BREAK`] first (`sets` still win).
fn load_earlier_dam_break(sets: &[&str]) -> Scene {
    let all: Vec<&str> = EARLIER_DAM_BREAK.iter().copied().chain(sets.iter().copied()).collect();
    load("dam-break", &all)
}

fn load(name: &str, sets: &[&str]) -> Scene {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    scene::load(name, &sets).expect("scene")
}

/// Probe names, CPU row, GPU row, CPU time (s), GPU time (s).
struct Rows {
    names: Vec<String>,
    cpu: Vec<f64>,
    gpu: Vec<f64>,
    t_cpu: f64,
    t_gpu: f64,
    /// max over GPU particles of |x_gpu - x_cpu| (m), |v_gpu - v_cpu| / max |v_cpu|,
    /// |rho_gpu - rho_cpu| / rho0, against the nearest CPU particle.
    state: (f64, f64, f64),
    /// max |rho_w gpu - rho_w cpu| / rho0 over the dynamic walls (0 without them).
    walls: f64,
}

/// The nearest-particle differences (see [`Rows::state`]).
fn state_diff(cpu: &Solver, pos: &[Vec2], vel: &[Vec2], rho: &[f32]) -> (f64, f64, f64) {
    let f = &cpu.fluid;
    let v_scale = f.vel.iter().map(|v| v.length()).fold(0.0f32, f32::max).max(f32::MIN_POSITIVE) as f64;
    let rho0 = cpu.params.rest_density as f64;
    let (mut dx, mut dv, mut dr) = (0.0f64, 0.0f64, 0.0f64);
    for (i, p) in pos.iter().enumerate() {
        let (j, d2) =
            f.pos
                .iter()
                .enumerate()
                .map(|(j, q)| (j, (*p - *q).length_squared()))
                .fold((0, f32::MAX), |a, b| if b.1 < a.1 { b } else { a });
        dx = dx.max((d2 as f64).sqrt());
        dv = dv.max((vel[i] - f.vel[j]).length() as f64 / v_scale);
        dr = dr.max((rho[i] - f.rho[j]).abs() as f64 / rho0);
    }
    (dx, dv, dr)
}

/// The probes and state differences of the CPU and the GPU run after `steps` steps
/// (the GPU's in submissions of `per_submit`).
fn run_both(scene: &Scene, steps: u32, per_submit: u32) -> Option<Rows> {
    let ctx = gpu_for_tests()?;
    let mut cpu = Solver::new(scene).expect("solver");
    let mut gpu = GpuSolver::new(&ctx, &cpu).expect("GPU solver");
    assert_eq!(gpu.integrator(), scene.time.integrator);
    assert_eq!(gpu.num_walls(), cpu.dynamic_walls.as_ref().map_or(0, |w| w.len()));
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
    let cpu_row = probes.measure(cpu.time_secs(), ParticleView { pos: &f.pos, vel: &f.vel, rho: &f.rho, mass: &f.mass }, None);
    let (pos, vel, rho, mass) = gpu.read_fluid(&ctx).expect("read back");
    assert_eq!(pos.len(), f.len());
    assert!(pos.iter().chain(&vel).all(|v| v.is_finite()), "non-finite GPU state");
    let gpu_row = probes.measure(gpu.time_secs(), ParticleView { pos: &pos, vel: &vel, rho: &rho, mass: &mass }, None);
    let state = state_diff(&cpu, &pos, &vel, &rho);
    let walls = match (gpu.read_walls(&ctx).expect("read walls"), &cpu.dynamic_walls) {
        (Some((g_rho, _)), Some(w)) => {
            assert_eq!(g_rho.len(), w.len());
            let rho0 = cpu.params.rest_density as f64;
            w.rho.iter().zip(&g_rho).map(|(c, g)| (c - g).abs() as f64 / rho0).fold(0.0, f64::max)
        }
        (None, None) => 0.0,
        _ => panic!("the GPU and the CPU disagree on dynamic walls"),
    };
    Some(Rows { names: probes.names(), cpu: cpu_row, gpu: gpu_row, t_cpu: cpu.time_secs(), t_gpu: gpu.time_secs(), state, walls })
}

/// One f32 rounding, relative (f32::EPSILON, 1.2e-7): no bound on a value computed
/// from the f32 state is set below it, whatever was observed.
const ONE_ROUNDING: f64 = f32::EPSILON as f64;

/// The bound, relative, on a value observed equal on both (a maximum taken at the same
/// particle): one f32 rounding per step, the most a step's rounding can move it
/// without the run amplifying it.
fn rounding_per_step(steps: u32) -> f64 {
    f32::EPSILON as f64 * steps as f64
}

/// With a fixed dt, the GPU's clock adds `steps x dt` per submission and the CPU's
/// adds dt per step, both in f64: they may differ by one f64 rounding a step, no more
/// (observed 1.7e-18 to 1.4e-16 s on lavapipe, main 51637c2: a rounding or two).
fn check_fixed_time(what: &str, r: &Rows, steps: u32) {
    let (d, bound) = ((r.t_gpu - r.t_cpu).abs(), steps as f64 * f64::EPSILON * r.t_cpu);
    println!("{what}: time CPU {:.17e} s, GPU {:.17e} s, |diff| {d:.2e} (bound {bound:.2e})", r.t_cpu, r.t_gpu);
    assert!(d <= bound, "{what}: GPU time {}, CPU {} (|diff| {d:e} > {bound:e})", r.t_gpu, r.t_cpu);
}

fn check(what: &str, r: &Rows, name: &str, tol: f64) {
    let i = r.names.iter().position(|n| *n == name).unwrap_or_else(|| panic!("no probe `{name}` in {:?}", r.names));
    let (c, g) = (r.cpu[i], r.gpu[i]);
    let rel = (c - g).abs() / c.abs().max(f64::MIN_POSITIVE);
    println!("{what}: {name}: CPU {c:.6e}, GPU {g:.6e}, relative diff {rel:.3e}");
    assert!(rel <= tol, "{what}: {name}: CPU {c}, GPU {g} (relative {rel:e} > {tol:e})");
}

/// The particle-by-particle differences within (m, relative speed, relative density)
/// and the walls' density within `walls` (relative to rho0).
fn check_state(what: &str, r: &Rows, tol: (f64, f64, f64), walls: f64) {
    let (dx, dv, dr) = r.state;
    println!(
        "{what}: state: max |dx| {dx:.3e} m, max |dv|/max|v| {dv:.3e}, max |drho|/rho0 {dr:.3e}; walls max |drho|/rho0 {:.3e}",
        r.walls
    );
    assert!(dx <= tol.0, "{what}: a GPU particle is {dx:e} m from every CPU particle (> {:e})", tol.0);
    assert!(dv <= tol.1, "{what}: velocities differ by {dv:e} of max |v| (> {:e})", tol.1);
    assert!(dr <= tol.2, "{what}: densities differ by {dr:e} of rho0 (> {:e})", tol.2);
    assert!(r.walls <= walls, "{what}: wall densities differ by {:e} of rho0 (> {walls:e})", r.walls);
}

fn probe(r: &Rows, name: &str) -> f64 {
    r.cpu[r.names.iter().position(|n| *n == name).unwrap()]
}

#[test]
fn drop_matches_the_cpu_at_0_8_ms() {
    let scene = load("drop", &["dx=0.05", "time.mode=fixed", "time.dt=5e-6"]);
    let Some(r) = run_both(&scene, 160, 50) else { return };
    assert!((r.t_cpu - 8e-4).abs() < 1e-9, "CPU time {}", r.t_cpu);
    check_fixed_time("drop", &r, 160);
    // Observed (lavapipe, main 51637c2): 1.6e-9 (10x is under one f32 rounding), 1.3e-8.
    check("drop", &r, "semi_major", ONE_ROUNDING);
    check("drop", &r, "kinetic_energy", 2e-7);
    // The drop moved: not a trivial comparison.
    assert!(probe(&r, "kinetic_energy") > 0.0);
}

#[test]
fn dam_break_matches_the_cpu_after_200_steps() {
    let scene = load_earlier_dam_break(&["dx=1.0", "time.mode=fixed", "time.dt=1e-3"]);
    let Some(r) = run_both(&scene, 200, 64) else { return };
    check_fixed_time("dam-break", &r, 200);
    // Observed (lavapipe, main 51637c2): front 0 (the same leading particle, to the
    // bit), kinetic energy 3.6e-7.
    check("dam-break", &r, "front", rounding_per_step(200));
    check("dam-break", &r, "kinetic_energy", 4e-6);
}

#[test]
fn dam_break_adaptive_time_matches_the_cpu() {
    // Adaptive dt: the step chosen from the previous step's CFL limit, on the GPU. The
    // scene's earlier default (XSPH, no Riemann solver), whose bound was measured first.
    let scene = load_earlier_dam_break(&["dx=1.0"]);
    let Some(r) = run_both(&scene, 100, 100) else { return };
    let rel = (r.t_gpu - r.t_cpu).abs() / r.t_cpu;
    println!("dam-break adaptive: time CPU {:.6e} s, GPU {:.6e} s, relative {rel:.2e}", r.t_cpu, r.t_gpu);
    // Observed (lavapipe, main 51637c2): time 8.2e-9 (10x is under one f32 rounding of
    // the dt), front 0 (the same leading particle, to the bit).
    assert!(rel <= ONE_ROUNDING, "time after 100 adaptive steps: CPU {}, GPU {}", r.t_cpu, r.t_gpu);
    check("dam-break adaptive", &r, "front", rounding_per_step(100));
    // The default: the Riemann solver (limiter 10) without XSPH. Observed (lavapipe):
    // time 1.8e-7, 22x the plain scheme's (its extra pair terms, rounded differently).
    let scene = load("dam-break", &["dx=1.0"]);
    let Some(r) = run_both(&scene, 100, 100) else { return };
    let rel = (r.t_gpu - r.t_cpu).abs() / r.t_cpu;
    println!("dam-break adaptive, Riemann solver: time CPU {:.6e} s, GPU {:.6e} s, relative {rel:.2e}", r.t_cpu, r.t_gpu);
    assert!(rel <= 2e-6, "time after 100 adaptive steps with the Riemann solver: CPU {}, GPU {}", r.t_cpu, r.t_gpu);
    check("dam-break adaptive, Riemann solver", &r, "front", rounding_per_step(100));
}

// Dynamic boundary particles (the hydrostatic scene's default), symplectic Euler.
// dx = 0.1: 20 x 40 fluid particles on 3 wall layers; 150 fixed steps of 2e-4 s
// (0.03 s: the seed's start at rest is falling onto the floor).

#[test]
fn hydrostatic_dynamic_walls_matches_the_cpu() {
    let scene = load("hydrostatic", &["dx=0.1", "time.mode=fixed", "time.dt=2e-4"]);
    let Some(r) = run_both(&scene, 150, 50) else { return };
    check_fixed_time("hydrostatic dynamic", &r, 150);
    // Observed (lavapipe, main 51637c2): band pressure 7.3e-7, kinetic energy 4.3e-8,
    // max density error 0 (the same particle, to the bit); state 6.1e-8 m, 1.2e-5,
    // 6.1e-8 (one rounding of rho), walls 6.1e-8. dx and dv keep their bounds (16x, 9x).
    check("hydrostatic dynamic", &r, "band_pressure", 8e-6);
    check("hydrostatic dynamic", &r, "kinetic_energy", 5e-7);
    check("hydrostatic dynamic", &r, "max_density_error", rounding_per_step(150));
    check_state("hydrostatic dynamic", &r, (1e-6, 1e-4, 7e-7), 7e-7);
    assert!(probe(&r, "kinetic_energy") > 0.0);
}

#[test]
fn hydrostatic_dynamic_walls_summation_matches_the_cpu() {
    let scene = load(
        "hydrostatic",
        &[
            "dx=0.1",
            "time.mode=fixed",
            "time.dt=2e-4",
            "density.mode=summation",
            "density.free_surface=false",
            "viscosity.alpha=0.1",
            "density.diffusion=0",
        ],
    );
    let Some(r) = run_both(&scene, 150, 50) else { return };
    check_fixed_time("hydrostatic dynamic summation", &r, 150);
    // Observed (lavapipe, main 51637c2): band pressure 7.1e-6 (bound kept, 14x),
    // kinetic energy 2.3e-6; state 1.9e-6 m (kept, 5x), 3.8e-5, 2.4e-6; walls 9.8e-7
    // (kept, 10x).
    check("hydrostatic dynamic summation", &r, "band_pressure", 1e-4);
    check("hydrostatic dynamic summation", &r, "kinetic_energy", 3e-5);
    check_state("hydrostatic dynamic summation", &r, (1e-5, 4e-4, 3e-5), 1e-5);
}

#[test]
fn hydrostatic_dynamic_walls_free_surface_summation_matches_the_cpu() {
    // Eq 8a holds the fluid at about rho0, where the EOS amplifies an ulp of a sum
    // summed in another order: the state parts further than the plain sum's.
    let scene = load(
        "hydrostatic",
        &["dx=0.1", "time.mode=fixed", "time.dt=2e-4", "density.mode=summation", "viscosity.alpha=0.1", "density.diffusion=0"],
    );
    let Some(r) = run_both(&scene, 150, 50) else { return };
    check_fixed_time("hydrostatic free-surface summation", &r, 150);
    // Observed (lavapipe): band pressure 3.5e-6, kinetic energy 2.4e-6; state 2.4e-6 m,
    // 9.0e-4 of max |v| (the plain sum's 3.8e-5), 3.9e-6; walls 1.5e-6. Bounds about 4x.
    check("hydrostatic free-surface summation", &r, "band_pressure", 3e-5);
    check("hydrostatic free-surface summation", &r, "kinetic_energy", 3e-5);
    check_state("hydrostatic free-surface summation", &r, (1e-5, 4e-3, 2e-5), 1e-5);
}

#[test]
fn hydrostatic_dynamic_walls_adaptive_matches_the_cpu() {
    // Adaptive dt, the pre-pressurised start, delta-SPH and the cubic spline.
    let scene = load(
        "hydrostatic",
        &["dx=0.1", "fluid.0.initial.kind=hydrostatic", "density.diffusion=0.1", "kernel=cubic-spline", "h_over_dx=1.3"],
    );
    let Some(r) = run_both(&scene, 150, 150) else { return };
    let rel = (r.t_gpu - r.t_cpu).abs() / r.t_cpu;
    println!("hydrostatic dynamic adaptive: time CPU {:.6e} s, GPU {:.6e} s, relative {rel:.2e}", r.t_cpu, r.t_gpu);
    // Observed (lavapipe, main 51637c2): time 1.4e-6 (bound kept, 7x), band pressure
    // 4.3e-6; state 1.7e-6 m (kept, 6x), 7.6e-3, 1.8e-7; walls 1.0e-6 (kept, 10x).
    assert!(rel <= 1e-5, "time after 150 adaptive steps: CPU {}, GPU {}", r.t_cpu, r.t_gpu);
    check("hydrostatic dynamic adaptive", &r, "band_pressure", 5e-5);
    // Near rest (max |v| a few cm/s), the velocities are the pressure waves' noise:
    // their differences are larger relative to max |v| than in a flow.
    check_state("hydrostatic dynamic adaptive", &r, (1e-5, 8e-2, 2e-6), 1e-5);
}

// The leapfrog (kick-drift-kick).

#[test]
fn leapfrog_drop_matches_the_cpu() {
    let scene = load("drop", &["dx=0.05", "time.mode=fixed", "time.dt=5e-6", "time.integrator=leapfrog"]);
    let Some(r) = run_both(&scene, 160, 50) else { return };
    check_fixed_time("leapfrog drop", &r, 160);
    // Observed (lavapipe, main 51637c2): semi-major 2.6e-9 and kinetic energy 1.3e-10
    // (10x both under one f32 rounding), centre pressure 6.7e-7; state 1.8e-7 m,
    // 2.7e-6, 6.1e-7 (kept, 16x). No dynamic walls: their difference is 0 by
    // construction.
    check("leapfrog drop", &r, "semi_major", ONE_ROUNDING);
    check("leapfrog drop", &r, "centre_pressure", 7e-6);
    check("leapfrog drop", &r, "kinetic_energy", ONE_ROUNDING);
    check_state("leapfrog drop", &r, (2e-6, 3e-5, 1e-5), 0.0);
}

#[test]
fn leapfrog_dam_break_matches_the_cpu() {
    // LJ walls, XSPH, fixed dt.
    let scene = load_earlier_dam_break(&[
        "dx=1.0",
        "time.mode=fixed",
        "time.dt=1e-3",
        "time.integrator=leapfrog",
        "boundary.model=lennard-jones",
        "density.diffusion=0",
    ]);
    let Some(r) = run_both(&scene, 200, 64) else { return };
    check_fixed_time("leapfrog dam-break", &r, 200);
    // Observed (lavapipe, main 51637c2): front 1.9e-7, kinetic energy 7.1e-8; state
    // 5.7e-6 m (kept, 17x), 3.6e-5, 7.3e-7 (kept, 14x). LJ walls: no wall densities.
    check("leapfrog dam-break", &r, "front", 2e-6);
    check("leapfrog dam-break", &r, "kinetic_energy", 8e-7);
    check_state("leapfrog dam-break", &r, (1e-4, 4e-4, 1e-5), 0.0);
}

#[test]
fn leapfrog_dam_break_adaptive_without_xsph_matches_the_cpu() {
    // The leapfrog's dt from the CFL limit of the stored derivatives (no lag).
    let scene = load_earlier_dam_break(&[
        "dx=1.0",
        "time.integrator=leapfrog",
        "xsph.eps=0",
        "boundary.model=lennard-jones",
        "density.diffusion=0",
    ]);
    let Some(r) = run_both(&scene, 150, 150) else { return };
    let rel = (r.t_gpu - r.t_cpu).abs() / r.t_cpu;
    println!("leapfrog dam-break adaptive: time CPU {:.6e} s, GPU {:.6e} s, relative {rel:.2e}", r.t_cpu, r.t_gpu);
    // Observed (lavapipe, main 51637c2): time 3.4e-8, front 9.4e-8; state 3.9e-6 m,
    // 4.2e-5, 7.3e-7 (kept, 14x).
    assert!(rel <= 4e-7, "time after 150 adaptive steps: CPU {}, GPU {}", r.t_cpu, r.t_gpu);
    check("leapfrog dam-break adaptive", &r, "front", 1e-6);
    check_state("leapfrog dam-break adaptive", &r, (4e-5, 5e-4, 1e-5), 0.0);
}

#[test]
fn leapfrog_hydrostatic_dynamic_walls_matches_the_cpu() {
    let scene = load("hydrostatic", &["dx=0.1", "time.mode=fixed", "time.dt=2e-4", "time.integrator=leapfrog"]);
    let Some(r) = run_both(&scene, 150, 50) else { return };
    check_fixed_time("leapfrog hydrostatic dynamic", &r, 150);
    // Observed (lavapipe, main 51637c2): band pressure 1.3e-6, kinetic energy 1.3e-7;
    // state 1.2e-7 m (kept, 8x), 2.5e-5, 1.2e-7; walls 1.2e-7.
    check("leapfrog hydrostatic dynamic", &r, "band_pressure", 2e-5);
    check("leapfrog hydrostatic dynamic", &r, "kinetic_energy", 2e-6);
    check_state("leapfrog hydrostatic dynamic", &r, (1e-6, 3e-4, 2e-6), 2e-6);
}

#[test]
fn leapfrog_hydrostatic_summation_adaptive_matches_the_cpu() {
    let scene = load("hydrostatic", &["dx=0.1", "time.integrator=leapfrog", "density.mode=summation", "kernel=gaussian", "h_over_dx=1.3"]);
    let Some(r) = run_both(&scene, 150, 150) else { return };
    let rel = (r.t_gpu - r.t_cpu).abs() / r.t_cpu;
    println!("leapfrog hydrostatic summation adaptive: time CPU {:.6e} s, GPU {:.6e} s, relative {rel:.2e}", r.t_cpu, r.t_gpu);
    // Observed (lavapipe, main 51637c2): time 2.3e-7, band pressure 4.7e-6; state
    // 1.2e-6 m, 5.0e-5, 1.5e-6, walls 1.0e-6 (all four bounds kept: 7x-20x).
    assert!(rel <= 3e-6, "time after 150 adaptive steps: CPU {}, GPU {}", r.t_cpu, r.t_gpu);
    check("leapfrog hydrostatic summation", &r, "band_pressure", 5e-5);
    check_state("leapfrog hydrostatic summation", &r, (1e-5, 1e-3, 1e-5), 1e-5);
}

/// Runs to `target` s in one `advance` capped at `cap` steps (u64::MAX: the batch then
/// records steps past the target, which take dt = 0), then `more` steps; returns the
/// steps taken to the target and the state after.
#[allow(clippy::type_complexity)]
fn run_to_target(
    ctx: &GpuContext,
    scene: &Scene,
    target: f64,
    cap: u64,
    more: u32,
) -> (u64, (Vec<Vec2>, Vec<Vec2>, Vec<f32>, Vec<f32>), Option<(Vec<f32>, Vec<f32>)>, u64, f64) {
    let cpu = Solver::new(scene).expect("solver");
    let mut gpu = GpuSolver::new(ctx, &cpu).expect("GPU solver");
    let a = gpu.advance(ctx, Some(target), cap).expect("advance");
    assert_eq!(gpu.time_secs(), target, "the target is reached");
    gpu.step(ctx, more).expect("steps");
    (a.steps, gpu.read_fluid(ctx).unwrap(), gpu.read_walls(ctx).unwrap(), gpu.steps(), gpu.time_secs())
}

#[test]
fn steps_past_the_target_change_nothing() {
    // A batch that reaches its target records a few more steps with dt = 0; their
    // evaluations must leave no trace (the leapfrog's stored derivatives, the walls'
    // drho, the stored CFL check and its dt), so the run is the same bit for bit as one
    // whose batch ended on the target.
    let Some(ctx) = gpu_for_tests() else { return };
    for (integrator, dt) in [("leapfrog", Some(2e-4)), ("leapfrog", None), ("symplectic-euler", None)] {
        let mut sets = vec!["dx=0.2".to_string(), format!("time.integrator={integrator}")];
        if let Some(dt) = dt {
            sets.extend(["time.mode=fixed".to_string(), format!("time.dt={dt}")]);
        }
        let sets: Vec<&str> = sets.iter().map(|s| s.as_str()).collect();
        let scene = load("hydrostatic", &sets);
        let what = format!("{integrator} {}", if dt.is_some() { "fixed dt" } else { "adaptive dt" });
        let past = run_to_target(&ctx, &scene, 8e-3, u64::MAX, 30);
        let exact = run_to_target(&ctx, &scene, 8e-3, past.0, 30);
        println!("{what}: {} steps to the target, then 30", past.0);
        assert_eq!(exact.0, past.0, "{what}: steps to the target");
        assert_eq!((exact.3, exact.4), (past.3, past.4), "{what}: steps and time after");
        assert!(exact.1 == past.1, "{what}: the steps past the target changed the fluid");
        assert_eq!(exact.2, past.2, "{what}: the steps past the target changed the walls");
    }
}

#[test]
fn a_failed_leapfrog_batch_is_replayed_from_a_complete_backup() {
    // A NaN density fails the next batch at its first step; the batch is restored from
    // its backup. Written back, the good density must give exactly the run that never
    // failed: the backup held everything the steps read (state, stored derivatives,
    // wall densities and rates, the stored step).
    let Some(ctx) = gpu_for_tests() else { return };
    let scene = load("hydrostatic", &["dx=0.1", "time.integrator=leapfrog"]);
    let cpu = Solver::new(&scene).unwrap();
    let mut good = GpuSolver::new(&ctx, &cpu).unwrap();
    let mut failed = GpuSolver::new(&ctx, &cpu).unwrap();
    good.step(&ctx, 20).unwrap();
    failed.step(&ctx, 20).unwrap();
    let rho = failed.rho_buffer().read_to_vec(&ctx).unwrap();
    let mut bad = rho.clone();
    bad[rho.len() / 2] = f32::NAN;
    failed.rho_buffer().write(&ctx, &bad);
    let err = failed.step(&ctx, 10).expect_err("NaN density");
    assert!(matches!(err, GpuError::Sim(SimError::NonFinite { step: 20, .. })), "{err}");
    assert_eq!(failed.steps(), 20);
    failed.rho_buffer().write(&ctx, &rho);
    good.step(&ctx, 15).unwrap();
    failed.step(&ctx, 15).unwrap();
    assert_eq!((good.time_secs(), good.steps()), (failed.time_secs(), failed.steps()));
    assert_eq!(good.read_fluid(&ctx).unwrap(), failed.read_fluid(&ctx).unwrap(), "the replayed run differs");
    assert_eq!(good.read_walls(&ctx).unwrap(), failed.read_walls(&ctx).unwrap(), "the replayed walls differ");
    assert_eq!(good.last_step(), failed.last_step());
}

#[test]
fn every_scene_and_option_builds_on_the_gpu() {
    // Nothing the CPU runs is refused: both integrators, both density modes, both wall
    // models (and none), on each built-in scene.
    let Some(ctx) = gpu_for_tests() else { return };
    for (name, dx) in [("drop", "0.1"), ("hydrostatic", "0.2"), ("dam-break", "2.0")] {
        for integrator in ["symplectic-euler", "leapfrog"] {
            for density in ["continuity", "summation"] {
                let mut sets = vec![format!("dx={dx}"), format!("time.integrator={integrator}"), format!("density.mode={density}")];
                if name != "drop" {
                    sets.push(format!("boundary.model={}", if name == "hydrostatic" { "lennard-jones" } else { "dynamic" }));
                }
                for with_model in [false, true] {
                    let sets: Vec<&str> = sets.iter().map(|s| s.as_str()).filter(|s| with_model || !s.starts_with("boundary")).collect();
                    let scene = load(name, &sets);
                    let solver = Solver::new(&scene).unwrap();
                    let mut gpu = GpuSolver::new(&ctx, &solver).unwrap_or_else(|e| panic!("{name} {sets:?}: {e}"));
                    gpu.step(&ctx, 2).unwrap_or_else(|e| panic!("{name} {sets:?}: {e}"));
                    if name == "drop" {
                        break;
                    }
                }
            }
        }
    }
}

#[test]
fn the_remaining_refusals_name_what_they_refuse() {
    // What the GPU solver still refuses: changing, on a running solver, what is
    // recorded or allocated. Each refusal names the change; live changes are taken.
    let Some(ctx) = gpu_for_tests() else { return };
    let scene = load("hydrostatic", &["dx=0.2"]);
    let solver = Solver::new(&scene).unwrap();
    let mut gpu = GpuSolver::new(&ctx, &solver).unwrap();
    let base = solver.params.clone();
    let mut live = base.clone();
    live.alpha = 0.2;
    live.eos.c0 *= 1.1;
    live.xsph_eps = 0.3;
    gpu.set_params(&ctx, &live).expect("live changes");
    assert_eq!(gpu.params().alpha, 0.2);
    type Change = fn(&mut SimParams);
    let refusals: [(&str, Change); 8] = [
        ("the integrator", |p| p.integrator = Integrator::Leapfrog),
        ("the density mode", |p| p.density_mode = DensityMode::Summation),
        ("the support", |p| p.h *= 1.5),
        ("XSPH on/off", |p| p.xsph_eps = 0.0),
        ("the wall model", |p| p.dynamic_walls = false),
        ("particle shifting on/off", |p| {
            p.shifting = Some(sphlab::sim::shifting::ShiftParams { coefficient: 2.0, free_surface: 1.5, h: p.h, near_walls: false })
        }),
        ("the artificial pressure on/off", |p| {
            p.tensile = Some(sphlab::sim::tensile::Tensile { negative: 0.2, positive: 0.01, inv_w_dx: 1.0 })
        }),
        ("the Riemann solver on/off", |p| {
            p.riemann = Some(sphlab::sim::riemann::Riemann {
                limiter: 3.0,
                rest_density: 1000.0,
                c0: p.eos.c0,
                hydro: Vec2::ZERO,
                approaching: true,
            })
        }),
    ];
    for (what, change) in refusals {
        let mut p = base.clone();
        change(&mut p);
        let err = gpu.set_params(&ctx, &p).expect_err(what);
        assert!(matches!(err, GpuError::Unsupported { .. }), "{what}: {err}");
        let msg = err.to_string();
        println!("{msg}");
        assert!(msg.contains(what) && msg.contains("rebuilt from its state"), "{what}: {msg}");
    }
    // The refused changes left the solver running as before.
    assert_eq!(gpu.params().alpha, 0.2);
    gpu.step(&ctx, 3).expect("steps after the refusals");
}

#[test]
fn the_riemann_limiters_direction_changes_live() {
    // `riemann.dissipation` is a flag the force pass reads per pair (the panel's
    // "limiter on approaching pairs"): set_params takes it without a rebuild.
    use sphlab::gpu::params::FLAG_RIEMANN_SEPARATING;
    let Some(ctx) = gpu_for_tests() else { return };
    let scene = load("dam-break", &["dx=1.0"]);
    let solver = Solver::new(&scene).unwrap();
    assert!(solver.params.riemann.is_some_and(|r| !r.approaching), "the dam break runs the default, separating form");
    let mut gpu = GpuSolver::new(&ctx, &solver).unwrap();
    assert_ne!(gpu.params().flags & FLAG_RIEMANN_SEPARATING, 0);
    let mut p = solver.params.clone();
    p.riemann = p.riemann.map(|r| sphlab::sim::riemann::Riemann { approaching: true, ..r });
    gpu.set_params(&ctx, &p).expect("the limiter's direction is a live change");
    assert_eq!(gpu.params().flags & FLAG_RIEMANN_SEPARATING, 0);
    gpu.step(&ctx, 3).expect("steps with the paper's form");
}

#[test]
fn shifting_dam_break_matches_the_cpu_over_a_run() {
    // Particle shifting (src/sim/shifting.rs) rides in the drift of both integrators,
    // with the dynamic walls in its sums and XSPH beside it.
    // The leapfrog run shifts the fluid near the walls too.
    for (integrator, near_walls) in [("symplectic-euler", false), ("leapfrog", true)] {
        let scene = load_earlier_dam_break(&[
            "dx=1.0",
            "shifting.coefficient=2",
            &format!("time.integrator={integrator}"),
            &format!("shifting.near_walls={near_walls}"),
        ]);
        let Some(r) = run_both(&scene, 150, 50) else { return };
        let what = format!("shifting dam-break {integrator}");
        let rel = (r.t_gpu - r.t_cpu).abs() / r.t_cpu;
        println!("{what}: time relative {rel:.2e}");
        // Observed (lavapipe): time 5.2e-8 / 6.5e-8, front 0; state 3.8e-6 / 7.6e-6 m,
        // 1.1e-5 / 2.1e-5, 1.8e-7 / 3.1e-7; walls 2.4e-7 / 4.3e-7 (symplectic Euler /
        // leapfrog). Bounds about 10x.
        assert!(rel <= 7e-7, "{what}: time CPU {}, GPU {}", r.t_cpu, r.t_gpu);
        check(&what, &r, "front", 1e-6);
        check_state(&what, &r, (8e-5, 2e-4, 3e-6), 4e-6);
        // The shift moved the particles by far more than the bounds: the test sees it.
        let moved = max_moved(&load_earlier_dam_break(&["dx=1.0", &format!("time.integrator={integrator}")]), &scene, 150);
        assert!(moved > 1e-3, "{what}: shifting moved the particles by at most {moved} m");
    }
}

#[test]
fn artificial_pressure_dam_break_matches_the_cpu_over_a_run() {
    let scene = load_earlier_dam_break(&["dx=1.0", "tensile.epsilon=0.2"]);
    let Some(r) = run_both(&scene, 150, 50) else { return };
    let what = "artificial pressure dam-break";
    let rel = (r.t_gpu - r.t_cpu).abs() / r.t_cpu;
    println!("{what}: time relative {rel:.2e}");
    // Observed (lavapipe): time 9.0e-8, front 0; state 3.8e-6 m, 1.2e-5, 1.2e-7; walls
    // 1.8e-7. Bounds about 10x.
    assert!(rel <= 1e-6, "{what}: time CPU {}, GPU {}", r.t_cpu, r.t_gpu);
    check(what, &r, "front", 1e-6);
    check_state(what, &r, (4e-5, 2e-4, 2e-6), 2e-6);
    // The term changed the run by more than 5x the positions' bound (observed 3.4e-4 m):
    // the test sees it.
    let moved = max_moved(&load_earlier_dam_break(&["dx=1.0"]), &scene, 150);
    assert!(moved > 2e-4, "{what}: the artificial pressure moved the particles by at most {moved} m");
}

#[test]
fn riemann_solver_dam_break_matches_the_cpu_over_a_run() {
    // The Riemann-solver pressure (src/sim/riemann.rs) in place of the viscosity, both
    // integrators, with the paper's limiter 3 and XSPH (as measured).
    for integrator in ["symplectic-euler", "leapfrog"] {
        let sets = ["dx=1.0", "riemann.enabled=true", "riemann.limiter=3", "viscosity.alpha=0", &format!("time.integrator={integrator}")];
        let scene = load_earlier_dam_break(&sets);
        let Some(r) = run_both(&scene, 150, 50) else { return };
        let what = format!("Riemann dam-break {integrator}");
        let rel = (r.t_gpu - r.t_cpu).abs() / r.t_cpu;
        println!("{what}: time relative {rel:.2e}");
        // Observed (lavapipe): time 4.3e-8 / 3.7e-8, front 0; state 7.6e-6 / 1.5e-5 m,
        // 1.1e-5 / 2.6e-5, 1.2e-7 / 2.4e-7; walls 3.1e-7 / 5.5e-7 (symplectic Euler /
        // leapfrog). Bounds about 10x.
        assert!(rel <= 5e-7, "{what}: time CPU {}, GPU {}", r.t_cpu, r.t_gpu);
        check(&what, &r, "front", 1e-6);
        check_state(&what, &r, (1.5e-4, 2.6e-4, 2.5e-6), 5e-6);
        // The solver changed the run by far more than the bounds: the test sees it.
        let plain = load_earlier_dam_break(&["dx=1.0", "viscosity.alpha=0", &format!("time.integrator={integrator}")]);
        let moved = max_moved(&plain, &scene, 150);
        // Observed 8.6e-3 / 8.5e-3 m.
        assert!(moved > 2e-3, "{what}: the Riemann solver moved the particles by at most {moved} m");
    }
}

/// The largest distance between the same particle (by id) after `steps` CPU steps of
/// scene `a` and of scene `b`, m: how far a treatment that `b` adds moved the fluid.
fn max_moved(a: &Scene, b: &Scene, steps: usize) -> f32 {
    let (mut a, mut b) = (Solver::new(a).expect("solver"), Solver::new(b).expect("solver"));
    for _ in 0..steps {
        a.step(None).expect("step");
        b.step(None).expect("step");
    }
    let by_id = |s: &Solver| {
        let mut v: Vec<(u32, Vec2)> = s.fluid.id.iter().copied().zip(s.fluid.pos.iter().copied()).collect();
        v.sort_by_key(|p| p.0);
        v
    };
    by_id(&a).iter().zip(by_id(&b)).map(|(p, q)| (p.1 - q.1).length()).fold(0.0f32, f32::max)
}

/// Fluid taken out and put in between steps, in place on the GPU (symplectic Euler, as
/// a sink and an emitter do): the drift correction the next step's continuity reads
/// (`sim::transport_continuity`) is compacted with the particles that stay and zero
/// for the new ones, as the CPU's `remove_fluid` and `add_fluid` keep it. A drift left
/// in its old slots reads another particle's for one step: the densities then differ
/// by 4.5e-5 of rho0 here (observed with the drift's compaction or the new particles'
/// zeros left out), against 1.2e-7 (lavapipe) with both. Bounds 10x the observed.
#[test]
fn fluid_removed_and_added_in_place_keeps_its_drift_correction() {
    let Some(ctx) = gpu_for_tests() else { return };
    let scene = load_earlier_dam_break(&["dx=1.0", "time.mode=fixed", "time.dt=2e-3"]);
    let mut cpu = Solver::new(&scene).expect("solver");
    assert!(sphlab::sim::transport_continuity(&cpu.params), "the continuity reads the drift correction here");
    let mut gpu = GpuSolver::new(&ctx, &cpu).expect("GPU solver");
    for _ in 0..100 {
        cpu.step(None).expect("CPU step");
    }
    gpu.step(&ctx, 100).expect("GPU steps");
    // The middle of the collapsing column goes, and a row of new particles comes in at
    // the hole's floor, beside the fluid below.
    let region = sphlab::sim::flow::Region::Box { min: Vec2::new(4.0, 8.0), max: Vec2::new(12.0, 16.0) };
    let (gone_cpu, _) = cpu.remove_fluid(|p| region.contains(p));
    let (gone_gpu, _) = gpu.remove_fluid_in(&ctx, &[region]).expect("GPU removal");
    assert_eq!(gone_cpu, gone_gpu, "the same particles go");
    assert!(gone_cpu > 20 && gone_cpu < cpu.num_fluid(), "{gone_cpu} removed");
    let pos: Vec<Vec2> = (0..8).map(|i| Vec2::new(4.5 + i as f32, 8.6)).collect();
    let e = sphlab::sim::flow::Emission { vel: vec![Vec2::ZERO; pos.len()], pos, rho: 1000.0, mass: cpu.fluid.mass[0] };
    cpu.add_fluid(&e.pos, &e.vel, e.rho, e.mass);
    gpu.append_fluid(&ctx, &e).expect("GPU append");
    cpu.step(None).expect("CPU step");
    gpu.step(&ctx, 1).expect("GPU step");
    let (pos, vel, rho, _) = gpu.read_fluid(&ctx).expect("read back");
    assert_eq!(pos.len(), cpu.num_fluid());
    let (dx, dv, dr) = state_diff(&cpu, &pos, &vel, &rho);
    println!("after the removal, the additions and a step: max |dx| {dx:.3e} m, |dv|/max|v| {dv:.3e}, |drho|/rho0 {dr:.3e}");
    assert!(dr <= 1.2e-6, "densities differ by {dr:e} of rho0");
    assert!(dx <= 6e-5 && dv <= 1.5e-4, "positions {dx:e} m, velocities {dv:e}");
}

/// A GPU solver built from a running state (a switch, a rebuild) carries the drift
/// correction the continuity reads (`sim::transport_continuity`), with either
/// integrator: its first evaluation reads the state's last correction and its first
/// step the drift in the state's order, as the CPU's do, and `read_drift` hands it
/// back in the order of `read_fluid`. The state is handed over reversed, so the first
/// sort moves every particle. Observed (lavapipe): positions and densities the same to
/// the bit after the step; with the first evaluation's drift left in its sort's order
/// (symplectic Euler) the densities differ by 2.9e-4 of rho0, and without the carried
/// correction (the leapfrog) by 1.2e-4.
#[test]
fn a_solver_built_from_a_running_state_carries_its_drift_correction() {
    let Some(ctx) = gpu_for_tests() else { return };
    for integrator in ["symplectic-euler", "leapfrog"] {
        let scene = load_earlier_dam_break(&["dx=1.0", "time.mode=fixed", "time.dt=2e-3", &format!("time.integrator={integrator}")]);
        let mut cpu = Solver::new(&scene).expect("solver");
        for _ in 0..100 {
            cpu.step(None).expect("CPU step");
        }
        let f = &cpu.fluid;
        let rev = |v: &[Vec2]| v.iter().rev().copied().collect::<Vec<_>>();
        let (pos, vel, xsph) = (rev(&f.pos), rev(&f.vel), rev(&f.xsph));
        let (rho, mass): (Vec<f32>, Vec<f32>) = (f.rho.iter().rev().copied().collect(), f.mass.iter().rev().copied().collect());
        assert!(xsph.iter().any(|d| d.length() > 1e-3), "{integrator}: a drift correction to carry");
        let (t, steps) = (cpu.time_secs(), cpu.steps());
        cpu.replace_state(pos, vel, rho, mass, t, steps);
        cpu.fluid.xsph = xsph;
        let mut gpu = GpuSolver::new(&ctx, &cpu).expect("GPU solver");
        cpu.step(None).expect("CPU step");
        gpu.step(&ctx, 1).expect("GPU step");
        let (pos, vel, rho, _) = gpu.read_fluid(&ctx).expect("read back");
        let (dx, dv, dr) = state_diff(&cpu, &pos, &vel, &rho);
        let drift = gpu.read_drift(&ctx).expect("read drift").expect("the continuity reads the drift here");
        let scale = cpu.fluid.xsph.iter().map(|d| d.length()).fold(0.0f32, f32::max);
        let d_drift = drift.iter().zip(&cpu.fluid.xsph).map(|(g, c)| (*g - *c).length()).fold(0.0f32, f32::max) / scale;
        println!(
            "{integrator}: a step from the reversed state: max |dx| {dx:.3e} m, |dv|/max|v| {dv:.3e}, |drho|/rho0 {dr:.3e}; drift {d_drift:.3e} of its max"
        );
        assert!(dr <= 1e-6, "{integrator}: densities differ by {dr:e} of rho0");
        assert!(dx <= 1e-6 && dv <= 1e-6, "{integrator}: positions {dx:e} m, velocities {dv:e}");
        assert!(d_drift <= 1e-6, "{integrator}: the drift read back differs by {d_drift:e} of its max (the same sort: the same order)");
    }
}

#[test]
fn the_pressure_floor_matches_the_cpu_over_a_run_and_changes_live() {
    // `eos.pressure_floor` (F1, docs/pressure.md): every EOS evaluation of the step and
    // the guard's floor density, a plain uniform, so set_params takes it live (the
    // panel's "no tension").
    let scene = load("dam-break", &["dx=1.0", "eos.pressure_floor=0"]);
    let Some(r) = run_both(&scene, 150, 50) else { return };
    let what = "pressure floor dam-break";
    let rel = (r.t_gpu - r.t_cpu).abs() / r.t_cpu;
    println!("{what}: time relative {rel:.2e}");
    assert!(rel <= 5e-7, "{what}: time CPU {}, GPU {}", r.t_cpu, r.t_gpu);
    check(what, &r, "front", 1e-6);
    check_state(what, &r, (1.5e-4, 2.6e-4, 2.5e-6), 5e-6);
    // The floor changed the run by more than the bounds: the test sees it.
    let moved = max_moved(&load("dam-break", &["dx=1.0"]), &scene, 150);
    println!("{what}: moved {moved:.2e} m");
    assert!(moved > 1e-3, "{what}: the floor moved the particles by at most {moved} m");
    let Some(ctx) = gpu_for_tests() else { return };
    let solver = Solver::new(&load("dam-break", &["dx=1.0"])).unwrap();
    let mut gpu = GpuSolver::new(&ctx, &solver).unwrap();
    assert_eq!(gpu.params().guard_floor_density, f32::MIN);
    let mut p = solver.params.clone();
    p.eos.floor = 0.0;
    gpu.set_params(&ctx, &p).expect("the pressure floor is a live change");
    assert_eq!((gpu.params().pressure_floor, gpu.params().guard_floor_density), (0.0, p.eos.rest_density));
    gpu.step(&ctx, 3).expect("steps with the floor");
}
