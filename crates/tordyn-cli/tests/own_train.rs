//! Issue "Your own train (2)": a start-up that does not start is called a stall, and the study
//! checks its control file before its first step.

mod common;
use common::{scratch, stderr, stdout, tordyn};

fn example(name: &str) -> String {
    format!("{}/../../examples/{name}", env!("CARGO_MANIFEST_DIR"))
}

/// The pump train with its motor's rotor resistance at the running value (0.22 Ohm): starting
/// torque 4914 N m against the pump's 6360 N m (the T-circuit at slip 1, as `check` computes it).
/// The start-up says so plainly, in the console, startup.json and the study's report, instead
/// of "95 % at -" and "passes the resonances".
#[test]
fn a_motor_that_cannot_start_is_reported_as_a_stall() {
    let dir = scratch("own-train-stall");
    let text = std::fs::read_to_string(example("pump-train.toml"))
        .unwrap()
        .replace("rotor_resistance_ohm = 0.5", "rotor_resistance_ohm = 0.22");
    let model = dir.join("weak-pump.toml");
    std::fs::write(&model, text).unwrap();
    let m = model.to_str().unwrap();
    let out = dir.join("startup");
    let run = tordyn(&["simulate", m, "--start-up", "--out", out.to_str().unwrap()]);
    assert!(run.status.success(), "{}", stderr(&run));
    let text = stdout(&run);
    assert!(text.contains("the motor does not start"), "{text}");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("startup.json")).unwrap()).unwrap();
    assert_eq!(v["starts"], false);
    let c = &v["start_capability"];
    let (starting, load) = (
        c["starting_torque_nm"].as_f64().unwrap(),
        c["load_torque_nm"].as_f64().unwrap(),
    );
    assert!(starting < load && (load - 6360.0).abs() < 1e-9, "{c}");
    // The run indeed does not reach the operating speed (it is pushed backwards).
    let final_rpm = v["final_speed_rpm"].as_f64().unwrap();
    assert!(final_rpm < 0.5 * v["operating_point"]["speed_rpm"].as_f64().unwrap());
    assert!(v["time_to_95_percent_speed_s"].is_null());
    // `check` warns with the same numbers.
    let check = tordyn(&["check", m]);
    assert!(stderr(&check).contains("cannot start") || stdout(&check).contains("cannot start"));
    // The shipped pump (0.5 Ohm) starts, and says nothing of the kind.
    let out = dir.join("startup-ok");
    let run = tordyn(&[
        "simulate",
        &example("pump-train.toml"),
        "--start-up",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(run.status.success(), "{}", stderr(&run));
    assert!(!stdout(&run).contains("does not start"));
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("startup.json")).unwrap()).unwrap();
    assert_eq!(v["starts"], true);
    assert!(v["time_to_95_percent_speed_s"].as_f64().is_some());
}

/// A control file beside the model that does not fit it is refused before the study's first
/// step (it was found at step 9 of 10, after the sweep): exit 2, file and line named, nothing
/// written.
#[test]
fn the_study_checks_its_control_file_first() {
    let dir = scratch("own-train-control");
    let model = dir.join("rig.toml");
    std::fs::copy(example("lab-rig.toml"), &model).unwrap();
    let control = std::fs::read_to_string(example("lab-rig.control.toml"))
        .unwrap()
        .replace(
            "name = \"resonant\"",
            "name = \"resonant\"\nfrequency_hz = -5.0",
        );
    std::fs::write(dir.join("rig.control.toml"), control).unwrap();
    let out = dir.join("study");
    let run = tordyn(&[
        "study",
        model.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(run.status.code(), Some(2), "{}", stderr(&run));
    assert!(
        stderr(&run).contains("rig.control.toml:"),
        "{}",
        stderr(&run)
    );
    assert!(
        !stdout(&run).contains("== [1/"),
        "a step ran: {}",
        stdout(&run)
    );
    assert!(!out.exists(), "something was written");
}
