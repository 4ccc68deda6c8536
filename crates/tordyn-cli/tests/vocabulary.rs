//! One vocabulary across commands (issue 11, item 6): model names with one meaning, mode
//! numbers that agree between commands, keys that carry their true units, JSON without files.

mod common;

use common::{defect, stderr, tordyn};

fn lab_rig() -> String {
    format!("{}/../../examples/lab-rig.toml", env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn hybrid_means_the_untruncated_model_and_modal_the_truncated_one_everywhere() {
    // The time domain has no untruncated hybrid form: `hybrid` is not offered there.
    let o = tordyn(&[
        "simulate",
        &lab_rig(),
        "--model",
        "hybrid",
        "--out",
        "unused",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("modal"), "{}", stderr(&o));
    // sweep --json needs no output directory and names the model it integrated.
    let o = tordyn(&[
        "sweep",
        &defect("F04", "three-disk.toml"),
        "--currents",
        "0",
        "--f",
        "20:30:10",
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["structural_model"], "modal");
    // The same steady state by FEM and by the modal model agree (two independent structures):
    // the modal model keeps every mode below 1.5 x 150 Hz, the FEM mesh converges at O(h^2).
    let o_fem = tordyn(&[
        "sweep",
        &defect("F04", "three-disk.toml"),
        "--currents",
        "0",
        "--f",
        "20:30:10",
        "--json",
        "--model",
        "fem",
    ]);
    assert!(o_fem.status.success(), "{}", stderr(&o_fem));
    let w: serde_json::Value = serde_json::from_slice(&o_fem.stdout).unwrap();
    assert_eq!(w["structural_model"], "fem");
    let a = v["curves"][0]["amplitude_nm"][0].as_f64().unwrap();
    let b = w["curves"][0]["amplitude_nm"][0].as_f64().unwrap();
    // reason: observed 3.3e-8 at 20 Hz (far below the first mode the mesh and the truncation
    // hardly matter); 1e-6 leaves 30x for platform differences in the integration
    assert!(((a - b) / b).abs() < 1e-6, "modal {a} vs fem {b}");
}

#[test]
fn modes_are_numbered_alike_in_modes_compare_and_tune() {
    let dir = common::scratch("vocabulary-modes");
    let o = tordyn(&[
        "modes",
        &lab_rig(),
        "--count",
        "3",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let csv = std::fs::read_to_string(dir.join("modes.csv")).unwrap();
    let rows: Vec<Vec<&str>> = csv.lines().map(|l| l.split(',').collect()).collect();
    assert_eq!(rows[0][0], "mode");
    // The rigid-body mode is named as such; 54.4 Hz, the paper's first mode, is mode 1.
    assert_eq!((rows[1][0], rows[1][2]), ("rigid-1", "true"));
    assert_eq!(rows[2][0], "1");
    let f1: f64 = rows[2][1].parse().unwrap();
    assert!((f1 - 54.4).abs() < 0.05, "{f1}");
    let shapes = std::fs::read_to_string(dir.join("mode_shapes.csv")).unwrap();
    assert!(shapes.lines().next().unwrap().contains("mode_1_rad"));
    let o = tordyn(&["modes", &lab_rig(), "--count", "3", "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(v["modes"][0]["elastic_index"].is_null());
    assert_eq!(v["modes"][1]["elastic_index"], 1);
    // damping_ratio: null for the rigid mode, a number for the elastic ones (one rule).
    assert!(v["modes"][0]["damping_ratio"].is_null());
    assert!(v["modes"][1]["damping_ratio"].as_f64().unwrap() > 0.0);
    let o = tordyn(&["compare", &lab_rig(), "--count", "3", "--json"]);
    let c: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(c["modes"][1]["mode"], "1", "{}", c["modes"]);
    // tune names the 54.4 Hz target mode 1 as well.
    let o = tordyn(&["tune", &lab_rig(), "--target", "54.4,112.7"]);
    let text = String::from_utf8_lossy(&o.stdout);
    let line = text
        .lines()
        .find(|l| l.trim_start().starts_with("1 "))
        .unwrap();
    assert!(line.contains("54.4000"), "{line}");
}
