// The glue between the passes of one GPU step (Rust twin: src/gpu/solver.rs; CPU twin:
// `Solver::step` and the pack of `Solver::eval` in src/sim/mod.rs), one thread per
// particle except the clock's single-thread entry points (the symplectic Euler step's
// pack is the binning's: `sort_cells_gather` in scatter.wgsl writes pos_vel and the
// sorted rho and mass):
// - `pack_predict` (the leapfrog's `Eval::Predict(dt/2)`): pos_vel = (pos, v + dt/2 a)
//   from the sorted state and the sorted stored a; `predict_density` (continuity):
//   rho_pred = rho + dt/2 drho, the density the passes see. The state is not changed;
// - `begin_step` (before the density advance reads `step.dt`): the dt-collapse check
//   (an adaptive CFL step below `clock.dt_floor`, 1e-6 h / c0 as on the CPU), then
//   dt = min(dt, remaining time to the target), the GPU twin of `Solver::step`'s
//   `max_dt`, so a batch lands on an output time exactly; after a failure, or once
//   the target is reached, dt = 0 (the rest of the batch changes nothing);
// - the step's end (its failure checks and the clock) is `end_step` in
//   time_step.wgsl, fused into "sph.time_step";
// - `commit_step` (last): a step taken (dt > 0) makes `step_next` the stored step, the
//   CFL check the next step's dt comes from; a step not taken keeps the stored one
//   (with its dt unclamped again), so steps recorded past the target change nothing
//   the CPU would not have;
// - `commit_begin_step`: between two steps of a batch, the first's commit and the
//   second's begin in one dispatch (a batch of n steps records n + 1 of these
//   single-thread passes, not 2n).
// The host reads the clock once per batch; on a failure it restores the batch's
// starting state and replays `failed_step` steps (the passes are deterministic), so
// the state it keeps is the last good one.

@group(0) @binding(0) var<uniform> params: SimParams;
@group(0) @binding(1) var<storage, read_write> pos: array<vec2<f32>>;      // m
@group(0) @binding(2) var<storage, read_write> vel: array<vec2<f32>>;      // m/s
@group(0) @binding(3) var<storage, read_write> pos_vel: array<vec4<f32>>;  // m, m/s
@group(0) @binding(4) var<storage, read_write> step: Step;        // the dt this step takes
@group(0) @binding(5) var<storage, read_write> clock: Clock;
@group(0) @binding(6) var<storage, read> step_next: Step;        // this step's derivatives' check
// The leapfrog predictor's: the sorted stored acceleration (m/s^2), density (kg/m^2)
// and density rate (kg/(m^2 s)), and the predicted density it writes.
@group(0) @binding(7) var<storage, read> acc_sorted: array<vec2<f32>>;
@group(0) @binding(8) var<storage, read> rho_sorted: array<f32>;
@group(0) @binding(9) var<storage, read> drho_sorted: array<f32>;
@group(0) @binding(10) var<storage, read_write> rho_pred: array<f32>;
@compute @workgroup_size(WG_SIZE)
fn pack_predict(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let i = linear_index(wid, nwg, lid);
    if i >= params.n_particles {
        return;
    }
    let half = 0.5 * step.dt;
    pos_vel[i] = vec4<f32>(pos[i], vel[i] + acc_sorted[i] * half);
}

@compute @workgroup_size(WG_SIZE)
fn predict_density(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let i = linear_index(wid, nwg, lid);
    if i >= params.n_particles {
        return;
    }
    let half = 0.5 * step.dt;
    rho_pred[i] = rho_sorted[i] + half * drho_sorted[i];
}

fn begin() {
    var dt = step.dt;
    let adaptive = params.dt <= 0.0;
    if clock.failure == CLOCK_OK && adaptive && step.cfl_dt < clock.dt_floor {
        clock.failure = CLOCK_DT_COLLAPSED;
        clock.failed_step = clock.index;
        clock.failed_dt = step.cfl_dt;
    }
    if clock.failure != CLOCK_OK {
        dt = 0.0;
    }
    step.dt = min(dt, clock.remaining);
}

fn commit() {
    if step.dt > 0.0 {
        step = step_next;
    } else {
        // As "sph.time_step" wrote it: the fixed dt, else the CFL step.
        step.dt = select(step.cfl_dt, params.dt, params.dt > 0.0);
    }
}

@compute @workgroup_size(1)
fn begin_step() {
    begin();
}

@compute @workgroup_size(1)
fn commit_step() {
    commit();
}

@compute @workgroup_size(1)
fn commit_begin_step() {
    commit();
    begin();
}
