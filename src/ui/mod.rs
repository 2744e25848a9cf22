//! The app's egui panel. The panel edits settings and sends [`UiCommand`]s;
//! the app applies them between frames (the UI sends commands, the app
//! applies them), so everything here can be driven and tested without a window.
//!
//! - [`Panel`]: the controls (scene, parameters, run control, colours) and readouts.
//! - [`plots`]: the live probe plots against each scene's reference.
//! - [`color_bar`]: the colour bar drawn over the particles.
//! - [`line_plot`]: the small plot widget the plots are drawn with.
//! - [`tools`]: the pointer tools (what a click in the scene does).

pub mod color_bar;
pub mod line_plot;
pub mod overlay;
pub mod plots;
pub mod tools;

use crate::render::{ColorField, ColorRange};
use crate::scene::{Case, DensityMode, Scene, TimeStepMode};
use crate::sim::eos::Eos;
use crate::sim::kernel::KernelKind;
use crate::sim::{DtLimit, SimParams};

/// Gives egui its usual fonts: Ubuntu Light for text, Hack for monospace, each the
/// other's fallback.
pub fn install_fonts(ctx: &egui::Context) {
    use egui::{FontData, FontDefinitions, FontFamily};
    let mut fonts = FontDefinitions::empty();
    fonts.font_data.insert("Ubuntu-Light".into(), std::sync::Arc::new(FontData::from_static(epaint_default_fonts::UBUNTU_LIGHT)));
    fonts.font_data.insert("Hack".into(), std::sync::Arc::new(FontData::from_static(epaint_default_fonts::HACK_REGULAR)));
    fonts.families.insert(FontFamily::Proportional, vec!["Ubuntu-Light".into(), "Hack".into()]);
    fonts.families.insert(FontFamily::Monospace, vec!["Hack".into(), "Ubuntu-Light".into()]);
    ctx.set_fonts(fonts);
}

/// The density error the time-step readout warns above: WCSPH's design target, eq 37
/// (c0 = 10 v_max keeps |rho/rho0 - 1| near 1 %).
pub const DENSITY_ERROR_WARNING: f32 = 0.01;

/// Parameters that the running solver takes live (the next step uses them).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LiveSettings {
    /// Reference sound speed c0, m/s; B = rho0 c0^2 / gamma follows (eq 48).
    pub c0: f32,
    /// Monaghan's artificial viscosity alpha (eq 33-34).
    pub alpha: f32,
    pub time_mode: TimeStepMode,
    /// The fixed step, s (used when `time_mode` is fixed).
    pub fixed_dt_secs: f64,
    /// Courant number C of the adaptive step.
    pub courant: f32,
    /// XSPH epsilon (eq 40); 0 = off.
    pub xsph_eps: f32,
    /// Particle shifting's coefficient A (`sim::shifting`, S1); 0 = off.
    pub shifting: f32,
    /// With XSPH or shifting: eq 25 reads v + dv, the velocity the particles move with
    /// (`density.transport_velocity`, `sim::transport_continuity`).
    pub transport_velocity: bool,
    /// The artificial pressure's eps (`sim::tensile`, T3); 0 = off.
    pub tensile: f32,
    /// Zhang, Hu & Adams' Riemann-solver pressure (`sim::riemann`) on or off.
    pub riemann: bool,
    /// Its limiter on approaching pairs, the paper's form (`riemann.dissipation`).
    pub riemann_approaching: bool,
    /// The pressure floor (`eos.pressure_floor`, F1) on or off ...
    pub pressure_floor_on: bool,
    /// ... and its value when on, Pa (the scene's, else 0: no tension).
    pub pressure_floor: f32,
    /// delta-SPH density diffusion (Molteni & Colagrossi 2009) on or off ...
    pub delta_sph: bool,
    /// ... and its delta when on.
    pub delta: f32,
}

/// The hover text of a panel row: the settings registry's doc, key, unit and range.
fn hover(key: &str) -> String {
    crate::scene::settings::get(key).map(|s| s.hover_text()).unwrap_or_default()
}

/// delta-SPH's usual coefficient (Molteni & Colagrossi 2009; DualSPHysics' default).
pub const DEFAULT_DELTA: f32 = 0.1;

impl LiveSettings {
    /// The settings a scene resolves to (its c0 after eq 37 when the file gives none).
    pub fn from_scene(scene: &Scene, params: &SimParams) -> Self {
        let c0 = params.eos.c0;
        let acoustic_dt = (scene.time.courant * params.h / c0) as f64;
        Self {
            c0,
            alpha: scene.viscosity.alpha,
            time_mode: scene.time.mode,
            fixed_dt_secs: scene.time.dt.unwrap_or(acoustic_dt),
            courant: scene.time.courant,
            xsph_eps: scene.xsph.eps,
            shifting: scene.shifting.coefficient,
            transport_velocity: scene.density.transport_velocity,
            tensile: scene.tensile.epsilon,
            riemann: scene.riemann.enabled,
            riemann_approaching: scene.riemann.dissipation == crate::scene::RiemannDissipation::Approaching,
            pressure_floor_on: scene.eos.pressure_floor.is_some(),
            pressure_floor: scene.eos.pressure_floor.unwrap_or(0.0),
            delta_sph: scene.density.diffusion > 0.0,
            delta: if scene.density.diffusion > 0.0 { scene.density.diffusion } else { DEFAULT_DELTA },
        }
    }

    /// Writes the settings into a scene (c0 replaces any B the file gave).
    pub fn apply_to(&self, scene: &mut Scene) {
        scene.eos.c0 = Some(self.c0);
        scene.eos.b = None;
        scene.viscosity.alpha = self.alpha;
        scene.time.mode = self.time_mode;
        if self.time_mode == TimeStepMode::Fixed || scene.time.dt.is_some() {
            scene.time.dt = Some(self.fixed_dt_secs);
        }
        scene.time.courant = self.courant;
        scene.xsph.eps = self.xsph_eps;
        scene.shifting.coefficient = self.shifting;
        scene.density.transport_velocity = self.transport_velocity;
        scene.tensile.epsilon = self.tensile;
        scene.riemann.enabled = self.riemann;
        scene.riemann.dissipation = crate::scene::RiemannDissipation::from_approaching(self.riemann_approaching);
        scene.eos.pressure_floor = self.pressure_floor_on.then_some(self.pressure_floor);
        scene.density.diffusion = if self.delta_sph { self.delta } else { 0.0 };
    }
}

/// Parameters that only a reset applies: they change the particles or the grid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ResetSettings {
    pub kernel: KernelKind,
    pub density_mode: DensityMode,
    /// Initial particle spacing, m.
    pub dx: f32,
}

impl ResetSettings {
    pub fn from_scene(scene: &Scene) -> Self {
        Self { kernel: scene.kernel, density_mode: scene.density.mode, dx: scene.dx }
    }

    pub fn apply_to(&self, scene: &mut Scene) {
        scene.kernel = self.kernel;
        scene.density.mode = self.density_mode;
        scene.dx = self.dx;
    }
}

/// The frame budget "fit frame" may be given, ms (the panel's control and a script's
/// `frame_budget_ms`).
pub const FRAME_BUDGET_MS_RANGE: (f32, f32) = (1.0, 100.0);

/// How many steps run per frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StepsPerFrame {
    /// Exactly this many.
    Fixed(u32),
    /// As many as fit this many milliseconds of the frame (the app measures and adapts).
    Budget { millis: f32 },
}

impl Default for StepsPerFrame {
    fn default() -> Self {
        StepsPerFrame::Budget { millis: 12.0 }
    }
}

/// What the panel asks the app to do; applied between frames.
#[derive(Debug, Clone, PartialEq)]
pub enum UiCommand {
    /// Apply these to the running solver now.
    SetLive(LiveSettings),
    /// Rebuild the scene from its file with the live settings and these, at t = 0.
    Reset(ResetSettings),
    /// Load a scene (a built-in name or a path), with its own settings, at t = 0.
    LoadScene(String),
    /// Load a built-in scene with one of its measured presets (`scene::presets`), at t = 0.
    LoadPreset {
        scene: String,
        preset: String,
    },
    SetPaused(bool),
    /// Run one step, then stay paused.
    Step,
    SetStepsPerFrame(StepsPerFrame),
    /// The density error |rho/rho0 - 1| past which the blow-up guard pauses.
    SetGuardBound(f32),
    /// Run the steps on this solver from now on, the state carried over (auto: time
    /// both on the state now and take the faster).
    SetSolver(crate::stepper::Backend),
    /// Save a screenshot (PNG) of the next frame, to this file (None: `sphlab-SCENE-TIME.png`
    /// in the current folder).
    Screenshot(Option<std::path::PathBuf>),
    /// Back to the view that fits the scene.
    FitView,
    /// Pin a probe at this world point, m (the probe tool's click, a script's `probe`).
    PinProbe(glam::Vec2),
    /// Remove the pinned probe with this id.
    RemoveProbe(u32),
    /// Remove every pinned probe.
    ClearProbes,
    /// Write the pinned probes' readings as CSV to this file (None: beside the
    /// screenshots, `app::pinned::default_export_path`).
    ExportProbes(Option<std::path::PathBuf>),
    /// Hold the push/pull tool on the fluid (None: let go), `sim::pointer`.
    HoldPointer(Option<crate::sim::pointer::PointerForce>),
    /// Pour under this point (m), a `pour` emitter following it; None stops pouring.
    Pour(Option<tools::Pour>),
    /// Drag the obstacle under this point (m; the first command grabs it, later ones
    /// move the target); None lets go, the obstacle staying where it stands.
    Drag(Option<glam::Vec2>),
    /// Remove the fluid within `radius` m of `centre` (the erase tool).
    Erase {
        centre: glam::Vec2,
        radius: f32,
    },
}

/// How the colour map's range is chosen.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RangeMode {
    /// From the latest particle data (its 0.5th to 99.5th percentile).
    Auto,
    /// Kept where the user put it.
    Locked(ColorRange),
}

/// What the particles look like; read by the app when it draws.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DisplaySettings {
    pub field: ColorField,
    pub range: RangeMode,
    /// Draw the exact ellipse over the drop.
    pub exact_overlay: bool,
}

impl Default for DisplaySettings {
    fn default() -> Self {
        Self { field: ColorField::Pressure, range: RangeMode::Auto, exact_overlay: true }
    }
}

pub use crate::stepper::TimeStepReadout;

/// What the panel shows of the running simulation (filled in by the app each frame).
#[derive(Debug, Clone, Default)]
pub struct Readouts {
    pub scene_name: String,
    pub case: Case,
    pub description: String,
    /// "GPU" or "CPU", and why the CPU when it is.
    pub backend: String,
    pub backend_note: Option<String>,
    /// The solver asked for (auto, cpu, gpu) and each one's measured particle-steps/s.
    pub solver_requested: crate::stepper::Backend,
    pub solver_rates: crate::stepper::SolverRates,
    /// At the pending dx: fluid particles and the expected real-time factor
    /// (simulated s per wall s, from the measured rate).
    pub expected_at_dx: Option<(usize, Option<f64>)>,
    /// "name (backend, device type)"
    pub adapter: String,
    pub particles: usize,
    pub wall_particles: usize,
    pub sim_time_secs: f64,
    pub steps: u64,
    pub steps_per_sec: f64,
    pub particle_steps_per_sec: f64,
    pub frame_millis: f32,
    pub steps_last_frame: u32,
    pub time_step: Option<TimeStepReadout>,
    /// max |rho/rho0 - 1| over the fluid, from the latest measurement
    pub max_density_error: Option<f32>,
    pub paused: bool,
    /// Why the blow-up guard paused, and what to try.
    pub blow_up: Option<String>,
    /// The last message for the user (an error loading a scene, a screenshot saved).
    pub message: Option<String>,
    /// The colour range in use now (auto or locked), SI units of the field.
    pub color_range: Option<ColorRange>,
    /// The settings the running solver was built with (to mark pending reset changes).
    pub running_reset: Option<ResetSettings>,
    /// The running EOS (B from c0).
    pub eos: Option<Eos>,
    /// Fluid particles at the scene's dx (to estimate the count at a new dx).
    pub particles_at_dx: Option<(usize, f32)>,
}

/// Warnings of the time-step readout: a fixed dt above the CFL limit, a density
/// error past 1 %.
pub fn time_step_warnings(live: &LiveSettings, readouts: &Readouts) -> Vec<String> {
    let mut out = Vec::new();
    if let (TimeStepMode::Fixed, Some(ts)) = (live.time_mode, readouts.time_step) {
        if live.fixed_dt_secs > ts.cfl_dt_secs {
            out.push(format!(
                "fixed dt {} exceeds the CFL limit {}: expect a blow-up (lower dt or use adaptive)",
                fmt_secs(live.fixed_dt_secs),
                fmt_secs(ts.cfl_dt_secs)
            ));
        }
    }
    if let Some(e) = readouts.max_density_error.filter(|e| *e > DENSITY_ERROR_WARNING) {
        out.push(format!("max |rho/rho0 - 1| = {:.2} % > 1 %: the flow is too compressible (raise B / c0)", 100.0 * e));
    }
    out
}

/// The panel's state: the settings being edited and the commands not yet taken.
#[derive(Debug, Clone)]
pub struct Panel {
    pub live: LiveSettings,
    pub on_reset: ResetSettings,
    pub display: DisplaySettings,
    pub steps_per_frame: StepsPerFrame,
    /// Density error bound of the blow-up guard.
    pub guard_bound: f32,
    /// Scene choices: the built-in names and any file given with `--scene`.
    pub scene_choices: Vec<String>,
    /// The scene the picker shows (the running one).
    pub scene_choice: String,
    /// The preset the picker shows ("" = the scene file's own settings).
    pub preset_choice: String,
    /// What a click in the scene does.
    pub tool: tools::PointerTool,
    /// The held tools' radius, strength and pour speed.
    pub tool_settings: tools::ToolSettings,
    /// The held tool whose button is down (its release is still to send).
    pub held_tool: Option<tools::PointerTool>,
    /// EOS constants for B from c0 (kind, rho0, gamma of the running scene).
    eos: Eos,
    /// The scene's own c0, the centre of the sliders' ranges, m/s.
    scene_c0: f32,
    /// The scene's own dx, m, for the dx slider's range.
    scene_dx: f32,
    commands: Vec<UiCommand>,
}

/// The default blow-up guard: pause when max |rho/rho0 - 1| passes 10 % (ten times
/// WCSPH's design target: past it the weakly compressible model no longer holds).
pub const DEFAULT_GUARD_BOUND: f32 = 0.1;

impl Panel {
    /// A panel showing `scene`'s settings (as resolved into `params`).
    pub fn new(scene_choices: Vec<String>, scene_choice: String, scene: &Scene, params: &SimParams) -> Self {
        let mut panel = Self {
            live: LiveSettings::from_scene(scene, params),
            on_reset: ResetSettings::from_scene(scene),
            display: DisplaySettings::default(),
            steps_per_frame: StepsPerFrame::default(),
            guard_bound: DEFAULT_GUARD_BOUND,
            scene_choices,
            scene_choice,
            preset_choice: String::new(),
            tool: tools::PointerTool::default(),
            tool_settings: tools::ToolSettings::for_scene(scene),
            held_tool: None,
            eos: params.eos,
            scene_c0: params.eos.c0,
            scene_dx: scene.dx,
            commands: Vec::new(),
        };
        if !panel.scene_choices.contains(&panel.scene_choice) {
            panel.scene_choices.push(panel.scene_choice.clone());
        }
        panel
    }

    /// After a scene was loaded: show its settings (the display and run settings stay).
    pub fn show_scene(&mut self, scene_choice: &str, scene: &Scene, params: &SimParams) {
        self.live = LiveSettings::from_scene(scene, params);
        self.on_reset = ResetSettings::from_scene(scene);
        self.eos = params.eos;
        self.scene_c0 = params.eos.c0;
        self.scene_dx = scene.dx;
        self.tool_settings = tools::ToolSettings::for_scene(scene);
        self.scene_choice = scene_choice.to_string();
        if !self.scene_choices.iter().any(|s| s == scene_choice) {
            self.scene_choices.push(scene_choice.to_string());
        }
    }

    /// The commands sent since the last call, in order.
    pub fn take_commands(&mut self) -> Vec<UiCommand> {
        std::mem::take(&mut self.commands)
    }

    pub fn send(&mut self, command: UiCommand) {
        self.commands.push(command);
    }

    /// Tait stiffness B = rho0 c0^2 / gamma (eq 48) of the edited c0, Pa.
    pub fn b(&self) -> f32 {
        Eos { c0: self.live.c0, ..self.eos }.stiffness_b()
    }

    /// Sets c0 (m/s); B follows.
    pub fn set_c0(&mut self, c0: f32) {
        if c0.is_finite() && c0 > 0.0 {
            self.live.c0 = c0;
            self.send_live();
        }
    }

    /// Sets B (Pa); c0 follows by eq 48 inverted.
    pub fn set_b(&mut self, b: f32) {
        if b.is_finite() && b > 0.0 {
            self.set_c0(Eos::c0_from_b(self.eos.kind, b, self.eos.rest_density, self.eos.gamma));
        }
    }

    /// Sends the live settings as they are now.
    pub fn send_live(&mut self) {
        self.commands.push(UiCommand::SetLive(self.live));
    }

    /// Asks for a reset with the pending reset-only settings.
    pub fn request_reset(&mut self) {
        self.commands.push(UiCommand::Reset(self.on_reset));
    }

    /// Whether a reset-only setting differs from what the solver runs with.
    pub fn reset_pending(&self, readouts: &Readouts) -> bool {
        readouts.running_reset.is_some_and(|r| r != self.on_reset)
    }

    /// The whole control panel.
    pub fn ui(&mut self, ui: &mut egui::Ui, readouts: &Readouts) {
        // A solid bar (egui's default floats and hides until hovered): a panel taller
        // than the window shows that it scrolls.
        ui.spacing_mut().scroll = egui::style::ScrollStyle::solid();
        egui::ScrollArea::vertical().auto_shrink([false, false]).show(ui, |ui| {
            self.scene_ui(ui, readouts);
            ui.separator();
            self.run_ui(ui, readouts);
            self.tool_ui(ui);
            readouts_ui(ui, readouts);
            self.solver_ui(ui, readouts);
            ui.separator();
            self.time_step_ui(ui, readouts);
            ui.separator();
            self.parameters_ui(ui, readouts);
            ui.separator();
            self.display_ui(ui, readouts);
        });
    }

    fn scene_ui(&mut self, ui: &mut egui::Ui, readouts: &Readouts) {
        ui.heading("Scene");
        let mut choice = self.scene_choice.clone();
        egui::ComboBox::from_id_salt("scene").selected_text(&choice).show_ui(ui, |ui| {
            for name in &self.scene_choices {
                ui.selectable_value(&mut choice, name.clone(), name);
            }
        });
        if choice != self.scene_choice {
            self.scene_choice = choice.clone();
            self.preset_choice.clear();
            self.send(UiCommand::LoadScene(choice));
        }
        if let Some((_, presets)) = crate::scene::presets::PRESETS.iter().find(|(s, _)| *s == self.scene_choice) {
            let mut preset = self.preset_choice.clone();
            ui.horizontal(|ui| {
                egui::ComboBox::from_id_salt("preset")
                    .selected_text(if preset.is_empty() { "scene file" } else { preset.as_str() })
                    .show_ui(ui, |ui| {
                        for p in presets.iter() {
                            ui.selectable_value(&mut preset, p.name.to_string(), p.name)
                                .on_hover_text(format!("{}: measured {}", p.cost, p.error));
                        }
                    });
                ui.label("preset").on_hover_text("Measured speed/accuracy settings (docs/sweeps.md); loading one restarts at t = 0");
            });
            if preset != self.preset_choice {
                self.preset_choice = preset.clone();
                self.send(UiCommand::LoadPreset { scene: self.scene_choice.clone(), preset });
            }
            if let Some(p) = presets.iter().find(|p| p.name == self.preset_choice) {
                ui.label(egui::RichText::new(format!("{}; measured {}", p.cost, p.error)).small());
            }
        }
        if !readouts.description.is_empty() {
            ui.label(egui::RichText::new(&readouts.description).small());
        }
        if let Some(m) = &readouts.message {
            ui.label(egui::RichText::new(m).color(ui.visuals().warn_fg_color));
        }
    }

    fn run_ui(&mut self, ui: &mut egui::Ui, readouts: &Readouts) {
        ui.heading("Run");
        ui.horizontal(|ui| {
            let label = if readouts.paused { "Resume" } else { "Pause" };
            if ui.button(label).on_hover_text("Space").clicked() {
                self.send(UiCommand::SetPaused(!readouts.paused));
            }
            if ui.button("Step").on_hover_text("One step, then pause (S)").clicked() {
                self.send(UiCommand::Step);
            }
            let pending = self.reset_pending(readouts);
            let reset = egui::Button::new(if pending { "Reset (applies changes)" } else { "Reset" });
            if ui.add(reset).on_hover_text("Rebuild the scene at t = 0 with the settings below (R)").clicked() {
                self.request_reset();
            }
        });
        if let Some(why) = &readouts.blow_up {
            ui.colored_label(ui.visuals().error_fg_color, why);
        }
        ui.horizontal(|ui| {
            ui.label("Steps per frame:");
            let mut budget = matches!(self.steps_per_frame, StepsPerFrame::Budget { .. });
            let before = self.steps_per_frame;
            ui.radio_value(&mut budget, false, "fixed");
            ui.radio_value(&mut budget, true, "fit frame");
            self.steps_per_frame = match (budget, self.steps_per_frame) {
                (true, StepsPerFrame::Fixed(_)) => StepsPerFrame::default(),
                (false, StepsPerFrame::Budget { .. }) => StepsPerFrame::Fixed(readouts.steps_last_frame.max(1)),
                (_, same) => same,
            };
            match &mut self.steps_per_frame {
                StepsPerFrame::Fixed(n) => {
                    ui.add(egui::DragValue::new(n).range(1..=100_000).speed(1.0));
                }
                StepsPerFrame::Budget { millis } => {
                    let (lo, hi) = FRAME_BUDGET_MS_RANGE;
                    ui.add(egui::DragValue::new(millis).range(lo..=hi).speed(0.2).suffix(" ms"));
                }
            }
            if self.steps_per_frame != before {
                self.send(UiCommand::SetStepsPerFrame(self.steps_per_frame));
            }
        });
    }

    fn time_step_ui(&mut self, ui: &mut egui::Ui, readouts: &Readouts) {
        ui.heading("Time step");
        let mut changed = false;
        ui.horizontal(|ui| {
            changed |= ui.radio_value(&mut self.live.time_mode, TimeStepMode::Adaptive, "adaptive (CFL)").changed();
            changed |= ui.radio_value(&mut self.live.time_mode, TimeStepMode::Fixed, "fixed").changed();
        });
        match self.live.time_mode {
            TimeStepMode::Adaptive => {
                changed |= ui
                    .add(egui::Slider::new(&mut self.live.courant, 0.05..=1.0).text("Courant C"))
                    .on_hover_text("dt = C min(sqrt(h/|f|), h/(c0 + max|mu|)) (Monaghan 1992)")
                    .changed();
            }
            TimeStepMode::Fixed => {
                let cfl = readouts.time_step.map_or(1e-4, |t| t.cfl_dt_secs);
                let lo = (cfl * 0.01).max(1e-9);
                let hi = (cfl * 10.0).max(lo * 10.0);
                changed |= ui
                    .add(
                        egui::Slider::new(&mut self.live.fixed_dt_secs, lo..=hi)
                            .logarithmic(true)
                            .text("dt")
                            .custom_formatter(|v, _| fmt_secs(v)),
                    )
                    .changed();
            }
        }
        if changed {
            self.send_live();
        }
        match readouts.time_step {
            Some(ts) => {
                let which = match ts.limit {
                    DtLimit::Force => "force, sqrt(h/|f|)",
                    DtLimit::Acoustic => "sound speed, h/(c0 + max|mu|)",
                };
                ui.label(format!("CFL limit now: {} (set by {which})", fmt_secs(ts.cfl_dt_secs)));
                ui.label(format!("step taken: {}", fmt_secs(ts.dt_secs)));
            }
            None => {
                ui.label("CFL limit: after the first step");
            }
        }
        if let Some(e) = readouts.max_density_error {
            ui.label(format!("max |rho/rho0 - 1|: {:.3} %", 100.0 * e));
        }
        for w in time_step_warnings(&self.live, readouts) {
            ui.colored_label(ui.visuals().warn_fg_color, format!("Warning: {w}"));
        }
    }

    fn parameters_ui(&mut self, ui: &mut egui::Ui, readouts: &Readouts) {
        ui.heading("Parameters");
        self.stiffness_ui(ui);
        self.live_parameters_ui(ui);
        self.reset_parameters_ui(ui, readouts);
    }

    /// The linked c0 and B sliders: the equation of state's stiffness, set either way.
    fn stiffness_ui(&mut self, ui: &mut egui::Ui) {
        // B and c0 are one parameter (eq 48): each slider sets the other.
        let (c0_lo, c0_hi) = (0.1 * self.scene_c0, 10.0 * self.scene_c0);
        let mut c0 = self.live.c0;
        let c0_slider = ui.add(egui::Slider::new(&mut c0, c0_lo..=c0_hi).logarithmic(true).text("c0 (m/s)")).on_hover_text(hover("eos.c0"));
        if c0_slider.changed() {
            self.set_c0(c0);
        }
        let b_of = |c0: f32| Eos { c0, ..self.eos }.stiffness_b();
        let mut b = self.b();
        let b_slider = ui
            .add(
                egui::Slider::new(&mut b, b_of(c0_lo)..=b_of(c0_hi))
                    .logarithmic(true)
                    .text("B (Pa)")
                    .custom_formatter(|v, _| format!("{v:.4e}")),
            )
            .on_hover_text(hover("eos.b"));
        if b_slider.changed() {
            self.set_b(b);
        }
        ui.label(egui::RichText::new(format!("B = rho0 c0^2 / gamma = {:.4e} Pa (gamma = {})", self.b(), self.eos.gamma)).small());
    }

    /// The terms that reach the running solver at once; any change is sent as one live update.
    fn live_parameters_ui(&mut self, ui: &mut egui::Ui) {
        let mut changed = false;
        changed |=
            ui.add(egui::Slider::new(&mut self.live.alpha, 0.0..=1.0).text("alpha")).on_hover_text(hover("viscosity.alpha")).changed();
        changed |=
            ui.add(egui::Slider::new(&mut self.live.xsph_eps, 0.0..=1.0).text("XSPH eps")).on_hover_text(hover("xsph.eps")).changed();
        changed |= ui
            .add(egui::Slider::new(&mut self.live.shifting, 0.0..=10.0).text("shifting A"))
            .on_hover_text(hover("shifting.coefficient"))
            .changed();
        let drifting = self.live.xsph_eps > 0.0 || self.live.shifting > 0.0;
        changed |= ui
            .add_enabled(drifting, egui::Checkbox::new(&mut self.live.transport_velocity, "continuity at v + dv"))
            .on_hover_text(hover("density.transport_velocity"))
            .on_disabled_hover_text("Only with XSPH or particle shifting on")
            .changed();
        changed |= ui
            .add(egui::Slider::new(&mut self.live.tensile, 0.0..=1.0).text("artificial pressure eps"))
            .on_hover_text(hover("tensile.epsilon"))
            .changed();
        changed |= ui.checkbox(&mut self.live.riemann, "Riemann solver").on_hover_text(hover("riemann.enabled")).changed();
        if self.live.riemann {
            changed |= ui
                .checkbox(&mut self.live.riemann_approaching, "limiter on approaching pairs")
                .on_hover_text(hover("riemann.dissipation"))
                .changed();
        }
        let floor_label = if self.live.pressure_floor == 0.0 {
            "no tension (pressure floor 0)".to_string()
        } else {
            format!("pressure floor {:.3e} Pa", self.live.pressure_floor)
        };
        changed |= ui.checkbox(&mut self.live.pressure_floor_on, floor_label).on_hover_text(hover("eos.pressure_floor")).changed();
        ui.horizontal(|ui| {
            changed |= ui.checkbox(&mut self.live.delta_sph, "delta-SPH").on_hover_text(hover("density.diffusion")).changed();
            if self.live.delta_sph {
                changed |= ui.add(egui::Slider::new(&mut self.live.delta, 0.0..=1.0).text("delta")).changed();
            }
        });
        if changed {
            self.send_live();
        }
    }

    /// The settings that apply on reset (kernel, density, dx), marked where they differ from the running ones.
    fn reset_parameters_ui(&mut self, ui: &mut egui::Ui, readouts: &Readouts) {
        ui.add_space(4.0);
        let running = readouts.running_reset;
        let mark = |ui: &mut egui::Ui, differs: bool| {
            let text = egui::RichText::new("applies on reset").small();
            ui.label(if differs { text.color(ui.visuals().warn_fg_color) } else { text.weak() });
        };
        ui.horizontal(|ui| {
            egui::ComboBox::from_label("kernel").selected_text(self.on_reset.kernel.name()).show_ui(ui, |ui| {
                for k in KernelKind::ALL {
                    ui.selectable_value(&mut self.on_reset.kernel, k, k.name());
                }
            });
            mark(ui, running.is_some_and(|r| r.kernel != self.on_reset.kernel));
        });
        ui.horizontal(|ui| {
            egui::ComboBox::from_label("density").selected_text(density_mode_name(self.on_reset.density_mode)).show_ui(ui, |ui| {
                for m in [DensityMode::Continuity, DensityMode::Summation] {
                    ui.selectable_value(&mut self.on_reset.density_mode, m, density_mode_name(m));
                }
            });
            mark(ui, running.is_some_and(|r| r.density_mode != self.on_reset.density_mode));
        });
        ui.horizontal(|ui| {
            ui.add(
                egui::Slider::new(&mut self.on_reset.dx, 0.25 * self.scene_dx..=4.0 * self.scene_dx)
                    .logarithmic(true)
                    .text("dx (m)")
                    .custom_formatter(|v, _| format!("{v:.4}")),
            );
            mark(ui, running.is_some_and(|r| r.dx != self.on_reset.dx));
        });
        match readouts.expected_at_dx {
            Some((n, factor)) => {
                let speed =
                    factor.map_or(String::new(), |f| format!(", about {} simulated s per wall s at the measured rate", fmt_factor(f)));
                ui.label(egui::RichText::new(format!("about {n} fluid particles at this dx{speed}")).small());
            }
            None => {
                if let Some((n, dx)) = readouts.particles_at_dx {
                    // The fluid fills an area: the count scales as 1/dx^2.
                    let estimate = n as f64 * (dx as f64 / self.on_reset.dx as f64).powi(2);
                    ui.label(egui::RichText::new(format!("about {estimate:.0} fluid particles at this dx")).small());
                }
            }
        }
        ui.horizontal(|ui| {
            if ui.button("Scene defaults").on_hover_text("Back to the scene file's values (reset to apply the reset-only ones)").clicked() {
                self.preset_choice.clear();
                self.commands.push(UiCommand::LoadScene(self.scene_choice.clone()));
            }
        });
    }

    fn display_ui(&mut self, ui: &mut egui::Ui, readouts: &Readouts) {
        ui.heading("Colours");
        ui.horizontal(|ui| {
            for f in ColorField::ALL {
                if ui.selectable_label(self.display.field == f, f.label()).clicked() && self.display.field != f {
                    self.display.field = f;
                    self.display.range = RangeMode::Auto;
                }
            }
        });
        let (unit, scale) = self.display.field.display_unit();
        ui.horizontal(|ui| {
            let mut locked = matches!(self.display.range, RangeMode::Locked(_));
            if ui.checkbox(&mut locked, "lock range").on_hover_text("Keep the range; otherwise it follows the data").changed() {
                self.display.range = match (locked, readouts.color_range) {
                    (true, Some(r)) => RangeMode::Locked(r),
                    _ => RangeMode::Auto,
                };
            }
            if let RangeMode::Locked(r) = &mut self.display.range {
                let mut lo = r.min as f64 * scale;
                let mut hi = r.max as f64 * scale;
                let speed = ((hi - lo).abs() * 0.005).max(1e-6);
                ui.add(egui::DragValue::new(&mut lo).speed(speed).suffix(format!(" {unit}")));
                ui.label("to");
                ui.add(egui::DragValue::new(&mut hi).speed(speed).suffix(format!(" {unit}")));
                r.min = (lo / scale) as f32;
                r.max = (hi / scale) as f32;
            }
        });
        if readouts.case == Case::Drop {
            ui.checkbox(&mut self.display.exact_overlay, "exact ellipse over the particles");
        }
        ui.horizontal(|ui| {
            if ui.button("Fit view").on_hover_text("Drag to pan, scroll to zoom (F)").clicked() {
                self.send(UiCommand::FitView);
            }
            if ui.button("Screenshot").on_hover_text("F12").clicked() {
                self.send(UiCommand::Screenshot(None));
            }
        });
        ui.horizontal(|ui| {
            ui.label("blow-up guard at |rho/rho0 - 1| >");
            let mut pct = 100.0 * self.guard_bound;
            if ui.add(egui::DragValue::new(&mut pct).range(0.5..=100.0).speed(0.1).suffix(" %")).changed() {
                self.guard_bound = pct / 100.0;
                self.send(UiCommand::SetGuardBound(self.guard_bound));
            }
        });
    }
}

impl Panel {
    /// The pointer tool picker, with each tool's key and what the picked one does.
    fn tool_ui(&mut self, ui: &mut egui::Ui) {
        ui.horizontal_wrapped(|ui| {
            ui.label("Pointer:");
            for tool in tools::PointerTool::ALL {
                let label = format!("{} {}", tool.key_name(), tool.label());
                if ui.selectable_label(self.tool == tool, label).on_hover_text(tool.help()).clicked() {
                    self.tool = tool;
                }
            }
        });
        ui.label(egui::RichText::new(format!("{}: {} (Esc: back to View)", self.tool.label(), self.tool.help())).small());
        if self.tool.holds() {
            let t = &mut self.tool_settings;
            let dx = self.scene_dx;
            ui.horizontal(|ui| {
                ui.label("radius");
                let speed = 0.01 * t.radius;
                ui.add(egui::DragValue::new(&mut t.radius).range(dx..=1e4 * dx).speed(speed).suffix(" m"));
                match self.tool {
                    tools::PointerTool::Push | tools::PointerTool::Pull => {
                        ui.label("strength");
                        let speed = 0.01 * t.strength.max(1.0);
                        ui.add(egui::DragValue::new(&mut t.strength).range(0.0..=1e7).speed(speed).suffix(" m/s^2"));
                    }
                    tools::PointerTool::Pour => {
                        ui.label("speed");
                        let speed = 0.01 * t.pour_speed;
                        ui.add(egui::DragValue::new(&mut t.pour_speed).range(1e-3..=1e4).speed(speed).suffix(" m/s"));
                    }
                    _ => {}
                }
            });
        }
    }

    /// After commands the panel did not send (a `--script`'s): show what the lab runs.
    pub fn show_running(&mut self, live: LiveSettings, steps_per_frame: StepsPerFrame, guard_bound: f32) {
        self.live = live;
        self.steps_per_frame = steps_per_frame;
        self.guard_bound = guard_bound;
    }

    /// The solver switch (auto, CPU, GPU: the state carries over) and each solver's
    /// measured rate.
    fn solver_ui(&mut self, ui: &mut egui::Ui, r: &Readouts) {
        use crate::stepper::Backend;
        ui.horizontal(|ui| {
            ui.label("run on");
            for (b, label, hover) in [
                (Backend::Auto, "auto", "Time both solvers on the state now (at most 0.5 s) and take the faster"),
                (Backend::Cpu, "CPU", "The CPU solver (all cores)"),
                (Backend::Gpu, "GPU", "The GPU solver on the window's adapter"),
            ] {
                if ui.selectable_label(r.solver_requested == b, label).on_hover_text(hover).clicked() {
                    self.send(UiCommand::SetSolver(b));
                }
            }
        });
        let rate = |v: Option<f64>| v.map_or("not measured".to_string(), |v| format!("{:.3} M particle-steps/s", v / 1e6));
        let rates = r.solver_rates;
        if rates.cpu.is_some() || rates.gpu.is_some() {
            ui.label(egui::RichText::new(format!("measured: CPU {}, GPU {}", rate(rates.cpu), rate(rates.gpu))).small());
        }
    }
}

fn readouts_ui(ui: &mut egui::Ui, r: &Readouts) {
    egui::Grid::new("readouts").num_columns(2).striped(true).show(ui, |ui| {
        let mut row = |name: &str, value: String| {
            ui.label(name);
            ui.label(value);
            ui.end_row();
        };
        row("particles", format!("{} fluid + {} wall", r.particles, r.wall_particles));
        row("simulated time", format!("{:.5} s", r.sim_time_secs));
        row("steps", format!("{} ({} last frame)", r.steps, r.steps_last_frame));
        row("steps/s", format!("{:.0}", r.steps_per_sec));
        row("particle-steps/s", format!("{:.3} M", r.particle_steps_per_sec / 1e6));
        row("frame time", format!("{:.1} ms", r.frame_millis));
        row("solver", r.backend.clone());
        row("adapter", r.adapter.clone());
    });
    if let Some(note) = &r.backend_note {
        // A warning only where the solver asked for is not the one running.
        let fell_back = r.solver_requested == crate::stepper::Backend::Gpu && r.backend == "CPU";
        let text = egui::RichText::new(note).small();
        ui.label(if fell_back { text.color(ui.visuals().warn_fg_color) } else { text });
    }
}

pub fn density_mode_name(m: DensityMode) -> &'static str {
    match m {
        DensityMode::Continuity => "continuity (eq 25)",
        DensityMode::Summation => "summation (eq 8)",
    }
}

/// A real-time factor (simulated s per wall s) to three significant figures.
pub fn fmt_factor(f: f64) -> String {
    if f >= 100.0 {
        format!("{f:.0}")
    } else if f >= 0.01 {
        format!("{f:.3}").trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        format!("{f:.2e}")
    }
}

/// A duration in s with a unit that suits it (s, ms, us).
pub fn fmt_secs(secs: f64) -> String {
    let a = secs.abs();
    if a >= 0.1 {
        format!("{secs:.3} s")
    } else if a >= 1e-4 {
        format!("{:.3} ms", secs * 1e3)
    } else {
        format!("{:.3} us", secs * 1e6)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene;

    fn panel_for(name: &str) -> (Panel, Scene, SimParams) {
        let scene = scene::load(name, &[]).expect("scene");
        let params = SimParams::from_scene(&scene).expect("params");
        (Panel::new(vec!["drop".into(), "hydrostatic".into(), "dam-break".into()], name.into(), &scene, &params), scene, params)
    }

    #[test]
    fn b_and_c0_stay_linked_by_eq_48() {
        let (mut panel, _, params) = panel_for("dam-break");
        let eos = params.eos;
        assert!((panel.b() - eos.stiffness_b()).abs() <= 1e-6 * eos.stiffness_b());
        panel.set_b(2.0 * eos.stiffness_b());
        // B doubles: c0 grows by sqrt(2) (B = rho0 c0^2 / gamma).
        assert!((panel.live.c0 / eos.c0 - 2f32.sqrt()).abs() < 1e-5, "c0 {}", panel.live.c0);
        assert!((panel.b() / eos.stiffness_b() - 2.0).abs() < 1e-5);
        panel.set_c0(100.0);
        assert!((panel.b() - 1000.0 * 100.0 * 100.0 / 7.0).abs() < 1.0);
        // Each change is one live command carrying the linked value.
        let cmds = panel.take_commands();
        assert_eq!(cmds.len(), 2);
        assert_eq!(cmds.last(), Some(&UiCommand::SetLive(panel.live)));
        // Nonsense is ignored.
        panel.set_b(f32::NAN);
        panel.set_c0(-1.0);
        assert!(panel.take_commands().is_empty());
        assert_eq!(panel.live.c0, 100.0);
    }

    #[test]
    fn reset_carries_the_pending_reset_only_settings() {
        let (mut panel, scene, _) = panel_for("drop");
        let running = ResetSettings::from_scene(&scene);
        let readouts = Readouts { running_reset: Some(running), ..Default::default() };
        assert!(!panel.reset_pending(&readouts));
        panel.on_reset.kernel = KernelKind::CubicSpline;
        panel.on_reset.dx = 0.05;
        assert!(panel.reset_pending(&readouts));
        panel.request_reset();
        let cmds = panel.take_commands();
        assert_eq!(
            cmds,
            vec![UiCommand::Reset(ResetSettings { kernel: KernelKind::CubicSpline, density_mode: DensityMode::Continuity, dx: 0.05 })]
        );
    }

    #[test]
    fn live_settings_round_trip_through_a_scene() {
        let (_, mut scene, params) = panel_for("dam-break");
        let mut live = LiveSettings::from_scene(&scene, &params);
        assert!((live.c0 - 280.0).abs() < 1.0, "eq 37: c0 = 10 sqrt(2 g H) = {}", live.c0);
        live.alpha = 0.3;
        live.time_mode = TimeStepMode::Fixed;
        live.fixed_dt_secs = 2e-4;
        live.xsph_eps = 0.0;
        live.delta_sph = true;
        live.apply_to(&mut scene);
        scene.validate().expect("still valid");
        let params = SimParams::from_scene(&scene).expect("params");
        assert_eq!(LiveSettings::from_scene(&scene, &params), live);
        assert_eq!(params.density_diffusion, DEFAULT_DELTA);
        assert_eq!(params.fixed_dt, Some(2e-4));
    }

    #[test]
    fn warnings_name_a_fixed_dt_past_the_cfl_limit_and_a_large_density_error() {
        let (mut panel, _, _) = panel_for("dam-break");
        let ts = TimeStepReadout { cfl_dt_secs: 1e-4, limit: DtLimit::Acoustic, dt_secs: 1e-4 };
        let mut readouts = Readouts { time_step: Some(ts), max_density_error: Some(0.005), ..Default::default() };
        assert!(time_step_warnings(&panel.live, &readouts).is_empty());
        panel.live.time_mode = TimeStepMode::Fixed;
        panel.live.fixed_dt_secs = 2e-4;
        readouts.max_density_error = Some(0.02);
        let w = time_step_warnings(&panel.live, &readouts);
        assert_eq!(w.len(), 2, "{w:?}");
        assert!(w[0].contains("CFL") && w[1].contains("1 %"));
    }

    #[test]
    fn the_panel_draws_headless_and_sends_nothing_untouched() {
        let (mut panel, scene, params) = panel_for("dam-break");
        let readouts = Readouts {
            scene_name: "dam-break".into(),
            running_reset: Some(ResetSettings::from_scene(&scene)),
            eos: Some(params.eos),
            time_step: Some(TimeStepReadout { cfl_dt_secs: 1e-3, limit: DtLimit::Force, dt_secs: 1e-3 }),
            max_density_error: Some(0.02),
            particles_at_dx: Some((3200, 0.5)),
            blow_up: Some("paused".into()),
            ..Default::default()
        };
        let ctx = egui::Context::default();
        install_fonts(&ctx);
        for _ in 0..2 {
            let _ = ctx.run_ui(egui::RawInput::default(), |ui| panel.ui(ui, &readouts));
        }
        assert!(panel.take_commands().is_empty());
    }
}
