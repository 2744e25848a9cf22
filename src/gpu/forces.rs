//! The force pass on the GPU: the Rust twin of `shaders/forces.wgsl`, and of the CPU's
//! `forces` (src/sim/forces.rs, without XSPH) and `WallSet::lennard_jones`
//! (src/sim/boundary.rs). It reads props = (rho, P/rho^2, m, c) per particle, the
//! EOS (eq 35/36) of the density the forces see, the CPU's force pack, as the density
//! pass wrote it ([`super::density_rate`]). One labelled pass:
//!
//! "sph.forces": the acceleration (eq 32-34 with gravity) and max_b |mu_ab| per
//! particle, plus the Lennard-Jones wall force (eq 41) when walls are bound (the
//! `forces` entry point specialised with [`WITH_LJ_WALLS`]; without walls the wall
//! loop is compiled out), or with dynamic wall particles bound instead (`forces_dynamic`)
//! their part of eq 32-34 against particles at rest, as `WallGeometry::force_term`
//! (src/sim/dynamic_boundary.rs), with the walls' EOS terms from
//! [`super::dynamic_walls`].
//!
//! Each workgroup then writes the time step's check partial of what it wrote
//! ([`super::time_step`]), so the step's dt needs no reduction pass of its own.
//!
//! Reads particle data sorted by cell (after a binning) and the grid's `cell_start`;
//! the wall particles are sorted into their own `cell_start` on the same grid
//! (`WallSet::grid`, `DynamicWalls::grid`) on the host: the LJ walls once, the dynamic
//! walls again between steps where an obstacle moves.

use super::buffers::{assert_per_particle, GpuVec, Uniform};
use super::dynamic_walls::GpuWallParticle;
use super::params::GpuSimParams;
use super::recorder::Recorder;
use super::{GpuContext, GpuError, ShaderFile, WORKGROUP_SIZE};

pub const FORCES_WGSL: ShaderFile = ShaderFile {
    file: "forces.wgsl",
    source: include_str!("../../shaders/forces.wgsl"),
    includes: &[super::NEIGHBOUR_SCAN_WGSL],
    entry_points: &[("forces", [WORKGROUP_SIZE, 1, 1]), ("forces_dynamic", [WORKGROUP_SIZE, 1, 1])],
    overrides: &[WITH_LJ_WALLS, WITH_TENSILE, WITH_RIEMANN, WITH_XSPH, WITH_SHIFTING],
};

/// The override constant that puts the Riemann solver's pressure (`sim::riemann`,
/// R1-R3) in the pair term of `forces` and `forces_dynamic` (`override WITH_RIEMANN`).
pub const WITH_RIEMANN: &str = "WITH_RIEMANN";

/// The override constant that adds Monaghan's artificial pressure (`sim::tensile`) to
/// the pair term of `forces` and `forces_dynamic` (`override WITH_TENSILE`).
pub const WITH_TENSILE: &str = "WITH_TENSILE";

/// The override constant that adds the Lennard-Jones wall force to `forces`
/// (`override WITH_LJ_WALLS` in `shaders/forces.wgsl`).
pub const WITH_LJ_WALLS: &str = "WITH_LJ_WALLS";

/// The override constants that sum the drift correction in the force loop: XSPH
/// (eq 40, eps > 0) and particle shifting (S1-S4, `shifting.coefficient` > 0), written
/// into [`ForcesBindings::xsph`] (`override WITH_XSPH` / `WITH_SHIFTING`).
pub const WITH_XSPH: &str = "WITH_XSPH";
pub const WITH_SHIFTING: &str = "WITH_SHIFTING";

/// Static wall particles on the GPU: positions sorted by cell and their cell starts
/// (num_cells + 1) on the fluid's grid.
#[derive(Debug, Clone, Copy)]
pub struct WallBindings<'a> {
    /// m
    pub pos: &'a GpuVec<[f32; 2]>,
    pub cell_start: &'a GpuVec<u32>,
}

/// Dynamic wall particles as the force pass reads them: sorted by cell (num_cells + 1
/// cell starts on the fluid's grid), with their (rho, P/rho^2, m, c) per particle.
#[derive(Debug, Clone, Copy)]
pub struct DynamicWallForceBindings<'a> {
    pub walls: &'a GpuVec<GpuWallParticle>,
    pub props: &'a GpuVec<[f32; 4]>,
    pub cell_start: &'a GpuVec<u32>,
}

/// The buffers one force pass reads and writes, in sorted (cell) order, one value
/// per particle except the cell starts.
#[derive(Debug, Clone, Copy)]
pub struct ForcesBindings<'a> {
    /// (pos.x, pos.y, vel.x, vel.y), m and m/s.
    pub pos_vel: &'a GpuVec<[f32; 4]>,
    /// (rho, P/rho^2, m, c) of the density the forces see, written by the density
    /// pass (`density_rate::DensityRateBindings::props`).
    pub props: &'a GpuVec<[f32; 4]>,
    pub cell_start: &'a GpuVec<u32>,
    /// m/s^2
    pub acc: &'a GpuVec<[f32; 2]>,
    /// m/s
    pub mu_max: &'a GpuVec<f32>,
    /// kg/(m^2 s): the density rate the density pass wrote (read by the step check).
    pub drho: &'a GpuVec<f32>,
    /// The step check's partials, one per workgroup, which this pass writes and
    /// "sph.time_step" folds ([`super::time_step::TimeStepGroup::partials`]).
    pub partials: &'a GpuVec<[u32; 8]>,
    /// m/s: the drift correction (XSPH plus shifting) the integrator adds to v in the
    /// drift, written where the params have eps > 0 or shifting on.
    pub xsph: &'a GpuVec<[f32; 2]>,
    /// m/s^2: the walls' part of `acc`, their push on each particle (written with LJ or
    /// dynamic walls; the wall-face gauges read it).
    pub wall_push: &'a GpuVec<[f32; 2]>,
    /// The LJ walls, when the scene has them.
    pub walls: Option<WallBindings<'a>>,
    /// The dynamic wall particles, when the scene has them (not with `walls`).
    pub dynamic_walls: Option<DynamicWallForceBindings<'a>>,
}

/// A bound force pass for `n` particles.
#[derive(Debug)]
pub struct ForcesGroup {
    pub n: u32,
    /// The force pipeline for the scene's walls and artificial pressure.
    pipeline: wgpu::ComputePipeline,
    forces: wgpu::BindGroup,
}

/// What the force pipeline is specialised with besides the walls.
#[derive(Debug, Clone, Copy)]
struct Variant {
    tensile: bool,
    riemann: bool,
    xsph: bool,
    shifting: bool,
}

#[derive(Debug, Clone, Copy)]
enum Walls {
    None,
    LennardJones,
    Dynamic,
}

/// The force pipelines: the EOS built once, the force pass specialised per scene at
/// [`GpuForces::bind`] (the context caches each variant).
#[derive(Debug)]
pub struct GpuForces {
    module: wgpu::ShaderModule,
    /// One-element stand-ins for the LJ wall bindings of `forces` without LJ walls
    /// (in its layout, never read).
    no_wall_pos: GpuVec<[f32; 2]>,
    no_wall_cell_start: GpuVec<u32>,
}

impl GpuForces {
    pub fn new(ctx: &GpuContext) -> Result<Self, GpuError> {
        let module = ctx.shader_module(&FORCES_WGSL)?;
        Ok(Self {
            module,
            no_wall_pos: GpuVec::zeroed(ctx, "sph.forces.no_wall_pos", 1)?,
            no_wall_cell_start: GpuVec::zeroed(ctx, "sph.forces.no_wall_cell_start", 1)?,
        })
    }

    /// Binds `b` with `params` (whose `n_particles` must be the arrays' length; `host`,
    /// its contents, decides whether the artificial pressure and the Riemann solver
    /// are compiled in).
    ///
    /// # Panics
    /// If the per-particle arrays differ in length, or both wall models are bound.
    pub fn bind(
        &self,
        ctx: &GpuContext,
        params: &Uniform<GpuSimParams>,
        host: &GpuSimParams,
        b: ForcesBindings<'_>,
    ) -> Result<ForcesGroup, GpuError> {
        let n = b.pos_vel.len();
        assert_per_particle("force pass", n, &[b.props, b.acc, b.mu_max, b.drho, b.xsph, b.wall_push]);
        assert!(
            b.partials.len() >= (n as u32).div_ceil(WORKGROUP_SIZE) as usize,
            "force pass: `{}` holds {} partials for {n} particles",
            b.partials.label(),
            b.partials.len()
        );
        let mut entries = vec![
            (0, params.binding()),
            (1, b.pos_vel.binding()),
            (2, b.props.binding()),
            (3, b.cell_start.binding()),
            (4, b.acc.binding()),
            (5, b.mu_max.binding()),
            (13, b.drho.binding()),
            (14, b.partials.binding()),
            (15, b.xsph.binding()),
            (16, b.wall_push.binding()),
        ];
        let walls = match (b.walls, b.dynamic_walls) {
            (Some(w), None) => {
                entries.push((6, w.pos.binding()));
                entries.push((7, w.cell_start.binding()));
                Walls::LennardJones
            }
            (None, Some(w)) => {
                assert_eq!(
                    w.props.len(),
                    w.walls.len(),
                    "force pass: `{}` holds {} values for {} walls",
                    w.props.label(),
                    w.props.len(),
                    w.walls.len()
                );
                entries.push((7, w.cell_start.binding()));
                entries.push((11, w.walls.binding()));
                entries.push((12, w.props.binding()));
                Walls::Dynamic
            }
            (None, None) => {
                entries.push((6, self.no_wall_pos.binding()));
                entries.push((7, self.no_wall_cell_start.binding()));
                Walls::None
            }
            (Some(_), Some(_)) => panic!("force pass: LJ and dynamic walls bound together"),
        };
        let variant = Variant {
            tensile: host.tensile_negative > 0.0,
            riemann: host.riemann_on != 0,
            xsph: host.xsph_eps > 0.0,
            shifting: host.shift_coefficient > 0.0,
        };
        let pipeline = self.forces_pipeline(ctx, walls, variant)?;
        let forces = ctx.bind_group("sph.forces", &pipeline, &entries);
        Ok(ForcesGroup { n: n as u32, pipeline, forces })
    }

    fn forces_pipeline(&self, ctx: &GpuContext, walls: Walls, v: Variant) -> Result<wgpu::ComputePipeline, GpuError> {
        let on = |name: &'static str, b: bool| (name, b as u8 as f64);
        let [tensile, riemann, xsph, shifting] =
            [on(WITH_TENSILE, v.tensile), on(WITH_RIEMANN, v.riemann), on(WITH_XSPH, v.xsph), on(WITH_SHIFTING, v.shifting)];
        match walls {
            Walls::None => ctx.specialised_pipeline("sph.forces", &self.module, "forces", &[tensile, riemann, xsph, shifting]),
            Walls::LennardJones => {
                ctx.specialised_pipeline("sph.forces_lj", &self.module, "forces", &[(WITH_LJ_WALLS, 1.0), tensile, riemann, xsph, shifting])
            }
            Walls::Dynamic => {
                ctx.specialised_pipeline("sph.forces_dynamic", &self.module, "forces_dynamic", &[tensile, riemann, xsph, shifting])
            }
        }
    }

    /// Encodes the labelled pass "sph.forces".
    pub fn record(&self, rec: &mut Recorder, group: &ForcesGroup) {
        rec.dispatch_items("sph.forces", &group.pipeline, &group.forces, group.n);
    }
}
