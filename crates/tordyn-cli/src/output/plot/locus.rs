//! The root-locus figure of `optimize`: the poles in the complex plane as the damper
//! coefficient d grows (a true root locus, d marked along each branch), beside the natural
//! frequency and the damping ratio against d.

use tordyn_core::control::root_locus::RootLocus;

use super::chart::{self, Axes, Series};
use super::ticks::log_label;

/// The pole of a branch point from `|lambda| / 2 pi` and `zeta = -Re / |lambda|`: real part,
/// 1/s, and damped frequency `Im / 2 pi`, Hz.
pub fn pole(frequency_hz: f64, zeta: f64) -> (f64, f64) {
    let magnitude = 2.0 * std::f64::consts::PI * frequency_hz;
    (
        -zeta * magnitude,
        frequency_hz * (1.0 - zeta * zeta).max(0.0).sqrt(),
    )
}

/// The figure. `band_top_hz` drops branches that start above the band (continuum modes that
/// would squash the axes), `dampers` says which dampers take d (for the axis text).
pub fn root_locus_svg(
    model: &str,
    locus: &RootLocus,
    d0: f64,
    band_top_hz: f64,
    dampers: &str,
) -> anyhow::Result<String> {
    let shown: Vec<(usize, &tordyn_core::control::root_locus::Branch)> = locus
        .branches
        .iter()
        .enumerate()
        .filter(|(k, b)| *k == 0 || b.frequency_hz.first().is_some_and(|f| *f <= band_top_hz))
        .collect();
    let grid = &locus.d_nms_per_rad;
    let line = |v: &[f64]| {
        grid.iter()
            .copied()
            .zip(v.iter().copied())
            .collect::<Vec<_>>()
    };
    let d0_label = format!("d0 = {d0:.3} N m s/rad");
    let vertical = |values: Vec<f64>| {
        let finite = values.into_iter().filter(|v| v.is_finite());
        let (lo, hi) = finite.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
        Series {
            label: d0_label.clone(),
            points: vec![(d0, lo), (d0, hi)],
            dashed: true,
            markers: false,
            color: Some(7),
        }
    };
    let mut freq: Vec<Series> = shown
        .iter()
        .map(|(i, b)| Series::line(format!("mode {}", i + 1), line(&b.frequency_hz)))
        .collect();
    freq.push(vertical(
        shown
            .iter()
            .flat_map(|(_, b)| b.frequency_hz.clone())
            .collect(),
    ));
    let mut zeta: Vec<Series> = shown
        .iter()
        .map(|(i, b)| Series::line(format!("mode {}", i + 1), line(&b.damping_ratio)))
        .collect();
    zeta.push(vertical(
        shown
            .iter()
            .flat_map(|(_, b)| b.damping_ratio.clone())
            .collect(),
    ));
    // The complex plane: each branch, the decades of d and d0 marked on it.
    let mut plane = Axes::new(
        format!("{model}: poles in the complex plane as d grows (d marked along each branch)"),
        "Re(λ) [1/s]",
        "Im(λ) / 2π [Hz]",
    );
    let mut branches = Vec::new();
    let mut decade_marks = Vec::new();
    let mut d0_marks = Vec::new();
    for (i, b) in &shown {
        let poles: Vec<(f64, f64)> = b
            .frequency_hz
            .iter()
            .zip(&b.damping_ratio)
            .map(|(f, z)| pole(*f, *z))
            .collect();
        branches.push(Series {
            label: format!("mode {}", i + 1),
            points: poles.clone(),
            dashed: false,
            markers: false,
            color: Some(*i),
        });
        // The grid point nearest each decade of d (the grid is logarithmic).
        for e in -3..=4 {
            let d = 10f64.powi(e);
            if let Some(k) = nearest(grid, d) {
                decade_marks.push(poles[k]);
                if *i == shown[0].0 || e % 2 == 0 {
                    plane.notes.push((poles[k], format!("d={}", log_label(d))));
                }
            }
        }
        if let Some(k) = nearest(grid, d0) {
            d0_marks.push(poles[k]);
        }
    }
    branches.push(Series {
        label: "d = 0.001, 0.01, ..., 10000 N m s/rad".into(),
        points: decade_marks,
        dashed: false,
        markers: true,
        color: Some(7),
    });
    branches.push(Series {
        label: d0_label.clone(),
        points: d0_marks,
        dashed: false,
        markers: true,
        color: Some(3),
    });
    let d_desc = format!("Damper viscous coefficient d ({dampers}) [N m s/rad]");
    chart::svg(
        (1000, 1240),
        1,
        &[
            (plane, branches),
            (
                Axes::new(
                    format!("{model}: root locus against the damper coefficient (free rings -> lock-up)"),
                    d_desc.clone(),
                    "Natural frequency |λ| / 2π [Hz]",
                )
                .log_x(),
                freq,
            ),
            (
                Axes::new("", d_desc, "Damping ratio −Re(λ) / |λ| [-]").log_x(),
                zeta,
            ),
        ],
    )
}

/// The index of the grid value nearest `d` on a log scale, if `d` lies within the grid.
fn nearest(grid: &[f64], d: f64) -> Option<usize> {
    let (lo, hi) = (*grid.first()?, *grid.last()?);
    if !(d >= lo * 0.999 && d <= hi * 1.001) {
        return None;
    }
    grid.iter()
        .enumerate()
        .min_by(|a, b| {
            (a.1.ln() - d.ln())
                .abs()
                .total_cmp(&(b.1.ln() - d.ln()).abs())
        })
        .map(|(k, _)| k)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_pole_is_rebuilt_from_frequency_and_damping_ratio() {
        // lambda = -sigma + i omega_d with |lambda| = 2 pi 10 Hz and zeta = 0.6: sigma =
        // 0.6 x 62.83 = 37.70 1/s, omega_d / 2 pi = 10 x 0.8 = 8 Hz.
        let (re, im_hz) = pole(10.0, 0.6);
        let w = 2.0 * std::f64::consts::PI * 10.0;
        assert!((re + 0.6 * w).abs() < 1e-12 * w);
        assert!((im_hz - 8.0).abs() < 1e-12);
        // |lambda| back from the pole.
        let back = (re * re + (2.0 * std::f64::consts::PI * im_hz).powi(2)).sqrt();
        assert!((back - w).abs() < 1e-9 * w);
    }

    #[test]
    fn decades_are_found_on_a_log_grid() {
        let grid: Vec<f64> = (0..=120)
            .map(|k| 10f64.powf(-3.0 + 7.0 * k as f64 / 120.0))
            .collect();
        assert_eq!(nearest(&grid, 1.0), Some(51)); // 10^(-3 + 7 x 51/120) = 10^-0.025
        assert_eq!(nearest(&grid, 1e-3), Some(0));
        assert_eq!(nearest(&grid, 1e5), None);
    }
}
