//! Cell binning on the GPU: the Rust twin of `shaders/bin_count.wgsl` and
//! `shaders/scatter.wgsl` (with [`super::prefix_sum`] between them), and of the CPU's
//! `CellGrid::sort` + `reorder` (src/sim/bin.rs). A counting sort (docs/physics.md
//! "Particles and neighbours"):
//!
//! 1. `sph.bin_count`: each particle's cell (as `CellGrid::cell_index`, same f32
//!    operations and clamping) and its rank in the cell from an atomicAdd on the count;
//! 2. `sph.prefix_sum`: the exclusive scan of the num_cells + 1 counts: `cell_start`;
//! 3. `sph.scatter`: particle i to slot cell_start[cell] + rank, writing `perm_atomic`
//!    and the sorted cells `cell_of`;
//! 4. `sph.sort_cells`: the atomics' order within a cell is arbitrary; each slot's
//!    final place is the count of its cell's particles with a smaller index, which
//!    makes the sort stable: `perm` equals the CPU's exactly and runs are deterministic
//!    (one thread per slot, O(k) for a cell of k particles, out of place);
//! 5. `sph.gather`: every registered array reordered, dst[slot] = src[perm[slot]].
//!
//! Where the state is bound for it ([`BinBuffers::gather_packed`], the symplectic
//! Euler step), 4. is `sph.sort_gather` instead: the stable sort moves each particle's
//! pos and vel (packed), rho and mass (and, where the continuity reads it, the
//! last evaluation's drift correction) to their sorted slots itself, so one pass does
//! what the in-cell sort and a gather per array did.

use super::buffers::{assert_per_particle, GpuVec, PerParticle, Uniform};
use super::params::GpuSimParams;
use super::prefix_sum::{PrefixSum, ScanPlan};
use super::profile::BindCounted;
use super::recorder::Recorder;
use super::{GpuContext, GpuError, ShaderFile, WORKGROUP_SIZE};
use bytemuck::Pod;

pub const BIN_COUNT_WGSL: ShaderFile = ShaderFile {
    file: "bin_count.wgsl",
    source: include_str!("../../shaders/bin_count.wgsl"),
    includes: &[],
    entry_points: &[("bin_count", [WORKGROUP_SIZE, 1, 1])],
    overrides: &[],
};

pub const SCATTER_WGSL: ShaderFile = ShaderFile {
    file: "scatter.wgsl",
    source: include_str!("../../shaders/scatter.wgsl"),
    includes: &[],
    entry_points: &[
        ("scatter", [WORKGROUP_SIZE, 1, 1]),
        ("sort_cells", [WORKGROUP_SIZE, 1, 1]),
        ("sort_cells_gather", [WORKGROUP_SIZE, 1, 1]),
        ("gather_b32", [WORKGROUP_SIZE, 1, 1]),
        ("gather_b64", [WORKGROUP_SIZE, 1, 1]),
    ],
    overrides: &[GATHER_DRIFT],
};

/// The override constant by which `sort_cells_gather` also moves the last
/// evaluation's drift correction into sorted order (`override GATHER_DRIFT` in
/// `shaders/scatter.wgsl`; the continuity reads it, `sim::transport_continuity`).
pub const GATHER_DRIFT: &str = "GATHER_DRIFT";

/// Proof that a binning's cell counts were cleared ([`GpuBin::record_clear`]), which
/// [`GpuBin::record_cleared`] takes: the clear is recorded apart (at a step's start,
/// beside the last step's copies), and no binning is recorded without one.
#[must_use = "the binning it permits takes it (GpuBin::record_cleared)"]
#[derive(Debug)]
pub struct CountsCleared(());

/// The binning pipelines, built once.
#[derive(Debug)]
pub struct GpuBin {
    bin_count: wgpu::ComputePipeline,
    scatter: wgpu::ComputePipeline,
    sort_cells: wgpu::ComputePipeline,
    sort_cells_gather: wgpu::ComputePipeline,
    /// `sort_cells_gather` with GATHER_DRIFT.
    sort_cells_gather_drift: wgpu::ComputePipeline,
    /// One-element stand-ins for the drift bindings of the variant without it.
    no_drift: GpuVec<[f32; 2]>,
    no_drift_sorted: GpuVec<[f32; 2]>,
    gather_b32: wgpu::ComputePipeline,
    gather_b64: wgpu::ComputePipeline,
    pub prefix_sum: PrefixSum,
}

/// What one binning writes, for `n` particles on a grid of `num_cells` cells; the
/// counterparts of `CellGrid`'s fields.
#[derive(Debug)]
pub struct BinBuffers {
    pub n: u32,
    pub num_cells: u32,
    /// Cell of each particle, in the input order.
    pub cell_unsorted: GpuVec<u32>,
    /// Each particle's slot within its cell, as the atomics handed them out.
    pub rank: GpuVec<u32>,
    /// num_cells + 1 entries: the counts after `sph.bin_count`, then (scanned in place)
    /// `cell_start[c]..cell_start[c + 1]`, the sorted slots of cell c.
    pub cell_start: GpuVec<u32>,
    /// The permutation as the scatter wrote it: cells in order, the particles within
    /// a cell in the atomics' order.
    pub perm_atomic: GpuVec<u32>,
    /// `perm[slot] = old index`, the sort's (stable) permutation.
    pub perm: GpuVec<u32>,
    /// Cell of each slot, in sorted order.
    pub cell_of: GpuVec<u32>,
    scan: ScanPlan,
    count_group: wgpu::BindGroup,
    scatter_group: wgpu::BindGroup,
    sort_group: wgpu::BindGroup,
    gathers: Vec<Gather>,
    /// `sph.sort_gather`'s group, where [`BinBuffers::gather_packed`] bound the state.
    sort_gather_group: Option<wgpu::BindGroup>,
    /// That group's pipeline is the one with GATHER_DRIFT.
    sort_gather_drift: bool,
}

/// The state the in-cell sort moves into sorted order itself ([`BinBuffers::gather_packed`]):
/// the arrays it reads (the binning's positions among them) and writes.
#[derive(Debug, Clone, Copy)]
pub struct PackedGather<'a> {
    /// m, m/s, kg/m^2, kg/m, one per particle, in the order the binning reads them.
    pub pos: &'a GpuVec<[f32; 2]>,
    pub vel: &'a GpuVec<[f32; 2]>,
    pub rho: &'a GpuVec<f32>,
    pub mass: &'a GpuVec<f32>,
    /// (pos, vel) in sorted order.
    pub pos_vel: &'a GpuVec<[f32; 4]>,
    pub rho_sorted: &'a GpuVec<f32>,
    pub mass_sorted: &'a GpuVec<f32>,
    /// (the last evaluation's drift correction in the binning's order, its sorted
    /// copy), m/s, where the continuity reads it (`sim::transport_continuity`).
    pub drift: Option<DriftGather<'a>>,
}

/// A drift correction to gather: (the binning's order, m/s; the sorted copy written).
pub type DriftGather<'a> = (&'a GpuVec<[f32; 2]>, &'a GpuVec<[f32; 2]>);

#[derive(Debug)]
struct Gather {
    wide: bool,
    group: wgpu::BindGroup,
}

impl BinBuffers {
    /// Buffers for binning the positions `pos` with the grid and count in `params`
    /// (`num_cells` must be its nx * ny).
    pub fn new(
        ctx: &GpuContext,
        bin: &GpuBin,
        params: &Uniform<GpuSimParams>,
        pos: &GpuVec<[f32; 2]>,
        num_cells: u32,
    ) -> Result<Self, GpuError> {
        let n = pos.len();
        let cell_unsorted = GpuVec::zeroed(ctx, "sph.bin.cell_unsorted", n)?;
        let rank = GpuVec::zeroed(ctx, "sph.bin.rank", n)?;
        let cell_start = GpuVec::zeroed(ctx, "sph.bin.cell_start", num_cells as usize + 1)?;
        let perm_atomic = GpuVec::zeroed(ctx, "sph.bin.perm_atomic", n)?;
        let perm = GpuVec::zeroed(ctx, "sph.bin.perm", n)?;
        let cell_of = GpuVec::zeroed(ctx, "sph.bin.cell_of", n)?;
        let scan = ScanPlan::new(ctx, &bin.prefix_sum, &cell_start, num_cells + 1)?;
        let group = |label: &str, pipeline: &wgpu::ComputePipeline, entries: &[(u32, wgpu::BindingResource<'_>)]| {
            ctx.bind_group(label, pipeline, entries)
        };
        let count_group = group(
            "sph.bin_count",
            &bin.bin_count,
            &[(0, params.binding()), (1, pos.binding()), (2, cell_unsorted.binding()), (3, rank.binding()), (4, cell_start.binding())],
        );
        let scatter_group = group(
            "sph.scatter",
            &bin.scatter,
            &[
                (0, params.binding()),
                (1, cell_unsorted.binding()),
                (2, rank.binding()),
                (3, cell_start.binding()),
                (5, cell_of.binding()),
                (10, perm_atomic.binding()),
            ],
        );
        let sort_group = group(
            "sph.sort_cells",
            &bin.sort_cells,
            &[(0, params.binding()), (3, cell_start.binding()), (4, perm.binding()), (5, cell_of.binding()), (10, perm_atomic.binding())],
        );
        Ok(Self {
            n: n as u32,
            num_cells,
            cell_unsorted,
            rank,
            cell_start,
            perm,
            cell_of,
            perm_atomic,
            scan,
            count_group,
            scatter_group,
            sort_group,
            gathers: Vec::new(),
            sort_gather_group: None,
            sort_gather_drift: false,
        })
    }

    /// Makes the in-cell sort write `g`'s state in sorted order itself (pass
    /// `sph.sort_gather` in place of `sph.sort_cells`). `g.pos` must be the positions
    /// these buffers bin (the cell is recomputed from them).
    ///
    /// # Panics
    /// If an array does not hold one value per particle.
    pub fn gather_packed(&mut self, ctx: &GpuContext, bin: &GpuBin, params: &Uniform<GpuSimParams>, g: PackedGather<'_>) {
        let mut arrays: Vec<&dyn PerParticle> = vec![g.pos, g.vel, g.rho, g.mass, g.pos_vel, g.rho_sorted, g.mass_sorted];
        if let Some((d, ds)) = g.drift {
            arrays.extend([d as &dyn PerParticle, ds]);
        }
        assert_per_particle("packed gather", self.n as usize, &arrays);
        let (drift, drift_sorted) = g.drift.unwrap_or((&bin.no_drift, &bin.no_drift_sorted));
        self.sort_gather_drift = g.drift.is_some();
        let entries = [
            (0, params.binding()),
            (3, self.cell_start.binding()),
            (4, self.perm.binding()),
            (10, self.perm_atomic.binding()),
            (11, g.pos.binding()),
            (12, g.vel.binding()),
            (13, g.rho.binding()),
            (14, g.mass.binding()),
            (15, g.pos_vel.binding()),
            (16, g.rho_sorted.binding()),
            (17, g.mass_sorted.binding()),
            (18, drift.binding()),
            (19, drift_sorted.binding()),
        ];
        let pipeline = if self.sort_gather_drift { &bin.sort_cells_gather_drift } else { &bin.sort_cells_gather };
        self.sort_gather_group = Some(ctx.bind_group("sph.sort_gather", pipeline, &entries));
    }

    /// Registers an array to reorder into sorted order at every binning:
    /// dst[slot] = src[perm[slot]], copied as bits. `T` must be 4 or 8 bytes (f32, u32,
    /// `[f32; 2]`); both arrays hold one value per particle.
    pub fn add_gather<T: Pod>(&mut self, ctx: &GpuContext, bin: &GpuBin, params: &Uniform<GpuSimParams>, src: &GpuVec<T>, dst: &GpuVec<T>) {
        let size = std::mem::size_of::<T>();
        assert!(size == 4 || size == 8, "gather of `{}`: elements of {size} bytes (only 4 or 8 are supported)", src.label());
        assert!(
            src.len() == self.n as usize && dst.len() == self.n as usize,
            "gather `{}` -> `{}`: {} and {} values for {} particles",
            src.label(),
            dst.label(),
            src.len(),
            dst.len(),
            self.n
        );
        let wide = size == 8;
        let (pipeline, src_binding) = if wide { (&bin.gather_b64, 8) } else { (&bin.gather_b32, 6) };
        let entries = [
            wgpu::BindGroupEntry { binding: 0, resource: params.binding() },
            wgpu::BindGroupEntry { binding: 4, resource: self.perm.binding() },
            wgpu::BindGroupEntry { binding: src_binding, resource: src.binding() },
            wgpu::BindGroupEntry { binding: src_binding + 1, resource: dst.binding() },
        ];
        let group = ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some(&format!("sph.gather.{}", dst.label())),
            layout: &pipeline.get_bind_group_layout(0),
            entries: &entries,
        });
        super::profile::register(&group, &entries);
        self.gathers.push(Gather { wide, group });
    }
}

impl GpuBin {
    pub fn new(ctx: &GpuContext) -> Result<Self, GpuError> {
        let count_module = ctx.shader_module(&BIN_COUNT_WGSL)?;
        let scatter_module = ctx.shader_module(&SCATTER_WGSL)?;
        Ok(Self {
            bin_count: ctx.compute_pipeline("sph.bin_count", &count_module, "bin_count")?,
            scatter: ctx.compute_pipeline("sph.scatter", &scatter_module, "scatter")?,
            sort_cells: ctx.compute_pipeline("sph.sort_cells", &scatter_module, "sort_cells")?,
            sort_cells_gather: ctx.compute_pipeline("sph.sort_gather", &scatter_module, "sort_cells_gather")?,
            sort_cells_gather_drift: ctx.specialised_pipeline(
                "sph.sort_gather_drift",
                &scatter_module,
                "sort_cells_gather",
                &[(GATHER_DRIFT, 1.0)],
            )?,
            no_drift: GpuVec::zeroed(ctx, "sph.sort_gather.no_drift", 1)?,
            no_drift_sorted: GpuVec::zeroed(ctx, "sph.sort_gather.no_drift_sorted", 1)?,
            gather_b32: ctx.compute_pipeline("sph.gather_b32", &scatter_module, "gather_b32")?,
            gather_b64: ctx.compute_pipeline("sph.gather_b64", &scatter_module, "gather_b64")?,
            prefix_sum: PrefixSum::new(ctx)?,
        })
    }

    /// Encodes the sph.sort_cells pass alone (sph.sort_gather where the state is bound).
    fn record_sort_cells(&self, rec: &mut Recorder, buffers: &BinBuffers) {
        let (label, pipeline, group) = match &buffers.sort_gather_group {
            Some(g) if buffers.sort_gather_drift => ("sph.sort_gather", &self.sort_cells_gather_drift, g),
            Some(g) => ("sph.sort_gather", &self.sort_cells_gather, g),
            None => ("sph.sort_cells", &self.sort_cells, &buffers.sort_group),
        };
        rec.dispatch_items(label, pipeline, group, buffers.n);
    }

    /// Encodes the clearing of the cell counts a binning starts from. The solver
    /// records it at the start of each step, with the last step's copies, so a step's
    /// dispatches share one compute pass (nothing between reads `cell_start`).
    pub fn record_clear(&self, rec: &mut Recorder, buffers: &BinBuffers) -> CountsCleared {
        // The counts accumulate with atomics: they start from zero every binning.
        rec.encoder().clear_buffer(buffers.cell_start.buffer(), 0, None);
        CountsCleared(())
    }

    /// Encodes one binning of `buffers`, whose cell counts [`Self::record_clear`]
    /// cleared (`_cleared`, its token): the labelled passes sph.bin_count,
    /// sph.prefix_sum, sph.scatter, sph.sort_cells (or sph.sort_gather) and sph.gather
    /// (where arrays are registered).
    pub fn record_cleared(&self, rec: &mut Recorder, buffers: &BinBuffers, _cleared: CountsCleared) {
        rec.dispatch_items("sph.bin_count", &self.bin_count, &buffers.count_group, buffers.n);
        self.prefix_sum.record(rec, &buffers.scan);
        rec.dispatch_items("sph.scatter", &self.scatter, &buffers.scatter_group, buffers.n);
        self.record_sort_cells(rec, buffers);
        if !buffers.gathers.is_empty() {
            let (x, y) = rec.workgroups(buffers.n);
            rec.pass("sph.gather", |pass| {
                for g in &buffers.gathers {
                    pass.set_pipeline(if g.wide { &self.gather_b64 } else { &self.gather_b32 });
                    pass.bind_counted(&g.group);
                    super::profile::dispatch(pass, x, y, 1);
                }
            });
        }
    }

    /// Encodes one whole binning: [`Self::record_clear`], [`Self::record_cleared`].
    pub fn record(&self, rec: &mut Recorder, buffers: &BinBuffers) {
        let cleared = self.record_clear(rec, buffers);
        self.record_cleared(rec, buffers, cleared);
    }
}
