//! The pointer tools (issue 12): what a click in the scene does. Every tool pans with a
//! drag and zooms with the wheel; the tool decides what a click (and a right-click)
//! sends. A tool is picked in the panel or by its key; a `--script`'s pointer actions
//! go through [`PointerTool::click`] too, so they send what a click would.
//!
//! A tool appears here only once it works: push/pull, pour, erase and dragging an
//! obstacle join as the solvers gain emitters, sinks and moving obstacles (a variant,
//! its key, and its arm in `click`).

use super::UiCommand;
use glam::Vec2;

/// The tool the pointer acts with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum PointerTool {
    /// Look around: a click does nothing more than pan and zoom do.
    #[default]
    View,
    /// A click pins a probe there (pressure, density, speed plotted live); a right-click
    /// on a probe's marker removes it.
    Probe,
}

impl PointerTool {
    /// In the panel's order; each tool's key is its place, from 1.
    pub const ALL: [PointerTool; 2] = [PointerTool::View, PointerTool::Probe];

    pub fn label(self) -> &'static str {
        match self {
            PointerTool::View => "View",
            PointerTool::Probe => "Probe",
        }
    }

    /// The key that picks it (Escape goes back to View).
    pub fn key(self) -> egui::Key {
        match self {
            PointerTool::View => egui::Key::Num1,
            PointerTool::Probe => egui::Key::Num2,
        }
    }

    /// The key's name, as the panel and the README show it.
    pub fn key_name(self) -> &'static str {
        match self {
            PointerTool::View => "1",
            PointerTool::Probe => "2",
        }
    }

    pub fn help(self) -> &'static str {
        match self {
            PointerTool::View => "drag to pan, scroll to zoom, double-click to fit",
            PointerTool::Probe => "click to pin a probe (pressure, density, speed, plotted on the right); right-click a probe to remove it",
        }
    }

    /// What a click at `world` (m) sends.
    pub fn click(self, world: Vec2) -> Option<UiCommand> {
        match self {
            PointerTool::View => None,
            PointerTool::Probe => Some(UiCommand::PinProbe(world)),
        }
    }

    /// What a right-click sends, given the probe under the pointer (if any).
    pub fn secondary_click(self, probe_under_pointer: Option<u32>) -> Option<UiCommand> {
        match self {
            PointerTool::View => None,
            PointerTool::Probe => probe_under_pointer.map(UiCommand::RemoveProbe),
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
