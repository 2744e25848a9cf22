//! Probes (what a run measures at each output time) and errors against the scene's
//! reference. Shared by every backend: probes read plain particle arrays.

use crate::scene::reference::{interpolate, DropExact, MARTIN_MOYCE_N2_2};
use crate::scene::{Case, FluidBlock, Initial, Scene};
use crate::sim::eos::Eos;
use crate::sim::SimParams;
use glam::Vec2;
use std::collections::BTreeMap;

/// A read-only view of the fluid particles (any order).
#[derive(Clone, Copy)]
pub struct ParticleView<'a> {
    /// m
    pub pos: &'a [Vec2],
    /// m/s
    pub vel: &'a [Vec2],
    /// kg/m^2
    pub rho: &'a [f32],
    /// kg/m
    pub mass: &'a [f32],
}

/// What the probes of a scene need to know about it.
#[derive(Debug, Clone)]
pub struct Probes {
    case: Case,
    eos: Eos,
    dx: f64,
    region_min: Vec2,
    region_max: Vec2,
    drop: Option<(DropExact, Vec2)>,
    /// Hydrostatic: floor y, free-surface y, band depths, |g|.
    hydrostatic: Option<(f64, f64, [f64; 2], f64)>,
    /// Dam break: left wall x, floor y, column width, |g|.
    dam: Option<(f64, f64, f64, f64)>,
}

impl Probes {
    pub fn new(scene: &Scene, params: &SimParams) -> Self {
        let g = params.gravity.map_or(0.0, |g| g.length()) as f64;
        let mut probes = Probes {
            case: scene.case,
            eos: params.eos,
            dx: scene.dx as f64,
            region_min: params.region_min,
            region_max: params.region_max,
            drop: None,
            hydrostatic: None,
            dam: None,
        };
        match (scene.case, scene.fluid.first(), &scene.tank) {
            (Case::Drop, Some(FluidBlock::Circle { centre, radius, initial: Initial::EllipticDrop { a0 } }), _) => {
                let exact = DropExact { radius: *radius as f64, a0: *a0 as f64, rest_density: scene.rest_density as f64 };
                probes.drop = Some((exact, Vec2::from(*centre)));
            }
            (Case::Hydrostatic, Some(FluidBlock::Box { min, max, .. }), Some(tank)) => {
                let band = scene.probes.band_depth;
                probes.hydrostatic = Some((tank.min[1] as f64, max[1] as f64, [band[0] as f64, band[1] as f64], g));
                let _ = min;
            }
            (Case::DamBreak, Some(FluidBlock::Box { max, .. }), Some(tank)) => {
                probes.dam = Some((tank.min[0] as f64, tank.min[1] as f64, (max[0] - tank.min[0]) as f64, g));
            }
            _ => {}
        }
        probes
    }

    /// Column names, in order (after `t`).
    pub fn names(&self) -> Vec<&'static str> {
        let mut n = vec!["kinetic_energy", "max_speed", "max_density_error", "escaped"];
        match self.case {
            Case::Drop => {
                n.extend(["semi_major", "semi_minor", "centre_pressure", "semi_major_exact", "semi_minor_exact", "centre_pressure_exact"])
            }
            Case::Hydrostatic => n.extend(["band_pressure", "band_pressure_ref"]),
            Case::DamBreak => n.extend(["front", "column_height", "T", "front_over_width"]),
            Case::Custom => {}
        }
        n
    }

    /// Measures every probe at time `t_secs`; values in the order of [`Probes::names`].
    /// Units: J/m, m/s, 1, count, then m, m, Pa (drop); Pa (hydrostatic); m, m, 1, 1 (dam).
    pub fn measure(&self, t_secs: f64, view: ParticleView) -> Vec<f64> {
        let rho0 = self.eos.rest_density as f64;
        let mut kinetic = 0.0f64;
        let mut max_speed2 = 0.0f32;
        let mut max_drho = 0.0f64;
        let mut escaped = 0usize;
        for i in 0..view.pos.len() {
            let v2 = view.vel[i].length_squared();
            kinetic += 0.5 * view.mass[i] as f64 * v2 as f64;
            max_speed2 = max_speed2.max(v2);
            max_drho = max_drho.max((view.rho[i] as f64 / rho0 - 1.0).abs());
            let p = view.pos[i];
            if !(p.x >= self.region_min.x && p.y >= self.region_min.y && p.x <= self.region_max.x && p.y <= self.region_max.y) {
                escaped += 1;
            }
        }
        let mut out = vec![kinetic, (max_speed2 as f64).sqrt(), max_drho, escaped as f64];
        if let Some((exact, centre)) = &self.drop {
            let (a, b, pc) = self.drop_axes(view, *centre);
            let e = exact.at(t_secs);
            out.extend([b, a, pc, e.b, e.a, e.centre_pressure]);
        }
        if let Some((floor, surface, band, g)) = self.hydrostatic {
            let (p, p_ref) = self.band_pressure(view, floor, surface, band, g);
            out.extend([p, p_ref]);
        }
        if let Some((left, floor, width, g)) = self.dam {
            let half = 0.5 * self.dx;
            let front = view.pos.iter().map(|p| p.x as f64).fold(f64::MIN, f64::max) + half - left;
            let column = view.pos.iter().filter(|p| (p.x as f64) < left + self.dx).map(|p| p.y as f64 + half - floor).fold(0.0, f64::max);
            let big_t = t_secs * (2.0 * g / width).sqrt();
            out.extend([front, column, big_t, front / width]);
        }
        // Never write NaN: an empty selection reads as 0 (the escape and finiteness
        // probes say what happened).
        out.iter_mut().for_each(|v| {
            if !v.is_finite() {
                *v = 0.0
            }
        });
        out
    }

    /// Semi-axes from the second moments of the mass distribution about its centroid:
    /// for a uniform ellipse <x^2> = a^2/4, so a = 2 sqrt(<x^2>), b = 2 sqrt(<y^2>).
    /// Centre pressure: the mean of P / (1 - x^2/a^2 - y^2/b^2) over particles within
    /// 0.2 of the centre in the ellipse's normalised radius; the exact field is
    /// p_c (1 - x^2/a^2 - y^2/b^2), so this is unbiased where a plain mean would read low.
    fn drop_axes(&self, view: ParticleView, _centre: Vec2) -> (f64, f64, f64) {
        let mut m = 0.0f64;
        let mut cx = 0.0f64;
        let mut cy = 0.0f64;
        for (p, &mi) in view.pos.iter().zip(view.mass) {
            m += mi as f64;
            cx += mi as f64 * p.x as f64;
            cy += mi as f64 * p.y as f64;
        }
        let (cx, cy) = (cx / m, cy / m);
        let (mut sxx, mut syy) = (0.0f64, 0.0f64);
        for (p, &mi) in view.pos.iter().zip(view.mass) {
            sxx += mi as f64 * (p.x as f64 - cx).powi(2);
            syy += mi as f64 * (p.y as f64 - cy).powi(2);
        }
        let a = 2.0 * (sxx / m).sqrt();
        let b = 2.0 * (syy / m).sqrt();
        let (mut sum, mut count) = (0.0f64, 0usize);
        for (p, &rho) in view.pos.iter().zip(view.rho) {
            let s = ((p.x as f64 - cx) / a).powi(2) + ((p.y as f64 - cy) / b).powi(2);
            if s < 0.04 {
                sum += self.eos.pressure(rho) as f64 / (1.0 - s);
                count += 1;
            }
        }
        (a, b, if count > 0 { sum / count as f64 } else { 0.0 })
    }

    /// Mean pressure of the fluid particles whose depth below the initial free surface
    /// lies in the band (the seed's measure), and rho0 g x their mean depth.
    fn band_pressure(&self, view: ParticleView, _floor: f64, surface: f64, band: [f64; 2], g: f64) -> (f64, f64) {
        let (mut p, mut depth, mut count) = (0.0f64, 0.0f64, 0usize);
        for (pos, &rho) in view.pos.iter().zip(view.rho) {
            let d = surface - pos.y as f64;
            if d >= band[0] && d <= band[1] {
                p += self.eos.pressure(rho) as f64;
                depth += d;
                count += 1;
            }
        }
        if count == 0 {
            return (0.0, 0.0);
        }
        let n = count as f64;
        (p / n, self.eos.rest_density as f64 * g * depth / n)
    }

    /// Errors of a whole run against the reference, by name. `rows` are the probe rows
    /// as written: `[t, probes...]`.
    pub fn errors(&self, rows: &[Vec<f64>]) -> BTreeMap<String, f64> {
        let names = self.names();
        let col = |name: &str| names.iter().position(|n| *n == name).map(|i| i + 1);
        let series = |name: &str| -> Vec<f64> { col(name).map(|c| rows.iter().map(|r| r[c]).collect()).unwrap_or_default() };
        let mut e = BTreeMap::new();
        if rows.is_empty() {
            return e;
        }
        match self.case {
            Case::Drop => {
                let (b, a, pc) = (series("semi_major"), series("semi_minor"), series("centre_pressure"));
                let (be, ae, pce) = (series("semi_major_exact"), series("semi_minor_exact"), series("centre_pressure_exact"));
                let r2 = self.drop.map_or(1.0, |(x, _)| x.radius * x.radius);
                let max_rel = |s: &[f64], r: &[f64]| s.iter().zip(r).map(|(x, y)| ((x - y) / y).abs()).fold(0.0, f64::max);
                e.insert("semi_major_max_rel_err".into(), max_rel(&b, &be));
                e.insert("semi_minor_max_rel_err".into(), max_rel(&a, &ae));
                e.insert("area_max_rel_err".into(), a.iter().zip(&b).map(|(x, y)| (x * y / r2 - 1.0).abs()).fold(0.0, f64::max));
                let pc0 = pce[0].abs().max(f64::MIN_POSITIVE);
                let rms = (pc.iter().zip(&pce).map(|(x, y)| (x - y).powi(2)).sum::<f64>() / pc.len() as f64).sqrt();
                e.insert("centre_pressure_rms_rel_err".into(), rms / pc0);
                // The seed's check points (Monaghan 1994's quoted b), when a row lands on them.
                for (label, t_check) in [("0.8ms", 0.0008), ("3.8ms", 0.0038)] {
                    if let Some(i) = rows.iter().position(|r| (r[0] - t_check).abs() < 1e-9) {
                        e.insert(format!("semi_major_rel_err_at_{label}"), ((b[i] - be[i]) / be[i]).abs());
                    }
                }
                e.insert("semi_major_final_rel_err".into(), ((b[b.len() - 1] - be[be.len() - 1]) / be[be.len() - 1]).abs());
            }
            Case::Hydrostatic => {
                let (p, r) = (series("band_pressure"), series("band_pressure_ref"));
                let last = p.len() - 1;
                if r[last] > 0.0 {
                    e.insert("band_pressure_rel_err".into(), ((p[last] - r[last]) / r[last]).abs());
                    // Residual oscillation: the standard deviation over the last quarter.
                    let tail = &p[p.len() * 3 / 4..];
                    let mean = tail.iter().sum::<f64>() / tail.len() as f64;
                    let var = tail.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / tail.len() as f64;
                    e.insert("band_pressure_osc_rel".into(), var.sqrt() / r[last]);
                    // The mean over the same quarter: the level the oscillation rings about.
                    e.insert("band_pressure_tail_mean_rel_err".into(), ((mean - r[last]) / r[last]).abs());
                }
            }
            Case::DamBreak => {
                let (t, z) = (series("T"), series("front_over_width"));
                let table: Vec<(f64, f64)> = t.iter().copied().zip(z.iter().copied()).collect();
                let diffs: Vec<(f64, f64)> =
                    MARTIN_MOYCE_N2_2.iter().filter_map(|&(te, ze)| interpolate(&table, te).map(|zs| (zs - ze, ze))).collect();
                if !diffs.is_empty() {
                    let rms = (diffs.iter().map(|(d, _)| d * d).sum::<f64>() / diffs.len() as f64).sqrt();
                    e.insert("front_rms_err".into(), rms);
                    e.insert("front_max_rel_err".into(), diffs.iter().map(|(d, z)| (d / z).abs()).fold(0.0, f64::max));
                    e.insert("front_points_compared".into(), diffs.len() as f64);
                }
            }
            Case::Custom => {}
        }
        e
    }
}
