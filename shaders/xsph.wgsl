// XSPH correction pass (eq 40, PHYSICS.md "XSPH"; CPU twin: `xsph::pair_term` summed
// in `forces` of src/sim/forces.rs; Rust twin: src/gpu/xsph.rs). Recorded only when
// eps > 0. One thread per particle a on data sorted by cell, the neighbours b within
// the support in the (2 reach + 1)^2 cells around a's cell (self included, whose term
// is zero):
//   xsph_a = eps sum_b (m_b / rhobar_ab) (v_b - v_a) W_ab,  rhobar_ab = (rho_a + rho_b) / 2
// with the densities the forces see (props, written by "sph.eos").

@group(0) @binding(0) var<uniform> params: SimParams;
// pos.xy (m), vel.xy (m/s) of each sorted particle.
@group(0) @binding(1) var<storage, read> pos_vel: array<vec4<f32>>;
// (rho kg/m^2, P/rho^2, m kg/m, c m/s), written by "sph.eos".
@group(0) @binding(2) var<storage, read> props: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read> cell_start: array<u32>;
@group(0) @binding(4) var<storage, read_write> xsph: array<vec2<f32>>;  // m/s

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
            let rho_bar = 0.5 * (rho_a + qb.x);
            let w = kernel_w(sqrt(r2), params);
            sum += (pvb.zw - va) * (qb.z / rho_bar * w);
        }
    }
    xsph[a] = sum * params.xsph_eps;
}
