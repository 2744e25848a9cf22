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
