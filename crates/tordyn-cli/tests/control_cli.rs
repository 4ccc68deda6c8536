//! End-to-end tests of `tordyn control`: control-file errors with line and column, the JSON
//! contract, `constant` against `simulate`, the dead-controller fault, the ring-inertia study.
//! Runs are kept short in rig time (0.2-0.3 s) so the suite stays fast.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn tordyn(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_tordyn"))
        .args(args)
        .output()
        .expect("run tordyn")
}

fn lab_rig() -> String {
    concat!(env!("CARGO_MANIFEST_DIR"), "/../../examples/lab-rig.toml").to_string()
}

fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Write `text` as a control file in `dir` and run `tordyn control` on the lab rig with it.
fn control(dir: &Path, text: &str, extra: &[&str]) -> Output {
    let file = dir.join("c.toml");
    std::fs::write(&file, text).unwrap();
    let out = dir.join("out");
    let mut args = vec![
        "control".to_string(),
        lab_rig(),
        "--control".into(),
        file.display().to_string(),
        "--out".into(),
        out.display().to_string(),
    ];
    args.extend(extra.iter().map(|s| s.to_string()));
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    tordyn(&args)
}

const BASE: &str = r#"[loop]
sampling_hz = 1000.0
sensors = ["torque-meter-II", "damper-1-speed", "damper-2-speed"]

[[sensor]]
name = "damper-1-speed"
kind = "speed"
station = "damper-1"

[[sensor]]
name = "damper-2-speed"
kind = "speed"
station = "damper-2"

[[strategy]]
name = "passive"
kind = "constant"
current_a = 0.0

[[strategy]]
name = "on-off"
kind = "on-off"
speed_sensors = ["damper-1-speed", "damper-2-speed"]

[[scenario]]
name = "res"
kind = "resonant"
frequency_hz = 54.4
duration_s = 0.2

[metrics]
sensors = ["torque-meter-I", "torque-meter-II"]
reference_sensor = "torque-meter-II"
threshold_nm = 2.0
"#;

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// `file:line:column` of the first `needle` in `text`, as the error must print it.
fn place(file: &Path, text: &str, needle: &str) -> String {
    let offset = text.find(needle).unwrap();
    let line = text[..offset].matches('\n').count() + 1;
    let column = offset - text[..offset].rfind('\n').map_or(0, |i| i + 1) + 1;
    format!("{}:{line}:{column}", file.display())
}

#[test]
fn control_file_errors_name_file_line_and_column() {
    let dir = scratch("control_errors");
    let file = dir.join("c.toml");
    let cases = [
        (
            BASE.replace("duration_s = 0.2", "duraton_s = 0.2"),
            "duraton_s",
            "duration_s",
        ),
        (
            BASE.replace("sampling_hz = 1000.0", "sampling_hz = \"1k\""),
            "\"1k\"",
            "invalid type",
        ),
        (
            BASE.replace("kind = \"on-off\"", "kind = \"skyhook\""),
            "\"skyhook\"",
            "lyapunov",
        ),
        // A key of another kind (on-off's speed sensors under lyapunov), at its value.
        (
            BASE.replace("kind = \"on-off\"", "kind = \"lyapunov\""),
            "[\"damper-1-speed\", \"damper-2-speed\"]",
            "is not a key of strategy kind `lyapunov`",
        ),
    ];
    for (text, needle, says) in cases {
        let out = control(&dir, &text, &[]);
        assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
        let err = stderr(&out);
        assert!(
            err.contains(&place(&file, &text, needle)),
            "{needle}: {err}"
        );
        assert!(err.contains(says), "{needle}: {err}");
    }
    assert!(!dir.join("out").exists(), "nothing written on bad input");
}

#[test]
fn json_has_the_contract_keys_and_files_are_written() {
    let dir = scratch("control_json");
    let out = control(&dir, BASE, &["--json"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let runs = v["runs"].as_array().unwrap();
    // 2 strategies x 1 scenario x 2 metrics sensors.
    assert_eq!(runs.len(), 4);
    for r in runs {
        for key in [
            "strategy",
            "scenario",
            "sensor",
            "peak_nm",
            "rms_nm",
            "coil_energy_j",
            "switches",
        ] {
            assert!(r.get(key).is_some(), "missing {key}: {r}");
        }
        assert!(r["peak_nm"].as_f64().unwrap() > 0.0);
        assert!(
            r["coil_energy_j"].as_f64().is_some(),
            "the lab rig gives R: {r}"
        );
    }
    let on_off = runs.iter().find(|r| r["strategy"] == "on-off").unwrap();
    assert!(on_off["switches"].as_u64().unwrap() > 0);
    assert!(on_off["coil_energy_j"].as_f64().unwrap() > 0.0);
    let out_dir = dir.join("out");
    for f in [
        "control_runs.csv",
        "control_runs.json",
        "comparison.svg",
        "run--res--on-off.csv",
        "run--res--on-off.json",
        "run--res--on-off.svg",
    ] {
        assert!(out_dir.join(f).is_file(), "{f}");
    }
    let csv = std::fs::read_to_string(out_dir.join("run--res--on-off.csv")).unwrap();
    let header = csv.lines().next().unwrap();
    for col in [
        "setpoint_MR-damper-1_a",
        "current_MR-damper-1_a",
        "MR-damper-1: observed slip, rad/s",
    ] {
        assert!(header.contains(col), "{header}");
    }
    let svg = std::fs::read_to_string(out_dir.join("comparison.svg")).unwrap();
    assert!(svg.contains("Peak / peak at 0 A"), "labelled axis");
}

/// `constant` at 0 A in the `resonant` scenario and `tordyn simulate` at 0 A take different
/// paths (the sampled loop with its coil model; the held-current integrator) to the same run:
/// the peak must agree bit for bit (the library's constant = open loop property).
#[test]
fn constant_zero_in_resonance_equals_simulate() {
    let dir = scratch("control_vs_simulate");
    let sim = dir.join("sim");
    let out = tordyn(&[
        "simulate",
        &lab_rig(),
        "--current",
        "0",
        "--duration",
        "0.2",
        "--out",
        sim.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(sim.join("simulate.json")).unwrap()).unwrap();
    let dt = json["dt_s"].as_f64().unwrap();
    let f = json["load_frequency_hz"].as_f64().unwrap();
    let csv = std::fs::read_to_string(sim.join("simulate.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = header.iter().position(|h| *h == "torque-meter-II").unwrap();
    let peak_sim = lines
        .map(|l| l.split(',').nth(col).unwrap().parse::<f64>().unwrap().abs())
        .fold(0.0f64, f64::max);
    let text = format!(
        "[loop]\nsampling_hz = {}\n\n[[strategy]]\nname = \"zero\"\nkind = \"constant\"\n\n\
         [[scenario]]\nname = \"res\"\nkind = \"resonant\"\nfrequency_hz = {f}\nduration_s = 0.2\ndt_s = {dt:e}\n\n\
         [metrics]\nsensors = [\"torque-meter-II\"]\nrecord_hz = {}\n",
        1.0 / dt,
        2.0 / dt
    );
    let out = control(&dir, &text, &["--json"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let peak = v["runs"][0]["peak_abs_nm"].as_f64().unwrap();
    assert_eq!(peak, peak_sim, "control {peak} vs simulate {peak_sim}");
    assert!(peak > 5.0, "a resonant run: {peak}");
}

/// A controller dead from t = 0 leaves the passive train (physics-notes §6): the on-off run's
/// metrics equal the passive run's exactly.
#[test]
fn a_dead_controller_gives_the_passive_metrics() {
    let dir = scratch("control_dead");
    let text = format!("{BASE}\n[[fault]]\ntime_s = 0.0\nkind = \"controller-stops\"\n");
    let out = control(&dir, &text, &["--json"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let runs = v["runs"].as_array().unwrap();
    for sensor in ["torque-meter-I", "torque-meter-II"] {
        let of = |s: &str| {
            runs.iter()
                .find(|r| r["strategy"] == s && r["sensor"] == sensor)
                .unwrap()
        };
        let (dead, passive) = (of("on-off"), of("passive"));
        for key in [
            "peak_nm",
            "rms_nm",
            "time_above_s",
            "max_slip_rad_s",
            "coil_energy_j",
            "switches",
        ] {
            assert_eq!(dead[key], passive[key], "{sensor} {key}");
        }
        assert_eq!(dead["switches"], 0);
    }
}

#[test]
fn ring_inertia_study_has_one_row_per_factor_and_strategy() {
    let dir = scratch("control_ring");
    let out = control(&dir, BASE, &["--ring-inertia", "0.5,1,2"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("out/ring_inertia.json")).unwrap())
            .unwrap();
    let rows = v["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 3 * 2, "{rows:?}");
    for f in [0.5, 1.0, 2.0] {
        for s in ["passive", "on-off"] {
            let r: Vec<_> = rows
                .iter()
                .filter(|r| r["ring_inertia_factor"].as_f64() == Some(f) && r["strategy"] == s)
                .collect();
            assert_eq!(r.len(), 1, "{f} {s}");
            assert!((r[0]["ring_inertia_kg_m2"].as_f64().unwrap() - 0.004 * f).abs() < 1e-15);
            if s == "passive" {
                assert_eq!(r[0]["reduction"].as_f64(), Some(0.0));
            }
        }
    }
    assert!(dir.join("out/ring_inertia.svg").is_file());
    assert!(dir.join("out/run--res--on-off--x2.csv").is_file());
}
