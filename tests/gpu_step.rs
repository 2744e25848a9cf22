//! The GPU time step (`shaders/time_step.wgsl`) against the CPU's `cfl_limit`, and
//! the GPU integration (`shaders/integrate.wgsl`, both integrators, and the dynamic
//! walls' kicks of `shaders/dynamic_walls.wgsl`) against `integrate::kick`,
//! `integrate::drift` and `DynamicWalls::kick_density`, on the same arrays, on a real
//! adapter (lavapipe where present; skipped with a printed reason where no adapter
//! exists, failing instead under `SPHLAB_REQUIRE_GPU=1`).
//!
//! Tolerances: the reduction is a max (exact in any order), so max |acc|^2 and max mu
//! match exactly; dt is computed in f32 on the GPU and in f64 on the CPU (relative
//! 1e-5). The integration is the same f32 operations, which a GPU compiler may fuse
//! into multiply-adds: within 1e-6 of the field's largest magnitude.

#![cfg(feature = "gpu")]

use bytemuck::Zeroable;
use glam::Vec2;
use sphlab::gpu::dynamic_walls::{DynamicWallBindings, GpuDynamicWalls, GpuWallParticle, WallPass};
use sphlab::gpu::integrate::{GpuIntegrate, KickDriftBindings, LeapfrogDensityBindings, LeapfrogKickBindings, LeapfrogKickDriftBindings};
use sphlab::gpu::params::DENSITY_SUMMATION;
use sphlab::gpu::time_step::{GpuStep, GpuTimeStep, TimeStepBindings, LIMIT_ACOUSTIC, LIMIT_FORCE, NO_INDEX};
use sphlab::gpu::Recorder;
use sphlab::gpu::{gpu_for_tests, GpuContext, GpuSimParams, GpuVec, Uniform};
use sphlab::scene;
use sphlab::sim::time_step::{cfl_limit, density_error, guard_scan, DtLimit};
use sphlab::sim::{integrate, Eval, Solver};

fn dam_break_after(steps: usize) -> Solver {
    let scene = scene::load("dam-break", &["xsph.eps=0.5".to_string()]).expect("scene");
    let mut solver = Solver::new(&scene).expect("solver");
    for _ in 0..steps {
        solver.step(None).expect("step");
    }
    solver.eval(Eval::Plain);
    solver
}

fn v2(v: &[Vec2]) -> Vec<[f32; 2]> {
    v.iter().map(|a| a.to_array()).collect()
}

/// Runs sph.time_step_reduce and sph.time_step on the arrays (velocities zero in pos_vel).
fn gpu_step(ctx: &GpuContext, params: &GpuSimParams, acc: &[Vec2], drho: &[f32], mu_max: &[f32], rho: &[f32], pos: &[Vec2]) -> GpuStep {
    let uniform = Uniform::new(ctx, "sph.params", params);
    let pos_vel: Vec<[f32; 4]> = pos.iter().map(|p| [p.x, p.y, 0.0, 0.0]).collect();
    let pos_vel = GpuVec::from_slice(ctx, "pos_vel", &pos_vel).unwrap();
    let acc = GpuVec::from_slice(ctx, "acc", &v2(acc)).unwrap();
    let drho = GpuVec::from_slice(ctx, "drho", drho).unwrap();
    let mu_max = GpuVec::from_slice(ctx, "mu_max", mu_max).unwrap();
    let rho = GpuVec::from_slice(ctx, "rho", rho).unwrap();
    let step = GpuVec::<GpuStep>::zeroed(ctx, "step", 1).unwrap();
    let ts = GpuTimeStep::new(ctx).expect("time-step pipelines");
    let group = ts
        .bind(
            ctx,
            &uniform,
            TimeStepBindings {
                acc: &acc,
                drho: &drho,
                mu_max: &mu_max,
                rho: &rho,
                pos_vel: &pos_vel,
                step: &step,
                // The step's end is not recorded here.
                end: None,
            },
        )
        .unwrap();
    let mut rec = Recorder::new(ctx, "test");
    ts.record_reduction(&mut rec, &group);
    ts.record(&mut rec, &group, false);
    let submission = ctx.queue.submit([rec.finish()]);
    ctx.wait(Some(submission)).unwrap();
    step.read_to_vec(ctx).unwrap()[0]
}

fn assert_rel(what: &str, field: &str, cpu: f64, gpu: f64, tol: f64) {
    let rel = (cpu - gpu).abs() / cpu.abs().max(f64::MIN_POSITIVE);
    assert!(rel <= tol, "{what}: pass sph.time_step: {field} CPU {cpu:e}, GPU {gpu:e} (relative {rel:e} > {tol:e})");
    println!("{what}: sph.time_step {field}: CPU {cpu:e}, GPU {gpu:e}, relative diff {rel:e}");
}

/// `hcc`: (h, c0, courant) as `cfl_limit` takes them. Also checks the blow-up guard
/// against the CPU's `guard_scan` on `pos` and `rho` with the params' bound and region.
#[allow(clippy::too_many_arguments)]
fn check_step(
    what: &str,
    ctx: &GpuContext,
    params: &GpuSimParams,
    hcc: (f32, f32, f32),
    acc: &[Vec2],
    drho: &[f32],
    mu: &[f32],
    rho: &[f32],
    pos: &[Vec2],
) {
    let (h, c0, courant) = hcc;
    let cpu = cfl_limit(acc, drho, mu, h, c0, courant);
    let gpu = gpu_step(ctx, params, acc, drho, mu, rho, pos);
    let rho0 = params.rest_density;
    let floor = params.guard_floor_density;
    let region = (Vec2::from_array(params.region_min), Vec2::from_array(params.region_max));
    let guard = guard_scan(pos, rho, rho0, floor, params.max_density_error, region);
    let max_rho_err = guard.max_density_error;
    assert!(
        (gpu.max_density_error - max_rho_err).abs() <= 1e-6 * max_rho_err.max(1e-6),
        "{what}: pass sph.time_step: max density error CPU {max_rho_err}, GPU {}",
        gpu.max_density_error
    );
    assert_eq!(gpu.over_bound, guard.over_bound.map_or(NO_INDEX, |i| i as u32), "{what}: pass sph.time_step: first over-bound particle");
    if let Some(i) = guard.over_bound {
        let e = density_error(rho[i], rho0, floor);
        assert!(
            (gpu.over_bound_error - e).abs() <= 1e-6 * e.max(1e-6),
            "{what}: pass sph.time_step: density error of the over-bound particle {i}: CPU {e}, GPU {}",
            gpu.over_bound_error
        );
    }
    assert_eq!(gpu.escaped as usize, guard.escaped, "{what}: pass sph.time_step: escaped count");
    assert_eq!(gpu.first_escaped, guard.first_escaped.map_or(NO_INDEX, |i| i as u32), "{what}: pass sph.time_step: first escaped");
    let max_acc2 = acc.iter().fold(0.0f32, |m, a| m.max(a.length_squared()));
    let max_mu = mu.iter().fold(0.0f32, |m, v| m.max(*v));
    assert_eq!(gpu.max_acc2, max_acc2, "{what}: pass sph.time_step: max |acc|^2");
    assert_eq!(gpu.max_mu, max_mu, "{what}: pass sph.time_step: max mu_max");
    assert_eq!(gpu.non_finite, cpu.non_finite.map_or(NO_INDEX, |i| i as u32), "{what}: pass sph.time_step: non-finite index");
    if cpu.non_finite.is_none() {
        assert_rel(what, "cfl dt", cpu.dt, gpu.cfl_dt as f64, 1e-5);
        let limit = match cpu.limit {
            DtLimit::Force => LIMIT_FORCE,
            DtLimit::Acoustic => LIMIT_ACOUSTIC,
        };
        assert_eq!(gpu.limit, limit, "{what}: pass sph.time_step: limit");
        if params.dt > 0.0 {
            assert_eq!(gpu.dt, params.dt, "{what}: pass sph.time_step: the fixed dt");
        } else {
            assert_eq!(gpu.dt, gpu.cfl_dt, "{what}: pass sph.time_step: adaptive dt");
        }
    }
}

#[test]
fn dam_break_time_step_matches_cfl_limit() {
    let Some(ctx) = gpu_for_tests() else { return };
    let solver = dam_break_after(300);
    let (f, p) = (&solver.fluid, &solver.params);
    assert!(f.len() > 4 * 256, "{} particles: fewer than a few workgroups", f.len());
    let mut params = GpuSimParams::from_params(p, solver.grid(), f.len() as u32);
    params.dt = 0.0;
    check_step("dam-break", &ctx, &params, (p.h, p.eos.c0, p.courant), &f.acc, &f.drho, &f.mu_max, &f.rho, &f.pos);
    // A fixed step is passed through, the CFL values still computed.
    params.dt = 1.25e-5;
    check_step("dam-break fixed dt", &ctx, &params, (p.h, p.eos.c0, p.courant), &f.acc, &f.drho, &f.mu_max, &f.rho, &f.pos);
    // Non-finite derivatives: the first bad particle is reported, whichever array.
    params.dt = 0.0;
    let (mut acc, mut drho, mut mu) = (f.acc.clone(), f.drho.clone(), f.mu_max.clone());
    let n = f.len();
    drho[n - 3] = f32::INFINITY;
    mu[n / 2] = f32::NAN;
    check_step("dam-break NaN mu", &ctx, &params, (p.h, p.eos.c0, p.courant), &acc, &drho, &mu, &f.rho, &f.pos);
    acc[777] = Vec2::new(f32::NAN, 0.0);
    check_step("dam-break NaN acc", &ctx, &params, (p.h, p.eos.c0, p.courant), &acc, &drho, &mu, &f.rho, &f.pos);
    // The guard: densities past the bound (compressed and, outside summation mode,
    // expanded), particles out of the region (one NaN), the first of each reported.
    let hcc = (p.h, p.eos.c0, p.courant);
    let (mut rho, mut pos) = (f.rho.clone(), f.pos.clone());
    let rho0 = params.rest_density;
    rho[n - 5] = rho0 * (1.0 + 2.0 * params.max_density_error);
    rho[901] = rho0 * (1.0 - 1.5 * params.max_density_error);
    pos[n - 2] = Vec2::new(params.region_max[0] + 1.0, pos[n - 2].y);
    pos[1300] = Vec2::new(f32::NAN, 0.0);
    pos[600] = Vec2::new(pos[600].x, params.region_min[1] - 0.5);
    check_step("dam-break guard", &ctx, &params, hcc, &f.acc, &f.drho, &f.mu_max, &rho, &pos);
    // Summation mode guards compression only: the expanded particle 901 passes.
    let mut summation = params;
    summation.density_mode = DENSITY_SUMMATION;
    summation.guard_floor_density = rho0;
    check_step("dam-break guard, summation", &ctx, &summation, hcc, &f.acc, &f.drho, &f.mu_max, &rho, &pos);
    // Under a pressure floor the guard reads a density below the floor's as the
    // floor's: 901 (1.5 bounds below rho0) reads half a bound and passes.
    let mut floored = params;
    floored.guard_floor_density = rho0 * (1.0 - 0.5 * params.max_density_error);
    check_step("dam-break guard, pressure floor", &ctx, &floored, hcc, &f.acc, &f.drho, &f.mu_max, &rho, &pos);
    // A bound above every error: nothing over it.
    let mut loose = params;
    loose.max_density_error = 10.0;
    check_step("dam-break guard, loose bound", &ctx, &loose, hcc, &f.acc, &f.drho, &f.mu_max, &rho, &f.pos);
}

#[test]
fn large_time_step_reduction_matches_cfl_limit() {
    // More workgroups (1172) than the finishing workgroup has threads (256), at two
    // acceleration scales.
    let Some(ctx) = gpu_for_tests() else { return };
    let solver = dam_break_after(0);
    let n = 300_001usize;
    let mut params = GpuSimParams::from_params(&solver.params, solver.grid(), n as u32);
    params.dt = 0.0;
    let (h, c0, courant) = (solver.params.h, solver.params.eos.c0, solver.params.courant);
    for scale in [1.0f32, 1e6] {
        let acc: Vec<Vec2> =
            (0..n).map(|i| Vec2::new((i as f32 * 0.37).sin(), (i as f32 * 0.11).cos()) * scale * (1 + i % 1013) as f32).collect();
        let drho: Vec<f32> = (0..n).map(|i| (i as f32).cos()).collect();
        let mu: Vec<f32> = (0..n).map(|i| ((i * 7919) % 100_003) as f32 * 1e-4).collect();
        let rho: Vec<f32> = (0..n).map(|i| params.rest_density * (1.0 + 0.02 * (i as f32 * 0.013).sin())).collect();
        // Inside the region, but for every 50 001st particle (the count sums across
        // workgroups).
        let (lo, hi) = (Vec2::from_array(params.region_min), Vec2::from_array(params.region_max));
        let pos: Vec<Vec2> =
            (0..n).map(|i| if i % 50_001 == 7 { hi + Vec2::splat(1.0) } else { lo + (hi - lo) * ((i % 97) as f32 / 97.0) }).collect();
        check_step(&format!("synthetic x{scale:e}"), &ctx, &params, (h, c0, courant), &acc, &drho, &mu, &rho, &pos);
    }
}

fn compare(what: &str, pass: &str, field: &str, cpu: &[f32], gpu: &[f32], rel_tol: f32) {
    assert_eq!(cpu.len(), gpu.len(), "{what}: {field} lengths");
    let scale = cpu.iter().fold(0.0f32, |m, v| m.max(v.abs()));
    let tol = rel_tol * scale + f32::MIN_POSITIVE;
    let mut worst = 0.0f32;
    for (i, (c, g)) in cpu.iter().zip(gpu).enumerate() {
        let d = (c - g).abs();
        assert!(d <= tol, "{what}: pass {pass} differs first at particle {i}: {field} CPU {c}, GPU {g} (|diff| {d:e} > {tol:e})");
        worst = worst.max(d);
    }
    println!("{what}: {pass} {field}: max |diff| {worst:e} = {:e} of max |{field}| {scale:e}", worst / scale.max(f32::MIN_POSITIVE));
}

#[test]
fn dam_break_integrate_matches_kick_and_drift() {
    let Some(ctx) = gpu_for_tests() else { return };
    let solver = dam_break_after(300);
    let (f, p) = (&solver.fluid, &solver.params);
    let n = f.len();
    assert_eq!(f.xsph.len(), n, "XSPH is on");
    let mut params = GpuSimParams::from_params(p, solver.grid(), n as u32);
    params.dt = 0.0;
    let uniform = Uniform::new(&ctx, "sph.params", &params);
    let pos_vel: Vec<[f32; 4]> = f.pos.iter().zip(&f.vel).map(|(p, v)| [p.x, p.y, v.x, v.y]).collect();
    let pos_vel = GpuVec::from_slice(&ctx, "pos_vel", &pos_vel).unwrap();
    let acc = GpuVec::from_slice(&ctx, "acc", &v2(&f.acc)).unwrap();
    let xsph = GpuVec::from_slice(&ctx, "xsph", &v2(&f.xsph)).unwrap();
    let rho = GpuVec::from_slice(&ctx, "rho", &f.rho).unwrap();
    let drho = GpuVec::from_slice(&ctx, "drho", &f.drho).unwrap();
    let mu_max = GpuVec::from_slice(&ctx, "mu_max", &f.mu_max).unwrap();
    let step = GpuVec::<GpuStep>::zeroed(&ctx, "step", 1).unwrap();
    let ts = GpuTimeStep::new(&ctx).expect("time-step pipelines");
    let integ = GpuIntegrate::new(&ctx).expect("integrate pipelines");
    let tgroup = ts
        .bind(
            &ctx,
            &uniform,
            TimeStepBindings {
                acc: &acc,
                drho: &drho,
                mu_max: &mu_max,
                rho: &rho,
                pos_vel: &pos_vel,
                step: &step,
                // The step's end is not recorded here.
                end: None,
            },
        )
        .unwrap();
    // The kick and drift read the packed pos_vel and write the state's pos and vel.
    let gpos = GpuVec::<[f32; 2]>::zeroed(&ctx, "pos", f.pos.len()).unwrap();
    let gvel = GpuVec::<[f32; 2]>::zeroed(&ctx, "vel", f.pos.len()).unwrap();
    let kgroup = integ.bind_kick_drift(
        &ctx,
        &uniform,
        KickDriftBindings { step: &step, pos_vel: &pos_vel, pos: &gpos, vel: &gvel, acc: &acc, xsph: Some(&xsph), drift_seen: None },
    );
    let mut rec = Recorder::new(&ctx, "test");
    ts.record_reduction(&mut rec, &tgroup);
    ts.record(&mut rec, &tgroup, false);
    integ.record(&mut rec, &kgroup);
    let submission = ctx.queue.submit([rec.finish()]);
    ctx.wait(Some(submission)).unwrap();
    let gstep = step.read_to_vec(&ctx).unwrap()[0];
    let cpu_cfl = cfl_limit(&f.acc, &f.drho, &f.mu_max, p.h, p.eos.c0, p.courant);
    assert_rel("dam-break integrate", "dt", cpu_cfl.dt, gstep.dt as f64, 1e-5);
    // The CPU step with the GPU's very dt.
    let dt = gstep.dt;
    // (The kick's density advance is the density pass's on the GPU: tests/gpu_passes.rs.)
    let (mut pos, mut vel, mut rho_cpu) = (f.pos.clone(), f.vel.clone(), f.rho.clone());
    integrate::kick(&mut vel, &mut rho_cpu, &f.acc, &f.drho, dt);
    integrate::drift(&mut pos, &vel, &f.xsph, dt);
    let (pos_gpu, vel_gpu) = (gpos.read_to_vec(&ctx).unwrap(), gvel.read_to_vec(&ctx).unwrap());
    let what = "dam-break integrate";
    for (c, field) in [(0, "pos.x"), (1, "pos.y")] {
        compare(what, "sph.integrate", field, &pos.iter().map(|p| p[c]).collect::<Vec<_>>(), &col(&pos_gpu, c), 1e-6);
    }
    for (c, field) in [(0, "vel.x"), (1, "vel.y")] {
        compare(what, "sph.integrate", field, &vel.iter().map(|v| v[c]).collect::<Vec<_>>(), &col(&vel_gpu, c), 1e-6);
    }
    // The step moved something: not a trivial comparison.
    assert!(pos.iter().zip(&f.pos).any(|(a, b)| a != b), "{what}: the CPU drift moved nothing");
}

fn col(v: &[[f32; 2]], c: usize) -> Vec<f32> {
    v.iter().map(|a| a[c]).collect()
}

fn col_cpu(v: &[Vec2], c: usize) -> Vec<f32> {
    v.iter().map(|a| a[c]).collect()
}

#[test]
fn leapfrog_kicks_match_kick_and_drift() {
    // The leapfrog's passes on a dam-break state with XSPH, as `Solver::step` runs
    // them: the first half kick and drift with the stored derivatives, the second half
    // kick with new ones; and a step not taken (dt = 0), which restores the stored
    // derivatives from their sorted copies.
    let Some(ctx) = gpu_for_tests() else { return };
    let solver = dam_break_after(300);
    let (f, p) = (&solver.fluid, &solver.params);
    let n = f.len();
    assert_eq!(f.xsph.len(), n, "XSPH is on");
    let params = GpuSimParams::from_params(p, solver.grid(), n as u32);
    let uniform = Uniform::new(&ctx, "sph.params", &params);
    let dt = cfl_limit(&f.acc, &f.drho, &f.mu_max, p.h, p.eos.c0, p.courant).dt as f32;
    let integ = GpuIntegrate::new(&ctx).expect("integrate pipelines");
    // "New" derivatives for the second kick: the stored ones, changed.
    let acc_new: Vec<Vec2> = f.acc.iter().enumerate().map(|(i, a)| *a * 0.9 + Vec2::new(0.01 * (i % 7) as f32, -0.02)).collect();
    let drho_new: Vec<f32> = f.drho.iter().map(|d| 1.1 * d - 0.5).collect();
    let xsph_new: Vec<Vec2> = f.xsph.iter().map(|c| *c * 0.8).collect();
    for with_xsph in [true, false] {
        for taken in [true, false] {
            let what = format!("leapfrog kicks (xsph {with_xsph}, step {})", if taken { "taken" } else { "not taken" });
            let step_dt = if taken { dt } else { 0.0 };
            let step = GpuVec::from_slice(&ctx, "step", &[GpuStep { dt: step_dt, ..GpuStep::zeroed() }]).unwrap();
            let pos = GpuVec::from_slice(&ctx, "pos", &v2(&f.pos)).unwrap();
            let vel = GpuVec::from_slice(&ctx, "vel", &v2(&f.vel)).unwrap();
            let rho = GpuVec::from_slice(&ctx, "rho", &f.rho).unwrap();
            let acc = GpuVec::from_slice(&ctx, "acc", &v2(&f.acc)).unwrap();
            let drho = GpuVec::from_slice(&ctx, "drho", &f.drho).unwrap();
            let xsph = GpuVec::from_slice(&ctx, "xsph", &v2(&f.xsph)).unwrap();
            let first = integ.bind_leapfrog_kick_drift(
                &ctx,
                &uniform,
                LeapfrogKickDriftBindings {
                    step: &step,
                    pos: &pos,
                    vel: &vel,
                    rho: &rho,
                    acc: &acc,
                    drho: &drho,
                    xsph: with_xsph.then_some(&xsph),
                },
            );
            // The first kick, on the CPU.
            let (mut pos_c, mut vel_c, mut rho_c) = (f.pos.clone(), f.vel.clone(), f.rho.clone());
            integrate::kick(&mut vel_c, &mut rho_c, &f.acc, &f.drho, 0.5 * step_dt);
            integrate::drift(&mut pos_c, &vel_c, if with_xsph { &f.xsph } else { &[] }, step_dt);
            let mut rec = Recorder::new(&ctx, "test");
            integ.record(&mut rec, &first);
            ctx.wait(Some(ctx.queue.submit([rec.finish()]))).unwrap();
            let pass = "sph.leapfrog_kick_drift";
            for (c, xy) in [(0, "x"), (1, "y")] {
                compare(&what, pass, &format!("pos.{xy}"), &col_cpu(&pos_c, c), &col(&pos.read_to_vec(&ctx).unwrap(), c), 1e-6);
                compare(&what, pass, &format!("vel.{xy}"), &col_cpu(&vel_c, c), &col(&vel.read_to_vec(&ctx).unwrap(), c), 1e-6);
            }
            compare(&what, pass, "rho", &rho_c, &rho.read_to_vec(&ctx).unwrap(), 1e-6);
            if taken {
                assert!(pos_c.iter().zip(&f.pos).any(|(a, b)| a != b), "{what}: the CPU drift moved nothing");
            }
            // The second kick, from the half-kicked (sorted) arrays into fresh state
            // arrays, with the new derivatives; the stored ones as their sorted copies.
            let vel_sorted = GpuVec::from_slice(&ctx, "vel_sorted", &v2(&vel_c)).unwrap();
            let rho_sorted = GpuVec::from_slice(&ctx, "rho_sorted", &rho_c).unwrap();
            let vel_out = GpuVec::<[f32; 2]>::zeroed(&ctx, "vel_out", n).unwrap();
            let rho_out = GpuVec::<f32>::zeroed(&ctx, "rho_out", n).unwrap();
            let acc_n = GpuVec::from_slice(&ctx, "acc_new", &v2(&acc_new)).unwrap();
            let drho_n = GpuVec::from_slice(&ctx, "drho_new", &drho_new).unwrap();
            let xsph_n = GpuVec::from_slice(&ctx, "xsph_new", &v2(&xsph_new)).unwrap();
            let kick = integ.bind_leapfrog_kick(
                &ctx,
                &uniform,
                LeapfrogKickBindings {
                    step: &step,
                    vel_sorted: &vel_sorted,
                    vel: &vel_out,
                    acc: &acc_n,
                    acc_sorted: &acc,
                    xsph: with_xsph.then_some((&xsph_n, &xsph)),
                },
            );
            let kick_density = integ.bind_leapfrog_kick_density(
                &ctx,
                &uniform,
                LeapfrogDensityBindings { step: &step, rho_sorted: &rho_sorted, rho: &rho_out, drho: &drho_n, drho_sorted: &drho },
            );
            let mut rec = Recorder::new(&ctx, "test");
            integ.record(&mut rec, &kick);
            integ.record(&mut rec, &kick_density);
            ctx.wait(Some(ctx.queue.submit([rec.finish()]))).unwrap();
            let (mut vel2, mut rho2) = (vel_c.clone(), rho_c.clone());
            integrate::kick(&mut vel2, &mut rho2, &acc_new, &drho_new, 0.5 * step_dt);
            for (c, xy) in [(0, "x"), (1, "y")] {
                let gpu_vel = col(&vel_out.read_to_vec(&ctx).unwrap(), c);
                compare(&what, "sph.leapfrog_kick", &format!("vel.{xy}"), &col_cpu(&vel2, c), &gpu_vel, 1e-6);
            }
            compare(&what, "sph.leapfrog_kick_density", "rho", &rho2, &rho_out.read_to_vec(&ctx).unwrap(), 1e-6);
            // A step taken keeps the new derivatives; one not taken restores the stored.
            let (acc_kept, drho_kept, xsph_kept) = if taken { (&acc_new, &drho_new, &xsph_new) } else { (&f.acc, &f.drho, &f.xsph) };
            let xsph_kept = if with_xsph { xsph_kept } else { &xsph_new };
            assert!(acc_n.read_to_vec(&ctx).unwrap() == v2(acc_kept), "{what}: pass sph.leapfrog_kick: the acceleration kept");
            assert!(drho_n.read_to_vec(&ctx).unwrap() == *drho_kept, "{what}: pass sph.leapfrog_kick_density: the density rate kept");
            assert!(xsph_n.read_to_vec(&ctx).unwrap() == v2(xsph_kept), "{what}: pass sph.leapfrog_kick: the XSPH correction kept");
        }
    }
}

#[test]
fn dynamic_wall_kicks_match_kick_density() {
    // The walls' leapfrog half kicks (`DynamicWalls::kick_density`) on a hydrostatic
    // state, and a step not taken restoring drho_w from the predictor's copy.
    let Some(ctx) = gpu_for_tests() else { return };
    let scene = scene::load("hydrostatic", &[]).expect("scene");
    let mut solver = Solver::new(&scene).expect("solver");
    for _ in 0..100 {
        solver.step(None).expect("step");
    }
    solver.eval(Eval::Plain);
    let w = solver.dynamic_walls.as_ref().expect("dynamic walls");
    assert!(w.drho.iter().any(|&d| d != 0.0), "the wall drho is all zero: a trivial state");
    let n = solver.fluid.len();
    let params = GpuSimParams::from_params(&solver.params, solver.grid(), n as u32);
    let uniform = Uniform::new(&ctx, "sph.params", &params);
    let dt = 2e-4f32;
    let passes = GpuDynamicWalls::new(&ctx).expect("wall pipelines");
    let prev: Vec<f32> = w.drho.iter().map(|d| 0.5 * d + 1.0).collect();
    for taken in [true, false] {
        let what = format!("wall kicks (step {})", if taken { "taken" } else { "not taken" });
        let step_dt = if taken { dt } else { 0.0 };
        let particles: Vec<GpuWallParticle> = GpuWallParticle::all(w);
        let walls = GpuVec::from_slice(&ctx, "walls", &particles).unwrap();
        let drho = GpuVec::from_slice(&ctx, "walls.drho", &w.drho).unwrap();
        let drho_prev = GpuVec::from_slice(&ctx, "walls.drho_prev", &prev).unwrap();
        let props = GpuVec::<[f32; 4]>::zeroed(&ctx, "walls.props", w.len()).unwrap();
        let wall_cells = GpuVec::from_slice(&ctx, "walls.cell_start", &w.grid.cell_start).unwrap();
        let cells = GpuVec::from_slice(&ctx, "cell_start", &solver.grid().cell_start).unwrap();
        let pos_vel = GpuVec::<[f32; 4]>::zeroed(&ctx, "pos_vel", n).unwrap();
        let mass = GpuVec::from_slice(&ctx, "mass", &solver.fluid.mass).unwrap();
        let step = GpuVec::from_slice(&ctx, "step", &[GpuStep { dt: step_dt, ..GpuStep::zeroed() }]).unwrap();
        let group = passes.bind(
            &ctx,
            &uniform,
            DynamicWallBindings {
                walls: &walls,
                wall_cell_start: &wall_cells,
                drho: &drho,
                drho_prev: &drho_prev,
                props: &props,
                pos_vel: &pos_vel,
                mass: &mass,
                cell_start: &cells,
                step: &step,
                mdbc: None,
                drift: None,
            },
        );
        // First kick, then the second with the same drho (taken), or the restore.
        let mut rec = Recorder::new(&ctx, "test");
        passes.record(&mut rec, &group, WallPass::HalfKick);
        passes.record(&mut rec, &group, WallPass::LeapfrogKick);
        ctx.wait(Some(ctx.queue.submit([rec.finish()]))).unwrap();
        let mut cpu = w.clone();
        cpu.kick_density(0.5 * step_dt);
        if taken {
            cpu.kick_density(0.5 * step_dt);
        }
        let g_rho: Vec<f32> = walls.read_to_vec(&ctx).unwrap().into_iter().map(|p| p.rho).collect();
        compare(&what, "sph.wall_half_kick + sph.wall_leapfrog_kick", "wall rho", &cpu.rho, &g_rho, 1e-6);
        let kept = if taken { &w.drho } else { &prev };
        assert!(drho.read_to_vec(&ctx).unwrap() == *kept, "{what}: pass sph.wall_leapfrog_kick: the wall drho kept");
        if taken {
            assert!(cpu.rho != w.rho, "{what}: the kicks changed nothing");
        }
    }
}

/// What one GPU step adds to a batch, counted from a recording (the figure
/// `sphlab bench` reports as `dispatches_per_step`): pinned, so a fusion or a new pass
/// shows here. The symplectic Euler step: one single-thread pass between steps
/// (commit and begin), the sort (bin count, three scan dispatches in one compute pass,
/// scatter), the in-cell
/// sort moving the state into the packed arrays, the walls' density rate with their
/// advance and EOS, the fluid's density rate with its advance and EOS, the forces,
/// the fold of the step check's partials the force pass wrote (with
/// the step's end), the integration; in one compute pass where the step's buffer
/// operations allow.
#[test]
fn a_dam_break_step_records_the_counted_dispatches() {
    let Some(ctx) = gpu_for_tests() else { return };
    for (sets, dispatches, passes) in [
        // Dynamic walls, Fourtakas diffusion and the Riemann solver without XSPH (the
        // default): the wall density pass and its reduction come on top of the fluid's;
        // the Riemann terms ride in the density and force passes.
        // A step's dispatches share one compute pass: its buffer operations (the clear
        // of the cell counts, the copies of the density and mass the forces saw) sit
        // together between two steps (`Recorder`).
        (vec!["dx=1.0".to_string()], 12, 1),
        // The same with XSPH: its sums ride in the force pass.
        (vec!["dx=1.0".to_string(), "xsph.eps=0.5".to_string()], 12, 1),
        // The seed's method: Lennard-Jones walls, no diffusion.
        (sphlab::scene::presets::with_preset("dam-break", Some("seed"), &["dx=1.0".to_string()]).expect("preset"), 11, 1),
        // The leapfrog (its predictor's pack and density, both kicks, the walls' too).
        (vec!["dx=1.0".to_string(), "time.integrator=leapfrog".to_string()], 25, 1),
    ] {
        let scene = scene::load("dam-break", &sets).expect("scene");
        let gpu = sphlab::gpu::solver::GpuSolver::new(&ctx, &Solver::new(&scene).expect("solver")).expect("gpu");
        let c = gpu.recorded_per_step(&ctx);
        println!("{sets:?}: {} dispatches in {} compute passes", c.dispatches, c.compute_passes);
        assert_eq!((c.dispatches, c.compute_passes), (dispatches, passes), "{sets:?}");
    }
}

/// The bytes a step binds (`bytes_per_particle_step` of `sphlab bench`), counted from
/// the same recording: each dispatch's bound buffers. A pass taken out takes its
/// bytes with it.
#[test]
fn a_steps_bound_bytes_are_counted_per_dispatch() {
    let Some(ctx) = gpu_for_tests() else { return };
    let count = |sets: &[&str]| {
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        let scene = scene::load("dam-break", &sets).expect("scene");
        let solver = Solver::new(&scene).expect("solver");
        let n = solver.num_fluid();
        let gpu = sphlab::gpu::solver::GpuSolver::new(&ctx, &solver).expect("gpu");
        let c = gpu.recorded_per_step(&ctx);
        (c.bytes_bound as f64 / n as f64, c.dispatches)
    };
    let (with_xsph, d_with) = count(&["dx=0.25", "xsph.eps=0.5"]);
    let (without, d_without) = count(&["dx=0.25", "xsph.eps=0.0"]);
    println!("bytes bound per particle and step: {with_xsph:.0} with XSPH ({d_with} dispatches), {without:.0} without ({d_without})");
    assert_eq!(d_with, d_without, "XSPH rides in the force pass");
    // XSPH adds its correction to what the integrator binds (8 B per particle, less
    // the one-element placeholder bound without it).
    assert!(with_xsph - without >= 7.9, "{with_xsph} against {without}");
    // Every step's passes bind at least the state's arrays once: 152 B per particle.
    assert!(without >= sphlab::gpu::solver::BYTES_PER_PARTICLE as f64, "{without} bytes per particle");
}
