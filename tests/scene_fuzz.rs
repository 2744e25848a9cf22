//! Property/fuzz test of scene input ("Bad input"): each built-in scene's TOML
//! is mutated thousands of times (extreme and non-finite numbers, wrong types, deleted
//! and unknown keys, fluid outside the tank, enormous particle counts, truncated, empty
//! and garbage files) and `--set` gets random keys and values, all through the entry
//! points the CLI uses (`scene::load`, `scene::from_toml`). Every case must:
//!
//! - never panic (each runs inside `catch_unwind`);
//! - never allocate much while loading and validating, so an enormous scene is refused
//!   before anything is sized by its particle count (a tracking allocator measures it);
//! - either load, and then be genuinely valid (checked here independently of
//!   `Scene::validate`: finite numbers, positive lengths, fluid inside the region, the
//!   particle and grid-cell counts the solver will really allocate within the limits),
//!   and, when cheap, build a `Solver` whose every derived constant and particle is
//!   finite; or fail with an error that names the field (a dotted path such as
//!   `fluid.0.max` or the key), with the allowed range for range errors.
//!
//! Deterministic: a splitmix64 generator with a fixed seed. `SPHLAB_FUZZ_SEED` changes
//! the seed and `SPHLAB_FUZZ_SCALE` multiplies the number of cases (default 1). A failing
//! case prints its class, the mutation, the input and the error.

use sphlab::scene::{self, FluidBlock, Scene, SceneError, MAX_GRID_CELLS, MAX_PARTICLES};
use sphlab::sim::Solver;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::fmt::Write as _;
use std::panic::{catch_unwind, AssertUnwindSafe};
use toml::Value;

// ---------------------------------------------------------------------------------------
// A tracking allocator: the largest single allocation a thread asked for.

struct Tracking;

thread_local! {
    static LARGEST: Cell<usize> = const { Cell::new(0) };
}

fn note(size: usize) {
    let _ = LARGEST.try_with(|c| {
        if size > c.get() {
            c.set(size)
        }
    });
}

// SAFETY: every call forwards to `System` unchanged; `note` only reads and writes a
// const-initialised thread-local `Cell`, which never allocates.
unsafe impl GlobalAlloc for Tracking {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note(layout.size());
        System.alloc(layout)
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        note(layout.size());
        System.alloc_zeroed(layout)
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        System.dealloc(ptr, layout)
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note(new_size);
        System.realloc(ptr, layout, new_size)
    }
}

#[global_allocator]
static GLOBAL: Tracking = Tracking;

/// Runs `f` and returns its result with the largest single allocation it made, bytes.
fn largest_allocation<T>(f: impl FnOnce() -> T) -> (T, usize) {
    LARGEST.with(|c| c.set(0));
    let r = f();
    (r, LARGEST.with(|c| c.get()))
}

/// Loading and validating never allocates more than this at once, plus 64 bytes per
/// input byte (toml's parser buffers its tokens): nothing is sized by the particle or
/// cell count.
const LOAD_ALLOCATION_LIMIT: usize = 4 << 20;

fn load_allocation_limit(input: &Input) -> usize {
    let bytes = match input {
        Input::Text(t) => t.len(),
        Input::Set { sets, .. } => sets.iter().map(String::len).sum::<usize>() + 4096,
    };
    LOAD_ALLOCATION_LIMIT + 64 * bytes
}

// ---------------------------------------------------------------------------------------
// splitmix64

struct Rng(u64);

impl Rng {
    fn new(seed: u64) -> Self {
        Rng(seed)
    }
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n.max(1) as u64) as usize
    }
    fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    fn chance(&mut self, p: f64) -> bool {
        self.unit() < p
    }
    fn pick<'a, T>(&mut self, items: &'a [T]) -> &'a T {
        &items[self.below(items.len())]
    }
    /// Log-uniform magnitude in [10^lo, 10^hi], random sign when `signed`.
    fn log_uniform(&mut self, lo: f64, hi: f64, signed: bool) -> f64 {
        let m = 10f64.powf(lo + (hi - lo) * self.unit());
        if signed && self.chance(0.5) {
            -m
        } else {
            m
        }
    }
}

fn seed() -> u64 {
    std::env::var("SPHLAB_FUZZ_SEED").ok().and_then(|s| s.parse().ok()).unwrap_or(0x5EED_0006)
}

fn scaled(n: usize) -> usize {
    let scale: f64 = std::env::var("SPHLAB_FUZZ_SCALE").ok().and_then(|s| s.parse().ok()).unwrap_or(1.0);
    ((n as f64 * scale).round() as usize).max(1)
}

// ---------------------------------------------------------------------------------------
// Paths into a TOML document.

#[derive(Debug, Clone, PartialEq)]
enum Seg {
    Key(String),
    Index(usize),
}

type TPath = Vec<Seg>;

fn dotted(path: &[Seg]) -> String {
    path.iter()
        .map(|s| match s {
            Seg::Key(k) => k.clone(),
            Seg::Index(i) => i.to_string(),
        })
        .collect::<Vec<_>>()
        .join(".")
}

fn last_key(path: &[Seg]) -> Option<&str> {
    path.iter().rev().find_map(|s| match s {
        Seg::Key(k) => Some(k.as_str()),
        Seg::Index(_) => None,
    })
}

/// Every node below the root: (path, value).
fn all_paths(v: &Value) -> Vec<(TPath, Value)> {
    fn walk(v: &Value, path: &mut TPath, out: &mut Vec<(TPath, Value)>) {
        match v {
            Value::Table(t) => {
                for (k, child) in t {
                    path.push(Seg::Key(k.clone()));
                    out.push((path.clone(), child.clone()));
                    walk(child, path, out);
                    path.pop();
                }
            }
            Value::Array(a) => {
                for (i, child) in a.iter().enumerate() {
                    path.push(Seg::Index(i));
                    out.push((path.clone(), child.clone()));
                    walk(child, path, out);
                    path.pop();
                }
            }
            _ => {}
        }
    }
    let mut out = Vec::new();
    walk(v, &mut Vec::new(), &mut out);
    out
}

fn get_mut<'a>(root: &'a mut Value, path: &[Seg]) -> Option<&'a mut Value> {
    let mut node = root;
    for seg in path {
        node = match (seg, node) {
            (Seg::Key(k), Value::Table(t)) => t.get_mut(k)?,
            (Seg::Index(i), Value::Array(a)) => a.get_mut(*i)?,
            _ => return None,
        };
    }
    Some(node)
}

fn get<'a>(root: &'a Value, path: &[Seg]) -> Option<&'a Value> {
    let mut node = root;
    for seg in path {
        node = match (seg, node) {
            (Seg::Key(k), Value::Table(t)) => t.get(k)?,
            (Seg::Index(i), Value::Array(a)) => a.get(*i)?,
            _ => return None,
        };
    }
    Some(node)
}

fn set(root: &mut Value, path: &[Seg], value: Value) -> bool {
    match get_mut(root, path) {
        Some(slot) => {
            *slot = value;
            true
        }
        None => false,
    }
}

fn delete(root: &mut Value, path: &[Seg]) -> bool {
    let Some((last, parent)) = path.split_last() else { return false };
    match (get_mut(root, parent), last) {
        (Some(Value::Table(t)), Seg::Key(k)) => t.remove(k).is_some(),
        (Some(Value::Array(a)), Seg::Index(i)) if *i < a.len() => {
            a.remove(*i);
            true
        }
        _ => false,
    }
}

fn num(v: &Value) -> Option<f64> {
    match v {
        Value::Integer(i) => Some(*i as f64),
        Value::Float(f) => Some(*f),
        _ => None,
    }
}

fn pair(v: Option<&Value>) -> Option<[f64; 2]> {
    match v? {
        Value::Array(a) if a.len() == 2 => Some([num(&a[0])?, num(&a[1])?]),
        _ => None,
    }
}

fn fpair(a: [f64; 2]) -> Value {
    Value::Array(vec![Value::Float(a[0]), Value::Float(a[1])])
}

fn key(k: &str) -> Seg {
    Seg::Key(k.to_string())
}

/// The scene's region (tank, else domain) as written, if it is readable.
fn region_of(doc: &Value) -> Option<([f64; 2], [f64; 2])> {
    for name in ["tank", "domain"] {
        if let (Some(lo), Some(hi)) = (pair(get(doc, &[key(name), key("min")])), pair(get(doc, &[key(name), key("max")]))) {
            return Some((lo, hi));
        }
    }
    None
}

// ---------------------------------------------------------------------------------------
// Values.

/// The fields of the arrays of tables (`[[fluid]]`, `[[obstacle]]`, ...), which the
/// settings registry leaves to their own checks, and the scene's identity keys.
const TABLE_ARRAY_KEYS: &[&str] = &[
    "name",
    "description",
    "fluid",
    "obstacle",
    "emitter",
    "sink",
    "point",
    "shape",
    "centre",
    "radius",
    "initial",
    "velocity",
    "a0",
    "min",
    "max",
    "points",
    "motion",
    "at",
    "quantity",
    "reference",
    "rate",
    "from",
    "to",
    "period",
    "amplitude",
    "start",
    "stop",
    "axis",
    "kind",
    "angle",
    "direction",
    "speed",
    "width",
];

/// The key names the schema knows, at any depth (for "unknown key" mutations that really
/// are unknown): every segment of a registered setting, and the arrays' fields.
fn schema_key(name: &str) -> bool {
    TABLE_ARRAY_KEYS.contains(&name) || sphlab::scene::settings::SETTINGS.iter().any(|s| s.key.split('.').any(|seg| seg == name))
}

const UNKNOWN_KEYS: &[&str] = &[
    "colour",
    "dxx",
    "Dx",
    "DX",
    "h_over_dx2",
    "alpha_",
    "minimum",
    "shape2",
    "kind_",
    "radiu",
    "center",
    "fluids",
    "tanks",
    "visc",
    "ü",
    "x y",
    "a.b",
    "_",
    "0",
    "end-time",
];

const ENUM_WORDS: &[&str] = &[
    "wendland-c2",
    "cubic-spline",
    "gaussian",
    "quintic",
    "continuity",
    "summation",
    "tait",
    "linear",
    "fixed",
    "adaptive",
    "symplectic-euler",
    "leapfrog",
    "lennard-jones",
    "dynamic",
    "left",
    "right",
    "bottom",
    "top",
    "box",
    "circle",
    "rest",
    "hydrostatic",
    "uniform",
    "elliptic-drop",
    "drop",
    "dam-break",
    "custom",
    "Box",
    "TAIT",
    "",
    " ",
    "left ",
    "wendland_c2",
];

fn extreme_number(rng: &mut Rng, orig: f64) -> Value {
    let f = |x: f64| Value::Float(x);
    match rng.below(26) {
        0 => f(-orig),
        1 => f(0.0),
        2 => f(-0.0),
        3 => Value::Integer(0),
        4 => f(f64::NAN),
        5 => f(f64::INFINITY),
        6 => f(f64::NEG_INFINITY),
        7 => f(1e30),
        8 => f(-1e30),
        9 => f(1e39),
        10 => f(1e300),
        11 => f(1e-30),
        12 => f(1e-45),
        13 => f(f32::MIN_POSITIVE as f64 / 4.0),
        14 => Value::Integer(i64::MAX),
        15 => Value::Integer(i64::MIN),
        16 => Value::Integer(-1),
        17 => f(orig * 1e6),
        18 => f(orig * 1e-6),
        19 => f(rng.log_uniform(-40.0, 40.0, true)),
        20 => f(f64::MAX),
        21 => f(-f64::MIN_POSITIVE),
        22 => f(orig * (0.1 + 10.0 * rng.unit())),
        23 => f(orig + 1e-7 * rng.unit()),
        24 => Value::Integer(rng.below(2000) as i64 - 1000),
        _ => f(rng.log_uniform(-3.0, 3.0, true)),
    }
}

fn wrong_type(rng: &mut Rng) -> Value {
    let s = |x: &str| Value::String(x.to_string());
    match rng.below(16) {
        0 => s("x"),
        1 => s(""),
        2 => s("1.0"),
        3 => s("nan"),
        4 => Value::Boolean(rng.chance(0.5)),
        5 => Value::Array(vec![]),
        6 => Value::Array(vec![Value::Float(1.0)]),
        7 => Value::Array(vec![Value::Float(1.0), Value::Float(2.0), Value::Float(3.0)]),
        8 => Value::Array(vec![s("a"), s("b")]),
        9 => Value::Array(vec![Value::Array(vec![Value::Float(1.0)]), Value::Float(2.0)]),
        10 => Value::Table(toml::Table::new()),
        11 => {
            let mut t = toml::Table::new();
            t.insert("colour".into(), s("blue"));
            Value::Table(t)
        }
        12 => Value::Datetime("1979-05-27T07:32:00Z".parse().expect("datetime")),
        13 => Value::Integer(7),
        14 => Value::Float(0.5),
        _ => s(rng.pick::<&str>(ENUM_WORDS)),
    }
}

// ---------------------------------------------------------------------------------------
// Cases and their checks.

#[derive(Debug)]
enum Input {
    /// Scene text given to `scene::from_toml` (what `load` does with a file's text).
    Text(String),
    /// A built-in scene with `--set` overrides, through `scene::load` like the CLI.
    Set { base: &'static str, sets: Vec<String> },
}

struct Case {
    class: &'static str,
    what: String,
    input: Input,
    /// When non-empty the input must be refused and the message must contain one of these.
    must_name: Vec<String>,
    /// The mutation put a number in: a range error must state the range (a digit).
    numeric: bool,
    /// The TOML is well-formed (a structured mutation): a parse error is a type or key
    /// error and must quote the key path.
    well_formed: bool,
}

impl Case {
    fn new(class: &'static str, what: String, input: Input) -> Self {
        Case { class, what, input, must_name: Vec::new(), numeric: false, well_formed: false }
    }
}

#[derive(Default)]
struct Tally {
    cases: usize,
    accepted: usize,
    refused: usize,
    solvers: usize,
    steps: usize,
    step_errors: usize,
    failures: Vec<String>,
    per_class: std::collections::BTreeMap<&'static str, (usize, usize)>,
}

impl Tally {
    fn finish(self, test: &str) {
        let mut s = format!(
            "{test}: {} cases ({} accepted, {} refused), {} solvers built, {} steps taken ({} stopped with a SimError)\n",
            self.cases, self.accepted, self.refused, self.solvers, self.steps, self.step_errors
        );
        for (class, (n, ok)) in &self.per_class {
            let _ = writeln!(s, "  {class:<22} {n:>6} cases, {ok:>5} accepted");
        }
        println!("{s}");
        if !self.failures.is_empty() {
            // Grouped by the reason with its numbers blanked: one example per group.
            let mut groups: std::collections::BTreeMap<String, (usize, &String)> = Default::default();
            for f in &self.failures {
                let why = f.lines().find(|l| l.trim_start().starts_with("=>")).unwrap_or(f);
                let key: String = why.chars().map(|c| if c.is_ascii_digit() { '#' } else { c }).collect();
                groups.entry(key).or_insert((0, f)).0 += 1;
            }
            let shown: Vec<_> = groups.values().take(40).map(|(n, f)| format!("({n} like this)\n{f}")).collect();
            panic!("{} of {} cases failed, in {} groups:\n\n{}", self.failures.len(), self.cases, groups.len(), shown.join("\n\n"));
        }
    }
}

fn panic_message(p: &(dyn std::any::Any + Send)) -> String {
    p.downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| p.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "(non-string panic)".into())
}

/// Top-level keys a field path may start with: a registered setting's table, or an
/// array of tables.
fn top_key(name: &str) -> bool {
    ["name", "description", "fluid", "obstacle", "emitter", "sink", "probes"].contains(&name)
        || sphlab::scene::settings::SETTINGS.iter().any(|s| s.key.split('.').next() == Some(name))
}

fn run_case(case: &Case, tally: &mut Tally, rng: &mut Rng) {
    tally.cases += 1;
    let entry = tally.per_class.entry(case.class).or_default();
    entry.0 += 1;
    let outcome = catch_unwind(AssertUnwindSafe(|| {
        largest_allocation(|| match &case.input {
            Input::Text(text) => scene::from_toml("fuzz.toml", text, &[]),
            Input::Set { base, sets } => scene::load(base, sets),
        })
    }));
    let fail = |tally: &mut Tally, why: String| {
        let input = match &case.input {
            Input::Text(t) => {
                let shown: String = t.chars().take(3000).collect();
                format!("text ({} bytes):\n{shown}", t.len())
            }
            Input::Set { base, sets } => format!("scene {base}, --set {sets:?}"),
        };
        tally.failures.push(format!("[{}] {}\n  => {why}\n  input: {input}", case.class, case.what));
    };
    let (result, largest) = match outcome {
        Ok(r) => r,
        Err(p) => return fail(tally, format!("PANIC while loading: {}", panic_message(&*p))),
    };
    let limit = load_allocation_limit(&case.input);
    if largest > limit {
        return fail(tally, format!("loading allocated {largest} bytes at once (limit {limit}): sized by the particle count?"));
    }
    match result {
        Ok(scene) => {
            tally.accepted += 1;
            tally.per_class.get_mut(case.class).expect("entry").1 += 1;
            if !case.must_name.is_empty() {
                return fail(tally, format!("accepted, but it must be refused naming one of {:?}", case.must_name));
            }
            if let Err(why) = check_valid(&scene) {
                return fail(tally, format!("accepted an invalid scene: {why}"));
            }
            if let Err(why) = check_solver(&scene, tally, rng) {
                fail(tally, why)
            }
        }
        Err(e) => {
            tally.refused += 1;
            if std::env::var_os("SPHLAB_FUZZ_SHOW").is_some() && rng.chance(0.01) {
                println!("[{}] {}\n  -> {e}\n", case.class, case.what);
            }
            if let Err(why) = check_error(&e, case) {
                fail(tally, format!("{why}\n  error: {e}"))
            }
        }
    }
}

fn check_error(e: &SceneError, case: &Case) -> Result<(), String> {
    let msg = e.to_string();
    if msg.trim().is_empty() {
        return Err("empty message".into());
    }
    match e {
        SceneError::Invalid { field, value, allowed } => {
            if field.is_empty() || !field.chars().all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_' || c == '.') {
                return Err(format!("field `{field}` is not a dotted path"));
            }
            let top = field.split('.').next().unwrap_or_default();
            if !top_key(top) {
                return Err(format!("field `{field}` does not start with a scene key"));
            }
            if value.is_empty() || allowed.trim().is_empty() {
                return Err("no value or no allowed range".into());
            }
            if !allowed.chars().any(|c| c.is_ascii_digit() || c == '"' || c == '`') {
                return Err(format!("`{allowed}` states no range or alternatives"));
            }
            if case.numeric && !allowed.chars().any(|c| c.is_ascii_digit()) {
                return Err(format!("a number was refused without a numeric range: `{allowed}`"));
            }
        }
        SceneError::Parse { message, .. } => {
            if !matches!(case.input, Input::Text(_)) {
                return Err("a --set case gave a Parse error (the built-in text parses)".into());
            }
            if !message.contains("line ") && !message.contains("empty") && !message.starts_with("the top level: ") {
                return Err("a parse error without a line".into());
            }
            if case.well_formed && !message.contains('`') {
                return Err("a type or key error that quotes no key".into());
            }
        }
        SceneError::BadOverride { assignment, .. } => {
            let Input::Set { sets, .. } = &case.input else { return Err("BadOverride without --set".into()) };
            let names_one = sets.iter().any(|s| {
                let key = s.split_once('=').map_or(s.as_str(), |(k, _)| k).trim();
                assignment.contains(s.trim()) || (!key.is_empty() && msg.contains(key))
            });
            if !names_one {
                return Err("names none of the --set assignments".into());
            }
        }
        SceneError::UnknownScene(_) | SceneError::Io { .. } => return Err("unexpected error kind".into()),
    }
    if !case.must_name.is_empty() && !case.must_name.iter().any(|n| msg.contains(n.as_str())) {
        return Err(format!("the message names none of {:?}", case.must_name));
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------
// The independent oracle: what the solver will allocate, computed as `sim::setup` does.

struct Counts {
    fluid: f64,
    /// At most this many wall particles (obstacles counted by their bounding boxes) ...
    walls: f64,
    /// ... and at least this many (the tank's own, without the obstacles').
    walls_min: f64,
    cells: f64,
}

fn box_count(min: [f32; 2], max: [f32; 2], dx: f32) -> f64 {
    let nx = (((max[0] - min[0]) / dx).round() as f64).max(1.0);
    let ny = (((max[1] - min[1]) / dx).round() as f64).max(1.0);
    nx * ny
}

fn circle_count(radius: f32, dx: f32) -> f64 {
    let rings = ((radius / dx).round() as f64).max(1.0);
    if rings > 100_000.0 {
        return std::f64::consts::PI * rings * rings + rings;
    }
    let rings = rings as usize;
    let dr = radius / rings as f32;
    (0..rings)
        .map(|k| {
            let r = (k as f32 + 0.5) * dr;
            ((2.0 * std::f32::consts::PI * r / dr).round() as f64).max(1.0)
        })
        .sum()
}

/// Points of a box block's lattice inside any obstacle (sim::setup removes them), by
/// brute force over the part of the lattice under the obstacles' bounding boxes.
fn displaced(min: [f32; 2], max: [f32; 2], dx: f32, obstacles: &[sphlab::scene::obstacle::Obstacle]) -> f64 {
    let (w, h) = (max[0] - min[0], max[1] - min[1]);
    let (nx, ny) = (((w / dx).round() as i64).max(1), ((h / dx).round() as i64).max(1));
    let (sx, sy) = (w / nx as f32, h / ny as f32);
    let mut n = 0.0;
    for o in obstacles {
        let (lo, hi) = o.bounds();
        let i0 = (((lo.x - min[0]) / sx).floor() as i64 - 1).max(0);
        let i1 = (((hi.x - min[0]) / sx).ceil() as i64 + 1).min(nx - 1);
        let j0 = (((lo.y - min[1]) / sy).floor() as i64 - 1).max(0);
        let j1 = (((hi.y - min[1]) / sy).ceil() as i64 + 1).min(ny - 1);
        for j in j0..=j1 {
            for i in i0..=i1 {
                let p = glam::Vec2::new(min[0] + (i as f32 + 0.5) * sx, min[1] + (j as f32 + 0.5) * sy);
                // Counted by the first obstacle that holds it.
                let first = obstacles.iter().position(|q| q.contains(p));
                if first.is_some_and(|k| std::ptr::eq(&obstacles[k], o)) {
                    n += 1.0;
                }
            }
        }
    }
    n
}

fn counts(s: &Scene) -> Counts {
    let dx = s.dx;
    let fluid = s
        .fluid
        .iter()
        .map(|b| match b {
            FluidBlock::Box { min, max, .. } => box_count(*min, *max, dx) - displaced(*min, *max, dx, &s.obstacle),
            FluidBlock::Circle { radius, .. } => circle_count(*radius, dx),
        })
        .sum();
    let support = s.kernel.support_over_h() * s.h_over_dx * dx;
    let dynamic = s.boundary.model.is_dynamic();
    let (mut lo, mut hi) = match (&s.tank, &s.domain) {
        (Some(t), _) => (t.min, t.max),
        (None, Some(d)) => (d.min, d.max),
        (None, None) => ([0.0; 2], [0.0; 2]),
    };
    let mut walls = 0.0;
    let mut walls_min = 0.0;
    if let Some(t) = &s.tank {
        let off = if dynamic { 0.5 * dx } else { (s.boundary.r0_over_dx * dx - 0.5 * dx).max(0.0) };
        for k in 0..2 {
            lo[k] -= off;
            hi[k] += off;
        }
        if dynamic {
            let layers = (support / dx).ceil() as f64;
            let nx = (((t.max[0] - t.min[0]) / dx).round() as f64).max(0.0);
            let ny = (((t.max[1] - t.min[1]) / dx).round() as f64).max(0.0);
            walls = (nx + 2.0 * layers) * (ny + 2.0 * layers) - nx * ny;
            walls_min = walls;
            // Obstacles: at most the lattice under each one's bounding box.
            for o in &s.obstacle {
                let (olo, ohi) = o.bounds();
                walls += (((ohi.x - olo.x) / dx) as f64 + 2.0) * (((ohi.y - olo.y) / dx) as f64 + 2.0);
            }
        } else {
            let spacing = s.boundary.spacing_over_dx * dx;
            for (len, n) in [(hi[0] - lo[0], 2.0), (hi[1] - lo[1], 2.0)] {
                walls += n * (((len / spacing).ceil() as f64).max(1.0) + 1.0);
            }
            walls_min = walls;
        }
    }
    // CellGrid::with_reach(region, support, 2): cells of support / 2 over the region
    // and a support-wide margin.
    let cell = support / 2.0;
    let nx = (((hi[0] - lo[0] + 2.0 * support) / cell).ceil() as f64).max(1.0);
    let ny = (((hi[1] - lo[1] + 2.0 * support) / cell).ceil() as f64).max(1.0);
    Counts { fluid, walls, walls_min, cells: nx * ny }
}

fn finite(name: &str, v: f64) -> Result<(), String> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(format!("{name} = {v} is not finite"))
    }
}

fn positive(name: &str, v: f64) -> Result<(), String> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(format!("{name} = {v} is not a finite number > 0"))
    }
}

fn rect(name: &str, min: [f32; 2], max: [f32; 2]) -> Result<(), String> {
    for k in 0..2 {
        finite(name, min[k] as f64)?;
        finite(name, max[k] as f64)?;
        positive(&format!("{name} extent {k}"), (max[k] - min[k]) as f64)?;
    }
    Ok(())
}

/// An accepted scene must be genuinely valid.
fn check_valid(s: &Scene) -> Result<(), String> {
    positive("dx", s.dx as f64)?;
    positive("h_over_dx", s.h_over_dx as f64)?;
    positive("rest_density", s.rest_density as f64)?;
    finite("gravity.0", s.gravity[0] as f64)?;
    finite("gravity.1", s.gravity[1] as f64)?;
    for (n, v) in [
        ("density.diffusion", s.density.diffusion),
        ("viscosity.alpha", s.viscosity.alpha),
        ("viscosity.beta", s.viscosity.beta),
        ("xsph.eps", s.xsph.eps),
    ] {
        finite(n, v as f64)?;
        if v < 0.0 {
            return Err(format!("{n} = {v} < 0"));
        }
    }
    positive("eos.gamma", s.eos.gamma as f64)?;
    if let Some(c0) = s.eos.c0 {
        positive("eos.c0", c0 as f64)?;
    }
    if let Some(b) = s.eos.b {
        positive("eos.b", b as f64)?;
    }
    if let Some(f) = s.eos.pressure_floor {
        finite("eos.pressure_floor", f as f64)?;
        if f > 0.0 {
            return Err(format!("eos.pressure_floor = {f} > 0"));
        }
    }
    positive("time.courant", s.time.courant as f64)?;
    positive("time.end", s.time.end)?;
    positive("time.output_every", s.time.output_every)?;
    if let Some(dt) = s.time.dt {
        positive("time.dt", dt)?;
    }
    let b = &s.boundary;
    positive("boundary.spacing_over_dx", b.spacing_over_dx as f64)?;
    positive("boundary.r0_over_dx", b.r0_over_dx as f64)?;
    positive("boundary.p1", b.p1 as f64)?;
    finite("boundary.p2", b.p2 as f64)?;
    if b.p2 >= b.p1 || b.p2 < 0.0 {
        return Err(format!("boundary.p2 = {} against p1 = {}", b.p2, b.p1));
    }
    if let Some(d) = b.strength {
        positive("boundary.strength", d as f64)?;
    }
    let band = s.probes.band_depth;
    finite("probes.band_depth", band[0] as f64)?;
    finite("probes.band_depth", band[1] as f64)?;
    if !(0.0 <= band[0] && band[0] < band[1]) {
        return Err(format!("probes.band_depth = {band:?}"));
    }
    if s.name.is_empty() || s.name.contains(['/', '\\']) || s.name.starts_with('.') {
        return Err(format!("name {:?} is no folder name for out/<name>", s.name));
    }
    let region = match (&s.tank, &s.domain) {
        (Some(t), _) => {
            rect("tank", t.min, t.max)?;
            if t.walls.is_empty() {
                return Err("tank.walls is empty".into());
            }
            (t.min, t.max)
        }
        (None, Some(d)) => {
            rect("domain", d.min, d.max)?;
            (d.min, d.max)
        }
        (None, None) => return Err("neither a tank nor a domain".into()),
    };
    if let Some(d) = &s.domain {
        rect("domain", d.min, d.max)?;
    }
    if s.fluid.is_empty() {
        return Err("no fluid".into());
    }
    for (i, block) in s.fluid.iter().enumerate() {
        match block {
            FluidBlock::Box { min, max, .. } => rect(&format!("fluid.{i}"), *min, *max)?,
            FluidBlock::Circle { centre, radius, .. } => {
                finite("centre", centre[0] as f64)?;
                finite("centre", centre[1] as f64)?;
                positive(&format!("fluid.{i}.radius"), *radius as f64)?;
            }
        }
        let (lo, hi) = block.bounds();
        let eps = 1e-4 * s.dx;
        let inside = (0..2).all(|k| lo[k] >= region.0[k] - eps && hi[k] <= region.1[k] + eps);
        if !inside {
            return Err(format!("fluid.{i} {lo:?}..{hi:?} is outside the region {region:?}"));
        }
    }
    for (i, o) in s.obstacle.iter().enumerate() {
        let (lo, hi) = o.bounds();
        rect(&format!("obstacle.{i}"), lo.to_array(), hi.to_array())?;
        if (hi - lo).min_element() < s.dx {
            return Err(format!("obstacle.{i} {lo}..{hi} is under dx = {} across", s.dx));
        }
        let Some(t) = &s.tank else { return Err(format!("obstacle.{i} without a tank")) };
        let eps = 1e-4 * s.dx;
        if !(0..2).all(|k| lo[k] >= t.min[k] - eps && hi[k] <= t.max[k] + eps) {
            return Err(format!("obstacle.{i} {lo}..{hi} is outside the tank"));
        }
        if !s.boundary.model.is_dynamic() {
            return Err(format!("obstacle.{i} with Lennard-Jones walls"));
        }
    }
    let c = counts(s);
    // Invalid only where even the fewest walls the scene can have overflow (an obstacle's
    // walls are known here only as a bound: wave-tank at dx = 0.27 mm holds 18.6 M fluid
    // particles and at most 4.9 M walls, and is valid when its true walls fit).
    if c.fluid + c.walls_min > MAX_PARTICLES as f64 {
        return Err(format!("{} fluid and at least {} wall particles exceed MAX_PARTICLES", c.fluid, c.walls_min));
    }
    if c.cells > MAX_GRID_CELLS as f64 {
        return Err(format!("the solver's grid has {} cells, over MAX_GRID_CELLS", c.cells));
    }
    Ok(())
}

/// Builds the solver of a cheap accepted scene (and sometimes takes a step): no panic,
/// every derived constant and particle finite, allocations within the oracle's counts.
fn check_solver(s: &Scene, tally: &mut Tally, rng: &mut Rng) -> Result<(), String> {
    let c = counts(s);
    if c.fluid + c.walls > 30_000.0 || c.cells > 2e6 {
        return Ok(());
    }
    let built = catch_unwind(AssertUnwindSafe(|| largest_allocation(|| Solver::new(s))));
    let (solver, largest) = built.map_err(|p| format!("PANIC in Solver::new: {}", panic_message(&*p)))?;
    let budget = 64.0 * (c.fluid + c.walls) + 16.0 * c.cells + (1 << 20) as f64;
    if largest as f64 > budget {
        return Err(format!("Solver::new allocated {largest} bytes at once; the oracle expects at most {budget}"));
    }
    let mut solver = match solver {
        Ok(solver) => solver,
        Err(e) => {
            return match e {
                SceneError::Invalid { ref field, ref allowed, .. } if !field.is_empty() && !allowed.is_empty() => Ok(()),
                e => Err(format!("Solver::new refused with an error that names no field: {e}")),
            }
        }
    };
    tally.solvers += 1;
    let p = &solver.params;
    positive("h", p.h as f64)?;
    positive("support", p.support() as f64)?;
    positive("support^2", (p.support() * p.support()) as f64)?;
    positive("eta2", p.eta2 as f64)?;
    positive("c0", p.eos.c0 as f64)?;
    positive("B", p.eos.stiffness_b() as f64)?;
    positive("c0/h", (p.eos.c0 / p.h) as f64)?;
    positive("h/c0 (the acoustic dt)", (p.h / p.eos.c0) as f64)?;
    if let Some(lj) = p.walls {
        positive("LJ strength", lj.strength as f64)?;
        positive("LJ r0", lj.r0 as f64)?;
    }
    if solver.num_fluid() as f64 != c.fluid {
        return Err(format!("the solver made {} fluid particles, the oracle {}", solver.num_fluid(), c.fluid));
    }
    let v = s.sizes();
    if solver.num_fluid() as f64 > v.fluid_particles
        || solver.num_walls() as f64 > v.wall_particles
        || solver.grid().num_cells() as f64 > v.grid_cells
    {
        return Err(format!(
            "the solver made {} fluid, {} wall particles and {} cells; Scene::sizes said {v:?}",
            solver.num_fluid(),
            solver.num_walls(),
            solver.grid().num_cells()
        ));
    }
    if solver.num_walls() as f64 > c.walls {
        return Err(format!("the solver made {} wall particles, the oracle at most {}", solver.num_walls(), c.walls));
    }
    let f = &solver.fluid;
    for i in 0..f.len() {
        if !(f.pos[i].is_finite()
            && f.vel[i].is_finite()
            && f.rho[i].is_finite()
            && f.rho[i] > 0.0
            && f.mass[i].is_finite()
            && f.mass[i] > 0.0)
        {
            return Err(format!(
                "particle {i} starts non-finite or non-positive: pos {} vel {} rho {} mass {}",
                f.pos[i], f.vel[i], f.rho[i], f.mass[i]
            ));
        }
    }
    if c.fluid + c.walls <= 6000.0 && rng.chance(0.25) {
        let stepped =
            catch_unwind(AssertUnwindSafe(|| solver.step(None))).map_err(|p| format!("PANIC in the first step: {}", panic_message(&*p)))?;
        tally.steps += 1;
        match stepped {
            Ok(info) => positive("the first dt", info.dt_secs)?,
            Err(_) => tally.step_errors += 1,
        }
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------
// Mutations of the document.

fn builtin_docs() -> Vec<(&'static str, &'static str, Value)> {
    scene::BUILTIN_SCENES.iter().map(|(name, text)| (*name, *text, Value::Table(toml::from_str(text).expect("built-in parses")))).collect()
}

fn to_text(doc: &Value) -> Option<String> {
    match doc {
        Value::Table(t) => toml::to_string(t).ok(),
        _ => None,
    }
}

fn numeric_paths(doc: &Value) -> Vec<TPath> {
    all_paths(doc).into_iter().filter(|(_, v)| num(v).is_some()).map(|(p, _)| p).collect()
}

fn table_paths(doc: &Value) -> Vec<TPath> {
    let mut out = vec![Vec::new()];
    out.extend(all_paths(doc).into_iter().filter(|(_, v)| v.is_table()).map(|(p, _)| p));
    out
}

fn pair_paths(doc: &Value) -> Vec<TPath> {
    all_paths(doc).into_iter().filter(|(_, v)| pair(Some(v)).is_some()).map(|(p, _)| p).collect()
}

fn string_paths(doc: &Value) -> Vec<TPath> {
    all_paths(doc).into_iter().filter(|(p, v)| v.is_str() && !matches!(last_key(p), Some("name" | "description"))).map(|(p, _)| p).collect()
}

/// One mutation; returns a description, the names a refusal must mention (empty: no
/// requirement) and whether a number went in.
fn mutate(rng: &mut Rng, doc: &mut Value, kind: usize) -> Option<(String, Vec<String>, bool)> {
    match kind {
        // A numeric value becomes negative, zero, NaN, infinite, huge or tiny.
        0 => {
            let path = rng.pick(&numeric_paths(doc)).clone();
            let orig = num(get(doc, &path)?)?;
            let v = extreme_number(rng, orig);
            let what = format!("{} = {v} (was {orig})", dotted(&path));
            set(doc, &path, v);
            Some((what, vec![], true))
        }
        // Any value or table changes type.
        1 => {
            let paths = all_paths(doc);
            let (path, old) = rng.pick(&paths).clone();
            let v = wrong_type(rng);
            // Integers and floats are both numbers to the schema.
            let kind = |v: &Value| if num(v).is_some() { 0 } else { 1 + v.type_str().len() };
            if std::mem::discriminant(&v) == std::mem::discriminant(&old) || (kind(&v) == 0 && kind(&old) == 0) {
                return None;
            }
            let what = format!("{} = {v} (type change)", dotted(&path));
            // Where the schema takes a string (name, description), a string is right.
            let string_ok = matches!(last_key(&path), Some("name" | "description")) && v.is_str();
            let names = if string_ok { vec![] } else { vec![dotted(&path)] };
            set(doc, &path, v);
            Some((what, names, false))
        }
        // A key or array element is deleted.
        2 => {
            let paths = all_paths(doc);
            let (path, _) = rng.pick(&paths).clone();
            delete(doc, &path);
            Some((format!("delete {}", dotted(&path)), vec![], false))
        }
        // An unknown key appears at the top level or inside a table.
        3 => {
            let tables = table_paths(doc);
            let at = rng.pick(&tables).clone();
            let name = rng.pick(UNKNOWN_KEYS).to_string();
            let value = if rng.chance(0.5) { Value::Float(1.0) } else { wrong_type(rng) };
            let Some(Value::Table(t)) = get_mut(doc, &at) else { return None };
            t.insert(name.clone(), value);
            let mut full = at.clone();
            full.push(Seg::Key(name.clone()));
            Some((format!("unknown key {}", dotted(&full)), vec![name], false))
        }
        // A fluid block moves (partly or wholly) outside the tank or domain.
        4 => {
            let (lo, hi) = region_of(doc)?;
            let n = match get(doc, &[key("fluid")])? {
                Value::Array(a) => a.len(),
                _ => return None,
            };
            let i = rng.below(n);
            let size = [hi[0] - lo[0], hi[1] - lo[1]];
            let axis = rng.below(2);
            let sign = if rng.chance(0.5) { 1.0 } else { -1.0 };
            // Past the wall by a visible margin: 1 % of the region up to many regions.
            let shift = sign * size[axis] * rng.log_uniform(-2.0, 3.0, false);
            let base = [key("fluid"), Seg::Index(i)];
            let block = get(doc, &base)?.clone();
            let what;
            if let (Some(bmin), Some(bmax)) = (pair(block.get("min")), pair(block.get("max"))) {
                let (mut nmin, mut nmax) = (bmin, bmax);
                if sign > 0.0 {
                    // The far edge goes past the region's max.
                    nmax[axis] = hi[axis] + shift.abs();
                    nmin[axis] = nmin[axis].min(nmax[axis] - 1e-3 * size[axis]);
                    if rng.chance(0.5) {
                        let w = nmax[axis] - nmin[axis];
                        nmin[axis] += w * rng.unit();
                    }
                } else {
                    nmin[axis] = lo[axis] - shift.abs();
                    nmax[axis] = nmax[axis].max(nmin[axis] + 1e-3 * size[axis]);
                }
                let mut p = base.to_vec();
                p.push(key("min"));
                set(doc, &p, fpair(nmin));
                p.pop();
                p.push(key("max"));
                set(doc, &p, fpair(nmax));
                what = format!("fluid.{i} moved to {nmin:?}..{nmax:?}, region {lo:?}..{hi:?}");
            } else if let (Some(c), Some(r)) = (pair(block.get("centre")), block.get("radius").and_then(num)) {
                let mut p = base.to_vec();
                if rng.chance(0.5) {
                    let mut nc = c;
                    nc[axis] = if sign > 0.0 { hi[axis] + shift.abs() } else { lo[axis] - shift.abs() };
                    p.push(key("centre"));
                    set(doc, &p, fpair(nc));
                    what = format!("fluid.{i} centre moved to {nc:?} (radius {r}), region {lo:?}..{hi:?}");
                } else {
                    let nr = size[0].max(size[1]) * (0.51 + rng.log_uniform(-2.0, 3.0, false));
                    p.push(key("radius"));
                    set(doc, &p, Value::Float(nr));
                    what = format!("fluid.{i} radius {nr} in region {lo:?}..{hi:?}");
                }
            } else {
                return None;
            }
            Some((what, vec![format!("fluid.{i}")], false))
        }
        // Tiny dx: enormous particle counts, or a thin block with many particles.
        5 => {
            let (lo, hi) = region_of(doc)?;
            let size = (hi[0] - lo[0]).max(hi[1] - lo[1]);
            if rng.chance(0.7) {
                let dx = size * rng.log_uniform(-15.0, -2.0, false);
                set(doc, &[key("dx")], Value::Float(dx));
                Some((format!("dx = {dx} in a region {size} m wide"), vec![], true))
            } else {
                // A box far thinner than dx in x but many dx tall in y: nx is rounded up
                // to 1, so the count is not area / dx^2.
                let dx = size * rng.log_uniform(-8.0, -4.0, false);
                let block = [key("fluid"), Seg::Index(0)];
                let t = match get_mut(doc, &block)? {
                    Value::Table(t) => t,
                    _ => return None,
                };
                t.insert("shape".into(), Value::String("box".into()));
                t.remove("centre");
                t.remove("radius");
                t.insert("min".into(), fpair([lo[0], lo[1]]));
                t.insert("max".into(), fpair([lo[0] + dx * 1e-3, hi[1]]));
                if let Some(Value::Table(init)) = t.get_mut("initial") {
                    if init.get("kind").and_then(|k| k.as_str()) == Some("elliptic-drop") {
                        init.insert("kind".into(), Value::String("rest".into()));
                        init.remove("a0");
                    }
                }
                set(doc, &[key("dx")], Value::Float(dx));
                set(doc, &[key("case")], Value::String("custom".into()));
                Some((format!("a box {} m wide and {} m tall at dx = {dx}", dx * 1e-3, hi[1] - lo[1]), vec![], true))
            }
        }
        // An enum-valued string becomes another word (valid or not).
        6 => {
            let paths = string_paths(doc);
            if paths.is_empty() {
                return None;
            }
            let path = rng.pick(&paths).clone();
            let word = rng.pick(ENUM_WORDS).to_string();
            set(doc, &path, Value::String(word.clone()));
            Some((format!("{} = {word:?}", dotted(&path)), vec![], false))
        }
        // A two-number array gets another length.
        7 => {
            let paths = pair_paths(doc);
            let path = rng.pick(&paths).clone();
            let len = *rng.pick(&[0usize, 1, 3, 4]);
            let v = Value::Array((0..len).map(|k| Value::Float(k as f64)).collect());
            set(doc, &path, v);
            Some((format!("{} has {len} numbers", dotted(&path)), vec![dotted(&path)], false))
        }
        // A plausible change (x0.1 to x10): the accepted ones must be genuinely valid.
        8 => {
            let path = rng.pick(&numeric_paths(doc)).clone();
            let orig = num(get(doc, &path)?)?;
            let v = orig * rng.log_uniform(-1.0, 1.0, false);
            set(doc, &path, Value::Float(v));
            Some((format!("{} = {v} (was {orig})", dotted(&path)), vec![], true))
        }
        // The fluid array is emptied or repeated many times.
        9 => {
            let Some(Value::Array(a)) = get_mut(doc, &[key("fluid")]) else { return None };
            if a.is_empty() {
                return None;
            }
            let n = *rng.pick(&[0usize, 2, 5, 50, 500]);
            let first = a[0].clone();
            *a = vec![first; n];
            Some((format!("fluid repeated {n} times"), vec![], false))
        }
        // The tank's walls list is emptied, duplicated or gets a wrong side.
        _ => {
            let Some(Value::Array(w)) = get_mut(doc, &[key("tank"), key("walls")]) else { return None };
            match rng.below(3) {
                0 => w.clear(),
                1 => {
                    let dup = w.clone();
                    w.extend(dup);
                }
                _ => w.push(Value::String("front".into())),
            }
            Some(("tank.walls changed".into(), vec![], false))
        }
    }
}

const MUTATION_KINDS: usize = 11;

fn class_of(kind: usize) -> &'static str {
    [
        "extreme number",
        "wrong type",
        "deleted key",
        "unknown key",
        "fluid outside",
        "tiny dx",
        "enum word",
        "array length",
        "plausible change",
        "fluid array",
        "tank walls",
    ][kind]
}

// ---------------------------------------------------------------------------------------
// Text-level mutations.

const GARBAGE: &[&str] = &[
    "[",
    "]",
    "[[",
    "]]",
    "{",
    "}",
    "=",
    "\"",
    "'",
    "\"\"\"",
    "#",
    ",",
    ".",
    "\n",
    "\r\n",
    "\t",
    " ",
    "\u{0}",
    "\u{7}",
    "é",
    "💧",
    "\u{feff}",
    "nan",
    "inf",
    "-",
    "+",
    "1e",
    "0x",
    "_",
    "true",
    "x",
    "1979-05-27",
    "\\",
    "\\u",
];

fn garbage(rng: &mut Rng, n: usize) -> String {
    (0..n).map(|_| if rng.chance(0.7) { rng.pick(GARBAGE).to_string() } else { char::from(32 + rng.below(95) as u8).to_string() }).collect()
}

fn floor_boundary(s: &str, mut i: usize) -> usize {
    i = i.min(s.len());
    while !s.is_char_boundary(i) {
        i -= 1;
    }
    i
}

fn text_mutation(rng: &mut Rng, text: &str) -> (&'static str, String, String) {
    let lines: Vec<&str> = text.lines().collect();
    match rng.below(10) {
        9 => {
            // Deep nesting at a random line: arrays, inline tables, dotted keys, headers.
            let depth = *rng.pick(&[10usize, 200, 5000, 30_000]);
            let deep = match rng.below(4) {
                0 => format!("dx = {}1{}", "[".repeat(depth), "]".repeat(depth)),
                1 => format!("xsph = {}1{}", "{ a = ".repeat(depth), " }".repeat(depth)),
                2 => format!("{} = 1", vec!["a"; depth].join(".")),
                _ => format!("[{}]", vec!["a"; depth].join(".")),
            };
            let i = rng.below(lines.len() + 1);
            let mut l = lines.clone();
            l.insert(i, &deep);
            ("deep nesting", format!("nesting {depth} deep at line {}", i + 1), l.join("\n"))
        }
        0 => {
            let t = *rng.pick(&["", " ", "\n\n", "# only a comment\n", "\u{feff}", "\t\r\n"]);
            ("empty file", format!("{t:?}"), t.to_string())
        }
        1 => {
            let at = floor_boundary(text, rng.below(text.len() + 1));
            ("truncated", format!("cut at byte {at}"), text[..at].to_string())
        }
        2 => {
            let n = 1 + rng.below(200);
            ("garbage", format!("{n} garbage tokens"), garbage(rng, n))
        }
        3 => {
            let at = floor_boundary(text, rng.below(text.len() + 1));
            let n = 1 + rng.below(6);
            let g = garbage(rng, n);
            ("inserted garbage", format!("{g:?} at byte {at}"), format!("{}{g}{}", &text[..at], &text[at..]))
        }
        4 => {
            let i = rng.below(lines.len());
            let mut l = lines.clone();
            l.remove(i);
            ("deleted line", format!("line {}: {:?}", i + 1, lines[i]), l.join("\n"))
        }
        5 => {
            let i = rng.below(lines.len());
            let mut l = lines.clone();
            l.insert(i, lines[i]);
            ("duplicated line", format!("line {}: {:?}", i + 1, lines[i]), l.join("\n"))
        }
        6 => {
            let (i, j) = (rng.below(lines.len()), rng.below(lines.len()));
            let mut l = lines.clone();
            l.swap(i, j);
            ("swapped lines", format!("lines {} and {}", i + 1, j + 1), l.join("\n"))
        }
        7 => {
            let at = floor_boundary(text, rng.below(text.len()));
            let mut t = text.to_string();
            let len = t[at..].chars().next().map_or(0, char::len_utf8);
            let c = char::from(32 + rng.below(95) as u8);
            t.replace_range(at..at + len, &c.to_string());
            ("flipped byte", format!("byte {at} -> {c:?}"), t)
        }
        _ => {
            // Huge documents of repeated tables and keys.
            let block = "[[fluid]]\nshape = \"box\"\nmin = [0.0, 0.0]\nmax = [1.0, 1.0]\n";
            let n = 1 + rng.below(2000);
            ("repeated tables", format!("{n} extra [[fluid]] blocks"), format!("{text}\n{}", block.repeat(n)))
        }
    }
}

// ---------------------------------------------------------------------------------------
// --set generators.

fn set_value(rng: &mut Rng) -> String {
    const RAW: &[&str] = &[
        "nan",
        "-nan",
        "+nan",
        "inf",
        "-inf",
        "+inf",
        "NaN",
        "Infinity",
        "1e39",
        "1e300",
        "-1e30",
        "1e-45",
        "0",
        "-0",
        "-0.0",
        "-1",
        "9223372036854775807",
        "-9223372036854775808",
        "99999999999999999999",
        "0x10",
        "1_000",
        "1__0",
        "1.",
        ".5",
        "1e",
        "true",
        "false",
        "\"x\"",
        "\"unterminated",
        "'single'",
        "x",
        "",
        " ",
        "[]",
        "[1.0]",
        "[nan, nan]",
        "[1.0, 2.0, 3.0]",
        "[1, \"a\"]",
        "[[",
        "{",
        "{}",
        "{ kind = \"uniform\" }",
        "{ kind = \"uniform\", velocity = [1e30, 0.0] }",
        "{ kind = \"elliptic-drop\", a0 = 1e20 }",
        "{ colour = 1 }",
        "1979-05-27",
        "1979-05-27T07:32:00Z",
        "circle",
        "box",
        "gaussian",
        "dynamic",
        "fixed",
        "leapfrog",
        "linear",
        "summation",
        "hydrostatic",
        "=",
        "a=b",
        "1 # comment",
        "1\nname = \"x\"",
        "\u{0}",
        "💧",
        "[\"left\"]",
        "[\"front\"]",
        "[-1e30, 1e30]",
        "[0.0, 1e-30]",
    ];
    if rng.chance(0.01) {
        // Deeply nested values: toml's parser has a recursion limit; nothing else may recurse.
        let depth = *rng.pick(&[10usize, 1000, 30_000]);
        let (open, close) = if rng.chance(0.5) { ("[", "]") } else { ("{ a = ", " }") };
        return format!("{}1{}", open.repeat(depth), close.repeat(depth));
    }
    match rng.below(4) {
        0 => format!("{}", rng.log_uniform(-40.0, 40.0, true)),
        1 => format!("{}", rng.log_uniform(-3.0, 3.0, false)),
        2 => format!("[{}, {}]", rng.log_uniform(-2.0, 2.5, true), rng.log_uniform(-2.0, 2.5, true)),
        _ => rng.pick(RAW).to_string(),
    }
}

fn set_key(rng: &mut Rng, doc: &Value) -> (String, bool) {
    let paths = all_paths(doc);
    match rng.below(10) {
        0..=5 => (dotted(&rng.pick(&paths).0), true),
        6 => {
            let tables = table_paths(doc);
            let at: &TPath = rng.pick(&tables);
            let mut p = dotted(at);
            if !p.is_empty() {
                p.push('.');
            }
            p.push_str(rng.pick::<&str>(&["colour", "dxx", "alph", "fluids", "minimum", "kind_", "ü"]));
            (p, false)
        }
        7 => (
            rng.pick(&[
                "fluid.7.min",
                "fluid.x.min",
                "fluid.-1.min",
                "fluid.99999999999999999999.max",
                "dx.0",
                "gravity.2",
                "gravity.-1",
                "gravity.0.x",
                "tank.walls.9",
                "a..b",
                "viscosity..alpha",
                ".dx",
                "dx.",
                " dx ",
                "",
                "fluid.0.initial.velocity.0",
                "fluid.0.initial.a0",
                "time.dt",
                "eos.b",
                "eos.c0",
                "eos.pressure_floor",
                "boundary.strength",
                "domain.min",
                "tank.min",
                "\"dx\"",
                "DX",
            ])
            .to_string(),
            false,
        ),
        8 if rng.chance(0.1) => {
            // Deep keys: nested tables must not overflow the stack when written back.
            let depth = *rng.pick(&[6usize, 9, 100, 10_000, 100_000]);
            (vec!["a"; depth].join("."), false)
        }
        _ => {
            let tables = table_paths(doc);
            let at: &TPath = rng.pick(&tables);
            (dotted(at), true)
        }
    }
}

// ---------------------------------------------------------------------------------------
// The tests.

#[test]
fn the_oracle_agrees_with_the_solver_on_the_builtin_scenes() {
    for (name, _) in scene::BUILTIN_SCENES {
        let s = scene::load(name, &[]).expect("built-in loads");
        check_valid(&s).unwrap_or_else(|e| panic!("{name}: {e}"));
        let c = counts(&s);
        let solver = Solver::new(&s).expect("built-in builds");
        assert_eq!(solver.num_fluid() as f64, c.fluid, "{name}: fluid count");
        assert!(solver.num_walls() as f64 <= c.walls, "{name}: {} walls, oracle {}", solver.num_walls(), c.walls);
        assert_eq!(solver.grid().num_cells() as f64, c.cells, "{name}: grid cells");
    }
}

#[test]
fn mutated_builtin_scenes_are_refused_by_name_or_genuinely_valid() {
    let mut rng = Rng::new(seed());
    let mut tally = Tally::default();
    let per_scene = scaled(3000);
    for (name, _, doc) in builtin_docs() {
        for i in 0..per_scene {
            let mut d = doc.clone();
            // Mostly one mutation (so the message can be checked against it), else 2-5.
            let single = rng.chance(0.7);
            let n = if single { 1 } else { 2 + rng.below(4) };
            let mut whats = Vec::new();
            let mut names = Vec::new();
            let mut numeric = false;
            let mut class = "combined";
            for _ in 0..n {
                let kind = rng.below(MUTATION_KINDS);
                if let Some((what, must, is_num)) = mutate(&mut rng, &mut d, kind) {
                    whats.push(what);
                    names = must;
                    numeric = is_num;
                    if single {
                        class = class_of(kind);
                    }
                }
            }
            if whats.is_empty() {
                continue;
            }
            let Some(text) = to_text(&d) else { continue };
            let mut case = Case::new(class, format!("{name} #{i}: {}", whats.join("; ")), Input::Text(text));
            case.well_formed = true;
            if single {
                case.must_name = names;
                case.numeric = numeric;
            }
            run_case(&case, &mut tally, &mut rng);
        }
    }
    tally.finish("mutated scenes");
}

#[test]
fn damaged_scene_text_never_panics_and_errors_have_a_line() {
    let mut rng = Rng::new(seed() ^ 0x7E57);
    let mut tally = Tally::default();
    let per_scene = scaled(2000);
    for (name, text, _) in builtin_docs() {
        for i in 0..per_scene {
            let (class, what, mutated) = text_mutation(&mut rng, text);
            let case = Case::new(class, format!("{name} #{i}: {what}"), Input::Text(mutated));
            run_case(&case, &mut tally, &mut rng);
        }
    }
    tally.finish("damaged text");
}

#[test]
fn random_set_overrides_are_refused_by_name_or_genuinely_valid() {
    let mut rng = Rng::new(seed() ^ 0x5E7);
    let mut tally = Tally::default();
    let per_scene = scaled(3000);
    for (name, _, doc) in builtin_docs() {
        for i in 0..per_scene {
            let n = 1 + rng.below(3);
            let mut sets = Vec::new();
            let mut unknown = None;
            for _ in 0..n {
                let (k, known) = set_key(&mut rng, &doc);
                let assignment = match rng.below(20) {
                    0 => k.clone(),
                    1 => format!("={}", set_value(&mut rng)),
                    _ => {
                        if !known && n == 1 {
                            unknown = Some(k.clone());
                        }
                        format!("{k}={}", set_value(&mut rng))
                    }
                };
                sets.push(assignment);
            }
            let base = scene::BUILTIN_SCENES.iter().find(|(b, _)| *b == name).expect("built-in").0;
            let mut case = Case::new("--set", format!("{name} #{i}"), Input::Set { base, sets });
            // A single assignment to a key the scene does not have must be refused by name.
            if let Some(k) = unknown.filter(|k| !k.trim().is_empty() && !schema_key(k.rsplit('.').next().unwrap_or(k).trim())) {
                case.must_name = vec![k.trim().to_string()];
            }
            run_case(&case, &mut tally, &mut rng);
        }
    }
    tally.finish("--set");
}

#[test]
fn enormous_scenes_are_refused_before_allocating() {
    let cases: &[(&str, &[&str])] = &[
        ("dam-break", &["dx=1e-6"]),
        ("dam-break", &["dx=1e-30"]),
        ("dam-break", &["dx=1e-45"]),
        ("drop", &["dx=1e-7"]),
        ("drop", &["dx=1e-4", "domain.min=[-1e6, -1e6]", "domain.max=[1e6, 1e6]"]),
        ("hydrostatic", &["dx=1e-9", "fluid.0.max=[1e-12, 4.0]"]),
        ("dam-break", &["dx=1e-5", "fluid.0.max=[1e-9, 40.0]"]),
        ("dam-break", &["tank.max=[1e9, 1e9]"]),
        ("dam-break", &["tank.max=[3e38, 3e38]"]),
        ("hydrostatic", &["dx=0.004", "tank.max=[2.0, 5e6]", "fluid.0.max=[1e-7, 4.0]"]),
    ];
    for (base, sets) in cases {
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        let (r, largest) = largest_allocation(|| catch_unwind(AssertUnwindSafe(|| scene::load(base, &sets))));
        let r = r.unwrap_or_else(|p| panic!("{base} {sets:?} panicked: {}", panic_message(&*p)));
        assert!(largest <= LOAD_ALLOCATION_LIMIT, "{base} {sets:?}: {largest} bytes allocated at once while loading");
        match r {
            Ok(s) => {
                // Accepted only if genuinely within the limits (then it is not enormous).
                check_valid(&s).unwrap_or_else(|e| panic!("{base} {sets:?} was accepted: {e}"));
                let c = counts(&s);
                panic!("{base} {sets:?} was accepted with {} particles and {} cells", c.fluid + c.walls, c.cells);
            }
            Err(e) => {
                let m = e.to_string();
                assert!(
                    m.contains("limit") || m.contains("at least") || m.contains("at most") || m.contains("within"),
                    "{base} {sets:?}: `{m}` gives no limit"
                );
            }
        }
    }
}

#[test]
fn scene_files_on_disk_go_through_load_like_their_text() {
    // `load` reads the file and hands the text to `from_toml`: the same result either way,
    // and bytes that are not UTF-8 are an I/O error that names the file.
    let dir = tempfile::tempdir().expect("temp dir");
    let mut rng = Rng::new(seed() ^ 0xF11E);
    let docs = builtin_docs();
    for i in 0..scaled(200) {
        let (_, text, _) = &docs[i % docs.len()];
        let (class, what, mutated) = text_mutation(&mut rng, text);
        let path = dir.path().join(format!("case{i}.toml"));
        std::fs::write(&path, &mutated).expect("write");
        let path = path.to_str().expect("utf-8 path").to_string();
        let from_file = catch_unwind(|| scene::load(&path, &[])).unwrap_or_else(|p| panic!("[{class}] {what}: {}", panic_message(&*p)));
        let from_text = scene::from_toml(&path, &mutated, &[]);
        match (&from_file, &from_text) {
            (Ok(a), Ok(b)) => assert_eq!(a, b, "[{class}] {what}"),
            (Err(a), Err(b)) => assert_eq!(a.to_string(), b.to_string(), "[{class}] {what}"),
            _ => panic!("[{class}] {what}: the file gave {from_file:?}, its text {from_text:?}"),
        }
    }
    for bytes in [&b"name = \"\xff\xfe\"\n"[..], b"\xc3", b"dx = 0.1\n\x80\x81"] {
        let path = dir.path().join("latin1.toml");
        std::fs::write(&path, bytes).expect("write");
        match scene::load(path.to_str().expect("utf-8 path"), &[]) {
            Err(e @ SceneError::Io { .. }) => {
                let m = e.to_string();
                assert!(m.contains("latin1.toml") && m.contains("UTF-8"), "{m}");
            }
            r => panic!("{bytes:?}: {r:?}"),
        }
    }
    // A missing file is named as one (it was called an unknown scene).
    let missing = dir.path().join("missing.toml");
    match scene::load(missing.to_str().expect("utf-8 path"), &[]) {
        Err(e @ SceneError::Io { .. }) => assert!(e.to_string().contains("missing.toml") && e.to_string().contains("no such file"), "{e}"),
        r => panic!("missing.toml: {r:?}"),
    }
}
