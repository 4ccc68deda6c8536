//! How many modes the modal model (eq. 3.4) needs: the count is chosen from an accuracy
//! target checked against the exact dynamic-stiffness path on the model at hand, and the
//! error reached travels with the result.
//!
//! Error measure, per sensor and damper setting: `max_f ||H_modal(f)| - |H_exact(f)|| /
//! max_f |H_exact(f)|` over the frequency grid, i.e. the amplitude error relative to that
//! curve's peak in the band. A pointwise relative error is not used because the exact FRF has
//! anti-resonance zeros where any truncation error is "infinitely" large relative and
//! irrelevant to a worst case. The estimate is the maximum over every sensor and setting.
//! (For an angle or speed sensor of a free train the peak is the rigid-body response at the
//! lowest frequency; put the band's lower end where the elastic response matters.)

use rayon::prelude::*;
use serde::Serialize;

use crate::frequency_response::exact::ExactResponse;
use crate::frequency_response::{FrfError, Response};
use crate::model::{Model, SensorKind, StationId};
use crate::units::hz_to_rad_s;

use super::exact::ExactError;
use super::reduced::ModalModel;

/// Default accuracy target: 1 % of each curve's peak at every sensor over the band.
pub const DEFAULT_TARGET: f64 = 0.01;
/// Default bound on the mode count (rigid mode included) before the modal path refuses.
pub const DEFAULT_MAX_MODES: usize = 40;

/// Where the modal model must be accurate.
#[derive(Debug, Clone, PartialEq)]
pub struct TruncationCheck {
    /// Excitation station (unit torque).
    pub input: StationId,
    /// Sensors checked, by name.
    pub sensors: Vec<(String, SensorKind)>,
    /// Frequencies checked, Hz (> 0; the free train's rigid mode is singular at 0).
    pub frequency_hz: Vec<f64>,
    /// Damper coefficient sets checked, N m s/rad, one value per damper each.
    pub damper_settings: Vec<Vec<f64>>,
    /// Largest admitted error (see the module doc), e.g. 0.01.
    pub target: f64,
    /// Largest mode count tried (rigid mode included).
    pub max_modes: usize,
}

impl TruncationCheck {
    /// Every sensor of `model` (or the input station's angle when it has none), the given
    /// grid, every damper at each of `d_nms_per_rad`, default target and bound.
    pub fn every_sensor(
        model: &Model,
        input: StationId,
        frequency_hz: Vec<f64>,
        d_nms_per_rad: &[f64],
    ) -> Self {
        let mut sensors: Vec<(String, SensorKind)> = model
            .sensors
            .iter()
            .map(|s| (s.name.clone(), s.kind))
            .collect();
        if sensors.is_empty() {
            sensors.push((
                format!("angle at {}", model.stations[input].name),
                SensorKind::Angle { station: input },
            ));
        }
        TruncationCheck {
            input,
            sensors,
            frequency_hz,
            damper_settings: d_nms_per_rad
                .iter()
                .map(|&d| vec![d; model.dampers.len()])
                .collect(),
            target: DEFAULT_TARGET,
            max_modes: DEFAULT_MAX_MODES,
        }
    }

    /// Highest frequency checked, Hz.
    pub fn f_max_hz(&self) -> f64 {
        self.frequency_hz.iter().copied().fold(0.0, f64::max)
    }
}

/// The truncation error of a modal model on a [`TruncationCheck`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Truncation {
    /// Modes kept, rigid mode included.
    pub modes: usize,
    /// Whether the truncated modes' static contribution is included.
    pub static_correction: bool,
    /// Estimated error: the largest peak-relative amplitude error over the check.
    pub estimated_error: f64,
    /// Target it was chosen for.
    pub target: f64,
    /// Where the largest error occurs: sensor, frequency (Hz), damper coefficients.
    pub worst_sensor: String,
    pub worst_frequency_hz: f64,
    pub worst_damping_nms_per_rad: Vec<f64>,
    /// Error for every mode count tried, `(modes, error)`.
    pub tried: Vec<(usize, f64)>,
}

/// Why no mode count was chosen.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TruncationError {
    #[error(
        "the modal model does not reach {target:e} (peak-relative |H| error) with up to {max_modes} modes: \
         {error:.3e} with {max_modes} (errors by mode count: {tried:?}); {}",
        if *complete {
            "these are all the train's modes, so the modal and exact paths disagree beyond truncation: \
             one of them is not accurate on this model"
        } else {
            "use the exact hybrid path"
        }
    )]
    NotReached {
        target: f64,
        max_modes: usize,
        error: f64,
        tried: Vec<(usize, f64)>,
        /// The model has no more modes than were tried (a train of rigid bodies and couplings).
        complete: bool,
    },
    #[error("the truncation check has no frequency, damper setting or sensor")]
    EmptyCheck,
    #[error(transparent)]
    Frf(#[from] FrfError),
    #[error(transparent)]
    Exact(#[from] ExactError),
}

/// |H| of the reference on the check grid: `[sensor][setting][frequency]`.
pub struct Reference {
    values: Vec<Vec<Vec<f64>>>,
}

impl Reference {
    /// Evaluate `reference` (normally [`ExactResponse`]) on the check's grid.
    pub fn new(reference: &dyn Response, check: &TruncationCheck) -> Result<Self, FrfError> {
        Ok(Reference {
            values: amplitudes(reference, check)?,
        })
    }
}

fn amplitudes(r: &dyn Response, check: &TruncationCheck) -> Result<Vec<Vec<Vec<f64>>>, FrfError> {
    check
        .sensors
        .iter()
        .map(|(_, sensor)| {
            check
                .damper_settings
                .par_iter()
                .map(|d| {
                    check
                        .frequency_hz
                        .iter()
                        .map(|&f| {
                            r.response(check.input, sensor, d, hz_to_rad_s(f))
                                .map(|z| z.norm())
                        })
                        .collect::<Result<Vec<f64>, _>>()
                })
                .collect::<Result<Vec<Vec<f64>>, FrfError>>()
        })
        .collect()
}

/// The error of `candidate` against `reference` (see the module doc), with the count and
/// correction of the modal model it stands for.
pub fn truncation_error(
    candidate: &dyn Response,
    reference: &Reference,
    check: &TruncationCheck,
    modes: usize,
    static_correction: bool,
) -> Result<Truncation, FrfError> {
    let values = amplitudes(candidate, check)?;
    let mut out = Truncation {
        modes,
        static_correction,
        estimated_error: 0.0,
        target: check.target,
        worst_sensor: String::new(),
        worst_frequency_hz: f64::NAN,
        worst_damping_nms_per_rad: Vec::new(),
        tried: Vec::new(),
    };
    for (s, (name, _)) in check.sensors.iter().enumerate() {
        for (k, setting) in check.damper_settings.iter().enumerate() {
            let exact = &reference.values[s][k];
            let peak = exact.iter().copied().fold(0.0, f64::max);
            for (i, (&a, &b)) in values[s][k].iter().zip(exact).enumerate() {
                let diff = (a - b).abs();
                // A sensor the input does not reach (peak 0) is judged on the absolute error.
                let e = if peak > 0.0 { diff / peak } else { diff };
                // NaN counts as the worst error, never as a pass.
                if e.is_nan() || e > out.estimated_error {
                    out.estimated_error = if e.is_nan() { f64::INFINITY } else { e };
                    out.worst_sensor = name.clone();
                    out.worst_frequency_hz = check.frequency_hz[i];
                    out.worst_damping_nms_per_rad = setting.clone();
                }
            }
        }
    }
    Ok(out)
}

/// The error of `modal` as it stands against the exact path (e.g. for the time-domain
/// model, which integrates eq. 3.4 without the static correction).
pub fn estimate(
    modal: &ModalModel,
    check: &TruncationCheck,
) -> Result<Truncation, TruncationError> {
    if check.frequency_hz.is_empty() || check.damper_settings.is_empty() || check.sensors.is_empty()
    {
        return Err(TruncationError::EmptyCheck);
    }
    let exact = ExactResponse::new(modal.model, hz_to_rad_s(check.f_max_hz().max(1.0)));
    let reference = Reference::new(&exact, check)?;
    let mut t = truncation_error(
        modal,
        &reference,
        check,
        modal.mode_count(),
        modal.has_static_correction(),
    )?;
    t.tried = vec![(t.modes, t.estimated_error)];
    Ok(t)
}

/// The smallest statically corrected modal model that meets `check.target`: N grows by one
/// from the modes below the band's top plus one until the error against the exact path is
/// within the target, up to `check.max_modes`; beyond, [`TruncationError::NotReached`] with the
/// numbers. `wrap` adds what the caller puts around the structure (e.g. the motors'
/// impedances); it is applied to the exact reference and to every candidate alike.
pub fn select_modes<'m>(
    model: &'m Model,
    check: &TruncationCheck,
    wrap: &dyn Fn(Box<dyn Response + 'm>) -> Box<dyn Response + 'm>,
) -> Result<(Box<dyn Response + 'm>, Truncation), TruncationError> {
    if check.frequency_hz.is_empty() || check.damper_settings.is_empty() || check.sensors.is_empty()
    {
        return Err(TruncationError::EmptyCheck);
    }
    let omega_max = hz_to_rad_s(check.f_max_hz().max(1.0));
    let exact = wrap(Box::new(ExactResponse::new(model, omega_max)));
    let reference = Reference::new(exact.as_ref(), check)?;
    let hybrid =
        crate::assembly::HybridModel::resolving(model, crate::assembly::RingState::Free, omega_max);
    let max_modes = check.max_modes.max(1);
    let start = (hybrid.natural_frequencies_below(omega_max) + 1).clamp(1, max_modes);
    let all = ModalModel::with_modes(model, max_modes)?;
    // A train without shafts has fewer modes than asked: all of them are the exact model.
    let available = all.mode_count();
    let mut tried = Vec::new();
    let mut last = None;
    for n in start.min(available)..=available {
        let candidate = wrap(Box::new(all.truncated(n)));
        let mut t = truncation_error(candidate.as_ref(), &reference, check, n, true)?;
        tried.push((n, t.estimated_error));
        if t.estimated_error <= check.target {
            t.tried = tried;
            return Ok((candidate, t));
        }
        last = Some(t.estimated_error);
    }
    Err(TruncationError::NotReached {
        target: check.target,
        max_modes: available,
        error: last.unwrap_or(f64::INFINITY),
        tried,
        complete: available < max_modes,
    })
}
