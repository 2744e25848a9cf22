//! A small line plot for egui: axes with round-number ticks, solid and dashed lines,
//! markers, a legend, and the value under the cursor. (egui_plot has no release for
//! egui 0.38 yet: its 0.38.0 is built on egui 0.37.)

use egui::{Color32, Pos2, Rect, Sense, Shape, Stroke, Vec2};

/// How a series is drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Style {
    Solid,
    Dashed,
    /// Circles of this radius, pt, at each point.
    Markers(f32),
}

/// One series: (x, y) points in plot units.
#[derive(Debug, Clone)]
pub struct Series {
    pub name: String,
    pub points: Vec<[f64; 2]>,
    pub color: Color32,
    pub style: Style,
}

impl Series {
    pub fn new(name: impl Into<String>, points: Vec<[f64; 2]>, color: Color32, style: Style) -> Self {
        Self { name: name.into(), points, color, style }
    }
}

/// Round tick values covering `lo..hi`, about `target` of them: steps of 1, 2 or 5
/// times a power of ten.
pub fn nice_ticks(lo: f64, hi: f64, target: usize) -> Vec<f64> {
    if !(lo.is_finite() && hi.is_finite()) || hi <= lo {
        return Vec::new();
    }
    let raw = (hi - lo) / target.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0].iter().map(|m| m * mag).find(|s| *s >= raw).unwrap_or(10.0 * mag);
    let first = (lo / step).ceil() as i64;
    let last = (hi / step).floor() as i64;
    (first..=last).map(|i| i as f64 * step).collect()
}

/// The data bounds of all series, padded by 5 % (a flat series gets a small span).
pub fn bounds(series: &[Series]) -> Option<([f64; 2], [f64; 2])> {
    let mut lo = [f64::INFINITY; 2];
    let mut hi = [f64::NEG_INFINITY; 2];
    for p in series.iter().flat_map(|s| &s.points).filter(|p| p[0].is_finite() && p[1].is_finite()) {
        for k in 0..2 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    if !lo[0].is_finite() {
        return None;
    }
    for k in 0..2 {
        let span = hi[k] - lo[k];
        let pad = if span > 0.0 { 0.05 * span } else { (lo[k].abs() * 0.05).max(1e-9) };
        lo[k] -= pad;
        hi[k] += pad;
    }
    Some((lo, hi))
}

fn fmt_tick(v: f64, step: f64) -> String {
    if v == 0.0 {
        return "0".into();
    }
    let a = v.abs();
    if !(1e-3..1e5).contains(&a) {
        return format!("{v:.1e}");
    }
    let decimals = (-step.log10().floor()).clamp(0.0, 6.0) as usize;
    format!("{v:.decimals$}")
}

/// Draws a plot of `series` `height` points tall, as wide as the ui.
pub fn line_plot(ui: &mut egui::Ui, height: f32, x_label: &str, y_label: &str, series: &[Series]) {
    let width = ui.available_width().max(120.0);
    let (outer, response) = ui.allocate_exact_size(Vec2::new(width, height), Sense::hover());
    let painter = ui.painter_at(outer);
    let visuals = ui.visuals();
    let text_color = visuals.text_color();
    let weak = visuals.weak_text_color();
    let font = egui::FontId::proportional(11.0);
    let left = 52.0;
    let bottom = 30.0;
    let top = 16.0;
    let plot =
        Rect::from_min_max(Pos2::new(outer.left() + left, outer.top() + top), Pos2::new(outer.right() - 6.0, outer.bottom() - bottom));
    painter.rect_filled(plot, 2.0, visuals.extreme_bg_color);
    painter.text(Pos2::new(plot.center().x, outer.bottom() - 2.0), egui::Align2::CENTER_BOTTOM, x_label, font.clone(), weak);
    painter.text(Pos2::new(outer.left() + 2.0, outer.top() + 2.0), egui::Align2::LEFT_TOP, y_label, font.clone(), weak);
    let Some((lo, hi)) = bounds(series) else {
        painter.text(plot.center(), egui::Align2::CENTER_CENTER, "no data yet", font, weak);
        return;
    };
    let to_screen = |p: [f64; 2]| {
        Pos2::new(
            plot.left() + ((p[0] - lo[0]) / (hi[0] - lo[0])) as f32 * plot.width(),
            plot.bottom() - ((p[1] - lo[1]) / (hi[1] - lo[1])) as f32 * plot.height(),
        )
    };
    let grid = Stroke::new(1.0, visuals.widgets.noninteractive.bg_stroke.color);
    let xt = nice_ticks(lo[0], hi[0], 5);
    let x_step = if xt.len() > 1 { xt[1] - xt[0] } else { hi[0] - lo[0] };
    for x in &xt {
        let s = to_screen([*x, lo[1]]);
        painter.line_segment([Pos2::new(s.x, plot.top()), Pos2::new(s.x, plot.bottom())], grid);
        painter.text(Pos2::new(s.x, plot.bottom() + 2.0), egui::Align2::CENTER_TOP, fmt_tick(*x, x_step), font.clone(), text_color);
    }
    let yt = nice_ticks(lo[1], hi[1], 4);
    let y_step = if yt.len() > 1 { yt[1] - yt[0] } else { hi[1] - lo[1] };
    for y in &yt {
        let s = to_screen([lo[0], *y]);
        painter.line_segment([Pos2::new(plot.left(), s.y), Pos2::new(plot.right(), s.y)], grid);
        painter.text(Pos2::new(plot.left() - 3.0, s.y), egui::Align2::RIGHT_CENTER, fmt_tick(*y, y_step), font.clone(), text_color);
    }
    let drawn = draw_series(&painter.with_clip_rect(plot), series, to_screen);
    // Legend, in the inside corner the data cover least.
    draw_legend(&painter, series, &drawn, plot, &font, text_color);
    // The plot coordinates under the cursor.
    if let Some(pos) = response.hover_pos().filter(|p| plot.contains(*p)) {
        let x = lo[0] + ((pos.x - plot.left()) / plot.width()) as f64 * (hi[0] - lo[0]);
        let yv = lo[1] + ((plot.bottom() - pos.y) / plot.height()) as f64 * (hi[1] - lo[1]);
        painter.line_segment([Pos2::new(pos.x, plot.top()), Pos2::new(pos.x, plot.bottom())], Stroke::new(1.0, weak));
        painter.text(
            Pos2::new(plot.right() - 4.0, plot.top() + 4.0),
            egui::Align2::RIGHT_TOP,
            format!("{}, {}", fmt_tick(x, x_step / 10.0), fmt_tick(yv, y_step / 10.0)),
            font,
            text_color,
        );
    }
}

/// Draws each series' finite points in its style; returns them on screen, for the legend's corner.
fn draw_series(clipped: &egui::Painter, series: &[Series], to_screen: impl Fn([f64; 2]) -> Pos2) -> Vec<Pos2> {
    let mut drawn: Vec<Pos2> = Vec::new();
    for s in series {
        let pts: Vec<Pos2> = s.points.iter().filter(|p| p[0].is_finite() && p[1].is_finite()).map(|p| to_screen(*p)).collect();
        drawn.extend(&pts);
        match s.style {
            Style::Solid if pts.len() > 1 => {
                clipped.add(Shape::line(pts, Stroke::new(1.8, s.color)));
            }
            Style::Dashed if pts.len() > 1 => {
                clipped.extend(Shape::dashed_line(&pts, Stroke::new(1.4, s.color), 6.0, 4.0));
            }
            Style::Markers(r) => {
                for p in pts {
                    clipped.circle_stroke(p, r, Stroke::new(1.5, s.color));
                }
            }
            _ => {}
        }
    }
    drawn
}

/// Draws the named series' legend in the inside corner of `plot` the `drawn` points cover least.
fn draw_legend(painter: &egui::Painter, series: &[Series], drawn: &[Pos2], plot: Rect, font: &egui::FontId, text_color: Color32) {
    let named: Vec<&Series> = series.iter().filter(|s| !s.name.is_empty()).collect();
    let longest = named.iter().map(|s| s.name.chars().count()).max().unwrap_or(0);
    let size = Vec2::new(24.0 + 6.5 * longest as f32, 4.0 + 14.0 * named.len() as f32);
    let corner = legend_corner(drawn, plot, size);
    let mut y = corner.y + 4.0;
    for s in named {
        let x = corner.x + 6.0;
        match s.style {
            Style::Markers(_) => {
                painter.circle_stroke(Pos2::new(x + 7.0, y + 6.0), 3.5, Stroke::new(1.5, s.color));
            }
            Style::Dashed => {
                painter.extend(Shape::dashed_line(
                    &[Pos2::new(x, y + 6.0), Pos2::new(x + 14.0, y + 6.0)],
                    Stroke::new(1.4, s.color),
                    4.0,
                    2.0,
                ));
            }
            Style::Solid => {
                painter.line_segment([Pos2::new(x, y + 6.0), Pos2::new(x + 14.0, y + 6.0)], Stroke::new(1.8, s.color));
            }
        }
        painter.text(Pos2::new(x + 18.0, y), egui::Align2::LEFT_TOP, &s.name, font.clone(), text_color);
        y += 14.0;
    }
}

/// The top-left corner of a legend of `size` in whichever inside corner of `plot` holds
/// the fewest of the drawn `points` (top left, bottom left, bottom right, top right on
/// a tie; the top right last: the cursor's readout goes there).
fn legend_corner(points: &[Pos2], plot: Rect, size: Vec2) -> Pos2 {
    let corners = [
        plot.left_top(),
        Pos2::new(plot.left(), plot.bottom() - size.y),
        Pos2::new(plot.right() - size.x, plot.bottom() - size.y),
        Pos2::new(plot.right() - size.x, plot.top()),
    ];
    let covered = |c: &Pos2| points.iter().filter(|p| Rect::from_min_size(*c, size).contains(**p)).count();
    corners.iter().copied().min_by_key(covered).unwrap_or(plot.left_top())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_legend_avoids_the_data() {
        let plot = Rect::from_min_max(Pos2::new(0.0, 0.0), Pos2::new(200.0, 100.0));
        let size = Vec2::new(60.0, 30.0);
        // Empty: top left. A curve falling from the top left: bottom left is free.
        assert_eq!(legend_corner(&[], plot, size), plot.left_top());
        let falling: Vec<Pos2> = (0..=20).map(|i| Pos2::new(10.0 * i as f32, 5.0 * i as f32)).collect();
        assert_eq!(legend_corner(&falling, plot, size), Pos2::new(0.0, 70.0));
        // Every corner covered but the top right: there.
        let mut three = vec![Pos2::new(5.0, 5.0), Pos2::new(5.0, 95.0), Pos2::new(195.0, 95.0)];
        assert_eq!(legend_corner(&three, plot, size), Pos2::new(140.0, 0.0));
        three.push(Pos2::new(195.0, 5.0));
        assert_eq!(legend_corner(&three, plot, size), plot.left_top(), "a tie goes to the top left");
    }

    #[test]
    fn ticks_are_round_and_inside_the_range() {
        assert_eq!(nice_ticks(0.0, 10.0, 5), vec![0.0, 2.0, 4.0, 6.0, 8.0, 10.0]);
        let t = nice_ticks(0.013, 0.087, 4);
        assert!(t.iter().all(|v| (0.013..=0.087).contains(v)) && t.len() >= 3, "{t:?}");
        assert!(nice_ticks(1.0, 1.0, 5).is_empty());
        assert!(nice_ticks(f64::NAN, 1.0, 5).is_empty());
    }

    #[test]
    fn bounds_skip_non_finite_points_and_pad_flat_series() {
        let s = Series::new("a", vec![[0.0, 1.0], [f64::NAN, 5.0], [2.0, 1.0]], Color32::WHITE, Style::Solid);
        let (lo, hi) = bounds(&[s]).expect("bounds");
        assert!(lo[0] < 0.0 && hi[0] > 2.0 && lo[1] < 1.0 && hi[1] > 1.0 && hi[1] < 2.0);
        assert!(bounds(&[]).is_none());
    }
}
