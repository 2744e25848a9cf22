//! `converge.png`: one panel per measure, its value against dx on linear axes from
//! dx = 0, the levels as dots, Richardson's extrapolated value as a ring at dx = 0 and
//! the fine level's GCI as a bar about its dot. Errors against the reference come
//! first; at most `MAX_PANELS` panels (converge.csv holds every measure).

use super::{short, Measure, Study};
use crate::sweep::plot::{text_width, Canvas};

const PANEL_W: f64 = 330.0;
const PANEL_H: f64 = 230.0;
const COLS: usize = 4;
const MAX_PANELS: usize = 16;
const INK: [u8; 3] = [30, 30, 30];
const FAINT: [u8; 3] = [120, 120, 120];
const GRID: [u8; 3] = [228, 228, 228];
const DOT: [u8; 3] = [31, 119, 180];
const LIMIT: [u8; 3] = [214, 39, 40];

/// The measures drawn, in order: those with an extrapolation first, errors before values.
fn chosen(study: &Study) -> Vec<(&String, &Measure)> {
    let mut list: Vec<(&String, &Measure)> = study.measures.iter().filter(|(_, m)| m.values.iter().flatten().count() >= 2).collect();
    list.sort_by_key(|(name, m)| (m.extrapolated.is_none(), !name.ends_with("_err"), name.starts_with("final_")));
    list.truncate(MAX_PANELS);
    list
}

pub fn converge_png(study: &Study) -> Vec<u8> {
    let list = chosen(study);
    let rows = list.len().div_ceil(COLS).max(1);
    let mut c = Canvas::new((PANEL_W as usize) * COLS, 40 + (PANEL_H as usize) * rows);
    let dxs: Vec<f64> = study.levels.iter().map(|l| l.dx).collect();
    let title = format!(
        "{}: each measure against dx (m), r = {}, dx = {}; ring: Richardson's limit, bar: GCI",
        study.scene,
        short(study.ratio),
        dxs.iter().map(|d| short(*d)).collect::<Vec<_>>().join(", ")
    );
    c.text(12.0, 12.0, &title, INK);
    if list.is_empty() {
        c.text(12.0, 40.0, "no measure was reported by two levels or more", FAINT);
    }
    for (i, (name, m)) in list.iter().enumerate() {
        let (x0, y0) = ((i % COLS) as f64 * PANEL_W, 40.0 + (i / COLS) as f64 * PANEL_H);
        panel(&mut c, x0, y0, name, m, &dxs);
    }
    c.png()
}

fn panel(c: &mut Canvas, x0: f64, y0: f64, name: &str, m: &Measure, dxs: &[f64]) {
    let (left, right, top, bottom) = (x0 + 62.0, x0 + PANEL_W - 14.0, y0 + 34.0, y0 + PANEL_H - 30.0);
    c.text(x0 + 8.0, y0 + 4.0, name, INK);
    let sub = match (m.observed_order, m.gci_fine_rel) {
        (Some(p), Some(g)) => format!("order {p:.2}, GCI {:.2} %", 100.0 * g),
        (Some(p), None) => format!("order {p:.2}"),
        _ => m.behaviour.to_string(),
    };
    c.text(x0 + 8.0, y0 + 18.0, &sub, FAINT);
    let mut ys: Vec<f64> = m.values.iter().flatten().copied().collect();
    if let Some(e) = m.extrapolated {
        ys.push(e);
        if let (Some(g), Some(f1)) = (m.gci_fine, m.values.last().copied().flatten()) {
            ys.extend([f1 - g, f1 + g]);
        }
    }
    let (mut lo, mut hi) = ys.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
    if !(hi - lo > 1e-12 * hi.abs().max(lo.abs())) {
        // A constant: a span of 10 % of it (of 1 about 0).
        let pad = if lo == 0.0 { 1.0 } else { 0.05 * lo.abs() };
        (lo, hi) = (lo - pad, hi + pad);
    }
    let pad = 0.08 * (hi - lo);
    let (lo, hi) = (lo - pad, hi + pad);
    let xmax = dxs.iter().copied().fold(0.0, f64::max) * 1.08;
    let px = |dx: f64| left + dx / xmax * (right - left);
    let py = |v: f64| bottom - (v - lo) / (hi - lo) * (bottom - top);
    // Frame, y ticks at the ends and the middle, x ticks at the levels.
    for k in 0..=2 {
        let v = lo + (hi - lo) * k as f64 / 2.0;
        c.line((left, py(v)), (right, py(v)), 1.0, GRID);
        let label = short(v);
        c.text(left - 6.0 - text_width(&label), py(v) - 6.0, &label, FAINT);
    }
    c.line((left, top), (left, bottom), 1.0, INK);
    c.line((left, bottom), (right, bottom), 1.0, INK);
    c.text(left - 3.0, bottom + 7.0, "0", FAINT);
    // Each level's dx, coarse first, where it does not run into the one before.
    let mut free_from = right + 12.0;
    for &dx in dxs {
        c.line((px(dx), bottom), (px(dx), bottom + 4.0), 1.0, INK);
        let label = short(dx);
        let x = (px(dx) - 0.5 * text_width(&label)).min(right - text_width(&label));
        if x + text_width(&label) + 6.0 <= free_from && x > left + 10.0 {
            c.text(x, bottom + 7.0, &label, FAINT);
            free_from = x;
        }
    }
    // The levels, joined coarse to fine.
    let pts: Vec<(f64, f64)> = dxs.iter().zip(&m.values).filter_map(|(&d, v)| v.map(|v| (px(d), py(v)))).collect();
    for w in pts.windows(2) {
        c.line(w[0], w[1], 1.5, DOT);
    }
    for &p in &pts {
        c.disc(p, 4.0, 0.0, DOT);
    }
    if let Some(e) = m.extrapolated {
        if let Some(&fine) = pts.last() {
            c.line(fine, (px(0.0), py(e)), 1.0, LIMIT);
        }
        c.disc((px(0.0), py(e)), 5.0, 2.0, LIMIT);
        if let (Some(g), Some((d, Some(f1)))) = (m.gci_fine, dxs.iter().zip(&m.values).last()) {
            let x = px(*d) + 8.0;
            c.line((x, py(f1 - g)), (x, py(f1 + g)), 2.0, LIMIT);
        }
    }
}
