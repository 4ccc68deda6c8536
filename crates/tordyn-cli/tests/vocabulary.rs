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
