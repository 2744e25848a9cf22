//! The stable time step (Monaghan 1992/1994; PHYSICS.md "Time stepping"):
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

struct Reduce {
    max_acc2: f32,
    max_mu: f32,
    bad: Option<usize>,
}

/// C_cfl min(dt_f, dt_cv) over all particles, and the first non-finite derivative.
pub fn cfl_limit(acc: &[Vec2], drho: &[f32], mu_max: &[f32], h: f32, c0: f32, courant: f32) -> CflLimit {
    let r = acc
        .par_iter()
        .zip(drho.par_iter())
        .zip(mu_max.par_iter())
        .enumerate()
        .with_min_len(PAR_MIN_LEN)
        .fold(
            || Reduce { max_acc2: 0.0, max_mu: 0.0, bad: None },
            |mut r, (i, ((a, d), m))| {
                let a2 = a.length_squared();
                if !(a2.is_finite() && d.is_finite() && m.is_finite()) && r.bad.is_none() {
                    r.bad = Some(i);
                }
                r.max_acc2 = r.max_acc2.max(a2);
                r.max_mu = r.max_mu.max(*m);
                r
            },
        )
        .reduce(
            || Reduce { max_acc2: 0.0, max_mu: 0.0, bad: None },
            |a, b| Reduce {
                max_acc2: a.max_acc2.max(b.max_acc2),
                max_mu: a.max_mu.max(b.max_mu),
                bad: match (a.bad, b.bad) {
                    (Some(x), Some(y)) => Some(x.min(y)),
                    (x, y) => x.or(y),
                },
            },
        );
    let h = h as f64;
    let dt_f = if r.max_acc2 > 0.0 { (h / (r.max_acc2 as f64).sqrt()).sqrt() } else { f64::INFINITY };
    let dt_cv = h / (c0 as f64 + r.max_mu as f64);
    let (dt, limit) = if dt_f < dt_cv { (dt_f, DtLimit::Force) } else { (dt_cv, DtLimit::Acoustic) };
    CflLimit { dt: courant as f64 * dt, limit, non_finite: r.bad }
}

/// What the blow-up guard found in a state (PHYSICS.md "Time stepping": WCSPH keeps
/// |rho / rho0 - 1| near M^2, about 1 %; far past it the flow has left the method's
/// range).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GuardScan {
    /// max |rho / rho0 - 1| (summation mode: max (rho / rho0 - 1, 0)) and the first
    /// (sorted) particle where it passes the bound.
    pub max_density_error: f32,
    pub over_bound: Option<usize>,
    /// Fluid particles outside the region, and the first of them.
    pub escaped: usize,
    pub first_escaped: Option<usize>,
}

/// Scans densities (kg/m^2) and positions (m) against the guard's bounds.
pub fn guard_scan(pos: &[Vec2], rho: &[f32], rest_density: f32, compression_only: bool, bound: f32, region: (Vec2, Vec2)) -> GuardScan {
    let first = |a: Option<usize>, b: Option<usize>| match (a, b) {
        (Some(x), Some(y)) => Some(x.min(y)),
        (x, y) => x.or(y),
    };
    let empty = GuardScan { max_density_error: 0.0, over_bound: None, escaped: 0, first_escaped: None };
    pos.par_iter()
        .zip(rho.par_iter())
        .enumerate()
        .with_min_len(PAR_MIN_LEN)
        .fold(
            || empty,
            |mut g, (i, (p, &r))| {
                let e = r / rest_density - 1.0;
                let e = if compression_only { e.max(0.0) } else { e.abs() };
                g.max_density_error = g.max_density_error.max(e);
                if !(e <= bound) && g.over_bound.is_none() {
                    g.over_bound = Some(i);
                }
                let inside = p.x >= region.0.x && p.y >= region.0.y && p.x <= region.1.x && p.y <= region.1.y;
                if !inside {
                    g.escaped += 1;
                    g.first_escaped = g.first_escaped.or(Some(i));
                }
                g
            },
        )
        .reduce(
            || empty,
            |a, b| GuardScan {
                max_density_error: a.max_density_error.max(b.max_density_error),
                over_bound: first(a.over_bound, b.over_bound),
                escaped: a.escaped + b.escaped,
                first_escaped: first(a.first_escaped, b.first_escaped),
            },
        )
}
