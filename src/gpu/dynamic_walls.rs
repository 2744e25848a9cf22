//! Dynamic boundary particles on the GPU: the Rust twin of `shaders/dynamic_walls.wgsl`,
//! and of the CPU's `DynamicWalls` (src/sim/dynamic_boundary.rs; Crespo et al. 2007,
//! docs/physics.md "Boundaries"): wall layers at fixed positions whose density evolves by
//! eq 25 from the fluid near them (or eq 8 in summation mode), advanced like the fluid's.
//! Their part of the fluid's density sum is `density_rate` specialised with
//! [`super::density_rate::WITH_DYNAMIC_WALLS`], and of its forces `forces_dynamic`
//! ([`super::forces`]).
//!
//! The walls are sorted by cell of the fluid's grid on the host (`DynamicWalls::new`
//! did it) and uploaded with their cell starts; where an obstacle moves, the stepper
//! places and re-sorts them on the host between steps and uploads them again
//! (`GpuSolver::upload_walls`). Each pass below is one labelled pass (a compute pass
//! of its own only while a profile times it: `Recorder`), one thread per wall particle
//! ([`WallPass`]).

use super::buffers::{assert_per_particle, GpuVec, PerParticle, Uniform};
use super::params::GpuSimParams;
use super::recorder::Recorder;
use super::time_step::GpuStep;
use super::{GpuContext, GpuError, ShaderFile, WORKGROUP_SIZE};
use bytemuck::{Pod, Zeroable};

pub const DYNAMIC_WALLS_WGSL: ShaderFile = ShaderFile {
    file: "dynamic_walls.wgsl",
    source: include_str!("../../shaders/dynamic_walls.wgsl"),
    includes: &[super::NEIGHBOUR_SCAN_WGSL],
    entry_points: &[
        ("wall_density_rate", [WORKGROUP_SIZE, 1, 1]),
        ("wall_summation", [WORKGROUP_SIZE, 1, 1]),
        ("wall_commit_density", [WORKGROUP_SIZE, 1, 1]),
        ("wall_eos", [WORKGROUP_SIZE, 1, 1]),
        ("wall_half_kick", [WORKGROUP_SIZE, 1, 1]),
        ("wall_leapfrog_kick", [WORKGROUP_SIZE, 1, 1]),
        ("wall_mdbc", [WORKGROUP_SIZE, 1, 1]),
    ],
    overrides: &[WALL_DENSITY, WALL_RATE_ADVANCE, WALL_DRIFT],
};

/// The override constant by which `wall_density_rate` reads the fluid's transport
/// velocity v + dv (`sim::transport_continuity`; `override WALL_DRIFT`).
pub const WALL_DRIFT: &str = "WALL_DRIFT";

/// The override constant with which `wall_density_rate` also advances the walls'
/// density by the step being taken and packs their EOS terms (the symplectic Euler
/// step; `override WALL_RATE_ADVANCE` in `shaders/dynamic_walls.wgsl`).
pub const WALL_RATE_ADVANCE: &str = "WALL_RATE_ADVANCE";

/// The override constant that picks where `wall_eos` takes its density
/// (`override WALL_DENSITY` in `shaders/dynamic_walls.wgsl`): the values below.
pub const WALL_DENSITY: &str = "WALL_DENSITY";
/// rho_w as it is.
pub const WALL_DENSITY_PLAIN: f64 = 0.0;
/// rho_w + dt/2 drho_w, the leapfrog predictor.
pub const WALL_DENSITY_PREDICT: f64 = 1.0;

/// Kept in sync with `WallParticle` in `shaders/common.wgsl` (checked by
/// `tests/shader_validation.rs`): one dynamic wall particle in 32 bytes. Position,
/// density, mass and velocity share one array so the passes that read the walls beside
/// the fluid stay within the solver's 11 storage buffers per stage
/// ([`super::STORAGE_BUFFERS_NEEDED`]).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuWallParticle {
    /// m (a moving obstacle's placed by the host each step)
    pub pos: [f32; 2],
    /// kg/m^2, evolved
    pub rho: f32,
    /// kg/m
    pub mass: f32,
    /// m/s: 0 but on a moving obstacle
    pub vel: [f32; 2],
    pub pad: [f32; 2],
}

const _: () = assert!(std::mem::size_of::<GpuWallParticle>() == 32);

impl GpuWallParticle {
    /// Wall particle `i` of the CPU's walls, as it stands now.
    pub fn of(w: &crate::sim::dynamic_boundary::DynamicWalls, i: usize) -> Self {
        GpuWallParticle { pos: w.pos[i].to_array(), rho: w.rho[i], mass: w.mass[i], vel: w.vel[i].to_array(), pad: [0.0; 2] }
    }

    /// All of `w`'s, in its order.
    pub fn all(w: &crate::sim::dynamic_boundary::DynamicWalls) -> Vec<Self> {
        (0..w.len()).map(|i| Self::of(w, i)).collect()
    }
}

/// The wall passes, by their labels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WallPass {
    /// "sph.wall_density_rate": drho_w = sum_b m_b (0 - v_b) . grad_w W_wb (eq 25).
    DensityRate,
    /// "sph.wall_density_rate" with the symplectic Euler advance: drho_w as above, then
    /// rho_w += dt drho_w and the EOS terms.
    DensityRateAdvance,
    /// "sph.wall_summation": rho_w = sum_b m_b W_wb over fluid and walls (eq 8) with its
    /// EOS terms, drho_w = 0; then "sph.wall_commit_density" stores rho_w.
    Summation,
    /// "sph.wall_eos": the EOS terms (rho, P/rho^2, m, c) at rho_w.
    Eos,
    /// "sph.wall_predict_eos": the EOS terms at rho_w + dt/2 drho_w (leapfrog predictor;
    /// keeps drho_w in `drho_prev`).
    PredictEos,
    /// "sph.wall_half_kick": rho_w += dt/2 drho_w (the leapfrog's first half kick).
    HalfKick,
    /// "sph.wall_leapfrog_kick": the second half kick, or for a step not taken
    /// (dt = 0) drho_w restored from `drho_prev`.
    LeapfrogKick,
    /// "sph.wall_mdbc": rho_w from the fluid at its ghost node (mDBC), then the EOS terms.
    Mdbc,
}

/// The buffers of the wall passes: the walls' own, and the fluid's sorted state they read.
#[derive(Debug, Clone, Copy)]
pub struct DynamicWallBindings<'a> {
    /// The wall particles, sorted by cell of the fluid's grid.
    pub walls: &'a GpuVec<GpuWallParticle>,
    /// The walls' cell starts (num_cells + 1) on the fluid's grid.
    pub wall_cell_start: &'a GpuVec<u32>,
    /// kg/(m^2 s), one per wall particle.
    pub drho: &'a GpuVec<f32>,
    /// kg/(m^2 s): the stored drho_w kept by the predictor, one per wall particle.
    pub drho_prev: &'a GpuVec<f32>,
    /// (rho, P/rho^2, m, c) per wall particle, what the force pass reads.
    pub props: &'a GpuVec<[f32; 4]>,
    /// The fluid, sorted by cell: (pos, vel) in m and m/s, mass in kg/m, cell starts.
    pub pos_vel: &'a GpuVec<[f32; 4]>,
    pub mass: &'a GpuVec<f32>,
    pub cell_start: &'a GpuVec<u32>,
    /// The step whose dt the advance, the predictor and the kicks use.
    pub step: &'a GpuVec<GpuStep>,
    /// mDBC: the fluid's sorted density as the passes see it, and each wall particle's
    /// ghost node (m); None for plain DBC.
    pub mdbc: Option<(&'a GpuVec<f32>, &'a GpuVec<[f32; 2]>)>,
    /// m/s: the fluid's last drift correction, sorted (one per fluid particle), where
    /// the continuity reads the transport velocity (`sim::transport_continuity`).
    pub drift: Option<&'a GpuVec<[f32; 2]>>,
}

/// The wall passes bound for one set of buffers (a group per entry point: each has
/// the layout of the bindings it uses).
#[derive(Debug)]
pub struct DynamicWallGroup {
    /// Wall particles.
    pub n: u32,
    /// The rate passes read the fluid's drift correction (WALL_DRIFT pipelines).
    drift: bool,
    density_rate: wgpu::BindGroup,
    density_rate_advance: wgpu::BindGroup,
    summation: wgpu::BindGroup,
    commit: wgpu::BindGroup,
    eos: wgpu::BindGroup,
    predict_eos: wgpu::BindGroup,
    half_kick: wgpu::BindGroup,
    leapfrog_kick: wgpu::BindGroup,
    mdbc: Option<wgpu::BindGroup>,
}

/// The wall pipelines, built once.
#[derive(Debug)]
pub struct GpuDynamicWalls {
    density_rate: wgpu::ComputePipeline,
    density_rate_advance: wgpu::ComputePipeline,
    /// The two above with WALL_DRIFT.
    density_rate_drift: wgpu::ComputePipeline,
    density_rate_advance_drift: wgpu::ComputePipeline,
    /// The one-element stand-in for the drift binding of the pipelines without it.
    no_drift: GpuVec<[f32; 2]>,
    summation: wgpu::ComputePipeline,
    commit: wgpu::ComputePipeline,
    eos: wgpu::ComputePipeline,
    predict_eos: wgpu::ComputePipeline,
    half_kick: wgpu::ComputePipeline,
    leapfrog_kick: wgpu::ComputePipeline,
    mdbc: wgpu::ComputePipeline,
}

impl GpuDynamicWalls {
    pub fn new(ctx: &GpuContext) -> Result<Self, GpuError> {
        let module = ctx.shader_module(&DYNAMIC_WALLS_WGSL)?;
        let p = |label: &str, entry: &str| ctx.compute_pipeline(label, &module, entry);
        let eos = |label: &str, density: f64| ctx.specialised_pipeline(label, &module, "wall_eos", &[(WALL_DENSITY, density)]);
        let rate = |label: &str, advance: bool, drift: bool| {
            let constants = [(WALL_RATE_ADVANCE, advance as u8 as f64), (WALL_DRIFT, drift as u8 as f64)];
            ctx.specialised_pipeline(label, &module, "wall_density_rate", &constants)
        };
        Ok(Self {
            density_rate: rate("sph.wall_density_rate", false, false)?,
            density_rate_advance: rate("sph.wall_density_rate_advance", true, false)?,
            density_rate_drift: rate("sph.wall_density_rate_drift", false, true)?,
            density_rate_advance_drift: rate("sph.wall_density_rate_advance_drift", true, true)?,
            no_drift: GpuVec::zeroed(ctx, "sph.walls.no_drift", 1)?,
            summation: p("sph.wall_summation", "wall_summation")?,
            commit: p("sph.wall_commit_density", "wall_commit_density")?,
            eos: eos("sph.wall_eos", WALL_DENSITY_PLAIN)?,
            predict_eos: eos("sph.wall_predict_eos", WALL_DENSITY_PREDICT)?,
            half_kick: p("sph.wall_half_kick", "wall_half_kick")?,
            leapfrog_kick: p("sph.wall_leapfrog_kick", "wall_leapfrog_kick")?,
            mdbc: p("sph.wall_mdbc", "wall_mdbc")?,
        })
    }

    /// The walls' density-rate pipelines (plain, with the advance), reading the fluid's
    /// drift correction or not (WALL_DRIFT): the bind and the record pick the same.
    fn rate_pipelines(&self, drift: bool) -> (&wgpu::ComputePipeline, &wgpu::ComputePipeline) {
        match drift {
            true => (&self.density_rate_drift, &self.density_rate_advance_drift),
            false => (&self.density_rate, &self.density_rate_advance),
        }
    }

    /// Binds `b` with `params` (whose grid is the one the walls were sorted on).
    ///
    /// # Panics
    /// If the per-wall arrays differ in length, the fluid's arrays differ in length, or
    /// `step` does not hold one value.
    pub fn bind(&self, ctx: &GpuContext, params: &Uniform<GpuSimParams>, b: DynamicWallBindings<'_>) -> DynamicWallGroup {
        let n = b.walls.len();
        assert_per_particle("dynamic walls (one value per wall particle)", n, &[b.drho, b.drho_prev, b.props]);
        let mut fluid: Vec<&dyn PerParticle> = vec![b.mass];
        fluid.extend(b.mdbc.map(|(rho, _)| rho as &dyn PerParticle));
        fluid.extend(b.drift.map(|d| d as &dyn PerParticle));
        assert_per_particle("dynamic walls (one value per fluid particle)", b.pos_vel.len(), &fluid);
        assert_eq!(b.step.len(), 1, "dynamic walls: `{}` must hold one value", b.step.label());
        assert_eq!(b.wall_cell_start.len(), b.cell_start.len(), "dynamic walls: the walls' cell starts are not on the fluid's grid");
        if let Some((_, ghosts)) = b.mdbc {
            assert_eq!(ghosts.len(), n, "dynamic walls: `{}` holds {} ghost nodes for {n} wall particles", ghosts.label(), ghosts.len());
        }
        let mut all = vec![
            (0, params.binding()),
            (1, b.pos_vel.binding()),
            (2, b.mass.binding()),
            (3, b.cell_start.binding()),
            (4, b.walls.binding()),
            (5, b.wall_cell_start.binding()),
            (6, b.drho.binding()),
            (7, b.props.binding()),
            (8, b.step.binding()),
            (9, b.drho_prev.binding()),
        ];
        if let Some((rho, ghosts)) = b.mdbc {
            all.push((10, rho.binding()));
            all.push((11, ghosts.binding()));
        }
        all.push((12, b.drift.unwrap_or(&self.no_drift).binding()));
        let (rate, rate_advance) = self.rate_pipelines(b.drift.is_some());
        let group = |label: &str, pipeline: &wgpu::ComputePipeline, which: &[u32]| ctx.bind_group_of(label, pipeline, &all, which);
        DynamicWallGroup {
            n: n as u32,
            drift: b.drift.is_some(),
            // One entry point, one layout: the plain variant binds the EOS terms, step
            // and drift too; every scan binds both cell starts (the one `scan_row`,
            // shaders/neighbour_scan.wgsl, reads either).
            density_rate: group("sph.wall_density_rate", rate, &[0, 1, 2, 3, 4, 5, 6, 7, 8, 12]),
            density_rate_advance: group("sph.wall_density_rate", rate_advance, &[0, 1, 2, 3, 4, 5, 6, 7, 8, 12]),
            // The fluid's sum it shares with the rate binds the drift (never read here).
            summation: group("sph.wall_summation", &self.summation, &[0, 1, 2, 3, 4, 5, 6, 7, 12]),
            commit: group("sph.wall_commit_density", &self.commit, &[4, 7]),
            // One entry point, one layout: the plain variant binds the rate and step too.
            eos: group("sph.wall_eos", &self.eos, &[0, 4, 6, 7, 8, 9]),
            predict_eos: group("sph.wall_predict_eos", &self.predict_eos, &[0, 4, 6, 7, 8, 9]),
            half_kick: group("sph.wall_half_kick", &self.half_kick, &[4, 6, 8]),
            leapfrog_kick: group("sph.wall_leapfrog_kick", &self.leapfrog_kick, &[4, 6, 8, 9]),
            mdbc: b.mdbc.map(|_| group("sph.wall_mdbc", &self.mdbc, &[0, 1, 2, 3, 4, 5, 7, 10, 11])),
        }
    }

    /// Encodes `which` (two labelled passes for [`WallPass::Summation`]).
    pub fn record(&self, rec: &mut Recorder, group: &DynamicWallGroup, which: WallPass) {
        let n = group.n;
        match which {
            WallPass::DensityRate => {
                rec.dispatch_items("sph.wall_density_rate", self.rate_pipelines(group.drift).0, &group.density_rate, n)
            }
            WallPass::DensityRateAdvance => {
                rec.dispatch_items("sph.wall_density_rate", self.rate_pipelines(group.drift).1, &group.density_rate_advance, n)
            }
            WallPass::Summation => {
                rec.dispatch_items("sph.wall_summation", &self.summation, &group.summation, n);
                rec.dispatch_items("sph.wall_commit_density", &self.commit, &group.commit, n);
            }
            WallPass::Eos => rec.dispatch_items("sph.wall_eos", &self.eos, &group.eos, n),
            WallPass::PredictEos => rec.dispatch_items("sph.wall_predict_eos", &self.predict_eos, &group.predict_eos, n),
            WallPass::HalfKick => rec.dispatch_items("sph.wall_half_kick", &self.half_kick, &group.half_kick, n),
            WallPass::LeapfrogKick => rec.dispatch_items("sph.wall_leapfrog_kick", &self.leapfrog_kick, &group.leapfrog_kick, n),
            WallPass::Mdbc => {
                let g = group.mdbc.as_ref().expect("the walls were bound with mDBC's buffers (GpuSolver checks)");
                rec.dispatch_items("sph.wall_mdbc", &self.mdbc, g, n)
            }
        }
    }
}
