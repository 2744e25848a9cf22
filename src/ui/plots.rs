//! Live plots of the scene's probes against their reference: the drop's
//! semi-axes against the exact ODE with the running error, the hydrostatic band
//! pressure against rho0 g depth, the dam-break front against Martin & Moyce (1952),
//! each point probe (against its measured curve where it has one: Lobovsky et al. 2014),
//! and the pressure noise and lowest interior pressure (docs/pressure.md).
//!
//! The probes need the particle data on the host. The GPU solver's state stays on the
//! GPU (it is drawn from there), so the app reads it back every few frames, not every
//! frame, and appends one row here each time (see `app::lab::PROBE_EVERY_FRAMES`).

use super::line_plot::{line_plot, Series, Style};
use crate::scene::reference::{point_reference, MartinMoyce};
use crate::scene::{Case, PointQuantity, PointReference};
use egui::Color32;

/// Probe rows recorded during a run: `[t, probes...]` in the order of `names`
/// (`probe::Probes::names`).
#[derive(Debug, Clone, Default)]
pub struct ProbeHistory {
    pub case: Case,
    pub names: Vec<String>,
    pub rows: Vec<Vec<f64>>,
    /// The point probes: name, quantity, measured curve.
    pub points: Vec<(String, PointQuantity, Option<PointReference>)>,
    /// rho0 |g| H (Pa) and sqrt(H/|g|) (s), `Probes::scales` (0 without gravity).
    pub scales: (f64, f64),
    /// A dam break's Martin & Moyce data for its column shape (`Probes::martin_moyce`).
    pub martin_moyce: Option<MartinMoyce>,
}

/// Colours of the simulated and the reference series.
const SIM_COLOR: Color32 = Color32::from_rgb(90, 170, 255);
const SIM_COLOR_2: Color32 = Color32::from_rgb(255, 170, 60);
const REF_COLOR: Color32 = Color32::from_rgb(230, 230, 230);
const WARN_COLOR: Color32 = Color32::from_rgb(220, 90, 90);

impl ProbeHistory {
    pub fn new(case: Case, names: Vec<String>) -> Self {
        Self { case, names, rows: Vec::new(), points: Vec::new(), scales: (0.0, 0.0), martin_moyce: None }
    }

    /// The history of a scene's probes, point probes and their references included.
    pub fn for_probes(case: Case, probes: &crate::probe::Probes) -> Self {
        let points = probes.points.probes.iter().map(|p| (p.name.clone(), p.quantity, p.reference)).collect();
        Self { points, scales: probes.scales(), martin_moyce: probes.martin_moyce(), ..Self::new(case, probes.names()) }
    }

    /// Appends a row measured at `t_secs` (values in the order of `names`). A row at
    /// or before the last one's time (after a restore) drops the rows it replaces.
    pub fn push(&mut self, t_secs: f64, values: &[f64]) {
        debug_assert_eq!(values.len(), self.names.len());
        while self.rows.last().is_some_and(|r| r[0] >= t_secs) {
            self.rows.pop();
        }
        let mut row = Vec::with_capacity(values.len() + 1);
        row.push(t_secs);
        row.extend_from_slice(values);
        self.rows.push(row);
    }

    /// Keeps the rows up to `t_secs` (a restored state's time).
    pub fn truncate_after(&mut self, t_secs: f64) {
        self.rows.retain(|r| r[0] <= t_secs);
    }

    fn column(&self, name: &str) -> Option<usize> {
        self.names.iter().position(|n| *n == name).map(|i| i + 1)
    }

    /// (x, y) pairs of two columns ("t" is the time), y scaled by `scale`.
    pub fn pairs(&self, x: &str, y: &str, scale: f64) -> Vec<[f64; 2]> {
        let xi = if x == "t" { Some(0) } else { self.column(x) };
        match (xi, self.column(y)) {
            (Some(xi), Some(yi)) => self.rows.iter().map(|r| [r[xi], r[yi] * scale]).collect(),
            _ => Vec::new(),
        }
    }

    /// The latest value of a probe.
    pub fn last(&self, name: &str) -> Option<f64> {
        let c = self.column(name)?;
        self.rows.last().map(|r| r[c])
    }

    /// The relative error (sim - ref) / ref of two columns at the last row and its
    /// largest magnitude over all rows.
    pub fn relative_error(&self, sim: &str, reference: &str) -> Option<(f64, f64)> {
        let (s, r) = (self.column(sim)?, self.column(reference)?);
        let rel = |row: &Vec<f64>| if row[r] != 0.0 { (row[s] - row[r]) / row[r] } else { 0.0 };
        let last = rel(self.rows.last()?);
        let max = self.rows.iter().map(|row| rel(row).abs()).fold(0.0, f64::max);
        Some((last, max))
    }

    /// Dam break: rms of Z_sim - Z_exp over the Martin & Moyce points the run has
    /// covered, and how many (the run's `front_rms_err`, so far).
    pub fn dam_front_rms(&self) -> Option<(f64, usize)> {
        let table: Vec<(f64, f64)> = self.pairs("T", "front_over_width", 1.0).into_iter().map(|[t, z]| (t, z)).collect();
        let diffs = crate::probe::compare(self.martin_moyce?.front, &table, (f64::NEG_INFINITY, f64::INFINITY));
        crate::probe::rms_difference(&diffs).map(|rms| (rms, diffs.len()))
    }
}

/// The plots for the scene's case, stacked.
pub fn probe_plots_ui(ui: &mut egui::Ui, history: &ProbeHistory) {
    let height = 190.0;
    match history.case {
        Case::Drop => drop_plots_ui(ui, history, height),
        Case::Hydrostatic => hydrostatic_plot_ui(ui, history, height),
        Case::DamBreak => dam_break_plot_ui(ui, history, height),
        Case::Custom => {
            ui.label("A custom scene has no case reference: its point probes (against their measured curves, where they have one) and the common probes are below.");
        }
    }
    for (name, quantity, reference) in &history.points {
        ui.add_space(6.0);
        point_plot_ui(ui, history, name, *quantity, *reference, 0.8 * height);
    }
    ui.add_space(6.0);
    let (p_scale, _) = history.scales;
    if let (Some(noise), Some(low)) = (history.last("pressure_noise"), history.last("min_interior_pressure")) {
        let rel = |v: f64| if p_scale > 0.0 { format!(" ({:.3} rho g H)", v / p_scale) } else { String::new() };
        ui.label(format!("pressure noise {:.3} kPa{}; lowest interior pressure {:.2} kPa{}", noise * 1e-3, rel(noise), low * 1e-3, rel(low)))
            .on_hover_text("rms of each particle's pressure minus its neighbours' linear fit; the lowest pressure away from the free surface and walls (docs/pressure.md)");
    }
    ui.label("max |rho/rho0 - 1| against WCSPH's 1 % target");
    let t_end = history.rows.last().map_or(1.0, |r| r[0]);
    line_plot(
        ui,
        0.7 * height,
        "t (s)",
        "%",
        &[
            Series::new("max density error", history.pairs("t", "max_density_error", 100.0), SIM_COLOR, Style::Solid),
            Series::new("1 %", vec![[0.0, 1.0], [t_end, 1.0]], WARN_COLOR, Style::Dashed),
        ],
    );
}

/// One point probe: against its measured curve in p / (rho0 g H) and t sqrt(g/H) where
/// it has one, else its value against t.
fn point_plot_ui(ui: &mut egui::Ui, h: &ProbeHistory, name: &str, quantity: PointQuantity, reference: Option<PointReference>, height: f32) {
    let (p_scale, t_scale) = h.scales;
    match reference {
        Some(r) if p_scale > 0.0 && t_scale > 0.0 => {
            ui.strong(format!("{name}: wall pressure against Lobovsky et al. (2014)"));
            let sim: Vec<[f64; 2]> = h.pairs("t", name, 1.0 / p_scale).into_iter().map(|[t, p]| [t / t_scale, p]).collect();
            let curve: Vec<[f64; 2]> = point_reference(r).iter().map(|&(t, p)| [t, p]).collect();
            line_plot(
                ui,
                height,
                "t sqrt(g/H)",
                "p / (rho g H)",
                &[
                    Series::new(format!("{name} (SPH)"), sim, SIM_COLOR, Style::Solid),
                    Series::new("experiment", curve, REF_COLOR, Style::Dashed),
                ],
            );
        }
        _ => {
            let (unit, scale) = match quantity {
                PointQuantity::Pressure => ("kPa", 1e-3),
                PointQuantity::Density => ("kg/m^2", 1.0),
                _ => ("m/s", 1.0),
            };
            ui.strong(format!("{name}: {}", quantity.name()));
            line_plot(ui, height, "t (s)", unit, &[Series::new(name, h.pairs("t", name, scale), SIM_COLOR, Style::Solid)]);
        }
    }
}

/// The pinned probes: for each, its position, latest reading and a remove button, then
/// its pressure, density and speed against t; an export button for all.
pub fn pinned_probes_ui(ui: &mut egui::Ui, pinned: &crate::app::pinned::PinnedProbes, panel: &mut super::Panel) {
    ui.horizontal(|ui| {
        ui.strong(format!("Pinned probes ({})", pinned.len()));
        if ui
            .button("Export CSV")
            .on_hover_text("Every reading of every probe, beside the screenshots (sphlab-SCENE-TIME-probes.csv)")
            .clicked()
        {
            panel.send(super::UiCommand::ExportProbes(None));
        }
        if ui.button("Remove all").clicked() {
            panel.send(super::UiCommand::ClearProbes);
        }
    });
    for probe in &pinned.probes {
        ui.add_space(4.0);
        ui.horizontal(|ui| {
            ui.label(format!("#{} at ({:.3}, {:.3}) m", probe.id, probe.at.x, probe.at.y));
            if ui.small_button("x").on_hover_text("Remove this probe (or right-click it with the probe tool)").clicked() {
                panel.send(super::UiCommand::RemoveProbe(probe.id));
            }
        });
        if let Some(r) = probe.last() {
            ui.label(
                egui::RichText::new(format!("p {:.3} kPa, rho {:.2} kg/m^2, |v| {:.3} m/s", r.pressure * 1e-3, r.density, r.speed)).small(),
            );
        }
        let series = |f: fn(&crate::app::pinned::PinnedRow) -> f64| probe.rows.iter().map(|r| [r.t_secs, f(r)]).collect::<Vec<_>>();
        let name = format!("#{}", probe.id);
        for (unit, points, color) in [
            ("p (kPa)", series(|r| r.pressure * 1e-3), SIM_COLOR),
            ("rho (kg/m^2)", series(|r| r.density), SIM_COLOR_2),
            ("|v| (m/s)", series(|r| r.speed), REF_COLOR),
        ] {
            line_plot(ui, 80.0, "t (s)", unit, &[Series::new(name.clone(), points, color, Style::Solid)]);
        }
    }
}

/// Times in ms, for the drop's millisecond run.
fn in_ms(v: Vec<[f64; 2]>) -> Vec<[f64; 2]> {
    v.into_iter().map(|[t, y]| [t * 1e3, y]).collect()
}

fn drop_plots_ui(ui: &mut egui::Ui, h: &ProbeHistory, height: f32) {
    ui.strong("Elliptical drop: semi-axes against the exact ODE");
    if let (Some((b_now, b_max)), Some((a_now, a_max))) =
        (h.relative_error("semi_major", "semi_major_exact"), h.relative_error("semi_minor", "semi_minor_exact"))
    {
        ui.label(format!(
            "b error now {:+.3} % (max {:.3} %); a error now {:+.3} % (max {:.3} %)",
            100.0 * b_now,
            100.0 * b_max,
            100.0 * a_now,
            100.0 * a_max
        ));
    }
    line_plot(
        ui,
        height,
        "t (ms)",
        "m",
        &[
            Series::new("b (SPH)", in_ms(h.pairs("t", "semi_major", 1.0)), SIM_COLOR, Style::Solid),
            Series::new("a (SPH)", in_ms(h.pairs("t", "semi_minor", 1.0)), SIM_COLOR_2, Style::Solid),
            Series::new("exact ODE", in_ms(h.pairs("t", "semi_major_exact", 1.0)), REF_COLOR, Style::Dashed),
            Series::new("", in_ms(h.pairs("t", "semi_minor_exact", 1.0)), REF_COLOR, Style::Dashed),
        ],
    );
    ui.label("centre pressure against the exact p_c");
    line_plot(
        ui,
        0.7 * height,
        "t (ms)",
        "MPa",
        &[
            Series::new("p_c (SPH)", in_ms(h.pairs("t", "centre_pressure", 1e-6)), SIM_COLOR, Style::Solid),
            Series::new("exact", in_ms(h.pairs("t", "centre_pressure_exact", 1e-6)), REF_COLOR, Style::Dashed),
        ],
    );
}

fn hydrostatic_plot_ui(ui: &mut egui::Ui, h: &ProbeHistory, height: f32) {
    ui.strong("Hydrostatic column: band pressure against rho0 g depth");
    if let Some((now, _)) = h.relative_error("band_pressure", "band_pressure_ref") {
        ui.label(format!("band pressure error now {:+.2} %", 100.0 * now));
    }
    line_plot(
        ui,
        height,
        "t (s)",
        "kPa",
        &[
            Series::new("band pressure (SPH)", h.pairs("t", "band_pressure", 1e-3), SIM_COLOR, Style::Solid),
            Series::new("rho0 g depth", h.pairs("t", "band_pressure_ref", 1e-3), REF_COLOR, Style::Dashed),
        ],
    );
}

fn dam_break_plot_ui(ui: &mut egui::Ui, h: &ProbeHistory, height: f32) {
    ui.strong("Dam break: surge front against Martin & Moyce (1952)");
    let Some(m) = h.martin_moyce else {
        ui.label("Martin & Moyce measured columns of height/width n^2 = 1 and 2 (held here); this column has no data: the front alone.");
        line_plot(
            ui,
            height,
            "T = n t sqrt(g/a)",
            "Z = front/a",
            &[Series::new("SPH", h.pairs("T", "front_over_width", 1.0), SIM_COLOR, Style::Solid)],
        );
        return;
    };
    match h.dam_front_rms() {
        Some((rms, n)) => ui.label(format!("n^2 = {}: rms(Z - Z_exp) = {rms:.3} over {n} of {} points", m.n2, m.front.len())),
        None => ui.label(format!("n^2 = {}: Z = x/a against T = n t sqrt(g/a); the first point is at T = {}", m.n2, m.front[0].0)),
    };
    let points = |table: &[(f64, f64)]| -> Vec<[f64; 2]> { table.iter().map(|&(t, z)| [t, z]).collect() };
    line_plot(
        ui,
        height,
        "T = n t sqrt(g/a)",
        "Z = front/a",
        &[
            Series::new("SPH", h.pairs("T", "front_over_width", 1.0), SIM_COLOR, Style::Solid),
            Series::new("Martin & Moyce", points(m.front), REF_COLOR, Style::Markers(4.0)),
        ],
    );
    if let Some(column) = m.column {
        ui.strong("Residual column at the left wall");
        line_plot(
            ui,
            height,
            "tau = t sqrt(g/a)",
            "eta / (n^2 a)",
            &[
                Series::new("SPH", h.pairs("tau", "column_over_height", 1.0), SIM_COLOR, Style::Solid),
                Series::new("Martin & Moyce", points(column), REF_COLOR, Style::Markers(4.0)),
            ],
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_pinned_probes_draw_headless_and_send_nothing_untouched() {
        let scene = crate::scene::load("dam-break", &[]).expect("scene");
        let params = crate::sim::SimParams::from_scene(&scene).expect("params");
        let mut panel = super::super::Panel::new(vec!["dam-break".into()], "dam-break".into(), &scene, &params);
        let mut pinned = crate::app::pinned::PinnedProbes::default();
        pinned.pin(glam::Vec2::new(1.0, 2.0));
        pinned.probes[0].rows =
            (0..4).map(|i| crate::app::pinned::PinnedRow { t_secs: i as f64, pressure: 1e3, density: 1000.0, speed: 0.5 }).collect();
        let ctx = egui::Context::default();
        super::super::install_fonts(&ctx);
        for _ in 0..2 {
            let _ = ctx.run_ui(egui::RawInput::default(), |ui| {
                panel.ui(ui, &super::super::Readouts::default());
                pinned_probes_ui(ui, &pinned, &mut panel);
            });
        }
        assert!(panel.take_commands().is_empty());
    }

    #[test]
    fn history_keeps_time_order_after_a_restore() {
        let mut h = ProbeHistory::new(Case::Hydrostatic, vec!["band_pressure".into(), "band_pressure_ref".into()]);
        for i in 0..5 {
            h.push(i as f64, &[100.0 + i as f64, 100.0]);
        }
        h.push(2.5, &[1.0, 100.0]);
        let t: Vec<f64> = h.rows.iter().map(|r| r[0]).collect();
        assert_eq!(t, vec![0.0, 1.0, 2.0, 2.5]);
        let (now, max) = h.relative_error("band_pressure", "band_pressure_ref").expect("error");
        assert!((now + 0.99).abs() < 1e-12 && (max - 0.99).abs() < 1e-12);
    }

    #[test]
    fn dam_front_rms_compares_the_covered_points() {
        let mut h = ProbeHistory::new(Case::DamBreak, vec!["T".into(), "front_over_width".into()]);
        h.martin_moyce = crate::scene::reference::martin_moyce(2.0);
        assert!(h.dam_front_rms().is_none());
        // The experiment plus 0.1 from T = 0.832 to 1.219: its first two points covered.
        for t in [0.832, 1.0, 1.219] {
            let z = crate::scene::reference::interpolate(&crate::scene::reference::MARTIN_MOYCE_N2_2, t).expect("inside the table") + 0.1;
            h.push(t, &[t, z]);
        }
        let (rms, n) = h.dam_front_rms().expect("covered");
        assert_eq!(n, 2);
        assert!((rms - 0.1).abs() < 1e-9, "{rms}");
    }
}
