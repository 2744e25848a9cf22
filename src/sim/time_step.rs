//! The stable time step (Monaghan 1992/1994; docs/physics.md "Time stepping"):
//!   dt_f  = min_a sqrt(h / |f_a|)
//!   dt_cv = min_a h / (c0 + max_b |mu_ab|)
//!   dt    = C_cfl min(dt_f, dt_cv).
//! The same reduction checks every derivative is finite, so a diverging step is
//! caught before it touches the state.

use super::bin::PAR_MIN_LEN;
use glam::Vec2;
use rayon::prelude::*;

/// Which term limits the step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum DtLimit {
    /// dt_f, the force (acceleration) limit.
    Force,
    /// dt_cv, the sound speed plus viscous limit.
    Acoustic,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CflLimit {
    /// C min(dt_f, dt_cv), s.
    pub dt: f64,
    pub limit: DtLimit,
    /// Index (sorted order) of the first particle with a non-finite derivative.
    pub non_finite: Option<usize>,
}

/// The running state of the CFL reduction over particles: max |f_a|^2, max_b |mu_ab|
/// and the first particle with a non-finite derivative. The force pass folds it as it
/// writes each particle's derivatives (`Solver::step`), [`cfl_limit`] over stored
/// arrays; both give the same limit (max is exact in any order, the first index is a
/// min).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CflReduce {
    max_acc2: f32,
    max_mu: f32,
    bad: Option<usize>,
}

impl CflReduce {
    pub const EMPTY: Self = Self { max_acc2: 0.0, max_mu: 0.0, bad: None };

    /// Particle i's acceleration (m/s^2), density rate and max_b |mu_ab| (m/s).
    /// Particles must come in increasing i within one accumulator.
    #[inline(always)]
    pub fn add(&mut self, i: usize, acc: Vec2, drho: f32, mu_max: f32) {
        let a2 = acc.length_squared();
        if !(a2.is_finite() && drho.is_finite() && mu_max.is_finite()) && self.bad.is_none() {
            self.bad = Some(i);
        }
        self.max_acc2 = self.max_acc2.max(a2);
        self.max_mu = self.max_mu.max(mu_max);
    }

    /// Two accumulators of disjoint particles.
    #[inline]
    pub fn merge(self, b: Self) -> Self {
        Self { max_acc2: self.max_acc2.max(b.max_acc2), max_mu: self.max_mu.max(b.max_mu), bad: first(self.bad, b.bad) }
    }

    /// C_cfl min(dt_f, dt_cv) with h (m), c0 (m/s) and the Courant number.
    pub fn finish(self, h: f32, c0: f32, courant: f32) -> CflLimit {
        let h = h as f64;
        let dt_f = if self.max_acc2 > 0.0 { (h / (self.max_acc2 as f64).sqrt()).sqrt() } else { f64::INFINITY };
        let dt_cv = h / (c0 as f64 + self.max_mu as f64);
        let (dt, limit) = if dt_f < dt_cv { (dt_f, DtLimit::Force) } else { (dt_cv, DtLimit::Acoustic) };
        CflLimit { dt: courant as f64 * dt, limit, non_finite: self.bad }
    }
}

/// The smaller of two first indices.
#[inline]
fn first(a: Option<usize>, b: Option<usize>) -> Option<usize> {
    match (a, b) {
        (Some(x), Some(y)) => Some(x.min(y)),
        (x, y) => x.or(y),
    }
}

/// C_cfl min(dt_f, dt_cv) over all particles, and the first non-finite derivative.
pub fn cfl_limit(acc: &[Vec2], drho: &[f32], mu_max: &[f32], h: f32, c0: f32, courant: f32) -> CflLimit {
    acc.par_iter()
        .zip(drho.par_iter())
        .zip(mu_max.par_iter())
        .enumerate()
        .with_min_len(PAR_MIN_LEN)
        .fold(
            || CflReduce::EMPTY,
            |mut r, (i, ((a, d), m))| {
                r.add(i, *a, *d, *m);
                r
            },
        )
        .reduce(|| CflReduce::EMPTY, CflReduce::merge)
        .finish(h, c0, courant)
}

/// What the blow-up guard found in a state (docs/physics.md "Time stepping": WCSPH keeps
/// |rho / rho0 - 1| near M^2, about 1 %; far past it the flow has left the method's
/// range).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GuardScan {
    /// max [`density_error`] and the first (sorted) particle where it passes the bound.
    pub max_density_error: f32,
    pub over_bound: Option<usize>,
    /// The density of that particle, kg/m^2 (0 where none is over the bound).
    pub over_bound_rho: f32,
    /// Fluid particles outside the region, and the first of them.
    pub escaped: usize,
    pub first_escaped: Option<usize>,
}

/// What the guard checks a state against.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GuardBounds {
    /// rho0, kg/m^2.
    pub rest_density: f32,
    /// A density below this reads as this ([`SimParams::guard_floor_density`], kg/m^2).
    pub floor_density: f32,
    /// The largest density error allowed (time.max_density_error).
    pub bound: f32,
    /// The region's corners, m.
    pub region: (Vec2, Vec2),
}

impl GuardScan {
    pub const EMPTY: Self = Self { max_density_error: 0.0, over_bound: None, over_bound_rho: 0.0, escaped: 0, first_escaped: None };

    /// Particle i at `p` (m) with density `rho` (kg/m^2). Particles must come in
    /// increasing i within one accumulator.
    #[inline(always)]
    pub fn add(&mut self, i: usize, p: Vec2, rho: f32, b: &GuardBounds) {
        let e = density_error(rho, b.rest_density, b.floor_density);
        self.max_density_error = self.max_density_error.max(e);
        if !(e <= b.bound) && self.over_bound.is_none() {
            self.over_bound = Some(i);
            self.over_bound_rho = rho;
        }
        let inside = p.x >= b.region.0.x && p.y >= b.region.0.y && p.x <= b.region.1.x && p.y <= b.region.1.y;
        if !inside {
            self.escaped += 1;
            self.first_escaped = self.first_escaped.or(Some(i));
        }
    }

    /// Two scans of disjoint particles.
    #[inline]
    pub fn merge(self, b: Self) -> Self {
        let (over_bound, over_bound_rho) = match (self.over_bound, b.over_bound) {
            (Some(x), Some(y)) if y < x => (b.over_bound, b.over_bound_rho),
            (Some(_), _) => (self.over_bound, self.over_bound_rho),
            (None, _) => (b.over_bound, b.over_bound_rho),
        };
        GuardScan {
            max_density_error: self.max_density_error.max(b.max_density_error),
            over_bound,
            over_bound_rho,
            escaped: self.escaped + b.escaped,
            first_escaped: first(self.first_escaped, b.first_escaped),
        }
    }
}

/// The density error the blow-up guard bounds (`time.max_density_error`), both
/// solvers' rule: |rho' / rho0 - 1| with rho' = max(rho, `floor_density`), where
/// `floor_density` is [`SimParams::guard_floor_density`] (rho0 in summation mode: a
/// free surface's deficit is not compression; the floor's density under a pressure
/// floor: below it a particle's own pressure pushes nothing; else f32::MIN, which takes
/// every density as it is, a negative one too). A NaN stays NaN.
#[inline(always)]
pub fn density_error(rho: f32, rest_density: f32, floor_density: f32) -> f32 {
    let r = if rho < floor_density { floor_density } else { rho };
    (r / rest_density - 1.0).abs()
}

/// Scans densities (kg/m^2) and positions (m) against the guard's bounds.
pub fn guard_scan(pos: &[Vec2], rho: &[f32], rest_density: f32, floor_density: f32, bound: f32, region: (Vec2, Vec2)) -> GuardScan {
    let bounds = GuardBounds { rest_density, floor_density, bound, region };
    pos.par_iter()
        .zip(rho.par_iter())
        .enumerate()
        .with_min_len(PAR_MIN_LEN)
        .fold(
            || GuardScan::EMPTY,
            |mut g, (i, (p, &r))| {
                g.add(i, *p, r, &bounds);
                g
            },
        )
        .reduce(|| GuardScan::EMPTY, GuardScan::merge)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_guards_density_error_reads_below_the_floor_density_as_it() {
        let rho0 = 1000.0;
        // No floor (continuity): both ways count, a negative density past 1.
        assert!((density_error(1300.0, rho0, f32::MIN) - 0.3).abs() < 1e-6);
        assert!((density_error(300.0, rho0, f32::MIN) - 0.7).abs() < 1e-6);
        assert!((density_error(-500.0, rho0, f32::MIN) - 1.5).abs() < 1e-6);
        // Floor at rho0 (summation mode, or a pressure floor at 0): compression only.
        assert_eq!(density_error(300.0, rho0, rho0), 0.0);
        assert!((density_error(1300.0, rho0, rho0) - 0.3).abs() < 1e-6);
        // A deeper floor: the error stops growing at the floor's density.
        assert!((density_error(300.0, rho0, 900.0) - 0.1).abs() < 1e-6);
        assert!((density_error(950.0, rho0, 900.0) - 0.05).abs() < 1e-6);
        // A NaN density stays NaN, so the guard still stops on it.
        assert!(density_error(f32::NAN, rho0, rho0).is_nan());
        // The scan stops a splash at 0.3 rho0 without a floor, not with one.
        let (pos, rho) = ([Vec2::ZERO, Vec2::ZERO], [1000.0, 300.0]);
        let region = (Vec2::splat(-1.0), Vec2::splat(1.0));
        assert_eq!(guard_scan(&pos, &rho, rho0, f32::MIN, 0.5, region).over_bound, Some(1));
        assert_eq!(guard_scan(&pos, &rho, rho0, rho0, 0.5, region).over_bound, None);
    }
}
