//! The XSPH correction on the GPU: the Rust twin of `shaders/xsph.wgsl`, and of the
//! XSPH sum the CPU fuses into `forces` (src/sim/forces.rs, src/sim/xsph.rs, eq 40):
//! xsph_a = eps sum_b (m_b / rhobar_ab) (v_b - v_a) W_ab. One labelled pass,
//! "sph.xsph", recorded only when the scene's eps > 0 (else nothing is encoded and
//! the integrator drifts with v alone). Reads the sorted `pos_vel`, the `props` that
//! "sph.eos" wrote (rho, P/rho^2, m, c) and the grid's `cell_start`.

use super::buffers::{GpuVec, Uniform};
use super::params::GpuSimParams;
use super::profile::BindCounted;
use super::{dispatch_size, GpuContext, GpuError, ShaderFile, WORKGROUP_SIZE};

pub const XSPH_WGSL: ShaderFile = ShaderFile {
    file: "xsph.wgsl",
    source: include_str!("../../shaders/xsph.wgsl"),
    entry_points: &[("xsph_correction", [WORKGROUP_SIZE, 1, 1])],
    overrides: &[],
};

/// The buffers one XSPH pass reads and writes, in sorted (cell) order.
#[derive(Debug, Clone, Copy)]
pub struct XsphBindings<'a> {
    /// (pos.x, pos.y, vel.x, vel.y), m and m/s.
    pub pos_vel: &'a GpuVec<[f32; 4]>,
    /// (rho, P/rho^2, m, c) from "sph.eos".
    pub props: &'a GpuVec<[f32; 4]>,
    pub cell_start: &'a GpuVec<u32>,
    /// m/s: the correction added to v in the drift.
    pub xsph: &'a GpuVec<[f32; 2]>,
}

/// A bound XSPH pass for `n` particles; `enabled` is false when eps = 0.
#[derive(Debug)]
pub struct XsphGroup {
    pub n: u32,
    pub enabled: bool,
    group: wgpu::BindGroup,
}

/// The XSPH pipeline, built once.
#[derive(Debug)]
pub struct GpuXsph {
    pipeline: wgpu::ComputePipeline,
    max_workgroups_per_dim: u32,
}

impl GpuXsph {
    pub fn new(ctx: &GpuContext) -> Result<Self, GpuError> {
        let module = ctx.shader_module(&XSPH_WGSL)?;
        Ok(Self {
            pipeline: ctx.compute_pipeline("sph.xsph", &module, "xsph_correction")?,
            max_workgroups_per_dim: ctx.limits.max_compute_workgroups_per_dimension,
        })
    }

    /// Binds `b` with `params` (whose `n_particles` must be the arrays' length and
    /// whose `xsph_eps` decides whether [`record`](Self::record) encodes anything).
    ///
    /// # Panics
    /// If the per-particle arrays differ in length.
    pub fn bind(&self, ctx: &GpuContext, params: &Uniform<GpuSimParams>, host: &GpuSimParams, b: XsphBindings<'_>) -> XsphGroup {
        let n = b.pos_vel.len();
        for (label, len) in [(b.props.label(), b.props.len()), (b.xsph.label(), b.xsph.len())] {
            assert_eq!(len, n, "xsph pass: `{label}` holds {len} values for {n} particles");
        }
        let entries =
            [(0, params.binding()), (1, b.pos_vel.binding()), (2, b.props.binding()), (3, b.cell_start.binding()), (4, b.xsph.binding())];
        let group = ctx.bind_group("sph.xsph", &self.pipeline, &entries);
        XsphGroup { n: n as u32, enabled: host.xsph_eps > 0.0, group }
    }

    /// Encodes the labelled pass "sph.xsph" when eps > 0; nothing otherwise.
    pub fn record(&self, encoder: &mut wgpu::CommandEncoder, group: &XsphGroup) {
        if !group.enabled {
            return;
        }
        let mut pass = super::profile::compute_pass(encoder, "sph.xsph");
        pass.set_pipeline(&self.pipeline);
        pass.bind_counted(&group.group);
        let (x, y) = dispatch_size(group.n, WORKGROUP_SIZE, self.max_workgroups_per_dim);
        super::profile::dispatch(&mut pass, x, y, 1);
    }
}
