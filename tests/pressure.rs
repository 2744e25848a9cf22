//! Pressure you can trust (docs/pressure.md): the point probes read a linear field
//! exactly inside the water and on a wall face; the Lobovsky (2014) dam break's wall
//! pressure at a coarse setting stays within tolerances that follow from its measured
//! errors; the dam break's pressure noise and interior suction stay under their measured
//! levels and far under the seed's method's.
//! Reproduce: `cargo run --release -- run dam-break-lobovsky --preset fast`,
//! `cargo run --release -- run dam-break --preset fast [--preset seed]`.

use sphlab::probe::{ParticleView, Probes};
use sphlab::run::{run, RunOptions, RunResult};
use sphlab::scene;
use sphlab::sim::{Eval, Solver};

fn load(name: &str, sets: &[&str]) -> scene::Scene {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    scene::load(name, &sets).unwrap_or_else(|e| panic!("{name} {sets:?}: {e}"))
}

fn run_scene(name: &str, preset: Option<&str>, sets: &[&str]) -> RunResult {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    let all = scene::presets::with_preset(name, preset, &sets).unwrap();
    let scene = scene::load(name, &all).unwrap();
    let r = run(&scene, &RunOptions::default()).expect("run");
    assert!(r.error.is_none(), "{name} {preset:?} {sets:?}: {:?}", r.error);
    r
}

/// Each of `r`'s errors in `limits` (name, measured value, limit) is finite and under its
/// limit; `limit_is` names what the limit is ("bound", "target") in the messages.
fn errors_under(r: &RunResult, limits: &[(&str, f64, f64)], limit_is: &str) {
    for &(name, measured, limit) in limits {
        let v = r.summary.errors[name];
        println!("{name}: {v:.4} (measured {measured}, {limit_is} {limit})");
        assert!(v.is_finite() && v < limit, "{name} = {v}, not under the {limit_is} {limit} (measured {measured})");
    }
}

/// The probes of the pre-pressurised column (P = rho0 g depth, depth 4 m at the floor)
/// before any step, with the walls' densities set by one evaluation: the floor's gauge
/// and a point inside the water.
fn probe_column(model: &str) -> (f64, f64) {
    let scene = load(
        "hydrostatic",
        &[
            "dx=0.1",
            "fluid.0.initial.kind=hydrostatic",
            &format!("boundary.model={model}"),
            "probes.point=[{ name = \"Floor\", at = [1.0, 0.0] }, { name = \"Middle\", at = [0.73, 2.0] }]",
        ],
    );
    let mut solver = Solver::new(&scene).unwrap();
    solver.eval(Eval::Plain);
    let probes = Probes::new(&scene, &solver.params);
    let f = &solver.fluid;
    let row = probes.measure(0.0, ParticleView { pos: &f.pos, vel: &f.vel, rho: &f.rho, mass: &f.mass }, sphlab::probe::wall_push(&solver));
    let names = probes.names();
    let at = |n: &str| row[names.iter().position(|m| m == n).unwrap()];
    (at("Floor"), at("Middle"))
}

#[test]
fn point_probes_read_a_hydrostatic_field_inside_the_water() {
    let rho_g = 1000.0 * 9.81;
    // The linear fit of the fluid reads the pre-pressurised field exactly at a point
    // inside the water, on each wall model.
    for model in ["mdbc", "lennard-jones", "dynamic"] {
        let (_, middle) = probe_column(model);
        println!("{model}: middle {middle:.1} Pa (exact {:.1})", rho_g * 2.0);
        assert!((middle - rho_g * 2.0).abs() < 2.5e-4 * rho_g * 4.0, "{model}: middle reads {middle} Pa");
    }
}

/// Still water 1 m deep in a tank 1 m wide (hydrostatic start), gauges on the left
/// wall's face at 0.7 m depth and on the floor's middle: their means over t = 1-1.5 s
/// over rho0 g depth.
fn still_water_gauges(model: &str) -> (f64, f64) {
    let text = format!(
        r#"
name = "still"
case = "custom"
dx = 0.04
gravity = [0.0, -9.81]
[time]
end = 1.5
output_every = 0.01
[tank]
min = [0.0, 0.0]
max = [1.0, 1.5]
walls = ["left", "right", "bottom"]
[boundary]
model = "{model}"
[[fluid]]
shape = "box"
min = [0.0, 0.0]
max = [1.0, 1.0]
initial = {{ kind = "hydrostatic" }}
[[probes.point]]
name = "face"
at = [0.0, 0.3]
[[probes.point]]
name = "floor"
at = [0.5, 0.0]
"#
    );
    let scene = scene::from_toml("still", &text, &[]).expect("scene");
    let r = run(&scene, &RunOptions::default()).expect("run");
    assert!(r.error.is_none(), "{model}: {:?}", r.error);
    let mean = |c: &str| {
        let (t, v) = (r.column("t"), r.column(c));
        let w: Vec<f64> = t.iter().zip(&v).filter(|(t, _)| **t >= 1.0).map(|(_, v)| *v).collect();
        w.iter().sum::<f64>() / w.len() as f64
    };
    let rho_g = 1000.0 * 9.81;
    (mean("face") / (rho_g * 0.7), mean("floor") / rho_g)
}

#[test]
fn wall_face_gauges_read_still_water_on_every_wall_model() {
    // The gauges read the walls' push on the water (docs/accuracy.md, "Wall-face
    // gauges"). A fit of the particles there read the face of Monaghan's walls 41 %
    // high (the layer they squeeze) and, of dynamic walls after an impact, the wall
    // particles' own pressure; the gauge reads within 3 % of rho0 g depth on each.
    for model in ["dynamic", "mdbc", "lennard-jones"] {
        let (face, floor) = still_water_gauges(model);
        println!("{model}: face {:+.2} %, floor {:+.2} %", 100.0 * (face - 1.0), 100.0 * (floor - 1.0));
        assert!((face - 1.0).abs() < 0.03, "{model}: the wall face reads {face} rho0 g depth");
        assert!((floor - 1.0).abs() < 0.03, "{model}: the floor reads {floor} rho0 g depth");
    }
}

#[test]
fn lobovsky_wall_pressure_at_the_fast_preset() {
    // Measured (`run dam-break-lobovsky --preset fast`, dx = 0.01 m, with the scene's
    // Riemann solver; the probes are wall-face gauges): plateau errors P1 0.016, P3 0.030,
    // P4 0.319; onsets P1 0.108, P3 0.064; pressure noise 0.018 rho g H (0.052 without
    // the Riemann solver). The bounds sit 1.4-3x above, so a treatment that stops
    // working fails them (the seed's method reads P3's plateau 80 % low and P4's 100 %).
    let r = run_scene("dam-break-lobovsky", Some("fast"), &[]);
    let limits = [
        ("P1_plateau_rel_err", 0.016, 0.15),
        ("P3_plateau_rel_err", 0.030, 0.05),
        ("P4_plateau_rel_err", 0.319, 0.55),
        ("P1_onset_rel_err", 0.108, 0.15),
        ("P3_onset_rel_err", 0.064, 0.09),
        ("pressure_noise_rel", 0.018, 0.027),
    ];
    errors_under(&r, &limits, "bound");
    // The probe on the wall reads nothing before the water arrives (t sqrt(g/H) = 1.68 at
    // the earliest, Ritter's limit) and a real pressure after.
    let scale = (0.3f64 / 9.81).sqrt();
    let (t, p1) = (r.column("t"), r.column("P1"));
    let before = t.iter().zip(&p1).filter(|(t, _)| **t / scale < 1.6).map(|(_, p)| p.abs()).fold(0.0, f64::max);
    assert_eq!(before, 0.0, "P1 reads {before} Pa before any water can reach the wall");
}

#[test]
fn lobovsky_meets_every_wall_pressure_target_at_the_accurate_preset() {
    // The wall-pressure targets at one resolution (docs/pressure.md, "Every target at one
    // resolution: `--preset accurate`"; `run dam-break-lobovsky --preset accurate`,
    // dx = 2.5 mm, alpha 0.01 with the walls' full share, the Riemann limiter on
    // approaching pairs): plateaus within 10 % at P1, P3 and P4 and P1's onset
    // within 3 %. Measured with the wall-face gauges: P1 0.2 %, P3 6.2 %, P4 7.4 %, onset
    // 2.2 % off. To t = 0.9 s,
    // past the plateau window's end (t sqrt(g/H) = 5, t = 0.874 s).
    let r = run_scene("dam-break-lobovsky", Some("accurate"), &["time.end=0.9"]);
    let targets = [
        ("P1_plateau_rel_err", 0.002, 0.10),
        ("P3_plateau_rel_err", 0.062, 0.10),
        ("P4_plateau_rel_err", 0.074, 0.10),
        ("P1_onset_rel_err", 0.022, 0.03),
    ];
    errors_under(&r, &targets, "target");
}

#[test]
fn dam_break_pressure_noise_and_suction_stay_low_against_the_seed() {
    // Measured (`run dam-break --preset fast`, the Riemann solver with limiter 10, no
    // XSPH): noise 0.018 rho g H, lowest interior pressure -0.11 rho g H (the
    // target: above -0.2), front rms 0.177; the seed's method at the same dx: noise 0.34,
    // suction -2.8 rho g H.
    let r = run_scene("dam-break", Some("fast"), &[]);
    let e = &r.summary.errors;
    let (noise, suction, front) = (e["pressure_noise_rel"], e["min_interior_pressure_rel"], e["front_rms_err"]);
    println!("default: noise {noise:.4}, lowest interior pressure {suction:.4} rho g H, front rms {front:.4}");
    assert!(noise < 0.027, "pressure noise {noise} rho g H (measured 0.018)");
    assert!(suction > -0.2, "interior suction {suction} rho g H (measured -0.11; the target -0.2)");
    assert!(front < 0.21, "front rms {front} (measured 0.177; the seed's method 0.229 at this dx)");
    let seed = run_scene("dam-break", Some("seed"), &["dx=1.0", "time.courant=0.4"]);
    let seed_noise = seed.summary.errors["pressure_noise_rel"];
    let seed_suction = seed.summary.errors["min_interior_pressure_rel"];
    println!("seed: noise {seed_noise:.4}, lowest interior pressure {seed_suction:.4} rho g H");
    assert!(seed_noise > 10.0 * noise, "the seed's method is not noisier: {seed_noise} vs {noise}");
    assert!(seed_suction < 10.0 * suction, "the seed's method has not far more suction: {seed_suction} vs {suction}");
}
