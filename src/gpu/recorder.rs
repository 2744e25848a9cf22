//! Where the solver records its work: a command encoder and the compute pass open on
//! it. Dispatches share the open pass, so a step's dispatches go into as few compute
//! passes as its buffer operations allow (one compute pass per labelled pass put a
//! symplectic Euler step's 12 dispatches in 10 passes). wgpu orders the dispatches of one compute pass: each
//! is a usage scope of its own, and a storage buffer written by one and read or written
//! by the next gets a barrier between them (wgpu-core's compute pass
//! `flush_bindings`), as between two passes. A copy or clear through
//! [`Recorder::encoder`] ends the open pass. While a profile records
//! ([`super::profile::start`]) each labelled pass is a compute pass of its own, with
//! its timestamps, as before.

use super::profile::{self, BindCounted};
use super::{dispatch_size, GpuContext, WORKGROUP_SIZE};

/// The label of a compute pass that holds the dispatches of several labelled passes
/// (each a debug group of its own label inside it).
pub const SHARED_PASS_LABEL: &str = "sph.passes";

/// An encoder with the compute pass open on it (see the module's doc).
#[derive(Debug)]
pub struct Recorder {
    // Declared first, so dropped before the encoder it records on.
    pass: Option<wgpu::ComputePass<'static>>,
    encoder: wgpu::CommandEncoder,
    /// The device's `max_compute_workgroups_per_dimension` ([`Self::workgroups`]).
    max_per_dim: u32,
}

impl Recorder {
    pub fn new(ctx: &GpuContext, label: &str) -> Self {
        let encoder = ctx.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some(label) });
        Self { pass: None, encoder, max_per_dim: ctx.limits.max_compute_workgroups_per_dimension }
    }

    /// The workgroups (x, y) of a dispatch over `items` invocations of
    /// [`WORKGROUP_SIZE`] threads on this device (`gpu::dispatch_size`).
    pub fn workgroups(&self, items: u32) -> (u32, u32) {
        dispatch_size(items, WORKGROUP_SIZE, self.max_per_dim)
    }

    /// The encoder, for a copy, a clear or a query resolve: ends the open compute pass
    /// (what is recorded next comes after everything recorded so far).
    pub fn encoder(&mut self) -> &mut wgpu::CommandEncoder {
        self.pass = None;
        &mut self.encoder
    }

    /// Ends the open pass and the encoder.
    pub fn finish(mut self) -> wgpu::CommandBuffer {
        self.pass = None;
        self.encoder.finish()
    }

    /// Runs `record` on a compute pass for the dispatches of the pass `label`: the one
    /// open (begun if none is), with `label` as a debug group around them; its own
    /// timed pass while a profile records.
    pub fn pass(&mut self, label: &str, record: impl FnOnce(&mut wgpu::ComputePass<'static>)) {
        if profile::timing() {
            self.pass = None;
            let mut own = profile::compute_pass(&mut self.encoder, label).forget_lifetime();
            record(&mut own);
            return;
        }
        let encoder = &mut self.encoder;
        let pass = self.pass.get_or_insert_with(|| profile::compute_pass(encoder, SHARED_PASS_LABEL).forget_lifetime());
        pass.push_debug_group(label);
        record(pass);
        pass.pop_debug_group();
    }

    /// The pass `label` holding one dispatch of `pipeline` with `group` bound (through
    /// [`BindCounted`]) over `workgroups` (x, y): the shape of most of the solver's
    /// passes.
    pub fn dispatch_one(&mut self, label: &str, pipeline: &wgpu::ComputePipeline, group: &wgpu::BindGroup, workgroups: (u32, u32)) {
        self.pass(label, |pass| {
            pass.set_pipeline(pipeline);
            pass.bind_counted(group);
            profile::dispatch(pass, workgroups.0, workgroups.1, 1);
        });
    }

    /// [`Self::dispatch_one`] over `items` invocations, one thread each.
    pub fn dispatch_items(&mut self, label: &str, pipeline: &wgpu::ComputePipeline, group: &wgpu::BindGroup, items: u32) {
        let workgroups = self.workgroups(items);
        self.dispatch_one(label, pipeline, group, workgroups);
    }
}
