//! `tordyn.Model`: a validated model file, its modes and frequency responses.

use num_complex::Complex64;
use numpy::{IntoPyArray, PyArray1, PyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rayon::prelude::*;
use tordyn_core::assembly::RingState;
use tordyn_core::frequency_response::surface::{frf_surface, DamperSetting};
use tordyn_core::frequency_response::Path;
use tordyn_core::modal::{analyze_modes, ModeOptions, StructuralModel};
use tordyn_core::model::{SensorKind, StationId};

pub(crate) use crate::responses::response_for;
use crate::space::StateSpace;
use crate::{check_damping, input_error, model_error, numerical_error};

/// Frequencies evaluated between two checks for Ctrl-C.
const CHUNK: usize = 256;

/// A drive-train model read from a TOML model file (docs/model-format.md).
///
/// Create it with `Model.from_file(path)` or `Model.from_toml(text)`; a file that tordyn
/// refuses raises `tordyn.ModelError` with the CLI's `file:line:column` message.
#[pyclass(module = "tordyn._tordyn", frozen)]
pub struct Model {
    pub(crate) inner: tordyn_core::Model,
    /// The file it was read from (tables of loads are read relative to it); None from text.
    pub(crate) path: Option<std::path::PathBuf>,
}

impl Model {
    /// The station named `name`, else the first load's station, else the last (the CLI's
    /// `--input` default).
    pub(crate) fn input_station(&self, name: Option<&str>) -> PyResult<StationId> {
        let m = &self.inner;
        match name {
            Some(n) => m.station(n).ok_or_else(|| {
                input_error(format!(
                    "no station named `{n}`; stations: {}",
                    names(m.stations.iter().map(|s| s.name.as_str()))
                ))
            }),
            None => Ok(m.loads.first().map_or(m.stations.len() - 1, |l| l.station)),
        }
    }

    /// The sensor named `name`, else `torque-meter-I`, else the first (the CLI's default).
    pub(crate) fn sensor(&self, name: Option<&str>) -> PyResult<(String, SensorKind)> {
        let m = &self.inner;
        let found = match name {
            Some(n) => m.sensor(n).ok_or_else(|| {
                input_error(format!(
                    "no sensor named `{n}`; sensors: {}",
                    names(m.sensors.iter().map(|s| s.name.as_str()))
                ))
            })?,
            None => m
                .sensor("torque-meter-I")
                .or(m.sensors.first())
                .ok_or_else(|| input_error("the model has no [[sensor]]"))?,
        };
        Ok((found.name.clone(), found.kind))
    }

    /// One coefficient per damper from `d`: None -> d at 0 A (the passive train), a number ->
    /// every damper, a sequence -> one value per damper.
    pub(crate) fn damper_coefficients(&self, d: Option<DamperValues>) -> PyResult<Vec<f64>> {
        let n = self.inner.dampers.len();
        let values = match d {
            None => passive_damping(&self.inner)?,
            Some(DamperValues::All(v)) => vec![v; n],
            Some(DamperValues::Each(v)) if v.len() == n => v,
            Some(DamperValues::Each(v)) => {
                return Err(PyValueError::new_err(format!(
                    "d: {} values for {n} dampers; give one number or one per damper",
                    v.len()
                )))
            }
        };
        check_damping("d", &values)?;
        Ok(values)
    }
}

/// d of every damper at 0 A.
pub(crate) fn passive_damping(model: &tordyn_core::Model) -> PyResult<Vec<f64>> {
    tordyn_core::integration::steady::damper_parameters(model, 0.0)
        .map(|(_, d, _)| d)
        .map_err(|e| input_error(format!("d at 0 A: {e}")))
}

/// `d=` of the frequency-response methods.
#[derive(FromPyObject)]
pub(crate) enum DamperValues {
    All(f64),
    Each(Vec<f64>),
}

/// `a, b, c` for messages.
pub(crate) fn names<'a>(it: impl Iterator<Item = &'a str>) -> String {
    it.collect::<Vec<_>>().join(", ")
}

/// `model=` of the frequency-response methods.
pub(crate) fn frf_path(name: &str) -> PyResult<Path> {
    match name {
        "fem" => Ok(Path::Fem),
        "hybrid" => Ok(Path::Exact),
        "modal" => Ok(Path::Modal),
        other => Err(PyValueError::new_err(format!(
            "model={other:?}: allowed are \"fem\", \"hybrid\" (exact) and \"modal\""
        ))),
    }
}

/// 0 Hz is evaluated at 1 mHz, as in the CLI: a free train's static response is unbounded.
fn evaluable_hz(f: f64) -> f64 {
    f.max(1e-3)
}

/// Refuse frequencies that are not finite and >= 0 Hz.
pub(crate) fn check_frequencies(f: &[f64]) -> PyResult<()> {
    if f.is_empty() {
        return Err(PyValueError::new_err("frequencies_hz is empty"));
    }
    match f.iter().find(|v| !(v.is_finite() && **v >= 0.0)) {
        Some(v) => Err(PyValueError::new_err(format!(
            "frequencies_hz: {v} Hz; frequencies must be finite and >= 0"
        ))),
        None => Ok(()),
    }
}

#[pymethods]
impl Model {
    /// Read and validate a model file (TOML). Raises `ModelError` (with `file:line:column`)
    /// for a file tordyn refuses, `OSError` when it cannot be read.
    #[staticmethod]
    fn from_file(py: Python<'_>, path: std::path::PathBuf) -> PyResult<Model> {
        let bytes = std::fs::read(&path).map_err(|e| {
            pyo3::exceptions::PyOSError::new_err(format!(
                "cannot read model file {}: {e}",
                path.display()
            ))
        })?;
        let file = path.display().to_string();
        let inner = py
            .detach(|| tordyn_core::model::parse_model_bytes(&bytes, &file))
            .map_err(|e| model_error(py, &e))?;
        Ok(Model {
            inner,
            path: Some(path),
        })
    }

    /// Validate a model given as TOML text; `file` names it in error messages.
    #[staticmethod]
    #[pyo3(signature = (text, file = "<string>"))]
    fn from_toml(py: Python<'_>, text: &str, file: &str) -> PyResult<Model> {
        let inner = py
            .detach(|| tordyn_core::parse_model(text, file))
            .map_err(|e| model_error(py, &e))?;
        Ok(Model { inner, path: None })
    }

    /// The model's name.
    #[getter]
    fn name(&self) -> String {
        self.inner.name.clone()
    }

    /// Station names in chain order.
    #[getter]
    fn stations(&self) -> Vec<String> {
        self.inner.stations.iter().map(|s| s.name.clone()).collect()
    }

    /// Sensor names.
    #[getter]
    fn sensors(&self) -> Vec<String> {
        self.inner.sensors.iter().map(|s| s.name.clone()).collect()
    }

    /// Damper names.
    #[getter]
    fn dampers(&self) -> Vec<String> {
        self.inner.dampers.iter().map(|s| s.name.clone()).collect()
    }

    /// Damper coefficient of every damper at 0 A, N m s/rad (the passive train).
    fn passive_damping<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        Ok(passive_damping(&self.inner)?.into_pyarray(py))
    }

    /// Natural frequencies, damping ratios and mode shapes (CLI `tordyn modes`).
    ///
    /// model: "hybrid" (default, as the CLI: exact continuous elements) or "fem" (finite
    /// elements, eq. 3.5); rings: "free" or "locked"; count: modes, rigid-body modes included.
    /// Returns a dict: `label` (list), `frequency_hz`, `damping_ratio` (NaN where the CLI
    /// prints null), `damped_frequency_hz` (Hz), `rigid` (bool), `modal_inertia_kg_m2`,
    /// `shapes` (count x nodes, max |angle| = 1 rad), `node_positions_m`.
    #[pyo3(signature = (model = "hybrid", rings = "free", count = 10))]
    fn modes<'py>(
        &self,
        py: Python<'py>,
        model: &str,
        rings: &str,
        count: usize,
    ) -> PyResult<Bound<'py, PyDict>> {
        let structure = match model {
            "fem" => StructuralModel::Fem,
            "hybrid" => StructuralModel::Hybrid,
            other => {
                return Err(PyValueError::new_err(format!(
                    "model={other:?}: allowed are \"fem\" and \"hybrid\""
                )))
            }
        };
        let rings = ring_state(rings)?;
        if !(1..=1000).contains(&count) {
            return Err(PyValueError::new_err(format!(
                "count={count}: from 1 to 1000 modes"
            )));
        }
        let options = ModeOptions {
            structure,
            count,
            rings,
            ..ModeOptions::default()
        };
        let modal = py
            .detach(|| analyze_modes(&self.inner, &options))
            .map_err(|e| match e {
                tordyn_core::modal::ModalError::Exact(
                    tordyn_core::modal::exact::ExactError::TooLarge(limit),
                ) => input_error(limit.to_string()),
                e => numerical_error(e),
            })?;
        let modes = &modal.modes;
        let column = |f: &dyn Fn(&tordyn_core::modal::Mode) -> f64| -> Vec<f64> {
            modes.iter().map(f).collect()
        };
        let nodes = modes.first().map_or(0, |m| m.shape.len());
        let shapes: Vec<f64> = modes.iter().flat_map(|m| m.shape.iter().copied()).collect();
        let shapes = numpy::ndarray::Array2::from_shape_vec((modes.len(), nodes), shapes)
            .map_err(numerical_error)?;
        let out = PyDict::new(py);
        out.set_item("structural_model", modal.structural_model)?;
        out.set_item("rings", modal.rings)?;
        out.set_item("label", modes.iter().map(|m| m.label()).collect::<Vec<_>>())?;
        out.set_item("frequency_hz", column(&|m| m.frequency_hz).into_pyarray(py))?;
        out.set_item(
            "damping_ratio",
            column(&|m| m.damping_ratio.unwrap_or(f64::NAN)).into_pyarray(py),
        )?;
        out.set_item(
            "damped_frequency_hz",
            column(&|m| m.damped_frequency_hz.unwrap_or(f64::NAN)).into_pyarray(py),
        )?;
        out.set_item(
            "rigid",
            modes
                .iter()
                .map(|m| m.rigid)
                .collect::<Vec<_>>()
                .into_pyarray(py),
        )?;
        out.set_item(
            "modal_inertia_kg_m2",
            column(&|m| m.modal_inertia_kg_m2).into_pyarray(py),
        )?;
        out.set_item("shapes", PyArray2::from_owned_array(py, shapes))?;
        out.set_item(
            "node_positions_m",
            modal.node_positions_m.clone().into_pyarray(py),
        )?;
        Ok(out)
    }

    /// Complex frequency response of `sensor` to a unit harmonic torque (1 N m) at station
    /// `input` (CLI `tordyn frf`; friction neglected, the rings coupled through d).
    ///
    /// frequencies_hz: Hz (0 Hz is evaluated at 1 mHz); d: N m s/rad, one number for every
    /// damper or one per damper (default: d at 0 A); sensor: default `torque-meter-I` or the
    /// first sensor; input: default the first load's station; model: "hybrid" (default, as
    /// the CLI: exact dynamic stiffness), "fem" or "modal" (the modal model with the static correction and as many
    /// modes as the library's default 1 % check up to max(f) needs; the CLI's `frf --model
    /// modal` checks against its own grid, so its mode count can differ). Returns a complex
    /// array: N m / N m for torque sensors,
    /// rad / N m for angle, rad/s / N m for speed. motors: include the asynchronous motors'
    /// linearized electro-magnetic impedance at their operating point (CLI `--motors`;
    /// default False: an ideal drive, the paper's FRF). Interruptible with Ctrl-C.
    #[pyo3(signature = (frequencies_hz, d = None, sensor = None, input = None, model = "hybrid", motors = false))]
    #[allow(clippy::too_many_arguments)]
    fn frf<'py>(
        &self,
        py: Python<'py>,
        frequencies_hz: Vec<f64>,
        d: Option<DamperValues>,
        sensor: Option<&str>,
        input: Option<&str>,
        model: &str,
        motors: bool,
    ) -> PyResult<Bound<'py, PyArray1<Complex64>>> {
        check_frequencies(&frequencies_hz)?;
        let path = frf_path(model)?;
        let damper_d = self.damper_coefficients(d)?;
        let input = self.input_station(input)?;
        let (_, sensor) = self.sensor(sensor)?;
        let f_max = frequencies_hz.iter().copied().fold(0.0, f64::max);
        let m = &self.inner;
        let response = py.detach(|| response_for(m, path, f_max, motors))?;
        let mut out = Vec::with_capacity(frequencies_hz.len());
        for chunk in frequencies_hz.chunks(CHUNK) {
            let part: Vec<Complex64> = py.detach(|| {
                chunk
                    .par_iter()
                    .map(|&f| {
                        let w = tordyn_core::units::hz_to_rad_s(evaluable_hz(f));
                        response.response(input, &sensor, &damper_d, w)
                    })
                    .collect::<Result<_, _>>()
                    .map_err(numerical_error)
            })?;
            out.extend(part);
            py.check_signals()?;
        }
        Ok(out.into_pyarray(py))
    }

    /// FRF amplitude over frequency and a common damper coefficient (CLI `frf`'s surface,
    /// paper Fig. 7): every damper at each value of `d` (N m s/rad).
    ///
    /// model: as `frf` ("hybrid" by default). Returns a dict: `frequency_hz`, `d_nms_per_rad`
    /// and `amplitude` (len(d) x len(f), the units of `frf`); motors: as in `frf`.
    /// Interruptible with Ctrl-C between frequency chunks.
    #[pyo3(signature = (frequencies_hz, d, sensor = None, input = None, model = "hybrid", motors = false))]
    #[allow(clippy::too_many_arguments)]
    fn frf_surface<'py>(
        &self,
        py: Python<'py>,
        frequencies_hz: Vec<f64>,
        d: Vec<f64>,
        sensor: Option<&str>,
        input: Option<&str>,
        model: &str,
        motors: bool,
    ) -> PyResult<Bound<'py, PyDict>> {
        check_frequencies(&frequencies_hz)?;
        if d.is_empty() {
            return Err(PyValueError::new_err("d is empty"));
        }
        check_damping("d", &d)?;
        if self.inner.dampers.is_empty() {
            return Err(input_error("the model has no [[damper]]: nothing to vary"));
        }
        let path = frf_path(model)?;
        let input = self.input_station(input)?;
        let (_, sensor) = self.sensor(sensor)?;
        let f_max = frequencies_hz.iter().copied().fold(0.0, f64::max);
        let m = &self.inner;
        let response = py.detach(|| response_for(m, path, f_max, motors))?;
        let evaluated: Vec<f64> = frequencies_hz.iter().map(|&f| evaluable_hz(f)).collect();
        let mut amplitude = vec![Vec::with_capacity(evaluated.len()); d.len()];
        for chunk in evaluated.chunks(CHUNK) {
            let part = py
                .detach(|| {
                    frf_surface(
                        response.as_ref(),
                        m.dampers.len(),
                        input,
                        &sensor,
                        chunk,
                        &d,
                        &DamperSetting::AllEqual,
                    )
                })
                .map_err(numerical_error)?;
            for (row, values) in amplitude.iter_mut().zip(part.amplitude) {
                row.extend(values);
            }
            py.check_signals()?;
        }
        let flat: Vec<f64> = amplitude.into_iter().flatten().collect();
        let grid = numpy::ndarray::Array2::from_shape_vec((d.len(), evaluated.len()), flat)
            .map_err(numerical_error)?;
        let out = PyDict::new(py);
        out.set_item("frequency_hz", frequencies_hz.into_pyarray(py))?;
        out.set_item("d_nms_per_rad", d.into_pyarray(py))?;
        out.set_item("amplitude", PyArray2::from_owned_array(py, grid))?;
        Ok(out)
    }

    /// The open-loop optimum of eq. (5.1) (CLI `tordyn optimize`): the damper coefficient
    /// minimizing the worst case over `band_hz` of |FRF| at `sensors` for a unit torque at
    /// `input`, and its comparison with the passive train (d at 0 A).
    ///
    /// band_hz: (A, B) Hz (default: the model's band from its modes, as the CLI's `optimize`,
    /// `tordyn_core::modal::band`); sensors: names (default the first torque sensor); model: "hybrid"
    /// (default, as the CLI), "fem" or "modal". Returns a dict: `optimal_damping_nms_per_rad`
    /// (one per damper), `min_max_frf`, `peak_frequency_hz`, `peak_sensor`, `current_a` (per
    /// damper, NaN where no current realizes d0), `passive_damping_nms_per_rad`,
    /// `passive_max_frf`, `passive_peak_frequency_hz`, `reduction` (passive / optimum, None
    /// when the dampers cannot help), `evaluations`. motors: the FRF with the asynchronous
    /// motors' linearized impedance (CLI `--motors`). Not interruptible (one library call).
    #[pyo3(signature = (band_hz = None, sensors = None, input = None, per_damper = false, model = "hybrid", motors = false))]
    #[allow(clippy::too_many_arguments)]
    fn optimize<'py>(
        &self,
        py: Python<'py>,
        band_hz: Option<(f64, f64)>,
        sensors: Option<Vec<String>>,
        input: Option<&str>,
        per_damper: bool,
        model: &str,
        motors: bool,
    ) -> PyResult<Bound<'py, PyDict>> {
        self.run_optimize(py, band_hz, sensors, input, per_damper, model, motors)
    }

    /// Nonlinear time integration at constant coil currents (CLI `tordyn simulate`), from the
    /// linear harmonic steady state (with machines: at their operating point) unless
    /// `from_rest`.
    ///
    /// current_a: A; load_frequency_hz, amplitude_nm: the first harmonic load's (default: the
    /// model file's); duration_s: s (0 < T <= 60); model: "modal" (default) or "fem"; drive:
    /// "ideal" (only the dynamic loads act, the drive balances the means) or "machines" (the
    /// asynchronous motor and brake by Park's equations in the loop, every load with its
    /// mean); default, as the CLI: machines when the model has an asynchronous motor;
    /// coupling: "monolithic" (motor and train solved together every step) or "extrapolated"
    /// (the paper's step-by-step motor speed). Returns a dict: `time_s`, `sensors` (name ->
    /// array, N m / rad / rad/s), `slip_rad_s` and `damper_torque_nm` (dampers x samples),
    /// `drive_torque_nm` (drive name -> array, N m on its station; empty with an ideal
    /// drive), `drive` ("ideal" or "machines"), `operating_speed_rpm` (None with an ideal
    /// drive), `events` (stick/slip transitions), `energy_relative_residual`. One library
    /// call: Ctrl-C acts when it returns.
    #[pyo3(signature = (current_a = 0.0, load_frequency_hz = None, amplitude_nm = None, duration_s = 0.5, model = "modal", from_rest = false, drive = None, coupling = "monolithic"))]
    #[allow(clippy::too_many_arguments)]
    fn simulate<'py>(
        &self,
        py: Python<'py>,
        current_a: f64,
        load_frequency_hz: Option<f64>,
        amplitude_nm: Option<f64>,
        duration_s: f64,
        model: &str,
        from_rest: bool,
        drive: Option<&str>,
        coupling: &str,
    ) -> PyResult<Bound<'py, PyDict>> {
        let drive = crate::runs::drive_choice(&self.inner, drive, coupling)?;
        self.run_simulate(
            py,
            current_a,
            (load_frequency_hz, amplitude_nm),
            duration_s,
            model,
            from_rest,
            drive,
        )
    }

    /// Amplitude characteristics (CLI `tordyn sweep`): the periodic steady state under the
    /// first harmonic load at each frequency and current.
    ///
    /// frequencies_hz: Hz (> 0); currents_a: A; amplitude_nm: default the model file's;
    /// friction: include M_F(i) (False: viscous only, the FRF's assumption); model: "modal"
    /// or "fem"; drive, coupling: as in `simulate` (default: machines when the model has an
    /// asynchronous motor). Returns a dict: `frequency_hz`, `current_a`, `amplitude` and
    /// `half_peak_to_peak` (sensor name -> currents x frequencies, N m / rad / rad/s, by FFT
    /// at the load frequency), `drive_amplitude` (drive name -> currents x frequencies, N m:
    /// the machine's torque at the load frequency; empty with an ideal drive), `periodic`
    /// (currents x frequencies, bool), `drive`, `operating_speed_rpm` (None with an ideal
    /// drive). Ctrl-C acts between frequencies.
    #[pyo3(signature = (frequencies_hz, currents_a = vec![0.0, 0.5, 1.0], amplitude_nm = None, friction = true, model = "modal", drive = None, coupling = "monolithic"))]
    #[allow(clippy::too_many_arguments)]
    fn sweep<'py>(
        &self,
        py: Python<'py>,
        frequencies_hz: Vec<f64>,
        currents_a: Vec<f64>,
        amplitude_nm: Option<f64>,
        friction: bool,
        model: &str,
        drive: Option<&str>,
        coupling: &str,
    ) -> PyResult<Bound<'py, PyDict>> {
        let drive = crate::runs::drive_choice(&self.inner, drive, coupling)?;
        self.run_sweep(
            py,
            frequencies_hz,
            currents_a,
            amplitude_nm,
            friction,
            model,
            drive,
        )
    }

    /// The linearized train (friction neglected, dampers viscous at `d`) as a `StateSpace`
    /// (CLI `tordyn export --state-space`).
    ///
    /// model: "fem" (every free node of the mesh, eq. 3.5) or "modal" (the `modes` lowest
    /// modes of the hybrid model, eq. 3.4, rigid included); static_correction (modal only):
    /// add the truncated modes' residual flexibility (inertia relief on a free train) to the
    /// torque and angle outputs as D (rad/(N m), N m/(N m)) and C terms, no new states;
    /// speeds and slips stay uncorrected (their residual `i omega R` is improper); rings:
    /// "free" (ring speeds are states) or "locked" (FEM only); d: N m s/rad, one number or
    /// one per damper (default: d at 0 A); inputs: stations with a torque input (default:
    /// every station).
    #[pyo3(signature = (model = "fem", rings = "free", d = None, inputs = None, modes = 12, static_correction = false))]
    #[allow(clippy::too_many_arguments)]
    fn state_space(
        &self,
        py: Python<'_>,
        model: &str,
        rings: &str,
        d: Option<DamperValues>,
        inputs: Option<Vec<String>>,
        modes: usize,
        static_correction: bool,
    ) -> PyResult<StateSpace> {
        self.build_state_space(py, model, rings, d, inputs, modes, static_correction)
    }

    /// The closed-loop runs of a control file (CLI `tordyn control`, docs/control-file.md):
    /// every strategy in every scenario through the sampled-data loop, in parallel.
    ///
    /// control: path of the control file (TOML; a refused file raises `ModelError` with
    /// `file:line:column`); strategies, scenarios: names to run (default: all); model:
    /// "modal" or "fem" for every scenario (default: each scenario's `model`, else modal).
    /// Returns a list of dicts, one per run: `strategy`, `kind`, `scenario`,
    /// `metrics_from_s` (s), `time_s`, `sensors` (name -> array, N m / rad / rad/s),
    /// `operating_value` (sensor -> value at the operating point), `setpoint_a`, `current_a`
    /// and `slip_rad_s` (dampers x samples; A, A, rad/s), `sample_time_s`, `switches` (per
    /// damper), `coil_energy_j` (per damper, J, None without a coil resistance). Ctrl-C acts
    /// between batches of runs (one batch per core).
    #[pyo3(signature = (control, strategies = None, scenarios = None, model = None))]
    fn control<'py>(
        &self,
        py: Python<'py>,
        control: std::path::PathBuf,
        strategies: Option<Vec<String>>,
        scenarios: Option<Vec<String>>,
        model: Option<&str>,
    ) -> PyResult<Bound<'py, pyo3::types::PyList>> {
        self.run_control(py, control, strategies, scenarios, model)
    }

    fn __repr__(&self) -> String {
        format!(
            "Model({:?}: {} stations, {} dampers, {} sensors)",
            self.inner.name,
            self.inner.stations.len(),
            self.inner.dampers.len(),
            self.inner.sensors.len()
        )
    }
}

/// `rings=`.
pub(crate) fn ring_state(name: &str) -> PyResult<RingState> {
    match name {
        "free" => Ok(RingState::Free),
        "locked" => Ok(RingState::Locked),
        other => Err(PyValueError::new_err(format!(
            "rings={other:?}: allowed are \"free\" and \"locked\""
        ))),
    }
}
