//! Model tuning (paper sec. 5, after Laschet 1988): detune the lab rig by known factors and
//! recover the measured frequencies; refuse targets the free parameters cannot reach.

mod common;

use common::*;
use tordyn_core::parse_model;
use tordyn_core::tune::{tune, TuneError, TuneOptions};

fn rig_text() -> String {
    std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../examples/lab-rig.toml"
    ))
    .unwrap()
}

#[test]
fn detuned_rig_is_tuned_back_to_54_4_and_112_7_hz() {
    let text = rig_text()
        .replacen(
            "stiffness_nm_per_rad = 1223.0",
            "stiffness_nm_per_rad = 1406.45",
            1,
        ) // coupling-II x1.15
        .replacen(
            "length_m = 0.50\nouter_diameter_m = 0.017",
            "length_m = 0.50\nouter_diameter_m = 0.017\nstiffness_factor = 0.9",
            1,
        ) // shaft-4
        .replacen(
            "stiffness_nm_per_rad = 5437.0",
            "stiffness_nm_per_rad = 4349.6",
            1,
        ); // overload x0.8
    let model = parse_model(&text, "detuned.toml").unwrap();
    let targets = [54.4, 112.7];
    let t = tune(&model, &targets, &TuneOptions::default()).unwrap();
    eprintln!(
        "before {:?} Hz, after {:?} Hz in {} iterations",
        t.before_hz, t.after_hz, t.iterations
    );
    for c in &t.changes {
        eprintln!(
            "  {} {}: {} -> {} (x{:.5}) for mode {}",
            c.name, c.key, c.before, c.after, c.factor, c.for_mode
        );
    }
    assert!(
        t.before_hz
            .iter()
            .zip(&targets)
            .any(|(b, t)| ((b - t) / t).abs() > 0.01),
        "the detuning must matter"
    );
    for (a, want) in t.after_hz.iter().zip(&targets) {
        eprintln!("tuned {a} Hz vs {want}: {:.2e}", (a - want) / want);
        // Reason: the tuner stops when every target is met to its tolerance, 1e-7 relative.
        assert!(((a - want) / want).abs() <= 1e-7, "{a} vs {want}");
    }
    // The parameters are those with the largest strain energy in each target mode.
    let names: Vec<&str> = t.changes.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(names.len(), 2);
    // Recomputing the tuned model independently (FEM, consistent mass, 32 elements per
    // segment) gives the tuner's frequencies.
    let fem = frequencies_hz(
        &t.model,
        32,
        tordyn_core::model::MassFormulation::Consistent,
        3,
    );
    for (f, tuned) in fem[1..].iter().zip(&t.after_hz) {
        let rel = (f - tuned) / tuned;
        eprintln!("FEM of the tuned model: {f} vs {tuned} Hz: {rel:.2e}");
        // Reason: linear elements err by (k h)^2 / 24 <= 5e-7 in a shaft at 113 Hz and h =
        // 16 mm, weighted by the shafts' small share of strain energy: observed <= 3.2e-9.
        assert!(rel.abs() < 3e-8, "FEM of the tuned model: {f} vs {tuned}");
    }
}

#[test]
fn unreachable_targets_are_refused() {
    // Three inertias, two couplings: the two targets 100 and 101 Hz would need the two modes
    // to nearly coincide, which stiffness changes of this chain cannot do.
    let m = model(&inertia_chain(&[0.02, 0.005, 0.04], &[3.0e4, 1.2e4]));
    let e = tune(&m, &[100.0, 101.0], &TuneOptions::default()).unwrap_err();
    assert!(matches!(e, TuneError::Unreachable { .. }), "{e}");
    assert!(e.to_string().contains("cannot reach the targets"), "{e}");
    let e = tune(&m, &[100.0, 200.0, 300.0], &TuneOptions::default()).unwrap_err();
    assert!(
        matches!(
            e,
            TuneError::TooFewModes {
                targets: 3,
                modes: 2
            }
        ),
        "{e}"
    );
    let e = tune(&m, &[200.0, 100.0], &TuneOptions::default()).unwrap_err();
    assert!(matches!(e, TuneError::BadTargets(_)), "{e}");
}
