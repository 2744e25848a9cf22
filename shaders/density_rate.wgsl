// Density pass (docs/physics.md "Density"; CPU twin: `density_pass` in
// src/sim/density_rate.rs, with `WallGeometry::fluid_term` in
// src/sim/dynamic_boundary.rs for the walls' part; Rust twin: src/gpu/density_rate.rs).
// One thread per particle a, on data sorted by cell; the neighbours b are the particles
// within the support found in the (2 reach + 1)^2 cells around a's cell (`cell_start`),
// self included, as the CPU's lists hold them. By `params.density_mode`:
// - continuity (eq 25): drho_a = sum_b m_b v_ab . grad_a W_ab
//   + delta h c0 sum_b psi_ab . grad_a W_ab m_b / rho_b (delta-SPH, when delta > 0),
//   psi_ab = 2 (rho_a - rho_b - rho_ab^H) r_ab / (|r_ab|^2 + eta^2), rho_ab^H =
//   ddt_hydro . r_ab the hydrostatic part of Fourtakas et al. (2019), zero for
//   Molteni & Colagrossi (2009); rho_out is not written;
// - summation (eq 8): rho_out_a = sum_b m_b W_ab, drho_a = 0; with
//   FLAG_FREE_SURFACE_SUMMATION max(that, rho0) (eq 8a).
// With WITH_ADVANCE (continuity, the symplectic Euler step's `Eval::AdvanceDensity`,
// once the pass "sph.advance_density") it also advances a's own density with the
// rate just summed and the dt of the step being taken, rho_out_a = rho_a + dt drho_a
// (eq 49's density; into rho_out, not rho: the other threads read rho_b). The first
// evaluation, before any step, runs with the stored step's dt = 0 (rho_out = rho).
// In every mode it then packs the EOS terms of the density the forces see
// (rho_out_a where written, else rho_a: the leapfrog's predicted or the state's),
// props_a = (rho, P/rho^2, m, c) (eq 35/36, the CPU's force pack; once the pass
// "sph.eos").
// With WITH_DYNAMIC_WALLS (the scene has dynamic walls) it adds the dynamic wall
// particles' part of the same sum (they are
// at rest and take no part in the diffusion term), found in their own cell starts on
// the same grid: sum_w m_w v_a . grad_a W_aw (eq 25) or sum_w m_w W_aw (eq 8). It
// binds eleven storage buffers (within `gpu::STORAGE_BUFFERS_NEEDED`): the
// walls come as one array of `WallParticle` (pos, rho, mass), not three.
// The same f32 pair terms as the CPU's scalar loops; only the summation order differs.

// The scene has dynamic walls (Rust: `density_rate::WITH_DYNAMIC_WALLS`).
override WITH_DYNAMIC_WALLS: bool = false;
// The Riemann solver's pressure-jump term (R4 of src/sim/riemann.rs), continuity only
// (Rust: `density_rate::WITH_RIEMANN`).
override WITH_RIEMANN: bool = false;
// The density advance (Rust: `density_rate::WITH_ADVANCE`), continuity only.
override WITH_ADVANCE: bool = false;
// The continuity's velocity terms, fluid and walls, read the transport velocity
// v + dv, dv the last evaluation's drift correction in `drift` (continuity with XSPH or
// shifting: `sim::transport_continuity`; Rust: `density_rate::WITH_TRANSPORT`).
override WITH_TRANSPORT: bool = false;

@group(0) @binding(0) var<uniform> params: SimParams;
// pos.xy (m), vel.xy (m/s) of each sorted particle.
@group(0) @binding(1) var<storage, read> pos_vel: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read> rho: array<f32>;     // kg/m^2
@group(0) @binding(3) var<storage, read> mass: array<f32>;    // kg/m
@group(0) @binding(4) var<storage, read> cell_start: array<u32>;
@group(0) @binding(5) var<storage, read_write> drho: array<f32>;     // kg/(m^2 s)
@group(0) @binding(6) var<storage, read_write> rho_out: array<f32>;  // kg/m^2
// Read only WITH_DYNAMIC_WALLS (else one-element placeholders): the dynamic wall
// particles, sorted by cell, and their cell starts.
@group(0) @binding(7) var<storage, read> walls: array<WallParticle>;
@group(0) @binding(8) var<storage, read> wall_cell_start: array<u32>;
// The step being taken (its dt, s, read WITH_ADVANCE) and the EOS terms this pass
// packs for the forces, (rho kg/m^2, P/rho^2 m^4/(kg s^2), m kg/m, c m/s).
@group(0) @binding(9) var<storage, read> taken: Step;
@group(0) @binding(10) var<storage, read_write> props: array<vec4<f32>>;
// Read only WITH_TRANSPORT (else a one-element placeholder): the last evaluation's
// drift correction of each sorted particle, m/s.
@group(0) @binding(11) var<storage, read> drift: array<vec2<f32>>;

// The velocity particle i's continuity terms read, m/s: v, or v + dv WITH_TRANSPORT
// (the CPU's `pack_transport`).
fn moving_velocity(i: u32) -> vec2<f32> {
    if WITH_TRANSPORT {
        return pos_vel[i].zw + drift[i];
    }
    return pos_vel[i].zw;
}

// P from the EOS as the CPU's pack holds it: (P / rho^2) rho^2 (eq 35/36).
fn pack_pressure(rho: f32) -> f32 {
    let q = eos_pressure(rho, params) / (rho * rho);
    return q * (rho * rho);
}

// The fluid pairs' sum of particle a: eq 8 (summation) or eq 25 with the delta-SPH
// term and, WITH_RIEMANN, the Riemann solver's rho_a / (rho0 c0) sum_b (m_b / rho_b)
// (P_a - P_b - rho0 g . r_ab) dW/dr (R4-R5, `Riemann::continuity_pair`) (continuity).
fn fluid_sum(a: u32, cell: u32) -> f32 {
    let pa = pos_vel[a].xy;
    let va = moving_velocity(a);
    let rho_a = rho[a];
    let support2 = params.support * params.support;
    let summation = params.density_mode == DENSITY_SUMMATION;
    // delta h c0, as the CPU's `DensityParams::diffusion`.
    let diffusion = params.density_diffusion * params.h * params.c0;
    var sum = 0.0;
    var diff = 0.0;
    var jump = 0.0;
    var p_a = 0.0;
    // (R5): rho0 g, Pa/m, when the hydrostatic correction is on.
    var hydro = vec2<f32>(0.0);
    if WITH_RIEMANN {
        p_a = pack_pressure(rho_a);
        if params.riemann_on == 2u {
            hydro = params.gravity * params.rest_density;
        }
    }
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
            let m_b = mass[b];
            let r = sqrt(r2);
            if summation {
                sum += m_b * kernel_w(r, params);
            } else {
                let grad_factor = kernel_grad_factor(r, params);
                let grad = r_ab * grad_factor;
                let v_ab = va - moving_velocity(b);
                sum += m_b * (v_ab.x * grad.x + v_ab.y * grad.y);
                if diffusion > 0.0 {
                    let rho_b = rho[b];
                    // Fourtakas et al. (2019) eq 14: the dynamic part rho_ab - rho_ab^H
                    // (ddt_hydro = 0: Molteni-Colagrossi).
                    let rho_ab = (rho_a - rho_b) - (params.ddt_hydro.x * r_ab.x + params.ddt_hydro.y * r_ab.y);
                    let psi_dot_grad = 2.0 * rho_ab * (r_ab.x * grad.x + r_ab.y * grad.y) / (r2 + params.eta2);
                    diff += psi_dot_grad * m_b / rho_b;
                }
                if WITH_RIEMANN {
                    let rho_b = rho[b];
                    let hydrostatic = hydro.x * r_ab.x + hydro.y * r_ab.y;
                    jump += m_b / rho_b * ((p_a - pack_pressure(rho_b)) - hydrostatic) * (r * grad_factor);
                }
            }
        }
    }
    if summation {
        return sum;
    }
    if WITH_RIEMANN {
        return sum + diffusion * diff + rho_a / (params.rest_density * params.c0) * jump;
    }
    return sum + diffusion * diff;
}

// The dynamic walls' part of particle a's sum (`WallGeometry::fluid_term`):
// sum_w m_w W_aw (eq 8) or sum_w m_w (v_a - v_w) . grad_a W_aw (eq 25), v_a the
// transport velocity v_a + dv_a WITH_TRANSPORT.
fn wall_sum(a: u32, cell: u32) -> f32 {
    let pa = pos_vel[a].xy;
    let va = moving_velocity(a);
    let support2 = params.support * params.support;
    let summation = params.density_mode == DENSITY_SUMMATION;
    var sum = 0.0;
    let scan = wall_scan(cell);
    for (var y = scan.first_row; y <= scan.last_row; y++) {
        let span = scan_row(scan, y);
        for (var w = span.x; w < span.y; w++) {
            let pw = walls[w];
            let r_aw = pa - pw.pos;
            let r2 = r_aw.x * r_aw.x + r_aw.y * r_aw.y;
            if r2 < support2 {
                let r = sqrt(r2);
                if summation {
                    sum += pw.mass * kernel_w(r, params);
                } else {
                    let grad = r_aw * kernel_grad_factor(r, params);
                    sum += pw.mass * ((va.x - pw.vel.x) * grad.x + (va.y - pw.vel.y) * grad.y);
                }
            }
        }
    }
    return sum;
}

fn store(a: u32, value: f32) {
    var seen = rho[a];
    if params.density_mode == DENSITY_SUMMATION {
        seen = value;
        // Eq 8a (`density.free_surface`): the sum normalised by the lattice's, and a
        // support the free surface cuts reads rho0.
        if (params.flags & FLAG_FREE_SURFACE_SUMMATION) != 0u {
            seen = max(seen * params.summation_scale, params.rest_density);
        }
        rho_out[a] = seen;
        drho[a] = 0.0;
    } else {
        drho[a] = value;
        if WITH_ADVANCE {
            // dt = 0 (the first evaluation, a step not taken) keeps rho exactly, even
            // where the rate is not finite (the step check reports that).
            if taken.dt != 0.0 {
                seen = rho[a] + value * taken.dt;
            }
            rho_out[a] = seen;
        }
    }
    props[a] = vec4<f32>(seen, eos_pressure(seen, params) / (seen * seen), mass[a], eos_sound_speed(seen, params));
}

@compute @workgroup_size(WG_SIZE)
fn density_rate(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let a = linear_index(wid, nwg, lid);
    if a >= params.n_particles {
        return;
    }
    let cell = cell_index(pos_vel[a].xy, params);
    var value = fluid_sum(a, cell);
    if WITH_DYNAMIC_WALLS {
        // The fluid's sum, then the walls' (`rate + wall_terms[a]` on the CPU).
        value += wall_sum(a, cell);
    }
    store(a, value);
}
