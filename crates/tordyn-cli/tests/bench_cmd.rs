//! `tordyn bench`: the results it prints beside its times are the right ones (closed forms on the
//! peer-benchmark models of bench/peer), and bad input is refused with exit code 2. No time is
//! asserted: performance is judged by running the benchmark, not by tests.

use std::process::{Command, Output};

fn tordyn(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_tordyn"))
        .args(args)
        .output()
        .expect("run tordyn")
}

fn peer_model(name: &str) -> String {
    format!("{}/../../bench/peer/{name}", env!("CARGO_MANIFEST_DIR"))
}

fn bench_json(args: &[&str]) -> serde_json::Value {
    let out = tordyn(args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one line of JSON");
    for key in ["median_s", "cpu_median_s", "min_s"] {
        assert!(v[key].as_f64().is_some_and(|t| t >= 0.0), "{key}: {v}");
    }
    v
}

fn floats(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect()
}

#[test]
fn bench_modes_of_the_400_element_shaft_meet_the_continuous_shaft() {
    let v = bench_json(&[
        "bench",
        "modes",
        &peer_model("shaft-400.toml"),
        "--repeat",
        "2",
    ]);
    let f = floats(&v["result"]["frequency_hz"]);
    assert_eq!(f.len(), 10);
    assert_eq!(f[0], 0.0, "free-free: the rigid mode first");
    // Free-free uniform shaft: f_n = n sqrt(G / rho) / (2 L).
    let f1 = (80.0e9_f64 / 7850.0).sqrt() / (2.0 * 2.0);
    for (n, &fe) in f.iter().enumerate().skip(1) {
        let exact = n as f64 * f1;
        // Reason: linear consistent-mass elements overestimate by (k h)^2 / 24 to leading
        // order, k h = n pi / 400; twice that bounds it.
        let bound = (n as f64 * std::f64::consts::PI / 400.0).powi(2) / 12.0;
        let rel = fe / exact - 1.0;
        assert!(
            rel > 0.0 && rel < bound,
            "mode {n}: {fe} Hz against {exact} Hz"
        );
    }
}

#[test]
fn bench_frf_and_transient_of_the_11_dof_train_meet_rigid_body_limits() {
    let train = peer_model("train-11.toml");
    let inertias = [
        0.0035, 0.0012, 0.0004, 0.0017, 0.0007, 0.0010, 0.0024, 0.0006, 0.0006, 0.0008, 0.0040,
    ];
    let total: f64 = inertias.iter().sum();
    let v = bench_json(&[
        "bench",
        "frf",
        &train,
        "--f",
        "0.5:1:0.5",
        "--input",
        "s10",
        "--sensor",
        "torque-c1",
        "--repeat",
        "1",
    ]);
    let h = floats(&v["result"]["magnitude"]);
    // Far below the first mode (73 Hz) the train turns rigidly: the first coupling carries the
    // torque that accelerates the motor rotor alone, J_s0 / J_total of the input.
    // Reason: the quasi-static error is of order (f / f1)^2 = 5e-5 at 0.5 Hz.
    let expected = inertias[0] / total;
    assert!(
        (h[0] / expected - 1.0).abs() < 1e-3,
        "{} vs {expected}",
        h[0]
    );

    let v = bench_json(&[
        "bench",
        "transient",
        &train,
        "--dt",
        "1e-5",
        "--duration",
        "0.02",
        "--record-every",
        "100",
        "--repeat",
        "1",
    ]);
    let r = &v["result"];
    assert_eq!(r["steps"].as_u64(), Some(2000));
    // Reason: the trapezoidal rule closes the energy balance to rounding (~1e-13 observed).
    assert!(
        r["energy_relative_residual"].as_f64().unwrap() < 1e-9,
        "{r}"
    );
    let t = floats(&r["time_s"]);
    let speeds: Vec<Vec<f64>> = (0..11)
        .map(|i| floats(&r["sensors"][format!("speed-s{i}")]))
        .collect();
    // 1 N m on the free train from rest: the angular momentum sum J_i w_i grows as 1 N m x t.
    // The trapezoidal rule keeps it exactly (1^T K = 1^T C = 0, the load averaged over each
    // step is the constant), while the speeds themselves oscillate by the elastic modes.
    for (k, &tk) in t.iter().enumerate() {
        let momentum: f64 = inertias.iter().zip(&speeds).map(|(j, w)| j * w[k]).sum();
        // Reason: rounding only, relative to the momentum's scale 1 N m x 0.02 s.
        assert!((momentum - tk).abs() < 1e-12, "t = {tk}: {momentum}");
    }
}

#[test]
fn bench_refuses_bad_input_with_exit_2() {
    let train = peer_model("train-11.toml");
    for args in [
        vec!["bench", "transient", train.as_str(), "--dt", "0"],
        vec!["bench", "frf", train.as_str(), "--sensor", "nope"],
        vec!["bench", "modes", train.as_str(), "--repeat", "0"],
        vec!["bench", "modes", "does-not-exist.toml"],
    ] {
        let out = tordyn(&args);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        assert!(
            out.stdout.is_empty(),
            "{args:?}: nothing printed on failure"
        );
        assert!(!out.stderr.is_empty(), "{args:?}: a message");
    }
}
