//! The desktop app launches, draws 10 frames of the dam break and exits cleanly, and
//! its screenshot shows water: the built binary runs under a display (Xvfb in CI:
//! `.ci/run` runs the tests under `xvfb-run`). Without a display it prints why and
//! skips, unless `SPHLAB_REQUIRE_GPU=1`, where it fails.
#![cfg(feature = "app")]

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Lavapipe draws a frame in well under a second, but the first frames build the
/// pipelines and a CI machine may be busy.
const TIMEOUT: Duration = Duration::from_secs(300);

fn display_or_skip() -> bool {
    let has_display = ["DISPLAY", "WAYLAND_DISPLAY"].iter().any(|v| std::env::var_os(v).is_some_and(|d| !d.is_empty()));
    if has_display {
        return true;
    }
    if std::env::var("SPHLAB_REQUIRE_GPU").is_ok_and(|v| v == "1") {
        panic!("SPHLAB_REQUIRE_GPU=1 but neither DISPLAY nor WAYLAND_DISPLAY is set: run the tests under `xvfb-run -a`");
    }
    println!("skipping the app smoke test: no display (DISPLAY and WAYLAND_DISPLAY are unset; try `xvfb-run -a cargo test`)");
    false
}

/// Whether an sRGB pixel has a colour of the Turbo map (within a small distance of
/// one of 256 samples of it), and is not a grey: a drawn fluid particle.
fn is_colour_map_colour(px: &[u8], samples: &[[i32; 3]]) -> bool {
    let max = *px[..3].iter().max().unwrap_or(&0) as i32;
    let min = *px[..3].iter().min().unwrap_or(&0) as i32;
    max - min >= 10 && samples.iter().any(|s| s.iter().zip(px).map(|(a, b)| (a - *b as i32).pow(2)).sum::<i32>() < 20 * 20)
}

/// Runs the app for 10 frames of the dam break with a screenshot to `shot` and the
/// extra environment `env`; returns its exit status, stdout and stderr.
fn run_app(shot: &std::path::Path, env: &[(&str, &str)]) -> (std::process::ExitStatus, String, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_sphlab"))
        .args(["--scene", "dam-break", "--frames", "10", "--screenshot"])
        .arg(shot)
        .envs(env.iter().copied())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start sphlab");
    let started = Instant::now();
    let status = loop {
        if let Some(status) = child.try_wait().expect("wait for sphlab") {
            break status;
        }
        if started.elapsed() > TIMEOUT {
            let _ = child.kill();
            let out = child.wait_with_output().expect("output");
            panic!("sphlab did not exit within {TIMEOUT:?}; stderr:\n{}", String::from_utf8_lossy(&out.stderr));
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    let out = child.wait_with_output().expect("output");
    (status, String::from_utf8_lossy(&out.stdout).into_owned(), String::from_utf8_lossy(&out.stderr).into_owned())
}

/// The fraction of `img`'s pixels in the colour map's colours: drawn water.
fn water_fraction(img: &image::RgbaImage) -> f64 {
    let samples: Vec<[i32; 3]> = (0..256).map(|i| sphlab::render::turbo(i as f32 / 255.0).map(|c| (c * 255.0).round() as i32)).collect();
    let water = img.as_raw().chunks_exact(4).filter(|px| is_colour_map_colour(px, &samples)).count();
    water as f64 / (img.width() * img.height()) as f64
}

#[test]
fn the_app_draws_ten_frames_of_water_and_exits_cleanly() {
    if !display_or_skip() {
        return;
    }
    let dir = tempfile::tempdir().expect("temp dir");
    let shot = dir.path().join("shot.png");
    let (status, stdout, stderr) = run_app(&shot, &[]);
    assert!(status.success(), "sphlab exited with {status}; stdout:\n{stdout}\nstderr:\n{stderr}");
    let img = image::open(&shot).unwrap_or_else(|e| panic!("no screenshot at {}: {e}; stderr:\n{stderr}", shot.display())).to_rgba8();
    assert!(img.width() >= 400 && img.height() >= 300, "screenshot is {}x{}", img.width(), img.height());
    // Water: pixels of the colour map's colours (egui's dark theme and the background
    // are grey). The 3200-particle column covers about 4 % of the window at t = 0;
    // the colour bar about 0.3 %. Ask for 1.5 %.
    let fraction = water_fraction(&img);
    assert!(fraction > 0.015, "only {:.2} % of the screenshot is colour-map coloured; stderr:\n{stderr}", 100.0 * fraction);
    // The panel is drawn too: the left edge is not the scene's background.
    let bg = sphlab::render::BACKGROUND_SRGB.map(|c| (c * 255.0).round() as i32);
    let left_edge = (0..img.height()).map(|y| &img.as_raw()[4 * (y * img.width() + 10) as usize..][..3]);
    assert!(left_edge.clone().any(|px| px.iter().zip(bg).any(|(c, b)| (*c as i32 - b).abs() > 4)), "no panel at the left edge");
    // The scene area has its background: the frame is cleared to the panels' colour
    // and `ParticleRenderer::draw_background` fills the viewport, so without it the
    // middle row would be panel grey from edge to edge.
    let y = img.height() / 2;
    let middle_row = (0..img.width()).map(|x| &img.as_raw()[4 * (y * img.width() + x) as usize..][..3]);
    let background = middle_row.filter(|px| px.iter().zip(bg).all(|(c, b)| (*c as i32 - b).abs() <= 2)).count();
    assert!(background > 100, "only {background} pixels of the middle row are the scene's background");
    println!("{:.2} % of the screenshot is water", 100.0 * fraction);
}

#[test]
fn the_app_survives_a_lost_gpu_device() {
    // The test hook destroys the device at frame 4; the app makes a new one and carries
    // on from the last good state, and still exits cleanly with water on screen.
    if !display_or_skip() {
        return;
    }
    let dir = tempfile::tempdir().expect("temp dir");
    let shot = dir.path().join("lost.png");
    let (status, stdout, stderr) = run_app(&shot, &[("SPHLAB_TEST_LOSE_DEVICE_AT_FRAME", "4")]);
    assert!(status.success(), "sphlab exited with {status} after losing its device; stdout:\n{stdout}\nstderr:\n{stderr}");
    assert!(stdout.contains("recovered from a lost GPU device"), "no recovery reported; stdout:\n{stdout}\nstderr:\n{stderr}");
    let img = image::open(&shot).expect("screenshot after the recovery").to_rgba8();
    let fraction = water_fraction(&img);
    assert!(fraction > 0.015, "only {:.2} % water after the recovery", 100.0 * fraction);
}

// The app's simulation driver (`app::lab::Lab`) on a real adapter, without a window.

use sphlab::app::lab::{Lab, PROBE_EVERY_FRAMES};
use sphlab::gpu::gpu_for_tests;
use sphlab::stepper::{Backend, SolverKind};
use sphlab::ui::{StepsPerFrame, UiCommand};

#[test]
fn the_lab_steers_the_gpu_solver_live_and_rebuilds_it_for_structural_changes() {
    let Some(ctx) = gpu_for_tests() else { return };
    let mut lab = Lab::new("dam-break", Some(ctx), Backend::Gpu).expect("lab");
    assert!(lab.on_gpu(), "the dam break runs on the GPU: {:?}", lab.cpu_reason());
    lab.apply(UiCommand::SetStepsPerFrame(StepsPerFrame::Fixed(4)));
    let rows = lab.history.rows.len();
    for _ in 0..PROBE_EVERY_FRAMES {
        lab.frame();
    }
    assert_eq!(lab.steps(), 4 * PROBE_EVERY_FRAMES as u64);
    assert_eq!(lab.history.rows.len(), rows + 1, "one probe row per {PROBE_EVERY_FRAMES} frames");
    let ts = lab.time_step().expect("a CFL readout");
    assert!(ts.cfl_dt_secs > 0.0 && ts.dt_secs > 0.0, "{ts:?}");
    let (t, steps) = (lab.time_secs(), lab.steps());

    // alpha and c0 change live.
    let mut live = lab.live_settings();
    live.alpha = 0.3;
    live.c0 = 300.0;
    lab.apply(UiCommand::SetLive(live));
    assert!(lab.on_gpu() && lab.message.is_none(), "{:?}", lab.message);
    assert_eq!((lab.time_secs(), lab.steps()), (t, steps));
    // XSPH off is structural: the GPU solver is rebuilt from its state, the run goes on.
    live.xsph_eps = 0.0;
    lab.apply(UiCommand::SetLive(live));
    assert!(lab.on_gpu() && lab.message.is_none(), "{:?}", lab.message);
    assert_eq!(lab.params().xsph_eps, 0.0);
    assert!((lab.time_secs() - t).abs() < 1e-9 && lab.steps() == steps, "the rebuild keeps the time and the step count");
    // So are particle shifting, the artificial pressure and the Riemann solver on:
    // rebuilt, and they run.
    live.shifting = 2.0;
    live.tensile = 0.2;
    live.riemann = true;
    lab.apply(UiCommand::SetLive(live));
    assert!(lab.on_gpu() && lab.message.is_none(), "{:?}", lab.message);
    assert!(lab.params().shifting.is_some() && lab.params().tensile.is_some() && lab.params().riemann.is_some());
    assert!((lab.time_secs() - t).abs() < 1e-9 && lab.steps() == steps, "the rebuild keeps the time and the step count");
    lab.apply(UiCommand::Step);
    assert!(lab.paused && lab.steps() == steps + 1 && lab.time_secs() > t);
    assert!(lab.blow_up.is_none(), "{:?}", lab.blow_up);
}

#[test]
fn every_built_in_scene_runs_on_the_gpu_or_says_why_not() {
    let Some(ctx) = gpu_for_tests() else { return };
    for name in ["drop", "hydrostatic", "dam-break"] {
        let mut lab = Lab::new(name, Some(ctx.clone()), Backend::Gpu).expect("lab");
        assert!(lab.on_gpu() || lab.cpu_reason().is_some_and(|r| !r.is_empty()), "{name}: on the CPU without a reason");
        lab.apply(UiCommand::SetStepsPerFrame(StepsPerFrame::Fixed(2)));
        lab.frame();
        assert_eq!(lab.steps(), 2, "{name}");
        assert!(lab.gpu_fluid().is_some() != lab.host_fluid().is_some(), "{name}: exactly one source of particles to draw");
        println!("{name}: {}", if lab.on_gpu() { "GPU".to_string() } else { format!("CPU ({})", lab.cpu_reason().unwrap_or("")) });
    }
}

#[test]
fn auto_times_both_solvers_and_runs_the_faster_and_a_switch_carries_the_state() {
    let Some(ctx) = gpu_for_tests() else { return };
    let software = ctx.adapter_info.device_type == wgpu::DeviceType::Cpu;
    let started = Instant::now();
    let mut lab = Lab::new("dam-break", Some(ctx), Backend::Auto).expect("lab");
    let load = started.elapsed();
    let choice = lab.solver_choice().clone();
    let (cpu, gpu) = (choice.rates.cpu.expect("CPU rate measured"), choice.rates.gpu.expect("GPU rate measured"));
    println!("auto: {:?} in {load:?}: {}", choice.kind, choice.reason);
    let faster = if gpu > cpu { SolverKind::Gpu } else { SolverKind::Cpu };
    assert_eq!(choice.kind, faster, "{}", choice.reason);
    assert!(choice.reason.contains("measured faster"), "{}", choice.reason);
    if software {
        // A software adapter (lavapipe) must not get the dam break: the CPU solver
        // beats it many times over.
        assert_eq!(choice.kind, SolverKind::Cpu, "{}", choice.reason);
    }
    // Live switches carry the state over: the clock, and the particles (as a set).
    lab.apply(UiCommand::SetStepsPerFrame(StepsPerFrame::Fixed(3)));
    lab.frame();
    for to in [Backend::Gpu, Backend::Cpu, Backend::Gpu] {
        lab.remeasure().expect("measure");
        let (t, steps) = (lab.time_secs(), lab.steps());
        let mut before: Vec<[f32; 2]> = lab.fluid_positions().iter().map(|p| p.to_array()).collect();
        lab.apply(UiCommand::SetSolver(to));
        assert_eq!(lab.requested_solver(), to);
        assert_eq!(lab.on_gpu(), to == Backend::Gpu, "{:?}", lab.message);
        assert_eq!((lab.time_secs(), lab.steps()), (t, steps), "the switch keeps the clock");
        lab.remeasure().expect("measure");
        let mut after: Vec<[f32; 2]> = lab.fluid_positions().iter().map(|p| p.to_array()).collect();
        before.sort_by(|a, b| a.partial_cmp(b).unwrap());
        after.sort_by(|a, b| a.partial_cmp(b).unwrap());
        assert_eq!(before, after, "the switch to {to:?} carries the particles over bit for bit");
        lab.frame();
        assert_eq!(lab.steps(), steps + 3, "the run goes on after the switch");
        assert!(lab.blow_up.is_none(), "{:?}", lab.blow_up);
    }
    // The rates measured at load still show after explicit switches.
    assert_eq!(lab.solver_choice().rates, choice.rates);
}

#[test]
fn the_report_says_which_solver_ran_why_and_what_it_did() {
    if !display_or_skip() {
        return;
    }
    let dir = tempfile::tempdir().expect("tempdir");
    let report = dir.path().join("report.json");
    let out = Command::new(env!("CARGO_BIN_EXE_sphlab"))
        .args(["--scene", "dam-break", "--frames", "6", "--report"])
        .arg(&report)
        .output()
        .expect("run sphlab");
    assert!(out.status.success(), "stderr:\n{}", String::from_utf8_lossy(&out.stderr));
    let json: serde_json::Value = serde_json::from_slice(&std::fs::read(&report).expect("the report")).expect("JSON");
    for key in [
        "solver",
        "solver_reason",
        "adapter",
        "solver_rates",
        "frames",
        "steps",
        "sim_time",
        "wall_secs",
        "fluid_particles",
        "paused",
        "pause_reason",
    ] {
        assert!(json.get(key).is_some(), "the report has no `{key}`: {json}");
    }
    assert_eq!(json["frames"], 6);
    assert_eq!(json["fluid_particles"], 3200);
    assert!(json["steps"].as_u64().is_some_and(|s| s > 0), "{json}");
    assert!(json["sim_time"].as_f64().is_some_and(|t| t > 0.0), "{json}");
    assert_eq!(json["paused"], false);
    assert!(json["pause_reason"].is_null());
    let solver = json["solver"].as_str().expect("solver");
    assert!(solver == "cpu" || solver == "gpu", "{json}");
    let (cpu, gpu) = (json["solver_rates"]["cpu"].as_f64(), json["solver_rates"]["gpu"].as_f64());
    if let (Some(cpu), Some(gpu)) = (cpu, gpu) {
        assert_eq!(solver, if gpu > cpu { "gpu" } else { "cpu" }, "{json}");
    } else {
        assert_eq!(solver, "cpu", "without both rates auto runs the CPU solver: {json}");
    }
    if json["adapter"].as_str().is_some_and(|a| a.contains("llvmpipe") || a.contains("Cpu")) {
        assert_eq!(solver, "cpu", "the software adapter must not run the dam break: {json}");
    }
}
