//! Transient and steady scenarios of the closed-loop comparison (issue 13 item 3;
//! docs/control-file.md): each turns the model's motor and brake into the excitations, drives
//! and initial state of one run of [`crate::integration::simulate_controlled`].
//!
//! The brake is the model's first `[[load]]` (its mean torque `T_L` is kept in every scenario,
//! its dynamic part replaced by the scenario's); the motor is the first `[[motor]]`. With
//! `drive = machines` the induction motor and the brake machine are in the loop (Park's
//! equations, paper eq. 4.1, physics-notes §5); with `drive = ideal` the motor balances the
//! brake's mean torque exactly and only the scenario's dynamic torque acts (the rigid rotation
//! is superposed and does not change the vibration of the linear train, whose MR rings feel
//! only their slip).

mod operating;

use serde::Serialize;

use crate::frequency_response::FemResponse;
use crate::integration::{Drive, Excitation, LinearStructure, Start};
use crate::model::{Model, MotorKind, SensorKind, StationId};
use crate::motor::{model_drives, operating_point_on, Supply, TorqueSource};
use crate::signal::excitation::TimeFunction;

/// Every scenario kind with its own keys (besides `name`, `kind`, `duration_s`, `dt_s`,
/// `model`, `drive`), as the control file writes them.
pub const SCENARIO_KINDS: &[(&str, &[&str])] = &[
    ("start-up", &[]),
    ("run-up", &["ramp_s", "boost_v", "order", "amplitude_nm"]),
    ("coast-down", &["off_s", "load_after_nm"]),
    ("load-step", &["time_s", "step_nm"]),
    ("load-impulse", &["time_s", "amplitude_nm", "width_s"]),
    (
        "chirp",
        &["f0_hz", "f1_hz", "rate_hz_per_s", "amplitude_nm"],
    ),
    ("two-tone", &["f1_hz", "f2_hz", "amplitude_nm"]),
    ("resonant", &["frequency_hz", "amplitude_nm"]),
];

/// Largest integration step of a scenario on the lab rig, s: [`max_dt_s`] of its 150 Hz band,
/// the step of the one-step run that reads the operating values.
pub const DEFAULT_MAX_DT_S: f64 = 1.0 / 45_000.0;

/// Steps per period of the band's top a scenario takes by default: 200 per period of 1.5 times
/// the top (the modal model keeps the modes up to there), trapezoidal frequency error
/// `(2 pi / 200)^2 / 12 = 8e-5` there.
pub const STEPS_PER_TOP_PERIOD: f64 = 300.0;

/// Largest integration step a scenario takes by default on a train whose time-domain band ends
/// at `top_hz` ([`crate::modal::band::time_domain_top_hz`]), s.
pub fn max_dt_s(top_hz: f64) -> f64 {
    1.0 / (STEPS_PER_TOP_PERIOD * top_hz)
}

/// What happens in a scenario. Amplitudes left `None` default to the model's harmonic load
/// amplitude (the paper's 0.25 x nominal torque on the lab rig), or 0.25 x the motor's nominal
/// torque.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum ScenarioKind {
    /// Direct-on-line start of the motor from standstill against the brake's mean torque.
    StartUp,
    /// The motor started along a V/f ramp (0 to its supply frequency over `ramp_s`, voltage
    /// from `boost_v`), with a brake torque of `order` times the commanded rotation frequency
    /// (`order f_supply(t) / pole pairs`, a chirp from 0 Hz), which runs through the first
    /// resonance during the ramp.
    RunUp {
        ramp_s: f64,
        boost_v: Option<f64>,
        order: f64,
        amplitude_nm: Option<f64>,
    },
    /// Steady operation, then at `off_s` the supply is switched off: the stator is open, so
    /// the motor torque is 0 from then on; the brake goes on with `load_after_nm` (default its
    /// mean torque).
    CoastDown {
        off_s: f64,
        load_after_nm: Option<f64>,
    },
    /// Steady operation, then the brake torque changes by `step_nm` at `time_s` (default half
    /// its mean: 50 % more braking).
    LoadStep { time_s: f64, step_nm: Option<f64> },
    /// Steady operation, then a rectangular brake torque pulse of `amplitude_nm` (default the
    /// mean brake torque) for `width_s` at `time_s`.
    LoadImpulse {
        time_s: f64,
        amplitude_nm: Option<f64>,
        width_s: f64,
    },
    /// A linear chirp of the brake torque from `f0_hz` to `f1_hz` at `rate_hz_per_s`, then
    /// held at `f1_hz`.
    Chirp {
        f0_hz: f64,
        f1_hz: f64,
        rate_hz_per_s: f64,
        amplitude_nm: Option<f64>,
    },
    /// Two harmonics of the brake torque, each of `amplitude_nm` (default half the reference
    /// amplitude), at `f1_hz` and `f2_hz` (default the 0 A resonance -/+ 2 Hz): the beating at
    /// `|f2 - f1|` the paper reports.
    TwoTone {
        f1_hz: Option<f64>,
        f2_hz: Option<f64>,
        amplitude_nm: Option<f64>,
    },
    /// The paper's steady harmonic brake excitation at `frequency_hz` (default the 0 A
    /// resonance), from the linear harmonic steady state.
    Resonant {
        frequency_hz: Option<f64>,
        amplitude_nm: Option<f64>,
    },
}

impl ScenarioKind {
    /// The kind as the control file writes it.
    pub fn name(&self) -> &'static str {
        match self {
            ScenarioKind::StartUp => "start-up",
            ScenarioKind::RunUp { .. } => "run-up",
            ScenarioKind::CoastDown { .. } => "coast-down",
            ScenarioKind::LoadStep { .. } => "load-step",
            ScenarioKind::LoadImpulse { .. } => "load-impulse",
            ScenarioKind::Chirp { .. } => "chirp",
            ScenarioKind::TwoTone { .. } => "two-tone",
            ScenarioKind::Resonant { .. } => "resonant",
        }
    }
}

/// Structural model of a scenario's runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum StructuralChoice {
    Modal,
    Fem,
}

/// What drives the train in a scenario.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum DriveChoice {
    Machines,
    Ideal,
}

/// A scenario of the control file.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Scenario {
    pub name: String,
    pub kind: ScenarioKind,
    /// Rig time, s (default 2).
    pub duration_s: f64,
    /// Integration step, s (None: [`default_dt_s`] of the loop's sampling rate).
    pub dt_s: Option<f64>,
    /// None: modal.
    pub structure: Option<StructuralChoice>,
    /// None: machines when the model has an asynchronous motor, else ideal.
    pub drive: Option<DriveChoice>,
    /// The metrics are taken from this time on, s (default 0: the whole run).
    pub metrics_from_s: f64,
}

/// The integration step of a scenario without `dt_s` on a train whose band ends at `top_hz`:
/// the sampling period divided into the fewest whole steps of at most [`max_dt_s`] that also
/// make the loop's delay `delay_s` a whole number of steps (the loop needs both: a delay of
/// 0.3 ms at 1 kHz takes 50 steps per sample where 46 would do without it). Among at most
/// ten times the fewest steps; a delay no such step divides keeps the fewest, and the loop's
/// check then refuses it with the delays that would do.
pub fn default_dt_s(sampling_hz: f64, delay_s: f64, top_hz: f64) -> f64 {
    let period = 1.0 / sampling_hz;
    let fewest = (period / max_dt_s(top_hz) - 1e-9).ceil().max(1.0);
    if delay_s > 0.0 && delay_s.is_finite() {
        let ratio = delay_s / period;
        let whole = |x: f64| (x - x.round()).abs() <= 1e-9 * x.max(1.0);
        let most = 10.0 * fewest;
        let mut n = fewest;
        while n <= most {
            if whole(ratio * n) && whole(delay_s / (period / n)) {
                return period / n;
            }
            n += 1.0;
        }
    }
    period / fewest
}

/// Excitations, drives and start of one scenario run, and each model sensor's torque at the
/// operating point (subtracted to give the dynamic torque; 0 with the ideal drive).
#[derive(Debug, Clone)]
pub struct RunSetup {
    pub excitations: Vec<Excitation>,
    pub drives: Vec<Drive>,
    pub start: Start,
    pub drive: DriveChoice,
    /// Per model sensor: its value at the operating point under the mean loads, for a run that
    /// starts there (0 for a run from rest, which no operating point precedes, and with the
    /// ideal drive).
    pub operating_value: Vec<f64>,
    /// The harmonic or tone frequencies used, Hz (defaults resolved).
    pub frequencies_hz: Vec<f64>,
}

/// Why a scenario cannot be set up on a model.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("scenario `{scenario}`: {message}")]
pub struct ScenarioError {
    pub scenario: String,
    pub message: String,
}

/// The drive a scenario uses on `model`: its own choice, else machines when the model has an
/// asynchronous motor.
pub fn resolve_drive(model: &Model, scenario: &Scenario) -> Result<DriveChoice, ScenarioError> {
    let has = crate::motor::has_machines(model);
    let err = |m: &str| ScenarioError {
        scenario: scenario.name.clone(),
        message: m.to_string(),
    };
    let drive =
        match scenario.drive {
            Some(DriveChoice::Machines) if !has => return Err(err(
                "drive = \"machines\" needs a [[motor]] with kind = \"asynchronous\" in the model",
            )),
            Some(d) => d,
            None if has => DriveChoice::Machines,
            None => DriveChoice::Ideal,
        };
    let needs_machines = matches!(
        scenario.kind,
        ScenarioKind::StartUp | ScenarioKind::RunUp { .. }
    );
    if needs_machines && drive == DriveChoice::Ideal {
        return Err(err(
            "a start-up or run-up needs the motor in the loop: drive = \"machines\" and a \
             [[motor]] with kind = \"asynchronous\"",
        ));
    }
    Ok(drive)
}

/// The frequency of the first resonance of `sensor` under a unit torque at `input` with the
/// viscous coefficients `damper_d` (N m s/rad; the 0 A values for "the 0 A resonance"), Hz:
/// the lowest local maximum of |H| of the FEM response over the model's own band
/// ([`crate::modal::band::band_of_interest`]: from far below its lowest mode to above the
/// damper's modes), on a fifth of the band's step with the modes' free- and locked-ring
/// frequencies added, refined to the peak ([`crate::frequency_response::peak::refine_maxima`]:
/// a peak narrower than the grid is found from its mode). An undamped mode's resonance is its
/// natural frequency. None when the model has no band (no elastic mode) or no maximum in it.
pub fn first_resonance_hz(
    model: &Model,
    input: StationId,
    sensor: &SensorKind,
    damper_d: &[f64],
) -> Option<f64> {
    use crate::frequency_response::{peak, FrfError, Response};
    let band = crate::modal::band::band_of_interest(model).ok()?;
    let r = FemResponse::new(model, &model.mesh);
    let mut at = |f: f64| -> Result<f64, FrfError> {
        r.response(input, sensor, damper_d, crate::units::hz_to_rad_s(f))
            .map(|h| h.norm())
    };
    let [f0, f1] = band.band_hz;
    let step = band.step_hz / 5.0;
    let count = ((f1 - f0) / step).ceil() as usize;
    let mut grid: Vec<f64> = (0..=count).map(|k| f0 + step * k as f64).collect();
    grid.extend(
        band.modes
            .iter()
            .flat_map(|m| [m.free_hz, m.locked_hz])
            .filter(|f| (f0..=f1).contains(f)),
    );
    grid.sort_by(f64::total_cmp);
    grid.dedup();
    let values: Vec<f64> = grid
        .iter()
        .map(|&f| match at(f) {
            Ok(v) => v,
            Err(FrfError::Singular { .. }) => f64::INFINITY,
            Err(_) => f64::NAN,
        })
        .collect();
    if values.iter().any(|v| v.is_nan()) {
        return None;
    }
    let peaks = peak::refine_maxima(&grid, &values, &mut at).ok()?;
    // The lowest maximum inside the band (one at the band's ends is no resonance).
    peaks
        .into_iter()
        .find(|p| p.frequency_hz > f0 && p.frequency_hz < f1)
        .map(|p| p.frequency_hz)
}

/// Build the run of `scenario` on `model` and `structure` with the drive `drive`
/// ([`resolve_drive`]). `reference` is the sensor whose 0 A resonance the `resonant` and
/// `two-tone` defaults use.
pub fn setup(
    model: &Model,
    structure: &dyn LinearStructure,
    scenario: &Scenario,
    drive: DriveChoice,
    reference: &SensorKind,
) -> Result<RunSetup, ScenarioError> {
    let err = |m: String| ScenarioError {
        scenario: scenario.name.clone(),
        message: m,
    };
    let Some(brake) = model.loads.first() else {
        return Err(err(
            "the model has no [[load]] (the brake the scenarios act at)".into(),
        ));
    };
    let Some(load_mean) = brake.kind.time_function().map(|f| f.mean_nm()) else {
        return Err(err(format!(
            "the brake load `{}` is a table: the scenarios need its mean torque as a number",
            brake.name
        )));
    };
    let nominal = model.motors.iter().find_map(|m| m.nominal_torque_nm);
    let file_amplitude = model.loads.iter().find_map(|l| match l.kind {
        crate::model::LoadKind::Harmonic { amplitude_nm, .. } => Some(amplitude_nm),
        _ => None,
    });
    let reference_amplitude = |given: Option<f64>| -> Result<f64, ScenarioError> {
        given
            .or(file_amplitude)
            .or(nominal.map(|n| 0.25 * n))
            .ok_or_else(|| {
                err(
                    "give amplitude_nm: the model has no harmonic load and no nominal torque"
                        .into(),
                )
            })
    };
    let resonance = || -> Result<f64, ScenarioError> {
        let (_, d, _) = crate::integration::steady::damper_parameters(model, 0.0)
            .map_err(|e| err(format!("the 0 A damper parameters: {e}")))?;
        first_resonance_hz(model, brake.station, reference, &d).ok_or_else(|| {
            err(
                "no resonance found in the model's band (from its modes): give the frequency"
                    .into(),
            )
        })
    };
    let mut frequencies = Vec::new();
    // The brake torque (mean included), and the motor torque when the scenario sets it.
    let mut motor_torque: Option<TimeFunction> = None;
    let mut supply: Option<Supply> = None;
    let mut from_rest = false;
    let mut harmonic_start = None;
    let brake_torque = match &scenario.kind {
        ScenarioKind::StartUp => {
            from_rest = true;
            TimeFunction::Constant {
                torque_nm: load_mean,
            }
        }
        ScenarioKind::RunUp {
            ramp_s,
            boost_v,
            order,
            amplitude_nm,
        } => {
            from_rest = true;
            let Some((machine, (u, f))) = model.motors.iter().find_map(|m| match &m.kind {
                MotorKind::Asynchronous { machine, supply } => Some((machine, supply.steady())),
                _ => None,
            }) else {
                return Err(err("a run-up needs an asynchronous motor".into()));
            };
            supply = Some(Supply::VfRamp {
                phase_voltage_v: u,
                frequency_hz: f,
                ramp_s: *ramp_s,
                boost_v: boost_v.unwrap_or(0.05 * u),
            });
            let f_end = order * f / f64::from(machine.pole_pairs);
            frequencies.push(f_end);
            TimeFunction::Chirp {
                mean_nm: load_mean,
                amplitude_nm: reference_amplitude(*amplitude_nm)?,
                f0_hz: 0.0,
                f1_hz: f_end,
                duration_s: *ramp_s,
            }
        }
        ScenarioKind::CoastDown {
            off_s,
            load_after_nm,
        } => {
            let after = load_after_nm.unwrap_or(load_mean);
            motor_torque = Some(TimeFunction::Step {
                time_s: *off_s,
                before_nm: -load_mean,
                after_nm: 0.0,
            });
            TimeFunction::Step {
                time_s: *off_s,
                before_nm: load_mean,
                after_nm: after,
            }
        }
        ScenarioKind::LoadStep { time_s, step_nm } => {
            let step = step_nm.unwrap_or(0.5 * load_mean);
            if step == 0.0 {
                return Err(err("the brake's mean torque is 0: give step_nm".into()));
            }
            TimeFunction::Step {
                time_s: *time_s,
                before_nm: load_mean,
                after_nm: load_mean + step,
            }
        }
        ScenarioKind::LoadImpulse {
            time_s,
            amplitude_nm,
            width_s,
        } => {
            let a = amplitude_nm.unwrap_or(load_mean);
            if a == 0.0 {
                return Err(err("the brake's mean torque is 0: give amplitude_nm".into()));
            }
            TimeFunction::Pulse {
                base_nm: load_mean,
                amplitude_nm: a,
                time_s: *time_s,
                width_s: *width_s,
            }
        }
        ScenarioKind::Chirp {
            f0_hz,
            f1_hz,
            rate_hz_per_s,
            amplitude_nm,
        } => {
            frequencies.extend([*f0_hz, *f1_hz]);
            TimeFunction::Chirp {
                mean_nm: load_mean,
                amplitude_nm: reference_amplitude(*amplitude_nm)?,
                f0_hz: *f0_hz,
                f1_hz: *f1_hz,
                duration_s: (f1_hz - f0_hz).abs() / rate_hz_per_s,
            }
        }
        ScenarioKind::TwoTone {
            f1_hz,
            f2_hz,
            amplitude_nm,
        } => {
            let (f1, f2) = match (f1_hz, f2_hz) {
                (Some(a), Some(b)) => (*a, *b),
                _ => {
                    let r = resonance()?;
                    (f1_hz.unwrap_or(r - 2.0), f2_hz.unwrap_or(r + 2.0))
                }
            };
            frequencies.extend([f1, f2]);
            let a = match amplitude_nm {
                Some(a) => *a,
                None => 0.5 * reference_amplitude(None)?,
            };
            let tone = |mean_nm: f64, frequency_hz: f64| TimeFunction::Harmonic {
                mean_nm,
                amplitude_nm: a,
                frequency_hz,
                phase_rad: 0.0,
            };
            TimeFunction::Sum {
                parts: vec![tone(load_mean, f1), tone(0.0, f2)],
            }
        }
        ScenarioKind::Resonant {
            frequency_hz,
            amplitude_nm,
        } => {
            let f = match frequency_hz {
                Some(f) => *f,
                None => resonance()?,
            };
            frequencies.push(f);
            harmonic_start = Some(f);
            TimeFunction::Harmonic {
                mean_nm: load_mean,
                amplitude_nm: reference_amplitude(*amplitude_nm)?,
                frequency_hz: f,
                phase_rad: 0.0,
            }
        }
    };
    let motor_station = model.motors.first().map(|m| m.station);
    let nm = model.sensors.len();
    match drive {
        DriveChoice::Ideal => {
            let mut excitations: Vec<Excitation> = brake_torque
                .dynamic_part()
                .map(|torque| Excitation {
                    station: brake.station,
                    torque,
                })
                .into_iter()
                .collect();
            if let Some(TimeFunction::Step {
                time_s, before_nm, ..
            }) = motor_torque
            {
                let Some(station) = motor_station else {
                    return Err(err("a coast-down needs a [[motor]]".into()));
                };
                excitations.push(Excitation {
                    station,
                    torque: TimeFunction::Step {
                        time_s,
                        before_nm: 0.0,
                        after_nm: -before_nm,
                    },
                });
            }
            let start = match harmonic_start {
                Some(frequency_hz) => Start::Harmonic { frequency_hz },
                None => Start::Rest,
            };
            Ok(RunSetup {
                excitations,
                drives: Vec::new(),
                start,
                drive,
                operating_value: vec![0.0; nm],
                frequencies_hz: frequencies,
            })
        }
        DriveChoice::Machines => {
            let mut loads: Vec<TimeFunction> = model
                .loads
                .iter()
                .map(|l| TimeFunction::Constant {
                    torque_nm: l.kind.time_function().map_or(0.0, |f| f.mean_nm()),
                })
                .collect();
            let means = loads.clone();
            loads[0] = brake_torque;
            let (mean_drives, mean_excitations) = model_drives(model, &means);
            let mean_drives: Vec<Drive> = mean_drives.into_iter().map(Drive::settled).collect();
            let op = operating_point_on(structure, &mean_drives, &mean_excitations)
                .map_err(|e| err(format!("operating point: {e}")))?;
            let operating_value = if from_rest {
                vec![0.0; nm]
            } else {
                operating::operating_values(
                    model,
                    structure,
                    &mean_drives,
                    &mean_excitations,
                    op.speed_rad_s,
                )
                .map_err(|e| err(format!("the operating point's sensor values: {e}")))?
            };
            let (mut drives, mut excitations) = model_drives(model, &loads);
            if !from_rest {
                drives = drives.into_iter().map(Drive::settled).collect();
            }
            for d in &mut drives {
                if let TorqueSource::Induction { supply: s, .. } = &mut d.source {
                    if let Some(new) = supply {
                        *s = new;
                    } else if from_rest {
                        // Direct on line: the supply's final voltage and frequency from t = 0.
                        let (phase_voltage_v, frequency_hz) = s.steady();
                        *s = Supply::Grid {
                            phase_voltage_v,
                            frequency_hz,
                        };
                    }
                }
            }
            if let Some(TimeFunction::Step { time_s, .. }) = motor_torque {
                // An open stator carries no current, so the motor's torque is 0 after the
                // switch-off whatever its fluxes do. Before it the train runs in its static
                // equilibrium at the operating point, where the machine gives its steady
                // torque: an ideal source of that torque until off_s is the same motor.
                let Some(k) = drives
                    .iter()
                    .position(|d| matches!(d.source, TorqueSource::Induction { .. }))
                else {
                    return Err(err("a coast-down needs an asynchronous motor".into()));
                };
                let motor = drives.remove(k);
                let steady = motor.source.steady_torque_nm(op.speed_rad_s);
                excitations.push(Excitation {
                    station: motor.station,
                    torque: TimeFunction::Step {
                        time_s,
                        before_nm: steady,
                        after_nm: 0.0,
                    },
                });
                operating::check_standstill(
                    model,
                    scenario,
                    &excitations,
                    &drives,
                    op.speed_rad_s,
                    time_s,
                )
                .map_err(err)?;
            }
            let start = if from_rest {
                Start::Rest
            } else {
                Start::Operating {
                    speed_rad_s: op.speed_rad_s,
                    frequency_hz: harmonic_start,
                }
            };
            Ok(RunSetup {
                excitations,
                drives,
                start,
                drive,
                operating_value,
                frequencies_hz: frequencies,
            })
        }
    }
}
