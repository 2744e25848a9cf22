// Drift-correction pass: XSPH (eq 40, PHYSICS.md "XSPH") and particle shifting (S1-S4,
// docs/pressure.md "Particle shifting"; Lind et al. 2012, Skillen et al. 2013,
// DualSPHysics' free-surface ramp). CPU twin: `xsph::pair_term` and
// `shifting::Concentration` summed in `forces` of src/sim/forces.rs (with
// `WallGeometry::concentration_term` for the walls), `shifting::velocity`; Rust twin:
// src/gpu/xsph.rs. Recorded only when eps > 0 or shifting is on. One thread per
// particle a on data sorted by cell, the neighbours b within the support in the
// (2 reach + 1)^2 cells around a's cell (self included, whose terms are zero):
//   xsph_a = eps sum_b (m_b / rhobar_ab) (v_b - v_a) W_ab,  rhobar_ab = (rho_a + rho_b) / 2
//   grad C_a = sum_b (m_b / rho_b) grad_a W_ab,  div r_a = - sum_b (m_b / rho_b) r_ab . grad_a W_ab
//   u_s = -A h |v_a| f(div r_a) grad C_a,  f = 0 below T, min(1, (div r - T) / (2 - T)) above
// written as their sum, the velocity the drift adds to v. The shifting sums take the
// dynamic wall particles too (WITH_WALLS), with their (rho, m) from dynamic_walls.wgsl;
// a particle with a wall particle within its support is shifted only with
// FLAG_SHIFT_NEAR_WALLS (`shifting.near_walls`). Without walls the wall bindings hold
// one-element placeholders.
// The densities are those the forces see (props, written by the density pass).

// eps > 0 (Rust: `xsph::WITH_XSPH`).
override WITH_XSPH: bool = true;
// shifting.coefficient > 0 (Rust: `xsph::WITH_SHIFTING`).
override WITH_SHIFTING: bool = false;
// The shifting sums take dynamic wall particles (Rust: `xsph::WITH_WALLS`).
override WITH_WALLS: bool = false;

@group(0) @binding(0) var<uniform> params: SimParams;
// pos.xy (m), vel.xy (m/s) of each sorted particle.
@group(0) @binding(1) var<storage, read> pos_vel: array<vec4<f32>>;
// (rho kg/m^2, P/rho^2, m kg/m, c m/s), written by the density pass.
@group(0) @binding(2) var<storage, read> props: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read> cell_start: array<u32>;
@group(0) @binding(4) var<storage, read_write> xsph: array<vec2<f32>>;  // m/s
// Dynamic wall particles sorted by cell on the fluid's grid, their (rho, P/rho^2, m, c)
// and cell starts.
@group(0) @binding(5) var<storage, read> walls: array<WallParticle>;
@group(0) @binding(6) var<storage, read> wall_props: array<vec4<f32>>;
@group(0) @binding(7) var<storage, read> wall_cell_start: array<u32>;

// (grad C.x, grad C.y, div r) of one neighbour (S2-S3), `Concentration::add`.
fn concentration_term(r_ab: vec2<f32>, r2: f32, volume: f32) -> vec3<f32> {
    let g = kernel_grad_factor(sqrt(r2), params) * volume;
    return vec3<f32>(r_ab * g, -r2 * g);
}

// The walls' part of the shifting sums at pa (`WallGeometry::concentration_term`),
// and the number of wall particles within the support.
fn wall_concentration(pa: vec2<f32>, cell: u32) -> vec4<f32> {
    let support2 = params.support * params.support;
    let bx = scan_box(cell, params);
    var c = vec4<f32>(0.0);
    for (var y = bx.z; y <= bx.w; y++) {
        let row = y * params.grid_dims.x;
        let end = wall_cell_start[row + bx.y + 1u];
        for (var w = wall_cell_start[row + bx.x]; w < end; w++) {
            let r_aw = pa - walls[w].pos;
            let r2 = r_aw.x * r_aw.x + r_aw.y * r_aw.y;
            if r2 >= support2 {
                continue;
            }
            let q = wall_props[w];
            c += vec4<f32>(concentration_term(r_aw, r2, q.z / q.x), 1.0);
        }
    }
    return c;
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

@compute @workgroup_size(WG_SIZE)
fn xsph_correction(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let a = linear_index(wid, nwg, lid);
    if a >= params.n_particles {
        return;
    }
    let pva = pos_vel[a];
    let pa = pva.xy;
    let va = pva.zw;
    let rho_a = props[a].x;
    let support2 = params.support * params.support;
    let cell = cell_index(pa, params);
    let scan = scan_box(cell, params);
    let x0 = scan.x;
    let x1 = scan.y;
    let y0 = scan.z;
    let y1 = scan.w;
    var sum = vec2<f32>(0.0);
    var conc = vec3<f32>(0.0);
    for (var y = y0; y <= y1; y++) {
        let row = y * params.grid_dims.x;
        let end = cell_start[row + x1 + 1u];
        for (var b = cell_start[row + x0]; b < end; b++) {
            let pvb = pos_vel[b];
            let r_ab = pa - pvb.xy;
            let r2 = r_ab.x * r_ab.x + r_ab.y * r_ab.y;
            if r2 >= support2 {
                continue;
            }
            let qb = props[b];
            if WITH_XSPH {
                let rho_bar = 0.5 * (rho_a + qb.x);
                let w = kernel_w(sqrt(r2), params);
                sum += (pvb.zw - va) * (qb.z / rho_bar * w);
            }
            if WITH_SHIFTING {
                conc += concentration_term(r_ab, r2, qb.z / qb.x);
            }
        }
    }
    var correction = sum * params.xsph_eps;
    if WITH_SHIFTING {
        var near_wall = false;
        if WITH_WALLS {
            let cw = wall_concentration(pa, cell);
            conc += cw.xyz;
            near_wall = cw.w > 0.0;
        }
        // `shifting.near_walls` off: no shift within a support of the walls.
        if !near_wall || (params.flags & FLAG_SHIFT_NEAR_WALLS) != 0u {
            correction += shift_velocity(conc, va);
        }
    }
    xsph[a] = correction;
}
