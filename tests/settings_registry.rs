//! The settings registry (`scene::settings`) against the schema and validation: every
//! key a built-in scene or preset shows is registered, every registered range is the one
//! validation refuses outside of, every choice is one the schema takes.

use sphlab::scene::settings::{self, Allowed, SETTINGS};
use sphlab::scene::{self, presets::PRESETS, SceneError, BUILTIN_SCENES};

/// The dotted keys of a scene as `sphlab show` writes them, the arrays of tables left out.
fn flat_keys(table: &toml::Table, prefix: &str, out: &mut Vec<String>) {
    for (k, v) in table {
        let key = format!("{prefix}{k}");
        match v {
            toml::Value::Table(t) => flat_keys(t, &format!("{key}."), out),
            toml::Value::Array(a) if a.first().is_some_and(|e| e.is_table()) => {}
            _ => out.push(key),
        }
    }
}

fn shown_keys(scene: &scene::Scene) -> Vec<String> {
    let mut keys = Vec::new();
    flat_keys(&toml::Table::try_from(scene).unwrap(), "", &mut keys);
    keys.retain(|k| k != "name" && k != "description");
    keys
}

#[test]
fn every_key_a_built_in_scene_shows_is_registered() {
    let mut scenes = Vec::new();
    for (name, _) in BUILTIN_SCENES {
        scenes.push((name.to_string(), scene::load(name, &[]).unwrap()));
    }
    for (name, presets) in PRESETS {
        for p in presets.iter() {
            let sets: Vec<String> = p.sets.iter().map(|s| s.to_string()).collect();
            scenes.push((format!("{name} --preset {}", p.name), scene::load(name, &sets).unwrap()));
        }
    }
    // The optional keys a built-in scene may not show.
    let optional = ["eos.c0=300.0", "time.mode=fixed", "time.dt=1e-4", "eos.pressure_floor=0.0"];
    let sets: Vec<String> = optional.iter().map(|s| s.to_string()).collect();
    scenes.push(("dam-break with the optional keys".into(), scene::load("dam-break", &sets).unwrap()));
    scenes.push((
        "seed walls".into(),
        scene::load("hydrostatic", &["boundary.model=lennard-jones".into(), "boundary.strength=5.0".into()]).unwrap(),
    ));
    for (what, s) in &scenes {
        for key in shown_keys(s) {
            assert!(settings::get(&key).is_some(), "`{key}` of {what} is not in the settings registry");
        }
    }
}

/// `key=value` on `scene`: the error, if any.
fn set(scene: &str, key: &str, value: &str) -> Result<scene::Scene, SceneError> {
    scene::load(scene, &[format!("{key}={value}")])
}

/// A built-in scene whose file shows `key` (so that setting it alone makes sense).
fn scene_with(key: &str) -> &'static str {
    let section = key.split('.').next().unwrap();
    ["hydrostatic", "drop", "dam-break"]
        .into_iter()
        .find(|name| {
            let s = scene::load(name, &[]).unwrap();
            let t = toml::Table::try_from(&s).unwrap();
            t.contains_key(section) || !key.contains('.')
        })
        .unwrap_or("hydrostatic")
}

fn refused_naming(result: Result<scene::Scene, SceneError>, key: &str, value: &str) {
    match result {
        Err(SceneError::Invalid { field, .. }) => assert_eq!(field, key, "{key} = {value} refused, but naming {field}"),
        Err(e) => panic!("{key} = {value}: refused as {e}, not as an invalid {key}"),
        Ok(_) => panic!("{key} = {value} accepted, outside the registry's range"),
    }
}

#[test]
fn validation_refuses_just_outside_every_registered_range() {
    for s in SETTINGS {
        let scene = scene_with(s.key);
        let outside: Vec<String> = match s.allowed {
            Allowed::Range(lo, hi) => {
                let step = |x: f64| x.abs().max(1.0) * 0.5;
                vec![format!("{:e}", lo - step(lo)), if hi.is_finite() { format!("{:e}", hi + step(hi)) } else { "inf".into() }]
            }
            Allowed::Positive(hi) => {
                let mut v = vec!["0.0".to_string(), "-1.0".to_string()];
                if hi.is_finite() {
                    v.push(format!("{:e}", hi * 2.0));
                }
                v
            }
            Allowed::Pair(limit) => vec![format!("[{:e}, 0.0]", limit * 2.0), "[0.0, nan]".into()],
            _ => continue,
        };
        for value in outside {
            // A pair's corner and a region need the other corner given; the refusal must
            // still name this key.
            refused_naming(set(scene, s.key, &value), s.key, &value);
        }
    }
}

#[test]
fn a_value_inside_a_registered_range_is_taken() {
    // Well inside, where no other rule of the scene binds: the registry's range is the
    // one validation uses, not a copy of it that drifted.
    for (key, value) in [
        ("viscosity.alpha", 99.0),
        ("xsph.eps", 0.99),
        ("time.courant", 1.99),
        ("riemann.limiter", 9.99),
        ("tensile.epsilon_positive", 0.99),
        ("boundary.viscosity_factor", 9.99),
        ("eos.gamma", 9.99),
        ("density.diffusion", 0.99),
    ] {
        let (lo, hi) = settings::range(key);
        assert!((lo..=hi).contains(&value), "{key}: {value} outside [{lo}, {hi}]");
        set("hydrostatic", key, &value.to_string()).unwrap_or_else(|e| panic!("{key} = {value}: {e}"));
    }
}

#[test]
fn every_registered_choice_is_one_the_schema_takes() {
    for s in SETTINGS {
        let (choices, list) = match s.allowed {
            Allowed::Choices(c) => (c, false),
            Allowed::ListOf(c) => (c, true),
            Allowed::Bool => (&["true", "false"][..], false),
            _ => continue,
        };
        let scene = scene_with(s.key);
        for c in choices {
            let value = match (list, s.allowed) {
                (true, _) => format!("[\"{c}\"]"),
                (false, Allowed::Bool) => c.to_string(),
                _ => format!("\"{c}\""),
            };
            // Another rule of the scene may refuse the combination; the schema must not.
            if let Err(SceneError::Parse { message, .. } | SceneError::BadOverride { message, .. }) = set(scene, s.key, &value) {
                panic!("{} = {value}: the schema refuses a registered choice: {message}", s.key);
            }
        }
        if !matches!(s.allowed, Allowed::Bool) {
            let bogus = if list { "[\"sideways\"]" } else { "\"sideways\"" };
            match set(scene, s.key, bogus) {
                Err(SceneError::Parse { message, .. } | SceneError::BadOverride { message, .. }) => {
                    assert!(message.contains(s.key), "{}: {message}", s.key);
                    for c in choices {
                        assert!(message.contains(&format!("`{c}`")), "{}: the error lists the choices: {message}", s.key);
                    }
                }
                other => panic!("{} = {bogus}: {other:?}", s.key),
            }
        }
    }
}

#[test]
fn an_unknown_key_suggests_the_nearest_registered_one() {
    let e = set("dam-break", "gravty", "[0.0, -9.81]").unwrap_err().to_string();
    assert!(e.contains("did you mean `gravity`?"), "{e}");
    let e = set("dam-break", "viscosity.alfa", "0.1").unwrap_err().to_string();
    assert!(e.contains("did you mean `viscosity.alpha`?"), "{e}");
    let e = set("dam-break", "wobble", "1").unwrap_err().to_string();
    assert!(!e.contains("did you mean"), "nothing is near `wobble`: {e}");
}

#[test]
fn the_scene_file_doc_lists_every_registered_setting() {
    // docs/scene-files.md writes each table's keys as `leaf = default  # ...` lines, an
    // optional key without a default commented out (`# c0 = 280.0`).
    let doc = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/docs/scene-files.md")).unwrap();
    for s in SETTINGS {
        let leaf = s.key.rsplit('.').next().unwrap();
        let listed = doc
            .lines()
            .any(|l| l.trim_start().trim_start_matches("# ").strip_prefix(leaf).is_some_and(|rest| rest.trim_start().starts_with('=')));
        assert!(listed, "docs/scene-files.md does not list `{}`", s.key);
    }
}
