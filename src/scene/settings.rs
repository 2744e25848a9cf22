//! The settings registry: every scalar scene setting declared once, with its unit, what
//! it allows, whether the running app changes it live, and a line of doc.
//!
//! What reads it:
//! - scene validation (`validate.rs`) takes each numeric range from here, so the range a
//!   scene file is checked against and the one `sphlab settings` prints are one number;
//! - the app's script (`set` actions) checks its live values against the same ranges;
//! - `sphlab settings [--json]` prints it;
//! - an unknown key's error suggests the nearest registered one.
//!
//! The defaults are not restated here: [`default_of`] reads them from the schema's own
//! serde defaults (a scene that gives only the required keys, serialised back).
//!
//! Not in the registry: `name` and `description` (a scene's identity, not a setting) and
//! the arrays of tables (`[[fluid]]`, `[[obstacle]]`, `[[emitter]]`, `[[sink]]`,
//! `[[probes.point]]`), whose fields are checked per entry in `validate.rs`,
//! `obstacle.rs` and `flow.rs` and documented in docs/scene-files.md.

use super::validate::{
    COURANT_RANGE, DIFFUSION_RANGE, MAX_COORD, MAX_DENSITY_ERROR_RANGE, MAX_FREE_SURFACE, MAX_GRAVITY, MAX_RIEMANN_LIMITER,
    MAX_SHIFTING_COEFFICIENT, MAX_STRENGTH, MIN_DX, MIN_PRESSURE_FLOOR, REST_DENSITY_RANGE, SOUND_SPEED_RANGE, TENSILE_EPSILON_RANGE,
    VISCOSITY_RANGE, XSPH_EPS_RANGE,
};

/// What a setting allows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Allowed {
    /// A finite number in [lo, hi].
    Range(f64, f64),
    /// A finite number > 0 and at most this bound.
    Positive(f64),
    /// Two finite numbers [x, y], each within +-this limit.
    Pair(f64),
    /// One of these words.
    Choices(&'static [&'static str]),
    /// A list of these words, each at most once.
    ListOf(&'static [&'static str]),
    /// true or false.
    Bool,
}

/// One scene setting.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Setting {
    /// The dotted path in a scene file and in `--set`.
    pub key: &'static str,
    /// SI unit in the scene's 2D units ("1": a pure number; "": a word or a switch).
    pub unit: &'static str,
    pub allowed: Allowed,
    /// The name of the app's live setting (the panel's row, the script's `set` key)
    /// when the running app changes it without a reset; `None`: it takes a reset.
    pub live: Option<&'static str>,
    /// When the schema has no plain default: what the solver does without the key.
    pub default_note: Option<&'static str>,
    pub doc: &'static str,
}

const BOOL: Allowed = Allowed::Bool;
const UNBOUNDED: f64 = f64::INFINITY;

const fn s(key: &'static str, unit: &'static str, allowed: Allowed, live: Option<&'static str>, doc: &'static str) -> Setting {
    Setting { key, unit, allowed, live, default_note: None, doc }
}

const fn noted(
    key: &'static str,
    unit: &'static str,
    allowed: Allowed,
    live: Option<&'static str>,
    note: &'static str,
    doc: &'static str,
) -> Setting {
    Setting { key, unit, allowed, live, default_note: Some(note), doc }
}

/// Every scene setting, in the order a scene file shows them.
pub const SETTINGS: &[Setting] = &[
    s("case", "", Allowed::Choices(&["drop", "hydrostatic", "dam-break", "custom"]), None,
        "Which reference answer and probes the scene is scored with (docs/accuracy.md)."),
    noted("dx", "m", Allowed::Range(MIN_DX, MAX_COORD), None, "required",
        "Initial particle spacing; also at most the tank's (or domain's) smaller side and at least 1e-5 of the largest coordinate."),
    s("h_over_dx", "1", Allowed::Range(0.5, 4.0), None, "Smoothing length over spacing, h / dx (docs/physics.md, the kernel)."),
    s("rest_density", "kg/m^2", Allowed::Range(REST_DENSITY_RANGE.0, REST_DENSITY_RANGE.1), None,
        "Rest density rho0, mass per unit area in 2D."),
    s("gravity", "m/s^2", Allowed::Pair(MAX_GRAVITY), None, "Body acceleration [gx, gy]; [0, 0] runs no gravity pass."),
    s("kernel", "", Allowed::Choices(&["gaussian", "cubic-spline", "wendland-c2"]), None,
        "Smoothing kernel: the seed's truncated Gaussian (support 3h), the cubic B-spline or Wendland C2 (support 2h)."),
    s("density.mode", "", Allowed::Choices(&["continuity", "summation"]), None,
        "Density by the continuity equation (eq 25) or by summation (eq 8)."),
    s("density.diffusion", "1", Allowed::Range(DIFFUSION_RANGE.0, DIFFUSION_RANGE.1), Some("delta"),
        "delta of the density diffusion term (delta-SPH, usual 0.1); 0 is off."),
    s("density.diffusion_kind", "", Allowed::Choices(&["molteni", "fourtakas"]), None,
        "Which diffusion term delta scales: Molteni & Colagrossi 2009, or Fourtakas et al. 2019 without its hydrostatic part."),
    s("density.transport_velocity", "", BOOL, Some("transport_velocity"),
        "With XSPH or shifting the particles move with v + dv; eq 25 then reads that velocity in every pair, so the density follows the particles (docs/pressure.md). false: v, the seed's method, with which the water settles into particle walls."),
    s("density.free_surface", "", BOOL, None,
        "With summation: rho = max(sum, rho0), so a particle the free surface cuts reads rho0, not a deficit."),
    s("eos.kind", "", Allowed::Choices(&["tait", "linear"]), None, "Equation of state: Tait (eq 35) or linear (eq 36)."),
    s("eos.gamma", "1", Allowed::Range(1.0, 10.0), None, "Tait exponent gamma (eq 35; 7 for water)."),
    noted("eos.c0", "m/s", Allowed::Range(SOUND_SPEED_RANGE.0, SOUND_SPEED_RANGE.1), Some("c0"), "10 v_max (eq 37)",
        "Reference sound speed c0; B = rho0 c0^2 / gamma follows (eq 48). Give c0 or b, not both."),
    noted("eos.b", "Pa", Allowed::Positive(UNBOUNDED), Some("b"), "from c0 (eq 48)",
        "Tait stiffness B (eq 48), an alternative to c0; the c0 it gives must lie in eos.c0's range."),
    noted("eos.pressure_floor", "Pa", Allowed::Range(MIN_PRESSURE_FLOOR, 0.0), Some("pressure_floor"), "none: the EOS pulls",
        "A floor under the pressure, P = max(P_EOS, floor): a splash or a stretched jet no longer pulls itself into clumps; 0 is a free surface without tension, as SPHinXsys' rho >= rho0 (docs/pressure.md). The colours show the floored pressure."),
    s("viscosity.alpha", "1", Allowed::Range(VISCOSITY_RANGE.0, VISCOSITY_RANGE.1), Some("alpha"),
        "alpha of Monaghan's artificial viscosity (eq 33-34; the seed used 0.1)."),
    s("viscosity.beta", "1", Allowed::Range(VISCOSITY_RANGE.0, VISCOSITY_RANGE.1), None,
        "beta of the artificial viscosity (eq 33-34), the quadratic term for shocks."),
    s("xsph.eps", "1", Allowed::Range(XSPH_EPS_RANGE.0, XSPH_EPS_RANGE.1), Some("xsph_eps"),
        "XSPH epsilon (eq 40): each particle moves partly with its neighbours' mean velocity; 0 is off."),
    s("shifting.coefficient", "1", Allowed::Range(0.0, MAX_SHIFTING_COEFFICIENT), Some("shifting"),
        "Particle shifting's A in dr = -A h |v| dt grad C (Lind et al. 2012, Skillen et al. 2013; 1-6 useful); 0 is off. Needs particle walls."),
    s("shifting.free_surface", "1", Allowed::Range(0.0, MAX_FREE_SURFACE), None,
        "The position divergence div r below which a particle is at the free surface and is not shifted (2 inside a 2D fluid)."),
    s("shifting.near_walls", "", BOOL, None, "Shift the fluid within a support of the walls too."),
    s("tensile.epsilon", "1", Allowed::Range(TENSILE_EPSILON_RANGE.0, TENSILE_EPSILON_RANGE.1), Some("tensile"),
        "eps of Monaghan's (2000) artificial pressure against the tensile instability, where P < 0 (his 0.2); 0 is off."),
    s("tensile.epsilon_positive", "1", Allowed::Range(0.0, 1.0), None,
        "eps+ of the artificial pressure where P > 0 (Gray et al. 2001: 0.01); read only when tensile.epsilon > 0."),
    s("riemann.enabled", "", BOOL, Some("riemann"), "The Riemann-solver pressure of Zhang, Hu & Adams 2017: each pair's pressure from an acoustic Riemann solver with a low-dissipation limiter, and its density diffusion (docs/pressure.md)."),
    s("riemann.limiter", "1", Allowed::Range(0.0, MAX_RIEMANN_LIMITER), None,
        "eta of the Riemann solver's low-dissipation limiter (the paper's 3); 0 keeps only its density term."),
    s("riemann.hydrostatic_correction", "", BOOL, None,
        "Leave the hydrostatic pressure difference out of the Riemann solver's density term (after Fourtakas et al. 2019)."),
    s("riemann.dissipation", "", Allowed::Choices(&["approaching", "separating"]), Some("riemann_approaching"),
        "Which pairs the Riemann solver's limited dissipation acts on: approaching (the paper's form: it raises the pressure of pairs closing in) or separating (sphlab's default: it lowers that of pairs moving apart)."),
    s("time.mode", "", Allowed::Choices(&["fixed", "adaptive"]), Some("time_step"),
        "A fixed step (time.dt) or the adaptive CFL, force and viscous limits (docs/physics.md)."),
    noted("time.dt", "s", Allowed::Positive(UNBOUNDED), Some("dt"), "required with time.mode = \"fixed\"",
        "The fixed step; at least 1e-6 h / c0."),
    s("time.courant", "1", Allowed::Range(COURANT_RANGE.0, COURANT_RANGE.1), Some("courant"), "Courant number C of the adaptive step."),
    s("time.integrator", "", Allowed::Choices(&["symplectic-euler", "leapfrog"]), None,
        "The seed's symplectic Euler (eq 49, first order) or leapfrog kick-drift-kick (second order)."),
    noted("time.end", "s", Allowed::Positive(UNBOUNDED), None, "required", "The run's end time (`sphlab run --end` overrides it)."),
    noted("time.output_every", "s", Allowed::Positive(UNBOUNDED), None, "required",
        "Interval between probes.csv rows; at most 1e6 rows over time.end."),
    s("time.max_density_error", "1", Allowed::Range(MAX_DENSITY_ERROR_RANGE.0, MAX_DENSITY_ERROR_RANGE.1), Some("guard"),
        "The blow-up guard: a run stops, its last good state kept, when max |rho/rho0 - 1| passes this."),
    noted("tank.min", "m", Allowed::Pair(MAX_COORD), None, "no tank", "The tank's inside, lower-left corner [x, y]."),
    noted("tank.max", "m", Allowed::Pair(MAX_COORD), None, "no tank", "The tank's inside, upper-right corner [x, y]; above tank.min in x and y."),
    noted("tank.walls", "", Allowed::ListOf(&["left", "right", "bottom", "top"]), None, "all four",
        "Which sides of the tank have walls."),
    noted("domain.min", "m", Allowed::Pair(MAX_COORD), None, "the tank", "Without a tank: the region outside which a particle has escaped, lower-left."),
    noted("domain.max", "m", Allowed::Pair(MAX_COORD), None, "the tank", "Without a tank: the escape region's upper-right corner."),
    s("boundary.model", "", Allowed::Choices(&["lennard-jones", "dynamic", "mdbc"]), None,
        "Walls: the seed's repulsive lines (eq 41), dynamic boundary particles (Crespo et al. 2007) or mDBC (English et al. 2022)."),
    s("boundary.spacing_over_dx", "1", Allowed::Range(0.05, 2.0), None, "Lennard-Jones walls: particle spacing along a wall over dx."),
    s("boundary.r0_over_dx", "1", Allowed::Range(0.1, 12.0), None,
        "Lennard-Jones range r0 over dx (eq 41); also at most the kernel support kappa h / dx (12 at most: 3 h, h = 4 dx)."),
    noted("boundary.strength", "m^2/s^2", Allowed::Positive(MAX_STRENGTH), None, "2.5 v_max^2",
        "Lennard-Jones strength D (eq 41)."),
    s("boundary.p1", "1", Allowed::Range(1.0, 24.0), None, "Lennard-Jones repulsive exponent p1 (eq 41)."),
    s("boundary.p2", "1", Allowed::Range(0.0, 24.0), None, "Lennard-Jones exponent p2 (eq 41), below p1."),
    s("boundary.viscosity_factor", "1", Allowed::Range(0.0, 10.0), None,
        "Particle walls: the factor on the artificial viscosity of fluid-wall pairs; 0 is free slip for that term."),
    s("probes.band_depth", "m", Allowed::Pair(MAX_COORD), None,
        "[top, bottom] depths below the initial free surface of the hydrostatic band probe, 0 <= top < bottom."),
];

impl Setting {
    /// What it allows, as `sphlab settings` writes it: `[0, 100]`, `> 0`, `tait | linear`.
    pub fn allowed_text(&self) -> String {
        use super::validate::fmt_num;
        match self.allowed {
            Allowed::Range(lo, hi) => format!("[{}, {}]", fmt_num(lo), fmt_num(hi)),
            Allowed::Positive(hi) if hi.is_finite() => format!("(0, {}]", fmt_num(hi)),
            Allowed::Positive(_) => "> 0".into(),
            Allowed::Pair(l) => format!("[x, y] within +-{}", fmt_num(l)),
            Allowed::Choices(c) => c.join(" | "),
            Allowed::ListOf(c) => format!("list of {}", c.join(", ")),
            Allowed::Bool => "true | false".into(),
        }
    }

    /// The panel's hover text: the doc line, then the scene key, its unit and what a
    /// scene file may give it.
    pub fn hover_text(&self) -> String {
        let unit = if self.unit.is_empty() || self.unit == "1" { String::new() } else { format!(", {}", self.unit) };
        format!("{}\nScene key `{}`{unit}: {}.", self.doc, self.key, self.allowed_text())
    }
}

/// The setting of `key`.
pub fn get(key: &str) -> Option<&'static Setting> {
    SETTINGS.iter().find(|s| s.key == key)
}

/// The numeric range of `key`, as validation checks it: [lo, hi] for a range, (0, hi]
/// for a positive number. A key without one is a programming error, which the tests
/// that validate every built-in scene would meet first.
pub fn range(key: &str) -> (f64, f64) {
    match get(key).map(|s| s.allowed) {
        Some(Allowed::Range(lo, hi)) => (lo, hi),
        Some(Allowed::Positive(hi)) => (0.0, hi),
        other => panic!("settings registry: `{key}` has no numeric range ({other:?})"),
    }
}

/// The live setting named `live` (the panel's and the script's name).
pub fn live(live: &str) -> Option<&'static Setting> {
    SETTINGS.iter().find(|s| s.live == Some(live))
}

/// The registered key nearest to `key`, when one is close enough to be a slip: an edit
/// distance of at most a third of the key, counted on the whole path, or on the leaf
/// for a key typed without its table (`courant` for `time.courant`).
pub fn nearest(key: &str) -> Option<&'static str> {
    let leaf = |k: &'static str| k.rsplit('.').next().unwrap_or(k);
    let best = SETTINGS
        .iter()
        .map(|s| {
            // Compare the whole path, and the leaf alone for a leaf typed without its table.
            let d = edit_distance(key, s.key).min(if key.contains('.') { usize::MAX } else { edit_distance(key, leaf(s.key)) });
            (d, s.key)
        })
        .min_by_key(|(d, _)| *d)?;
    (best.1 != key && best.0 <= (key.len() / 3).max(1)).then_some(best.1)
}

/// Levenshtein distance (insertions, deletions, substitutions), by bytes.
fn edit_distance(a: &str, b: &str) -> usize {
    let (a, b) = (a.as_bytes(), b.as_bytes());
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.iter().enumerate() {
        let mut prev = row[0];
        row[0] = i + 1;
        for (j, cb) in b.iter().enumerate() {
            let cur = row[j + 1];
            row[j + 1] = (prev + usize::from(ca != cb)).min(row[j] + 1).min(cur + 1);
            prev = cur;
        }
    }
    row[b.len()]
}

/// The smallest scene the schema accepts, serialised back: the schema's defaults.
fn schema_defaults() -> toml::Table {
    const MINIMAL: &str = "name = \"defaults\"\ndx = 0.1\n[time]\nend = 1.0\noutput_every = 0.1\n[domain]\nmin = [0.0, 0.0]\nmax = [1.0, 1.0]\n[[fluid]]\nshape = \"box\"\nmin = [0.2, 0.2]\nmax = [0.8, 0.8]\n";
    let scene: super::Scene = toml::from_str(MINIMAL).expect("the minimal scene parses");
    toml::Table::try_from(&scene).expect("a scene serialises to a table")
}

/// The schema's default of the registered `key` (from its serde defaults), or `None`
/// where there is no plain default ([`Setting::default_note`] says what happens then).
pub fn default_of(key: &str) -> Option<toml::Value> {
    schema_default(get(key)?, &schema_defaults())
}

/// `s`'s plain default in `defaults` ([`schema_defaults`]), as written; `None` for a
/// setting with a note instead.
fn schema_default(s: &Setting, defaults: &toml::Table) -> Option<toml::Value> {
    if s.default_note.is_some() {
        return None;
    }
    lookup(defaults, s.key).map(tidy)
}

/// One entry as `sphlab settings --json` writes it: key, unit, range or choices,
/// default, live and doc.
fn entry_json(s: &Setting, defaults: &toml::Table) -> serde_json::Value {
    use serde_json::json;
    let num = |x: f64| if x.is_finite() { json!(x) } else { json!(null) };
    let mut entry = serde_json::Map::new();
    entry.insert("key".into(), json!(s.key));
    entry.insert("unit".into(), json!(s.unit));
    match s.allowed {
        Allowed::Range(lo, hi) => entry.insert("range".into(), json!([num(lo), num(hi)])),
        // (0, hi]: written as its closure [0, hi] with the doc saying > 0.
        Allowed::Positive(hi) => entry.insert("range".into(), json!([0.0, num(hi)])),
        Allowed::Pair(limit) => entry.insert("range".into(), json!([-limit, limit])),
        Allowed::Choices(c) | Allowed::ListOf(c) => entry.insert("choices".into(), json!(c)),
        Allowed::Bool => entry.insert("choices".into(), json!([true, false])),
    };
    let default = match s.default_note {
        Some(note) => json!(note),
        None => schema_default(s, defaults).and_then(|v| serde_json::to_value(v).ok()).unwrap_or(json!(null)),
    };
    entry.insert("default".into(), default);
    entry.insert("live".into(), json!(s.live.is_some()));
    entry.insert("doc".into(), json!(allowed_doc(s)));
    serde_json::Value::Object(entry)
}

fn lookup<'a>(table: &'a toml::Table, key: &str) -> Option<&'a toml::Value> {
    let mut parts = key.split('.');
    let mut value = table.get(parts.next()?)?;
    for part in parts {
        value = value.as_table()?.get(part)?;
    }
    Some(value)
}

/// A default as written: the schema's numbers are f32, so 0.1 serialises as
/// 0.10000000149011612; its shortest f32 form reads back as 0.1.
fn tidy(v: &toml::Value) -> toml::Value {
    match v {
        toml::Value::Float(x) => toml::Value::Float((*x as f32).to_string().parse().unwrap_or(*x)),
        toml::Value::Array(a) => toml::Value::Array(a.iter().map(tidy).collect()),
        other => other.clone(),
    }
}

/// The doc line, with "> 0" said where the range is open at 0.
fn allowed_doc(s: &Setting) -> String {
    match s.allowed {
        Allowed::Positive(_) => format!("{} Must be > 0.", s.doc),
        _ => s.doc.to_string(),
    }
}

/// The registry as JSON: a list of entries (`sphlab settings --json`).
pub fn to_json() -> serde_json::Value {
    let defaults = schema_defaults();
    serde_json::Value::Array(SETTINGS.iter().map(|s| entry_json(s, &defaults)).collect())
}

/// The registry as an aligned table (`sphlab settings`).
pub fn to_text() -> String {
    use std::fmt::Write;
    let defaults = schema_defaults();
    let default = |s: &Setting| match s.default_note {
        Some(note) => note.to_string(),
        None => schema_default(s, &defaults).map(|v| v.to_string()).unwrap_or_else(|| "-".into()),
    };
    let rows: Vec<[String; 6]> = SETTINGS
        .iter()
        .map(|s| {
            let live = if s.live.is_some() { "live" } else { "reset" };
            [
                s.key.into(),
                if s.unit.is_empty() { "-".into() } else { s.unit.into() },
                s.allowed_text(),
                default(s),
                live.into(),
                allowed_doc(s),
            ]
        })
        .collect();
    let header = ["key", "unit", "allowed", "default", "changes", "doc"].map(String::from);
    let mut widths = [0usize; 5];
    for row in std::iter::once(&header).chain(&rows) {
        for (w, cell) in widths.iter_mut().zip(row) {
            *w = (*w).max(cell.chars().count());
        }
    }
    let mut out = String::new();
    for row in std::iter::once(&header).chain(&rows) {
        for (w, cell) in widths.iter().zip(row) {
            let _ = write!(out, "{cell:<w$}  ");
        }
        let _ = writeln!(out, "{}", row[5]);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_are_unique_and_every_live_name_once() {
        for (i, a) in SETTINGS.iter().enumerate() {
            assert!(SETTINGS[i + 1..].iter().all(|b| b.key != a.key), "{} twice", a.key);
            if let Some(l) = a.live {
                assert_eq!(live(l).map(|s| s.key), Some(a.key), "live name {l} twice");
            }
            assert!(!a.doc.is_empty(), "{} has no doc", a.key);
        }
    }

    #[test]
    fn defaults_come_from_the_schema() {
        assert_eq!(default_of("viscosity.alpha").and_then(|v| v.as_float()), Some(0.1));
        assert_eq!(default_of("time.courant").and_then(|v| v.as_float()), Some(0.25));
        assert_eq!(default_of("h_over_dx").and_then(|v| v.as_float()), Some(1.3));
        assert_eq!(default_of("boundary.model").and_then(|v| v.as_str().map(String::from)).as_deref(), Some("lennard-jones"));
        assert_eq!(default_of("riemann.enabled").and_then(|v| v.as_bool()), Some(false));
        // Required and derived keys have a note instead.
        assert_eq!(default_of("dx"), None);
        assert_eq!(default_of("eos.c0"), None);
    }

    #[test]
    fn every_plain_default_exists_and_lies_in_its_range() {
        for s in SETTINGS.iter().filter(|s| s.default_note.is_none()) {
            let v = default_of(s.key).unwrap_or_else(|| panic!("{} has neither a schema default nor a note", s.key));
            match s.allowed {
                Allowed::Range(lo, hi) => {
                    let x = v.as_float().or(v.as_integer().map(|i| i as f64)).unwrap();
                    assert!((lo..=hi).contains(&x), "{} default {x} outside [{lo}, {hi}]", s.key);
                }
                Allowed::Choices(c) => assert!(c.contains(&v.as_str().unwrap()), "{} default {v} not a choice", s.key),
                Allowed::Bool => assert!(v.as_bool().is_some(), "{}", s.key),
                Allowed::Pair(_) => assert_eq!(v.as_array().map(|a| a.len()), Some(2), "{}", s.key),
                Allowed::ListOf(_) | Allowed::Positive(_) => {}
            }
        }
    }

    #[test]
    fn the_panel_hover_names_the_key_its_unit_and_range() {
        let alpha = get("viscosity.alpha").unwrap().hover_text();
        assert!(alpha.starts_with("alpha of Monaghan's artificial viscosity"), "{alpha}");
        assert!(alpha.ends_with("Scene key `viscosity.alpha`: [0, 100]."), "{alpha}");
        let c0 = get("eos.c0").unwrap().hover_text();
        assert!(c0.ends_with("Scene key `eos.c0`, m/s: [1e-3, 1e7]."), "{c0}");
    }

    #[test]
    fn nearest_key_catches_a_slip_only() {
        assert_eq!(nearest("gravty"), Some("gravity"));
        assert_eq!(nearest("viscosity.alfa"), Some("viscosity.alpha"));
        assert_eq!(nearest("courant"), Some("time.courant"), "a leaf without its table");
        assert_eq!(nearest("time.courant"), None, "a registered key is no slip");
        assert_eq!(nearest("courrant"), Some("time.courant"));
        assert_eq!(nearest("zzzzzz"), None);
    }

    #[test]
    fn the_json_has_exactly_the_documented_fields() {
        let json = to_json();
        let list = json.as_array().unwrap();
        assert_eq!(list.len(), SETTINGS.len());
        for e in list {
            let mut names: Vec<&str> = e.as_object().unwrap().keys().map(|k| k.as_str()).collect();
            names.sort_unstable();
            let limit = if names.contains(&"range") { "range" } else { "choices" };
            let mut want = vec!["key", "unit", limit, "default", "live", "doc"];
            want.sort_unstable();
            assert_eq!(names, want, "{e}");
        }
        assert!(to_text().lines().count() == SETTINGS.len() + 1);
    }
}
