//! The controller interface of the sampled-data loop (issue 13 item 2; docs/closed-loop.md):
//! one trait, measurements in, set-points out, and the open-loop strategy `constant`.
//!
//! A strategy is built from the [`Model`] (its damper stations, characteristics and ring
//! inertias) and its own parameters, and is then called once per sample by
//! [`crate::integration::simulate_controlled`]. Its `update` must not allocate (the loop runs
//! thousands of samples per simulated second; `tests/no_alloc_step.rs` checks a controlled
//! run).

use crate::damper::Characteristic;
use crate::model::Model;

/// What the controller sees at a sampling instant.
#[derive(Debug, Clone, Copy)]
pub struct Sample<'a> {
    /// Sampling instant t_k, s.
    pub time_s: f64,
    /// Sampling period, s.
    pub period_s: f64,
    /// Measured value of each loop sensor after its measurement model
    /// ([`super::sampled::Measurement`]), in the order of
    /// [`super::sampled::LoopSettings::sensors`] (N m, rad or rad/s).
    pub measured: &'a [f64],
    /// Whether each reading is valid (false while the sensor has dropped out; it then reads 0).
    pub valid: &'a [bool],
    /// Actual coil current of each damper as the amplifier reports it at t_k, A.
    pub coil_current_a: &'a [f64],
    /// The strategy's own set-points of the previous sample, A (the initial currents at the
    /// first sample).
    pub last_setpoint_a: &'a [f64],
}

/// A semi-active control strategy: measurements in, per-damper current set-points out
/// (physics-notes §6). The loop clamps each set-point to `[0, max admissible current]` of the
/// damper's characteristic and holds it until the next sample (zero-order hold).
pub trait Strategy: Send {
    /// Short name (`constant`, `on-off`, ...), as a control file would write it.
    fn name(&self) -> &'static str;

    /// Forget every internal state (observers, filters): the next call of
    /// [`Self::update`] is the first of a run. The loop calls it before a run.
    fn reset(&mut self);

    /// Compute the set-points at a sample into `setpoints_a` (one per damper, A; on entry the
    /// previous set-points). Must not allocate.
    fn update(&mut self, sample: &Sample<'_>, setpoints_a: &mut [f64]);

    /// Names of the diagnostic signals (an estimated frequency, an observer's slip), recorded
    /// per sample in the history; called once per run.
    fn diagnostic_names(&self) -> Vec<String> {
        Vec::new()
    }

    /// Whether the strategy's internal state (an observer's estimate) is still finite after
    /// the last [`Self::update`]: an error says what is not. The loop stops the run with it
    /// rather than let a NaN estimate fall back silently to some current. Must not allocate
    /// unless it fails.
    fn check_state(&self) -> Result<(), String> {
        Ok(())
    }

    /// The diagnostic signals after the last [`Self::update`] into `out`
    /// (`diagnostic_names().len()` values). NaN means "no value" (e.g. no frequency locked
    /// yet); writers leave it empty (CSV) or null (JSON). Must not allocate.
    fn diagnostics(&self, out: &mut [f64]) {
        let _ = out;
    }

    /// Whether every internal state (observer, filters) is finite: a state that is not would
    /// stay so for the rest of the run and freeze the set-points, so the rig's controller
    /// resets a strategy that fails this and commands the safe current (docs/rig-protocol.md).
    /// Must not allocate.
    fn healthy(&self) -> bool {
        true
    }
}

/// Why a strategy could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{message}")]
pub struct StrategyError {
    pub message: String,
    /// The design's numerics failed (a Riccati solution refused by its check, an unstable
    /// filter), not its parameters: the strategy is reported failed while the others run.
    pub design: bool,
}

impl StrategyError {
    /// Parameters the strategy cannot be built from (the user's input).
    pub fn new(message: String) -> Self {
        StrategyError {
            message,
            design: false,
        }
    }

    /// A numerical failure of the design.
    pub fn design(message: String) -> Self {
        StrategyError {
            message,
            design: true,
        }
    }
}

/// Every damper's current checked admissible by its characteristic.
pub(crate) fn check_currents(model: &Model, currents_a: &[f64]) -> Result<(), StrategyError> {
    let nd = model.dampers.len();
    if currents_a.len() != nd {
        return Err(StrategyError::new(format!(
            "{nd} dampers need {nd} currents, found {}",
            currents_a.len()
        )));
    }
    for (d, &i) in model.dampers.iter().zip(currents_a) {
        let c = Characteristic::new(&model.characteristics[d.characteristic]);
        c.friction_torque_nm(i)
            .map_err(|e| StrategyError::new(format!("damper `{}`: {e}", d.name)))?;
    }
    Ok(())
}

/// Today's open loop (paper sec. 5): every damper held at its own constant current.
#[derive(Debug, Clone, PartialEq)]
pub struct Constant {
    currents_a: Vec<f64>,
}

impl Constant {
    /// Damper k held at `currents_a[k]`, A (each admissible by its characteristic).
    pub fn new(model: &Model, currents_a: Vec<f64>) -> Result<Self, StrategyError> {
        check_currents(model, &currents_a)?;
        Ok(Constant { currents_a })
    }

    /// Every damper at `current_a`, A.
    pub fn uniform(model: &Model, current_a: f64) -> Result<Self, StrategyError> {
        Self::new(model, vec![current_a; model.dampers.len()])
    }
}

impl Strategy for Constant {
    fn name(&self) -> &'static str {
        "constant"
    }

    fn reset(&mut self) {}

    fn update(&mut self, _sample: &Sample<'_>, setpoints_a: &mut [f64]) {
        setpoints_a.copy_from_slice(&self.currents_a);
    }
}
