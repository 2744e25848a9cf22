//! The app's probes and scripts: probes pinned with the pointer read what the
//! headless point probe reads, export to CSV, and `--script` replays timed panel and
//! pointer actions. The lab (`app::lab::Lab`) is driven without a window; the last test
//! runs the app itself under a display.
#![cfg(feature = "app")]

use glam::Vec2;
use sphlab::app::lab::Lab;
use sphlab::app::pinned::CSV_HEADER;
use sphlab::probe::{ParticleView, Probes};
use sphlab::scene::{PointProbe, PointQuantity};
use sphlab::stepper::Backend;
use sphlab::ui::{StepsPerFrame, UiCommand};

/// The dam break (dynamic walls: the point probes read the wall particles too) after a
/// few frames of 3 steps.
fn running_dam_break(gpu: Option<sphlab::gpu::GpuContext>, backend: Backend) -> Lab {
    let mut lab = Lab::new("dam-break", gpu, backend).expect("lab");
    lab.apply(UiCommand::SetStepsPerFrame(StepsPerFrame::Fixed(3)));
    for _ in 0..7 {
        lab.frame();
    }
    lab
}

/// What `sphlab run`'s `[[probes.point]]` at `at` read on the lab's measured state:
/// the scene's own probe row (`Probes::measure`, as `run` writes it), pressure, density, speed.
fn headless_point_probe(lab: &Lab, at: Vec2) -> [f64; 3] {
    let mut scene = lab.scene().clone();
    let quantities = [PointQuantity::Pressure, PointQuantity::Density, PointQuantity::Speed];
    for q in quantities {
        scene.probes.point.push(PointProbe { name: format!("at_{}", q.name()), at: at.to_array(), quantity: q, reference: None });
    }
    scene.validate().expect("the probes lie inside the tank");
    let probes = Probes::new(&scene, lab.params());
    let s = lab.measured_state();
    let view = ParticleView { pos: &s.pos, vel: &s.vel, rho: &s.rho, mass: &s.mass };
    let row = probes.measure(s.time_secs, view, lab.measured_push());
    let names = probes.names();
    quantities.map(|q| row[names.iter().position(|n| *n == format!("at_{}", q.name())).expect("column")])
}

/// Pins probes in the water, on the floor's face and in the air, and checks each
/// reading against the headless point probe, bit for bit.
fn pinned_probes_read_what_the_headless_probe_reads(lab: &mut Lab) {
    // The column is 20 m x 40 m from the tank's corner at (0, 0).
    let points = [Vec2::new(10.0, 10.0), Vec2::new(3.3, 0.0), Vec2::new(60.0, 60.0)];
    for at in points {
        lab.apply(UiCommand::PinProbe(at));
    }
    assert_eq!(lab.pinned.len(), 3, "{:?}", lab.message);
    assert_eq!(lab.measured_state().time_secs, lab.time_secs(), "pinning reads the state now");
    assert!(lab.measured_push().is_some(), "the dam break has walls, whose push the floor's gauge reads");
    for (probe, at) in lab.pinned.probes.iter().zip(points) {
        let r = probe.last().expect("read when pinned");
        let headless = headless_point_probe(lab, at);
        assert_eq!([r.pressure, r.density, r.speed], headless, "probe #{} at {at}", probe.id);
        assert_eq!(r.t_secs, lab.time_secs());
    }
    let water = lab.pinned.probes[0].last().expect("reading");
    assert!(water.density > 990.0, "10 m under water: {water:?}");
    assert_eq!(lab.pinned.probes[2].last().map(|r| r.density), Some(0.0), "no fluid in the air: 0");
}

#[test]
fn a_pinned_probe_reads_what_the_headless_point_probe_reads_on_the_cpu() {
    let mut lab = running_dam_break(None, Backend::Cpu);
    pinned_probes_read_what_the_headless_probe_reads(&mut lab);
    // Later readings too, at each measurement.
    let rows = lab.pinned.probes[0].rows.len();
    for _ in 0..sphlab::app::lab::PROBE_EVERY_FRAMES {
        lab.frame();
    }
    assert_eq!(lab.pinned.probes[0].rows.len(), rows + 1);
    let r = *lab.pinned.probes[0].last().expect("reading");
    assert_eq!([r.pressure, r.density, r.speed], headless_point_probe(&lab, Vec2::new(10.0, 10.0)));
}

#[test]
fn a_pinned_probe_reads_what_the_headless_point_probe_reads_on_the_gpu() {
    let Some(ctx) = sphlab::gpu::gpu_for_tests() else { return };
    let mut lab = running_dam_break(Some(ctx), Backend::Gpu);
    assert!(lab.on_gpu(), "{:?}", lab.cpu_reason());
    pinned_probes_read_what_the_headless_probe_reads(&mut lab);
}

#[test]
fn probes_outside_the_domain_are_refused_and_removal_is_per_probe() {
    let mut lab = running_dam_break(None, Backend::Cpu);
    lab.apply(UiCommand::PinProbe(Vec2::new(1e6, 0.0)));
    assert!(lab.pinned.is_empty());
    assert!(lab.message.as_deref().is_some_and(|m| m.contains("outside the domain")), "{:?}", lab.message);
    for x in [5.0, 10.0, 15.0] {
        lab.apply(UiCommand::PinProbe(Vec2::new(x, 5.0)));
    }
    lab.apply(UiCommand::RemoveProbe(2));
    let ids: Vec<u32> = lab.pinned.probes.iter().map(|p| p.id).collect();
    assert_eq!(ids, vec![1, 3]);
    // A reset keeps the probes and starts their readings again at t = 0.
    lab.apply(UiCommand::Reset(lab.reset_settings()));
    assert_eq!(lab.pinned.len(), 2);
    assert!(lab.pinned.probes.iter().all(|p| p.rows.len() == 1 && p.rows[0].t_secs == 0.0));
    // Another scene, another domain: they go.
    lab.apply(UiCommand::LoadScene("drop".into()));
    assert!(lab.pinned.is_empty());
}

#[test]
fn the_export_writes_every_reading_of_every_probe() {
    let mut lab = running_dam_break(None, Backend::Cpu);
    lab.apply(UiCommand::PinProbe(Vec2::new(10.0, 10.0)));
    for _ in 0..(2 * sphlab::app::lab::PROBE_EVERY_FRAMES) {
        lab.frame();
    }
    lab.apply(UiCommand::PinProbe(Vec2::new(5.0, 2.0)));
    let (a, b) = (lab.pinned.probes[0].rows.len(), lab.pinned.probes[1].rows.len());
    assert_eq!((a, b), (3, 1));
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("probes.csv");
    lab.apply(UiCommand::ExportProbes(Some(path.clone())));
    let csv = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("no CSV ({e}); {:?}", lab.message));
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines[0], CSV_HEADER);
    assert_eq!(lines.len(), 1 + a + b, "{csv}");
    let last = lab.pinned.probes[1].last().expect("reading");
    let fields: Vec<f64> = lines[lines.len() - 1].split(',').map(|f| f.parse().expect("a number")).collect();
    assert_eq!(fields, vec![2.0, 5.0, 2.0, last.t_secs, last.pressure, last.density, last.speed]);
    assert!(lab.message.as_deref().is_some_and(|m| m.contains("probes.csv")), "{:?}", lab.message);
    // A folder that does not exist: refused, saying so.
    lab.apply(UiCommand::ExportProbes(Some(dir.path().join("no/such/dir/p.csv"))));
    assert!(lab.message.as_deref().is_some_and(|m| m.starts_with("cannot write")), "{:?}", lab.message);
}

// `--script`: parsed and checked whole, then replayed at frame boundaries.

use sphlab::app::script::{Action, Script, ScriptRunner};

/// Frames of `steps` steps with the script firing at each boundary (as the app does,
/// before the frame's steps), until simulated time `until` or a `quit`; calls `at_boundary`
/// after each firing with the lab. Returns whether the script asked to quit.
fn replay(lab: &mut Lab, text: &str, until: f64, mut at_boundary: impl FnMut(&Lab)) -> bool {
    let mut runner = ScriptRunner::new(Script::parse(text, "test.toml").expect("a valid script"));
    while lab.time_secs() < until {
        if runner.fire(lab) {
            return true;
        }
        at_boundary(lab);
        lab.frame();
    }
    false
}

#[test]
fn a_set_action_changes_the_live_parameter_at_the_first_frame_boundary_at_or_after_its_time() {
    let mut lab = Lab::new("dam-break", None, Backend::Cpu).expect("lab");
    lab.apply(UiCommand::SetStepsPerFrame(StepsPerFrame::Fixed(4)));
    let (alpha0, b0) = (lab.params().alpha, lab.params().eos.stiffness_b());
    assert!(alpha0 != 0.3 && (b0 - 2.0e5).abs() > 1.0);
    let script = "[[action]]\nat = 0.02\nset = { alpha = 0.3 }\n[[action]]\nat = 0.04\nset = { b = 2.0e5, steps_per_frame = 2 }\n";
    let mut boundaries = Vec::new();
    replay(&mut lab, script, 0.06, |lab| {
        boundaries.push((lab.time_secs(), lab.params().alpha, lab.params().eos.stiffness_b(), lab.controller.batch()))
    });
    assert!(boundaries.len() > 4, "{boundaries:?}");
    assert!(boundaries.iter().any(|b| b.0 < 0.02) && boundaries.iter().any(|b| (0.02..0.04).contains(&b.0)));
    for &(t, alpha, b, batch) in &boundaries {
        assert_eq!(alpha, if t >= 0.02 { 0.3 } else { alpha0 }, "alpha at t = {t}");
        if t >= 0.04 {
            assert!((b - 2.0e5).abs() < 2.0e5 * 1e-5 && batch == 2, "B {b} and {batch} steps per frame at t = {t}");
        } else {
            assert!(b == b0 && batch == 4, "B {b} and {batch} steps per frame at t = {t}");
        }
    }
    // The running solver has them, not only the lab's copy.
    assert_eq!(lab.live_settings().alpha, 0.3);
}

#[test]
fn script_probes_and_exports_go_through_the_pointer_and_the_panel_commands() {
    let dir = tempfile::tempdir().expect("tempdir");
    let csv = dir.path().join("probes.csv");
    let script = format!(
        "[[action]]\nat = 0\nprobe = [10, 10]\n[[action]]\nat = 0\nprobe = [5.0, 2.5]\n[[action]]\nat = 0.01\nremove_probe = 1\n\
         [[action]]\nat = 0.03\nexport_probes = {:?}\n[[action]]\nat = 0.03\nquit = true\n",
        csv.display().to_string()
    );
    let parsed = Script::parse(&script, "test.toml").expect("valid");
    assert_eq!(parsed.actions[0].action, Action::Probe(Vec2::new(10.0, 10.0)));
    let mut lab = Lab::new("dam-break", None, Backend::Cpu).expect("lab");
    lab.apply(UiCommand::SetStepsPerFrame(StepsPerFrame::Fixed(3)));
    assert!(replay(&mut lab, &script, 1.0, |_| {}), "the script quits");
    assert!(lab.time_secs() >= 0.03);
    assert_eq!(lab.pinned.probes.iter().map(|p| (p.id, p.at)).collect::<Vec<_>>(), vec![(2, Vec2::new(5.0, 2.5))]);
    let text = std::fs::read_to_string(&csv).unwrap_or_else(|e| panic!("no CSV ({e}): {:?}", lab.message));
    let rows = lab.pinned.probes[0].rows.len();
    assert!(rows >= 2, "{text}");
    assert_eq!(text.lines().count(), 1 + rows, "{text}");
    assert!(text.lines().skip(1).all(|l| l.starts_with("2,5,2.5,")), "{text}");
}

#[test]
fn bad_scripts_are_refused_naming_the_action_and_the_field() {
    let cases = [
        ("[[action]]\nat = 0.5\nset = { alpah = 0.2 }\n", &["action[0].set", "unknown field `alpah`", "`alpha`"][..]),
        ("[[action]]\nat = 0.5\nset = { alpha = 0.1 }\n[[action]]\nat = 1\npoke = [1, 2]\n", &["action[1]", "unknown field `poke`"]),
        ("[[action]]\nprobe = [1.0, 0.5]\n", &["action[0].at", "missing"]),
        ("[[action]]\nat = nan\nquit = true\n", &["action[0].at", "finite"]),
        ("[[action]]\nat = -1\nquit = true\n", &["action[0].at", ">= 0"]),
        ("[[action]]\nat = 2\nquit = true\n[[action]]\nat = 1\nquit = true\n", &["action[1].at", "before action[0]", "time order"]),
        ("[[action]]\nat = 0\nprobe = [1.0, inf]\n", &["action[0].probe", "finite"]),
        ("[[action]]\nat = 0\nprobe = [1.0]\n", &["action[0].probe", "[x, y]"]),
        ("[[action]]\nat = 0\nprobe = [1, 2]\nquit = true\n", &["action[0]", "`probe` and `quit`", "one per"]),
        ("[[action]]\nat = 0\n", &["action[0]", "no action"]),
        ("[[action]]\nat = 0\nset = { c0 = -1 }\n", &["action[0].set.c0", "> 0"]),
        ("[[action]]\nat = 0\nset = { c0 = 100, b = 1e5 }\n", &["action[0].set", "c0 and b"]),
        ("[[action]]\nat = 0\nset = { solver = \"tpu\" }\n", &["action[0].set.solver", "tpu"]),
        ("[[action]]\nat = 0\nset = { alpha = \"x\" }\n", &["action[0].set.alpha", "invalid type"]),
        ("[[action]]\nat = 0\nreset = { kernel = \"box\" }\n", &["action[0].reset.kernel", "box"]),
        ("[[action]]\nat = 0\nset = {}\n", &["action[0].set", "empty"]),
        ("[[action]]\nat = 0\nreset = { dx = 0 }\n", &["action[0].reset.dx", "> 0"]),
        ("[[action]]\nat = 0\nstep = 0\n", &["action[0].step", ">= 1"]),
        ("[[action]]\nat = 0\nquit = false\n", &["action[0].quit", "true"]),
        ("[[action]]\nat = 0\npush = { at = [1, 1], speed = 1.0 }\n", &["action[0].push.speed", "push has no speed", "strength"]),
        ("[[action]]\nat = 0\nerase = { at = [1, 1], strength = 1.0 }\n", &["action[0].erase.strength", "erase has no strength"]),
        ("[[action]]\nat = 0\npour = { at = [1, 1], strength = 1.0 }\n", &["action[0].pour.strength", "speed"]),
        ("[[action]]\nat = 0\nset = { xsph_eps = 2 }\n", &["action[0].set.xsph_eps", "[0, 1]"]),
        ("[[action]]\nat = 0\nset = { alpha = 1e9 }\n", &["action[0].set.alpha", "[0, 100]"]),
        ("[[action]]\nat = 0\nset = { guard = 1e9 }\n", &["action[0].set.guard", "[0.0001, 100]"]),
        ("[[action]]\nat = 0\nset = { frame_budget_ms = 1e12 }\n", &["action[0].set.frame_budget_ms", "[1, 100]"]),
        ("[[action]]\nat = 0\nset = { c0 = 1e9 }\n", &["action[0].set.c0", "10000000"]),
        ("[[action]]\nat = 0\nset = { delta_sph = false, delta = 0.1 }\n", &["action[0].set", "delta with delta_sph = false"]),
        ("[[actions]]\nat = 0\nquit = true\n", &["unknown field `actions`"]),
        ("[[action]\nat = 0\n", &["not valid TOML"]),
    ];
    for (text, expected) in cases {
        let e = Script::parse(text, "bad.toml").expect_err(text).to_string();
        assert!(e.starts_with("script bad.toml: "), "{e}");
        for want in expected {
            assert!(e.contains(want), "the error for\n{text}\nis `{e}`, without `{want}`");
        }
    }
}

/// A scene file's Courant number may be up to 2; a script's set takes the same range.
#[test]
fn a_scripts_settings_take_the_scene_files_ranges() {
    let s = Script::parse("[[action]]\nat = 0\nset = { courant = 1.5, shifting = 10 }\n", "ok.toml").expect("in the scene's ranges");
    assert_eq!(s.actions.len(), 1);
}

#[test]
fn the_app_refuses_a_bad_script_before_opening_a_window() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("bad.toml");
    std::fs::write(&path, "[[action]]\nat = 0.5\nset = { alpha = 0.1 }\n[[action]]\nat = 0.2\nquit = true\n").expect("write");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_sphlab")).arg("--script").arg(&path).output().expect("run sphlab");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("action[1].at") && stderr.contains("bad.toml"), "{stderr}");
    let missing = std::process::Command::new(env!("CARGO_BIN_EXE_sphlab")).args(["--script", "no/such/script.toml"]).output().expect("run");
    assert!(String::from_utf8_lossy(&missing.stderr).contains("cannot read it"), "{missing:?}");
}

#[test]
fn the_app_replays_a_script_pins_a_probe_exports_it_and_quits() {
    let has_display = ["DISPLAY", "WAYLAND_DISPLAY"].iter().any(|v| std::env::var_os(v).is_some_and(|d| !d.is_empty()));
    if !has_display {
        assert!(std::env::var("SPHLAB_REQUIRE_GPU").map_or(true, |v| v != "1"), "SPHLAB_REQUIRE_GPU=1 but no display: use xvfb-run -a");
        println!("skipping: no display (try `xvfb-run -a cargo test`)");
        return;
    }
    let dir = tempfile::tempdir().expect("tempdir");
    let (script, csv, report) = (dir.path().join("s.toml"), dir.path().join("p.csv"), dir.path().join("r.json"));
    let shot = dir.path().join("shot.png");
    let text = format!(
        "[[action]]\nat = 0\nprobe = [10.0, 10.0]\n[[action]]\nat = 0.01\nset = {{ alpha = 0.3 }}\n\
         [[action]]\nat = 0.02\nexport_probes = {:?}\n[[action]]\nat = 0.02\nscreenshot = {:?}\n[[action]]\nat = 0.02\nquit = true\n",
        csv.display().to_string(),
        shot.display().to_string()
    );
    std::fs::write(&script, text).expect("write");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_sphlab"))
        .args(["--scene", "dam-break", "--steps-per-frame", "3", "--frames", "2000", "--script"])
        .arg(&script)
        .arg("--report")
        .arg(&report)
        .output()
        .expect("run sphlab");
    let (stdout, stderr) = (String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "stdout:\n{stdout}\nstderr:\n{stderr}");
    for i in 0..5 {
        assert!(stdout.contains(&format!("action[{i}]")), "action[{i}] not logged:\n{stdout}");
    }
    let rows = std::fs::read_to_string(&csv).unwrap_or_else(|e| panic!("no CSV ({e}); stdout:\n{stdout}\nstderr:\n{stderr}"));
    assert!(rows.starts_with(CSV_HEADER) && rows.lines().count() >= 3, "{rows}");
    let img = image::open(&shot).unwrap_or_else(|e| panic!("no screenshot ({e}); stdout:\n{stdout}\nstderr:\n{stderr}"));
    assert!(img.width() >= 400, "{}x{}", img.width(), img.height());
    let json: serde_json::Value = serde_json::from_slice(&std::fs::read(&report).expect("report")).expect("JSON");
    assert!(json["frames"].as_u64().is_some_and(|f| f < 2000), "quit before --frames: {json}");
    let t = json["sim_time"].as_f64().expect("sim_time");
    let last_row_t: f64 = rows.lines().last().and_then(|l| l.split(',').nth(3)).and_then(|t| t.parse().ok()).expect("t");
    assert_eq!(t, last_row_t, "the quitting frame runs no steps: the app stops at the time of the export");
}
