//! The app's pointer tools at the stepper (the app drives them
//! through `Stepper::set_pointer`, `start_pour` / `stop_pour` and `erase`): a push
//! moves the fluid's centroid away from the pointer, a pull towards it; a pour adds
//! width x speed / dx^2 particles a second; an erase removes exactly the fluid
//! within its radius; all counted in the ledger.

use glam::Vec2;
use sphlab::scene::flow::Emitter;
use sphlab::scene::{self, Scene};
use sphlab::sim::pointer::PointerForce;
use sphlab::sim::Solver;
use sphlab::stepper::Stepper;

fn pool() -> Scene {
    // The pour-and-drain tank without its jet and drain: a still 0.3 m pool.
    let sets: Vec<String> = ["emitter=[]", "sink=[]"].iter().map(|s| s.to_string()).collect();
    scene::load("pour-and-drain", &sets).expect("scene")
}

fn centroid(s: &Solver) -> Vec2 {
    let f = &s.fluid;
    let m: f32 = f.mass.iter().sum();
    f.pos.iter().zip(&f.mass).map(|(p, m)| *p * *m).sum::<Vec2>() / m
}

#[test]
fn a_push_moves_the_centroid_away_and_a_pull_towards() {
    let scene = pool();
    let start = centroid(&Solver::new(&scene).unwrap());
    for (strength, sign) in [(-200.0f32, 1.0f32), (200.0, -1.0)] {
        let mut st = Stepper::cpu(Solver::new(&scene).unwrap());
        // At the pool's left end, just under the surface.
        st.set_pointer(Some(PointerForce { centre: Vec2::new(0.3, 0.25), radius: 0.25, strength })).unwrap();
        st.advance(Some(0.2), u64::MAX, None).expect("steps under the tool");
        let moved = centroid(st.state().unwrap()) - start;
        println!("strength {strength}: centroid moved {moved}");
        assert!(sign * moved.x > 1e-3, "strength {strength}: centroid moved {moved}");
        // Letting go: no force on the next step.
        st.set_pointer(None).unwrap();
        assert_eq!(st.params().pointer, None);
    }
    // Without the tool the pool stays where it is.
    let mut still = Stepper::cpu(Solver::new(&scene).unwrap());
    still.advance(Some(0.2), u64::MAX, None).unwrap();
    let drift = centroid(still.state().unwrap()) - start;
    assert!(drift.x.abs() < 2e-4, "the still pool drifted {drift}");
}

#[test]
fn a_pour_adds_its_rate_and_stops() {
    let scene = pool();
    let mut st = Stepper::cpu(Solver::new(&scene).unwrap());
    let n0 = st.num_fluid();
    st.advance(Some(0.1), u64::MAX, None).unwrap();
    let e = Emitter { at: [1.0, 1.0], direction: [0.0, -1.0], width: 0.1, speed: 1.0, start: 0.0, stop: None };
    let index = st.start_pour(&scene, e).unwrap();
    // The first row at once: 5 particles (0.1 m / 0.02 m).
    assert_eq!(st.num_fluid(), n0 + 5);
    st.advance(Some(0.3), u64::MAX, None).unwrap();
    // Rows at 0.1, 0.12, ..., 0.3: 11 rows, 250 particles a second.
    assert_eq!(st.num_fluid(), n0 + 55);
    st.stop_pour(index);
    st.advance(Some(0.4), u64::MAX, None).unwrap();
    assert_eq!(st.num_fluid(), n0 + 55);
    let l = st.ledger().unwrap();
    assert_eq!(l.emitted_particles, 55);
    assert_eq!(l.initial_particles, n0);
}

#[test]
fn an_erase_removes_only_inside_its_radius() {
    let scene = pool();
    let mut st = Stepper::cpu(Solver::new(&scene).unwrap());
    st.advance(Some(0.05), u64::MAX, None).unwrap();
    let (centre, radius) = (Vec2::new(1.0, 0.15), 0.1);
    let before: Vec<Vec2> = st.state().unwrap().fluid.pos.clone();
    let inside = before.iter().filter(|p| p.distance(centre) <= radius).count();
    assert!(inside > 50);
    let gone = st.erase(&scene, centre, radius).unwrap();
    assert_eq!(gone, inside);
    let after = &st.state().unwrap().fluid.pos;
    assert_eq!(after.len(), before.len() - inside);
    assert!(after.iter().all(|p| p.distance(centre) > radius));
    let l = st.ledger().unwrap();
    assert_eq!(l.removed_particles as usize, inside);
    let mass_now = st.state().unwrap().fluid.total_mass();
    assert!((mass_now - st.ledger().unwrap().expected_mass()).abs() < 1e-6 * mass_now);
}
