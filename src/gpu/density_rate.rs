//! The density pass on the GPU: the Rust twin of `shaders/density_rate.wgsl`, and of
//! the CPU's `density_pass` (src/sim/density_rate.rs) without its neighbour lists:
//! the continuity rate (eq 25, with the delta-SPH term when the scene's delta > 0)
//! into `drho`, or the summation density (eq 8) into `rho_out` (and `drho` = 0), by
//! the params' density mode; with `advance` (continuity) the density advanced by the
//! step being taken into `rho_out` too; in every mode the EOS terms of the density
//! the forces see into `props` (the CPU's force pack). Reads particle data sorted by
//! cell (after a binning) and the grid's `cell_start`; one labelled pass,
//! "sph.density_rate".

use super::buffers::{assert_per_particle, GpuVec, PerParticle, Uniform};
use super::dynamic_walls::GpuWallParticle;
use super::params::GpuSimParams;
use super::recorder::Recorder;
use super::{GpuContext, GpuError, ShaderFile, WORKGROUP_SIZE};

pub const DENSITY_RATE_WGSL: ShaderFile = ShaderFile {
    file: "density_rate.wgsl",
    source: include_str!("../../shaders/density_rate.wgsl"),
    includes: &[super::NEIGHBOUR_SCAN_WGSL],
    entry_points: &[("density_rate", [WORKGROUP_SIZE, 1, 1])],
    overrides: &[WITH_DYNAMIC_WALLS, WITH_RIEMANN, WITH_ADVANCE, WITH_TRANSPORT],
};

/// The override constant by which the continuity's velocity terms, fluid and walls,
/// read the transport velocity v + dv (`sim::transport_continuity`; `override
/// WITH_TRANSPORT` in `shaders/density_rate.wgsl`).
pub const WITH_TRANSPORT: &str = "WITH_TRANSPORT";

/// The override constant that advances the density by the step being taken,
/// rho_out = rho + dt drho (`override WITH_ADVANCE` in `shaders/density_rate.wgsl`).
pub const WITH_ADVANCE: &str = "WITH_ADVANCE";

/// The override constant that adds the Riemann solver's pressure-jump term (R4 of
/// `sim::riemann`; `override WITH_RIEMANN` in `shaders/density_rate.wgsl`).
pub const WITH_RIEMANN: &str = "WITH_RIEMANN";

/// The override constant that adds the dynamic walls' part of the sum
/// (`override WITH_DYNAMIC_WALLS` in `shaders/density_rate.wgsl`).
pub const WITH_DYNAMIC_WALLS: &str = "WITH_DYNAMIC_WALLS";

/// Dynamic wall particles as the density pass reads them: sorted by cell of the
/// fluid's grid, with their cell starts (num_cells + 1).
#[derive(Debug, Clone, Copy)]
pub struct DensityWallBindings<'a> {
    pub walls: &'a GpuVec<GpuWallParticle>,
    pub cell_start: &'a GpuVec<u32>,
}

/// The buffers one density pass reads and writes, all in sorted (cell) order, one
/// value per particle except `cell_start` (num_cells + 1).
#[derive(Debug, Clone, Copy)]
pub struct DensityRateBindings<'a> {
    /// (pos.x, pos.y, vel.x, vel.y), m and m/s.
    pub pos_vel: &'a GpuVec<[f32; 4]>,
    /// kg/m^2
    pub rho: &'a GpuVec<f32>,
    /// kg/m
    pub mass: &'a GpuVec<f32>,
    pub cell_start: &'a GpuVec<u32>,
    /// kg/(m^2 s): the continuity rate, or 0 in summation mode.
    pub drho: &'a GpuVec<f32>,
    /// kg/m^2: the summation density, or with `advance` the advanced one (written in
    /// those cases only; must not be `rho`).
    pub rho_out: &'a GpuVec<f32>,
    /// (rho, P/rho^2, m, c) of the density the forces see: `rho_out` where written,
    /// else `rho`.
    pub props: &'a GpuVec<[f32; 4]>,
    /// The step being taken (one value): its dt advances the density with `advance`.
    pub taken: &'a GpuVec<super::time_step::GpuStep>,
    /// Continuity: rho_out = rho + dt drho (the symplectic Euler step).
    pub advance: bool,
    /// The dynamic wall particles, when the scene has them.
    pub walls: Option<DensityWallBindings<'a>>,
    /// m/s: the last evaluation's drift correction, sorted, where the continuity reads
    /// the transport velocity (`sim::transport_continuity`).
    pub drift: Option<&'a GpuVec<[f32; 2]>>,
}

/// A bound density pass for `n` particles, with the pipeline specialised for it.
#[derive(Debug)]
pub struct DensityRateGroup {
    pub n: u32,
    pipeline: wgpu::ComputePipeline,
    group: wgpu::BindGroup,
}

/// The density pass's shader; its pipelines are specialised at [`GpuDensityRate::bind`]
/// (the context caches each variant).
#[derive(Debug)]
pub struct GpuDensityRate {
    module: wgpu::ShaderModule,
    /// One-element stand-ins for the wall bindings of the pipeline without walls (in
    /// its layout, never read).
    no_walls: GpuVec<GpuWallParticle>,
    no_wall_cell_start: GpuVec<u32>,
    no_drift: GpuVec<[f32; 2]>,
}

impl GpuDensityRate {
    pub fn new(ctx: &GpuContext) -> Result<Self, GpuError> {
        let module = ctx.shader_module(&DENSITY_RATE_WGSL)?;
        Ok(Self {
            module,
            no_walls: GpuVec::zeroed(ctx, "sph.density_rate.no_walls", 1)?,
            no_wall_cell_start: GpuVec::zeroed(ctx, "sph.density_rate.no_wall_cell_start", 1)?,
            no_drift: GpuVec::zeroed(ctx, "sph.density_rate.no_drift", 1)?,
        })
    }

    /// Binds `b` with `params` (whose `n_particles` must be the arrays' length; `host`,
    /// its contents, decides whether the Riemann solver's term is compiled in).
    ///
    /// # Panics
    /// If the per-particle arrays differ in length.
    pub fn bind(
        &self,
        ctx: &GpuContext,
        params: &Uniform<GpuSimParams>,
        host: &GpuSimParams,
        b: DensityRateBindings<'_>,
    ) -> Result<DensityRateGroup, GpuError> {
        let n = b.pos_vel.len();
        let mut arrays: Vec<&dyn PerParticle> = vec![b.rho, b.mass, b.drho, b.rho_out, b.props];
        arrays.extend(b.drift.map(|d| d as &dyn PerParticle));
        assert_per_particle("density pass", n, &arrays);
        let mut entries = vec![
            (0, params.binding()),
            (1, b.pos_vel.binding()),
            (2, b.rho.binding()),
            (3, b.mass.binding()),
            (4, b.cell_start.binding()),
            (5, b.drho.binding()),
            (6, b.rho_out.binding()),
        ];
        let (walls, wall_cell_start) = match b.walls {
            Some(w) => {
                assert_eq!(w.cell_start.len(), b.cell_start.len(), "density pass: the walls' cell starts are not on the fluid's grid");
                (w.walls, w.cell_start)
            }
            None => (&self.no_walls, &self.no_wall_cell_start),
        };
        entries.push((7, walls.binding()));
        entries.push((8, wall_cell_start.binding()));
        entries.push((9, b.taken.binding()));
        entries.push((10, b.props.binding()));
        entries.push((11, b.drift.unwrap_or(&self.no_drift).binding()));
        let constants = [
            (WITH_DYNAMIC_WALLS, b.walls.is_some() as u8 as f64),
            (WITH_RIEMANN, (host.riemann_on != 0) as u8 as f64),
            (WITH_ADVANCE, b.advance as u8 as f64),
            (WITH_TRANSPORT, b.drift.is_some() as u8 as f64),
        ];
        let pipeline = ctx.specialised_pipeline("sph.density_rate", &self.module, "density_rate", &constants)?;
        let group = ctx.bind_group("sph.density_rate", &pipeline, &entries);
        Ok(DensityRateGroup { n: n as u32, pipeline, group })
    }

    /// Encodes the labelled pass "sph.density_rate".
    pub fn record(&self, rec: &mut Recorder, group: &DensityRateGroup) {
        rec.dispatch_items("sph.density_rate", &group.pipeline, &group.group, group.n);
    }
}
