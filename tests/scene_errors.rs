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
    assert_names(&err(&["shifting.coefficient=-1"]), &["shifting.coefficient", "[0, 10]"]);
    assert_names(&err(&["shifting.coefficient=nan"]), &["shifting.coefficient", "NaN"]);
    assert_names(&err(&["shifting.free_surface=2.5"]), &["shifting.free_surface", "[0, 1.9]"]);
    assert_names(&err(&["shifting.coeficient=2"]), &["coeficient", "coefficient", "free_surface"]);
    assert_names(&err(&["tensile.epsilon=-0.2"]), &["tensile.epsilon", "[0, 1]"]);
    assert_names(&err(&["tensile.epsilon_positive=inf"]), &["tensile.epsilon_positive", "finite"]);
    assert_names(&err(&["shifting.free_surface=2"]), &["shifting.free_surface", "[0, 1.9]"]);
    // W(dx) = 0 at h = dx / 2 for a support of 2h: refused before a division by it.
    assert_names(&err(&["tensile.epsilon=0.2", "h_over_dx=0.5"]), &["tensile.epsilon", "W(dx)", "h_over_dx"]);
    assert_names(&err(&["riemann.limiter=12"]), &["riemann.limiter", "[0, 10]"]);
    assert_names(&err(&["riemann.limitr=3"]), &["limitr", "limiter", "hydrostatic_correction"]);
    assert_names(&err(&["time.courant=0"]), &["time.courant"]);
    assert_names(&err(&["eos.c0=-3"]), &["eos.c0"]);
    // A floor on tension only: a positive floor would be a background pressure.
    assert_names(&err(&["eos.pressure_floor=100"]), &["eos.pressure_floor", "[-1e9, 0]"]);
    assert_names(&err(&["eos.pressure_floor=nan"]), &["eos.pressure_floor", "NaN"]);
    assert_names(&err(&["eos.pressure_flor=0"]), &["pressure_flor", "pressure_floor"]);
    assert!(scene::load("dam-break", &["eos.pressure_floor=0".into()]).is_ok());
}

#[test]
fn shifting_with_lennard_jones_walls_is_refused_by_name() {
    let m = err(&["boundary.model=lennard-jones", "shifting.coefficient=2"]);
    assert_names(&m, &["shifting.coefficient", "particle walls", "dynamic", "mdbc"]);
    // Without a tank (the drop) or with particle walls it is taken.
    assert!(scene::load("drop", &["shifting.coefficient=2".into()]).is_ok());
    assert!(scene::load("dam-break", &["shifting.coefficient=2".into()]).is_ok());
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

// Regression cases for what tests/scene_fuzz.rs found ("Bad input").

fn file_err(text: &str) -> String {
    match scene::from_toml("test.toml", text, &[]) {
        Ok(_) => panic!("{text:?} was accepted"),
        Err(e) => e.to_string(),
    }
}

const BOX_SCENE: &str = "name = \"pool\"\ndx = 0.1\ngravity = [0.0, -9.81]\n[time]\nend = 1.0\noutput_every = 0.1\n[tank]\nmin = [0.0, 0.0]\nmax = [2.0, 2.0]\n[[fluid]]\nshape = \"box\"\nmin = [0.0, 0.0]\nmax = [1.0, 1.0]\n";

#[test]
fn the_box_scene_used_below_is_valid() {
    scene::from_toml("pool", BOX_SCENE, &[]).unwrap();
}

#[test]
fn arrays_of_the_wrong_length_are_refused_not_truncated() {
    // serde's [f32; 2] took the first two numbers of [0.0, -9.81, 5.0] and dropped the rest.
    assert_names(&err(&["gravity=[0.0, -9.81, 5.0]"]), &["gravity", "invalid length 3", "2 numbers"]);
    assert_names(&err(&["fluid.0.max=[20.0]"]), &["fluid.0.max", "invalid length 1"]);
    let text = BOX_SCENE.replace("max = [1.0, 1.0]", "max = [1.0, 1.0, 1.0]");
    assert_names(&file_err(&text), &["`fluid.0.max`", "line 13", "invalid length 3"]);
}

#[test]
fn sections_written_as_arrays_are_refused_not_defaulted() {
    // A derived struct also deserialises from a sequence: `xsph = []` gave the default section.
    assert_names(&err(&["xsph=[]"]), &["xsph", "expected a table"]);
    assert_names(&err(&["viscosity=[0.5, 0.0]"]), &["viscosity", "expected a table"]);
    assert_names(&err(&["fluid.0.initial=[]"]), &["fluid.0.initial", "expected a table"]);
    let text = BOX_SCENE.replace("dx = 0.1\n", "dx = 0.1\nxsph = []\n");
    assert_names(&file_err(&text), &["`xsph`", "expected a table"]);
}

#[test]
fn keys_of_another_kind_or_shape_are_refused_not_dropped() {
    // serde ignores deny_unknown_fields for the unit variants of an internally tagged enum.
    assert_names(&err(&["fluid.0.initial={ kind = \"rest\", velocity = [1.0, 0.0] }"]), &["fluid.0.initial", "velocity", "uniform"]);
    assert_names(&err(&["fluid.0.initial.colour=1"]), &["fluid.0.initial.colour", "unknown field"]);
    assert_names(&err(&["fluid.0.initial={ kind = \"hydrostatic\", a0 = 3.0 }"]), &["a0", "elliptic-drop"]);
    assert_names(&err(&["fluid.0.radius=3.0"]), &["fluid.0", "radius", "circle"]);
    assert_names(&err(&["fluid.0.initial={ kind = \"uniform\" }"]), &["fluid.0.initial", "needs `velocity`"]);
    let text = BOX_SCENE.replace("shape = \"box\"", "shape = \"circle\"");
    assert_names(&file_err(&text), &["`fluid.0`", "`min` and `max` belong to shape = \"box\""]);
}

#[test]
fn parse_errors_name_the_key_path_and_the_line() {
    let text = BOX_SCENE.replace("min = [0.0, 0.0]\nmax = [1.0, 1.0]", "min = \"x\"\nmax = [1.0, 1.0]");
    let m = file_err(&text);
    assert_names(&m, &["`fluid.0.min`", "line 12, column 7", "invalid type: string \"x\"", "min = \"x\""]);
    let text = BOX_SCENE.replace("end = 1.0\n", "");
    assert_names(&file_err(&text), &["`time`", "missing field `end`"]);
    assert_names(&file_err(&BOX_SCENE.replace("dx = 0.1\n", "dx = 0.1\ndx = 0.2\n")), &["`dx`", "line 3", "duplicate key"]);
    assert_names(&file_err(&BOX_SCENE.replace("dx = 0.1", "dx = 1979-05-27")), &["`dx`", "date-time"]);
    assert_names(&file_err(""), &["empty", "`name`", "`dx`", "[time]", "[[fluid]]"]);
    assert_names(&file_err("# nothing\n"), &["the top level", "missing field `name`"]);
    assert_names(&err(&["kernel=3"]), &["kernel", "gaussian", "wendland-c2"]);
}

#[test]
fn an_override_error_blames_the_one_assignment_and_names_its_path() {
    let sets = vec!["dx=0.4".to_string(), "fluid.0.min=\"x\"".to_string(), "viscosity.alpha=0.2".to_string()];
    match scene::load("dam-break", &sets) {
        Err(SceneError::BadOverride { assignment, message }) => {
            assert_eq!(assignment, "fluid.0.min=\"x\"");
            assert_names(&message, &["`fluid.0.min`", "expected an array of 2 numbers"]);
        }
        r => panic!("{r:?}"),
    }
    // A mistake in the file itself is reported against the file, not against --set.
    let text = BOX_SCENE.replace("dx = 0.1", "dx = \"wide\"");
    match scene::from_toml("pool.toml", &text, &["viscosity.alpha=0.2".to_string()]) {
        Err(SceneError::Parse { message, .. }) => assert_names(&message, &["`dx`", "line 2"]),
        r => panic!("{r:?}"),
    }
}

#[test]
fn malformed_overrides_say_what_is_wrong() {
    assert_names(&err(&["a..b=1"]), &["a..b", "empty segment"]);
    assert_names(&err(&["=1"]), &["empty key"]);
    assert_names(&err(&["fluid.0.initial.velocity.0=1.0"]), &["fluid.0.initial.velocity", "not in the scene"]);
    assert_names(&err(&["dx=99999999999999999999"]), &["99999999999999999999", "64 bits"]);
    assert_names(&err(&["dx=1e"]), &["`1e`", "not a number"]);
    // 10 000 segments built tables nested deep enough to overflow the stack (an abort).
    let deep = format!("{}=1", vec!["a"; 10_000].join("."));
    assert_names(&err(&[&deep]), &["10000 segments", "at most 5"]);
}

#[test]
fn sizes_are_counted_as_the_solver_allocates_them() {
    // The grid has cells of half the support, four times the old estimate: this tank was
    // accepted with 3.8e7 estimated cells while the solver would allocate 1.5e8.
    assert_names(&err(&["tank.max=[8000.0, 8000.0]"]), &["tank", "grid cells", "limit"]);
    // A block narrower than dx (but over dx / 2) gets a column of particles (an area /
    // dx^2 estimate said 0.6); under dx / 2 it is refused (below).
    let s = scene::load("dam-break", &["fluid.0.max=[0.3, 40.0]".into()]).unwrap();
    let solver = sphlab::sim::Solver::new(&s).unwrap();
    assert_eq!(s.sizes().fluid_particles, solver.num_fluid() as f64);
    for (name, _) in scene::BUILTIN_SCENES {
        let s = scene::load(name, &[]).unwrap();
        let solver = sphlab::sim::Solver::new(&s).unwrap();
        let sizes = s.sizes();
        // Dynamic walls were estimated as LJ lines (700 for the hydrostatic tank, not 918).
        assert_eq!((sizes.fluid_particles, sizes.wall_particles), (solver.num_fluid() as f64, solver.num_walls() as f64), "{name}");
        assert_eq!(sizes.grid_cells, solver.grid().num_cells() as f64, "{name}");
    }
}

#[test]
fn magnitudes_that_overflow_f32_downstream_are_refused_with_the_range() {
    // Each was finite, so accepted, and gave an infinite c0, B, h^2 or a zero mass.
    assert_names(&err(&["gravity=[0.0, -1e30]"]), &["gravity", "1e5"]);
    assert_names(&err(&["eos.c0=1e30"]), &["eos.c0", "[1e-3, 1e7]"]);
    assert_names(&err(&["eos.c0=1e-30"]), &["eos.c0", "[1e-3, 1e7]"]);
    assert_names(&err(&["eos.b=1e38"]), &["eos.b", "c0 =", "Pa"]);
    assert_names(&err(&["rest_density=1e-30"]), &["rest_density", "[1e-3, 1e6]"]);
    assert_names(&err(&["dx=1e-9"]), &["dx", "at least 1e-6"]);
    assert_names(&err(&["dx=1e30"]), &["dx", "at most the tank's smaller side, 80"]);
    assert_names(&err(&["tank.max=[1e9, 1e9]"]), &["tank.max", "1e6"]);
    let drop = |sets: &[&str]| scene::load("drop", &sets.iter().map(|s| s.to_string()).collect::<Vec<_>>()).unwrap_err().to_string();
    assert_names(&drop(&["fluid.0.initial.a0=1e30"]), &["fluid.0.initial.a0", "1e6"]);
    assert_names(&drop(&["fluid.0.initial.a0=1e6", "fluid.0.radius=3.9"]), &["eos.c0", "derived", "[1e-3, 1e7]"]);
    let m = err(&["fluid.0.initial={ kind = \"uniform\", velocity = [1e30, 0.0] }"]);
    assert_names(&m, &["fluid.0.initial.velocity", "1e6"]);
    // The bound is compared in f32, so 1e-6 as written meets it (and the count refuses it).
    let small = BOX_SCENE.replace("[2.0, 2.0]", "[0.05, 0.05]").replace("[1.0, 1.0]", "[0.05, 0.05]");
    let m = scene::from_toml("small", &small, &["dx=1e-6".to_string()]).unwrap_err().to_string();
    assert_names(&m, &["dx", "particles", "limit"]);
}

#[test]
fn a_lattice_f32_cannot_resolve_is_refused() {
    // At x = 1e5 an f32 step is 0.008 m: a 0.025 m lattice would put particles on top of each other.
    let sets: Vec<String> = ["domain.min=[99996.0, -4.0]", "domain.max=[100004.0, 4.0]", "fluid.0.centre=[100000.0, 0.0]"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    let m = scene::load("drop", &sets).unwrap_err().to_string();
    assert_names(&m, &["dx", "1e-5 x the largest coordinate", "f32"]);
}

#[test]
fn output_rows_and_names_are_bounded() {
    // 1e12 rows: the run kept them all in memory (and next_row += every stopped moving).
    assert_names(&err(&["time.output_every=3e-12"]), &["time.output_every", "rows", "limit", "at least"]);
    // The name is the output folder out/<name>: no paths, no empty name.
    assert_names(&err(&["name=\"../../etc\""]), &["name", "a-z"]);
    assert_names(&err(&["name=\"/tmp/x\""]), &["name"]);
    assert_names(&err(&["name=\"\""]), &["name"]);
}

#[test]
fn refusals_state_the_allowed_range() {
    assert_names(&err(&["fluid=[]"]), &["fluid", "at least 1"]);
    assert_names(&err(&["fluid.0.max=[20.0, inf]"]), &["fluid.0.max", "finite", "1e6"]);
    assert_names(&err(&["probes.band_depth=[nan, 1.0]"]), &["probes.band_depth", "0 <= top < bottom"]);
    assert_names(&err(&["dx=-0.3"]), &["`dx` = -0.3:"]);
    let no_region = BOX_SCENE.replace("[tank]\nmin = [0.0, 0.0]\nmax = [2.0, 2.0]\n", "");
    assert_names(&file_err(&no_region), &["domain", "`min`", "`max`"]);
}

fn lobovsky_err(sets: &[&str]) -> String {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    match scene::load("dam-break-lobovsky", &sets) {
        Ok(_) => panic!("{sets:?} was accepted"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn point_probes_are_validated_by_name_place_and_reference() {
    assert_names(&lobovsky_err(&["probes.point.1.name=P1"]), &["probes.point.1.name", "\"P1\"", "probes.point.0", "unique"]);
    assert_names(&lobovsky_err(&["probes.point.1.name=\"2x\""]), &["probes.point.1.name", "[A-Za-z]"]);
    assert_names(&lobovsky_err(&["probes.point.1.name=front"]), &["probes.point.1.name", "built-in"]);
    assert_names(&lobovsky_err(&["probes.point.2.at=[1.7, 0.03]"]), &["probes.point.2.at", "inside the tank"]);
    assert_names(&lobovsky_err(&["probes.point.2.at=[nan, 0.03]"]), &["probes.point.2.at", "finite"]);
    assert_names(&lobovsky_err(&["probes.point.0.quantity=speed"]), &["probes.point.0.reference", "quantity = \"pressure\""]);
    assert_names(&lobovsky_err(&["probes.point.0.quantity=vorticity"]), &["vorticity", "velocity_x"]);
    assert_names(&lobovsky_err(&["probes.point.0.reference=lobovsky2014-P2"]), &["lobovsky2014-P2", "lobovsky2014-P1"]);
    assert_names(&lobovsky_err(&["probes.point.0.unit=Pa"]), &["unit"]);
    // A wall face is inside.
    scene::load("dam-break-lobovsky", &["probes.point.2.at=[1.61, 1.2]".into()]).expect("a point on the tank's edge is inside");
    assert_names(&lobovsky_err(&["boundary.model=mdbcc"]), &["mdbcc", "mdbc", "lennard-jones"]);
    assert_names(&lobovsky_err(&["boundary.viscosity_factor=-1"]), &["boundary.viscosity_factor", "[0, 10]"]);
}

/// A fixed step far below the acoustic time h / c0 is a run that never ends: refused,
/// naming the floor (the adaptive step's blow-up floor, 1e-6 h / c0).
#[test]
fn a_fixed_step_below_the_blow_up_floor_is_refused() {
    let m = err(&["time.mode=\"fixed\"", "time.dt=1e-30"]);
    assert_names(&m, &["time.dt", "1e-30", "1e-6 h / c0", "c0 = 280"]);
    // dam break: h = 0.65 m, c0 = 280 m/s, floor 2.3e-9 s; just above it is a step.
    scene::load("dam-break", &["time.mode=\"fixed\"".into(), "time.dt=3e-9".into()]).expect("a step above the floor");
    assert_names(&err(&["time.mode=\"fixed\"", "time.dt=2e-9"]), &["time.dt", "must be at least"]);
}

/// `--end` past time.end: what the scene checks "up to time.end" (a moving obstacle
/// staying in its tank) is checked up to the run's end.
#[test]
fn a_run_past_time_end_keeps_a_moving_obstacle_inside_the_tank() {
    let text = r#"
name = "riser"
case = "custom"
dx = 0.2
gravity = [0.0, -9.81]
[time]
end = 0.001
output_every = 0.0005
[tank]
min = [0.0, 0.0]
max = [2.0, 5.0]
walls = ["left", "right", "bottom"]
[boundary]
model = "dynamic"
[[fluid]]
shape = "box"
min = [0.0, 0.0]
max = [2.0, 2.0]
[[obstacle]]
shape = "box"
min = [0.5, 2.5]
max = [1.0, 3.0]
motion = { kind = "linear", velocity = [0.0, 1000.0], start = 0.0, stop = 1.0 }
"#;
    let s = scene::from_toml("riser.toml", text, &[]).expect("inside the tank up to time.end");
    let run = |end: f64| sphlab::run::run(&s, &sphlab::run::RunOptions { end_secs: Some(end), ..Default::default() });
    let e = match run(0.2) {
        Ok(r) => panic!("--end 0.2 was accepted ({} steps): the obstacle leaves the tank by then", r.summary.steps),
        Err(e) => e.to_string(),
    };
    assert_names(&e, &["--end 0.2", "time.end = 0.001", "obstacle.0.motion", "inside the tank"]);
    run(0.001).expect("to its own end");
}

/// A fluid block under half the spacing holds no particles; it was given a row of them
/// outside it, their mass scaled down to its area (found by the fuzz, a 1e-30 m tall
/// box). Refused, naming the block and dx / 2.
#[test]
fn a_fluid_block_thinner_than_half_the_spacing_is_refused() {
    assert_names(&err(&["fluid.0.max=[20.0, 0.2]"]), &["fluid.0.max", "0.2 m tall", "dx / 2 = 0.25 m"]);
    assert_names(&err(&["fluid.0.max=[1e-30, 40.0]"]), &["fluid.0.max", "wide"]);
    scene::load("dam-break", &["fluid.0.max=[20.0, 0.3]".into()]).expect("one row at dx = 0.5 m");
    let e = scene::load("drop", &["fluid.0.radius=0.01".into()]).expect_err("a disc under dx / 2").to_string();
    assert_names(&e, &["fluid.0.radius", "0.01", "dx / 2 = 0.0125 m"]);
}

/// A case's reference assumes what the scene must then give; otherwise its errors were
/// silently missing (or, for the dam break with gravity upwards, measured against the
/// wrong flow).
#[test]
fn a_cases_reference_needs_what_it_assumes() {
    assert_names(&err(&["gravity=[0.0, 9.81]"]), &["gravity", "-y axis", "custom"]);
    assert_names(&err(&["gravity=[3.0, -9.81]"]), &["gravity", "[0, -g]"]);
    let e = scene::load("hydrostatic", &["probes.band_depth=[10.0, 20.0]".into()]).expect_err("a band below the water").to_string();
    assert_names(&e, &["probes.band_depth", "below the column's depth 4 m"]);
    let e = scene::load("dam-break-lobovsky", &["gravity=[0.0, 0.0]".into()]).expect_err("a reference without gravity").to_string();
    assert_names(&e, &["reference", "need gravity"]);
    scene::load("dam-break", &["gravity=[0.0, -1.62]".into()]).expect("the moon's");
    scene::load("hydrostatic", &["gravity=[0.0, 0.0]".into()]).expect("none: the stability matrix's g = 0");
}

/// What has no `stop` stops at the scene's own time.end (an emitter, a linear motion):
/// a run past it is checked so, not as if they went on (which refused a run whose
/// paddle had stopped long before).
#[test]
fn a_run_past_time_end_takes_a_stopless_motion_to_stop_at_time_end() {
    let sets = ["dx=0.04", "time.end=0.01", "obstacle.0.motion={ kind = \"linear\", velocity = [100.0, 0.0] }"];
    let s = scene::load("wave-tank", &sets.map(String::from)).expect("1 m of travel by time.end, inside the flume");
    let opts = sphlab::run::RunOptions { end_secs: Some(0.05), ..Default::default() };
    if let Err(e) = sphlab::run::run(&s, &opts) {
        panic!("refused, as if the paddle went on for 5 m: {e}");
    }
}
