//! Inflow and outflow on the GPU solver (issue 12, `sim::flow`).

use super::GpuSolver;
use crate::gpu::{GpuContext, GpuError};
use crate::scene::flow::Sink;
use crate::sim::flow::Due;

impl GpuSolver {
    /// Applies what the flows have due: appends the emitted particles, sweeps the
    /// sinks; returns the particles removed and their mass, kg/m.
    pub fn apply_flows(&mut self, _ctx: &GpuContext, _due: &Due, _sinks: &[Sink]) -> Result<(usize, f64), GpuError> {
        Err(GpuError::Unsupported { what: "inflow and outflow are not built on the GPU solver yet".into() })
    }
}
