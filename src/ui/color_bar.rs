//! The colour bar: the field, its unit and its range, drawn with the same Turbo map
//! as the particles (`render::turbo`, the shader's twin).

use crate::render::{turbo, ColorField, ColorRange};
use egui::{Color32, Mesh, Pos2, Rect, Sense, Vec2};

/// Segments of the gradient strip.
const SEGMENTS: usize = 64;

/// A Turbo colour as egui's sRGB `Color32`.
pub fn turbo_color32(x: f32) -> Color32 {
    let [r, g, b] = turbo(x).map(|c| (c * 255.0).round() as u8);
    Color32::from_rgb(r, g, b)
}

/// The bar: a title ("pressure (kPa), auto"), the gradient strip and the range's
/// ends and middle in display units.
pub fn color_bar_ui(ui: &mut egui::Ui, field: ColorField, range: ColorRange, locked: bool) {
    let (unit, scale) = field.display_unit();
    ui.label(egui::RichText::new(format!("{} ({unit}), {}", field.label(), if locked { "locked" } else { "auto" })).strong());
    let width = ui.available_width().clamp(160.0, 360.0);
    let (rect, _) = ui.allocate_exact_size(Vec2::new(width, 14.0), Sense::hover());
    let mut mesh = Mesh::default();
    for i in 0..=SEGMENTS {
        let t = i as f32 / SEGMENTS as f32;
        let x = rect.left() + t * rect.width();
        let c = turbo_color32(t);
        mesh.colored_vertex(Pos2::new(x, rect.top()), c);
        mesh.colored_vertex(Pos2::new(x, rect.bottom()), c);
        if i > 0 {
            let k = 2 * i as u32;
            mesh.add_triangle(k - 2, k - 1, k);
            mesh.add_triangle(k - 1, k + 1, k);
        }
    }
    ui.painter().add(mesh);
    ui.painter().rect_stroke(rect, 0.0, ui.visuals().widgets.noninteractive.bg_stroke, egui::StrokeKind::Outside);
    let fmt = |v: f32| {
        let d = v as f64 * scale;
        if d.abs() >= 1e4 || (d != 0.0 && d.abs() < 1e-2) {
            format!("{d:.3e}")
        } else {
            format!("{d:.3}")
        }
    };
    let labels = Rect::from_min_size(Pos2::new(rect.left(), rect.bottom() + 2.0), Vec2::new(width, 14.0));
    ui.allocate_rect(labels, Sense::hover());
    let font = egui::FontId::proportional(12.0);
    let color = ui.visuals().text_color();
    let painter = ui.painter();
    painter.text(labels.left_top(), egui::Align2::LEFT_TOP, fmt(range.min), font.clone(), color);
    painter.text(labels.center_top(), egui::Align2::CENTER_TOP, fmt(0.5 * (range.min + range.max)), font.clone(), color);
    painter.text(labels.right_top(), egui::Align2::RIGHT_TOP, fmt(range.max), font, color);
}
