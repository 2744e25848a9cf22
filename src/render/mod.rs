//! Drawing the particles: one render pass per WGSL file, with a Rust twin of
//! the same name (`shaders/render/particles.wgsl`: [`particles`]). The renderer draws
//! into any `TextureView` of the format it was built for, so the app draws into its
//! window's surface and `sphlab render` and the tests into an [`OffscreenTarget`].
//!
//! - [`View`]: the 2D view transform (fit to the scene, aspect kept, pan and zoom).
//! - [`ColorField`], [`ColorRange`]: what colours the particles, and over which range.
//! - [`turbo`]: the colour map, the CPU twin of the shader's (for the colour bar).

pub mod particles;

use crate::sim::eos::Eos;
use crate::sim::SimParams;
use glam::Vec2;
use std::path::Path;

pub use particles::{FluidInstances, HostParticles, ParticleRenderer, ParticleUniforms, WallInstances};

/// The colour of the window's and images' background, sRGB-encoded.
/// A mid slate: light enough that Turbo's dark ends stand out, dark enough for its
/// bright middle.
pub const BACKGROUND_SRGB: [f32; 3] = [0.24, 0.25, 0.28];

/// The field the particles are coloured by (`FIELD_*` in `particles.wgsl`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ColorField {
    /// P from the scene's EOS: Tait (eq 35) or linear (eq 36), Pa.
    #[default]
    Pressure,
    /// rho / rho0 - 1, dimensionless (shown in %).
    DensityError,
    /// |v|, m/s.
    Speed,
}

impl ColorField {
    pub const ALL: [ColorField; 3] = [ColorField::Pressure, ColorField::DensityError, ColorField::Speed];

    /// The value `particles.wgsl` passes to its shader switch.
    pub fn shader_index(self) -> u32 {
        match self {
            ColorField::Pressure => 0,
            ColorField::DensityError => 1,
            ColorField::Speed => 2,
        }
    }

    pub fn label(self) -> &'static str {
        match self {
            ColorField::Pressure => "pressure",
            ColorField::DensityError => "density error rho/rho0 - 1",
            ColorField::Speed => "speed",
        }
    }

    /// The unit the colour bar shows, and the factor from the SI value to it.
    pub fn display_unit(self) -> (&'static str, f64) {
        match self {
            ColorField::Pressure => ("kPa", 1e-3),
            ColorField::DensityError => ("%", 100.0),
            ColorField::Speed => ("m/s", 1.0),
        }
    }

    /// The field of one particle, SI units: the CPU twin of the shader's `field_value`.
    pub fn value(self, eos: &Eos, vel: Vec2, rho: f32) -> f32 {
        match self {
            ColorField::Pressure => eos.pressure(rho),
            ColorField::DensityError => rho / eos.rest_density - 1.0,
            ColorField::Speed => vel.length(),
        }
    }
}

/// The field values at the two ends of the colour map (SI units of the field).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ColorRange {
    pub min: f32,
    pub max: f32,
}

impl ColorRange {
    /// The range that spans the 0.5th to the 99.5th percentile of `values` (robust to a
    /// few outliers, so one particle squeezed against a wall does not wash the map out);
    /// None when no value is finite. A flat field gets a small span around its value.
    pub fn auto(values: &mut [f32]) -> Option<Self> {
        let mut finite: Vec<f32> = values.iter().copied().filter(|v| v.is_finite()).collect();
        if finite.is_empty() {
            return None;
        }
        let n = finite.len();
        let lo_i = (n - 1) * 5 / 1000;
        let hi_i = (n - 1) - (n - 1) * 5 / 1000;
        let lo = *finite.select_nth_unstable_by(lo_i, f32::total_cmp).1;
        let hi = *finite.select_nth_unstable_by(hi_i, f32::total_cmp).1;
        let (min, max) = if hi > lo {
            (lo, hi)
        } else {
            let half = (lo.abs() * 1e-3).max(1e-6);
            (lo - half, lo + half)
        };
        Some(Self { min, max })
    }

    /// Where `value` falls in the range, 0..1 (unclamped).
    pub fn normalise(&self, value: f32) -> f32 {
        let span = self.max - self.min;
        if span > 0.0 {
            (value - self.min) / span
        } else {
            0.5
        }
    }
}

/// Turbo (Mikhailov 2019, Google AI) as the polynomial fit of Ruofei Du: x in [0, 1]
/// (clamped) to sRGB-encoded RGB in [0, 1]. The twin of `turbo` in `particles.wgsl`,
/// with the same coefficients as published (more digits than an f32 keeps).
#[allow(clippy::excessive_precision)]
pub fn turbo(x: f32) -> [f32; 3] {
    let x = x.clamp(0.0, 1.0);
    let v4 = [1.0, x, x * x, x * x * x];
    let v2 = [v4[2] * v4[2], v4[3] * v4[2]];
    let poly = |c4: [f32; 4], c2: [f32; 2]| {
        (v4[0] * c4[0] + v4[1] * c4[1] + v4[2] * c4[2] + v4[3] * c4[3] + v2[0] * c2[0] + v2[1] * c2[1]).clamp(0.0, 1.0)
    };
    [
        poly([0.13572138, 4.61539260, -42.66032258, 132.13108234], [-152.94239396, 59.28637943]),
        poly([0.09140261, 2.19418839, 4.84296658, -14.18503333], [4.27729857, 2.82956604]),
        poly([0.10667330, 12.64194608, -60.58204836, 110.36276771], [-89.90310912, 27.34824973]),
    ]
}

/// A 2D orthographic view: the world rectangle to fit, a zoom about it and a pan.
/// Screen coordinates are pixels of the viewport, origin at its top left, y down;
/// world coordinates are metres, y up.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct View {
    /// The world rectangle that zoom 1 fits into the viewport, m.
    pub fit_min: Vec2,
    pub fit_max: Vec2,
    /// World point at the viewport's centre, m.
    pub centre: Vec2,
    /// 1 = the fit rectangle just fits (with a margin); 2 = twice as large on screen.
    pub zoom: f32,
}

/// Fraction of the viewport the fit rectangle fills at zoom 1.
const FIT_MARGIN: f32 = 0.94;

impl View {
    /// A view of `min..max` (m), centred, at zoom 1.
    pub fn fit(min: Vec2, max: Vec2) -> Self {
        Self { fit_min: min, fit_max: max, centre: 0.5 * (min + max), zoom: 1.0 }
    }

    /// The view that fits a scene: its tank with the walls, or without a tank the region
    /// the fluid may move into (its start, doubled about its centre, within the domain).
    pub fn for_scene(params: &SimParams, fluid_pos: &[Vec2], wall_pos: &[Vec2], has_tank: bool) -> Self {
        let bbox = |points: &[Vec2]| {
            points.iter().fold((Vec2::splat(f32::INFINITY), Vec2::splat(f32::NEG_INFINITY)), |(lo, hi), p| (lo.min(*p), hi.max(*p)))
        };
        let (mut min, mut max) = if has_tank {
            let (wl, wh) = bbox(wall_pos);
            let (fl, fh) = bbox(fluid_pos);
            (params.region_min.min(wl).min(fl), params.region_max.max(wh).max(fh))
        } else {
            let (fl, fh) = bbox(fluid_pos);
            let (centre, half) = (0.5 * (fl + fh), 0.5 * (fh - fl));
            ((centre - 2.0 * half).max(params.region_min), (centre + 2.0 * half).min(params.region_max))
        };
        if !(min.is_finite() && max.is_finite()) || max.x <= min.x || max.y <= min.y {
            (min, max) = (params.region_min, params.region_max);
        }
        Self::fit(min, max)
    }

    /// Pixels per metre for a viewport of `size_px`: the same along x and y, so the
    /// aspect ratio is kept whatever the viewport's shape.
    pub fn pixels_per_metre(&self, size_px: [f32; 2]) -> f32 {
        let span = (self.fit_max - self.fit_min).max(Vec2::splat(f32::MIN_POSITIVE));
        let fit = (size_px[0] / span.x).min(size_px[1] / span.y) * FIT_MARGIN;
        (fit * self.zoom).max(f32::MIN_POSITIVE)
    }

    /// (clip_per_metre, clip_offset): clip = world * clip_per_metre + clip_offset.
    pub fn clip_from_world(&self, size_px: [f32; 2]) -> (Vec2, Vec2) {
        let ppm = self.pixels_per_metre(size_px);
        let scale = Vec2::new(2.0 * ppm / size_px[0].max(1.0), 2.0 * ppm / size_px[1].max(1.0));
        (scale, -self.centre * scale)
    }

    pub fn world_to_screen(&self, world: Vec2, size_px: [f32; 2]) -> Vec2 {
        let ppm = self.pixels_per_metre(size_px);
        let d = (world - self.centre) * ppm;
        Vec2::new(0.5 * size_px[0] + d.x, 0.5 * size_px[1] - d.y)
    }

    pub fn screen_to_world(&self, screen: Vec2, size_px: [f32; 2]) -> Vec2 {
        let ppm = self.pixels_per_metre(size_px);
        let d = Vec2::new(screen.x - 0.5 * size_px[0], 0.5 * size_px[1] - screen.y) / ppm;
        self.centre + d
    }

    /// Moves the view with a mouse drag of `delta_px` (screen pixels, y down).
    pub fn pan_by_pixels(&mut self, delta_px: Vec2, size_px: [f32; 2]) {
        let ppm = self.pixels_per_metre(size_px);
        self.centre -= Vec2::new(delta_px.x, -delta_px.y) / ppm;
    }

    /// Zooms by `factor` keeping the world point under `cursor_px` where it is.
    pub fn zoom_about(&mut self, cursor_px: Vec2, factor: f32, size_px: [f32; 2]) {
        let anchor = self.screen_to_world(cursor_px, size_px);
        self.zoom = (self.zoom * factor).clamp(0.05, 500.0);
        let after = self.screen_to_world(cursor_px, size_px);
        self.centre += anchor - after;
    }

    /// Back to zoom 1, centred on the fit rectangle.
    pub fn reset(&mut self) {
        *self = Self::fit(self.fit_min, self.fit_max);
    }

    /// A scene without a tank (the drop) flows out of the view it started in: while the
    /// view is as fitted (zoom 1, centred: the user has not panned or zoomed), widen it
    /// to what [`View::for_scene`] would fit around `fluid_pos` now, once the fluid
    /// leaves it. It only grows, so it does not jitter; a tank's view holds the tank
    /// already. Returns whether it changed.
    pub fn follow(&mut self, params: &SimParams, fluid_pos: &[Vec2], has_tank: bool) -> bool {
        let untouched = self.zoom == 1.0 && self.centre == 0.5 * (self.fit_min + self.fit_max);
        if has_tank || !untouched || fluid_pos.is_empty() {
            return false;
        }
        let outside = fluid_pos.iter().any(|p| p.cmplt(self.fit_min).any() || p.cmpgt(self.fit_max).any());
        if !outside {
            return false;
        }
        let wider = Self::for_scene(params, fluid_pos, &[], false);
        *self = Self::fit(self.fit_min.min(wider.fit_min), self.fit_max.max(wider.fit_max));
        true
    }
}

/// A texture to render into without a window (`sphlab render`, tests, screenshots),
/// readable back to RGBA8.
#[derive(Debug)]
pub struct OffscreenTarget {
    pub texture: wgpu::Texture,
    pub view: wgpu::TextureView,
    pub width: u32,
    pub height: u32,
    pub format: wgpu::TextureFormat,
}

/// The RGBA8 formats an [`OffscreenTarget`] can be read back from.
pub fn is_readable_format(format: wgpu::TextureFormat) -> bool {
    use wgpu::TextureFormat as F;
    matches!(format, F::Rgba8Unorm | F::Rgba8UnormSrgb | F::Bgra8Unorm | F::Bgra8UnormSrgb)
}

impl OffscreenTarget {
    /// The format `sphlab render` and the tests draw into: stored as sRGB, so the
    /// shader writes linear values and the PNG holds the colours the map defines.
    pub const DEFAULT_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8UnormSrgb;

    /// A `width` x `height` target (0 counts as 1). A texture the device refuses (a side
    /// over its `max_texture_dimension_2d`, no memory for it) is an error, not wgpu's
    /// default handler's panic: the creation runs inside error scopes.
    pub fn new(device: &wgpu::Device, width: u32, height: u32, format: wgpu::TextureFormat) -> Result<Self, RenderError> {
        let (width, height) = (width.max(1), height.max(1));
        let texture = scoped(device, &format!("a {width}x{height} px {format:?} texture"), || {
            device.create_texture(&wgpu::TextureDescriptor {
                label: Some("render.offscreen"),
                size: wgpu::Extent3d { width, height, depth_or_array_layers: 1 },
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format,
                usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
                view_formats: &[],
            })
        })?;
        let view = texture.create_view(&wgpu::TextureViewDescriptor::default());
        Ok(Self { texture, view, width, height, format })
    }

    /// Bytes of one row of the readback buffer: texture-to-buffer copies need rows padded
    /// to 256 bytes.
    fn padded_row(width: u32) -> u32 {
        (4 * width).div_ceil(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT) * wgpu::COPY_BYTES_PER_ROW_ALIGNMENT
    }

    /// Size of the buffer [`OffscreenTarget::read_rgba`] copies a `width` x `height` target
    /// into, bytes.
    pub fn readback_bytes(width: u32, height: u32) -> u64 {
        Self::padded_row(width.max(1)) as u64 * height.max(1) as u64
    }

    /// The pixels as RGBA8, rows top to bottom (BGRA targets are swizzled). Blocks
    /// until the copy is done: for screenshots and tests, not every frame.
    pub fn read_rgba(&self, device: &wgpu::Device, queue: &wgpu::Queue) -> Result<Vec<u8>, RenderError> {
        if !is_readable_format(self.format) {
            return Err(RenderError::Readback(format!("cannot read back a {:?} target", self.format)));
        }
        let row_bytes = 4 * self.width;
        let padded_row = Self::padded_row(self.width);
        let size = Self::readback_bytes(self.width, self.height);
        let staging = scoped(device, &format!("a {size}-byte readback buffer"), || {
            device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("render.offscreen.readback"),
                size,
                usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            })
        })?;
        let mut encoder = device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("render.readback") });
        encoder.copy_texture_to_buffer(
            wgpu::TexelCopyTextureInfo {
                texture: &self.texture,
                mip_level: 0,
                origin: wgpu::Origin3d::ZERO,
                aspect: wgpu::TextureAspect::All,
            },
            wgpu::TexelCopyBufferInfo {
                buffer: &staging,
                layout: wgpu::TexelCopyBufferLayout { offset: 0, bytes_per_row: Some(padded_row), rows_per_image: Some(self.height) },
            },
            wgpu::Extent3d { width: self.width, height: self.height, depth_or_array_layers: 1 },
        );
        let submission = queue.submit([encoder.finish()]);
        let (tx, rx) = std::sync::mpsc::channel();
        staging.map_async(wgpu::MapMode::Read, .., move |result| {
            // The receiver outlives the poll below; a send can only fail after it returned.
            let _ = tx.send(result);
        });
        device
            .poll(wgpu::PollType::Wait { submission_index: Some(submission), timeout: Some(crate::gpu::POLL_TIMEOUT) })
            .map_err(|e| RenderError::Readback(e.to_string()))?;
        rx.recv().map_err(|e| RenderError::Readback(e.to_string()))?.map_err(|e| RenderError::Readback(e.to_string()))?;
        let mut rgba = Vec::with_capacity((row_bytes * self.height) as usize);
        {
            let data = staging.slice(..).get_mapped_range().map_err(|e| RenderError::Readback(e.to_string()))?;
            for row in data.chunks(padded_row as usize) {
                rgba.extend_from_slice(&row[..row_bytes as usize]);
            }
        }
        staging.unmap();
        if matches!(self.format, wgpu::TextureFormat::Bgra8Unorm | wgpu::TextureFormat::Bgra8UnormSrgb) {
            rgba.chunks_exact_mut(4).for_each(|px| px.swap(0, 2));
        }
        Ok(rgba)
    }
}

/// Runs `create` inside out-of-memory and validation error scopes: what the device
/// refuses comes back as [`RenderError::Create`] (naming `what`) instead of reaching
/// wgpu's default handler, which panics.
fn scoped<T>(device: &wgpu::Device, what: &str, create: impl FnOnce() -> T) -> Result<T, RenderError> {
    let oom = device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
    let validation = device.push_error_scope(wgpu::ErrorFilter::Validation);
    let made = create();
    // Scopes pop innermost first.
    let errors = [pollster::block_on(validation.pop()), pollster::block_on(oom.pop())];
    match errors.into_iter().flatten().next() {
        None => Ok(made),
        Some(e) => Err(RenderError::Create { what: what.to_string(), message: error_text(&e) }),
    }
}

/// What wgpu says of `e` on one line: its description (the `Display` of a validation
/// error is only "Validation Error"; the description goes on, over several lines, to
/// the cause, e.g. "Dimension X value 9000 exceeds the limit of 8192"), or the source
/// of an out-of-memory error.
fn error_text(e: &wgpu::Error) -> String {
    match e {
        wgpu::Error::Validation { description, .. } | wgpu::Error::Internal { description, .. } => {
            description.lines().map(str::trim).filter(|l| !l.is_empty() && *l != "Caused by:").collect::<Vec<_>>().join(": ")
        }
        wgpu::Error::OutOfMemory { source } => format!("out of memory ({source})"),
    }
}

#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    #[error("the device refused {what}: {message}")]
    Create { what: String, message: String },
    #[error("reading the rendered image back failed: {0}")]
    Readback(String),
    #[error("writing {path}: {message}")]
    WritePng { path: String, message: String },
}

/// Writes RGBA8 pixels (rows top to bottom) as a PNG, creating the parent folder.
pub fn save_png(path: &Path, width: u32, height: u32, rgba: &[u8]) -> Result<(), RenderError> {
    let err = |message: String| RenderError::WritePng { path: path.display().to_string(), message };
    if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent).map_err(|e| err(e.to_string()))?;
    }
    image::save_buffer_with_format(path, rgba, width, height, image::ExtendedColorType::Rgba8, image::ImageFormat::Png)
        .map_err(|e| err(e.to_string()))
}

/// The clear colour for a target: linear values for an sRGB-storing target (the
/// hardware encodes them), the sRGB-encoded values otherwise.
pub fn clear_color(format: wgpu::TextureFormat) -> wgpu::Color {
    color_for_target(BACKGROUND_SRGB, format)
}

/// An sRGB-encoded colour as a target of `format` is written: linear values for an
/// sRGB-storing target (the hardware encodes them), the encoded values otherwise; opaque.
pub fn color_for_target(srgb: [f32; 3], format: wgpu::TextureFormat) -> wgpu::Color {
    let c = srgb.map(|v| if format.is_srgb() { srgb_to_linear(v) } else { v } as f64);
    wgpu::Color { r: c[0], g: c[1], b: c[2], a: 1.0 }
}

/// The sRGB transfer function inverted (IEC 61966-2-1).
pub fn srgb_to_linear(c: f32) -> f32 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_view_follows_a_drop_out_until_the_user_moves_it() {
        let scene = crate::scene::load("drop", &[]).unwrap();
        let params = SimParams::from_scene(&scene).unwrap();
        let disc: Vec<Vec2> = (0..64).map(|k| Vec2::from_angle(k as f32 * 0.1)).collect();
        let mut view = View::for_scene(&params, &disc, &[], false);
        assert!(
            view.fit_min.abs_diff_eq(Vec2::splat(-2.0), 0.01) && view.fit_max.abs_diff_eq(Vec2::splat(2.0), 0.01),
            "the disc doubled about its centre: {view:?}"
        );
        let x_min = view.fit_min.x;
        assert!(!view.follow(&params, &disc, false), "inside: unchanged");
        // Stretched to b = 3 m: out of the view, which widens to hold it (doubled, within
        // the 8 m domain), and never narrows.
        let stretched: Vec<Vec2> = disc.iter().map(|p| Vec2::new(0.33 * p.x, 3.0 * p.y)).collect();
        assert!(view.follow(&params, &stretched, false));
        assert!(view.fit_min.y <= -3.0 && view.fit_max.y >= 3.0 && view.fit_max.y <= 4.0, "{view:?}");
        assert_eq!(view.fit_min.x, x_min, "x was held already: the view only grows");
        // Zoomed by the user: left alone. With a tank: left alone.
        let mut zoomed = View::for_scene(&params, &disc, &[], false);
        zoomed.zoom = 2.0;
        assert!(!zoomed.follow(&params, &stretched, false));
        let mut tank = View::for_scene(&params, &disc, &[], false);
        assert!(!tank.follow(&params, &stretched, true));
    }

    #[test]
    fn fit_keeps_the_aspect_ratio_and_contains_the_scene() {
        let view = View::fit(Vec2::new(0.0, 0.0), Vec2::new(80.0, 40.0));
        for size in [[800.0, 600.0], [300.0, 900.0], [1600.0, 200.0]] {
            let (scale, _) = view.clip_from_world(size);
            // One metre spans as many pixels along x as along y.
            assert!((scale.x * size[0] - scale.y * size[1]).abs() < 1e-3 * scale.x * size[0], "{size:?}");
            for corner in [Vec2::new(0.0, 0.0), Vec2::new(80.0, 40.0)] {
                let s = view.world_to_screen(corner, size);
                assert!(s.x >= 0.0 && s.x <= size[0] && s.y >= 0.0 && s.y <= size[1], "{corner} -> {s} in {size:?}");
            }
        }
    }

    #[test]
    fn zoom_keeps_the_point_under_the_cursor() {
        let size = [640.0, 480.0];
        let mut view = View::fit(Vec2::new(-1.0, -1.0), Vec2::new(1.0, 1.0));
        let cursor = Vec2::new(500.0, 100.0);
        let before = view.screen_to_world(cursor, size);
        view.zoom_about(cursor, 3.0, size);
        let after = view.screen_to_world(cursor, size);
        assert!((before - after).length() < 1e-5, "{before} vs {after}");
        assert!((view.zoom - 3.0).abs() < 1e-6);
    }

    #[test]
    fn pan_moves_the_world_with_the_mouse() {
        let size = [640.0, 480.0];
        let mut view = View::fit(Vec2::new(0.0, 0.0), Vec2::new(10.0, 10.0));
        let p = Vec2::new(3.0, 4.0);
        let s0 = view.world_to_screen(p, size);
        view.pan_by_pixels(Vec2::new(25.0, -10.0), size);
        let s1 = view.world_to_screen(p, size);
        assert!((s1 - s0 - Vec2::new(25.0, -10.0)).length() < 1e-3, "{s0} -> {s1}");
    }

    #[test]
    fn screen_and_world_round_trip_through_the_clip_transform() {
        let size = [1000.0, 500.0];
        let view = View { fit_min: Vec2::ZERO, fit_max: Vec2::new(2.0, 5.0), centre: Vec2::new(1.2, 2.0), zoom: 1.7 };
        let (scale, offset) = view.clip_from_world(size);
        let p = Vec2::new(0.3, 3.1);
        let clip = p * scale + offset;
        let from_clip = Vec2::new((clip.x + 1.0) * 0.5 * size[0], (1.0 - clip.y) * 0.5 * size[1]);
        assert!((from_clip - view.world_to_screen(p, size)).length() < 1e-3);
        assert!((view.screen_to_world(from_clip, size) - p).length() < 1e-5);
    }

    #[test]
    fn auto_range_ignores_outliers_and_non_finite_values() {
        let mut v: Vec<f32> = (0..1000).map(|i| i as f32).collect();
        v.push(1e9);
        v.push(f32::NAN);
        let r = ColorRange::auto(&mut v).expect("range");
        assert!(r.min <= 6.0 && r.max >= 990.0 && r.max < 1e6, "{r:?}");
        let mut flat = vec![5.0f32; 10];
        let r = ColorRange::auto(&mut flat).expect("range");
        assert!(r.min < 5.0 && r.max > 5.0);
        assert!(ColorRange::auto(&mut [f32::NAN]).is_none());
    }

    #[test]
    fn turbo_runs_from_blue_through_green_to_dark_red() {
        let [r, g, b] = turbo(0.1);
        assert!(b > r && b > g, "low end is blue: {:?}", turbo(0.1));
        let [r, g, b] = turbo(0.5);
        assert!(g > r && g > b, "middle is green: {:?}", turbo(0.5));
        let [r, g, b] = turbo(0.9);
        assert!(r > g && r > b, "high end is red: {:?}", turbo(0.9));
        // Published Turbo values (Mikhailov 2019's table); the polynomial fit is
        // within 0.15 at the ends and closer inside.
        for (x, want, tol) in [(0.0, [0.190, 0.072, 0.232], 0.15), (0.5, [0.643, 0.990, 0.234], 0.1), (1.0, [0.480, 0.016, 0.011], 0.1)] {
            let got = turbo(x);
            assert!(got.iter().zip(want).all(|(g, w)| (g - w).abs() < tol), "turbo({x}) = {got:?}, want {want:?}");
        }
        for i in 0..=100 {
            assert!(turbo(i as f32 / 100.0).iter().all(|c| (0.0..=1.0).contains(c)));
        }
    }
}
