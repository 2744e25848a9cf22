//! Inflow and outflow (`[[emitter]]`, `[[sink]]`): fluid entering across a
//! segment at a set speed, and fluid removed where it enters a box. What they are and
//! how they are checked; the schedule that applies them to a solver is
//! `sim::flow`.

use super::validate::{check_pair, check_positive, check_rect, fmt_num, MAX_COORD, MAX_INITIAL_SPEED};
use super::{de, invalid, Scene, SceneError, MAX_PARTICLES};
use glam::Vec2;
use serde::{Deserialize, Serialize};

/// The most `[[sink]]`s a scene may have (each is a region every sweep tests each
/// particle against; the GPU's sweep takes them in one small buffer).
pub const MAX_SINKS: usize = 16;

/// Fluid enters across the segment of `width` centred on `at`, perpendicular to
/// `direction`, at `speed`, from `start` to `stop` s: rows of particles on the scene's
/// dx lattice, one row each dx / speed s, width x speed / dx^2 particles per second.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Emitter {
    /// The segment's centre, m.
    #[serde(deserialize_with = "de::pair")]
    pub at: [f32; 2],
    /// The inflow direction (any length > 0: normalised).
    #[serde(deserialize_with = "de::pair")]
    pub direction: [f32; 2],
    /// The segment's length, m (at least dx: one particle per row).
    pub width: f32,
    /// The inflow speed, m/s.
    pub speed: f32,
    /// s
    #[serde(default)]
    pub start: f64,
    /// s (absent: until `time.end`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stop: Option<f64>,
}

/// Fluid entering the box [min, max] (m) is removed.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Sink {
    #[serde(deserialize_with = "de::pair")]
    pub min: [f32; 2],
    #[serde(deserialize_with = "de::pair")]
    pub max: [f32; 2],
}

impl Sink {
    pub fn contains(&self, p: Vec2) -> bool {
        p.x >= self.min[0] && p.x <= self.max[0] && p.y >= self.min[1] && p.y <= self.max[1]
    }
}

impl Emitter {
    /// The unit inflow direction.
    pub fn unit_direction(&self) -> Vec2 {
        Vec2::from(self.direction).normalize_or_zero()
    }

    /// Particles in one row: the width in whole spacings, at least one.
    pub fn per_row(&self, dx: f32) -> u32 {
        ((self.width / dx).round() as u32).max(1)
    }

    /// The time between rows, s: the row before has moved one dx on.
    pub fn row_interval(&self, dx: f32) -> f64 {
        dx as f64 / self.speed as f64
    }

    /// The time it stops, s.
    pub fn stop_secs(&self, end: f64) -> f64 {
        self.stop.unwrap_or(end)
    }

    /// Rows emitted over its whole life: those at start + k dx / speed < stop, by more
    /// than 1e-7 of the span (f32's dx is within 6e-8 of the decimal) (so that dx = 0.02 m, not exact in f32, gives
    /// 2.5 s / 0.02 s = 125 rows, not 126).
    pub fn rows(&self, dx: f32, end: f64) -> f64 {
        let span = self.stop_secs(end) - self.start;
        if span <= 0.0 {
            return 0.0;
        }
        let rows = span / self.row_interval(dx);
        (rows - 1e-7 * rows.max(1.0)).ceil().max(0.0)
    }

    /// Particles emitted over its whole life.
    pub fn total_particles(&self, dx: f32, end: f64) -> f64 {
        self.rows(dx, end) * self.per_row(dx) as f64
    }

    /// The positions of one row just emitted (m), along the segment at dx spacing.
    pub fn row_positions(&self, dx: f32) -> impl Iterator<Item = Vec2> + '_ {
        let d = self.unit_direction();
        let tangent = Vec2::new(-d.y, d.x);
        let n = self.per_row(dx);
        let at = Vec2::from(self.at);
        (0..n).map(move |j| at + tangent * ((j as f32 + 0.5 - 0.5 * n as f32) * dx))
    }
}

impl Scene {
    /// Whether the scene's particle set changes while it runs.
    pub fn has_flows(&self) -> bool {
        !self.emitter.is_empty() || !self.sink.is_empty()
    }

    /// Particles all emitters add over the run (to `time.end`, or their `stop`).
    pub fn emitted_particles(&self) -> f64 {
        self.emitter.iter().map(|e| e.total_particles(self.dx, self.time.end)).sum()
    }

    /// `[[emitter]]` and `[[sink]]`: finite, inside the region, clear of obstacles
    /// (an emitter inside one, or inside a sink, cannot work), and the fluid they add
    /// within the particle limit. `resident` is the particles the scene starts with.
    pub(super) fn check_flows(&self, region: ([f32; 2], [f32; 2]), resident: f64) -> Result<(), SceneError> {
        self.check_sinks(region)?;
        for (i, e) in self.emitter.iter().enumerate() {
            let field = format!("emitter.{i}");
            self.check_emitter_fields(&field, e)?;
            self.check_emitter_segment(&field, e, region)?;
        }
        self.check_emitted_total(resident)
    }

    /// `[[sink]]`: at most [`MAX_SINKS`], each a valid box that overlaps the region.
    fn check_sinks(&self, region: ([f32; 2], [f32; 2])) -> Result<(), SceneError> {
        if self.sink.len() > MAX_SINKS {
            return Err(invalid("sink", format!("{} sinks", self.sink.len()), format!("at most {MAX_SINKS}")));
        }
        for (i, s) in self.sink.iter().enumerate() {
            let field = format!("sink.{i}");
            check_rect(&field, s.min, s.max)?;
            let overlaps = s.max[0] > region.0[0] && s.min[0] < region.1[0] && s.max[1] > region.0[1] && s.min[1] < region.1[1];
            if !overlaps {
                return Err(invalid(
                    format!("{field}.min"),
                    format!("{:?}", s.min),
                    format!(
                        "the box {:?}..{:?} lies outside the region {:?}..{:?}: no fluid can enter it",
                        s.min, s.max, region.0, region.1
                    ),
                ));
            }
        }
        Ok(())
    }

    /// One emitter's own values (`field` names it): finite, in range, and a stop after its start.
    fn check_emitter_fields(&self, field: &str, e: &Emitter) -> Result<(), SceneError> {
        check_pair(&format!("{field}.at"), e.at, MAX_COORD, "[x, y] in m")?;
        check_pair(&format!("{field}.direction"), e.direction, MAX_COORD, "[dx, dy], a direction")?;
        if Vec2::from(e.direction).length() == 0.0 {
            return Err(invalid(
                format!("{field}.direction"),
                format!("{:?}", e.direction),
                "must not be [0, 0]: it is the inflow direction",
            ));
        }
        check_positive(&format!("{field}.width"), e.width)?;
        if e.width < self.dx {
            return Err(invalid(
                format!("{field}.width"),
                fmt_num(e.width as f64),
                format!("must be at least dx = {} m: a row holds one particle per dx", fmt_num(self.dx as f64)),
            ));
        }
        check_positive(&format!("{field}.speed"), e.speed)?;
        if e.speed as f64 > MAX_INITIAL_SPEED {
            return Err(invalid(
                format!("{field}.speed"),
                fmt_num(e.speed as f64),
                format!("must be at most {} m/s", fmt_num(MAX_INITIAL_SPEED)),
            ));
        }
        if !e.start.is_finite() || e.start < 0.0 {
            return Err(invalid(format!("{field}.start"), fmt_num(e.start), "must be a finite time >= 0 s"));
        }
        if let Some(stop) = e.stop {
            if !stop.is_finite() || stop <= e.start {
                return Err(invalid(
                    format!("{field}.stop"),
                    fmt_num(stop),
                    format!("must be a finite time after start = {} s", fmt_num(e.start)),
                ));
            }
        }
        Ok(())
    }

    /// One emitter's segment (`field` names it): inside the region, clear of every
    /// obstacle, a moving obstacle's path and every sink.
    fn check_emitter_segment(&self, field: &str, e: &Emitter, region: ([f32; 2], [f32; 2])) -> Result<(), SceneError> {
        let inside = |p: Vec2| p.x >= region.0[0] && p.x <= region.1[0] && p.y >= region.0[1] && p.y <= region.1[1];
        for p in e.row_positions(self.dx) {
            if !inside(p) {
                return Err(invalid(
                    format!("{field}.at"),
                    format!("{:?}", e.at),
                    format!("its segment reaches {:?}, outside the region {:?}..{:?}", p.to_array(), region.0, region.1),
                ));
            }
            if let Some(k) = self.obstacle.iter().position(|o| o.contains(p)) {
                return Err(invalid(
                    format!("{field}.at"),
                    format!("{:?}", e.at),
                    format!("its segment enters obstacle.{k}: fluid cannot be emitted inside a wall"),
                ));
            }
            // A moving obstacle's path: its bounding box swept up to time.end.
            if let Some((k, (lo, hi))) = self
                .obstacle
                .iter()
                .enumerate()
                .filter(|(_, o)| !o.motion().is_fixed())
                .map(|(k, o)| (k, o.swept_bounds(self.time.end)))
                .find(|(_, (lo, hi))| p.cmpge(*lo).all() && p.cmple(*hi).all())
            {
                return Err(invalid(
                    format!("{field}.at"),
                    format!("{:?}", e.at),
                    format!(
                        "its segment lies in the path of obstacle.{k}, which sweeps {:?}..{:?} up to time.end: keep emitters clear of moving walls",
                        lo.to_array(),
                        hi.to_array()
                    ),
                ));
            }
            if let Some(k) = self.sink.iter().position(|s| s.contains(p)) {
                return Err(invalid(
                    format!("{field}.at"),
                    format!("{:?}", e.at),
                    format!("its segment lies in sink.{k}, which would remove the fluid as it enters"),
                ));
            }
        }
        Ok(())
    }

    /// The fluid the emitters add, with the `resident` particles, within [`MAX_PARTICLES`].
    fn check_emitted_total(&self, resident: f64) -> Result<(), SceneError> {
        let emitted = self.emitted_particles();
        if resident + emitted > MAX_PARTICLES as f64 {
            let worst = self
                .emitter
                .iter()
                .enumerate()
                .max_by(|a, b| a.1.total_particles(self.dx, self.time.end).total_cmp(&b.1.total_particles(self.dx, self.time.end)))
                .map_or(0, |(i, _)| i);
            let e = &self.emitter[worst];
            return Err(invalid(
                format!("emitter.{worst}.speed"),
                fmt_num(e.speed as f64),
                format!(
                    "the emitters add {} particles by t = {} s to the scene's {}; the limit is {MAX_PARTICLES} (lower the speed, the width or the time it runs)",
                    fmt_num(emitted),
                    fmt_num(e.stop_secs(self.time.end)),
                    fmt_num(resident)
                ),
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_row_spans_the_width_across_the_direction() {
        let e = Emitter { at: [1.0, 2.0], direction: [0.0, -3.0], width: 0.4, speed: 2.0, start: 0.0, stop: Some(1.0) };
        let row: Vec<Vec2> = e.row_positions(0.1).collect();
        assert_eq!(row.len(), 4);
        assert!(row.iter().all(|p| (p.y - 2.0).abs() < 1e-6));
        // Along the tangent (-d.y, d.x) = (1, 0) for a downward inflow.
        assert!((row[0].x - 0.85).abs() < 1e-6 && (row[3].x - 1.15).abs() < 1e-6, "{row:?}");
        // width x speed / dx^2 = 0.4 x 2 / 0.01 = 80 per second, over 1 s.
        assert_eq!(e.total_particles(0.1, 5.0), 80.0);
        assert!((e.row_interval(0.1) - 0.05).abs() < 1e-9);
    }
}
