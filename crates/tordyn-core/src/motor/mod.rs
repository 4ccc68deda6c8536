//! Asynchronous motors and the programmable brake (paper sec. 4, eq. 4.1).
//!
//! The driving motor is an induction machine on the grid or on a V/f inverter, by Park's four
//! voltage equations ([`induction`]); its torque responds to the shaft's speed fluctuation and
//! feeds back into the vibration, so the time integrator couples its states with the train
//! ([`crate::integration`]). The brake is a second induction machine under field-oriented torque
//! control ([`drive::TorqueControl`]), or an ideal torque source.
//!
//! [`operating_point`] finds the mean speed at which the motors carry the mean load, so a
//! steady-state run starts there instead of running up first.

pub mod drive;
pub mod induction;
pub mod small_signal;
pub mod supply;

pub use drive::{Drive, TorqueControl, TorqueSource};
pub use induction::{CircuitPoint, InductionMachine};
pub use supply::Supply;

use serde::Serialize;

use crate::integration::{Excitation, LinearStructure};
use crate::model::{Model, MotorKind};
use crate::numeric::brent_root;
use crate::signal::excitation::TimeFunction;

/// The model's machines in the loop: every motor a drive (Park's equations for an asynchronous
/// one), every load with a machine a field-oriented drive following `load_torques[i]`, the other
/// loads external torques. `load_torques[i]` is the torque of model load i (with its mean);
/// loads beyond the slice are left out.
pub fn model_drives(model: &Model, load_torques: &[TimeFunction]) -> (Vec<Drive>, Vec<Excitation>) {
    let mut drives: Vec<Drive> = model
        .motors
        .iter()
        .map(|m| Drive {
            name: m.name.clone(),
            station: m.station,
            source: match &m.kind {
                MotorKind::ConstantTorque { torque_nm } => TorqueSource::Constant {
                    torque_nm: *torque_nm,
                },
                MotorKind::Asynchronous { machine, supply } => TorqueSource::Induction {
                    machine: *machine,
                    supply: *supply,
                },
            },
        })
        .collect();
    let mut excitations = Vec::new();
    for (load, torque) in model.loads.iter().zip(load_torques) {
        match &load.machine {
            Some(m) => drives.push(Drive {
                name: load.name.clone(),
                station: load.station,
                source: TorqueSource::FieldOriented {
                    machine: m.machine,
                    control: TorqueControl {
                        reference: torque.clone(),
                        rotor_flux_wb: m.rotor_flux_wb,
                        current_bandwidth_hz: m.current_bandwidth_hz,
                    },
                },
            }),
            None => excitations.push(Excitation {
                station: load.station,
                torque: torque.clone(),
            }),
        }
    }
    (drives, excitations)
}

/// The model's drives in steady operation under the loads' mean torques (V/f ramps finished),
/// and their operating point on `structure`.
pub fn mean_operation(
    model: &Model,
    structure: &dyn LinearStructure,
) -> Result<(Vec<Drive>, OperatingPoint), OperatingError> {
    let means: Vec<TimeFunction> = model
        .loads
        .iter()
        .map(|l| TimeFunction::Constant {
            torque_nm: l.kind.time_function().map_or(0.0, |f| f.mean_nm()),
        })
        .collect();
    let (drives, excitations) = model_drives(model, &means);
    let drives: Vec<Drive> = drives.into_iter().map(Drive::settled).collect();
    let op = operating_point_on(structure, &drives, &excitations)?;
    Ok((drives, op))
}

/// The linearized impedances `dT/dOmega` of the model's speed-dependent machines at their
/// operating point under the loads' mean torques, for the frequency response with the motors
/// in the loop ([`crate::frequency_response::motors::WithMachines`]). The operating point is
/// found on the FEM structure (for its external damping).
pub fn machine_impedances(
    model: &Model,
) -> Result<
    Vec<(
        crate::model::StationId,
        crate::frequency_response::motors::Impedance<'static>,
    )>,
    OperatingError,
> {
    let structure = crate::integration::fem::FemStructure::new(model, &model.mesh);
    let (drives, op) = mean_operation(model, &structure)?;
    let speed = op.speed_rad_s;
    Ok(drives
        .into_iter()
        .filter(|d| d.source.speed_dependent())
        .map(|d| {
            let station = d.station;
            let source = d.source;
            // (j w - A0) is regular for a stable machine (A0's eigenvalues lie in the left
            // half-plane), so the linearization does not fail on the imaginary axis.
            let z: crate::frequency_response::motors::Impedance<'static> =
                Box::new(move |w: f64| {
                    source
                        .speed_response(speed, w / (2.0 * std::f64::consts::PI))
                        .unwrap_or_default()
                });
            (station, z)
        })
        .collect())
}

/// Whether the single asynchronous motor of a model can start direct on line against the
/// loads' mean torque (the T-circuit at slip 1 on the steady supply), with the numbers.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct StartCapability {
    /// The motor's starting torque, N m.
    pub starting_torque_nm: f64,
    /// Its breakdown torque, N m.
    pub breakdown_torque_nm: f64,
    /// The torque the loads ask for on average (minus the sum of their means), N m.
    pub load_torque_nm: f64,
}

impl StartCapability {
    /// The starting torque exceeds the load's: the train accelerates from standstill.
    pub fn starts(&self) -> bool {
        self.starting_torque_nm > self.load_torque_nm
    }
}

/// [`StartCapability`] of `model`'s asynchronous motor; None unless it has exactly one (or a
/// load without a mean, a table).
pub fn start_capability(model: &Model) -> Option<StartCapability> {
    let asynchronous: Vec<_> = model
        .motors
        .iter()
        .filter(|m| matches!(m.kind, MotorKind::Asynchronous { .. }))
        .collect();
    let [m] = asynchronous[..] else {
        return None;
    };
    let MotorKind::Asynchronous { machine, supply } = &m.kind else {
        return None;
    };
    let mut load_mean = 0.0;
    for l in &model.loads {
        load_mean += l.kind.time_function()?.mean_nm();
    }
    let (u, f) = supply.steady();
    let (_, breakdown) = machine.breakdown(u, f);
    Some(StartCapability {
        starting_torque_nm: machine.circuit(1.0, u, f).torque_nm,
        breakdown_torque_nm: breakdown,
        load_torque_nm: -load_mean,
    })
}

/// Whether the model has a machine whose torque depends on its speed (an asynchronous motor).
pub fn has_machines(model: &Model) -> bool {
    model
        .motors
        .iter()
        .any(|m| matches!(m.kind, MotorKind::Asynchronous { .. }))
}

/// The operating point of `drives` and `excitations` on `structure`: the mean excitation
/// torques and the external damping of the uniform rotation enter the torque balance.
pub fn operating_point_on(
    structure: &dyn LinearStructure,
    drives: &[Drive],
    excitations: &[Excitation],
) -> Result<OperatingPoint, OperatingError> {
    let loss = structure.uniform_rotation().map_or(0.0, |u| {
        let cu = structure.mul_damping(&u);
        u.iter().zip(&cu).map(|(a, b)| a * b).sum()
    });
    let load: f64 = excitations.iter().map(|e| e.torque.mean_nm()).sum();
    operating_point(drives, load, loss)
}

/// The steady operation of the train at constant speed.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OperatingPoint {
    /// Mean speed, rad/s.
    pub speed_rad_s: f64,
    pub speed_rpm: f64,
    /// Per drive: (name, mean torque N m, slip of an induction machine on a supply).
    pub drives: Vec<(String, f64, Option<f64>)>,
    /// Torque of the speed-proportional losses (external damping), N m.
    pub loss_torque_nm: f64,
}

/// Why no operating point exists.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum OperatingError {
    #[error("no drive's torque depends on speed: the mean speed is undetermined")]
    Undetermined,
    #[error(
        "the motors cannot carry the load: the net torque stays negative down to standstill \
         (the load needs {load_nm:.3} N m, the motors give at most {largest_nm:.3} N m)"
    )]
    Overloaded { load_nm: f64, largest_nm: f64 },
}

/// Mean speed where `sum_j T_j(Omega) + load_mean_nm - loss_nms_per_rad * Omega = 0` on the
/// stable branch: searched downward from the highest synchronous speed (where an induction
/// motor's torque vanishes), the first sign change refined by Brent's method.
pub fn operating_point(
    drives: &[Drive],
    load_mean_nm: f64,
    loss_nms_per_rad: f64,
) -> Result<OperatingPoint, OperatingError> {
    if !drives.iter().any(|d| d.source.speed_dependent()) {
        return Err(OperatingError::Undetermined);
    }
    let net = |w: f64| {
        drives
            .iter()
            .map(|d| d.source.steady_torque_nm(w))
            .sum::<f64>()
            + load_mean_nm
            - loss_nms_per_rad * w
    };
    let top = drives
        .iter()
        .filter_map(|d| match &d.source {
            TorqueSource::Induction { machine, supply } => {
                Some(machine.synchronous_speed_rad_s(supply.steady().1))
            }
            TorqueSource::LinearInSpeed {
                torque_nm,
                slope_nms_per_rad,
            } => Some(torque_nm / slope_nms_per_rad),
            _ => None,
        })
        .fold(0.0f64, f64::max);
    let n = 2000;
    let mut hi = top;
    // Torque of the speed-dependent drives (the motors) and of everything else (the load).
    let motors = |w: f64| {
        drives
            .iter()
            .filter(|d| d.source.speed_dependent())
            .map(|d| d.source.steady_torque_nm(w))
            .sum::<f64>()
    };
    let mut largest = f64::NEG_INFINITY;
    for k in 1..=n {
        let lo = top * (1.0 - k as f64 / n as f64);
        let g = net(lo);
        largest = largest.max(motors(lo));
        if g > 0.0 && net(hi) <= 0.0 {
            let (w, _) = brent_root(net, lo, hi, 1e-13 * top.max(1.0));
            return Ok(OperatingPoint {
                speed_rad_s: w,
                speed_rpm: w * 30.0 / std::f64::consts::PI,
                drives: drives
                    .iter()
                    .map(|d| {
                        let slip = match &d.source {
                            TorqueSource::Induction { machine, supply } => {
                                Some(machine.slip(w, supply.steady().1))
                            }
                            _ => None,
                        };
                        (d.name.clone(), d.source.steady_torque_nm(w), slip)
                    })
                    .collect(),
                loss_torque_nm: loss_nms_per_rad * w,
            });
        }
        hi = lo;
    }
    Err(OperatingError::Overloaded {
        load_nm: motors(0.0) - net(0.0),
        largest_nm: largest,
    })
}
