// Inflow and outflow between steps (CPU twin: `Solver::remove_fluid` in
// src/sim/mod.rs; Rust twin: src/gpu/flow.rs). Removing the fluid inside a set of
// regions (the sinks' boxes, the erase tool's disc) is a stream compaction, stable
// like the CPU's `retain`:
// - `mark`: keep[i] = 1 for a particle i < n inside no region, else 0 (also for the
//   slots from n up to the buffer's end, so the scan's total counts the kept);
// - the prefix sum (prefix_sum.wgsl) turns keep into each kept particle's new slot;
// - `compact_motion` and `compact_scalars`: a kept particle i goes to slot keep[i] of
//   the scratch arrays (pos, vel; rho, mass: two passes, to stay within eight storage
//   buffers a stage); a removed one writes its mass to gone[i - keep[i]], so the host
//   sums the mass removed exactly; `compact_vec2` moves one more array (the drift
//   correction) through pos_out. The host copies the scratch arrays back.
// Appending an emitter's rows needs no shader: the host writes them after the last.

struct FlowParams {
    // fluid particles now
    n: u32,
    // regions in `regions`
    n_regions: u32,
    // elements of `keep` (the buffers' capacity + 1)
    n_keep: u32,
    _pad0: u32,
}

// kind 0: the box [a, b]; kind 1: the disc of centre a and radius b.x. m.
struct Region {
    a: vec2<f32>,
    b: vec2<f32>,
    kind: u32,
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
}

@group(0) @binding(0) var<uniform> flow: FlowParams;
@group(0) @binding(1) var<storage, read> regions: array<Region>;
@group(0) @binding(2) var<storage, read> pos: array<vec2<f32>>;
@group(0) @binding(3) var<storage, read_write> keep: array<u32>;
@group(0) @binding(4) var<storage, read> vel: array<vec2<f32>>;
@group(0) @binding(5) var<storage, read_write> pos_out: array<vec2<f32>>;
@group(0) @binding(6) var<storage, read_write> vel_out: array<vec2<f32>>;
@group(0) @binding(7) var<storage, read> rho: array<f32>;
@group(0) @binding(8) var<storage, read> mass: array<f32>;
@group(0) @binding(9) var<storage, read_write> rho_out: array<f32>;
@group(0) @binding(10) var<storage, read_write> mass_out: array<f32>;
@group(0) @binding(11) var<storage, read_write> gone: array<f32>;

fn in_region(p: vec2<f32>, r: Region) -> bool {
    if r.kind == 0u {
        return all(p >= r.a) && all(p <= r.b);
    }
    let d = p - r.a;
    return dot(d, d) <= r.b.x * r.b.x;
}

@compute @workgroup_size(WG_SIZE)
fn mark(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let i = linear_index(wid, nwg, lid);
    if i >= flow.n_keep {
        return;
    }
    var k = 0u;
    if i < flow.n {
        k = 1u;
        let p = pos[i];
        for (var r = 0u; r < flow.n_regions; r++) {
            if in_region(p, regions[r]) {
                k = 0u;
            }
        }
    }
    keep[i] = k;
}

// Whether particle i (< n) is kept, and its new slot (keep holds the exclusive scan).
fn kept(i: u32) -> bool {
    return keep[i + 1u] > keep[i];
}

@compute @workgroup_size(WG_SIZE)
fn compact_motion(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let i = linear_index(wid, nwg, lid);
    if i >= flow.n || !kept(i) {
        return;
    }
    pos_out[keep[i]] = pos[i];
    vel_out[keep[i]] = vel[i];
}

// One array of two components alone (`pos` bound to it, into `pos_out`): the drift
// correction the continuity reads where there is one to keep.
@compute @workgroup_size(WG_SIZE)
fn compact_vec2(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let i = linear_index(wid, nwg, lid);
    if i >= flow.n || !kept(i) {
        return;
    }
    pos_out[keep[i]] = pos[i];
}

@compute @workgroup_size(WG_SIZE)
fn compact_scalars(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let i = linear_index(wid, nwg, lid);
    if i >= flow.n {
        return;
    }
    if kept(i) {
        rho_out[keep[i]] = rho[i];
        mass_out[keep[i]] = mass[i];
    } else {
        gone[i - keep[i]] = mass[i];
    }
}
