//! The desktop app: a winit 0.30 window, a wgpu 30 surface, egui for the
//! panel, and the particle render pass drawing the solver's buffers.
//!
//! One frame: the [`lab::Lab`] runs the steps the controller allows; egui builds the
//! panel from the lab's readouts and returns the panel's commands, which the lab
//! applies; then the particles (straight from the GPU solver's buffers, or uploaded
//! from the CPU solver) and the panel are drawn into the surface texture and
//! presented. A resize reconfigures the surface; a minimised window draws nothing; a
//! lost surface is recreated.

mod headless;
pub mod lab;
pub mod pinned;
pub mod script;

pub use headless::{render_scene, render_scene_on, RenderOptions, MAX_SIZE};

use crate::gpu::GpuContext;
use crate::render::particles::ParticleStyle;
use crate::render::{self, ColorField, ColorRange, HostParticles, OffscreenTarget, ParticleRenderer, ParticleUniforms, View};
use crate::stepper::{Backend, SolverKind, SolverRates};
use crate::ui::color_bar::color_bar_ui;
use crate::ui::plots::{pinned_probes_ui, probe_plots_ui};
use crate::ui::tools::{pointer_to_world, world_to_pointer, PointerTool};
use crate::ui::{Panel, RangeMode, Readouts, StepsPerFrame, UiCommand};
use anyhow::{anyhow, Context as _};
use glam::Vec2;
use lab::Lab;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::Instant;
use winit::application::ApplicationHandler;
use winit::event::WindowEvent;
use winit::event_loop::{ActiveEventLoop, ControlFlow, EventLoop};
use winit::window::{Window, WindowId};

/// What `sphlab` without a subcommand was asked for.
#[derive(Debug, Clone, Default)]
pub struct AppOptions {
    /// The scene to open: a built-in name or a path (default: the dam break).
    pub scene: Option<String>,
    /// Quit after this many frames.
    pub frames: Option<u64>,
    /// Save the last frame (panel included) as this PNG.
    pub screenshot: Option<PathBuf>,
    /// A fixed number of steps per frame instead of the frame budget.
    pub steps_per_frame: Option<u32>,
    /// A speed/accuracy preset of a built-in scene (`scene::presets`).
    pub preset: Option<String>,
    /// Which solver runs the steps (auto: the faster, measured on the scene).
    pub solver: Backend,
    /// Write what the session ran (solver, rates, frames, steps...) to this JSON file at exit.
    pub report: Option<PathBuf>,
    /// Timed panel and pointer actions to replay (`--script`, checked before the window opens).
    pub script: Option<script::Script>,
}

/// What `--report FILE.json` holds, written when the app exits.
#[derive(Debug, Clone, serde::Serialize)]
pub struct AppReport {
    /// "cpu" or "gpu": the solver running at exit.
    pub solver: SolverKind,
    pub solver_reason: String,
    /// The adapter the window draws with, "name (backend, type)"; null without one.
    pub adapter: Option<String>,
    /// Measured particle-steps/s of each solver on the scene (null: not measured).
    pub solver_rates: SolverRates,
    pub frames: u64,
    pub steps: u64,
    /// s
    pub sim_time: f64,
    /// Seconds from the window's start to exit.
    pub wall_secs: f64,
    pub fluid_particles: usize,
    pub paused: bool,
    /// Why the blow-up guard paused, when it did.
    pub pause_reason: Option<String>,
}

/// The scene the app opens without `--scene`.
pub const DEFAULT_SCENE: &str = "dam-break";

/// Opens the window and runs until it is closed (or `--frames` frames are drawn).
pub fn run(options: AppOptions) -> anyhow::Result<()> {
    let event_loop = EventLoop::new().map_err(|e| {
        anyhow!("cannot open a window: {e} (no display? the headless commands still work: `sphlab run SCENE`, `sphlab render SCENE`)")
    })?;
    event_loop.set_control_flow(ControlFlow::Poll);
    let mut app = App { options, state: None, error: None };
    event_loop.run_app(&mut app).context("the window's event loop failed")?;
    if let (Some(path), Some(state)) = (&app.options.report, &app.state) {
        let json = serde_json::to_vec_pretty(&state.report()).expect("the report serialises");
        std::fs::write(path, json).with_context(|| format!("writing the report {}", path.display()))?;
    }
    match app.error {
        Some(e) => Err(e),
        None => Ok(()),
    }
}

struct App {
    options: AppOptions,
    state: Option<WindowState>,
    /// The error that closed the app.
    error: Option<anyhow::Error>,
}

impl ApplicationHandler for App {
    fn resumed(&mut self, event_loop: &ActiveEventLoop) {
        if self.state.is_some() {
            return;
        }
        match WindowState::new(event_loop, &self.options) {
            Ok(s) => self.state = Some(s),
            Err(e) => {
                self.error = Some(e);
                event_loop.exit();
            }
        }
    }

    fn window_event(&mut self, event_loop: &ActiveEventLoop, _id: WindowId, event: WindowEvent) {
        let Some(state) = self.state.as_mut() else { return };
        let response = state.egui_state.on_window_event(&state.window, &event);
        match event {
            WindowEvent::CloseRequested => {
                if let (Some(path), None) = (self.options.screenshot.clone(), self.options.frames) {
                    // The last frame is the one on screen now: draw it once more, offscreen.
                    state.lab.paused = true;
                    if let Err(e) = state.frame(false, Some(path)) {
                        self.error = Some(e);
                    }
                }
                event_loop.exit();
            }
            WindowEvent::Resized(size) => state.resize(size.width, size.height),
            WindowEvent::Occluded(occluded) => state.occluded = occluded,
            WindowEvent::RedrawRequested => {
                if let Err(e) = state.check_device(event_loop) {
                    self.error = Some(e);
                    event_loop.exit();
                    return;
                }
                // A script's actions fire at the frame boundary, before the frame's steps.
                let quit = state.fire_script();
                let last_frame = quit || self.options.frames.is_some_and(|n| state.frames + 1 >= n);
                // `--screenshot` on the last frame; else one asked for (F12, the panel, a script).
                let screenshot = last_frame.then(|| self.options.screenshot.clone()).flatten().or_else(|| state.screenshot_request.take());
                if let Err(e) = state.frame(true, screenshot) {
                    self.error = Some(e);
                    event_loop.exit();
                    return;
                }
                if quit || self.options.frames.is_some_and(|n| state.frames >= n) {
                    event_loop.exit();
                }
            }
            _ => {}
        }
        if response.repaint {
            state.window.request_redraw();
        }
    }

    fn about_to_wait(&mut self, event_loop: &ActiveEventLoop) {
        if let Some(state) = self.state.as_ref() {
            if state.drawable() {
                event_loop.set_control_flow(ControlFlow::Poll);
                state.window.request_redraw();
            } else {
                // Minimised: nothing to draw and nothing runs until it comes back.
                event_loop.set_control_flow(ControlFlow::Wait);
            }
        }
    }
}

/// Everything that lives as long as the window.
struct WindowState {
    window: Arc<Window>,
    instance: wgpu::Instance,
    surface: wgpu::Surface<'static>,
    config: wgpu::SurfaceConfiguration,
    device: wgpu::Device,
    queue: wgpu::Queue,
    adapter_text: String,
    particles: ParticleRenderer,
    egui_ctx: egui::Context,
    egui_state: egui_winit::State,
    egui_renderer: egui_wgpu::Renderer,
    host_fluid: HostParticles,
    host_walls: HostParticles,
    /// The walls uploaded: `Lab::walls_key` then.
    walls_generation: (u64, u64),
    lab: Lab,
    panel: Panel,
    view: View,
    /// The area the particles are drawn in: physical pixels (min x, min y, width, height).
    viewport_px: [f32; 4],
    frames: u64,
    /// When the window opened (the report's wall time).
    started: Instant,
    last_frame: Instant,
    frame_millis: f32,
    occluded: bool,
    /// The surface said suboptimal: configure it after this frame is presented.
    reconfigure: bool,
    screenshot_request: Option<PathBuf>,
    /// Validation errors wgpu reported outside an error scope (shown, not a crash).
    gpu_errors: Arc<Mutex<Option<String>>>,
    /// Set by the device-lost callback: the next frame makes a new device.
    device_lost: Arc<Mutex<Option<String>>>,
    /// The frame at which to destroy the device (`SPHLAB_TEST_LOSE_DEVICE_AT_FRAME`), to
    /// test the recovery.
    lose_device_at: Option<u64>,
    /// `--script`'s actions not yet fired.
    script: Option<script::ScriptRunner>,
    /// A script's `quit` fired: the last frame is drawn without stepping.
    quitting: bool,
}

/// The GPU objects of a window: made at start, and again after a lost device.
struct Gpu {
    instance: wgpu::Instance,
    surface: wgpu::Surface<'static>,
    adapter_info: wgpu::AdapterInfo,
    /// The adapter runs compute shaders (the GPU solver can run).
    computes: bool,
    device: wgpu::Device,
    queue: wgpu::Queue,
    config: wgpu::SurfaceConfiguration,
    gpu_errors: Arc<Mutex<Option<String>>>,
    device_lost: Arc<Mutex<Option<String>>>,
}

impl Gpu {
    fn new(event_loop: &ActiveEventLoop, window: &Arc<Window>) -> anyhow::Result<Self> {
        let instance =
            wgpu::Instance::new(wgpu::InstanceDescriptor::new_with_display_handle_from_env(Box::new(event_loop.owned_display_handle())));
        let surface = instance.create_surface(window.clone()).context("creating a drawing surface for the window")?;
        let adapter = pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
            power_preference: wgpu::PowerPreference::HighPerformance,
            force_fallback_adapter: false,
            compatible_surface: Some(&surface),
            ..Default::default()
        }))
        .map_err(|e| anyhow!("no graphics adapter can draw to this window ({e}); the headless commands still work: `sphlab run SCENE`"))?;
        let adapter_info = adapter.get_info();
        let computes = adapter.get_downlevel_capabilities().flags.contains(wgpu::DownlevelFlags::COMPUTE_SHADERS);
        // The solver's limits (large storage buffers) where the adapter has compute; a
        // drawing-only device otherwise.
        let limits = if computes {
            GpuContext::limits_for(&adapter)
        } else {
            wgpu::Limits::downlevel_webgl2_defaults().using_resolution(adapter.limits())
        };
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("sphlab.device"),
            required_limits: limits,
            ..Default::default()
        }))
        .context("the adapter refused a device")?;
        let gpu_errors = Arc::new(Mutex::new(None));
        {
            let errors = gpu_errors.clone();
            device.on_uncaptured_error(Arc::new(move |e: wgpu::Error| {
                eprintln!("wgpu error: {e}");
                if let Ok(mut slot) = errors.lock() {
                    *slot = Some(e.to_string());
                }
            }));
        }
        let device_lost = Arc::new(Mutex::new(None));
        {
            let lost = device_lost.clone();
            device.set_device_lost_callback(move |reason, message| {
                eprintln!("the GPU device was lost ({reason:?}): {message}");
                if let Ok(mut slot) = lost.lock() {
                    *slot = Some(format!("{reason:?}: {message}"));
                }
            });
        }
        let caps = surface.get_capabilities(&adapter);
        let format = pick_format(&caps).ok_or_else(|| anyhow!("the window's surface offers no texture format"))?;
        let size = window.inner_size();
        let config = wgpu::SurfaceConfiguration {
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT,
            format,
            width: size.width.max(1),
            height: size.height.max(1),
            present_mode: wgpu::PresentMode::AutoVsync,
            desired_maximum_frame_latency: 2,
            alpha_mode: caps.alpha_modes.first().copied().unwrap_or(wgpu::CompositeAlphaMode::Auto),
            view_formats: vec![],
            color_space: wgpu::SurfaceColorSpace::Auto,
        };
        surface.configure(&device, &config);

        Ok(Self { instance, surface, adapter_info, computes, device, queue, config, gpu_errors, device_lost })
    }
}

/// The surface format: an sRGB one where offered (the shaders write linear values).
fn pick_format(caps: &wgpu::SurfaceCapabilities) -> Option<wgpu::TextureFormat> {
    let readable = caps.formats.iter().copied().filter(|f| render::is_readable_format(*f));
    readable.clone().find(|f| f.is_srgb()).or_else(|| readable.clone().next()).or_else(|| caps.formats.first().copied())
}

impl WindowState {
    fn new(event_loop: &ActiveEventLoop, options: &AppOptions) -> anyhow::Result<Self> {
        let attributes = Window::default_attributes()
            .with_title("sphlab: a 2D SPH fluid lab")
            .with_inner_size(winit::dpi::LogicalSize::new(1480.0, 860.0));
        let window = Arc::new(event_loop.create_window(attributes).context("creating the window")?);
        let Gpu { instance, surface, adapter_info, computes, device, queue, config, gpu_errors, device_lost } =
            Gpu::new(event_loop, &window)?;
        let format = config.format;
        let size = window.inner_size();
        let ctx = computes.then(|| GpuContext::from_device(device.clone(), queue.clone(), adapter_info.clone()));
        let source = options.scene.clone().unwrap_or_else(|| DEFAULT_SCENE.to_string());
        let mut lab = match options.preset.as_deref() {
            None => Lab::new(&source, ctx, options.solver)?,
            Some(name) => {
                let preset = crate::scene::presets::preset(&source, name)?;
                let sets = crate::scene::presets::with_preset(&source, Some(name), &[])?;
                let mut lab = Lab::with_scene(&source, crate::scene::load(&source, &sets)?, ctx, options.solver)?;
                lab.message = Some(format!("preset {name}: {}; measured {}", preset.cost, preset.error));
                lab
            }
        };
        if let Some(n) = options.steps_per_frame {
            lab.apply(UiCommand::SetStepsPerFrame(StepsPerFrame::Fixed(n)));
        }
        let mut choices: Vec<String> = crate::scene::BUILTIN_SCENES.iter().map(|(n, _)| n.to_string()).collect();
        if !choices.contains(&source) {
            choices.push(source.clone());
        }
        let mut panel = Panel::new(choices, source, lab.scene(), lab.params());
        panel.steps_per_frame = lab.controller.mode;
        panel.preset_choice = options.preset.clone().unwrap_or_default();
        let view = scene_view(&lab);

        let egui_ctx = egui::Context::default();
        crate::ui::install_fonts(&egui_ctx);
        let max_texture_side = device.limits().max_texture_dimension_2d as usize;
        let egui_state = egui_winit::State::new(
            egui_ctx.clone(),
            egui::ViewportId::ROOT,
            &window,
            Some(window.scale_factor() as f32),
            window.theme(),
            Some(max_texture_side),
        );
        let egui_renderer = egui_wgpu::Renderer::new(&device, format, egui_wgpu::RendererOptions::default());
        let particles = ParticleRenderer::new(&device, format);
        let adapter_text = format!("{} ({:?}, {:?})", adapter_info.name, adapter_info.backend, adapter_info.device_type);
        Ok(Self {
            host_fluid: HostParticles::new(&device),
            host_walls: HostParticles::new(&device),
            walls_generation: (u64::MAX, 0),
            window,
            instance,
            surface,
            config,
            device,
            queue,
            adapter_text,
            particles,
            egui_ctx,
            egui_state,
            egui_renderer,
            lab,
            panel,
            view,
            viewport_px: [0.0, 0.0, size.width as f32, size.height as f32],
            frames: 0,
            started: Instant::now(),
            last_frame: Instant::now(),
            frame_millis: 0.0,
            occluded: false,
            reconfigure: false,
            screenshot_request: None,
            gpu_errors,
            device_lost,
            lose_device_at: std::env::var("SPHLAB_TEST_LOSE_DEVICE_AT_FRAME").ok().and_then(|v| v.parse().ok()),
            script: options.script.clone().map(script::ScriptRunner::new),
            quitting: false,
        })
    }

    /// After a lost device: a new instance, surface, device and renderers; the lab
    /// carries on from its last good state on the new device (or on the CPU).
    fn recover_device(&mut self, event_loop: &ActiveEventLoop, why: String) -> anyhow::Result<()> {
        let gpu = Gpu::new(event_loop, &self.window).context("making a new GPU device after the old one was lost")?;
        let format = gpu.config.format;
        self.particles = ParticleRenderer::new(&gpu.device, format);
        self.egui_renderer = egui_wgpu::Renderer::new(&gpu.device, format, egui_wgpu::RendererOptions::default());
        // A new egui context, so it sends its textures (the fonts) to the new renderer.
        self.egui_ctx = egui::Context::default();
        crate::ui::install_fonts(&self.egui_ctx);
        self.egui_state = egui_winit::State::new(
            self.egui_ctx.clone(),
            egui::ViewportId::ROOT,
            &self.window,
            Some(self.window.scale_factor() as f32),
            self.window.theme(),
            Some(gpu.device.limits().max_texture_dimension_2d as usize),
        );
        self.host_fluid = HostParticles::new(&gpu.device);
        self.host_walls = HostParticles::new(&gpu.device);
        self.walls_generation = (u64::MAX, 0);
        let ctx = gpu.computes.then(|| GpuContext::from_device(gpu.device.clone(), gpu.queue.clone(), gpu.adapter_info.clone()));
        self.adapter_text = format!("{} ({:?}, {:?})", gpu.adapter_info.name, gpu.adapter_info.backend, gpu.adapter_info.device_type);
        self.instance = gpu.instance;
        self.surface = gpu.surface;
        self.config = gpu.config;
        self.device = gpu.device;
        self.queue = gpu.queue;
        self.gpu_errors = gpu.gpu_errors;
        self.device_lost = gpu.device_lost;
        self.lab.replace_gpu(ctx, format!("the GPU device was lost ({why}); a new one carries on from the last good state"))?;
        println!("recovered from a lost GPU device ({why})");
        Ok(())
    }

    /// Recovers from a lost device, and loses one when the test hook asks.
    fn check_device(&mut self, event_loop: &ActiveEventLoop) -> anyhow::Result<()> {
        if self.lose_device_at == Some(self.frames) {
            self.lose_device_at = None;
            self.device.destroy();
            // The callback runs on a poll.
            let _ = self.device.poll(wgpu::PollType::Poll);
        }
        let lost = self.device_lost.lock().ok().and_then(|mut slot| slot.take());
        match lost {
            Some(why) => self.recover_device(event_loop, why),
            None => Ok(()),
        }
    }

    fn drawable(&self) -> bool {
        self.config.width > 0 && self.config.height > 0 && !self.occluded && self.window.is_minimized() != Some(true)
    }

    fn resize(&mut self, width: u32, height: u32) {
        if width == 0 || height == 0 {
            // Minimised (Windows reports 0 x 0): keep the old configuration until it returns.
            return;
        }
        self.config.width = width;
        self.config.height = height;
        self.surface.configure(&self.device, &self.config);
    }

    /// What `--report` writes.
    fn report(&self) -> AppReport {
        let lab = &self.lab;
        let choice = lab.solver_choice();
        AppReport {
            solver: choice.kind,
            solver_reason: choice.reason.clone(),
            adapter: Some(self.adapter_text.clone()),
            solver_rates: choice.rates,
            frames: self.frames,
            steps: lab.steps(),
            sim_time: lab.time_secs(),
            wall_secs: self.started.elapsed().as_secs_f64(),
            fluid_particles: lab.num_fluid(),
            paused: lab.paused,
            pause_reason: lab.blow_up.clone(),
        }
    }

    /// The readouts the panel shows.
    fn readouts(&mut self) -> Readouts {
        let lab = &mut self.lab;
        let n = lab.num_fluid();
        let range = color_range(lab, &self.panel);
        let gpu_error = self.gpu_errors.lock().ok().and_then(|e| e.clone());
        Readouts {
            scene_name: lab.source().to_string(),
            case: lab.scene().case,
            description: lab.scene().description.clone(),
            backend: if lab.on_gpu() { "GPU".into() } else { "CPU".into() },
            backend_note: Some(lab.solver_choice().reason.clone()).filter(|r| !r.is_empty()),
            solver_requested: lab.requested_solver(),
            solver_rates: lab.solver_choice().rates,
            expected_at_dx: Some(lab.expected_at_dx(self.panel.on_reset.dx)),
            adapter: self.adapter_text.clone(),
            particles: n,
            wall_particles: lab.wall_positions().len(),
            sim_time_secs: lab.time_secs(),
            steps: lab.steps(),
            steps_per_sec: lab.steps_per_sec(),
            particle_steps_per_sec: lab.steps_per_sec() * n as f64,
            frame_millis: self.frame_millis,
            steps_last_frame: lab.steps_last_frame(),
            time_step: lab.time_step(),
            max_density_error: lab.max_density_error(),
            paused: lab.paused,
            blow_up: lab.blow_up.clone(),
            message: gpu_error.map(|e| format!("GPU error: {e}")).or_else(|| lab.message.clone()),
            color_range: range,
            running_reset: Some(lab.reset_settings()),
            eos: Some(lab.params().eos),
            particles_at_dx: Some(lab.particles_at_dx()),
        }
    }

    /// One frame: steps, panel, commands, drawing. With `to_surface` it is presented;
    /// with `screenshot` the same frame is also drawn offscreen and saved as PNG.
    fn frame(&mut self, to_surface: bool, screenshot: Option<PathBuf>) -> anyhow::Result<()> {
        if to_surface && !self.drawable() {
            return Ok(());
        }
        self.advance_frame();

        // The panel, from this frame's readouts.
        let (full_output, panel_fill) = self.panels_ui();

        // The panel's commands.
        for command in self.panel.take_commands() {
            self.apply(command);
        }

        self.prepare_particles();
        let offscreen = self.draw_frame(full_output, panel_fill, to_surface, screenshot.is_some())?;
        self.frames += 1;
        if let (Some(path), Some(target)) = (screenshot, offscreen) {
            let rgba = target.read_rgba(&self.device, &self.queue)?;
            render::save_png(&path, target.width, target.height, &rgba)?;
            println!("wrote {}", path.display());
            self.lab.message = Some(format!("screenshot saved: {}", path.display()));
        }
        Ok(())
    }

    /// The frame's clock and, unless quitting, the lab's steps and the view following them.
    fn advance_frame(&mut self) {
        let now = Instant::now();
        self.frame_millis = 0.9 * self.frame_millis + 0.1 * (now - self.last_frame).as_secs_f32() * 1e3;
        self.last_frame = now;
        if !self.quitting {
            self.lab.frame();
            // The drop flows out of the view it starts in: widen it while untouched.
            let has_tank = self.lab.scene().tank.is_some();
            self.view.follow(self.lab.params(), self.lab.fluid_positions(), has_tank);
        }
    }

    /// Runs the panels and scene area in egui, keeping the scene area as the viewport; returns the output and panel colour.
    fn panels_ui(&mut self) -> (egui::FullOutput, egui::Color32) {
        let readouts = self.readouts();
        let raw_input = self.egui_state.take_egui_input(&self.window);
        let mut central_rect = egui::Rect::NOTHING;
        let range = readouts.color_range;
        // The side panels' fill is the frame's clear colour instead of an egui shape:
        // on a software adapter (lavapipe) egui's textured, blended fill of the panels
        // costs more than everything else drawn (docs/app.md, "The desktop app").
        let style = self.egui_ctx.global_style();
        let panel_fill = style.visuals.panel_fill;
        let side_frame = egui::Frame::side_top_panel(&style).fill(egui::Color32::TRANSPARENT);
        let mut full_output = {
            let (panel, lab, view) = (&mut self.panel, &self.lab, &mut self.view);
            let viewport_px = self.viewport_px;
            self.egui_ctx.run_ui(raw_input, |ui| {
                egui::Panel::left("controls").frame(side_frame).resizable(true).default_size(340.0).show(ui, |ui| panel.ui(ui, &readouts));
                egui::Panel::right("plots").frame(side_frame).resizable(true).default_size(400.0).show(ui, |ui| {
                    egui::ScrollArea::vertical().show(ui, |ui| plots_ui(ui, lab, panel));
                });
                egui::CentralPanel::no_frame().show(ui, |ui| {
                    central_rect = ui.max_rect();
                    scene_area_ui(ui, panel, lab, view, viewport_px, range);
                });
            })
        };
        self.egui_state.handle_platform_output(&self.window, std::mem::take(&mut full_output.platform_output));
        let ppp = full_output.pixels_per_point;
        if central_rect.is_positive() {
            self.viewport_px =
                [central_rect.min.x * ppp, central_rect.min.y * ppp, central_rect.width() * ppp, central_rect.height() * ppp];
        }
        (full_output, panel_fill)
    }

    /// Uploads the host's particles (walls when changed, the CPU solver's fluid) and the particle pass's uniforms.
    fn prepare_particles(&mut self) {
        if self.walls_generation != self.lab.walls_key() {
            self.host_walls.upload(&self.device, &self.queue, self.lab.wall_positions(), &[], &[]);
            self.walls_generation = self.lab.walls_key();
        }
        if let Some((pos, vel, rho)) = self.lab.host_fluid() {
            // The CPU solver's state: uploaded every frame (the GPU solver's never is).
            self.host_fluid.upload(&self.device, &self.queue, pos, vel, rho);
        }
        let (fluid_radius, wall_radius) = self.lab.particle_radii();
        let style = ParticleStyle {
            field: self.panel.display.field,
            range: color_range(&mut self.lab, &self.panel).unwrap_or(ColorRange { min: 0.0, max: 1.0 }),
            eos: self.lab.params().eos,
            fluid_radius,
            wall_radius,
        };
        let [_, _, vw, vh] = self.viewport_px;
        let uniforms = ParticleUniforms::new(&style, &self.view, [vw.max(1.0), vh.max(1.0)], self.config.format);
        self.particles.prepare(&self.queue, &uniforms);
    }

    /// Draws particles and panel into the surface (presented) and/or a new offscreen target, returned.
    fn draw_frame(
        &mut self,
        full_output: egui::FullOutput,
        panel_fill: egui::Color32,
        to_surface: bool,
        with_offscreen: bool,
    ) -> anyhow::Result<Option<OffscreenTarget>> {
        let ppp = full_output.pixels_per_point;
        let screen = egui_wgpu::ScreenDescriptor { size_in_pixels: [self.config.width, self.config.height], pixels_per_point: ppp };
        let primitives = self.egui_ctx.tessellate(full_output.shapes, ppp);
        for (id, deltas) in &full_output.textures_delta.set {
            for delta in deltas {
                self.egui_renderer.update_texture(&self.device, &self.queue, *id, delta);
            }
        }
        let mut encoder = self.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("app.frame") });
        let extra = self.egui_renderer.update_buffers(&self.device, &self.queue, &mut encoder, &primitives, &screen);

        let surface_texture = if to_surface { self.acquire() } else { None };
        let offscreen = with_offscreen
            .then(|| OffscreenTarget::new(&self.device, self.config.width, self.config.height, self.config.format))
            .transpose()?;
        let mut targets: Vec<&wgpu::TextureView> = Vec::new();
        let surface_view = surface_texture.as_ref().map(|t| t.texture.create_view(&wgpu::TextureViewDescriptor::default()));
        targets.extend(surface_view.as_ref());
        targets.extend(offscreen.as_ref().map(|o| &o.view));
        self.encode_passes(&mut encoder, targets, panel_fill, &primitives, &screen);
        self.queue.submit(extra.into_iter().chain([encoder.finish()]));
        if let Some(t) = surface_texture {
            self.window.pre_present_notify();
            self.queue.present(t);
        }
        if std::mem::take(&mut self.reconfigure) {
            self.surface.configure(&self.device, &self.config);
        }
        for id in &full_output.textures_delta.free {
            self.egui_renderer.free_texture(id);
        }
        Ok(offscreen)
    }

    /// One render pass per target: cleared to the panel colour, the particles in the viewport, egui over them.
    fn encode_passes(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        targets: Vec<&wgpu::TextureView>,
        panel_fill: egui::Color32,
        primitives: &[egui::ClippedPrimitive],
        screen: &egui_wgpu::ScreenDescriptor,
    ) {
        let [vx, vy, vw, vh] = self.viewport_px;
        let fluid = self.lab.gpu_fluid().or_else(|| self.lab.host_fluid().map(|_| self.host_fluid.fluid()));
        let walls = (!self.host_walls.is_empty()).then(|| self.host_walls.walls());
        // egui's panel colour (sRGB-encoded, opaque), under the transparent panels.
        let [r, g, b, _] = panel_fill.to_srgba_unmultiplied();
        let clear = render::color_for_target([r, g, b].map(|c| c as f32 / 255.0), self.config.format);
        for target in targets {
            let mut pass = encoder
                .begin_render_pass(&wgpu::RenderPassDescriptor {
                    label: Some("app.frame"),
                    color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                        view: target,
                        depth_slice: None,
                        resolve_target: None,
                        ops: wgpu::Operations { load: wgpu::LoadOp::Clear(clear), store: wgpu::StoreOp::Store },
                    })],
                    depth_stencil_attachment: None,
                    timestamp_writes: None,
                    occlusion_query_set: None,
                    multiview_mask: None,
                })
                .forget_lifetime();
            if vw >= 1.0 && vh >= 1.0 {
                pass.set_viewport(vx, vy, vw, vh, 0.0, 1.0);
                self.particles.draw_background(&mut pass);
                self.particles.draw(&mut pass, fluid, walls);
            }
            self.egui_renderer.render(&mut pass, primitives, screen);
        }
    }

    /// Fires the script's actions due now; true when one asks to quit.
    fn fire_script(&mut self) -> bool {
        let Some(mut runner) = self.script.take() else { return false };
        let quit = runner.fire(self);
        self.quitting |= quit;
        if !runner.finished() {
            self.script = Some(runner);
        }
        // The panel shows what the script set.
        self.panel.show_running(self.lab.live_settings(), self.lab.controller.mode, self.lab.guard_bound());
        quit
    }

    /// Applies one command of the panel, the pointer or a script.
    fn apply(&mut self, command: UiCommand) {
        match command {
            UiCommand::Screenshot(path) => self.screenshot_request = Some(path.unwrap_or_else(|| screenshot_path(self.lab.source()))),
            UiCommand::FitView => self.view.reset(),
            command => {
                if self.lab.apply(command) {
                    self.panel.show_scene(self.lab.source(), self.lab.scene(), self.lab.params());
                    self.view = scene_view(&self.lab);
                }
            }
        }
    }

    /// The surface's next texture; None (the frame is skipped) when it cannot be had
    /// now. An outdated surface is reconfigured and a lost one recreated.
    fn acquire(&mut self) -> Option<wgpu::SurfaceTexture> {
        match self.surface.get_current_texture() {
            wgpu::CurrentSurfaceTexture::Success(t) => Some(t),
            wgpu::CurrentSurfaceTexture::Suboptimal(t) => {
                // Draw this one; configure for the next, once it is presented.
                self.reconfigure = true;
                Some(t)
            }
            wgpu::CurrentSurfaceTexture::Timeout | wgpu::CurrentSurfaceTexture::Occluded => None,
            wgpu::CurrentSurfaceTexture::Outdated => {
                let size = self.window.inner_size();
                self.resize(size.width, size.height);
                None
            }
            wgpu::CurrentSurfaceTexture::Lost => {
                match self.instance.create_surface(self.window.clone()) {
                    Ok(surface) => {
                        self.surface = surface;
                        self.surface.configure(&self.device, &self.config);
                    }
                    Err(e) => eprintln!("the window's surface was lost and could not be recreated: {e}"),
                }
                None
            }
            wgpu::CurrentSurfaceTexture::Validation => None,
        }
    }
}

/// The colour range in use: the locked one, or the auto range of the latest data.
fn color_range(lab: &mut Lab, panel: &Panel) -> Option<ColorRange> {
    match panel.display.range {
        RangeMode::Locked(r) => Some(r),
        RangeMode::Auto => lab.auto_color_range(panel.display.field),
    }
}

/// The view that fits the lab's scene.
fn scene_view(lab: &Lab) -> View {
    View::for_scene(lab.params(), lab.fluid_positions(), lab.wall_positions(), lab.scene().tank.is_some())
}

/// The plots panel: the pinned probes (or how to pin one), then the plots against the reference.
fn plots_ui(ui: &mut egui::Ui, lab: &Lab, panel: &mut Panel) {
    if !lab.pinned.is_empty() {
        pinned_probes_ui(ui, &lab.pinned, panel);
        ui.separator();
    } else if panel.tool == PointerTool::Probe {
        ui.label("Click in the scene to pin a probe: its pressure, density and speed are plotted here.");
        ui.separator();
    }
    ui.heading("Against the reference");
    probe_plots_ui(ui, &lab.history);
}

/// `sphlab-SCENE-SECONDS.png` in the current folder (F12 and the panel's button).
fn screenshot_path(scene: &str) -> PathBuf {
    let stem = std::path::Path::new(scene).file_stem().map_or_else(|| scene.to_string(), |s| s.to_string_lossy().into_owned());
    let secs = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_secs());
    PathBuf::from(format!("sphlab-{stem}-{secs}.png"))
}

/// The scene area: mouse pan and zoom, keyboard shortcuts, the drop's exact ellipse
/// and the colour bar over the particles (drawn beneath by the render pass).
fn scene_area_ui(ui: &mut egui::Ui, panel: &mut Panel, lab: &Lab, view: &mut View, viewport_px: [f32; 4], range: Option<ColorRange>) {
    let rect = ui.max_rect();
    let response = ui.allocate_rect(rect, egui::Sense::click_and_drag());
    let size_px = [viewport_px[2].max(1.0), viewport_px[3].max(1.0)];
    pan_and_zoom_ui(ui, &response, rect, panel.tool, view, size_px);
    pointer_tool_ui(ui, &response, panel, lab, view, size_px);
    shortcuts_ui(ui, panel, lab);
    if panel.display.exact_overlay {
        exact_ellipse_ui(ui, rect, lab, view, size_px);
    }
    scene_overlays_ui(ui, rect, panel, lab, range);
}

/// The scene area's view controls: drag to pan, scroll or pinch to zoom about the pointer, double-click to refit.
fn pan_and_zoom_ui(ui: &egui::Ui, response: &egui::Response, rect: egui::Rect, tool: PointerTool, view: &mut View, size_px: [f32; 2]) {
    let ppp = ui.ctx().pixels_per_point();
    // A held tool acts with the primary button: then the middle button pans.
    if response.dragged() && (!tool.holds() || response.dragged_by(egui::PointerButton::Middle)) {
        let d = response.drag_delta() * ppp;
        view.pan_by_pixels(Vec2::new(d.x, d.y), size_px);
    }
    if let Some(hover) = response.hover_pos() {
        let scroll = ui.input(|i| i.smooth_scroll_delta.y);
        let zoom = ui.input(|i| i.zoom_delta());
        let factor = (scroll * 0.0025).exp() * zoom;
        if factor != 1.0 {
            let cursor = (hover - rect.min) * ppp;
            view.zoom_about(Vec2::new(cursor.x, cursor.y), factor, size_px);
        }
    }
    if response.double_clicked() {
        view.reset();
    }
}

/// The keyboard shortcuts (pause, step, reset, fit, the tools; not while typing) and F12's screenshot.
fn shortcuts_ui(ui: &egui::Ui, panel: &mut Panel, lab: &Lab) {
    if !ui.ctx().egui_wants_keyboard_input() {
        let pressed = |key| ui.input(|i| i.key_pressed(key));
        if pressed(egui::Key::Space) {
            panel.send(UiCommand::SetPaused(!lab.paused));
        }
        if pressed(egui::Key::S) {
            panel.send(UiCommand::Step);
        }
        if pressed(egui::Key::R) {
            panel.request_reset();
        }
        if pressed(egui::Key::F) {
            panel.send(UiCommand::FitView);
        }
        for tool in PointerTool::ALL {
            if pressed(tool.key()) {
                panel.tool = tool;
            }
        }
        if pressed(egui::Key::Escape) {
            panel.tool = PointerTool::View;
        }
    }
    if ui.input(|i| i.key_pressed(egui::Key::F12)) {
        panel.send(UiCommand::Screenshot(None));
    }
}

/// The exact drop's ellipse, outlined and labelled over the particles (when the lab has one).
fn exact_ellipse_ui(ui: &egui::Ui, rect: egui::Rect, lab: &Lab, view: &View, size_px: [f32; 2]) {
    let ppp = ui.ctx().pixels_per_point();
    let to_points = |world: Vec2| {
        let s = view.world_to_screen(world, size_px);
        rect.min + egui::vec2(s.x, s.y) / ppp
    };
    if let Some((a, b, centre)) = lab.exact_ellipse() {
        let points: Vec<egui::Pos2> = (0..=96)
            .map(|i| {
                let th = i as f32 / 96.0 * std::f32::consts::TAU;
                to_points(centre + Vec2::new(a * th.cos(), b * th.sin()))
            })
            .collect();
        ui.painter_at(rect).add(egui::Shape::line(points, egui::Stroke::new(1.5, egui::Color32::WHITE)));
        ui.painter_at(rect).text(
            to_points(centre + Vec2::new(0.0, b)) + egui::vec2(6.0, -6.0),
            egui::Align2::LEFT_BOTTOM,
            "exact ellipse",
            egui::FontId::proportional(12.0),
            egui::Color32::WHITE,
        );
    }
}

/// The colour bar, the paused banner and the sim time over the scene area, laid out not to cover each other.
fn scene_overlays_ui(ui: &egui::Ui, rect: egui::Rect, panel: &Panel, lab: &Lab, range: Option<ColorRange>) {
    let status = match (&lab.blow_up, lab.paused) {
        (Some(_), _) => Some(("paused by the blow-up guard: the panel says why and what to try", ui.visuals().error_fg_color)),
        (None, true) => Some(("paused", ui.visuals().warn_fg_color)),
        _ => None,
    };
    let banner_font = egui::FontId::proportional(16.0);
    let banner_width =
        status.map_or(0.0, |(text, color)| ui.painter().layout_no_wrap(text.to_string(), banner_font.clone(), color).size().x);
    // Placed so that none covers another at any window size (src/ui/overlay.rs).
    let layout = crate::ui::overlay::layout(rect, banner_width);
    if let Some(range) = range {
        let locked = matches!(panel.display.range, RangeMode::Locked(_));
        let field: ColorField = panel.display.field;
        egui::Area::new(egui::Id::unique("sphlab.color_bar"))
            .fixed_pos(layout.color_bar.left_top())
            .pivot(egui::Align2::LEFT_TOP)
            .interactable(false)
            .show(ui.ctx(), |ui| {
                egui::Frame::popup(ui.style()).show(ui, |ui| {
                    ui.set_width(300.0);
                    color_bar_ui(ui, field, range, locked);
                })
            });
    }
    if let (Some((text, color)), Some(at)) = (status, layout.banner) {
        egui::Area::new(egui::Id::unique("sphlab.pause_banner"))
            .fixed_pos(at.left_top())
            .pivot(egui::Align2::LEFT_TOP)
            .interactable(false)
            .show(ui.ctx(), |ui| {
                egui::Frame::popup(ui.style()).show(ui, |ui| {
                    ui.set_max_width(at.width() - 2.0 * crate::ui::overlay::MARGIN);
                    ui.label(egui::RichText::new(text).font(banner_font).color(color));
                })
            });
    }
    ui.painter_at(rect).text(
        layout.time.right_top(),
        egui::Align2::RIGHT_TOP,
        format!("t = {:.4} s", lab.time_secs()),
        egui::FontId::monospace(14.0),
        ui.visuals().text_color(),
    );
}

/// The pointer tool in the scene area: a click (or right-click) sends what the tool
/// sends at the world point under the pointer; the pinned probes' markers; with the
/// probe tool, the world point under the pointer.
fn pointer_tool_ui(ui: &mut egui::Ui, response: &egui::Response, panel: &mut Panel, lab: &Lab, view: &View, size_px: [f32; 2]) {
    let rect = response.rect;
    let ppp = ui.ctx().pixels_per_point();
    let to_world = |p: egui::Pos2| pointer_to_world(view, rect.min, p, ppp, size_px);
    // Markers are picked within 8 points of the pointer.
    let pick_radius = 8.0 * ppp / view.pixels_per_metre(size_px);
    if let Some(pos) = response.interact_pointer_pos() {
        if response.clicked() {
            if let Some(command) = panel.tool.click(to_world(pos)) {
                panel.send(command);
            }
        } else if response.secondary_clicked() {
            if let Some(command) = panel.tool.secondary_click(lab.pinned.nearest(to_world(pos), pick_radius)) {
                panel.send(command);
            }
        }
    }
    held_tool_ui(ui, response, panel, &to_world);
    let painter = ui.painter_at(rect);
    if panel.tool.holds() {
        if let Some(hover) = response.hover_pos() {
            // The tool's reach: its radius (the pour's half width).
            let r_points = panel.tool_settings.radius * view.pixels_per_metre(size_px) / ppp;
            painter.circle_stroke(hover, r_points, egui::Stroke::new(1.5, egui::Color32::from_white_alpha(180)));
        }
    }
    let stroke = egui::Stroke::new(1.5, egui::Color32::WHITE);
    for probe in &lab.pinned.probes {
        let at = world_to_pointer(view, rect.min, probe.at, ppp, size_px);
        painter.circle_stroke(at, 5.0, egui::Stroke::new(3.0, egui::Color32::BLACK));
        painter.circle_stroke(at, 5.0, stroke);
        painter.line_segment([at - egui::vec2(8.0, 0.0), at + egui::vec2(8.0, 0.0)], stroke);
        painter.line_segment([at - egui::vec2(0.0, 8.0), at + egui::vec2(0.0, 8.0)], stroke);
        // White on a black shadow: legible over any colour of the map.
        for (offset, color) in [(egui::vec2(1.0, 1.0), egui::Color32::BLACK), (egui::Vec2::ZERO, egui::Color32::WHITE)] {
            let label = format!("#{}", probe.id);
            painter.text(at + egui::vec2(8.0, -8.0) + offset, egui::Align2::LEFT_BOTTOM, label, egui::FontId::proportional(14.0), color);
        }
    }
    // A probe under the pointer shows its latest reading.
    if let Some(hover) = response.hover_pos() {
        let reading =
            lab.pinned.nearest(to_world(hover), pick_radius).and_then(|id| lab.pinned.get(id)).and_then(|p| Some((p.id, *p.last()?)));
        if let Some((id, r)) = reading {
            let text = format!("#{id}: p {:.3} kPa, rho {:.2} kg/m^2, |v| {:.3} m/s", r.pressure * 1e-3, r.density, r.speed);
            painter.text(
                hover + egui::vec2(12.0, -14.0),
                egui::Align2::LEFT_BOTTOM,
                text,
                egui::FontId::monospace(12.0),
                egui::Color32::WHITE,
            );
        }
    }
    if panel.tool == PointerTool::Probe {
        if let Some(hover) = response.hover_pos() {
            ui.ctx().set_cursor_icon(egui::CursorIcon::Crosshair);
            let w = to_world(hover);
            painter.text(
                hover + egui::vec2(12.0, 12.0),
                egui::Align2::LEFT_TOP,
                format!("({:.3}, {:.3}) m", w.x, w.y),
                egui::FontId::monospace(12.0),
                egui::Color32::WHITE,
            );
        }
    }
}

/// A held tool (push, pull, pour, erase): while the primary button is down on the
/// scene it sends the tool's command at the pointer every frame; on release (or a
/// change of tool) what letting go sends.
fn held_tool_ui(ui: &egui::Ui, response: &egui::Response, panel: &mut Panel, to_world: &dyn Fn(egui::Pos2) -> Vec2) {
    let down = panel.tool.holds() && response.is_pointer_button_down_on() && ui.input(|i| i.pointer.primary_down());
    let at = response.interact_pointer_pos().or(response.hover_pos());
    if let Some(held) = panel.held_tool.filter(|t| !down || *t != panel.tool) {
        if let Some(command) = held.released() {
            panel.send(command);
        }
        panel.held_tool = None;
    }
    if let (true, Some(pos)) = (down, at) {
        if let Some(command) = panel.tool.held(to_world(pos), &panel.tool_settings) {
            panel.send(command);
            panel.held_tool = Some(panel.tool);
        }
    }
}

impl script::ScriptTarget for WindowState {
    fn lab(&self) -> &Lab {
        &self.lab
    }

    fn apply(&mut self, command: UiCommand) {
        WindowState::apply(self, command);
    }
}
