//! Solid obstacles inside the tank (`[[obstacle]]`, fixed ones so
//! far): validated by name, walls of the scene's particle model on both solvers, no
//! fluid inside them, at rest in still water, and nothing goes through them.

use glam::Vec2;
use sphlab::scene::{self, obstacle::Obstacle};
use sphlab::sim::setup::mdbc_ghost;
use sphlab::sim::Solver;

fn load(sets: &[&str]) -> Result<scene::Scene, String> {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    scene::load("dam-break-obstacle", &sets).map_err(|e| e.to_string())
}

fn refused(sets: &[&str], needles: &[&str]) {
    let m = load(sets).expect_err(&format!("{sets:?} was accepted"));
    for n in needles {
        assert!(m.contains(n), "error `{m}` does not mention `{n}`");
    }
}

#[test]
fn bad_obstacles_are_refused_naming_the_field() {
    refused(&["obstacle.0.max=[56.0, nan]"], &["obstacle.0.max", "finite"]);
    refused(&["obstacle.0.max=[40.0, 4.0]"], &["obstacle.0.max", "must exceed"]);
    refused(&["obstacle.0.max=[90.0, 4.0]"], &["obstacle.0", "inside the tank"]);
    refused(&["obstacle.0.max=[50.2, 4.0]"], &["obstacle.0", "at least dx"]);
    refused(&["obstacle.0.radius=2.0"], &["radius", "box"]);
    refused(&["obstacle.0.motion={ kind = \"linear\", velocity = [10.0, 0.0] }"], &["obstacle.0.motion", "inside the tank"]);
    refused(&["boundary.model=\"lennard-jones\""], &["boundary.model", "obstacle.0", "dynamic"]);
    refused(&["obstacle.0={ shape = \"circle\", centre = [50.0, 3.0], radius = -1.0 }"], &["obstacle.0.radius", "> 0"]);
    refused(&["obstacle.0={ shape = \"polygon\", points = [[50.0, 1.0], [50.0, 5.0], [55.0, 1.0]] }"], &["obstacle.0.points", "clockwise"]);
    refused(
        &["obstacle.0={ shape = \"polygon\", points = [[50.0, 1.0], [55.0, 5.0], [55.0, 1.0], [50.0, 5.0]] }"],
        &["obstacle.0.points", "cross"],
    );
    refused(&["obstacle.0={ shape = \"polygon\", points = [[50.0, 1.0], [55.0, 1.0]] }"], &["obstacle.0.points", "3 corners"]);
}

#[test]
fn an_obstacle_holds_wall_particles_to_the_supports_depth_and_no_fluid() {
    for shape in [
        "{ shape = \"box\", min = [6.0, 0.0], max = [14.0, 6.0] }",
        "{ shape = \"circle\", centre = [10.0, 20.0], radius = 4.0 }",
        "{ shape = \"polygon\", points = [[4.0, 2.0], [16.0, 2.0], [10.0, 12.0]] }",
    ] {
        // Inside the water column, so the fluid there must go.
        let s = load(&[&format!("obstacle.0={shape}")]).expect("scene");
        let o = &s.obstacle[0];
        let solver = Solver::new(&s).expect("solver");
        assert!(solver.fluid.pos.iter().all(|p| !o.contains(*p)), "{shape}: fluid inside the obstacle");
        let walls = solver.dynamic_walls.as_ref().expect("dynamic walls");
        let inside: Vec<Vec2> = walls.pos.iter().copied().filter(|p| o.contains(*p)).collect();
        let depth = (solver.params.support() / s.dx).ceil() * s.dx;
        assert!(!inside.is_empty(), "{shape}: no wall particle in the obstacle");
        assert!(
            inside.iter().all(|p| o.nearest_surface(*p).distance(*p) <= depth + 1e-4),
            "{shape}: a wall particle deeper than the support"
        );
        // Every lattice point within the support's depth is a wall particle: the
        // fluid outside sees a full kernel of wall.
        let (lo, hi) = o.bounds();
        let mut expected = 0;
        let tank_lo = Vec2::from(s.tank.as_ref().unwrap().min);
        for j in 0..((hi.y - tank_lo.y) / s.dx).ceil() as i32 {
            for i in 0..((hi.x - tank_lo.x) / s.dx).ceil() as i32 {
                let p = tank_lo + Vec2::new((i as f32 + 0.5) * s.dx, (j as f32 + 0.5) * s.dx);
                if p.x >= lo.x && p.y >= lo.y && o.contains(p) && o.nearest_surface(p).distance(p) <= depth {
                    expected += 1;
                }
            }
        }
        assert_eq!(inside.len(), expected, "{shape}");
        // Fluid mass: the column less what the obstacle took.
        let taken = s.fluid.iter().map(|b| b.area()).sum::<f64>() * 1000.0 - solver.fluid.total_mass();
        assert!(taken > 0.0, "{shape}: no fluid was removed");
        // The size check counts what the solver allocates.
        let sizes = s.sizes();
        assert_eq!((sizes.fluid_particles, sizes.wall_particles), (solver.num_fluid() as f64, solver.num_walls() as f64), "{shape}");
    }
}

#[test]
fn mdbc_ghost_nodes_mirror_an_obstacles_particles_across_its_surface() {
    let o = Obstacle::Box { min: [50.0, 0.0], max: [56.0, 4.0], motion: Default::default() };
    let (lo, hi) = (Vec2::ZERO, Vec2::new(80.0, 80.0));
    // Inside the block, 0.25 m below its top: mirrored 0.25 m above it.
    let g = mdbc_ghost(Vec2::new(53.0, 3.75), lo, hi, std::slice::from_ref(&o));
    assert!((g - Vec2::new(53.0, 4.25)).length() < 1e-5, "{g}");
    // 0.25 m inside its upstream face: mirrored upstream.
    let g = mdbc_ghost(Vec2::new(50.25, 2.0), lo, hi, std::slice::from_ref(&o));
    assert!((g - Vec2::new(49.75, 2.0)).length() < 1e-5, "{g}");
    // A tank floor particle is mirrored across the floor, as before.
    let g = mdbc_ghost(Vec2::new(30.0, -0.25), lo, hi, std::slice::from_ref(&o));
    assert!((g - Vec2::new(30.0, 0.25)).length() < 1e-5, "{g}");
    // And mDBC scenes with obstacles build.
    let s = load(&["boundary.model=\"mdbc\""]).expect("mdbc with an obstacle");
    let solver = Solver::new(&s).expect("solver");
    assert!(solver.dynamic_walls.as_ref().is_some_and(|w| w.is_mdbc()));
}

#[test]
fn still_water_over_a_submerged_block_stays_at_rest() {
    // The hydrostatic column over a block on the floor: the water around and above it
    // must stay still (the block's wall particles start at the hydrostatic density).
    let sets: Vec<String> =
        ["obstacle=[{ shape = \"box\", min = [0.8, 0.0], max = [1.6, 1.0] }]", "time.end=1.0"].iter().map(|s| s.to_string()).collect();
    let s = scene::load("hydrostatic", &sets).expect("scene");
    let vmax_at_1s = |s: &scene::Scene| {
        let mut solver = Solver::new(s).expect("solver");
        while solver.time_secs() < 1.0 {
            solver.step(None).expect("step");
        }
        (solver.fluid.vel.iter().map(|v| v.length()).fold(0.0f32, f32::max), solver)
    };
    let (vmax, solver) = vmax_at_1s(&s);
    // The plain column's own start-up transient is the yardstick.
    let (plain, _) = vmax_at_1s(&scene::load("hydrostatic", &["time.end=1.0".to_string()]).expect("scene"));
    println!("max speed after 1 s: {vmax:.4} m/s over the block, {plain:.4} m/s without it");
    assert!(vmax < 1.5 * plain + 0.01, "the block stirs the still water: {vmax} m/s against {plain} m/s");
    let o = &s.obstacle[0];
    assert!(solver.fluid.pos.iter().all(|p| !o.contains(*p)));
}

#[test]
fn the_surge_jets_over_the_block_and_nothing_goes_through_it() {
    let s = load(&["dx=1.0"]).expect("scene");
    let o = s.obstacle[0].clone();
    let mut solver = Solver::new(&s).expect("solver");
    let mut hit = false;
    while solver.time_secs() < 3.0 {
        solver.step(None).expect("the run stays sound");
        let inside = solver.fluid.pos.iter().filter(|p| o.contains(**p)).count();
        assert_eq!(inside, 0, "t = {}: {inside} fluid particles inside the block", solver.time_secs());
        hit |= solver.fluid.pos.iter().any(|p| p.x > 56.0 && p.y > 4.0);
    }
    assert!(hit, "the surge went over the block");
}

#[test]
fn the_gpu_solver_runs_an_obstacle_as_the_cpu_does() {
    let Some(ctx) = sphlab::gpu::gpu_for_tests() else { return };
    let s = load(&["dx=1.0"]).expect("scene");
    let cpu = sphlab::run::run(&s, &sphlab::run::RunOptions { end_secs: Some(2.2), ..Default::default() }).expect("cpu");
    let gpu =
        sphlab::run::run(&s, &sphlab::run::RunOptions { end_secs: Some(2.2), backend: sphlab::run::Backend::Gpu, ..Default::default() })
            .expect("gpu");
    let _ = ctx;
    let (c, g) = (cpu.summary.final_probes["block_face"], gpu.summary.final_probes["block_face"]);
    println!("block_face at 2.2 s: CPU {c:.1} Pa, GPU {g:.1} Pa");
    assert!(c > 1e4, "the surge reached the block: {c}");
    assert!((c - g).abs() < 0.05 * c.abs(), "CPU {c} against GPU {g}");
}
