//! The peak of an amplitude characteristic (paper Figs. 10-11) found, not sampled: the grid's
//! highest point refined by golden section between its neighbours, each trial a nonlinear
//! steady state of its own ([`steady_point`]). A resonance narrower than two grid steps is
//! still bracketed by the grid's maximum and its neighbours (the flanks fall monotonically
//! towards them), so the refined peak is the resonance's, not the grid's.

use serde::Serialize;

use super::steady::{steady_point, SteadyError, SteadySettings};
use super::LinearStructure;
use crate::model::Model;
use crate::numeric::golden_section_min;

/// Relative width in f to which the peak is bracketed: a resonance of damping ratio zeta is
/// flat to `(1e-4 / zeta)^2` over it, below 1e-4 of the peak for any zeta above 1e-2 and,
/// near resonance where |H| varies fastest, within the steady state's own tolerance (1e-3)
/// down to zeta 3e-3.
pub const SWEEP_PEAK_TOLERANCE: f64 = 1e-4;

/// The refined peak of one curve (one current, one sensor).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SweepPeak {
    /// Load frequency of the peak, Hz.
    pub frequency_hz: f64,
    /// Steady-state amplitude there, in the sensor's unit.
    pub amplitude: f64,
    /// True when refined between grid points (false: the grid's end, or a grid of one point).
    pub refined: bool,
    /// Steady states run for the refinement.
    pub evaluations: usize,
    /// The resonance inside the bracket is sharper than any steady state resolves (an undamped
    /// or nearly undamped mode: the step's warping moves its linear steady state beyond the
    /// tolerance even at the most refined step): the peak is unbounded for the time domain,
    /// `amplitude` and `frequency_hz` are then the highest steady state found, a lower bound.
    pub unbounded: bool,
}

/// The peak of sensor `sensor` (index into `model.sensors`) at `current_a` over the grid
/// `points` (load frequency Hz, amplitude), increasing in f.
pub fn refine_sweep_peak(
    model: &Model,
    structure: &dyn LinearStructure,
    current_a: f64,
    sensor: usize,
    points: &[(f64, f64)],
    settings: &SteadySettings,
) -> Result<Option<SweepPeak>, SteadyError> {
    let Some(k) = (0..points.len()).max_by(|&a, &b| points[a].1.total_cmp(&points[b].1)) else {
        return Ok(None);
    };
    let (f_grid, a_grid) = points[k];
    if k == 0 || k + 1 == points.len() {
        // A maximum at the band's end: the end itself.
        return Ok(Some(SweepPeak {
            frequency_hz: f_grid,
            amplitude: a_grid,
            refined: false,
            evaluations: 0,
            unbounded: false,
        }));
    }
    let (lo, hi) = (points[k - 1].0, points[k + 1].0);
    let mut failure = None;
    let mut unresolved = false;
    let mut best = (f_grid, a_grid);
    let mut evaluations = 0;
    let (f, neg) = golden_section_min(
        |f| {
            evaluations += 1;
            match steady_point(model, structure, f, current_a, settings) {
                Ok(p) => {
                    let a = p.amplitudes[sensor].fft;
                    if a > best.1 {
                        best = (f, a);
                    }
                    -a
                }
                // Approaching an undamped resonance: the response grows beyond what a step
                // resolves; the golden section goes on towards it, the peak is unbounded.
                Err(SteadyError::Simulation(
                    crate::integration::SimError::StepTooCoarse { .. }
                    | crate::integration::SimError::Start,
                )) => {
                    unresolved = true;
                    f64::NEG_INFINITY
                }
                Err(e) => {
                    failure.get_or_insert(e);
                    0.0
                }
            }
        },
        lo,
        hi,
        SWEEP_PEAK_TOLERANCE * hi,
    );
    if let Some(e) = failure {
        return Err(e);
    }
    if unresolved {
        return Ok(Some(SweepPeak {
            frequency_hz: best.0,
            amplitude: best.1,
            refined: false,
            evaluations,
            unbounded: true,
        }));
    }
    let (frequency_hz, amplitude) = if -neg > a_grid {
        (f, -neg)
    } else {
        (f_grid, a_grid)
    };
    Ok(Some(SweepPeak {
        frequency_hz,
        amplitude,
        refined: true,
        evaluations,
        unbounded: false,
    }))
}
