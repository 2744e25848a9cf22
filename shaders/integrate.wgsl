// Time integration on the GPU (docs/physics.md "Time stepping"; CPU twin: `kick` and
// `drift` in src/sim/integrate.rs as `Solver::step` calls them; Rust twin:
// src/gpu/integrate.rs), one thread per particle, with the dt that "sph.begin_step"
// left in `step` (the CFL step of "sph.time_step", clamped to the target):
// - the symplectic Euler step (eq 49):
//   `kick_drift`: v += dt a, then x += dt (v + xsph) (x += dt v with XSPH off), from
//   the packed sorted state into the state (pos, vel; the old "sph.unpack" fused in);
//   (its continuity density advance, rho += dt drho before the forces, is the
//   density pass's: WITH_ADVANCE in density_rate.wgsl);
// - the leapfrog, kick-drift-kick (src/sim/integrate.rs's module docs):
//   `leapfrog_kick_drift`, on the state before the binning, with the stored
//   derivatives (in the state's order, the last sort's): v += dt/2 a, rho += dt/2 drho
//   (continuity), then x += dt (v + xsph);
//   `leapfrog_kick` and `leapfrog_kick_density`, after the evaluation, on the
//   sorted arrays into the state: v = v_sorted + dt/2 a, rho = rho_sorted + dt/2 drho.
//   For a step not taken (dt = 0: past the target time, or after a failure) they
//   instead restore the derivatives from their sorted copies (gathered before the
//   evaluation overwrote them; the sort of an unmoved state is the identity), so
//   the derivatives stored between steps stay those of the last step taken, as on
//   the CPU.
// The same f32 operations as the CPU (a compiler may fuse a multiply-add).

// XSPH on (eps > 0): the pipelines of `kick_drift`, `leapfrog_kick_drift` and
// `leapfrog_kick` set it (Rust: `integrate::WITH_XSPH`). Off, the XSPH bindings are
// bound to one-element placeholders and never read.
override WITH_XSPH: bool = false;
// With WITH_XSPH, where the continuity reads the last step's drift correction
// (`sim::transport_continuity`; Rust: `integrate::RESTORE_DRIFT`): `kick_drift` reads
// the drift from `xsph_new` (the evaluation's) and, for a step not taken, restores it
// from `xsph_sorted` (the last one taken's, gathered before the evaluation), so steps
// past the target leave the next step's drift as it was, as the leapfrog's kick does.
override RESTORE_DRIFT: bool = false;

@group(0) @binding(0) var<uniform> params: SimParams;
@group(0) @binding(1) var<storage, read> step: Step;
// pos.xy (m), vel.xy (m/s): the packed sorted state (read by `kick_drift`).
@group(0) @binding(2) var<storage, read_write> pos_vel: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read> acc: array<vec2<f32>>;     // m/s^2
@group(0) @binding(4) var<storage, read> xsph: array<vec2<f32>>;    // m/s
@group(0) @binding(5) var<storage, read_write> rho: array<f32>;     // kg/m^2
@group(0) @binding(6) var<storage, read> drho: array<f32>;          // kg/(m^2 s)
// The state (m, m/s: `kick_drift` writes it, the leapfrog's kicks update it), the
// leapfrog's sorted copies (the gathers of the bin), and the derivatives the
// evaluation wrote (restored for a step not taken).
@group(0) @binding(7) var<storage, read_write> pos: array<vec2<f32>>;
@group(0) @binding(8) var<storage, read_write> vel: array<vec2<f32>>;
@group(0) @binding(9) var<storage, read> vel_sorted: array<vec2<f32>>;
@group(0) @binding(10) var<storage, read_write> acc_new: array<vec2<f32>>;   // m/s^2
@group(0) @binding(11) var<storage, read> acc_sorted: array<vec2<f32>>;
@group(0) @binding(12) var<storage, read_write> xsph_new: array<vec2<f32>>;  // m/s
@group(0) @binding(13) var<storage, read> xsph_sorted: array<vec2<f32>>;
@group(0) @binding(14) var<storage, read> rho_sorted: array<f32>;
@group(0) @binding(15) var<storage, read_write> drho_new: array<f32>;        // kg/(m^2 s)
@group(0) @binding(16) var<storage, read> drho_sorted: array<f32>;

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
    var drift = v;
    if WITH_XSPH {
        if RESTORE_DRIFT {
            drift += xsph_new[i];
            if dt == 0.0 {
                xsph_new[i] = xsph_sorted[i];
            }
        } else {
            drift += xsph[i];
        }
    }
    pos[i] = pv.xy + drift * dt;
    vel[i] = v;
}

// v^{n+1/2} = v^n + dt/2 a^n, rho^{n+1/2} = rho^n + dt/2 drho^n (continuity); returns v.
fn leapfrog_half_kick(i: u32, half: f32) -> vec2<f32> {
    let v = vel[i] + acc[i] * half;
    vel[i] = v;
    if params.density_mode == DENSITY_CONTINUITY {
        rho[i] = rho[i] + drho[i] * half;
    }
    return v;
}

@compute @workgroup_size(WG_SIZE)
fn leapfrog_kick_drift(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let i = linear_index(wid, nwg, lid);
    if i >= params.n_particles {
        return;
    }
    let dt = step.dt;
    var v = leapfrog_half_kick(i, 0.5 * dt);
    // r^{n+1} = r^n + dt (v^{n+1/2} + xsph^n)
    if WITH_XSPH {
        v += xsph[i];
    }
    pos[i] = pos[i] + v * dt;
}

// v^{n+1} = v^{n+1/2} + dt/2 a^{n+1} into the state; for a step not taken, a^n kept.
fn leapfrog_second_kick(i: u32) -> bool {
    let dt = step.dt;
    if dt > 0.0 {
        vel[i] = vel_sorted[i] + acc_new[i] * (0.5 * dt);
        return true;
    }
    vel[i] = vel_sorted[i];
    acc_new[i] = acc_sorted[i];
    return false;
}

@compute @workgroup_size(WG_SIZE)
fn leapfrog_kick(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let i = linear_index(wid, nwg, lid);
    if i >= params.n_particles {
        return;
    }
    if !leapfrog_second_kick(i) && WITH_XSPH {
        xsph_new[i] = xsph_sorted[i];
    }
}

// rho^{n+1} = rho^{n+1/2} + dt/2 drho^{n+1} (continuity) into the state; for a step
// not taken, drho^n kept.
@compute @workgroup_size(WG_SIZE)
fn leapfrog_kick_density(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let i = linear_index(wid, nwg, lid);
    if i >= params.n_particles {
        return;
    }
    let dt = step.dt;
    if dt > 0.0 {
        rho[i] = rho_sorted[i] + drho_new[i] * (0.5 * dt);
    } else {
        rho[i] = rho_sorted[i];
        drho_new[i] = drho_sorted[i];
    }
}
