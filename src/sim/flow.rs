//! The schedule of a scene's inflow and outflow: when each emitter adds a
//! row of particles and when the sinks are swept, and the mass bookkeeping
//! (initial + emitted - removed) that every probe row is checked against. Solver-
//! agnostic: `stepper::Stepper` stops either solver at each event and applies it
//! (`Solver::add_fluid` / `remove_fluid` on the CPU; the GPU's twins).
//!
//! An emitter's row k is due at t_k = start + k dx / speed (k < rows: t_k < stop),
//! so rows stand dx apart along the inflow and the rate is width x speed / dx^2
//! particles per second. A row applied at t >= t_k is placed where it would be had it
//! entered at t_k: speed (t - t_k) along the inflow. New particles carry the inflow
//! velocity, the rest density rho0 and the lattice mass rho0 dx^2 (kg/m).
//!
//! Sinks are swept every `sink_interval` = 2 dx / v_ref s, v_ref the scene's expected
//! largest speed (`Scene::expected_max_speed`, or c0 / 10 where larger): fluid moves
//! at most about two spacings into a sink before it goes. Both solvers stop at the same events, so
//! their particle counts agree step for step.

use crate::scene::flow::{Emitter, Sink};
use crate::scene::Scene;
use glam::Vec2;
use serde::Serialize;

/// The mass bookkeeping of a run with inflow or outflow, kg/m (2D: per unit depth).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Ledger {
    pub initial_particles: usize,
    pub initial_mass: f64,
    pub emitted_particles: u64,
    pub emitted_mass: f64,
    pub removed_particles: u64,
    pub removed_mass: f64,
}

impl Ledger {
    /// What the fluid should weigh now: initial + emitted - removed, kg/m.
    pub fn expected_mass(&self) -> f64 {
        self.initial_mass + self.emitted_mass - self.removed_mass
    }

    /// What the fluid should count now.
    pub fn expected_particles(&self) -> i64 {
        self.initial_particles as i64 + self.emitted_particles as i64 - self.removed_particles as i64
    }
}

/// Particles to add: positions m, velocities m/s, all at density `rho` kg/m^2 and mass `mass` kg/m.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Emission {
    pub pos: Vec<Vec2>,
    pub vel: Vec<Vec2>,
    pub rho: f32,
    pub mass: f32,
}

impl Emission {
    pub fn len(&self) -> usize {
        self.pos.len()
    }
    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }
}

/// Where fluid is removed: a sink's box, or the app's erase disc. m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Region {
    Box { min: Vec2, max: Vec2 },
    Disc { centre: Vec2, radius: f32 },
}

impl Region {
    pub fn contains(&self, p: Vec2) -> bool {
        match *self {
            Region::Box { min, max } => p.x >= min.x && p.x <= max.x && p.y >= min.y && p.y <= max.y,
            Region::Disc { centre, radius } => p.distance_squared(centre) <= radius * radius,
        }
    }
}

impl From<&Sink> for Region {
    fn from(s: &Sink) -> Self {
        Region::Box { min: Vec2::from(s.min), max: Vec2::from(s.max) }
    }
}

/// What is due at an event.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Due {
    pub emission: Emission,
    /// Sweep the sinks now.
    pub sweep: bool,
}

#[derive(Debug, Clone, PartialEq)]
struct EmitterClock {
    emitter: Emitter,
    /// s between rows
    interval: f64,
    rows: u64,
    done: u64,
}

impl EmitterClock {
    fn next_due(&self) -> Option<f64> {
        (self.done < self.rows).then_some(self.emitter.start + self.done as f64 * self.interval)
    }
}

/// A scene's emitters and sinks, and what they have done so far.
#[derive(Debug, Clone, PartialEq)]
pub struct FlowSchedule {
    emitters: Vec<EmitterClock>,
    sinks: Vec<Sink>,
    /// s between sink sweeps
    sink_interval: f64,
    sweeps: u64,
    dx: f32,
    rest_density: f32,
    pub ledger: Ledger,
}

/// Slack on "due at or before t", s: the solvers land on an event's time to about
/// f32's resolution of the time step (the GPU's clock), never further.
fn slack(t: f64) -> f64 {
    1e-7 * (1.0 + t.abs())
}

/// The speed the sinks' sweep interval is set by, m/s: the scene's expected largest
/// speed, or the one its sound speed was chosen for (c0 / 10, eq 37) where that is
/// larger (a still scene with an explicit c0, or one the tools stir).
fn reference_speed(scene: &Scene) -> f64 {
    let designed = crate::sim::SimParams::from_scene(scene).map_or(0.0, |p| 0.1 * p.eos.c0 as f64);
    (scene.expected_max_speed() as f64).max(designed).max(1e-9)
}

impl FlowSchedule {
    /// The schedule of `scene`'s flows (None: it has none), starting at t = 0 from
    /// `initial_particles` of `initial_mass` kg/m.
    pub fn new(scene: &Scene, initial_particles: usize, initial_mass: f64) -> Option<Self> {
        if !scene.has_flows() {
            return None;
        }
        let mut flows = Self::empty(scene, initial_particles, initial_mass, 0.0);
        let dx = scene.dx;
        flows.emitters = scene
            .emitter
            .iter()
            .map(|e| EmitterClock { emitter: e.clone(), interval: e.row_interval(dx), rows: e.rows(dx, scene.time.end) as u64, done: 0 })
            .collect();
        flows.sinks = scene.sink.clone();
        Some(flows)
    }

    /// A schedule with no emitter or sink yet, at `now` s (the app's pour and erase
    /// tools add to it).
    pub fn empty(scene: &Scene, initial_particles: usize, initial_mass: f64, now: f64) -> Self {
        let sink_interval = 2.0 * scene.dx as f64 / reference_speed(scene);
        Self {
            emitters: Vec::new(),
            sinks: Vec::new(),
            sink_interval,
            sweeps: (now / sink_interval).ceil() as u64,
            dx: scene.dx,
            rest_density: scene.rest_density,
            ledger: Ledger { initial_particles, initial_mass, ..Ledger::default() },
        }
    }

    /// Starts `emitter` at `now` s (its `start` is set to now), running until its
    /// `stop` or, without one, until [`FlowSchedule::stop_emitter`]; returns its index.
    pub fn start_emitter(&mut self, mut emitter: Emitter, now: f64) -> usize {
        emitter.start = now;
        let interval = emitter.row_interval(self.dx);
        let rows = match emitter.stop {
            Some(_) => emitter.rows(self.dx, f64::INFINITY) as u64,
            None => u64::MAX,
        };
        self.emitters.push(EmitterClock { emitter, interval, rows, done: 0 });
        self.emitters.len() - 1
    }

    /// Stops emitter `index` now: no row after those already due.
    pub fn stop_emitter(&mut self, index: usize) {
        if let Some(c) = self.emitters.get_mut(index) {
            c.rows = c.done;
        }
    }

    /// Particles the emitters with an end are still to add.
    pub fn scheduled_particles(&self) -> u64 {
        self.emitters.iter().filter(|c| c.rows < u64::MAX).map(|c| (c.rows - c.done) * c.emitter.per_row(self.dx) as u64).sum()
    }

    /// Moves emitter `index` to `at` (m), keeping its cadence: the next row comes when
    /// it would have (the pour tool dragged).
    pub fn move_emitter(&mut self, index: usize, at: Vec2) {
        if let Some(c) = self.emitters.get_mut(index) {
            c.emitter.at = at.to_array();
        }
    }

    /// Stops every emitter without an end (the pour tool's, once its owner lets go of
    /// it, e.g. after restoring a state saved mid-pour).
    pub fn stop_open_emitters(&mut self) {
        for c in &mut self.emitters {
            if c.rows == u64::MAX {
                c.rows = c.done;
            }
        }
    }

    /// Emitters still to emit a row.
    pub fn active_emitters(&self) -> usize {
        self.emitters.iter().filter(|c| c.done < c.rows).count()
    }

    /// The sinks, as regions to remove fluid from.
    pub fn sink_regions(&self) -> Vec<Region> {
        self.sinks.iter().map(Region::from).collect()
    }

    /// s between sink sweeps.
    pub fn sink_interval(&self) -> f64 {
        self.sink_interval
    }

    /// When the next event falls (it may be now or past: then it is due), or None.
    pub fn next_due(&self) -> Option<f64> {
        let rows = self.emitters.iter().filter_map(EmitterClock::next_due);
        let sweep = (!self.sinks.is_empty()).then_some(self.sweeps as f64 * self.sink_interval);
        rows.chain(sweep).reduce(f64::min)
    }

    /// Whether an event is due at `t` s.
    pub fn is_due(&self, t: f64) -> bool {
        self.next_due().is_some_and(|e| e <= t + slack(t))
    }

    /// Takes what is due at `t` s: every emitter row with t_k <= t (placed as if it
    /// entered at t_k), and a sink sweep if one is due. The emission is counted in the
    /// ledger here; the sweep's removals by [`FlowSchedule::record_removed`].
    pub fn take_due(&mut self, t: f64) -> Due {
        let mut due = Due {
            emission: Emission { rho: self.rest_density, mass: self.rest_density * self.dx * self.dx, ..Emission::default() },
            sweep: false,
        };
        for c in &mut self.emitters {
            while let Some(tk) = c.next_due().filter(|&tk| tk <= t + slack(t)) {
                let d = c.emitter.unit_direction();
                let travelled = (c.emitter.speed as f64 * (t - tk)).max(0.0) as f32;
                for p in c.emitter.row_positions(self.dx) {
                    due.emission.pos.push(p + d * travelled);
                    due.emission.vel.push(d * c.emitter.speed);
                }
                c.done += 1;
            }
        }
        if !self.sinks.is_empty() {
            while self.sweeps as f64 * self.sink_interval <= t + slack(t) {
                self.sweeps += 1;
                due.sweep = true;
            }
        }
        self.ledger.emitted_particles += due.emission.len() as u64;
        self.ledger.emitted_mass += due.emission.len() as f64 * due.emission.mass as f64;
        due
    }

    /// Takes back an emission counted by [`FlowSchedule::take_due`] that the solver
    /// could not add (its rows are gone: the books count only what entered).
    pub fn uncount(&mut self, e: &Emission) {
        self.ledger.emitted_particles -= e.len() as u64;
        self.ledger.emitted_mass -= e.len() as f64 * e.mass as f64;
    }

    /// Counts a sweep's removals: `count` particles of `mass` kg/m in all.
    pub fn record_removed(&mut self, count: usize, mass: f64) {
        self.ledger.removed_particles += count as u64;
        self.ledger.removed_mass += mass;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scene() -> Scene {
        let mut s = crate::scene::load("pour-and-drain", &["emitter=[]".into(), "sink=[]".into()]).unwrap();
        s.emitter.push(Emitter { at: [0.5, 1.5], direction: [0.0, -1.0], width: 0.1, speed: 1.0, start: 0.1, stop: Some(0.3) });
        s
    }

    #[test]
    fn rows_fall_due_dx_over_speed_apart_and_are_placed_where_they_would_be() {
        let s = scene();
        let dx = s.dx;
        let mut f = FlowSchedule::new(&s, 10, 1.0).unwrap();
        assert_eq!(f.next_due(), Some(0.1));
        assert!(f.take_due(0.05).emission.is_empty());
        // Two rows are due by 0.1 + dx: the second just entered, the first moved dx on.
        let due = f.take_due(0.1 + dx as f64);
        let per_row = s.emitter[0].per_row(dx) as usize;
        assert_eq!(due.emission.len(), 2 * per_row);
        assert!((due.emission.pos[0].y - (1.5 - dx)).abs() < 1e-5, "{:?}", due.emission.pos[0]);
        assert!((due.emission.pos[per_row].y - 1.5).abs() < 1e-5);
        assert_eq!(due.emission.vel[0], Vec2::new(0.0, -1.0));
        // By the end: (stop - start) speed / dx rows, and the ledger counts them.
        let rest = f.take_due(10.0);
        let rows = (0.2 / dx as f64).round() as usize;
        assert_eq!(2 * per_row + rest.emission.len(), rows * per_row);
        assert_eq!(f.ledger.emitted_particles as usize, rows * per_row);
        assert!((f.ledger.expected_mass() - (1.0 + (rows * per_row) as f64 * (1000.0 * dx * dx) as f64)).abs() < 1e-9);
        assert_eq!(f.next_due(), None);
    }
}
