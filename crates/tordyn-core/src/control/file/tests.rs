use super::*;
use crate::control::scenario::ScenarioKind;

const MINIMAL: &str = r#"[loop]
sampling_hz = 2000.0
sensors = ["torque-meter-II", "speed-1"]

[[sensor]]
name = "speed-1"
kind = "speed"
station = "damper-1"

[[strategy]]
name = "passive"
kind = "constant"
current_a = 0.0

[[strategy]]
name = "skyhook"
kind = "on-off"
speed_sensors = ["speed-1"]

[[scenario]]
name = "res"
kind = "resonant"
duration_s = 0.3

[[fault]]
time_s = 0.1
kind = "sensor-dropout"
target = "speed-1"

[metrics]
threshold_nm = 2.0
"#;

fn error(source: &str) -> ModelError {
    parse_control(source, "c.toml").expect_err("must be refused")
}

/// The 1-based line and column of the first occurrence of `needle` in `source`.
fn place_of(source: &str, needle: &str) -> (usize, usize) {
    let offset = source.find(needle).expect("needle in source");
    crate::model::error::line_column(source, offset)
}

#[test]
fn a_complete_file_parses_with_its_defaults() {
    let c = parse_control(MINIMAL, "c.toml").unwrap();
    assert_eq!(c.loop_settings.sampling_hz, 2000.0);
    assert_eq!(c.loop_settings.delay_s, 0.0);
    assert_eq!(c.strategies.len(), 2);
    let (line, column) = place_of(MINIMAL, "\"skyhook\"");
    assert_eq!(c.strategies[1].place, Place { line, column });
    assert_eq!(c.scenarios[0].scenario.duration_s, 0.3);
    assert_eq!(
        c.scenarios[0].scenario.kind,
        ScenarioKind::Resonant {
            frequency_hz: None,
            amplitude_nm: None
        }
    );
    assert_eq!(c.loop_settings.faults.len(), 1);
    assert_eq!(c.metrics.threshold_nm, Some(2.0));
    assert_eq!(c.metrics.record_hz, 10_000.0);
}

#[test]
fn a_wrong_key_names_its_line_column_and_the_allowed_keys() {
    let source = MINIMAL.replace("duration_s = 0.3", "duraton_s = 0.3");
    let e = error(&source);
    assert_eq!(e.kind, Kind::UnknownKey);
    assert_eq!((e.line, e.column), place_of(&source, "duraton_s"));
    assert!(
        e.allowed.as_deref().unwrap_or("").contains("duration_s"),
        "{e}"
    );
}

#[test]
fn a_wrong_type_names_its_line_and_column() {
    let source = MINIMAL.replace("sampling_hz = 2000.0", "sampling_hz = \"fast\"");
    let e = error(&source);
    assert_eq!(e.kind, Kind::WrongType);
    assert_eq!((e.line, e.column), place_of(&source, "\"fast\""));
}

#[test]
fn an_unknown_strategy_kind_lists_the_kinds() {
    let source = MINIMAL.replace("kind = \"on-off\"", "kind = \"sky-hook\"");
    let e = error(&source);
    assert_eq!((e.line, e.column), place_of(&source, "\"sky-hook\""));
    let allowed = e.allowed.clone().unwrap_or_default();
    for k in [
        "constant",
        "on-off",
        "scheduled",
        "clipped-optimal",
        "lyapunov",
    ] {
        assert!(allowed.contains(k), "{e}");
    }
}

#[test]
fn a_key_no_kind_has_is_refused_with_the_kinds_keys() {
    let source = MINIMAL.replace(
        "kind = \"on-off\"\nspeed_sensors = [\"speed-1\"]",
        "kind = \"lyapunov\"\nenergy_weight = 3.0",
    );
    let e = error(&source);
    assert_eq!((e.line, e.column), place_of(&source, "energy_weight"));
    assert!(e.message.contains("`energy_weight`"), "{e}");
    assert!(
        e.allowed.as_deref().unwrap_or("").contains("`modes`"),
        "{e}"
    );
}

#[test]
fn a_key_of_another_kind_is_refused_by_name() {
    let source = MINIMAL.replace("current_a = 0.0", "high_pass_corner_hz = 3.0");
    let e = error(&source);
    assert_eq!(e.kind, Kind::UnknownKey);
    assert!(e.message.contains("`high_pass_corner_hz`"), "{e}");
    assert_eq!(e.allowed.as_deref(), Some("`current_a`"));
    assert_eq!((e.line, e.column), place_of(&source, "3.0"));
}

#[test]
fn a_fault_on_a_sensor_outside_the_loop_is_refused() {
    let source = MINIMAL.replace("target = \"speed-1\"", "target = \"mid-train\"");
    let e = error(&source);
    assert_eq!(e.kind, Kind::UnknownReference);
    assert_eq!((e.line, e.column), place_of(&source, "\"mid-train\""));
}

#[test]
fn a_scenario_time_outside_the_run_is_refused() {
    let source = MINIMAL.replace(
        "kind = \"resonant\"\nduration_s = 0.3",
        "kind = \"load-step\"\nduration_s = 0.3\ntime_s = 0.5",
    );
    let e = error(&source);
    assert_eq!(e.kind, Kind::OutOfRange);
    assert_eq!((e.line, e.column), place_of(&source, "0.5"));
}

/// A loop delay is a whole number of default steps too: 0.3 ms at 1 kHz on a 150 Hz band
/// takes 50 steps per sample (45 without the delay), 0.33 ms 100; the step stays within its
/// bound.
#[test]
fn the_default_step_divides_the_delay_too() {
    use crate::control::scenario::{default_dt_s, max_dt_s};
    assert!((1e-3 / default_dt_s(1000.0, 0.0, 150.0) - 45.0).abs() < 1e-9);
    for (delay, per_sample) in [(3e-4, 50.0), (3.3e-4, 100.0), (1e-3, 45.0), (2.5e-4, 48.0)] {
        let dt = default_dt_s(1000.0, delay, 150.0);
        assert!(dt <= max_dt_s(150.0) * (1.0 + 1e-12));
        let (n, m) = (1e-3 / dt, delay / dt);
        assert!(
            (n - per_sample).abs() < 1e-9,
            "{delay}: {n} steps per sample"
        );
        assert!(
            (m - m.round()).abs() < 1e-9 * m,
            "{delay}: {m} steps of delay"
        );
    }
    // No step within ten times the fewest divides it: the fewest (the loop's check refuses).
    let dt = default_dt_s(1000.0, 3.3333e-4, 150.0);
    assert!((1e-3 / dt - 45.0).abs() < 1e-9);
}

#[test]
fn the_default_step_divides_the_sampling_period() {
    use crate::control::scenario::{default_dt_s, max_dt_s, DEFAULT_MAX_DT_S};
    // The lab rig's 150 Hz band gives its step of old.
    assert!((max_dt_s(150.0) - DEFAULT_MAX_DT_S).abs() <= 1e-12 * DEFAULT_MAX_DT_S);
    for top in [1.5, 150.0, 4000.0] {
        for f in [1000.0, 2000.0, 5000.0, 13_926.4, 20_000.0, 40_000.0, 333.0] {
            let dt = default_dt_s(f, 0.0, top);
            let n = 1.0 / (f * dt);
            // Reason: n is a whole number computed in floating point, to a few ulps.
            assert!((n - n.round()).abs() < 1e-9, "{f} Hz: {n}");
            assert!(dt <= max_dt_s(top) * (1.0 + 1e-12));
            // The fewest such steps: one fewer would be longer than the bound.
            assert!(
                n < 1.5 || 1.0 / (f * (n - 1.0)) > max_dt_s(top),
                "{f} Hz, {top} Hz"
            );
        }
    }
}

#[test]
fn the_serve_section_is_read_and_its_errors_name_line_and_column() {
    let c = parse_control(MINIMAL, "c.toml").unwrap();
    assert_eq!(c.serve.safe_current_a, 0.0);
    assert_eq!(c.serve.silent_periods, DEFAULT_SILENT_PERIODS);
    assert_eq!(c.serve.ranges, vec![(f64::NEG_INFINITY, f64::INFINITY); 2]);
    let with = format!(
        "{MINIMAL}\n[serve]\nsafe_current_a = 0.5\nsilent_periods = 4\n\n[[serve.range]]\nsensor = \"speed-1\"\nmin = -10.0\nmax = 200.0\n"
    );
    let c = parse_control(&with, "c.toml").unwrap();
    assert_eq!((c.serve.safe_current_a, c.serve.silent_periods), (0.5, 4));
    assert!(!c.serve.open_loop_optimum);
    // The name of the open-loop optimum instead of a number: computed by the server.
    let named = with.replace(
        "safe_current_a = 0.5",
        "safe_current_a = \"open-loop-optimum\"",
    );
    let c = parse_control(&named, "c.toml").unwrap();
    assert!(c.serve.open_loop_optimum);
    assert_eq!(c.serve.safe_current_a, 0.0);
    assert!(c.serve.safe_current_at.is_some());
    let e = error(&with.replace("safe_current_a = 0.5", "safe_current_a = \"half\""));
    assert!(e.to_string().contains("open-loop-optimum"), "{e}");
    // A wrong type says what is allowed, at the value.
    let source = with.replace("safe_current_a = 0.5", "safe_current_a = true");
    let e = error(&source);
    assert!(
        e.to_string().contains("a number >= 0") && e.to_string().contains("open-loop-optimum"),
        "{e}"
    );
    assert_eq!(
        (e.line, e.column),
        (
            place_of(&source, "safe_current_a = true").0,
            place_of(&source, "safe_current_a = true").1 + "safe_current_a = ".len()
        ),
        "{e}"
    );
    assert_eq!(c.serve.ranges[1], (-10.0, 200.0));
    for (bad, needle, kind) in [
        ("silent_periods = 4", "silent_periods = 0", Kind::OutOfRange),
        (
            "safe_current_a = 0.5",
            "safe_current_a = -1.0",
            Kind::OutOfRange,
        ),
        (
            "sensor = \"speed-1\"",
            "sensor = \"speed-9\"",
            Kind::UnknownReference,
        ),
        ("max = 200.0", "max = -20.0", Kind::OutOfRange),
        ("silent_periods = 4", "silent_period = 4", Kind::UnknownKey),
        (
            "safe_current_a = 0.5",
            "safe_current_a = \"open-loop-optimal\"",
            Kind::OutOfRange,
        ),
    ] {
        let source = with.replace(bad, needle);
        let e = error(&source);
        assert_eq!(e.kind, kind, "{needle}: {e}");
        // At the key for an unknown key, else at the value.
        let (line, column) = place_of(&source, needle);
        let value = if kind == Kind::UnknownKey {
            0
        } else {
            needle.find(" = ").unwrap() + 3
        };
        assert_eq!((e.line, e.column), (line, column + value), "{needle}: {e}");
    }
}
