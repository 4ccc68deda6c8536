//! The bounds of the control file's values (where they are written) and its checks against
//! the model (once, before any run), each error at its key's line and column.

use super::*;
use crate::control::runs;

const FILE: &str = r#"[loop]
sampling_hz = 1000.0
sensors = ["torque-meter-II", "damper-1-speed"]
delay_s = 0.001

[[sensor]]
name = "damper-1-speed"
kind = "speed"
station = "damper-1"

[[strategy]]
name = "passive"
kind = "constant"
current_a = 0.0

[[scenario]]
name = "res"
kind = "resonant"
duration_s = 0.2

[[fault]]
time_s = 0.1
kind = "amplifier-power-loss"
target = "MR-damper-1"
"#;

fn lab_rig() -> Model {
    crate::model::parse_model(
        include_str!("../../../../../examples/lab-rig.toml"),
        "lab-rig.toml",
    )
    .unwrap()
}

fn error(source: &str) -> ModelError {
    parse_control(source, "c.toml").expect_err("must be refused")
}

fn place_of(source: &str, needle: &str) -> (usize, usize) {
    let offset = source.find(needle).expect("needle in source");
    crate::model::error::line_column(source, offset)
}

/// The file checked against the lab rig with the steps the runs would take.
fn against(source: &str) -> Result<(), String> {
    let c = parse_control(source, "c.toml").unwrap();
    let model = c.model_with_sensors(&lab_rig()).unwrap();
    runs::metric_sensors(&model, &c)?;
    let settings = c.loop_for(&model);
    let steps: Vec<CaseSteps> = c
        .scenarios
        .iter()
        .map(|e| {
            let (dt_s, record_every) =
                runs::steps(&e.scenario, &settings, c.metrics.record_hz, 150.0);
            CaseSteps { dt_s, record_every }
        })
        .collect();
    c.check_against(&model, &steps)
}

fn at(source: &str, needle: &str) -> String {
    let (l, c) = place_of(source, needle);
    format!("c.toml:{l}:{c}: ")
}

#[test]
fn the_file_passes_its_checks() {
    against(FILE).unwrap();
}

#[test]
fn a_delay_beyond_its_bound_or_a_scenario_is_refused_where_it_is_written() {
    let source = FILE.replace("delay_s = 0.001", "delay_s = 1e6");
    let e = error(&source);
    assert_eq!((e.line, e.column), place_of(&source, "1e6"));
    assert_eq!(
        e.allowed.as_deref(),
        Some("0 <= delay_s <= 1 s and below every scenario's duration_s")
    );
    let source = FILE.replace("delay_s = 0.001", "delay_s = 0.5");
    let e = error(&source);
    assert_eq!((e.line, e.column), place_of(&source, "0.5"));
    assert!(
        e.message
            .contains("not shorter than scenario `res` (0.2 s)"),
        "{e}"
    );
}

#[test]
fn a_quantization_step_that_overflows_readings_is_refused() {
    for q in ["5e-324", "1e-300", "1e-13"] {
        let source = FILE.replace(
            "delay_s = 0.001\n",
            &format!(
                "delay_s = 0.001\n\n[[loop.measurement]]\nsensor = \"torque-meter-II\"\nquantization_step = {q}\n"
            ),
        );
        let e = error(&source);
        assert_eq!((e.line, e.column), place_of(&source, q), "{q}");
        assert_eq!(
            e.allowed.as_deref(),
            Some("1e-12 <= quantization_step <= 1e9 (the sensor's unit), or 0")
        );
    }
}

#[test]
fn names_torques_and_durations_are_bounded() {
    let long = "s".repeat(crate::limits::MAX_NAME_CHARS + 1);
    let source = FILE.replace("name = \"passive\"", &format!("name = \"{long}\""));
    let e = error(&source);
    assert_eq!((e.line, e.column), place_of(&source, &format!("\"{long}")));
    assert_eq!(e.allowed.as_deref(), Some("at most 64 characters"));
    // 64 characters are a name.
    let ok = "s".repeat(crate::limits::MAX_NAME_CHARS);
    parse_control(
        &FILE.replace("name = \"passive\"", &format!("name = \"{ok}\"")),
        "c",
    )
    .unwrap();
    let source = FILE.replace(
        "kind = \"resonant\"\nduration_s = 0.2",
        "kind = \"load-impulse\"\nduration_s = 0.2\namplitude_nm = -1e308",
    );
    let e = error(&source);
    assert_eq!((e.line, e.column), place_of(&source, "-1e308"));
    assert_eq!(
        e.allowed.as_deref(),
        Some("-1e9 <= amplitude_nm <= 1e9 N m")
    );
    let source = FILE.replace("duration_s = 0.2", "duration_s = 1e-30");
    let e = error(&source);
    assert_eq!((e.line, e.column), place_of(&source, "1e-30"));
}

#[test]
fn what_needs_the_model_is_refused_at_its_key() {
    let cases = [
        (
            "\"damper-1-speed\"]",
            "\"no-such\"]",
            "\"no-such\"",
            "sensor `no-such`",
        ),
        (
            // (0.00101 s is now 101 steps of a default step made to divide it.)
            "delay_s = 0.001",
            "delay_s = 0.0010101",
            "0.0010101",
            "a whole number of integration steps",
        ),
        (
            "target = \"MR-damper-1\"",
            "target = \"no-damper\"",
            "\"no-damper\"",
            "damper `no-damper`",
        ),
        // At the key itself, not the strategy's name.
        ("current_a = 0.0", "current_a = 2.0", "2.0", "2 A"),
        (
            "duration_s = 0.2",
            "duration_s = 0.2\ndt_s = 3e-4",
            "3e-4",
            "not a whole number of integration steps",
        ),
    ];
    for (from, to, key, needle) in cases {
        let source = FILE.replace(from, to);
        let e = against(&source).expect_err(to);
        assert!(e.starts_with(&at(&source, key)), "{to}: {e}");
        assert!(e.contains(needle), "{to}: {e}");
    }
    let source = FILE.replace(
        "[[fault]]",
        "[metrics]\nsensors = [\"torque-meter-I\", \"nowhere\"]\n\n[[fault]]",
    );
    let e = against(&source).unwrap_err();
    assert!(e.starts_with(&at(&source, "\"nowhere\"")), "{e}");
}

#[test]
fn too_few_samples_or_steps_are_refused_with_the_numbers() {
    let source = format!("{FILE}\n[metrics]\nrecord_hz = 4.0\n");
    let e = against(&source).unwrap_err();
    assert!(e.starts_with(&at(&source, "4.0\n")), "{e}");
    assert!(
        e.contains("records 1 sample(s)") && e.contains("record_hz >= 5 Hz"),
        "{e}"
    );
    let source = FILE
        .replace("duration_s = 0.2", "duration_s = 1e-4")
        .replace("delay_s = 0.001", "delay_s = 0.0");
    let e = against(&source).unwrap_err();
    assert!(e.starts_with(&at(&source, "\"res\"")), "{e}");
    assert!(
        e.contains("at least 10 steps and 2 sampling periods"),
        "{e}"
    );
}

#[test]
fn invalid_utf8_is_refused_at_its_line_and_column() {
    let mut bytes = FILE.as_bytes().to_vec();
    let at = FILE.find("passive").unwrap();
    bytes[at] = 0xe9;
    let e = parse_control_bytes(&bytes, "c.toml").unwrap_err();
    assert_eq!((e.line, e.column), place_of(FILE, "passive"));
}

#[test]
fn referenced_names_are_bounded_in_length() {
    let long = "m".repeat(crate::limits::MAX_NAME_CHARS + 1);
    let source = FILE.replace("target = \"MR-damper-1\"", &format!("target = \"{long}\""));
    let e = error(&source);
    assert_eq!((e.line, e.column), place_of(&source, &format!("\"{long}")));
    assert_eq!(e.message, "a name of 65 characters is too long");
    let source = FILE.replace("station = \"damper-1\"", &format!("station = \"{long}\""));
    let e = error(&source);
    assert_eq!((e.line, e.column), place_of(&source, &format!("\"{long}")));
}

#[test]
fn a_library_loop_refuses_a_delay_beyond_its_bound() {
    let settings = LoopSettings {
        delay_s: 1e6,
        ..LoopSettings::default()
    };
    let e = settings.check(&lab_rig(), 1e-4).unwrap_err();
    assert_eq!(e.0, crate::control::LoopKey::DelayS);
    assert!(e.1.contains("above 1 s"), "{}", e.1);
}
