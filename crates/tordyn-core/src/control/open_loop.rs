//! The open-loop optimum of paper eq. (5.1): `d0 = argmin_d max_f FRF(f, d)`, and the current
//! that realizes it. Friction neglected, as in the paper.
//!
//! Inner maximum: a frequency scan, then golden-section refinement around every local maximum,
//! so the peak is not limited by the grid. Outer minimum: a logarithmic bracketing scan over d,
//! then golden section in ln d. Per damper: coordinate descent with the same 1-D search.

use serde::Serialize;

use crate::frequency_response::{FrfError, Response};
use crate::model::{SensorKind, StationId};
use crate::numeric::golden_section_min;
use crate::units::hz_to_rad_s;

/// What the optimum is taken over.
#[derive(Debug, Clone, PartialEq)]
pub struct OptimumProblem {
    /// Excitation station (unit harmonic torque).
    pub input: StationId,
    /// Sensors; the worst case is the maximum over all of them.
    pub sensors: Vec<(String, SensorKind)>,
    /// Frequency band, Hz.
    pub band_hz: (f64, f64),
    /// Scan step of the inner maximum, Hz (peaks are refined beyond it).
    pub scan_step_hz: f64,
    /// Number of dampers.
    pub dampers: usize,
    /// Independent coefficient per damper instead of one common value.
    pub per_damper: bool,
    /// Search range of d, N m s/rad.
    pub d_range: (f64, f64),
}

/// The worst case of the FRF for one damping setting.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct WorstCase {
    /// max over band and sensors of |FRF|.
    pub max_frf: f64,
    /// Frequency of that maximum, Hz.
    pub peak_frequency_hz: f64,
    /// Sensor where it occurs.
    pub sensor: String,
}

/// Result of eq. (5.1).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Optimum {
    /// d0 per damper, N m s/rad (all equal unless per-damper).
    pub optimal_damping_nms_per_rad: Vec<f64>,
    pub worst_case: WorstCase,
    /// Evaluations of the worst case (each a scan plus refinements).
    pub evaluations: usize,
}

/// max over band and sensors of |FRF| for per-damper coefficients `d`.
pub fn worst_case(
    response: &dyn Response,
    problem: &OptimumProblem,
    d: &[f64],
) -> Result<WorstCase, FrfError> {
    let (f0, f1) = problem.band_hz;
    let steps = ((f1 - f0) / problem.scan_step_hz).ceil().max(2.0) as usize;
    let grid: Vec<f64> = (0..=steps)
        .map(|i| f0 + (f1 - f0) * i as f64 / steps as f64)
        .collect();
    let mut best = WorstCase {
        max_frf: -1.0,
        peak_frequency_hz: f0,
        sensor: String::new(),
    };
    for (name, sensor) in &problem.sensors {
        let at = |f: f64| {
            response
                .response(problem.input, sensor, d, hz_to_rad_s(f))
                .map(|z| z.norm())
        };
        let values: Vec<f64> = grid.iter().map(|&f| at(f)).collect::<Result<_, _>>()?;
        for i in 0..values.len() {
            let left = if i > 0 {
                values[i - 1]
            } else {
                f64::NEG_INFINITY
            };
            let right = values.get(i + 1).copied().unwrap_or(f64::NEG_INFINITY);
            if values[i] >= left && values[i] >= right {
                let (a, b) = (grid[i.saturating_sub(1)], grid[(i + 1).min(grid.len() - 1)]);
                let (mut f, mut v) = (grid[i], values[i]);
                if b > a {
                    let mut failure = None;
                    let (fr, neg) = golden_section_min(
                        |f| match at(f) {
                            Ok(v) => -v,
                            Err(e) => {
                                failure = Some(e);
                                0.0
                            }
                        },
                        a,
                        b,
                        1e-9 * b.max(1.0),
                    );
                    if let Some(e) = failure {
                        return Err(e);
                    }
                    if -neg > v {
                        (f, v) = (fr, -neg);
                    }
                }
                if v > best.max_frf {
                    best = WorstCase {
                        max_frf: v,
                        peak_frequency_hz: f,
                        sensor: name.clone(),
                    };
                }
            }
        }
    }
    Ok(best)
}

/// Solve eq. (5.1).
pub fn optimize(response: &dyn Response, problem: &OptimumProblem) -> Result<Optimum, FrfError> {
    let mut evaluations = 0;
    let mut failure: Option<FrfError> = None;
    let mut cost = |d: &[f64]| -> f64 {
        evaluations += 1;
        match worst_case(response, problem, d) {
            Ok(w) => w.max_frf,
            Err(e) => {
                failure.get_or_insert(e);
                f64::INFINITY
            }
        }
    };
    let (lo, hi) = (problem.d_range.0.ln(), problem.d_range.1.ln());
    // Bracketing scan of the common coefficient.
    let scan = 33;
    let grid: Vec<f64> = (0..scan)
        .map(|i| lo + (hi - lo) * i as f64 / (scan - 1) as f64)
        .collect();
    let values: Vec<f64> = grid
        .iter()
        .map(|&ld| cost(&vec![ld.exp(); problem.dampers]))
        .collect();
    let k = (0..scan)
        .min_by(|&a, &b| values[a].total_cmp(&values[b]))
        .unwrap_or(0);
    let (a, b) = (grid[k.saturating_sub(1)], grid[(k + 1).min(scan - 1)]);
    let (ld, _) = golden_section_min(|ld| cost(&vec![ld.exp(); problem.dampers]), a, b, 1e-7);
    let mut d = vec![ld.exp(); problem.dampers];
    if problem.per_damper && problem.dampers > 1 {
        // Coordinate descent from the common optimum.
        let mut current = cost(&d);
        for _sweep in 0..20 {
            let before = current;
            for j in 0..problem.dampers {
                let base = d.clone();
                let (lj, vj) = golden_section_min(
                    |l| {
                        let mut t = base.clone();
                        t[j] = l.exp();
                        cost(&t)
                    },
                    (base[j] / 20.0).max(problem.d_range.0).ln(),
                    (base[j] * 20.0).min(problem.d_range.1).ln(),
                    1e-7,
                );
                if vj < current {
                    d[j] = lj.exp();
                    current = vj;
                }
            }
            if before - current <= 1e-10 * before {
                break;
            }
        }
    }
    if let Some(e) = failure {
        return Err(e);
    }
    let worst = worst_case(response, problem, &d)?;
    Ok(Optimum {
        optimal_damping_nms_per_rad: d,
        worst_case: worst,
        evaluations,
    })
}
