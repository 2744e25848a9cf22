// Counting sort, pass 1 of 3 (docs/physics.md "Particles and neighbours"; CPU twin:
// `CellGrid::sort` in src/sim/bin.rs; Rust twin: src/gpu/bin.rs). Each particle's
// cell, and its rank among the particles of that cell: the value atomicAdd returns.
// The rank lets the scatter place particles without a second atomic pass; its
// order within a cell is whatever the atomics give, which `sort_cells` then fixes.
// `counts` has num_cells + 1 entries (the last stays 0), zeroed by the host, so the
// exclusive scan of it is `cell_start` with cell_start[num_cells] = n.

@group(0) @binding(0) var<uniform> params: SimParams;
@group(0) @binding(1) var<storage, read> pos: array<vec2<f32>>;
@group(0) @binding(2) var<storage, read_write> cell_unsorted: array<u32>;
@group(0) @binding(3) var<storage, read_write> rank: array<u32>;
@group(0) @binding(4) var<storage, read_write> counts: array<atomic<u32>>;

@compute @workgroup_size(WG_SIZE)
fn bin_count(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let i = linear_index(wid, nwg, lid);
    if i >= params.n_particles {
        return;
    }
    let cell = cell_index(pos[i], params);
    cell_unsorted[i] = cell;
    rank[i] = atomicAdd(&counts[cell], 1u);
}
