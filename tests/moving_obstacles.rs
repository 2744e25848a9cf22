//! Moving obstacles (`obstacle.N.motion`): a rigid translation of the
//! obstacle's wall particles, linear or oscillating, validated by name; the walls stand
//! where the motion puts them at every step, sorted, with the body's velocity; a failed
//! step and a saved state put them back; the paddle of `wave-tank` makes waves, as high
//! as Biesel's piston theory says within 10 % (measured 3.8 % under); the GPU
//! solver runs it as the CPU does with either integrator (the walls placed on the host
//! between steps).

use glam::Vec2;
use sphlab::scene::{self, obstacle::Motion};
use sphlab::sim::Solver;
use sphlab::stepper::{SavedState, Stepper};

fn load(name: &str, sets: &[&str]) -> Result<scene::Scene, String> {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    scene::load(name, &sets).map_err(|e| e.to_string())
}

fn refused(sets: &[&str], needles: &[&str]) {
    let m = load("wave-tank", sets).expect_err(&format!("{sets:?} was accepted"));
    for n in needles {
        assert!(m.contains(n), "error `{m}` does not mention `{n}`");
    }
}

/// The still pool of `wave-tank` with obstacle 0 (the paddle) given `motion`, coarse.
fn paddle(motion: &str, extra: &[&str]) -> scene::Scene {
    let m = format!("obstacle.0.motion={motion}");
    let mut sets = vec!["dx=0.04", m.as_str()];
    sets.extend_from_slice(extra);
    load("wave-tank", &sets).expect("scene")
}

#[test]
fn bad_motions_are_refused_naming_the_field() {
    refused(&["obstacle.0.motion={ kind = \"oscillate\", amplitude = [0.025, 0.0], period = 0.0 }"], &["obstacle.0.motion.period"]);
    refused(
        &["obstacle.0.motion={ kind = \"oscillate\", amplitude = [nan, 0.0], period = 1.0 }"],
        &["obstacle.0.motion.amplitude", "finite"],
    );
    refused(
        &["obstacle.0.motion={ kind = \"oscillate\", amplitude = [0.2, 0.0], period = 1.0 }"],
        &["obstacle.0.motion", "inside the tank"],
    );
    refused(&["obstacle.0.motion={ kind = \"linear\", velocity = [1.0, 0.0] }"], &["obstacle.0.motion", "time.end", "inside the tank"]);
    refused(
        &["obstacle.0.motion={ kind = \"linear\", velocity = [0.1, 0.0], start = 2.0, stop = 1.0 }"],
        &["obstacle.0.motion.stop", "after"],
    );
    refused(&["obstacle.0.motion={ kind = \"linear\", velocity = [1e9, 0.0] }"], &["obstacle.0.motion.velocity"]);
    refused(&["obstacle.0.motion={ kind = \"spin\" }"], &["spin"]);
    refused(&["obstacle.0.motion={ kind = \"oscillate\", amplitude = [0.01, 0.0], period = 1.0, phase = 0.5 }"], &["phase"]);
    // The block moved beside the beach: their boxes overlap.
    refused(
        &["obstacle.1.max=[3.4, 0.2]", "obstacle.1.motion={ kind = \"linear\", velocity = [0.0, 0.01] }"],
        &["obstacle.1.motion", "overlaps obstacle.2"],
    );
}

#[test]
fn a_motion_offset_and_velocity_agree() {
    let motions = [
        Motion::Linear { velocity: [0.3, -0.1], start: 0.5, stop: Some(2.0) },
        Motion::Linear { velocity: [0.3, -0.1], start: 0.0, stop: None },
        Motion::Oscillate { amplitude: [0.025, 0.01], period: 1.3 },
    ];
    for m in motions {
        for k in 0..40 {
            let t = 0.07 * k as f64 + 0.013;
            let h = 1e-4;
            let fd = (m.offset(t + h, 2.5) - m.offset(t - h, 2.5)) / (2.0 * h as f32);
            assert!(
                (fd - m.velocity(t, 2.5)).length() < 2e-3,
                "{m:?} at t = {t}: d offset/dt {fd} against velocity {}",
                m.velocity(t, 2.5)
            );
        }
        assert!(m.offset(0.0, 2.5).length() < 1e-7, "{m:?} starts at its place");
    }
    let stopped = Motion::Linear { velocity: [0.3, 0.0], start: 0.5, stop: Some(2.0) };
    assert!((stopped.offset(5.0, 9.0) - Vec2::new(0.45, 0.0)).length() < 1e-6, "stops at stop");
}

/// Obstacle 0's wall particles of `solver`: (rest-free) positions and velocities.
fn body_particles(solver: &Solver, s: &scene::Scene, offset: Vec2) -> (usize, Vec<Vec2>) {
    let walls = solver.dynamic_walls.as_ref().expect("walls");
    let (lo, hi) = s.obstacle[0].bounds();
    let inside: Vec<usize> = (0..walls.len())
        .filter(|&i| walls.pos[i].cmpge(lo + offset - 1e-4).all() && walls.pos[i].cmple(hi + offset + 1e-4).all())
        .collect();
    (inside.len(), inside.iter().map(|&i| walls.vel[i]).collect())
}

#[test]
fn the_paddle_stands_where_its_motion_puts_it_sorted_at_every_step() {
    let s = paddle("{ kind = \"oscillate\", amplitude = [0.025, 0.0], period = 0.5 }", &[]);
    let motion = *s.obstacle[0].motion();
    let mut solver = Solver::new(&s).expect("solver");
    let (at_rest, _) = body_particles(&solver, &s, Vec2::ZERO);
    assert!(at_rest > 20, "the paddle has {at_rest} wall particles");
    let walls0 = solver.dynamic_walls.as_ref().unwrap().len();
    let mut moved = false;
    while solver.time_secs() < 0.3 {
        solver.step(None).expect("step");
        let t = solver.time_secs();
        let d = motion.offset(t, s.time.end);
        let v = motion.velocity(t, s.time.end);
        let (count, vels) = body_particles(&solver, &s, d);
        assert_eq!(count, at_rest, "t = {t}: {count} of the paddle's {at_rest} particles where the motion puts it ({d})");
        assert!(vels.iter().all(|w| (*w - v).length() < 1e-6), "t = {t}: a paddle particle not at the paddle's velocity {v}");
        let walls = solver.dynamic_walls.as_ref().unwrap();
        assert_eq!(walls.len(), walls0);
        // Sorted by cell: each particle's cell is its grid cell, in cell order.
        for i in 0..walls.len() {
            assert_eq!(walls.grid.cell_of[i], walls.grid.cell_index(walls.pos[i]), "t = {t}: wall particle {i} binned in the wrong cell");
        }
        assert!(walls.grid.cell_of.windows(2).all(|c| c[0] <= c[1]), "t = {t}: the walls are not in cell order");
        moved |= d.x.abs() > 0.02;
        assert!(solver.fluid.pos.iter().all(|p| !s.obstacle[0].contains(*p - d)), "t = {t}: fluid inside the paddle");
    }
    assert!(moved, "the paddle swung");
    // The tank's walls never moved: the particles outside obstacle 0 are where they began.
    let fresh = Solver::new(&s).expect("solver");
    let fixed = |w: &sphlab::sim::dynamic_boundary::DynamicWalls| {
        let (lo, hi) = (Vec2::new(0.0, 0.0), Vec2::new(0.3, 0.8));
        let mut v: Vec<[u32; 2]> =
            w.pos.iter().filter(|p| !(p.cmpge(lo).all() && p.cmple(hi).all())).map(|p| [p.x.to_bits(), p.y.to_bits()]).collect();
        v.sort();
        v
    };
    assert_eq!(fixed(solver.dynamic_walls.as_ref().unwrap()), fixed(fresh.dynamic_walls.as_ref().unwrap()));
}

#[test]
fn a_box_pushed_through_still_water_pushes_it_and_keeps_it_out() {
    // No gravity: the paddle moves right at 0.2 m/s into the pool for 0.6 s.
    let s = paddle("{ kind = \"linear\", velocity = [0.2, 0.0], stop = 0.6 }", &["gravity=[0.0, 0.0]", "eos.c0=10.0", "time.end=1.0"]);
    let mut solver = Solver::new(&s).expect("solver");
    let mass0 = solver.fluid.total_mass();
    while solver.time_secs() < 0.6 {
        solver.step(None).expect("the run stays sound");
        let d = Vec2::new(0.2 * solver.time_secs().min(0.6) as f32, 0.0);
        let inside = solver.fluid.pos.iter().filter(|p| s.obstacle[0].contains(**p - d)).count();
        assert_eq!(inside, 0, "t = {}: {inside} fluid particles inside the moving box", solver.time_secs());
    }
    let px = solver.fluid.momentum().x;
    let mass = solver.fluid.total_mass();
    println!("x momentum after 0.6 s of pushing: {px:.3} kg m/s per m");
    // The box swept 0.12 m x 0.4 m of water at 0.2 m/s: of order rho A v = 1000 x 0.048 x 0.2.
    assert!(px > 2.0, "the water was pushed the box's way: momentum {px}");
    assert!((mass - mass0).abs() < 1e-9 * mass0, "mass is only permuted: {mass} against {mass0}");
}

#[test]
fn a_failed_step_and_a_saved_state_put_the_moving_walls_back() {
    let s = paddle("{ kind = \"oscillate\", amplitude = [0.025, 0.0], period = 0.5 }", &[]);
    let mut solver = Solver::new(&s).expect("solver");
    for _ in 0..30 {
        solver.step(None).expect("step");
    }
    let snapshot = |s: &Solver| {
        let w = s.dynamic_walls.as_ref().unwrap();
        (w.pos.clone(), w.vel.clone(), w.rho.clone(), w.drho.clone(), w.grid.cell_start.clone(), s.time_secs())
    };
    let before = snapshot(&solver);
    // A density guard no step can meet: the step fails and must leave everything as it was.
    solver.params.max_density_error = 1e-9;
    solver.step(None).expect_err("the guard fails the step");
    assert!(before == snapshot(&solver), "a failed step moved the walls or their densities");
    solver.params.max_density_error = s.time.max_density_error;
    // A saved state taken now, restored after more steps, brings the walls' densities
    // back with their particles.
    let saved = SavedState::of(&solver);
    let mut stepper = Stepper::cpu(solver);
    stepper.advance(None, 25, None).expect("steps");
    stepper.restore(&saved).expect("restore");
    let after = snapshot(stepper.host());
    assert_eq!(before.0, after.0, "positions after the restore");
    assert_eq!(before.2, after.2, "densities after the restore");
    assert_eq!(before.3, after.3, "density rates after the restore");
}

#[test]
fn the_wave_tanks_paddle_makes_waves_over_the_still_level() {
    let s = load("wave-tank", &["dx=0.04", "time.end=2.0"]).expect("scene");
    let mut solver = Solver::new(&s).expect("solver");
    let crest = |solver: &Solver| solver.fluid.pos.iter().filter(|p| (0.6..1.2).contains(&p.x)).map(|p| p.y).fold(0.0f32, f32::max);
    let still = crest(&solver);
    let mut highest = still;
    while solver.time_secs() < 2.0 {
        solver.step(None).expect("the run stays sound");
        highest = highest.max(crest(&solver));
    }
    println!("top particle 0.6-1.2 m downstream: {still:.3} m at rest, {highest:.3} m at most over 2 s");
    // Biesel's piston theory: H = 7.7 cm, a crest 3.9 cm over the still level (the
    // coarse dx = 4 cm here resolves it to about a particle).
    assert!(highest > still + 0.02, "no wave: the top particle rose {} m", highest - still);
    // The same tank with the paddle fixed stays within a particle of its level.
    let fixed = load("wave-tank", &["dx=0.04", "time.end=2.0", "obstacle.0.motion={ kind = \"fixed\" }"]).expect("scene");
    let mut calm = Solver::new(&fixed).expect("solver");
    let mut calm_top = crest(&calm);
    while calm.time_secs() < 2.0 {
        calm.step(None).expect("step");
        calm_top = calm_top.max(crest(&calm));
    }
    assert!(
        highest - still > 2.0 * (calm_top - still),
        "the paddle's wave {} against the still tank's rise {}",
        highest - still,
        calm_top - still
    );
}

/// `sphlab run` of `s` to 0.6 s on both solvers: the wave tank's probes agree within
/// `bound` (relative, at least 100 Pa's worth).
fn probes_agree(s: &scene::Scene, bound: f64, what: &str) {
    let opts = |backend| sphlab::run::RunOptions { end_secs: Some(0.6), backend, ..Default::default() };
    let cpu = sphlab::run::run(s, &opts(sphlab::run::Backend::Cpu)).expect("cpu");
    let gpu = sphlab::run::run(s, &opts(sphlab::run::Backend::Gpu)).expect("gpu");
    for probe in ["floor_1m", "block_face"] {
        let (c, g) = (cpu.summary.final_probes[probe], gpu.summary.final_probes[probe]);
        println!("{what}: {probe} at 0.6 s: CPU {c:.2} Pa, GPU {g:.2} Pa");
        assert!((c - g).abs() < bound * c.abs().max(100.0), "{what}: {probe}: CPU {c} against GPU {g}");
    }
}

#[test]
fn the_gpu_runs_the_moving_paddle_as_the_cpu_does() {
    let Some(ctx) = sphlab::gpu::gpu_for_tests() else { return };
    let s = load("wave-tank", &["dx=0.04"]).expect("scene");
    // Observed within 3e-5.
    probes_agree(&s, 3e-4, "symplectic Euler");
    // The walls stand in the same place on both, in the same order, at the same time.
    let mut cpu_stepper = Stepper::cpu(Solver::new(&s).unwrap());
    let mut gpu_stepper = Stepper::gpu(&ctx, Solver::new(&s).unwrap()).expect("gpu");
    cpu_stepper.advance(None, 40, None).expect("cpu steps");
    gpu_stepper.advance(None, 40, None).expect("gpu steps");
    let (c, g) = (cpu_stepper.state().unwrap().clone(), gpu_stepper.state().unwrap().clone());
    let (cw, gw) = (c.dynamic_walls.as_ref().unwrap(), g.dynamic_walls.as_ref().unwrap());
    println!("after 40 steps: t = {} s on the CPU, {} s on the GPU", c.time_secs(), g.time_secs());
    assert!((c.time_secs() - g.time_secs()).abs() < 1e-6 * c.time_secs());
    let worst = cw.pos.iter().zip(&gw.pos).map(|(a, b)| a.distance(*b)).fold(0.0f32, f32::max);
    assert!(worst < 1e-5, "the walls differ by up to {worst} m");
    let drho = cw.rho.iter().zip(&gw.rho).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
    assert!(drho < 0.05, "the walls' densities differ by up to {drho} kg/m^2");
}

#[test]
fn the_gpu_runs_the_moving_paddle_with_the_leapfrog_as_the_cpu_does() {
    // The leapfrog evaluates at the end of its step: the walls go up placed at t + dt.
    let Some(ctx) = sphlab::gpu::gpu_for_tests() else { return };
    let s = load("wave-tank", &["dx=0.04", "time.integrator=\"leapfrog\""]).expect("scene");
    // Observed within 1e-5 (the GPU's first walls' densities once went up stale from
    // the host: 3e-4 then).
    probes_agree(&s, 1e-4, "leapfrog");
    let mut cpu_stepper = Stepper::cpu(Solver::new(&s).unwrap());
    let mut gpu_stepper = Stepper::gpu(&ctx, Solver::new(&s).unwrap()).expect("gpu");
    for k in 0..4 {
        let n = if k == 0 { 1 } else { 10 };
        cpu_stepper.advance(None, n, None).expect("cpu steps");
        gpu_stepper.advance(None, n, None).expect("gpu steps");
        let (c, g) = (cpu_stepper.state().unwrap().clone(), gpu_stepper.state().unwrap().clone());
        let (cw, gw) = (c.dynamic_walls.as_ref().unwrap(), g.dynamic_walls.as_ref().unwrap());
        let worst = cw.pos.iter().zip(&gw.pos).map(|(a, b)| a.distance(*b)).fold(0.0f32, f32::max);
        let drho = cw.rho.iter().zip(&gw.rho).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
        let ddrho = cw.drho.iter().zip(&gw.drho).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
        println!(
            "after {} steps: t {} / {}, walls pos {worst:.2e}, rho {drho:.2e}, drho {ddrho:.2e}",
            c.steps(),
            c.time_secs(),
            g.time_secs()
        );
        assert!(worst < 1e-5 && drho < 1e-3, "after {} steps the walls differ: {worst} m, {drho} kg/m^2", c.steps());
    }
}

#[test]
fn a_box_carried_along_with_the_water_leaves_it_undisturbed() {
    // Galilean invariance: water and a box inside it moving together at 0.2 m/s, no
    // gravity. Every relative velocity is 0, so with the wall's velocity in the wall
    // terms nothing changes: no density rate, no force. Walls read as at rest would
    // compress the water ahead of the box and drag it.
    let text = r#"
        name = "carried"
        case = "custom"
        dx = 0.02
        rest_density = 1000.0
        gravity = [0.0, 0.0]
        [eos]
        c0 = 10.0
        [viscosity]
        alpha = 0.1
        [time]
        mode = "fixed"
        dt = 2e-4
        end = 0.5
        output_every = 0.1
        [tank]
        min = [0.0, 0.0]
        max = [4.0, 2.0]
        [boundary]
        model = "dynamic"
        [[fluid]]
        shape = "box"
        min = [1.0, 0.5]
        max = [1.6, 1.1]
        initial = { kind = "uniform", velocity = [0.2, 0.0] }
        [[obstacle]]
        shape = "box"
        min = [1.2, 0.7]
        max = [1.4, 0.9]
        motion = { kind = "linear", velocity = [0.2, 0.0] }
    "#;
    let s = scene::from_toml("carried", text, &[]).expect("scene");
    let mut solver = Solver::new(&s).expect("solver");
    let rho0 = s.rest_density;
    while solver.time_secs() < 0.3 {
        solver.step(None).expect("step");
    }
    let dv = solver.fluid.vel.iter().map(|v| (*v - Vec2::new(0.2, 0.0)).length()).fold(0.0f32, f32::max);
    let drho = solver.fluid.rho.iter().map(|r| (r - rho0).abs() / rho0).fold(0.0f32, f32::max);
    let walls = solver.dynamic_walls.as_ref().unwrap();
    let wall_drho = walls.rho.iter().map(|r| (r - rho0).abs() / rho0).fold(0.0f32, f32::max);
    println!("after 0.3 s: max |v - v_box| {dv:.2e} m/s, max density error fluid {drho:.2e}, walls {wall_drho:.2e}");
    assert!(dv < 1e-4, "the water was disturbed: |v - 0.2| up to {dv} m/s");
    assert!(drho < 1e-5 && wall_drho < 1e-5, "densities moved: fluid {drho}, walls {wall_drho}");
    // The same on the GPU solver (the walls' velocity in its density, wall and force passes).
    let Some(ctx) = sphlab::gpu::gpu_for_tests() else { return };
    let mut gpu = Stepper::gpu(&ctx, Solver::new(&s).expect("solver")).expect("gpu");
    gpu.advance(Some(0.3), u64::MAX, None).expect("gpu steps");
    let g = gpu.state().expect("state");
    let dv = g.fluid.vel.iter().map(|v| (*v - Vec2::new(0.2, 0.0)).length()).fold(0.0f32, f32::max);
    let wall_drho = g.dynamic_walls.as_ref().unwrap().rho.iter().map(|r| (r - rho0).abs() / rho0).fold(0.0f32, f32::max);
    println!("GPU after {} s: max |v - v_box| {dv:.2e} m/s, walls' density error {wall_drho:.2e}", g.time_secs());
    assert!(dv < 1e-4 && wall_drho < 1e-5, "the GPU disturbed the water: |v - 0.2| up to {dv} m/s, walls {wall_drho}");
}

/// The free surface at x0 (m): the top of the highest fluid particle within dx/2 of x0
/// (its centre + dx/2), m.
fn surface_at(solver: &Solver, x0: f32, dx: f32) -> f32 {
    solver.fluid.pos.iter().filter(|p| (p.x - x0).abs() < 0.5 * dx).map(|p| p.y + 0.5 * dx).fold(0.0f32, f32::max)
}

#[test]
fn the_wave_tanks_waves_are_as_high_as_biesels_piston_theory_says() {
    // Linear wavemaker theory for a piston (Biesel; Dean & Dalrymple 1991, ch. 6):
    // H/S = 2 (cosh 2kd - 1) / (sinh 2kd + 2kd), with k from w^2 = g k tanh(kd).
    let (d, period, stroke) = (0.4f64, 1.0f64, 0.05f64);
    let w = std::f64::consts::TAU / period;
    let mut k = w * w / 9.81;
    for _ in 0..100 {
        k = w * w / (9.81 * (k * d).tanh());
    }
    let kd = k * d;
    let biesel = stroke * 2.0 * ((2.0 * kd).cosh() - 1.0) / ((2.0 * kd).sinh() + 2.0 * kd);
    let s = load("wave-tank", &[]).expect("scene");
    let mut solver = Solver::new(&s).expect("solver");
    // A gauge 0.8 m from the paddle's face: past its evanescent modes (~d), before the
    // beach's reflection returns (about 6 s).
    let (x0, dx) = (1.0f32, s.dx);
    let (mut top, mut bottom) = (f32::MIN, f32::MAX);
    let mut heights = Vec::new();
    let mut next = 2.0;
    while solver.time_secs() < 4.5 {
        solver.step(Some(0.01)).expect("the run stays sound");
        if solver.time_secs() >= 2.0 {
            let eta = surface_at(&solver, x0, dx);
            (top, bottom) = (top.max(eta), bottom.min(eta));
            if solver.time_secs() >= next + period {
                heights.push((top - bottom) as f64);
                (top, bottom, next) = (f32::MIN, f32::MAX, next + period);
            }
        }
    }
    let measured = heights.iter().sum::<f64>() / heights.len() as f64;
    println!(
        "wave height at x = {x0} m over t = 2-4.5 s: {:.4} m (periods: {heights:.4?}); Biesel: {biesel:.4} m (kd = {kd:.3}); ratio {:.3}",
        measured,
        measured / biesel
    );
    // Measured: 0.966 (7.42 cm against 7.67 cm, dx = 2 cm; 0.962 without the Riemann solver).
    assert!((measured / biesel - 1.0).abs() < 0.1, "the waves are {measured} m high against Biesel's {biesel} m");
}

#[test]
fn an_emitter_in_a_moving_obstacles_path_is_refused() {
    // The paddle sweeps x in [0.075, 0.225]: an emitter beside it at rest, in its path
    // (the box reaches 0.7 m up), is refused; one clear of the path is taken.
    let emitter =
        |x: f32| format!("emitter=[{{ at = [{x}, 0.6], direction = [0.0, -1.0], width = 0.02, speed = 0.5, start = 0.0, stop = 1.0 }}]");
    let m = load("wave-tank", &[&emitter(0.215)]).expect_err("an emitter in the paddle's path");
    assert!(m.contains("emitter.0.at") && m.contains("path of obstacle.0"), "{m}");
    load("wave-tank", &[&emitter(1.0)]).expect("an emitter clear of it");
}

/// The GPU's replay keeps the state before a failed step; the host puts its walls back
/// at that time (the leapfrog's went up placed at t + dt). (A wall particle rarely
/// changes cell in one step, so the order's part of this is the CPU test's above.)
#[test]
fn a_failed_gpu_step_leaves_the_moving_walls_as_they_were() {
    let Some(ctx) = sphlab::gpu::gpu_for_tests() else { return };
    for integrator in ["symplectic-euler", "leapfrog"] {
        let i = format!("time.integrator=\"{integrator}\"");
        let s = load("wave-tank", &["dx=0.04", &i]).expect("scene");
        let mut stepper = Stepper::gpu(&ctx, Solver::new(&s).unwrap()).expect("gpu");
        stepper.advance(None, 20, None).expect("steps");
        let snapshot = |st: &mut Stepper| {
            let h = st.state().unwrap();
            let w = h.dynamic_walls.as_ref().unwrap();
            (w.pos.clone(), w.rho.clone(), h.time_secs())
        };
        let before = snapshot(&mut stepper);
        let mut params = stepper.params().clone();
        params.max_density_error = 1e-9;
        stepper.set_params(params).expect("the guard's bound in place");
        stepper.advance(None, 1, None).expect_err("the guard fails the step");
        let after = snapshot(&mut stepper);
        assert!(before.2 == after.2, "{integrator}: the clock moved");
        assert!(before.0 == after.0, "{integrator}: a failed step moved the walls");
        assert!(before.1 == after.1, "{integrator}: a failed step changed the walls' densities");
    }
}
