// Force pass (docs/physics.md "Momentum"; CPU twin: `forces` in src/sim/forces.rs and
// `WallSet::lennard_jones` in src/sim/boundary.rs; Rust twin: src/gpu/forces.rs).
// The neighbour loops read props = (rho, P/rho^2, m, c) per particle, the EOS of
// common.wgsl (eq 35/36), the CPU's force pack, written by the density pass
// (density_rate.wgsl, once a pass "sph.eos" of its own here).
// - `forces`: one thread per particle a on data sorted by cell, the
//   neighbours b within the support in the (2 reach + 1)^2 cells around (self
//   included, as the CPU's lists):
//   acc_a = - sum_b m_b (P_a/rho_a^2 + P_b/rho_b^2 + Pi_ab) grad_a W_ab + g  (eq 32)
//   Pi_ab = (-alpha cbar mu + beta mu^2) / rhobar for v_ab . r_ab < 0, else 0 (eq 33,
//   evaluated for every pair and selected, as the CPU does), mu_ab = h v_ab . r_ab /
//   (|r_ab|^2 + eta^2) (eq 34), and mu_max_a = max_b |mu_ab|. With WITH_LJ_WALLS it
//   adds the Lennard-Jones wall force (eq 41) from the wall particles, sorted into
//   their own cell_start on the same grid; without, the wall loop is compiled out and
//   the wall bindings hold one-element placeholders.
// Both entry points also sum the drift correction where the scene has one (once a pass
// "sph.xsph" of its own that re-scanned the same neighbours; CPU twin: `xsph::pair_term`
// and `shifting::Concentration` summed in `forces` of src/sim/forces.rs, with
// `WallGeometry::concentration_term` for the walls, `shifting::velocity`), written as
// one velocity the drift adds to v (XSPH eq 40, docs/physics.md "XSPH"; particle shifting
// S1-S4, docs/pressure.md "Particle shifting", Lind et al. 2012, Skillen et al. 2013,
// DualSPHysics' free-surface ramp):
//   xsph_a = eps sum_b (m_b / rhobar_ab) (v_b - v_a) W_ab,  rhobar_ab = (rho_a + rho_b) / 2
//   grad C_a = sum_b (m_b / rho_b) grad_a W_ab,  div r_a = - sum_b (m_b / rho_b) r_ab . grad_a W_ab
//   u_s = -A h |v_a| f(div r_a) grad C_a,  f = 0 below T, min(1, (div r - T) / (2 - T)) above
// The shifting sums take the dynamic wall particles too, with their (rho, m); a
// particle with a wall particle within its support is shifted only with
// FLAG_SHIFT_NEAR_WALLS (`shifting.near_walls`).
// Both entry points end with the step check's workgroup partial of the acc and mu_max
// they wrote (with the density rate, the density the forces saw and the position), so
// "sph.time_step" folds it without a reduction pass of its own (time_step.wgsl).
// - `forces_dynamic`: `forces` plus the dynamic wall particles' part of eq 32-34
//   (CPU twin: `WallGeometry::force_term` in src/sim/dynamic_boundary.rs): the same
//   pair term against particles at rest (v_aw = v_a), with the walls' (rho, P/rho^2,
//   m, c) from dynamic_walls.wgsl; their max |mu_aw| joins mu_max. Summed apart and
//   added after gravity, as the CPU does. It binds twelve storage buffers (`gpu::STORAGE_BUFFERS_NEEDED`, the solver's most): the walls'
//   positions come with their densities and masses in one `WallParticle` array, and
//   their EOS terms in one vec4 array. (It stays an entry point of its own, not a
//   third override of `forces`: the layout wgpu derives holds every binding an entry
//   point can reach, so the LJ walls' would be bound, as placeholders, here too.)

// The scene has LJ walls (Rust: `forces::WITH_LJ_WALLS`).
override WITH_LJ_WALLS: bool = false;
// Monaghan's (2000) artificial pressure, `tensile.epsilon` > 0 (Rust: `forces::WITH_TENSILE`).
override WITH_TENSILE: bool = false;
// Zhang, Hu & Adams' (2017) Riemann-solver pressure, `riemann.enabled` (Rust:
// `forces::WITH_RIEMANN`).
override WITH_RIEMANN: bool = false;
// XSPH eps > 0 and shifting.coefficient > 0 (Rust: `forces::WITH_XSPH`,
// `forces::WITH_SHIFTING`): the drift correction's sums, into `xsph`.
override WITH_XSPH: bool = false;
override WITH_SHIFTING: bool = false;

@group(0) @binding(0) var<uniform> params: SimParams;
// pos.xy (m), vel.xy (m/s) of each sorted particle.
@group(0) @binding(1) var<storage, read> pos_vel: array<vec4<f32>>;
// (rho kg/m^2, P/rho^2 m^4/(kg s^2), m kg/m, c m/s), written by the density pass.
@group(0) @binding(2) var<storage, read> props: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read> cell_start: array<u32>;
@group(0) @binding(4) var<storage, read_write> acc: array<vec2<f32>>;  // m/s^2
@group(0) @binding(5) var<storage, read_write> mu_max: array<f32>;     // m/s
// LJ wall particles (m), sorted by cell on the fluid's grid, and the cell starts of
// the wall particles bound (LJ or, for `forces_dynamic`, dynamic).
@group(0) @binding(6) var<storage, read> wall_pos: array<vec2<f32>>;
@group(0) @binding(7) var<storage, read> wall_cell_start: array<u32>;
// `forces_dynamic` only (with `wall_cell_start` above): the dynamic wall particles
// sorted by cell, and their (rho kg/m^2, P/rho^2, m kg/m, c m/s) from dynamic_walls.wgsl.
@group(0) @binding(11) var<storage, read> walls: array<WallParticle>;
@group(0) @binding(12) var<storage, read> wall_props: array<vec4<f32>>;
// The step check's inputs this pass does not write (the density rate, kg/(m^2 s)) and
// its output: one partial per workgroup (`step_check_partial`, common.wgsl), which
// "sph.time_step" folds into the step's dt and guard.
@group(0) @binding(13) var<storage, read> drho: array<f32>;
@group(0) @binding(14) var<storage, read_write> partials: array<StepPartial>;
// The drift correction, m/s (written WITH_XSPH or WITH_SHIFTING; else a one-element
// placeholder).
@group(0) @binding(15) var<storage, read_write> xsph: array<vec2<f32>>;
// The walls' part of acc, m/s^2 (`Solver::wall_push`): their push on each particle,
// which the wall-face gauges read (probe.wgsl). Written with LJ or dynamic walls.
@group(0) @binding(16) var<storage, read_write> wall_push: array<vec2<f32>>;

// The drift correction's sums of one particle: XSPH's sum_b (m_b / rhobar) (v_b - v_a)
// W_ab, and the shifting's (grad C, div r) with (walls) the count of wall particles
// within the support.
struct DriftSums {
    xsph: vec2<f32>,
    conc: vec3<f32>,
    near_walls: f32,
}

// (grad C.x, grad C.y, div r) of one neighbour (S2-S3), `Concentration::add`.
fn concentration_term(r_ab: vec2<f32>, r2: f32, volume: f32) -> vec3<f32> {
    let g = kernel_grad_factor(sqrt(r2), params) * volume;
    return vec3<f32>(r_ab * g, -r2 * g);
}

// The shifting velocity (S1 over dt, S4), `shifting::velocity`.
fn shift_velocity(c: vec3<f32>, va: vec2<f32>) -> vec2<f32> {
    let t = params.shift_free_surface;
    var f = 0.0;
    if c.z >= t {
        f = min((c.z - t) / (2.0 - t), 1.0);
    }
    return c.xy * (-params.shift_coefficient * params.h * length(va) * f);
}

// The velocity the drift adds to v_a from the sums: eps times XSPH's, plus the shift
// unless a wall is within the support and `shifting.near_walls` is off.
fn drift_correction(d: DriftSums, va: vec2<f32>) -> vec2<f32> {
    var correction = d.xsph * params.xsph_eps;
    if WITH_SHIFTING {
        if d.near_walls == 0.0 || (params.flags & FLAG_SHIFT_NEAR_WALLS) != 0u {
            correction += shift_velocity(d.conc, va);
        }
    }
    return correction;
}

// R_a of the artificial pressure (T3, src/sim/tensile.rs `Tensile::r`) from P_a/rho_a^2.
fn tensile_r(p_over_rho2: f32) -> f32 {
    if p_over_rho2 > 0.0 {
        return params.tensile_positive * p_over_rho2;
    }
    return (-params.tensile_negative) * p_over_rho2;
}

// (P_a + P_b - dP_ab) / (rho_a rho_b) of the Riemann solver (R1-R3 of
// src/sim/riemann.rs, `Riemann::momentum_term`) for the packs (rho, P/rho^2, m, c),
// v_ab . r_ab = vr, |r_ab|^2 = r2 and the limiter eta (0 for fluid-wall pairs):
// u_ab = vr / |r_ab| (0 at r = 0), dP_ab = rho0 c0 u_ab min(eta max(u_ab / c0, 0), 1)
// with FLAG_RIEMANN_SEPARATING (the default), max(-u_ab / c0, 0) without (the paper's form).
fn riemann_pressure(qa: vec4<f32>, qb: vec4<f32>, vr: f32, r2: f32, limiter: f32) -> f32 {
    let r = sqrt(r2);
    let u = select(0.0, vr / r, r > 0.0);
    let p_a = qa.y * (qa.x * qa.x);
    let p_b = qb.y * (qb.x * qb.x);
    let impedance = params.rest_density * params.c0;
    let closing = select(-u, u, (params.flags & FLAG_RIEMANN_SEPARATING) != 0u);
    let jump = impedance * u * min(limiter * max(closing / params.c0, 0.0), 1.0);
    return (p_a + p_b - jump) / (qa.x * qb.x);
}

// One pair's term of eq 32-34, the CPU's `momentum_pair`: (m_b (P_a/rho_a^2 +
// P_b/rho_b^2 + Pi_ab) grad_a W_ab, |mu_ab|) for r_ab = x_a - x_b (|r_ab|^2 = r2 within
// the support), v_ab, the pack (rho, P/rho^2, m, c) of a and b and the viscosity's
// alpha, beta. Pi_ab (eq 33) is evaluated for every pair and selected where the pair
// approaches (v_ab . r_ab < 0), as the CPU does. With WITH_TENSILE the pressure term
// gains R_ab (W_ab / W(dx))^4 (T1-T3, `Tensile::term`); with WITH_RIEMANN the pressure
// sum is the Riemann solver's (`riemann_pressure`, limiter eta).
fn momentum_pair(r_ab: vec2<f32>, r2: f32, v_ab: vec2<f32>, qa: vec4<f32>, qb: vec4<f32>, alpha: f32, beta: f32, limiter: f32) -> vec3<f32> {
    let grad = r_ab * kernel_grad_factor(sqrt(r2), params);
    let vr = v_ab.x * r_ab.x + v_ab.y * r_ab.y;
    let mu = params.h * vr / (r2 + params.eta2);   // eq 34
    let c_bar = 0.5 * (qa.w + qb.w);
    let rho_bar = 0.5 * (qa.x + qb.x);
    let pi_approach = (-alpha * c_bar * mu + beta * mu * mu) / rho_bar;
    let pi = select(0.0, pi_approach, vr < 0.0);
    var pressure = qa.y + qb.y;
    if WITH_RIEMANN {
        pressure = riemann_pressure(qa, qb, vr, r2, limiter);
    }
    var s = pressure + pi;
    if WITH_TENSILE {
        let f = kernel_w(sqrt(r2), params) * params.tensile_inv_w_dx;
        let f2 = f * f;
        s += (tensile_r(qa.y) + tensile_r(qb.y)) * (f2 * f2);
    }
    return vec3<f32>(grad * (qb.z * s), abs(mu));
}

// The app's push/pull tool (src/sim/pointer.rs, after Lague 2023): inside radius R of
// the centre c, w = 1 - r / R and a = w (S (c - x) / r - gamma v), gamma = sqrt(|S| / R).
fn pointer_accel(p: vec2<f32>, v: vec2<f32>) -> vec2<f32> {
    let strength = params.pointer_strength;
    let radius = params.pointer_radius;
    let d = params.pointer_centre - p;
    let r2 = d.x * d.x + d.y * d.y;
    if strength == 0.0 || r2 >= radius * radius {
        return vec2<f32>(0.0);
    }
    let r = sqrt(r2);
    let w = 1.0 - r / radius;
    let towards = select(vec2<f32>(0.0), d / r, r > 0.0);
    let gamma = sqrt(abs(strength) / radius);
    return w * (strength * towards - gamma * v);
}

// (acc, mu_max) of particle a from the fluid pairs, with gravity and the pointer tool;
// the drift correction's fluid sums into `drift` (WITH_XSPH, WITH_SHIFTING).
fn fluid_forces(a: u32, cell: u32, drift: ptr<function, DriftSums>) -> vec3<f32> {
    let pva = pos_vel[a];
    let pa = pva.xy;
    let va = pva.zw;
    let qa = props[a];
    let support2 = params.support * params.support;
    var sum = vec2<f32>(0.0);
    var mu_abs_max = 0.0;
    let scan = fluid_scan(cell);
    for (var y = scan.first_row; y <= scan.last_row; y++) {
        let span = scan_row(scan, y);
        for (var b = span.x; b < span.y; b++) {
            let pvb = pos_vel[b];
            let r_ab = pa - pvb.xy;
            let r2 = r_ab.x * r_ab.x + r_ab.y * r_ab.y;
            if r2 >= support2 {
                continue;
            }
            let qb = props[b];
            let pair = momentum_pair(r_ab, r2, va - pvb.zw, qa, qb, params.alpha, params.beta, params.riemann_limiter);
            sum -= pair.xy;
            mu_abs_max = max(mu_abs_max, pair.z);
            if WITH_XSPH {
                let rho_bar = 0.5 * (qa.x + qb.x);
                let w = kernel_w(sqrt(r2), params);
                (*drift).xsph += (pvb.zw - va) * (qb.z / rho_bar * w);
            }
            if WITH_SHIFTING {
                (*drift).conc += concentration_term(r_ab, r2, qb.z / qb.x);
            }
        }
    }
    return vec3<f32>(sum + params.gravity + pointer_accel(pa, va), mu_abs_max);
}

// Eq 41 summed over the wall particles near p:
// f = D ((r0/r)^p1 - (r0/r)^p2) r_vec / r^2 for r < r0.
fn wall_force(p: vec2<f32>, cell: u32) -> vec2<f32> {
    let r0_2 = params.lj_r0 * params.lj_r0;
    let p1 = params.lj_p1;
    let p2 = params.lj_p2;
    // Even whole exponents: (r0/r)^p = ((r0/r)^2)^(p/2), no square root (as the CPU).
    let even = p1 >= 2.0 && p1 <= 32.0 && fract(0.5 * p1) == 0.0 && p2 >= 2.0 && p2 <= 32.0 && fract(0.5 * p2) == 0.0;
    var f = vec2<f32>(0.0);
    let scan = wall_scan(cell);
    for (var y = scan.first_row; y <= scan.last_row; y++) {
        let span = scan_row(scan, y);
        for (var w = span.x; w < span.y; w++) {
            let r_vec = p - wall_pos[w];
            let r2 = r_vec.x * r_vec.x + r_vec.y * r_vec.y;
            if r2 < r0_2 && r2 > 1e-12 * r0_2 {
                var repulsion: f32;
                if even {
                    let ratio2 = r0_2 / r2;
                    repulsion = pow_exponent(ratio2, 0.5 * p1) - pow_exponent(ratio2, 0.5 * p2);
                } else {
                    let ratio = params.lj_r0 / sqrt(r2);
                    repulsion = pow(ratio, p1) - pow(ratio, p2);
                }
                f += r_vec * (params.lj_strength * repulsion / r2);
            }
        }
    }
    return f;
}

@compute @workgroup_size(WG_SIZE)
fn forces(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let a = linear_index(wid, nwg, lid);
    let valid = a < params.n_particles;
    var check = IDLE_STEP_CHECK;
    if valid {
        let pa = pos_vel[a].xy;
        let cell = cell_index(pa, params);
        var drift = DriftSums(vec2<f32>(0.0), vec3<f32>(0.0), 0.0);
        let d = fluid_forces(a, cell, &drift);
        var acc_a = d.xy;
        if WITH_LJ_WALLS {
            let lj = wall_force(pa, cell);
            acc_a += lj;
            wall_push[a] = lj;
        }
        check = store_particle(a, acc_a, d.z, drift);
    }
    write_step_partial(wid, nwg, lid, a, valid, check);
}

// Writes particle a's acc (m/s^2), mu_max (m/s) and, where the scene has one, its drift
// correction (m/s); returns what the step check reads of it (props.x is the density
// the forces saw).
fn store_particle(a: u32, acc_a: vec2<f32>, mu_a: f32, drift: DriftSums) -> StepCheck {
    let pva = pos_vel[a];
    acc[a] = acc_a;
    mu_max[a] = mu_a;
    if WITH_XSPH || WITH_SHIFTING {
        xsph[a] = drift_correction(drift, pva.zw);
    }
    return StepCheck(acc_a, drho[a], mu_a, props[a].x, pva.xy);
}

// This workgroup's step-check partial (every thread calls it: barriers), of the
// values just written; props.x is the density the forces saw.
fn write_step_partial(wid: vec3<u32>, nwg: vec3<u32>, lid: u32, a: u32, valid: bool, check: StepCheck) {
    let partial = step_check_partial(lid, a, valid, check, params);
    let group = wid.y * nwg.x + wid.x;
    if lid == 0u && group < arrayLength(&partials) {
        partials[group] = partial;
    }
}

// (acc, mu_max) of particle a from the dynamic wall particles near it: eq 32-34 with
// v_w = 0, the same pair term as `fluid_forces` (`momentum_pair` on the CPU); with
// WITH_SHIFTING the walls' part of the concentration sums into `drift`
// (`WallGeometry::concentration_term`) and their count within the support.
fn dynamic_wall_forces(a: u32, cell: u32, drift: ptr<function, DriftSums>) -> vec3<f32> {
    let pva = pos_vel[a];
    let pa = pva.xy;
    let va = pva.zw;
    let qa = props[a];
    let support2 = params.support * params.support;
    // DualSPHysics' ViscoBoundFactor: the walls' share of the viscosity.
    let alpha = params.alpha * params.wall_viscosity_factor;
    let beta = params.beta * params.wall_viscosity_factor;
    var sum = vec2<f32>(0.0);
    var mu_abs_max = 0.0;
    // Summed apart and added to the fluid's, as the CPU does.
    var wall_conc = vec3<f32>(0.0);
    let scan = wall_scan(cell);
    for (var y = scan.first_row; y <= scan.last_row; y++) {
        let span = scan_row(scan, y);
        for (var w = span.x; w < span.y; w++) {
            let pw = walls[w];
            let r_aw = pa - pw.pos;
            let r2 = r_aw.x * r_aw.x + r_aw.y * r_aw.y;
            if r2 >= support2 {
                continue;
            }
            // v_aw = v_a - v_w (0 but on a moving obstacle).
            // The Riemann solver's fluid-wall pairs: no dissipation (`Riemann::for_walls`).
            let qw = wall_props[w];
            let pair = momentum_pair(r_aw, r2, va - pw.vel, qa, qw, alpha, beta, 0.0);
            sum -= pair.xy;
            mu_abs_max = max(mu_abs_max, pair.z);
            if WITH_SHIFTING {
                wall_conc += concentration_term(r_aw, r2, qw.z / qw.x);
                (*drift).near_walls += 1.0;
            }
        }
    }
    if WITH_SHIFTING {
        (*drift).conc += wall_conc;
    }
    return vec3<f32>(sum, mu_abs_max);
}

@compute @workgroup_size(WG_SIZE)
fn forces_dynamic(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let a = linear_index(wid, nwg, lid);
    let valid = a < params.n_particles;
    var check = IDLE_STEP_CHECK;
    if valid {
        let pa = pos_vel[a].xy;
        let cell = cell_index(pa, params);
        var drift = DriftSums(vec2<f32>(0.0), vec3<f32>(0.0), 0.0);
        let d = fluid_forces(a, cell, &drift);
        let w = dynamic_wall_forces(a, cell, &drift);
        wall_push[a] = w.xy;
        check = store_particle(a, d.xy + w.xy, max(d.z, w.z), drift);
    }
    write_step_partial(wid, nwg, lid, a, valid, check);
}
