//! The strategies a control file can name, and how each is built from its entry
//! (docs/control-file.md). Adding a strategy: its row in [`KINDS`] (its keys; the keys also
//! go into `file::schema::RawStrategy` and [`StrategyParams`]) and one arm in [`build`].

use super::file::{StrategyEntry, StrategyParams};
use super::sampled::LoopSettings;
use super::strategy::{Constant, Strategy, StrategyError};
use super::{
    ClippedOptimal, ClippedOptimalSettings, ClippedVariant, EstimatorSettings, Lyapunov,
    LyapunovSettings, OnOff, OnOffSettings, Scheduled, ScheduledSettings,
};
use crate::model::Model;

/// Every strategy kind of issue 13 with its keys (besides `name` and `kind`) and whether this
/// build implements it.
pub const KINDS: &[(&str, &[&str], bool)] = &[
    ("constant", &["current_a"], true),
    (
        "on-off",
        &[
            "speed_sensors",
            "high_pass_corner_hz",
            "low_current_a",
            "high_current_a",
        ],
        true,
    ),
    (
        "scheduled",
        &[
            "frequency_sensor",
            "map_sensor",
            "band_hz",
            "fallback_current_a",
        ],
        true,
    ),
    (
        "clipped-optimal",
        &[
            "modes",
            "design_current_a",
            "variant",
            "energy_scale_j",
            "torque_scale_nm",
        ],
        true,
    ),
    (
        "lyapunov",
        &[
            "modes",
            "design_current_a",
            "low_current_a",
            "high_current_a",
        ],
        true,
    ),
];

/// The implemented kinds, as a message lists them.
pub fn implemented() -> String {
    KINDS
        .iter()
        .filter(|k| k.2)
        .map(|k| format!("`{}`", k.0))
        .collect::<Vec<_>>()
        .join(", ")
}

/// A fresh strategy of `entry` for `model` (ring inertias, characteristics) in the loop
/// `loop_settings`.
pub fn build(
    entry: &StrategyEntry,
    model: &Model,
    loop_settings: &LoopSettings,
) -> Result<Box<dyn Strategy>, StrategyError> {
    let p: &StrategyParams = &entry.params;
    Ok(match entry.kind.as_str() {
        "constant" => Box::new(Constant::uniform(model, p.current_a.unwrap_or(0.0))?),
        "on-off" => {
            let defaults = OnOffSettings::default();
            Box::new(OnOff::new(
                model,
                loop_settings,
                OnOffSettings {
                    speed_sensors: p.speed_sensors.clone().unwrap_or_default(),
                    high_pass_corner_hz: p
                        .high_pass_corner_hz
                        .unwrap_or(defaults.high_pass_corner_hz),
                    low_current_a: p.low_current_a.unwrap_or(defaults.low_current_a),
                    high_current_a: p.high_current_a,
                },
            )?)
        }
        "scheduled" => {
            let defaults = ScheduledSettings::default();
            Box::new(Scheduled::new(
                model,
                loop_settings,
                ScheduledSettings {
                    frequency_sensor: p.frequency_sensor.clone(),
                    map_sensor: p.map_sensor.clone(),
                    band_hz: p.band_hz.unwrap_or(defaults.band_hz),
                    fallback_current_a: p.fallback_current_a.unwrap_or(0.0),
                    ..defaults
                },
            )?)
        }
        "clipped-optimal" => {
            let defaults = ClippedOptimalSettings::for_model(model);
            Box::new(ClippedOptimal::new(
                model,
                loop_settings,
                ClippedOptimalSettings {
                    estimator: estimator_settings(p, model),
                    energy_scale_j: p.energy_scale_j.unwrap_or(defaults.energy_scale_j),
                    auto_energy_scale: p.energy_scale_j.is_none(),
                    torque_scale_nm: p.torque_scale_nm.unwrap_or(defaults.torque_scale_nm),
                    variant: match p.variant.as_deref() {
                        Some("on-off") => ClippedVariant::OnOff,
                        _ => ClippedVariant::Continuous,
                    },
                    ..defaults
                },
            )?)
        }
        "lyapunov" => {
            let defaults = LyapunovSettings::default();
            Box::new(Lyapunov::new(
                model,
                loop_settings,
                LyapunovSettings {
                    estimator: estimator_settings(p, model),
                    low_current_a: p.low_current_a.unwrap_or(defaults.low_current_a),
                    high_current_a: p.high_current_a,
                },
            )?)
        }
        other => {
            return Err(StrategyError::new(format!(
                "strategy kind `{other}` is not implemented in this build (implemented: {})",
                implemented()
            )))
        }
    })
}

/// The shared Kalman estimator's settings of a model-based strategy entry (defaults otherwise).
/// The LQR weights a `clipped-optimal` entry designs with on `model` in the loop
/// `loop_settings`: `(energy_scale_j, torque_scale_nm, from_model)`, the file's values where it
/// gives them, else those the design chose from the train ([`ClippedOptimalSettings::for_model`],
/// [`super::clipped_optimal::auto_energy_scale`]); None for other kinds or a design that fails
/// (its runs report why). What the outputs state.
pub fn lqr_weights(
    entry: &StrategyEntry,
    model: &Model,
    loop_settings: &LoopSettings,
) -> Option<(f64, f64, bool)> {
    if entry.kind != "clipped-optimal" {
        return None;
    }
    let p = &entry.params;
    let scaled = ClippedOptimalSettings::for_model(model);
    let torque = p.torque_scale_nm.unwrap_or(scaled.torque_scale_nm);
    let energy = match p.energy_scale_j {
        Some(e) => e,
        None => ClippedOptimal::new(
            model,
            loop_settings,
            ClippedOptimalSettings {
                estimator: estimator_settings(p, model),
                torque_scale_nm: torque,
                ..scaled
            },
        )
        .ok()?
        .energy_scale_j(),
    };
    Some((
        energy,
        torque,
        p.energy_scale_j.is_none() && p.torque_scale_nm.is_none(),
    ))
}

fn estimator_settings(p: &StrategyParams, model: &Model) -> EstimatorSettings {
    let defaults = EstimatorSettings::for_model(model);
    EstimatorSettings {
        modes: p.modes.unwrap_or(defaults.modes),
        design_current_a: p.design_current_a.unwrap_or(defaults.design_current_a),
        ..defaults
    }
}
