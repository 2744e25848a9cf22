//! The app's held pointer tools driven by `--script`: push
//! moves the fluid's centroid the pushed way, pull the other; pour adds width x speed
//! / dx^2 particles a second while held; erase removes only inside its radius; pouring
//! fast into a full tank never puts NaN on screen (the guard pauses, or the run holds);
//! a box dragged through the water ends with no fluid inside it, and one yanked
//! across it at c0/10 never gives NaN.
//! On the CPU solver, and on the GPU's where an adapter exists.
#![cfg(feature = "app")]

use glam::Vec2;
use sphlab::app::lab::Lab;
use sphlab::app::script::{Script, ScriptRunner};
use sphlab::stepper::Backend;
use sphlab::ui::{StepsPerFrame, UiCommand};

/// The pour-and-drain tank without its jet and drain, with `sets` applied, stepping 10
/// steps a frame.
fn tank(sets: &[&str], gpu: Option<sphlab::gpu::GpuContext>, backend: Backend) -> Lab {
    let mut all: Vec<String> = vec!["emitter=[]".into(), "sink=[]".into()];
    all.extend(sets.iter().map(|s| s.to_string()));
    let scene = sphlab::scene::load("pour-and-drain", &all).expect("scene");
    let mut lab = Lab::with_scene("pour-and-drain", scene, gpu, backend).expect("lab");
    lab.apply(UiCommand::SetStepsPerFrame(StepsPerFrame::Fixed(10)));
    lab
}

/// The still 0.3 m pool, 2 m wide.
fn pool(gpu: Option<sphlab::gpu::GpuContext>, backend: Backend) -> Lab {
    tank(&[], gpu, backend)
}

/// Replays `script` frame by frame until simulated time `until`, calling `each` after
/// every boundary's firing.
fn replay(lab: &mut Lab, script: &str, until: f64, mut each: impl FnMut(&mut Lab)) {
    let mut runner = ScriptRunner::new(Script::parse(script, "tools.toml").expect("a valid script"));
    while lab.time_secs() < until {
        runner.fire(lab);
        each(lab);
        lab.frame();
        assert!(lab.blow_up.is_none(), "the guard tripped: {:?}", lab.blow_up);
    }
}

fn centroid(lab: &mut Lab) -> Vec2 {
    let f = &lab.state_now().expect("state").fluid;
    let m: f32 = f.mass.iter().sum();
    f.pos.iter().zip(&f.mass).map(|(p, m)| *p * *m).sum::<Vec2>() / m
}

fn push_and_pull(gpu: Option<sphlab::gpu::GpuContext>, backend: Backend) {
    for (tool, sign) in [("push", 1.0f32), ("pull", -1.0)] {
        let mut lab = pool(gpu.clone(), backend);
        let start = centroid(&mut lab);
        let script = format!(
            "[[action]]\nat = 0.0\n{tool} = {{ at = [0.3, 0.25], radius = 0.25, strength = 200.0 }}\n[[action]]\nat = 0.2\nrelease = true\n"
        );
        replay(&mut lab, &script, 0.25, |_| {});
        assert_eq!(lab.params().pointer, None, "released");
        let moved = centroid(&mut lab) - start;
        println!("{backend:?} {tool}: the centroid moved {moved}");
        assert!(sign * moved.x > 1e-3, "{tool}: the centroid moved {moved}");
    }
}

#[test]
fn push_moves_the_centroid_away_from_the_pointer_and_pull_towards_it() {
    push_and_pull(None, Backend::Cpu);
}

fn pour_counts(gpu: Option<sphlab::gpu::GpuContext>, backend: Backend) {
    let mut lab = pool(gpu, backend);
    let n0 = lab.num_fluid();
    // radius 0.05 m: a 0.1 m pour, 5 particles a row (dx = 0.02 m), a row each 0.02 s at 1 m/s.
    let script = "[[action]]\nat = 0.1\npour = { at = [1.0, 1.0], radius = 0.05, speed = 1.0 }\n[[action]]\nat = 0.3\nstop_pour = true\n";
    let (mut started, mut stopped) = (None, None);
    replay(&mut lab, script, 0.4, |lab| {
        let t = lab.time_secs();
        if started.is_none() && lab.ledger().is_some_and(|l| l.emitted_particles > 0) {
            started = Some(t);
        }
        if stopped.is_none() && t >= 0.3 {
            stopped = Some(t);
        }
    });
    let (t0, t1) = (started.expect("poured"), stopped.expect("stopped"));
    let rows = ((t1 - t0) / 0.02 + 1e-6).floor() as usize + 1;
    let l = *lab.ledger().expect("books");
    assert_eq!(l.emitted_particles as usize, 5 * rows, "pour from t = {t0} to {t1}");
    assert_eq!(lab.num_fluid(), n0 + 5 * rows);
    assert_eq!(l.removed_particles, 0);
}

#[test]
fn a_pour_adds_width_times_speed_over_dx_squared_a_second_while_held() {
    pour_counts(None, Backend::Cpu);
}

fn erase_inside(gpu: Option<sphlab::gpu::GpuContext>, backend: Backend) {
    let mut lab = pool(gpu, backend);
    replay(&mut lab, "", 0.05, |_| {});
    let (centre, radius) = (Vec2::new(1.0, 0.15), 0.1);
    let before = lab.state_now().unwrap().fluid.pos.clone();
    let inside = before.iter().filter(|p| p.distance(centre) <= radius).count();
    assert!(inside > 50);
    let mut runner =
        ScriptRunner::new(Script::parse("[[action]]\nat = 0.0\nerase = { at = [1.0, 0.15], radius = 0.1 }\n", "e.toml").unwrap());
    runner.fire(&mut lab);
    let after = lab.state_now().unwrap().fluid.pos.clone();
    assert_eq!(after.len(), before.len() - inside);
    assert!(after.iter().all(|p| p.distance(centre) > radius));
    // Exactly the others are left (the GPU keeps their order; compare as sets).
    let key = |p: &Vec2| (p.x.to_bits(), p.y.to_bits());
    let mut kept: Vec<_> = before.iter().filter(|p| p.distance(centre) > radius).map(key).collect();
    let mut left: Vec<_> = after.iter().map(key).collect();
    kept.sort_unstable();
    left.sort_unstable();
    assert_eq!(kept, left);
    assert_eq!(lab.ledger().unwrap().removed_particles as usize, inside);
}

#[test]
fn an_erase_removes_only_inside_its_radius() {
    erase_inside(None, Backend::Cpu);
}

fn brutal_pour(gpu: Option<sphlab::gpu::GpuContext>, backend: Backend) {
    // A full tank (the pool 1.3 m deep), poured into at 20 m/s just under its surface.
    let mut lab = tank(&["fluid.0.max=[2.0, 1.3]"], gpu, backend);
    let mut runner = ScriptRunner::new(
        Script::parse("[[action]]\nat = 0.0\npour = { at = [1.0, 1.2], radius = 0.2, speed = 20.0 }\n", "p.toml").unwrap(),
    );
    for _ in 0..60 {
        runner.fire(&mut lab);
        lab.frame();
        if lab.paused {
            break;
        }
    }
    let f = &lab.state_now().unwrap().fluid;
    assert!(f.pos.iter().chain(&f.vel).all(|v| v.is_finite()) && f.rho.iter().all(|r| r.is_finite()), "NaN in the state");
    println!("{backend:?}: paused {}, guard: {:?}, t = {}", lab.paused, lab.blow_up, lab.time_secs());
    assert!(lab.paused == lab.blow_up.is_some(), "paused only by the guard here");
    // The books went back with the state the guard restored.
    let n = lab.num_fluid() as i64;
    assert_eq!(lab.ledger().map_or(n, |l| l.expected_particles()), n, "the ledger after the guard");
    if lab.paused {
        // The pour went with the state: resumed, nothing pours on by itself.
        lab.apply(UiCommand::SetPaused(false));
        for _ in 0..3 {
            lab.frame();
        }
        assert_eq!(lab.num_fluid() as i64, n, "a pour nobody holds kept pouring");
    }
}

#[test]
fn pouring_fast_into_a_full_tank_never_gives_nan() {
    brutal_pour(None, Backend::Cpu);
}

#[test]
fn the_tools_on_the_gpu_solver() {
    let Some(ctx) = sphlab::gpu::gpu_for_tests() else { return };
    push_and_pull(Some(ctx.clone()), Backend::Gpu);
    pour_counts(Some(ctx.clone()), Backend::Gpu);
    erase_inside(Some(ctx.clone()), Backend::Gpu);
    brutal_pour(Some(ctx.clone()), Backend::Gpu);
    drag_through_the_pool(Some(ctx.clone()), Backend::Gpu);
    brutal_drag(Some(ctx), Backend::Gpu);
}

/// The still pool with a 0.2 m box standing above the water; dynamic walls. (With mDBC,
/// the scene's model, the film of water the sweep leaves on the box's top sinks into it
/// at about 0.05 m/s, past the first layer after 0.9 s: mDBC puts no pressure under a
/// free-surface film. Measured; a known gap of the wall model, not of the motion.)
fn pool_with_box(gpu: Option<sphlab::gpu::GpuContext>, backend: Backend) -> Lab {
    tank(&["boundary.model=\"dynamic\"", "obstacle=[{ shape = \"box\", min = [0.3, 0.6], max = [0.5, 0.8] }]"], gpu, backend)
}

/// Fluid particles inside obstacle 0 where it stands now, past its first layer of
/// wall particles (deeper than dx/2 below its surface: the layer's centres lie dx/2
/// inside it, and fluid pressed against a face sits among them for a while).
fn inside_box(lab: &mut Lab) -> usize {
    let o = lab.scene().obstacle[0].clone();
    let dx = lab.scene().dx;
    let solver = lab.state_now().expect("state");
    let offset = solver.obstacle_offset(0);
    solver.fluid.pos.iter().map(|p| *p - offset).filter(|q| o.contains(*q) && o.nearest_surface(*q).distance(*q) > 0.5 * dx).count()
}

fn drag_through_the_pool(gpu: Option<sphlab::gpu::GpuContext>, backend: Backend) {
    let mut lab = pool_with_box(gpu, backend);
    // Grab the box, plunge it 0.4 m into the pool, sweep it 1 m along as a hand would,
    // the pointer moving at 2 m/s, let go.
    let mut script = String::from("[[action]]\nat = 0.0\ndrag = [0.4, 0.7]\n");
    for k in 1..=4 {
        script += &format!("[[action]]\nat = {}\ndrag = [0.4, {}]\n", 0.05 * k as f64, 0.7 - 0.1 * k as f64);
    }
    for k in 1..=10 {
        script += &format!("[[action]]\nat = {}\ndrag = [{}, 0.3]\n", 0.2 + 0.05 * k as f64, 0.4 + 0.1 * k as f64);
    }
    script += "[[action]]\nat = 1.0\ndrop = true\n";
    let mut worst = 0;
    replay(&mut lab, &script, 1.1, |lab| {
        let n = inside_box(lab);
        if n > worst {
            println!("t = {:.3} s: {n} inside", lab.time_secs());
        }
        worst = worst.max(n)
    });
    assert_eq!(lab.on_gpu(), backend == Backend::Gpu, "the drag runs on the solver it found");
    let offset = lab.state_now().unwrap().obstacle_offset(0);
    println!("{backend:?}: the box moved by {offset}; at most {worst} fluid particles inside it on the way");
    assert!((offset - Vec2::new(1.0, -0.4)).length() < 0.01, "the box followed the pointer: offset {offset}");
    assert_eq!(inside_box(&mut lab), 0, "fluid inside the dragged box at the end");
    // Let go: it stands.
    lab.frame();
    lab.frame();
    let still = lab.state_now().unwrap().obstacle_offset(0);
    assert_eq!(still, offset, "the box moved after it was let go");
    let f = &lab.state_now().unwrap().fluid;
    assert!(f.pos.iter().chain(&f.vel).all(|v| v.is_finite()), "NaN in the state");
}

/// The box yanked across the pool at once: it goes at c0/10 (5 m/s), and the guard
/// either holds or pauses on a good state; never NaN.
fn brutal_drag(gpu: Option<sphlab::gpu::GpuContext>, backend: Backend) {
    let mut lab = pool_with_box(gpu, backend);
    let mut runner = ScriptRunner::new(
        Script::parse("[[action]]\nat = 0.0\ndrag = [0.4, 0.7]\n[[action]]\nat = 0.0\ndrag = [1.6, 0.25]\n", "d.toml").unwrap(),
    );
    for _ in 0..80 {
        runner.fire(&mut lab);
        lab.frame();
        if lab.paused {
            break;
        }
    }
    let inside = inside_box(&mut lab);
    let f = &lab.state_now().unwrap().fluid;
    assert!(f.pos.iter().chain(&f.vel).all(|v| v.is_finite()) && f.rho.iter().all(|r| r.is_finite()), "NaN in the state");
    println!("{backend:?} yanked: paused {}, guard: {:?}, t = {}, {inside} inside", lab.paused, lab.blow_up, lab.time_secs());
    assert!(lab.paused == lab.blow_up.is_some(), "paused only by the guard here");
}

#[test]
fn a_box_dragged_through_the_water_ends_with_no_fluid_inside() {
    drag_through_the_pool(None, Backend::Cpu);
}

#[test]
fn a_box_yanked_through_the_water_never_gives_nan() {
    brutal_drag(None, Backend::Cpu);
}

#[test]
fn dragging_nothing_or_an_overlapping_obstacle_is_refused_saying_why() {
    let mut lab = pool_with_box(None, Backend::Cpu);
    lab.apply(UiCommand::Drag(Some(Vec2::new(1.5, 1.2))));
    assert!(lab.message.as_deref().is_some_and(|m| m.contains("no obstacle")), "{:?}", lab.message);
    let mut lab = tank(
        &["obstacle=[{ shape = \"box\", min = [0.3, 0.6], max = [0.5, 0.8] }, { shape = \"box\", min = [0.45, 0.6], max = [0.6, 0.8] }]"],
        None,
        Backend::Cpu,
    );
    lab.apply(UiCommand::Drag(Some(Vec2::new(0.35, 0.7))));
    assert!(lab.message.as_deref().is_some_and(|m| m.contains("overlaps")), "{:?}", lab.message);
    lab.frame();
    assert_eq!(lab.state_now().unwrap().obstacle_offset(0), Vec2::ZERO);
}
