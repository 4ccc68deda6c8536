//! The physically possible range of each loop sensor's reading, from the model: what the rig's
//! controller accepts when the control file's `[[serve.range]]` gives none (docs/rig-protocol.md).
//! A reading outside it (a converter's wild value, a scaling slip, +inf, 1e20 N m) is no state
//! of this train: it gets the safe current and never reaches the strategy, whose observer it
//! would poison for the rest of the connection.

use crate::damper::Characteristic;
use crate::model::{Model, MotorKind, SensorKind};

/// Factor between the largest torque the model's loads, motors and dampers apply and the largest
/// torque reading accepted, N m per N m. A resonance amplifies an applied torque by its quality
/// factor `1 / (2 zeta)`, 500 at zeta = 1e-3 (bare steel shafting); 1e4 leaves a margin of 20
/// above that.
pub const TORQUE_MARGIN: f64 = 1e4;

/// Factor between the fastest synchronous (or nominal) speed of the model's motors and the
/// largest speed reading accepted: no train survives ten times its synchronous speed.
pub const SPEED_MARGIN: f64 = 10.0;

/// The largest torque any of the model's loads, motors and dampers applies, N m (0 when none
/// says: a model of a free train).
pub fn applied_torque_scale_nm(model: &Model) -> f64 {
    use crate::model::LoadKind as L;
    let loads = model.loads.iter().map(|l| match l.kind {
        L::Constant { torque_nm } => torque_nm.abs(),
        L::Harmonic {
            torque_nm,
            amplitude_nm,
            ..
        }
        | L::Chirp {
            torque_nm,
            amplitude_nm,
            ..
        } => torque_nm.abs() + amplitude_nm.abs(),
        L::Step {
            torque_nm,
            after_nm,
            ..
        } => torque_nm.abs().max(after_nm.abs()),
        // A table is read by the caller; the other sources still bound the torques.
        L::Table { .. } => 0.0,
    });
    let motors = model.motors.iter().map(|m| {
        let own = match &m.kind {
            MotorKind::ConstantTorque { torque_nm } => torque_nm.abs(),
            MotorKind::Asynchronous { machine, supply } => {
                let (v, f) = supply.steady();
                machine.breakdown(v, f).1.abs()
            }
        };
        own.max(m.nominal_torque_nm.unwrap_or(0.0).abs())
    });
    let dampers = model.dampers.iter().map(|d| {
        let c = Characteristic::new(&model.characteristics[d.characteristic]);
        c.friction_torque_nm(c.max_admissible_current_a())
            .map_or(0.0, |t| t.value.abs())
    });
    loads
        .chain(motors)
        .chain(dampers)
        .filter(|t| t.is_finite())
        .fold(0.0, f64::max)
}

/// The fastest synchronous or nominal speed of the model's motors, rad/s (0 without motors).
pub fn motor_speed_scale_rad_s(model: &Model) -> f64 {
    model
        .motors
        .iter()
        .map(|m| {
            let synchronous = match &m.kind {
                MotorKind::Asynchronous { machine, supply } => {
                    machine.synchronous_speed_rad_s(supply.steady().1)
                }
                MotorKind::ConstantTorque { .. } => 0.0,
            };
            let nominal = m
                .nominal_speed_rpm
                .map_or(0.0, |rpm| rpm * std::f64::consts::TAU / 60.0);
            synchronous.abs().max(nominal.abs())
        })
        .filter(|w| w.is_finite())
        .fold(0.0, f64::max)
}

/// The range `(lo, hi)` of each of `sensors` (names of the model's sensors; an unknown name or
/// an angle gets the whole real line): torques within [`TORQUE_MARGIN`] times
/// [`applied_torque_scale_nm`], speeds within [`SPEED_MARGIN`] times
/// [`motor_speed_scale_rad_s`], where the model gives a scale. Non-finite readings are refused
/// whatever the range.
pub fn reading_ranges(model: &Model, sensors: &[String]) -> Vec<(f64, f64)> {
    let torque = TORQUE_MARGIN * applied_torque_scale_nm(model);
    let speed = SPEED_MARGIN * motor_speed_scale_rad_s(model);
    let symmetric = |limit: f64| {
        if limit > 0.0 && limit.is_finite() {
            (-limit, limit)
        } else {
            (f64::NEG_INFINITY, f64::INFINITY)
        }
    };
    sensors
        .iter()
        .map(
            |name| match model.sensors.iter().find(|s| &s.name == name) {
                Some(s) => match s.kind {
                    SensorKind::Torque { .. } => symmetric(torque),
                    SensorKind::Speed { .. } => symmetric(speed),
                    SensorKind::Angle { .. } => symmetric(f64::INFINITY),
                },
                None => symmetric(f64::INFINITY),
            },
        )
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lab_rig() -> Model {
        let text = include_str!("../../../../examples/lab-rig.toml");
        crate::model::parse_model(text, "lab-rig.toml").unwrap()
    }

    /// The lab rig's ranges hold every torque and speed its own runs reach (tens of N m, the
    /// 157 rad/s synchronous speed) and refuse 1e20 N m.
    #[test]
    fn the_lab_rigs_ranges_cover_its_states_and_refuse_absurd_readings() {
        let rig = lab_rig();
        let names: Vec<String> = rig.sensors.iter().map(|s| s.name.clone()).collect();
        let ranges = reading_ranges(&rig, &names);
        for (s, (lo, hi)) in rig.sensors.iter().zip(&ranges) {
            match s.kind {
                SensorKind::Torque { .. } => {
                    assert!(*hi >= 1e3 && *hi < 1e20, "{}: {hi}", s.name);
                    assert_eq!(*lo, -*hi);
                }
                SensorKind::Speed { .. } => {
                    // Synchronous speed 2 pi 50 / 2 pole pairs = 157 rad/s.
                    assert!(*hi >= 1e3 && *hi < 1e5, "{}: {hi}", s.name);
                }
                SensorKind::Angle { .. } => assert!(hi.is_infinite()),
            }
        }
    }
}
