//! Particle snapshots as VTK files that ParaView opens, plus a `.pvd` time index.
//!
//! # Format
//!
//! Each snapshot is a serial XML **UnstructuredGrid** file (`.vtu`): one point
//! per particle (z = 0, VTK points are 3D) and one `VTK_VERTEX` (type 1) cell
//! per point, so ParaView renders the particles without a Glyph filter. The
//! XML format is used rather than legacy `.vtk` because ParaView's `.pvd`
//! collection reader only accepts XML datasets, and the `.pvd` is what gives
//! ParaView the simulated time of each snapshot (legacy files would only be a
//! numbered file series with frame indices as time).
//!
//! The XML is written with [`quick_xml`]'s writer, which escapes attribute
//! values and closes every element it opens; the data arrays are inline,
//! base64 encoded and uncompressed (`format="binary"`, `header_type="UInt64"`,
//! little endian, file `version="1.0"`). Each array is one base64 stream of an
//! 8-byte little-endian byte count followed by the values, which is how VTK's
//! own `vtkXMLWriter` writes uncompressed inline binary data (compressed data
//! would need VTK's block header instead). `connectivity` and `offsets` are
//! `Int64`, VTK's `vtkIdType`; `offsets` holds the end of each cell's
//! connectivity, so point i's cell is `connectivity[i..i + 1]`.
//!
//! (vtkio 0.6 wrote this format before; it pulled nom 3 and quick-xml 0.22,
//! whose future-incompatibility warnings every build printed. The base64 encoder
//! is the twenty lines of [`base64_encode`] rather than a crate, so that
//! `tests/vtk_snapshots.rs` can read the files back with an independent decoder,
//! the `base64` crate, and an independent XML parser, `roxmltree`.)
//!
//! Fluid and wall particles share one file and are told apart by the `kind`
//! point array. Point arrays:
//!
//! | name       | type         | components | unit    | walls                               |
//! |------------|--------------|------------|---------|-------------------------------------|
//! | `velocity` | Float32      | 3 (z = 0)  | m/s     | 0                                   |
//! | `density`  | Float32      | 1          | kg/m^2  | their own, or rest density (fixed)  |
//! | `pressure` | Float32      | 1          | Pa      | their own, or 0 (fixed)             |
//! | `kind`     | Int32        | 1          |         | 0 fluid, 1 wall                     |
//!
//! Dynamic wall particles (DBC, mDBC) have a density of their own and the
//! pressure they push the fluid with; fixed (Lennard-Jones) wall particles have
//! neither and are written at the rest density and 0 Pa.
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
use quick_xml::events::{BytesDecl, BytesText, Event};
use quick_xml::Writer;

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
    /// Wall particle positions, m (walls: velocity 0).
    pub wall_pos: &'a [Vec2],
    /// Wall particle densities, kg/m^2: one per wall particle, or empty for walls without
    /// a density of their own (fixed walls), written at `rest_density`.
    pub wall_rho: &'a [f32],
    /// Wall particle pressures, Pa: one per wall particle, or empty (written as 0).
    pub wall_pressure: &'a [f32],
    /// Rest density written for walls without `wall_rho`, kg/m^2.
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
        let arrays = PointArrays::new(data)?;

        let file = format!("{SNAPSHOT_DIR}/{}_{:05}.vtu", self.stem, self.entries.len());
        write_atomically(&self.dir.join(&file), |w| write_vtu(w, &arrays))?;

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
        write_atomically(&self.index_path(), |w| w.write_all(&pvd_document(&self.entries)?))
    }
}

/// The `.pvd` collection listing `entries` (`(time, file relative to the .pvd)`).
///
/// Times use Rust's shortest round-trip `f64` formatting, which never uses an exponent.
fn pvd_document(entries: &[(f64, String)]) -> io::Result<Vec<u8>> {
    let mut w = Writer::new_with_indent(Vec::new(), b' ', 2);
    w.write_event(Event::Decl(BytesDecl::new("1.0", None, None)))?;
    w.create_element("VTKFile")
        .with_attributes([("type", "Collection"), ("version", "0.1"), ("byte_order", "LittleEndian")])
        .write_inner_content(|w| {
            w.create_element("Collection").write_inner_content(|w| {
                for (t, file) in entries {
                    w.create_element("DataSet")
                        .with_attributes([("timestep", t.to_string().as_str()), ("group", ""), ("part", "0"), ("file", file)])
                        .write_empty()?;
                }
                Ok(())
            })?;
            Ok(())
        })?;
    let mut doc = w.into_inner();
    doc.push(b'\n');
    Ok(doc)
}

/// One snapshot's point arrays, fluid particles first, then walls: checked and laid out
/// before any file is created.
struct PointArrays {
    /// x, y, 0 per point.
    points: Vec<f32>,
    /// vx, vy, 0 per point.
    velocity: Vec<f32>,
    density: Vec<f32>,
    pressure: Vec<f32>,
    kind: Vec<i32>,
}

impl PointArrays {
    /// Fails with [`io::ErrorKind::InvalidInput`] if the fluid slices differ in length, or
    /// a wall slice is neither empty nor as long as `wall_pos`.
    fn new(data: &SnapshotData) -> io::Result<Self> {
        let n_fluid = data.fluid_pos.len();
        for (name, len) in
            [("fluid_vel", data.fluid_vel.len()), ("fluid_rho", data.fluid_rho.len()), ("fluid_pressure", data.fluid_pressure.len())]
        {
            if len != n_fluid {
                return Err(invalid_input(format!("{name} has {len} entries but fluid_pos has {n_fluid}")));
            }
        }
        let n_wall = data.wall_pos.len();
        for (name, len) in [("wall_rho", data.wall_rho.len()), ("wall_pressure", data.wall_pressure.len())] {
            if len != 0 && len != n_wall {
                return Err(invalid_input(format!("{name} has {len} entries but wall_pos has {n_wall} (give one per wall or none)")));
            }
        }
        let zeros = |k| std::iter::repeat_n(0.0, k);
        let or_fill = |values: &[f32], fill: f32| if values.is_empty() { vec![fill; n_wall] } else { values.to_vec() };
        Ok(PointArrays {
            points: data.fluid_pos.iter().chain(data.wall_pos).flat_map(|p| [p.x, p.y, 0.0]).collect(),
            velocity: data.fluid_vel.iter().flat_map(|v| [v.x, v.y, 0.0]).chain(zeros(3 * n_wall)).collect(),
            density: data.fluid_rho.iter().copied().chain(or_fill(data.wall_rho, data.rest_density)).collect(),
            pressure: data.fluid_pressure.iter().copied().chain(or_fill(data.wall_pressure, 0.0)).collect(),
            kind: std::iter::repeat_n(KIND_FLUID, n_fluid).chain(std::iter::repeat_n(KIND_WALL, n_wall)).collect(),
        })
    }

    fn len(&self) -> usize {
        self.kind.len()
    }
}

/// `VTK_VERTEX`, VTK's cell type of a single point (`vtkCellType.h`).
const VTK_VERTEX: u8 = 1;

/// Writes `a` as a `.vtu` document (see the module docs for the layout).
fn write_vtu<W: Write>(out: W, a: &PointArrays) -> io::Result<()> {
    let n = a.len();
    let n_str = n.to_string();
    let mut w = Writer::new_with_indent(out, b' ', 2);
    w.write_event(Event::Decl(BytesDecl::new("1.0", None, None)))?;
    w.create_element("VTKFile")
        .with_attributes([
            ("type", "UnstructuredGrid"),
            // 1.0 is the first XML file version with `header_type`.
            ("version", "1.0"),
            ("byte_order", "LittleEndian"),
            ("header_type", "UInt64"),
        ])
        .write_inner_content(|w| {
            w.create_element("UnstructuredGrid").write_inner_content(|w| {
                w.create_element("Piece")
                    .with_attributes([("NumberOfPoints", n_str.as_str()), ("NumberOfCells", n_str.as_str())])
                    .write_inner_content(|w| {
                        w.create_element("PointData")
                            .with_attributes([("Scalars", "pressure"), ("Vectors", "velocity")])
                            .write_inner_content(|w| {
                                data_array(w, Some("velocity"), "Float32", 3, &le_bytes(&a.velocity, f32::to_le_bytes))?;
                                data_array(w, Some("density"), "Float32", 1, &le_bytes(&a.density, f32::to_le_bytes))?;
                                data_array(w, Some("pressure"), "Float32", 1, &le_bytes(&a.pressure, f32::to_le_bytes))?;
                                data_array(w, Some("kind"), "Int32", 1, &le_bytes(&a.kind, i32::to_le_bytes))
                            })?;
                        w.create_element("Points")
                            .write_inner_content(|w| data_array(w, None, "Float32", 3, &le_bytes(&a.points, f32::to_le_bytes)))?;
                        w.create_element("Cells").write_inner_content(|w| {
                            let ids: Vec<i64> = (0..n as i64).collect();
                            data_array(w, Some("connectivity"), "Int64", 1, &le_bytes(&ids, i64::to_le_bytes))?;
                            let ends: Vec<i64> = (1..=n as i64).collect();
                            data_array(w, Some("offsets"), "Int64", 1, &le_bytes(&ends, i64::to_le_bytes))?;
                            data_array(w, Some("types"), "UInt8", 1, &vec![VTK_VERTEX; n])
                        })?;
                        Ok(())
                    })?;
                Ok(())
            })?;
            Ok(())
        })?;
    w.get_mut().write_all(b"\n")
}

/// The little-endian bytes of `values`, one after another.
fn le_bytes<T: Copy, const N: usize>(values: &[T], to_le: fn(T) -> [u8; N]) -> Vec<u8> {
    values.iter().flat_map(|&v| to_le(v)).collect()
}

/// One inline `<DataArray format="binary">` of `bytes` (little-endian values of `vtk_type`):
/// base64 of the UInt64 byte count, then the bytes, as one stream.
fn data_array<W: Write>(w: &mut Writer<W>, name: Option<&str>, vtk_type: &str, components: u32, bytes: &[u8]) -> io::Result<()> {
    let mut block = Vec::with_capacity(8 + bytes.len());
    block.extend_from_slice(&(bytes.len() as u64).to_le_bytes());
    block.extend_from_slice(bytes);
    let components = components.to_string();
    let mut el = w.create_element("DataArray").with_attribute(("type", vtk_type));
    if let Some(name) = name {
        el = el.with_attribute(("Name", name));
    }
    // The base64 alphabet has no character XML needs escaped.
    el.with_attributes([("NumberOfComponents", components.as_str()), ("format", "binary")])
        .write_text_content(BytesText::from_escaped(base64_encode(&block)))?;
    Ok(())
}

/// Base64 with the standard alphabet and `=` padding (RFC 4648, section 4): each 3 bytes
/// become 4 characters of 6 bits each, a last group of 1 or 2 bytes gets 2 or 1 `=`.
fn base64_encode(bytes: &[u8]) -> String {
    const ALPHABET: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for chunk in bytes.chunks(3) {
        let b = [chunk[0], chunk.get(1).copied().unwrap_or(0), chunk.get(2).copied().unwrap_or(0)];
        let group = u32::from(b[0]) << 16 | u32::from(b[1]) << 8 | u32::from(b[2]);
        for i in 0..4 {
            if i <= chunk.len() {
                out.push(ALPHABET[(group >> (18 - 6 * i) & 0x3f) as usize] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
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

fn invalid_input(msg: String) -> io::Error {
    io::Error::new(io::ErrorKind::InvalidInput, msg)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pvd_lists_entries_in_order() {
        let doc = pvd_document(&[(0.0, "snapshots/state_00000.vtu".into()), (0.125, "snapshots/state_00001.vtu".into())]).unwrap();
        let doc = String::from_utf8(doc).unwrap();
        assert!(doc.contains("<DataSet timestep=\"0\" group=\"\" part=\"0\" file=\"snapshots/state_00000.vtu\"/>"));
        assert!(doc.contains("timestep=\"0.125\""));
        assert!(doc.find("state_00000").unwrap() < doc.find("state_00001").unwrap());
    }

    #[test]
    fn mismatched_lengths_are_rejected() {
        let pos = [Vec2::ZERO; 2];
        let vel = [Vec2::ZERO; 1];
        let s = [0.0f32; 2];
        let data = SnapshotData {
            fluid_pos: &pos,
            fluid_vel: &vel,
            fluid_rho: &s,
            fluid_pressure: &s,
            wall_pos: &[],
            wall_rho: &[],
            wall_pressure: &[],
            rest_density: 1000.0,
        };
        let err = PointArrays::new(&data).err().expect("mismatched lengths are refused");
        assert_eq!(err.kind(), io::ErrorKind::InvalidInput);
        assert!(err.to_string().contains("fluid_vel has 1 entries"), "{err}");
    }

    /// RFC 4648, section 10: every padding case.
    #[test]
    fn base64_matches_the_rfc_vectors() {
        for (input, expected) in
            [("", ""), ("f", "Zg=="), ("fo", "Zm8="), ("foo", "Zm9v"), ("foob", "Zm9vYg=="), ("fooba", "Zm9vYmE="), ("foobar", "Zm9vYmFy")]
        {
            assert_eq!(base64_encode(input.as_bytes()), expected, "{input:?}");
        }
        // The last two alphabet characters.
        assert_eq!(base64_encode(&[0xfb, 0xff]), "+/8=");
    }
}
