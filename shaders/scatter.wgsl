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
// - `gather_b32` / `gather_b64`: dst[slot] = src[perm[slot]] for arrays of 4- and
//   8-byte elements, copied as bits (f32, u32, vec2<f32> alike; no float rounding).

@group(0) @binding(0) var<uniform> params: SimParams;
@group(0) @binding(1) var<storage, read> cell_unsorted: array<u32>;
@group(0) @binding(2) var<storage, read> rank: array<u32>;
@group(0) @binding(3) var<storage, read> cell_start: array<u32>;
@group(0) @binding(4) var<storage, read_write> perm: array<u32>;
@group(0) @binding(5) var<storage, read_write> cell_of: array<u32>;
@group(0) @binding(10) var<storage, read_write> perm_atomic: array<u32>;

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
    let cell = cell_of[slot];
    let start = cell_start[cell];
    let end = cell_start[cell + 1u];
    let key = perm_atomic[slot];
    var before = 0u;
    for (var b = start; b < end; b++) {
        before += select(0u, 1u, perm_atomic[b] < key);
    }
    perm[start + before] = key;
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
