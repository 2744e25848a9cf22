//! Writes a two-snapshot series and reads it back: the `.pvd` index by text, the `.vtu` files
//! with vtkio's own importer.

use glam::Vec2;
use sphlab::vtk::{SnapshotData, SnapshotSeries};
use vtkio::model::{Attribute, CellType, DataSet, Piece, UnstructuredGridPiece, VertexNumbers};
use vtkio::Vtk;

const REST_DENSITY: f32 = 1000.0;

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
            rest_density: REST_DENSITY,
        }
    }
}

/// The value of attribute `name` in a `<DataSet .../>` line of the `.pvd`.
fn xml_attr<'a>(line: &'a str, name: &str) -> &'a str {
    let key = format!(" {name}=\"");
    let start = line.find(&key).unwrap_or_else(|| panic!("no {name} in {line}")) + key.len();
    let len = line[start..].find('"').expect("unterminated attribute");
    &line[start..start + len]
}

/// Imports a `.vtu` and returns its single inline unstructured piece.
fn import_piece(path: &std::path::Path) -> UnstructuredGridPiece {
    let vtk = Vtk::import(path).unwrap_or_else(|e| panic!("import {}: {e}", path.display()));
    let DataSet::UnstructuredGrid { pieces, .. } = vtk.data else {
        panic!("{} is not an UnstructuredGrid", path.display());
    };
    assert_eq!(pieces.len(), 1);
    match pieces.into_iter().next() {
        Some(Piece::Inline(piece)) => *piece,
        _ => panic!("expected one inline piece"),
    }
}

/// The point array `name` of `piece`, converted to `T`.
fn point_array<T: vtkio::model::Scalar>(piece: &UnstructuredGridPiece, name: &str) -> Vec<T> {
    piece
        .data
        .point
        .iter()
        .find_map(|a| match a {
            Attribute::DataArray(d) if d.name == name => d.data.clone().cast_into(),
            _ => None,
        })
        .unwrap_or_else(|| panic!("no point array {name}"))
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
    let pvd_path = dir.path().join("snapshots.pvd");
    let pvd = std::fs::read_to_string(&pvd_path).expect("read .pvd");
    assert!(pvd.contains("<VTKFile type=\"Collection\""), "{pvd}");
    let datasets: Vec<&str> = pvd.lines().filter(|l| l.contains("<DataSet ")).collect();
    assert_eq!(datasets.len(), 2, "{pvd}");
    for (i, (line, t)) in datasets.iter().zip(times).enumerate() {
        let timestep: f64 = xml_attr(line, "timestep").parse().expect("timestep is a number");
        assert_eq!(timestep, t);
        let file = xml_attr(line, "file");
        assert_eq!(file, format!("snapshots/state_{i:05}.vtu"));
        assert!(dir.path().join(file).is_file(), "{file} missing");
    }
    // No temporary files are left behind.
    for folder in [dir.path().to_path_buf(), dir.path().join("snapshots")] {
        for entry in std::fs::read_dir(&folder).expect("read_dir") {
            let name = entry.expect("dir entry").file_name();
            assert!(!name.to_string_lossy().ends_with(".tmp"), "left {name:?}");
        }
    }

    // Re-read the second snapshot with vtkio's importer.
    let piece = import_piece(&dir.path().join("snapshots/state_00001.vtu"));
    let frame = &frames[1];
    assert_eq!(piece.num_points(), 5);

    let points: Vec<f32> = piece.points.clone().cast_into().expect("points");
    let expected_points: Vec<f32> = frame.fluid_pos.iter().chain(&frame.wall_pos).flat_map(|p| [p.x, p.y, 0.0]).collect();
    assert_eq!(points, expected_points);

    assert_eq!(piece.cells.types, vec![CellType::Vertex; 5]);
    let VertexNumbers::XML { connectivity, offsets } = &piece.cells.cell_verts else {
        panic!("XML import gives XML cell numbering");
    };
    assert_eq!(connectivity, &[0, 1, 2, 3, 4]);
    assert_eq!(offsets, &[1, 2, 3, 4, 5]);

    let pressure: Vec<f32> = point_array(&piece, "pressure");
    assert_eq!(pressure, vec![112.5, -3.0, 0.75, 0.0, 0.0]);
    let density: Vec<f32> = point_array(&piece, "density");
    assert_eq!(density, vec![1001.0, 1001.5, 998.25, REST_DENSITY, REST_DENSITY]);
    let kind: Vec<i32> = point_array(&piece, "kind");
    assert_eq!(kind, vec![0, 0, 0, 1, 1]);
    let velocity: Vec<f32> = point_array(&piece, "velocity");
    assert_eq!(velocity, vec![0.0, -0.5, 0.0, 1.0, 0.0, 0.0, -0.25, 2.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);

    // The first snapshot kept its own values.
    let first = import_piece(&dir.path().join("snapshots/state_00000.vtu"));
    let pressure0: Vec<f32> = point_array(&first, "pressure");
    assert_eq!(pressure0, vec![12.5, -3.0, 0.75, 0.0, 0.0]);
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

    // Nothing was added, and the index is still a valid, empty collection.
    assert_eq!(series.len(), 0);
    let pvd = std::fs::read_to_string(dir.path().join("snapshots.pvd")).expect("read .pvd");
    assert!(pvd.contains("<Collection>") && !pvd.contains("<DataSet "), "{pvd}");
}

#[test]
fn no_particles_still_writes_a_valid_file() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut series = SnapshotSeries::new(dir.path()).expect("new series");
    let data =
        SnapshotData { fluid_pos: &[], fluid_vel: &[], fluid_rho: &[], fluid_pressure: &[], wall_pos: &[], rest_density: REST_DENSITY };
    series.write(0.5, &data).expect("write empty snapshot");
    let path = dir.path().join("snapshots/state_00000.vtu");
    // VTK's reader refuses a piece without NumberOfCells, even an empty one.
    let text = std::fs::read_to_string(&path).expect("read .vtu");
    assert!(text.contains("<Piece NumberOfPoints=\"0\" NumberOfCells=\"0\""), "{text}");
    let piece = import_piece(&path);
    assert_eq!(piece.num_points(), 0);
    assert_eq!(piece.cells.types.len(), 0);
}
