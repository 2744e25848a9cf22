// Shared by every pass: prepended to each pass's source by `gpu::shader::compose`
// (no preprocessor). Structs, kernels and the equation of state of the CPU solver
// (src/sim/kernel.rs, src/sim/eos.rs), written with the same f32 expressions so the
// GPU passes agree with their CPU twins to within the rounding of exp/pow.

// Threads per workgroup of the per-particle and per-cell passes (Rust:
// `gpu::WORKGROUP_SIZE`).
const WG_SIZE: u32 = 256u;

// `SimParams::kernel_kind` (Rust: `gpu::params::KERNEL_*`).
const KERNEL_GAUSSIAN: u32 = 0u;
const KERNEL_CUBIC_SPLINE: u32 = 1u;
const KERNEL_WENDLAND_C2: u32 = 2u;

// `SimParams::eos_kind` (Rust: `gpu::params::EOS_*`).
const EOS_TAIT: u32 = 0u;
const EOS_LINEAR: u32 = 1u;

// `SimParams::density_mode` (Rust: `gpu::params::DENSITY_*`).
const DENSITY_CONTINUITY: u32 = 0u;
const DENSITY_SUMMATION: u32 = 1u;

// `SimParams::flags` bits (Rust: `gpu::params::FLAG_*`).
const FLAG_GRAVITY: u32 = 1u;
const FLAG_LJ_WALLS: u32 = 2u;
const FLAG_DYNAMIC_WALLS: u32 = 4u;
const FLAG_MDBC: u32 = 8u;          // dynamic walls take their density from ghost nodes (mDBC)
const FLAG_SHIFT_NEAR_WALLS: u32 = 16u;  // particle shifting moves the fluid near walls too
const FLAG_RIEMANN_SEPARATING: u32 = 32u;  // the Riemann solver's dissipation (R2) acts on separating pairs
const FLAG_FREE_SURFACE_SUMMATION: u32 = 64u;  // summation mode: rho = max(sum m W, rho0) (eq 8a)

// exp(-9) in f32, the Gaussian's truncation (seed eq 17); the CPU computes
// (-9.0f32).exp(), which rounds to this value.
const EXP_MINUS_9: f32 = 1.2340980e-4;

// Kept in sync with `src/gpu/params.rs` (`GpuSimParams`): same fields, same order;
// `tests/shader_validation.rs` compares naga's layout of this struct with the Rust
// offsets. Uniform layout: vec2 aligns to 8, the struct to 16 (its size is 224, padded at the end).
struct SimParams {
    // Particles and the cell grid (src/sim/bin.rs `CellGrid`).
    n_particles: u32,
    num_cells: u32,
    grid_dims: vec2<u32>,     // (nx, ny)
    grid_origin: vec2<f32>,   // m, lower-left corner of cell (0, 0)
    cell_size: f32,           // m
    inv_cell: f32,            // 1/m, 1 / cell_size as the CPU computes it
    grid_reach: u32,          // cells scanned on each side of a particle's cell
    // Kernel (src/sim/kernel.rs): constants precomputed on the host as the CPU does.
    kernel_kind: u32,
    h: f32,                   // m
    support: f32,             // m, kappa h
    inv_h: f32,               // 1/m
    inv_h2: f32,              // 1/m^2
    w_coeff: f32,             // 1/m^2: Gaussian norm, cubic/Wendland sigma
    grad_coeff: f32,          // 1/m^4: Gaussian grad_norm, cubic sigma/h^2, Wendland -5 sigma/h^2
    eta2: f32,                // m^2, 0.01 h^2
    // Equation of state (src/sim/eos.rs).
    eos_kind: u32,
    rest_density: f32,        // kg/m^2
    c0: f32,                  // m/s
    gamma: f32,
    eos_b: f32,               // Pa, Tait B = rho0 c0^2 / gamma (eq 48)
    // Density (eq 25 or eq 8) and delta-SPH.
    density_mode: u32,
    density_diffusion: f32,
    // Artificial viscosity (eq 34), XSPH (eq 40), time step.
    alpha: f32,
    beta: f32,
    xsph_eps: f32,
    dt: f32,                  // s
    gravity: vec2<f32>,       // m/s^2 (zero when FLAG_GRAVITY is clear)
    region_min: vec2<f32>,    // m, a fluid particle outside has escaped
    region_max: vec2<f32>,    // m
    // Repulsive walls (eq 41).
    lj_strength: f32,         // D, m^2/s^2
    lj_r0: f32,               // m
    lj_p1: f32,
    lj_p2: f32,
    flags: u32,
    courant: f32,
    // The blow-up guard (the CPU's `Solver::guard`): max |rho / rho0 - 1| allowed
    // of the density raised to guard_floor_density (below).
    max_density_error: f32,
    wall_viscosity_factor: f32,  // dynamic walls: factor on alpha, beta of fluid-wall pairs
    // Fourtakas et al. (2019) density diffusion: rho0 g / c0^2 (kg/m^3), so a pair's
    // hydrostatic density difference is dot(ddt_hydro, r_ab); zero: Molteni-Colagrossi.
    ddt_hydro: vec2<f32>,
    // The app's push/pull tool (src/sim/pointer.rs): strength 0 when none is held.
    pointer_centre: vec2<f32>,  // m
    pointer_radius: f32,        // m
    pointer_strength: f32,      // m/s^2, > 0 pulls, < 0 pushes
    // Particle shifting (docs/pressure.md; S1, S4): A (0 when off) and the free-surface
    // threshold T on div r.
    shift_coefficient: f32,
    shift_free_surface: f32,
    // Monaghan's (2000) artificial pressure (src/sim/tensile.rs, T1-T3): eps for P < 0
    // (0 when off), eps+ for P > 0, and 1 / W(dx) (m^2).
    tensile_negative: f32,
    tensile_positive: f32,
    tensile_inv_w_dx: f32,
    // The Riemann solver (src/sim/riemann.rs): off (0), on (1), on with the hydrostatic
    // correction R5 (2); the host picks WITH_RIEMANN by it. And the limiter eta of R2.
    riemann_on: u32,
    riemann_limiter: f32,
    // The pressure floor P_min of F1 (docs/pressure.md), Pa: -3.4e38 (f32::MIN) without
    // one. The guard reads a density below guard_floor_density as that density (rho0
    // in summation mode: compression only; the floor's density with a floor; else
    // f32::MIN, every density as it is).
    pressure_floor: f32,
    guard_floor_density: f32,
    // Summation mode's kernel normalisation 1 / (dx^2 sum_lattice W) (eq 8a; 1 for the
    // plain sum).
    summation_scale: f32,
    _pad1: f32,
    _pad2: f32,
}

// Kept in sync with `src/gpu/prefix_sum.rs` (`ScanParams`).
struct ScanParams {
    len: u32,       // elements of this level
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
}

const NO_INDEX: u32 = 0xffffffffu;

// The step written by `time_step.wgsl` and read by `integrate.wgsl`. Kept in sync with
// `src/gpu/time_step.rs` (`GpuStep`); `tests/shader_validation.rs` checks the layout.
// `non_finite` is NO_INDEX when every derivative is finite.
struct Step {
    dt: f32,            // s: the step the integrator uses
    cfl_dt: f32,        // s: C min(dt_f, dt_cv)
    max_acc2: f32,      // m^2/s^4
    max_mu: f32,        // m/s
    non_finite: u32,    // first particle with a non-finite derivative, or NO_INDEX
    limit: u32,         // 0: force (dt_f), 1: acoustic (dt_cv)
    max_density_error: f32,  // max |max(rho, guard_floor_density) / rho0 - 1| of the density the forces saw
    over_bound: u32,    // first particle whose density error passes params.max_density_error, or NO_INDEX
    over_bound_error: f32,  // that particle's density error
    escaped: u32,       // fluid particles outside [region_min, region_max]
    first_escaped: u32, // the first of them, or NO_INDEX
    _pad0: u32,
}

// The clock of a batch of GPU steps (`solver.wgsl`; Rust twin `GpuClock` in
// src/gpu/solver.rs): lands the last step of a batch on the host's target time and
// stops a batch at its first failure, so the host reads it once per batch.
struct Clock {
    remaining: f32,     // s to the target time: each dt is clamped to it
    elapsed: f32,       // s since the batch began (compensated sum)
    compensation: f32,  // s, the Kahan sum's running error
    steps: u32,         // steps taken (dt > 0) before a failure
    dt_min: f32,        // s
    dt_max: f32,        // s
    dt_floor: f32,      // s: an adaptive CFL step below this is a collapse
    failure: u32,       // CLOCK_OK, CLOCK_NON_FINITE, CLOCK_DT_COLLAPSED, CLOCK_DENSITY or CLOCK_ESCAPED
    failed_step: u32,   // index in the batch of the step that failed, or NO_INDEX
    failed_particle: u32,  // sorted index of the first non-finite, over-bound or escaped particle
    index: u32,         // steps recorded so far in the batch (taken or not)
    failed_dt: f32,     // s: the collapsed CFL step
    failed_value: f32,  // CLOCK_DENSITY: the density error of failed_particle
    failed_count: u32,  // CLOCK_ESCAPED: fluid particles out of the region
}

const CLOCK_OK: u32 = 0u;
const CLOCK_NON_FINITE: u32 = 1u;
const CLOCK_DT_COLLAPSED: u32 = 2u;
const CLOCK_DENSITY: u32 = 3u;   // the density error passed params.max_density_error
const CLOCK_ESCAPED: u32 = 4u;   // a fluid particle left the region

// A dynamic boundary particle (src/sim/dynamic_boundary.rs; Rust twin `GpuWallParticle`
// in src/gpu/dynamic_walls.rs; `tests/shader_validation.rs` checks the layout): its fixed
// position, its density (evolved like the fluid's), mass and velocity in one 32-byte
// element, so the fluid's density and force passes read the walls through one storage
// binding and stay within the solver's 11 storage buffers per stage (apart they would
// need 13; `gpu::STORAGE_BUFFERS_NEEDED`).
struct WallParticle {
    pos: vec2<f32>,     // m; a moving obstacle's placed by the host each step
    rho: f32,           // kg/m^2
    mass: f32,          // kg/m
    vel: vec2<f32>,     // m/s: 0 but on a moving obstacle
    pad: vec2<f32>,
}

// A linear invocation index from a (possibly 2D) dispatch: the host splits counts
// above the 65535 workgroups a dimension allows into rows (`gpu::dispatch_size`).
fn linear_index(wid: vec3<u32>, nwg: vec3<u32>, lid: u32) -> u32 {
    return (wid.y * nwg.x + wid.x) * WG_SIZE + lid;
}

fn is_nan(x: f32) -> bool {
    // By bits: a compiler may fold x != x away.
    return (bitcast<u32>(x) & 0x7fffffffu) > 0x7f800000u;
}

// One cell coordinate, as `CellGrid::cell_coords`: floor, then clamp to the grid
// (an escaped particle is binned at the edge; `as` maps NaN to 0 on the CPU).
fn cell_coord(c: f32, n: u32) -> u32 {
    if is_nan(c) {
        return 0u;
    }
    return u32(clamp(floor(c), 0.0, f32(n - 1u)));
}

// `CellGrid::cell_index`: the same f32 operations ((p - origin) * inv_cell).
fn cell_index(p: vec2<f32>, params: SimParams) -> u32 {
    let c = (p - params.grid_origin) * params.inv_cell;
    let cx = cell_coord(c.x, params.grid_dims.x);
    let cy = cell_coord(c.y, params.grid_dims.y);
    return cy * params.grid_dims.x + cx;
}

// The scan bounds (x0, x1, y0, y1) of the (2 reach + 1)^2 cells around `cell`,
// clamped to the grid, as the CPU's `CellGrid::neighbour_ranges`.
fn scan_box(cell: u32, params: SimParams) -> vec4<u32> {
    let cx = cell % params.grid_dims.x;
    let cy = cell / params.grid_dims.x;
    return vec4<u32>(
        cx - min(cx, params.grid_reach),
        min(cx + params.grid_reach, params.grid_dims.x - 1u),
        cy - min(cy, params.grid_reach),
        min(cy + params.grid_reach, params.grid_dims.y - 1u),
    );
}

// Kernels (docs/physics.md "Kernels"). `kernel_w(r)` is W in 1/m^2; `kernel_grad_factor(r)`
// is (dW/dr) / r in 1/m^4, finite at r = 0, so grad_a W_ab = factor * r_ab.

// Seed Gaussian (eq 17, eq 46), support 3h.
fn gaussian_w(r: f32, params: SimParams) -> f32 {
    if r >= params.support {
        return 0.0;
    }
    let q2 = r * r * params.inv_h2;
    return (exp(-q2) - EXP_MINUS_9) * params.w_coeff;
}

fn gaussian_grad_factor(r: f32, params: SimParams) -> f32 {
    if r >= params.support {
        return 0.0;
    }
    let q2 = r * r * params.inv_h2;
    return params.grad_coeff * exp(-q2);
}

// Cubic spline (Monaghan & Lattanzio 1985), support 2h.
fn cubic_spline_w(r: f32, params: SimParams) -> f32 {
    let q = r * params.inv_h;
    if q < 1.0 {
        return params.w_coeff * (1.0 - 1.5 * q * q + 0.75 * q * q * q);
    } else if q < 2.0 {
        let t = 2.0 - q;
        return params.w_coeff * 0.25 * t * t * t;
    }
    return 0.0;
}

fn cubic_spline_grad_factor(r: f32, params: SimParams) -> f32 {
    let q = r * params.inv_h;
    if q < 1.0 {
        // dW/dq = sigma (-3 q + 2.25 q^2); divided by r = q h: sigma (-3 + 2.25 q) / h^2
        return params.grad_coeff * (-3.0 + 2.25 * q);
    } else if q < 2.0 {
        let t = 2.0 - q;
        // dW/dq = -0.75 sigma (2 - q)^2; q >= 1 here, so dividing by q is safe
        return -0.75 * params.grad_coeff * t * t / q;
    }
    return 0.0;
}

// Wendland C2 (Wendland 1995), support 2h.
fn wendland_c2_w(r: f32, params: SimParams) -> f32 {
    let q = r * params.inv_h;
    if q >= 2.0 {
        return 0.0;
    }
    let t = 1.0 - 0.5 * q;
    let t2 = t * t;
    return params.w_coeff * t2 * t2 * (2.0 * q + 1.0);
}

fn wendland_c2_grad_factor(r: f32, params: SimParams) -> f32 {
    let q = r * params.inv_h;
    if q >= 2.0 {
        return 0.0;
    }
    // dW/dq = -5 sigma q (1 - q/2)^3, so (dW/dr)/r = -5 sigma (1 - q/2)^3 / h^2
    let t = 1.0 - 0.5 * q;
    return params.grad_coeff * t * t * t;
}

// The scene's kernel. The branch is uniform (one kind per dispatch), so it costs
// no divergence.
fn kernel_w(r: f32, params: SimParams) -> f32 {
    switch params.kernel_kind {
        case KERNEL_GAUSSIAN: {
            return gaussian_w(r, params);
        }
        case KERNEL_CUBIC_SPLINE: {
            return cubic_spline_w(r, params);
        }
        default: {
            return wendland_c2_w(r, params);
        }
    }
}

fn kernel_grad_factor(r: f32, params: SimParams) -> f32 {
    switch params.kernel_kind {
        case KERNEL_GAUSSIAN: {
            return gaussian_grad_factor(r, params);
        }
        case KERNEL_CUBIC_SPLINE: {
            return cubic_spline_grad_factor(r, params);
        }
        default: {
            return wendland_c2_grad_factor(r, params);
        }
    }
}

// x^e as src/sim/eos.rs `pow_exponent`: by multiplication for gamma = 7 (x^7 in P)
// and 3 (x^3 in c) and other small whole exponents, pow otherwise.
fn pow_exponent(x: f32, e: f32) -> f32 {
    if e == 7.0 {
        let x2 = x * x;
        return x2 * x2 * x2 * x;
    } else if e == 3.0 {
        return x * x * x;
    } else if fract(e) == 0.0 && abs(e) <= 16.0 {
        var acc = 1.0;
        let k = i32(abs(e));
        for (var i = 0; i < k; i++) {
            acc *= x;
        }
        if e < 0.0 {
            return 1.0 / acc;
        }
        return acc;
    }
    return pow(x, e);
}

// Pressure P(rho), Pa: Tait (eq 35) or linear (eq 36), raised to the floor P_min
// (F1, docs/pressure.md "Pressure floor"; `Eos::pressure`).
fn eos_pressure(rho: f32, params: SimParams) -> f32 {
    var p = params.c0 * params.c0 * (rho - params.rest_density);
    if params.eos_kind == EOS_TAIT {
        p = params.eos_b * (pow_exponent(rho / params.rest_density, params.gamma) - 1.0);
    }
    // select, not max: a NaN stays NaN (max(NaN, x) is undefined in SPIR-V).
    return select(p, params.pressure_floor, p < params.pressure_floor);
}

// Local sound speed c = sqrt(dP/drho), m/s. Tait: c0 (rho/rho0)^((gamma-1)/2).
fn eos_sound_speed(rho: f32, params: SimParams) -> f32 {
    if params.eos_kind == EOS_TAIT {
        return params.c0 * pow_exponent(max(rho / params.rest_density, 0.0), 0.5 * (params.gamma - 1.0));
    }
    return params.c0;
}

// The linear moving-least-squares fit about a point (`MlsSums` in src/sim/mls.rs; the
// point probes and mDBC): with w = V_b W(|x_b - x0|) and q = (x_b - x0) / unit, the sums
// [w, w q.x, w q.y, w q.x^2, w q.x q.y, w q.y^2, w f, w f q.x, w f q.y] in slots 0-8.
const MLS_SINGULAR_FIT: f32 = 1e-2;   // `SINGULAR_FIT` in src/sim/mls.rs

fn mls_add(v: ptr<function, array<f32, 16>>, q: vec2<f32>, w: f32, f: f32) {
    (*v)[0] += w;
    (*v)[1] += w * q.x;
    (*v)[2] += w * q.y;
    (*v)[3] += w * q.x * q.x;
    (*v)[4] += w * q.x * q.y;
    (*v)[5] += w * q.y * q.y;
    (*v)[6] += w * f;
    (*v)[7] += w * f * q.x;
    (*v)[8] += w * f * q.y;
}

// `MlsSums::fit` for sums with at least one particle (sum w > 0) and `count` particles in
// all: (f0, df/dq.x, df/dq.y), or the Shepard value with no gradient where the fit is
// ill-conditioned (fewer than 3 particles, det / w^3 <= MLS_SINGULAR_FIT).
fn mls_fit(v: array<f32, 16>, count: u32) -> vec3<f32> {
    let a = v[0];
    let b = v[1];
    let c = v[2];
    let d = v[3];
    let e = v[4];
    let g = v[5];
    let f = v[6];
    let fx = v[7];
    let fy = v[8];
    let det = a * (d * g - e * e) - b * (b * g - e * c) + c * (b * e - d * c);
    if count < 3u || !(det / (a * a * a) > MLS_SINGULAR_FIT) {
        return vec3<f32>(f / a, 0.0, 0.0);
    }
    return vec3<f32>(
        f * (d * g - e * e) - b * (fx * g - e * fy) + c * (fx * e - d * fy),
        a * (fx * g - e * fy) - f * (b * g - e * c) + c * (b * fy - fx * c),
        a * (d * fy - fx * e) - b * (b * fy - fx * c) + f * (b * e - d * c),
    ) / det;
}

// The step check's reduction (Rust twin: src/gpu/time_step.rs; CPU twin: `cfl_limit`
// and `guard_scan` in src/sim/time_step.rs): each thread's particle values, reduced
// over a workgroup to one partial, which "sph.time_step" folds into `Step`. The force
// pass calls `step_check_partial` as it finishes each particle (so no pass of its own
// re-reads the arrays), time_step.wgsl's `cfl_reduce` from the arrays.

// One workgroup's partial: a = (max |acc|^2 bits, max mu bits, first non-finite index,
// max density error bits); b = (first over-bound index, its density error bits, first
// escaped index, escaped count).
struct StepPartial {
    a: vec4<u32>,
    b: vec4<u32>,
}

// What the check reads of one particle: acc (m/s^2), drho (kg/(m^2 s)), mu_max (m/s),
// the density the forces saw (kg/m^2) and the position (m) the step starts from.
struct StepCheck {
    acc: vec2<f32>,
    drho: f32,
    mu_max: f32,
    rho: f32,
    pos: vec2<f32>,
}

// What a thread past the particle count passes (`step_check_partial` adds nothing of it).
const IDLE_STEP_CHECK = StepCheck(vec2<f32>(0.0), 0.0, 0.0, 0.0, vec2<f32>(0.0));

var<workgroup> check_acc2: array<f32, WG_SIZE>;
var<workgroup> check_mu: array<f32, WG_SIZE>;
var<workgroup> check_bad: array<u32, WG_SIZE>;
var<workgroup> check_rho_err: array<f32, WG_SIZE>;
var<workgroup> check_over: array<u32, WG_SIZE>;
var<workgroup> check_over_err: array<f32, WG_SIZE>;
var<workgroup> check_escaped_first: array<u32, WG_SIZE>;
var<workgroup> check_escaped: array<u32, WG_SIZE>;

fn is_finite(x: f32) -> bool {
    return (bitcast<u32>(x) & 0x7f800000u) != 0x7f800000u;
}

// max that ignores a NaN operand, as f32::max.
fn max_num(a: f32, b: f32) -> f32 {
    if is_nan(b) {
        return a;
    }
    if is_nan(a) {
        return b;
    }
    return max(a, b);
}

fn step_check_reduce(lid: u32) {
    for (var stride = WG_SIZE / 2u; stride > 0u; stride >>= 1u) {
        workgroupBarrier();
        if lid < stride {
            let other = lid + stride;
            check_acc2[lid] = max_num(check_acc2[lid], check_acc2[other]);
            check_mu[lid] = max_num(check_mu[lid], check_mu[other]);
            check_bad[lid] = min(check_bad[lid], check_bad[other]);
            check_rho_err[lid] = max_num(check_rho_err[lid], check_rho_err[other]);
            // The smaller index wins, carrying its error.
            if check_over[other] < check_over[lid] {
                check_over[lid] = check_over[other];
                check_over_err[lid] = check_over_err[other];
            }
            check_escaped_first[lid] = min(check_escaped_first[lid], check_escaped_first[other]);
            check_escaped[lid] = check_escaped[lid] + check_escaped[other];
        }
    }
}


// The partial of the workgroup of thread `lid` (meaningful in thread 0), particle i
// when `valid` (else it adds nothing). Every thread of the workgroup must call it
// (barriers). The density error |e|, e = max(rho, guard_floor_density) / rho0 - 1
// (summation mode: compression only; with a pressure floor, none below the floor's
// density; `time_step::density_error`, the CPU's rule; a NaN stays NaN) against
// p.max_density_error; a particle is
// inside when region_min <= x <= region_max on both axes (a NaN is outside); a
// non-finite |acc|^2, drho, mu_max or density error sets the non-finite flag.
fn step_check_partial(lid: u32, i: u32, valid: bool, c: StepCheck, p: SimParams) -> StepPartial {
    var a2 = 0.0;
    var mu = 0.0;
    var bad = NO_INDEX;
    var rho_err = 0.0;
    var over = NO_INDEX;
    var escaped_first = NO_INDEX;
    var escaped = 0u;
    if valid {
        a2 = c.acc.x * c.acc.x + c.acc.y * c.acc.y;
        mu = c.mu_max;
        // e = rho / rho0 - 1 (dimensionless) of rho raised to the guard's floor density.
        let r = select(c.rho, p.guard_floor_density, c.rho < p.guard_floor_density && !is_nan(c.rho));
        rho_err = abs(r / p.rest_density - 1.0);
        if !(is_finite(a2) && is_finite(c.drho) && is_finite(mu) && is_finite(rho_err)) {
            bad = i;
        }
        if !(rho_err <= p.max_density_error) {
            over = i;
        }
        let x = c.pos;
        let inside = x.x >= p.region_min.x && x.y >= p.region_min.y && x.x <= p.region_max.x && x.y <= p.region_max.y;
        if !inside {
            escaped_first = i;
            escaped = 1u;
        }
    }
    check_acc2[lid] = max_num(0.0, a2);
    check_mu[lid] = max_num(0.0, mu);
    check_bad[lid] = bad;
    check_rho_err[lid] = max_num(0.0, rho_err);
    check_over[lid] = over;
    check_over_err[lid] = rho_err;
    check_escaped_first[lid] = escaped_first;
    check_escaped[lid] = escaped;
    step_check_reduce(lid);
    // Every thread returns what thread 0's reduction left (none reads a slot another
    // may still write).
    workgroupBarrier();
    return StepPartial(
        vec4<u32>(bitcast<u32>(check_acc2[0]), bitcast<u32>(check_mu[0]), check_bad[0], bitcast<u32>(check_rho_err[0])),
        vec4<u32>(check_over[0], bitcast<u32>(check_over_err[0]), check_escaped_first[0], check_escaped[0]),
    );
}
