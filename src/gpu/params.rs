//! The solver parameters as the shaders read them: [`GpuSimParams`], the Rust twin of
//! `SimParams` in `shaders/common.wgsl`.

use crate::scene::DensityMode;
use crate::sim::bin::CellGrid;
use crate::sim::eos::EosKind;
use crate::sim::kernel::KernelKind;
use crate::sim::SimParams;
use bytemuck::{Pod, Zeroable};
use std::f32::consts::PI;

// `SimParams::kernel_kind`, `eos_kind`, `density_mode` and `flags` values; kept in
// sync with the constants of `shaders/common.wgsl`.
pub const KERNEL_GAUSSIAN: u32 = 0;
pub const KERNEL_CUBIC_SPLINE: u32 = 1;
pub const KERNEL_WENDLAND_C2: u32 = 2;
pub const EOS_TAIT: u32 = 0;
pub const EOS_LINEAR: u32 = 1;
pub const DENSITY_CONTINUITY: u32 = 0;
pub const DENSITY_SUMMATION: u32 = 1;
pub const FLAG_GRAVITY: u32 = 1;
pub const FLAG_LJ_WALLS: u32 = 2;
pub const FLAG_DYNAMIC_WALLS: u32 = 4;
pub const FLAG_MDBC: u32 = 8;
/// Particle shifting moves the fluid near the walls too (`shifting.near_walls`).
pub const FLAG_SHIFT_NEAR_WALLS: u32 = 16;
/// The Riemann solver's limited dissipation (R2) acts on separating pairs (else approaching).
pub const FLAG_RIEMANN_SEPARATING: u32 = 32;
/// Summation mode floors the sum at rho0 (`density.free_surface`, eq 8a).
pub const FLAG_FREE_SURFACE_SUMMATION: u32 = 64;

/// Kept in sync with `SimParams` in `shaders/common.wgsl` (a uniform): same fields in
/// the same order; `tests/shader_validation.rs` checks every offset against naga.
/// Vectors are `[f32; 2]` placed at multiples of 8 bytes, because WGSL's `vec2<f32>`
/// aligns to 8 where glam's `Vec2` aligns to 4; the field order needs no padding, and
/// the size (224, padded at the end) is a multiple of 16 as a uniform struct's must be.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuSimParams {
    pub n_particles: u32,
    pub num_cells: u32,
    /// (nx, ny)
    pub grid_dims: [u32; 2],
    /// m, lower-left corner of cell (0, 0)
    pub grid_origin: [f32; 2],
    /// m
    pub cell_size: f32,
    /// 1/m, 1 / cell_size exactly as `CellGrid` computes it
    pub inv_cell: f32,
    pub grid_reach: u32,
    /// `KERNEL_*`
    pub kernel_kind: u32,
    /// m
    pub h: f32,
    /// m, kappa h
    pub support: f32,
    /// 1/m
    pub inv_h: f32,
    /// 1/m^2
    pub inv_h2: f32,
    /// 1/m^2: the Gaussian's norm, the cubic spline's and Wendland's sigma
    pub w_coeff: f32,
    /// 1/m^4: the Gaussian's grad_norm, cubic sigma/h^2, Wendland -5 sigma/h^2
    pub grad_coeff: f32,
    /// m^2, 0.01 h^2
    pub eta2: f32,
    /// `EOS_*`
    pub eos_kind: u32,
    /// kg/m^2
    pub rest_density: f32,
    /// m/s
    pub c0: f32,
    pub gamma: f32,
    /// Pa, Tait B = rho0 c0^2 / gamma (eq 48)
    pub eos_b: f32,
    /// `DENSITY_*`
    pub density_mode: u32,
    pub density_diffusion: f32,
    pub alpha: f32,
    pub beta: f32,
    pub xsph_eps: f32,
    /// s; the fixed step, 0 when adaptive (the solver writes each step's own)
    pub dt: f32,
    /// m/s^2, zero without gravity
    pub gravity: [f32; 2],
    /// m
    pub region_min: [f32; 2],
    /// m
    pub region_max: [f32; 2],
    /// D, m^2/s^2 (eq 41)
    pub lj_strength: f32,
    /// m
    pub lj_r0: f32,
    pub lj_p1: f32,
    pub lj_p2: f32,
    /// `FLAG_*`
    pub flags: u32,
    pub courant: f32,
    /// The blow-up guard's bound on the density error (dimensionless,
    /// `time_step::density_error`) (`time.max_density_error`)
    pub max_density_error: f32,
    /// The factor on alpha and beta of fluid-wall pairs (dynamic walls).
    pub wall_viscosity_factor: f32,
    /// Fourtakas et al. (2019): rho0 g / c0^2, kg/m^3 (`SimParams::ddt_hydro`).
    pub ddt_hydro: [f32; 2],
    /// The app's push/pull tool (`sim::pointer`): centre m, radius m, strength m/s^2
    /// (0: no tool held).
    pub pointer_centre: [f32; 2],
    pub pointer_radius: f32,
    pub pointer_strength: f32,
    /// Particle shifting (`sim::shifting`): A, 0 when off, and the free-surface
    /// threshold T on div r.
    pub shift_coefficient: f32,
    pub shift_free_surface: f32,
    /// Monaghan's artificial pressure (`sim::tensile`): eps for P < 0 (0 when off),
    /// eps+ for P > 0, 1 / W(dx) in m^2.
    pub tensile_negative: f32,
    pub tensile_positive: f32,
    pub tensile_inv_w_dx: f32,
    /// The Riemann solver (`sim::riemann`): 0 off, 1 on, 2 on with the hydrostatic
    /// correction (R5: rho0 g from `gravity` and `rest_density`); nonzero selects the
    /// pipelines' WITH_RIEMANN. And its limiter eta.
    pub riemann_on: u32,
    pub riemann_limiter: f32,
    /// The pressure floor P_min of (F1), Pa (`Eos::floor`: f32::MIN without one), and
    /// the density below which the guard reads a particle at the floor's density
    /// (`SimParams::guard_floor_density`: rho0 in summation mode, compression only).
    pub pressure_floor: f32,
    pub guard_floor_density: f32,
    /// Summation mode's kernel normalisation (`SimParams::summation_scale`, eq 8a).
    pub summation_scale: f32,
    pub _pad1: f32,
    pub _pad2: f32,
}

const _: () = assert!(std::mem::size_of::<GpuSimParams>() == 240);

/// Kernel constants, computed with the expressions of src/sim/kernel.rs (whose fields
/// are private), so the GPU kernels use the CPU's very numbers.
struct KernelConsts {
    inv_h: f32,
    inv_h2: f32,
    w_coeff: f32,
    grad_coeff: f32,
    support: f32,
}

fn kernel_consts(kind: KernelKind, h: f32) -> KernelConsts {
    let (inv_h, inv_h2) = (1.0 / h, 1.0 / (h * h));
    match kind {
        KernelKind::Gaussian => {
            // `Gaussian::new`
            let e9 = (-9.0f32).exp();
            let denom = PI * h * h * (1.0 - 10.0 * e9);
            KernelConsts { inv_h, inv_h2, w_coeff: 1.0 / denom, grad_coeff: -2.0 / (denom * h * h), support: 3.0 * h }
        }
        KernelKind::CubicSpline => {
            // `CubicSpline::new`
            let sigma = 10.0 / (7.0 * PI * h * h);
            KernelConsts { inv_h, inv_h2, w_coeff: sigma, grad_coeff: sigma / (h * h), support: 2.0 * h }
        }
        KernelKind::WendlandC2 => {
            // `WendlandC2::new`
            let sigma = 7.0 / (4.0 * PI * h * h);
            KernelConsts { inv_h, inv_h2, w_coeff: sigma, grad_coeff: -5.0 * sigma / (h * h), support: 2.0 * h }
        }
    }
}

impl GpuSimParams {
    /// The drift carries a correction (XSPH eps > 0 or particle shifting on): the
    /// force pass sums it and the integrator adds it (`SimParams::drift_corrected`).
    pub fn drift_corrected(&self) -> bool {
        self.xsph_eps > 0.0 || self.shift_coefficient > 0.0
    }

    /// The parameters of `params` on the grid `grid` with `n` fluid particles.
    pub fn from_params(params: &SimParams, grid: &CellGrid, n: u32) -> Self {
        let k = kernel_consts(params.kernel, params.h);
        let eos = &params.eos;
        let (kernel_kind, eos_kind) = (
            match params.kernel {
                KernelKind::Gaussian => KERNEL_GAUSSIAN,
                KernelKind::CubicSpline => KERNEL_CUBIC_SPLINE,
                KernelKind::WendlandC2 => KERNEL_WENDLAND_C2,
            },
            match eos.kind {
                EosKind::Tait => EOS_TAIT,
                EosKind::Linear => EOS_LINEAR,
            },
        );
        let mut flags = 0;
        if params.gravity.is_some() {
            flags |= FLAG_GRAVITY;
        }
        if params.walls.is_some() {
            flags |= FLAG_LJ_WALLS;
        }
        if params.dynamic_walls {
            flags |= FLAG_DYNAMIC_WALLS;
        }
        if params.mdbc.is_some() {
            flags |= FLAG_MDBC;
        }
        if params.shifting.is_some_and(|s| s.near_walls) {
            flags |= FLAG_SHIFT_NEAR_WALLS;
        }
        if params.riemann.is_some_and(|r| !r.approaching) {
            flags |= FLAG_RIEMANN_SEPARATING;
        }
        if params.free_surface_summation {
            flags |= FLAG_FREE_SURFACE_SUMMATION;
        }
        let walls = params.walls.unwrap_or(crate::sim::params::LennardJones { strength: 0.0, r0: 0.0, p1: 0.0, p2: 0.0 });
        Self {
            n_particles: n,
            num_cells: grid.nx * grid.ny,
            grid_dims: [grid.nx, grid.ny],
            grid_origin: grid.origin.to_array(),
            cell_size: grid.cell_size,
            // `CellGrid::with_reach` stores 1.0 / cell_size.
            inv_cell: 1.0 / grid.cell_size,
            grid_reach: grid.reach,
            kernel_kind,
            h: params.h,
            support: k.support,
            inv_h: k.inv_h,
            inv_h2: k.inv_h2,
            w_coeff: k.w_coeff,
            grad_coeff: k.grad_coeff,
            eta2: params.eta2,
            eos_kind,
            rest_density: eos.rest_density,
            c0: eos.c0,
            gamma: eos.gamma,
            // As `Eos::pressure` computes it for Tait (the linear EOS reads c0 only).
            eos_b: eos.rest_density * eos.c0 * eos.c0 / eos.gamma,
            density_mode: match params.density_mode {
                DensityMode::Continuity => DENSITY_CONTINUITY,
                DensityMode::Summation => DENSITY_SUMMATION,
            },
            density_diffusion: params.density_diffusion,
            alpha: params.alpha,
            beta: params.beta,
            xsph_eps: params.xsph_eps,
            dt: params.fixed_dt.unwrap_or(0.0) as f32,
            gravity: params.gravity.map_or([0.0; 2], |g| g.to_array()),
            region_min: params.region_min.to_array(),
            region_max: params.region_max.to_array(),
            lj_strength: walls.strength,
            lj_r0: walls.r0,
            lj_p1: walls.p1,
            lj_p2: walls.p2,
            flags,
            courant: params.courant,
            max_density_error: params.max_density_error,
            wall_viscosity_factor: params.wall_viscosity_factor,
            ddt_hydro: params.ddt_hydro().to_array(),
            pointer_centre: params.pointer.map_or([0.0; 2], |p| p.centre.to_array()),
            pointer_radius: params.pointer.map_or(1.0, |p| p.radius),
            pointer_strength: params.pointer.map_or(0.0, |p| p.strength),
            shift_coefficient: params.shifting.map_or(0.0, |s| s.coefficient),
            shift_free_surface: params.shifting.map_or(0.0, |s| s.free_surface),
            tensile_negative: params.tensile.map_or(0.0, |t| t.negative),
            tensile_positive: params.tensile.map_or(0.0, |t| t.positive),
            tensile_inv_w_dx: params.tensile.map_or(0.0, |t| t.inv_w_dx),
            riemann_on: params.riemann.map_or(0, |r| if r.hydro != glam::Vec2::ZERO { 2 } else { 1 }),
            riemann_limiter: params.riemann.map_or(0.0, |r| r.limiter),
            pressure_floor: eos.floor,
            guard_floor_density: params.guard_floor_density(),
            summation_scale: params.summation_scale,
            _pad1: 0.0,
            _pad2: 0.0,
        }
    }
}
