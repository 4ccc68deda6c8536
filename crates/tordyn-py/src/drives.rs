//! `drive=`, `coupling=` and the loads with their means: what `Model.simulate` and
//! `Model.sweep` need to run the machines in the loop (CLI `--drive`, `--coupling`,
//! `structure::full_loads`).

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use tordyn_core::integration::steady::SteadyDrive;
use tordyn_core::integration::Coupling;
use tordyn_core::signal::excitation::TimeFunction;

use crate::input_error;
use crate::model::Model;

/// `drive=` and `coupling=`: None -> machines when the model has an asynchronous motor, else
/// ideal (the CLI's default); "machines" on a model without one is an input error.
pub(crate) fn drive_choice(
    model: &tordyn_core::Model,
    drive: Option<&str>,
    coupling: &str,
) -> PyResult<SteadyDrive> {
    let coupling = match coupling {
        "monolithic" => Coupling::Monolithic,
        "extrapolated" => Coupling::Extrapolated,
        other => {
            return Err(PyValueError::new_err(format!(
                "coupling={other:?}: allowed are \"monolithic\" and \"extrapolated\""
            )))
        }
    };
    let has = tordyn_core::motor::has_machines(model);
    match drive {
        Some("ideal") => Ok(SteadyDrive::Ideal),
        Some("machines") if !has => Err(input_error(
            "drive=\"machines\" needs a [[motor]] with kind = \"asynchronous\" in the model",
        )),
        Some("machines") => Ok(SteadyDrive::Machines(coupling)),
        None if has => Ok(SteadyDrive::Machines(coupling)),
        None => Ok(SteadyDrive::Ideal),
        Some(other) => Err(PyValueError::new_err(format!(
            "drive={other:?}: allowed are \"ideal\" and \"machines\" (default: machines when \
             the model has an asynchronous motor)"
        ))),
    }
}

/// `"ideal"` or `"machines"`, as the CLI's JSON `drive`.
pub(crate) fn drive_name(drive: SteadyDrive) -> &'static str {
    match drive {
        SteadyDrive::Ideal => "ideal",
        SteadyDrive::Machines(_) => "machines",
    }
}

impl Model {
    /// Every load of the model with its mean as a time function, the first harmonic one at
    /// (`frequency_hz`, `amplitude_nm`) (CLI `structure::full_loads`): the machines balance
    /// the means themselves.
    pub(crate) fn full_loads(
        &self,
        frequency_hz: f64,
        amplitude_nm: f64,
    ) -> PyResult<Vec<TimeFunction>> {
        let mut replaced = false;
        self.inner
            .loads
            .iter()
            .map(|l| match l.kind.time_function() {
                Some(TimeFunction::Harmonic { mean_nm, .. }) if !replaced => {
                    replaced = true;
                    Ok(TimeFunction::Harmonic {
                        mean_nm,
                        amplitude_nm,
                        frequency_hz,
                        phase_rad: 0.0,
                    })
                }
                Some(f) => Ok(f),
                None => self.table(l),
            })
            .collect()
    }
}
