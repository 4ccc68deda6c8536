//! Resonance peaks of a frequency response found, not sampled: the maxima of |H(f)| on a
//! scan grid refined to the resonance, with the resonance's damping ratio and whether its
//! maximum is bounded at all (an undamped mode has none).
//!
//! Near an isolated resonance, `g(u) = 1 / |H|^2` with `u = omega^2` is a quadratic times a
//! slowly varying factor: for one degree of freedom `|k - m u + i c omega|^2 = m^2 (u_n - u)^2
//! + c^2 u` exactly. Golden section on |H| brackets the maximum to [`BRACKET_TOLERANCE`]; the
//! vertex of the parabola through g at three points [`VERTEX_SPACING`] apart in u then gives
//! the maximum to rounding, however narrow the peak, and the damping ratio from the vertex
//! `u_v`, its value `g_v` and the curvature `alpha` (exact for one degree of freedom, where
//! `alpha = m^2`, `u_v = u_n - (c/m)^2 / 2` and `g_v = c^2 u_n - c^4 / (4 m^2)`). A singular dynamic stiffness at a real frequency, or a peak whose
//! damping ratio is below [`UNDAMPED_DAMPING_RATIO`], is an undamped mode: its maximum is
//! unbounded, and [`Peak::unbounded`] says so instead of reporting rounding noise as a value.

use serde::Serialize;

use super::FrfError;
use crate::numeric::golden_section_min;

/// Relative width in f to which golden section brackets a maximum before the vertex step.
pub const BRACKET_TOLERANCE: f64 = 1e-8;
/// Relative spacing in u = omega^2 of the vertex step's three points: above the bracket's
/// width (twice [`BRACKET_TOLERANCE`] in u), so the vertex lies between them, and far below
/// any distance between modes, so g is quadratic across them.
pub const VERTEX_SPACING: f64 = 1e-6;
/// The narrowest spacing the vertex step narrows to (relative in u), for the sharpest peaks:
/// a hundred times the rounding of a frequency.
pub const MIN_VERTEX_SPACING: f64 = 1e-14;
/// Below this damping ratio a resonance is undamped: its amplification (above 5e9) is
/// unbounded to within the precision of the solves. The vertex step resolves damping ratios
/// down to about `sqrt(eps) * VERTEX_SPACING` (1e-14); an exactly undamped mode comes out
/// there, four decades below this bound.
pub const UNDAMPED_DAMPING_RATIO: f64 = 1e-10;

/// A maximum of |H(f)| over a band.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Peak {
    /// Frequency of the maximum, Hz (of the undamped mode when unbounded).
    pub frequency_hz: f64,
    /// |H| at the maximum; +infinity (JSON null) when unbounded.
    pub amplitude: f64,
    /// True when found by refinement between grid points (false: a grid value, where the
    /// refinement could not run).
    pub refined: bool,
    /// True when the maximum is unbounded: an undamped mode at `frequency_hz`.
    pub unbounded: bool,
    /// Damping ratio of the resonance from the vertex fit; None at a band edge (no resonance
    /// shape there).
    pub damping_ratio: Option<f64>,
}

impl Peak {
    /// Whether `self` is higher than `other` (an unbounded peak is higher than any bounded).
    pub fn above(&self, other: &Peak) -> bool {
        self.amplitude > other.amplitude
    }
}

/// |H| at `f`, a singular system (an undamped resonance exactly at f) as +infinity.
fn value(at: &mut dyn FnMut(f64) -> Result<f64, FrfError>, f: f64) -> Result<f64, FrfError> {
    match at(f) {
        Ok(v) => Ok(v),
        Err(FrfError::Singular { .. }) => Ok(f64::INFINITY),
        Err(e) => Err(e),
    }
}

/// Every local maximum of `values` (|H| on the increasing `grid_hz`) refined to its peak by
/// `at(f)` (|H| at f Hz): golden section between the neighbouring grid points, then the vertex
/// step ([`refine_peak`]). A maximum at a band end is refined inside its last step.
pub fn refine_maxima(
    grid_hz: &[f64],
    values: &[f64],
    at: &mut dyn FnMut(f64) -> Result<f64, FrfError>,
) -> Result<Vec<Peak>, FrfError> {
    let n = values.len().min(grid_hz.len());
    let mut peaks = Vec::new();
    for i in 0..n {
        let left = if i > 0 {
            values[i - 1]
        } else {
            f64::NEG_INFINITY
        };
        let right = if i + 1 < n {
            values[i + 1]
        } else {
            f64::NEG_INFINITY
        };
        // A plateau counts once, at its first point.
        if !(values[i] > left && values[i] >= right) {
            continue;
        }
        let (a, b) = (grid_hz[i.saturating_sub(1)], grid_hz[(i + 1).min(n - 1)]);
        peaks.push(refine_peak(at, a, grid_hz[i], values[i], b)?);
    }
    Ok(peaks)
}

/// The highest of [`refine_maxima`], None on an empty grid.
pub fn highest_peak(
    grid_hz: &[f64],
    values: &[f64],
    at: &mut dyn FnMut(f64) -> Result<f64, FrfError>,
) -> Result<Option<Peak>, FrfError> {
    Ok(refine_maxima(grid_hz, values, at)?
        .into_iter()
        .reduce(|best, p| if p.above(&best) { p } else { best }))
}

/// The highest peak of a curve sampled on `grid_hz` (`values`, |H| there), with the
/// `resonances_hz` (natural frequencies the modes give) added to the grid first, so that a
/// peak narrower than a grid step is found from its own resonance, then refined as
/// [`refine_maxima`] refines. `at(f)` is |H| at f Hz.
pub fn curve_peak(
    grid_hz: &[f64],
    values: &[f64],
    resonances_hz: &[f64],
    at: &mut dyn FnMut(f64) -> Result<f64, FrfError>,
) -> Result<Option<Peak>, FrfError> {
    let (Some(&lo), Some(&hi)) = (grid_hz.first(), grid_hz.last()) else {
        return Ok(None);
    };
    let mut points: Vec<(f64, f64)> = grid_hz
        .iter()
        .copied()
        .zip(values.iter().copied())
        .collect();
    for &f in resonances_hz.iter().filter(|f| (lo..=hi).contains(*f)) {
        points.push((f, value(at, f)?));
    }
    points.sort_by(|a, b| a.0.total_cmp(&b.0));
    points.dedup_by(|a, b| a.0 == b.0);
    let (grid, values): (Vec<f64>, Vec<f64>) = points.into_iter().unzip();
    highest_peak(&grid, &values, at)
}

/// The maximum of |H| in `[a, b]` around the grid point `(f_grid, v_grid)`.
pub fn refine_peak(
    at: &mut dyn FnMut(f64) -> Result<f64, FrfError>,
    a: f64,
    f_grid: f64,
    v_grid: f64,
    b: f64,
) -> Result<Peak, FrfError> {
    let unbounded_at = |f: f64| Peak {
        frequency_hz: f,
        amplitude: f64::INFINITY,
        refined: true,
        unbounded: true,
        damping_ratio: Some(0.0),
    };
    if v_grid == f64::INFINITY {
        return Ok(unbounded_at(f_grid));
    }
    if b.partial_cmp(&a) != Some(std::cmp::Ordering::Greater) {
        return Ok(Peak {
            frequency_hz: f_grid,
            amplitude: v_grid,
            refined: false,
            unbounded: false,
            damping_ratio: None,
        });
    }
    let mut failure = None;
    let mut singular = None;
    let (f_star, neg) = golden_section_min(
        |f| match value(at, f) {
            Ok(v) if v == f64::INFINITY => {
                singular.get_or_insert(f);
                f64::NEG_INFINITY
            }
            Ok(v) => -v,
            Err(e) => {
                failure.get_or_insert(e);
                0.0
            }
        },
        a,
        b,
        BRACKET_TOLERANCE * b,
    );
    if let Some(e) = failure {
        return Err(e);
    }
    if let Some(f) = singular {
        return Ok(unbounded_at(f));
    }
    let (mut f, mut v) = if -neg > v_grid {
        (f_star, -neg)
    } else {
        (f_grid, v_grid)
    };
    let at_edge = (f - a) <= 2.0 * BRACKET_TOLERANCE * b || (b - f) <= 2.0 * BRACKET_TOLERANCE * b;
    if at_edge {
        // A band end: the maximum is the end itself, not a resonance.
        return Ok(Peak {
            frequency_hz: f,
            amplitude: v,
            refined: true,
            unbounded: false,
            damping_ratio: None,
        });
    }
    let mut damping_ratio = None;
    // The vertex step, recentred while the vertex falls outside its three points, and
    // narrowed to the peak's own width once the damping ratio is known: the points' rounding
    // (relative to g there, which grows as spacing^2) then stays small against g at the vertex.
    let mut spacing = VERTEX_SPACING;
    for _ in 0..6 {
        let u0 = f * f;
        let du = spacing * u0;
        let g = |v: f64| 1.0 / (v * v);
        let (vm, vp) = (value(at, (u0 - du).sqrt())?, value(at, (u0 + du).sqrt())?);
        if vm == f64::INFINITY || vp == f64::INFINITY {
            return Ok(unbounded_at(f));
        }
        let (gm, g0, gp) = (g(vm), g(v), g(vp));
        let curvature = gp + gm - 2.0 * g0;
        if curvature.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
            // Not a resonance shape at this scale (a flat top, or two modes within 1e-6).
            break;
        }
        let s = (gm - gp) / (2.0 * curvature);
        let g_vertex = (g0 - (gp - gm).powi(2) / (8.0 * curvature)).max(0.0);
        let u_vertex = u0 + s * du;
        let alpha = curvature / (2.0 * du * du);
        // One degree of freedom: alpha = m^2, s = (c / m)^2 solves s^2 / 4 + s u_v = g_v /
        // alpha, u_n = u_v + s / 2 and zeta^2 = s / (4 u_n); (sqrt(u_v^2 + b) - u_v) is
        // written without its cancellation.
        let b_term = g_vertex / alpha;
        let s_ratio = 2.0 * b_term / ((u_vertex * u_vertex + b_term).sqrt() + u_vertex);
        let zeta = (s_ratio / (4.0 * (u_vertex + 0.5 * s_ratio))).sqrt();
        damping_ratio = Some(zeta);
        let narrower = (4.0 * zeta).max(MIN_VERTEX_SPACING);
        if s.abs() <= 1.0 && narrower >= 0.5 * spacing {
            if g_vertex > 0.0 && 1.0 / g_vertex.sqrt() > v {
                (f, v) = (u_vertex.sqrt(), 1.0 / g_vertex.sqrt());
            }
            break;
        }
        if s.abs() <= 1.0 {
            spacing = narrower;
        }
        // Recentre on the vertex (bounded by the bracket) and fit again.
        let f_next = u_vertex.max(a * a).min(b * b).sqrt();
        let v_next = value(at, f_next)?;
        if v_next == f64::INFINITY {
            return Ok(unbounded_at(f_next));
        }
        if v_next >= v {
            (f, v) = (f_next, v_next);
        } else {
            break;
        }
    }
    if damping_ratio.is_some_and(|z| z < UNDAMPED_DAMPING_RATIO) {
        return Ok(unbounded_at(f));
    }
    Ok(Peak {
        frequency_hz: f,
        amplitude: v,
        refined: true,
        unbounded: false,
        damping_ratio,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// |H| of one degree of freedom: k = 1, m = 1/omega_n^2, damping ratio zeta.
    fn sdof(f_n: f64, zeta: f64) -> impl Fn(f64) -> Result<f64, FrfError> {
        move |f: f64| {
            let r = f / f_n;
            let den = ((1.0 - r * r).powi(2) + (2.0 * zeta * r).powi(2)).sqrt();
            if den == 0.0 {
                Err(FrfError::Singular { frequency_hz: f })
            } else {
                Ok(1.0 / den)
            }
        }
    }

    fn grid(a: f64, b: f64, n: usize) -> Vec<f64> {
        (0..=n).map(|k| a + (b - a) * k as f64 / n as f64).collect()
    }

    #[test]
    fn narrow_peaks_between_grid_points_are_found_to_rounding() {
        // Closed form: max |H| = 1 / (2 zeta sqrt(1 - zeta^2)) at f_n sqrt(1 - 2 zeta^2).
        for zeta in [1e-1, 1e-2, 1e-3, 1e-5, 1e-7, 1e-9] {
            let f_n = 54.4321;
            let h = sdof(f_n, zeta);
            let g = grid(1.0, 150.0, 1490);
            let values: Vec<f64> = g.iter().map(|&f| h(f).unwrap()).collect();
            let sampled = values.iter().cloned().fold(0.0, f64::max);
            let mut at = |f: f64| h(f);
            let p = highest_peak(&g, &values, &mut at).unwrap().unwrap();
            let exact = 1.0 / (2.0 * zeta * (1.0 - zeta * zeta).sqrt());
            let f_exact = f_n * (1.0 - 2.0 * zeta * zeta).sqrt();
            assert!(!p.unbounded && p.refined, "zeta {zeta}: {p:?}");
            assert!(
                ((p.amplitude - exact) / exact).abs() < 1e-7,
                "zeta {zeta}: {} vs {exact} (sampled {sampled})",
                p.amplitude
            );
            assert!(((p.frequency_hz - f_exact) / f_exact).abs() < 1e-9);
            let z = p.damping_ratio.unwrap();
            assert!(((z - zeta) / zeta).abs() < 1e-4, "zeta {zeta}: fit {z}");
        }
    }

    #[test]
    fn an_undamped_mode_is_unbounded_on_or_between_grid_points() {
        let h = sdof(54.4321, 0.0);
        // Between grid points.
        let g = grid(1.0, 150.0, 1490);
        let values: Vec<f64> = g.iter().map(|&f| h(f).unwrap()).collect();
        let mut at = |f: f64| h(f);
        let p = highest_peak(&g, &values, &mut at).unwrap().unwrap();
        assert!(p.unbounded && p.amplitude == f64::INFINITY, "{p:?}");
        assert!((p.frequency_hz - 54.4321).abs() < 1e-6);
        // On a grid point: the solve is singular there.
        let g = grid(50.0, 60.0, 10);
        let h = sdof(54.0, 0.0);
        let values: Vec<f64> = g.iter().map(|&f| h(f).unwrap_or(f64::INFINITY)).collect();
        let mut at = |f: f64| h(f);
        let p = highest_peak(&g, &values, &mut at).unwrap().unwrap();
        assert!(p.unbounded && p.frequency_hz == 54.0, "{p:?}");
        // A damping ratio just above the bound is a (sharp) answer.
        let h = sdof(54.4321, 1e-9);
        let g = grid(1.0, 150.0, 1490);
        let values: Vec<f64> = g.iter().map(|&f| h(f).unwrap()).collect();
        let mut at = |f: f64| h(f);
        let p = highest_peak(&g, &values, &mut at).unwrap().unwrap();
        assert!(!p.unbounded && (p.amplitude * 2e-9 - 1.0).abs() < 1e-6);
    }

    #[test]
    fn a_maximum_at_the_band_end_is_the_end_and_not_a_resonance() {
        let h = sdof(200.0, 0.01);
        let g = grid(1.0, 150.0, 149);
        let values: Vec<f64> = g.iter().map(|&f| h(f).unwrap()).collect();
        let mut at = |f: f64| h(f);
        let p = highest_peak(&g, &values, &mut at).unwrap().unwrap();
        assert_eq!(p.damping_ratio, None);
        assert!((p.frequency_hz - 150.0).abs() < 1e-6);
        assert_eq!(p.amplitude, h(150.0).unwrap());
    }
}
