//! The runs of `tordyn control`: their plan (strategy x scenario x ring-inertia factor), one
//! run through the library's sampled loop, and its metrics.

use serde::Serialize;
use tordyn_core::control::file::{ControlFile, StrategyEntry, StrategyParams};
use tordyn_core::control::scenario::{RunSetup, Scenario};
use tordyn_core::control::{registry, LoopSettings};
use tordyn_core::integration::{
    simulate_controlled, ControlledHistory, FaultRecord, LinearStructure, SimError, SimOptions,
};
use tordyn_core::Model;

/// The name of the passive reference run added when no strategy is `constant` at 0 A.
pub const PASSIVE: &str = "passive-0a";

/// Everything one (factor, scenario) pair shares: the model with its rings scaled, its
/// structure and the scenario's setup.
pub struct Case<'m> {
    pub factor: f64,
    pub model: &'m Model,
    pub structure: Box<dyn LinearStructure + 'm>,
    pub scenario: &'m Scenario,
    pub setup: RunSetup,
    pub loop_settings: LoopSettings,
    pub dt_s: f64,
    pub record_every: usize,
}

/// The strategies of the file, plus the passive 0 A reference when none of them is one.
pub fn strategies_with_passive(control: &ControlFile) -> Vec<StrategyEntry> {
    let mut s = control.strategies.clone();
    if !s.iter().any(is_passive) {
        s.push(StrategyEntry {
            name: PASSIVE.to_string(),
            kind: "constant".into(),
            params: StrategyParams {
                current_a: Some(0.0),
                ..StrategyParams::default()
            },
            place: control.strategies[0].place,
            key_places: Vec::new(),
        });
    }
    s
}

/// Whether `entry` is `constant` at 0 A (the passive train, physics-notes §6).
pub fn is_passive(entry: &StrategyEntry) -> bool {
    entry.kind == "constant" && entry.params.current_a.unwrap_or(0.0) == 0.0
}

/// Metrics of one run at one sensor.
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    pub ring_inertia_factor: f64,
    pub strategy: String,
    pub kind: String,
    pub scenario: String,
    pub sensor: String,
    /// Largest |T - T_op| from the scenario's `metrics_from_s` on (T_op: the sensor's torque
    /// at the operating point under the mean loads for a run that starts there; 0 for a run
    /// from rest and with the ideal drive), N m.
    pub peak_nm: f64,
    /// RMS of T - T_op over the run, N m.
    pub rms_nm: f64,
    /// Largest |T|, N m.
    pub peak_abs_nm: f64,
    pub operating_nm: f64,
    /// Time with |T - T_op| above the threshold, s (None without a threshold).
    pub time_above_s: Option<f64>,
    /// Largest |slip| of any damper, rad/s.
    pub max_slip_rad_s: f64,
    /// Sum over the dampers of the integral of R i^2, J (None: a damper has no resistance).
    pub coil_energy_j: Option<f64>,
    /// Changes of the amplifier command larger than the switching threshold, all dampers.
    pub switches: usize,
    /// peak_nm over the passive (0 A) run's at the same sensor, scenario and factor.
    pub peak_vs_passive: Option<f64>,
}

/// A finished run.
pub struct Done {
    /// The link's report when the set-points came from a `tordyn serve`.
    pub remote: Option<tordyn_rig::client::RemoteReport>,
    pub case: usize,
    pub strategy: String,
    pub kind: String,
    pub history: ControlledHistory,
    pub faults: Vec<FaultRecord>,
}

/// Why a run did not finish.
pub enum Failure {
    /// The settings cannot be run (the user's input).
    Input(String),
    /// A numerical failure of the run.
    Numerical(String),
}

/// Run `strategy` in case number `index`.
pub fn run(
    index: usize,
    case: &Case<'_>,
    strategy: &StrategyEntry,
    control: &ControlFile,
    remote: Option<(&str, &tordyn_rig::client::RemoteSettings)>,
) -> Result<Done, Failure> {
    let label = format!(
        "strategy `{}` in scenario `{}`{}",
        strategy.name,
        case.scenario.name,
        factor_label(case.factor)
    );
    let loop_settings = tordyn_core::control::runs::loop_for_strategy(
        control,
        strategy,
        &case.loop_settings,
        case.model.dampers.len(),
    );
    let options = SimOptions {
        steady: None,
        dt_s: case.dt_s,
        duration_s: case.scenario.duration_s,
        record_every: case.record_every,
        start: case.setup.start,
        friction_nm: Vec::new(),
        viscous_nms_per_rad: Vec::new(),
        coupling: Default::default(),
    };
    let mut report = None;
    let h = match remote {
        Some((address, settings)) => {
            let mut c = tordyn_rig::client::RemoteController::connect(
                address,
                case.model,
                &loop_settings,
                case.dt_s,
                settings.clone(),
            )
            .map_err(|e| Failure::Numerical(format!("{label}: {e}")))?;
            let h = tordyn_core::integration::simulate_with_controller(
                case.model,
                case.structure.as_ref(),
                &case.setup.excitations,
                &case.setup.drives,
                &options,
                &loop_settings,
                &mut c,
            );
            report = Some(c.report());
            h
        }
        None => {
            // A design that fails its numerical check fails this strategy's runs only.
            let mut s = registry::build(strategy, case.model, &loop_settings).map_err(|e| {
                let m = format!("{}: {label}: {e}", control.at(strategy.place));
                if e.design {
                    Failure::Numerical(m)
                } else {
                    Failure::Input(m)
                }
            })?;
            simulate_controlled(
                case.model,
                case.structure.as_ref(),
                &case.setup.excitations,
                &case.setup.drives,
                &options,
                &loop_settings,
                s.as_mut(),
            )
        }
    }
    .map_err(|e| match e {
        SimError::Settings(m) => Failure::Input(format!("{label}: {m}")),
        e => Failure::Numerical(format!("{label}: {e}")),
    })?;
    Ok(Done {
        remote: report,
        case: index,
        strategy: strategy.name.clone(),
        kind: strategy.kind.clone(),
        faults: h.faults.clone(),
        history: h,
    })
}

/// ", ring inertia x F" unless F = 1.
pub fn factor_label(f: f64) -> String {
    if f == 1.0 {
        String::new()
    } else {
        format!(", ring inertia x {f}")
    }
}

/// The metrics rows of a run at `sensors` (model sensor indices).
pub fn rows(
    case: &Case<'_>,
    done: &Done,
    sensors: &[usize],
    threshold_nm: Option<f64>,
) -> Vec<Row> {
    let h = &done.history.history;
    let dt_record = case.dt_s * case.record_every as f64;
    let from = h
        .time_s
        .iter()
        .position(|t| *t >= case.scenario.metrics_from_s * (1.0 - 1e-12))
        .unwrap_or(h.time_s.len());
    let max_slip = h
        .slip_rad_s
        .iter()
        .flat_map(|s| &s[from..])
        .fold(0.0f64, |m, v| m.max(v.abs()));
    let coil = done
        .history
        .coil_energy_j
        .iter()
        .try_fold(0.0, |sum, e| e.map(|e| sum + e));
    let switches = done.history.switches.iter().sum();
    sensors
        .iter()
        .map(|&k| {
            let (name, y) = &h.sensors[k];
            let y = &y[from..];
            let op = case.setup.operating_value[k];
            let n = y.len().max(1) as f64;
            let peak = y.iter().fold(0.0f64, |m, v| m.max((v - op).abs()));
            let rms = (y.iter().map(|v| (v - op) * (v - op)).sum::<f64>() / n).sqrt();
            Row {
                ring_inertia_factor: case.factor,
                strategy: done.strategy.clone(),
                kind: done.kind.clone(),
                scenario: case.scenario.name.clone(),
                sensor: name.clone(),
                peak_nm: peak,
                rms_nm: rms,
                peak_abs_nm: y.iter().fold(0.0f64, |m, v| m.max(v.abs())),
                operating_nm: op,
                time_above_s: threshold_nm
                    .map(|t| y.iter().filter(|v| (*v - op).abs() > t).count() as f64 * dt_record),
                max_slip_rad_s: max_slip,
                coil_energy_j: coil,
                switches,
                peak_vs_passive: None,
            }
        })
        .collect()
}
