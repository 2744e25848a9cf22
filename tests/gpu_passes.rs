//! The GPU evaluation passes (`shaders/density_rate.wgsl`, `shaders/dynamic_walls.wgsl`,
//! `shaders/forces.wgsl` with the drift correction, the predictor of `shaders/solver.wgsl`)
//! against the CPU's `Solver::eval` from the same particle state, pass by pass and
//! particle by particle, on a real adapter (lavapipe where present; skipped with a
//! printed reason where no adapter exists, failing instead under `SPHLAB_REQUIRE_GPU=1`).
//!
//! The state is the solver's after a plain eval: already sorted by cell, with the CPU
//! grid's `cell_start` for it (a second eval's binning leaves it as it is), its stored
//! derivatives and its dynamic walls. The GPU runs the passes `GpuSolver` records for
//! the same kind of evaluation (plain, the symplectic Euler density advance, the
//! leapfrog predictor), each bound on its own here, and the CPU runs `Solver::eval`
//! of that kind; the outputs are compared in the order the passes run, so a failure
//! names the first pass that differs and the particle.
//!
//! Tolerance: the pair terms are the same f32 expressions, but the sums run in a
//! different order (the CPU's four-lane loops add lane sums at the end; the GPU one
//! pair at a time in cell order), and the GPU may fuse multiply-adds and use its own
//! sqrt/exp roundings. Each field's difference must stay within `REL_TOL` of that
//! field's largest magnitude over all particles (the terms of a sum are of the order
//! of the largest sums, so the rounding of a reordered sum scales with them, not with
//! the possibly cancelled value of one particle). The per-particle passes without sums
//! (the predictor, the density advance) are within `POINTWISE_TOL`: one or two f32
//! roundings (a fused multiply-add rounds once where the CPU rounds twice).

#![cfg(feature = "gpu")]

use bytemuck::Zeroable;
use glam::Vec2;
use sphlab::gpu::density_rate::{DensityRateBindings, DensityWallBindings, GpuDensityRate};
use sphlab::gpu::dynamic_walls::{DynamicWallBindings, GpuDynamicWalls, GpuWallParticle, WallPass};
use sphlab::gpu::forces::{DynamicWallForceBindings, ForcesBindings, GpuForces, WallBindings};
use sphlab::gpu::Recorder;

use sphlab::gpu::solver::SOLVER_WGSL;
use sphlab::gpu::time_step::{GpuStep, GpuTimeStep, TimeStepBindings};
use sphlab::gpu::{gpu_for_tests, GpuContext, GpuSimParams, GpuVec, Uniform};
use sphlab::scene::{self, DensityMode};
use sphlab::sim::eos::Eos;
use sphlab::sim::{Eval, Solver};

/// Relative to the field's largest magnitude (see the module docs).
const REL_TOL: f32 = 1e-4;
/// The states these tests were sized on: the dam break with the seed's Lennard-Jones
/// walls (its default is now dynamic walls) and the column without the defaults'
/// Fourtakas diffusion and alpha = 0.3 (those have tests of their own below).
const LJ: &str = "boundary.model=lennard-jones";
const NO_DIFFUSION: &str = "density.diffusion=0";
const ALPHA_01: &str = "viscosity.alpha=0.1";
/// mDBC's density fit (3x3 Cramer solve of kernel moments) is f32 on the GPU and f64 on
/// the CPU: its cancellation costs about two digits more than a plain sum.
const MDBC_TOL: f32 = 1e-3;
/// The fluid's acceleration beside mDBC walls (see its comparison).
const MDBC_FORCE_TOL: f32 = 1.5e-3;
/// The per-particle passes, relative to the field's largest magnitude: a few f32 ulps.
const POINTWISE_TOL: f32 = 1e-6;

/// The sorted state an evaluation starts from (the CPU's after a plain eval).
struct Input {
    pos: Vec<Vec2>,
    vel: Vec<Vec2>,
    rho: Vec<f32>,
    mass: Vec<f32>,
    /// The stored derivatives (the predictor reads them).
    acc: Vec<Vec2>,
    drho: Vec<f32>,
    /// The dynamic walls: particles, their drho and cell starts.
    walls: Option<(Vec<GpuWallParticle>, Vec<f32>, Vec<u32>)>,
    /// mDBC: the walls' ghost nodes.
    ghosts: Option<Vec<[f32; 2]>>,
    /// The last drift correction, where the continuity reads the transport
    /// velocity (`sim::transport_continuity`): the next evaluation's sort of the
    /// sorted state is the identity, so it is already in the order the passes read.
    drift: Option<Vec<[f32; 2]>>,
}

impl Input {
    fn of(solver: &Solver) -> Self {
        let f = &solver.fluid;
        let walls = solver.dynamic_walls.as_ref().map(|w| {
            let particles = GpuWallParticle::all(w);
            (particles, w.drho.clone(), w.grid.cell_start.clone())
        });
        Self {
            pos: f.pos.clone(),
            vel: f.vel.clone(),
            rho: f.rho.clone(),
            mass: f.mass.clone(),
            acc: f.acc.clone(),
            drho: f.drho.clone(),
            walls,
            ghosts: solver.dynamic_walls.as_ref().filter(|w| w.is_mdbc()).map(|w| v2(&w.ghost)),
            drift: sphlab::sim::transport_continuity(&solver.params).then(|| {
                assert!(f.xsph.iter().any(|d| *d != Vec2::ZERO), "the continuity reads an all-zero drift: a trivial state");
                v2(&f.xsph)
            }),
        }
    }
}

/// What the GPU passes wrote.
struct GpuOut {
    /// (pos, v + dt/2 a) the neighbour passes read, and the density they read.
    pos_vel: Vec<[f32; 4]>,
    rho_seen: Vec<f32>,
    drho: Vec<f32>,
    rho_out: Vec<f32>,
    /// The sorted state's density after the pass chain (unchanged: the advance writes
    /// `rho_out`).
    rho_state: Vec<f32>,
    /// The density the forces saw, and the EOS terms the density pass packed of it.
    rho_forces: Vec<f32>,
    props: Vec<[f32; 4]>,
    /// "sph.time_step" of the force pass's partials, and of the arrays reduced apart.
    steps: [GpuStep; 2],
    acc: Vec<[f32; 2]>,
    /// The walls' part of acc (zeros without walls).
    wall_push: Vec<[f32; 2]>,
    mu_max: Vec<f32>,
    /// The drift correction the force pass wrote (its placeholder values where eps = 0 and shifting is off).
    xsph: Vec<[f32; 2]>,
    walls: Option<WallsOut>,
}

/// What the wall passes wrote: the walls' density, density rate and EOS terms.
type WallsOut = (Vec<f32>, Vec<f32>, Vec<[f32; 4]>);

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

fn v2(v: &[Vec2]) -> Vec<[f32; 2]> {
    v.iter().map(|a| a.to_array()).collect()
}

fn glue_pass(
    ctx: &GpuContext,
    rec: &mut Recorder,
    module: &sphlab::gpu::wgpu::ShaderModule,
    entry: &str,
    entries: Vec<(u32, sphlab::gpu::wgpu::BindingResource<'_>)>,
    n: u32,
) {
    let pipeline = ctx.compute_pipeline(&format!("sph.{entry}"), module, entry).expect("glue pipeline");
    let entries: Vec<_> = entries.into_iter().map(|(binding, resource)| sphlab::gpu::wgpu::BindGroupEntry { binding, resource }).collect();
    let group = ctx.device.create_bind_group(&sphlab::gpu::wgpu::BindGroupDescriptor {
        label: Some(entry),
        layout: &pipeline.get_bind_group_layout(0),
        entries: &entries,
    });
    let mut pass = rec.encoder().begin_compute_pass(&Default::default());
    pass.set_pipeline(&pipeline);
    pass.set_bind_group(0, &group, &[]);
    let (x, y) = ctx.dispatch_size(n);
    pass.dispatch_workgroups(x, y, 1);
}

/// Records on `input` the passes `GpuSolver` records for an evaluation of kind `eval`
/// (`record_eval`), each bound on its own, and reads every output back.
fn run_gpu(ctx: &GpuContext, solver: &Solver, input: &Input, eval: Eval) -> GpuOut {
    let n = input.pos.len();
    let grid = solver.grid();
    let params = GpuSimParams::from_params(&solver.params, grid, n as u32);
    let uniform = Uniform::new(ctx, "sph.params", &params);
    let summation = solver.params.density_mode == DensityMode::Summation;
    let step_dt = match eval {
        Eval::Plain => 0.0,
        Eval::AdvanceDensity(dt) => dt,
        Eval::Predict(half) => 2.0 * half,
    };
    let step = GpuVec::from_slice(ctx, "step", &[GpuStep { dt: step_dt, ..GpuStep::zeroed() }]).unwrap();
    let pos_s = GpuVec::from_slice(ctx, "pos_sorted", &v2(&input.pos)).unwrap();
    let vel_s = GpuVec::from_slice(ctx, "vel_sorted", &v2(&input.vel)).unwrap();
    let rho_s = GpuVec::from_slice(ctx, "rho_sorted", &input.rho).unwrap();
    let mass = GpuVec::from_slice(ctx, "mass", &input.mass).unwrap();
    let acc_s = GpuVec::from_slice(ctx, "acc_sorted", &v2(&input.acc)).unwrap();
    let drho_s = GpuVec::from_slice(ctx, "drho_sorted", &input.drho).unwrap();
    let rho_pred = GpuVec::<f32>::zeroed(ctx, "rho_predicted", n).unwrap();
    assert_eq!(grid.cell_start.len(), grid.num_cells() + 1);
    let cell_start = GpuVec::from_slice(ctx, "cell_start", &grid.cell_start).unwrap();
    let pos_vel = GpuVec::<[f32; 4]>::zeroed(ctx, "pos_vel", n).unwrap();
    let drho = GpuVec::<f32>::zeroed(ctx, "drho", n).unwrap();
    let rho_out = GpuVec::<f32>::zeroed(ctx, "rho_out", n).unwrap();
    let props = GpuVec::<[f32; 4]>::zeroed(ctx, "props", n).unwrap();
    let acc = GpuVec::<[f32; 2]>::zeroed(ctx, "acc", n).unwrap();
    let wall_push = GpuVec::<[f32; 2]>::zeroed(ctx, "wall_push", n).unwrap();
    let mu_max = GpuVec::<f32>::zeroed(ctx, "mu_max", n).unwrap();
    // A value no correction has: without XSPH and shifting the force pass must leave it.
    let xsph = GpuVec::from_slice(ctx, "xsph", &vec![[7.0f32, 7.0]; n]).unwrap();
    let lj = solver.walls.as_ref().map(|w| {
        (GpuVec::from_slice(ctx, "wall_pos", &v2(&w.pos)).unwrap(), GpuVec::from_slice(ctx, "wall_cell_start", &w.grid.cell_start).unwrap())
    });
    let dynamic = input.walls.as_ref().map(|(particles, wdrho, wcells)| {
        (
            GpuVec::from_slice(ctx, "walls", particles).unwrap(),
            GpuVec::from_slice(ctx, "walls.drho", wdrho).unwrap(),
            GpuVec::<f32>::zeroed(ctx, "walls.drho_prev", particles.len()).unwrap(),
            GpuVec::<[f32; 4]>::zeroed(ctx, "walls.props", particles.len()).unwrap(),
            GpuVec::from_slice(ctx, "walls.cell_start", wcells).unwrap(),
        )
    });
    // The density the passes see: the predicted one (leapfrog, continuity), else the state's.
    let predicted = matches!(eval, Eval::Predict(_)) && !summation;
    let rho_seen = if predicted { &rho_pred } else { &rho_s };
    // The density pass writes what the forces see into rho_out where it sums it
    // (summation) or advances it (the symplectic Euler step's continuity advance, whose
    // pipeline the solver's first, plain evaluation runs too, with dt = 0).
    let advance = !matches!(eval, Eval::Predict(_)) && !summation;
    let rho_forces = if summation || advance { &rho_out } else { rho_seen };
    let ghosts = input.ghosts.as_ref().map(|g| GpuVec::from_slice(ctx, "walls.ghosts", g).unwrap());
    let mdbc = ghosts.is_some();
    let drift = input.drift.as_ref().map(|d| GpuVec::from_slice(ctx, "drift_seen", d).unwrap());

    let density = GpuDensityRate::new(ctx).expect("density pipeline");
    let forces = GpuForces::new(ctx).expect("force pipelines");
    let walls_pass = GpuDynamicWalls::new(ctx).expect("wall pipelines");
    let glue = ctx.shader_module(&SOLVER_WGSL).expect("solver.wgsl");
    let wgroup = dynamic.as_ref().map(|(w, wdrho, wprev, wprops, wcells)| {
        walls_pass.bind(
            ctx,
            &uniform,
            DynamicWallBindings {
                walls: w,
                wall_cell_start: wcells,
                drho: wdrho,
                drho_prev: wprev,
                props: wprops,
                pos_vel: &pos_vel,
                mass: &mass,
                cell_start: &cell_start,
                step: &step,
                mdbc: ghosts.as_ref().map(|g| (rho_seen, g)),
                drift: drift.as_ref(),
            },
        )
    });
    let dgroup = density
        .bind(
            ctx,
            &uniform,
            &params,
            DensityRateBindings {
                pos_vel: &pos_vel,
                rho: rho_seen,
                mass: &mass,
                cell_start: &cell_start,
                drho: &drho,
                rho_out: &rho_out,
                props: &props,
                taken: &step,
                advance,
                walls: dynamic.as_ref().map(|(w, _, _, _, wcells)| DensityWallBindings { walls: w, cell_start: wcells }),
                drift: drift.as_ref(),
            },
        )
        .expect("density pass bind");
    // The step check: the partials the force pass writes, and (to compare) the same
    // reduction from the arrays on its own, each folded by "sph.time_step".
    let time_step = GpuTimeStep::new(ctx).expect("time-step pipelines");
    let step_outs = [0, 1].map(|_| GpuVec::<GpuStep>::zeroed(ctx, "step_out", 1).unwrap());
    let tgroups = step_outs.each_ref().map(|out| {
        let b = TimeStepBindings { acc: &acc, drho: &drho, mu_max: &mu_max, rho: rho_forces, pos_vel: &pos_vel, step: out, end: None };
        time_step.bind(ctx, &uniform, b).expect("time-step bind")
    });
    let fgroup = forces
        .bind(
            ctx,
            &uniform,
            &params,
            ForcesBindings {
                pos_vel: &pos_vel,
                props: &props,
                cell_start: &cell_start,
                acc: &acc,
                mu_max: &mu_max,
                drho: &drho,
                partials: tgroups[0].partials(),
                xsph: &xsph,
                wall_push: &wall_push,
                walls: lj.as_ref().map(|(pos, cell_start)| WallBindings { pos, cell_start }),
                dynamic_walls: dynamic.as_ref().map(|(w, _, _, wprops, wcells)| DynamicWallForceBindings {
                    walls: w,
                    props: wprops,
                    cell_start: wcells,
                }),
            },
        )
        .expect("force pipeline");

    let mut rec = Recorder::new(ctx, "test");
    let nn = n as u32;
    if let Eval::Predict(_) = eval {
        glue_pass(
            ctx,
            &mut rec,
            &glue,
            "pack_predict",
            vec![
                (0, uniform.binding()),
                (1, pos_s.binding()),
                (2, vel_s.binding()),
                (3, pos_vel.binding()),
                (4, step.binding()),
                (7, acc_s.binding()),
            ],
            nn,
        );
        if predicted {
            glue_pass(
                ctx,
                &mut rec,
                &glue,
                "predict_density",
                vec![(0, uniform.binding()), (4, step.binding()), (8, rho_s.binding()), (9, drho_s.binding()), (10, rho_pred.binding())],
                nn,
            );
        }
    } else {
        // The symplectic Euler step's sort packs pos_vel as it moves the state
        // (tests/gpu_bin.rs); the input is in sorted order already.
        let packed: Vec<[f32; 4]> = input.pos.iter().zip(&input.vel).map(|(p, v)| [p.x, p.y, v.x, v.y]).collect();
        pos_vel.write(ctx, &packed);
    }
    let walls = |rec: &mut Recorder, which: WallPass| {
        if let Some(g) = &wgroup {
            walls_pass.record(rec, g, which);
        }
    };
    if mdbc {
        walls(&mut rec, WallPass::Mdbc);
    } else if summation {
        walls(&mut rec, WallPass::Summation);
    } else {
        match eval {
            Eval::Plain => walls(&mut rec, WallPass::Eos),
            Eval::Predict(_) => walls(&mut rec, WallPass::PredictEos),
            Eval::AdvanceDensity(_) => {}
        }
        walls(&mut rec, if matches!(eval, Eval::AdvanceDensity(_)) { WallPass::DensityRateAdvance } else { WallPass::DensityRate });
    }
    density.record(&mut rec, &dgroup);
    forces.record(&mut rec, &fgroup);
    time_step.record(&mut rec, &tgroups[0], false);
    time_step.record_reduction(&mut rec, &tgroups[1]);
    time_step.record(&mut rec, &tgroups[1], false);
    let submission = ctx.queue.submit([rec.finish()]);
    ctx.wait(Some(submission)).unwrap();
    GpuOut {
        pos_vel: pos_vel.read_to_vec(ctx).unwrap(),
        rho_seen: rho_seen.read_to_vec(ctx).unwrap(),
        drho: drho.read_to_vec(ctx).unwrap(),
        rho_out: rho_out.read_to_vec(ctx).unwrap(),
        rho_state: rho_s.read_to_vec(ctx).unwrap(),
        rho_forces: rho_forces.read_to_vec(ctx).unwrap(),
        props: props.read_to_vec(ctx).unwrap(),
        steps: step_outs.each_ref().map(|s| s.read_to_vec(ctx).unwrap()[0]),
        acc: acc.read_to_vec(ctx).unwrap(),
        wall_push: wall_push.read_to_vec(ctx).unwrap(),
        mu_max: mu_max.read_to_vec(ctx).unwrap(),
        xsph: xsph.read_to_vec(ctx).unwrap(),
        walls: dynamic.as_ref().map(|(w, wdrho, _, wprops, _)| {
            let rho = w.read_to_vec(ctx).unwrap().into_iter().map(|p| p.rho).collect();
            (rho, wdrho.read_to_vec(ctx).unwrap(), wprops.read_to_vec(ctx).unwrap())
        }),
    }
}

/// Asserts |gpu - cpu| <= rel_tol max |cpu| per particle, naming the pass and the
/// first particle that differs; prints the largest difference seen.
fn compare(what: &str, pass: &str, field: &str, cpu: &[f32], gpu: &[f32], rel_tol: f32) {
    assert_eq!(cpu.len(), gpu.len(), "{what}: {field} lengths");
    let scale = cpu.iter().fold(0.0f32, |m, v| m.max(v.abs()));
    assert!(scale.is_finite(), "{what}: CPU {field} is not finite");
    let tol = rel_tol * scale + f32::MIN_POSITIVE;
    let mut worst = 0.0f32;
    for (i, (c, g)) in cpu.iter().zip(gpu).enumerate() {
        let d = (c - g).abs();
        assert!(d <= tol, "{what}: pass {pass} differs first at particle {i}: {field} CPU {c}, GPU {g} (|diff| {d:e} > {tol:e} = {rel_tol} x max |{field}| {scale:e})");
        worst = worst.max(d);
    }
    println!("{what}: {pass} {field}: max |diff| {worst:e} = {:e} of max |{field}| {scale:e}", worst / scale.max(f32::MIN_POSITIVE));
}

fn split(v: &[Vec2], c: usize) -> Vec<f32> {
    v.iter().map(|a| a[c]).collect()
}

fn split_gpu<const N: usize>(v: &[[f32; N]], c: usize) -> Vec<f32> {
    v.iter().map(|a| a[c]).collect()
}

/// Evaluates `solver` (already after a plain eval) once more with `eval` on the CPU
/// and runs the same passes on the GPU from the state before, comparing every output.
fn check_eval(what: &str, mut solver: Solver, eval: Eval, expect_walls: &str) {
    let Some(ctx) = gpu_for_tests() else { return };
    let input = Input::of(&solver);
    solver.eval(eval);
    let f = &solver.fluid;
    assert!(f.len() > 500, "{what}: {} particles", f.len());
    match expect_walls {
        "lj" => assert!(solver.walls.is_some() && solver.dynamic_walls.is_none(), "{what}: LJ walls"),
        "dynamic" => assert!(solver.dynamic_walls.is_some() && solver.walls.is_none(), "{what}: dynamic walls"),
        _ => assert!(solver.walls.is_none() && solver.dynamic_walls.is_none(), "{what}: no walls"),
    }
    // The second eval's binning must have left the sorted state as it was.
    assert_eq!(f.pos, input.pos, "{what}: the state was not sorted");
    if let (Some(walls), Some(lj)) = (&solver.walls, &solver.params.walls) {
        // The wall loop must be exercised: some particles feel eq 41.
        let touching = f.pos.iter().filter(|p| walls.lennard_jones(**p, lj) != Vec2::ZERO).count();
        assert!(touching > 0, "{what}: no particle within r0 of a wall: the wall force is untested");
        println!("{what}: {touching} particles feel the LJ walls");
    }
    let summation = solver.params.density_mode == DensityMode::Summation;
    let gpu = run_gpu(&ctx, &solver, &input, eval);

    // The predictor: pos_vel and rho as `Solver::eval` packs them for Eval::Predict.
    if let Eval::Predict(half) = eval {
        let cpu_vel: Vec<Vec2> = input.vel.iter().zip(&input.acc).map(|(v, a)| *v + *a * half).collect();
        assert!(cpu_vel.iter().zip(&input.vel).any(|(p, v)| p != v), "{what}: the predictor changes nothing");
        compare(what, "sph.pack_predict", "vel.x", &split(&cpu_vel, 0), &split_gpu(&gpu.pos_vel, 2), POINTWISE_TOL);
        compare(what, "sph.pack_predict", "vel.y", &split(&cpu_vel, 1), &split_gpu(&gpu.pos_vel, 3), POINTWISE_TOL);
        if !summation {
            let cpu_rho: Vec<f32> = input.rho.iter().zip(&input.drho).map(|(r, d)| r + half * d).collect();
            compare(what, "sph.predict_density", "rho", &cpu_rho, &gpu.rho_seen, POINTWISE_TOL);
        }
    }
    compare(what, "pos_vel", "pos.x", &split(&input.pos, 0), &split_gpu(&gpu.pos_vel, 0), 0.0);
    compare(what, "pos_vel", "pos.y", &split(&input.pos, 1), &split_gpu(&gpu.pos_vel, 1), 0.0);

    // The dynamic walls' density, then their EOS terms (`DynamicWalls::pack`).
    if let (Some(w), Some((g_rho, g_drho, g_props))) = (&solver.dynamic_walls, &gpu.walls) {
        if w.is_mdbc() {
            // mDBC's fit in f32 on the GPU, f64 on the CPU: compare the density's
            // departure from rho0, which sets the pressure.
            let rho0 = solver.params.rest_density;
            let dev = |r: &[f32]| r.iter().map(|x| x - rho0).collect::<Vec<f32>>();
            assert!(w.rho.iter().any(|&r| (r - rho0).abs() > 1e-3 * rho0), "{what}: the mDBC wall densities are all rho0: a trivial state");
            compare(what, "sph.wall_mdbc", "wall rho - rho0", &dev(&w.rho), &dev(g_rho), MDBC_TOL);
        } else if summation {
            compare(what, "sph.wall_summation", "wall rho", &w.rho, g_rho, REL_TOL);
        } else {
            assert!(w.drho.iter().any(|&d| d != 0.0), "{what}: the CPU wall drho is all zero: a trivial state");
            compare(what, "sph.wall_density_rate", "wall drho", &w.drho, g_drho, REL_TOL);
            if let Eval::AdvanceDensity(_) = eval {
                compare(what, "sph.wall_density_rate (advance)", "wall rho", &w.rho, g_rho, POINTWISE_TOL);
            }
        }
        let eos_pass = match (summation, eval) {
            _ if w.is_mdbc() => "sph.wall_mdbc",
            (true, _) => "sph.wall_summation",
            (false, Eval::Plain) => "sph.wall_eos",
            (false, Eval::Predict(_)) => "sph.wall_predict_eos",
            (false, Eval::AdvanceDensity(_)) => "sph.wall_density_rate (advance)",
        };
        assert!(w.pack.iter().any(|d| d.p_over_rho2 > 0.0), "{what}: no wall particle has a pressure: a trivial state");
        let col = |c: usize| g_props.iter().map(|p| p[c]).collect::<Vec<f32>>();
        // mDBC's fit: near the free surface its few particles condition it poorly.
        let tol = if w.is_mdbc() { MDBC_TOL } else { REL_TOL };
        compare(what, eos_pass, "wall rho seen", &w.pack.iter().map(|d| d.rho).collect::<Vec<_>>(), &col(0), tol);
        compare(what, eos_pass, "wall P/rho^2", &w.pack.iter().map(|d| d.p_over_rho2).collect::<Vec<_>>(), &col(1), tol);
        compare(what, eos_pass, "wall mass", &w.pack.iter().map(|d| d.mass).collect::<Vec<_>>(), &col(2), 0.0);
        compare(what, eos_pass, "wall c", &w.pack.iter().map(|d| d.sound_speed).collect::<Vec<_>>(), &col(3), tol);
    }

    // The fluid's density: summation (eq 8) recomputed from mass and positions, or the
    // continuity rate (eq 25), both with the walls' part.
    if summation {
        compare(what, "sph.density_rate", "rho", &f.rho, &gpu.rho_out, REL_TOL);
        assert!(gpu.drho.iter().all(|&d| d == 0.0), "{what}: pass sph.density_rate: drho not zeroed in summation mode");
    } else {
        assert!(f.drho.iter().any(|&d| d.abs() > 0.0), "{what}: the CPU drho is all zero: a trivial state");
        compare(what, "sph.density_rate", "drho", &f.drho, &gpu.drho, REL_TOL);
        match eval {
            Eval::AdvanceDensity(_) => compare(what, "sph.density_rate (advance)", "rho", &f.rho, &gpu.rho_out, POINTWISE_TOL),
            // The advance with dt = 0 hands the forces the state's density, bit for bit.
            Eval::Plain => compare(what, "sph.density_rate (advance, dt = 0)", "rho", &input.rho, &gpu.rho_out, 0.0),
            Eval::Predict(_) => {}
        }
        compare(what, "sph.density_rate", "rho (the state's, unchanged)", &input.rho, &gpu.rho_state, 0.0);
    }
    // The EOS terms the forces read, of the density they see (the CPU's force pack).
    let seen = &gpu.rho_forces;
    compare(what, "sph.density_rate", "props rho", seen, &split_gpu(&gpu.props, 0), 0.0);
    let p_over_rho2: Vec<f32> = seen.iter().map(|&r| solver.params.eos.pressure(r) / (r * r)).collect();
    compare(what, "sph.density_rate", "props P/rho^2", &p_over_rho2, &split_gpu(&gpu.props, 1), REL_TOL);
    compare(what, "sph.density_rate", "props m", &input.mass, &split_gpu(&gpu.props, 2), 0.0);
    let advanced = matches!(eval, Eval::AdvanceDensity(_));
    // The free-surface summation (eq 8a) holds the fluid at about rho0, where the EOS
    // is the same near-cancellation: an ulp of a sum summed in another order is 1e-4
    // of max |acc| (observed 1.2e-4, hydrostatic with dynamic walls).
    let at_rest_density = solver.params.density_mode == sphlab::scene::DensityMode::Summation && solver.params.free_surface_summation;
    if solver.dynamic_walls.as_ref().is_some_and(|w| w.is_mdbc()) || advanced || at_rest_density {
        // The same near-cancellation where the forces read a density this evaluation
        // advanced (rho + dt drho, the symplectic Euler step): the GPU's rate sums in
        // another order, so a fluid density can land an ulp of rho (6e-5 kg/m^2) off
        // the CPU's (observed: 1 ulp, hydrostatic with dynamic walls and the walls'
        // continuity at v + dv), which the EOS turns into 1e-4 of max |acc|.
        // mDBC recomputes each wall density from scratch (an f64 fit on the CPU, f32 on
        // the GPU), so some differ by an ulp of rho (6e-5 kg/m^2 at 1000), not by the
        // ulp of a small rate x dt as eq 25 walls do. The stiff EOS turns that into
        // 2e-5 to 5e-5 of a wall's pressure, and the fluid's acceleration by the floor
        // is a near-cancellation of wall pressure terms a hundred times g: the observed
        // difference is up to 6e-4 of max |acc| (x and y together, gravity's scale).
        let both = |v: &[f32], w: &[f32]| v.iter().chain(w).copied().collect::<Vec<f32>>();
        let cpu = both(&split(&f.acc, 0), &split(&f.acc, 1));
        let gpu_acc = both(&split_gpu(&gpu.acc, 0), &split_gpu(&gpu.acc, 1));
        compare(what, "sph.forces", "acc (x then y)", &cpu, &gpu_acc, MDBC_FORCE_TOL);
        if !solver.wall_push.is_empty() {
            let cpu = both(&split(&solver.wall_push, 0), &split(&solver.wall_push, 1));
            let gpu_push = both(&split_gpu(&gpu.wall_push, 0), &split_gpu(&gpu.wall_push, 1));
            compare(what, "sph.forces", "wall_push (x then y)", &cpu, &gpu_push, MDBC_FORCE_TOL);
        }
    } else {
        compare(what, "sph.forces", "acc.x", &split(&f.acc, 0), &split_gpu(&gpu.acc, 0), REL_TOL);
        compare(what, "sph.forces", "acc.y", &split(&f.acc, 1), &split_gpu(&gpu.acc, 1), REL_TOL);
        if !solver.wall_push.is_empty() {
            // The walls' part of acc: their push, which the wall-face gauges read.
            compare(what, "sph.forces", "wall_push.x", &split(&solver.wall_push, 0), &split_gpu(&gpu.wall_push, 0), REL_TOL);
            compare(what, "sph.forces", "wall_push.y", &split(&solver.wall_push, 1), &split_gpu(&gpu.wall_push, 1), REL_TOL);
            assert!(solver.wall_push.iter().any(|p| p.length() > 0.0), "{what}: no particle feels the walls: a trivial state");
        }
    }
    assert!(f.mu_max.iter().any(|&m| m > 0.0), "{what}: the CPU mu_max is all zero: a trivial state");
    compare(what, "sph.forces", "mu_max", &f.mu_max, &gpu.mu_max, REL_TOL);
    // The step check's partials the force pass wrote fold to what the reduction of the
    // arrays it wrote gives, bit for bit (tests/gpu_step.rs checks that one against
    // the CPU's `cfl_limit` and `guard_scan`).
    let [fused, apart] = gpu.steps;
    println!("{what}: sph.forces step check: dt {:e} s, max |acc|^2 {:e}, max mu {:e}", fused.dt, fused.max_acc2, fused.max_mu);
    assert!(fused.dt > 0.0 && fused.max_acc2 > 0.0, "{what}: a trivial step check {fused:?}");
    assert_eq!(fused, apart, "{what}: pass sph.forces: the step check's partials differ from the arrays' reduction");
    if solver.params.drift_corrected() {
        assert_eq!(f.xsph.len(), f.len(), "{what}: the CPU computed no drift correction with eps > 0 or shifting on");
        assert!(f.xsph.iter().any(|c| *c != Vec2::ZERO), "{what}: the CPU xsph is all zero: a trivial state");
        compare(what, "sph.forces (drift correction)", "xsph.x", &split(&f.xsph, 0), &split_gpu(&gpu.xsph, 0), REL_TOL);
        compare(what, "sph.forces (drift correction)", "xsph.y", &split(&f.xsph, 1), &split_gpu(&gpu.xsph, 1), REL_TOL);
    } else {
        assert!(gpu.xsph.iter().all(|c| *c == [7.0, 7.0]), "{what}: pass sph.forces wrote a drift correction with eps = 0 and no shifting");
    }
}

fn check(what: &str, solver: Solver, expect_walls: &str) {
    check_eval(what, solver, Eval::Plain, expect_walls);
}

/// Half the CFL step of the solver's stored derivatives, s: the leapfrog's dt/2.
fn half_step(solver: &Solver) -> f32 {
    let p = &solver.params;
    let f = &solver.fluid;
    0.5 * sphlab::sim::time_step::cfl_limit(&f.acc, &f.drho, &f.mu_max, p.h, p.eos.c0, p.courant).dt as f32
}

#[test]
fn dam_break_passes_match_the_cpu() {
    // Continuity, no delta-SPH; gravity and LJ walls. 300 steps (about 0.1 s): the
    // column has started to fall, so velocities, densities and wall forces are not trivial.
    check("dam-break", solver_after("dam-break", &[NO_RIEMANN, LJ, NO_DIFFUSION], 300), "lj");
}

#[test]
fn dam_break_xsph_matches_the_cpu() {
    // eps = 0.5 (the scene's own, set here so the test does not depend on the default).
    let solver = solver_after("dam-break", &[NO_RIEMANN, LJ, NO_DIFFUSION, "xsph.eps=0.5"], 300);
    assert_eq!(solver.params.xsph_eps, 0.5);
    check("dam-break xsph", solver, "lj");
}

#[test]
fn drop_without_xsph_writes_no_drift_correction() {
    check("drop eps=0", solver_after("drop", &["xsph.eps=0"], 20), "none");
}

#[test]
fn dam_break_with_delta_sph_matches_the_cpu() {
    check("dam-break delta-SPH", solver_after("dam-break", &[NO_RIEMANN, LJ, NO_DIFFUSION, "density.diffusion=0.1"], 300), "lj");
}

#[test]
fn drop_passes_match_the_cpu() {
    // No walls, no gravity.
    check("drop", solver_after("drop", &[], 20), "none");
}

#[test]
fn drop_with_summation_density_matches_the_cpu() {
    check("drop summation", solver_after("drop", &["density.mode=summation"], 20), "none");
}

// Dynamic walls (the hydrostatic scene's default): the seed's start at rest, 200 steps
// in (about 0.03 s), so the column is falling onto the floor layers and their density
// rises.

#[test]
fn hydrostatic_dynamic_walls_passes_match_the_cpu() {
    check("hydrostatic dynamic walls", solver_after("hydrostatic", &[], 200), "dynamic");
}

#[test]
fn hydrostatic_dynamic_walls_density_advance_matches_the_cpu() {
    // The symplectic Euler step's evaluation: rho += dt drho for fluid and walls
    // before the forces.
    let solver = solver_after("hydrostatic", &[], 200);
    let dt = 2.0 * half_step(&solver);
    check_eval("hydrostatic dynamic walls advance", solver, Eval::AdvanceDensity(dt), "dynamic");
}

#[test]
fn hydrostatic_dynamic_walls_summation_matches_the_cpu() {
    check(
        "hydrostatic dynamic walls summation",
        solver_after("hydrostatic", &[ALPHA_01, NO_DIFFUSION, "density.mode=summation", "density.free_surface=false"], 200),
        "dynamic",
    );
}

#[test]
fn hydrostatic_dynamic_walls_free_surface_summation_matches_the_cpu() {
    // Eq 8a: the normalised sum, floored at rho0.
    check(
        "hydrostatic dynamic walls free-surface summation",
        solver_after("hydrostatic", &[ALPHA_01, NO_DIFFUSION, "density.mode=summation", "density.free_surface=true"], 200),
        "dynamic",
    );
}

#[test]
fn hydrostatic_dynamic_walls_other_kernels_match_the_cpu() {
    // Cubic spline (support 2h) and the seed's Gaussian (3h: four wall layers), with delta-SPH.
    for (kernel, h) in [("cubic-spline", "1.3"), ("gaussian", "1.3")] {
        let sets = [&format!("kernel={kernel}")[..], &format!("h_over_dx={h}")[..], "density.diffusion=0.1"];
        check(&format!("hydrostatic dynamic walls {kernel}"), solver_after("hydrostatic", &sets, 150), "dynamic");
    }
}

#[test]
fn hydrostatic_leapfrog_predictor_matches_the_cpu() {
    // The leapfrog's evaluation: the passes see v + dt/2 a and rho + dt/2 drho (fluid
    // and walls); delta-SPH on, so the predicted density enters the diffusion term.
    let solver = solver_after("hydrostatic", &["time.integrator=leapfrog", "density.diffusion=0.1"], 200);
    let half = half_step(&solver);
    check_eval("hydrostatic leapfrog predictor", solver, Eval::Predict(half), "dynamic");
}

#[test]
fn hydrostatic_leapfrog_predictor_summation_matches_the_cpu() {
    let solver = solver_after(
        "hydrostatic",
        &[ALPHA_01, NO_DIFFUSION, "time.integrator=leapfrog", "density.mode=summation", "density.free_surface=false"],
        200,
    );
    let half = half_step(&solver);
    check_eval("hydrostatic leapfrog predictor summation", solver, Eval::Predict(half), "dynamic");
}

#[test]
fn dam_break_leapfrog_predictor_matches_the_cpu() {
    // LJ walls, XSPH with the predicted velocities.
    let solver = solver_after("dam-break", &[NO_RIEMANN, "xsph.eps=0.5", LJ, NO_DIFFUSION, "time.integrator=leapfrog"], 300);
    let half = half_step(&solver);
    check_eval("dam-break leapfrog predictor", solver, Eval::Predict(half), "lj");
}

// The pressure treatments (docs/pressure.md): mDBC walls and the Fourtakas diffusion.

#[test]
fn hydrostatic_mdbc_walls_match_the_cpu() {
    let sets = ["boundary.model=mdbc", "density.diffusion=0.1", "density.diffusion_kind=fourtakas"];
    check("hydrostatic mDBC", solver_after("hydrostatic", &sets, 200), "dynamic");
    let solver = solver_after("hydrostatic", &sets, 200);
    let dt = 2.0 * half_step(&solver);
    check_eval("hydrostatic mDBC advance", solver, Eval::AdvanceDensity(dt), "dynamic");
}

#[test]
fn hydrostatic_mdbc_leapfrog_and_summation_match_the_cpu() {
    let solver = solver_after("hydrostatic", &["boundary.model=mdbc", "time.integrator=leapfrog"], 200);
    let half = half_step(&solver);
    check_eval("hydrostatic mDBC leapfrog predictor", solver, Eval::Predict(half), "dynamic");
    check("hydrostatic mDBC summation", solver_after("hydrostatic", &["boundary.model=mdbc", "density.mode=summation"], 200), "dynamic");
}

#[test]
fn dam_break_fourtakas_diffusion_matches_the_cpu() {
    // LJ walls and gravity: the hydrostatic part rho0 g . r_ab / c0^2 is non-zero.
    let solver =
        solver_after("dam-break", &[NO_RIEMANN, LJ, NO_DIFFUSION, "density.diffusion=0.1", "density.diffusion_kind=fourtakas"], 300);
    assert!(solver.params.ddt_hydro() != Vec2::ZERO);
    check("dam-break Fourtakas", solver, "lj");
}

#[test]
fn dam_break_default_dynamic_walls_with_fourtakas_match_the_cpu() {
    // The scene as shipped: dynamic walls, Fourtakas diffusion, the Riemann solver
    // (limiter 10), no XSPH.
    let solver = solver_after("dam-break", &[], 300);
    assert!(solver.params.ddt_hydro() != Vec2::ZERO && solver.dynamic_walls.is_some() && solver.params.riemann.is_some());
    check("dam-break default", solver, "dynamic");
}

// Particle shifting (src/sim/shifting.rs, S1-S4): the drift correction's shifting part,
// with and without XSPH, with dynamic and mDBC walls and at a free surface without walls.
const SHIFTING: &str = "shifting.coefficient=2";

#[test]
fn dam_break_shifting_with_xsph_and_dynamic_walls_matches_the_cpu() {
    // Near the walls too: the walls' part of the sums (S2-S3) enters.
    let solver = solver_after("dam-break", &[NO_RIEMANN, SHIFTING, "shifting.near_walls=true", "xsph.eps=0.5"], 300);
    assert!(solver.params.shifting.is_some_and(|s| s.near_walls) && solver.params.xsph_eps > 0.0 && solver.dynamic_walls.is_some());
    check("dam-break shifting + XSPH", solver, "dynamic");
}

#[test]
fn lobovsky_shifting_with_mdbc_walls_matches_the_cpu() {
    // XSPH off: the correction is the shift alone; the fluid near the mDBC walls kept
    // in place (the default).
    let solver = solver_after("dam-break-lobovsky", &["dx=0.01", SHIFTING], 300);
    assert!(solver.params.shifting.is_some() && solver.params.xsph_eps == 0.0);
    check("lobovsky shifting", solver, "dynamic");
}

#[test]
fn drop_shifting_at_a_free_surface_matches_the_cpu() {
    // No walls: the free-surface ramp (S4) decides at the whole rim.
    let solver = solver_after("drop", &[SHIFTING, "shifting.free_surface=1.7"], 20);
    check("drop shifting", solver, "none");
}

#[test]
fn dam_break_shifting_leapfrog_predictor_matches_the_cpu() {
    let solver = solver_after("dam-break", &[NO_RIEMANN, "xsph.eps=0.5", SHIFTING, "time.integrator=leapfrog"], 300);
    let half = half_step(&solver);
    check_eval("dam-break shifting leapfrog predictor", solver, Eval::Predict(half), "dynamic");
}

// Monaghan's (2000) artificial pressure (src/sim/tensile.rs, T1-T3): in the pair term of
// the fluid and of the dynamic walls, with LJ walls and with none.
const TENSILE: &str = "tensile.epsilon=0.2";

#[test]
fn dam_break_artificial_pressure_matches_the_cpu() {
    let solver = solver_after("dam-break", &[NO_RIEMANN, "xsph.eps=0.5", TENSILE], 300);
    assert!(solver.params.tensile.is_some() && solver.dynamic_walls.is_some());
    check("dam-break artificial pressure", solver, "dynamic");
    check("dam-break artificial pressure, LJ", solver_after("dam-break", &[NO_RIEMANN, "xsph.eps=0.5", TENSILE, LJ], 300), "lj");
}

#[test]
fn drop_artificial_pressure_and_leapfrog_predictor_match_the_cpu() {
    check("drop artificial pressure", solver_after("drop", &[TENSILE], 20), "none");
    let solver = solver_after("dam-break", &[NO_RIEMANN, "xsph.eps=0.5", TENSILE, "time.integrator=leapfrog"], 300);
    let half = half_step(&solver);
    check_eval("dam-break artificial pressure leapfrog predictor", solver, Eval::Predict(half), "dynamic");
}

// Zhang, Hu & Adams' (2017) Riemann-solver pressure (src/sim/riemann.rs, R1-R4): the
// pair's pressure sum in the force pass (fluid pairs with the limiter, wall pairs
// without) and the pressure-jump term in the density pass.
const RIEMANN: &str = "riemann.enabled=true";
/// The dam break runs the Riemann solver by default; the other treatments' tests take
/// it out, as they were written.
const NO_RIEMANN: &str = "riemann.enabled=false";

#[test]
fn dam_break_riemann_solver_matches_the_cpu() {
    let solver = solver_after("dam-break", &[RIEMANN, "riemann.limiter=3", "viscosity.alpha=0"], 300);
    assert!(solver.params.riemann.is_some() && solver.dynamic_walls.is_some());
    check("dam-break Riemann", solver, "dynamic");
    check("dam-break Riemann, LJ", solver_after("dam-break", &[RIEMANN, "riemann.limiter=3", LJ], 300), "lj");
    check("dam-break Riemann, limiter 10", solver_after("dam-break", &[RIEMANN, "riemann.limiter=10"], 300), "dynamic");
    // The paper's form: the limiter on approaching pairs (FLAG_RIEMANN_SEPARATING clear).
    let approaching = solver_after("dam-break", &[RIEMANN, "riemann.limiter=10", "riemann.dissipation=approaching"], 300);
    assert!(approaching.params.riemann.is_some_and(|r| r.approaching));
    check("dam-break Riemann, approaching", approaching, "dynamic");
}

#[test]
fn lobovsky_riemann_solver_with_mdbc_walls_matches_the_cpu() {
    let solver = solver_after("dam-break-lobovsky", &[RIEMANN, "dx=0.01"], 400);
    assert!(solver.dynamic_walls.as_ref().is_some_and(|w| w.is_mdbc()));
    check("lobovsky Riemann mDBC", solver, "dynamic");
}

#[test]
fn drop_riemann_solver_summation_and_leapfrog_predictor_match_the_cpu() {
    check("drop Riemann", solver_after("drop", &[RIEMANN], 20), "none");
    check("drop Riemann, summation", solver_after("drop", &[RIEMANN, "density.mode=summation"], 20), "none");
    let solver = solver_after("dam-break", &[RIEMANN, "riemann.limiter=3", "time.integrator=leapfrog"], 300);
    let half = half_step(&solver);
    check_eval("dam-break Riemann leapfrog predictor", solver, Eval::Predict(half), "dynamic");
}

/// The pressure floor (F1, `eos.pressure_floor`) in every pass that reads a pressure:
/// the fluid's EOS beside DBC and mDBC walls (whose own pressure is max(P, 0) anyway),
/// the Riemann solver's pair pressure and its density term, on states with particles
/// under the floor, so it acts.
#[test]
fn the_pressure_floor_matches_the_cpu() {
    let tension = |s: &Solver| {
        let free = Eos { floor: Eos::NO_FLOOR, ..s.params.eos };
        s.fluid.rho.iter().filter(|&&r| free.pressure(r) < s.params.eos.floor).count()
    };
    let dam = solver_after("dam-break", &["eos.pressure_floor=0"], 300);
    assert!(dam.params.eos.has_floor() && tension(&dam) > 0, "the dam break has particles under the floor");
    check("dam-break pressure floor", dam, "dynamic");
    let lobovsky = solver_after("dam-break-lobovsky", &["dx=0.01", "eos.pressure_floor=-20"], 400);
    assert!(lobovsky.params.riemann.is_some() && tension(&lobovsky) > 0, "Lobovsky has particles under the floor");
    check("lobovsky pressure floor, mDBC, Riemann", lobovsky, "dynamic");
    let drop = solver_after("drop", &["eos.pressure_floor=0", "density.mode=summation"], 20);
    check("drop pressure floor, summation", drop, "none");
}
