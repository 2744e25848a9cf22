// The glue between the passes of one GPU step (Rust twin: src/gpu/solver.rs; CPU twin:
// `Solver::step` and the pack of `Solver::eval` in src/sim/mod.rs), one thread per
// particle except the clock's single-thread entry points:
// - `pack`: the gathered (sorted) pos and vel into the pos_vel the neighbour passes read;
// - `pack_predict` (the leapfrog's `Eval::Predict(dt/2)`): pos_vel = (pos, v + dt/2 a)
//   from the sorted state and the sorted stored a; `predict_density` (continuity):
//   rho_pred = rho + dt/2 drho, the density the passes see. The state is not changed;
// - `begin_step` (before the density advance reads `step.dt`): the dt-collapse check
//   (an adaptive CFL step below `clock.dt_floor`, 1e-6 h / c0 as on the CPU), then
//   dt = min(dt, remaining time to the target), the GPU twin of `Solver::step`'s
//   `max_dt`, so a batch lands on an output time exactly; after a failure, or once
//   the target is reached, dt = 0 (the rest of the batch changes nothing);
// - `end_step` (after "sph.time_step" checked this step's derivatives into
//   `step_next`): a non-finite derivative, a density error past
//   params.max_density_error (CLOCK_DENSITY) or a fluid particle out of the region
//   (CLOCK_ESCAPED), checked in the CPU's order, marks the batch failed at this step
//   (which is then not taken); only a step that would be taken (dt > 0) is checked;
//   else the step's dt joins the compensated (Kahan) f32
//   sum of the batch's time, its min/max, and the count of steps taken;
// - `commit_step` (last): a step taken (dt > 0) makes `step_next` the stored step, the
//   CFL check the next step's dt comes from; a step not taken keeps the stored one
//   (with its dt unclamped again), so steps recorded past the target change nothing
//   the CPU would not have.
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

@compute @workgroup_size(1)
fn begin_step() {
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

@compute @workgroup_size(1)
fn end_step() {
    // The CPU's order: the non-finite check, then `Solver::guard` (density, escape).
    if clock.failure == CLOCK_OK && step.dt > 0.0 {
        if step_next.non_finite != NO_INDEX {
            clock.failure = CLOCK_NON_FINITE;
            clock.failed_particle = step_next.non_finite;
        } else if step_next.over_bound != NO_INDEX {
            clock.failure = CLOCK_DENSITY;
            clock.failed_particle = step_next.over_bound;
            clock.failed_value = step_next.over_bound_error;
        } else if step_next.first_escaped != NO_INDEX {
            clock.failure = CLOCK_ESCAPED;
            clock.failed_particle = step_next.first_escaped;
            clock.failed_count = step_next.escaped;
        }
        if clock.failure != CLOCK_OK {
            clock.failed_step = clock.index;
        }
    }
    if clock.failure != CLOCK_OK {
        step.dt = 0.0;
    }
    let dt = step.dt;
    if dt > 0.0 {
        // Kahan: elapsed + dt with the running error carried.
        let y = dt - clock.compensation;
        let t = clock.elapsed + y;
        clock.compensation = (t - clock.elapsed) - y;
        clock.elapsed = t;
        // Exact when dt was clamped to it: the target is then reached at 0.
        clock.remaining = clock.remaining - dt;
        clock.steps = clock.steps + 1u;
        clock.dt_min = min(clock.dt_min, dt);
        clock.dt_max = max(clock.dt_max, dt);
    }
    clock.index = clock.index + 1u;
}

@compute @workgroup_size(1)
fn commit_step() {
    if step.dt > 0.0 {
        step = step_next;
    } else {
        // As "sph.time_step" wrote it: the fixed dt, else the CFL step.
        step.dt = select(step.cfl_dt, params.dt, params.dt > 0.0);
    }
}
