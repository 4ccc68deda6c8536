//! The `lyapunov` strategy: energy-decay (maximum dissipation) switching (Leitmann 1994;
//! McClamroch and Gavin 1995; physics-notes §6.1). With the vibration energy
//! `V = q'Kq/2 + v'Mv/2` of the shaft (the vibratory model's `energy`, [`super::state_space`]),
//! damper j's torque `M_j = -g_j(i) sgn(s_j)` changes it at the rate `M_j Omega_v,j`, with
//! `Omega_v,j = (W b_j)' x` the modal-velocity projection at the damper (the vibratory shaft
//! speed there). `g_j` grows with the current, so `dV/dt` is most negative with
//!
//! `i_j = i_high if s_j Omega_v,j > 0, else i_low`,
//!
//! the slip and the states from the shared Kalman estimator ([`super::estimator`]). It is the
//! skyhook rule of `on-off` with the shaft's vibratory speed and the slip estimated from the
//! torque-meters through the modal model instead of a speed sensor and a ring observer.

use super::estimator::{EstimatorSettings, ModalEstimator};
use super::sampled::LoopSettings;
use super::strategy::{check_currents, Sample, Strategy, StrategyError};
use crate::damper::Characteristic;
use crate::model::Model;

/// Parameters of [`Lyapunov`].
#[derive(Debug, Clone, PartialEq)]
pub struct LyapunovSettings {
    pub estimator: EstimatorSettings,
    /// The low current, A (default 0).
    pub low_current_a: f64,
    /// The high current, A (None: the damper's largest admissible current).
    pub high_current_a: Option<f64>,
}

impl Default for LyapunovSettings {
    fn default() -> Self {
        LyapunovSettings {
            estimator: EstimatorSettings::default(),
            low_current_a: 0.0,
            high_current_a: None,
        }
    }
}

/// The energy-decay switching strategy (module doc).
#[derive(Debug, Clone)]
pub struct Lyapunov {
    estimator: ModalEstimator,
    low_a: Vec<f64>,
    high_a: Vec<f64>,
    names: Vec<String>,
    slip: Vec<f64>,
    shaft_speed: Vec<f64>,
}

impl Lyapunov {
    /// The strategy for the dampers of `model` in the loop `loop_settings`.
    pub fn new(
        model: &Model,
        loop_settings: &LoopSettings,
        settings: LyapunovSettings,
    ) -> Result<Self, StrategyError> {
        let estimator = ModalEstimator::new(model, loop_settings, &settings.estimator, "lyapunov")?;
        let nd = model.dampers.len();
        let high_a: Vec<f64> = match settings.high_current_a {
            Some(i) => vec![i; nd],
            None => model
                .dampers
                .iter()
                .map(|d| {
                    Characteristic::new(&model.characteristics[d.characteristic])
                        .max_admissible_current_a()
                })
                .collect(),
        };
        let low_a = vec![settings.low_current_a; nd];
        check_currents(model, &low_a)
            .map_err(|e| StrategyError::new(format!("lyapunov low current: {e}")))?;
        check_currents(model, &high_a)
            .map_err(|e| StrategyError::new(format!("lyapunov high current: {e}")))?;
        let names = model
            .dampers
            .iter()
            .flat_map(|d| {
                [
                    format!("{}: estimated slip, rad/s", d.name),
                    format!("{}: estimated vibratory shaft speed, rad/s", d.name),
                ]
            })
            .collect();
        Ok(Lyapunov {
            estimator,
            low_a,
            high_a,
            names,
            slip: vec![0.0; nd],
            shaft_speed: vec![0.0; nd],
        })
    }

    /// The shared estimator.
    pub fn estimator(&self) -> &ModalEstimator {
        &self.estimator
    }
}

impl Strategy for Lyapunov {
    fn name(&self) -> &'static str {
        "lyapunov"
    }

    fn reset(&mut self) {
        self.estimator.reset();
        self.slip.fill(0.0);
        self.shaft_speed.fill(0.0);
    }

    fn check_state(&self) -> Result<(), String> {
        self.estimator.check_finite()
    }

    fn update(&mut self, sample: &Sample<'_>, setpoints_a: &mut [f64]) {
        self.estimator.update(sample);
        for (j, out) in setpoints_a.iter_mut().enumerate() {
            self.slip[j] = self.estimator.slip_rad_s(j);
            self.shaft_speed[j] = self.estimator.shaft_speed_rad_s(j);
            *out = if self.slip[j] * self.shaft_speed[j] > 0.0 {
                self.high_a[j]
            } else {
                self.low_a[j]
            };
        }
    }

    fn diagnostic_names(&self) -> Vec<String> {
        self.names.clone()
    }

    fn healthy(&self) -> bool {
        self.estimator.is_finite()
            && self
                .slip
                .iter()
                .chain(&self.shaft_speed)
                .all(|v| v.is_finite())
    }

    fn diagnostics(&self, out: &mut [f64]) {
        for j in 0..self.slip.len() {
            out[2 * j] = self.slip[j];
            out[2 * j + 1] = self.shaft_speed[j];
        }
    }
}
