//! The drift correction on the GPU: the Rust twin of `shaders/xsph.wgsl`, and of the
//! XSPH sum and the particle-shifting sums the CPU fuses into `forces`
//! (src/sim/forces.rs, src/sim/xsph.rs eq 40, src/sim/shifting.rs S1-S4): xsph_a =
//! eps sum_b (m_b / rhobar_ab) (v_b - v_a) W_ab plus the shifting velocity -A h |v_a|
//! f(div r_a) grad C_a. One labelled pass, "sph.xsph", recorded only when the scene's
//! eps > 0 or shifting is on (else nothing is encoded and the integrator drifts with
//! v alone); each is specialised in or out by an `override` constant. Reads the sorted
//! `pos_vel`, the `props` the density pass wrote (rho, P/rho^2, m, c), the grid's
//! `cell_start` and, for shifting with dynamic walls, the walls' particles, props and
//! cell starts.

use super::buffers::{GpuVec, Uniform};
use super::dynamic_walls::GpuWallParticle;
use super::params::GpuSimParams;
use super::profile::BindCounted;
use super::{dispatch_size, GpuContext, GpuError, ShaderFile, WORKGROUP_SIZE};

pub const XSPH_WGSL: ShaderFile = ShaderFile {
    file: "xsph.wgsl",
    source: include_str!("../../shaders/xsph.wgsl"),
    entry_points: &[("xsph_correction", [WORKGROUP_SIZE, 1, 1])],
    overrides: &[WITH_XSPH, WITH_SHIFTING, WITH_WALLS],
};

/// The `override` constants of `shaders/xsph.wgsl`: the XSPH sum, the shifting sums,
/// and the walls' part of the latter.
pub const WITH_XSPH: &str = "WITH_XSPH";
pub const WITH_SHIFTING: &str = "WITH_SHIFTING";
pub const WITH_WALLS: &str = "WITH_WALLS";

/// Dynamic wall particles as the shifting sums read them: sorted by cell on the fluid's
/// grid, their (rho, P/rho^2, m, c), and num_cells + 1 cell starts.
#[derive(Debug, Clone, Copy)]
pub struct XsphWallBindings<'a> {
    pub walls: &'a GpuVec<GpuWallParticle>,
    pub props: &'a GpuVec<[f32; 4]>,
    pub cell_start: &'a GpuVec<u32>,
}

/// The buffers one XSPH pass reads and writes, in sorted (cell) order.
#[derive(Debug, Clone, Copy)]
pub struct XsphBindings<'a> {
    /// (pos.x, pos.y, vel.x, vel.y), m and m/s.
    pub pos_vel: &'a GpuVec<[f32; 4]>,
    /// (rho, P/rho^2, m, c) from the density pass.
    pub props: &'a GpuVec<[f32; 4]>,
    pub cell_start: &'a GpuVec<u32>,
    /// m/s: the correction added to v in the drift.
    pub xsph: &'a GpuVec<[f32; 2]>,
    /// The dynamic walls, when the scene has them (read only with shifting).
    pub walls: Option<XsphWallBindings<'a>>,
}

/// A bound drift-correction pass for `n` particles; `enabled` is false when eps = 0
/// and shifting is off.
#[derive(Debug)]
pub struct XsphGroup {
    pub n: u32,
    pub enabled: bool,
    pipeline: wgpu::ComputePipeline,
    group: wgpu::BindGroup,
}

/// The drift-correction pass's module; its pipelines are specialised per scene (and
/// cached by the context).
#[derive(Debug)]
pub struct GpuXsph {
    module: wgpu::ShaderModule,
    /// One-element stand-ins for the wall bindings of a scene without dynamic walls
    /// (in the layout, never read).
    no_walls: GpuVec<GpuWallParticle>,
    no_wall_props: GpuVec<[f32; 4]>,
    no_wall_cell_start: GpuVec<u32>,
    max_workgroups_per_dim: u32,
}

impl GpuXsph {
    pub fn new(ctx: &GpuContext) -> Result<Self, GpuError> {
        Ok(Self {
            module: ctx.shader_module(&XSPH_WGSL)?,
            no_walls: GpuVec::zeroed(ctx, "sph.xsph.no_walls", 1)?,
            no_wall_props: GpuVec::zeroed(ctx, "sph.xsph.no_wall_props", 1)?,
            no_wall_cell_start: GpuVec::zeroed(ctx, "sph.xsph.no_wall_cell_start", 1)?,
            max_workgroups_per_dim: ctx.limits.max_compute_workgroups_per_dimension,
        })
    }

    /// Binds `b` with `params` (whose `n_particles` must be the arrays' length and
    /// whose `xsph_eps` and `shift_coefficient` decide what the pass sums and whether
    /// [`record`](Self::record) encodes anything).
    ///
    /// # Panics
    /// If the per-particle arrays differ in length.
    pub fn bind(
        &self,
        ctx: &GpuContext,
        params: &Uniform<GpuSimParams>,
        host: &GpuSimParams,
        b: XsphBindings<'_>,
    ) -> Result<XsphGroup, GpuError> {
        let n = b.pos_vel.len();
        for (label, len) in [(b.props.label(), b.props.len()), (b.xsph.label(), b.xsph.len())] {
            assert_eq!(len, n, "xsph pass: `{label}` holds {len} values for {n} particles");
        }
        let (xsph, shifting) = (host.xsph_eps > 0.0, host.shift_coefficient > 0.0);
        let walls = shifting && b.walls.is_some();
        let pipeline = ctx.specialised_pipeline(
            "sph.xsph",
            &self.module,
            "xsph_correction",
            &[(WITH_XSPH, xsph as u8 as f64), (WITH_SHIFTING, shifting as u8 as f64), (WITH_WALLS, walls as u8 as f64)],
        )?;
        let (wall_particles, wall_props, wall_cell_start) = match b.walls.filter(|_| walls) {
            Some(w) => {
                assert_eq!(
                    w.props.len(),
                    w.walls.len(),
                    "xsph pass: `{}` holds {} values for {} walls",
                    w.props.label(),
                    w.props.len(),
                    w.walls.len()
                );
                (w.walls, w.props, w.cell_start)
            }
            None => (&self.no_walls, &self.no_wall_props, &self.no_wall_cell_start),
        };
        let entries = [
            (0, params.binding()),
            (1, b.pos_vel.binding()),
            (2, b.props.binding()),
            (3, b.cell_start.binding()),
            (4, b.xsph.binding()),
            (5, wall_particles.binding()),
            (6, wall_props.binding()),
            (7, wall_cell_start.binding()),
        ];
        let group = ctx.bind_group("sph.xsph", &pipeline, &entries);
        Ok(XsphGroup { n: n as u32, enabled: xsph || shifting, pipeline, group })
    }

    /// Encodes the labelled pass "sph.xsph" when eps > 0 or shifting is on; nothing otherwise.
    pub fn record(&self, encoder: &mut wgpu::CommandEncoder, group: &XsphGroup) {
        if !group.enabled {
            return;
        }
        let mut pass = super::profile::compute_pass(encoder, "sph.xsph");
        pass.set_pipeline(&group.pipeline);
        pass.bind_counted(&group.group);
        let (x, y) = dispatch_size(group.n, WORKGROUP_SIZE, self.max_workgroups_per_dim);
        super::profile::dispatch(&mut pass, x, y, 1);
    }
}
