//! Figures of `tordyn control`: a run's histories, the comparison as grouped bars, and the
//! reduction against ring inertia.

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use tordyn_core::model::SensorKind;
use tordyn_core::Model;

use super::runs::{factor_label, Case, Done, Row};
use crate::output::plot::chart::{self, Axes, Series};
use crate::output::plot::{plot_err, register_font, PALETTE};

/// At most this many points per curve (the CSV keeps every recorded sample).
const MAX_POINTS: usize = 4000;

fn decimated(t: &[f64], y: &[f64]) -> Vec<(f64, f64)> {
    let stride = (t.len() / MAX_POINTS).max(1);
    t.iter()
        .zip(y)
        .step_by(stride)
        .map(|(a, b)| (*a, *b))
        .collect()
}

/// Torque sensors, the reference highlighted first; amplifier commands and coil currents;
/// the strategy's diagnostics.
pub fn history_svg(case: &Case<'_>, d: &Done, reference: &str) -> anyhow::Result<String> {
    let h = &d.history;
    let t = &h.history.time_s;
    let title = format!(
        "{}: strategy {} in scenario {}{}",
        case.model.name,
        d.strategy,
        case.scenario.name,
        factor_label(case.factor)
    );
    let mut torques: Vec<Series> = h
        .history
        .sensors
        .iter()
        .enumerate()
        .filter(|(k, _)| matches!(case.model.sensors[*k].kind, SensorKind::Torque { .. }))
        .map(|(_, (name, y))| Series::line(name.clone(), decimated(t, y)))
        .collect();
    if let Some(k) = torques.iter().position(|s| s.label == reference) {
        torques.swap(0, k);
    }
    let mut currents = Vec::new();
    for (j, dm) in case.model.dampers.iter().enumerate() {
        let mut cmd = Series::line(
            format!("{} command", dm.name),
            decimated(t, &h.setpoint_a[j]),
        );
        cmd.dashed = true;
        cmd.color = Some(j);
        let mut actual = Series::line(
            format!("{} coil current", dm.name),
            decimated(t, &h.history.coil_current_a[j]),
        );
        actual.color = Some(j);
        currents.push(cmd);
        currents.push(actual);
    }
    let mut panels = vec![
        (
            Axes::new(
                format!("{title}: torques (mean load included)"),
                "Time [s]",
                "Torque [N m]",
            ),
            torques,
        ),
        (
            Axes::new(
                "Amplifier command and coil current",
                "Time [s]",
                "Current [A]",
            ),
            currents,
        ),
    ];
    if !h.diagnostics.is_empty() {
        panels.push((
            Axes::new(
                format!(
                    "Diagnostics of strategy {} (units in the names)",
                    d.strategy
                ),
                "Time [s]",
                "Value [unit in the legend]",
            ),
            h.diagnostics
                .iter()
                .map(|(n, y)| Series::line(n.clone(), decimated(&h.sample_time_s, y)))
                .collect(),
        ));
    }
    chart::svg((1000, 330 * panels.len() as u32), 1, &panels)
}

/// Grouped bars: per scenario, each strategy's peak dynamic torque at `reference` relative to
/// the passive 0 A run (factor 1, or the first factor of a ring-inertia study).
pub fn comparison_svg(model: &Model, rows: &[Row], reference: &str) -> anyhow::Result<String> {
    let first = rows.first().map_or(1.0, |r| r.ring_inertia_factor);
    let factor = if rows.iter().any(|r| r.ring_inertia_factor == 1.0) {
        1.0
    } else {
        first
    };
    let chosen: Vec<&Row> = rows
        .iter()
        .filter(|r| r.sensor == reference && r.ring_inertia_factor == factor)
        .collect();
    let mut scenarios: Vec<&str> = Vec::new();
    let mut strategies: Vec<&str> = Vec::new();
    for r in &chosen {
        if !scenarios.contains(&r.scenario.as_str()) {
            scenarios.push(&r.scenario);
        }
        if !strategies.contains(&r.strategy.as_str()) {
            strategies.push(&r.strategy);
        }
    }
    let top = chosen
        .iter()
        .filter_map(|r| r.peak_vs_passive)
        .fold(1.0f64, f64::max)
        * 1.15;
    register_font();
    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, (1100, 560)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        // The legend in a strip beside the bars, never over them (a bar may reach the top).
        let longest = strategies.iter().map(|s| s.chars().count()).max();
        let legend_px = longest.map_or(0, |c| (c as u32 * 8 + 40).min(400));
        let (bars_area, strip) = root.split_horizontally(1100 - legend_px);
        let n = scenarios.len().max(1);
        let mut c = ChartBuilder::on(&bars_area)
            .caption(
                format!(
                    "{}: peak dynamic torque at {reference} relative to constant 0 A{}",
                    model.name,
                    factor_label(factor)
                ),
                ("sans-serif", 18),
            )
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(70)
            .build_cartesian_2d(0.0..n as f64, 0.0..top)
            .map_err(plot_err)?;
        let names = scenarios.clone();
        c.configure_mesh()
            .x_desc("Scenario")
            .y_desc("Peak / peak at 0 A [-]")
            .x_labels(n * 2 + 1)
            .x_label_formatter(&|x| {
                let k = x.floor() as usize;
                if (x - k as f64 - 0.5).abs() < 1e-6 && k < names.len() {
                    names[k].to_string()
                } else {
                    String::new()
                }
            })
            .y_label_formatter(&|v| crate::output::plot::ticks::linear_label(*v, top))
            .disable_x_mesh()
            // Major grid lines only: the minor ones are noise between bars.
            .light_line_style(WHITE.mix(0.0))
            .label_style(("sans-serif", 13))
            .axis_desc_style(("sans-serif", 15))
            .draw()
            .map_err(plot_err)?;
        let width = 0.8 / strategies.len().max(1) as f64;
        for (s, name) in strategies.iter().enumerate() {
            let color = PALETTE[s % PALETTE.len()];
            let bars: Vec<Rectangle<(f64, f64)>> = chosen
                .iter()
                .filter(|r| r.strategy == *name)
                .filter_map(|r| {
                    let k = scenarios.iter().position(|x| *x == r.scenario)?;
                    let x0 = k as f64 + 0.1 + s as f64 * width;
                    Some(Rectangle::new(
                        [(x0, 0.0), (x0 + 0.9 * width, r.peak_vs_passive?)],
                        color.filled(),
                    ))
                })
                .collect();
            c.draw_series(bars).map_err(plot_err)?;
            let y = 60 + 20 * s as i32;
            strip
                .draw(&Rectangle::new([(4, y - 5), (16, y + 5)], color.filled()))
                .map_err(plot_err)?;
            let style = ("sans-serif", 13)
                .into_font()
                .into_text_style(&strip)
                .pos(Pos::new(HPos::Left, VPos::Center));
            strip
                .draw(&Text::new(name.to_string(), (22, y), style))
                .map_err(plot_err)?;
        }
        c.draw_series(LineSeries::new(
            [(0.0, 1.0), (n as f64, 1.0)],
            BLACK.stroke_width(1),
        ))
        .map_err(plot_err)?;
        root.present().map_err(plot_err)?;
    }
    Ok(out)
}

/// Per scenario, the reduction `1 - peak / peak at 0 A` against the ring inertia, one curve
/// per strategy.
pub fn ring_inertia_svg(model: &Model, rows: &[&Row], reference: &str) -> anyhow::Result<String> {
    let j0 = model.dampers.first().map_or(1.0, |d| d.ring_inertia_kg_m2);
    let mut scenarios: Vec<&str> = Vec::new();
    for r in rows {
        if !scenarios.contains(&r.scenario.as_str()) {
            scenarios.push(&r.scenario);
        }
    }
    let panels: Vec<(Axes, Vec<Series>)> = scenarios
        .iter()
        .map(|sc| {
            let mut strategies: Vec<&str> = Vec::new();
            for r in rows.iter().filter(|r| r.scenario == *sc) {
                if !strategies.contains(&r.strategy.as_str()) {
                    strategies.push(&r.strategy);
                }
            }
            let series = strategies
                .iter()
                .map(|s| {
                    let mut pts: Vec<(f64, f64)> = rows
                        .iter()
                        .filter(|r| r.scenario == *sc && r.strategy == *s)
                        .filter_map(|r| {
                            Some((j0 * r.ring_inertia_factor, 1.0 - r.peak_vs_passive?))
                        })
                        .collect();
                    pts.sort_by(|a, b| a.0.total_cmp(&b.0));
                    Series::line(s.to_string(), pts)
                })
                .collect();
            (
                Axes::new(
                    format!("{}: scenario {sc}, peak at {reference}", model.name),
                    "Ring inertia of each damper [kg m^2]",
                    "Reduction 1 - peak / peak at 0 A [-]",
                ),
                series,
            )
        })
        .collect();
    chart::svg((1000, 340 * panels.len().max(1) as u32), 1, &panels)
}
