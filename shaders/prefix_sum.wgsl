// Exclusive prefix sum of u32, in place (counting sort pass 2 of 3: the cell counts
// become `cell_start`; CPU twin: the scan loop of `CellGrid::sort`; Rust twin:
// src/gpu/prefix_sum.rs). A multi-block scan, correct for any length the dispatch
// allows:
// - `scan_blocks`: each workgroup scans one block of SCAN_BLOCK elements (each
//   thread a serial scan of SCAN_PER_THREAD consecutive elements, then a
//   Hillis-Steele scan of the thread totals in workgroup memory) and writes the
//   block's total to `block_sums`;
// - the host scans `block_sums` the same way, one level up, until one block is left;
// - `scan_add`: adds each block's scanned offset to its elements, level by level down.

const SCAN_PER_THREAD: u32 = 4u;
const SCAN_BLOCK: u32 = 1024u; // WG_SIZE * SCAN_PER_THREAD (Rust: `prefix_sum::SCAN_BLOCK`)

@group(0) @binding(0) var<uniform> scan: ScanParams;
@group(0) @binding(1) var<storage, read_write> data: array<u32>;
@group(0) @binding(2) var<storage, read_write> block_sums: array<u32>;

var<workgroup> partial: array<u32, WG_SIZE>;

@compute @workgroup_size(WG_SIZE)
fn scan_blocks(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let block = wid.y * nwg.x + wid.x;
    // The guard is uniform across the workgroup, so the barriers below stay in
    // uniform control flow.
    if block * SCAN_BLOCK >= scan.len {
        return;
    }
    let base = block * SCAN_BLOCK + lid * SCAN_PER_THREAD;
    var excl: array<u32, SCAN_PER_THREAD>;
    var sum = 0u;
    for (var k = 0u; k < SCAN_PER_THREAD; k++) {
        excl[k] = sum;
        let idx = base + k;
        if idx < scan.len {
            sum += data[idx];
        }
    }
    partial[lid] = sum;
    workgroupBarrier();
    for (var offset = 1u; offset < WG_SIZE; offset <<= 1u) {
        var t = 0u;
        if lid >= offset {
            t = partial[lid - offset];
        }
        workgroupBarrier();
        partial[lid] += t;
        workgroupBarrier();
    }
    // partial[lid] is now the inclusive sum of the thread totals up to this thread.
    let before = partial[lid] - sum;
    for (var k = 0u; k < SCAN_PER_THREAD; k++) {
        let idx = base + k;
        if idx < scan.len {
            data[idx] = before + excl[k];
        }
    }
    if lid == WG_SIZE - 1u {
        block_sums[block] = partial[lid];
    }
}

@compute @workgroup_size(WG_SIZE)
fn scan_add(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let block = wid.y * nwg.x + wid.x;
    if block * SCAN_BLOCK >= scan.len || block == 0u {
        return;
    }
    let offset = block_sums[block];
    for (var k = 0u; k < SCAN_PER_THREAD; k++) {
        // Strided by WG_SIZE so neighbouring threads touch neighbouring elements.
        let idx = block * SCAN_BLOCK + k * WG_SIZE + lid;
        if idx < scan.len {
            data[idx] += offset;
        }
    }
}
