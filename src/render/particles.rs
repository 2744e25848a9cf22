//! The particle render pass, Rust twin of `shaders/render/particles.wgsl`: instanced
//! discs drawn straight from the solver's position, velocity and density buffers
//! (bound as per-instance vertex buffers, which every backend supports, GL included),
//! coloured through Turbo by the chosen [`ColorField`]; wall particles in flat grey.
//!
//! The pipelines are immutable and built once per target format; what changes per
//! frame is one small uniform ([`ParticleUniforms`]) and the buffers drawn.

use super::{ColorField, ColorRange, View};
use crate::sim::eos::{Eos, EosKind};
use bytemuck::{Pod, Zeroable};
use glam::Vec2;
use std::borrow::Cow;

/// `shaders/render/particles.wgsl`, compiled into the binary.
pub const PARTICLES_WGSL: &str = include_str!("../../shaders/render/particles.wgsl");
/// The file's name, for errors and labels.
pub const PARTICLES_WGSL_FILE: &str = "render/particles.wgsl";
/// Entry points the pipelines use: (vertex, fragment) pairs.
pub const VS_FLUID: &str = "vs_fluid";
pub const VS_WALL: &str = "vs_wall";
pub const FS_DISC: &str = "fs_disc";
pub const VS_BACKGROUND: &str = "vs_background";
pub const FS_BACKGROUND: &str = "fs_background";

/// The wall particles' colour, sRGB-encoded, opaque: a neutral grey that no value of
/// the Turbo map takes (Turbo is saturated everywhere).
pub const WALL_COLOR_SRGB: [f32; 4] = [0.62, 0.62, 0.66, 1.0];

/// Kept in sync with `ParticleUniforms` in `shaders/render/particles.wgsl` (checked
/// by `tests/render.rs` against naga's layout).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct ParticleUniforms {
    /// clip = world * clip_per_metre + clip_offset
    pub clip_per_metre: [f32; 2],
    pub clip_offset: [f32; 2],
    /// m
    pub fluid_radius: f32,
    /// m
    pub wall_radius: f32,
    /// framebuffer pixels per metre
    pub pixels_per_metre: f32,
    /// [`ColorField::shader_index`]
    pub field: u32,
    /// SI units of the field
    pub range_min: f32,
    pub range_max: f32,
    /// kg/m^2
    pub rest_density: f32,
    /// 0 = Tait, 1 = linear
    pub eos_kind: u32,
    /// Tait: B = rho0 c0^2 / gamma (eq 48), Pa; linear: c0^2, m^2/s^2
    pub eos_b: f32,
    pub gamma: f32,
    /// 1 when the target stores sRGB
    pub srgb_target: u32,
    /// The pressure floor P_min, Pa (`Eos::floor`; f32::MIN without one).
    pub pressure_floor: f32,
    /// sRGB-encoded RGBA
    pub wall_color: [f32; 4],
    /// The scene area's background ([`super::BACKGROUND_SRGB`]) as the target stores it
    /// (linear for an sRGB target), opaque: written as is by `fs_background`.
    pub background: [f32; 4],
}

const _: () = assert!(std::mem::size_of::<ParticleUniforms>() == 96);

/// Everything that decides how one frame's particles look.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParticleStyle {
    pub field: ColorField,
    pub range: ColorRange,
    pub eos: Eos,
    /// Disc radius of a fluid particle, m: half the particle spacing dx.
    pub fluid_radius: f32,
    /// Disc radius of a wall particle, m: half the wall particles' spacing.
    pub wall_radius: f32,
}

impl ParticleUniforms {
    /// The uniforms for drawing with `style` through `view` into a viewport of
    /// `viewport_px` pixels of a target of `format`.
    pub fn new(style: &ParticleStyle, view: &View, viewport_px: [f32; 2], format: wgpu::TextureFormat) -> Self {
        let (scale, offset) = view.clip_from_world(viewport_px);
        let (eos_kind, eos_b) = match style.eos.kind {
            EosKind::Tait => (0, style.eos.stiffness_b()),
            EosKind::Linear => (1, style.eos.c0 * style.eos.c0),
        };
        Self {
            clip_per_metre: scale.to_array(),
            clip_offset: offset.to_array(),
            fluid_radius: style.fluid_radius,
            wall_radius: style.wall_radius,
            pixels_per_metre: view.pixels_per_metre(viewport_px),
            field: style.field.shader_index(),
            range_min: style.range.min,
            range_max: style.range.max,
            rest_density: style.eos.rest_density,
            eos_kind,
            eos_b,
            gamma: style.eos.gamma,
            srgb_target: format.is_srgb() as u32,
            pressure_floor: style.eos.floor,
            wall_color: WALL_COLOR_SRGB,
            background: {
                let c = super::color_for_target(super::BACKGROUND_SRGB, format);
                [c.r as f32, c.g as f32, c.b as f32, 1.0]
            },
        }
    }
}

/// The fluid particles to draw: three buffers of `count` values each, in one order
/// (positions `[f32; 2]` m, velocities `[f32; 2]` m/s, densities f32 kg/m^2), created
/// with `VERTEX` usage (the GPU solver's `GpuVec`s are).
#[derive(Debug, Clone, Copy)]
pub struct FluidInstances<'a> {
    pub pos: &'a wgpu::Buffer,
    pub vel: &'a wgpu::Buffer,
    pub rho: &'a wgpu::Buffer,
    pub count: u32,
}

/// Wall particle positions (`[f32; 2]` m) to draw in the wall colour.
#[derive(Debug, Clone, Copy)]
pub struct WallInstances<'a> {
    pub pos: &'a wgpu::Buffer,
    pub count: u32,
}

/// The pipelines of the particle pass for one target format, and their uniform.
#[derive(Debug)]
pub struct ParticleRenderer {
    fluid_pipeline: wgpu::RenderPipeline,
    wall_pipeline: wgpu::RenderPipeline,
    background_pipeline: wgpu::RenderPipeline,
    uniforms: wgpu::Buffer,
    bind_group: wgpu::BindGroup,
    format: wgpu::TextureFormat,
}

/// One per-instance vertex buffer of a single attribute at `location`.
fn instance_layout(attributes: &[wgpu::VertexAttribute], stride: u64) -> Option<wgpu::VertexBufferLayout<'_>> {
    Some(wgpu::VertexBufferLayout { array_stride: stride, step_mode: wgpu::VertexStepMode::Instance, attributes })
}

const POS_ATTR: [wgpu::VertexAttribute; 1] = wgpu::vertex_attr_array![0 => Float32x2];
const VEL_ATTR: [wgpu::VertexAttribute; 1] = wgpu::vertex_attr_array![1 => Float32x2];
const RHO_ATTR: [wgpu::VertexAttribute; 1] = wgpu::vertex_attr_array![2 => Float32];

impl ParticleRenderer {
    /// Builds the pipelines for drawing into targets of `format` (single-sampled).
    pub fn new(device: &wgpu::Device, format: wgpu::TextureFormat) -> Self {
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some(PARTICLES_WGSL_FILE),
            source: wgpu::ShaderSource::Wgsl(Cow::Borrowed(PARTICLES_WGSL)),
        });
        let bind_group_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("render.particles.uniforms"),
            entries: &[wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
                ty: wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Uniform,
                    has_dynamic_offset: false,
                    min_binding_size: wgpu::BufferSize::new(std::mem::size_of::<ParticleUniforms>() as u64),
                },
                count: None,
            }],
        });
        let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("render.particles"),
            bind_group_layouts: &[Some(&bind_group_layout)],
            immediate_size: 0,
        });
        let uniforms = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("render.particles.uniforms"),
            size: std::mem::size_of::<ParticleUniforms>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("render.particles.uniforms"),
            layout: &bind_group_layout,
            entries: &[wgpu::BindGroupEntry { binding: 0, resource: uniforms.as_entire_binding() }],
        });
        let pipeline = |label: &str, (vs, fs): (&str, &str), buffers: &[Option<wgpu::VertexBufferLayout<'_>>], blend| {
            device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some(label),
                layout: Some(&layout),
                vertex: wgpu::VertexState { module: &module, entry_point: Some(vs), compilation_options: Default::default(), buffers },
                primitive: wgpu::PrimitiveState { topology: wgpu::PrimitiveTopology::TriangleList, ..Default::default() },
                depth_stencil: None,
                multisample: wgpu::MultisampleState::default(),
                fragment: Some(wgpu::FragmentState {
                    module: &module,
                    entry_point: Some(fs),
                    compilation_options: Default::default(),
                    targets: &[Some(wgpu::ColorTargetState { format, blend, write_mask: wgpu::ColorWrites::ALL })],
                }),
                multiview_mask: None,
                cache: None,
            })
        };
        let blend = Some(wgpu::BlendState::ALPHA_BLENDING);
        let fluid_pipeline = pipeline(
            "render.particles.fluid",
            (VS_FLUID, FS_DISC),
            &[instance_layout(&POS_ATTR, 8), instance_layout(&VEL_ATTR, 8), instance_layout(&RHO_ATTR, 4)],
            blend,
        );
        let wall_pipeline = pipeline("render.particles.walls", (VS_WALL, FS_DISC), &[instance_layout(&POS_ATTR, 8)], blend);
        let background_pipeline = pipeline("render.particles.background", (VS_BACKGROUND, FS_BACKGROUND), &[], None);
        Self { fluid_pipeline, wall_pipeline, background_pipeline, uniforms, bind_group, format }
    }

    /// The target format the pipelines draw into.
    pub fn format(&self) -> wgpu::TextureFormat {
        self.format
    }

    /// Queues this frame's uniforms (they land before the next submission).
    pub fn prepare(&self, queue: &wgpu::Queue, uniforms: &ParticleUniforms) {
        queue.write_buffer(&self.uniforms, 0, bytemuck::bytes_of(uniforms));
    }

    /// Fills the pass's viewport with the scene's background ([`super::BACKGROUND_SRGB`]),
    /// one opaque triangle. The app clears its frame to egui's panel colour and draws
    /// the panels without a fill, so the only large fill is this flat one: on a
    /// software adapter egui's textured, blended panel fill is most of a frame's time
    /// (docs/app.md, "The desktop app").
    pub fn draw_background(&self, pass: &mut wgpu::RenderPass<'_>) {
        pass.set_bind_group(0, &self.bind_group, &[]);
        pass.set_pipeline(&self.background_pipeline);
        pass.draw(0..3, 0..1);
    }

    /// Records the walls, then the fluid on top, into `pass` (whose viewport the
    /// caller sets to the area the view was computed for).
    pub fn draw(&self, pass: &mut wgpu::RenderPass<'_>, fluid: Option<FluidInstances<'_>>, walls: Option<WallInstances<'_>>) {
        pass.set_bind_group(0, &self.bind_group, &[]);
        if let Some(w) = walls.filter(|w| w.count > 0) {
            pass.set_pipeline(&self.wall_pipeline);
            pass.set_vertex_buffer(0, w.pos.slice(..));
            pass.draw(0..6, 0..w.count);
        }
        if let Some(f) = fluid.filter(|f| f.count > 0) {
            pass.set_pipeline(&self.fluid_pipeline);
            pass.set_vertex_buffer(0, f.pos.slice(..));
            pass.set_vertex_buffer(1, f.vel.slice(..));
            pass.set_vertex_buffer(2, f.rho.slice(..));
            pass.draw(0..6, 0..f.count);
        }
    }

    /// A whole pass into `target`: clear to the background, then the particles over
    /// the full target (`sphlab render` and the tests).
    pub fn render_to(
        &self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        target: &wgpu::TextureView,
        uniforms: &ParticleUniforms,
        fluid: Option<FluidInstances<'_>>,
        walls: Option<WallInstances<'_>>,
    ) {
        self.prepare(queue, uniforms);
        let mut encoder = device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("render.particles") });
        {
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("render.particles"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: target,
                    depth_slice: None,
                    resolve_target: None,
                    ops: wgpu::Operations { load: wgpu::LoadOp::Clear(super::clear_color(self.format)), store: wgpu::StoreOp::Store },
                })],
                depth_stencil_attachment: None,
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            self.draw(&mut pass, fluid, walls);
        }
        queue.submit([encoder.finish()]);
    }
}

/// Particle arrays uploaded from the host: what the CPU solver's state is drawn from
/// (each frame), and the wall positions of either solver (once). Grows on demand.
#[derive(Debug)]
pub struct HostParticles {
    pos: wgpu::Buffer,
    vel: wgpu::Buffer,
    rho: wgpu::Buffer,
    capacity: usize,
    count: usize,
}

fn vertex_buffer(device: &wgpu::Device, label: &str, bytes: u64) -> wgpu::Buffer {
    device.create_buffer(&wgpu::BufferDescriptor {
        label: Some(label),
        size: bytes.max(16).next_multiple_of(wgpu::COPY_BUFFER_ALIGNMENT),
        usage: wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    })
}

impl HostParticles {
    pub fn new(device: &wgpu::Device) -> Self {
        Self::with_capacity(device, 0)
    }

    fn with_capacity(device: &wgpu::Device, capacity: usize) -> Self {
        let n = capacity as u64;
        Self {
            pos: vertex_buffer(device, "render.host.pos", 8 * n),
            vel: vertex_buffer(device, "render.host.vel", 8 * n),
            rho: vertex_buffer(device, "render.host.rho", 4 * n),
            capacity,
            count: 0,
        }
    }

    /// Uploads the arrays (queued: they land before the next submission). `vel` and
    /// `rho` may be empty (walls): they are then not uploaded.
    ///
    /// # Panics
    /// If `vel` or `rho` is non-empty with a length other than `pos`'s.
    pub fn upload(&mut self, device: &wgpu::Device, queue: &wgpu::Queue, pos: &[Vec2], vel: &[Vec2], rho: &[f32]) {
        assert!(vel.is_empty() || vel.len() == pos.len(), "velocity and position arrays differ in length");
        assert!(rho.is_empty() || rho.len() == pos.len(), "density and position arrays differ in length");
        if pos.len() > self.capacity {
            *self = Self::with_capacity(device, pos.len().next_power_of_two());
        }
        self.count = pos.len();
        let write = |buffer: &wgpu::Buffer, bytes: &[u8]| {
            if bytes.is_empty() {
                return;
            }
            if bytes.len() as u64 % wgpu::COPY_BUFFER_ALIGNMENT == 0 {
                queue.write_buffer(buffer, 0, bytes);
            } else {
                let mut padded = bytes.to_vec();
                padded.resize((bytes.len() as u64).next_multiple_of(wgpu::COPY_BUFFER_ALIGNMENT) as usize, 0);
                queue.write_buffer(buffer, 0, &padded);
            }
        };
        write(&self.pos, bytemuck::cast_slice(pos));
        write(&self.vel, bytemuck::cast_slice(vel));
        write(&self.rho, bytemuck::cast_slice(rho));
    }

    pub fn len(&self) -> usize {
        self.count
    }

    pub fn is_empty(&self) -> bool {
        self.count == 0
    }

    /// The uploaded arrays as fluid particles.
    pub fn fluid(&self) -> FluidInstances<'_> {
        FluidInstances { pos: &self.pos, vel: &self.vel, rho: &self.rho, count: self.count as u32 }
    }

    /// The uploaded positions as wall particles.
    pub fn walls(&self) -> WallInstances<'_> {
        WallInstances { pos: &self.pos, count: self.count as u32 }
    }
}
