//! The `clipped-optimal` strategy (Dyke, Spencer, Sain and Carlson 1996; physics-notes §6.1):
//! desired damper torques from an LQR on the linear modal model, the states from the shared
//! Kalman estimator ([`super::estimator`]), clipped to what the dissipative damper can give.
//!
//! At design time: the estimator's vibratory model (dampers viscous at `d(design_current_a)`)
//! and the regulator `u = -K x` for its damper-torque inputs with the energy weights of
//! [`LqrWeights::from_energy`]. At each sample: the estimate `x` and slips `s_j`, the desired
//! torques `M*_j = -d_0 s_j - (K x)_j` ([`desired_torques`]: the LQR input acts on top of the
//! model's passive viscous torque), then per damper either
//! - [`ClippedVariant::Continuous`]: the realizable torque nearest to `M*` and the current that
//!   gives it through the Bingham law ([`clipped_command`]), or
//! - [`ClippedVariant::OnOff`] (Dyke's original rule): `i_max` when `M*` has the sign of the
//!   estimated damper torque and is larger, else 0 A.

use super::clipped::{clipped_command, desired_torques, max_current_a};
use super::estimator::{EstimatorSettings, ModalEstimator};
use super::lqr::{lqr, Lqr, LqrWeights};
use super::sampled::LoopSettings;
use super::strategy::{Sample, Strategy, StrategyError};
use crate::damper::Characteristic;
use crate::model::{CurrentCharacteristic, Model};

/// How the desired torque becomes a current.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ClippedVariant {
    /// Clip to the realizable range and invert the characteristic (a continuous current).
    Continuous,
    /// i_max or 0 A (Dyke et al. 1996).
    OnOff,
}

/// Parameters of [`ClippedOptimal`].
#[derive(Debug, Clone, PartialEq)]
pub struct ClippedOptimalSettings {
    pub estimator: EstimatorSettings,
    /// LQR energy scale E_ref, J (default 1e-3): a vibration energy E_ref costs as much as a
    /// damper torque `torque_scale_nm` held as long. 1 mJ is the strain energy of a 1.6 N m
    /// torque amplitude in the lab rig's coupling II (T^2 / 2k): small against the resonant
    /// response, so the regulator asks for more than the damper gives and the clipping, not
    /// the weights, sets the torque.
    pub energy_scale_j: f64,
    /// LQR torque scale M_ref, N m (default 1: of the order of the damper's torque at
    /// 1 rad/s slip and full current, 0.57 + 2.35 N m).
    pub torque_scale_nm: f64,
    /// Weight of the rings' kinetic energy in Q (default 0: the rings' own motion is not
    /// vibration of the shaft).
    pub ring_weight: f64,
    /// Default: continuous.
    pub variant: ClippedVariant,
}

impl Default for ClippedOptimalSettings {
    fn default() -> Self {
        ClippedOptimalSettings {
            estimator: EstimatorSettings::default(),
            energy_scale_j: 1e-3,
            torque_scale_nm: 1.0,
            ring_weight: 0.0,
            variant: ClippedVariant::Continuous,
        }
    }
}

/// The clipped-optimal strategy (module doc).
#[derive(Debug, Clone)]
pub struct ClippedOptimal {
    estimator: ModalEstimator,
    regulator: Lqr,
    variant: ClippedVariant,
    tables: Vec<CurrentCharacteristic>,
    max_current_a: Vec<f64>,
    names: Vec<String>,
    slip: Vec<f64>,
    desired: Vec<f64>,
}

impl ClippedOptimal {
    /// The strategy for the dampers of `model` in the loop `loop_settings`.
    pub fn new(
        model: &Model,
        loop_settings: &LoopSettings,
        settings: ClippedOptimalSettings,
    ) -> Result<Self, StrategyError> {
        let estimator =
            ModalEstimator::new(model, loop_settings, &settings.estimator, "clipped-optimal")?;
        let sys = estimator.system();
        let inputs = sys.damper_inputs();
        let err = |e: super::lqr::LqrError| StrategyError(format!("clipped-optimal: LQR: {e}"));
        let weights = LqrWeights::from_energy(
            sys,
            inputs.len(),
            settings.energy_scale_j,
            settings.torque_scale_nm,
            settings.ring_weight,
        )
        .map_err(err)?;
        let regulator = lqr(sys, &inputs, &weights).map_err(err)?;
        let tables: Vec<CurrentCharacteristic> = model
            .dampers
            .iter()
            .map(|d| model.characteristics[d.characteristic].clone())
            .collect();
        let max_current_a = tables
            .iter()
            .map(|t| max_current_a(&Characteristic::new(t)))
            .collect();
        let names = model
            .dampers
            .iter()
            .flat_map(|d| {
                [
                    format!("{}: estimated slip, rad/s", d.name),
                    format!("{}: desired torque, N m", d.name),
                ]
            })
            .collect();
        let nd = model.dampers.len();
        Ok(ClippedOptimal {
            estimator,
            regulator,
            variant: settings.variant,
            tables,
            max_current_a,
            names,
            slip: vec![0.0; nd],
            desired: vec![0.0; nd],
        })
    }

    /// The shared estimator.
    pub fn estimator(&self) -> &ModalEstimator {
        &self.estimator
    }

    /// The regulator (gain, Riccati solution, closed-loop poles of the linear model).
    pub fn regulator(&self) -> &Lqr {
        &self.regulator
    }
}

impl Strategy for ClippedOptimal {
    fn name(&self) -> &'static str {
        "clipped-optimal"
    }

    fn reset(&mut self) {
        self.estimator.reset();
        self.slip.fill(0.0);
        self.desired.fill(0.0);
    }

    fn update(&mut self, sample: &Sample<'_>, setpoints_a: &mut [f64]) {
        self.estimator.update(sample);
        for (j, s) in self.slip.iter_mut().enumerate() {
            *s = self.estimator.slip_rad_s(j);
        }
        let ok = desired_torques(
            &self.regulator,
            self.estimator.design_damping_nms_per_rad(),
            self.estimator.estimate(),
            &self.slip,
            &mut self.desired,
        );
        debug_assert!(ok.is_ok(), "lengths fixed at construction");
        for (j, out) in setpoints_a.iter_mut().enumerate() {
            let want = self.desired[j];
            *out = match self.variant {
                ClippedVariant::Continuous => {
                    let c = Characteristic::new(&self.tables[j]);
                    // Finite by construction; a failure falls back to the passive 0 A.
                    clipped_command(&c, want, self.slip[j]).map_or(0.0, |r| r.current_a)
                }
                ClippedVariant::OnOff => {
                    let m = self.estimator.damper_torque_nm(j, sample.coil_current_a[j]);
                    if want * m > 0.0 && want.abs() > m.abs() {
                        self.max_current_a[j]
                    } else {
                        0.0
                    }
                }
            };
        }
    }

    fn diagnostic_names(&self) -> Vec<String> {
        self.names.clone()
    }

    fn diagnostics(&self, out: &mut [f64]) {
        for j in 0..self.slip.len() {
            out[2 * j] = self.slip[j];
            out[2 * j + 1] = self.desired[j];
        }
    }
}
