// Time step on the GPU (docs/physics.md "Time stepping"; CPU twin: `cfl_limit` in
// src/sim/time_step.rs; Rust twin: src/gpu/time_step.rs), so a step needs no round
// trip to the host:
// - the partials: one thread per particle, a workgroup tree reduction to one partial
//   per workgroup (`step_check_partial` in common.wgsl), written by the force pass as
//   it finishes each particle (forces.wgsl), or by `cfl_reduce` from the arrays;
// - `cfl_finish`: one workgroup folds the partials and its thread 0 writes
//   dt = C min(sqrt(h / max|a|), h / (c0 + max mu)) (or the fixed dt when
//   params.dt > 0) with the reduced values into `step`; with WITH_END_STEP (every
//   step's evaluation, not the first one's) it then ends the step being taken
//   (`end_step` below, once its own single-thread pass "sph.end_step").
// The same reduction is the blow-up guard of `Solver::guard` (src/sim/mod.rs,
// `guard_scan` in src/sim/time_step.rs), every step on the device:
// - the density error |e|, e = max(rho, guard_floor_density) / rho0 - 1, of the
//   density the forces saw (summation mode: compression only; under a pressure
//   floor, none below the floor's density; `time_step::density_error`, the CPU's
//   rule); its max (the
//   compressibility readout) and the first particle with !(e <= max_density_error)
//   (the bound in `params`; a NaN fails it) with its e;
// - the escape check on pos_vel's positions (the state this step starts from, as the
//   CPU checks its `pos` before the drift): a particle is inside when
//   region_min <= x <= region_max on both axes (a NaN is outside); the count of those
//   outside and the first of them.
// A non-finite density sets the non-finite flag too. A NaN never wins a max (as
// f32::max on the CPU); a non-finite |acc|^2, drho or mu_max sets the flag (the index of
// the first such particle, else NO_INDEX). "First" is the smallest (sorted) index.

// `Step` (common.wgsl): this pass's output.

@group(0) @binding(0) var<uniform> params: SimParams;
@group(0) @binding(1) var<storage, read> acc: array<vec2<f32>>;   // m/s^2
@group(0) @binding(2) var<storage, read> drho: array<f32>;        // kg/(m^2 s)
@group(0) @binding(3) var<storage, read> mu_max: array<f32>;      // m/s
@group(0) @binding(4) var<storage, read_write> partials: array<StepPartial>;
@group(0) @binding(5) var<storage, read_write> step: Step;
@group(0) @binding(6) var<storage, read> rho: array<f32>;         // kg/m^2
@group(0) @binding(7) var<storage, read> pos_vel: array<vec4<f32>>;  // m, m/s (sorted)
// `end_step`'s: the batch's clock and the step being taken (`step_prev` of
// src/gpu/solver.rs, whose dt the integrator then reads). The layout is derived
// before specialisation: bound even where WITH_END_STEP is off.
@group(0) @binding(8) var<storage, read_write> clock: Clock;
@group(0) @binding(9) var<storage, read_write> taken: Step;

// `cfl_finish` ends the step (Rust: `time_step::WITH_END_STEP`).
override WITH_END_STEP: bool = false;

// The reduction of arrays written elsewhere (the solver's steps take the partials
// from the force pass instead: `forces.wgsl`; this entry point is the reduction on
// its own, which tests/gpu_step.rs checks against the CPU on crafted arrays).
@compute @workgroup_size(WG_SIZE)
fn cfl_reduce(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let i = linear_index(wid, nwg, lid);
    let valid = i < params.n_particles;
    var check = IDLE_STEP_CHECK;
    if valid {
        check = StepCheck(acc[i], drho[i], mu_max[i], rho[i], pos_vel[i].xy);
    }
    let partial = step_check_partial(lid, i, valid, check, params);
    let group = wid.y * nwg.x + wid.x;
    if lid == 0u && group < arrayLength(&partials) {
        partials[group] = partial;
    }
}

@compute @workgroup_size(WG_SIZE)
fn cfl_finish(@builtin(local_invocation_index) lid: u32) {
    var a2 = 0.0;
    var mu = 0.0;
    var bad = NO_INDEX;
    var rho_err = 0.0;
    var over = NO_INDEX;
    var over_err = 0.0;
    var escaped_first = NO_INDEX;
    var escaped = 0u;
    let count = (params.n_particles + WG_SIZE - 1u) / WG_SIZE;
    for (var g = lid; g < min(count, arrayLength(&partials)); g += WG_SIZE) {
        let p = partials[g];
        a2 = max_num(a2, bitcast<f32>(p.a.x));
        mu = max_num(mu, bitcast<f32>(p.a.y));
        bad = min(bad, p.a.z);
        rho_err = max_num(rho_err, bitcast<f32>(p.a.w));
        if p.b.x < over {
            over = p.b.x;
            over_err = bitcast<f32>(p.b.y);
        }
        escaped_first = min(escaped_first, p.b.z);
        escaped += p.b.w;
    }
    check_acc2[lid] = a2;
    check_mu[lid] = mu;
    check_bad[lid] = bad;
    check_rho_err[lid] = rho_err;
    check_over[lid] = over;
    check_over_err[lid] = over_err;
    check_escaped_first[lid] = escaped_first;
    check_escaped[lid] = escaped;
    step_check_reduce(lid);
    if lid == 0u {
        let max_acc2 = check_acc2[0];
        let max_mu = check_mu[0];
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
        let next = Step(dt, cfl, max_acc2, max_mu, check_bad[0], limit, check_rho_err[0], check_over[0], check_over_err[0], check_escaped[0], check_escaped_first[0], 0u);
        step = next;
        if WITH_END_STEP {
            end_step(next);
        }
    }
}

// The end of the step being taken (`taken`), once this step's derivatives are checked
// into `next`: a non-finite derivative, a density error past params.max_density_error
// (CLOCK_DENSITY) or a fluid particle out of the region (CLOCK_ESCAPED), checked in
// the CPU's order (the non-finite check, then `Solver::guard`), marks the batch failed
// at this step, which is then not taken (dt = 0); only a step that would be taken
// (dt > 0) is checked. Else the step's dt joins the compensated (Kahan) f32 sum of the
// batch's time, its min/max, and the count of steps taken.
fn end_step(next: Step) {
    if clock.failure == CLOCK_OK && taken.dt > 0.0 {
        if next.non_finite != NO_INDEX {
            clock.failure = CLOCK_NON_FINITE;
            clock.failed_particle = next.non_finite;
        } else if next.over_bound != NO_INDEX {
            clock.failure = CLOCK_DENSITY;
            clock.failed_particle = next.over_bound;
            clock.failed_value = next.over_bound_error;
        } else if next.first_escaped != NO_INDEX {
            clock.failure = CLOCK_ESCAPED;
            clock.failed_particle = next.first_escaped;
            clock.failed_count = next.escaped;
        }
        if clock.failure != CLOCK_OK {
            clock.failed_step = clock.index;
        }
    }
    if clock.failure != CLOCK_OK {
        taken.dt = 0.0;
    }
    let dt = taken.dt;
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
