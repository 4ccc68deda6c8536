//! A labelled line chart: the building block of most tordyn figures.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::{plot_err, register_font, PALETTE};

/// One curve.
pub struct Series {
    pub label: String,
    pub points: Vec<(f64, f64)>,
    /// Dashed (extrapolated, reference) instead of solid.
    pub dashed: bool,
    /// Markers at the points and no line (table data).
    pub markers: bool,
    /// Palette index; None picks by position.
    pub color: Option<usize>,
}

impl Series {
    pub fn line(label: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Series {
            label: label.into(),
            points,
            dashed: false,
            markers: false,
            color: None,
        }
    }
}

/// Axes of a chart.
pub struct Axes {
    pub title: String,
    pub x_desc: String,
    pub y_desc: String,
    pub x_log: bool,
    pub y_log: bool,
    /// Where the legend goes.
    pub legend: SeriesLabelPosition,
}

impl Axes {
    /// Linear axes with a title and axis descriptions (units in brackets).
    pub fn new(
        title: impl Into<String>,
        x_desc: impl Into<String>,
        y_desc: impl Into<String>,
    ) -> Self {
        Axes {
            title: title.into(),
            x_desc: x_desc.into(),
            y_desc: y_desc.into(),
            x_log: false,
            y_log: false,
            legend: SeriesLabelPosition::UpperRight,
        }
    }

    /// The legend at the upper left instead.
    pub fn legend_left(mut self) -> Self {
        self.legend = SeriesLabelPosition::UpperLeft;
        self
    }

    /// Logarithmic x axis.
    pub fn log_x(mut self) -> Self {
        self.x_log = true;
        self
    }
}

fn bounds(series: &[Series], log: bool, pick: impl Fn(&(f64, f64)) -> f64) -> (f64, f64) {
    let vals = series
        .iter()
        .flat_map(|s| s.points.iter().map(&pick))
        .filter(|v| v.is_finite() && (!log || *v > 0.0));
    let (lo, hi) = vals.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
        (a.min(v), b.max(v))
    });
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    if log {
        (lo / 1.3, hi * 1.3)
    } else {
        let pad = 0.05 * (hi - lo).max(1e-12 * hi.abs().max(1.0));
        (lo - pad, hi + pad)
    }
}

/// Draw a line chart into an area.
pub fn draw_lines(
    area: &DrawingArea<SVGBackend, Shift>,
    axes: &Axes,
    series: &[Series],
) -> anyhow::Result<()> {
    let (x0, x1) = bounds(series, axes.x_log, |p| p.0);
    let (y0, y1) = bounds(series, axes.y_log, |p| p.1);
    macro_rules! render {
        ($chart:expr) => {{
            let mut chart = $chart;
            chart
                .configure_mesh()
                .x_desc(axes.x_desc.as_str())
                .y_desc(axes.y_desc.as_str())
                .label_style(("sans-serif", 14))
                .axis_desc_style(("sans-serif", 15))
                .light_line_style(WHITE.mix(0.0))
                .x_label_formatter(&|v| short(*v))
                .y_label_formatter(&|v| short(*v))
                .draw()
                .map_err(plot_err)?;
            for (i, s) in series.iter().enumerate() {
                let color = PALETTE[s.color.unwrap_or(i) % PALETTE.len()];
                let style = color.stroke_width(2);
                let pts: Vec<(f64, f64)> = s
                    .points
                    .iter()
                    .copied()
                    .filter(|p| {
                        p.0.is_finite()
                            && p.1.is_finite()
                            && (!axes.x_log || p.0 > 0.0)
                            && (!axes.y_log || p.1 > 0.0)
                    })
                    .collect();
                if s.markers {
                    let anno = chart
                        .draw_series(pts.iter().map(|&p| Circle::new(p, 4, color.filled())))
                        .map_err(plot_err)?;
                    if !s.label.is_empty() {
                        anno.label(s.label.clone())
                            .legend(move |(x, y)| Circle::new((x + 10, y), 4, color.filled()));
                    }
                    continue;
                }
                let anno = if s.dashed {
                    chart
                        .draw_series(DashedLineSeries::new(pts.clone(), 7, 5, style))
                        .map_err(plot_err)?
                } else {
                    chart
                        .draw_series(LineSeries::new(pts.clone(), style))
                        .map_err(plot_err)?
                };
                if !s.label.is_empty() {
                    if s.dashed {
                        anno.label(s.label.clone()).legend(move |(x, y)| {
                            EmptyElement::at((x, y))
                                + PathElement::new(vec![(0, 0), (7, 0)], color.stroke_width(2))
                                + PathElement::new(vec![(12, 0), (19, 0)], color.stroke_width(2))
                        });
                    } else {
                        anno.label(s.label.clone()).legend(move |(x, y)| {
                            PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                        });
                    }
                }
            }
            if series.iter().any(|s| !s.label.is_empty()) {
                chart
                    .configure_series_labels()
                    .position(axes.legend.clone())
                    .background_style(WHITE.mix(0.9))
                    .border_style(BLACK.mix(0.4))
                    .label_font(("sans-serif", 13))
                    .draw()
                    .map_err(plot_err)?;
            }
        }};
    }
    macro_rules! builder {
        () => {{
            let mut b = ChartBuilder::on(area);
            b.caption(axes.title.as_str(), ("sans-serif", 19))
                .margin(14)
                .x_label_area_size(44)
                .y_label_area_size(72);
            b
        }};
    }
    match (axes.x_log, axes.y_log) {
        (false, false) => render!(builder!()
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(plot_err)?),
        (true, false) => render!(builder!()
            .build_cartesian_2d((x0..x1).log_scale(), y0..y1)
            .map_err(plot_err)?),
        (false, true) => render!(builder!()
            .build_cartesian_2d(x0..x1, (y0..y1).log_scale())
            .map_err(plot_err)?),
        (true, true) => render!(builder!()
            .build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale())
            .map_err(plot_err)?),
    }
    Ok(())
}

/// A whole SVG of `panels` charts stacked vertically (or side by side with `columns`).
pub fn svg(
    size: (u32, u32),
    columns: usize,
    panels: &[(Axes, Vec<Series>)],
) -> anyhow::Result<String> {
    register_font();
    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, size).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        let rows = panels.len().div_ceil(columns.max(1));
        let areas = root.split_evenly((rows, columns.max(1)));
        for (area, (axes, series)) in areas.iter().zip(panels) {
            draw_lines(area, axes, series)?;
        }
        root.present().map_err(plot_err)?;
    }
    Ok(out)
}

/// Compact tick labels: 0.5, 12, 1.5e3, 2e-5.
pub fn short(v: f64) -> String {
    let a = v.abs();
    if a == 0.0 {
        "0".into()
    } else if !(1e-3..1e5).contains(&a) {
        format!("{v:.0e}")
    } else {
        let s = format!("{v:.4}");
        let s = s.trim_end_matches('0').trim_end_matches('.');
        s.to_string()
    }
}
