//! SVG plots (plotters' SVG backend, text measured with a bundled DejaVu Sans through
//! ab_glyph, so no system font library is needed).

use std::sync::Once;

use anyhow::anyhow;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters::style::FontStyle;
use tordyn_core::modal::ModalAnalysis;
use tordyn_core::Model;

pub mod chart;
pub mod frf;
pub mod locus;
pub mod raster;
pub mod ticks;

static FONT: &[u8] = include_bytes!("../../../assets/DejaVuSans.ttf");
static REGISTER: Once = Once::new();

/// Register the bundled font under the family name used by every plot.
pub fn register_font() {
    REGISTER.call_once(|| {
        // The font is compiled in; failure would be a build defect, not a user error.
        plotters::style::register_font("sans-serif", FontStyle::Normal, FONT)
            .unwrap_or_else(|_| panic!("bundled DejaVuSans.ttf is not a valid font"));
    });
}

/// Distinguishable line colours (Tableau 10).
pub const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
];

pub fn plot_err<E: std::fmt::Debug>(e: E) -> anyhow::Error {
    anyhow!("plotting failed: {e:?}")
}

/// Stations at one axial position share one label, their names joined by " / ".
fn station_labels(stations: &[(String, f64)]) -> Vec<(String, f64)> {
    let mut out: Vec<(String, f64)> = Vec::new();
    for (name, x) in stations {
        match out.last_mut() {
            Some((label, at)) if (*at - *x).abs() <= 1e-12 * x.abs().max(1.0) => {
                *label = format!("{label} / {name}");
            }
            _ => out.push((name.clone(), *x)),
        }
    }
    out
}

/// Elastic mode shapes along the train, stations marked and labelled in full (rotated, the
/// top margin sized to the longest name), the legend beside the plot.
pub fn mode_shapes_svg(model: &Model, modal: &ModalAnalysis) -> anyhow::Result<String> {
    register_font();
    let mut svg = String::new();
    let labels = station_labels(&modal.stations);
    let longest = labels
        .iter()
        .map(|(n, _)| n.chars().count())
        .max()
        .unwrap_or(0) as u32;
    // DejaVu Sans at 12 px: about 7 px a character.
    let top = 40 + 7 * longest;
    {
        let root = SVGBackend::with_string(&mut svg, (1100, 560 + top)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        let (plot, strip) = root.split_horizontally(880);
        let x_max = modal
            .node_positions_m
            .last()
            .copied()
            .unwrap_or(1.0)
            .max(1e-6);
        let elastic: Vec<_> = modal.modes.iter().filter(|m| !m.rigid).take(6).collect();
        let structure = if modal.structural_model == "hybrid" {
            "hybrid model"
        } else {
            "FEM"
        };
        let title = format!(
            "{}: mode shapes ({structure}, rings {})",
            model.name, modal.rings
        );
        root.draw(&Text::new(title, (20, 8), ("sans-serif", 22).into_font()))
            .map_err(plot_err)?;
        let mut chart = ChartBuilder::on(&plot)
            .margin(18)
            .margin_top(top as i32)
            .x_label_area_size(48)
            .y_label_area_size(64)
            .build_cartesian_2d(-0.02 * x_max..1.02 * x_max, -1.15f64..1.15f64)
            .map_err(plot_err)?;
        let x_span = 1.04 * x_max;
        chart
            .configure_mesh()
            .x_desc("Axial position along the train [m]")
            .y_desc("Normalized twist angle [rad/rad]")
            .label_style(("sans-serif", 15))
            .axis_desc_style(("sans-serif", 16))
            .light_line_style(WHITE.mix(0.0))
            .x_label_formatter(&|v| ticks::linear_label(*v, x_span))
            .y_label_formatter(&|v| ticks::linear_label(*v, 2.3))
            .draw()
            .map_err(plot_err)?;
        // Stations: dashed verticals with their names written along them above the plot.
        for (name, x) in &labels {
            chart
                .draw_series(DashedLineSeries::new(
                    vec![(*x, -1.15), (*x, 1.15)],
                    4,
                    4,
                    BLACK.mix(0.35).stroke_width(1),
                ))
                .map_err(plot_err)?;
            let grey = BLACK.mix(0.8);
            let style = TextStyle::from(("sans-serif", 12).into_font())
                .transform(FontTransform::Rotate270)
                .color(&grey);
            root.draw(&Text::new(
                name.clone(),
                (chart.backend_coord(&(*x, 1.15)).0 - 6, top as i32 - 4),
                style,
            ))
            .map_err(plot_err)?;
        }
        chart
            .draw_series(LineSeries::new(
                vec![(0.0, 0.0), (x_max, 0.0)],
                BLACK.mix(0.5),
            ))
            .map_err(plot_err)?;
        for (i, m) in elastic.iter().enumerate() {
            let color = PALETTE[i % PALETTE.len()];
            let points: Vec<(f64, f64)> = modal
                .node_positions_m
                .iter()
                .copied()
                .zip(m.shape.iter().copied())
                .collect();
            chart
                .draw_series(LineSeries::new(points, color.stroke_width(2)))
                .map_err(plot_err)?;
            let y = top as i32 + 10 + 22 * i as i32;
            strip
                .draw(&PathElement::new(
                    vec![(6, y), (30, y)],
                    color.stroke_width(2),
                ))
                .map_err(plot_err)?;
            let style = ("sans-serif", 14)
                .into_font()
                .into_text_style(&strip)
                .pos(Pos::new(HPos::Left, VPos::Center));
            strip
                .draw(&Text::new(
                    format!("mode {}: {:.2} Hz", m.label(), m.frequency_hz),
                    (38, y),
                    style,
                ))
                .map_err(plot_err)?;
        }
        root.present().map_err(plot_err)?;
    }
    Ok(svg)
}

/// FEM relative error of the first elastic modes against the hybrid model, against the number
/// of elements per shaft segment (log-log; h is proportional to its inverse), with an O(h^2)
/// reference slope.
pub fn convergence_svg(
    c: &crate::commands::compare::Comparison,
    hybrid_hz: &[f64],
) -> anyhow::Result<String> {
    use chart::{Axes, Series};
    let mut series = Vec::new();
    for (i, f) in hybrid_hz.iter().enumerate() {
        let points: Vec<(f64, f64)> = c
            .refinement
            .iter()
            .filter_map(|l| {
                l.relative_errors
                    .get(i)
                    .map(|e| (l.elements_per_segment as f64, e.abs()))
            })
            .filter(|p| p.1 > 0.0)
            .collect();
        series.push(Series {
            label: format!("mode at {f:.2} Hz"),
            points: points.clone(),
            dashed: false,
            markers: false,
            color: Some(i),
        });
        series.push(Series {
            label: String::new(),
            points,
            dashed: false,
            markers: true,
            color: Some(i),
        });
    }
    // Reference slope: error proportional to h^2, i.e. to (elements per segment)^-2, through the
    // first mode's coarsest point.
    if let (Some(first), Some(e0)) = (
        c.refinement.first(),
        c.refinement.first().and_then(|l| l.relative_errors.first()),
    ) {
        let n0 = first.elements_per_segment as f64;
        let points = c
            .refinement
            .iter()
            .map(|l| {
                (
                    l.elements_per_segment as f64,
                    e0.abs() * (n0 / l.elements_per_segment as f64).powi(2),
                )
            })
            .collect();
        series.push(Series {
            label: "O(h^2) reference".into(),
            points,
            dashed: true,
            markers: false,
            color: Some(PALETTE.len() - 1),
        });
    }
    let mut axes = Axes::new(
        format!("{}: FEM error against the exact hybrid model", c.model),
        "Finite elements per shaft segment [-]",
        "|f_FEM - f_exact| / f_exact [-]",
    )
    .log_x();
    axes.y_log = true;
    chart::svg((900, 600), 1, &[(axes, series)])
}

#[cfg(test)]
mod tests {
    #[test]
    fn stations_at_one_position_share_one_label() {
        let s = |n: &str, x: f64| (n.to_string(), x);
        let labels = super::station_labels(&[
            s("drive-end", 0.0),
            s("middle-disk", 0.3),
            s("exciter-end", 0.3),
        ]);
        assert_eq!(
            labels,
            [s("drive-end", 0.0), s("middle-disk / exciter-end", 0.3)]
        );
    }
}
