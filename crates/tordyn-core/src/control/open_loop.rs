//! The open-loop optimum of paper eq. (5.1): `d0 = argmin_d max_f FRF(f, d)`, and the current
//! that realizes it. Friction neglected, as in the paper.
//!
//! Inner maximum: a frequency scan, then golden-section refinement around every local maximum,
//! so the peak is not limited by the grid. Outer minimum: a logarithmic bracketing scan over d,
//! then golden section in ln d. Per damper: from the common optimum, a restarted Nelder-Mead
//! simplex search in ln d (a min-max is not smooth where its worst case switches peaks, and a
//! search along one coefficient at a time stalls there).
//!
//! The outer search evaluates the worst case some 70 times on the same scan grid, and the
//! coefficients enter the response only through the ring impedances: [`optimize`] therefore
//! solves the ring-free train once per scan frequency and sensor ([`Response::port_block`],
//! the path the FRF surface uses) and gets each scan point at each d from a small checked
//! `ports x ports` system; a point whose check does not pass, a path without blocks, and every
//! refinement point off the grid are solved on their own. The scan values agree with the
//! per-point solves to rounding, and the refined peaks are per-point solves, so the optimum is
//! the same (tests/open_loop_blocks.rs); on the lab rig it takes ~6x less time.

use serde::Serialize;

use crate::frequency_response::block::PortBlock;
use crate::frequency_response::{FrfError, Response};
use crate::model::{SensorKind, StationId};
use crate::numeric::{golden_section_min, nelder_mead_min};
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

/// Relative tolerance of the optimum's worst case. The outer search stops at 1e-7 in ln d;
/// at a min-max optimum (two equal peaks) the cost is V-shaped, so its value is known to
/// about 1e-7 relative; the inner peak refinement (1e-9 in f) errs to second order only.
/// Ten times that is the margin below which a difference from the passive worst case is
/// not a result.
pub const OPTIMUM_TOLERANCE: f64 = 1e-6;

/// How the optimum compares with the passive dampers (d at 0 A).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Improvement {
    /// The optimum lowers the worst case by more than the tolerance:
    /// `reduction = passive / optimum`.
    Reduced { reduction: f64 },
    /// Not below the passive worst case by more than the tolerance (or the passive setting
    /// lies outside the search range and beats it): the dampers cannot help here.
    NoImprovement,
    /// Worse than the passive setting by more than the tolerance although the passive
    /// coefficients lie inside the search range: the search or the FRF failed numerically.
    Worse { ratio: f64 },
}

/// Judge `optimum` against `passive` (worst cases at d0 and at the passive coefficients
/// `passive_d`, N m s/rad) with relative `tolerance` (normally [`OPTIMUM_TOLERANCE`]).
pub fn compare_with_passive(
    optimum: &WorstCase,
    passive: &WorstCase,
    passive_d: &[f64],
    problem: &OptimumProblem,
    tolerance: f64,
) -> Improvement {
    let (opt, pas) = (optimum.max_frf, passive.max_frf);
    if opt < pas * (1.0 - tolerance) {
        return Improvement::Reduced {
            reduction: pas / opt,
        };
    }
    let (lo, hi) = problem.d_range;
    let passive_searched = passive_d.iter().all(|&d| (lo..=hi).contains(&d));
    if opt > pas * (1.0 + tolerance) && passive_searched {
        Improvement::Worse { ratio: opt / pas }
    } else {
        Improvement::NoImprovement
    }
}

/// max over band and sensors of |FRF| for per-damper coefficients `d`.
pub fn worst_case(
    response: &dyn Response,
    problem: &OptimumProblem,
    d: &[f64],
) -> Result<WorstCase, FrfError> {
    worst_case_on(response, problem, d, &scan_grid(problem, false), None)
}

/// The ring-free receptances of every sensor at every point of a scan grid: `[sensor][point]`,
/// None where the path has no block or its uncoupled solve failed its own checks (that point
/// is then solved on its own, whose verdict stands).
type ScanBlocks = Vec<Vec<Option<PortBlock>>>;

fn scan_blocks(response: &dyn Response, problem: &OptimumProblem, grid: &[f64]) -> ScanBlocks {
    problem
        .sensors
        .iter()
        .map(|(_, sensor)| {
            grid.iter()
                .map(|&f| {
                    response
                        .port_block(problem.input, sensor, hz_to_rad_s(f))
                        .and_then(Result::ok)
                })
                .collect()
        })
        .collect()
}

/// The scan frequencies of the inner maximum, Hz: the band in equal steps of at most
/// `scan_step_hz`, or (`shifted`) the midpoints of those steps plus both band ends.
pub fn scan_grid(problem: &OptimumProblem, shifted: bool) -> Vec<f64> {
    let (f0, f1) = problem.band_hz;
    let steps = ((f1 - f0) / problem.scan_step_hz).ceil().max(2.0) as usize;
    let at = |x: f64| f0 + (f1 - f0) * x / steps as f64;
    if shifted {
        std::iter::once(f0)
            .chain((0..steps).map(|i| at(i as f64 + 0.5)))
            .chain(std::iter::once(f1))
            .collect()
    } else {
        (0..=steps).map(|i| at(i as f64)).collect()
    }
}

/// Why a worst case is not a result (see [`check_worst_case`]).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum WorstCaseDefect {
    #[error(
        "the worst case {first:.6e} at {first_hz} Hz is found as {again:.6e} at {again_hz} Hz \
         from a scan grid shifted by half a step (a peak narrower than the step, or noise)"
    )]
    GridDependent {
        first: f64,
        first_hz: f64,
        again: f64,
        again_hz: f64,
    },
    #[error(
        "the FRF is not smooth at its worst case: |H| = {below:.6e}, {at:.6e}, {above:.6e} at \
         {frequency_hz} Hz and 1e-7 relative either side (rounding noise of an ill-conditioned solve)"
    )]
    NotSmooth {
        frequency_hz: f64,
        below: f64,
        at: f64,
        above: f64,
    },
}

/// The result's own check of a worst case, two ways. (1) The refined maximum of a smooth FRF
/// does not depend on the scan grid: it is found again from the half-step-shifted grid to
/// `tolerance` (relative). (2) The FRF is smooth at the maximum: the second difference of
/// |H| over `f (1 +- 1e-7)` is below `tolerance` of |H|; for a resonance of damping ratio
/// zeta it is about `(1e-7 / zeta)^2`, below 1e-6 for any zeta above 1e-4, while rounding
/// noise of an ill-conditioned solve is of the order of the value itself.
pub fn check_worst_case(
    response: &dyn Response,
    problem: &OptimumProblem,
    d: &[f64],
    found: &WorstCase,
    tolerance: f64,
) -> Result<Option<WorstCaseDefect>, FrfError> {
    let f = found.peak_frequency_hz;
    if let Some((_, sensor)) = problem.sensors.iter().find(|(n, _)| *n == found.sensor) {
        let at = |f: f64| {
            response
                .response(problem.input, sensor, d, hz_to_rad_s(f))
                .map(|z| z.norm())
        };
        let (below, mid, above) = (at(f * (1.0 - 1e-7))?, at(f)?, at(f * (1.0 + 1e-7))?);
        let second = (below + above - 2.0 * mid).abs();
        // NaN fails the check as well.
        if second.is_nan() || second > tolerance * mid {
            return Ok(Some(WorstCaseDefect::NotSmooth {
                frequency_hz: f,
                below,
                at: mid,
                above,
            }));
        }
    }
    let again = worst_case_on(response, problem, d, &scan_grid(problem, true), None)?;
    let scale = found.max_frf.abs().max(again.max_frf.abs());
    Ok(
        ((again.max_frf - found.max_frf).abs() > tolerance * scale).then_some(
            WorstCaseDefect::GridDependent {
                first: found.max_frf,
                first_hz: found.peak_frequency_hz,
                again: again.max_frf,
                again_hz: again.peak_frequency_hz,
            },
        ),
    )
}

/// The worst case on `grid`, its scan points from `blocks` (of the same grid) where given.
fn worst_case_on(
    response: &dyn Response,
    problem: &OptimumProblem,
    d: &[f64],
    grid: &[f64],
    blocks: Option<&ScanBlocks>,
) -> Result<WorstCase, FrfError> {
    let f0 = grid[0];
    let mut best = WorstCase {
        max_frf: -1.0,
        peak_frequency_hz: f0,
        sensor: String::new(),
    };
    for (k, (name, sensor)) in problem.sensors.iter().enumerate() {
        let at = |f: f64| {
            response
                .response(problem.input, sensor, d, hz_to_rad_s(f))
                .map(|z| z.norm())
        };
        let row = blocks.map(|b| &b[k]);
        let values: Vec<f64> = grid
            .iter()
            .enumerate()
            .map(
                |(i, &f)| match row.and_then(|r| r[i].as_ref()).and_then(|b| b.response(d)) {
                    Some(z) => Ok(z.norm()),
                    None => at(f),
                },
            )
            .collect::<Result<_, _>>()?;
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

/// Edge of the per-damper search's starting simplex in ln d: a factor 1.65 in every
/// coefficient, the scale on which the per-damper optimum leaves the common one.
const PER_DAMPER_STEP: f64 = 0.5;

/// The per-damper search's budget of worst-case evaluations per damper. Two dampers converge
/// to 1e-7 in ln d in a few hundred (the restarts included); the budget only bounds a search
/// that does not converge (the best point so far is the result).
const PER_DAMPER_EVALUATIONS_PER_DAMPER: usize = 1000;

/// Solve eq. (5.1).
pub fn optimize(response: &dyn Response, problem: &OptimumProblem) -> Result<Optimum, FrfError> {
    let frequencies = scan_grid(problem, false);
    let blocks = scan_blocks(response, problem, &frequencies);
    let worst_case = |d: &[f64]| worst_case_on(response, problem, d, &frequencies, Some(&blocks));
    let mut evaluations = 0;
    let mut failure: Option<FrfError> = None;
    let mut cost = |d: &[f64]| -> f64 {
        evaluations += 1;
        match worst_case(d) {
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
        // Eq. (5.1) is a min-max: at the common optimum the worst case usually switches between
        // peaks (sensors or modes) that different dampers control, and moving one coefficient
        // alone lowers only one of the equal peaks, so a coordinate search stalls there
        // (docs/mutation-testing.md, open-loop optimizer). The simplex moves all coefficients
        // together and takes any move that lowers the max.
        let n = problem.dampers;
        let start: Vec<f64> = d.iter().map(|x| x.ln()).collect();
        let mut coefficients = vec![0.0; n];
        let (best, _) = nelder_mead_min(
            |x| {
                for (c, l) in coefficients.iter_mut().zip(x) {
                    *c = l.exp();
                }
                cost(&coefficients)
            },
            &start,
            &vec![lo; n],
            &vec![hi; n],
            PER_DAMPER_STEP,
            1e-7,
            PER_DAMPER_EVALUATIONS_PER_DAMPER * n,
        );
        d = best.iter().map(|l| l.exp()).collect();
    }
    if let Some(e) = failure {
        return Err(e);
    }
    let worst = worst_case(&d)?;
    Ok(Optimum {
        optimal_damping_nms_per_rad: d,
        worst_case: worst,
        evaluations,
    })
}
