//! The command-line contract: `sphlab run SCENE ...` writes probes.csv and summary.json
//! with the documented columns and keys; bad input exits non-zero naming the key.

use std::path::Path;
use std::process::Command;

fn sphlab(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_sphlab")).args(args).output().expect("run sphlab")
}

fn read_summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

#[test]
fn run_writes_probes_and_summary() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("drop");
    let o = sphlab(&["run", "drop", "--end", "0.0008", "--every", "0.0002", "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let csv = std::fs::read_to_string(out.join("probes.csv")).unwrap();
    let mut lines = csv.lines();
    let header = lines.next().unwrap();
    assert!(header.starts_with("t,kinetic_energy,max_speed,max_density_error,escaped,pressure_noise,min_interior_pressure,semi_major,semi_minor,centre_pressure"), "{header}");
    let rows: Vec<Vec<f64>> = lines.map(|l| l.split(',').map(|v| v.parse().unwrap()).collect()).collect();
    assert_eq!(rows.len(), 5, "rows at 0, 0.2, 0.4, 0.6, 0.8 ms");
    assert!((rows[4][0] - 0.0008).abs() < 1e-12);
    assert!(rows.iter().flatten().all(|v| v.is_finite()));
    let s = read_summary(&out);
    for key in ["scene", "backend", "particles", "steps", "sim_time", "wall_secs", "particle_steps_per_sec", "errors"] {
        assert!(s.get(key).is_some(), "summary.json lacks `{key}`: {s}");
    }
    assert_eq!(s["scene"], "drop");
    assert_eq!(s["backend"], "cpu");
    assert!(s["errors"]["semi_major_max_rel_err"].as_f64().unwrap() < 0.01);

    // An existing run is not overwritten without --force.
    let again = sphlab(&["run", "drop", "--end", "0.0002", "--out", out.to_str().unwrap()]);
    assert!(!again.status.success());
    assert!(String::from_utf8_lossy(&again.stderr).contains("--force"));
    let forced = sphlab(&["run", "drop", "--end", "0.0002", "--out", out.to_str().unwrap(), "--force"]);
    assert!(forced.status.success(), "{}", String::from_utf8_lossy(&forced.stderr));
}

#[test]
fn run_prints_each_measure_in_its_unit_with_its_target() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("dam");
    let o = sphlab(&["run", "dam-break", "--set", "dx=2.0", "--end", "1.2", "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    let line = |name: &str| {
        stdout.lines().find(|l| l.split_whitespace().next() == Some(name)).unwrap_or_else(|| panic!("no `{name}` line in\n{stdout}"))
    };
    // A count is an integer, a pressure carries Pa, a relative error %, and the documented
    // target stands beside its measure.
    let count = line("front_points_compared").split_whitespace().nth(1).unwrap().to_string();
    assert!(count.parse::<u32>().is_ok(), "{count}");
    assert!(line("min_interior_pressure").ends_with(" Pa"), "{}", line("min_interior_pressure"));
    assert!(line("front_max_rel_err").ends_with(" %"), "{}", line("front_max_rel_err"));
    let suction = line("min_interior_pressure_rel");
    assert!(
        suction.split('(').next().unwrap().trim_end().ends_with("rho0 g H") && suction.contains("(target >= -0.2 rho0 g H"),
        "{suction}"
    );
    assert!(line("column_height_mean_rel_err").contains("(target <= 5 %"), "{}", line("column_height_mean_rel_err"));
}

#[test]
fn steps_set_and_snapshots() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("db");
    let o = sphlab(&[
        "run",
        "dam-break",
        "--steps",
        "7",
        "--set",
        "dx=1.0",
        "--set",
        "viscosity.alpha=0.2",
        "--snapshots",
        "0.001",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = read_summary(&out);
    assert_eq!(s["steps"], 7);
    assert_eq!(s["particles"], 800, "dx = 1 m: 20 x 40 particles");
    assert_eq!(s["settings"]["alpha"].as_f64().unwrap() as f32, 0.2);
    let header = std::fs::read_to_string(out.join("probes.csv")).unwrap();
    assert!(header
        .lines()
        .next()
        .unwrap()
        .ends_with("front,column_height,T,front_over_width,tau,column_over_height,fluid_particles,fluid_mass"));
    let pvd = std::fs::read_to_string(out.join("snapshots.pvd")).unwrap();
    assert!(pvd.matches("<DataSet").count() >= 2, "{pvd}");
}

#[test]
fn bad_set_key_exits_non_zero_naming_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("x");
    let o = sphlab(&["run", "hydrostatic", "--set", "viscosity.alhpa=0.3", "--out", out.to_str().unwrap()]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("alhpa") && err.contains("alpha"), "{err}");
    let o = sphlab(&["run", "hydrostatic", "--set", "dx=-1", "--out", out.to_str().unwrap()]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("dx"));
    let o = sphlab(&["run", "nowhere.toml"]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("nowhere.toml"));
}

#[test]
fn hydrostatic_probe_header_and_user_scene_file() {
    let dir = tempfile::tempdir().unwrap();
    let scene_path = dir.path().join("pool.toml");
    std::fs::write(
        &scene_path,
        "name = \"pool\"\ndx = 0.1\ngravity = [0.0, -9.81]\ntime = { end = 0.01, output_every = 0.005 }\n\
         [tank]\nmin = [0.0, 0.0]\nmax = [2.0, 2.0]\nwalls = [\"left\", \"right\", \"bottom\", \"top\"]\n\
         [[fluid]]\nshape = \"box\"\nmin = [0.0, 0.0]\nmax = [1.0, 1.0]\n\
         [[fluid]]\nshape = \"circle\"\ncentre = [1.5, 1.5]\nradius = 0.3\ninitial = { kind = \"uniform\", velocity = [0.0, -1.0] }\n",
    )
    .unwrap();
    let out = dir.path().join("pool-out");
    let o = sphlab(&["run", scene_path.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let header = std::fs::read_to_string(out.join("probes.csv")).unwrap();
    assert_eq!(
        header.lines().next().unwrap(),
        "t,kinetic_energy,max_speed,max_density_error,escaped,pressure_noise,min_interior_pressure,fluid_particles,fluid_mass"
    );
    assert_eq!(read_summary(&out)["scene"], "pool");
}

#[test]
fn bench_prints_a_row_per_backend_and_count() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("bench.json");
    let o = sphlab(&["bench", "drop", "--backend", "cpu", "--particles", "300,1200", "--seconds", "0.1", "--json", json.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rows: Vec<serde_json::Value> = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(rows.len(), 2, "{rows:?}");
    for (row, target) in rows.iter().zip([300.0, 1200.0]) {
        let n = row["particles"].as_f64().unwrap();
        assert!((n - target).abs() < 0.1 * target, "{n} particles for a target of {target}");
        assert!(row["particle_steps_per_sec"].as_f64().unwrap() > 0.0);
        // What the timed steps cost the process (getrusage): numbers on unix, null
        // where the platform cannot say, never missing.
        for key in ["user_secs", "sys_secs", "voluntary_context_switches", "involuntary_context_switches"] {
            let v = row.get(key).unwrap_or_else(|| panic!("bench row without `{key}`: {row}"));
            if cfg!(unix) {
                assert!(v.as_f64().is_some_and(|x| x >= 0.0), "`{key}` = {v}");
            } else {
                assert!(v.is_null() || v.is_number(), "`{key}` = {v}");
            }
        }
        assert!(row["user_secs"].as_f64().unwrap_or(1.0) > 0.0, "the timed steps took no user CPU time: {row}");
    }
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.lines().next().is_some_and(|h| h.contains("user s") && h.contains("sys s") && h.contains("vol. cs")), "{stdout}");
    let one = sphlab(&["bench", "drop", "--backend", "cpu", "--particles", "300", "--seconds", "0.05", "--threads", "1"]);
    assert!(one.status.success(), "{}", String::from_utf8_lossy(&one.stderr));
    assert!(String::from_utf8_lossy(&one.stdout).contains("CPU, 1 threads"), "{}", String::from_utf8_lossy(&one.stdout));
    let bad = sphlab(&["bench", "drop", "--particles", "0"]);
    assert!(!bad.status.success() && String::from_utf8_lossy(&bad.stderr).contains("--particles"));
}

#[test]
fn too_many_probe_rows_are_refused_before_running() {
    let dir = tempfile::tempdir().unwrap();
    let o = sphlab(&["run", "drop", "--every", "1e-20", "--out", dir.path().join("x").to_str().unwrap()]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("--every"), "{}", String::from_utf8_lossy(&o.stderr));
}

#[test]
fn show_takes_a_preset_before_set() {
    let o = sphlab(&["show", "dam-break", "--preset", "seed"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("model = \"lennard-jones\""), "{text}");
    // The derived values follow as comments: c0 = 10 sqrt(2 g 40 m).
    for needle in ["# c0 = 280.14", "10 v_max, eq 37", "# h = 0.65 m", "D = 1962", "3200 fluid, 967 wall", "# memory: CPU about"] {
        assert!(text.contains(needle), "`{needle}` not in\n{text}");
    }
    // Still a scene file: it loads back.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("shown.toml");
    std::fs::write(&path, text.as_bytes()).unwrap();
    sphlab::scene::load(path.to_str().unwrap(), &[]).expect("the shown scene loads");
    let o = sphlab(&["show", "dam-break", "--preset", "seed", "--set", "boundary.model=mdbc"]);
    assert!(String::from_utf8_lossy(&o.stdout).contains("model = \"mdbc\""), "--set wins over the preset");
    let o = sphlab(&["show", "dam-break", "--preset", "ultra"]);
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("seed"), "{}", String::from_utf8_lossy(&o.stderr));
}

#[test]
fn out_onto_a_file_and_unbounded_snapshots_are_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("afile");
    std::fs::write(&file, "not a folder").unwrap();
    let o = sphlab(&["run", "drop", "--end", "0.0002", "--out", file.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("is a file, not a folder") && err.contains("--out"), "{err}");
    assert!(!err.contains("os error"), "{err}");
    let out = dir.path().join("snaps");
    let o = sphlab(&["run", "drop", "--end", "0.0038", "--snapshots", "1e-12", "--out", out.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("--snapshots") && err.contains("10000"), "{err}");
    assert!(!out.join("snapshots").exists(), "snapshots were written before the refusal");
}

#[test]
fn run_with_backend_auto_says_which_solver_ran_and_why() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("auto");
    let o = sphlab(&["run", "dam-break", "--set", "dx=1.0", "--end", "0.05", "--backend", "auto", "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = read_summary(&out);
    let backend = s["backend"].as_str().expect("backend");
    assert!(backend == "cpu" || backend == "gpu", "{s}");
    let reason = s["backend_reason"].as_str().expect("backend_reason");
    let (cpu, gpu) = (s["backend_rates"]["cpu"].as_f64(), s["backend_rates"]["gpu"].as_f64());
    match (cpu, gpu) {
        (Some(c), Some(g)) => {
            assert_eq!(backend, if g > c { "gpu" } else { "cpu" }, "{s}");
            assert!(reason.contains("measured faster"), "{reason}");
        }
        // No adapter here: the CPU, saying so.
        _ => assert!(backend == "cpu" && reason.contains("GPU"), "{s}"),
    }
    // An explicit backend is what ran, and says it was asked for.
    let cpu_out = dir.path().join("cpu");
    let o = sphlab(&["run", "dam-break", "--set", "dx=1.0", "--end", "0.01", "--out", cpu_out.to_str().unwrap()]);
    assert!(o.status.success());
    let s = read_summary(&cpu_out);
    assert_eq!(s["backend"], "cpu");
    assert!(s["backend_reason"].as_str().is_some_and(|r| r.contains("asked")), "{s}");
    assert!(s["backend_rates"]["cpu"].is_null());
}

/// Counts with no useful upper end are bounded, naming the flag and the bound: a pool of
/// 100 000 threads took minutes to start; `--seconds 1e300` and `render --end 1e300` ran
/// until a signal.
#[test]
fn unbounded_threads_seconds_and_render_ends_are_refused_by_name() {
    let refused = |args: &[&str], needles: &[&str]| {
        let o = sphlab(args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{args:?} was accepted");
        for n in needles {
            assert!(err.contains(n), "{args:?}: `{err}` does not mention `{n}`");
        }
    };
    refused(&["run", "drop", "--set", "dx=0.1", "--steps", "1", "--threads", "100000"], &["--threads 100000", "at most"]);
    refused(&["bench", "drop", "--backend", "cpu", "--particles", "300", "--seconds", "1e300"], &["--seconds", "at most 3600"]);
    refused(&["render", "drop", "--end", "1e300", "--out", "never.png"], &["--end", "at most 1e6"]);
    let dir = tempfile::tempdir().unwrap();
    let ok =
        sphlab(&["run", "drop", "--set", "dx=0.1", "--steps", "1", "--threads", "2", "--out", dir.path().to_str().unwrap(), "--force"]);
    assert!(ok.status.success(), "{}", String::from_utf8_lossy(&ok.stderr));
}

/// Obstacles that displace every fluid particle leave a run of walls alone, whose probes
/// all read 0: refused, naming the fluid.
#[test]
fn a_scene_whose_obstacles_hold_all_its_fluid_is_refused() {
    let o = sphlab(&[
        "run",
        "dam-break",
        "--set",
        "obstacle=[{ shape = \"box\", min = [0.1, 0.1], max = [24.0, 44.0] }]",
        "--steps",
        "1",
        "--out",
        "never",
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "accepted");
    assert!(err.contains("`fluid`") && err.contains("outside the obstacles"), "{err}");
}

#[test]
fn run_warns_on_pressure_far_past_the_built_in_scenes() {
    use sphlab::cli::pressure_warning;
    let errors = |noise: f64, suction: f64| {
        [("pressure_noise_rel".to_string(), noise), ("min_interior_pressure_rel".to_string(), suction)].into_iter().collect()
    };
    // The built-in scenes' worst at their defaults (the square dam break): no warning.
    assert_eq!(pressure_warning(&errors(0.066, -3.4)), None);
    // A user's tank with the schema's defaults (noise 0.39, suction -7.5 rho g H).
    let w = pressure_warning(&errors(0.39, -7.5)).expect("a warning");
    assert!(w.contains("0.390") && w.contains("-7.50") && w.contains("riemann.enabled") && w.contains("mdbc"), "{w}");
    assert!(pressure_warning(&errors(0.01, -6.0)).expect("suction alone").contains("suction"));
    // A scene without a pressure scale reports neither: nothing to compare.
    assert_eq!(pressure_warning(&std::collections::BTreeMap::new()), None);
}

#[test]
fn the_command_summary_in_the_docs_names_every_subcommand_and_flag() {
    let doc = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/docs/cli.md")).unwrap();
    // The summary is the first fenced block of docs/cli.md.
    let summary = doc.split("```").nth(1).expect("a fenced summary");
    let flags = |args: &[&str]| -> Vec<String> {
        let help = String::from_utf8_lossy(&sphlab(args).stdout).to_string();
        help.lines()
            .filter_map(|l| l.trim_start().strip_prefix("--").map(|f| format!("--{}", f.split([' ', '<', ',']).next().unwrap())))
            .filter(|f| f != "--help" && f != "--version")
            .collect()
    };
    let top = String::from_utf8_lossy(&sphlab(&["--help"]).stdout).to_string();
    let commands: Vec<String> = top
        .lines()
        .skip_while(|l| !l.starts_with("Commands:"))
        .skip(1)
        .take_while(|l| l.starts_with("  "))
        .filter_map(|l| l.split_whitespace().next().map(String::from))
        .filter(|c| c != "help")
        .collect();
    assert!(commands.len() >= 8, "{top}");
    for flag in flags(&["--help"]) {
        assert!(summary.contains(&flag), "docs/cli.md's summary lacks the app's {flag}");
    }
    for command in &commands {
        assert!(summary.contains(&format!("sphlab {command}")), "docs/cli.md's summary lacks `sphlab {command}`");
        for flag in flags(&[command, "--help"]) {
            assert!(summary.contains(&flag), "docs/cli.md's summary lacks {command}'s {flag}");
        }
    }
}
