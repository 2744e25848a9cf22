//! sphlab: a 2D weakly compressible SPH laboratory (Monaghan 1994).
//!
//! - [`scene`]: scene files, validation, and the built-in scenes' references.
//! - [`sim`]: the CPU solver, one module per pass; no wgpu, winit or egui.
//! - [`probe`]: probes and errors against the references, shared by all backends.
//! - [`stepper`]: one stepping interface over either solver, and the choice between them.
//! - [`run`]: headless runs writing `probes.csv`, `summary.json` and VTK snapshots.
//! - [`sweep`]: speed/accuracy sweeps over scene keys (`sphlab sweep`).
//! - [`converge`]: grid-convergence studies with Richardson extrapolation (`sphlab converge`).
//! - [`render`], [`ui`], [`app`]: the desktop app's render pass, panel and window.
// `!(x <= bound)` is how a check refuses NaN together with an out-of-range value.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

#[cfg(feature = "app")]
pub mod app;
pub mod bench;
pub mod cli;
pub mod converge;
#[cfg(feature = "gpu")]
pub mod gpu;
pub mod probe;
pub mod progress;
#[cfg(feature = "app")]
pub mod render;
pub mod run;
pub mod scene;
pub mod sim;
pub mod stepper;
pub mod sweep;
#[cfg(feature = "app")]
pub mod ui;
pub mod vtk;
