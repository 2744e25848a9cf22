//! The probes reduced on the GPU: the Rust twin of `shaders/probe.wgsl`. A probe row
//! of a GPU run reads back one 64-byte partial per 128 particles (two passes for the
//! drop, whose centre pressure needs its ellipse first), summed on the host in f64
//! and finished by `Probes::finish`, the same code the CPU's rows go through.

use super::buffers::{GpuVec, Uniform};
use super::profile::BindCounted;
use super::solver::GpuSolver;
use super::{dispatch_size, GpuContext, GpuError, ShaderFile};
use crate::probe::point::{PointProbes, Reading};
use crate::probe::{ProbeSums, Probes, RowExtras};
use crate::scene::PointQuantity;
use crate::sim::mls::MlsSums;
use bytemuck::{Pod, Zeroable};

/// Threads per workgroup of the probe passes (`PROBE_WG` in `shaders/probe.wgsl`).
pub const PROBE_WORKGROUP_SIZE: u32 = 128;

pub const PROBE_WGSL: ShaderFile = ShaderFile {
    file: "probe.wgsl",
    source: include_str!("../../shaders/probe.wgsl"),
    includes: &[],
    entry_points: &[
        ("sums", [PROBE_WORKGROUP_SIZE, 1, 1]),
        ("centre", [PROBE_WORKGROUP_SIZE, 1, 1]),
        ("points", [PROBE_WORKGROUP_SIZE, 1, 1]),
    ],
    overrides: &[],
};

/// Kept in sync with `ProbeParams` in `shaders/probe.wgsl` (a uniform; checked by
/// `tests/shader_validation.rs`).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuProbeParams {
    pub n: u32,
    pub has_band: u32,
    /// Point probes in the `point_probes` buffer.
    pub n_points: u32,
    pub _pad1: u32,
    /// m
    pub reference: [f32; 2],
    pub region_min: [f32; 2],
    pub region_max: [f32; 2],
    pub column_x: f32,
    pub surface: f32,
    pub band_min: f32,
    pub band_max: f32,
    pub centre: [f32; 2],
    pub axes: [f32; 2],
    pub _pad2: u32,
    pub _pad3: u32,
}

// 80 bytes: a multiple of 16, as a uniform struct's size should be.
const _: () = assert!(std::mem::size_of::<GpuProbeParams>() == 80);

/// Kept in sync with `PointProbe` in `shaders/probe.wgsl` (checked by
/// `tests/shader_validation.rs`).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuPointProbe {
    /// m
    pub at: [f32; 2],
    /// A gauge's face normal into the water (unit; zero for a fit).
    pub normal: [f32; 2],
    /// `POINT_*` of the shader: pressure 0, density 1, speed 2, velocity_x 3, velocity_y 4.
    pub quantity: u32,
    /// 1: a pressure gauge on a wall face (`Reading::Gauge`); 0: the fluid fit.
    pub gauge: u32,
    pub _pad0: u32,
    pub _pad1: u32,
}

impl GpuPointProbe {
    fn of(p: &crate::scene::PointProbe, reading: Reading) -> Self {
        let (normal, gauge) = match reading {
            Reading::Gauge(face) => (face.normal.to_array(), 1),
            Reading::Fit => ([0.0; 2], 0),
        };
        GpuPointProbe { at: p.at, normal, quantity: quantity_code(p.quantity), gauge, _pad0: 0, _pad1: 0 }
    }
}

fn quantity_code(q: PointQuantity) -> u32 {
    match q {
        PointQuantity::Pressure => 0,
        PointQuantity::Density => 1,
        PointQuantity::Speed => 2,
        PointQuantity::VelocityX => 3,
        PointQuantity::VelocityY => 4,
    }
}

/// The point probes' pass: its partials (one per workgroup and probe) and bindings.
#[derive(Debug)]
struct PointPass {
    pipeline: wgpu::ComputePipeline,
    group: wgpu::BindGroup,
    partials: GpuVec<[f32; 16]>,
    dispatch: (u32, u32),
    probes: GpuVec<GpuPointProbe>,
    /// What `probes` holds now (a gauge's face moves with its obstacle).
    specs: Vec<GpuPointProbe>,
}

/// The probe passes bound to one GPU solver's state.
#[derive(Debug)]
pub struct GpuProbes {
    probes: Probes,
    host: GpuProbeParams,
    uniform: Uniform<GpuProbeParams>,
    partials: GpuVec<[f32; 16]>,
    sums_pipeline: wgpu::ComputePipeline,
    centre_pipeline: wgpu::ComputePipeline,
    sums_group: wgpu::BindGroup,
    centre_group: wgpu::BindGroup,
    /// None when the scene has no point probe (the pass is not recorded).
    points: Option<PointPass>,
    dispatch: (u32, u32),
}

impl GpuProbes {
    /// The probes of `probes` over `solver`'s fluid buffers, with its parameters.
    pub fn new(ctx: &GpuContext, solver: &GpuSolver, probes: &Probes) -> Result<Self, GpuError> {
        let params = solver.params_uniform();
        // Sized and dispatched for the buffers' capacity; `n` (the count now) guards.
        let capacity = solver.capacity() as u32;
        let n = solver.num_fluid() as u32;
        let setup = probes.setup();
        let (surface, band_min, band_max) = setup.band.unwrap_or((0.0, 0.0, 0.0));
        let host = GpuProbeParams {
            n,
            has_band: setup.band.is_some() as u32,
            n_points: probes.points.probes.len() as u32,
            _pad1: 0,
            reference: setup.reference.to_array(),
            region_min: setup.region_min.to_array(),
            region_max: setup.region_max.to_array(),
            column_x: setup.column_x.max(-3.4e38),
            surface,
            band_min,
            band_max,
            centre: [0.0; 2],
            axes: [1.0; 2],
            _pad2: 0,
            _pad3: 0,
        };
        let uniform = Uniform::new(ctx, "sph.probe.params", &host);
        let groups = capacity.div_ceil(PROBE_WORKGROUP_SIZE).max(1) as usize;
        let partials = GpuVec::<[f32; 16]>::zeroed(ctx, "sph.probe.partials", groups)?;
        let module = ctx.shader_module(&PROBE_WGSL)?;
        let sums_pipeline = ctx.compute_pipeline("sph.probe_sums", &module, "sums")?;
        let centre_pipeline = ctx.compute_pipeline("sph.probe_centre", &module, "centre")?;
        let entries = [
            (0, params.binding()),
            (1, solver.pos_buffer().binding()),
            (2, solver.vel_buffer().binding()),
            (3, solver.rho_buffer().binding()),
            (4, solver.mass_buffer().binding()),
            (5, partials.binding()),
            (6, uniform.binding()),
        ];
        let make = |pipeline: &wgpu::ComputePipeline, which: &[u32]| ctx.bind_group_of("sph.probe", pipeline, &entries, which);
        let sums_group = make(&sums_pipeline, &[0, 1, 2, 3, 4, 5, 6]);
        let centre_group = make(&centre_pipeline, &[0, 1, 3, 5, 6]);
        let points = if probes.points.is_empty() {
            None
        } else {
            let readings = probes.points.readings(solver.time_secs());
            let specs: Vec<GpuPointProbe> = probes.points.probes.iter().zip(&readings).map(|(p, r)| GpuPointProbe::of(p, *r)).collect();
            let point_probes = GpuVec::from_slice(ctx, "sph.probe.points", &specs)?;
            let threads = capacity;
            let point_groups = threads.div_ceil(PROBE_WORKGROUP_SIZE).max(1) as usize;
            let point_partials = GpuVec::<[f32; 16]>::zeroed(ctx, "sph.probe.point_partials", point_groups * specs.len())?;
            let pipeline = ctx.compute_pipeline("sph.probe_points", &module, "points")?;
            let mut list: Vec<_> = entries.iter().filter(|(b, _)| [0, 1, 2, 3, 4, 6].contains(b)).cloned().collect();
            list.push((7, point_partials.binding()));
            list.push((8, point_probes.binding()));
            list.push((9, solver.wall_push_buffer().binding()));
            let entries: Vec<_> =
                list.iter().map(|(binding, resource)| wgpu::BindGroupEntry { binding: *binding, resource: resource.clone() }).collect();
            let group = ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("sph.probe_points"),
                layout: &pipeline.get_bind_group_layout(0),
                entries: &entries,
            });
            super::profile::register(&group, &entries);
            drop(entries);
            drop(list);
            let dispatch = dispatch_size(threads, PROBE_WORKGROUP_SIZE, ctx.limits.max_compute_workgroups_per_dimension);
            Some(PointPass { pipeline, group, partials: point_partials, dispatch, probes: point_probes, specs })
        };
        let dispatch = dispatch_size(capacity, PROBE_WORKGROUP_SIZE, ctx.limits.max_compute_workgroups_per_dimension);
        Ok(Self {
            probes: probes.clone(),
            host,
            uniform,
            partials,
            sums_pipeline,
            centre_pipeline,
            sums_group,
            centre_group,
            points,
            dispatch,
        })
    }

    /// Follows the solver's particle count (inflow and outflow change it; the buffers
    /// bound are the same while the solver is).
    pub fn follow_count(&mut self, ctx: &GpuContext, solver: &GpuSolver) {
        let n = solver.num_fluid() as u32;
        if n != self.host.n {
            self.host.n = n;
            self.uniform.write(ctx, &self.host);
        }
    }

    fn run(&self, ctx: &GpuContext, pipeline: &wgpu::ComputePipeline, group: &wgpu::BindGroup) -> Result<Vec<[f32; 16]>, GpuError> {
        self.run_into(ctx, pipeline, group, &self.partials, self.dispatch)
    }

    fn run_into(
        &self,
        ctx: &GpuContext,
        pipeline: &wgpu::ComputePipeline,
        group: &wgpu::BindGroup,
        partials: &GpuVec<[f32; 16]>,
        dispatch: (u32, u32),
    ) -> Result<Vec<[f32; 16]>, GpuError> {
        let mut encoder = ctx.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("sph.probe") });
        {
            let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some("sph.probe"), timestamp_writes: None });
            pass.set_pipeline(pipeline);
            pass.bind_counted(group);
            super::profile::dispatch(&mut pass, dispatch.0, dispatch.1, 1);
        }
        let submission = ctx.queue.submit([encoder.finish()]);
        ctx.wait(Some(submission))?;
        partials.read_to_vec(ctx)
    }

    /// The point probes' values at `t_secs`: their sums reduced on the GPU, added in
    /// f64 and finished on the host (`PointProbes::value`, as the CPU's).
    pub fn measure_points(&mut self, ctx: &GpuContext, t_secs: f64) -> Result<Vec<f64>, GpuError> {
        let readings = self.probes.points.readings(t_secs);
        let Some(pass) = &mut self.points else { return Ok(Vec::new()) };
        let specs: Vec<GpuPointProbe> = self.probes.points.probes.iter().zip(&readings).map(|(p, r)| GpuPointProbe::of(p, *r)).collect();
        if specs != pass.specs {
            pass.probes.write_at(ctx, 0, &specs);
            pass.specs = specs;
        }
        let k = self.probes.points.probes.len();
        let pass = self.points.as_ref().expect("matched above");
        let parts = self.run_into(ctx, &pass.pipeline, &pass.group, &pass.partials, pass.dispatch)?;
        let mut sums = vec![MlsSums::default(); k];
        for (slot, p) in parts.iter().enumerate() {
            sums[slot % k].merge(&MlsSums::from_slice(p));
        }
        Ok(sums.iter().zip(&readings).map(|(s, r)| PointProbes::value(*r, s)).collect())
    }

    /// The probe row at `t_secs` (the time the solver's state is at), in the order of
    /// `Probes::names`. The noise and lowest interior pressure (`field`) are measured by
    /// the caller (they need the neighbours: `Probes::noise` on a read-back state).
    pub fn measure(
        &mut self,
        ctx: &GpuContext,
        t_secs: f64,
        field: crate::probe::noise::PressureField,
        ledger: Option<&crate::sim::flow::Ledger>,
    ) -> Result<Vec<f64>, GpuError> {
        let parts = self.run(ctx, &self.sums_pipeline, &self.sums_group)?;
        let mut s = ProbeSums::empty();
        for p in &parts {
            s.mass += p[0] as f64;
            s.kinetic += p[1] as f64;
            s.max_speed2 = s.max_speed2.max(p[2] as f64);
            s.max_density_error = s.max_density_error.max(p[3] as f64);
            s.escaped += p[4] as f64;
            s.mx += p[5] as f64;
            s.my += p[6] as f64;
            s.mxx += p[7] as f64;
            s.myy += p[8] as f64;
            if p[9] > -3.0e38 {
                s.front_x = s.front_x.max(p[9] as f64);
            }
            if p[10] > -3.0e38 {
                s.column_y = s.column_y.max(p[10] as f64);
            }
            s.band_pressure += p[11] as f64;
            s.band_depth += p[12] as f64;
            s.band_count += p[13] as f64;
        }
        let centre = match self.probes.drop_ellipse(&s) {
            Some([cx, cy, a, b]) => {
                self.host.centre = [cx as f32, cy as f32];
                self.host.axes = [a as f32, b as f32];
                self.uniform.write(ctx, &self.host);
                let parts = self.run(ctx, &self.centre_pipeline, &self.centre_group)?;
                parts.iter().fold((0.0, 0.0), |(sum, count), p| (sum + p[14] as f64, count + p[15] as f64))
            }
            None => (0.0, 0.0),
        };
        let extra =
            RowExtras { field, points: self.measure_points(ctx, t_secs)?, particles: self.host.n as usize, ledger: ledger.copied() };
        Ok(self.probes.finish(t_secs, &s, centre, &extra))
    }
}
