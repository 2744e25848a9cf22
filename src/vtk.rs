//! Particle snapshots as VTK files that ParaView opens, plus a `.pvd` time index.
//!
//! # Format
//!
//! Each snapshot is a serial XML **UnstructuredGrid** file (`.vtu`) written with
//! [`vtkio`]: one point per particle (z = 0, VTK points are 3D) and one
//! `VTK_VERTEX` cell per point, so ParaView renders the particles without a
//! Glyph filter. The XML format is used rather than legacy `.vtk` because
//! ParaView's `.pvd` collection reader only accepts XML datasets, and the
//! `.pvd` is what gives ParaView the simulated time of each snapshot (legacy
//! files would only be a numbered file series with frame indices as time).
//!
//! The arrays are stored inline, base64 encoded and uncompressed
//! (`format="binary"`, `header_type="UInt64"`, little endian, file
//! `version="1.0"`). vtkio 0.6 only writes a single size prefix in front of
//! compressed data, not the block header VTK expects, so compression is left
//! off on purpose. It also drops `NumberOfCells="0"`, which VTK requires, so
//! that attribute is added back for an empty snapshot.
//!
//! Fluid and wall particles share one file and are told apart by the `kind`
//! point array. Point arrays:
//!
//! | name       | type         | components | unit    | walls            |
//! |------------|--------------|------------|---------|------------------|
//! | `velocity` | Float32      | 3 (z = 0)  | m/s     | 0                |
//! | `density`  | Float32      | 1          | kg/m^2  | rest density     |
//! | `pressure` | Float32      | 1          | Pa      | 0                |
//! | `kind`     | Int32        | 1          |         | 0 fluid, 1 wall  |
//!
//! `velocity` is marked as the active vectors and `pressure` as the active
//! scalars.
//!
//! # Layout on disk
//!
//! ```text
//! dir/snapshots.pvd              index: one <DataSet timestep=".." file=".."/> per snapshot
//! dir/snapshots/state_00000.vtu
//! dir/snapshots/state_00001.vtu
//! ...
//! ```
//!
//! Every file is written to a temporary name in the same folder and then
//! renamed over its final name, and the index is rewritten after each
//! snapshot, so a run that is interrupted leaves an index that lists only
//! complete snapshots. (No `fsync`: this guards against the process being
//! stopped, not against power loss.)

use std::fs::{self, File};
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};

use glam::Vec2;
use vtkio::model::{Attribute, Attributes, ByteOrder, CellType, Cells, DataSet, UnstructuredGridPiece, Version, VertexNumbers, Vtk};

/// Name of the `.pvd` index file inside the output folder.
const INDEX_FILE: &str = "snapshots.pvd";
/// Name of the folder, inside the output folder, that holds the `.vtu` files.
const SNAPSHOT_DIR: &str = "snapshots";
/// File stem of each snapshot: `state_00000.vtu`, `state_00001.vtu`, ...
const FILE_STEM: &str = "state";

/// `kind` value of fluid particles.
pub const KIND_FLUID: i32 = 0;
/// `kind` value of wall (boundary) particles.
pub const KIND_WALL: i32 = 1;

/// One snapshot's particle data. Fluid and wall particles go in one file, with a `kind` point
/// field: 0 = fluid, 1 = wall.
///
/// The four fluid slices must have the same length.
#[derive(Clone, Copy, Debug)]
pub struct SnapshotData<'a> {
    /// Fluid particle positions, m.
    pub fluid_pos: &'a [Vec2],
    /// Fluid particle velocities, m/s.
    pub fluid_vel: &'a [Vec2],
    /// Fluid particle densities, kg/m^2.
    pub fluid_rho: &'a [f32],
    /// Fluid particle pressures, Pa.
    pub fluid_pressure: &'a [f32],
    /// Wall particle positions, m (walls: velocity 0, density = rest_density, pressure 0).
    pub wall_pos: &'a [Vec2],
    /// Rest density written for the wall particles, kg/m^2.
    pub rest_density: f32,
}

/// A time series of snapshots in one folder, with its ParaView `.pvd` index.
#[derive(Debug)]
pub struct SnapshotSeries {
    /// Output folder: holds the index and the snapshot folder.
    dir: PathBuf,
    /// File stem of the snapshots (`state`).
    stem: String,
    /// `(simulated time in s, file path relative to dir)` of each snapshot written so far.
    entries: Vec<(f64, String)>,
}

impl SnapshotSeries {
    /// Snapshots go in `dir/snapshots/state_00000.vtu` ...; the index is `dir/snapshots.pvd`
    /// (file paths in it relative to dir).
    ///
    /// Creates the folders as needed and writes an empty index, replacing any index an earlier
    /// run left in `dir` (whose snapshot files would otherwise be overwritten under it).
    pub fn new(dir: &Path) -> io::Result<Self> {
        fs::create_dir_all(dir.join(SNAPSHOT_DIR))?;
        let series = SnapshotSeries { dir: dir.to_path_buf(), stem: FILE_STEM.to_string(), entries: Vec::new() };
        series.write_index()?;
        Ok(series)
    }

    /// Writes one snapshot at simulated time `t_secs` and rewrites the .pvd index.
    ///
    /// Fails with [`io::ErrorKind::InvalidInput`] if `t_secs` is not finite or the fluid slices
    /// differ in length; nothing is written then.
    pub fn write(&mut self, t_secs: f64, data: &SnapshotData) -> io::Result<()> {
        if !t_secs.is_finite() {
            return Err(invalid_input(format!("snapshot time must be finite, got {t_secs}")));
        }
        let xml = vtu_bytes(build_vtk(data)?)?;

        let file = format!("{SNAPSHOT_DIR}/{}_{:05}.vtu", self.stem, self.entries.len());
        write_atomically(&self.dir.join(&file), |w| w.write_all(&xml))?;

        self.entries.push((t_secs, file));
        if let Err(e) = self.write_index() {
            // Keep `entries` in step with the index on disk.
            self.entries.pop();
            return Err(e);
        }
        Ok(())
    }

    /// Number of snapshots written so far.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// Whether no snapshot has been written yet.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// Path of the `.pvd` index, the file to open in ParaView.
    pub fn index_path(&self) -> PathBuf {
        self.dir.join(INDEX_FILE)
    }

    /// Rewrites the `.pvd` index from `entries` (temp file, then rename).
    fn write_index(&self) -> io::Result<()> {
        write_atomically(&self.index_path(), |w| w.write_all(pvd_document(&self.entries).as_bytes()))
    }
}

/// The `.pvd` collection listing `entries` (`(time, file relative to the .pvd)`).
///
/// File names are generated here (`snapshots/state_NNNNN.vtu`), so they need no XML escaping.
/// Times use Rust's shortest round-trip `f64` formatting, which never uses an exponent.
fn pvd_document(entries: &[(f64, String)]) -> String {
    let mut s = String::from(
        "<?xml version=\"1.0\"?>\n\
         <VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n  \
         <Collection>\n",
    );
    for (t, file) in entries {
        s.push_str(&format!("    <DataSet timestep=\"{t}\" group=\"\" part=\"0\" file=\"{file}\"/>\n"));
    }
    s.push_str("  </Collection>\n</VTKFile>\n");
    s
}

/// Builds the vtkio model of one snapshot: fluid particles first, then walls.
fn build_vtk(data: &SnapshotData) -> io::Result<Vtk> {
    let n_fluid = data.fluid_pos.len();
    for (name, len) in
        [("fluid_vel", data.fluid_vel.len()), ("fluid_rho", data.fluid_rho.len()), ("fluid_pressure", data.fluid_pressure.len())]
    {
        if len != n_fluid {
            return Err(invalid_input(format!("{name} has {len} entries but fluid_pos has {n_fluid}")));
        }
    }
    let n_wall = data.wall_pos.len();
    let n = n_fluid + n_wall;
    // vtkio stores the point and cell counts as u32 (and panics past that).
    if u32::try_from(n).is_err() {
        return Err(invalid_input(format!("{n} particles is more than a VTK XML piece holds")));
    }

    let points: Vec<f32> = data.fluid_pos.iter().chain(data.wall_pos).flat_map(|p| [p.x, p.y, 0.0]).collect();
    let velocity: Vec<f32> = data.fluid_vel.iter().flat_map(|v| [v.x, v.y, 0.0]).chain(std::iter::repeat_n(0.0, 3 * n_wall)).collect();
    let density: Vec<f32> = data.fluid_rho.iter().copied().chain(std::iter::repeat_n(data.rest_density, n_wall)).collect();
    let pressure: Vec<f32> = data.fluid_pressure.iter().copied().chain(std::iter::repeat_n(0.0, n_wall)).collect();
    let kind: Vec<i32> = std::iter::repeat_n(KIND_FLUID, n_fluid).chain(std::iter::repeat_n(KIND_WALL, n_wall)).collect();

    // One VTK_VERTEX cell per point. XML offsets are the end of each cell's connectivity.
    let n64 = n as u64;
    let cells = Cells {
        cell_verts: VertexNumbers::XML { connectivity: (0..n64).collect(), offsets: (1..=n64).collect() },
        types: vec![CellType::Vertex; n],
    };

    let piece = UnstructuredGridPiece {
        points: points.into(),
        cells,
        data: Attributes {
            point: vec![
                Attribute::vectors("velocity").with_data(velocity),
                Attribute::generic("density", 1).with_data(density),
                Attribute::scalars("pressure", 1).with_data(pressure),
                Attribute::generic("kind", 1).with_data(kind),
            ],
            cell: Vec::new(),
        },
    };

    Ok(Vtk {
        // 1.0 is the first XML version with `header_type` (vtkio writes UInt64 headers).
        version: Version::new((1, 0)),
        byte_order: ByteOrder::LittleEndian,
        title: String::new(),
        file_path: None,
        data: DataSet::inline(piece),
    })
}

/// Serializes `vtk` as a `.vtu` document.
///
/// vtkio 0.6 leaves out `NumberOfCells` when it is 0, and VTK then refuses the piece ("Piece 0 is
/// missing its NumberOfCells attribute"), so an empty snapshot gets the attribute added here.
fn vtu_bytes(vtk: Vtk) -> io::Result<Vec<u8>> {
    const EMPTY_PIECE: &str = "<Piece NumberOfPoints=\"0\"";
    let mut xml = Vec::new();
    vtk.write_xml(&mut xml).map_err(vtkio_to_io)?;
    let mut text = String::from_utf8(xml).map_err(io::Error::other)?;
    if !text.contains("NumberOfCells=") {
        let at = text.find(EMPTY_PIECE).ok_or_else(|| io::Error::other("vtkio wrote a non-empty piece without NumberOfCells"))?;
        text.insert_str(at + EMPTY_PIECE.len(), " NumberOfCells=\"0\"");
    }
    Ok(text.into_bytes())
}

/// Writes `path` by writing `.NAME.tmp` beside it and renaming that over `path`.
///
/// On failure the temporary file is removed and `path` is left as it was.
fn write_atomically(path: &Path, write: impl FnOnce(&mut BufWriter<File>) -> io::Result<()>) -> io::Result<()> {
    let name = path.file_name().ok_or_else(|| invalid_input(format!("{} has no file name", path.display())))?;
    let mut tmp_name = std::ffi::OsString::from(".");
    tmp_name.push(name);
    tmp_name.push(".tmp");
    let tmp = path.with_file_name(tmp_name);

    let result = File::create(&tmp).and_then(|f| {
        let mut w = BufWriter::new(f);
        write(&mut w)?;
        w.flush()
    });
    match result.and_then(|()| fs::rename(&tmp, path)) {
        Ok(()) => Ok(()),
        Err(e) => {
            // Best effort: the write already failed, report that error rather than this one.
            let _ = fs::remove_file(&tmp);
            Err(e)
        }
    }
}

/// Maps a vtkio error into an [`io::Error`], keeping I/O errors as they are.
fn vtkio_to_io(e: vtkio::Error) -> io::Error {
    match e {
        vtkio::Error::IO(e) => e,
        e => io::Error::other(e),
    }
}

fn invalid_input(msg: String) -> io::Error {
    io::Error::new(io::ErrorKind::InvalidInput, msg)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pvd_lists_entries_in_order() {
        let doc = pvd_document(&[(0.0, "snapshots/state_00000.vtu".into()), (0.125, "snapshots/state_00001.vtu".into())]);
        assert!(doc.contains("<DataSet timestep=\"0\" group=\"\" part=\"0\" file=\"snapshots/state_00000.vtu\"/>"));
        assert!(doc.contains("timestep=\"0.125\""));
        assert!(doc.find("state_00000").unwrap() < doc.find("state_00001").unwrap());
    }

    #[test]
    fn mismatched_lengths_are_rejected() {
        let pos = [Vec2::ZERO; 2];
        let vel = [Vec2::ZERO; 1];
        let s = [0.0f32; 2];
        let data =
            SnapshotData { fluid_pos: &pos, fluid_vel: &vel, fluid_rho: &s, fluid_pressure: &s, wall_pos: &[], rest_density: 1000.0 };
        let err = build_vtk(&data).unwrap_err();
        assert_eq!(err.kind(), io::ErrorKind::InvalidInput);
    }
}
