//! Where the overlays over the particles go, so that none covers another: the colour
//! bar at the top left, the simulated time at the top right (under the colour bar when
//! the area is too narrow for both on one line), the pause banner at the bottom centre,
//! wrapped to the area's width. Pure geometry, tested at the window sizes users have.

use egui::{Pos2, Rect, Vec2};

/// The colour bar's frame (a 300 px bar, its label and tick labels, the popup frame's
/// margins), points.
pub const COLOR_BAR_SIZE: Vec2 = Vec2::new(316.0, 76.0);
/// The time readout ("t = 12.3456 s", monospace 14), points.
pub const TIME_SIZE: Vec2 = Vec2::new(130.0, 18.0);
/// Margin from the area's edges and between overlays, points.
pub const MARGIN: f32 = 12.0;
/// Height of one line of the pause banner (16 pt text in a frame), points.
pub const BANNER_LINE: f32 = 22.0;

/// The overlays' rectangles in the central area `area`, for a banner whose text is
/// `banner_text_width` points wide on one line (0: no banner).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OverlayLayout {
    pub color_bar: Rect,
    pub time: Rect,
    /// The banner's frame; its text wraps at `banner.width() - 2 MARGIN`.
    pub banner: Option<Rect>,
}

pub fn layout(area: Rect, banner_text_width: f32) -> OverlayLayout {
    let color_bar = Rect::from_min_size(area.left_top() + Vec2::splat(MARGIN), COLOR_BAR_SIZE);
    let beside = area.width() >= MARGIN + COLOR_BAR_SIZE.x + MARGIN + TIME_SIZE.x + MARGIN;
    let time = if beside {
        Rect::from_min_size(Pos2::new(area.right() - MARGIN - TIME_SIZE.x, area.top() + MARGIN), TIME_SIZE)
    } else {
        Rect::from_min_size(Pos2::new(color_bar.left(), color_bar.bottom() + MARGIN), TIME_SIZE)
    };
    let banner = (banner_text_width > 0.0).then(|| {
        let max_width = (area.width() - 2.0 * MARGIN).max(1.0);
        let text_width = (max_width - 2.0 * MARGIN).max(1.0);
        let lines = (banner_text_width / text_width).ceil().max(1.0);
        let width = (banner_text_width + 2.0 * MARGIN).min(max_width);
        let height = lines * BANNER_LINE + MARGIN;
        Rect::from_min_size(Pos2::new(area.center().x - 0.5 * width, area.bottom() - MARGIN - height), Vec2::new(width, height))
    });
    OverlayLayout { color_bar, time, banner }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The central area of a window of `w` x `h` points with the app's default side
    /// panels (340 left, 400 right).
    fn central(w: f32, h: f32) -> Rect {
        Rect::from_min_max(Pos2::new(340.0, 0.0), Pos2::new(w - 400.0, h))
    }

    #[test]
    fn nothing_overlaps_at_1280x800_or_1920x1080_and_everything_stays_inside() {
        // The blow-up banner's text is about 330 points wide at 16 pt; a long one wraps.
        for (w, h) in [(1280.0, 800.0), (1920.0, 1080.0), (1480.0, 860.0), (1100.0, 700.0)] {
            for banner in [330.0, 1400.0] {
                let area = central(w, h);
                let l = layout(area, banner);
                let b = l.banner.expect("a banner");
                let rects = [("colour bar", l.color_bar), ("time", l.time), ("banner", b)];
                for (i, (n1, r1)) in rects.iter().enumerate() {
                    assert!(area.contains_rect(*r1), "{w}x{h}: {n1} {r1:?} outside {area:?}");
                    for (n2, r2) in &rects[i + 1..] {
                        assert!(!r1.intersects(*r2), "{w}x{h}, banner {banner}: {n1} {r1:?} overlaps {n2} {r2:?}");
                    }
                }
            }
        }
    }

    #[test]
    fn the_time_goes_under_the_colour_bar_when_the_area_is_narrow() {
        let wide = layout(central(1920.0, 1080.0), 0.0);
        assert_eq!(wide.time.top(), wide.color_bar.top());
        let narrow = layout(central(1150.0, 800.0), 0.0);
        assert!(narrow.time.top() > narrow.color_bar.bottom());
        assert!(narrow.banner.is_none());
    }
}
