//! Control files validated like model files, and work bounded before it starts (defects G01-G09
//! of `../shared/defects`, fixtures in `tests/defects/G0x`): every bad value is refused once,
//! before any run, with `file:line:column`, what is wrong and what is allowed, exit 2 and
//! nothing written.

mod common;

use common::{defect, scratch, stderr, stdout, tordyn};
use std::path::Path;

fn lab_rig() -> String {
    concat!(env!("CARGO_MANIFEST_DIR"), "/../../examples/lab-rig.toml").to_string()
}

/// `tordyn control` of the lab rig with `control` into a fresh `out` under `name`.
fn control(
    name: &str,
    control: &str,
    extra: &[&str],
) -> (std::process::Output, std::path::PathBuf) {
    let out = scratch(name).join("out");
    let mut args = vec![
        "control".to_string(),
        lab_rig(),
        "--control".into(),
        control.to_string(),
        "--out".into(),
        out.display().to_string(),
    ];
    args.extend(extra.iter().map(|s| s.to_string()));
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    (tordyn(&args), out)
}

/// Exit 2, exactly one error line, which starts with `error: FILE:LINE:COLUMN: ` and contains
/// every needle; nothing written to `out`.
fn refused_once_at(o: &std::process::Output, out: &Path, file: &str, at: &str, needles: &[&str]) {
    let err = stderr(o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    let lines: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "one error, once: {err}");
    let prefix = format!("error: {file}:{at}: ");
    assert!(lines[0].starts_with(&prefix), "{prefix} in {err}");
    for n in needles {
        assert!(err.contains(n), "`{n}` in {err}");
    }
    assert!(!out.exists(), "nothing written: {}", out.display());
}

#[test]
fn g01_a_huge_delay_is_refused_where_it_is_written() {
    let file = defect("G01", "delay.control.toml");
    let (o, out) = control("g01", &file, &[]);
    refused_once_at(
        &o,
        &out,
        &file,
        "4:11",
        &[
            "delay_s = 1e6",
            "0 <= delay_s <= 1 s and below every scenario's duration_s",
        ],
    );
}

#[test]
fn g03_a_subnormal_quantization_step_is_refused_where_it_is_written() {
    let file = defect("G03", "quant.control.toml");
    let (o, out) = control("g03", &file, &[]);
    refused_once_at(
        &o,
        &out,
        &file,
        "7:21",
        &[
            "quantization_step = 4.94066e-324",
            "1e-12 <= quantization_step <= 1e9",
        ],
    );
}

#[test]
fn g08_errors_that_need_the_model_are_reported_once_at_their_key_before_any_run() {
    let cases = [
        ("loop-sensor", "11:67", "sensor `no-such-sensor`"),
        ("dt", "129:8", "not a whole number of integration steps"),
        // G08's 0.0011 s is now a whole number of default steps (the step is chosen to
        // divide the delay, below); one no step within bounds divides is still refused.
        ("delay", "12:11", "the delay 0.00110101 s"),
        (
            "initial-current",
            "16:21",
            "initial coil current 2 A outside [0, 1.5] A",
        ),
        ("fault-damper", "161:10", "damper `no-such-damper`"),
        ("metrics-sensor", "169:49", "sensor `no-such-sensor`"),
        ("latin1", "40:13", "byte 0xe9 is not valid UTF-8"),
    ];
    for (name, at, needle) in cases {
        let mut file = defect("G08", &format!("{name}.control.toml"));
        if name == "delay" {
            let text = std::fs::read_to_string(&file).unwrap();
            let copy = scratch("g08-delay-text").join("delay.control.toml");
            std::fs::write(
                &copy,
                text.replace("delay_s = 0.0011 ", "delay_s = 0.00110101 "),
            )
            .unwrap();
            file = copy.display().to_string();
        }
        let (o, out) = control(&format!("g08-{name}"), &file, &[]);
        refused_once_at(&o, &out, &file, at, &[needle]);
    }
    // The reproducer's own delay passes the check (every key validated, nothing run).
    let file = defect("G08", "delay.control.toml");
    let (o, _) = control("g08-delay-ok", &file, &["--check-only"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
}

#[test]
fn g05_scheduled_writes_no_nan_while_unlocked() {
    let file = defect("G05", "sched.control.toml");
    let (o, out) = control("g05", &file, &[]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let csv = std::fs::read_to_string(out.join("run--resonant--scheduled.csv")).unwrap();
    assert!(!csv.contains("NaN"), "no NaN in the history");
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let f = header
        .iter()
        .position(|h| *h == "estimated_frequency_hz")
        .unwrap();
    let locked = header.iter().position(|h| *h == "locked").unwrap();
    let mut rows = 0;
    for line in csv.lines().skip(1) {
        let v: Vec<&str> = line.split(',').collect();
        // Unlocked from the start in this short run: no frequency yet, an empty field.
        if v[locked] == "0.0" || v[locked] == "0" {
            assert_eq!(v[f], "", "{line}");
            rows += 1;
        }
    }
    assert!(rows > 0, "the run has unlocked samples");
}

#[test]
fn g09b_a_record_rate_below_two_samples_per_run_is_refused_with_the_numbers() {
    let file = defect("G09", "record16.control.toml");
    let (o, out) = control("g09b", &file, &[]);
    refused_once_at(
        &o,
        &out,
        &file,
        "21:13",
        &[
            "record_hz = 16 Hz records 1 sample(s)",
            "record_hz >= 20 Hz here",
        ],
    );
}

#[test]
fn g09c_a_long_strategy_name_is_refused_where_it_is_written() {
    let file = defect("G09", "longname.control.toml");
    let (o, out) = control("g09c", &file, &[]);
    refused_once_at(
        &o,
        &out,
        &file,
        "6:8",
        &[
            "strategy name of 300 characters is too long",
            "at most 64 characters",
        ],
    );
}

#[test]
fn g09d_the_reference_sensor_reported_is_the_one_used() {
    let (o, _) = control("g09d", &defect("G09", "sched.control.toml"), &["--json"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(v["reference_sensor"], "torque-meter-I");
}

#[test]
fn g09e_a_scenario_too_short_for_its_steps_is_refused() {
    let file = defect("G09", "tiny-duration.control.toml");
    let (o, out) = control("g09e", &file, &[]);
    refused_once_at(
        &o,
        &out,
        &file,
        "13:14",
        &["duration_s = 1e-30", "1e-6 <= duration_s <= 100000 s"],
    );
    // Within the key's range but only a few integration steps and less than a sampling period.
    let dir = scratch("g09e-steps");
    let text = std::fs::read_to_string(&file)
        .unwrap()
        .replace("duration_s = 1e-30", "duration_s = 1e-5");
    let short = dir.join("short.control.toml");
    std::fs::write(&short, text).unwrap();
    let short = short.display().to_string();
    let (o, out) = control("g09e-run", &short, &[]);
    refused_once_at(
        &o,
        &out,
        &short,
        "11:8",
        &[
            "duration_s = 1e-5 s is",
            "at least 10 steps and 2 sampling periods",
        ],
    );
}

#[test]
fn g09f_a_huge_impulse_is_refused_as_the_model_files_torques_are() {
    let file = defect("G09", "huge-impulse.control.toml");
    let (o, out) = control("g09f", &file, &[]);
    refused_once_at(
        &o,
        &out,
        &file,
        "13:16",
        &["amplitude_nm = 1e308", "-1e9 <= amplitude_nm <= 1e9 N m"],
    );
}

#[test]
fn g09g_a_long_model_name_is_refused_at_its_place() {
    let dir = scratch("g09g");
    let model = std::fs::read_to_string(lab_rig()).unwrap().replacen(
        "name = \"brake\"\nstation = \"brake\"",
        &format!("name = \"{}\"\nstation = \"brake\"", "x".repeat(65)),
        1,
    );
    let path = dir.join("long-name.toml");
    std::fs::write(&path, &model).unwrap();
    let path = path.display().to_string();
    let o = tordyn(&["check", &path]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    let line = model[..model.find(&"x".repeat(65)).unwrap()]
        .lines()
        .count();
    assert!(
        err.contains(&format!(
            "{path}:{line}:8: load name of 65 characters is too long"
        )),
        "{err}"
    );
    assert!(err.contains("at most 64 characters"), "{err}");
}

#[test]
fn g09a_an_unloaded_train_reports_its_residual_against_its_stored_energy() {
    let out = scratch("g09a").join("out");
    let o = tordyn(&[
        "simulate",
        &lab_rig(),
        "--duration",
        "0.2",
        "--amplitude",
        "0",
        "--current",
        "0",
        "--out",
        &out.display().to_string(),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("simulate.json")).unwrap()).unwrap();
    let r = json["runs"][0]["energy"]["relative_residual"]
        .as_f64()
        .unwrap();
    // Rounding of the ~1e2 J the turning train stores, not 27 % of the exchanged noise.
    assert!(r < 1e-12, "relative residual {r}");
}

#[test]
fn g02_a_dense_state_space_beyond_its_bound_is_refused_before_it_is_built() {
    let out = scratch("g02").join("fine.json");
    let o = tordyn(&[
        "export",
        &defect("G02", "fine-mesh.toml"),
        "--state-space",
        "--format",
        "json",
        "--out",
        &out.display().to_string(),
    ]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    for n in [
        "would be 3390, above the limit of 2000",
        "--model modal --modes N",
    ] {
        assert!(err.contains(n), "`{n}` in {err}");
    }
    assert!(!out.exists());
}

#[test]
fn g04_a_runaway_simulation_is_refused_before_it_starts() {
    let out = scratch("g04").join("out");
    let started = std::time::Instant::now();
    let o = tordyn(&[
        "simulate",
        &defect("G04", "highfreq.toml"),
        "--duration",
        "0.2",
        "--out",
        &out.display().to_string(),
    ]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("the work of 4 runs of 2.78528e6 steps x 94 degrees of freedom"),
        "{err}"
    );
    assert!(err.contains("shorten --duration"), "{err}");
    assert!(started.elapsed().as_secs() < 30, "refused before the runs");
    assert!(!out.exists());
}

/// The work of `control` is bounded before the first run (issue 28): a minute of the
/// 200-element line shaft on its finite elements is 7.5e8 step-degrees of freedom (the steps
/// alone, 1.9e6, are within their limit), refused with the numbers and the remedies, nothing
/// written.
#[test]
fn control_work_is_bounded_by_steps_times_degrees_of_freedom() {
    let model = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../examples/line-shaft-200.toml"
    );
    let dir = scratch("control-work");
    let file = dir.join("long.control.toml");
    std::fs::write(
        &file,
        "[loop]\nsampling_hz = 1000.0\nsensors = [\"mid-segment-torque\"]\n\n\
         [[strategy]]\nname = \"hold\"\nkind = \"constant\"\ncurrent_a = 0.5\n\n\
         [[scenario]]\nname = \"long\"\nkind = \"resonant\"\nduration_s = 60.0\ndrive = \"ideal\"\n",
    )
    .unwrap();
    let out = dir.join("out");
    let o = tordyn(&[
        "control",
        model,
        "--control",
        file.to_str().unwrap(),
        "--model",
        "fem",
        "--out",
        out.to_str().unwrap(),
    ]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains(
            "the work of all 2 runs (time steps x structural degrees of freedom) would be"
        ) && err.contains("above the limit of 3e8")
            && err.contains("`--model modal`"),
        "{err}"
    );
    assert!(!out.exists(), "nothing written");
}
