//! The sweep plot, drawn into an RGB buffer and encoded with the `png` crate (plotters
//! is not in this build's offline registry): log-log axes, one marker per run coloured
//! by a varied key, the Pareto front ringed and joined, a legend on the right.

use super::{describe, short, wrap_words, Plan, SweepRow};
use crate::run::Backend;

const W: usize = 1120;
const H: usize = 660;
const LEFT: f64 = 78.0;
const RIGHT: f64 = 760.0;
const TOP: f64 = 52.0;
const BOTTOM: f64 = 600.0;
const LEGEND_X: f64 = 782.0;

/// Tableau 10.
const PALETTE: [[u8; 3]; 10] = [
    [31, 119, 180],
    [255, 127, 14],
    [44, 160, 44],
    [214, 39, 40],
    [148, 103, 189],
    [140, 86, 75],
    [227, 119, 194],
    [127, 127, 127],
    [188, 189, 34],
    [23, 190, 207],
];
const INK: [u8; 3] = [30, 30, 30];
const GRID: [u8; 3] = [225, 225, 225];
const FAINT: [u8; 3] = [110, 110, 110];

pub struct Canvas {
    pub width: usize,
    pub height: usize,
    pub rgb: Vec<u8>,
}

impl Canvas {
    pub fn new(width: usize, height: usize) -> Self {
        Self { width, height, rgb: vec![255; width * height * 3] }
    }

    /// Blends `color` into pixel (x, y) with coverage `a` in 0..=1.
    fn blend(&mut self, x: i64, y: i64, color: [u8; 3], a: f64) {
        if x < 0 || y < 0 || x as usize >= self.width || y as usize >= self.height || a <= 0.0 {
            return;
        }
        let a = a.min(1.0);
        let i = (y as usize * self.width + x as usize) * 3;
        for (px, &c) in self.rgb[i..i + 3].iter_mut().zip(&color) {
            let old = *px as f64;
            *px = (old + (c as f64 - old) * a).round() as u8;
        }
    }

    /// An anti-aliased segment of width `w` px.
    pub fn line(&mut self, (x0, y0): (f64, f64), (x1, y1): (f64, f64), w: f64, color: [u8; 3]) {
        let r = 0.5 * w;
        let (dx, dy) = (x1 - x0, y1 - y0);
        let len2 = dx * dx + dy * dy;
        let (xa, xb) = ((x0.min(x1) - r - 1.0).floor() as i64, (x0.max(x1) + r + 1.0).ceil() as i64);
        let (ya, yb) = ((y0.min(y1) - r - 1.0).floor() as i64, (y0.max(y1) + r + 1.0).ceil() as i64);
        for y in ya..=yb {
            for x in xa..=xb {
                let (px, py) = (x as f64 + 0.5, y as f64 + 0.5);
                let t = if len2 > 0.0 { (((px - x0) * dx + (py - y0) * dy) / len2).clamp(0.0, 1.0) } else { 0.0 };
                let d = ((px - x0 - t * dx).powi(2) + (py - y0 - t * dy).powi(2)).sqrt();
                self.blend(x, y, color, (r + 0.5 - d).clamp(0.0, 1.0));
            }
        }
    }

    /// A disc of radius `r`, or a ring of width `ring` when `ring` > 0.
    pub fn disc(&mut self, (cx, cy): (f64, f64), r: f64, ring: f64, color: [u8; 3]) {
        for y in (cy - r - 1.0).floor() as i64..=(cy + r + 1.0).ceil() as i64 {
            for x in (cx - r - 1.0).floor() as i64..=(cx + r + 1.0).ceil() as i64 {
                let d = ((x as f64 + 0.5 - cx).powi(2) + (y as f64 + 0.5 - cy).powi(2)).sqrt();
                let outer = (r + 0.5 - d).clamp(0.0, 1.0);
                let a = if ring > 0.0 { outer.min((d - (r - ring) + 0.5).clamp(0.0, 1.0)) } else { outer };
                self.blend(x, y, color, a);
            }
        }
    }

    /// A filled square of half side `r`.
    pub fn square(&mut self, (cx, cy): (f64, f64), r: f64, color: [u8; 3]) {
        for y in (cy - r - 1.0).floor() as i64..=(cy + r + 1.0).ceil() as i64 {
            for x in (cx - r - 1.0).floor() as i64..=(cx + r + 1.0).ceil() as i64 {
                let ax = (r + 0.5 - (x as f64 + 0.5 - cx).abs()).clamp(0.0, 1.0);
                let ay = (r + 0.5 - (y as f64 + 0.5 - cy).abs()).clamp(0.0, 1.0);
                self.blend(x, y, color, ax * ay);
            }
        }
    }

    /// Text with its top-left corner at (x, y); returns its width in px.
    pub fn text(&mut self, x: f64, y: f64, s: &str, color: [u8; 3]) -> f64 {
        let (x0, y0) = (x.round() as i64, y.round() as i64);
        for (k, ch) in s.chars().enumerate() {
            let code = ch as u32;
            let glyph = if (32..=126).contains(&code) { GLYPHS[(code - 32) as usize] } else { GLYPHS[(b'?' - 32) as usize] };
            for (i, c) in glyph.bytes().enumerate() {
                let level = (c as char).to_digit(16).unwrap_or(0);
                if level > 0 {
                    let (gx, gy) = ((i % GLYPH_W) as i64, (i / GLYPH_W) as i64);
                    self.blend(x0 + (k * GLYPH_W) as i64 + gx, y0 + gy, color, level as f64 / 15.0);
                }
            }
        }
        text_width(s)
    }

    pub fn png(&self) -> Vec<u8> {
        let mut out = Vec::new();
        {
            let mut encoder = png::Encoder::new(&mut out, self.width as u32, self.height as u32);
            encoder.set_color(png::ColorType::Rgb);
            encoder.set_depth(png::BitDepth::Eight);
            let mut writer = encoder.write_header().expect("writing a PNG header to memory");
            writer.write_image_data(&self.rgb).expect("writing PNG data to memory");
            writer.finish().expect("finishing a PNG in memory");
        }
        out
    }
}

pub fn text_width(s: &str) -> f64 {
    (s.chars().count() * GLYPH_W) as f64
}

/// A log axis from `lo` to `hi` (both > 0), mapped onto pixels `p0..p1`.
struct LogAxis {
    lo: f64,
    hi: f64,
    p0: f64,
    p1: f64,
}

impl LogAxis {
    /// Spans `values` with a margin of 6 % of the span each side (a factor 2 when
    /// every value is the same).
    fn fit(values: impl Iterator<Item = f64>, p0: f64, p1: f64) -> Self {
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for v in values.filter(|v| *v > 0.0 && v.is_finite()) {
            lo = lo.min(v);
            hi = hi.max(v);
        }
        if !lo.is_finite() {
            (lo, hi) = (0.1, 10.0);
        }
        let (l, h) = (lo.log10(), hi.log10());
        let pad = if h - l < 1e-9 { 0.3 } else { 0.06 * (h - l) };
        Self { lo: 10f64.powf(l - pad), hi: 10f64.powf(h + pad), p0, p1 }
    }

    fn px(&self, v: f64) -> f64 {
        let v = v.max(self.lo * 1e-3);
        self.p0 + (v.log10() - self.lo.log10()) / (self.hi.log10() - self.lo.log10()) * (self.p1 - self.p0)
    }

    /// (value, label) ticks: decades labelled, with 2 and 5 labelled too when the
    /// axis spans under two decades, and 1-9 unlabelled minors; an axis too narrow
    /// for two of those gets evenly spaced labelled ticks (0.23, 0.24, ...).
    fn ticks(&self) -> Vec<(f64, Option<String>)> {
        let span = self.hi.log10() - self.lo.log10();
        let mut out = Vec::new();
        for k in (self.lo.log10().floor() as i32)..=(self.hi.log10().ceil() as i32) {
            for m in 1..=9 {
                let v = m as f64 * 10f64.powi(k);
                if v >= self.lo && v <= self.hi {
                    let labelled = m == 1 || (span < 2.0 && (m == 2 || m == 5)) || (span < 0.7);
                    out.push((v, labelled.then(|| tick_label(v))));
                }
            }
        }
        if out.iter().filter(|t| t.1.is_some()).count() >= 2 {
            return out;
        }
        // A 1-2-5 step giving four to ten ticks.
        let raw = (self.hi - self.lo) / 5.0;
        let k = raw.log10().floor();
        let step = [1.0, 2.0, 5.0, 10.0].iter().map(|m| m * 10f64.powf(k)).find(|s| *s >= raw).unwrap_or(10f64.powf(k + 1.0));
        let digits = (-(step.log10().floor() as i32)).max(0) as usize;
        let mut v = (self.lo / step).ceil() * step;
        let mut linear = Vec::new();
        while v <= self.hi && linear.len() < 20 {
            linear.push((v, Some(format!("{v:.digits$}"))));
            v += step;
        }
        linear
    }
}

/// A tick label: plain decimals from 0.001 to 1e4, else 2e-5 style.
fn tick_label(v: f64) -> String {
    let k = v.log10().floor() as i32;
    if (-3..=4).contains(&k) {
        let digits = (-k).max(0) as usize;
        format!("{v:.digits$}")
    } else {
        let m = v / 10f64.powi(k);
        format!("{}e{k}", (m * 10.0).round() / 10.0)
    }
}

/// The most characters a line of the legend holds.
fn legend_max_chars() -> usize {
    ((W as f64 - LEGEND_X - 8.0) / GLYPH_W as f64) as usize
}

/// `s` cut to the legend's width, ".." marking the cut.
fn clip(s: String) -> String {
    let max_chars = legend_max_chars();
    if s.chars().count() > max_chars {
        format!("{}..", s.chars().take(max_chars - 2).collect::<String>())
    } else {
        s
    }
}

/// What `sweep.png` shows: the sweep's runs, those plotted, the axes they are plotted
/// on and the key their markers are coloured by.
struct SweepPlot<'a> {
    plan: &'a Plan,
    rows: &'a [SweepRow],
    error: &'a str,
    front: &'a [usize],
    /// (row index, wall time, error) of every run that finished with the error.
    ok: Vec<(usize, f64, f64)>,
    x: LogAxis,
    y: LogAxis,
    /// The varied key the markers are coloured by, and its values in order of first
    /// appearance.
    colour_key: usize,
    colour_values: Vec<&'a str>,
}

impl<'a> SweepPlot<'a> {
    /// The points of the runs that finished, their axes and the colour key.
    fn new(plan: &'a Plan, rows: &'a [SweepRow], error: &'a str, front: &'a [usize]) -> Self {
        let ok: Vec<(usize, f64, f64)> = rows
            .iter()
            .enumerate()
            .filter(|(_, r)| r.stopped_early.is_none())
            .filter_map(|(i, r)| r.error(error).map(|e| (i, r.wall_secs, e)))
            .collect();
        let x = LogAxis::fit(ok.iter().map(|p| p.1), LEFT, RIGHT);
        // Zero errors sit on the axis floor: a log axis cannot show them.
        let y = LogAxis::fit(ok.iter().map(|p| p.2), BOTTOM, TOP);

        // Colour key: the first varied key other than dx (dx shows as the x spread).
        let colour_key = plan.keys.iter().position(|k| k != "dx").unwrap_or(0);
        let mut colour_values: Vec<&str> = Vec::new();
        for r in rows {
            if !colour_values.contains(&r.values[colour_key].as_str()) {
                colour_values.push(&r.values[colour_key]);
            }
        }
        Self { plan, rows, error, front, ok, x, y, colour_key, colour_values }
    }

    /// The marker colour of run `r`: its value of the colour key's.
    fn colour_of(&self, r: &SweepRow) -> [u8; 3] {
        PALETTE[self.colour_values.iter().position(|v| *v == r.values[self.colour_key]).unwrap_or(0) % PALETTE.len()]
    }

    /// Where row `i` is plotted, px.
    fn at(&self, i: usize) -> (f64, f64) {
        (self.x.px(self.rows[i].wall_secs), self.y.px(self.rows[i].error(self.error).unwrap_or(0.0)))
    }

    /// Draws the grid, the axes with their ticks and labels, and the title.
    fn draw_frame(&self, c: &mut Canvas) {
        let (x, y) = (&self.x, &self.y);
        for (v, label) in x.ticks() {
            let px = x.px(v);
            if let Some(label) = &label {
                c.line((px, TOP), (px, BOTTOM), 1.0, GRID);
                c.text(px - 0.5 * text_width(label), BOTTOM + 8.0, label, INK);
            }
            c.line((px, BOTTOM), (px, BOTTOM - if label.is_some() { 7.0 } else { 4.0 }), 1.0, INK);
        }
        for (v, label) in y.ticks() {
            let py = y.px(v);
            if let Some(label) = &label {
                c.line((LEFT, py), (RIGHT, py), 1.0, GRID);
                c.text(LEFT - 8.0 - text_width(label), py - 7.0, label, INK);
            }
            c.line((LEFT, py), (LEFT + if label.is_some() { 7.0 } else { 4.0 }, py), 1.0, INK);
        }
        c.line((LEFT, TOP), (LEFT, BOTTOM), 1.2, INK);
        c.line((LEFT, BOTTOM), (RIGHT, BOTTOM), 1.2, INK);
        c.line((LEFT, TOP), (RIGHT, TOP), 1.0, FAINT);
        c.line((RIGHT, TOP), (RIGHT, BOTTOM), 1.0, FAINT);
        let xlabel = "wall time per run, s (log)";
        c.text(0.5 * (LEFT + RIGHT - text_width(xlabel)), BOTTOM + 30.0, xlabel, INK);
        c.text(LEFT, TOP - 20.0, &format!("{} (log)", self.error), INK);
        let title = format!("sweep of {}: {} runs, error against wall time", self.plan.scene_name, self.rows.len());
        c.text(0.5 * (W as f64 - text_width(&title)), 10.0, &title, INK);
    }

    /// Draws the front, joined fastest to slowest, under a marker per plotted run (a disc
    /// for the CPU, a square for the GPU), then rings and numbers the front's points.
    fn draw_runs(&self, c: &mut Canvas) {
        for pair in self.front.windows(2) {
            c.line(self.at(pair[0]), self.at(pair[1]), 2.0, INK);
        }
        for &(i, _, _) in &self.ok {
            let r = &self.rows[i];
            match r.backend {
                Backend::Cpu | Backend::Auto => c.disc(self.at(i), 5.0, 0.0, self.colour_of(r)),
                Backend::Gpu => c.square(self.at(i), 4.5, self.colour_of(r)),
            }
        }
        for (n, &i) in self.front.iter().enumerate() {
            let p = self.at(i);
            c.disc(p, 9.0, 2.0, INK);
            c.text(p.0 + 10.0, p.1 - 16.0, &format!("P{}", n + 1), INK);
        }
    }

    /// Draws the legend's key (the colours, the backends' markers when a GPU ran, what
    /// the front is) from the top; returns the height below it, px.
    fn draw_legend_key(&self, c: &mut Canvas) -> f64 {
        let plan = self.plan;
        let mut ly = TOP;
        c.text(LEGEND_X, ly, &clip(format!("colour: {}", plan.keys[self.colour_key])), INK);
        ly += 20.0;
        for (k, v) in self.colour_values.iter().enumerate() {
            c.disc((LEGEND_X + 8.0, ly + 7.0), 5.0, 0.0, PALETTE[k % PALETTE.len()]);
            c.text(LEGEND_X + 22.0, ly, &clip(v.to_string()), INK);
            ly += 18.0;
        }
        if plan.backends.len() > 1 || plan.backends.contains(&Backend::Gpu) {
            ly += 4.0;
            c.disc((LEGEND_X + 8.0, ly + 7.0), 5.0, 0.0, FAINT);
            c.text(LEGEND_X + 22.0, ly, "cpu", INK);
            c.square((LEGEND_X + 78.0, ly + 7.0), 4.5, FAINT);
            c.text(LEGEND_X + 92.0, ly, "gpu", INK);
            ly += 18.0;
        }
        ly += 12.0;
        c.line((LEGEND_X, ly + 7.0), (LEGEND_X + 16.0, ly + 7.0), 2.0, INK);
        c.disc((LEGEND_X + 8.0, ly + 7.0), 9.0, 2.0, INK);
        c.text(LEGEND_X + 22.0, ly, "Pareto front: no other run", INK);
        ly += 16.0;
        c.text(LEGEND_X + 22.0, ly, "is both faster and more accurate", INK);
        ly += 22.0;
        ly
    }

    /// Draws each front point's settings from height `ly`, wrapped at the legend's width
    /// (a long key list would lose its last values to a clip), then its cost and error;
    /// the points that do not fit are counted on a last line.
    fn draw_front_entries(&self, c: &mut Canvas, mut ly: f64) {
        let (plan, front) = (self.plan, self.front);
        let max_chars = legend_max_chars();
        let bottom = H as f64 - 40.0;
        for (n, &i) in front.iter().enumerate() {
            let r = &self.rows[i];
            let mut what = describe(&plan.keys, &r.values);
            if plan.backends.len() > 1 {
                what.push(' ');
                what.push_str(r.backend.name());
            }
            let lines = wrap_words(&format!("P{} {what}", n + 1), max_chars);
            let height = 15.0 * lines.len() as f64 + 19.0;
            // Room for this entry and, unless it is the last, the "more" line after it.
            let needed = if n + 1 == front.len() { height } else { height + 16.0 };
            if ly + needed > bottom {
                c.text(LEGEND_X, ly, &format!("... and {} more: see pareto.csv", front.len() - n), INK);
                break;
            }
            for line in &lines {
                c.text(LEGEND_X, ly, &clip(line.clone()), INK);
                ly += 15.0;
            }
            let cost = format!("   {:.2} s, error {}", r.wall_secs, short(r.error(self.error).unwrap_or(0.0)));
            c.text(LEGEND_X, ly, &clip(cost), FAINT);
            ly += 19.0;
        }
    }
}

/// Draws `sweep.png`: `error` of every run that finished against its wall time.
pub fn sweep_png(plan: &Plan, rows: &[SweepRow], error: &str, front: &[usize]) -> Vec<u8> {
    let mut c = Canvas::new(W, H);
    let plot = SweepPlot::new(plan, rows, error, front);
    plot.draw_frame(&mut c);
    plot.draw_runs(&mut c);
    let ly = plot.draw_legend_key(&mut c);
    plot.draw_front_entries(&mut c, ly);
    let failed = rows.len() - plot.ok.len();
    if failed > 0 {
        c.text(LEGEND_X, H as f64 - 34.0, &clip(format!("{failed} run(s) stopped early: not plotted")), [190, 30, 30]);
    }
    c.png()
}

const GLYPH_W: usize = 7;

/// ASCII 32..=126, 7 x 14 px cells, one hex digit of coverage per pixel, row by
/// row: Hack Regular (MIT / Bitstream Vera licence, as shipped in
/// epaint_default_fonts) rasterised at 13 px with ab_glyph.
#[rustfmt::skip]
const GLYPHS: [&str; 95] = [
    "00000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000",
    "00000000013000006f100006f100005f100003e000001c00000040000027000006f2000013000000000000000000000000",
    "0000000002020002c1d0002c1d0002b1c00000000000000000000000000000000000000000000000000000000000000000",
    "0000000000000000491c000855804becdd802d1c2115a2c10becddb10c185001c0c1000000000000000000000000000000",
    "00000000007000001f20006cda700e2a0000b9b000018ed50000a3e0030a2e009ceb40000f000000900000000000000000",
    "000000000000002aa1000a258000946701319859822895630410a6a5000b0570005ba20000000000000000000000000000",
    "0000000002420006d99000a5000007900000ad5011692d257a505c857a00ad01adbbc40012000000000000000000000000",
    "00000000002000002c000002c000002b000000000000000000000000000000000000000000000000000000000000000000",
    "00000000006000005900000b300001e000003c000005b000003c000001e000000b4000003a000000600000000000000000",
    "00000000024000000c10000077000004c000001e000000f100000e000003c000008700001d100002400000000000000000",
    "000000000000000007000000a0002b9da90009e40002b3b000520520000000000000000000000000000000000000000000",
    "0000000000000000000000015000001c000001c0007eefee3001c000001c00000150000000000000000000000000000000",
    "00000000000000000000000000000000000000000000000000000000005c100003d400000b100008500000000000000000",
    "0000000000000000000000000000000000000000000abbb700233320000000000000000000000000000000000000000000",
    "000000000000000000000000000000000000000000000000000000000039000006f2000001000000000000000000000000",
    "0000000000002000007900000d200006a00000d300005b00000c400004c00000b500003d00000000000000000000000000",
    "0000000001310005dad200d308902e093d04d2d2e03d2d2e02e074d00c4098004dcc100001000000000000000000000000",
    "00000000002100006f40005dd400042c400000c400000c400000c400000c40007efed00000000000000000000000000000",
    "000000000331001ebcd20120099000008900001d30000b60000a800009800002feeeb00000000000000000000000000000",
    "000000001341000dbbe3000008a00000990009eb100014b7000004e011007c02ecdd300022000000000000000000000000",
    "000000000002000009f200039f2000b1f200760f202c00f207eddfd20111f200000f200000000000000000000000000000",
    "000000002222100dccc300d200000d651000a9ae3000008a000005c01100a903ecdb100121000000000000000000000000",
    "0000000001330003dbb600c500002d153003db8d604f204d02e002e00d305c004dbd400002000000000000000000000000",
    "000000012222203cccdc000009700001e100006a00000c500003e000009800001e20000000000000000000000000000000",
    "0000000002410008dae501f206b00e3079003dcb100b83a703e002e02f206d008ece400012000000000000000000000000",
    "0000000002310009cad202e108904c005d02e108e009cabd000224c00100b700ace9000021000000000000000000000000",
    "0000000000000000000000000000005e200003a10000000000001000006f20000281000000000000000000000000000000",
    "0000000000000000000000000000004a100007f200000100000000000028100006f5000009500004b00000400000000000",
    "000000000000000000000000000100028d305bc6108e5000005bc61000028d300000010000000000000000000000000000",
    "000000000000000000000000000011111107ddddd300000007ddddd3111111000000000000000000000000000000000000",
    "00000000000000000000010000007c71000028da4000008f4028da407c6100010000000000000000000000000000000000",
    "0000000003420009bae4001008900001c50000b800004c00000250000024000007e0000001000000000000000000000000",
    "00000000000000004882009945c14902475a34d9d6c0a4086c0a4076934c8d64a0352209931200049b6000000000000000",
    "00000000012000008f30000c980002d3d000690d200b509701eddeb05b001f1a7000b60000000000000000000000000000",
    "000000002220001fcce401f006c01f006c01fcdd301f227b01f000e21f003f11feec500000000000000000000000000000",
    "0000000000341001dbac00a700100f100002e000003f000001f200000a9002001bdcb00001200000000000000000000000",
    "000000012200004ece9104d01b704d004d04d003f04d003e04d005c04d02c604fec7000000000000000000000000000000",
    "000000002222200ecccb00e300000e300000edcc900e422100e300000e300000eeeee00000000000000000000000000000",
    "000000002222200bdccc10b600000b600000bcbb800b833200b600000b600000b600000000000000000000000000000000",
    "0000000001330004daba00d400204d000006b013306b02bf04d000f00d501f003ccda00001100000000000000000000000",
    "000000012000204d002f04d002f04d002f04fcccf04d224f04d002f04d002f04d002f00000000000000000000000000000",
    "000000002222100bcfc70003e000003e000003e000003e000003e000003e0000defe900000000000000000000000000000",
    "0000000002220000bcf300000d300000d300000d300000d300000e303101f104ecd7000020000000000000000000000000",
    "000000012000214d005d24d04d204d4d2004eea0004e4d5004d04e104d009a04d001e50000000000000000000000000000",
    "000000002100000c400000c400000c400000c400000c400000c400000c400000ceeee30000000000000000000000000000",
    "000000012001218f207f48b70bc488b2ac4879a5c4874e0c487010c487000c487000c40000000000000000000000000000",
    "000000012000204f601e04ec01e04ca41e04c4a1e04c0c3e04c078e04c01ee04c00ae00000000000000000000000000000",
    "0000000001310006dad301e207a03d002e05c001f15c001f13e003e00e408a005ecd200002000000000000000000000000",
    "000000002220001fcde501f106e01f103f11f33ac01fba8101f100001f100001f100000000000000000000000000000000",
    "0000000001310006dad301e207a03d002e05c001f15c001f13e003e00e408a004ecd200004d3000003c200000000000000",
    "000000002210003fbdd203d009a03d007c03e57c503e8aa003d00a703d003e13d000a70000000000000000000000000000",
    "0000000002420008dac702e100103e1000009fa6000026c9000003e013006d01ddde400012000000000000000000000000",
    "000000022222219ccfcc6003e000003e000003e000003e000003e000003e000003e0000000000000000000000000000000",
    "000000002000203e003e03e003e03e003e03e003e03e003e03e003d01e205b007ecd300012000000000000000000000000",
    "0000000110002189000d33d002e00e206a00960a5005a0e1001e4b0000ba700007f3000000000000000000000000000000",
    "00000002000012e200069b400087964d1a5788d3c359b67d12bb2ad00e90db00d60a900000000000000000000000000000",
    "000000011000212e102e10890b6001d8b00005f30000ad80005c1d201d306b099000c50000000000000000000000000000",
    "000000021000116b001e20c4088004c2d1000ad600003e000003e000003e000003e0000000000000000000000000000000",
    "000000012222203cccdf00000b700006c00001e20000a700005c00001d200006feeee20000000000000000000000000000",
    "000000003dcc2004b000004b000004b000004b000004b000004b000004b000004b000004d5510027771000000000000000",
    "000000012000001e10000088000001d10000097000002d000000a6000003d000000b5000004c0000001000000000000000",
    "000000005ccd000001e000001e000001e000001e000001e000001e000001e000001e000255e00037770000000000000000",
    "0000000000200000ae60007a1c303a002b1000000000000000000000000000000000000000000000000000000000000000",
    "000000000000000000000000000000000000000000000000000000000000000000000000000005aaaaa200000000000000",
    "000000002b1000004a00000010000000000000000000000000000000000000000000000000000000000000000000000000",
    "00000000000000000000000231000bbad4001005a004bccc01e204c03d009c00bdc7e00020000000000000000000000000",
    "000000007000000e100000e131000ebae400e504c00e100f00e201f00e605c00eabd300001000000000000000000000000",
    "000000000000000000000000220002dbb800c500100f100000f100000b6001002ccb700001000000000000000000000000",
    "0000000000025000005a000225a008daca02e109a04b005a04c006a01e10aa007dcaa00011000000000000000000000000",
    "000000000000000000000000310005dad501e202d03e999f14c333301d2002004dbca00002100000000000000000000000",
    "00000000004750004d63002892101acda60007800000780000078000007800000780000000000000000000000000000000",
    "000000000000000000000001301006daad00e206d02e003d02e003d00d408d003dc9c000004b00687d4001552000000000",
    "000000007000000e100000e121000eabe400e507a00e104b00e104b00e104b00e104b00000000000000000000000000000",
    "000000000260000039000012100005bc000003c000003c000003c000002e1000008ec00000010000000000000000000000",
    "000000000043000007600002210002ac800000780000078000007800000780000078000008800069e30003520000000000",
    "000000006200000c400000c400200c40a700c5b7000cde1000c68a000c40c600c402e30000000000000000000000000000",
    "00000000774000059900000690000069000006900000690000069000005c000000bd900000000000000000000000000000",
    "00000000000000000000011302106dccbd0682e0c2681d0b3681d0b3681d0b3681d0b30000000000000000000000000000",
    "00000000000000000000001021000e9ae400e507900e204b00e104b00e104b00e104b00000000000000000000000000000",
    "000000000000000000000001310006dad301e206b03d002e03d002e01e307b005dbd300002000000000000000000000000",
    "00000000000000000000001031000ebad400e504c00e101f00e101f00e605b00eabd300e110000e1000005000000000000",
    "000000000000000000000001201006dabb01e208b03d005b03d005b01e209b006dbbb000114b000004b000001400000000",
    "000000000000000000000011031005abbd005e201005b000005a000005a000005a00000000000000000000000000000000",
    "000000000000000000000002310006dad400b4000006d94000026d5001008800bccd200012000000000000000000000000",
    "00000000000000008500002a62103adca6000a500000a500000a50000097000003dc700000000000000000000000000000",
    "00000000000000000000001000100e104b00e104b00e104b00e105b00c409b006eb9b00011000000000000000000000000",
    "00000000000000000000011000104c001e00d206900870c4003d2d0000ca800007f3000000000000000000000000000000",
    "0000000000000000000002000001d2000699514095684e1c22c985d00da2ca00a80c600000000000000000000000000000",
    "00000000000000000000011000201d307a003d4c10007f30000ad60007a1d303d103d10000000000000000000000000000",
    "00000000000000000000011000103d001e10c406a00690b4001e3d00009c700004f200005b00008d400005200000000000",
    "000000000000000000000012221008aada00002d20001c50000a800007b00000ddcc800000000000000000000000000000",
    "0000000000ac40004c000005a000006a00014b60003ad30000079000005a000005b000002e720000252000000000000000",
    "00000000017000002c000002c000002c000002c000002c000002c000002c000002c000002c000002c00000180000000000",
    "000000007c6000002e000000f100000e100000b8200005eb1000d300000f100000f000038d000045100000000000000000",
    "0000000000000000000000000000000000006710523b7a0b27607ea0000000000000000000000000000000000000000000",
];
