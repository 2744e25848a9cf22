// The glue between the passes of one GPU step (Rust twin: src/gpu/solver.rs), one
// thread per particle except `accumulate_time`:
// - `pack`: the gathered (sorted) pos and vel into the pos_vel the neighbour passes read;
// - `unpack`: pos_vel after "sph.integrate" back into pos and vel, the arrays the next
//   binning sorts;
// - `accumulate_time`: adds the step's dt to a compensated (Kahan) f32 sum, so the
//   simulated time needs no read-back between steps.

@group(0) @binding(0) var<uniform> params: SimParams;
@group(0) @binding(1) var<storage, read_write> pos: array<vec2<f32>>;      // m
@group(0) @binding(2) var<storage, read_write> vel: array<vec2<f32>>;      // m/s
@group(0) @binding(3) var<storage, read_write> pos_vel: array<vec4<f32>>;  // m, m/s
@group(0) @binding(4) var<storage, read> step: Step;
// (sum, compensation) in s.
@group(0) @binding(5) var<storage, read_write> time_acc: array<f32>;

@compute @workgroup_size(WG_SIZE)
fn pack(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let i = linear_index(wid, nwg, lid);
    if i >= params.n_particles {
        return;
    }
    pos_vel[i] = vec4<f32>(pos[i], vel[i]);
}

@compute @workgroup_size(WG_SIZE)
fn unpack(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let i = linear_index(wid, nwg, lid);
    if i >= params.n_particles {
        return;
    }
    let pv = pos_vel[i];
    pos[i] = pv.xy;
    vel[i] = pv.zw;
}

@compute @workgroup_size(1)
fn accumulate_time() {
    let y = step.dt - time_acc[1];
    let t = time_acc[0] + y;
    time_acc[1] = (t - time_acc[0]) - y;
    time_acc[0] = t;
}
