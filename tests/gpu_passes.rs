//! The GPU density, force and XSPH passes (`shaders/density_rate.wgsl`,
//! `shaders/forces.wgsl`, `shaders/xsph.wgsl`)
//! against the CPU's `Solver::eval` from the same particle state, particle by particle,
//! on a real adapter (lavapipe where present; skipped with a printed reason where no
//! adapter exists, failing instead under `SPHLAB_REQUIRE_GPU=1`).
//!
//! The state is the solver's after an eval: already sorted by cell, with the CPU grid's
//! `cell_start` for it. The GPU recomputes from the same pos, vel, rho and mass.
//!
//! Tolerance: the pair terms are the same f32 expressions, but the sums run in a
//! different order (the CPU's four-lane loops add lane sums at the end; the GPU one
//! pair at a time in cell order), and the GPU may fuse multiply-adds and use its own
//! sqrt/exp roundings. Each field's difference must stay within `REL_TOL` of that
//! field's largest magnitude over all particles (the terms of a sum are of the order
//! of the largest sums, so the rounding of a reordered sum scales with them, not with
//! the possibly cancelled value of one particle).

#![cfg(feature = "gpu")]

use glam::Vec2;
use sphlab::gpu::density_rate::{DensityRateBindings, GpuDensityRate};
use sphlab::gpu::forces::{ForcesBindings, GpuForces, WallBindings};
use sphlab::gpu::xsph::{GpuXsph, XsphBindings};
use sphlab::gpu::{gpu_for_tests, GpuContext, GpuSimParams, GpuVec, Uniform};
use sphlab::scene::{self, DensityMode};
use sphlab::sim::{Eval, Solver};

/// Relative to the field's largest magnitude (see the module docs).
const REL_TOL: f32 = 1e-4;

/// What the GPU passes wrote.
struct GpuOut {
    drho: Vec<f32>,
    rho: Vec<f32>,
    acc: Vec<[f32; 2]>,
    mu_max: Vec<f32>,
    /// Empty when eps = 0 (the pass is not recorded).
    xsph: Vec<[f32; 2]>,
}

fn solver_after(name: &str, sets: &[&str], steps: usize) -> Solver {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    let scene = scene::load(name, &sets).expect("scene");
    let mut solver = Solver::new(&scene).expect("solver");
    for _ in 0..steps {
        solver.step(None).expect("step");
    }
    // Sorts, then evaluates at the sorted state: what the GPU reads below.
    solver.eval(Eval::Plain);
    solver
}

/// Runs sph.density_rate, sph.eos and sph.forces on the solver's (sorted) state. The
/// forces see the density the CPU's forces saw: the input rho (continuity) or the
/// GPU's summation density.
fn run_gpu(ctx: &GpuContext, solver: &Solver, rho_in: &[f32]) -> GpuOut {
    let f = &solver.fluid;
    let n = f.len();
    let grid = solver.grid();
    let params = GpuSimParams::from_params(&solver.params, grid, n as u32);
    let uniform = Uniform::new(ctx, "sph.params", &params);
    let pos_vel: Vec<[f32; 4]> = f.pos.iter().zip(&f.vel).map(|(p, v)| [p.x, p.y, v.x, v.y]).collect();
    let pos_vel = GpuVec::from_slice(ctx, "pos_vel", &pos_vel).unwrap();
    let rho = GpuVec::from_slice(ctx, "rho", rho_in).unwrap();
    let mass = GpuVec::from_slice(ctx, "mass", &f.mass).unwrap();
    assert_eq!(grid.cell_start.len(), grid.num_cells() + 1);
    let cell_start = GpuVec::from_slice(ctx, "cell_start", &grid.cell_start).unwrap();
    let drho = GpuVec::<f32>::zeroed(ctx, "drho", n).unwrap();
    let rho_out = GpuVec::<f32>::zeroed(ctx, "rho_out", n).unwrap();
    let props = GpuVec::<[f32; 4]>::zeroed(ctx, "props", n).unwrap();
    let acc = GpuVec::<[f32; 2]>::zeroed(ctx, "acc", n).unwrap();
    let mu_max = GpuVec::<f32>::zeroed(ctx, "mu_max", n).unwrap();
    let xsph = GpuVec::<[f32; 2]>::zeroed(ctx, "xsph", n).unwrap();
    let wall_bufs = solver.walls.as_ref().map(|w| {
        let pos: Vec<[f32; 2]> = w.pos.iter().map(|p| p.to_array()).collect();
        (GpuVec::from_slice(ctx, "wall_pos", &pos).unwrap(), GpuVec::from_slice(ctx, "wall_cell_start", &w.grid.cell_start).unwrap())
    });
    let summation = solver.params.density_mode == DensityMode::Summation;
    let density = GpuDensityRate::new(ctx).expect("density pipeline");
    let forces = GpuForces::new(ctx).expect("force pipelines");
    let dgroup = density.bind(
        ctx,
        &uniform,
        DensityRateBindings { pos_vel: &pos_vel, rho: &rho, mass: &mass, cell_start: &cell_start, drho: &drho, rho_out: &rho_out },
    );
    let fgroup = forces.bind(
        ctx,
        &uniform,
        ForcesBindings {
            pos_vel: &pos_vel,
            rho: if summation { &rho_out } else { &rho },
            mass: &mass,
            props: &props,
            cell_start: &cell_start,
            acc: &acc,
            mu_max: &mu_max,
            walls: wall_bufs.as_ref().map(|(pos, cell_start)| WallBindings { pos, cell_start }),
        },
    );
    let xsph_pass = GpuXsph::new(ctx).expect("xsph pipeline");
    let xgroup =
        xsph_pass.bind(ctx, &uniform, &params, XsphBindings { pos_vel: &pos_vel, props: &props, cell_start: &cell_start, xsph: &xsph });
    let mut encoder = ctx.device.create_command_encoder(&Default::default());
    density.record(&mut encoder, &dgroup);
    forces.record(&mut encoder, &fgroup);
    // After sph.eos (inside forces.record), whose props it reads.
    xsph_pass.record(&mut encoder, &xgroup);
    let submission = ctx.queue.submit([encoder.finish()]);
    ctx.wait(Some(submission)).unwrap();
    GpuOut {
        drho: drho.read_to_vec(ctx).unwrap(),
        rho: rho_out.read_to_vec(ctx).unwrap(),
        acc: acc.read_to_vec(ctx).unwrap(),
        mu_max: mu_max.read_to_vec(ctx).unwrap(),
        xsph: if xgroup.enabled { xsph.read_to_vec(ctx).unwrap() } else { Vec::new() },
    }
}

/// Asserts |gpu - cpu| <= REL_TOL max |cpu| per particle, naming the pass and the
/// first particle that differs; prints the largest difference seen.
fn compare(what: &str, pass: &str, field: &str, cpu: &[f32], gpu: &[f32]) {
    assert_eq!(cpu.len(), gpu.len(), "{what}: {field} lengths");
    let scale = cpu.iter().fold(0.0f32, |m, v| m.max(v.abs()));
    assert!(scale.is_finite(), "{what}: CPU {field} is not finite");
    let tol = REL_TOL * scale + f32::MIN_POSITIVE;
    let mut worst = 0.0f32;
    for (i, (c, g)) in cpu.iter().zip(gpu).enumerate() {
        let d = (c - g).abs();
        assert!(d <= tol, "{what}: pass {pass} differs first at particle {i}: {field} CPU {c}, GPU {g} (|diff| {d:e} > {tol:e} = {REL_TOL} x max |{field}| {scale:e})");
        worst = worst.max(d);
    }
    println!("{what}: {pass} {field}: max |diff| {worst:e} = {:e} of max |{field}| {scale:e}", worst / scale.max(f32::MIN_POSITIVE));
}

fn check(what: &str, solver: &Solver, expect_walls: bool) {
    let Some(ctx) = gpu_for_tests() else { return };
    let f = &solver.fluid;
    assert!(f.len() > 1000, "{what}: {} particles", f.len());
    assert_eq!(solver.walls.is_some(), expect_walls, "{what}: walls");
    if let (Some(walls), Some(lj)) = (&solver.walls, &solver.params.walls) {
        // The wall loop must be exercised: some particles feel eq 41.
        let touching = f.pos.iter().filter(|p| walls.lennard_jones(**p, lj) != Vec2::ZERO).count();
        assert!(touching > 0, "{what}: no particle within r0 of a wall: the wall force is untested");
        println!("{what}: {touching} particles feel the LJ walls");
    }
    let summation = solver.params.density_mode == DensityMode::Summation;
    // Continuity: the input rho is the state's (a plain eval does not change it).
    // Summation: the CPU overwrote rho with eq 8; the GPU recomputes it from mass and
    // positions alone, and its forces read the GPU's own result.
    let gpu = run_gpu(&ctx, solver, &f.rho);
    if summation {
        compare(what, "sph.density_rate", "rho", &f.rho, &gpu.rho);
        assert!(gpu.drho.iter().all(|&d| d == 0.0), "{what}: pass sph.density_rate: drho not zeroed in summation mode");
    } else {
        assert!(f.drho.iter().any(|&d| d.abs() > 0.0), "{what}: the CPU drho is all zero: a trivial state");
        compare(what, "sph.density_rate", "drho", &f.drho, &gpu.drho);
    }
    let split = |v: &[Vec2], c: usize| v.iter().map(|a| a[c]).collect::<Vec<f32>>();
    let split_gpu = |v: &[[f32; 2]], c: usize| v.iter().map(|a| a[c]).collect::<Vec<f32>>();
    compare(what, "sph.forces", "acc.x", &split(&f.acc, 0), &split_gpu(&gpu.acc, 0));
    compare(what, "sph.forces", "acc.y", &split(&f.acc, 1), &split_gpu(&gpu.acc, 1));
    assert!(f.mu_max.iter().any(|&m| m > 0.0), "{what}: the CPU mu_max is all zero: a trivial state");
    compare(what, "sph.forces", "mu_max", &f.mu_max, &gpu.mu_max);
    if solver.params.xsph_eps > 0.0 {
        assert_eq!(f.xsph.len(), f.len(), "{what}: the CPU computed no XSPH correction with eps > 0");
        assert!(f.xsph.iter().any(|c| *c != Vec2::ZERO), "{what}: the CPU xsph is all zero: a trivial state");
        compare(what, "sph.xsph", "xsph.x", &split(&f.xsph, 0), &split_gpu(&gpu.xsph, 0));
        compare(what, "sph.xsph", "xsph.y", &split(&f.xsph, 1), &split_gpu(&gpu.xsph, 1));
    } else {
        assert!(gpu.xsph.is_empty(), "{what}: pass sph.xsph recorded with eps = 0");
    }
}

#[test]
fn dam_break_passes_match_the_cpu() {
    // Continuity, no delta-SPH; gravity and LJ walls. 300 steps (about 0.1 s): the
    // column has started to fall, so velocities, densities and wall forces are not trivial.
    check("dam-break", &solver_after("dam-break", &[], 300), true);
}

#[test]
fn dam_break_xsph_matches_the_cpu() {
    // eps = 0.5 (the scene's own, set here so the test does not depend on the default).
    let solver = solver_after("dam-break", &["xsph.eps=0.5"], 300);
    assert_eq!(solver.params.xsph_eps, 0.5);
    check("dam-break xsph", &solver, true);
}

#[test]
fn drop_without_xsph_records_no_xsph_pass() {
    check("drop eps=0", &solver_after("drop", &["xsph.eps=0"], 20), false);
}

#[test]
fn dam_break_with_delta_sph_matches_the_cpu() {
    check("dam-break delta-SPH", &solver_after("dam-break", &["density.diffusion=0.1"], 300), true);
}

#[test]
fn drop_passes_match_the_cpu() {
    // No walls, no gravity.
    check("drop", &solver_after("drop", &[], 20), false);
}

#[test]
fn drop_with_summation_density_matches_the_cpu() {
    check("drop summation", &solver_after("drop", &["density.mode=summation"], 20), false);
}
