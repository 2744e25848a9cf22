//! Writes snapshot series and reads them back with readers that share no code with the
//! writer: the XML with `roxmltree` (src/vtk.rs writes with quick-xml), the inline binary
//! arrays with the `base64` crate (src/vtk.rs has its own encoder). The reader checks the
//! VTK structure ParaView relies on (UnstructuredGrid, one piece, NumberOfPoints and
//! NumberOfCells, each array's UInt64 byte-count header against its length, one
//! `VTK_VERTEX` cell per point) and returns the arrays for the tests to compare.

use std::collections::BTreeMap;
use std::path::Path;

use glam::Vec2;
use sphlab::run::{run, Backend, RunOptions, RunResult};
use sphlab::scene;
use sphlab::sim::Solver;
use sphlab::vtk::{SnapshotData, SnapshotSeries};

const REST_DENSITY: f32 = 1000.0;

/// `VTK_VERTEX` in VTK's `vtkCellType.h`.
const VTK_VERTEX: u8 = 1;

/// One point array as read back: its VTK type name, components and little-endian bytes.
struct Array {
    vtk_type: String,
    components: usize,
    bytes: Vec<u8>,
}

impl Array {
    fn f32s(&self) -> Vec<f32> {
        assert_eq!(self.vtk_type, "Float32");
        self.bytes.chunks_exact(4).map(|b| f32::from_le_bytes(b.try_into().unwrap())).collect()
    }
    fn i32s(&self) -> Vec<i32> {
        assert_eq!(self.vtk_type, "Int32");
        self.bytes.chunks_exact(4).map(|b| i32::from_le_bytes(b.try_into().unwrap())).collect()
    }
    fn i64s(&self) -> Vec<i64> {
        assert_eq!(self.vtk_type, "Int64");
        self.bytes.chunks_exact(8).map(|b| i64::from_le_bytes(b.try_into().unwrap())).collect()
    }
}

/// A `.vtu` file as read back.
struct Vtu {
    num_points: usize,
    /// x, y, z per point.
    points: Vec<f32>,
    /// The point arrays by name, in file order.
    point_data: Vec<(String, Array)>,
    /// `PointData`'s active `Scalars` and `Vectors`.
    active: (String, String),
}

impl Vtu {
    fn array(&self, name: &str) -> &Array {
        self.point_data.iter().find(|(n, _)| n == name).map(|(_, a)| a).unwrap_or_else(|| panic!("no point array {name}"))
    }
    fn names(&self) -> Vec<&str> {
        self.point_data.iter().map(|(n, _)| n.as_str()).collect()
    }
}

/// Bytes of one value of a VTK type.
fn type_size(vtk_type: &str) -> usize {
    match vtk_type {
        "UInt8" | "Int8" => 1,
        "Float32" | "Int32" | "UInt32" => 4,
        "Float64" | "Int64" | "UInt64" => 8,
        t => panic!("unexpected VTK type {t}"),
    }
}

fn attr<'a>(node: roxmltree::Node<'a, '_>, name: &str) -> &'a str {
    node.attribute(name).unwrap_or_else(|| panic!("<{}> has no {name}", node.tag_name().name()))
}

fn only_child<'a, 'i>(node: roxmltree::Node<'a, 'i>, tag: &str) -> roxmltree::Node<'a, 'i> {
    let mut found = node.children().filter(|c| c.has_tag_name(tag));
    let child = found.next().unwrap_or_else(|| panic!("<{}> has no <{tag}>", node.tag_name().name()));
    assert!(found.next().is_none(), "<{}> has more than one <{tag}>", node.tag_name().name());
    child
}

/// Decodes one `<DataArray format="binary">` of `values` tuples: base64 of a UInt64
/// little-endian byte count, then the bytes.
fn read_array(node: roxmltree::Node, values: usize) -> Array {
    assert!(node.has_tag_name("DataArray"));
    assert_eq!(attr(node, "format"), "binary");
    let vtk_type = attr(node, "type").to_string();
    let components: usize = attr(node, "NumberOfComponents").parse().expect("NumberOfComponents is a number");
    let text: String = node.text().unwrap_or("").chars().filter(|c| !c.is_whitespace()).collect();
    let decoded = base64::decode(&text).expect("array is valid base64");
    assert!(decoded.len() >= 8, "array shorter than its UInt64 header");
    let (header, bytes) = decoded.split_at(8);
    let count = u64::from_le_bytes(header.try_into().unwrap()) as usize;
    assert_eq!(count, bytes.len(), "header byte count against the data that follows it");
    assert_eq!(bytes.len(), values * components * type_size(&vtk_type), "array length against NumberOfPoints/Cells");
    Array { vtk_type, components, bytes: bytes.to_vec() }
}

/// Parses a `.vtu` and checks the structure ParaView reads.
fn read_vtu(path: &Path) -> Vtu {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("read {}: {e}", path.display()));
    let doc = roxmltree::Document::parse(&text).unwrap_or_else(|e| panic!("{} is not well-formed XML: {e}", path.display()));
    let root = doc.root_element();
    assert!(root.has_tag_name("VTKFile"));
    assert_eq!(attr(root, "type"), "UnstructuredGrid");
    assert_eq!(attr(root, "byte_order"), "LittleEndian");
    assert_eq!(attr(root, "header_type"), "UInt64");
    let piece = only_child(only_child(root, "UnstructuredGrid"), "Piece");
    let num_points: usize = attr(piece, "NumberOfPoints").parse().expect("NumberOfPoints is a number");
    let num_cells: usize = attr(piece, "NumberOfCells").parse().expect("NumberOfCells is a number");
    assert_eq!(num_cells, num_points, "one vertex cell per particle");

    let points_array = read_array(only_child(only_child(piece, "Points"), "DataArray"), num_points);
    assert_eq!(points_array.components, 3);
    let points = points_array.f32s();

    let cells = only_child(piece, "Cells");
    let cell_array = |name: &str| {
        let node = cells.children().find(|c| c.attribute("Name") == Some(name)).unwrap_or_else(|| panic!("no cell array {name}"));
        read_array(node, num_cells)
    };
    let connectivity = cell_array("connectivity").i64s();
    let offsets = cell_array("offsets").i64s();
    let types = cell_array("types");
    assert_eq!(types.vtk_type, "UInt8");
    assert_eq!(connectivity, (0..num_points as i64).collect::<Vec<_>>(), "cell i is point i");
    assert_eq!(offsets, (1..=num_points as i64).collect::<Vec<_>>(), "offsets end each one-point cell");
    assert!(types.bytes.iter().all(|&t| t == VTK_VERTEX), "every cell is a VTK_VERTEX");

    let data = only_child(piece, "PointData");
    let active = (attr(data, "Scalars").to_string(), attr(data, "Vectors").to_string());
    let point_data =
        data.children().filter(|c| c.is_element()).map(|c| (attr(c, "Name").to_string(), read_array(c, num_points))).collect::<Vec<_>>();
    Vtu { num_points, points, point_data, active }
}

/// The `(timestep, file)` of each `<DataSet>` in a `.pvd`, in order.
fn read_pvd(path: &Path) -> Vec<(f64, String)> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("read {}: {e}", path.display()));
    let doc = roxmltree::Document::parse(&text).unwrap_or_else(|e| panic!("{} is not well-formed XML: {e}", path.display()));
    let root = doc.root_element();
    assert!(root.has_tag_name("VTKFile"));
    assert_eq!(attr(root, "type"), "Collection");
    only_child(root, "Collection")
        .children()
        .filter(|c| c.is_element())
        .map(|c| {
            assert!(c.has_tag_name("DataSet"));
            (attr(c, "timestep").parse().expect("timestep is a number"), attr(c, "file").to_string())
        })
        .collect()
}

/// x, y, 0 per point.
fn xyz(v: &[Vec2]) -> Vec<f32> {
    v.iter().flat_map(|p| [p.x, p.y, 0.0]).collect()
}

/// Snapshot `step` of a tiny scene: 3 fluid particles, 2 wall particles.
struct Frame {
    fluid_pos: Vec<Vec2>,
    fluid_vel: Vec<Vec2>,
    fluid_rho: Vec<f32>,
    fluid_pressure: Vec<f32>,
    wall_pos: Vec<Vec2>,
}

impl Frame {
    fn new(step: usize) -> Self {
        let s = step as f32;
        Frame {
            fluid_pos: vec![Vec2::new(0.1, 0.2 - 0.01 * s), Vec2::new(0.2, 0.2), Vec2::new(0.3, 0.25)],
            fluid_vel: vec![Vec2::new(0.0, -0.5 * s), Vec2::new(1.0, 0.0), Vec2::new(-0.25, 2.0)],
            fluid_rho: vec![1000.0 + s, 1001.5, 998.25],
            fluid_pressure: vec![12.5 + 100.0 * s, -3.0, 0.75],
            wall_pos: vec![Vec2::new(0.0, 0.0), Vec2::new(0.05, 0.0)],
        }
    }

    fn data(&self) -> SnapshotData<'_> {
        SnapshotData {
            fluid_pos: &self.fluid_pos,
            fluid_vel: &self.fluid_vel,
            fluid_rho: &self.fluid_rho,
            fluid_pressure: &self.fluid_pressure,
            wall_pos: &self.wall_pos,
            wall_rho: &[],
            wall_pressure: &[],
            rest_density: REST_DENSITY,
        }
    }
}

#[test]
fn two_snapshots_round_trip() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut series = SnapshotSeries::new(dir.path()).expect("new series");
    assert_eq!(series.len(), 0);

    let times = [0.0, 0.125];
    let frames = [Frame::new(0), Frame::new(1)];
    for (t, frame) in times.iter().zip(&frames) {
        series.write(*t, &frame.data()).expect("write snapshot");
    }
    assert_eq!(series.len(), 2);

    // The index lists both snapshots, in order, with their times; the files exist.
    let entries = read_pvd(&series.index_path());
    assert_eq!(entries.len(), 2);
    for (i, ((timestep, file), t)) in entries.iter().zip(times).enumerate() {
        assert_eq!(*timestep, t);
        assert_eq!(file, &format!("snapshots/state_{i:05}.vtu"));
        assert!(dir.path().join(file).is_file(), "{file} missing");
    }
    // No temporary files are left behind.
    for folder in [dir.path().to_path_buf(), dir.path().join("snapshots")] {
        for entry in std::fs::read_dir(&folder).expect("read_dir") {
            let name = entry.expect("dir entry").file_name();
            assert!(!name.to_string_lossy().ends_with(".tmp"), "left {name:?}");
        }
    }

    let vtu = read_vtu(&dir.path().join("snapshots/state_00001.vtu"));
    let frame = &frames[1];
    assert_eq!(vtu.num_points, 5);
    assert_eq!(vtu.names(), ["velocity", "density", "pressure", "kind"]);
    assert_eq!(vtu.active, ("pressure".to_string(), "velocity".to_string()));
    let expected_points: Vec<f32> = frame.fluid_pos.iter().chain(&frame.wall_pos).flat_map(|p| [p.x, p.y, 0.0]).collect();
    assert_eq!(vtu.points, expected_points);
    assert_eq!(vtu.array("velocity").components, 3);
    assert_eq!(vtu.array("pressure").f32s(), [112.5, -3.0, 0.75, 0.0, 0.0]);
    assert_eq!(vtu.array("density").f32s(), [1001.0, 1001.5, 998.25, REST_DENSITY, REST_DENSITY]);
    assert_eq!(vtu.array("kind").i32s(), [0, 0, 0, 1, 1]);
    assert_eq!(vtu.array("velocity").f32s(), [0.0, -0.5, 0.0, 1.0, 0.0, 0.0, -0.25, 2.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);

    // The first snapshot kept its own values.
    let first = read_vtu(&dir.path().join("snapshots/state_00000.vtu"));
    assert_eq!(first.array("pressure").f32s(), [12.5, -3.0, 0.75, 0.0, 0.0]);

    // Walls with a density and pressure of their own (dynamic walls) get them.
    let data = SnapshotData { wall_rho: &[1002.0, 999.5], wall_pressure: &[250.0, 0.0], ..frame.data() };
    series.write(0.25, &data).expect("write snapshot with wall densities");
    let third = read_vtu(&dir.path().join("snapshots/state_00002.vtu"));
    assert_eq!(third.array("density").f32s(), [1001.0, 1001.5, 998.25, 1002.0, 999.5]);
    assert_eq!(third.array("pressure").f32s(), [112.5, -3.0, 0.75, 250.0, 0.0]);
}

/// Snapshot interval of the run tests, s; they run to twice it.
const SNAP: f64 = 2e-4;

/// Runs `scene` on `backend` to 2 SNAP with a snapshot every SNAP; returns the run and the
/// snapshots read back, in time order (after checking the index's times).
fn run_with_snapshots(scene: &scene::Scene, backend: Backend) -> (RunResult, Vec<Vtu>) {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("run");
    let opts = RunOptions {
        backend,
        end_secs: Some(2.0 * SNAP),
        every_secs: Some(SNAP),
        snapshot_every_secs: Some(SNAP),
        out_dir: Some(out.clone()),
        ..Default::default()
    };
    let result = run(scene, &opts).expect("run");
    assert!(result.error.is_none(), "{:?}", result.error);
    let entries = read_pvd(&out.join("snapshots.pvd"));
    let times: Vec<f64> = entries.iter().map(|e| e.0).collect();
    assert_eq!(times.len(), 3, "{times:?}");
    for (t, expected) in times.iter().zip([0.0, SNAP, 2.0 * SNAP]) {
        assert!((t - expected).abs() < 1e-12, "{times:?}");
    }
    let snapshots = entries.iter().map(|(_, file)| read_vtu(&out.join(file))).collect();
    (result, snapshots)
}

/// The walls as the snapshots write them: (position, density, pressure) of the fixed
/// walls (rest density, 0 Pa), then of the dynamic walls (their own density, its EOS
/// pressure floored at 0).
fn walls_of(solver: &Solver) -> (Vec<Vec2>, Vec<f32>, Vec<f32>) {
    let eos = solver.params.eos;
    let mut out = (Vec::new(), Vec::new(), Vec::new());
    if let Some(w) = &solver.walls {
        out.0.extend(&w.pos);
        out.1.extend(std::iter::repeat_n(eos.rest_density, w.pos.len()));
        out.2.extend(std::iter::repeat_n(0.0, w.pos.len()));
    }
    if let Some(d) = &solver.dynamic_walls {
        out.0.extend(&d.pos);
        out.1.extend(&d.rho);
        out.2.extend(d.rho.iter().map(|&r| eos.pressure(r).max(0.0)));
    }
    out
}

/// The snapshot holds `solver`'s state, value for value, fluid then walls.
fn assert_holds(vtu: &Vtu, solver: &Solver, result: &RunResult) {
    let (f, eos) = (&solver.fluid, solver.params.eos);
    let (walls, wall_rho, wall_pressure) = walls_of(solver);
    assert!(!walls.is_empty(), "the scene has walls");
    assert_eq!(vtu.num_points, f.len() + walls.len());
    assert_eq!(result.summary.particles + result.summary.wall_particles, vtu.num_points);
    let positions: Vec<Vec2> = f.pos.iter().chain(&walls).copied().collect();
    assert_eq!(vtu.points, xyz(&positions));
    let mut velocity = xyz(&f.vel);
    velocity.resize(3 * vtu.num_points, 0.0);
    assert_eq!(vtu.array("velocity").f32s(), velocity);
    let density: Vec<f32> = f.rho.iter().copied().chain(wall_rho).collect();
    assert_eq!(vtu.array("density").f32s(), density);
    let pressure: Vec<f32> = f.rho.iter().map(|&r| eos.pressure(r)).chain(wall_pressure).collect();
    assert_eq!(vtu.array("pressure").f32s(), pressure);
    let mut kinds = BTreeMap::new();
    for k in vtu.array("kind").i32s() {
        *kinds.entry(k).or_insert(0usize) += 1;
    }
    assert_eq!(kinds, BTreeMap::from([(0, f.len()), (1, walls.len())]));
}

/// A run's first snapshot holds the solver's initial state and its last the state of a
/// solver stepped to the same time the way `run` steps (each step clamped to land on the
/// output time), value for value: the hydrostatic column at dx = 0.1 with fixed
/// (Lennard-Jones) walls and with its default dynamic walls, whose density evolves.
#[test]
fn a_runs_snapshots_hold_its_state() {
    for model in ["lennard-jones", "dynamic"] {
        let sets = vec!["dx=0.1".to_string(), format!("boundary.model={model}")];
        let scene = scene::load("hydrostatic", &sets).expect("hydrostatic scene");
        let (result, snapshots) = run_with_snapshots(&scene, Backend::Cpu);
        let mut solver = Solver::new(&scene).expect("solver");
        assert_holds(&snapshots[0], &solver, &result);
        for target in [SNAP, 2.0 * SNAP] {
            while solver.time_secs() < target - 1e-9 * SNAP {
                solver.step(Some(target - solver.time_secs())).expect("step");
            }
        }
        assert_eq!(solver.steps(), result.summary.steps, "{model}");
        assert!(solver.fluid.vel.iter().any(|v| *v != Vec2::ZERO), "the state moved, so the last snapshot is not the first");
        assert_holds(&snapshots[2], &solver, &result);
        if model == "dynamic" {
            let rho = |v: &Vtu| v.array("density").f32s()[solver.num_fluid()..].to_vec();
            assert_ne!(rho(&snapshots[0]), rho(&snapshots[2]), "the dynamic walls' densities evolved");
        }
    }
}

/// `--backend gpu`: the snapshots carry the dynamic walls' densities as the GPU evolved
/// them (read back with the fluid), not the host's values from the start: the last
/// snapshot's wall densities match the CPU run's within 1e-5 of rho0 and differ from
/// the first snapshot's.
#[cfg(feature = "gpu")]
#[test]
fn gpu_snapshots_carry_the_walls_densities() {
    if sphlab::gpu::gpu_for_tests().is_none() {
        return;
    }
    let scene = scene::load("hydrostatic", &["dx=0.1".to_string(), "boundary.model=dynamic".to_string()]).expect("scene");
    let (_, cpu) = run_with_snapshots(&scene, Backend::Cpu);
    let (gpu_result, gpu) = run_with_snapshots(&scene, Backend::Gpu);
    let n_fluid = gpu_result.summary.particles;
    let rho = |v: &Vtu| v.array("density").f32s()[n_fluid..].to_vec();
    let (first, last, cpu_last) = (rho(&gpu[0]), rho(&gpu[2]), rho(&cpu[2]));
    assert_eq!(last.len(), gpu_result.summary.wall_particles);
    assert_ne!(first, last, "the GPU's wall densities at the end are those of the start");
    let worst = last.iter().zip(&cpu_last).map(|(g, c)| (g - c).abs()).fold(0.0f32, f32::max);
    assert!(worst <= 1e-5 * REST_DENSITY, "GPU and CPU wall densities differ by up to {worst} kg/m^2");
}

#[test]
fn bad_input_is_an_error_not_a_panic() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut series = SnapshotSeries::new(dir.path()).expect("new series");
    let frame = Frame::new(0);

    // Non-finite time.
    let err = series.write(f64::NAN, &frame.data()).unwrap_err();
    assert_eq!(err.kind(), std::io::ErrorKind::InvalidInput);

    // Fluid slices of different lengths.
    let short = [1.0f32; 2];
    let data = SnapshotData { fluid_pressure: &short, ..frame.data() };
    let err = series.write(0.0, &data).unwrap_err();
    assert_eq!(err.kind(), std::io::ErrorKind::InvalidInput);
    assert!(err.to_string().contains("fluid_pressure"), "{err}");

    // Wall densities neither empty nor one per wall particle.
    let data = SnapshotData { wall_rho: &[1000.0], ..frame.data() };
    let err = series.write(0.0, &data).unwrap_err();
    assert_eq!(err.kind(), std::io::ErrorKind::InvalidInput);
    assert!(err.to_string().contains("wall_rho has 1 entries but wall_pos has 2"), "{err}");

    // Nothing was added, and the index is still a valid, empty collection.
    assert_eq!(series.len(), 0);
    assert!(read_pvd(&series.index_path()).is_empty());
    assert!(!dir.path().join("snapshots/state_00000.vtu").exists());
}

#[test]
fn no_particles_still_writes_a_valid_file() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut series = SnapshotSeries::new(dir.path()).expect("new series");
    let data = SnapshotData {
        fluid_pos: &[],
        fluid_vel: &[],
        fluid_rho: &[],
        fluid_pressure: &[],
        wall_pos: &[],
        wall_rho: &[],
        wall_pressure: &[],
        rest_density: REST_DENSITY,
    };
    series.write(0.5, &data).expect("write empty snapshot");
    // VTK's reader refuses a piece without NumberOfCells, even an empty one: read_vtu
    // requires both counts.
    let vtu = read_vtu(&dir.path().join("snapshots/state_00000.vtu"));
    assert_eq!(vtu.num_points, 0);
    assert_eq!(vtu.names(), ["velocity", "density", "pressure", "kind"]);
}
