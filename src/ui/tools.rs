//! The pointer tools: what a click in the scene does. Every tool pans with a
//! drag and zooms with the wheel; the tool decides what a click (and a right-click)
//! sends. A tool is picked in the panel or by its key; a `--script`'s pointer actions
//! go through [`PointerTool::click`] too, so they send what a click would.
//!
//! Push, pull, pour and erase act while the button is held (`held`, every frame; a
//! drag moves them, the middle button pans): the stepper's pointer force, pour and
//! erase (`sim::pointer`, `sim::flow`), on either solver. Dragging an obstacle joins
//! once obstacles move.

use super::UiCommand;
use crate::sim::pointer::PointerForce;
use glam::Vec2;

/// A pour: an emitter under the pointer, `width` m wide, at `speed` m/s along `direction`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pour {
    pub at: Vec2,
    pub direction: Vec2,
    pub width: f32,
    pub speed: f32,
}

impl Pour {
    /// The open-ended emitter it stands for on a dx lattice (at least one particle wide).
    pub fn emitter(&self, dx: f32) -> crate::scene::flow::Emitter {
        crate::scene::flow::Emitter {
            at: self.at.to_array(),
            direction: self.direction.to_array(),
            width: self.width.max(dx),
            speed: self.speed,
            start: 0.0,
            stop: None,
        }
    }
}

/// The held tools' sizes, set in the panel (defaults from the scene's size).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ToolSettings {
    /// m: the push/pull and erase radius; the pour is twice it wide.
    pub radius: f32,
    /// m/s^2: the push/pull strength S (`sim::pointer`).
    pub strength: f32,
    /// m/s: the pour's speed.
    pub pour_speed: f32,
    /// The pour's direction: along gravity (down without it).
    pub pour_direction: Vec2,
}

impl ToolSettings {
    /// For `scene`: a radius of 4 % of its larger side (at least 2 dx), a strength of
    /// 20 |g| (20 m/s^2 without gravity), a pour of sqrt(|g| radius) (1 m/s without).
    pub fn for_scene(scene: &crate::scene::Scene) -> Self {
        let (lo, hi) = match (&scene.tank, &scene.domain) {
            (Some(t), _) => (t.min, t.max),
            (None, Some(d)) => (d.min, d.max),
            (None, None) => ([0.0; 2], [1.0; 2]),
        };
        let side = (hi[0] - lo[0]).max(hi[1] - lo[1]);
        let radius = (0.04 * side).max(2.0 * scene.dx);
        let g = Vec2::from(scene.gravity);
        let (strength, pour_speed) = if g.length() > 0.0 { (20.0 * g.length(), (g.length() * radius).sqrt()) } else { (20.0, 1.0) };
        let pour_direction = if g.length() > 0.0 { g.normalize() } else { Vec2::new(0.0, -1.0) };
        Self { radius, strength, pour_speed, pour_direction }
    }

    pub fn push(&self, at: Vec2) -> PointerForce {
        PointerForce { centre: at, radius: self.radius, strength: -self.strength }
    }

    pub fn pull(&self, at: Vec2) -> PointerForce {
        PointerForce { centre: at, radius: self.radius, strength: self.strength }
    }

    pub fn pour(&self, at: Vec2) -> Pour {
        Pour { at, direction: self.pour_direction, width: 2.0 * self.radius, speed: self.pour_speed }
    }
}

/// The tool the pointer acts with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum PointerTool {
    /// Look around: a click does nothing more than pan and zoom do.
    #[default]
    View,
    /// A click pins a probe there (pressure, density, speed plotted live); a right-click
    /// on a probe's marker removes it.
    Probe,
    /// Held: pushes the fluid away from the pointer.
    Push,
    /// Held: pulls the fluid towards the pointer.
    Pull,
    /// Held: pours fluid under the pointer.
    Pour,
    /// Held: removes the fluid under the pointer.
    Erase,
    /// Held on an obstacle: drags it, its velocity following the pointer.
    Drag,
}

impl PointerTool {
    /// In the panel's order; each tool's key is its place, from 1.
    pub const ALL: [PointerTool; 7] = [
        PointerTool::View,
        PointerTool::Probe,
        PointerTool::Push,
        PointerTool::Pull,
        PointerTool::Pour,
        PointerTool::Erase,
        PointerTool::Drag,
    ];

    pub fn label(self) -> &'static str {
        match self {
            PointerTool::View => "View",
            PointerTool::Probe => "Probe",
            PointerTool::Push => "Push",
            PointerTool::Pull => "Pull",
            PointerTool::Pour => "Pour",
            PointerTool::Erase => "Erase",
            PointerTool::Drag => "Drag",
        }
    }

    /// Whether it acts while the button is held (then the middle button pans).
    pub fn holds(self) -> bool {
        matches!(self, PointerTool::Push | PointerTool::Pull | PointerTool::Pour | PointerTool::Erase | PointerTool::Drag)
    }

    /// What holding the button at `world` (m) sends this frame.
    pub fn held(self, world: Vec2, settings: &ToolSettings) -> Option<UiCommand> {
        match self {
            PointerTool::Push => Some(UiCommand::HoldPointer(Some(settings.push(world)))),
            PointerTool::Pull => Some(UiCommand::HoldPointer(Some(settings.pull(world)))),
            PointerTool::Pour => Some(UiCommand::Pour(Some(settings.pour(world)))),
            PointerTool::Erase => Some(UiCommand::Erase { centre: world, radius: settings.radius }),
            PointerTool::Drag => Some(UiCommand::Drag(Some(world))),
            PointerTool::View | PointerTool::Probe => None,
        }
    }

    /// What letting the button go sends.
    pub fn released(self) -> Option<UiCommand> {
        match self {
            PointerTool::Push | PointerTool::Pull => Some(UiCommand::HoldPointer(None)),
            PointerTool::Pour => Some(UiCommand::Pour(None)),
            PointerTool::Drag => Some(UiCommand::Drag(None)),
            _ => None,
        }
    }

    /// The key that picks it (Escape goes back to View).
    pub fn key(self) -> egui::Key {
        match self {
            PointerTool::View => egui::Key::Num1,
            PointerTool::Probe => egui::Key::Num2,
            PointerTool::Push => egui::Key::Num3,
            PointerTool::Pull => egui::Key::Num4,
            PointerTool::Pour => egui::Key::Num5,
            PointerTool::Erase => egui::Key::Num6,
            PointerTool::Drag => egui::Key::Num7,
        }
    }

    /// The key's name, as the panel and the README show it.
    pub fn key_name(self) -> &'static str {
        match self {
            PointerTool::View => "1",
            PointerTool::Probe => "2",
            PointerTool::Push => "3",
            PointerTool::Pull => "4",
            PointerTool::Pour => "5",
            PointerTool::Erase => "6",
            PointerTool::Drag => "7",
        }
    }

    pub fn help(self) -> &'static str {
        match self {
            PointerTool::View => "drag to pan, scroll to zoom, double-click to fit",
            PointerTool::Probe => "click to pin a probe (pressure, density, speed, plotted on the right); right-click a probe to remove it",
            PointerTool::Push => "hold to push the fluid away from the pointer (middle button pans)",
            PointerTool::Pull => "hold to pull the fluid towards the pointer (middle button pans)",
            PointerTool::Pour => "hold to pour fluid under the pointer, along gravity (middle button pans)",
            PointerTool::Erase => "hold to remove the fluid within the radius of the pointer (middle button pans)",
            PointerTool::Drag => {
                "hold on an obstacle to drag it: it follows the pointer inside the tank at up to c0/10, and stays where you let go (middle button pans)"
            }
        }
    }

    /// What a click at `world` (m) sends.
    pub fn click(self, world: Vec2) -> Option<UiCommand> {
        match self {
            PointerTool::Probe => Some(UiCommand::PinProbe(world)),
            _ => None,
        }
    }

    /// What a right-click sends, given the probe under the pointer (if any).
    pub fn secondary_click(self, probe_under_pointer: Option<u32>) -> Option<UiCommand> {
        match self {
            PointerTool::Probe => probe_under_pointer.map(UiCommand::RemoveProbe),
            _ => None,
        }
    }
}

/// The world point (m) under a pointer at `pointer` (egui points), in a scene area whose
/// top left is `area_min` (points), drawn `size_px` physical pixels large at `ppp` pixels
/// per point through `view`.
pub fn pointer_to_world(view: &crate::render::View, area_min: egui::Pos2, pointer: egui::Pos2, ppp: f32, size_px: [f32; 2]) -> Vec2 {
    let px = (pointer - area_min) * ppp;
    view.screen_to_world(Vec2::new(px.x, px.y), size_px)
}

/// The pointer position (egui points) of a world point (m): [`pointer_to_world`]'s inverse.
pub fn world_to_pointer(view: &crate::render::View, area_min: egui::Pos2, world: Vec2, ppp: f32, size_px: [f32; 2]) -> egui::Pos2 {
    let s = view.world_to_screen(world, size_px);
    area_min + egui::vec2(s.x, s.y) / ppp
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::View;

    #[test]
    fn the_pointer_maps_to_the_world_point_drawn_under_it() {
        // A 2 x 1 m box fitted into 800 x 400 px at 2 px per point, zoomed and panned.
        let mut view = View::fit(Vec2::ZERO, Vec2::new(2.0, 1.0));
        let size_px = [800.0, 400.0];
        view.zoom_about(Vec2::new(100.0, 50.0), 1.7, size_px);
        view.pan_by_pixels(Vec2::new(30.0, -12.0), size_px);
        let area_min = egui::pos2(340.0, 20.0);
        for world in [Vec2::new(0.0, 0.0), Vec2::new(1.3, 0.4), Vec2::new(2.0, 1.0)] {
            let at = world_to_pointer(&view, area_min, world, 2.0, size_px);
            let back = pointer_to_world(&view, area_min, at, 2.0, size_px);
            assert!(back.distance(world) < 1e-5, "{world} -> {at:?} -> {back}");
        }
        // The centre of the area is the view's centre; y grows upward in the world.
        let centre = area_min + egui::vec2(200.0, 100.0);
        assert!(pointer_to_world(&view, area_min, centre, 2.0, size_px).distance(view.centre) < 1e-5);
        let above = pointer_to_world(&view, area_min, centre - egui::vec2(0.0, 10.0), 2.0, size_px);
        assert!(above.y > view.centre.y);
    }

    #[test]
    fn each_tool_has_its_own_key_and_only_the_probe_tool_pins() {
        let keys: std::collections::HashSet<_> = PointerTool::ALL.iter().map(|t| t.key_name()).collect();
        assert_eq!(keys.len(), PointerTool::ALL.len());
        let at = Vec2::new(0.5, 0.25);
        assert_eq!(PointerTool::View.click(at), None);
        assert_eq!(PointerTool::Probe.click(at), Some(UiCommand::PinProbe(at)));
        assert_eq!(PointerTool::Probe.secondary_click(Some(3)), Some(UiCommand::RemoveProbe(3)));
        assert_eq!(PointerTool::Probe.secondary_click(None), None);
    }
}
