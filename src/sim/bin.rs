//! Cell binning: a uniform grid of square cells of side kappa h / reach and a counting
//! sort (count, exclusive prefix sum, scatter) so the particles of a cell are contiguous
//! (docs/physics.md, "Particles and neighbours"). A particle's neighbours then lie in
//! 2 reach + 1 contiguous index ranges: the rows cy-reach..=cy+reach, each spanning
//! cells cx-reach..=cx+reach. The solver uses reach 2 (cells of h, a 5x5 scan): the
//! scanned area is 25 h^2 instead of 36 h^2 with cells of 2h, so about 30 % fewer
//! candidates are tested per neighbour found.

use super::kernel::x4::{F4, M4};
use super::NeighbourData;
use glam::Vec2;
use rayon::prelude::*;
use std::ops::Range;

/// Below this many particles the parallel loops run on one thread (rayon's overhead wins).
pub const PAR_MIN_LEN: usize = 512;

#[derive(Debug, Clone)]
pub struct CellGrid {
    /// Lower-left corner of cell (0, 0), m.
    pub origin: Vec2,
    /// Cell side, m (>= the kernel support / `reach`).
    pub cell_size: f32,
    /// Cells scanned on each side of a particle's cell.
    pub reach: u32,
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
}

impl CellGrid {
    /// A grid of cells of side `support` covering [min, max] plus one cell of margin
    /// on every side: the neighbours within `support` are in the 3x3 cells around.
    pub fn new(min: Vec2, max: Vec2, support: f32) -> Self {
        Self::with_reach(min, max, support, 1)
    }

    /// A grid of cells of side `support / reach` covering [min, max] plus a margin of
    /// `support` on every side: the neighbours within `support` are in the
    /// (2 reach + 1)^2 cells around.
    pub fn with_reach(min: Vec2, max: Vec2, support: f32, reach: u32) -> Self {
        let reach = reach.max(1);
        let cell_size = support / reach as f32;
        let origin = min - Vec2::splat(support);
        let extent = max - min + Vec2::splat(2.0 * support);
        let nx = ((extent.x / cell_size).ceil() as u32).max(1);
        let ny = ((extent.y / cell_size).ceil() as u32).max(1);
        Self {
            origin,
            cell_size,
            reach,
            inv_cell: 1.0 / cell_size,
            nx,
            ny,
            cell_start: vec![0; (nx * ny + 1) as usize],
            cell_of: Vec::new(),
            perm: Vec::new(),
            unsorted_cell: Vec::new(),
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
        // `as` truncates toward zero, saturates and maps NaN to 0, so no position can
        // index out of range. Truncation is floor wherever the clamp keeps the value
        // (c >= 0), and both clamp to 0 below it, so this is floor(c) clamped, without
        // the libm call `floor` costs where SSE4.1 is not assumed.
        let cx = (c.x as i64).clamp(0, self.nx as i64 - 1) as u32;
        let cy = (c.y as i64).clamp(0, self.ny as i64 - 1) as u32;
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
        // The counts are stored two places up and scanned in place, so that
        // `cell_start[c + 1]` holds the start of cell c and serves as the scatter's
        // cursor: after the scatter it is the start of cell c + 1, and the array is
        // the cell starts with one entry to drop (no cursor copy of the cells).
        let cells = self.num_cells();
        let starts = &mut self.cell_start;
        starts.clear();
        starts.resize(cells + 2, 0);
        for &c in &unsorted {
            starts[c as usize + 2] += 1;
        }
        // The running sum in a register: a loop-carried add through memory costs
        // about 2 ns a cell, and there are several cells per particle.
        let mut sum = 0u32;
        for s in &mut starts[2..] {
            sum += *s;
            *s = sum;
        }
        // Scatter: a stable sort, so particles keep their relative order within a cell.
        self.perm.resize(n, 0);
        self.cell_of.resize(n, 0);
        for (old, &c) in unsorted.iter().enumerate() {
            let cursor = &mut starts[c as usize + 1];
            let slot = *cursor as usize;
            *cursor += 1;
            self.perm[slot] = old as u32;
            self.cell_of[slot] = c;
        }
        starts.truncate(cells + 1);
        self.unsorted_cell = unsorted;
    }

    /// The (up to) 2 reach + 1 contiguous index ranges holding the neighbours of cell `cell`.
    #[inline(always)]
    pub fn neighbour_ranges(&self, cell: u32) -> impl Iterator<Item = Range<usize>> + '_ {
        let cx = cell % self.nx;
        let cy = cell / self.nx;
        let x0 = cx.saturating_sub(self.reach);
        let x1 = (cx + self.reach).min(self.nx - 1);
        let y0 = cy.saturating_sub(self.reach);
        let y1 = (cy + self.reach).min(self.ny - 1);
        (y0..=y1).map(move |y| {
            let row = y * self.nx;
            self.cell_start[(row + x0) as usize] as usize..self.cell_start[(row + x1 + 1) as usize] as usize
        })
    }

    /// Whether `other` has this grid's cells (origin, cell size, extent and reach):
    /// then a cell index of one is the same cell of the other.
    pub fn same_cells(&self, other: &CellGrid) -> bool {
        self.origin == other.origin
            && self.cell_size == other.cell_size
            && self.nx == other.nx
            && self.ny == other.ny
            && self.reach == other.reach
    }

    /// Per cell: whether any particle sorted into this grid lies in the cells its scan
    /// covers (most cells of a wall's grid are far from every wall particle).
    pub fn occupied_scans(&self) -> Vec<bool> {
        let mut out = Vec::new();
        self.occupied_scans_into(&mut out);
        out
    }

    /// [`CellGrid::occupied_scans`] into `out`, its allocation kept.
    pub fn occupied_scans_into(&self, out: &mut Vec<bool>) {
        out.clear();
        out.extend((0..self.num_cells() as u32).map(|c| self.neighbour_ranges(c).any(|r| !r.is_empty())));
    }

    /// Neighbour ranges of an arbitrary position (used for the static wall grid).
    #[inline(always)]
    pub fn ranges_around(&self, p: Vec2) -> impl Iterator<Item = Range<usize>> + '_ {
        self.neighbour_ranges(self.cell_index(p))
    }
}

/// Capacity of one particle's neighbour list. A 2D lattice at h = 1.3 dx has about
/// 21 neighbours inside the support 2h; a particle with more than this many (a
/// clump) is marked as overflowed and its neighbours are found from the grid again.
pub const NEIGHBOUR_CAP: usize = 44;
/// Stride of the list storage: the capacity plus the slots that absorb the
/// branch-free writes of non-neighbours once a list is full (up to four at a time).
pub const NEIGHBOUR_STRIDE: usize = NEIGHBOUR_CAP + 4;

/// Per-particle neighbour lists (indices b with |r_ab| < support, self included),
/// built once per evaluation by the density pass and reused by the force pass: the
/// positions do not change between the two, so both see the same pairs, and the
/// 3x3-cell candidate scan (about three candidates per neighbour) runs once.
/// Fixed stride [`NEIGHBOUR_STRIDE`]; `count[a] > NEIGHBOUR_CAP` means "overflowed".
#[derive(Debug, Clone, Default)]
pub struct NeighbourList {
    pub count: Vec<u32>,
    pub idx: Vec<u32>,
}

impl NeighbourList {
    pub fn resize(&mut self, n: usize) {
        self.count.resize(n, 0);
        self.idx.resize(n * NEIGHBOUR_STRIDE, 0);
    }

    /// The neighbours of sorted particle `a`.
    #[inline(always)]
    pub fn of<'a>(&'a self, a: usize, grid: &'a CellGrid, pos: &'a [Vec2], support2: f32) -> Neighbours<'a> {
        let list = &self.idx[a * NEIGHBOUR_STRIDE..(a + 1) * NEIGHBOUR_STRIDE];
        Neighbours { list, count: self.count[a] as usize, grid, a, pos, support2 }
    }
}

/// The neighbours of one particle: its list, or the grid when the list overflowed.
#[derive(Clone, Copy)]
pub struct Neighbours<'a> {
    pub list: &'a [u32],
    /// Entries in `list`; more than [`NEIGHBOUR_CAP`]: overflowed, use the grid.
    pub count: usize,
    pub grid: &'a CellGrid,
    pub a: usize,
    pub pos: &'a [Vec2],
    pub support2: f32,
}

impl Neighbours<'_> {
    /// Calls `f(b)` for every neighbour b of particle a (|r_ab|^2 < support2, a itself
    /// included): from the list, or, when it overflowed, from the grid (same test,
    /// same order of candidates, so the same pairs in the same order).
    #[inline(always)]
    pub fn for_each(self, mut f: impl FnMut(usize)) {
        if self.count <= NEIGHBOUR_CAP {
            for &b in &self.list[..self.count] {
                f(b as usize);
            }
        } else {
            let pa = self.pos[self.a];
            for range in self.grid.neighbour_ranges(self.grid.cell_of[self.a]) {
                let start = range.start;
                for (i, pb) in self.pos[range].iter().enumerate() {
                    if (pa - *pb).length_squared() < self.support2 {
                        f(start + i);
                    }
                }
            }
        }
    }
}

/// Four neighbours' [`NeighbourData`], one lane vector per field (structure of
/// arrays), for the pair loops that take four pairs at a time.
#[derive(Clone, Copy)]
pub struct Pack4 {
    pub pos_x: F4,
    pub pos_y: F4,
    pub vel_x: F4,
    pub vel_y: F4,
    pub rho: F4,
    pub p_over_rho2: F4,
    pub mass: F4,
    pub sound_speed: F4,
    /// The lanes that hold a neighbour; the others (the last group's padding) hold
    /// particle a itself and must be masked off (or contribute exactly zero).
    pub valid: M4,
}

// `NeighbourData` is read as two rows of four f32 (see `Pack4::gather`).
const _: () = {
    assert!(std::mem::size_of::<NeighbourData>() == 32);
    assert!(std::mem::align_of::<NeighbourData>() == 4);
    assert!(std::mem::offset_of!(NeighbourData, vel) == 8);
    assert!(std::mem::offset_of!(NeighbourData, rho) == 16);
    assert!(std::mem::offset_of!(NeighbourData, p_over_rho2) == 20);
    assert!(std::mem::offset_of!(NeighbourData, mass) == 24);
    assert!(std::mem::offset_of!(NeighbourData, sound_speed) == 28);
};

impl Pack4 {
    /// `pack[b]` for the four indices, transposed into lanes (two 4x4 transposes).
    #[inline(always)]
    pub fn gather(pack: &[NeighbourData], b: [usize; 4], valid: M4) -> Self {
        #[inline(always)]
        fn rows(d: &NeighbourData) -> (&[f32; 4], &[f32; 4]) {
            // SAFETY: NeighbourData is repr(C), 32 bytes of eight f32 (pos.x, pos.y,
            // vel.x, vel.y, rho, p_over_rho2, mass, sound_speed; asserted above), so
            // it is readable as [f32; 8] with the same lifetime.
            let all = unsafe { &*(d as *const NeighbourData as *const [f32; 8]) };
            let (lo, hi) = all.split_at(4);
            (lo.try_into().unwrap(), hi.try_into().unwrap())
        }
        let (a0, b0) = rows(&pack[b[0]]);
        let (a1, b1) = rows(&pack[b[1]]);
        let (a2, b2) = rows(&pack[b[2]]);
        let (a3, b3) = rows(&pack[b[3]]);
        let [pos_x, pos_y, vel_x, vel_y] = F4::transpose(a0, a1, a2, a3);
        let [rho, p_over_rho2, mass, sound_speed] = F4::transpose(b0, b1, b2, b3);
        Self { pos_x, pos_y, vel_x, vel_y, rho, p_over_rho2, mass, sound_speed, valid }
    }
}

impl Neighbours<'_> {
    /// Whether the neighbours come from the list (else the list overflowed and they
    /// are found from the grid, one at a time, by [`Neighbours::for_each`]).
    #[inline(always)]
    pub fn is_list(&self) -> bool {
        self.count <= NEIGHBOUR_CAP
    }

    /// Calls `f` with the list's neighbours four at a time, in list order, gathered
    /// from `pack`; the last group is padded with particle a (lanes not `valid`).
    /// Only for a list that did not overflow ([`Neighbours::is_list`]).
    #[inline(always)]
    pub fn for_each4(self, pack: &[NeighbourData], mut f: impl FnMut(Pack4)) {
        debug_assert!(self.is_list());
        let list = &self.list[..self.count.min(NEIGHBOUR_CAP)];
        let mut groups = list.chunks_exact(4);
        for g in &mut groups {
            f(Pack4::gather(pack, [g[0] as usize, g[1] as usize, g[2] as usize, g[3] as usize], M4::first(4)));
        }
        let rest = groups.remainder();
        if !rest.is_empty() {
            let at = |i: usize| rest.get(i).map_or(self.a, |&b| b as usize);
            f(Pack4::gather(pack, [at(0), at(1), at(2), at(3)], M4::first(rest.len())));
        }
    }
}

/// Scans the cells around sorted particle `a` and writes the indices b with
/// |r_ab|^2 < support2 into `out` (branch-free: every candidate is written, the
/// count advances only for neighbours), in candidate order. `out` is one list,
/// [`NEIGHBOUR_STRIDE`] long. Returns the true count, which exceeds
/// [`NEIGHBOUR_CAP`] when the list overflowed (its contents are then not to be used).
#[inline(always)]
pub fn build_neighbours(grid: &CellGrid, a: usize, pos: &[Vec2], support2: f32, out: &mut [u32]) -> usize {
    let out: &mut [u32; NEIGHBOUR_STRIDE] = out.try_into().expect("list stride");
    #[cfg(target_arch = "x86_64")]
    if pos.len() >= 4 {
        // SAFETY: SSE2 is part of x86_64; pos holds at least four points.
        return unsafe { build_neighbours_sse2(grid, a, pos, support2, out) };
    }
    build_neighbours_scalar(grid, a, pos, support2, out)
}

#[inline(always)]
fn build_neighbours_scalar(grid: &CellGrid, a: usize, pos: &[Vec2], support2: f32, out: &mut [u32; NEIGHBOUR_STRIDE]) -> usize {
    let pa = pos[a];
    let mut n = 0usize;
    for range in grid.neighbour_ranges(grid.cell_of[a]) {
        let start = range.start;
        for (i, pb) in pos[range].iter().enumerate() {
            let r2 = (pa - *pb).length_squared();
            out[n.min(NEIGHBOUR_CAP)] = (start + i) as u32;
            n += (r2 < support2) as usize;
        }
    }
    n
}

/// [`build_neighbours_scalar`] four candidates at a time: the same r2 (x^2 + y^2 of
/// pa - pb, each rounded as in the scalar code), the same test, the same order, so
/// the same lists. The last group of a row is moved back to end at the row's end,
/// its lanes outside the row masked off.
///
/// # Safety
/// `pos.len() >= 4` (every group of four loaded lies inside `pos`).
#[cfg(target_arch = "x86_64")]
#[inline(always)]
unsafe fn build_neighbours_sse2(grid: &CellGrid, a: usize, pos: &[Vec2], support2: f32, out: &mut [u32; NEIGHBOUR_STRIDE]) -> usize {
    use std::arch::x86_64::*;
    debug_assert!(pos.len() >= 4);
    let pa = pos[a];
    let pav = _mm_setr_ps(pa.x, pa.y, pa.x, pa.y);
    let s2 = _mm_set1_ps(support2);
    let xy = pos.as_ptr() as *const f32;
    let mut n = 0usize;
    // One group of four candidates base..base + 4, the lanes outside `lanes` masked off.
    let mut group = |base: usize, lanes: u32| {
        // SAFETY: base + 4 <= pos.len() (the callers below).
        let (v0, v1) = unsafe { (_mm_loadu_ps(xy.add(2 * base)), _mm_loadu_ps(xy.add(2 * base + 4))) };
        let (d0, d1) = (_mm_sub_ps(pav, v0), _mm_sub_ps(pav, v1));
        let (q0, q1) = (_mm_mul_ps(d0, d0), _mm_mul_ps(d1, d1));
        let r2 = _mm_add_ps(_mm_shuffle_ps::<0b10_00_10_00>(q0, q1), _mm_shuffle_ps::<0b11_01_11_01>(q0, q1));
        let m = (_mm_movemask_ps(_mm_cmplt_ps(r2, s2)) as u32 & lanes) as usize;
        let j = base as u32;
        let w0 = n.min(NEIGHBOUR_CAP);
        let w1 = w0 + (m & 1);
        let w2 = w1 + ((m >> 1) & 1);
        let w3 = w2 + ((m >> 2) & 1);
        // SAFETY: w0 <= NEIGHBOUR_CAP, so w3 <= NEIGHBOUR_CAP + 3 < NEIGHBOUR_STRIDE.
        unsafe {
            *out.get_unchecked_mut(w0) = j;
            *out.get_unchecked_mut(w1) = j + 1;
            *out.get_unchecked_mut(w2) = j + 2;
            *out.get_unchecked_mut(w3) = j + 3;
        }
        n += w3 + ((m >> 3) & 1) - w0;
    };
    for range in grid.neighbour_ranges(grid.cell_of[a]) {
        let (mut i, end) = (range.start, range.end);
        // Whole groups first (no lane mask to compute), then the row's last partial group.
        while i + 4 <= end {
            group(i, 0b1111);
            i += 4;
        }
        if i < end {
            // end - 4 <= i < end; with end < 4 the group starts at 0 (pos.len() >= 4).
            let base = end.max(4) - 4;
            let (lo, hi) = (i - base, end - base);
            group(base, ((1u32 << hi) - 1) & !((1u32 << lo) - 1));
        }
    }
    n
}

/// `v`'s elements as `Some`, or `None` n times where `v` is empty (an array a pass
/// does not write, such as the XSPH correction with XSPH off), so an optional
/// per-particle array zips with the others in one parallel loop.
pub fn optional<T: Send>(v: &mut [T], n: usize) -> impl IndexedParallelIterator<Item = Option<&mut T>> {
    use rayon::iter::Either;
    if v.is_empty() {
        Either::Right((0..n).into_par_iter().map(|_| None))
    } else {
        assert_eq!(v.len(), n, "an optional per-particle array of another length");
        Either::Left(v.par_iter_mut().map(Some))
    }
}

/// Gathers `data` into sorted order: `data[new] = old_data[perm[new]]`.
pub fn reorder<T: Copy + Send + Sync>(data: &mut Vec<T>, perm: &[u32], scratch: &mut Vec<T>) {
    debug_assert_eq!(data.len(), perm.len());
    scratch.clear();
    scratch.par_extend(perm.par_iter().with_min_len(PAR_MIN_LEN).map(|&old| data[old as usize]));
    std::mem::swap(data, scratch);
}

/// A jittered lattice with varied velocities and densities, binned, with its
/// neighbour lists: the input of the tests that hold the four-lane pair loops
/// against the scalar ones.
#[cfg(test)]
pub(crate) fn test_state(support: f32) -> (CellGrid, Vec<Vec2>, Vec<NeighbourData>, NeighbourList) {
    let dx = support / 2.6;
    let mut pos = Vec::new();
    for j in 0..40 {
        for i in 0..40 {
            let s = ((i * 7919 + j * 104_729) % 1013) as f32 / 1013.0 - 0.5;
            let t = ((i * 104_729 + j * 7919) % 997) as f32 / 997.0 - 0.5;
            pos.push(Vec2::new((i as f32 + 0.3 * s) * dx, (j as f32 + 0.3 * t) * dx));
        }
    }
    // A clump, so some lists overflow.
    for i in 0..40 {
        pos.push(Vec2::new(20.0 * dx, 20.0 * dx) + 0.01 * dx * Vec2::new((i % 7) as f32, (i / 7) as f32));
    }
    let mut grid = CellGrid::with_reach(Vec2::ZERO, Vec2::splat(40.0 * dx), support, 2);
    grid.sort(&pos);
    let pos: Vec<Vec2> = grid.perm.iter().map(|&o| pos[o as usize]).collect();
    let pack: Vec<NeighbourData> = pos
        .iter()
        .enumerate()
        .map(|(i, &p)| {
            let u = ((i * 7919) % 101) as f32 / 101.0 - 0.5;
            let v = ((i * 104_729) % 103) as f32 / 103.0 - 0.5;
            let rho = 1000.0 * (1.0 + 0.01 * u);
            NeighbourData {
                pos: p,
                vel: Vec2::new(u, v),
                rho,
                p_over_rho2: 3.0 * u / (rho * rho) + 1e-4,
                mass: dx * dx * 1000.0,
                sound_speed: 20.0 + v,
            }
        })
        .collect();
    let mut list = NeighbourList::default();
    list.resize(pos.len());
    for a in 0..pos.len() {
        let n = build_neighbours(&grid, a, &pos, support * support, &mut list.idx[a * NEIGHBOUR_STRIDE..(a + 1) * NEIGHBOUR_STRIDE]);
        list.count[a] = n as u32;
    }
    (grid, pos, pack, list)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counting_sort_groups_particles_by_cell_and_finds_all_neighbours() {
        check_grid(CellGrid::new(Vec2::ZERO, Vec2::new(1.0, 1.0), 0.1));
        check_grid(CellGrid::with_reach(Vec2::ZERO, Vec2::new(1.0, 1.0), 0.1, 2));
        check_grid(CellGrid::with_reach(Vec2::ZERO, Vec2::new(1.0, 1.0), 0.1, 3));
    }

    #[test]
    fn neighbour_lists_hold_exactly_the_pairs_within_the_support() {
        let mut grid = CellGrid::with_reach(Vec2::ZERO, Vec2::new(1.0, 1.0), 0.1, 2);
        let pos: Vec<Vec2> = (0..3000)
            .map(|i| {
                let x = ((i * 7919) % 1013) as f32 / 1013.0;
                let y = ((i * 104_729) % 997) as f32 / 997.0;
                Vec2::new(x, y)
            })
            .collect();
        grid.sort(&pos);
        let sorted: Vec<Vec2> = grid.perm.iter().map(|&o| pos[o as usize]).collect();
        let support2 = 0.1f32 * 0.1;
        let mut list = NeighbourList::default();
        list.resize(sorted.len());
        let mut overflowed = 0;
        for a in 0..sorted.len() {
            let n = build_neighbours(&grid, a, &sorted, support2, &mut list.idx[a * NEIGHBOUR_STRIDE..(a + 1) * NEIGHBOUR_STRIDE]);
            list.count[a] = n as u32;
            overflowed += (n > NEIGHBOUR_CAP) as usize;
        }
        assert!(overflowed > 0 && overflowed < sorted.len(), "the test should exercise both paths ({overflowed})");
        for a in 0..sorted.len() {
            let mut found = Vec::new();
            list.of(a, &grid, &sorted, support2).for_each(|b| found.push(b));
            let brute: Vec<usize> = (0..sorted.len()).filter(|&b| (sorted[a] - sorted[b]).length_squared() < support2).collect();
            found.sort_unstable();
            assert_eq!(found, brute, "particle {a}");
        }
    }

    #[test]
    fn sse2_and_scalar_lists_agree() {
        let mut grid = CellGrid::with_reach(Vec2::ZERO, Vec2::new(1.0, 1.0), 0.1, 2);
        let pos: Vec<Vec2> = (0..1500)
            .map(|i| {
                let x = ((i * 7919) % 1013) as f32 / 1013.0 * 1.2 - 0.1;
                let y = ((i * 104_729) % 997) as f32 / 997.0 * 1.2 - 0.1;
                Vec2::new(x, y)
            })
            .collect();
        grid.sort(&pos);
        let sorted: Vec<Vec2> = grid.perm.iter().map(|&o| pos[o as usize]).collect();
        for support in [0.02f32, 0.05, 0.1] {
            let support2 = support * support;
            for a in 0..sorted.len() {
                let (mut l1, mut l2) = ([0u32; NEIGHBOUR_STRIDE], [0u32; NEIGHBOUR_STRIDE]);
                let n1 = build_neighbours_scalar(&grid, a, &sorted, support2, &mut l1);
                let n2 = build_neighbours(&grid, a, &sorted, support2, &mut l2);
                assert_eq!(n1, n2, "particle {a}");
                if n1 <= NEIGHBOUR_CAP {
                    assert_eq!(l1[..n1], l2[..n2], "particle {a}");
                }
            }
        }
    }

    fn check_grid(mut grid: CellGrid) {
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
            assert_eq!(found, brute, "particle {a} at {pa}, reach {}", grid.reach);
        }
    }
}
