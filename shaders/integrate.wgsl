// Time integration on the GPU (PHYSICS.md "Time stepping", eq 49; CPU twin: `kick`
// and `drift` in src/sim/integrate.rs; Rust twin: src/gpu/integrate.rs): the
// symplectic Euler step with the dt that "sph.time_step" wrote into `step`, one
// thread per particle:
// - `kick_drift`: v += dt a, then x += dt v (XSPH off);
// - `kick_drift_xsph`: v += dt a, then x += dt (v + xsph);
// - `advance_density`: rho += dt drho (the continuity density advance).
// The same f32 operations as the CPU (a compiler may fuse a multiply-add).

@group(0) @binding(0) var<uniform> params: SimParams;
@group(0) @binding(1) var<storage, read> step: Step;
// pos.xy (m), vel.xy (m/s), updated in place.
@group(0) @binding(2) var<storage, read_write> pos_vel: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read> acc: array<vec2<f32>>;     // m/s^2
@group(0) @binding(4) var<storage, read> xsph: array<vec2<f32>>;    // m/s
@group(0) @binding(5) var<storage, read_write> rho: array<f32>;     // kg/m^2
@group(0) @binding(6) var<storage, read> drho: array<f32>;          // kg/(m^2 s)

@compute @workgroup_size(WG_SIZE)
fn kick_drift(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let i = linear_index(wid, nwg, lid);
    if i >= params.n_particles {
        return;
    }
    let dt = step.dt;
    let pv = pos_vel[i];
    let v = pv.zw + acc[i] * dt;
    pos_vel[i] = vec4<f32>(pv.xy + v * dt, v);
}

@compute @workgroup_size(WG_SIZE)
fn kick_drift_xsph(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let i = linear_index(wid, nwg, lid);
    if i >= params.n_particles {
        return;
    }
    let dt = step.dt;
    let pv = pos_vel[i];
    let v = pv.zw + acc[i] * dt;
    pos_vel[i] = vec4<f32>(pv.xy + (v + xsph[i]) * dt, v);
}

@compute @workgroup_size(WG_SIZE)
fn advance_density(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let i = linear_index(wid, nwg, lid);
    if i >= params.n_particles {
        return;
    }
    rho[i] = rho[i] + drho[i] * step.dt;
}
