//! The frequency-response evaluator of `model=` (the library's `evaluator`, as the CLI's
//! `frf` and `optimize`), with the machines around it for `motors=True`.

use pyo3::prelude::*;
use tordyn_core::assembly::RingState;
use tordyn_core::frequency_response::{evaluator, Path, Response};

use crate::{input_error, numerical_error};

/// The evaluator of `path` up to `f_max_hz` (the library's `evaluator`, as the CLI's `frf`),
/// with `motors` the asynchronous machines' linearized impedances at their operating point
/// around it (CLI `--motors`; an input error when the model has none).
pub(crate) fn response_for<'m>(
    model: &'m tordyn_core::Model,
    path: Path,
    f_max_hz: f64,
    motors: bool,
) -> PyResult<Box<dyn Response + 'm>> {
    let inner = plain_response(model, path, f_max_hz)?;
    if !motors {
        return Ok(inner);
    }
    if !tordyn_core::motor::has_machines(model) {
        return Err(input_error(
            "motors=True needs a [[motor]] with kind = \"asynchronous\" in the model",
        ));
    }
    let machines = tordyn_core::motor::machine_impedances(model)
        .map_err(|e| input_error(format!("operating point: {e}")))?;
    Ok(Box::new(
        tordyn_core::frequency_response::motors::WithMachines::new(inner, machines),
    ))
}

/// [`response_for`] with an ideal drive.
fn plain_response<'m>(
    model: &'m tordyn_core::Model,
    path: Path,
    f_max_hz: f64,
) -> PyResult<Box<dyn Response + 'm>> {
    if path != Path::Fem {
        // The hybrid paths refuse models they cannot resolve with a reason (CLI `frf`).
        tordyn_core::assembly::HybridModel::try_resolving(
            model,
            RingState::Free,
            tordyn_core::units::hz_to_rad_s(1.5 * f_max_hz),
        )
        .map_err(|e| input_error(e.to_string()))?;
    }
    evaluator(model, path, f_max_hz).map_err(numerical_error)
}
