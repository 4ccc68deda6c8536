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
use crate::frequency_response::peak::refine_maxima;
use crate::frequency_response::{FrfError, Response};
use crate::modal::band::BandOfInterest;
use crate::model::{Model, SensorKind, StationId};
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
    /// Search range of d, N m s/rad ([`search_range_nms_per_rad`] by default).
    pub d_range: (f64, f64),
    /// Natural frequencies in the band (free and locked rings), Hz: added to the scan grid,
    /// so that a resonance narrower than the scan step still has a grid point on its peak.
    pub resonances_hz: Vec<f64>,
}

/// Scan points of the inner maximum over the band: a peak of 10 % damping spans some 100 of
/// them, and narrower peaks are refined from the resonances the modes add to the grid.
pub const SCAN_POINTS: f64 = 1500.0;

/// How far beyond the ring's own transition the default search of d reaches, decades either
/// side: a ring on d moves with its station for `d >> J_r omega` and stays still for
/// `d << J_r omega`, and four decades away the response differs from that limit by ~1e-8.
pub const SEARCH_DECADES_BEYOND_TRANSITION: f64 = 4.0;

/// The default search range of d for `model` over `band_hz`, N m s/rad: the rings' whole
/// transition from free to locked over the band (`J_r omega` from the lowest ring at the
/// band's bottom, at least a thousandth of its top, to the heaviest at the top, each widened
/// by [`SEARCH_DECADES_BEYOND_TRANSITION`]), and the whole range the characteristics realize
/// (`realizable`, where it has a positive lower end). A design optimum outside `realizable` is
/// reported as unrealizable beside the best realizable one ([`design_optimum`]).
pub fn search_range_nms_per_rad(
    model: &Model,
    band_hz: (f64, f64),
    realizable: Option<(f64, f64)>,
) -> (f64, f64) {
    let rings = model.dampers.iter().map(|d| d.ring_inertia_kg_m2);
    let j_min = rings.clone().fold(f64::INFINITY, f64::min);
    let j_max = rings.fold(0.0, f64::max);
    let w_lo = hz_to_rad_s(band_hz.0.max(1e-3 * band_hz.1));
    let w_hi = hz_to_rad_s(band_hz.1);
    let widen = 10f64.powf(SEARCH_DECADES_BEYOND_TRANSITION);
    let (mut lo, mut hi) = (j_min * w_lo / widen, j_max * w_hi * widen);
    if let Some((a, b)) = realizable {
        if a > 0.0 {
            lo = lo.min(a);
        }
        hi = hi.max(b);
    }
    (lo, hi)
}

impl OptimumProblem {
    /// Eq. (5.1) on `model` with every default that follows the model: the scan step from
    /// the band ([`SCAN_POINTS`]), the resonances of `modes` in the band on the scan grid,
    /// and the search range of d over the rings' transition and the characteristics' range
    /// ([`search_range_nms_per_rad`]).
    pub fn for_model(
        model: &Model,
        modes: &BandOfInterest,
        input: StationId,
        sensors: Vec<(String, SensorKind)>,
        band_hz: (f64, f64),
        per_damper: bool,
    ) -> Self {
        let (a, b) = band_hz;
        let resonances_hz = modes
            .modes
            .iter()
            .flat_map(|m| [m.free_hz, m.locked_hz])
            .filter(|f| (a..=b).contains(f))
            .collect();
        OptimumProblem {
            input,
            sensors,
            band_hz,
            scan_step_hz: ((b - a) / SCAN_POINTS).max(1e-4 * b / SCAN_POINTS),
            dampers: model.dampers.len(),
            per_damper,
            d_range: search_range_nms_per_rad(
                model,
                band_hz,
                crate::damper::common_damping_range_nms_per_rad(model),
            ),
            resonances_hz,
        }
    }
}

/// The worst case of the FRF for one damping setting.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct WorstCase {
    /// max over band and sensors of |FRF|; +infinity (JSON null) when unbounded.
    pub max_frf: f64,
    /// Frequency of that maximum, Hz (of the undamped mode when unbounded).
    pub peak_frequency_hz: f64,
    /// Sensor where it occurs.
    pub sensor: String,
    /// True when a mode in the band is undamped at this setting: the maximum is unbounded
    /// ([`crate::frequency_response::peak`]).
    pub unbounded: bool,
    /// Damping ratio of the resonance at the maximum (None at a band edge).
    pub damping_ratio: Option<f64>,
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
/// `scan_step_hz`, or (`shifted`) the midpoints of those steps plus both band ends; with the
/// problem's resonances in the band added to either.
pub fn scan_grid(problem: &OptimumProblem, shifted: bool) -> Vec<f64> {
    let (f0, f1) = problem.band_hz;
    let steps = ((f1 - f0) / problem.scan_step_hz).ceil().max(2.0) as usize;
    let at = |x: f64| f0 + (f1 - f0) * x / steps as f64;
    let mut grid: Vec<f64> = if shifted {
        std::iter::once(f0)
            .chain((0..steps).map(|i| at(i as f64 + 0.5)))
            .chain(std::iter::once(f1))
            .collect()
    } else {
        (0..=steps).map(|i| at(i as f64)).collect()
    };
    grid.extend(
        problem
            .resonances_hz
            .iter()
            .filter(|f| (f0..=f1).contains(f)),
    );
    grid.sort_by(f64::total_cmp);
    grid.dedup();
    grid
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
         {frequency_hz} Hz and {relative_step:.0e} relative either side (rounding noise of an \
         ill-conditioned solve)"
    )]
    NotSmooth {
        frequency_hz: f64,
        relative_step: f64,
        below: f64,
        at: f64,
        above: f64,
    },
}

/// The result's own check of a worst case, two ways. (1) The refined maximum of a smooth FRF
/// does not depend on the scan grid: it is found again from the half-step-shifted grid to
/// `tolerance` (relative), bounded or unbounded alike. (2) The FRF is smooth at a bounded
/// maximum: the second difference of |H| over `f (1 +- delta)` is below `tolerance` of |H|.
/// For a resonance of damping ratio zeta it is about `(delta / zeta)^2`; `delta` is 1e-7, or
/// a thousandth of the resonance's own damping ratio where that is smaller, so any genuine
/// peak passes (down to [`crate::frequency_response::peak::UNDAMPED_DAMPING_RATIO`]), while
/// rounding noise of an ill-conditioned solve is of the order of the value itself. An
/// unbounded maximum is an undamped mode (a singular system or a vanishing damping ratio):
/// an answer, not noise, so (2) does not apply to it.
pub fn check_worst_case(
    response: &dyn Response,
    problem: &OptimumProblem,
    d: &[f64],
    found: &WorstCase,
    tolerance: f64,
) -> Result<Option<WorstCaseDefect>, FrfError> {
    let f = found.peak_frequency_hz;
    let sensor = problem.sensors.iter().find(|(n, _)| *n == found.sensor);
    if let (Some((_, sensor)), false) = (sensor, found.unbounded) {
        let at = |f: f64| {
            response
                .response(problem.input, sensor, d, hz_to_rad_s(f))
                .map(|z| z.norm())
        };
        let delta = found
            .damping_ratio
            .map_or(SMOOTHNESS_STEP, |z| SMOOTHNESS_STEP.min(1e-3 * z));
        let (below, mid, above) = (at(f * (1.0 - delta))?, at(f)?, at(f * (1.0 + delta))?);
        let second = (below + above - 2.0 * mid).abs();
        // NaN fails the check as well.
        if second.is_nan() || second > tolerance * mid {
            return Ok(Some(WorstCaseDefect::NotSmooth {
                frequency_hz: f,
                relative_step: delta,
                below,
                at: mid,
                above,
            }));
        }
    }
    let again = worst_case_on(response, problem, d, &scan_grid(problem, true), None)?;
    let differs = if found.unbounded || again.unbounded {
        found.unbounded != again.unbounded
    } else {
        let scale = found.max_frf.abs().max(again.max_frf.abs());
        (again.max_frf - found.max_frf).abs() > tolerance * scale
    };
    Ok(differs.then_some(WorstCaseDefect::GridDependent {
        first: found.max_frf,
        first_hz: found.peak_frequency_hz,
        again: again.max_frf,
        again_hz: again.peak_frequency_hz,
    }))
}

/// The relative frequency step of the smoothness check at a worst case (see
/// [`check_worst_case`]), where the resonance is not sharper.
const SMOOTHNESS_STEP: f64 = 1e-7;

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
        unbounded: false,
        damping_ratio: None,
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
                    // A singular system at a grid point: an undamped mode exactly there.
                    None => match at(f) {
                        Err(FrfError::Singular { .. }) => Ok(f64::INFINITY),
                        v => v,
                    },
                },
            )
            .collect::<Result<_, _>>()?;
        let mut refine = |f: f64| at(f);
        for peak in refine_maxima(grid, &values, &mut refine)? {
            if peak.amplitude > best.max_frf {
                best = WorstCase {
                    max_frf: peak.amplitude,
                    peak_frequency_hz: peak.frequency_hz,
                    sensor: name.clone(),
                    unbounded: peak.unbounded,
                    damping_ratio: peak.damping_ratio,
                };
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
    // Bracketing scan of the common coefficient: four points a decade (the cost's V around
    // the optimum spans about a decade), at least 33.
    let scan = ((hi - lo) / std::f64::consts::LN_10 * 4.0).ceil().max(32.0) as usize + 1;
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

/// The design answer of eq. (5.1) on a real damper: the optimum over the search range, and
/// whether the characteristics realize it.
#[derive(Debug, Clone, PartialEq)]
pub struct DesignOptimum {
    /// The optimum over [`OptimumProblem::d_range`].
    pub optimum: Optimum,
    /// The coefficients every damper realizes ([`crate::damper::common_damping_range_nms_per_rad`]),
    /// N m s/rad.
    pub realizable_range_nms_per_rad: Option<(f64, f64)>,
    /// Whether every coefficient of the optimum lies in that range.
    pub realizable: bool,
    /// When not: the optimum over the realizable range alone (its end where the cost falls
    /// beyond it), the best any current can do. None when nothing is realizable.
    pub best_realizable: Option<Optimum>,
}

/// Relative slack of the realizability test: a coefficient at the range's end found by the
/// search in ln d to its tolerance (1e-7) counts as the end.
const REALIZABLE_SLACK: f64 = 1e-6;

/// Solve eq. (5.1) ([`optimize`]) and, when the optimum lies outside `realizable` (N m s/rad),
/// solve it again over that range alone: the best realizable setting beside the unrealizable
/// optimum.
pub fn design_optimum(
    response: &dyn Response,
    problem: &OptimumProblem,
    realizable: Option<(f64, f64)>,
) -> Result<DesignOptimum, FrfError> {
    let optimum = optimize(response, problem)?;
    let inside = |d: f64, (lo, hi): (f64, f64)| {
        d >= lo * (1.0 - REALIZABLE_SLACK) && d <= hi * (1.0 + REALIZABLE_SLACK)
    };
    let is_realizable = realizable.is_some_and(|r| {
        optimum
            .optimal_damping_nms_per_rad
            .iter()
            .all(|&d| inside(d, r))
    });
    let best_realizable = match realizable {
        Some((lo, hi)) if !is_realizable && hi > 0.0 => {
            // A characteristic starting at d = 0 realizes the free ring: the search's own
            // lower end stands for it.
            let lo = if lo > 0.0 {
                lo
            } else {
                problem.d_range.0.min(hi)
            };
            let constrained = OptimumProblem {
                d_range: (lo, hi),
                ..problem.clone()
            };
            if lo < hi {
                Some(optimize(response, &constrained)?)
            } else {
                let d = vec![hi; problem.dampers];
                Some(Optimum {
                    worst_case: worst_case(response, problem, &d)?,
                    optimal_damping_nms_per_rad: d,
                    evaluations: 1,
                })
            }
        }
        _ => None,
    };
    Ok(DesignOptimum {
        optimum,
        realizable_range_nms_per_rad: realizable,
        realizable: is_realizable,
        best_realizable,
    })
}
