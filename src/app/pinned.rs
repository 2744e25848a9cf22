//! Probes pinned with the pointer: points in the world where the app reads
//! pressure, density and speed live, plots them and exports them to CSV.
//!
//! A pinned probe is read by the headless point probe itself (`probe::point`, the linear
//! MLS fit over the fluid and the dynamic wall particles) with the running solver's EOS,
//! kernel and h, on the state the app measures (`Lab::measure_and_guard`: the CPU
//! solver's arrays, or the GPU solver's read back every `PROBE_EVERY_FRAMES` frames for
//! the plots and the guard): no extra read-back, and on the same state it reads exactly
//! what a `[[probes.point]]` of `sphlab run` reads there.

use crate::probe::point::PointProbes;
use crate::probe::point::Solids;
use crate::probe::ParticleView;
use crate::scene::{PointProbe, PointQuantity};
use crate::sim::SimParams;
use glam::Vec2;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The most probes pinned at once: each costs three passes over the particles per
/// measurement.
pub const MAX_PINNED: usize = 32;

/// What a pinned probe reads, in this order in each row.
pub const QUANTITIES: [PointQuantity; 3] = [PointQuantity::Pressure, PointQuantity::Density, PointQuantity::Speed];

/// The CSV's header (units: m, m, s, Pa, kg/m^2, m/s).
pub const CSV_HEADER: &str = "probe,x,y,t,pressure,density,speed";

/// One reading of a pinned probe.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PinnedRow {
    /// s
    pub t_secs: f64,
    /// Pa
    pub pressure: f64,
    /// kg/m^2
    pub density: f64,
    /// m/s
    pub speed: f64,
}

/// A probe pinned at a world point, with its readings in time order.
#[derive(Debug, Clone, PartialEq)]
pub struct PinnedProbe {
    /// Shown as `#id`; never reused within a session.
    pub id: u32,
    /// m
    pub at: Vec2,
    pub rows: Vec<PinnedRow>,
}

impl PinnedProbe {
    pub fn last(&self) -> Option<&PinnedRow> {
        self.rows.last()
    }
}

/// The pinned probes of the running scene.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PinnedProbes {
    pub probes: Vec<PinnedProbe>,
    last_id: u32,
}

impl PinnedProbes {
    pub fn is_empty(&self) -> bool {
        self.probes.is_empty()
    }

    pub fn len(&self) -> usize {
        self.probes.len()
    }

    pub fn get(&self, id: u32) -> Option<&PinnedProbe> {
        self.probes.iter().find(|p| p.id == id)
    }

    /// Pins a probe at `at` (m) and returns its id.
    pub fn pin(&mut self, at: Vec2) -> u32 {
        self.last_id += 1;
        self.probes.push(PinnedProbe { id: self.last_id, at, rows: Vec::new() });
        self.last_id
    }

    /// Removes probe `id`; false when there is none.
    pub fn remove(&mut self, id: u32) -> bool {
        let before = self.probes.len();
        self.probes.retain(|p| p.id != id);
        self.probes.len() != before
    }

    pub fn clear(&mut self) {
        self.probes.clear();
    }

    /// Forgets the readings, keeps the probes (a reset starts again at t = 0).
    pub fn clear_rows(&mut self) {
        self.probes.iter_mut().for_each(|p| p.rows.clear());
    }

    /// Keeps the readings up to `t_secs` (a restored state's time).
    pub fn truncate_after(&mut self, t_secs: f64) {
        self.probes.iter_mut().for_each(|p| p.rows.retain(|r| r.t_secs <= t_secs));
    }

    /// The headless point probes that read these: three per pinned probe, in the
    /// order of [`QUANTITIES`], with the running solver's EOS, kernel and h (as
    /// `probe::Probes::new` makes them for a scene's `[[probes.point]]`).
    pub fn point_probes(&self, params: &SimParams, solids: &Solids) -> PointProbes {
        let probes = self
            .probes
            .iter()
            .flat_map(|p| {
                QUANTITIES.iter().map(move |&quantity| PointProbe {
                    name: format!("probe{}_{}", p.id, quantity.name()),
                    at: p.at.to_array(),
                    quantity,
                    reference: None,
                })
            })
            .collect();
        PointProbes::new(probes, params, solids.clone())
    }

    /// Reads every probe on a state at `t_secs` and appends the readings. A reading at
    /// or before a probe's last one (after a restore) replaces the rows it follows.
    pub fn measure(&mut self, t_secs: f64, params: &SimParams, solids: &Solids, view: ParticleView, push: Option<&[glam::Vec2]>) {
        if self.probes.is_empty() {
            return;
        }
        let values = self.point_probes(params, solids).measure(t_secs, view, push);
        for (probe, v) in self.probes.iter_mut().zip(values.chunks_exact(QUANTITIES.len())) {
            while probe.rows.last().is_some_and(|r| r.t_secs >= t_secs) {
                probe.rows.pop();
            }
            probe.rows.push(PinnedRow { t_secs, pressure: v[0], density: v[1], speed: v[2] });
        }
    }

    /// The readings as CSV: [`CSV_HEADER`], then one row per probe and reading, probe
    /// by probe in time order.
    pub fn csv(&self) -> String {
        let mut out = String::from(CSV_HEADER);
        out.push('\n');
        for p in &self.probes {
            for r in &p.rows {
                let _ = writeln!(out, "{},{},{},{},{},{},{}", p.id, p.at.x, p.at.y, r.t_secs, r.pressure, r.density, r.speed);
            }
        }
        out
    }

    /// Writes [`PinnedProbes::csv`] to `path`; returns the rows written.
    pub fn write_csv(&self, path: &Path) -> std::io::Result<usize> {
        std::fs::write(path, self.csv())?;
        Ok(self.probes.iter().map(|p| p.rows.len()).sum())
    }

    /// The probe nearest to `at` within `radius` m, if any.
    pub fn nearest(&self, at: Vec2, radius: f32) -> Option<u32> {
        self.probes
            .iter()
            .map(|p| (p.id, p.at.distance(at)))
            .filter(|(_, d)| *d <= radius)
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(id, _)| id)
    }
}

/// Where the panel's "Export CSV" writes: `sphlab-SCENE-SECONDS-probes.csv` in the
/// current folder, beside the screenshots (`sphlab-SCENE-SECONDS.png`).
pub fn default_export_path(scene: &str) -> PathBuf {
    let stem = Path::new(scene).file_stem().map_or_else(|| scene.to_string(), |s| s.to_string_lossy().into_owned());
    let secs = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_secs());
    PathBuf::from(format!("sphlab-{stem}-{secs}-probes.csv"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ids_are_not_reused_and_rows_keep_time_order() {
        let mut p = PinnedProbes::default();
        let a = p.pin(Vec2::new(1.0, 2.0));
        let b = p.pin(Vec2::new(3.0, 4.0));
        assert!(p.remove(a));
        assert!(!p.remove(a));
        let c = p.pin(Vec2::ZERO);
        assert_eq!((a, b, c), (1, 2, 3));
        let row = |t| PinnedRow { t_secs: t, pressure: t, density: 1000.0, speed: 0.0 };
        p.probes[0].rows = vec![row(0.0), row(1.0), row(2.0)];
        p.truncate_after(1.5);
        assert_eq!(p.probes[0].rows.len(), 2);
        assert_eq!(p.nearest(Vec2::new(3.1, 4.0), 0.2), Some(2));
        assert_eq!(p.nearest(Vec2::new(9.0, 9.0), 0.2), None);
        let csv = p.csv();
        assert_eq!(csv.lines().count(), 3, "{csv}");
        assert_eq!(csv.lines().nth(1), Some("2,3,4,0,0,1000,0"));
    }
}
