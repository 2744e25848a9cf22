//! Issue 12, items 3 and 4 in the app: probes pinned with the pointer read what the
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
    let row = probes.measure(s.time_secs, view, lab.measured_walls());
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
    assert!(lab.measured_walls().is_some(), "the dam break has dynamic walls");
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
