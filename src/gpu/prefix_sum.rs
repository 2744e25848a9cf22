//! Exclusive prefix sum of a u32 buffer, in place: the Rust twin of
//! `shaders/prefix_sum.wgsl` (counting sort pass 2: cell counts -> `cell_start`; CPU
//! twin: the scan loop of `CellGrid::sort`).
//!
//! A multi-block scan: each workgroup scans a block of [`SCAN_BLOCK`] elements and
//! writes the block's total one level up; the totals are scanned the same way until
//! one block remains; then each level adds its blocks' offsets, top level first down.
//! Three levels cover 2^30 elements.

use super::buffers::{GpuVec, Uniform};
use super::profile::BindCounted;
use super::recorder::Recorder;
use super::{dispatch_size, GpuContext, GpuError, ShaderFile, WORKGROUP_SIZE};
use bytemuck::{Pod, Zeroable};

/// Elements per workgroup: WG_SIZE threads x 4 (`SCAN_BLOCK` in `shaders/prefix_sum.wgsl`).
pub const SCAN_BLOCK: u32 = 1024;

pub const PREFIX_SUM_WGSL: ShaderFile = ShaderFile {
    file: "prefix_sum.wgsl",
    source: include_str!("../../shaders/prefix_sum.wgsl"),
    includes: &[],
    entry_points: &[("scan_blocks", [WORKGROUP_SIZE, 1, 1]), ("scan_add", [WORKGROUP_SIZE, 1, 1])],
    overrides: &[],
};

/// Kept in sync with `ScanParams` in `shaders/common.wgsl` (a uniform, padded to 16 bytes).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Pod, Zeroable)]
pub struct ScanParams {
    /// Elements of this level.
    pub len: u32,
    pub _pad0: u32,
    pub _pad1: u32,
    pub _pad2: u32,
}

/// The scan's pipelines, built once.
#[derive(Debug)]
pub struct PrefixSum {
    scan_blocks: wgpu::ComputePipeline,
    scan_add: wgpu::ComputePipeline,
    max_workgroups_per_dim: u32,
}

/// One level of a scan: its input (`len` elements) and the totals of its blocks.
#[derive(Debug)]
struct Level {
    blocks: u32,
    _params: Uniform<ScanParams>,
    sums: GpuVec<u32>,
    scan_group: wgpu::BindGroup,
    add_group: wgpu::BindGroup,
}

/// The buffers of one scan of a given buffer: the block totals of every level.
#[derive(Debug)]
pub struct ScanPlan {
    len: u32,
    levels: Vec<Level>,
}

impl ScanPlan {
    /// A plan for scanning the first `len` elements of `data` (len <= data.len()).
    pub fn new(ctx: &GpuContext, scan: &PrefixSum, data: &GpuVec<u32>, len: u32) -> Result<Self, GpuError> {
        assert!(len as usize <= data.len(), "scanning {len} elements of `{}` ({} long)", data.label(), data.len());
        let mut levels: Vec<Level> = Vec::new();
        let mut level_len = len;
        loop {
            let blocks = level_len.div_ceil(SCAN_BLOCK).max(1);
            let i = levels.len();
            let params =
                Uniform::new(ctx, &format!("sph.prefix_sum.params{i}"), &ScanParams { len: level_len, _pad0: 0, _pad1: 0, _pad2: 0 });
            let sums = GpuVec::<u32>::zeroed(ctx, &format!("sph.prefix_sum.block_sums{i}"), blocks as usize)?;
            let input = levels.last().map_or(data.buffer(), |l| l.sums.buffer());
            let group = |pipeline: &wgpu::ComputePipeline, name: &str| {
                let entries = [
                    wgpu::BindGroupEntry { binding: 0, resource: params.binding() },
                    wgpu::BindGroupEntry { binding: 1, resource: input.as_entire_binding() },
                    wgpu::BindGroupEntry { binding: 2, resource: sums.binding() },
                ];
                let group = ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
                    label: Some(&format!("sph.prefix_sum.{name}{i}")),
                    layout: &pipeline.get_bind_group_layout(0),
                    entries: &entries,
                });
                super::profile::register(&group, &entries);
                group
            };
            let (scan_group, add_group) = (group(&scan.scan_blocks, "scan_blocks"), group(&scan.scan_add, "scan_add"));
            levels.push(Level { blocks, _params: params, sums, scan_group, add_group });
            if blocks == 1 {
                break;
            }
            level_len = blocks;
        }
        Ok(Self { len, levels })
    }

    /// Elements scanned.
    pub fn len(&self) -> u32 {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The sum of all elements, written by the scan (one value).
    pub fn total(&self) -> &GpuVec<u32> {
        &self.levels[self.levels.len() - 1].sums
    }
}

impl PrefixSum {
    pub fn new(ctx: &GpuContext) -> Result<Self, GpuError> {
        let module = ctx.shader_module(&PREFIX_SUM_WGSL)?;
        Ok(Self {
            scan_blocks: ctx.compute_pipeline("sph.prefix_sum.scan_blocks", &module, "scan_blocks")?,
            scan_add: ctx.compute_pipeline("sph.prefix_sum.scan_add", &module, "scan_add")?,
            max_workgroups_per_dim: ctx.limits.max_compute_workgroups_per_dimension,
        })
    }

    /// Encodes the scan of `plan`'s buffer as one labelled pass ("sph.prefix_sum");
    /// wgpu orders the dispatches of a compute pass, so each level sees the last.
    pub fn record(&self, rec: &mut Recorder, plan: &ScanPlan) {
        rec.pass("sph.prefix_sum", |pass| {
            // Up: scan every level's blocks, writing their totals one level up.
            pass.set_pipeline(&self.scan_blocks);
            for level in &plan.levels {
                let (x, y) = dispatch_size(level.blocks, 1, self.max_workgroups_per_dim);
                pass.bind_counted(&level.scan_group);
                super::profile::dispatch(pass, x, y, 1);
            }
            // Down: the top level is one block, complete; every level below adds the
            // scanned totals of the level above to its blocks.
            pass.set_pipeline(&self.scan_add);
            for level in plan.levels.iter().rev().skip(1) {
                let (x, y) = dispatch_size(level.blocks, 1, self.max_workgroups_per_dim);
                pass.bind_counted(&level.add_group);
                super::profile::dispatch(pass, x, y, 1);
            }
        });
    }
}
