//! Time integration on the GPU: the Rust twin of `shaders/integrate.wgsl`, and of the
//! CPU's `integrate::kick` and `integrate::drift` (src/sim/integrate.rs) for the
//! symplectic Euler step (eq 49): v += dt a, x += dt (v + xsph) (labelled pass
//! "sph.integrate"), and the continuity density advance rho += dt drho ("sph.advance_density"),
//! both with the dt in the [`GpuStep`] that "sph.time_step" wrote, so no value
//! comes back to the host between steps. As in `Solver::step`, the density advance
//! is recorded before the forces that should see it, and the kick-drift after them.

use super::buffers::{GpuVec, Uniform};
use super::params::GpuSimParams;
use super::time_step::GpuStep;
use super::{dispatch_size, GpuContext, GpuError, ShaderFile, WORKGROUP_SIZE};

pub const INTEGRATE_WGSL: ShaderFile = ShaderFile {
    file: "integrate.wgsl",
    source: include_str!("../../shaders/integrate.wgsl"),
    entry_points: &[
        ("kick_drift", [WORKGROUP_SIZE, 1, 1]),
        ("kick_drift_xsph", [WORKGROUP_SIZE, 1, 1]),
        ("advance_density", [WORKGROUP_SIZE, 1, 1]),
    ],
};

/// The buffers of one kick-drift, one value per particle except `step`.
#[derive(Debug, Clone, Copy)]
pub struct KickDriftBindings<'a> {
    /// The dt to use (`GpuStep::dt`), written by "sph.time_step".
    pub step: &'a GpuVec<GpuStep>,
    /// (pos.x, pos.y, vel.x, vel.y), m and m/s, updated in place.
    pub pos_vel: &'a GpuVec<[f32; 4]>,
    /// m/s^2
    pub acc: &'a GpuVec<[f32; 2]>,
    /// m/s; None when XSPH is off (eps = 0).
    pub xsph: Option<&'a GpuVec<[f32; 2]>>,
}

/// The buffers of one density advance.
#[derive(Debug, Clone, Copy)]
pub struct AdvanceDensityBindings<'a> {
    pub step: &'a GpuVec<GpuStep>,
    /// kg/m^2, updated in place.
    pub rho: &'a GpuVec<f32>,
    /// kg/(m^2 s)
    pub drho: &'a GpuVec<f32>,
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
    AdvanceDensity,
}

/// The integration pipelines, built once.
#[derive(Debug)]
pub struct GpuIntegrate {
    kick_drift: wgpu::ComputePipeline,
    kick_drift_xsph: wgpu::ComputePipeline,
    advance_density: wgpu::ComputePipeline,
    max_workgroups_per_dim: u32,
}

impl GpuIntegrate {
    pub fn new(ctx: &GpuContext) -> Result<Self, GpuError> {
        let module = ctx.shader_module(&INTEGRATE_WGSL)?;
        Ok(Self {
            kick_drift: ctx.compute_pipeline("sph.integrate", &module, "kick_drift")?,
            kick_drift_xsph: ctx.compute_pipeline("sph.integrate_xsph", &module, "kick_drift_xsph")?,
            advance_density: ctx.compute_pipeline("sph.advance_density", &module, "advance_density")?,
            max_workgroups_per_dim: ctx.limits.max_compute_workgroups_per_dimension,
        })
    }

    fn pipeline(&self, which: Which) -> &wgpu::ComputePipeline {
        match which {
            Which::KickDrift => &self.kick_drift,
            Which::KickDriftXsph => &self.kick_drift_xsph,
            Which::AdvanceDensity => &self.advance_density,
        }
    }

    fn group(&self, ctx: &GpuContext, which: Which, label: &str, entries: Vec<(u32, wgpu::BindingResource<'_>)>) -> wgpu::BindGroup {
        let entries: Vec<_> = entries.into_iter().map(|(binding, resource)| wgpu::BindGroupEntry { binding, resource }).collect();
        ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some(label),
            layout: &self.pipeline(which).get_bind_group_layout(0),
            entries: &entries,
        })
    }

    /// Binds a kick-drift with `params` (whose `n_particles` must be the arrays' length).
    ///
    /// # Panics
    /// If the per-particle arrays differ in length or `step` does not hold one value.
    pub fn bind_kick_drift(&self, ctx: &GpuContext, params: &Uniform<GpuSimParams>, b: KickDriftBindings<'_>) -> IntegrateGroup {
        let n = b.pos_vel.len();
        assert_eq!(b.step.len(), 1, "integrate: `{}` must hold one value", b.step.label());
        assert_eq!(b.acc.len(), n, "integrate: `{}` holds {} values for {n} particles", b.acc.label(), b.acc.len());
        let mut entries = vec![(0, params.binding()), (1, b.step.binding()), (2, b.pos_vel.binding()), (3, b.acc.binding())];
        let which = match b.xsph {
            Some(x) => {
                assert_eq!(x.len(), n, "integrate: `{}` holds {} values for {n} particles", x.label(), x.len());
                entries.push((4, x.binding()));
                Which::KickDriftXsph
            }
            None => Which::KickDrift,
        };
        IntegrateGroup { n: n as u32, which, group: self.group(ctx, which, "sph.integrate", entries) }
    }

    /// Binds a density advance with `params`.
    ///
    /// # Panics
    /// If `rho` and `drho` differ in length or `step` does not hold one value.
    pub fn bind_advance_density(&self, ctx: &GpuContext, params: &Uniform<GpuSimParams>, b: AdvanceDensityBindings<'_>) -> IntegrateGroup {
        let n = b.rho.len();
        assert_eq!(b.step.len(), 1, "advance density: `{}` must hold one value", b.step.label());
        assert_eq!(b.drho.len(), n, "advance density: `{}` holds {} values for {n} particles", b.drho.label(), b.drho.len());
        let which = Which::AdvanceDensity;
        let entries = vec![(0, params.binding()), (1, b.step.binding()), (5, b.rho.binding()), (6, b.drho.binding())];
        IntegrateGroup { n: n as u32, which, group: self.group(ctx, which, "sph.advance_density", entries) }
    }

    /// Encodes the bound pass, labelled "sph.integrate" or "sph.advance_density".
    pub fn record(&self, encoder: &mut wgpu::CommandEncoder, group: &IntegrateGroup) {
        let label = match group.which {
            Which::AdvanceDensity => "sph.advance_density",
            _ => "sph.integrate",
        };
        let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some(label), timestamp_writes: None });
        pass.set_pipeline(self.pipeline(group.which));
        pass.set_bind_group(0, &group.group, &[]);
        let (x, y) = dispatch_size(group.n, WORKGROUP_SIZE, self.max_workgroups_per_dim);
        pass.dispatch_workgroups(x, y, 1);
    }
}
