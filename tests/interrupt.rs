//! Ctrl-C (SIGINT) and SIGTERM on `run`, `sweep` and `bench`: the work stops at the
//! next step boundary, what was done is written (a run's summary.json says
//! "interrupted at t = ..."; a sweep marks its row), and the exit status is 130. And
//! progress: a bar on a terminal, nothing extra when stderr is not one.
#![cfg(unix)]

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

fn spawn(args: &[&str]) -> Child {
    Command::new(env!("CARGO_BIN_EXE_sphlab")).args(args).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().expect("start sphlab")
}

fn signal(child: &Child, name: &str) {
    let ok = Command::new("kill").args([&format!("-{name}"), &child.id().to_string()]).status().expect("kill");
    assert!(ok.success());
}

/// Waits until `file` has at least `lines` lines (the work has started stepping).
fn wait_for_lines(file: &Path, lines: usize) {
    let started = Instant::now();
    while std::fs::read_to_string(file).map_or(0, |s| s.lines().count()) < lines {
        assert!(started.elapsed() < Duration::from_secs(120), "{} never reached {lines} lines", file.display());
        std::thread::sleep(Duration::from_millis(50));
    }
}

fn finish(child: Child) -> (i32, String, String) {
    let out = child.wait_with_output().expect("wait");
    (out.status.code().unwrap_or(-1), String::from_utf8_lossy(&out.stdout).into_owned(), String::from_utf8_lossy(&out.stderr).into_owned())
}

#[test]
fn ctrl_c_stops_a_run_at_a_step_boundary_and_writes_its_summary() {
    for sig in ["INT", "TERM"] {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("run");
        let child = spawn(&["run", "dam-break", "--end", "1000", "--every", "0.01", "--out", out.to_str().unwrap()]);
        wait_for_lines(&out.join("probes.csv"), 3);
        signal(&child, sig);
        let (code, stdout, stderr) = finish(child);
        assert_eq!(code, 130, "SIG{sig}: stdout {stdout}\nstderr {stderr}");
        let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
        let why = s["stopped_early"].as_str().expect("stopped_early");
        assert!(why.starts_with("interrupted at t = "), "{why}");
        let t = s["sim_time"].as_f64().unwrap();
        assert!(t > 0.0 && t < 1000.0, "{t}");
        // The last row is the state it stopped at.
        let csv = std::fs::read_to_string(out.join("probes.csv")).unwrap();
        let last_t: f64 = csv.lines().last().unwrap().split(',').next().unwrap().parse().unwrap();
        assert!((last_t - t).abs() < 1e-9, "{last_t} vs {t}");
        assert!(stderr.contains("interrupted"), "{stderr}");
    }
}

#[test]
fn a_second_ctrl_c_aborts_at_once() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    // A run whose pieces are long: a million particles step slowly.
    let child = spawn(&["run", "dam-break", "--set", "dx=0.05", "--end", "1000", "--out", out.to_str().unwrap()]);
    // The header and the t = 0 row: the run is in its first piece (seconds long).
    wait_for_lines(&out.join("probes.csv"), 2);
    std::thread::sleep(Duration::from_millis(100));
    signal(&child, "INT");
    std::thread::sleep(Duration::from_millis(100));
    signal(&child, "INT");
    let (code, _, stderr) = finish(child);
    assert_eq!(code, 130, "{stderr}");
    assert!(stderr.contains("aborting now"), "{stderr}");
}

#[test]
fn ctrl_c_stops_a_sweep_and_marks_the_interrupted_row() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("sweep");
    let child = spawn(&["sweep", "dam-break", "--vary", "dx=1.0,0.5,0.25", "--end", "1000", "--out", out.to_str().unwrap()]);
    // The header, then the first run is under way.
    wait_for_lines(&out.join("sweep.csv"), 1);
    std::thread::sleep(Duration::from_millis(1500));
    signal(&child, "INT");
    let (code, stdout, stderr) = finish(child);
    assert_eq!(code, 130, "stdout {stdout}\nstderr {stderr}");
    let csv = std::fs::read_to_string(out.join("sweep.csv")).unwrap();
    let rows: Vec<&str> = csv.lines().skip(1).collect();
    assert_eq!(rows.len(), 1, "the sweep stops after the interrupted run: {csv}");
    assert!(rows[0].contains("interrupted at t = "), "{csv}");
}

#[test]
fn ctrl_c_stops_a_bench() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("bench.json");
    let child =
        spawn(&["bench", "drop", "--backend", "cpu", "--particles", "2000,3000", "--seconds", "60", "--json", json.to_str().unwrap()]);
    std::thread::sleep(Duration::from_millis(1500));
    signal(&child, "INT");
    let started = Instant::now();
    let (code, stdout, stderr) = finish(child);
    assert_eq!(code, 130, "stdout {stdout}\nstderr {stderr}");
    assert!(started.elapsed() < Duration::from_secs(20), "it stopped at a step boundary, not after its 60 s");
    assert!(json.exists(), "the finished rows (none here) are written");
}

#[test]
fn no_progress_reaches_stderr_when_it_is_not_a_terminal() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let (code, _, stderr) = finish(spawn(&["run", "dam-break", "--set", "dx=1.0", "--end", "2", "--out", out.to_str().unwrap()]));
    assert_eq!(code, 0, "{stderr}");
    assert!(!stderr.contains("steps/s") && !stderr.contains('\r'), "progress on a pipe: {stderr:?}");
}

#[test]
fn a_terminal_gets_a_progress_bar() {
    // `script` (util-linux) gives the run a pseudo-terminal.
    if Command::new("script").arg("--version").output().is_err() {
        println!("skipping: no `script` to make a pseudo-terminal");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let cmd = format!("{} run dam-break --end 2 --out {}", env!("CARGO_BIN_EXE_sphlab"), out.display());
    let o = Command::new("script").args(["-qec", &cmd, "/dev/null"]).output().expect("script");
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{text}");
    assert!(text.contains("steps/s") && text.contains("of 2 s") && text.contains("left)"), "no progress bar on a terminal: {text}");
}
