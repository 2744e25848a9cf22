//! Solver parameters resolved from a scene: derived constants (h, c0, B, D) computed
//! once, so the passes read plain numbers.

use super::eos::Eos;
use super::kernel::KernelKind;
use crate::scene::{BoundaryModel, DensityMode, Integrator, Scene, SceneError, Side, TimeStepMode};
use glam::Vec2;

/// Monaghan's repulsive boundary force (eq 41): f = D ((r0/r)^p1 - (r0/r)^p2) r_vec / r^2
/// per unit mass for r < r0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LennardJones {
    /// D, m^2/s^2.
    pub strength: f32,
    /// r0, m.
    pub r0: f32,
    pub p1: f32,
    pub p2: f32,
}

#[derive(Debug, Clone, PartialEq)]
pub struct SimParams {
    /// Initial particle spacing, m.
    pub dx: f32,
    /// Smoothing length, m.
    pub h: f32,
    pub kernel: KernelKind,
    pub rest_density: f32,
    /// None when the scene has no gravity: the pass adds nothing and is skipped.
    pub gravity: Option<Vec2>,
    pub density_mode: DensityMode,
    /// delta-SPH coefficient; 0 = off.
    pub density_diffusion: f32,
    pub eos: Eos,
    pub alpha: f32,
    pub beta: f32,
    /// eta^2 = 0.01 h^2, m^2 (keeps mu_ab finite at r -> 0).
    pub eta2: f32,
    /// XSPH epsilon; 0 = the pass is skipped.
    pub xsph_eps: f32,
    /// Particle shifting (`shifting.rs`); None = off (`shifting.coefficient = 0`).
    pub shifting: Option<super::shifting::ShiftParams>,
    /// Monaghan's artificial pressure (`tensile.rs`); None = off (`tensile.epsilon = 0`).
    pub tensile: Option<super::tensile::Tensile>,
    /// Zhang, Hu & Adams' Riemann-solver pressure (`riemann.rs`); None = off.
    pub riemann: Option<super::riemann::Riemann>,
    pub time_step: TimeStepMode,
    pub fixed_dt: Option<f64>,
    pub courant: f32,
    pub integrator: Integrator,
    /// Repulsive (eq 41) walls; None when the scene has none or uses another model.
    pub walls: Option<LennardJones>,
    /// The scene's walls are dynamic boundary particles.
    pub dynamic_walls: bool,
    /// mDBC (English et al. 2022, `boundary.model = "mdbc"`): the tank's inner faces
    /// (min, max), m, about which the wall particles' ghost nodes are mirrored. None:
    /// plain dynamic walls (eq 25) or none.
    pub mdbc: Option<(Vec2, Vec2)>,
    /// The factor on alpha and beta for fluid-wall pairs of dynamic walls.
    pub wall_viscosity_factor: f32,
    /// `density.transport_velocity`: may the continuity equation read v + dv
    /// (`sim::transport_continuity` decides whether it does).
    pub transport_velocity: bool,
    /// `density.free_surface`: summation mode floors the sum at rho0 (SPHinXsys's
    /// free-surface summation, eq 8a of docs/physics.md).
    pub free_surface_summation: bool,
    /// 1 / (dx^2 sum_lattice W) with the free-surface summation (eq 8a), else 1: the
    /// sum over the initial square lattice reads rho0 exactly (Wendland C2 at h = 1.5 dx
    /// sums 0.5 % high, 5 MPa at the drop's c0 = 1000 m/s).
    pub summation_scale: f32,
    /// Which density diffusion term `density_diffusion` scales.
    pub diffusion_kind: crate::scene::DiffusionKind,
    /// The blow-up guard's bound on max |rho / rho0 - 1| (compression only in
    /// summation mode).
    pub max_density_error: f32,
    /// A fluid particle outside [min, max] has escaped, m.
    pub region_min: Vec2,
    pub region_max: Vec2,
    /// The app's push/pull tool while it is held (None: no such force; never from a
    /// scene file).
    pub pointer: Option<super::pointer::PointerForce>,
}

impl SimParams {
    pub fn from_scene(scene: &Scene) -> Result<Self, SceneError> {
        let dx = scene.dx;
        let h = scene.h_over_dx * dx;
        let v_max = scene.expected_max_speed();
        let gamma = scene.eos.gamma;
        let c0 = Self::sound_speed(scene, v_max)?;
        let eos = Eos {
            kind: scene.eos.kind,
            rest_density: scene.rest_density,
            c0,
            gamma,
            floor: scene.eos.pressure_floor.unwrap_or(Eos::NO_FLOOR),
        };
        let g = Vec2::from(scene.gravity);
        let r0 = scene.boundary.r0_over_dx * dx;
        let dynamic_walls = scene.tank.is_some() && scene.boundary.model.is_dynamic();
        let walls = scene.tank.as_ref().filter(|_| !dynamic_walls).map(|_| Self::lennard_jones(scene, v_max, r0));
        let (region_min, region_max) = Self::region(scene, dx, r0, dynamic_walls);
        Ok(Self {
            dx,
            h,
            kernel: scene.kernel,
            rest_density: scene.rest_density,
            gravity: (g != Vec2::ZERO).then_some(g),
            density_mode: scene.density.mode,
            density_diffusion: scene.density.diffusion,
            eos,
            alpha: scene.viscosity.alpha,
            beta: scene.viscosity.beta,
            eta2: 0.01 * h * h,
            xsph_eps: scene.xsph.eps,
            shifting: (scene.shifting.coefficient > 0.0).then_some(super::shifting::ShiftParams {
                coefficient: scene.shifting.coefficient,
                free_surface: scene.shifting.free_surface,
                near_walls: scene.shifting.near_walls,
                h,
            }),
            tensile: (scene.tensile.epsilon > 0.0).then(|| super::tensile::Tensile {
                negative: scene.tensile.epsilon,
                positive: scene.tensile.epsilon_positive,
                // (T2): 1 / W(dx) with the scene's kernel.
                inv_w_dx: 1.0 / scene.kernel.w_at(h, dx),
            }),
            riemann: scene.riemann.enabled.then_some(Self::riemann(scene, c0, g)),
            time_step: scene.time.mode,
            fixed_dt: scene.time.dt,
            courant: scene.time.courant,
            integrator: scene.time.integrator,
            walls,
            dynamic_walls,
            mdbc: scene
                .tank
                .as_ref()
                .filter(|_| scene.boundary.model == BoundaryModel::Mdbc)
                .map(|t| (Vec2::from(t.min), Vec2::from(t.max))),
            diffusion_kind: scene.density.diffusion_kind,
            wall_viscosity_factor: scene.boundary.viscosity_factor,
            transport_velocity: scene.density.transport_velocity,
            free_surface_summation: scene.density.free_surface,
            summation_scale: if scene.density.free_surface {
                (1.0 / crate::sim::kernel::lattice_sum(scene.kernel, scene.h_over_dx * scene.dx, scene.dx)) as f32
            } else {
                1.0
            },
            max_density_error: scene.time.max_density_error,
            region_min,
            region_max,
            pointer: None,
        })
    }

    /// c0 (m/s): the scene's, or from its B, or eq 37's 10 v_max; an error where none
    /// can be had.
    fn sound_speed(scene: &Scene, v_max: f32) -> Result<f32, SceneError> {
        Ok(match (scene.eos.c0, scene.eos.b) {
            (Some(c0), _) => c0,
            (None, Some(b)) => Eos::c0_from_b(scene.eos.kind, b, scene.rest_density, scene.eos.gamma),
            // eq 37: c0 ~ 10 v_max keeps the density variation near 1 % (Mach 0.1).
            (None, None) if v_max > 0.0 => 10.0 * v_max,
            (None, None) => {
                return Err(SceneError::Invalid {
                    field: "eos.c0".into(),
                    value: "missing".into(),
                    allowed: "cannot be derived as 10 v_max: the scene has no gravity and no initial motion; set eos.c0 (m/s, > 0)".into(),
                })
            }
        })
    }

    /// The repulsive walls' force (eq 41) of a tank of Lennard-Jones walls.
    fn lennard_jones(scene: &Scene, v_max: f32, r0: f32) -> LennardJones {
        LennardJones {
            // 2.5 v_max^2 = 5 g H for a column of depth H, the seed's D (Monaghan 1994).
            strength: scene.boundary.strength.unwrap_or(2.5 * v_max * v_max).max(f32::MIN_POSITIVE),
            r0,
            p1: scene.boundary.p1,
            p2: scene.boundary.p2,
        }
    }

    /// The region a fluid particle may not leave (m): the tank out to its walls, or the
    /// domain of a scene without one.
    fn region(scene: &Scene, dx: f32, r0: f32, dynamic_walls: bool) -> (Vec2, Vec2) {
        match &scene.tank {
            Some(t) => {
                // Dynamic walls continue the fluid lattice: their first layer is dx/2 out.
                let off = if dynamic_walls { 0.5 * dx } else { wall_offset(dx, r0) };
                (Vec2::from(t.min) - Vec2::splat(off), Vec2::from(t.max) + Vec2::splat(off))
            }
            None => {
                let d = scene.domain.as_ref().expect("validated: a scene without a tank has a domain");
                (Vec2::from(d.min), Vec2::from(d.max))
            }
        }
    }

    /// The Riemann solver's settings (R1-R5) of a scene that enables it.
    fn riemann(scene: &Scene, c0: f32, g: Vec2) -> super::riemann::Riemann {
        super::riemann::Riemann {
            limiter: scene.riemann.limiter,
            rest_density: scene.rest_density,
            c0,
            // (R5): rho0 g, as the GPU forms it from its gravity and rho0.
            hydro: if scene.riemann.hydrostatic_correction { g * scene.rest_density } else { Vec2::ZERO },
            approaching: scene.riemann.dissipation == crate::scene::RiemannDissipation::Approaching,
        }
    }

    /// Fourtakas et al. (2019) density diffusion: the hydrostatic density difference of
    /// a pair is rho_ab^H = rho0 [(1 + rho0 g . r_ab / B)^(1/gamma) - 1] (their eq 15, for
    /// Tait; DualSPHysics' DDT2), to first order rho0 g . r_ab / c0^2 for either EOS
    /// (the next term is below 1e-3 of it at |r_ab| <= 2h under Mach 0.1). Returns the
    /// vector rho0 g / c0^2 (kg/m^3 per m of r_ab, 2D) so that rho_ab^H = hydro . r_ab;
    /// zero for the Molteni-Colagrossi term or without gravity.
    pub fn ddt_hydro(&self) -> Vec2 {
        match (self.diffusion_kind, self.gravity) {
            (crate::scene::DiffusionKind::Fourtakas, Some(g)) => g * (self.eos.rest_density / (self.eos.c0 * self.eos.c0)),
            _ => Vec2::ZERO,
        }
    }

    /// The drift carries a correction besides v (XSPH, eq 40, or particle shifting):
    /// the force pass writes it per particle and the integrator adds it.
    pub fn drift_corrected(&self) -> bool {
        self.xsph_eps > 0.0 || self.shifting.is_some()
    }

    /// The density below which the blow-up guard reads a particle's density as this
    /// one (`time_step::density_error`), kg/m^2: rho0 in summation mode (a free
    /// surface's kernel deficit is no compression), the pressure floor's density with a
    /// floor (`Eos::floor_density`: below it the particle's own pressure pushes nothing,
    /// a splash or a separating jet, not a blow-up), else f32::MIN (every density counts).
    pub fn guard_floor_density(&self) -> f32 {
        let floor = self.eos.floor_density();
        if self.density_mode == DensityMode::Summation {
            floor.max(self.eos.rest_density)
        } else {
            floor
        }
    }

    /// Kernel support kappa h, m: the neighbour radius and the grid cell size.
    pub fn support(&self) -> f32 {
        self.kernel.support_over_h() * self.h
    }
}

/// Distance of the wall particle line outside the tank's inner edge, m. The fluid
/// lattice starts dx/2 inside the edge, so its first layer sits at r0 from the wall
/// line, where the LJ force (eq 41) vanishes: the start is in equilibrium with the wall.
pub fn wall_offset(dx: f32, r0: f32) -> f32 {
    (r0 - 0.5 * dx).max(0.0)
}

/// Which sides a tank has, for the generators.
pub fn has_side(walls: &[Side], side: Side) -> bool {
    walls.contains(&side)
}
