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
    /// Choose `energy_scale_j` at design time ([`auto_energy_scale`]) instead of using it as
    /// given (false by default; [`ClippedOptimalSettings::for_model`] sets it).
    pub auto_energy_scale: bool,
}

/// The damping ratio the unconstrained LQR gives the closed loop's lowest oscillatory pole
/// when the weights are chosen from the train ([`auto_energy_scale`]): a well damped train,
/// of the order of Den Hartog's optimum for a ring of a few per cent.
pub const AUTO_WEIGHT_DAMPING_RATIO: f64 = 0.2;

/// The damping ratio of the lowest oscillatory pole of `poles` (1/s).
fn lowest_pole_damping(poles: &[num_complex::Complex64]) -> Option<f64> {
    poles
        .iter()
        .filter(|z| z.im > 1e-9 * z.norm())
        .min_by(|a, b| a.norm().total_cmp(&b.norm()))
        .map(|z| -z.re / z.norm())
}

/// The energy scale E_ref, J, the regulator designs with: the largest of `start * 10^-k`
/// (k = 0..12, a decade at a time, then bisected in log within the decade) whose unconstrained
/// LQR gives the lowest oscillatory closed-loop pole at least [`AUTO_WEIGHT_DAMPING_RATIO`];
/// where none does, the one that damps it most. Only `E_ref / M_ref^2` shapes the gain, and
/// how much damping a given ratio buys depends on the train's modes and the rings' reach, so
/// it is found on the design model itself rather than from a lab-rig number (1 mJ, 1 N m made
/// clipped-optimal do nothing on MW trains).
pub fn auto_energy_scale(
    sys: &super::state_space::StateSpace,
    inputs: &[usize],
    start_j: f64,
    torque_scale_nm: f64,
    ring_weight: f64,
) -> Result<f64, super::lqr::LqrError> {
    let zeta = |e: f64| -> Option<f64> {
        let w = LqrWeights::from_energy(sys, inputs.len(), e, torque_scale_nm, ring_weight).ok()?;
        lqr(sys, inputs, &w)
            .ok()
            .and_then(|r| lowest_pole_damping(&r.closed_loop))
    };
    let mut best: Option<(f64, f64)> = None;
    let mut previous = start_j;
    for k in 0..=12 {
        let e = start_j * 10f64.powi(-k);
        let Some(z) = zeta(e) else { continue };
        if z >= AUTO_WEIGHT_DAMPING_RATIO {
            if k == 0 {
                return Ok(e);
            }
            // Bisect in log between the last decade short of the target and this one.
            let (mut lo, mut hi) = (e.ln(), previous.ln());
            for _ in 0..20 {
                let mid = 0.5 * (lo + hi);
                match zeta(mid.exp()) {
                    Some(z) if z >= AUTO_WEIGHT_DAMPING_RATIO => lo = mid,
                    _ => hi = mid,
                }
            }
            return Ok(lo.exp());
        }
        if best.is_none_or(|(_, zb)| z > zb) {
            best = Some((e, z));
        }
        previous = e;
    }
    best.map(|(e, _)| e).ok_or(super::lqr::LqrError::Numerical)
}

impl Default for ClippedOptimalSettings {
    fn default() -> Self {
        ClippedOptimalSettings {
            estimator: EstimatorSettings::default(),
            energy_scale_j: 1e-3,
            torque_scale_nm: 1.0,
            ring_weight: 0.0,
            variant: ClippedVariant::Continuous,
            auto_energy_scale: false,
        }
    }
}

impl ClippedOptimalSettings {
    /// The defaults scaled to `model` (the [`Default`] weights are the lab rig's). Only the
    /// ratio `E_ref / M_ref^2` (a compliance, rad/(N m)) shapes the gain. Its starting value is
    /// the inverse of the rings' inertial stiffness at the lowest mode the dampers act on,
    /// `sum J_ring w_1^2` (934.6 N m/rad on the lab rig, whose lab-scaled default was 1e3);
    /// the design then lowers it until the regulator damps the train ([`auto_energy_scale`]:
    /// on the lab rig the start already does, on a MW train it takes nine decades). `M_ref` is
    /// the largest friction torque a damper gives at full current (else 1 N m); the
    /// estimator's noise follows the model too ([`EstimatorSettings::for_model`]).
    pub fn for_model(model: &Model) -> Self {
        let defaults = ClippedOptimalSettings::default();
        let torque = model
            .dampers
            .iter()
            .filter_map(|d| {
                let c = Characteristic::new(&model.characteristics[d.characteristic]);
                c.friction_torque_nm(c.max_admissible_current_a())
                    .ok()
                    .map(|v| v.value)
            })
            .fold(0.0, f64::max);
        let torque_scale_nm = if torque > 0.0 { torque } else { 1.0 };
        let rings: f64 = model.dampers.iter().map(|d| d.ring_inertia_kg_m2).sum();
        let lowest_acted = crate::modal::band::band_of_interest(model)
            .ok()
            .and_then(|b| {
                b.modes
                    .iter()
                    .find(|m| m.of_interest)
                    .or(b.modes.first())
                    .map(|m| m.free_hz)
            });
        let energy_scale_j = match lowest_acted {
            Some(f) if rings > 0.0 => {
                let w = crate::units::hz_to_rad_s(f);
                torque_scale_nm * torque_scale_nm / (rings * w * w)
            }
            _ => defaults.energy_scale_j,
        };
        ClippedOptimalSettings {
            estimator: EstimatorSettings::for_model(model),
            energy_scale_j,
            torque_scale_nm,
            auto_energy_scale: true,
            ..defaults
        }
    }
}

/// The clipped-optimal strategy (module doc).
#[derive(Debug, Clone)]
pub struct ClippedOptimal {
    energy_scale_j: f64,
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
    /// The energy scale E_ref the regulator was designed with, J (chosen by
    /// [`auto_energy_scale`] unless given).
    pub fn energy_scale_j(&self) -> f64 {
        self.energy_scale_j
    }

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
        let err = |e: super::lqr::LqrError| match e {
            super::lqr::LqrError::Scale { .. } => {
                StrategyError::new(format!("clipped-optimal: LQR: {e}"))
            }
            e => StrategyError::design(format!("clipped-optimal: LQR: {e}")),
        };
        let energy_scale_j = if settings.auto_energy_scale {
            auto_energy_scale(
                sys,
                &inputs,
                settings.energy_scale_j,
                settings.torque_scale_nm,
                settings.ring_weight,
            )
            .map_err(err)?
        } else {
            settings.energy_scale_j
        };
        let weights = LqrWeights::from_energy(
            sys,
            inputs.len(),
            energy_scale_j,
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
            energy_scale_j,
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

    fn check_state(&self) -> Result<(), String> {
        self.estimator.check_finite()
    }

    fn diagnostic_names(&self) -> Vec<String> {
        self.names.clone()
    }

    fn healthy(&self) -> bool {
        self.estimator.is_finite() && self.slip.iter().chain(&self.desired).all(|v| v.is_finite())
    }

    fn diagnostics(&self, out: &mut [f64]) {
        for j in 0..self.slip.len() {
            out[2 * j] = self.slip[j];
            out[2 * j + 1] = self.desired[j];
        }
    }
}
