//! Time integration on the GPU: the Rust twin of `shaders/integrate.wgsl`, and of the
//! CPU's `integrate::kick` and `integrate::drift` (src/sim/integrate.rs) as
//! `Solver::step` calls them, all with the dt in the [`GpuStep`] that "sph.time_step"
//! wrote (and "sph.begin_step" clamped), so no value comes back to the host between steps:
//!
//! - the symplectic Euler step (eq 49): v += dt a, x += dt (v + xsph) (labelled pass
//!   "sph.integrate", after the forces); its continuity density advance
//!   rho += dt drho, which the forces must see, is the density pass's
//!   (`density_rate::WITH_ADVANCE`);
//! - the leapfrog (kick-drift-kick): "sph.leapfrog_kick_drift" (v += dt/2 a,
//!   rho += dt/2 drho, x += dt (v + xsph), on the state with the stored derivatives,
//!   before the binning), then after the evaluation "sph.leapfrog_kick" (v = v_sorted +
//!   dt/2 a into the state) and "sph.leapfrog_kick_density" (rho likewise, continuity);
//!   for a step not taken (dt = 0) these two restore the derivatives from their
//!   sorted copies instead (see the shader).

use super::buffers::{assert_per_particle, GpuVec, PerParticle, Uniform};
use super::params::GpuSimParams;
use super::recorder::Recorder;
use super::time_step::GpuStep;
use super::{GpuContext, GpuError, ShaderFile, WORKGROUP_SIZE};

pub const INTEGRATE_WGSL: ShaderFile = ShaderFile {
    file: "integrate.wgsl",
    source: include_str!("../../shaders/integrate.wgsl"),
    includes: &[],
    entry_points: &[
        ("kick_drift", [WORKGROUP_SIZE, 1, 1]),
        ("leapfrog_kick_drift", [WORKGROUP_SIZE, 1, 1]),
        ("leapfrog_kick", [WORKGROUP_SIZE, 1, 1]),
        ("leapfrog_kick_density", [WORKGROUP_SIZE, 1, 1]),
    ],
    overrides: &[WITH_XSPH, RESTORE_DRIFT],
};

/// The override constant that turns XSPH on in `kick_drift`, `leapfrog_kick_drift` and
/// `leapfrog_kick` (`override WITH_XSPH` in `shaders/integrate.wgsl`): one entry point
/// each, specialised per pipeline rather than copied.
pub const WITH_XSPH: &str = "WITH_XSPH";
/// The override constant that makes `kick_drift` restore the drift correction for a
/// step not taken (see `KickDriftBindings::drift_seen`).
pub const RESTORE_DRIFT: &str = "RESTORE_DRIFT";

/// The buffers of one kick-drift, one value per particle except `step`.
#[derive(Debug, Clone, Copy)]
pub struct KickDriftBindings<'a> {
    /// The dt to use (`GpuStep::dt`), written by "sph.time_step".
    pub step: &'a GpuVec<GpuStep>,
    /// (pos.x, pos.y, vel.x, vel.y), m and m/s: the packed sorted state, read.
    pub pos_vel: &'a GpuVec<[f32; 4]>,
    /// The state the kick and drift write, m and m/s, in the same (sorted) order.
    pub pos: &'a GpuVec<[f32; 2]>,
    pub vel: &'a GpuVec<[f32; 2]>,
    /// m/s^2
    pub acc: &'a GpuVec<[f32; 2]>,
    /// m/s; None when XSPH is off (eps = 0).
    pub xsph: Option<&'a GpuVec<[f32; 2]>>,
    /// m/s, with `xsph`: where the continuity reads the last drift correction
    /// (`sim::transport_continuity`), its copy gathered before this evaluation; a step
    /// not taken (dt = 0) writes it back into `xsph`, so the next step reads the drift
    /// of the last step taken, as it would had the batch ended on its target.
    pub drift_seen: Option<&'a GpuVec<[f32; 2]>>,
}

/// The buffers of the leapfrog's first half kick and drift, on the state (in the last
/// sort's order, as are the stored derivatives).
#[derive(Debug, Clone, Copy)]
pub struct LeapfrogKickDriftBindings<'a> {
    pub step: &'a GpuVec<GpuStep>,
    /// m, m/s, kg/m^2: updated in place.
    pub pos: &'a GpuVec<[f32; 2]>,
    pub vel: &'a GpuVec<[f32; 2]>,
    pub rho: &'a GpuVec<f32>,
    /// The stored derivatives: m/s^2, kg/(m^2 s) (continuity), m/s (None: XSPH off).
    pub acc: &'a GpuVec<[f32; 2]>,
    pub drho: &'a GpuVec<f32>,
    pub xsph: Option<&'a GpuVec<[f32; 2]>>,
}

/// The buffers of the leapfrog's second half kick of v: from the sorted (half-kicked)
/// velocity and the new acceleration into the state; the sorted copy of the stored
/// acceleration (and XSPH) restores them for a step not taken.
#[derive(Debug, Clone, Copy)]
pub struct LeapfrogKickBindings<'a> {
    pub step: &'a GpuVec<GpuStep>,
    /// m/s: read.
    pub vel_sorted: &'a GpuVec<[f32; 2]>,
    /// m/s: the state's, written.
    pub vel: &'a GpuVec<[f32; 2]>,
    /// m/s^2: the evaluation's, and the stored one gathered before it.
    pub acc: &'a GpuVec<[f32; 2]>,
    pub acc_sorted: &'a GpuVec<[f32; 2]>,
    /// m/s: (the evaluation's, the stored one gathered), when XSPH is on.
    pub xsph: Option<XsphPair<'a>>,
}

/// The XSPH correction the evaluation wrote and the stored one's sorted copy, m/s.
pub type XsphPair<'a> = (&'a GpuVec<[f32; 2]>, &'a GpuVec<[f32; 2]>);

/// The buffers of the leapfrog's second half kick of rho (continuity).
#[derive(Debug, Clone, Copy)]
pub struct LeapfrogDensityBindings<'a> {
    pub step: &'a GpuVec<GpuStep>,
    /// kg/m^2: the sorted (half-kicked) density, read; the state's, written.
    pub rho_sorted: &'a GpuVec<f32>,
    pub rho: &'a GpuVec<f32>,
    /// kg/(m^2 s): the evaluation's, and the stored one gathered before it.
    pub drho: &'a GpuVec<f32>,
    pub drho_sorted: &'a GpuVec<f32>,
}

/// A bound pass for `n` particles.
#[derive(Debug)]
pub struct IntegrateGroup {
    pub n: u32,
    which: Which,
    group: wgpu::BindGroup,
}

#[derive(Debug, Clone, Copy)]
enum Which {
    KickDrift,
    KickDriftXsph,
    KickDriftRestore,
    LeapfrogKickDrift,
    LeapfrogKickDriftXsph,
    LeapfrogKick,
    LeapfrogKickXsph,
    LeapfrogKickDensity,
}

/// The integration pipelines, built once.
#[derive(Debug)]
pub struct GpuIntegrate {
    kick_drift: wgpu::ComputePipeline,
    kick_drift_xsph: wgpu::ComputePipeline,
    kick_drift_restore: wgpu::ComputePipeline,
    leapfrog_kick_drift: wgpu::ComputePipeline,
    leapfrog_kick_drift_xsph: wgpu::ComputePipeline,
    leapfrog_kick: wgpu::ComputePipeline,
    leapfrog_kick_xsph: wgpu::ComputePipeline,
    leapfrog_kick_density: wgpu::ComputePipeline,
    /// One-element stand-ins for the XSPH bindings of the pipelines with XSPH off
    /// (they are part of the entry point's layout, but never read): the correction,
    /// and its sorted copy (a buffer cannot be bound read-write and read at once).
    no_xsph: GpuVec<[f32; 2]>,
    no_xsph_sorted: GpuVec<[f32; 2]>,
    /// `kick_drift`'s writable drift when it restores none (not `no_xsph`, which its
    /// read-only binding may hold in the same dispatch).
    no_drift_out: GpuVec<[f32; 2]>,
}

impl GpuIntegrate {
    pub fn new(ctx: &GpuContext) -> Result<Self, GpuError> {
        let module = ctx.shader_module(&INTEGRATE_WGSL)?;
        let plain = |label: &str, entry: &str| ctx.compute_pipeline(label, &module, entry);
        let xsph = |label: &str, entry: &str| ctx.specialised_pipeline(label, &module, entry, &[(WITH_XSPH, 1.0)]);
        Ok(Self {
            kick_drift: plain("sph.integrate", "kick_drift")?,
            kick_drift_xsph: xsph("sph.integrate_xsph", "kick_drift")?,
            kick_drift_restore: ctx.specialised_pipeline(
                "sph.integrate_xsph_restore",
                &module,
                "kick_drift",
                &[(WITH_XSPH, 1.0), (RESTORE_DRIFT, 1.0)],
            )?,
            leapfrog_kick_drift: plain("sph.leapfrog_kick_drift", "leapfrog_kick_drift")?,
            leapfrog_kick_drift_xsph: xsph("sph.leapfrog_kick_drift_xsph", "leapfrog_kick_drift")?,
            leapfrog_kick: plain("sph.leapfrog_kick", "leapfrog_kick")?,
            leapfrog_kick_xsph: xsph("sph.leapfrog_kick_xsph", "leapfrog_kick")?,
            leapfrog_kick_density: plain("sph.leapfrog_kick_density", "leapfrog_kick_density")?,
            no_xsph: GpuVec::zeroed(ctx, "sph.integrate.no_xsph", 1)?,
            no_xsph_sorted: GpuVec::zeroed(ctx, "sph.integrate.no_xsph_sorted", 1)?,
            no_drift_out: GpuVec::zeroed(ctx, "sph.integrate.no_drift_out", 1)?,
        })
    }

    fn pipeline(&self, which: Which) -> &wgpu::ComputePipeline {
        match which {
            Which::KickDrift => &self.kick_drift,
            Which::KickDriftXsph => &self.kick_drift_xsph,
            Which::KickDriftRestore => &self.kick_drift_restore,
            Which::LeapfrogKickDrift => &self.leapfrog_kick_drift,
            Which::LeapfrogKickDriftXsph => &self.leapfrog_kick_drift_xsph,
            Which::LeapfrogKick => &self.leapfrog_kick,
            Which::LeapfrogKickXsph => &self.leapfrog_kick_xsph,
            Which::LeapfrogKickDensity => &self.leapfrog_kick_density,
        }
    }

    fn group(&self, ctx: &GpuContext, which: Which, label: &str, entries: Vec<(u32, wgpu::BindingResource<'_>)>) -> wgpu::BindGroup {
        ctx.bind_group(label, self.pipeline(which), &entries)
    }

    /// Binds a kick-drift with `params` (whose `n_particles` must be the arrays' length).
    ///
    /// # Panics
    /// If the per-particle arrays differ in length or `step` does not hold one value.
    pub fn bind_kick_drift(&self, ctx: &GpuContext, params: &Uniform<GpuSimParams>, b: KickDriftBindings<'_>) -> IntegrateGroup {
        let n = b.pos_vel.len();
        assert_eq!(b.step.len(), 1, "integrate: `{}` must hold one value", b.step.label());
        let mut arrays: Vec<&dyn PerParticle> = vec![b.acc, b.pos, b.vel];
        arrays.extend(b.xsph.iter().chain(&b.drift_seen).map(|x| *x as &dyn PerParticle));
        assert_per_particle("integrate", n, &arrays);
        let mut entries = vec![
            (0, params.binding()),
            (1, b.step.binding()),
            (2, b.pos_vel.binding()),
            (3, b.acc.binding()),
            (7, b.pos.binding()),
            (8, b.vel.binding()),
        ];
        let (which, read, (out, seen)) = match (b.xsph, b.drift_seen) {
            (Some(x), Some(seen)) => (Which::KickDriftRestore, &self.no_xsph, (x, seen)),
            (Some(x), None) => (Which::KickDriftXsph, x, (&self.no_drift_out, &self.no_xsph_sorted)),
            (None, None) => (Which::KickDrift, &self.no_xsph, (&self.no_drift_out, &self.no_xsph_sorted)),
            (None, Some(seen)) => panic!("integrate: `{}` restores a drift correction the step does not have", seen.label()),
        };
        entries.extend([(4, read.binding()), (12, out.binding()), (13, seen.binding())]);
        IntegrateGroup { n: n as u32, which, group: self.group(ctx, which, "sph.integrate", entries) }
    }

    /// Binds the leapfrog's first half kick and drift.
    ///
    /// # Panics
    /// If the per-particle arrays differ in length or `step` does not hold one value.
    pub fn bind_leapfrog_kick_drift(
        &self,
        ctx: &GpuContext,
        params: &Uniform<GpuSimParams>,
        b: LeapfrogKickDriftBindings<'_>,
    ) -> IntegrateGroup {
        let n = b.pos.len();
        assert_eq!(b.step.len(), 1, "leapfrog: `{}` must hold one value", b.step.label());
        let mut arrays: Vec<&dyn PerParticle> = vec![b.vel, b.rho, b.acc, b.drho];
        arrays.extend(b.xsph.map(|x| x as &dyn PerParticle));
        assert_per_particle("leapfrog", n, &arrays);
        let mut entries = vec![
            (0, params.binding()),
            (1, b.step.binding()),
            (3, b.acc.binding()),
            (5, b.rho.binding()),
            (6, b.drho.binding()),
            (7, b.pos.binding()),
            (8, b.vel.binding()),
        ];
        let which = match b.xsph {
            Some(x) => {
                entries.push((4, x.binding()));
                Which::LeapfrogKickDriftXsph
            }
            None => {
                entries.push((4, self.no_xsph.binding()));
                Which::LeapfrogKickDrift
            }
        };
        IntegrateGroup { n: n as u32, which, group: self.group(ctx, which, "sph.leapfrog_kick_drift", entries) }
    }

    /// Binds the leapfrog's second half kick of v.
    ///
    /// # Panics
    /// If the per-particle arrays differ in length or `step` does not hold one value.
    pub fn bind_leapfrog_kick(&self, ctx: &GpuContext, params: &Uniform<GpuSimParams>, b: LeapfrogKickBindings<'_>) -> IntegrateGroup {
        let n = b.vel.len();
        assert_eq!(b.step.len(), 1, "leapfrog: `{}` must hold one value", b.step.label());
        let mut arrays: Vec<&dyn PerParticle> = vec![b.vel_sorted, b.acc, b.acc_sorted];
        if let Some((x, xs)) = b.xsph {
            arrays.extend([x as &dyn PerParticle, xs]);
        }
        assert_per_particle("leapfrog", n, &arrays);
        let mut entries = vec![
            (0, params.binding()),
            (1, b.step.binding()),
            (8, b.vel.binding()),
            (9, b.vel_sorted.binding()),
            (10, b.acc.binding()),
            (11, b.acc_sorted.binding()),
        ];
        let (which, (x, xs)) = match b.xsph {
            Some(pair) => (Which::LeapfrogKickXsph, pair),
            None => (Which::LeapfrogKick, (&self.no_xsph, &self.no_xsph_sorted)),
        };
        entries.push((12, x.binding()));
        entries.push((13, xs.binding()));
        IntegrateGroup { n: n as u32, which, group: self.group(ctx, which, "sph.leapfrog_kick", entries) }
    }

    /// Binds the leapfrog's second half kick of rho (continuity).
    ///
    /// # Panics
    /// If the per-particle arrays differ in length or `step` does not hold one value.
    pub fn bind_leapfrog_kick_density(
        &self,
        ctx: &GpuContext,
        params: &Uniform<GpuSimParams>,
        b: LeapfrogDensityBindings<'_>,
    ) -> IntegrateGroup {
        let n = b.rho.len();
        assert_eq!(b.step.len(), 1, "leapfrog: `{}` must hold one value", b.step.label());
        assert_per_particle("leapfrog", n, &[b.rho_sorted, b.drho, b.drho_sorted]);
        let which = Which::LeapfrogKickDensity;
        let entries = vec![
            (0, params.binding()),
            (1, b.step.binding()),
            (5, b.rho.binding()),
            (14, b.rho_sorted.binding()),
            (15, b.drho.binding()),
            (16, b.drho_sorted.binding()),
        ];
        IntegrateGroup { n: n as u32, which, group: self.group(ctx, which, "sph.leapfrog_kick_density", entries) }
    }

    /// Encodes the bound pass, labelled "sph.integrate", "sph.leapfrog_kick_drift",
    /// "sph.leapfrog_kick" or "sph.leapfrog_kick_density".
    pub fn record(&self, rec: &mut Recorder, group: &IntegrateGroup) {
        let label = match group.which {
            Which::KickDrift | Which::KickDriftXsph | Which::KickDriftRestore => "sph.integrate",
            Which::LeapfrogKickDrift | Which::LeapfrogKickDriftXsph => "sph.leapfrog_kick_drift",
            Which::LeapfrogKick | Which::LeapfrogKickXsph => "sph.leapfrog_kick",
            Which::LeapfrogKickDensity => "sph.leapfrog_kick_density",
        };
        rec.dispatch_items(label, self.pipeline(group.which), &group.group, group.n);
    }
}
