//! Bad scene input gets an error that names the field and what is allowed; never a panic.

use sphlab::scene::{self, SceneError};

fn err(sets: &[&str]) -> String {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    match scene::load("dam-break", &sets) {
        Ok(_) => panic!("{sets:?} was accepted"),
        Err(e) => e.to_string(),
    }
}

fn assert_names(message: &str, needles: &[&str]) {
    for n in needles {
        assert!(message.contains(n), "error `{message}` does not mention `{n}`");
    }
}

#[test]
fn negative_zero_and_nan_lengths_name_the_field() {
    assert_names(&err(&["dx=-0.5"]), &["dx", "-0.5", "> 0"]);
    assert_names(&err(&["dx=0"]), &["dx", "> 0"]);
    assert_names(&err(&["dx=nan"]), &["dx", "NaN"]);
    assert_names(&err(&["dx=inf"]), &["dx", "finite"]);
    assert_names(&err(&["tank.max=[-1.0, 80.0]"]), &["tank.max", "must exceed"]);
    assert_names(&err(&["fluid.0.max=[20.0, nan]"]), &["fluid.0.max", "finite"]);
    assert_names(&err(&["h_over_dx=9"]), &["h_over_dx", "[0.5, 4]"]);
    assert_names(&err(&["viscosity.alpha=-1"]), &["viscosity.alpha", "[0, 100]"]);
    assert_names(&err(&["xsph.eps=2"]), &["xsph.eps", "[0, 1]"]);
    assert_names(&err(&["time.courant=0"]), &["time.courant"]);
    assert_names(&err(&["eos.c0=-3"]), &["eos.c0"]);
}

#[test]
fn unknown_keys_name_the_key_and_the_allowed_ones() {
    let m = err(&["viscosity.alph=0.2"]);
    assert_names(&m, &["alph", "alpha", "beta"]);
    let m = err(&["colour=blue"]);
    assert_names(&m, &["colour"]);
    let m = err(&["kernel=quintic"]);
    assert_names(&m, &["quintic", "wendland-c2", "gaussian", "cubic-spline"]);
    let m = err(&["fluid.3.min=[0.0, 0.0]"]);
    assert_names(&m, &["fluid.3", "out of range"]);
    let m = err(&["dx"]);
    assert_names(&m, &["KEY=VALUE"]);
}

#[test]
fn wrong_types_and_bad_files_are_errors_not_panics() {
    assert_names(&err(&["dx=\"wide\""]), &["dx"]);
    assert_names(&err(&["time=3"]), &["time"]);
    for text in ["", "dx = ", "name = 3", "[[fluid]]\nshape = \"blob\"", "\u{0}\u{1}garbage = [[["] {
        let e = scene::from_toml("test", text, &[]).expect_err(text);
        assert!(matches!(e, SceneError::Parse { .. } | SceneError::Invalid { .. }), "{text:?}: {e}");
    }
    assert!(matches!(scene::load("no-such-scene", &[]), Err(SceneError::UnknownScene(_))));
}

#[test]
fn fluid_outside_the_tank_and_huge_counts_are_refused_with_numbers() {
    assert_names(&err(&["fluid.0.max=[90.0, 40.0]"]), &["fluid.0", "inside the tank"]);
    assert_names(&err(&["dx=0.001"]), &["dx", "particles", "limit"]);
    assert_names(&err(&["case=drop"]), &["case", "circle"]);
    assert_names(&err(&["time.mode=fixed"]), &["time.dt", "required"]);
    assert_names(&err(&["eos.c0=100", "eos.b=1e6"]), &["eos.b", "not both"]);
}

#[test]
fn a_scene_with_no_motion_needs_c0() {
    let text = "name = \"still\"\ndx = 0.1\ntime = { end = 1.0, output_every = 0.1 }\ndomain = { min = [0.0, 0.0], max = [1.0, 1.0] }\n[[fluid]]\nshape = \"box\"\nmin = [0.0, 0.0]\nmax = [1.0, 1.0]\n";
    let s = scene::from_toml("still", text, &[]).unwrap();
    let e = sphlab::sim::Solver::new(&s).err().expect("c0 cannot be derived");
    assert_names(&e.to_string(), &["eos.c0", "10 v_max"]);
}
