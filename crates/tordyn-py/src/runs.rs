//! `Model.optimize`, `Model.simulate` and `Model.sweep`: the library calls of the CLI's
//! `optimize`, `simulate` and `sweep` (ideal drive or the machines in the loop), results as
//! dicts of numpy arrays.

use numpy::{IntoPyArray, PyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rayon::prelude::*;
use tordyn_core::control::open_loop::{
    check_worst_case, compare_with_passive, design_optimum, worst_case, Improvement,
    OptimumProblem, OPTIMUM_TOLERANCE,
};
use tordyn_core::integration::fem::FemStructure;
use tordyn_core::integration::modal::ModalStructure;
use tordyn_core::integration::steady::{
    damper_parameters, steady_operating_point, steady_point, steps_per_period, SteadyDrive,
    SteadySettings,
};
use tordyn_core::integration::{simulate, Excitation, LinearStructure, SimOptions, Start};
use tordyn_core::modal::reduced::ModalModel;
use tordyn_core::model::LoadKind;
use tordyn_core::motor::{model_drives, operating_point_on};
use tordyn_core::signal::excitation::TimeFunction;

pub(crate) use crate::drives::drive_choice;
use crate::drives::drive_name;
use crate::model::{frf_path, passive_damping, response_for, Model};
use crate::{input_error, numerical_error};

/// The time-domain structure (CLI `structure::build`): finite elements, or the modal model
/// with every mode below 1.5 `f_max_hz` and at least 12.
pub(crate) fn time_structure<'m>(
    model: &'m tordyn_core::Model,
    kind: &str,
    f_max_hz: f64,
) -> PyResult<Box<dyn LinearStructure + 'm>> {
    Ok(match kind {
        "fem" => Box::new(FemStructure::new(model, &model.mesh)),
        "modal" => Box::new(ModalStructure::new(
            ModalModel::for_band(model, f_max_hz, 1.5, 12).map_err(|e| match e {
                tordyn_core::modal::exact::ExactError::TooLarge(limit) => {
                    input_error(limit.to_string())
                }
                e => numerical_error(e),
            })?,
        )),
        other => {
            return Err(PyValueError::new_err(format!(
                "model={other:?}: allowed are \"modal\" and \"fem\""
            )))
        }
    })
}

/// The highest frequency a time-domain run of `model` resolves by default, Hz (the CLI's
/// `band::time_domain_top_hz`): the model's band top.
pub(crate) fn time_domain_top_hz(model: &tordyn_core::Model) -> PyResult<f64> {
    tordyn_core::modal::band::time_domain_top_hz(model).map_err(|e| {
        input_error(format!(
            "{e} (the time step and the modal model follow the model's band)"
        ))
    })
}

/// The model file's first harmonic load: (station, amplitude N m, frequency Hz).
fn file_load(model: &tordyn_core::Model) -> PyResult<(usize, f64, f64)> {
    model
        .loads
        .iter()
        .find_map(|l| match l.kind {
            LoadKind::Harmonic {
                amplitude_nm,
                frequency_hz,
                ..
            } => Some((l.station, amplitude_nm, frequency_hz)),
            _ => None,
        })
        .ok_or_else(|| input_error("the model has no harmonic [[load]] to excite the train"))
}

impl Model {
    /// The dynamic parts of the model's loads (CLI `structure::dynamic_loads`), the first
    /// harmonic one at (`frequency_hz`, `amplitude_nm`); tables read relative to the file.
    fn dynamic_loads(&self, frequency_hz: f64, amplitude_nm: f64) -> PyResult<Vec<Excitation>> {
        let mut replaced = false;
        let mut out = Vec::new();
        for l in &self.inner.loads {
            let f = match l.kind.time_function() {
                Some(TimeFunction::Harmonic { mean_nm, .. }) if !replaced => {
                    replaced = true;
                    TimeFunction::Harmonic {
                        mean_nm,
                        amplitude_nm,
                        frequency_hz,
                        phase_rad: 0.0,
                    }
                }
                Some(f) => f,
                None => self.table(l)?,
            };
            if let Some(torque) = f.dynamic_part() {
                out.push(Excitation {
                    station: l.station,
                    torque,
                });
            }
        }
        Ok(out)
    }

    /// A table load's time function from its CSV file, relative to the model file.
    pub(crate) fn table(&self, l: &tordyn_core::model::Load) -> PyResult<TimeFunction> {
        let LoadKind::Table { file } = &l.kind else {
            return Err(input_error(format!(
                "load `{}` has no time function",
                l.name
            )));
        };
        let Some(model_path) = &self.path else {
            return Err(input_error(format!(
                "load `{}` reads table {file} relative to its model file: use Model.from_file",
                l.name
            )));
        };
        let path = model_path
            .parent()
            .unwrap_or(std::path::Path::new("."))
            .join(file);
        let text = std::fs::read_to_string(&path).map_err(|e| {
            input_error(format!(
                "load `{}`: cannot read {}: {e}",
                l.name,
                path.display()
            ))
        })?;
        TimeFunction::from_csv(&text)
            .map_err(|e| input_error(format!("load `{}`: {}: {e}", l.name, path.display())))
    }
}

impl Model {
    /// The body of `Model.optimize`.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn run_optimize<'py>(
        &self,
        py: Python<'py>,
        band_hz: Option<(f64, f64)>,
        sensors: Option<Vec<String>>,
        input: Option<&str>,
        per_damper: bool,
        model: &str,
        motors: bool,
    ) -> PyResult<Bound<'py, PyDict>> {
        let m = &self.inner;
        if m.dampers.is_empty() {
            return Err(input_error(
                "the model has no [[damper]]: nothing to optimize",
            ));
        }
        use tordyn_core::modal::band::BandError;
        // The modes set the default band and the resonances on the scan grid, as in the CLI.
        let modes = py
            .detach(|| tordyn_core::modal::band::band_of_interest(m))
            .map_err(|e| match e {
                // An input problem, as the CLI's exit 2.
                BandError::NoElasticMode => crate::input_error(format!(
                    "{e} (the default band and the scan are built on the model's modes)"
                )),
                e => numerical_error(e),
            })?;
        let (a, b) = band_hz.unwrap_or((modes.band_hz[0], modes.band_hz[1]));
        if !(a >= 0.0 && b > a && b.is_finite() && b - a >= 1e-6 * b.max(1e-3)) {
            return Err(PyValueError::new_err(format!(
                "band_hz=({a}, {b}): need 0 <= A < B, finite, and wide enough to scan"
            )));
        }
        let names = match sensors {
            Some(list) if !list.is_empty() => list,
            _ => vec![self.sensor(None)?.0],
        };
        let sensors = names
            .iter()
            .map(|n| self.sensor(Some(n)))
            .collect::<PyResult<Vec<_>>>()?;
        let problem = OptimumProblem::for_model(
            m,
            &modes,
            self.input_station(input)?,
            sensors,
            (a.max(1e-3), b),
            per_damper,
        );
        let realizable = tordyn_core::damper::common_damping_range_nms_per_rad(m);
        let passive_d = passive_damping(m)?;
        let path = frf_path(model)?;
        let (design, passive, verdict) = py.detach(|| -> PyResult<_> {
            let response = response_for(m, path, b, motors)?;
            let design =
                design_optimum(response.as_ref(), &problem, realizable).map_err(numerical_error)?;
            let opt = &design.optimum;
            let passive =
                worst_case(response.as_ref(), &problem, &passive_d).map_err(numerical_error)?;
            for (d, w) in [
                (&opt.optimal_damping_nms_per_rad, &opt.worst_case),
                (&passive_d, &passive),
            ] {
                if let Some(defect) =
                    check_worst_case(response.as_ref(), &problem, d, w, OPTIMUM_TOLERANCE)
                        .map_err(numerical_error)?
                {
                    return Err(numerical_error(format!("at d = {d:?} N m s/rad: {defect}")));
                }
            }
            let verdict = compare_with_passive(
                &opt.worst_case,
                &passive,
                &passive_d,
                &problem,
                OPTIMUM_TOLERANCE,
            );
            Ok((design.clone(), passive, verdict))
        })?;
        let opt = &design.optimum;
        let reduction = match verdict {
            Improvement::Reduced { reduction } => Some(reduction),
            Improvement::NoImprovement => None,
            Improvement::Worse { ratio } => {
                return Err(numerical_error(format!(
                    "the optimum's worst case is {ratio:.4}x the passive one inside the \
                     search range: the search or the frequency response is not reliable here"
                )))
            }
        };
        let currents_for = |d: &[f64]| -> Vec<f64> {
            m.dampers
                .iter()
                .zip(d)
                .map(|(damper, &d)| {
                    tordyn_core::damper::Characteristic::new(
                        &m.characteristics[damper.characteristic],
                    )
                    .current_for_damping(d)
                    .map_or(f64::NAN, |i| i.value)
                })
                .collect()
        };
        let currents = currents_for(&opt.optimal_damping_nms_per_rad);
        let out = PyDict::new(py);
        out.set_item(
            "optimal_damping_nms_per_rad",
            opt.optimal_damping_nms_per_rad.clone().into_pyarray(py),
        )?;
        out.set_item("min_max_frf", opt.worst_case.max_frf)?;
        out.set_item("peak_frequency_hz", opt.worst_case.peak_frequency_hz)?;
        out.set_item("peak_sensor", &opt.worst_case.sensor)?;
        out.set_item("current_a", currents.into_pyarray(py))?;
        out.set_item("passive_damping_nms_per_rad", passive_d.into_pyarray(py))?;
        out.set_item("passive_max_frf", passive.max_frf)?;
        out.set_item("passive_peak_frequency_hz", passive.peak_frequency_hz)?;
        out.set_item("reduction", reduction.filter(|r| r.is_finite()))?;
        out.set_item("passive_unbounded", passive.unbounded)?;
        out.set_item("realizable", design.realizable)?;
        out.set_item(
            "realizable_damping_nms_per_rad",
            design.realizable_range_nms_per_rad,
        )?;
        if let Some(best) = &design.best_realizable {
            let b = PyDict::new(py);
            b.set_item(
                "damping_nms_per_rad",
                best.optimal_damping_nms_per_rad.clone().into_pyarray(py),
            )?;
            b.set_item(
                "current_a",
                currents_for(&best.optimal_damping_nms_per_rad).into_pyarray(py),
            )?;
            b.set_item("min_max_frf", best.worst_case.max_frf)?;
            b.set_item("peak_frequency_hz", best.worst_case.peak_frequency_hz)?;
            let r = passive.max_frf / best.worst_case.max_frf;
            b.set_item("reduction", r.is_finite().then_some(r))?;
            out.set_item("best_realizable", b)?;
        } else {
            out.set_item("best_realizable", py.None())?;
        }
        out.set_item("evaluations", opt.evaluations)?;
        Ok(out)
    }

    /// The body of `Model.simulate`: `load` is (frequency Hz, amplitude N m), each defaulting
    /// to the model file's first harmonic load.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn run_simulate<'py>(
        &self,
        py: Python<'py>,
        current_a: f64,
        load: (Option<f64>, Option<f64>),
        duration_s: f64,
        model: &str,
        from_rest: bool,
        drive: SteadyDrive,
    ) -> PyResult<Bound<'py, PyDict>> {
        let m = &self.inner;
        let (_, file_amplitude, file_frequency) = file_load(m)?;
        let f = load.0.unwrap_or(file_frequency);
        let amplitude = load.1.unwrap_or(file_amplitude);
        if !(f > 0.0 && f.is_finite() && duration_s > 0.0 && duration_s <= 60.0) {
            return Err(PyValueError::new_err(
                "need load_frequency_hz > 0 and 0 < duration_s <= 60 s",
            ));
        }
        if !amplitude.is_finite() {
            return Err(PyValueError::new_err("amplitude_nm must be finite"));
        }
        let (mf, d, _) = damper_parameters(m, current_a)
            .map_err(|e| input_error(format!("current_a={current_a}: {e}")))?;
        let per = steps_per_period(
            f,
            &SteadySettings {
                min_steps_per_period: 256,
                ..SteadySettings::default()
            },
        );
        let steps = duration_s * f * per as f64;
        tordyn_core::limits::check(
            "the time steps of one run",
            steps,
            tordyn_core::limits::MAX_TIME_STEPS as f64,
            "shorten duration_s or lower load_frequency_hz",
        )
        .map_err(|e| input_error(e.to_string()))?;
        let coupling = match drive {
            SteadyDrive::Machines(c) => c,
            SteadyDrive::Ideal => Default::default(),
        };
        let mut options = SimOptions {
            steady: None,
            dt_s: 1.0 / (f * per as f64),
            duration_s,
            record_every: 1,
            start: if from_rest {
                Start::Rest
            } else {
                Start::Harmonic { frequency_hz: f }
            },
            friction_nm: mf,
            viscous_nms_per_rad: d,
            coupling,
        };
        // Ideal: only the dynamic loads act. Machines (CLI `simulate --drive machines`): every
        // load with its mean, the settled machines, the run from their operating point.
        let loads = match drive {
            SteadyDrive::Ideal => None,
            SteadyDrive::Machines(_) => Some(self.full_loads(f, amplitude)?),
        };
        let excitation = match &loads {
            None => self.dynamic_loads(f, amplitude)?,
            Some(_) => Vec::new(),
        };
        let (h, speed) = py.detach(|| -> PyResult<_> {
            let structure = time_structure(m, model, time_domain_top_hz(m)?.max(f))?;
            let (excitation, drives, speed) = match &loads {
                None => (excitation, Vec::new(), None),
                Some(loads) => {
                    let (drives, excitation) = model_drives(m, loads);
                    let drives: Vec<_> = drives.into_iter().map(|d| d.settled()).collect();
                    let op = operating_point_on(structure.as_ref(), &drives, &excitation)
                        .map_err(|e| input_error(format!("operating point: {e}")))?;
                    options.start = Start::Operating {
                        speed_rad_s: op.speed_rad_s,
                        frequency_hz: (!from_rest).then_some(f),
                    };
                    (excitation, drives, Some(op.speed_rpm))
                }
            };
            let h = simulate(m, structure.as_ref(), &excitation, &drives, &options).map_err(
                |e| match e {
                    tordyn_core::integration::SimError::Settings(s) => input_error(s),
                    e => numerical_error(e),
                },
            )?;
            Ok((h, speed))
        })?;
        let out = PyDict::new(py);
        let sensors = PyDict::new(py);
        for (name, y) in h.sensors {
            sensors.set_item(name, y.into_pyarray(py))?;
        }
        let drives = PyDict::new(py);
        for d in h.drives {
            drives.set_item(d.name, d.torque_nm.into_pyarray(py))?;
        }
        out.set_item("time_s", h.time_s.into_pyarray(py))?;
        out.set_item("sensors", sensors)?;
        out.set_item("slip_rad_s", rows(py, h.slip_rad_s)?)?;
        out.set_item("damper_torque_nm", rows(py, h.damper_torque_nm)?)?;
        out.set_item("drive_torque_nm", drives)?;
        out.set_item("drive", drive_name(drive))?;
        out.set_item("operating_speed_rpm", speed)?;
        out.set_item("events", h.events.len())?;
        out.set_item("energy_relative_residual", h.energy.relative_residual)?;
        Ok(out)
    }

    /// The body of `Model.sweep`.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn run_sweep<'py>(
        &self,
        py: Python<'py>,
        frequencies_hz: Vec<f64>,
        currents_a: Vec<f64>,
        amplitude_nm: Option<f64>,
        friction: bool,
        model: &str,
        drive: SteadyDrive,
    ) -> PyResult<Bound<'py, PyDict>> {
        let m = &self.inner;
        crate::model::check_frequencies(&frequencies_hz)?;
        if frequencies_hz.contains(&0.0) || currents_a.is_empty() {
            return Err(PyValueError::new_err(
                "sweep needs frequencies > 0 Hz and at least one current",
            ));
        }
        for &i in &currents_a {
            damper_parameters(m, i).map_err(|e| input_error(format!("current {i} A: {e}")))?;
        }
        let (station, file_amplitude, _) = file_load(m)?;
        let top_hz = frequencies_hz.iter().copied().fold(0.0, f64::max);
        let settings = SteadySettings {
            load: (station, amplitude_nm.unwrap_or(file_amplitude)),
            friction,
            drive,
            ..SteadySettings::resolving(top_hz)
        };
        tordyn_core::integration::steady::check_sweep_work(
            &frequencies_hz,
            currents_a.len(),
            &settings,
            (
                "raise the lowest frequency",
                "fewer frequencies or currents",
            ),
        )
        .map_err(|e| input_error(e.to_string()))?;
        let f_max = frequencies_hz.iter().copied().fold(0.0, f64::max);
        let structure = py.detach(|| time_structure(m, model, f_max))?;
        let operating = py
            .detach(|| steady_operating_point(m, structure.as_ref(), &settings))
            .map_err(|e| input_error(format!("operating point: {e}")))?;
        let mut points = vec![Vec::with_capacity(frequencies_hz.len()); currents_a.len()];
        for &f in &frequencies_hz {
            let at_f = py.detach(|| {
                currents_a
                    .par_iter()
                    .map(|&i| steady_point(m, structure.as_ref(), f, i, &settings))
                    .collect::<Result<Vec<_>, _>>()
                    .map_err(|e| numerical_error(format!("steady state at {f} Hz: {e}")))
            })?;
            for (row, p) in points.iter_mut().zip(at_f) {
                row.push(p);
            }
            py.check_signals()?;
        }
        let grid = |value: &dyn Fn(&tordyn_core::integration::steady::SteadyPoint) -> f64| {
            rows(
                py,
                points
                    .iter()
                    .map(|row| row.iter().map(value).collect())
                    .collect(),
            )
        };
        let amplitude = PyDict::new(py);
        let half = PyDict::new(py);
        for (k, s) in m.sensors.iter().enumerate() {
            amplitude.set_item(&s.name, grid(&|p| p.amplitudes[k].fft)?)?;
            half.set_item(&s.name, grid(&|p| p.amplitudes[k].half_peak_to_peak)?)?;
        }
        let drive_amplitude = PyDict::new(py);
        let drive_names: Vec<String> = points
            .first()
            .and_then(|row| row.first())
            .map(|p| p.drive_torques.iter().map(|a| a.sensor.clone()).collect())
            .unwrap_or_default();
        for (k, name) in drive_names.iter().enumerate() {
            let torque = |p: &tordyn_core::integration::steady::SteadyPoint| {
                p.drive_torques.get(k).map_or(f64::NAN, |a| a.fft)
            };
            drive_amplitude.set_item(name, grid(&torque)?)?;
        }
        let periodic: Vec<bool> = points.iter().flatten().map(|p| p.periodic).collect();
        let periodic = numpy::ndarray::Array2::from_shape_vec(
            (currents_a.len(), frequencies_hz.len()),
            periodic,
        )
        .map_err(numerical_error)?;
        let out = PyDict::new(py);
        out.set_item("frequency_hz", frequencies_hz.into_pyarray(py))?;
        out.set_item("current_a", currents_a.into_pyarray(py))?;
        out.set_item("amplitude", amplitude)?;
        out.set_item("half_peak_to_peak", half)?;
        out.set_item("drive_amplitude", drive_amplitude)?;
        out.set_item("periodic", PyArray2::from_owned_array(py, periodic))?;
        out.set_item("drive", drive_name(drive))?;
        out.set_item("operating_speed_rpm", operating.map(|op| op.speed_rpm))?;
        Ok(out)
    }
}

/// Rows of equal length as a 2-D array (0 rows: shape (0, 0)).
pub(crate) fn rows<'py>(
    py: Python<'py>,
    rows: Vec<Vec<f64>>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let width = rows.first().map_or(0, Vec::len);
    let flat: Vec<f64> = rows.iter().flatten().copied().collect();
    let array = numpy::ndarray::Array2::from_shape_vec((rows.len(), width), flat)
        .map_err(numerical_error)?;
    Ok(PyArray2::from_owned_array(py, array))
}
