//! End-to-end tests of the `tordyn` binary: exit codes, outputs, and no partial output.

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

/// A fresh empty directory under the target dir (no temp-dir crate needed).
fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn check_summarizes_the_lab_rig() {
    let out = tordyn(&["check", &lab_rig()]);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("stations (10)"), "{text}");
    assert!(text.contains("torque-meter-I"), "{text}");
    assert!(text.contains("total inertia"), "{text}");
}

#[test]
fn modes_json_has_the_contract_keys() {
    let out = tordyn(&["modes", &lab_rig(), "--json", "--count", "4"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let modes = v["modes"].as_array().unwrap();
    assert_eq!(modes.len(), 4);
    for m in modes {
        for key in ["index", "frequency_hz", "rigid", "damping_ratio"] {
            assert!(m.get(key).is_some(), "missing {key}");
        }
    }
    assert_eq!(modes[0]["rigid"], true);
    assert!(modes[0]["damping_ratio"].is_null());
    let f1 = modes[1]["frequency_hz"].as_f64().unwrap();
    assert!((f1 - 54.4).abs() < 0.272, "{f1}");
    assert!(modes[1]["damping_ratio"].as_f64().unwrap() > 0.0);
}

#[test]
fn locked_rings_lower_the_first_frequency() {
    let out = tordyn(&[
        "modes",
        &lab_rig(),
        "--json",
        "--count",
        "3",
        "--rings",
        "locked",
    ]);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let f1 = v["modes"][1]["frequency_hz"].as_f64().unwrap();
    assert!((f1 - 49.0).abs() < 1.47, "{f1}");
    assert_eq!(v["rings"], "locked");
}

#[test]
fn modes_out_writes_csv_json_and_svg() {
    let dir = scratch("modes_out");
    let out = tordyn(&["modes", &lab_rig(), "--out", dir.to_str().unwrap()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for f in [
        "modes.csv",
        "mode_shapes.csv",
        "energies.csv",
        "modes.json",
        "modes.svg",
    ] {
        assert!(dir.join(f).is_file(), "{f} missing");
    }
    let csv = std::fs::read_to_string(dir.join("modes.csv")).unwrap();
    assert!(
        csv.starts_with("mode,frequency_hz,rigid,damping_ratio"),
        "{csv}"
    );
    assert_eq!(csv.lines().count(), 11);
    let svg = std::fs::read_to_string(dir.join("modes.svg")).unwrap();
    for label in [
        "Axial position along the train [m]",
        "Normalized twist angle",
        "mode 1: 54.4",
        "damper-1",
    ] {
        assert!(svg.contains(label), "SVG lacks `{label}`");
    }
    let leftovers: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().ends_with(".partial"))
        .collect();
    assert!(leftovers.is_empty());
}

#[test]
fn bad_model_exits_2_with_location_and_writes_nothing() {
    let dir = scratch("bad_model");
    let model = dir.join("bad.toml");
    let text = std::fs::read_to_string(lab_rig()).unwrap().replacen(
        "length_m = 0.205",
        "length_m = -0.205",
        1,
    );
    std::fs::write(&model, &text).unwrap();
    let out_dir = dir.join("out");
    let out = tordyn(&[
        "modes",
        model.to_str().unwrap(),
        "--out",
        out_dir.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8(out.stderr).unwrap();
    let line = text[..text.find("-0.205").unwrap()].matches('\n').count() + 1;
    assert!(
        err.contains(&format!(
            "bad.toml:{line}:12: shaft `shaft-2`: length_m must be positive, found -0.205"
        )),
        "{err}"
    );
    assert!(
        err.contains("allowed: 1e-6 <= length_m <= 10000 m"),
        "{err}"
    );
    assert!(!out_dir.exists(), "output directory must not be created");
    assert!(out.stdout.is_empty());
}

#[test]
fn missing_file_and_bad_arguments_exit_2() {
    let out = tordyn(&["check", "/nonexistent/model.toml"]);
    assert_eq!(out.status.code(), Some(2));
    let out = tordyn(&["modes", &lab_rig(), "--rings", "sticky"]);
    assert_eq!(out.status.code(), Some(2));
    let out = tordyn(&["modes", &lab_rig(), "--count", "0"]);
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn modes_hybrid_matches_fem_on_the_lab_rig() {
    let out = tordyn(&[
        "modes",
        &lab_rig(),
        "--json",
        "--count",
        "3",
        "--model",
        "hybrid",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["structural_model"], "hybrid");
    let f = v["modes"][2]["frequency_hz"].as_f64().unwrap();
    assert!((f - 112.7).abs() < 0.5635, "{f}");
}

#[test]
fn compare_writes_table_json_and_convergence_plot() {
    let dir = scratch("compare");
    let out = tordyn(&["compare", &lab_rig(), "--out", dir.to_str().unwrap()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("compare.json")).unwrap()).unwrap();
    for p in v["observed_order"].as_array().unwrap() {
        let p = p.as_f64().unwrap();
        assert!((1.9..=2.1).contains(&p), "order {p}");
    }
    let rel = v["modes"][1]["relative_difference"].as_f64().unwrap();
    assert!(rel > 0.0 && rel < 1e-6, "{rel}");
    let svg = std::fs::read_to_string(dir.join("compare.svg")).unwrap();
    assert!(svg.contains("Finite elements per shaft segment"));
}

#[test]
fn tune_writes_a_model_that_keeps_comments_and_meets_the_targets() {
    let dir = scratch("tune");
    let detuned = dir.join("detuned.toml");
    let text = std::fs::read_to_string(lab_rig()).unwrap().replacen(
        "stiffness_nm_per_rad = 1223.0",
        "stiffness_nm_per_rad = 1400.0",
        1,
    );
    std::fs::write(&detuned, &text).unwrap();
    let tuned = dir.join("tuned.toml");
    let out = tordyn(&[
        "tune",
        detuned.to_str().unwrap(),
        "--target",
        "54.4,112.7",
        "--write",
        tuned.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let written = std::fs::read_to_string(&tuned).unwrap();
    assert!(
        written.contains("# LORD RD-2087-01 as identified by Gorczyca & Rosol (2011)"),
        "comments must survive"
    );
    let out = tordyn(&[
        "modes",
        tuned.to_str().unwrap(),
        "--json",
        "--count",
        "3",
        "--model",
        "hybrid",
    ]);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for (i, want) in [(1, 54.4), (2, 112.7)] {
        let f = v["modes"][i]["frequency_hz"].as_f64().unwrap();
        assert!(((f - want) / want).abs() < 1e-4, "{f} vs {want}");
    }
    let out = tordyn(&["tune", &lab_rig(), "--target", "100,101"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("cannot reach the targets"));
}

#[test]
fn damper_writes_figs_4_and_5() {
    let dir = scratch("damper");
    let out = tordyn(&["damper", &lab_rig(), "--out", dir.to_str().unwrap()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let csv = std::fs::read_to_string(dir.join("damper_characteristic.csv")).unwrap();
    assert!(
        csv.lines()
            .any(|l| l.starts_with("RD-2087-01,1.000000,4.000000e-1,1.300000e0,false")),
        "table point at 1 A"
    );
    assert!(
        csv.lines()
            .any(|l| l.starts_with("RD-2087-01,1.500000,") && l.ends_with("true")),
        "1.5 A flagged as extrapolated"
    );
    let svg = std::fs::read_to_string(dir.join("damper_torque.svg")).unwrap();
    assert!(svg.contains("i = 1.5 A (extrapolated)") && svg.contains("Slip speed"));
}

#[test]
fn frf_writes_curves_and_surface() {
    let dir = scratch("frf");
    let out = tordyn(&[
        "frf",
        &lab_rig(),
        "--model",
        "hybrid",
        "--f",
        "40:60:0.5",
        "--d",
        "0:2:0.5",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let surface = std::fs::read_to_string(dir.join("frf_surface.csv")).unwrap();
    assert_eq!(surface.lines().count(), 1 + 41 * 5);
    let curves = std::fs::read_to_string(dir.join("frf_curves.csv")).unwrap();
    assert!(curves.starts_with("frequency_hz,amplitude_at_d_0.2,amplitude_at_d_0.25,amplitude_at_d_1.3,amplitude_at_d_2"), "{}", curves.lines().next().unwrap());
    assert!(std::fs::read_to_string(dir.join("frf_surface.svg"))
        .unwrap()
        .contains("Damper viscous coefficient d [N m s/rad]"));
    let bad = tordyn(&[
        "frf",
        &lab_rig(),
        "--f",
        "60:40:1",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert_eq!(bad.status.code(), Some(2));
}

#[test]
fn optimize_json_has_the_contract_keys_and_the_paper_range() {
    let dir = scratch("optimize");
    let out = tordyn(&[
        "optimize",
        &lab_rig(),
        "--json",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for key in [
        "optimal_damping_nms_per_rad",
        "min_max_frf",
        "peak_frequency_hz",
        "current_a",
        "passive_max_frf",
        "reduction",
    ] {
        assert!(v.get(key).is_some(), "missing {key}");
    }
    let d0 = v["optimal_damping_nms_per_rad"].as_f64().unwrap();
    // The paper's ranges (sec. 5), which the rig was built to meet; the values themselves are
    // checked against the library optimizer and worst case in tests/claims.rs.
    assert!((1.0..=1.5).contains(&d0), "{d0}");
    let i0 = v["current_a"].as_f64().unwrap();
    assert!((0.85..=1.1).contains(&i0), "{i0}");
    assert!(v["reduction"].as_f64().unwrap() > 2.0);
    assert!(dir.join("root_locus.svg").is_file() && dir.join("optimum.json").is_file());
    // A band whose optimum lies beyond any current gives current_a = null with a reason.
    let text = std::fs::read_to_string(lab_rig())
        .unwrap()
        .replacen("extrapolate = true", "extrapolate = false", 1)
        .replacen("[0.20, 0.25, 1.30]", "[0.20, 0.25, 0.30]", 1);
    let model = dir.join("weak.toml");
    std::fs::write(&model, text).unwrap();
    let out = tordyn(&["optimize", model.to_str().unwrap(), "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(v["current_a"].is_null());
    assert!(
        v["reason"].as_str().unwrap().contains("outside what"),
        "{}",
        v["reason"]
    );
}

#[test]
fn simulate_writes_histories_for_several_currents() {
    let dir = scratch("simulate");
    let out = tordyn(&[
        "simulate",
        &lab_rig(),
        "--current",
        "0,1",
        "--duration",
        "0.1",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("simulate.json")).unwrap()).unwrap();
    let runs = v["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 2);
    for r in runs {
        // Reason: the trapezoidal rule closes the discrete energy balance up to rounding and
        // the motor's extrapolated coupling: observed 1.0e-11 and 5.8e-11, so 1e-9.
        let residual = r["energy"]["relative_residual"].as_f64().unwrap();
        assert!(residual < 1e-9, "{residual}");
    }
    let csv = std::fs::read_to_string(dir.join("simulate.csv")).unwrap();
    assert!(csv.starts_with("current_a,time_s,torque-meter-I,torque-meter-II,mid-train,motor-speed,slip_MR-damper-1_rad_s"));
    assert!(std::fs::read_to_string(dir.join("simulate.svg"))
        .unwrap()
        .contains("Time [s]"));
    let bad = tordyn(&[
        "simulate",
        &lab_rig(),
        "--current",
        "3",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert_eq!(
        bad.status.code(),
        Some(2),
        "3 A exceeds the admissible max_current_a = 1.5 A and must be refused"
    );
}

#[test]
fn sweep_json_curves_and_no_resume_file_left() {
    let dir = scratch("sweep");
    let args = [
        "sweep",
        &lab_rig(),
        "--currents",
        "0,1",
        "--f",
        "50:52:1",
        "--json",
        "--out",
        dir.to_str().unwrap(),
    ];
    let out = tordyn(&args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let curves = v["curves"].as_array().unwrap();
    assert_eq!(curves.len(), 2 * 4);
    for c in curves {
        // Keys carry the sensor's own unit: a speed amplitude is never `amplitude_nm`.
        let unit = if c["sensor"] == "motor-speed" {
            "rad_s"
        } else {
            "nm"
        };
        for key in [
            "current_a",
            "sensor",
            "frequency_hz",
            &format!("amplitude_{unit}"),
            &format!("half_peak_to_peak_{unit}"),
        ] {
            assert!(c.get(key).is_some(), "missing {key} in {}", c["sensor"]);
        }
        if unit == "rad_s" {
            assert!(c.get("amplitude_nm").is_none());
        }
        assert_eq!(c["frequency_hz"].as_array().unwrap().len(), 3);
    }
    assert!(
        !dir.join("sweep.partial.jsonl").exists(),
        "the resume file is removed after a complete sweep"
    );
    // Resuming an interrupted sweep: tests/files.rs (real resume files, header checks).
}

#[test]
fn start_up_runs_the_motor_to_its_operating_point() {
    let dir = scratch("startup");
    let out = tordyn(&[
        "simulate",
        &lab_rig(),
        "--start-up",
        "--duration",
        "0.6",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("startup.json")).unwrap()).unwrap();
    let op = json["operating_point"]["speed_rpm"].as_f64().unwrap();
    let end = json["final_speed_rpm"].as_f64().unwrap();
    // The motor carries the brake's 10 N m at its nominal speed, and gets there.
    assert!((op - 1420.0).abs() < 2.0, "{op}");
    assert!((end - op).abs() < 0.5, "{end} vs {op}");
    // Direct on line: the starting transient overshoots the steady 10 N m in the train.
    let peak = json["sensors"][0]["peak_abs_nm"].as_f64().unwrap();
    assert!(peak > 20.0, "{peak}");
    let svg = std::fs::read_to_string(dir.join("startup.svg")).unwrap();
    assert!(svg.contains("Speed [rpm]") && svg.contains("Current [A]"));
}

#[test]
fn machines_requested_without_a_motor_is_an_input_error() {
    let dir = scratch("no-machines");
    let model = dir.join("ideal.toml");
    // The ideal variant of the rig: a constant-torque motor, its machine tables dropped.
    let original = std::fs::read_to_string(lab_rig()).unwrap();
    let start = original.find("[motor.machine]").unwrap();
    let end = original.find("# The programmable brake").unwrap();
    let ideal = format!("{}{}", &original[..start], &original[end..]).replace(
        "kind = \"asynchronous\"",
        "kind = \"constant-torque\"\ntorque_nm = 10.0",
    );
    std::fs::write(&model, ideal).unwrap();
    let out = tordyn(&[
        "simulate",
        model.to_str().unwrap(),
        "--drive",
        "machines",
        "--out",
        dir.join("out").to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("asynchronous"), "{err}");
    assert!(!dir.join("out").exists());
}

#[test]
fn study_writes_a_self_contained_report_with_every_figure() {
    let dir = scratch("study");
    // A short study: the paper's steps on a coarse grid around the first resonance.
    let settings = dir.join("study.toml");
    std::fs::write(
        &settings,
        "band_hz = [40.0, 60.0]\nfrequency_step_hz = 5.0\ncurrents_a = [0.0, 1.0]\n",
    )
    .unwrap();
    let out = dir.join("report");
    let run = tordyn(&[
        "study",
        &lab_rig(),
        "--study",
        settings.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let html = std::fs::read_to_string(out.join("index.html")).unwrap();
    // Self-contained: figures inline, nothing fetched (the SVG namespace URI is not a fetch).
    for fetch in ["src=", "href=\"http", "url(http", "@import"] {
        assert!(!html.contains(fetch), "{fetch}");
    }
    assert!(
        html.matches("<svg class=\"figure\"").count() >= 10,
        "figures missing"
    );
    for needle in [
        "Key numbers",
        "optimal damping d0",
        "Amplitude characteristics",
        "Operating point",
    ] {
        assert!(html.contains(needle), "{needle}");
    }
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(stdout.contains("index.html"), "{stdout}");
    // A bad study file is an input error, with nothing written.
    std::fs::write(&settings, "band_hz = [60.0, 40.0]\n").unwrap();
    let bad = dir.join("bad");
    let run = tordyn(&[
        "study",
        &lab_rig(),
        "--study",
        settings.to_str().unwrap(),
        "--out",
        bad.to_str().unwrap(),
    ]);
    assert_eq!(run.status.code(), Some(2));
    assert!(!bad.exists());
    std::fs::write(&settings, "band = [40.0, 60.0]\n").unwrap();
    let run = tordyn(&[
        "study",
        &lab_rig(),
        "--study",
        settings.to_str().unwrap(),
        "--out",
        bad.to_str().unwrap(),
    ]);
    assert_eq!(run.status.code(), Some(2));
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(
        err.contains("study.toml:1:1: unknown field `band`") && err.contains("`band_hz`"),
        "{err}"
    );
    // A study that fails in a later step (no dampers to optimize) leaves nothing behind.
    let rig = std::fs::read_to_string(lab_rig()).unwrap();
    let (a, b) = (
        rig.find("[[damper]]").unwrap(),
        rig.find("# ---- motors").unwrap(),
    );
    let model = dir.join("no-dampers.toml");
    std::fs::write(&model, format!("{}{}", &rig[..a], &rig[b..])).unwrap();
    std::fs::write(
        &settings,
        "band_hz = [40.0, 60.0]\nfrequency_step_hz = 5.0\n",
    )
    .unwrap();
    let run = tordyn(&[
        "study",
        model.to_str().unwrap(),
        "--study",
        settings.to_str().unwrap(),
        "--out",
        bad.to_str().unwrap(),
    ]);
    assert_eq!(
        run.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    assert!(!bad.exists());
    assert!(!dir.join(".bad.study-partial").exists());
}

#[test]
fn optimize_with_the_motor_in_the_loop() {
    let run = |extra: &[&str]| {
        let model = lab_rig();
        let mut a = vec!["optimize", model.as_str(), "--json"];
        a.extend_from_slice(extra);
        let out = tordyn(&a);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        serde_json::from_slice::<serde_json::Value>(&out.stdout).unwrap()
    };
    let ideal = run(&[]);
    let motors = run(&["--motors"]);
    assert_eq!(motors["motors"], true);
    // The motor's damping lowers the passive peak; the optimum moves little.
    let (p0, p1) = (
        ideal["passive_max_frf"].as_f64().unwrap(),
        motors["passive_max_frf"].as_f64().unwrap(),
    );
    assert!(p1 < 0.7 * p0, "{p1} vs {p0}");
    let (d0, d1) = (
        ideal["optimal_damping_nms_per_rad"].as_f64().unwrap(),
        motors["optimal_damping_nms_per_rad"].as_f64().unwrap(),
    );
    // Reason: observed 0.7 % (1.404 vs 1.394 N m s/rad); 2 % keeps "moves little" a claim
    // that fails if the motor's impedance entered the optimum wrongly.
    assert!((d1 - d0).abs() < 0.02 * d0, "{d1} vs {d0}");
}

/// Issue 33 item 4: frf, damper and simulate (plain and start-up) take `--json` as the other
/// commands do: the JSON file's contents on standard output, `--out` optional (nothing
/// written without it), and with `--out` the same JSON in the file.
#[test]
fn frf_damper_and_simulate_print_their_json() {
    let rig = lab_rig();
    let cases: [(&str, Vec<&str>, &str, &str); 4] = [
        ("frf", vec!["frf", &rig], "frf.json", "curves"),
        (
            "damper",
            vec!["damper", &rig],
            "damper.json",
            "characteristics",
        ),
        (
            "simulate",
            vec!["simulate", &rig, "--current", "0.5", "--duration", "0.05"],
            "simulate.json",
            "runs",
        ),
        (
            "start-up",
            vec![
                "simulate",
                &rig,
                "--current",
                "0.5",
                "--duration",
                "0.1",
                "--start-up",
            ],
            "startup.json",
            "final_speed_rpm",
        ),
    ];
    for (name, args, file, key) in cases {
        let dir = scratch(&format!("json-{name}"));
        let mut only = args.clone();
        only.push("--json");
        let o = Command::new(env!("CARGO_BIN_EXE_tordyn"))
            .args(&only)
            .current_dir(&dir)
            .output()
            .unwrap();
        assert!(
            o.status.success(),
            "{name}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        let printed: serde_json::Value = serde_json::from_slice(&o.stdout)
            .unwrap_or_else(|e| panic!("{name}: stdout is not JSON: {e}"));
        assert!(printed.get(key).is_some(), "{name}: no `{key}`");
        assert_eq!(
            std::fs::read_dir(&dir).unwrap().count(),
            0,
            "{name} wrote files"
        );
        // With --out too: the file holds what was printed.
        let out = dir.join("out");
        let mut both = only.clone();
        let out_s = out.display().to_string();
        both.extend(["--out", &out_s]);
        let o = tordyn(&both);
        assert!(o.status.success(), "{name}");
        let written: serde_json::Value =
            serde_json::from_slice(&std::fs::read(out.join(file)).unwrap()).unwrap();
        let again: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        assert_eq!(written, again, "{name}");
    }
    // export: the state space's JSON on standard output, no file.
    let dir = scratch("json-export");
    let o = Command::new(env!("CARGO_BIN_EXE_tordyn"))
        .args(["export", &rig, "--state-space", "--json"])
        .current_dir(&dir)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let ss: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(
        ss["A"].is_array() && ss["states"].is_array(),
        "export --json"
    );
    assert_eq!(
        std::fs::read_dir(&dir).unwrap().count(),
        0,
        "export wrote files"
    );
}

/// Issue 33 item 4: `check` lists every motor (a constant-torque one too) and every load.
#[test]
fn check_lists_loads_and_a_constant_torque_motor() {
    let compressor = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../examples/compressor-train.toml"
    );
    let text = String::from_utf8(tordyn(&["check", compressor]).stdout).unwrap();
    assert!(
        text.contains("constant torque 0 N m (an ideal torque source), nominal torque 16000 N m"),
        "{text}"
    );
    assert!(
        text.contains("load: 0 N m + 800 N m sin(2 pi 40 Hz t)"),
        "{text}"
    );
    let text = String::from_utf8(tordyn(&["check", &lab_rig()]).stdout).unwrap();
    assert!(
        text.contains(
            "load: -10 N m + 2.5 N m sin(2 pi 54.4 Hz t) (from a field-oriented load machine)"
        ),
        "{text}"
    );
}

/// Issue 33 item 4: the tutorial runs from any directory: `init --example NAME` writes each
/// shipped train byte for byte, `check` accepts it there, and an existing file is refused.
#[test]
fn init_writes_every_shipped_example() {
    let dir = scratch("init-examples");
    let names = [
        "lab-rig",
        "pump-train",
        "ieee-first-benchmark",
        "ship-propulsion",
        "compressor-train",
        "genset-rubber-coupling",
        "drill-string",
        "steel-line-shaft",
        "micro-torsion-rig",
        "den-hartog",
    ];
    for name in names {
        let file = dir.join(format!("{name}.toml"));
        let f = file.to_str().unwrap();
        let o = tordyn(&["init", "--example", name, f]);
        assert!(
            o.status.success(),
            "{name}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        let shipped = std::fs::read(format!(
            "{}/../../examples/{name}.toml",
            env!("CARGO_MANIFEST_DIR")
        ))
        .unwrap();
        assert!(std::fs::read(&file).unwrap() == shipped, "{name}");
        assert!(tordyn(&["check", f]).status.success(), "{name}");
        let again = tordyn(&["init", "--example", name, f]);
        assert_eq!(again.status.code(), Some(2), "{name}");
    }
}

/// Issue 33 item 4: `study --json` prints study.json (and nothing else) on standard output; the
/// steps' progress goes to standard error.
#[test]
fn study_json_is_study_json_on_stdout() {
    let dir = scratch("study-json");
    let settings = dir.join("study.toml");
    std::fs::write(
        &settings,
        "band_hz = [50.0, 80.0]\nfrequency_step_hz = 10.0\ncurrents_a = [0.0, 1.0]\n",
    )
    .unwrap();
    let out = dir.join("report");
    let three = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../examples/three-disk.toml"
    );
    let run = tordyn(&[
        "study",
        three,
        "--study",
        settings.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]);
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "{err}");
    let printed: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
    let written: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("study.json")).unwrap()).unwrap();
    assert_eq!(printed, written);
    assert!(err.contains("== [1/"), "the progress is on stderr: {err}");
}
