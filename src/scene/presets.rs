//! Presets: named speed/accuracy settings of the built-in scenes, chosen from the
//! measured sweeps (docs/sweeps.md; each preset is a point on or next to that scene's
//! Pareto front of error against wall time). A preset is a list of `--set` overrides
//! applied before the user's own, so `--set` still wins.

use super::SceneError;

/// One preset of one scene, with what it was measured to cost and achieve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Preset {
    pub name: &'static str,
    /// `--set` overrides, applied before the user's.
    pub sets: &'static [&'static str],
    /// Measured cost (docs/sweeps.md; wall seconds on the shared 2-core machine, so read
    /// them as ratios).
    pub cost: &'static str,
    /// Measured error against the scene's reference.
    pub error: &'static str,
}

/// The speed/accuracy preset names, fastest first (a tank scene and the drop also have
/// `seed`, the seed thesis's method).
pub const PRESET_NAMES: [&str; 3] = ["fast", "balanced", "accurate"];

/// The seed thesis's method for a tank scene (docs/physics.md): Monaghan's repulsive walls,
/// no density diffusion, alpha = 0.1, eq 25 at the particles' own velocity v: the scenes
/// without the pressure treatments that are their defaults (docs/pressure.md); then any
/// `extra` settings.
macro_rules! seed_method {
    ($($extra:literal),*) => {
        &[
            "boundary.model=lennard-jones",
            "boundary.viscosity_factor=1",
            "density.diffusion=0",
            "density.diffusion_kind=molteni",
            "viscosity.alpha=0.1",
            "riemann.enabled=false",
            "density.transport_velocity=false",
            $($extra),*
        ]
    };
}

/// [`seed_method`] on the scene's own XSPH.
const SEED: &[&str] = seed_method!();

/// [`seed_method`] with the seed's XSPH (eq 40, eps = 0.5), for the scenes that run without it.
const SEED_XSPH: &[&str] = seed_method!("xsph.eps=0.5");

/// The built-in scenes' presets (docs/sweeps.md: the drop to 3.8 ms, the hydrostatic
/// column pre-pressurised for 1 s, the dam break to 3 s; docs/pressure.md, "The Lobovsky
/// dam break": the Lobovsky dam break to t sqrt(g/H) = 7).
pub const PRESETS: &[(&str, &[Preset])] = &[
    (
        "drop",
        &[
            Preset {
                name: "fast",
                sets: &["dx=0.05", "time.courant=0.4"],
                cost: "1257 particles, 0.08 s to 3.8 ms",
                error: "semi-major axis 0.028 % at 3.8 ms; centre pressure rms 6.8 %, pressure noise 1.3 % of p_c(0)",
            },
            Preset {
                name: "balanced",
                sets: &["dx=0.025", "time.courant=0.4"],
                cost: "5027 particles, 0.5 s to 3.8 ms",
                error: "semi-major axis 0.038 % at 3.8 ms, no better than fast (two errors cross near dx = 0.05); centre pressure rms 5.3 %, pressure noise 0.5 % of p_c(0)",
            },
            Preset {
                name: "accurate",
                // The Gaussian: at this dx Wendland C2's b is past the crossing (0.056 %).
                sets: &["dx=0.0125", "kernel=gaussian"],
                cost: "20107 particles, 35 s to 3.8 ms",
                error: "semi-major axis 0.005 % at 3.8 ms, area 0.04 %, centre pressure rms 3.0 %, pressure noise 0.16 % of p_c(0)",
            },
            Preset {
                name: "seed",
                sets: &["riemann.enabled=false", "viscosity.alpha=0.1", "density.diffusion=0"],
                cost: "5027 particles, as the scene",
                error: "the method before the Riemann solver (alpha = 0.1): semi-major axis 0.015 % at 3.8 ms, 1 % by t = 23 ms; pressure noise 18 % of p_c(0), suction to -97 % of p_c(0) inside the drop",
            },
        ],
    ),
    (
        "hydrostatic",
        &[
            Preset {
                name: "fast",
                sets: &["dx=0.16", "time.courant=0.4"],
                cost: "325 particles, 0.4 s to t = 4 s",
                error: "band pressure level 0.16 % (pre-pressurised)",
            },
            Preset {
                name: "balanced",
                sets: &["dx=0.08", "time.courant=0.4"],
                cost: "1250 particles, 1.3 s to t = 4 s",
                error: "band pressure level 0.068 % (pre-pressurised)",
            },
            Preset {
                name: "accurate",
                sets: &["dx=0.04"],
                cost: "5000 particles, 16 s to t = 4 s",
                error: "band pressure level 0.016 % (the scene's dx)",
            },
            Preset {
                name: "seed",
                sets: &[
                    "boundary.model=dynamic",
                    "density.diffusion=0",
                    "density.diffusion_kind=molteni",
                    "viscosity.alpha=0.1",
                    "density.transport_velocity=false",
                ],
                cost: "5000 particles, as the scene",
                error: "the column before the pressure treatments: swings 15 % of rho0 g depth at t = 8-10 s (today's 0.04 %)",
            },
        ],
    ),
    (
        "dam-break",
        &[
            Preset {
                name: "fast",
                sets: &["dx=1.0", "time.courant=0.4"],
                cost: "800 particles, 0.7 s to t = 3 s",
                error: "front rms 0.177 (Z) against Martin & Moyce; pressure noise 0.018 rho g H, suction to -0.11 rho g H",
            },
            Preset {
                name: "balanced",
                sets: &["dx=0.5", "time.courant=0.4"],
                cost: "3200 particles, 2.6 s to t = 3 s (two threads)",
                error: "front rms 0.246 (Z) against Martin & Moyce; pressure noise 0.0078 rho g H, suction to -0.062 rho g H",
            },
            Preset {
                name: "accurate",
                sets: &["dx=0.25", "time.courant=0.4"],
                cost: "12800 particles, 19 s to t = 3 s (two threads)",
                error: "front rms 0.281 (Z) against Martin & Moyce (the front leads it more as dx falls); pressure noise 0.0037 rho g H, suction to -0.076 rho g H",
            },
            Preset {
                name: "seed",
                sets: SEED_XSPH,
                cost: "3200 particles, 8 s to t = 3 s (one thread)",
                error: "front rms 0.276 (Z); suction to -1.97 rho g H inside the water, pressure noise 0.21 rho g H",
            },
        ],
    ),
    (
        "dam-break-square",
        &[
            Preset {
                name: "fast",
                sets: &["dx=1.0", "time.courant=0.4"],
                cost: "400 particles, 0.24 s to tau = 3.36",
                error: "residual column 3.3 % off Martin & Moyce on average (tau = 0.56-3.06); front rms 0.059 (Z); noise 0.11 rho g H",
            },
            Preset {
                name: "balanced",
                sets: &["dx=0.5", "time.courant=0.4"],
                cost: "1600 particles, 0.84 s to tau = 3.36",
                error: "residual column 1.9 %; front rms 0.250 (Z); noise 0.062 rho g H",
            },
            Preset {
                name: "accurate",
                sets: &["dx=0.25", "time.courant=0.4"],
                cost: "6400 particles, 6 s to tau = 3.36",
                error: "residual column 3.2 %, front rms 0.340 (Z): no closer to the experiment than fast (the front leads it more as dx falls); noise 0.031 rho g H",
            },
            Preset {
                name: "seed",
                sets: SEED,
                cost: "1600 particles, 1.8 s to tau = 3.36 (two threads)",
                error: "residual column 8.8 % (the repulsive walls hold it up: 22 % at tau = 3.06); front rms 0.337 (Z); suction to -11.6 rho g H, noise 0.36 rho g H",
            },
        ],
    ),
    (
        "dam-break-lobovsky",
        &[
            Preset {
                name: "fast",
                sets: &["dx=0.01"],
                cost: "1800 particles, 7 s to t sqrt(g/H) = 7 (one thread)",
                error: "wall-pressure plateaus P1 +10 %, P3 -0.1 %, P4 -38 %; P1 onset +10 % (Lobovsky 2014)",
            },
            Preset {
                name: "balanced",
                sets: &["dx=0.005"],
                cost: "7200 particles, 47 s to t sqrt(g/H) = 7 (one thread)",
                error: "wall-pressure plateaus P1 +6 %, P3 -5 %, P4 -32 %; P1 onset +7 % (Lobovsky 2014)",
            },
            Preset {
                name: "accurate",
                // docs/pressure.md, "Every target at one resolution: `--preset accurate`":
                // half the scene's dx, a tenth of its artificial viscosity with the walls'
                // full share, and the Riemann solver's limiter the paper's way round (on
                // approaching pairs).
                sets: &["dx=0.0025", "viscosity.alpha=0.01", "boundary.viscosity_factor=1", "riemann.dissipation=approaching"],
                cost: "28800 particles, 133 s to t sqrt(g/H) = 7 (two threads)",
                error: "wall-pressure plateaus P1 +7.8 %, P3 -6.1 %, P4 -9.4 %; P1 onset +1.2 % (Lobovsky 2014): every plateau within 10 % and the onset within 3 %",
            },
            Preset {
                name: "seed",
                sets: SEED,
                cost: "7200 particles, 19 s to t sqrt(g/H) = 7 (two threads)",
                error: "the method before the pressure treatments: plateaus P1 +90 %, P3 +4 %, P4 -93 %; P1 onset +3 %; noise 0.26 rho g H, suction to -10 rho g H",
            },
        ],
    ),
];

/// The preset `name` of the built-in scene `scene`.
pub fn preset(scene: &str, name: &str) -> Result<&'static Preset, SceneError> {
    let Some((_, presets)) = PRESETS.iter().find(|(s, _)| *s == scene) else {
        let scenes: Vec<&str> = PRESETS.iter().map(|(s, _)| *s).collect();
        return Err(SceneError::Invalid {
            field: "--preset".into(),
            value: name.into(),
            allowed: format!("presets exist for the built-in scenes {scenes:?}, not `{scene}` (use --set)"),
        });
    };
    presets.iter().find(|p| p.name == name).ok_or_else(|| SceneError::Invalid {
        field: "--preset".into(),
        value: name.into(),
        allowed: format!("one of {:?} for `{scene}`", presets.iter().map(|p| p.name).collect::<Vec<_>>()),
    })
}

/// The overrides to load `scene` with: the preset's (if any), then `sets`.
pub fn with_preset(scene: &str, name: Option<&str>, sets: &[String]) -> Result<Vec<String>, SceneError> {
    let mut all: Vec<String> = match name {
        Some(n) => preset(scene, n)?.sets.iter().map(|s| s.to_string()).collect(),
        None => Vec::new(),
    };
    all.extend(sets.iter().cloned());
    Ok(all)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_preset_loads_and_orders_by_cost() {
        for (scene, presets) in PRESETS {
            for p in presets.iter() {
                let sets = with_preset(scene, Some(p.name), &[]).unwrap();
                crate::scene::load(scene, &sets).unwrap_or_else(|e| panic!("{scene} {}: {e}", p.name));
            }
            let counts: Vec<f64> = presets
                .iter()
                .filter(|p| PRESET_NAMES.contains(&p.name))
                .map(|p| {
                    let sets = with_preset(scene, Some(p.name), &[]).unwrap();
                    let s = crate::scene::load(scene, &sets).unwrap_or_else(|e| panic!("{scene} {}: {e}", p.name));
                    1.0 / (s.dx as f64 * s.dx as f64)
                })
                .collect();
            assert!(counts.windows(2).all(|w| w[0] < w[1]), "{scene}: presets not ordered fast to accurate");
        }
    }

    #[test]
    fn unknown_presets_and_scenes_are_named() {
        let e = preset("drop", "ultra").unwrap_err().to_string();
        assert!(e.contains("--preset") && e.contains("balanced"), "{e}");
        let e = preset("my-scene.toml", "fast").unwrap_err().to_string();
        assert!(e.contains("built-in"), "{e}");
        // The user's --set wins over the preset's.
        let sets = with_preset("drop", Some("fast"), &["dx=0.1".into()]).unwrap();
        assert_eq!(crate::scene::load("drop", &sets).unwrap().dx, 0.1);
    }
}
