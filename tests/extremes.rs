//! Stability at the extremes: each scene at extreme settings, on the CPU and,
//! where an adapter exists, on the GPU. Every outcome is defined: the run stays
//! bounded (finite, no particle out of the domain, kinetic energy within what the
//! scene can supply), or it stops with a typed error naming the cause, the step and
//! the time, and the rows written before it are finite. Cases where the physics must
//! stay bounded (dt at 0.1x the CFL limit, the defaults) assert that; dt at 10x the
//! CFL limit must be caught. The printed table is docs/stability.md's.
//!
//! Coarse resolutions and short runs keep this a test, not a benchmark.

use sphlab::run::{run, Backend, RunOptions, RunResult};
use sphlab::scene::{self, Scene};
use sphlab::sim::{SimError, Solver};

mod common;
use common::{mass_kept_by_id, masses_by_id};

struct Case {
    scene: &'static str,
    base: &'static [&'static str],
    end: f64,
}

const CASES: &[Case] = &[
    Case { scene: "drop", base: &["dx=0.1"], end: 0.004 },
    Case { scene: "hydrostatic", base: &["dx=0.2"], end: 0.5 },
    Case { scene: "dam-break", base: &["dx=2.0"], end: 0.6 },
];

fn load(name: &str, sets: &[String]) -> Result<Scene, scene::SceneError> {
    scene::load(name, sets)
}

/// The raw (Courant 1) CFL limit at the start, s.
fn cfl_limit_at_start(scene: &Scene) -> f64 {
    let mut s = Solver::new(scene).expect("solver");
    s.step(None).expect("first step");
    s.last_cfl().unwrap().dt / s.params.courant as f64
}

/// Kinetic energy the scene can supply: its initial kinetic energy plus the potential
/// energy of its whole mass falling through the fluid's height, J/m.
fn energy_budget(scene: &Scene) -> f64 {
    let s = Solver::new(scene).expect("solver");
    let f = &s.fluid;
    let ke0: f64 = f.mass.iter().zip(&f.vel).map(|(&m, v)| 0.5 * m as f64 * v.length_squared() as f64).sum();
    let g = s.params.gravity.map_or(0.0, |g| g.length() as f64);
    // A scene at rest without gravity supplies nothing: allow motions of 1 % of c0.
    let floor = 0.5 * f.total_mass() * (0.01 * s.params.eos.c0 as f64).powi(2);
    (ke0 + f.total_mass() * g * scene.fluid_height() as f64).max(floor)
}

#[derive(Debug)]
enum Outcome {
    Bounded { max_ke_over_budget: f64, steps: u64 },
    Stopped(SimError),
}

fn outcome(r: &RunResult, budget: f64, what: &str) -> Outcome {
    for row in &r.rows {
        assert!(row.iter().all(|v| v.is_finite()), "{what}: a non-finite probe row {row:?}");
    }
    match &r.error {
        Some(e) => {
            // Typed, and names the step and the time.
            let msg = e.to_string();
            assert!(msg.contains("step") && msg.contains("t = "), "{what}: {msg}");
            assert!(r.summary.stopped_early.is_some(), "{what}: summary says why");
            Outcome::Stopped(e.clone())
        }
        None => {
            let escaped = r.column("escaped");
            assert!(escaped.iter().all(|&e| e == 0.0), "{what}: bounded run with escaped particles");
            let ke = r.column("kinetic_energy").into_iter().fold(0.0, f64::max);
            Outcome::Bounded { max_ke_over_budget: ke / budget.max(f64::MIN_POSITIVE), steps: r.summary.steps }
        }
    }
}

fn cause(o: &Outcome) -> String {
    match o {
        Outcome::Bounded { max_ke_over_budget, steps } => format!("bounded ({steps} steps, max KE {max_ke_over_budget:.2} of budget)"),
        Outcome::Stopped(e) => match e {
            SimError::NonFinite { step, .. } => format!("stopped: non-finite at step {step}"),
            SimError::DtCollapsed { step, .. } => format!("stopped: dt collapsed at step {step}"),
            SimError::DensityOutOfBounds { error, step, .. } => format!("stopped: density {error:.2} off rest at step {step}"),
            SimError::Escaped { count, step, .. } => format!("stopped: {count} escaped at step {step}"),
        },
    }
}

/// The variants of one scene: (label, extra overrides, what must happen).
#[derive(Clone, Copy, PartialEq, Debug)]
enum Expect {
    /// Must stay bounded.
    Bounded,
    /// Must be stopped by a typed error.
    Stopped,
    /// Either, but defined.
    Defined,
}

fn variants(scene: &Scene, dt_cfl: f64) -> Vec<(String, Vec<String>, Expect)> {
    let s = Solver::new(scene).expect("solver");
    let c0 = s.params.eos.c0;
    let g = s.params.gravity.map_or(0.0, |g| g.length());
    let mut v = vec![
        ("defaults".to_string(), vec![], Expect::Bounded),
        ("B x0.01 (c0 x0.1)".into(), vec![format!("eos.c0={}", c0 * 0.1)], Expect::Defined),
        ("B x100 (c0 x10)".into(), vec![format!("eos.c0={}", c0 * 10.0)], Expect::Bounded),
        ("alpha 0".into(), vec!["viscosity.alpha=0".into()], Expect::Defined),
        ("alpha 10".into(), vec!["viscosity.alpha=10".into()], Expect::Defined),
        ("XSPH eps 0".into(), vec!["xsph.eps=0".into()], Expect::Defined),
        ("XSPH eps 1".into(), vec!["xsph.eps=1".into()], Expect::Defined),
        ("fixed dt 0.1x CFL".into(), vec!["time.mode=fixed".into(), format!("time.dt={}", 0.1 * dt_cfl)], Expect::Bounded),
        ("fixed dt 10x CFL".into(), vec!["time.mode=fixed".into(), format!("time.dt={}", 10.0 * dt_cfl)], Expect::Stopped),
        ("adaptive, Courant 1.5".into(), vec!["time.courant=1.5".into()], Expect::Defined),
    ];
    if g > 0.0 {
        // Without gravity c0 cannot be derived from sqrt(2 g H): keep the default's.
        v.push(("gravity 0".into(), vec!["gravity=[0.0, 0.0]".into(), format!("eos.c0={c0}")], Expect::Bounded));
        v.push(("gravity 100 g".into(), vec![format!("gravity=[0.0, {}]", -100.0 * g)], Expect::Defined));
    }
    v
}

fn run_matrix(backend: Backend) {
    println!("\n| scene | case | {backend:?} outcome |\n|---|---|---|");
    for case in CASES {
        let base: Vec<String> = case.base.iter().map(|s| s.to_string()).collect();
        let scene = load(case.scene, &base).expect("base scene");
        let dt_cfl = cfl_limit_at_start(&scene);
        for (label, extra, expect) in variants(&scene, dt_cfl) {
            let sets: Vec<String> = base.iter().cloned().chain(extra).collect();
            let what = format!("{} / {label} / {backend:?}", case.scene);
            let scene = load(case.scene, &sets).unwrap_or_else(|e| panic!("{what}: {e}"));
            let budget = energy_budget(&scene);
            let mut opts = RunOptions { backend, end_secs: Some(case.end), every_secs: Some(case.end / 20.0), ..Default::default() };
            if expect == Expect::Stopped {
                // A divergence takes some steps to grow from round-off: 300 steps,
                // whatever time they reach.
                opts.end_secs = Some(1e3);
                opts.every_secs = Some(1.0);
                opts.steps = Some(300);
            }
            let r = match run(&scene, &opts) {
                Ok(r) => r,
                // A GPU solver that does not support the scene yet says so by name.
                Err(e @ sphlab::run::RunError::Step(_)) if backend == Backend::Gpu && e.to_string().contains("not on the GPU yet") => {
                    println!("| {} | {label} | not on the GPU yet |", case.scene);
                    continue;
                }
                Err(e) => panic!("{what}: {e}"),
            };
            let o = outcome(&r, budget, &what);
            println!("| {} | {label} | {} |", case.scene, cause(&o));
            match (&o, expect) {
                (Outcome::Bounded { max_ke_over_budget, .. }, Expect::Bounded | Expect::Defined) => {
                    // No energy from nowhere (10 % slack for the start's pressure waves).
                    assert!(*max_ke_over_budget <= 1.1, "{what}: kinetic energy {max_ke_over_budget:.3} x what the scene supplies");
                }
                (Outcome::Stopped(_), Expect::Stopped | Expect::Defined) => {}
                (o, e) => panic!("{what}: expected {e:?}, got {}", cause(o)),
            }
        }
    }
}

#[test]
fn extremes_matrix_cpu() {
    run_matrix(Backend::Cpu);
}

#[cfg(feature = "gpu")]
#[test]
fn extremes_matrix_gpu() {
    if sphlab::gpu::gpu_for_tests().is_none() {
        return;
    }
    run_matrix(Backend::Gpu);
}

#[test]
fn adaptive_dt_is_stable_wherever_fixed_dt_at_the_cfl_limit_is() {
    for case in CASES {
        let base: Vec<String> = case.base.iter().map(|s| s.to_string()).collect();
        let scene = load(case.scene, &base).unwrap();
        let dt_cfl = cfl_limit_at_start(&scene);
        for extra in [vec![], vec!["viscosity.alpha=0".to_string()], vec!["xsph.eps=0".to_string()]] {
            let sets: Vec<String> = base.iter().cloned().chain(extra.iter().cloned()).collect();
            let fixed: Vec<String> = sets.iter().cloned().chain(["time.mode=fixed".to_string(), format!("time.dt={dt_cfl}")]).collect();
            let opts = RunOptions { end_secs: Some(case.end), every_secs: Some(case.end / 20.0), ..Default::default() };
            let r_fixed = run(&load(case.scene, &fixed).unwrap(), &opts).unwrap();
            let r_adaptive = run(&load(case.scene, &sets).unwrap(), &opts).unwrap();
            println!(
                "{} {extra:?}: fixed dt at the CFL limit: {:?}; adaptive C = 0.25: {:?}",
                case.scene,
                r_fixed.error.as_ref().map(|e| e.to_string()),
                r_adaptive.error.as_ref().map(|e| e.to_string())
            );
            if r_fixed.error.is_none() {
                assert!(r_adaptive.error.is_none(), "{} {extra:?}: adaptive failed where fixed at the CFL limit held", case.scene);
            }
        }
    }
}

/// docs/stability.md: two particles at one position stay finite (eta^2 = 0.01 h^2 keeps
/// their mu_ab of eq 34 finite at r = 0). Particle 1 of the drop is put on particle 0;
/// after 200 steps (and as many re-sorts) every value is finite and the pair, found by
/// id, has been pushed apart.
#[test]
fn two_particles_at_one_position_stay_finite() {
    let scene = load("drop", &["dx=0.1".to_string()]).unwrap();
    let s = Solver::new(&scene).unwrap();
    let f = &s.fluid;
    let mut pos = f.pos.clone();
    pos[1] = pos[0];
    let mut solver = Solver::from_parts(s.params.clone(), pos, f.vel.clone(), f.rho.clone(), f.mass.clone(), vec![]);
    let mut apart = Vec::new();
    for step in 0..200 {
        solver.step(None).unwrap_or_else(|e| panic!("step {step}: {e}"));
        let f = &solver.fluid;
        let at = |id: u32| f.id.iter().position(|&i| i == id).expect("every id is kept");
        apart.push(f.pos[at(0)].distance(f.pos[at(1)]) / solver.params.dx);
    }
    let f = &solver.fluid;
    assert!(f.pos.iter().chain(&f.vel).all(|v| v.is_finite()) && f.rho.iter().all(|r| r.is_finite()), "non-finite after 200 steps");
    println!("coincident pair: {:.4} dx apart after 1 step, {:.4} after 10, {:.4} after 200", apart[0], apart[9], apart[199]);
    // Measured 0.0031, 0.028 and 0.118 dx: the pair separates and keeps separating.
    assert!(apart[0] > 0.0 && apart[9] > apart[0] && apart[199] > apart[9], "{apart:?}");
    assert!(apart[199] > 0.05, "only {} dx apart after 200 steps", apart[199]);
}

#[test]
fn a_handful_of_particles_runs() {
    // dx = 0.5 m in a drop of radius 1 m: a dozen particles.
    let scene = load("drop", &["dx=0.5".to_string()]).unwrap();
    let r = run(&scene, &RunOptions { end_secs: Some(0.002), ..Default::default() }).unwrap();
    assert!(r.summary.particles < 30 && r.summary.particles > 0, "{} particles", r.summary.particles);
    let o = outcome(&r, energy_budget(&scene), "handful");
    println!("a handful ({} particles): {}", r.summary.particles, cause(&o));
}

#[test]
fn a_particle_outside_the_domain_stops_the_run_at_once() {
    let scene = load("dam-break", &["dx=2.0".to_string()]).unwrap();
    let s = Solver::new(&scene).unwrap();
    let f = &s.fluid;
    let mut pos = f.pos.clone();
    pos[3] = glam::Vec2::new(-50.0, 10.0);
    let walls = s.walls.as_ref().map(|w| w.pos.clone()).unwrap_or_default();
    let mut solver = Solver::from_parts(s.params.clone(), pos, f.vel.clone(), f.rho.clone(), f.mass.clone(), walls);
    let err = solver.step(None).expect_err("outside the domain");
    assert!(matches!(err, SimError::Escaped { count: 1, particle: 3, step: 0, .. }), "{err}");
    // And a scene file that puts fluid outside its tank is refused by name.
    let e = load("dam-break", &["fluid.0.min=[-30.0, 0.0]".to_string()]).expect_err("fluid outside the tank");
    assert!(e.to_string().contains("fluid.0"), "{e}");
}

#[test]
fn the_largest_dam_break_that_fits_a_minute_stays_bounded() {
    // The particle count is sized from this machine's measured rate so that the 30
    // steps below take about 40 s (capped at 2 M particles, about 0.5 GB).
    let scene = load("dam-break", &["dx=0.2828".to_string()]).unwrap();
    let mut probe = Solver::new(&scene).unwrap();
    let started = std::time::Instant::now();
    for _ in 0..20 {
        probe.step(None).unwrap();
    }
    let rate = probe.num_fluid() as f64 * 20.0 / started.elapsed().as_secs_f64();
    const STEPS: u32 = 30;
    let target = (rate * 40.0 / STEPS as f64).clamp(10_000.0, 2_000_000.0);
    let dx = 0.2828 * (probe.num_fluid() as f64 / target).sqrt();
    let scene = load("dam-break", &[format!("dx={dx}")]).unwrap();
    let mut solver = Solver::new(&scene).unwrap();
    let mass0 = masses_by_id(&solver.fluid);
    let started = std::time::Instant::now();
    for step in 0..STEPS {
        if let Err(e) = solver.step(None) {
            panic!("{} particles, step {step}: {e}", solver.num_fluid());
        }
    }
    let f = &solver.fluid;
    assert!(f.pos.iter().chain(&f.vel).all(|v| v.is_finite()));
    let (lo, hi) = (solver.params.region_min, solver.params.region_max);
    assert!(f.pos.iter().all(|p| p.x >= lo.x && p.y >= lo.y && p.x <= hi.x && p.y <= hi.y));
    mass_kept_by_id(f, &mass0).unwrap();
    println!(
        "largest in a minute: {} particles (at {:.2} M particle-steps/s measured), {STEPS} steps in {:.1} s, bounded",
        solver.num_fluid(),
        rate / 1e6,
        started.elapsed().as_secs_f64()
    );
}
