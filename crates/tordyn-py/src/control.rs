//! `Model.control`: the closed-loop runs of a control file (CLI `tordyn control`; the
//! sampled-data loop of tordyn_core::integration::simulate_controlled, docs/control-file.md).

use numpy::IntoPyArray;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use rayon::prelude::*;
use tordyn_core::control::file::{CaseSteps, StrategyEntry};
use tordyn_core::control::runs::{loop_for_strategy, metric_sensors, steps};
use tordyn_core::control::scenario::{self, StructuralChoice};
use tordyn_core::control::{registry, LoopSettings};
use tordyn_core::integration::{simulate_controlled, ControlledHistory, SimOptions};

use crate::model::Model;
use crate::runs::{rows, time_domain_top_hz, time_structure};
use crate::{input_error, model_error, numerical_error};

/// One planned run: scenario index and strategy.
struct Planned<'c> {
    scenario: usize,
    strategy: &'c StrategyEntry,
}

impl Model {
    /// The body of `Model.control`.
    pub(crate) fn run_control<'py>(
        &self,
        py: Python<'py>,
        control: std::path::PathBuf,
        strategies: Option<Vec<String>>,
        scenarios: Option<Vec<String>>,
        model: Option<&str>,
    ) -> PyResult<Bound<'py, PyList>> {
        let bytes = std::fs::read(&control).map_err(|e| {
            pyo3::exceptions::PyOSError::new_err(format!(
                "cannot read control file {}: {e}",
                control.display()
            ))
        })?;
        let file =
            tordyn_core::control::file::parse_control_bytes(&bytes, &control.display().to_string())
                .map_err(|e| model_error(py, &e))?;
        let m = file.model_with_sensors(&self.inner).map_err(input_error)?;
        let (sensors, reference) = metric_sensors(&m, &file).map_err(input_error)?;
        let reference = m.sensors[sensors[reference]].kind;
        let pick = |wanted: &Option<Vec<String>>, name: &str| {
            wanted.as_ref().is_none_or(|w| w.iter().any(|n| n == name))
        };
        for (what, wanted, known) in [
            (
                "strategy",
                &strategies,
                file.strategies
                    .iter()
                    .map(|s| s.name.clone())
                    .collect::<Vec<_>>(),
            ),
            (
                "scenario",
                &scenarios,
                file.scenarios
                    .iter()
                    .map(|s| s.scenario.name.clone())
                    .collect(),
            ),
        ] {
            for n in wanted.iter().flatten() {
                if !known.contains(n) {
                    return Err(input_error(format!(
                        "no {what} `{n}` in {}; it has: {}",
                        file.file,
                        known.join(", ")
                    )));
                }
            }
        }
        let settings: LoopSettings = file.loop_for(&m);
        let top_hz = time_domain_top_hz(&m)?;
        // Everything that needs the model, once and at its key's place, before any run.
        let all_steps: Vec<CaseSteps> = file
            .scenarios
            .iter()
            .map(|e| {
                let (dt_s, record_every) =
                    steps(&e.scenario, &settings, file.metrics.record_hz, top_hz);
                CaseSteps { dt_s, record_every }
            })
            .collect();
        file.check_against(&m, &all_steps).map_err(input_error)?;
        let mut cases = Vec::new();
        for entry in file
            .scenarios
            .iter()
            .filter(|e| pick(&scenarios, &e.scenario.name))
        {
            let sc = &entry.scenario;
            let at = file.at(entry.place);
            let kind = model.unwrap_or(match sc.structure {
                Some(StructuralChoice::Fem) => "fem",
                _ => "modal",
            });
            let structure = time_structure(&m, kind, top_hz)?;
            let drive =
                scenario::resolve_drive(&m, sc).map_err(|e| input_error(format!("{at}: {e}")))?;
            let setup = py
                .detach(|| scenario::setup(&m, structure.as_ref(), sc, drive, &reference))
                .map_err(|e| input_error(format!("{at}: {e}")))?;
            let (dt_s, record_every) = steps(sc, &settings, file.metrics.record_hz, top_hz);
            tordyn_core::limits::check(
                &format!("the time steps of scenario `{}`", sc.name),
                sc.duration_s / dt_s,
                tordyn_core::limits::MAX_TIME_STEPS as f64,
                "shorten its duration_s or lengthen its dt_s",
            )
            .map_err(|e| input_error(format!("{at}: {e}")))?;
            cases.push((sc, structure, setup, dt_s, record_every));
        }
        let plan: Vec<Planned> = (0..cases.len())
            .flat_map(|c| {
                file.strategies
                    .iter()
                    .filter(|s| pick(&strategies, &s.name))
                    .map(move |s| Planned {
                        scenario: c,
                        strategy: s,
                    })
            })
            .collect();
        let run = |p: &Planned| -> PyResult<ControlledHistory> {
            let (sc, structure, setup, dt_s, record_every) = &cases[p.scenario];
            let label = format!("strategy `{}` in scenario `{}`", p.strategy.name, sc.name);
            let loop_settings = loop_for_strategy(&file, p.strategy, &settings, m.dampers.len());
            let mut s = registry::build(p.strategy, &m, &loop_settings)
                .map_err(|e| input_error(format!("{}: {label}: {e}", file.at(p.strategy.place))))?;
            let options = SimOptions {
                steady: None,
                dt_s: *dt_s,
                duration_s: sc.duration_s,
                record_every: *record_every,
                start: setup.start,
                friction_nm: Vec::new(),
                viscous_nms_per_rad: Vec::new(),
                coupling: Default::default(),
            };
            simulate_controlled(
                &m,
                structure.as_ref(),
                &setup.excitations,
                &setup.drives,
                &options,
                &loop_settings,
                s.as_mut(),
            )
            .map_err(|e| match e {
                tordyn_core::integration::SimError::Settings(msg) => {
                    input_error(format!("{label}: {msg}"))
                }
                e => numerical_error(format!("{label}: {e}")),
            })
        };
        // Runs in parallel, a core's worth at a time, with a check for Ctrl-C in between.
        let mut histories = Vec::with_capacity(plan.len());
        for chunk in plan.chunks(rayon::current_num_threads().max(1)) {
            let done: Vec<ControlledHistory> =
                py.detach(|| chunk.par_iter().map(run).collect::<PyResult<_>>())?;
            histories.extend(done);
            py.check_signals()?;
        }
        let out = PyList::empty(py);
        for (p, h) in plan.iter().zip(histories) {
            let (sc, _, setup, _, _) = &cases[p.scenario];
            let d = PyDict::new(py);
            d.set_item("strategy", &p.strategy.name)?;
            d.set_item("kind", &p.strategy.kind)?;
            d.set_item("scenario", &sc.name)?;
            d.set_item("metrics_from_s", sc.metrics_from_s)?;
            let sensors = PyDict::new(py);
            for (name, y) in h.history.sensors {
                sensors.set_item(name, y.into_pyarray(py))?;
            }
            let operating = PyDict::new(py);
            for (s, v) in m.sensors.iter().zip(&setup.operating_value) {
                operating.set_item(&s.name, v)?;
            }
            d.set_item("time_s", h.history.time_s.into_pyarray(py))?;
            d.set_item("sensors", sensors)?;
            d.set_item("operating_value", operating)?;
            d.set_item("setpoint_a", rows(py, h.setpoint_a)?)?;
            d.set_item("current_a", rows(py, h.history.coil_current_a)?)?;
            d.set_item("slip_rad_s", rows(py, h.history.slip_rad_s)?)?;
            d.set_item("sample_time_s", h.sample_time_s.into_pyarray(py))?;
            d.set_item("switches", h.switches)?;
            d.set_item("coil_energy_j", h.coil_energy_j)?;
            out.append(d)?;
        }
        Ok(out)
    }
}
