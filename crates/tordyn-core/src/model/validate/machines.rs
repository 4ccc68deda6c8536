//! Validation of the electrical machines: motor kinds, supplies, the brake's machine and torque
//! control, and load amplitudes given as a fraction of the nominal torque.

use super::{Kind, Res, Validator};
use crate::model::schema::{RawLoad, RawMachine, RawMotor, RawSupply, RawTorqueControl, S};
use crate::model::{LoadMachine, MotorKind};
use crate::motor::{InductionMachine, Supply};

impl Validator<'_> {
    pub(super) fn motor_kind(&self, r: &RawMotor, span: std::ops::Range<usize>) -> Res<MotorKind> {
        let name = r.name.get_ref();
        match r.kind.get_ref().as_str() {
            "constant-torque" => Ok(MotorKind::ConstantTorque {
                torque_nm: self.finite("torque_nm", r.torque_nm.as_ref())?,
            }),
            "asynchronous" => {
                let (Some(machine), Some(supply)) = (&r.machine, &r.supply) else {
                    return Err(self.err(
                        Kind::Missing,
                        span,
                        format!(
                            "asynchronous motor `{name}` needs [motor.machine] and [motor.supply]"
                        ),
                        "[motor.machine] with stator_resistance_ohm, rotor_resistance_ohm, \
                         stator_leakage_inductance_h, rotor_leakage_inductance_h, \
                         magnetizing_inductance_h, pole_pairs; [motor.supply] with kind, \
                         phase_voltage_v, frequency_hz",
                    ));
                };
                Ok(MotorKind::Asynchronous {
                    machine: self.machine(name, machine)?,
                    supply: self.supply(name, supply)?,
                })
            }
            other => Err(self.err(
                Kind::OutOfRange,
                r.kind.span(),
                format!("unknown motor kind `{other}`"),
                "`constant-torque`, `asynchronous`",
            )),
        }
    }

    fn machine(&self, owner: &str, m: &S<RawMachine>) -> Res<InductionMachine> {
        let r = m.get_ref();
        let what = |key: &str| format!("machine of `{owner}`: {key}");
        let pairs = *r.pole_pairs.get_ref();
        if !(1..=64).contains(&pairs) {
            return Err(self.err(
                Kind::OutOfRange,
                r.pole_pairs.span(),
                format!(
                    "{}: must be a whole number 1-64, found {pairs}",
                    what("pole_pairs")
                ),
                "an integer from 1 to 64 (a 4-pole machine has 2 pole pairs)",
            ));
        }
        Ok(InductionMachine {
            stator_resistance_ohm: self
                .positive(&what("stator_resistance_ohm"), &r.stator_resistance_ohm)?,
            rotor_resistance_ohm: self
                .positive(&what("rotor_resistance_ohm"), &r.rotor_resistance_ohm)?,
            stator_leakage_h: self.positive(
                &what("stator_leakage_inductance_h"),
                &r.stator_leakage_inductance_h,
            )?,
            rotor_leakage_h: self.positive(
                &what("rotor_leakage_inductance_h"),
                &r.rotor_leakage_inductance_h,
            )?,
            magnetizing_h: self.positive(
                &what("magnetizing_inductance_h"),
                &r.magnetizing_inductance_h,
            )?,
            pole_pairs: pairs as u32,
        })
    }

    fn supply(&self, owner: &str, s: &S<RawSupply>) -> Res<Supply> {
        let r = s.get_ref();
        let what = |key: &str| format!("supply of `{owner}`: {key}");
        let phase_voltage_v = self.positive(&what("phase_voltage_v"), &r.phase_voltage_v)?;
        let frequency_hz = self.positive(&what("frequency_hz"), &r.frequency_hz)?;
        match r.kind.get_ref().as_str() {
            "grid" => Ok(Supply::Grid {
                phase_voltage_v,
                frequency_hz,
            }),
            "vf-ramp" => {
                let Some(ramp) = &r.ramp_time_s else {
                    return Err(self.err(
                        Kind::Missing,
                        s.span(),
                        format!("{} is required for kind = \"vf-ramp\"", what("ramp_time_s")),
                        "ramp_time_s = <time to reach frequency_hz, s, > 0>",
                    ));
                };
                let boost_v =
                    self.non_negative(&what("boost_voltage_v"), r.boost_voltage_v.as_ref())?;
                if boost_v >= phase_voltage_v {
                    return Err(self.err(
                        Kind::OutOfRange,
                        r.boost_voltage_v.as_ref().map_or(s.span(), |b| b.span()),
                        format!(
                            "{}: {boost_v} V is not below phase_voltage_v",
                            what("boost_voltage_v")
                        ),
                        "0 <= boost_voltage_v < phase_voltage_v",
                    ));
                }
                Ok(Supply::VfRamp {
                    phase_voltage_v,
                    frequency_hz,
                    ramp_s: self.positive(&what("ramp_time_s"), ramp)?,
                    boost_v,
                })
            }
            other => Err(self.err(
                Kind::OutOfRange,
                r.kind.span(),
                format!("unknown supply kind `{other}`"),
                "`grid` (direct on line), `vf-ramp` (inverter)",
            )),
        }
    }

    /// The brake's machine: both `[load.machine]` and `[load.torque_control]`, or neither.
    pub(super) fn load_machine(
        &self,
        r: &RawLoad,
        span: std::ops::Range<usize>,
    ) -> Res<Option<LoadMachine>> {
        let name = r.name.get_ref();
        match (&r.machine, &r.torque_control) {
            (None, None) => Ok(None),
            (Some(m), Some(c)) => {
                let c: &RawTorqueControl = c.get_ref();
                Ok(Some(LoadMachine {
                    machine: self.machine(name, m)?,
                    rotor_flux_wb: self.positive(
                        &format!("torque control of `{name}`: rotor_flux_wb"),
                        &c.rotor_flux_wb,
                    )?,
                    current_bandwidth_hz: self.positive(
                        &format!("torque control of `{name}`: current_bandwidth_hz"),
                        &c.current_bandwidth_hz,
                    )?,
                }))
            }
            _ => Err(self.err(
                Kind::Missing,
                span,
                format!("load `{name}`: a machine needs both [load.machine] and [load.torque_control]"),
                "both tables (a torque-controlled induction machine), or neither (an ideal torque source)",
            )),
        }
    }

    /// A load's amplitude: `amplitude_nm`, or `amplitude_of_nominal` times the nominal torque
    /// of the first motor that states one.
    pub(super) fn load_amplitude(&self, r: &RawLoad, nominal_nm: Option<f64>) -> Res<f64> {
        match (&r.amplitude_nm, &r.amplitude_of_nominal) {
            (Some(a), Some(_)) => Err(self.err(
                Kind::Duplicate,
                a.span(),
                format!(
                    "load `{}`: both amplitude_nm and amplitude_of_nominal",
                    r.name.get_ref()
                ),
                "one of them",
            )),
            (_, Some(fraction)) => {
                let x = self.non_negative("amplitude_of_nominal", Some(fraction))?;
                let Some(nominal) = nominal_nm else {
                    return Err(self.err(
                        Kind::Missing,
                        fraction.span(),
                        "amplitude_of_nominal needs a motor with nominal_torque_nm",
                        "nominal_torque_nm = <N m> on a [[motor]], or amplitude_nm here",
                    ));
                };
                Ok(x * nominal)
            }
            (a, None) => self.non_negative("amplitude_nm", a.as_ref()),
        }
    }
}
