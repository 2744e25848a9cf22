//! What each summary measure (`Probes::error_names`) is in: its unit, whether it is a
//! count, and the target the docs hold it to where there is one, so that `sphlab run`
//! prints `9.57 %  (target <= 5 %)` rather than a bare 0.095704.
//!
//! The names follow a few patterns (docs/cli.md, "Outputs"): `*_rel_err` and
//! `*_rel_err_at_*` are fractions of the reference, printed in %; `*_points_compared`
//! counts points; `*_rel` is in rho0 |g| H; a point probe with a reference writes
//! `NAME_plateau` (rho0 g H), `NAME_onset` (t sqrt(g/H)) and `NAME_rms_err` (rho0 g H).

/// How a measure is written.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Unit {
    /// A fraction of the reference, written in %.
    Percent,
    /// A count, written as an integer.
    Count,
    /// A plain number in this unit.
    Of(&'static str),
}

/// A bound the docs hold a measure to.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Target {
    /// At most this (in the measure's own value, a fraction for [`Unit::Percent`]).
    AtMost(f64),
    /// At least this.
    AtLeast(f64),
}

impl Target {
    pub fn met(self, value: f64) -> bool {
        match self {
            Target::AtMost(b) => value <= b,
            Target::AtLeast(b) => value >= b,
        }
    }
}

/// A measure's unit and target.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measure {
    pub unit: Unit,
    pub target: Option<Target>,
}

/// The unit and target of the summary measure `name`.
pub fn measure(name: &str) -> Measure {
    let m = |unit, target| Measure { unit, target };
    match name {
        // The residual column against Martin & Moyce: within 5 % on average (docs/accuracy.md).
        "column_height_mean_rel_err" => m(Unit::Percent, Some(Target::AtMost(0.05))),
        // Z = x / a: in column widths.
        "front_rms_err" => m(Unit::Of("a"), None),
        // The seed's check points for the drop's semi-major axis: within 1 % (tests/drop.rs).
        n if n.starts_with("semi_major_rel_err_at_") => m(Unit::Percent, Some(Target::AtMost(0.01))),
        "pressure_noise_mean" | "min_interior_pressure" => m(Unit::Of("Pa"), None),
        // The lowest interior pressure of a free-surface flow: above -0.2 rho0 g H (docs/pressure.md).
        "min_interior_pressure_rel" => m(Unit::Of("rho0 g H"), Some(Target::AtLeast(-0.2))),
        "pressure_noise_rel" => m(Unit::Of("rho0 g H"), None),
        // A gauge against a measured curve (Lobovsky et al. 2014): plateaus within 10 %,
        // the onset within 3 % (docs/pressure.md, "The Lobovsky dam break").
        n if n.ends_with("_plateau_rel_err") => m(Unit::Percent, Some(Target::AtMost(0.10))),
        n if n.ends_with("_onset_rel_err") => m(Unit::Percent, Some(Target::AtMost(0.03))),
        n if n.ends_with("_plateau") || n.ends_with("_rms_err") => m(Unit::Of("rho0 g H"), None),
        n if n.ends_with("_onset") => m(Unit::Of("t sqrt(g/H)"), None),
        n if n.ends_with("_points_compared") => m(Unit::Count, None),
        n if n.ends_with("_rel_err") || n.contains("_rel_err_at_") || n.ends_with("_osc_rel") || n.ends_with("_swing_rel") => {
            m(Unit::Percent, None)
        }
        _ => m(Unit::Of(""), None),
    }
}

/// `value` in its unit: `9.57 %`, `13`, `-87061 Pa`, `0.444 a`.
pub fn format_value(name: &str, value: f64) -> String {
    match measure(name).unit {
        Unit::Percent => format!("{} %", sig(value * 100.0)),
        Unit::Count if value.fract() == 0.0 && value.abs() < 1e15 => format!("{}", value as i64),
        Unit::Count => sig(value),
        Unit::Of("") => sig(value),
        Unit::Of(u) => format!("{} {u}", sig(value)),
    }
}

/// The target as written beside a value: `target <= 5 %`, `target >= -0.2 rho0 g H`,
/// with a mark when the value misses it.
pub fn format_target(name: &str, value: f64) -> Option<String> {
    let m = measure(name);
    let target = m.target?;
    // Targets are round numbers: written as such (5 %, -0.2), not to four figures.
    let round = |x: f64| crate::scene::validate::fmt_num((x * 1e9).round() / 1e9);
    let bound = |b: f64| match m.unit {
        Unit::Percent => format!("{} %", round(b * 100.0)),
        Unit::Of(u) if !u.is_empty() => format!("{} {u}", round(b)),
        _ => round(b),
    };
    let (op, b) = match target {
        Target::AtMost(b) => ("<=", b),
        Target::AtLeast(b) => (">=", b),
    };
    let missed = if target.met(value) { "" } else { ", missed" };
    Some(format!("target {op} {}{missed}", bound(b)))
}

/// Four significant figures, without an exponent for the usual magnitudes.
fn sig(v: f64) -> String {
    if !v.is_finite() {
        return format!("{v}");
    }
    let a = v.abs();
    if a != 0.0 && !(1e-3..1e6).contains(&a) {
        return format!("{v:.3e}");
    }
    let decimals = if a == 0.0 { 0 } else { (3 - a.log10().floor() as i32).max(0) as usize };
    format!("{v:.decimals$}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_carry_their_units_and_counts_are_integers() {
        assert_eq!(format_value("column_height_mean_rel_err", 0.095704), "9.570 %");
        assert_eq!(format_value("column_height_points_compared", 13.0), "13");
        assert_eq!(format_value("front_points_compared", 6.0), "6");
        assert_eq!(format_value("front_rms_err", 0.444113), "0.4441 a");
        assert_eq!(format_value("min_interior_pressure", -87061.367188), "-87061 Pa");
        assert_eq!(format_value("min_interior_pressure_rel", -0.221869), "-0.2219 rho0 g H");
        assert_eq!(format_value("P1_onset", 2.596), "2.596 t sqrt(g/H)");
        assert_eq!(format_value("P1_plateau", 0.568), "0.5680 rho0 g H");
        assert_eq!(format_value("semi_major_rel_err_at_3.8ms", 0.00032), "0.03200 %");
        assert_eq!(format_value("band_pressure_osc_rel", 0.012), "1.200 %");
    }

    #[test]
    fn targets_say_when_they_are_missed() {
        assert_eq!(format_target("column_height_mean_rel_err", 0.0957).as_deref(), Some("target <= 5 %, missed"));
        assert_eq!(format_target("column_height_mean_rel_err", 0.018).as_deref(), Some("target <= 5 %"));
        assert_eq!(format_target("min_interior_pressure_rel", -0.06).as_deref(), Some("target >= -0.2 rho0 g H"));
        assert_eq!(format_target("P4_plateau_rel_err", 0.28).as_deref(), Some("target <= 10 %, missed"));
        assert_eq!(format_target("P1_onset_rel_err", 0.02).as_deref(), Some("target <= 3 %"));
        assert_eq!(format_target("front_rms_err", 0.2), None);
    }
}
