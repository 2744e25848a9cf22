//! Cell binning: a uniform grid of square cells of side kappa h and a counting sort
//! (count, exclusive prefix sum, scatter) so the particles of a cell are contiguous
//! (PHYSICS.md, "Particles and neighbours"). A particle's neighbours then lie in three
//! contiguous index ranges: the rows cy-1, cy, cy+1, each spanning cells cx-1..=cx+1.

use glam::Vec2;
use rayon::prelude::*;
use std::ops::Range;

/// Below this many particles the parallel loops run on one thread (rayon's overhead wins).
pub const PAR_MIN_LEN: usize = 512;

#[derive(Debug, Clone)]
pub struct CellGrid {
    /// Lower-left corner of cell (0, 0), m.
    pub origin: Vec2,
    /// Cell side, m (>= the kernel support).
    pub cell_size: f32,
    inv_cell: f32,
    pub nx: u32,
    pub ny: u32,
    /// `cell_start[c]..cell_start[c + 1]` are the sorted indices in cell c.
    pub cell_start: Vec<u32>,
    /// Cell of each particle, in sorted order.
    pub cell_of: Vec<u32>,
    /// `perm[new] = old`: the sort's permutation, used to reorder particle arrays.
    pub perm: Vec<u32>,
    unsorted_cell: Vec<u32>,
    cursor: Vec<u32>,
}

impl CellGrid {
    /// A grid covering [min, max] plus one cell of margin on every side.
    pub fn new(min: Vec2, max: Vec2, cell_size: f32) -> Self {
        let origin = min - Vec2::splat(cell_size);
        let extent = max - min + Vec2::splat(2.0 * cell_size);
        let nx = ((extent.x / cell_size).ceil() as u32).max(1);
        let ny = ((extent.y / cell_size).ceil() as u32).max(1);
        Self {
            origin,
            cell_size,
            inv_cell: 1.0 / cell_size,
            nx,
            ny,
            cell_start: vec![0; (nx * ny + 1) as usize],
            cell_of: Vec::new(),
            perm: Vec::new(),
            unsorted_cell: Vec::new(),
            cursor: Vec::new(),
        }
    }

    pub fn num_cells(&self) -> usize {
        (self.nx * self.ny) as usize
    }

    /// Cell coordinates of a position, clamped to the grid (a particle outside the
    /// grid has escaped; it is binned at the edge so the sort stays valid).
    #[inline(always)]
    pub fn cell_coords(&self, p: Vec2) -> (u32, u32) {
        let c = (p - self.origin) * self.inv_cell;
        // `as` saturates and maps NaN to 0, so no position can index out of range.
        let cx = (c.x.floor() as i64).clamp(0, self.nx as i64 - 1) as u32;
        let cy = (c.y.floor() as i64).clamp(0, self.ny as i64 - 1) as u32;
        (cx, cy)
    }

    #[inline(always)]
    pub fn cell_index(&self, p: Vec2) -> u32 {
        let (cx, cy) = self.cell_coords(p);
        cy * self.nx + cx
    }

    /// Counting sort of `pos` by cell. Afterwards `perm`, `cell_of` and `cell_start`
    /// describe the sorted order; call [`reorder`] on every particle array.
    pub fn sort(&mut self, pos: &[Vec2]) {
        let n = pos.len();
        let mut unsorted = std::mem::take(&mut self.unsorted_cell);
        unsorted.resize(n, 0);
        unsorted.par_iter_mut().zip(pos.par_iter()).with_min_len(PAR_MIN_LEN).for_each(|(c, p)| *c = self.cell_index(*p));
        // Count and scan are one pass each over N and over the cells; they are memory
        // bound and a few percent of a step, so they stay serial (and deterministic).
        let cells = self.num_cells();
        self.cell_start.clear();
        self.cell_start.resize(cells + 1, 0);
        for &c in &unsorted {
            self.cell_start[c as usize + 1] += 1;
        }
        for c in 0..cells {
            self.cell_start[c + 1] += self.cell_start[c];
        }
        // Scatter: a stable sort, so particles keep their relative order within a cell.
        self.cursor.clear();
        self.cursor.extend_from_slice(&self.cell_start[..cells]);
        self.perm.resize(n, 0);
        self.cell_of.resize(n, 0);
        for (old, &c) in unsorted.iter().enumerate() {
            let slot = self.cursor[c as usize] as usize;
            self.cursor[c as usize] += 1;
            self.perm[slot] = old as u32;
            self.cell_of[slot] = c;
        }
        self.unsorted_cell = unsorted;
    }

    /// The (up to) three contiguous index ranges holding the neighbours of cell `cell`.
    #[inline(always)]
    pub fn neighbour_ranges(&self, cell: u32) -> impl Iterator<Item = Range<usize>> + '_ {
        let cx = cell % self.nx;
        let cy = cell / self.nx;
        let x0 = cx.saturating_sub(1);
        let x1 = (cx + 1).min(self.nx - 1);
        let y0 = cy.saturating_sub(1);
        let y1 = (cy + 1).min(self.ny - 1);
        (y0..=y1).map(move |y| {
            let row = y * self.nx;
            self.cell_start[(row + x0) as usize] as usize..self.cell_start[(row + x1 + 1) as usize] as usize
        })
    }

    /// Neighbour ranges of an arbitrary position (used for the static wall grid).
    #[inline(always)]
    pub fn ranges_around(&self, p: Vec2) -> impl Iterator<Item = Range<usize>> + '_ {
        self.neighbour_ranges(self.cell_index(p))
    }
}

/// Gathers `data` into sorted order: `data[new] = old_data[perm[new]]`.
pub fn reorder<T: Copy + Send + Sync>(data: &mut Vec<T>, perm: &[u32], scratch: &mut Vec<T>) {
    debug_assert_eq!(data.len(), perm.len());
    scratch.clear();
    scratch.par_extend(perm.par_iter().with_min_len(PAR_MIN_LEN).map(|&old| data[old as usize]));
    std::mem::swap(data, scratch);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counting_sort_groups_particles_by_cell_and_finds_all_neighbours() {
        let mut grid = CellGrid::new(Vec2::ZERO, Vec2::new(1.0, 1.0), 0.1);
        // A deterministic scatter of points, some outside the grid.
        let pos: Vec<Vec2> = (0..2000)
            .map(|i| {
                let x = ((i * 7919) % 1013) as f32 / 1013.0 * 1.3 - 0.15;
                let y = ((i * 104_729) % 997) as f32 / 997.0 * 1.3 - 0.15;
                Vec2::new(x, y)
            })
            .collect();
        grid.sort(&pos);
        let sorted: Vec<Vec2> = grid.perm.iter().map(|&o| pos[o as usize]).collect();
        for c in 0..grid.num_cells() {
            for i in grid.cell_start[c]..grid.cell_start[c + 1] {
                assert_eq!(grid.cell_index(sorted[i as usize]), c as u32);
            }
        }
        // Every pair closer than the cell size inside the grid is found via the 3 ranges.
        for (a, pa) in sorted.iter().enumerate() {
            let inside = |p: &Vec2| p.x >= -0.1 && p.y >= -0.1 && p.x < 1.1 && p.y < 1.1;
            if !inside(pa) {
                continue;
            }
            let mut found = 0;
            for r in grid.neighbour_ranges(grid.cell_of[a]) {
                found += sorted[r].iter().filter(|pb| pb.distance(*pa) < 0.1).count();
            }
            let brute = sorted.iter().filter(|pb| pb.distance(*pa) < 0.1).count();
            assert_eq!(found, brute, "particle {a} at {pa}");
        }
    }
}
