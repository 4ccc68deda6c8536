//! A labelled line chart: the building block of most tordyn figures.

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::ticks::{linear_label, log_label, log_ticks};
use super::{plot_err, register_font, PALETTE};

/// One curve.
#[derive(Clone)]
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
    /// Text notes at data points (written beside the point).
    pub notes: Vec<((f64, f64), String)>,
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
            notes: Vec::new(),
        }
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
        return (if log { 0.1 } else { 0.0 }, 1.0);
    }
    if log {
        (lo / 1.3, hi * 1.3)
    } else {
        // The span is at least MIN_RELATIVE_SPAN of the values' size: a 0.06 % shift of a
        // natural frequency is drawn as the near-flat line it is, not as a full swing.
        let size = hi.abs().max(lo.abs());
        let span = (hi - lo).max(MIN_RELATIVE_SPAN * size).max(1e-12);
        let mid = 0.5 * (lo + hi);
        let pad = 0.05 * span;
        (mid - 0.5 * span - pad, mid + 0.5 * span + pad)
    }
}

/// Smallest span of a linear axis relative to the largest magnitude it shows.
const MIN_RELATIVE_SPAN: f64 = 0.02;

/// One axis' map from data to pixels, in floating point: the curves are written as SVG
/// polylines with sub-pixel coordinates (plotters rounds to whole pixels: stair-steps when
/// zoomed).
#[derive(Clone, Copy)]
struct AxisMap {
    lo: f64,
    hi: f64,
    log: bool,
    /// Pixel of `lo` and of `hi`.
    p_lo: f64,
    p_hi: f64,
}

impl AxisMap {
    fn pixel(&self, v: f64) -> f64 {
        let t = if self.log {
            (v.ln() - self.lo.ln()) / (self.hi.ln() - self.lo.ln())
        } else {
            (v - self.lo) / (self.hi - self.lo)
        };
        self.p_lo + t * (self.p_hi - self.p_lo)
    }
}

/// An SVG polyline (or markers) of `points` in data coordinates.
fn svg_curve(s: &Series, color: RGBColor, x: AxisMap, y: AxisMap) -> String {
    let RGBColor(r, g, b) = color;
    let pts: Vec<(f64, f64)> = s
        .points
        .iter()
        .filter(|p| {
            p.0.is_finite() && p.1.is_finite() && (!x.log || p.0 > 0.0) && (!y.log || p.1 > 0.0)
        })
        .map(|p| (x.pixel(p.0), y.pixel(p.1)))
        .collect();
    if s.markers {
        return pts
            .iter()
            .map(|(px, py)| {
                format!(
                    "<circle cx=\"{px:.2}\" cy=\"{py:.2}\" r=\"4\" fill=\"rgb({r},{g},{b})\"/>\n"
                )
            })
            .collect();
    }
    let coords: Vec<String> = pts
        .iter()
        .map(|(px, py)| format!("{px:.2},{py:.2}"))
        .collect();
    let dash = if s.dashed {
        " stroke-dasharray=\"7 5\""
    } else {
        ""
    };
    format!(
        "<polyline fill=\"none\" stroke=\"rgb({r},{g},{b})\" stroke-width=\"2\" stroke-linejoin=\"round\"{dash} points=\"{}\"/>\n",
        coords.join(" ")
    )
}

/// The legend in its own strip right of the plot: never over the data.
fn draw_legend(
    area: &DrawingArea<SVGBackend, Shift>,
    series: &[Series],
    top: i32,
) -> anyhow::Result<()> {
    let mut y = top;
    for (i, s) in series.iter().enumerate() {
        if s.label.is_empty() {
            continue;
        }
        let color = PALETTE[s.color.unwrap_or(i) % PALETTE.len()];
        if s.markers {
            area.draw(&Circle::new((18, y), 4, color.filled()))
                .map_err(plot_err)?;
        } else if s.dashed {
            for x0 in [6, 19] {
                area.draw(&PathElement::new(
                    vec![(x0, y), (x0 + 8, y)],
                    color.stroke_width(2),
                ))
                .map_err(plot_err)?;
            }
        } else {
            area.draw(&PathElement::new(
                vec![(6, y), (30, y)],
                color.stroke_width(2),
            ))
            .map_err(plot_err)?;
        }
        let style = ("sans-serif", 13)
            .into_font()
            .into_text_style(area)
            .pos(Pos::new(HPos::Left, VPos::Center));
        area.draw(&Text::new(s.label.clone(), (38, y), style))
            .map_err(plot_err)?;
        y += 20;
    }
    Ok(())
}

/// Width of the legend strip for `series`, px (0 without labels).
fn legend_width(series: &[Series], total: u32) -> u32 {
    let longest = series
        .iter()
        .map(|s| s.label.chars().count())
        .max()
        .unwrap_or(0);
    if longest == 0 {
        return 0;
    }
    ((longest as u32) * 8 + 50).min(total * 2 / 5)
}

/// Largest and smallest title font, px.
const TITLE_PX: f64 = 19.0;
const MIN_TITLE_PX: f64 = 11.0;
/// A title stays on one line down to this size, px; two lines are at most this size.
const ONE_LINE_MIN_PX: f64 = 14.0;
const TWO_LINE_PX: f64 = 16.0;
/// Average advance of a sans-serif character per px of font size (DejaVu Sans, the browsers'
/// sans-serif on Debian, averages 0.55 over mixed text; 0.6 leaves room for wider fonts).
const CHAR_EM: f64 = 0.6;

/// The title in lines that fit `width_px`, and their font size: one line at up to
/// [`TITLE_PX`] (down to [`ONE_LINE_MIN_PX`]), else two lines broken at the separator nearest
/// the middle (", ", ": ", " (", a space), shrunk as far as needed. A title is never clipped
/// at the figure's edge.
pub fn fit_title(title: &str, width_px: f64) -> (f64, Vec<String>) {
    let n = title.chars().count().max(1) as f64;
    let px_for = |chars: f64| (width_px / (CHAR_EM * chars)).min(TITLE_PX);
    if px_for(n) >= ONE_LINE_MIN_PX {
        return (px_for(n).floor(), vec![title.to_string()]);
    }
    let middle = title.len() / 2;
    let split = [", ", ": ", " (", " "]
        .iter()
        .find_map(|sep| {
            title
                .match_indices(sep)
                .map(|(k, _)| k + if *sep == " (" { 1 } else { sep.len() })
                .min_by_key(|k| k.abs_diff(middle))
        })
        .filter(|k| *k > 0 && *k < title.len());
    let Some(k) = split else {
        return (px_for(n).max(MIN_TITLE_PX).floor(), vec![title.to_string()]);
    };
    let lines = vec![
        title[..k].trim_end().to_string(),
        title[k..].trim_start().to_string(),
    ];
    let longest = lines.iter().map(|l| l.chars().count()).max().unwrap_or(1) as f64;
    (
        px_for(longest).clamp(MIN_TITLE_PX, TWO_LINE_PX).floor(),
        lines,
    )
}

fn escape(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// Draw a line chart into an area with a legend strip of `legend` px (panels stacked in one
/// figure share one, so that their axes line up); returns the SVG of its title and curves
/// (written after plotters' output, in the same pixel frame).
fn draw_lines(
    area: &DrawingArea<SVGBackend, Shift>,
    axes: &Axes,
    series: &[Series],
    legend: u32,
) -> anyhow::Result<String> {
    let (x0, x1) = bounds(series, axes.x_log, |p| p.0);
    let (y0, y1) = bounds(series, axes.y_log, |p| p.1);
    let width = area.dim_in_pixel().0;
    let (plot, strip) = area.split_horizontally(width - legend);
    let mut curves = String::new();
    // The title: drawn here, left-aligned over the whole panel (legend strip included).
    let (area_x, area_y) = area.get_pixel_range();
    let (title_px, title_lines) = fit_title(&axes.title, width as f64 - 28.0);
    let title_height = if axes.title.is_empty() {
        0
    } else {
        (title_lines.len() as f64 * (title_px + 4.0)).ceil() as u32
    };
    for (k, line) in title_lines.iter().enumerate() {
        if axes.title.is_empty() {
            break;
        }
        curves += &format!(
            "<text x=\"{}\" y=\"{:.1}\" font-family=\"sans-serif\" font-size=\"{title_px}\" fill=\"#000\">{}</text>\n",
            area_x.start + 14,
            area_y.start as f64 + 12.0 + (k as f64 + 1.0) * (title_px + 4.0) - 4.0,
            escape(line)
        );
    }
    let (x_span, y_span) = (x1 - x0, y1 - y0);
    macro_rules! render {
        ($chart:expr) => {{
            let mut chart = $chart;
            let mut mesh = chart.configure_mesh();
            mesh.x_desc(axes.x_desc.as_str())
                .y_desc(axes.y_desc.as_str())
                .label_style(("sans-serif", 14))
                .axis_desc_style(("sans-serif", 15))
                .light_line_style(WHITE.mix(0.0));
            let x_label = |v: &f64| {
                if axes.x_log {
                    log_label(*v)
                } else {
                    linear_label(*v, x_span)
                }
            };
            let y_label = |v: &f64| {
                if axes.y_log {
                    log_label(*v)
                } else {
                    linear_label(*v, y_span)
                }
            };
            mesh.x_label_formatter(&x_label)
                .y_label_formatter(&y_label)
                .draw()
                .map_err(plot_err)?;
            let (px, py) = chart.plotting_area().get_pixel_range();
            let xm = AxisMap {
                lo: x0,
                hi: x1,
                log: axes.x_log,
                p_lo: px.start as f64,
                p_hi: (px.end - 1) as f64,
            };
            let ym = AxisMap {
                lo: y0,
                hi: y1,
                log: axes.y_log,
                p_lo: (py.end - 1) as f64,
                p_hi: py.start as f64,
            };
            for (i, s) in series.iter().enumerate() {
                let color = PALETTE[s.color.unwrap_or(i) % PALETTE.len()];
                curves += &svg_curve(s, color, xm, ym);
            }
            // A note too close to one already written is left out (no overprinted text).
            let mut placed: Vec<(f64, f64)> = Vec::new();
            for ((x, y), text) in &axes.notes {
                let (mut px, py) = (xm.pixel(*x) + 6.0, ym.pixel(*y) - 4.0);
                // A note that would run past the plot's right edge (into the legend) ends at
                // the edge instead, above its point's line.
                let width = text.chars().count() as f64 * CHAR_EM * 11.0;
                let right = xm.p_hi - 4.0;
                let anchor = if px + width > right {
                    px = right.min(px.max(xm.p_lo + width));
                    "end"
                } else {
                    "start"
                };
                let left = if anchor == "end" { px - width } else { px };
                if placed.iter().any(|(qx, qy)| (left - qx).abs() < 48.0 && (py - qy).abs() < 13.0) {
                    continue;
                }
                placed.push((left, py));
                curves += &format!(
                    "<text x=\"{px:.2}\" y=\"{py:.2}\" text-anchor=\"{anchor}\" font-family=\"sans-serif\" font-size=\"11\" fill=\"#444\">{}</text>\n",
                    escape(text)
                );
            }
            py.start
        }};
    }
    macro_rules! builder {
        () => {{
            let mut b = ChartBuilder::on(&plot);
            b.margin(14)
                .margin_top(14 + title_height)
                .x_label_area_size(44)
                .y_label_area_size(72);
            b
        }};
    }
    let keyed = |lo: f64, hi: f64| log_ticks(lo, hi);
    let top = match (axes.x_log, axes.y_log) {
        (false, false) => render!(builder!()
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(plot_err)?),
        (true, false) => render!(builder!()
            .build_cartesian_2d((x0..x1).log_scale().with_key_points(keyed(x0, x1)), y0..y1)
            .map_err(plot_err)?),
        (false, true) => render!(builder!()
            .build_cartesian_2d(x0..x1, (y0..y1).log_scale().with_key_points(keyed(y0, y1)))
            .map_err(plot_err)?),
        (true, true) => render!(builder!()
            .build_cartesian_2d(
                (x0..x1).log_scale().with_key_points(keyed(x0, x1)),
                (y0..y1).log_scale().with_key_points(keyed(y0, y1))
            )
            .map_err(plot_err)?),
    };
    if legend > 0 {
        let strip_top = strip.get_pixel_range().1.start;
        draw_legend(&strip, series, top - strip_top + 10)?;
    }
    Ok(curves)
}

/// Put `extra` SVG elements at the end of a finished SVG document (above everything drawn).
pub fn append_svg(mut svg: String, extra: &str) -> String {
    if let Some(k) = svg.rfind("</svg>") {
        svg.insert_str(k, extra);
    }
    svg
}

/// A whole SVG of `panels` charts stacked vertically (or side by side with `columns`).
pub fn svg(
    size: (u32, u32),
    columns: usize,
    panels: &[(Axes, Vec<Series>)],
) -> anyhow::Result<String> {
    register_font();
    let mut out = String::new();
    let mut curves = String::new();
    {
        let root = SVGBackend::with_string(&mut out, size).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        let rows = panels.len().div_ceil(columns.max(1));
        let areas = root.split_evenly((rows, columns.max(1)));
        let noted: Vec<Vec<Series>> = panels
            .iter()
            .map(|(axes, series)| note_coinciding(axes, series))
            .collect();
        // One legend width for every panel: their plot areas line up.
        let legend = noted
            .iter()
            .zip(&areas)
            .map(|(series, area)| legend_width(series, area.dim_in_pixel().0))
            .max()
            .unwrap_or(0);
        for ((area, (axes, _)), series) in areas.iter().zip(panels).zip(&noted) {
            curves += &draw_lines(area, axes, series, legend)?;
        }
        root.present().map_err(plot_err)?;
    }
    Ok(append_svg(out, &curves))
}

/// The series with a note in the legend of each that lies on an earlier one (within a
/// thousandth of the axis' span at every point, the same abscissae): drawn later, it hides
/// that one, and a reader would otherwise look for a missing curve.
fn note_coinciding(axes: &Axes, series: &[Series]) -> Vec<Series> {
    let (lo, hi) = bounds(series, axes.y_log, |p| p.1);
    let close = |a: f64, b: f64| {
        if axes.y_log {
            a > 0.0 && b > 0.0 && (a.ln() - b.ln()).abs() <= 1e-3 * (hi.ln() - lo.ln())
        } else {
            (a - b).abs() <= 1e-3 * (hi - lo)
        }
    };
    let mut out = series.to_vec();
    for k in 1..series.len() {
        let b = &series[k];
        if b.points.len() < 2 {
            continue;
        }
        let under = series[..k].iter().find(|a| {
            a.points.len() == b.points.len()
                && a.points
                    .iter()
                    .zip(&b.points)
                    .all(|(p, q)| p.0 == q.0 && close(p.1, q.1))
        });
        if let Some(a) = under {
            out[k].label = format!("{} (on {})", b.label, a.label);
        }
    }
    out
}

/// Compact tick labels without axis context (colour bars): 0.5, 12, 1.5e3, 2e-5.
pub fn short(v: f64) -> String {
    if v > 0.0 {
        log_label(v)
    } else {
        linear_label(v, v.abs())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Issue 33 item 5: a note at the right end of a line ends at the plot's edge (it ran
    /// into the legend); one in the middle starts at its point.
    #[test]
    fn a_note_at_the_right_edge_ends_there() {
        let mut axes = Axes::new("t", "x", "y");
        axes.notes.push(((10.0, 1.0), "supply x2 (100 Hz)".into()));
        axes.notes.push(((5.0, 0.5), "halfway note".into()));
        let series = vec![Series::line("a", vec![(0.0, 0.0), (10.0, 1.0)])];
        let svg = svg((800, 500), 1, &[(axes, series)]).unwrap();
        let note = |t: &str| {
            svg.lines()
                .find(|l| l.contains(t) && l.contains("text-anchor"))
                .unwrap_or_else(|| panic!("no note {t}"))
                .to_string()
        };
        assert!(note("supply x2").contains("text-anchor=\"end\""));
        assert!(note("halfway note").contains("text-anchor=\"start\""));
    }

    /// Issue 33 item 5: a curve drawn over an equal one says so in the legend; one that
    /// differs somewhere does not.
    #[test]
    fn a_curve_hidden_under_another_is_noted_in_the_legend() {
        let axes = Axes::new("t", "x", "y");
        let a = Series::line("i = 0 A", vec![(0.0, 1.0), (1.0, 2.0), (2.0, 3.0)]);
        let b = Series::line("i = 0.5 A", vec![(0.0, 1.0), (1.0, 2.0), (2.0, 3.0)]);
        let c = Series::line("i = 1 A", vec![(0.0, 1.0), (1.0, 2.5), (2.0, 3.0)]);
        let noted = note_coinciding(&axes, &[a, b, c]);
        assert_eq!(noted[0].label, "i = 0 A");
        assert_eq!(noted[1].label, "i = 0.5 A (on i = 0 A)");
        assert_eq!(noted[2].label, "i = 1 A");
    }

    /// Issue 33 item 5: a mode that moves by 0.06 % (54.40 to 54.43 Hz) spans under 3 % of a
    /// linear axis, not all of it; a real swing (0 to 1) keeps its 5 % pads.
    #[test]
    fn a_tiny_relative_change_is_not_autoscaled_into_a_full_swing() {
        let flat = [Series::line("mode 1", vec![(0.0, 54.40), (1.0, 54.43)])];
        let (lo, hi) = bounds(&flat, false, |p| p.1);
        assert!((0.03 / (hi - lo)) < 0.03, "{lo}..{hi}");
        assert!(lo < 54.40 && hi > 54.43);
        let swing = [Series::line("d", vec![(0.0, 0.0), (1.0, 1.0)])];
        let (lo, hi) = bounds(&swing, false, |p| p.1);
        assert!(
            (lo + 0.05).abs() < 1e-12 && (hi - 1.05).abs() < 1e-12,
            "{lo}..{hi}"
        );
    }

    #[test]
    fn titles_fit_the_panel_on_one_or_two_lines() {
        // A short title: one line at the full size.
        assert_eq!(
            fit_title("lab-rig: FEM error", 900.0),
            (TITLE_PX, vec!["lab-rig: FEM error".to_string()])
        );
        // The simulate title that was clipped at both edges: two lines at a comma, each within
        // the width at the chosen size, nothing lost.
        let title = "lab-rig: torque (mean load included) at torque-meter-II, load 2.5 N m at 54.26 Hz (modal, machines drive)";
        let (px, lines) = fit_title(title, 972.0 * 0.72);
        assert_eq!(lines.len(), 2, "{lines:?}");
        assert_eq!(lines.join(" "), title);
        assert!(lines[0].ends_with("torque-meter-II,"), "{lines:?}");
        for l in &lines {
            assert!(
                l.chars().count() as f64 * CHAR_EM * px <= 972.0 * 0.72,
                "{l} at {px}"
            );
        }
        assert!((MIN_TITLE_PX..=TWO_LINE_PX).contains(&px));
        // One word too long for any line: one line at the smallest size (the SVG clips it
        // rather than overprinting).
        let (px, lines) = fit_title(&"x".repeat(300), 300.0);
        assert_eq!((px, lines.len()), (MIN_TITLE_PX, 1));
    }
}
