//! `--backend gpu` end to end: the GPU solver driven by `run::run` (the CLI's path)
//! against the CPU run of the same scene, and the GPU clock's guarantees: output
//! times hit exactly, failures stopped with the last good state kept, scenes too large
//! for the device refused before allocating. On lavapipe where present; skipped with
//! a printed reason where no adapter exists, failing under `SPHLAB_REQUIRE_GPU=1`.
//!
//! The two backends take the same steps with f32 sums in different orders, and a run
//! amplifies those roundings. The whole-scene comparisons' bounds
//! are about 10x the differences observed (printed), measured on lavapipe at main
//! 51637c2 (2026-12-15), where every run gives the same differences to the bit: 10x
//! rounded up to one significant figure, never below one f32 rounding of the value
//! compared ([`ONE_ROUNDING`]). They were the physical tolerances before
//! (drop 0.5 %, hydrostatic 1 %, dam break 2 %), 10^3x to 10^6x the differences. A real
//! GPU's `exp`, `pow` and fused multiply-adds round differently from lavapipe's: these
//! bounds are lavapipe's until one is measured.

#![cfg(feature = "gpu")]

use sphlab::gpu::solver::{max_particles, GpuSolver};
use sphlab::gpu::{gpu_for_tests, GpuError};
use sphlab::run::{run, Backend, RunOptions, RunResult};
use sphlab::scene::{self, Scene};
use sphlab::sim::time_step::guard_scan;
use sphlab::sim::{SimError, Solver};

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

/// One f32 rounding, relative (f32::EPSILON, 1.2e-7): no bound on a value computed
/// from the f32 state is set below it, whatever was observed.
const ONE_ROUNDING: f64 = f32::EPSILON as f64;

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
    assert_eq!(gpu.summary.backend, sphlab::stepper::SolverKind::Gpu);
    // Observed (lavapipe, main 51637c2): 209 steps on both. One step apart at most:
    // the dt's round-off (1e-8 to 1e-6 relative over a run) tips a step only where an
    // output interval's remaining time falls that close to a whole number of steps.
    let steps = (cpu.summary.steps, gpu.summary.steps);
    println!("drop: steps CPU {} GPU {}", steps.0, steps.1);
    assert!(steps.0.abs_diff(steps.1) <= 1, "steps CPU {} GPU {}", steps.0, steps.1);
    // Observed (lavapipe, main 51637c2): 1.7e-8 and 1.4e-9 (10x under one f32 rounding).
    compare_at("drop", &cpu, &gpu, "semi_major", 0.0038, 2e-7);
    compare_at("drop", &cpu, &gpu, "semi_minor", 0.0038, ONE_ROUNDING);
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
    // Observed 3.8e-7 (lavapipe, the default: the Riemann solver without XSPH; 5.3e-7 at
    // main 51637c2 with XSPH and without the solver).
    compare_at("dam-break", &cpu, &gpu, "front", t2, 6e-6);
    assert!(gpu.summary.final_probes["escaped"] == 0.0, "GPU: particles escaped");
}

#[test]
fn hydrostatic_band_pressure_matches_the_cpu() {
    // The scene's default dynamic boundary particles and its start at rest, at dx = 0.1:
    // the column falls onto the floor layers and rings. Every output time on the way.
    let scene = load("hydrostatic", &["dx=0.1"]);
    assert!(scene.boundary.model.is_dynamic());
    let Some((cpu, gpu)) = both(&scene, 0.5, 0.1) else { return };
    // Observed 2.0e-6, 4.3e-6, 2.7e-6, 5.5e-6, 4.5e-6 (lavapipe, main 51637c2): 10x the
    // largest.
    for t in [0.1, 0.2, 0.3, 0.4, 0.5] {
        compare_at("hydrostatic", &cpu, &gpu, "band_pressure", t, 6e-5);
    }
}

#[test]
fn leapfrog_hydrostatic_band_pressure_matches_the_cpu() {
    // The leapfrog with dynamic walls, from the pre-pressurised start, through five
    // output times (each the target of a batch that records steps past it).
    let scene = load("hydrostatic", &["dx=0.1", "time.integrator=leapfrog", "fluid.0.initial.kind=hydrostatic"]);
    let Some((cpu, gpu)) = both(&scene, 0.25, 0.05) else { return };
    assert_eq!(gpu.summary.steps, cpu.summary.steps, "the same adaptive steps");
    // Observed 3.9e-6 (lavapipe, main 51637c2).
    compare_at("hydrostatic leapfrog", &cpu, &gpu, "band_pressure", 0.25, 4e-5);
}

#[test]
fn leapfrog_drop_semi_major_at_3_8_ms_matches_the_cpu() {
    let scene = load("drop", &["dx=0.05", "time.integrator=leapfrog"]);
    let Some((cpu, gpu)) = both(&scene, 0.0038, 0.0002) else { return };
    // Observed 1.7e-8 (lavapipe, main 51637c2).
    compare_at("drop leapfrog", &cpu, &gpu, "semi_major", 0.0038, 2e-7);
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
    assert!(matches!(err, GpuError::Sim(SimError::NonFinite { step, .. }) if step == steps), "{err}");
    assert!(err.to_string().contains("non-finite") && err.to_string().contains(&format!("step {steps}")), "{err}");
    assert_eq!((gpu.time_secs(), gpu.steps()), (t, steps), "time and steps are the last good state's");
    let after = gpu.read_fluid(&ctx).unwrap();
    assert_eq!(before.0, after.0, "positions restored");
    assert_eq!(before.1, after.1, "velocities restored");
}

#[test]
fn a_collapsing_time_step_stops_with_a_typed_error() {
    let Some(ctx) = gpu_for_tests() else { return };
    // The density guard would stop the run first (the compression is a density error
    // of about 100 at the fast particle's step): its bound out of reach (no scene
    // allows this; the solver's parameters do).
    let scene = load("dam-break", &["dx=1.0"]);
    let mut solver = Solver::new(&scene).unwrap();
    solver.params.max_density_error = f32::INFINITY;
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
        GpuError::Sim(SimError::DtCollapsed { dt_secs, step, .. }) => {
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
fn a_compressed_particle_stops_the_step_on_the_density_guard() {
    // As above with the guard's default bound (0.5): the fast particle's own step
    // compresses its neighbours past it, and the run stops there, state kept.
    let Some(ctx) = gpu_for_tests() else { return };
    let scene = load("dam-break", &["dx=1.0"]);
    let solver = Solver::new(&scene).unwrap();
    let mut gpu = GpuSolver::new(&ctx, &solver).unwrap();
    gpu.step(&ctx, 10).unwrap();
    let (t, steps) = (gpu.time_secs(), gpu.steps());
    let mut vel = gpu.vel_buffer().read_to_vec(&ctx).unwrap();
    let i = vel.len() / 3;
    vel[i] = [1e6, 0.0];
    gpu.vel_buffer().write(&ctx, &vel);
    let before = gpu.read_fluid(&ctx).unwrap();
    let err = gpu.step(&ctx, 50).expect_err("density guard");
    match err {
        GpuError::Sim(SimError::DensityOutOfBounds { error, bound, step, time_secs, .. }) => {
            assert_eq!(bound, solver.params.max_density_error);
            assert!(error > bound, "error {error} <= bound {bound}");
            assert_eq!((step, time_secs), (steps, t), "the fast particle's own step");
        }
        e => panic!("unexpected {e}"),
    }
    assert_eq!((gpu.time_secs(), gpu.steps()), (t, steps), "time and steps are the last good state's");
    let after = gpu.read_fluid(&ctx).unwrap();
    assert_eq!((before.0, before.1), (after.0, after.1), "positions and velocities restored");
}

#[test]
fn a_particle_out_of_the_region_stops_the_step_as_escaped() {
    let Some(ctx) = gpu_for_tests() else { return };
    let scene = load("dam-break", &["dx=1.0"]);
    let solver = Solver::new(&scene).unwrap();
    let mut gpu = GpuSolver::new(&ctx, &solver).unwrap();
    gpu.step(&ctx, 5).unwrap();
    let steps = gpu.steps();
    let mut pos = gpu.pos_buffer().read_to_vec(&ctx).unwrap();
    let hi = solver.params.region_max;
    for k in [7, 40] {
        pos[k] = [hi.x + 10.0, hi.y + 10.0];
    }
    gpu.pos_buffer().write(&ctx, &pos);
    match gpu.step(&ctx, 20).expect_err("escaped") {
        GpuError::Sim(SimError::Escaped { count, step, .. }) => assert_eq!((count, step), (2, steps)),
        e => panic!("unexpected {e}"),
    }
    assert_eq!(gpu.steps(), steps);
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

#[test]
fn a_device_with_too_few_storage_buffers_per_stage_is_refused_by_name() {
    // The force pass binds eleven storage buffers; a device at WebGPU's default 8
    // (what the context would get from an adapter without more) is refused before
    // any pipeline is built, so the app and `--backend auto` fall back to the CPU.
    let Some(mut ctx) = gpu_for_tests() else { return };
    assert!(ctx.limits.max_storage_buffers_per_shader_stage >= sphlab::gpu::STORAGE_BUFFERS_NEEDED, "{:?}", ctx.limits);
    let solver = Solver::new(&load("dam-break", &["dx=1.0"])).unwrap();
    ctx.limits.max_storage_buffers_per_shader_stage = 8;
    let err = GpuSolver::new(&ctx, &solver).expect_err("8 storage buffers");
    let msg = err.to_string();
    println!("{msg}");
    assert!(matches!(err, GpuError::Unsupported { .. }), "{err:?}");
    let needed = sphlab::gpu::STORAGE_BUFFERS_NEEDED.to_string();
    assert!(msg.contains("max_storage_buffers_per_shader_stage") && msg.contains(" 8 ") && msg.contains(&needed), "{msg}");
}

/// The raw (Courant 1) CFL limit at the start, s (as tests/extremes.rs measures it).
fn cfl_limit_at_start(scene: &Scene) -> f64 {
    let mut s = Solver::new(scene).expect("solver");
    s.step(None).expect("first step");
    s.last_cfl().unwrap().dt / s.params.courant as f64
}

fn stop_step(e: &SimError) -> (u64, &'static str) {
    match e {
        SimError::DensityOutOfBounds { step, .. } => (*step, "density"),
        SimError::Escaped { step, .. } => (*step, "escaped"),
        SimError::NonFinite { step, .. } => (*step, "non-finite"),
        SimError::DtCollapsed { step, .. } => (*step, "dt collapsed"),
    }
}

#[test]
fn fixed_dt_at_10x_the_cfl_limit_stops_at_the_cpus_step_with_the_last_good_state() {
    // The blow-up guard runs every step on the GPU (inside the clock), as on the CPU:
    // both see the same state at each step (the density the forces saw, the positions
    // the step starts from), so both stop at the same step, within the f32 round-off
    // the two backends' sums differ by (which may tip a bound one step apart).
    let Some(ctx) = gpu_for_tests() else { return };
    for (name, dx) in [("drop", "dx=0.1"), ("hydrostatic", "dx=0.2"), ("dam-break", "dx=2.0")] {
        let dt_cfl = cfl_limit_at_start(&load(name, &[dx]));
        let (mode, dt) = ("time.mode=fixed".to_string(), format!("time.dt={}", 10.0 * dt_cfl));
        let scene = load(name, &[dx, &mode, &dt]);
        let opts = |backend| RunOptions { backend, end_secs: Some(1e3), every_secs: Some(1.0), steps: Some(300), ..Default::default() };
        let cpu = run(&scene, &opts(Backend::Cpu)).expect("CPU run");
        let gpu = run(&scene, &opts(Backend::Gpu)).expect("GPU run");
        let (ce, ge) = (cpu.error.expect("the CPU run stops"), gpu.error.expect("the GPU run stops"));
        let ((cs, ck), (gs, gk)) = (stop_step(&ce), stop_step(&ge));
        println!("{name} at 10x CFL: CPU stopped at step {cs} ({ck}): {ce}\n{name} at 10x CFL: GPU stopped at step {gs} ({gk}): {ge}");
        assert!(matches!(ge, SimError::DensityOutOfBounds { .. } | SimError::Escaped { .. }), "{name}: GPU stopped by {ge}");
        // Observed: the same step on all three (lavapipe, main 51637c2); one apart at
        // most, where round-off tips a density past the bound a step early or late.
        assert!(cs.abs_diff(gs) <= 1, "{name}: CPU stopped at step {cs}, GPU at step {gs}");
        if let SimError::DensityOutOfBounds { error, bound, .. } = ge {
            assert!(error > bound, "{name}: error {error} <= bound {bound}");
        }
        // The rows written are the good outputs: finite, nothing escaped.
        let esc = gpu.columns.iter().position(|c| c == "escaped").expect("escaped column");
        for row in &gpu.rows {
            assert!(row.iter().all(|v| v.is_finite()), "{name}: non-finite row {row:?}");
            assert_eq!(row[esc], 0.0, "{name}: escaped in {row:?}");
        }
        // The state the solver keeps is the last good one: the CPU's guard passes on it.
        let solver = Solver::new(&scene).unwrap();
        let mut g = GpuSolver::new(&ctx, &solver).unwrap();
        let err = g.step(&ctx, 300).expect_err("stops");
        assert!(
            matches!(err, GpuError::Sim(SimError::DensityOutOfBounds { step, .. } | SimError::Escaped { step, .. }) if step == gs),
            "{name}: {err}"
        );
        assert_eq!(g.steps(), gs, "{name}: the steps of the last good state");
        let (pos, vel, rho, _) = g.read_fluid(&ctx).unwrap();
        assert!(pos.iter().chain(&vel).all(|v| v.is_finite()) && rho.iter().all(|r| r.is_finite()), "{name}: kept state finite");
        let p = &solver.params;
        let floor = p.guard_floor_density();
        let region = (p.region_min, p.region_max);
        let scan = guard_scan(&pos, &rho, p.eos.rest_density, floor, p.max_density_error, region);
        assert!(scan.over_bound.is_none(), "{name}: the kept state's densities pass the bound");
        // The escape check reads the positions a step starts from (as the CPU's guard
        // reads `pos` before the drift), after the density check: the kept state may
        // hold escaped particles, as the CPU's kept state at that step does.
        let mut c = Solver::new(&scene).unwrap();
        while c.step(None).is_ok() {}
        let cpu_scan = guard_scan(&c.fluid.pos, &c.fluid.rho, p.eos.rest_density, floor, p.max_density_error, region);
        println!("{name}: kept state at step {gs}: GPU {} escaped, CPU (step {}) {}", scan.escaped, c.steps(), cpu_scan.escaped);
        if c.steps() == gs {
            assert_eq!(scan.escaped, cpu_scan.escaped, "{name}: escaped in the kept state, GPU vs CPU");
        }
        if let GpuError::Sim(SimError::Escaped { count, .. }) = err {
            assert_eq!(scan.escaped, count, "{name}: escaped in the kept state");
        }
    }
}

#[test]
fn the_profile_times_every_pass_a_step_records() {
    let Some(ctx) = gpu_for_tests() else { return };
    let scene = load("dam-break", &["dx=1.0", "xsph.eps=0.5"]);
    let solver = Solver::new(&scene).unwrap();
    let mut gpu = GpuSolver::new(&ctx, &solver).unwrap();
    if !ctx.has_timestamps() {
        println!("skipping the per-pass profile: {} has no timestamp queries", ctx.describe());
        assert!(matches!(gpu.profile(&ctx, 2), Err(GpuError::Unsupported { .. })));
        return;
    }
    let steps = gpu.steps();
    let passes = gpu.profile(&ctx, 4).expect("profile");
    assert_eq!(gpu.steps(), steps + 4, "the profiled steps are taken");
    let total: f64 = passes.iter().map(|(_, s)| s).sum();
    for (label, secs) in &passes {
        println!("{label:<28} {:>10.4} ms/step {:>5.1} %", 1e3 * secs, 100.0 * secs / total);
    }
    for label in [
        "sph.begin_step",
        "sph.bin_count",
        "sph.prefix_sum",
        "sph.sort_gather",
        "sph.density_rate",
        "sph.forces",
        "sph.time_step",
        "sph.integrate",
        "sph.commit_step",
    ] {
        let secs = passes.iter().find(|(l, _)| l == label).unwrap_or_else(|| panic!("no {label} in {passes:?}")).1;
        assert!(secs.is_finite() && secs >= 0.0, "{label}: {secs} s");
    }
    // The neighbour loops take measurable time on any device.
    for label in ["sph.density_rate", "sph.forces"] {
        assert!(passes.iter().any(|(l, s)| l == label && *s > 0.0), "{label}: no time in {passes:?}");
    }
    // The normal path is unchanged afterwards.
    gpu.step(&ctx, 3).expect("steps after profiling");
}

#[test]
fn the_gpu_probe_reduction_matches_the_cpu_probes_on_the_same_state() {
    // The probes a GPU run writes come from the GPU's partial sums (gpu::probe); on
    // the state read back they must equal the CPU's probes (f32 partial sums against
    // f64 ones: 1e-5 relative, plus 1e-6 absolute: rho/rho0 - 1 in f32 rounds at 6e-8).
    let Some(ctx) = gpu_for_tests() else { return };
    // The Lobovsky scene's point probes read the fluid and the dynamic walls (the
    // GPU's `points` pass against `PointProbes::sums`), two moved under the column.
    for (name, sets, steps) in [
        ("drop", &["dx=0.05"][..], 40u32),
        ("hydrostatic", &["dx=0.1"][..], 40),
        ("dam-break", &["dx=1.0"][..], 80),
        ("dam-break-lobovsky", &["dx=0.02", "probes.point.0.at=[0.3, 0.0]", "probes.point.1.at=[0.3, 0.1]"][..], 400),
    ] {
        let scene = load(name, sets);
        let solver = Solver::new(&scene).unwrap();
        let probes = sphlab::probe::Probes::new(&scene, &solver.params);
        let mut gpu = GpuSolver::new(&ctx, &solver).unwrap();
        gpu.step(&ctx, steps).unwrap();
        let (pos, vel, rho, mass) = gpu.read_fluid(&ctx).unwrap();
        let view = sphlab::probe::ParticleView { pos: &pos, vel: &vel, rho: &rho, mass: &mass };
        let noise = probes.noise(view);
        let mut gp = sphlab::gpu::probe::GpuProbes::new(&ctx, &gpu, &probes).unwrap();
        let row_gpu = gp.measure(&ctx, gpu.time_secs(), noise, None).unwrap();
        // The wall-face gauges read the walls' push the GPU's force pass recorded.
        let push = gpu.read_wall_push(&ctx).unwrap();
        let row_cpu = probes.measure(gpu.time_secs(), view, push.as_deref());
        if name == "dam-break-lobovsky" {
            // Probes at the floor under the flow and inside it read real pressures.
            let names = probes.names();
            for p in ["P1", "P2"] {
                let v = row_cpu[names.iter().position(|n| n == p).unwrap()];
                assert!(v > 100.0, "{p} reads {v} Pa inside the water");
            }
        }
        for ((probe, c), g) in probes.names().iter().zip(&row_cpu).zip(&row_gpu) {
            let tol = 1e-5 * c.abs() + 1e-6;
            println!("{name}: {probe}: CPU {c:.8e}, GPU {g:.8e}");
            assert!((c - g).abs() <= tol, "{name}: probe {probe}: CPU {c}, GPU {g}");
        }
    }
}
