// Time step on the GPU (PHYSICS.md "Time stepping"; CPU twin: `cfl_limit` in
// src/sim/time_step.rs; Rust twin: src/gpu/time_step.rs), so a step needs no round
// trip to the host:
// - `cfl_reduce`: one thread per particle, a workgroup tree reduction to one partial
//   per workgroup: (max |acc|^2, max mu_max, first non-finite index, 0) as u32 bits;
// - `cfl_finish`: one workgroup folds the partials and its thread 0 writes
//   dt = C min(sqrt(h / max|a|), h / (c0 + max mu)) (or the fixed dt when
//   params.dt > 0) with the reduced values into `step`.
// The same reduction reports max |rho / rho0 - 1| of the density the forces saw (the
// compressibility readout and guard), and a non-finite density sets the flag too.
// A NaN never wins a max (as f32::max on the CPU); a non-finite |acc|^2, drho or
// mu_max sets the flag (the index of the first such particle, else NO_INDEX).

// `Step` (common.wgsl): this pass's output.

@group(0) @binding(0) var<uniform> params: SimParams;
@group(0) @binding(1) var<storage, read> acc: array<vec2<f32>>;   // m/s^2
@group(0) @binding(2) var<storage, read> drho: array<f32>;        // kg/(m^2 s)
@group(0) @binding(3) var<storage, read> mu_max: array<f32>;      // m/s
@group(0) @binding(4) var<storage, read_write> partials: array<vec4<u32>>;  // (max |acc|^2 bits, max mu bits, first bad index, max density error bits)
@group(0) @binding(5) var<storage, read_write> step: Step;
@group(0) @binding(6) var<storage, read> rho: array<f32>;         // kg/m^2

var<workgroup> s_acc2: array<f32, WG_SIZE>;
var<workgroup> s_mu: array<f32, WG_SIZE>;
var<workgroup> s_bad: array<u32, WG_SIZE>;
var<workgroup> s_rho_err: array<f32, WG_SIZE>;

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

fn tree_reduce(lid: u32) {
    for (var stride = WG_SIZE / 2u; stride > 0u; stride >>= 1u) {
        workgroupBarrier();
        if lid < stride {
            s_acc2[lid] = max_num(s_acc2[lid], s_acc2[lid + stride]);
            s_mu[lid] = max_num(s_mu[lid], s_mu[lid + stride]);
            s_bad[lid] = min(s_bad[lid], s_bad[lid + stride]);
            s_rho_err[lid] = max_num(s_rho_err[lid], s_rho_err[lid + stride]);
        }
    }
}

@compute @workgroup_size(WG_SIZE)
fn cfl_reduce(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let i = linear_index(wid, nwg, lid);
    var a2 = 0.0;
    var mu = 0.0;
    var bad = NO_INDEX;
    var rho_err = 0.0;
    if i < params.n_particles {
        let a = acc[i];
        a2 = a.x * a.x + a.y * a.y;
        mu = mu_max[i];
        rho_err = abs(rho[i] / params.rest_density - 1.0);
        if !(is_finite(a2) && is_finite(drho[i]) && is_finite(mu) && is_finite(rho_err)) {
            bad = i;
        }
    }
    s_acc2[lid] = max_num(0.0, a2);
    s_mu[lid] = max_num(0.0, mu);
    s_bad[lid] = bad;
    s_rho_err[lid] = max_num(0.0, rho_err);
    tree_reduce(lid);
    let group = wid.y * nwg.x + wid.x;
    if lid == 0u && group < arrayLength(&partials) {
        partials[group] = vec4<u32>(bitcast<u32>(s_acc2[0]), bitcast<u32>(s_mu[0]), s_bad[0], bitcast<u32>(s_rho_err[0]));
    }
}

@compute @workgroup_size(WG_SIZE)
fn cfl_finish(@builtin(local_invocation_index) lid: u32) {
    var a2 = 0.0;
    var mu = 0.0;
    var bad = NO_INDEX;
    var rho_err = 0.0;
    let count = (params.n_particles + WG_SIZE - 1u) / WG_SIZE;
    for (var g = lid; g < min(count, arrayLength(&partials)); g += WG_SIZE) {
        let p = partials[g];
        a2 = max_num(a2, bitcast<f32>(p.x));
        mu = max_num(mu, bitcast<f32>(p.y));
        bad = min(bad, p.z);
        rho_err = max_num(rho_err, bitcast<f32>(p.w));
    }
    s_acc2[lid] = a2;
    s_mu[lid] = mu;
    s_bad[lid] = bad;
    s_rho_err[lid] = rho_err;
    tree_reduce(lid);
    if lid == 0u {
        let max_acc2 = s_acc2[0];
        let max_mu = s_mu[0];
        let h = params.h;
        // dt_cv = h / (c0 + max mu); dt_f = sqrt(h / |a|_max), infinite (never the
        // limit) without forces.
        let dt_cv = h / (params.c0 + max_mu);
        var cfl = dt_cv;
        var limit = 1u;
        if max_acc2 > 0.0 {
            let dt_f = sqrt(h / sqrt(max_acc2));
            if dt_f < dt_cv {
                cfl = dt_f;
                limit = 0u;
            }
        }
        cfl *= params.courant;
        var dt = cfl;
        if params.dt > 0.0 {
            dt = params.dt;
        }
        step = Step(dt, cfl, max_acc2, max_mu, s_bad[0], limit, s_rho_err[0], 0u);
    }
}
