// The neighbour scan (docs/physics.md "Particles and neighbours"; CPU twin:
// `CellGrid::neighbour_ranges`), composed after common.wgsl into every pass that scans
// neighbours (`ShaderFile::includes`: density_rate, forces, dynamic_walls); such a
// pass declares the `params`, `cell_start` and `wall_cell_start` it reads. Sorted by
// cell, the particles of one row of the scan box's cells are one range of indices, so
// a scan is at most 2 reach + 1 ranges, visited row by row and cell by cell, the order
// of the CPU's lists (the sums' order is the same). Every neighbour loop reads
//     let scan = fluid_scan(cell);  // wall_scan: the wall particles' cell starts
//     for (var y = scan.first_row; y <= scan.last_row; y++) {
//         let span = scan_row(scan, y);
//         for (var b = span.x; b < span.y; b++) { .. }
//     }
// The nested loops stay: one flat loop stepping the rows itself (a
// `next_neighbour(&scan)` iterator) ran the dam break about 15 % slower on lavapipe
// (`sphlab bench dam-break --backend gpu --particles 20000`). WGSL passes no storage
// array to a function (naga 30 lacks `unrestricted_pointer_parameters`), so the scan
// names which cell starts it reads.
struct NeighbourScan {
    // The box's rows, and its first column and one past its last.
    first_row: u32,
    last_row: u32,
    first_col: u32,
    past_col: u32,
    // The wall particles' cell starts (true) or the fluid's.
    walls: bool,
}

fn scan_of_box(bx: vec4<u32>, walls: bool) -> NeighbourScan {
    return NeighbourScan(bx.z, bx.w, bx.x, bx.y + 1u, walls);
}

// The fluid particles, or the wall particles (sorted on the fluid's grid), in the
// (2 reach + 1)^2 cells around `cell`.
fn fluid_scan(cell: u32) -> NeighbourScan {
    return scan_of_box(scan_box(cell, params), false);
}

fn wall_scan(cell: u32) -> NeighbourScan {
    return scan_of_box(scan_box(cell, params), true);
}

// The sorted indices [start, end) of row y of the scan, from the fluid's or the wall
// particles' cell starts.
fn scan_row(scan: NeighbourScan, y: u32) -> vec2<u32> {
    let row = y * params.grid_dims.x;
    let first = row + scan.first_col;
    let past = row + scan.past_col;
    if scan.walls {
        return vec2<u32>(wall_cell_start[first], wall_cell_start[past]);
    }
    return vec2<u32>(cell_start[first], cell_start[past]);
}
