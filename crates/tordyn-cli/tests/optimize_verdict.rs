//! End-to-end: the modal path reports its mode count and truncation error, and `optimize`
//! says "no improvement" or refuses instead of presenting a reduction below 1 as an optimum.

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

fn json(out: &Output) -> serde_json::Value {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn modal_optimum_reports_its_truncation_and_matches_the_exact_d0() {
    let exact = json(&tordyn(&["optimize", &lab_rig(), "--json"]));
    let modal = json(&tordyn(&[
        "optimize",
        &lab_rig(),
        "--model",
        "modal",
        "--json",
    ]));
    let t = &modal["modal_truncation"];
    let error = t["estimated_error"].as_f64().unwrap();
    assert!(error <= t["target"].as_f64().unwrap() && error > 0.0, "{t}");
    assert!(t["modes"].as_u64().unwrap() >= 3 && t["static_correction"] == true);
    assert!(exact["modal_truncation"].is_null());
    let (de, dm) = (
        exact["optimal_damping_nms_per_rad"].as_f64().unwrap(),
        modal["optimal_damping_nms_per_rad"].as_f64().unwrap(),
    );
    // The 1 % target on |H| bounds the worst case; d0 at the equal-peak point moves alike.
    assert!((dm - de).abs() <= 0.01 * de, "modal d0 {dm} vs exact {de}");
    assert_eq!(modal["improvement"], true);
    assert!(modal["reduction"].as_f64().unwrap() > 2.0);
    let out = tordyn(&["optimize", &lab_rig(), "--model", "modal"]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("modal model:") && text.contains("estimated truncation error"));
}

#[test]
fn modal_frf_prints_its_mode_count_and_error() {
    let dir = scratch("frf-modal-truncation");
    let out = tordyn(&[
        "frf",
        &lab_rig(),
        "--model",
        "modal",
        "--f",
        "0:150:0.5",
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
    let text = String::from_utf8_lossy(&out.stdout);
    let line = text
        .lines()
        .find(|l| l.contains("modal model:"))
        .expect(&text);
    assert!(
        line.contains("modes") && line.contains("estimated truncation error"),
        "{line}"
    );
}

#[test]
fn a_damper_that_cannot_help_gives_no_improvement() {
    // Rings of 1e-12 kg m^2: no d changes the worst case beyond the optimizer tolerance.
    let dir = scratch("optimize-no-improvement");
    let text = std::fs::read_to_string(lab_rig())
        .unwrap()
        .replace("ring_inertia_kg_m2 = 0.004", "ring_inertia_kg_m2 = 1e-12");
    let model = dir.join("tiny-ring.toml");
    std::fs::write(&model, text).unwrap();
    let v = json(&tordyn(&["optimize", model.to_str().unwrap(), "--json"]));
    assert_eq!(v["improvement"], false, "{v}");
    assert!(v["reduction"].is_null());
    let out = tordyn(&["optimize", model.to_str().unwrap()]);
    assert!(out.status.success());
    assert!(String::from_utf8_lossy(&out.stdout).contains("no improvement over passive"));
}

#[test]
fn the_near_rigid_chain_refuses_or_reports_honestly() {
    // F05: the optimum was reported 2048x worse than passive with exit 0.
    let dir = scratch("optimize-near-rigid");
    let model = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/defects/F05/near-rigid.toml"
    );
    let out_dir = dir.join("out");
    let out = tordyn(&[
        "optimize",
        model,
        "--json",
        "--out",
        out_dir.to_str().unwrap(),
    ]);
    match out.status.code() {
        Some(1) => {
            let err = String::from_utf8_lossy(&out.stderr);
            assert!(err.contains("numerical failure"), "{err}");
            assert!(
                out.stdout.is_empty() && !out_dir.exists(),
                "wrote on failure"
            );
        }
        Some(0) => {
            // An accurate FRF: the rigid train's torque share, at least 1/3 (ring free), so a
            // "reduction" is honest only above 1 and for a worst case at least that.
            let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
            let opt = v["min_max_frf"].as_f64().unwrap();
            assert!(opt >= 0.010001 / 0.030001 * (1.0 - 1e-6), "{v}");
            match v["reduction"].as_f64() {
                Some(r) => assert!(r > 1.0 && v["improvement"] == true),
                None => assert_eq!(v["improvement"], false),
            }
        }
        other => panic!("exit {other:?}: {}", String::from_utf8_lossy(&out.stderr)),
    }
}
