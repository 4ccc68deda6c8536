//! The per-frequency open-loop optimum i0(f) of the `scheduled` strategy (physics-notes §6:
//! "adaptive scheduling of i0(f) from the open-loop optimum map by tracking the dominant
//! excitation frequency").
//!
//! Eq. (5.1) picks one coefficient for a whole band, `d0 = argmin_d max_f |H(f, d)|`. A
//! controller that knows the excitation frequency can do better: at each frequency f of a grid
//! it takes `d*(f) = argmin_d |H(f, d)|` of one sensor for a unit torque at the input, over
//! what the characteristic can realize, `[d(0 A), d(i_max)]`, and the current i0(f) that
//! realizes it through the inverse of d(i). Friction is neglected, as for eq. (5.1).
//!
//! At each frequency the FRF's [`Response::port_block`] gives every d its response from one set
//! of solves (a small Woodbury system per d, see `frequency_response::block`), with the
//! per-point solve where its check does not pass.
//!
//! A property worth knowing when reading a map: for one damper on an undamped structure the
//! receptances are real, and with `t = d / (w J_r)` the ring impedance is `z = -w^2 J_r t /
//! (t + i)`, so `|H|^2` is a ratio of two linear functions of `t^2`: monotone in d. The
//! per-frequency optimum is then always an end of the range (free ring below Den Hartog's
//! invariant point P, locked ring above it, physics-notes §4); interior optima need structural
//! damping or several dampers sharing a setting.

use rayon::prelude::*;
use serde::Serialize;

use crate::assembly::chain::complex_abs;
use crate::damper::characteristic::CharacteristicError;
use crate::damper::Characteristic;
use crate::frequency_response::block::PortBlock;
use crate::frequency_response::{FrfError, Response};
use crate::model::{Model, SensorKind, StationId};
use crate::numeric::golden_section_min;
use crate::units::hz_to_rad_s;

/// What the map is computed for.
#[derive(Debug, Clone, PartialEq)]
pub struct MapProblem {
    /// Excitation station (unit harmonic torque, the load input).
    pub input: StationId,
    /// The sensor whose response is minimized, by name and kind.
    pub sensor: (String, SensorKind),
    /// Frequency grid, Hz: finite, positive, strictly increasing.
    pub frequency_hz: Vec<f64>,
    /// An independent coefficient per damper instead of one common value, by coordinate
    /// descent: at one frequency |H| is smooth in d. (Eq. 5.1's maximum over the band is not,
    /// which is why [`super::open_loop`] uses a simplex search there.)
    pub per_damper: bool,
}

/// What one damper's characteristic can realize (physics-notes §3).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct DamperRange {
    /// d at 0 A, N m s/rad: the passive damper.
    pub d_zero_current_nms_per_rad: f64,
    /// Largest admissible coil current, A: `max_current_a` of the file when it extrapolates,
    /// else the smaller of it and the table's end.
    pub max_current_a: f64,
    /// d at `max_current_a`, N m s/rad.
    pub d_max_current_nms_per_rad: f64,
}

/// Where the optimum sits relative to the realizable range of a damper.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Bound {
    /// Inside the range, or at an end beyond which the response does not fall.
    Interior,
    /// At d(0 A) > 0 and the response still falls below it: the unconstrained optimum wants
    /// less damping than the fluid gives at 0 A; the current is clipped to 0 A.
    BelowRange,
    /// At d(i_max) and the response still falls beyond it: the unconstrained optimum wants
    /// more damping than the admissible current gives; the current is clipped to i_max.
    AboveRange,
}

/// The optimum at one frequency.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MapPoint {
    /// Frequency, Hz.
    pub frequency_hz: f64,
    /// d*(f) per damper, N m s/rad.
    pub d_opt_nms_per_rad: Vec<f64>,
    /// i0(f) per damper, A: the lowest current realizing d*(f) (`current_for_damping`).
    pub current_a: Vec<f64>,
    /// Per damper: whether i0 lies beyond the characteristic's table (extrapolated).
    pub current_extrapolated: Vec<bool>,
    /// Per damper: whether the unconstrained optimum lies outside the realizable range.
    pub bound: Vec<Bound>,
    /// |H(f, d*)| (N m per N m for a torque sensor, rad/(N m) angle, rad/s/(N m) speed).
    pub response_opt: f64,
    /// |H(f, d(0 A))|, same unit.
    pub response_zero_current: f64,
    /// |H(f, d(i_max))|, same unit.
    pub response_max_current: f64,
}

/// The map i0(f): the per-frequency optimum on a grid.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OptimumMap {
    /// Sensor whose response is minimized.
    pub sensor: String,
    /// Realizable range per damper.
    pub ranges: Vec<DamperRange>,
    /// One point per grid frequency, in increasing frequency.
    pub points: Vec<MapPoint>,
}

/// Why a map could not be computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MapError {
    #[error("the model has no damper: there is no current to schedule")]
    NoDamper,
    #[error("the frequency grid is empty")]
    EmptyGrid,
    #[error("the frequency grid must be finite, positive and strictly increasing: {found} Hz follows {previous} Hz")]
    BadGrid { previous: f64, found: f64 },
    #[error(transparent)]
    Characteristic(#[from] CharacteristicError),
    #[error("the dampers' realizable ranges do not overlap ({lo} > {hi} N m s/rad): no common coefficient; use one per damper")]
    NoCommonRange { lo: f64, hi: f64 },
    #[error(transparent)]
    Frf(#[from] FrfError),
    #[error("the response at {frequency_hz} Hz is not finite (numerical failure)")]
    NotFinite { frequency_hz: f64 },
}

/// Points of the logarithmic bracketing scan of d over the range (the response is smooth and,
/// for one damper, monotone in d: a coarse scan brackets the minimum).
const SCAN_POINTS: usize = 48;
/// Width of the golden-section refinement in ln d (or, on a bracket starting at 0, relative to
/// its end): the response is smooth in d, so its minimum value errs to second order, ~1e-20.
const REFINE_TOLERANCE: f64 = 1e-10;
/// Responses equal to this relative margin are ties; the smallest d (least coil current) wins.
const TIE_TOLERANCE: f64 = 1e-12;
/// How far beyond a range end the one-sided check of [`Bound`] looks (relative in d).
const BEYOND: f64 = 1e-4;
/// On a range from 0, the scan's smallest nonzero d relative to the largest: below it the ring
/// is free to ~1e-12 at any frequency where a nonzero d matters.
const FLOOR_RELATIVE: f64 = 1e-6;

/// An upper bound of the FRF evaluations [`optimum_map`] makes per frequency (for a caller's
/// work limit): one bracketed search is the scan, at most ~50 golden-section steps, the
/// candidates and the bound check; the per-damper descent repeats it per damper and sweep.
pub fn evaluations_per_frequency(dampers: usize, per_damper: bool) -> usize {
    let search = SCAN_POINTS + 1 + 60 + 2;
    let descent = if per_damper && dampers > 1 {
        DESCENT_SWEEPS * dampers * search + 2 * dampers * dampers
    } else {
        0
    };
    search + 3 + descent
}

/// The realizable range of each damper of `model`.
pub fn damper_ranges(model: &Model) -> Result<Vec<DamperRange>, CharacteristicError> {
    model
        .dampers
        .iter()
        .map(|damper| {
            let table = &model.characteristics[damper.characteristic];
            let c = Characteristic::new(table);
            let last = table.current_a[table.current_a.len() - 1];
            let max_current_a = if table.extrapolate {
                table.max_current_a
            } else {
                table.max_current_a.min(last)
            };
            Ok(DamperRange {
                d_zero_current_nms_per_rad: c.viscous_damping_nms_per_rad(0.0)?.value,
                max_current_a,
                d_max_current_nms_per_rad: c.viscous_damping_nms_per_rad(max_current_a)?.value,
            })
        })
        .collect()
}

/// The response of one sensor at one frequency for any coefficients: the port block where its
/// check passes, else the per-point solve.
struct AtFrequency<'a> {
    response: &'a dyn Response,
    input: StationId,
    sensor: &'a SensorKind,
    omega_rad_s: f64,
    block: Option<PortBlock>,
}

impl AtFrequency<'_> {
    fn magnitude(&self, d: &[f64]) -> Result<f64, FrfError> {
        let z = match self.block.as_ref().and_then(|b| b.response(d)) {
            Some(z) => z,
            None => self
                .response
                .response(self.input, self.sensor, d, self.omega_rad_s)?,
        };
        Ok(complex_abs(z))
    }
}

/// Minimum of `g` over `[lo, hi]` (`0 <= lo <= hi`): a scan in ln d, golden section in the
/// bracket of the scan's minimum, and both ends as candidates; ties go to the smallest d.
fn minimize_on_range(
    g: &mut dyn FnMut(f64) -> Result<f64, FrfError>,
    lo: f64,
    hi: f64,
) -> Result<(f64, f64), FrfError> {
    if hi <= lo {
        return Ok((lo, g(lo)?));
    }
    let floor = if lo > 0.0 { lo } else { hi * FLOOR_RELATIVE };
    let (l0, l1) = (floor.ln(), hi.ln());
    let mut xs: Vec<f64> = Vec::with_capacity(SCAN_POINTS + 1);
    if lo == 0.0 {
        xs.push(0.0);
    }
    xs.extend(
        (0..SCAN_POINTS).map(|k| (l0 + (l1 - l0) * k as f64 / (SCAN_POINTS - 1) as f64).exp()),
    );
    // The ends exactly (exp(ln x) may differ from x in the last bit).
    xs[0] = lo;
    *xs.last_mut().expect("scan has points") = hi;
    let values: Vec<f64> = xs.iter().map(|&d| g(d)).collect::<Result<_, _>>()?;
    let k = (0..xs.len())
        .min_by(|&a, &b| values[a].total_cmp(&values[b]))
        .unwrap_or(0);
    let (a, b) = (xs[k.saturating_sub(1)], xs[(k + 1).min(xs.len() - 1)]);
    let mut failure = None;
    let mut cost = |d: f64| match g(d) {
        Ok(v) => v,
        Err(e) => {
            failure.get_or_insert(e);
            f64::INFINITY
        }
    };
    let refined = if a > 0.0 {
        let (ld, v) = golden_section_min(|l| cost(l.exp()), a.ln(), b.ln(), REFINE_TOLERANCE);
        (ld.exp().clamp(lo, hi), v)
    } else {
        golden_section_min(&mut cost, a, b, REFINE_TOLERANCE * b)
    };
    if let Some(e) = failure {
        return Err(e);
    }
    // A refinement that ends within its width of an end is that end: the end's exact value
    // then decides, and the bound check sees the optimum at the end.
    let width = if a > 0.0 {
        REFINE_TOLERANCE
    } else {
        REFINE_TOLERANCE * b / hi
    };
    let near = |x: f64, end: f64| end > 0.0 && (x / end).ln().abs() <= 4.0 * width;
    let refined = if near(refined.0, hi) {
        (hi, values[xs.len() - 1])
    } else if near(refined.0, lo) || (lo == 0.0 && refined.0 <= 4.0 * width * hi) {
        (lo, values[0])
    } else {
        refined
    };
    let mut candidates = [
        (xs[k], values[k]),
        refined,
        (lo, values[0]),
        (hi, values[xs.len() - 1]),
    ];
    candidates.sort_by(|p, q| p.0.total_cmp(&q.0));
    let best = candidates.iter().map(|c| c.1).fold(f64::INFINITY, f64::min);
    Ok(candidates
        .into_iter()
        .find(|c| c.1 <= best * (1.0 + TIE_TOLERANCE))
        .unwrap_or((lo, values[0])))
}

/// The one-sided check of [`Bound`] for a coefficient `d` with response `value` on `[lo, hi]`.
fn bound_of(
    g: &mut dyn FnMut(f64) -> Result<f64, FrfError>,
    d: f64,
    value: f64,
    lo: f64,
    hi: f64,
) -> Result<Bound, FrfError> {
    let falls = |beyond: f64| beyond < value * (1.0 - TIE_TOLERANCE);
    if d >= hi && falls(g(hi * (1.0 + BEYOND))?) {
        Ok(Bound::AboveRange)
    } else if lo > 0.0 && d <= lo && falls(g(lo * (1.0 - BEYOND))?) {
        Ok(Bound::BelowRange)
    } else {
        Ok(Bound::Interior)
    }
}

/// Sweeps at most of the per-damper coordinate descent (it stops earlier once a sweep lowers
/// the response by less than [`TIE_TOLERANCE`] relative).
const DESCENT_SWEEPS: usize = 20;

fn optimum_at(
    model: &Model,
    at: &AtFrequency,
    ranges: &[DamperRange],
    common: (f64, f64),
    per_damper: bool,
) -> Result<MapPoint, MapError> {
    let n = ranges.len();
    let frequency_hz = crate::units::rad_s_to_hz(at.omega_rad_s);
    let (clo, chi) = common;
    let mut d = vec![clo; n];
    let mut bound = vec![Bound::Interior; n];
    if clo <= chi {
        let mut g = |x: f64| at.magnitude(&vec![x; n]);
        let (x, v) = minimize_on_range(&mut g, clo, chi)?;
        d.fill(x);
        bound.fill(bound_of(&mut g, x, v, clo, chi)?);
    } else if per_damper {
        for (dj, r) in d.iter_mut().zip(ranges) {
            *dj = r.d_zero_current_nms_per_rad;
        }
    } else {
        return Err(MapError::NoCommonRange { lo: clo, hi: chi });
    }
    let mut value = at.magnitude(&d)?;
    if per_damper && n > 1 {
        for _sweep in 0..DESCENT_SWEEPS {
            let before = value;
            for (j, r) in ranges.iter().enumerate() {
                let (lo, hi) = (r.d_zero_current_nms_per_rad, r.d_max_current_nms_per_rad);
                let mut trial = d.clone();
                let mut g = |x: f64| {
                    trial[j] = x;
                    at.magnitude(&trial)
                };
                let (x, v) = minimize_on_range(&mut g, lo, hi)?;
                if v < value {
                    d[j] = x;
                    value = v;
                }
            }
            if before - value <= TIE_TOLERANCE * before {
                break;
            }
        }
        for (j, r) in ranges.iter().enumerate() {
            let (lo, hi) = (r.d_zero_current_nms_per_rad, r.d_max_current_nms_per_rad);
            let mut trial = d.clone();
            let mut g = |x: f64| {
                trial[j] = x;
                at.magnitude(&trial)
            };
            bound[j] = bound_of(&mut g, d[j], value, lo, hi)?;
        }
    }
    let zero: Vec<f64> = ranges
        .iter()
        .map(|r| r.d_zero_current_nms_per_rad)
        .collect();
    let full: Vec<f64> = ranges.iter().map(|r| r.d_max_current_nms_per_rad).collect();
    let (response_zero_current, response_max_current) =
        (at.magnitude(&zero)?, at.magnitude(&full)?);
    if !(value.is_finite() && response_zero_current.is_finite() && response_max_current.is_finite())
    {
        return Err(MapError::NotFinite { frequency_hz });
    }
    let mut current_a = Vec::with_capacity(n);
    let mut current_extrapolated = Vec::with_capacity(n);
    for (damper, &dj) in model.dampers.iter().zip(&d) {
        let c = Characteristic::new(&model.characteristics[damper.characteristic]);
        let i = c.current_for_damping(dj)?;
        current_a.push(i.value);
        current_extrapolated.push(i.extrapolated);
    }
    Ok(MapPoint {
        frequency_hz,
        d_opt_nms_per_rad: d,
        current_a,
        current_extrapolated,
        bound,
        response_opt: value,
        response_zero_current,
        response_max_current,
    })
}

/// Compute the map i0(f) on `problem`'s grid, parallel over the frequencies.
pub fn optimum_map(
    model: &Model,
    response: &dyn Response,
    problem: &MapProblem,
) -> Result<OptimumMap, MapError> {
    if model.dampers.is_empty() {
        return Err(MapError::NoDamper);
    }
    let grid = &problem.frequency_hz;
    if grid.is_empty() {
        return Err(MapError::EmptyGrid);
    }
    let mut previous = 0.0;
    for &f in grid {
        if !(f.is_finite() && f > previous) {
            return Err(MapError::BadGrid { previous, found: f });
        }
        previous = f;
    }
    let ranges = damper_ranges(model)?;
    let common = ranges.iter().fold((0.0f64, f64::INFINITY), |(lo, hi), r| {
        (
            lo.max(r.d_zero_current_nms_per_rad),
            hi.min(r.d_max_current_nms_per_rad),
        )
    });
    let (_, sensor) = &problem.sensor;
    let points = grid
        .par_iter()
        .map(|&f| {
            let omega_rad_s = hz_to_rad_s(f);
            let block = response
                .port_block(problem.input, sensor, omega_rad_s)
                .and_then(Result::ok);
            let at = AtFrequency {
                response,
                input: problem.input,
                sensor,
                omega_rad_s,
                block,
            };
            optimum_at(model, &at, &ranges, common, problem.per_damper).map(|mut p| {
                // The grid's own value, not its round trip through rad/s.
                p.frequency_hz = f;
                p
            })
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(OptimumMap {
        sensor: problem.sensor.0.clone(),
        ranges,
        points,
    })
}

impl OptimumMap {
    /// i0 of `damper` at `frequency_hz`, A, for the strategy at run time (no allocation, a
    /// binary search): linear in f between the grid points (between two points on either side
    /// of a switch from 0 A to i_max it ramps, as a finer grid would show the switch), the end
    /// values held outside the grid. A NaN frequency gives NaN: the caller decides what to
    /// apply while its frequency estimate is not valid. Panics if `damper` is not a damper
    /// index of the model (a programming error, as for slice indexing).
    pub fn current_at(&self, damper: usize, frequency_hz: f64) -> f64 {
        let p = &self.points;
        if frequency_hz.is_nan() {
            return f64::NAN;
        }
        if frequency_hz <= p[0].frequency_hz {
            return p[0].current_a[damper];
        }
        let k = p.partition_point(|q| q.frequency_hz <= frequency_hz);
        if k >= p.len() {
            return p[p.len() - 1].current_a[damper];
        }
        let (a, b) = (&p[k - 1], &p[k]);
        let t = (frequency_hz - a.frequency_hz) / (b.frequency_hz - a.frequency_hz);
        a.current_a[damper] + t * (b.current_a[damper] - a.current_a[damper])
    }

    /// [`Self::current_at`] for every damper into `out` (its first `min(out.len(), dampers)`
    /// entries).
    pub fn currents_at(&self, frequency_hz: f64, out: &mut [f64]) {
        for (j, o) in out.iter_mut().enumerate().take(self.ranges.len()) {
            *o = self.current_at(j, frequency_hz);
        }
    }
}
