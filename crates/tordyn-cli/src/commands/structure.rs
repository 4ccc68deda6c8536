//! Choosing the structure the time-domain commands integrate.

use clap::ValueEnum;
use tordyn_core::integration::fem::FemStructure;
use tordyn_core::integration::modal::ModalStructure;
use tordyn_core::integration::steady::SteadyDrive;
use tordyn_core::integration::Excitation;
use tordyn_core::integration::LinearStructure;
use tordyn_core::modal::reduced::ModalModel;
use tordyn_core::signal::excitation::TimeFunction;
use tordyn_core::Model;

use crate::InputError;

/// Structural model of a time-domain run.
#[derive(Clone, Copy, Debug, ValueEnum, Default, PartialEq, Eq)]
pub enum TimeModel {
    /// Finite elements (eq. 3.5), O(n) per step.
    Fem,
    /// The hybrid model's modal equations (eq. 3.4): the exact eigenfunctions of the continuous
    /// macro-elements, truncated. The same name as `frf --model modal`; `hybrid` elsewhere is
    /// the untruncated hybrid model, which has no time-domain form.
    #[default]
    Modal,
}

impl TimeModel {
    pub fn as_str(self) -> &'static str {
        match self {
            TimeModel::Fem => "fem",
            TimeModel::Modal => "modal",
        }
    }
}

/// Modes of the modal model for time-domain work: all below 1.5 f_max, at least `minimum`
/// (plain truncation, no static correction: 12 modes err by 8e-5 of the peak |H| at every
/// sensor of the lab rig up to 150 Hz, `tordyn_core::modal::truncation::estimate`).
pub fn build<'m>(
    model: &'m Model,
    kind: TimeModel,
    f_max_hz: f64,
    minimum: usize,
) -> anyhow::Result<Box<dyn LinearStructure + 'm>> {
    Ok(match kind {
        TimeModel::Fem => Box::new(FemStructure::new(model, &model.mesh)),
        TimeModel::Modal => Box::new(ModalStructure::new(
            ModalModel::for_band(model, f_max_hz, 1.5, minimum).map_err(|e| match e {
                tordyn_core::modal::exact::ExactError::TooLarge(limit) => {
                    anyhow::Error::new(InputError(limit.to_string()))
                }
                e => anyhow::Error::new(e),
            })?,
        )),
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
        _ => None,
    })
}

/// The dynamic parts of the model's loads as time functions: harmonic (the first one with
/// `harmonic` = (frequency Hz, amplitude N m) replaced when given), steps, chirps and CSV
/// tables (read relative to the model file). Constant means are left out: the driving motor
/// balances the brake's mean torque, and the paper studies the dynamic torque.
pub fn dynamic_loads(
    model: &Model,
    model_path: &std::path::Path,
    harmonic: Option<(f64, f64)>,
) -> anyhow::Result<Vec<Excitation>> {
    Ok(model
        .loads
        .iter()
        .zip(full_loads(model, model_path, harmonic)?)
        .filter_map(|(l, f)| {
            Some(Excitation {
                station: l.station,
                torque: f.dynamic_part()?,
            })
        })
        .collect())
}

/// What drives the train in a time-domain run.
#[derive(Clone, Copy, Debug, ValueEnum, PartialEq, Eq)]
pub enum DriveKind {
    /// Ideal drive: the drive balances the loads' mean torque exactly, only the dynamic load
    /// acts (the FRF's assumption).
    Ideal,
    /// The model's asynchronous motor (and any load machine) in the loop (Park's equations),
    /// from their operating point.
    Machines,
}

/// Drive options shared by `simulate` and `sweep`.
#[derive(clap::Args, Clone, Copy, Debug)]
pub struct DriveArgs {
    /// Drive model [default: machines when the model has an asynchronous motor, else ideal].
    #[arg(long, value_enum)]
    pub drive: Option<DriveKind>,
    /// Coupling of the motor's electrical states with the train.
    #[arg(long, value_enum, default_value_t = CouplingArg::Monolithic)]
    pub coupling: CouplingArg,
}

/// `--coupling`.
#[derive(Clone, Copy, Debug, ValueEnum, PartialEq, Eq)]
pub enum CouplingArg {
    /// Motor and train solved together in every step.
    Monolithic,
    /// The paper's step-by-step extrapolation of the motor speed.
    Extrapolated,
}

impl DriveArgs {
    /// The drive to use on `model`; machines requested on a model without them is an input error.
    pub fn resolve(&self, model: &Model) -> anyhow::Result<DriveKind> {
        let has = tordyn_core::motor::has_machines(model);
        match self.drive {
            Some(DriveKind::Machines) if !has => Err(InputError(
                "--drive machines needs a [[motor]] with kind = \"asynchronous\" in the model"
                    .into(),
            )
            .into()),
            Some(d) => Ok(d),
            None if has => Ok(DriveKind::Machines),
            None => Ok(DriveKind::Ideal),
        }
    }

    pub fn coupling(&self) -> tordyn_core::integration::Coupling {
        match self.coupling {
            CouplingArg::Monolithic => tordyn_core::integration::Coupling::Monolithic,
            CouplingArg::Extrapolated => tordyn_core::integration::Coupling::Extrapolated,
        }
    }

    /// Setting of the steady-state runs.
    pub fn steady(&self, model: &Model) -> anyhow::Result<SteadyDrive> {
        Ok(match self.resolve(model)? {
            DriveKind::Ideal => SteadyDrive::Ideal,
            DriveKind::Machines => SteadyDrive::Machines(self.coupling()),
        })
    }
}

impl DriveKind {
    pub fn as_str(self) -> &'static str {
        match self {
            DriveKind::Ideal => "ideal",
            DriveKind::Machines => "machines",
        }
    }
}

/// The model's loads with their means as time functions (tables read relative to the model
/// file); the first harmonic load's frequency and amplitude replaced by `harmonic` when given.
pub fn full_loads(
    model: &Model,
    model_path: &std::path::Path,
    harmonic: Option<(f64, f64)>,
) -> anyhow::Result<Vec<TimeFunction>> {
    let mut replaced = false;
    model
        .loads
        .iter()
        .map(|l| {
            let f = match l.kind.time_function() {
                Some(TimeFunction::Harmonic { mean_nm, .. }) if harmonic.is_some() && !replaced => {
                    replaced = true;
                    let (f, a) = harmonic.unwrap_or_default();
                    TimeFunction::Harmonic {
                        mean_nm,
                        amplitude_nm: a,
                        frequency_hz: f,
                        phase_rad: 0.0,
                    }
                }
                Some(f) => f,
                None => table_load(l, model_path)?,
            };
            Ok(f)
        })
        .collect()
}

/// A table load's time function, read from its CSV file (path relative to the model file).
/// A missing or malformed table is the model file's fault: the message names the model file,
/// line and column of the load's `file` key.
pub fn table_load(
    l: &tordyn_core::model::Load,
    model_path: &std::path::Path,
) -> anyhow::Result<TimeFunction> {
    let tordyn_core::model::LoadKind::Table { file } = &l.kind else {
        unreachable!("only tables have no time function")
    };
    let path = model_path
        .parent()
        .unwrap_or(std::path::Path::new("."))
        .join(file);
    let place = locate(model_path, &format!("\"{file}\""));
    let text = std::fs::read_to_string(&path).map_err(|e| {
        InputError(format!(
            "{place}: load `{}`: cannot read its table {}: {e}",
            l.name,
            path.display()
        ))
    })?;
    Ok(TimeFunction::from_csv(&text).map_err(|e| {
        InputError(format!(
            "{place}: load `{}`: {}: {e}",
            l.name,
            path.display()
        ))
    })?)
}

/// `file:line:column` of the first occurrence of `needle` in the model file (the file alone
/// when it cannot be found).
fn locate(model_path: &std::path::Path, needle: &str) -> String {
    let file = model_path.display().to_string();
    let Ok(text) = std::fs::read_to_string(model_path) else {
        return file;
    };
    match text.find(needle) {
        Some(offset) => {
            let (line, column) = tordyn_core::model::error::line_column(&text, offset);
            format!("{file}:{line}:{column}")
        }
        None => file,
    }
}

/// The frequency response of `path`, with the asynchronous machines' linearized impedance at
/// their operating point when `motors` is set (an input error when the model has none).
pub fn frf_evaluator<'m>(
    model: &'m Model,
    path: tordyn_core::frequency_response::Path,
    f_max_hz: f64,
    motors: bool,
) -> anyhow::Result<Box<dyn tordyn_core::frequency_response::Response + 'm>> {
    if !matches!(path, tordyn_core::frequency_response::Path::Fem) {
        tordyn_core::assembly::HybridModel::try_resolving(
            model,
            tordyn_core::assembly::RingState::Free,
            tordyn_core::units::hz_to_rad_s(1.5 * f_max_hz),
        )
        .map_err(|e| InputError(e.to_string()))?;
    }
    let inner = tordyn_core::frequency_response::evaluator(model, path, f_max_hz)?;
    Ok(match machines(model, motors)? {
        Some(m) => m.around(inner),
        None => inner,
    })
}

/// The modal path with its mode count chosen by `check` against the exact path (motors
/// around both when `motors` is set), and the truncation error reached.
pub fn modal_frf_evaluator<'m>(
    model: &'m Model,
    check: &tordyn_core::modal::truncation::TruncationCheck,
    motors: bool,
) -> anyhow::Result<(
    Box<dyn tordyn_core::frequency_response::Response + 'm>,
    tordyn_core::modal::truncation::Truncation,
)> {
    let machines = machines(model, motors)?;
    let wrap = |inner: Box<dyn tordyn_core::frequency_response::Response + 'm>| match &machines {
        Some(m) => m.around(inner),
        None => inner,
    };
    Ok(tordyn_core::modal::truncation::select_modes(
        model, check, &wrap,
    )?)
}

/// The machines' impedances, computed once and shared by every response they are put around.
struct Machines(
    std::sync::Arc<
        Vec<(
            tordyn_core::model::StationId,
            tordyn_core::frequency_response::motors::Impedance<'static>,
        )>,
    >,
);

impl Machines {
    fn around<'m>(
        &self,
        inner: Box<dyn tordyn_core::frequency_response::Response + 'm>,
    ) -> Box<dyn tordyn_core::frequency_response::Response + 'm> {
        let shared = (0..self.0.len())
            .map(|i| {
                let all = std::sync::Arc::clone(&self.0);
                let z: tordyn_core::frequency_response::motors::Impedance<'static> =
                    Box::new(move |w| (all[i].1)(w));
                (self.0[i].0, z)
            })
            .collect();
        Box::new(tordyn_core::frequency_response::motors::WithMachines::new(
            inner, shared,
        ))
    }
}

/// The machines of `model` when `motors` is set (an input error when it has none).
fn machines(model: &Model, motors: bool) -> anyhow::Result<Option<Machines>> {
    if !motors {
        return Ok(None);
    }
    if !tordyn_core::motor::has_machines(model) {
        return Err(InputError(
            "--motors needs a [[motor]] with kind = \"asynchronous\" in the model".into(),
        )
        .into());
    }
    let machines = tordyn_core::motor::machine_impedances(model)
        .map_err(|e| InputError(format!("operating point: {e}")))?;
    Ok(Some(Machines(std::sync::Arc::new(machines))))
}
