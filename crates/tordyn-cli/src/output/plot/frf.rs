//! The (f, d) FRF surface as a heat map (paper Fig. 7), log colour scale with a colour bar.

use plotters::prelude::*;
use tordyn_core::frequency_response::surface::FrfSurface;

use super::chart::short;
use super::{plot_err, raster, register_font};

/// Viridis, 9 stops.
const VIRIDIS: [(u8, u8, u8); 9] = [
    (68, 1, 84),
    (71, 44, 122),
    (59, 81, 139),
    (44, 113, 142),
    (33, 144, 141),
    (39, 173, 129),
    (92, 200, 99),
    (170, 220, 50),
    (253, 231, 37),
];

fn colour(t: f64) -> RGBColor {
    let t = t.clamp(0.0, 1.0) * (VIRIDIS.len() - 1) as f64;
    let i = (t.floor() as usize).min(VIRIDIS.len() - 2);
    let u = t - i as f64;
    let mix = |a: u8, b: u8| (a as f64 + u * (b as f64 - a as f64)).round() as u8;
    let (a, b) = (VIRIDIS[i], VIRIDIS[i + 1]);
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// Heat map of |FRF| over frequency (x) and damper coefficient (y). Frequency columns are
/// merged (maximum kept, so no peak is lost) to at most `max_columns` cells.
pub fn surface_svg(
    s: &FrfSurface,
    title: &str,
    value_desc: &str,
    max_columns: usize,
) -> anyhow::Result<String> {
    register_font();
    let nf = s.frequency_hz.len();
    let merge = nf.div_ceil(max_columns.max(1)).max(1);
    let columns: Vec<(f64, f64, Vec<f64>)> = (0..nf)
        .step_by(merge)
        .map(|i0| {
            let i1 = (i0 + merge).min(nf);
            let f0 = s.frequency_hz[i0];
            let f1 = if i1 < nf {
                s.frequency_hz[i1]
            } else {
                s.frequency_hz[nf - 1]
                    + (s.frequency_hz[nf - 1] - s.frequency_hz[nf.saturating_sub(2)]).max(1e-9)
            };
            let maxes = s
                .amplitude
                .iter()
                .map(|row| row[i0..i1].iter().copied().fold(0.0, f64::max))
                .collect();
            (f0, f1, maxes)
        })
        .collect();
    let positive = s
        .amplitude
        .iter()
        .flatten()
        .copied()
        .filter(|v| *v > 0.0 && v.is_finite());
    let (lo, hi) = positive.fold((f64::INFINITY, 0.0f64), |(a, b), v| (a.min(v), b.max(v)));
    let (llo, lhi) = (lo.max(hi * 1e-4).ln(), hi.max(f64::MIN_POSITIVE).ln());
    let t = |v: f64| {
        if lhi > llo {
            (v.max(f64::MIN_POSITIVE).ln() - llo) / (lhi - llo)
        } else {
            0.5
        }
    };
    let nd = s.d_nms_per_rad.len();
    let d_edges: Vec<f64> = (0..=nd)
        .map(|j| match j {
            0 => {
                s.d_nms_per_rad[0]
                    - 0.5
                        * (s.d_nms_per_rad
                            .get(1)
                            .unwrap_or(&(s.d_nms_per_rad[0] + 1.0))
                            - s.d_nms_per_rad[0])
            }
            j if j == nd => {
                s.d_nms_per_rad[nd - 1]
                    + 0.5
                        * (s.d_nms_per_rad[nd - 1] - s.d_nms_per_rad[nd.saturating_sub(2)])
                            .max(1e-9)
            }
            j => 0.5 * (s.d_nms_per_rad[j - 1] + s.d_nms_per_rad[j]),
        })
        .collect();
    let mut out = String::new();
    let mut image = String::new();
    {
        let root = SVGBackend::with_string(&mut out, (1100, 620)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        let (main, bar) = root.split_horizontally(960);
        let (f_min, f_max) = (columns[0].0, columns[columns.len() - 1].1);
        let mut chart = ChartBuilder::on(&main)
            .caption(title, ("sans-serif", 20))
            .margin(14)
            .x_label_area_size(46)
            .y_label_area_size(72)
            .build_cartesian_2d(f_min..f_max, d_edges[0]..d_edges[nd])
            .map_err(plot_err)?;
        // One raster pixel per (frequency column, d) cell, the top row the largest d.
        let mut rgb = Vec::with_capacity(columns.len() * nd * 3);
        for j in (0..nd).rev() {
            for (_, _, maxes) in &columns {
                let RGBColor(r, g, b) = colour(t(maxes[j]).clamp(0.0, 1.0));
                rgb.extend_from_slice(&[r, g, b]);
            }
        }
        let (left, top) = chart.backend_coord(&(f_min, d_edges[nd]));
        let (right, bottom) = chart.backend_coord(&(f_max, d_edges[0]));
        image += &raster::svg_image(
            columns.len() as u32,
            nd as u32,
            &rgb,
            (
                left as f64,
                top as f64,
                (right - left) as f64,
                (bottom - top) as f64,
            ),
        );
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc("Excitation frequency [Hz]")
            .y_desc("Damper viscous coefficient d [N m s/rad]")
            .label_style(("sans-serif", 14))
            .axis_desc_style(("sans-serif", 15))
            .x_label_formatter(&|v| short(*v))
            .y_label_formatter(&|v| short(*v))
            .draw()
            .map_err(plot_err)?;
        let mut cb = ChartBuilder::on(&bar)
            .margin_top(50)
            .margin_bottom(60)
            .margin_right(60)
            .y_label_area_size(0)
            .right_y_label_area_size(56)
            .build_cartesian_2d(
                0.0..1.0,
                (lo.max(hi * 1e-4)..hi)
                    .log_scale()
                    .with_key_points(super::ticks::log_ticks(lo.max(hi * 1e-4), hi)),
            )
            .map_err(plot_err)?;
        // The colour bar: one column of pixels, the top the largest value.
        let steps = 256u32;
        let bar_rgb: Vec<u8> = (0..steps)
            .rev()
            .flat_map(|k| {
                let RGBColor(r, g, b) = colour(k as f64 / (steps - 1) as f64);
                [r, g, b]
            })
            .collect();
        let (vlo, vhi) = (llo.exp(), lhi.exp());
        let (bl, bt) = cb.backend_coord(&(0.0, vhi));
        let (br, bb) = cb.backend_coord(&(1.0, vlo));
        image += &raster::svg_image(
            1,
            steps,
            &bar_rgb,
            (bl as f64, bt as f64, (br - bl) as f64, (bb - bt) as f64),
        );
        cb.configure_mesh()
            .disable_mesh()
            .disable_x_axis()
            .y_desc(value_desc)
            .label_style(("sans-serif", 13))
            .axis_desc_style(("sans-serif", 14))
            .y_label_formatter(&|v| super::ticks::log_label(*v))
            .draw()
            .map_err(plot_err)?;
        root.present().map_err(plot_err)?;
    }
    // The images go first in the document, under the axes plotters drew.
    Ok(match out.find("<rect") {
        Some(k) => {
            let after_background = out[k..].find("/>").map_or(k, |e| k + e + 2);
            let mut svg = out;
            svg.insert_str(after_background, &format!("\n{image}"));
            svg
        }
        None => super::chart::append_svg(out, &image),
    })
}
