//! The strategies a control file can name, and how each is built from its entry
//! (docs/control-file.md). Adding a strategy: its row in [`KINDS`] (its keys; the keys also
//! go into `file::schema::RawStrategy` and [`StrategyParams`]) and one arm in [`build`].

use super::file::{StrategyEntry, StrategyParams};
use super::sampled::LoopSettings;
use super::strategy::{Constant, Strategy, StrategyError};
use super::{OnOff, OnOffSettings};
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
    ("scheduled", &[], false),
    ("clipped-optimal", &[], false),
    ("lyapunov", &[], false),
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
        other => {
            return Err(StrategyError(format!(
                "strategy kind `{other}` is not implemented in this build (implemented: {})",
                implemented()
            )))
        }
    })
}
