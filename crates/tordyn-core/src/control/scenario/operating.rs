//! The operating point's sensor values and the coast-down's standstill check.

use super::{Scenario, DEFAULT_MAX_DT_S};
use crate::integration::{simulate, Drive, Excitation, LinearStructure, SimOptions, Start};
use crate::model::Model;
use crate::motor::TorqueSource;

/// A torque-controlled brake keeps its torque at standstill and would drive the train
/// backwards: a coast-down run must end before the train stops. Time to stop from the
/// angular momentum balance `J_total dOmega/dt = sum of the torques after off_s`.
pub(super) fn check_standstill(
    model: &Model,
    scenario: &Scenario,
    excitations: &[Excitation],
    drives: &[Drive],
    speed_rad_s: f64,
    off_s: f64,
) -> Result<(), String> {
    let after = off_s + 1.0;
    let net: f64 = excitations.iter().map(|e| e.torque.at(after)).sum::<f64>()
        + drives
            .iter()
            .map(|d| match &d.source {
                TorqueSource::FieldOriented { control, .. } => control.reference.at(after),
                _ => 0.0,
            })
            .sum::<f64>();
    if net >= 0.0 {
        return Ok(());
    }
    let stop_s = off_s + model.total_inertia_kg_m2(true) * speed_rad_s / -net;
    if scenario.duration_s < stop_s {
        return Ok(());
    }
    Err(format!(
        "the train stops about {stop_s:.3} s into the run (net torque {net:.3} N m after the \
         switch-off at {off_s} s), and the torque-controlled brake would then drive it \
         backwards: set duration_s below {:.3} s, or load_after_nm = 0",
        0.95 * stop_s
    ))
}

/// Each model sensor's value in steady operation at `speed_rad_s` under the mean torques: the
/// first recorded sample of a run started there (no dynamic excitation: the train is in its
/// static equilibrium).
pub(super) fn operating_values(
    model: &Model,
    structure: &dyn LinearStructure,
    drives: &[Drive],
    excitations: &[Excitation],
    speed_rad_s: f64,
) -> Result<Vec<f64>, crate::integration::SimError> {
    let (_, d, _) = crate::integration::steady::damper_parameters(model, 0.0)
        .map_err(|e| crate::integration::SimError::Settings(e.to_string()))?;
    let dt = DEFAULT_MAX_DT_S;
    let options = SimOptions {
        steady: None,
        dt_s: dt,
        duration_s: dt,
        record_every: 1,
        start: Start::Operating {
            speed_rad_s,
            frequency_hz: None,
        },
        friction_nm: vec![0.0; model.dampers.len()],
        viscous_nms_per_rad: d,
        coupling: Default::default(),
    };
    let h = simulate(model, structure, excitations, drives, &options)?;
    Ok(h.sensors.iter().map(|(_, y)| y[0]).collect())
}
