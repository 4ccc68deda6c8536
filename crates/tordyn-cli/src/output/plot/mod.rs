//! SVG plots (plotters' SVG backend, text measured with a bundled DejaVu Sans through
//! ab_glyph, so no system font library is needed).

use std::sync::Once;

use anyhow::anyhow;
use plotters::prelude::*;
use plotters::style::FontStyle;
use tordyn_core::modal::ModalAnalysis;
use tordyn_core::Model;

pub mod chart;
pub mod frf;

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

/// Elastic mode shapes along the train, stations marked and labelled.
pub fn mode_shapes_svg(model: &Model, modal: &ModalAnalysis) -> anyhow::Result<String> {
    register_font();
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (1100, 620)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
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
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 22))
            .margin(18)
            .margin_top(70)
            .x_label_area_size(48)
            .y_label_area_size(64)
            .build_cartesian_2d(-0.02 * x_max..1.02 * x_max, -1.15f64..1.15f64)
            .map_err(plot_err)?;
        chart
            .configure_mesh()
            .x_desc("Axial position along the train [m]")
            .y_desc("Normalized twist angle [rad/rad]")
            .label_style(("sans-serif", 15))
            .axis_desc_style(("sans-serif", 16))
            .light_line_style(WHITE.mix(0.0))
            .draw()
            .map_err(plot_err)?;
        // Stations: dashed verticals with names written along them at the top.
        for (name, x) in &modal.stations {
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
                (chart.backend_coord(&(*x, 1.15)).0 - 6, 66),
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
                .map_err(plot_err)?
                .label(format!("mode {}: {:.2} Hz", m.index, m.frequency_hz))
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                });
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerRight)
            .background_style(WHITE.mix(0.9))
            .border_style(BLACK.mix(0.4))
            .label_font(("sans-serif", 14))
            .draw()
            .map_err(plot_err)?;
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
    register_font();
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (900, 600)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        let nodes: Vec<f64> = c
            .refinement
            .iter()
            .map(|l| l.elements_per_segment as f64)
            .collect();
        let errors: Vec<f64> = c
            .refinement
            .iter()
            .flat_map(|l| l.relative_errors.iter().map(|e| e.abs()))
            .filter(|e| *e > 0.0)
            .collect();
        let (x0, x1) = (nodes[0] * 0.8, nodes[nodes.len() - 1] * 1.25);
        let (y0, y1) = (
            errors.iter().copied().fold(f64::INFINITY, f64::min) * 0.5,
            errors.iter().copied().fold(0.0, f64::max) * 2.0,
        );
        let mut chart = ChartBuilder::on(&root)
            .caption(
                format!("{}: FEM error against the exact hybrid model", c.model),
                ("sans-serif", 22),
            )
            .margin(18)
            .x_label_area_size(48)
            .y_label_area_size(80)
            .build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale())
            .map_err(plot_err)?;
        chart
            .configure_mesh()
            .x_desc("Finite elements per shaft segment [-]")
            .y_desc("|f_FEM - f_exact| / f_exact [-]")
            .light_line_style(WHITE.mix(0.0))
            .x_label_formatter(&|v| format!("{v:.0}"))
            .label_style(("sans-serif", 15))
            .axis_desc_style(("sans-serif", 16))
            .y_label_formatter(&|v| format!("{v:.0e}"))
            .draw()
            .map_err(plot_err)?;
        for (i, f) in hybrid_hz.iter().enumerate() {
            let color = PALETTE[i % PALETTE.len()];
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
            chart
                .draw_series(LineSeries::new(points.clone(), color.stroke_width(2)))
                .map_err(plot_err)?
                .label(format!("mode at {f:.2} Hz"))
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                });
            chart
                .draw_series(points.iter().map(|&p| Circle::new(p, 3, color.filled())))
                .map_err(plot_err)?;
        }
        // Reference slope: error proportional to h^2, i.e. to nodes^-2, through the first mode.
        if let Some(first) = c.refinement.first().and_then(|l| l.relative_errors.first()) {
            let e0 = first.abs();
            let reference: Vec<(f64, f64)> = nodes
                .iter()
                .map(|&n| (n, e0 * (nodes[0] / n).powi(2)))
                .collect();
            chart
                .draw_series(DashedLineSeries::new(
                    reference,
                    6,
                    4,
                    BLACK.mix(0.6).stroke_width(1),
                ))
                .map_err(plot_err)?
                .label("O(h^2) reference")
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.mix(0.6)));
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.9))
            .border_style(BLACK.mix(0.4))
            .label_font(("sans-serif", 14))
            .draw()
            .map_err(plot_err)?;
        root.present().map_err(plot_err)?;
    }
    Ok(svg)
}
