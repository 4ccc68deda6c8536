//! One test per class of model-file error: each names the class, the line and column of the
//! offending item, what was found and what is allowed.

use tordyn_core::model::{ModelError, ModelErrorKind as Kind};
use tordyn_core::parse_model;

const VALID: &str = r#"[[material]]
name = "steel"
shear_modulus_pa = 80e9
density_kg_m3 = 7850.0

[[station]]
name = "a"
[[station]]
name = "b"
[[station]]
name = "c"

[[shaft]]
name = "s1"
from = "a"
to = "b"
length_m = 0.5
outer_diameter_m = 0.03
inner_diameter_m = 0.01
material = "steel"

[[coupling]]
name = "k1"
from = "b"
to = "c"
stiffness_nm_per_rad = 1.0e4

[[rigid_body]]
name = "disk"
station = "c"
inertia_kg_m2 = 0.01

[[characteristic]]
name = "mr"
current_a = [0.0, 0.5, 1.0]
friction_torque_nm = [0.02, 0.23, 0.40]
viscous_damping_nms_per_rad = [0.2, 0.25, 1.3]

[[damper]]
name = "d1"
station = "b"
ring_inertia_kg_m2 = 0.004
characteristic = "mr"

[[sensor]]
name = "t"
kind = "torque"
element = "s1"
"#;

/// Parse `VALID` with `from` replaced by `to` (which must occur exactly once) and expect an
/// error of `kind` at the first character of `at` in the edited text.
fn expect(from: &str, to: &str, kind: Kind, at: &str) -> ModelError {
    assert_eq!(
        VALID.matches(from).count(),
        1,
        "edit target `{from}` must be unique"
    );
    let text = VALID.replacen(from, to, 1);
    let err = parse_model(&text, "rig.toml").expect_err("the edited model must be rejected");
    assert_eq!(err.kind, kind, "{err}");
    let offset = text
        .find(at)
        .unwrap_or_else(|| panic!("`{at}` not in edited text"));
    let line = text[..offset].matches('\n').count() + 1;
    let column = offset - text[..offset].rfind('\n').map_or(0, |i| i + 1) + 1;
    assert_eq!((err.line, err.column), (line, column), "{err}");
    let shown = err.to_string();
    assert!(
        shown.starts_with(&format!("rig.toml:{line}:{column}: ")),
        "{shown}"
    );
    err
}

#[test]
fn the_reference_model_is_valid() {
    let m = parse_model(VALID, "rig.toml").unwrap();
    assert_eq!(m.stations.len(), 3);
    assert_eq!(m.links.len(), 2);
}

#[test]
fn unknown_key_names_the_allowed_keys() {
    let e = expect(
        "length_m = 0.5",
        "lenght_m = 0.5",
        Kind::UnknownKey,
        "lenght_m",
    );
    assert!(e.message.contains("lenght_m"), "{e}");
    assert!(
        e.allowed.as_deref().unwrap_or("").contains("length_m"),
        "{e}"
    );
}

#[test]
fn wrong_type_is_reported_at_the_value() {
    let e = expect(
        "length_m = 0.5",
        "length_m = \"half\"",
        Kind::WrongType,
        "\"half\"",
    );
    assert!(e.message.contains("invalid type"), "{e}");
}

#[test]
fn missing_required_key_is_reported() {
    let e = expect(
        "ring_inertia_kg_m2 = 0.004\n",
        "",
        Kind::Missing,
        "[[damper]]",
    );
    assert!(e.message.contains("ring_inertia_kg_m2"), "{e}");
}

#[test]
fn duplicate_names_are_rejected() {
    let e = expect(
        "name = \"c\"",
        "name = \"b\"",
        Kind::Duplicate,
        "\"b\"\n\n[[shaft]]",
    );
    assert!(e.message.contains("duplicate station name `b`"), "{e}");
}

#[test]
fn unknown_station_lists_the_known_ones() {
    let e = expect(
        "station = \"c\"",
        "station = \"x\"",
        Kind::UnknownReference,
        "\"x\"",
    );
    assert!(e.message.contains("no station named `x`"), "{e}");
    assert!(
        e.allowed.as_deref().unwrap().contains("`a`, `b`, `c`"),
        "{e}"
    );
}

#[test]
fn unknown_material_is_rejected() {
    let e = expect(
        "material = \"steel\"",
        "material = \"stele\"",
        Kind::UnknownReference,
        "\"stele\"",
    );
    assert!(e.message.contains("no material named `stele`"), "{e}");
}

#[test]
fn unknown_characteristic_is_rejected() {
    let e = expect(
        "characteristic = \"mr\"",
        "characteristic = \"RD\"",
        Kind::UnknownReference,
        "\"RD\"",
    );
    assert!(e.message.contains("no characteristic named `RD`"), "{e}");
}

#[test]
fn unknown_sensor_element_is_rejected() {
    let e = expect(
        "element = \"s1\"",
        "element = \"s9\"",
        Kind::UnknownReference,
        "\"s9\"",
    );
    assert!(e.message.contains("s9"), "{e}");
}

#[test]
fn disconnected_train_names_the_unreachable_station() {
    // Coupling b-a beside shaft a-b: a loop of two elements, station c left over.
    let e = expect(
        "to = \"c\"\nstiffness",
        "to = \"a\"\nstiffness",
        Kind::Topology,
        "\"k1\"",
    );
    assert!(
        e.message
            .contains("second element joins stations `b` and `a`"),
        "{e}"
    );
    let text = VALID.replacen(
        "[[coupling]]\nname = \"k1\"\nfrom = \"b\"\nto = \"c\"\nstiffness_nm_per_rad = 1.0e4\n",
        "",
        1,
    );
    let e = parse_model(&text, "rig.toml").unwrap_err();
    assert_eq!(e.kind, Kind::Topology);
    assert!(e.message.contains("station `c` is not connected"), "{e}");
    assert_eq!(e.line, 10, "{e}");
}

#[test]
fn non_positive_length_is_rejected() {
    let e = expect(
        "length_m = 0.5",
        "length_m = -0.5",
        Kind::OutOfRange,
        "-0.5",
    );
    assert!(
        e.message.contains("length_m must be positive, found -0.5"),
        "{e}"
    );
    assert_eq!(e.allowed.as_deref(), Some("1e-6 <= length_m <= 10000 m"));
}

#[test]
fn non_positive_inertia_is_rejected() {
    let e = expect(
        "inertia_kg_m2 = 0.01",
        "inertia_kg_m2 = 0.0",
        Kind::OutOfRange,
        "0.0\n\n[[char",
    );
    assert!(e.message.contains("inertia_kg_m2 must be positive"), "{e}");
}

#[test]
fn non_positive_modulus_is_rejected() {
    let e = expect(
        "shear_modulus_pa = 80e9",
        "shear_modulus_pa = -80e9",
        Kind::OutOfRange,
        "-80e9",
    );
    assert!(
        e.message.contains("shear_modulus_pa must be positive"),
        "{e}"
    );
}

#[test]
fn non_positive_density_is_rejected() {
    let e = expect(
        "density_kg_m3 = 7850.0",
        "density_kg_m3 = 0.0",
        Kind::OutOfRange,
        "0.0\n",
    );
    assert!(e.message.contains("density_kg_m3 must be positive"), "{e}");
}

#[test]
fn inner_diameter_not_below_outer_is_rejected() {
    let e = expect(
        "inner_diameter_m = 0.01",
        "inner_diameter_m = 0.03",
        Kind::Geometry,
        "0.03\nmat",
    );
    assert!(
        e.message
            .contains("inner_diameter_m 0.03 is not smaller than outer_diameter_m 0.03"),
        "{e}"
    );
    assert_eq!(e.allowed.as_deref(), Some("0 <= inner_diameter_m < 0.03"));
}

#[test]
fn unsorted_current_table_is_rejected() {
    let e = expect(
        "current_a = [0.0, 0.5, 1.0]",
        "current_a = [0.0, 1.0, 0.5]",
        Kind::Unsorted,
        "[0.0, 1.0, 0.5]",
    );
    assert!(e.message.contains("not strictly increasing"), "{e}");
}

#[test]
fn non_monotone_characteristic_is_rejected() {
    let e = expect(
        "[0.2, 0.25, 1.3]",
        "[0.2, 0.15, 1.3]",
        Kind::NonMonotone,
        "[0.2, 0.15, 1.3]",
    );
    assert!(e.message.contains("falls from 0.2 to 0.15"), "{e}");
}

#[test]
fn syntax_error_is_located() {
    let e = expect(
        "length_m = 0.5",
        "length_m = = 0.5",
        Kind::Syntax,
        "= 0.5\nouter",
    );
    assert!(!e.message.is_empty());
}

#[test]
fn temperature_dependent_modulus_is_interpolated_and_bounded() {
    let table =
        "shear_modulus_table = { temperature_c = [20.0, 120.0], shear_modulus_pa = [80e9, 76e9] }";
    let text = VALID
        .replacen("shear_modulus_pa = 80e9", table, 1)
        .replacen(
            "material = \"steel\"",
            "material = \"steel\"\ntemperature_c = 70.0",
            1,
        );
    let m = parse_model(&text, "rig.toml").unwrap();
    assert!((m.shafts[0].shear_modulus_pa - 78e9).abs() < 1.0);
    let hot = text.replacen("temperature_c = 70.0", "temperature_c = 200.0", 1);
    let e = parse_model(&hot, "rig.toml").unwrap_err();
    assert_eq!(e.kind, Kind::OutOfRange);
    assert!(e.message.contains("outside the table"), "{e}");
}

#[test]
fn damper_laws_are_validated() {
    let e = expect(
        "characteristic = \"mr\"",
        "characteristic = \"mr\"\nlaw = \"tanh\"",
        Kind::Missing,
        "\"d1\"",
    );
    assert!(e.message.contains("regularization_speed_rad_s"), "{e}");
    let e = expect(
        "characteristic = \"mr\"",
        "characteristic = \"mr\"\nlaw = \"coulomb\"",
        Kind::OutOfRange,
        "\"coulomb\"",
    );
    assert!(e.allowed.as_deref().unwrap().contains("bouc-wen"), "{e}");
    let ok = VALID.replacen("characteristic = \"mr\"", "characteristic = \"mr\"\nlaw = \"bouc-wen\"\nbouc_wen = { a = 1.0, beta = 300.0, gamma = 300.0, n = 2.0 }\ncoil_time_constant_s = 0.02", 1);
    let m = parse_model(&ok, "rig.toml").unwrap();
    assert!(matches!(
        m.dampers[0].law,
        tordyn_core::damper::TorqueLaw::BoucWen(_)
    ));
    assert_eq!(m.dampers[0].coil.time_constant_s, 0.02);
}

#[test]
fn a_station_without_inertia_is_rejected() {
    // Station c is reached only by the massless coupling once its disk is gone.
    let text = VALID.replacen(
        "[[rigid_body]]\nname = \"disk\"\nstation = \"c\"\ninertia_kg_m2 = 0.01\n",
        "",
        1,
    );
    let e = parse_model(&text, "rig.toml").unwrap_err();
    assert_eq!(e.kind, Kind::Missing, "{e}");
    assert!(e.message.contains("station `c` has no inertia"), "{e}");
    assert_eq!(e.line, 10, "{e}");
}

const MOTOR: &str = r#"
[[motor]]
name = "m"
station = "a"
kind = "asynchronous"
nominal_torque_nm = 10.0
[motor.machine]
stator_resistance_ohm = 4.85
rotor_resistance_ohm = 3.805
stator_leakage_inductance_h = 0.016
rotor_leakage_inductance_h = 0.016
magnetizing_inductance_h = 0.258
pole_pairs = 2
[motor.supply]
kind = "grid"
phase_voltage_v = 220.0
frequency_hz = 50.0

[[load]]
name = "brake"
station = "c"
kind = "harmonic"
torque_nm = -10.0
amplitude_of_nominal = 0.25
frequency_hz = 54.4
"#;

/// Like `expect`, on `VALID` with the motor and load appended.
fn expect_machine(from: &str, to: &str, kind: Kind, at: &str) -> ModelError {
    assert_eq!(
        MOTOR.matches(from).count(),
        1,
        "edit target `{from}` must be unique"
    );
    let text = format!("{VALID}{}", MOTOR.replacen(from, to, 1));
    let err = parse_model(&text, "rig.toml").expect_err("the edited model must be rejected");
    assert_eq!(err.kind, kind, "{err}");
    let offset = text
        .rfind(at)
        .unwrap_or_else(|| panic!("`{at}` not in edited text"));
    let line = text[..offset].matches('\n').count() + 1;
    let column = offset - text[..offset].rfind('\n').map_or(0, |i| i + 1) + 1;
    assert_eq!((err.line, err.column), (line, column), "{err}");
    err
}

#[test]
fn asynchronous_motor_and_relative_amplitude_parse() {
    let m = parse_model(&format!("{VALID}{MOTOR}"), "rig.toml").unwrap();
    match &m.loads[0].kind {
        tordyn_core::model::LoadKind::Harmonic { amplitude_nm, .. } => {
            assert!((amplitude_nm - 2.5).abs() < 1e-12)
        }
        other => panic!("{other:?}"),
    }
    assert!(tordyn_core::motor::has_machines(&m));
}

#[test]
fn machine_errors_point_at_the_value() {
    let e = expect_machine(
        "pole_pairs = 2",
        "pole_pairs = 0",
        Kind::OutOfRange,
        "0\n[motor.supply]",
    );
    assert!(
        e.allowed.as_deref().unwrap_or("").contains("pole pairs"),
        "{e}"
    );
    let e = expect_machine(
        "kind = \"grid\"",
        "kind = \"dc\"",
        Kind::OutOfRange,
        "\"dc\"",
    );
    assert!(
        e.allowed.as_deref().unwrap_or("").contains("vf-ramp"),
        "{e}"
    );
    expect_machine(
        "rotor_resistance_ohm = 3.805",
        "rotor_resistance_ohm = -1.0",
        Kind::OutOfRange,
        "-1.0",
    );
    let e = expect_machine(
        "kind = \"asynchronous\"",
        "kind = \"diesel\"",
        Kind::OutOfRange,
        "\"diesel\"",
    );
    assert!(
        e.allowed.as_deref().unwrap_or("").contains("asynchronous"),
        "{e}"
    );
    let e = expect_machine(
        "magnetizing_inductance_h = 0.258\n",
        "",
        Kind::Missing,
        "[motor.machine]",
    );
    assert!(e.message.contains("magnetizing_inductance_h"), "{e}");
}

#[test]
fn relative_amplitude_needs_a_nominal_torque_and_excludes_an_absolute_one() {
    let e = expect_machine("nominal_torque_nm = 10.0\n", "", Kind::Missing, "0.25");
    assert!(e.message.contains("nominal_torque_nm"), "{e}");
    expect_machine(
        "amplitude_of_nominal = 0.25",
        "amplitude_nm = 2.5\namplitude_of_nominal = 0.25",
        Kind::Duplicate,
        "2.5\namplitude_of",
    );
}

#[test]
fn conflicting_keys_are_a_conflict_error_at_the_offending_value() {
    // Diameter and polar moment together: which one is meant is ambiguous.
    let e = expect(
        "inner_diameter_m = 0.01\n",
        "polar_moment_m4 = 7.9e-8\n",
        Kind::Conflict,
        "7.9e-8",
    );
    assert!(
        e.message.contains("outer_diameter_m") && e.message.contains("polar_moment_m4"),
        "{e}"
    );
    // The inertia layer given both ways.
    let e = expect(
        "inner_diameter_m = 0.01\n",
        "inner_diameter_m = 0.01\ninertia_layer_m4 = 2.5e-8\ninertia_layer_kg_m2_per_m = 1e-4\n",
        Kind::Conflict,
        "2.5e-8",
    );
    assert!(e.message.contains("inertia_layer_kg_m2_per_m"), "{e}");
    assert!(
        e.allowed
            .as_deref()
            .unwrap_or("")
            .contains("one of the two"),
        "{e}"
    );
}

#[test]
fn a_branched_train_names_the_station_and_points_at_the_third_element() {
    // A second coupling from b to a new station d: b joins s1, k1 and k2.
    let e = expect(
        "[[rigid_body]]\n",
        "[[station]]\nname = \"d\"\n[[coupling]]\nname = \"k2\"\nfrom = \"b\"\nto = \"d\"\nstiffness_nm_per_rad = 1.0e4\n[[rigid_body]]\n",
        Kind::Topology,
        "\"k2\"",
    );
    assert!(
        e.message
            .contains("station `b` joins more than two elements"),
        "{e}"
    );
    assert!(
        e.allowed.as_deref().unwrap_or("").contains("serial chain"),
        "{e}"
    );
}

#[test]
fn coil_resistance_is_optional_positive_and_bounded() {
    for bad in ["-2.0", "0.0", "1e9"] {
        let e = expect(
            "characteristic = \"mr\"\n\n[[sensor]]",
            &format!("characteristic = \"mr\"\ncoil_resistance_ohm = {bad}\n\n[[sensor]]"),
            Kind::OutOfRange,
            &format!("{bad}\n\n[[sensor]]"),
        );
        assert!(e.message.contains("coil_resistance_ohm"), "{e}");
    }
    let ok = VALID.replacen(
        "characteristic = \"mr\"",
        "characteristic = \"mr\"\ncoil_resistance_ohm = 5.0",
        1,
    );
    assert_eq!(
        parse_model(&ok, "rig.toml").unwrap().dampers[0].coil_resistance_ohm,
        Some(5.0)
    );
    assert_eq!(
        parse_model(VALID, "rig.toml").unwrap().dampers[0].coil_resistance_ohm,
        None
    );
}
