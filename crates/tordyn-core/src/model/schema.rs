//! The model file as written: a serde mirror of the TOML with byte spans, nothing derived.
//!
//! Every quantity carries its SI unit in its key (`length_m`, `inertia_kg_m2`, ...), so a file
//! reads unambiguously and no unit is converted silently. `model::validate` turns this raw form
//! into a checked [`crate::model::Model`].

use serde::Deserialize;
use toml::Spanned;

/// Spanned value: keeps the byte range of the value in the source for error messages.
pub type S<T> = Spanned<T>;

/// Top level of a model file.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawModel {
    /// Descriptive metadata.
    pub model: Option<RawMeta>,
    /// Finite-element mesh settings.
    pub mesh: Option<S<RawMesh>>,
    #[serde(default)]
    pub material: Vec<S<RawMaterial>>,
    #[serde(default)]
    pub station: Vec<S<RawStation>>,
    #[serde(default)]
    pub shaft: Vec<S<RawShaft>>,
    #[serde(default)]
    pub rigid_body: Vec<S<RawRigidBody>>,
    #[serde(default)]
    pub coupling: Vec<S<RawCoupling>>,
    #[serde(default)]
    pub characteristic: Vec<S<RawCharacteristic>>,
    #[serde(default)]
    pub damper: Vec<S<RawDamper>>,
    #[serde(default)]
    pub motor: Vec<S<RawMotor>>,
    #[serde(default)]
    pub load: Vec<S<RawLoad>>,
    #[serde(default)]
    pub sensor: Vec<S<RawSensor>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawMeta {
    pub name: Option<String>,
    pub description: Option<String>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawMesh {
    pub max_element_length_m: Option<S<f64>>,
    pub elements_per_segment: Option<S<i64>>,
    pub mass: Option<S<String>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawMaterial {
    pub name: S<String>,
    pub shear_modulus_pa: Option<S<f64>>,
    pub shear_modulus_table: Option<S<RawModulusTable>>,
    pub density_kg_m3: S<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawModulusTable {
    pub temperature_c: S<Vec<f64>>,
    pub shear_modulus_pa: S<Vec<f64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawStation {
    pub name: S<String>,
    #[serde(default)]
    pub fixed: bool,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawShaft {
    pub name: S<String>,
    pub from: S<String>,
    pub to: S<String>,
    pub length_m: S<f64>,
    pub outer_diameter_m: Option<S<f64>>,
    pub inner_diameter_m: Option<S<f64>>,
    pub polar_moment_m4: Option<S<f64>>,
    pub inertia_layer_m4: Option<S<f64>>,
    pub inertia_layer_kg_m2_per_m: Option<S<f64>>,
    pub material: S<String>,
    pub temperature_c: Option<S<f64>>,
    pub retardation_time_s: Option<S<f64>>,
    pub external_damping_nms_per_rad_m: Option<S<f64>>,
    pub stiffness_factor: Option<S<f64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawRigidBody {
    pub name: S<String>,
    pub station: S<String>,
    pub inertia_kg_m2: S<f64>,
    pub external_damping_nms_per_rad: Option<S<f64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawCoupling {
    pub name: S<String>,
    pub from: S<String>,
    pub to: S<String>,
    pub stiffness_nm_per_rad: S<f64>,
    pub damping_nms_per_rad: Option<S<f64>>,
    pub retardation_time_s: Option<S<f64>>,
    pub length_m: Option<S<f64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawCharacteristic {
    pub name: S<String>,
    pub current_a: S<Vec<f64>>,
    pub friction_torque_nm: S<Vec<f64>>,
    pub viscous_damping_nms_per_rad: S<Vec<f64>>,
    #[serde(default)]
    pub extrapolate: bool,
    pub max_current_a: Option<S<f64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawDamper {
    pub name: S<String>,
    pub station: S<String>,
    pub ring_inertia_kg_m2: S<f64>,
    pub characteristic: S<String>,
    pub law: Option<S<String>>,
    pub regularization_speed_rad_s: Option<S<f64>>,
    pub bouc_wen: Option<S<RawBoucWen>>,
    pub coil_time_constant_s: Option<S<f64>>,
    pub coil_resistance_ohm: Option<S<f64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawBoucWen {
    pub a: f64,
    pub beta: f64,
    pub gamma: f64,
    pub n: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawMotor {
    pub name: S<String>,
    pub station: S<String>,
    pub kind: S<String>,
    pub torque_nm: Option<S<f64>>,
    pub nominal_torque_nm: Option<S<f64>>,
    pub nominal_speed_rpm: Option<S<f64>>,
    pub machine: Option<S<RawMachine>>,
    pub supply: Option<S<RawSupply>>,
}

/// Electrical parameters of an induction machine (all required).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawMachine {
    pub stator_resistance_ohm: S<f64>,
    pub rotor_resistance_ohm: S<f64>,
    pub stator_leakage_inductance_h: S<f64>,
    pub rotor_leakage_inductance_h: S<f64>,
    pub magnetizing_inductance_h: S<f64>,
    pub pole_pairs: S<i64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawSupply {
    pub kind: S<String>,
    pub phase_voltage_v: S<f64>,
    pub frequency_hz: S<f64>,
    pub ramp_time_s: Option<S<f64>>,
    pub boost_voltage_v: Option<S<f64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawTorqueControl {
    pub rotor_flux_wb: S<f64>,
    pub current_bandwidth_hz: S<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawLoad {
    pub name: S<String>,
    pub station: S<String>,
    pub kind: S<String>,
    pub torque_nm: Option<S<f64>>,
    pub amplitude_nm: Option<S<f64>>,
    pub frequency_hz: Option<S<f64>>,
    pub time_s: Option<S<f64>>,
    pub after_nm: Option<S<f64>>,
    pub f0_hz: Option<S<f64>>,
    pub f1_hz: Option<S<f64>>,
    pub duration_s: Option<S<f64>>,
    pub file: Option<S<String>>,
    pub amplitude_of_nominal: Option<S<f64>>,
    pub machine: Option<S<RawMachine>>,
    pub torque_control: Option<S<RawTorqueControl>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawSensor {
    pub name: S<String>,
    pub kind: S<String>,
    pub element: Option<S<String>>,
    pub position_m: Option<S<f64>>,
    pub station: Option<S<String>>,
}
