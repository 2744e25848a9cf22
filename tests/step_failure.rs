//! A failed CPU step leaves the state it started from: `Solver::step`
//! promises that on error the state is the last good one. Each case forces a step to
//! fail, for both integrators and each wall model that keeps state of its own, and
//! compares the solver after it, bit for bit, with a copy taken before it: the fluid
//! arrays in their order (positions, velocities, densities, masses, ids, the stored
//! derivatives), the dynamic or mDBC walls' densities, time, step count and CFL limit.
//! Where the failure was forced by a parameter, the solver then steps on, bit for bit
//! as a twin that never failed.
//!
//! Coarse resolutions and a few steps keep this fast.

use glam::Vec2;
use sphlab::scene::{self, TimeStepMode};
use sphlab::sim::{SimError, Solver};

const INTEGRATORS: &[&str] = &["symplectic-euler", "leapfrog"];

/// (scene, overrides): no walls, repulsive walls, dynamic walls (eq 25), mDBC walls,
/// and summation density (eq 8) with dynamic walls.
const SCENES: &[(&str, &[&str])] = &[
    ("drop", &["dx=0.1"]),
    ("dam-break", &["dx=2.0", "boundary.model=lennard-jones", "h_over_dx=1.3"]),
    ("hydrostatic", &["dx=0.2"]),
    ("hydrostatic", &["dx=0.2", "boundary.model=mdbc"]),
    ("hydrostatic", &["dx=0.2", "density.mode=summation", "density.diffusion=0.0"]),
];

fn solver(name: &str, sets: &[&str], integrator: &str) -> Solver {
    let mut sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    sets.push(format!("time.integrator={integrator}"));
    let scene = scene::load(name, &sets).unwrap_or_else(|e| panic!("{name} {sets:?}: {e}"));
    Solver::new(&scene).unwrap()
}

/// Everything a step reads of the state before it, as bits (NaN compares equal to
/// itself).
#[derive(Debug, PartialEq)]
struct Bits {
    pos: Vec<[u32; 2]>,
    vel: Vec<[u32; 2]>,
    rho: Vec<u32>,
    mass: Vec<u32>,
    id: Vec<u32>,
    acc: Vec<[u32; 2]>,
    drho: Vec<u32>,
    xsph: Vec<[u32; 2]>,
    mu_max: Vec<u32>,
    wall_rho: Vec<u32>,
    wall_drho: Vec<u32>,
    time_secs: u64,
    steps: u64,
    last_cfl: Option<u64>,
}

fn v2(v: &[Vec2]) -> Vec<[u32; 2]> {
    v.iter().map(|p| [p.x.to_bits(), p.y.to_bits()]).collect()
}
fn f1(v: &[f32]) -> Vec<u32> {
    v.iter().map(|x| x.to_bits()).collect()
}

fn bits(s: &Solver) -> Bits {
    let f = s.fluid.clone();
    let w = s.dynamic_walls.as_ref();
    Bits {
        pos: v2(&f.pos),
        vel: v2(&f.vel),
        rho: f1(&f.rho),
        mass: f1(&f.mass),
        id: f.id.clone(),
        acc: v2(&f.acc),
        drho: f1(&f.drho),
        xsph: v2(&f.xsph),
        mu_max: f1(&f.mu_max),
        wall_rho: w.map_or(Vec::new(), |w| f1(&w.rho)),
        wall_drho: w.map_or(Vec::new(), |w| f1(&w.drho)),
        time_secs: s.time_secs().to_bits(),
        steps: s.steps(),
        last_cfl: s.last_cfl().map(|c| c.dt.to_bits()),
    }
}

/// Which fields of `after` differ from `before` (for the failure message).
fn differing(before: &Bits, after: &Bits) -> Vec<&'static str> {
    let mut d = Vec::new();
    macro_rules! cmp {
        ($($f:ident),*) => { $( if before.$f != after.$f { d.push(stringify!($f)); } )* };
    }
    cmp!(pos, vel, rho, mass, id, acc, drho, xsph, mu_max, wall_rho, wall_drho, time_secs, steps, last_cfl);
    d
}

/// Notes in `failures` what the failed step changed (every case runs; the test fails
/// at the end naming them all).
fn check_unchanged(what: &str, before: &Bits, s: &Solver, failures: &mut Vec<String>) {
    let d = differing(before, &bits(s));
    if !d.is_empty() {
        failures.push(format!("{what}: the failed step changed {d:?}"));
    }
}

#[test]
fn a_non_finite_mass_fails_the_step_and_leaves_the_state_before_it() {
    let mut failures = Vec::new();
    for &(name, sets) in SCENES {
        for &integrator in INTEGRATORS {
            let what = format!("{name} {sets:?} {integrator}");
            let mut s = solver(name, sets, integrator);
            for _ in 0..5 {
                s.step(None).unwrap_or_else(|e| panic!("{what}: {e}"));
            }
            // A NaN mass: the next evaluation's density (eq 25 or eq 8) and forces are
            // NaN around it. (A NaN density would be overwritten in summation mode.)
            let mid = s.fluid.len() / 2;
            s.fluid.mass[mid] = f32::NAN;
            let before = bits(&s);
            let err = s.step(None).expect_err(&what);
            assert!(matches!(err, SimError::NonFinite { step: 5, .. }), "{what}: {err}");
            check_unchanged(&what, &before, &s, &mut failures);
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn a_first_step_that_fails_leaves_the_initial_state_in_its_order() {
    // The first step evaluates (and so bins, reordering every array) before it can
    // pick dt; a failure there must still leave the arrays in generation order.
    let mut failures = Vec::new();
    for &(name, sets) in SCENES {
        for &integrator in INTEGRATORS {
            let what = format!("{name} {sets:?} {integrator}");
            let mut s = solver(name, sets, integrator);
            let mid = s.fluid.len() / 2;
            s.fluid.mass[mid] = f32::NAN;
            let before = bits(&s);
            let err = s.step(None).expect_err(&what);
            assert!(matches!(err, SimError::NonFinite { step: 0, .. }), "{what}: {err}");
            check_unchanged(&what, &before, &s, &mut failures);
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn a_step_far_above_the_cfl_limit_fails_and_the_run_goes_on_as_if_it_had_not() {
    let mut failures = Vec::new();
    for &(name, sets) in SCENES {
        for &integrator in INTEGRATORS {
            let what = format!("{name} {sets:?} {integrator}");
            let mut s = solver(name, sets, integrator);
            let mut twin = solver(name, sets, integrator);
            for _ in 0..10 {
                s.step(None).unwrap_or_else(|e| panic!("{what}: {e}"));
                twin.step(None).unwrap();
            }
            // A fixed dt 1000x the CFL step and a tight density guard: the density
            // moves past the guard inside the step (or the flow escapes).
            let saved = s.params.clone();
            let cfl = s.last_cfl().unwrap().dt;
            s.params.time_step = TimeStepMode::Fixed;
            s.params.fixed_dt = Some(1000.0 * cfl);
            s.params.max_density_error = 1e-3;
            let before = bits(&s);
            let err = s.step(None).expect_err(&what);
            assert!(
                matches!(
                    err,
                    SimError::DensityOutOfBounds { step: 10, .. }
                        | SimError::Escaped { step: 10, .. }
                        | SimError::NonFinite { step: 10, .. }
                ),
                "{what}: {err}"
            );
            check_unchanged(&what, &before, &s, &mut failures);
            // Back to the scene's parameters: the run goes on as the twin's does.
            s.params = saved;
            for _ in 0..5 {
                let b = twin.step(None).unwrap();
                match s.step(None) {
                    Ok(a) if a.dt_secs.to_bits() == b.dt_secs.to_bits() => {}
                    other => {
                        failures.push(format!("{what}: after the failed step, {other:?} where the twin took {b:?}"));
                        break;
                    }
                }
            }
            let d = differing(&bits(&twin), &bits(&s));
            if !d.is_empty() {
                failures.push(format!("{what}: 5 steps after the failed step, {d:?} differ from a run that never failed"));
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
