// Dynamic boundary particles (Crespo, Gomez-Gesteira & Dalrymple 2007; docs/physics.md
// "Boundaries"; CPU twin: `DynamicWalls` in src/sim/dynamic_boundary.rs; Rust twin:
// src/gpu/dynamic_walls.rs): wall layers at fixed positions whose density evolves like
// the fluid's, so their EOS pressure pushes the fluid back through eq 32. The wall
// particles are sorted once by cell of the fluid's grid (`wall_cell_start`: they never
// move); the fluid is the sorted state of this step (`pos_vel`, `mass`, `cell_start`).
// One thread per wall particle w (the count is the length of `walls`):
// - `wall_density_rate` (eq 25, the walls at rest): drho_w = sum_b m_b (0 - v_b) . grad_w W_wb
//   over the fluid b within the support (`dynamic_boundary::continuity_rate`; WALL_DRIFT:
//   v_b + dv_b, the transport velocity of `sim::transport_continuity`); with
//   WALL_RATE_ADVANCE (the symplectic Euler step's `Eval::AdvanceDensity`) it then
//   advances the wall's own density with it, rho_w += dt drho_w, and packs its EOS
//   terms (once a pass "sph.wall_advance_eos" of its own, after the fluid's density
//   pass, which reads the walls' positions, velocities and masses, not their density);
// - `wall_summation` (eq 8): rho_w = sum_b m_b W_wb over the fluid, then over the walls
//   (self included), with its EOS terms into `wall_props` and drho_w = 0; committed
//   into `walls` by `wall_commit_density` (a second pass: `walls` is what this one reads)
//   (`dynamic_boundary::summation`);
// - the EOS terms the force pass reads, wall_props = (rho, P/rho^2, m, c) (eq 35/36,
//   P floored at 0: a wall never pulls fluid onto itself; `DynamicWalls::pack`), at
//   `wall_eos`, by WALL_DENSITY: rho_w (a plain evaluation); rho_w + dt/2 drho_w (the
//   leapfrog predictor; the stored drho_w is kept in `wall_drho_prev` before
//   `wall_density_rate` overwrites it);
// - `wall_half_kick`: rho_w += dt/2 drho_w, the leapfrog's first half kick;
//   `wall_leapfrog_kick`: the second, or, for a step not taken (dt = 0: past the
//   target or after a failure), drho_w restored from `wall_drho_prev`, so the stored
//   derivative stays the state's (`DynamicWalls::kick_density`).
// - `wall_mdbc` (mDBC, English et al. 2022, eq 10-13; `dynamic_boundary::mdbc_density`):
//   rho_w from the fluid at the wall's ghost node r_g (its mirror into the tank, in
//   `ghosts`): the linear moving-least-squares fit of rho_b - rho0 about r_g over the
//   fluid within the support (weights V_b W, offsets in units of half the support),
//   extrapolated to r_w; the Shepard sum where the fit is singular; rho0 with no fluid;
//   then its EOS terms. It replaces eq 25 for the walls (drho_w stays 0).
// The walls' part of the fluid's density and forces: `density_rate` with
// WITH_DYNAMIC_WALLS in density_rate.wgsl and `forces_dynamic` in forces.wgsl. Same f32 expressions as the CPU.

@group(0) @binding(0) var<uniform> params: SimParams;
// The fluid, sorted by cell: pos.xy (m), vel.xy (m/s) the passes see, mass (kg/m).
@group(0) @binding(1) var<storage, read> pos_vel: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read> mass: array<f32>;
@group(0) @binding(3) var<storage, read> cell_start: array<u32>;
// The wall particles, sorted by cell on the host (again between steps where an
// obstacle moves), and their cell starts on the fluid's grid.
@group(0) @binding(4) var<storage, read_write> walls: array<WallParticle>;
@group(0) @binding(5) var<storage, read> wall_cell_start: array<u32>;
@group(0) @binding(6) var<storage, read_write> wall_drho: array<f32>;      // kg/(m^2 s)
// (rho kg/m^2, P/rho^2 m^4/(kg s^2), m kg/m, c m/s): what the force pass reads.
@group(0) @binding(7) var<storage, read_write> wall_props: array<vec4<f32>>;
@group(0) @binding(8) var<storage, read> step: Step;                       // step.dt, s
@group(0) @binding(9) var<storage, read_write> wall_drho_prev: array<f32>; // kg/(m^2 s)
// `wall_mdbc` only: the fluid's density as the passes see it, and each wall's ghost node.
@group(0) @binding(10) var<storage, read> fluid_rho: array<f32>;          // kg/m^2
@group(0) @binding(11) var<storage, read> ghosts: array<vec2<f32>>;       // m

// `wall_density_rate` advances the density (Rust: `dynamic_walls::WALL_RATE_ADVANCE`).
override WALL_RATE_ADVANCE: bool = false;
// `wall_density_rate` reads the fluid's transport velocity v_b + dv_b, dv the last
// evaluation's drift correction in `drift` (`sim::transport_continuity`; Rust:
// `dynamic_walls::WALL_DRIFT`); without it v_b.
override WALL_DRIFT: bool = false;
// `wall_density_rate` only: the fluid's drift correction, sorted, m/s (read WALL_DRIFT,
// else a one-element placeholder).
@group(0) @binding(12) var<storage, read> drift: array<vec2<f32>>;

// (rho, P/rho^2, m, c) of a wall particle of density r (kg/m^2) and mass m (kg/m).
fn wall_props_of(r: f32, m: f32) -> vec4<f32> {
    let p = max(eos_pressure(r, params), 0.0);
    return vec4<f32>(r, p / (r * r), m, eos_sound_speed(r, params));
}

// The fluid's part of a wall particle's density at pw moving at vw: sum_b m_b W_wb
// (eq 8, `summation`) or its rate sum_b m_b (v_w - v_b) . grad_w W_wb (eq 25), over the
// fluid b within the support in the cells around `cell`; v_b + dv_b with `with_drift`.
fn fluid_sum(pw: vec2<f32>, vw: vec2<f32>, cell: u32, summation: bool, with_drift: bool) -> f32 {
    let support2 = params.support * params.support;
    var sum = 0.0;
    let scan = fluid_scan(cell);
    for (var y = scan.first_row; y <= scan.last_row; y++) {
        let span = scan_row(scan, y);
        for (var b = span.x; b < span.y; b++) {
            let pvb = pos_vel[b];
            let r_wb = pw - pvb.xy;
            let r2 = r_wb.x * r_wb.x + r_wb.y * r_wb.y;
            if r2 < support2 {
                if summation {
                    sum += mass[b] * kernel_w(sqrt(r2), params);
                } else {
                    let grad = r_wb * kernel_grad_factor(sqrt(r2), params);
                    var vb = pvb.zw;
                    if with_drift {
                        vb = vb + drift[b];
                    }
                    sum += mass[b] * ((vw.x - vb.x) * grad.x + (vw.y - vb.y) * grad.y);
                }
            }
        }
    }
    return sum;
}

@compute @workgroup_size(WG_SIZE)
fn wall_density_rate(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let w = linear_index(wid, nwg, lid);
    if w >= arrayLength(&walls) {
        return;
    }
    let pw = walls[w].pos;
    let rate = fluid_sum(pw, walls[w].vel, cell_index(pw, params), false, WALL_DRIFT);
    wall_drho[w] = rate;
    if WALL_RATE_ADVANCE {
        let r = walls[w].rho + step.dt * rate;
        walls[w].rho = r;
        wall_props[w] = wall_props_of(r, walls[w].mass);
    }
}

@compute @workgroup_size(WG_SIZE)
fn wall_summation(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let w = linear_index(wid, nwg, lid);
    if w >= arrayLength(&walls) {
        return;
    }
    let pw = walls[w].pos;
    let support2 = params.support * params.support;
    let cell = cell_index(pw, params);
    // m_b W_wb over the fluid (eq 8) ...
    var sum = fluid_sum(pw, vec2<f32>(0.0), cell, true, false);
    // ... then over the walls, self included.
    let scan = wall_scan(cell);
    for (var y = scan.first_row; y <= scan.last_row; y++) {
        let span = scan_row(scan, y);
        for (var b = span.x; b < span.y; b++) {
            let wb = walls[b];
            let r_wb = pw - wb.pos;
            let r2 = r_wb.x * r_wb.x + r_wb.y * r_wb.y;
            if r2 < support2 {
                sum += wb.mass * kernel_w(sqrt(r2), params);
            }
        }
    }
    wall_props[w] = wall_props_of(sum, walls[w].mass);
    wall_drho[w] = 0.0;
}

@compute @workgroup_size(WG_SIZE)
fn wall_commit_density(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let w = linear_index(wid, nwg, lid);
    if w >= arrayLength(&walls) {
        return;
    }
    walls[w].rho = wall_props[w].x;
}

// Where `wall_eos` takes the density it packs (Rust: `dynamic_walls::WALL_DENSITY`,
// one pipeline each): rho_w as it is, or the leapfrog predictor's rho_w + dt/2 drho_w
// (keeping drho_w in `wall_drho_prev`).
const WALL_DENSITY_PLAIN: u32 = 0u;
const WALL_DENSITY_PREDICT: u32 = 1u;
override WALL_DENSITY: u32 = WALL_DENSITY_PLAIN;

@compute @workgroup_size(WG_SIZE)
fn wall_eos(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let w = linear_index(wid, nwg, lid);
    if w >= arrayLength(&walls) {
        return;
    }
    let p = walls[w];
    var r = p.rho;
    if WALL_DENSITY == WALL_DENSITY_PREDICT {
        let d = wall_drho[w];
        wall_drho_prev[w] = d;
        let half = 0.5 * step.dt;
        r = p.rho + half * d;
    }
    wall_props[w] = wall_props_of(r, p.mass);
}

@compute @workgroup_size(WG_SIZE)
fn wall_half_kick(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let w = linear_index(wid, nwg, lid);
    if w >= arrayLength(&walls) {
        return;
    }
    let half = 0.5 * step.dt;
    walls[w].rho = walls[w].rho + half * wall_drho[w];
}

@compute @workgroup_size(WG_SIZE)
fn wall_leapfrog_kick(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let w = linear_index(wid, nwg, lid);
    if w >= arrayLength(&walls) {
        return;
    }
    let dt = step.dt;
    if dt > 0.0 {
        let half = 0.5 * dt;
        walls[w].rho = walls[w].rho + half * wall_drho[w];
    } else {
        wall_drho[w] = wall_drho_prev[w];
    }
}

@compute @workgroup_size(WG_SIZE)
fn wall_mdbc(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let w = linear_index(wid, nwg, lid);
    if w >= arrayLength(&walls) {
        return;
    }
    let g = ghosts[w];
    let support2 = params.support * params.support;
    let unit = 0.5 * params.support;
    // The fit of rho_b - rho0 about the ghost node (common.wgsl's mls_add, mls_fit).
    var s: array<f32, 16>;
    for (var k = 0u; k < 16u; k++) {
        s[k] = 0.0;
    }
    var count = 0u;
    let scan = fluid_scan(cell_index(g, params));
    for (var y = scan.first_row; y <= scan.last_row; y++) {
        let span = scan_row(scan, y);
        for (var i = span.x; i < span.y; i++) {
            let d = pos_vel[i].xy - g;
            let r2 = d.x * d.x + d.y * d.y;
            if r2 < support2 {
                let rho_i = fluid_rho[i];
                let vw = mass[i] / rho_i * kernel_w(sqrt(r2), params);
                mls_add(&s, d / unit, vw, rho_i - params.rest_density);
                count += 1u;
            }
        }
    }
    var r = params.rest_density;
    if count >= 1u && s[0] > 0.0 {
        let fit = mls_fit(s, count);
        let off = (walls[w].pos - g) / unit;
        r = params.rest_density + fit.x + fit.y * off.x + fit.z * off.y;
    }
    walls[w].rho = r;
    wall_props[w] = wall_props_of(r, walls[w].mass);
}
