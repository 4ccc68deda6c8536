//! What one run of a control file needs besides the file's own tables: the metrics sensors,
//! the step and recording stride of a scenario, and the loop settings of a strategy. Shared by
//! `tordyn control` and the Python bindings, so that both run the same loop.

use super::file::{ControlFile, StrategyEntry};
use super::scenario::{self, Scenario};
use super::LoopSettings;
use crate::model::{Model, SensorKind};

/// The metrics sensors (model indices: `[metrics] sensors`, else every torque sensor) and the
/// index among them of the reference sensor (`[metrics] reference_sensor`, else the first).
/// The error names the control file and the sensor.
pub fn metric_sensors(model: &Model, control: &ControlFile) -> Result<(Vec<usize>, usize), String> {
    let names: Vec<String> = match &control.metrics.sensors {
        Some(list) => list.clone(),
        None => model
            .sensors
            .iter()
            .filter(|s| matches!(s.kind, SensorKind::Torque { .. }))
            .map(|s| s.name.clone())
            .collect(),
    };
    let mut idx = Vec::new();
    for (i, n) in names.iter().enumerate() {
        let Some(k) = model.sensors.iter().position(|s| &s.name == n) else {
            let known: Vec<&str> = model.sensors.iter().map(|s| s.name.as_str()).collect();
            let at = match control.places.metrics_sensors.get(i) {
                Some(&p) => control.at(p),
                None => control.file.clone(),
            };
            return Err(format!(
                "{at}: [metrics] names sensor `{n}`, which the model does not have (it has: {})",
                known.join(", ")
            ));
        };
        idx.push(k);
    }
    if idx.is_empty() {
        return Err(format!(
            "{}: no metrics sensors: the model has no torque sensor; list [metrics] sensors",
            control.file
        ));
    }
    let reference = match &control.metrics.reference_sensor {
        Some(r) => names.iter().position(|n| n == r).unwrap_or(0),
        None => 0,
    };
    Ok((idx, reference))
}

/// The integration step of `scenario` in the loop `settings` (its `dt_s`, else
/// [`scenario::default_dt_s`] of the train's time-domain band top `top_hz`) and the recording
/// stride for `record_hz`, s and steps.
pub fn steps(
    scenario: &Scenario,
    settings: &LoopSettings,
    record_hz: f64,
    top_hz: f64,
) -> (f64, usize) {
    let dt = scenario
        .dt_s
        .unwrap_or_else(|| scenario::default_dt_s(settings.sampling_hz, settings.delay_s, top_hz));
    let every = ((1.0 / (record_hz * dt)) * (1.0 + 1e-9)).floor().max(1.0) as usize;
    (dt, every)
}

/// The loop settings of `strategy` on a model with `dampers` dampers, from the model's loop
/// `settings` ([`ControlFile::loop_for`]): today's open loop (`constant`) holds its current
/// from before t = 0 (so `constant` at i is the `simulate` run at i) unless the file sets
/// `initial_current_a`; the other strategies start from the file's initial current.
pub fn loop_for_strategy(
    control: &ControlFile,
    strategy: &StrategyEntry,
    settings: &LoopSettings,
    dampers: usize,
) -> LoopSettings {
    let mut s = settings.clone();
    if strategy.kind == "constant" && control.initial_current_a.is_none() {
        s.initial_current_a = vec![strategy.params.current_a.unwrap_or(0.0); dampers];
    }
    s
}
