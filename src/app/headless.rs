//! `sphlab render`: runs a scene headless to an end time and draws its final state
//! offscreen with the app's render pass, to a PNG.

use super::lab::Lab;
use crate::gpu::{AdapterPreference, GpuContext};
use crate::render::particles::ParticleStyle;
use crate::render::{self, ColorField, ColorRange, HostParticles, OffscreenTarget, ParticleRenderer, ParticleUniforms, View};
use crate::scene;
use anyhow::{bail, Context as _};
use std::path::PathBuf;

#[derive(Debug, Clone)]
pub struct RenderOptions {
    /// A built-in name or a path to a TOML scene file.
    pub scene: String,
    /// `--set KEY=VALUE` overrides.
    pub set: Vec<String>,
    /// Simulated end time, s (default: the scene's `time.end`).
    pub end_secs: Option<f64>,
    pub out: PathBuf,
    /// Image size, px.
    pub width: u32,
    pub height: u32,
    pub field: ColorField,
}

/// Runs the scene to the end time and writes the PNG; returns a line saying what was drawn.
pub fn render_scene(options: &RenderOptions) -> anyhow::Result<String> {
    let scene = scene::load(&options.scene, &options.set)?;
    let end = options.end_secs.unwrap_or(scene.time.end);
    if !(end.is_finite() && end >= 0.0) {
        bail!("--end {end}: must be a finite time >= 0 s");
    }
    if options.width == 0 || options.height == 0 || options.width > 8192 || options.height > 8192 {
        bail!("--size {}x{}: each side must be 1..8192 px", options.width, options.height);
    }
    let ctx = GpuContext::new(AdapterPreference::HighPerformance)
        .context("no graphics adapter to render with (`sphlab run` still runs the scene headless)")?;
    let mut lab = Lab::with_scene(&options.scene, scene, Some(ctx.clone()), crate::stepper::Backend::Gpu)?;
    lab.advance(Some(end), u64::MAX, None).map_err(|e| anyhow::anyhow!("the run stopped early: {e}"))?;
    lab.remeasure()?;

    let (device, queue) = (&ctx.device, &ctx.queue);
    let target = OffscreenTarget::new(device, options.width, options.height, OffscreenTarget::DEFAULT_FORMAT);
    let renderer = ParticleRenderer::new(device, target.format);
    let mut walls = HostParticles::new(device);
    walls.upload(device, queue, lab.wall_positions(), &[], &[]);
    let mut host_fluid = HostParticles::new(device);
    if let Some((pos, vel, rho)) = lab.host_fluid() {
        host_fluid.upload(device, queue, pos, vel, rho);
    }
    let range = lab.auto_color_range(options.field).unwrap_or(ColorRange { min: 0.0, max: 1.0 });
    let (fluid_radius, wall_radius) = lab.particle_radii();
    let style = ParticleStyle { field: options.field, range, eos: lab.params().eos, fluid_radius, wall_radius };
    let view = View::for_scene(lab.params(), lab.fluid_positions(), lab.wall_positions(), lab.scene().tank.is_some());
    let uniforms = ParticleUniforms::new(&style, &view, [options.width as f32, options.height as f32], target.format);
    let fluid = lab.gpu_fluid().unwrap_or_else(|| host_fluid.fluid());
    renderer.render_to(device, queue, &target.view, &uniforms, Some(fluid), (!walls.is_empty()).then(|| walls.walls()));
    let rgba = target.read_rgba(device, queue)?;
    render::save_png(&options.out, target.width, target.height, &rgba)?;
    let (unit, scale) = options.field.display_unit();
    Ok(format!(
        "{}: t = {:.6} s after {} steps ({} solver on {}); {} from {:.4} to {:.4} {unit}; wrote {}",
        lab.scene().name,
        lab.time_secs(),
        lab.steps(),
        if lab.on_gpu() { "GPU" } else { "CPU" },
        ctx.describe(),
        options.field.label(),
        range.min as f64 * scale,
        range.max as f64 * scale,
        options.out.display()
    ))
}
