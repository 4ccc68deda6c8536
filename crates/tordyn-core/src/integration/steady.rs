//! Steady-state amplitude characteristics (paper Figs. 10-11): for one load frequency and one
//! coil current, run the nonlinear train to its periodic steady state and take the amplitude of
//! each sensor at the load frequency (FFT over whole periods) and as half peak-to-peak.

use serde::{Deserialize, Serialize};

use super::stepper::simulate;
use super::structure::LinearStructure;
use super::types::{Coupling, Excitation, SimError, SimOptions, Start, SteadyState, TimeHistory};
use crate::damper::characteristic::CharacteristicError;
use crate::damper::Characteristic;
use crate::model::{Model, StationId};
use crate::signal::excitation::TimeFunction;
use crate::signal::spectrum::{amplitude_at, half_peak_to_peak};

/// What drives the train in a steady-state run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SteadyDrive {
    /// An ideal drive: the motor balances the brake's mean torque exactly and only the
    /// harmonic load acts (the FRF's assumption).
    #[default]
    Ideal,
    /// The model's motors and brake machine in the loop, from their operating point.
    Machines(Coupling),
}

/// Settings of a steady-state point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SteadySettings {
    /// Excitation station and its harmonic amplitude, N m.
    pub load: (StationId, f64),
    /// Highest structural frequency the step must resolve, Hz (at least 20 steps per its period).
    pub resolve_hz: f64,
    /// Minimum steps per load period.
    pub min_steps_per_period: usize,
    /// Relative period-to-period change accepted as periodic.
    pub tolerance: f64,
    /// Periods over which the amplitudes are taken (after the steady state is reached).
    pub analysis_periods: usize,
    /// Longest run, s.
    pub max_duration_s: f64,
    /// Include the friction torque M_F(i) (false: viscous only, the FRF's assumption).
    pub friction: bool,
    pub drive: SteadyDrive,
}

impl Default for SteadySettings {
    fn default() -> Self {
        SteadySettings {
            load: (0, 1.0),
            resolve_hz: 170.0,
            min_steps_per_period: 128,
            tolerance: 2e-3,
            analysis_periods: 4,
            max_duration_s: 4.0,
            friction: true,
            drive: SteadyDrive::Ideal,
        }
    }
}

impl SteadySettings {
    /// The defaults with the step resolving `top_hz`, the highest frequency of the sweep (its
    /// band's top, which follows the model's modes), instead of a fixed frequency.
    pub fn resolving(top_hz: f64) -> Self {
        SteadySettings {
            resolve_hz: top_hz,
            ..SteadySettings::default()
        }
    }
}

/// Amplitude of one sensor.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SensorAmplitude {
    pub sensor: String,
    /// Amplitude at the load frequency, by FFT, N m (or rad, rad/s).
    pub fft: f64,
    /// Half peak-to-peak over the analysis periods.
    pub half_peak_to_peak: f64,
}

/// One point of an amplitude characteristic.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SteadyPoint {
    pub current_a: f64,
    pub frequency_hz: f64,
    pub amplitudes: Vec<SensorAmplitude>,
    /// Torque of each drive (motor, brake machine) at the load frequency, N m: the motor's
    /// torque component induced by the vibration.
    #[serde(default)]
    pub drive_torques: Vec<SensorAmplitude>,
    /// Whether the periodic steady state was detected before `max_duration_s`.
    pub periodic: bool,
    pub periods: usize,
    /// Time steps per load period the run used (more than the first choice where a lightly
    /// damped resonance asked for it, [`simulate_refined`]).
    #[serde(default)]
    pub steps_per_period: usize,
    /// The run's estimate of the relative amplitude change still to come
    /// ([`crate::integration::SteadyOutcome::remaining_change`]); None before three periods.
    #[serde(default)]
    pub remaining_change: Option<f64>,
    /// How far the load-frequency amplitude strayed from its mean over the last half of the
    /// run, relative ([`crate::integration::SteadyOutcome::amplitude_spread`]): the error bound
    /// of a point that is not periodic (a persisting beat); None before 8 periods.
    #[serde(default)]
    pub amplitude_spread: Option<f64>,
    /// M_F or d came from extrapolating a characteristic.
    pub extrapolated: bool,
    pub events: usize,
}

/// Why a point failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SteadyError {
    #[error(transparent)]
    Characteristic(#[from] CharacteristicError),
    #[error(transparent)]
    Simulation(#[from] SimError),
    #[error(transparent)]
    Operating(#[from] crate::motor::OperatingError),
}

/// M_F and d of every damper at `current_a`, and whether any was extrapolated.
pub fn damper_parameters(
    model: &Model,
    current_a: f64,
) -> Result<(Vec<f64>, Vec<f64>, bool), CharacteristicError> {
    let mut extrapolated = false;
    let mut mf = Vec::new();
    let mut d = Vec::new();
    for damper in &model.dampers {
        let c = Characteristic::new(&model.characteristics[damper.characteristic]);
        let f = c.friction_torque_nm(current_a)?;
        let v = c.viscous_damping_nms_per_rad(current_a)?;
        extrapolated |= f.extrapolated || v.extrapolated;
        mf.push(f.value);
        d.push(v.value);
    }
    Ok((mf, d, extrapolated))
}

/// Most refinement of the steps per period a sharp resonance may ask of one steady state. A
/// point's warping moves its linear steady state by about `(2 pi / N)^2 / (12 zeta)` at
/// resonance, and it accepts half its tolerance (1e-3): zeta = 1e-3 needs about 1800 steps per
/// period, 14 times the minimum of 128; 256 reaches zeta = 5e-6 (a train damped by nothing but
/// a damper ring's fluid). A steady state started in its own linear steady state stops after a
/// few periods, so the refined steps cost little.
pub const MAX_STEP_REFINEMENT: usize = 256;

/// [`simulate`] with the steps per period refined where the step's frequency warping moves
/// the linear steady state too far (a lightly damped resonance at the load frequency), or a
/// sensor's reading of it (near that sensor's antiresonance): the warping error falls as the
/// step squared, so the steps grow by `sqrt(shift / (bound / 4))`, up to
/// [`MAX_STEP_REFINEMENT`] times the first choice and within
/// [`crate::limits::MAX_TIME_STEPS`] for the run; beyond, the refusal of the state's shift
/// stands (a sensor's is then let go). Returns the history and the steps per period it used.
pub fn simulate_refined(
    model: &Model,
    structure: &dyn LinearStructure,
    excitations: &[Excitation],
    drives: &[crate::motor::Drive],
    mut options: SimOptions,
    steps_per_period: usize,
) -> Result<(TimeHistory, usize), SimError> {
    let period_s = options.dt_s * steps_per_period as f64;
    // The refinement stays within the work limit of one run (and so within its memory: a run
    // records at most every step).
    let within_limit =
        (crate::limits::MAX_TIME_STEPS as f64 * period_s / options.duration_s).floor() as usize;
    let most = (MAX_STEP_REFINEMENT * steps_per_period)
        .min(within_limit)
        .max(steps_per_period);
    let mut per = steps_per_period;
    loop {
        match simulate(model, structure, excitations, drives, &options) {
            // A sensor's warping is a refinement target, not a refusal: at the limit (a sensor
            // at its own antiresonance, where no finite step brings it below) only the
            // state's own shift is held.
            Err(SimError::StepTooCoarse {
                at_sensor: true, ..
            }) if per >= most => {
                if let Some(steady) = options.steady.as_mut() {
                    steady.sensor_warping = false;
                }
            }
            Err(SimError::StepTooCoarse { shift, bound, .. }) if per < most => {
                let factor = (shift / (0.25 * bound)).sqrt().max(1.5);
                per = ((per as f64 * factor).ceil() as usize).min(most);
                options.dt_s = period_s / per as f64;
                if let Some(steady) = options.steady.as_mut() {
                    steady.period_steps = per;
                }
            }
            other => return other.map(|h| (h, per)),
        }
    }
}

/// Load periods a steady-state point may run whatever `max_duration_s` says: below a few Hz
/// the time cap allowed a handful (a drill string's 0.5 Hz: 2 periods in 4 s, 158 of 1645 points
/// never periodic), and a transient needs periods, not seconds, to be judged. Cheap where it
/// matters: a low load frequency has the fewest steps per period (the minimum).
pub const MIN_PERIODS_ALLOWED: usize = 64;

/// Steps per load period: at least `min`, and 20 per period of `resolve_hz`. (Not rounded to a
/// power of two: the amplitudes are single-bin DFTs over whole periods, exact for any count;
/// rounding up cost up to 2x the steps below `resolve_hz / 6.4`.)
pub fn steps_per_period(frequency_hz: f64, s: &SteadySettings) -> usize {
    let need = (20.0 * s.resolve_hz / frequency_hz).ceil() as usize;
    need.max(s.min_steps_per_period)
}

/// Most time steps [`steady_point`] can take at `frequency_hz` (it stops earlier once the
/// response is periodic), in floating point so that an absurd frequency cannot overflow: what a
/// caller checks against [`crate::limits::MAX_TIME_STEPS`] before a sweep.
pub fn worst_case_steps(frequency_hz: f64, s: &SteadySettings) -> f64 {
    let per = (20.0 * s.resolve_hz / frequency_hz)
        .ceil()
        .max(s.min_steps_per_period as f64);
    let periods = (s.max_duration_s * frequency_hz)
        .ceil()
        .max(MIN_PERIODS_ALLOWED.max(s.analysis_periods + 3) as f64);
    per * periods
}

/// The model's machines and loads for a steady run: the load at the excitation station carries
/// the harmonic `harmonic(mean)` about its mean, the other loads keep their means; V/f ramps
/// count as finished.
fn machines_in_loop(
    model: &Model,
    settings: &SteadySettings,
    harmonic: impl Fn(f64) -> TimeFunction,
) -> (Vec<Excitation>, Vec<crate::motor::Drive>) {
    let mut placed = false;
    let torques: Vec<TimeFunction> = model
        .loads
        .iter()
        .map(|l| {
            let mean = l.kind.time_function().map_or(0.0, |f| f.mean_nm());
            if !placed && l.station == settings.load.0 {
                placed = true;
                harmonic(mean)
            } else {
                TimeFunction::Constant { torque_nm: mean }
            }
        })
        .collect();
    let (drives, mut excitations) = crate::motor::model_drives(model, &torques);
    if !placed {
        excitations.push(Excitation {
            station: settings.load.0,
            torque: harmonic(0.0),
        });
    }
    (
        excitations,
        drives.into_iter().map(|d| d.settled()).collect(),
    )
}

/// The operating point the steady runs of `settings` start from (None with an ideal drive):
/// lets a caller refuse an overloaded train before any run.
pub fn steady_operating_point(
    model: &Model,
    structure: &dyn LinearStructure,
    settings: &SteadySettings,
) -> Result<Option<crate::motor::OperatingPoint>, crate::motor::OperatingError> {
    if settings.drive == SteadyDrive::Ideal {
        return Ok(None);
    }
    crate::motor::mean_operation(model, structure).map(|(_, op)| Some(op))
}

/// Most time steps one sweep may take, in the worst case of no early periodicity: 2e10, about
/// two hours on two cores (the lab rig's default sweep needs at most ~2e8).
pub const MAX_SWEEP_STEPS: f64 = 2e10;

/// Refuse, before any run, a sweep over `frequencies_hz` and `currents` currents whose one
/// point ([`crate::limits::MAX_TIME_STEPS`]) or whole work ([`MAX_SWEEP_STEPS`]) exceeds the
/// limits, in the worst case of [`worst_case_steps`]. `remedy` says how to ask for less.
pub fn check_sweep_work(
    frequencies_hz: &[f64],
    currents: usize,
    settings: &SteadySettings,
    remedy: (&str, &str),
) -> Result<(), crate::limits::LimitExceeded> {
    let steps: Vec<f64> = frequencies_hz
        .iter()
        .map(|&f| worst_case_steps(f, settings))
        .collect();
    crate::limits::check(
        "the time steps of one steady-state point",
        steps.iter().copied().fold(0.0, f64::max),
        crate::limits::MAX_TIME_STEPS as f64,
        remedy.0,
    )?;
    crate::limits::check(
        "the time steps of the whole sweep (at most)",
        steps.iter().sum::<f64>() * currents as f64,
        MAX_SWEEP_STEPS,
        remedy.1,
    )
}

/// The periodic steady state at one load frequency and current.
pub fn steady_point(
    model: &Model,
    structure: &dyn LinearStructure,
    frequency_hz: f64,
    current_a: f64,
    settings: &SteadySettings,
) -> Result<SteadyPoint, SteadyError> {
    let (mf, d, extrapolated) = damper_parameters(model, current_a)?;
    let per = steps_per_period(frequency_hz, settings);
    let harmonic = |mean_nm: f64| TimeFunction::Harmonic {
        mean_nm,
        amplitude_nm: settings.load.1,
        frequency_hz,
        phase_rad: 0.0,
    };
    let (excitations, drives, start) = match settings.drive {
        SteadyDrive::Ideal => (
            vec![Excitation {
                station: settings.load.0,
                torque: harmonic(0.0),
            }],
            Vec::new(),
            Start::Harmonic { frequency_hz },
        ),
        SteadyDrive::Machines(_) => {
            let (excitations, drives) = machines_in_loop(model, settings, harmonic);
            let op = crate::motor::operating_point_on(structure, &drives, &excitations)?;
            let start = Start::Operating {
                speed_rad_s: op.speed_rad_s,
                frequency_hz: Some(frequency_hz),
            };
            (excitations, drives, start)
        }
    };
    let periods_max = ((settings.max_duration_s * frequency_hz).ceil() as usize)
        .max(MIN_PERIODS_ALLOWED.max(settings.analysis_periods + 3));
    let options = SimOptions {
        steady: Some(SteadyState {
            period_steps: per,
            tolerance: settings.tolerance,
            consecutive: 2,
            // The analysed periods come after the two that showed periodicity.
            min_periods: settings.analysis_periods + 2,
            sensor_warping: true,
        }),
        dt_s: 1.0 / (frequency_hz * per as f64),
        duration_s: periods_max as f64 / frequency_hz,
        record_every: 1,
        start,
        friction_nm: if settings.friction {
            mf
        } else {
            vec![0.0; d.len()]
        },
        viscous_nms_per_rad: d,
        coupling: match settings.drive {
            SteadyDrive::Machines(c) => c,
            SteadyDrive::Ideal => Coupling::Monolithic,
        },
    };
    let (history, per) = simulate_refined(model, structure, &excitations, &drives, options, per)?;
    let outcome = history.steady_state.expect("requested");
    // Amplitudes over the last whole periods (the final sample closes the last period).
    let take = per * settings.analysis_periods.min(outcome.periods.max(1));
    let periods = take / per;
    let amplitude = |name: &str, y: &[f64]| {
        let tail = &y[y.len() - 1 - take..y.len() - 1];
        SensorAmplitude {
            sensor: name.to_string(),
            fft: amplitude_at(tail, periods),
            half_peak_to_peak: half_peak_to_peak(tail),
        }
    };
    let amplitudes = history
        .sensors
        .iter()
        .map(|(name, y)| amplitude(name, y))
        .collect();
    let drive_torques = history
        .drives
        .iter()
        .map(|d| amplitude(&d.name, &d.torque_nm))
        .collect();
    Ok(SteadyPoint {
        current_a,
        frequency_hz,
        amplitudes,
        drive_torques,
        periodic: outcome.reached,
        periods: outcome.periods,
        steps_per_period: per,
        remaining_change: Some(outcome.remaining_change).filter(|r| r.is_finite()),
        amplitude_spread: Some(outcome.amplitude_spread).filter(|r| r.is_finite()),
        extrapolated,
        events: history.events.len(),
    })
}
