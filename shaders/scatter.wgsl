// Counting sort, pass 3 of 3 (CPU twin: the scatter of `CellGrid::sort` and
// `reorder` in src/sim/bin.rs; Rust twin: src/gpu/bin.rs).
// - `scatter`: particle i goes to slot cell_start[cell] + rank (rank from bin_count),
//   writing `perm_atomic[slot] = i` (cells in order, particles within a cell in the
//   atomics' arbitrary order) and the sorted cell of each slot.
// - `sort_cells`: one thread per slot makes the order within each cell the original
//   order, so the sort is stable like the CPU's and does not depend on the atomics:
//   a particle's place in its cell is the number of the cell's particles with a
//   smaller index. O(k) per slot for a cell of k particles (a handful), all slots in
//   parallel, and out of place (perm_atomic -> perm), so no thread sees another's writes.
// - `sort_cells_gather` (the symplectic Euler step's): `sort_cells` that also moves
//   the particle's state to its final slot as it finds it, pos and vel packed into
//   the pos_vel the neighbour passes read, rho and mass into their sorted copies
//   (copied as bits), and with GATHER_DRIFT the last evaluation's drift correction
//   into `drift_sorted`, so no gather pass follows; the cell comes from the particle's
//   position recomputed (`cell_index` of the same buffer, params and f32 operations
//   as bin_count's, so the same cell), not from cell_of, which would be one more
//   storage buffer (twelve with GATHER_DRIFT);
// - `gather_b32` / `gather_b64`: dst[slot] = src[perm[slot]] for arrays of 4- and
//   8-byte elements, copied as bits (f32, u32, vec2<f32> alike; no float rounding).

@group(0) @binding(0) var<uniform> params: SimParams;
@group(0) @binding(1) var<storage, read> cell_unsorted: array<u32>;
@group(0) @binding(2) var<storage, read> rank: array<u32>;
@group(0) @binding(3) var<storage, read> cell_start: array<u32>;
@group(0) @binding(4) var<storage, read_write> perm: array<u32>;
@group(0) @binding(5) var<storage, read_write> cell_of: array<u32>;
@group(0) @binding(10) var<storage, read_write> perm_atomic: array<u32>;
// `sort_cells_gather`'s: the state (m, m/s, kg/m^2, kg/m, in the order the binning
// read it) and what it writes in sorted order.
@group(0) @binding(11) var<storage, read> state_pos: array<vec2<f32>>;
@group(0) @binding(12) var<storage, read> state_vel: array<vec2<f32>>;
@group(0) @binding(13) var<storage, read> state_rho: array<f32>;
@group(0) @binding(14) var<storage, read> state_mass: array<f32>;
@group(0) @binding(15) var<storage, read_write> pos_vel: array<vec4<f32>>;
@group(0) @binding(16) var<storage, read_write> rho_sorted: array<f32>;
@group(0) @binding(17) var<storage, read_write> mass_sorted: array<f32>;
// GATHER_DRIFT: the last evaluation's drift correction (m/s, in the state's order)
// into the new order, for the continuity (`sim::transport_continuity`); else
// one-element placeholders, never touched.
override GATHER_DRIFT: bool = false;
@group(0) @binding(18) var<storage, read> state_drift: array<vec2<f32>>;
@group(0) @binding(19) var<storage, read_write> drift_sorted: array<vec2<f32>>;

@compute @workgroup_size(WG_SIZE)
fn scatter(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let i = linear_index(wid, nwg, lid);
    if i >= params.n_particles {
        return;
    }
    let cell = cell_unsorted[i];
    let slot = cell_start[cell] + rank[i];
    perm_atomic[slot] = i;
    cell_of[slot] = cell;
}

@compute @workgroup_size(WG_SIZE)
fn sort_cells(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let slot = linear_index(wid, nwg, lid);
    if slot >= params.n_particles {
        return;
    }
    let key = perm_atomic[slot];
    perm[stable_slot(key, cell_of[slot])] = key;
}

// The final slot of particle `key` of cell `cell`: the cell's start plus the count of
// its particles with a smaller index (the CPU's stable order).
fn stable_slot(key: u32, cell: u32) -> u32 {
    let start = cell_start[cell];
    let end = cell_start[cell + 1u];
    var before = 0u;
    for (var b = start; b < end; b++) {
        before += select(0u, 1u, perm_atomic[b] < key);
    }
    return start + before;
}

@compute @workgroup_size(WG_SIZE)
fn sort_cells_gather(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let slot = linear_index(wid, nwg, lid);
    if slot >= params.n_particles {
        return;
    }
    let key = perm_atomic[slot];
    let x = state_pos[key];
    let to = stable_slot(key, cell_index(x, params));
    perm[to] = key;
    pos_vel[to] = vec4<f32>(x, state_vel[key]);
    rho_sorted[to] = state_rho[key];
    mass_sorted[to] = state_mass[key];
    if GATHER_DRIFT {
        drift_sorted[to] = state_drift[key];
    }
}

// The gathers read the permutation at binding 4 and use their own bindings for the
// arrays (two typed views cannot share a binding in one module).
@group(0) @binding(6) var<storage, read> src_b32: array<u32>;
@group(0) @binding(7) var<storage, read_write> dst_b32: array<u32>;
@group(0) @binding(8) var<storage, read> src_b64: array<vec2<u32>>;
@group(0) @binding(9) var<storage, read_write> dst_b64: array<vec2<u32>>;

@compute @workgroup_size(WG_SIZE)
fn gather_b32(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let slot = linear_index(wid, nwg, lid);
    if slot >= params.n_particles {
        return;
    }
    dst_b32[slot] = src_b32[perm[slot]];
}

@compute @workgroup_size(WG_SIZE)
fn gather_b64(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let slot = linear_index(wid, nwg, lid);
    if slot >= params.n_particles {
        return;
    }
    dst_b64[slot] = src_b64[perm[slot]];
}
