//! Choosing the structure the time-domain commands integrate.

use clap::ValueEnum;
use tordyn_core::integration::fem::FemStructure;
use tordyn_core::integration::modal::ModalStructure;
use tordyn_core::integration::LinearStructure;
use tordyn_core::modal::reduced::ModalModel;
use tordyn_core::Model;

/// Structural model of a time-domain run.
#[derive(Clone, Copy, Debug, ValueEnum, Default, PartialEq, Eq)]
pub enum TimeModel {
    /// Finite elements (eq. 3.5), O(n) per step.
    Fem,
    /// Hybrid modal model (eq. 3.4).
    #[default]
    Hybrid,
}

impl TimeModel {
    pub fn as_str(self) -> &'static str {
        match self {
            TimeModel::Fem => "fem",
            TimeModel::Hybrid => "hybrid",
        }
    }
}

/// Modes of the modal model for time-domain work: all below 1.5 f_max, at least `minimum`
/// (12 reach 1 % at torque-meter I on the lab rig, see the frequency-response tests).
pub fn build<'m>(
    model: &'m Model,
    kind: TimeModel,
    f_max_hz: f64,
    minimum: usize,
) -> anyhow::Result<Box<dyn LinearStructure + 'm>> {
    Ok(match kind {
        TimeModel::Fem => Box::new(FemStructure::new(model, &model.mesh)),
        TimeModel::Hybrid => Box::new(ModalStructure::new(ModalModel::for_band(
            model, f_max_hz, 1.5, minimum,
        )?)),
    })
}

/// The harmonic load of the model file: (station, amplitude N m, frequency Hz), or the brake's
/// station with 0.25 x the first motor's nominal torque.
pub fn file_load(model: &Model) -> Option<(usize, f64, f64)> {
    use tordyn_core::model::LoadKind;
    model.loads.iter().find_map(|l| match l.kind {
        LoadKind::Harmonic {
            amplitude_nm,
            frequency_hz,
            ..
        } => Some((l.station, amplitude_nm, frequency_hz)),
        LoadKind::Constant { .. } => None,
    })
}
