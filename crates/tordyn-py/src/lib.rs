//! Python bindings of tordyn-core (the `tordyn` package's native module `tordyn._tordyn`).
//!
//! Conversion only: every result comes from the library functions the CLI calls
//! (crates/tordyn-cli/src/commands), with the same defaults; nothing here computes physics.
//! Arrays go out as numpy arrays (SI units, frequencies in Hz as in the CLI). Every
//! computation runs with the GIL released (`Python::detach`); the long ones that the library
//! lets us cut into pieces (frequency grids, sweeps) check for Ctrl-C between pieces.

use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyValueError};
use pyo3::prelude::*;

mod control;
mod drives;
mod model;
mod responses;
mod runs;
mod space;

create_exception!(
    _tordyn,
    TordynError,
    PyException,
    "Base class of the errors tordyn raises."
);
create_exception!(
    _tordyn,
    ModelError,
    TordynError,
    "A model file that tordyn refuses: the message is `file:line:column: what is wrong` as \
     the CLI prints it; attributes `kind`, `file`, `line`, `column`, `message`, `allowed`."
);
create_exception!(
    _tordyn,
    InputError,
    TordynError,
    "An argument tordyn cannot work with (unknown station or sensor, a value out of range)."
);
create_exception!(
    _tordyn,
    NumericalError,
    TordynError,
    "A numerical failure: a singular system, a non-finite result, a diverging run."
);

/// An argument error: `InputError`, which is also what the CLI's exit code 2 means.
pub(crate) fn input_error(message: impl Into<String>) -> PyErr {
    InputError::new_err(message.into())
}

/// A numerical failure of the library.
pub(crate) fn numerical_error(e: impl std::fmt::Display) -> PyErr {
    NumericalError::new_err(e.to_string())
}

/// The model error as a Python `ModelError` with its fields as attributes.
pub(crate) fn model_error(py: Python<'_>, e: &tordyn_core::ModelError) -> PyErr {
    let err = ModelError::new_err(e.to_string());
    let value = err.value(py);
    let kind = snake_case(&format!("{:?}", e.kind));
    // Setting attributes on a fresh exception instance cannot fail short of memory exhaustion;
    // the error itself is what the caller needs either way.
    let _ = value.setattr("kind", kind);
    let _ = value.setattr("file", &e.file);
    let _ = value.setattr("line", e.line);
    let _ = value.setattr("column", e.column);
    let _ = value.setattr("message", &e.message);
    let _ = value.setattr("allowed", e.allowed.clone());
    err
}

/// `UnknownKey` -> `unknown_key`.
fn snake_case(name: &str) -> String {
    let mut out = String::new();
    for (i, c) in name.chars().enumerate() {
        if c.is_uppercase() && i > 0 {
            out.push('_');
        }
        out.extend(c.to_lowercase());
    }
    out
}

/// Refuse a non-finite or negative value of `what` (a damper coefficient, N m s/rad).
pub(crate) fn check_damping(what: &str, values: &[f64]) -> PyResult<()> {
    match values.iter().find(|v| !(v.is_finite() && **v >= 0.0)) {
        Some(v) => Err(PyValueError::new_err(format!(
            "{what}: {v} N m s/rad; damper coefficients must be finite and >= 0"
        ))),
        None => Ok(()),
    }
}

#[pymodule]
fn _tordyn(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    // The Rust crates' version (the workspace's), which is the wheel's.
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("TordynError", py.get_type::<TordynError>())?;
    m.add("ModelError", py.get_type::<ModelError>())?;
    m.add("InputError", py.get_type::<InputError>())?;
    m.add("NumericalError", py.get_type::<NumericalError>())?;
    m.add_class::<model::Model>()?;
    m.add_class::<space::StateSpace>()?;
    Ok(())
}
