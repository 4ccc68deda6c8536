//! `Model.state_space`: the linearized train as (A, B, C, D) with named inputs and outputs
//! (tordyn_core::control::state_space::linearized_train).

use faer::Mat;
use numpy::PyArray2;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use tordyn_core::control::state_space::{linearized_train, ExportStructure, Linearization};

use crate::model::{ring_state, DamperValues, Model};
use crate::{input_error, numerical_error};

/// A continuous-time linear system `x' = A x + B u`, `y = C x + D u` (SI units: inputs in
/// N m, outputs in the unit of `output_units`, states as named in `states`).
#[pyclass(module = "tordyn._tordyn", frozen)]
pub struct StateSpace {
    inner: tordyn_core::control::state_space::StateSpace,
}

/// A faer matrix as a 2-D numpy array.
fn array<'py>(py: Python<'py>, m: &Mat<f64>) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let flat: Vec<f64> = (0..m.nrows())
        .flat_map(|i| (0..m.ncols()).map(move |j| m[(i, j)]))
        .collect();
    let a = numpy::ndarray::Array2::from_shape_vec((m.nrows(), m.ncols()), flat)
        .map_err(numerical_error)?;
    Ok(PyArray2::from_owned_array(py, a))
}

#[pymethods]
impl StateSpace {
    /// State matrix, n x n, 1/s (1/s^2 in the velocity rows' angle columns).
    #[getter(A)]
    fn a<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        array(py, &self.inner.a)
    }
    /// Input matrix, n x m.
    #[getter(B)]
    fn b<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        array(py, &self.inner.b)
    }
    /// Output matrix, p x n.
    #[getter(C)]
    fn c<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        array(py, &self.inner.c)
    }
    /// Feedthrough, p x m: zero, except with `static_correction` (the truncated modes'
    /// residual flexibility, rad/(N m) or N m/(N m), on torque and angle outputs).
    #[getter(D)]
    fn d<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        array(py, &self.inner.d)
    }
    /// State names. FEM: `theta:<node>`, `theta':<node>`, `ring:<damper>` on a held train; a
    /// free train in twist coordinates, `theta:<node 1>`, `theta':<node 1>`, `twist:<a>..<b>`,
    /// `twist':<a>..<b>`, `ring-rel:<damper>` (digits kept below the first mode). Modal:
    /// `xi:<mode>`, `xi':<mode>`, `ring:<damper>`.
    #[getter]
    fn states(&self) -> Vec<String> {
        self.inner.states.clone()
    }
    /// Input names: `torque:<station>`, then `damper:<damper>` (free rings), N m.
    #[getter]
    fn inputs(&self) -> Vec<String> {
        self.inner.inputs.iter().map(|i| i.name.clone()).collect()
    }
    /// Output names: every sensor, then `slip:<damper>` (free rings).
    #[getter]
    fn outputs(&self) -> Vec<String> {
        self.inner.outputs.iter().map(|o| o.name.clone()).collect()
    }
    /// Unit of each output: `N m`, `rad` or `rad/s`.
    #[getter]
    fn output_units(&self) -> Vec<&'static str> {
        self.inner.outputs.iter().map(|o| o.unit).collect()
    }
    fn __repr__(&self) -> String {
        format!(
            "StateSpace({} states, {} inputs, {} outputs)",
            self.inner.order(),
            self.inner.inputs.len(),
            self.inner.outputs.len()
        )
    }
}

impl Model {
    /// The body of `Model.state_space`.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn build_state_space(
        &self,
        py: Python<'_>,
        model: &str,
        rings: &str,
        d: Option<DamperValues>,
        inputs: Option<Vec<String>>,
        modes: usize,
        static_correction: bool,
    ) -> PyResult<StateSpace> {
        let structure = match model {
            "fem" if static_correction => {
                return Err(PyValueError::new_err(
                    "static_correction=True corrects a modal truncation: give model=\"modal\" \
                     (the FEM export keeps every node)",
                ))
            }
            "fem" => ExportStructure::Fem,
            "modal" => ExportStructure::Modal {
                modes,
                static_correction,
            },
            other => {
                return Err(PyValueError::new_err(format!(
                    "model={other:?}: allowed are \"fem\" and \"modal\""
                )))
            }
        };
        let options = Linearization {
            structure,
            rings: ring_state(rings)?,
            damper_d: self.damper_coefficients(d)?,
            input_stations: inputs
                .unwrap_or_else(|| self.inner.stations.iter().map(|s| s.name.clone()).collect()),
        };
        let m = &self.inner;
        let inner = py
            .detach(|| linearized_train(m, &options))
            .map_err(|e| input_error(e.to_string()))?;
        Ok(StateSpace { inner })
    }
}
