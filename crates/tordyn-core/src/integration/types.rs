//! Inputs and outputs of a time-domain run: excitations, motors, settings, histories.

use serde::{Deserialize, Serialize};

use crate::model::StationId;
use crate::signal::excitation::TimeFunction;

/// An external torque on a station.
#[derive(Debug, Clone, PartialEq)]
pub struct Excitation {
    pub station: StationId,
    pub torque: TimeFunction,
}

/// How the motors' electrical states are coupled with the train in a step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Coupling {
    /// Electrical and mechanical states solved together by the trapezoidal rule (Newton on the
    /// drive torques at the end of the step): second order, no splitting error.
    #[default]
    Monolithic,
    /// The paper's step-by-step extrapolation (sec. 4): each step integrates the motor with the
    /// station speed extrapolated linearly from the last step, then the train with the motor
    /// torque so found.
    Extrapolated,
}

impl Coupling {
    /// The name the command line and the outputs use (`monolithic`, `extrapolated`).
    pub fn name(self) -> &'static str {
        match self {
            Coupling::Monolithic => "monolithic",
            Coupling::Extrapolated => "extrapolated",
        }
    }
}

/// Initial state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Start {
    /// At rest.
    Rest,
    /// The linear (friction-free, viscous rings) harmonic steady state of the harmonic parts of
    /// the excitations at `frequency_hz`: shortens the transient of a steady-state run.
    Harmonic { frequency_hz: f64 },
    /// Steady operation at `speed_rad_s`: the train rotating uniformly, twisted by the mean
    /// torques, the drives' electrical states in their steady state at that speed; plus the
    /// harmonic state of [`Start::Harmonic`] when `frequency_hz` is given.
    Operating {
        speed_rad_s: f64,
        frequency_hz: Option<f64>,
    },
}

/// Run until the response is periodic: after each period of `period_steps` steps, compare the
/// last period of every sensor with the one before; stop when they differ by at most
/// `tolerance` times the period's largest |value| for `consecutive` periods in a row, and at
/// least `min_periods` periods have run (so the periods analysed afterwards are all settled).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SteadyState {
    pub period_steps: usize,
    pub tolerance: f64,
    pub consecutive: usize,
    pub min_periods: usize,
    /// Hold the step's warping below the bound at each watched sensor too, not only in the
    /// state as a whole ([`SimError::StepTooCoarse`] with `at_sensor`): a sensor near its own
    /// antiresonance moves by more than the state does. A sweep point asks for it as a
    /// refinement target ([`crate::integration::steady::simulate_refined`]).
    pub sensor_warping: bool,
}

/// Whether and when a periodic steady state was reached.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SteadyOutcome {
    pub reached: bool,
    /// Periods simulated.
    pub periods: usize,
    /// Estimated relative change of the load-frequency amplitudes still to come after the last
    /// period (the geometric tail of the beat of the free modes; NaN before three periods):
    /// the steady state's own convergence estimate.
    pub remaining_change: f64,
    /// The largest relative excursion of the load-frequency amplitudes from their mean over
    /// the last half of the run: the error bound of a point that is not periodic but whose
    /// fluctuation is bounded (NaN before 8 periods).
    pub amplitude_spread: f64,
}

/// Simulation settings.
#[derive(Debug, Clone, PartialEq)]
pub struct SimOptions {
    /// Stop early at a periodic steady state (then `duration_s` is the upper limit).
    pub steady: Option<SteadyState>,
    /// Fixed step, s.
    pub dt_s: f64,
    /// Duration, s.
    pub duration_s: f64,
    /// Record every n-th step.
    pub record_every: usize,
    pub start: Start,
    /// Friction torque M_F per damper, N m (0: viscous only).
    pub friction_nm: Vec<f64>,
    /// Viscous coefficient d per damper, N m s/rad.
    pub viscous_nms_per_rad: Vec<f64>,
    /// Coupling of the drives' electrical states with the train.
    pub coupling: Coupling,
}

/// A coil-current program for [`super::simulate_with_coils`]: each damper's current follows its
/// command through the coil's first-order lag (`coil_time_constant_s`, [`crate::damper::CoilLag`]),
/// and M_F, d follow the actual current through the damper's characteristic at every step.
#[derive(Debug, Clone, PartialEq)]
pub struct CoilCurrents {
    /// Actual coil current per damper at t = 0, A.
    pub initial_a: Vec<f64>,
    /// Commanded current per damper from t = 0 on, A (a step when it differs from the initial).
    pub command_a: Vec<f64>,
    /// Whether the friction torque M_F(i) acts (false: the viscous part d(i) only).
    pub friction: bool,
}

/// Stick-slip transitions.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum EventKind {
    /// The ring locked to the shaft (slip reached zero with the holding torque below M_F).
    Stick,
    /// The holding torque exceeded M_F: the ring slips again.
    BreakAway,
}

impl EventKind {
    /// The event as the outputs write it (`stick`, `break-away`).
    pub fn name(self) -> &'static str {
        match self {
            EventKind::Stick => "stick",
            EventKind::BreakAway => "break-away",
        }
    }
}

/// A located transition.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Event {
    pub time_s: f64,
    pub damper: usize,
    pub kind: EventKind,
}

/// Energy over the run, J. `residual = stored_change - (work_in - dissipated)`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EnergyBalance {
    pub work_in_j: f64,
    /// Structural dissipation by element (Voigt, couplings, external).
    pub structural_dissipation_j: Vec<(String, f64)>,
    /// Work each damper takes out of the shaft and its ring, `integral of -M_D dOmega dt`
    /// (friction and viscous; with Bouc-Wen also the hysteretic part, which over a closed loop
    /// is the loop area and within a loop may return some of it: tordyn counts no energy as
    /// stored in z, so this is the work done, exactly what the energy balance needs).
    pub damper_dissipation_j: Vec<f64>,
    pub stored_change_j: f64,
    pub residual_j: f64,
    /// |residual| / max(|work in|, total dissipation, |stored change|, |stored energy| at
    /// the start and at the end): the scale the run's verdict judges it on, so that a train
    /// turning steadily without load (exchanging only rounding noise) reports ~1e-15, not the
    /// residual over that noise.
    pub relative_residual: f64,
}

/// Recorded time histories.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TimeHistory {
    pub time_s: Vec<f64>,
    /// Per sensor: name and values (N m, rad or rad/s).
    pub sensors: Vec<(String, Vec<f64>)>,
    /// Per damper: slip speed shaft - ring, rad/s.
    pub slip_rad_s: Vec<Vec<f64>>,
    /// Per damper: torque on the shaft, N m.
    pub damper_torque_nm: Vec<Vec<f64>>,
    /// Per damper: actual coil current, A (empty without a coil program: currents held).
    pub coil_current_a: Vec<Vec<f64>>,
    pub events: Vec<Event>,
    /// Per drive: torque, station speed and stator current.
    pub drives: Vec<DriveHistory>,
    pub energy: EnergyBalance,
    pub steps: usize,
    /// Trial sub-steps taken to locate the stick-slip events (each one solve of the step's
    /// equations, as a whole step): the cost of event location beside `steps`.
    pub event_trial_steps: usize,
    /// Evaluations of the drives' (and smooth dampers') end torques in the monolithic coupling
    /// ([`Coupling::Monolithic`]) over all steps and trial sub-steps: each one every
    /// speed-dependent machine's electrical step at a trial end speed. A coupled step costs one
    /// plus its Newton iterations (plus backtracking trials with smooth laws): the cost of the
    /// coupling beside `steps`.
    pub coupling_evaluations: usize,
    /// Set when the run looked for a periodic steady state.
    pub steady_state: Option<SteadyOutcome>,
}

/// Recorded quantities of one drive.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DriveHistory {
    pub name: String,
    /// Torque on the station, N m.
    pub torque_nm: Vec<f64>,
    /// Station speed, rad/s.
    pub speed_rad_s: Vec<f64>,
    /// Stator current space-vector magnitude (phase peak), A; 0 for ideal sources.
    pub stator_current_a: Vec<f64>,
}

/// Why a simulation failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    #[error("the step matrix is singular at t = {t_s} s")]
    Singular { t_s: f64 },
    #[error("the solution is not finite at t = {t_s} s (divergence)")]
    NonFinite { t_s: f64 },
    #[error("invalid settings: {0}")]
    Settings(String),
    /// A strategy's internal state (an observer's estimate) or a reading it was given is not
    /// finite: the run is a numerical failure, not a result.
    #[error("at t = {t_s} s the controller's state is not finite: {message}")]
    ControllerState { t_s: f64, message: String },
    #[error("the harmonic start could not be computed (no linear steady state: an undamped resonance at the load frequency?)")]
    Start,
    /// The run's energy balance does not close: its histories are not a solution.
    #[error("the energy balance of the run does not close (relative residual {relative_residual:.1e} > {bound:.0e}): the result is not trustworthy (an undamped resonance?)")]
    EnergyBalance { relative_residual: f64, bound: f64 },
    /// The step's frequency warping moves the linear steady state at the load frequency by more
    /// than `bound`: the periodic solution would be the step's artefact, not the train's.
    #[error("at {frequency_hz} Hz the time step moves the linear steady state by {shift:.1e} (more than {bound}): the resonance there is too sharp for the steps per period a run refines to (an undamped or nearly undamped resonance at the load frequency): leave that frequency out, or give the structure its damping in the model (retardation_time_s, damping_nms_per_rad)")]
    StepTooCoarse {
        frequency_hz: f64,
        shift: f64,
        bound: f64,
        /// The shift is that of a sensor ([`SteadyState::sensor_warping`]); the state's own is
        /// within the bound.
        at_sensor: bool,
    },
    #[error("the operating-point start needs a train free to rotate (no grounded station)")]
    Grounded,
}
