//! The inputs, outputs and checks that the modal and the FEM state spaces share.

use super::{Input, InputKind, Output, OutputKind, StateSpaceError};
use crate::model::{Model, SensorKind, StationId};

/// Refuse a damper count or coefficient the system cannot be built with.
pub(super) fn check_dampers(model: &Model, damper_d: &[f64]) -> Result<(), StateSpaceError> {
    if damper_d.len() != model.dampers.len() {
        return Err(StateSpaceError::DamperCount {
            expected: model.dampers.len(),
            found: damper_d.len(),
        });
    }
    match model
        .dampers
        .iter()
        .zip(damper_d)
        .find(|(_, d)| !(d.is_finite() && **d >= 0.0))
    {
        Some((dm, &value)) => Err(StateSpaceError::BadDamping {
            damper: dm.name.clone(),
            value,
        }),
        None => Ok(()),
    }
}

/// The stations named `names`.
pub(super) fn station_ids(
    model: &Model,
    names: &[&str],
) -> Result<Vec<StationId>, StateSpaceError> {
    names
        .iter()
        .map(|name| {
            model
                .station(name)
                .ok_or_else(|| StateSpaceError::UnknownStation {
                    name: name.to_string(),
                    known: model
                        .stations
                        .iter()
                        .map(|s| s.name.as_str())
                        .collect::<Vec<_>>()
                        .join(", "),
                })
        })
        .collect()
}

/// `torque:<station>` inputs.
pub(super) fn station_inputs(model: &Model, stations: &[StationId]) -> Vec<Input> {
    stations
        .iter()
        .map(|&s| Input {
            name: format!("torque:{}", model.stations[s].name),
            kind: InputKind::StationTorque(s),
        })
        .collect()
}

/// `damper:<damper>` inputs, one per damper.
pub(super) fn damper_inputs(model: &Model) -> Vec<Input> {
    model
        .dampers
        .iter()
        .enumerate()
        .map(|(j, dm)| Input {
            name: format!("damper:{}", dm.name),
            kind: InputKind::DamperTorque(j),
        })
        .collect()
}

/// One output per sensor, with its unit.
pub(super) fn sensor_outputs(model: &Model) -> Vec<Output> {
    model
        .sensors
        .iter()
        .enumerate()
        .map(|(i, s)| Output {
            name: s.name.clone(),
            unit: match s.kind {
                SensorKind::Torque { .. } => "N m",
                SensorKind::Speed { .. } => "rad/s",
                SensorKind::Angle { .. } => "rad",
            },
            kind: OutputKind::Sensor(i),
        })
        .collect()
}

/// `slip:<damper>` outputs, rad/s.
pub(super) fn slip_outputs(model: &Model) -> Vec<Output> {
    model
        .dampers
        .iter()
        .enumerate()
        .map(|(j, dm)| Output {
            name: format!("slip:{}", dm.name),
            unit: "rad/s",
            kind: OutputKind::Slip(j),
        })
        .collect()
}
