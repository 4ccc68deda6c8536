//! Structural properties every modal result must have, independent of the model.

mod common;

use common::*;
use tordyn_core::assembly::chain::sturm_count;
use tordyn_core::assembly::{FemModel, RingState};
use tordyn_core::modal::{analyze_modes, share_sum, ModeOptions};

#[test]
fn energy_fractions_sum_to_one() {
    for rings in [RingState::Free, RingState::Locked] {
        let modal = analyze_modes(
            &lab_rig(),
            &ModeOptions {
                count: 8,
                rings,
                ..ModeOptions::default()
            },
        )
        .unwrap();
        for m in &modal.modes {
            assert!(
                (share_sum(&m.kinetic_energy) - 1.0).abs() < 1e-12,
                "mode {} kinetic",
                m.index
            );
            match &m.strain_energy {
                Some(s) => assert!(
                    (share_sum(s) - 1.0).abs() < 1e-12,
                    "mode {} strain",
                    m.index
                ),
                None => assert!(m.rigid),
            }
            // Independent of the normalization: a rigid body's share is J phi(node)^2 over the
            // modal inertia phi^T M phi, from the shape and the model's inertias.
            let rig = lab_rig();
            for body in &rig.rigid_bodies {
                let station = &rig.stations[body.station].name;
                let node = modal
                    .node_station
                    .iter()
                    .position(|s| s.as_deref() == Some(station.as_str()))
                    .unwrap();
                let expected = body.inertia_kg_m2 * m.shape[node].powi(2) / m.modal_inertia_kg_m2;
                let share: f64 = m
                    .kinetic_energy
                    .iter()
                    .filter(|s| s.name == body.name)
                    .map(|s| s.fraction)
                    .sum();
                // Reason: both are a product and a quotient of the same stored numbers:
                // rounding only (1e-12 of the mode's total kinetic energy).
                assert!(
                    (share - expected).abs() < 1e-12,
                    "mode {} {}: share {share} vs J phi^2 / (phi^T M phi) = {expected}",
                    m.index,
                    body.name
                );
            }
            assert!(m
                .kinetic_energy
                .iter()
                .all(|s| (0.0..=1.0).contains(&s.fraction)));
        }
    }
}

#[test]
fn free_free_train_has_exactly_one_rigid_mode_at_zero() {
    let modal = analyze_modes(&lab_rig(), &ModeOptions::default()).unwrap();
    let rigid: Vec<_> = modal.modes.iter().filter(|m| m.rigid).collect();
    assert_eq!(rigid.len(), 1);
    assert_eq!(rigid[0].index, 1);
    assert!(rigid[0].frequency_hz < 1e-6, "{} Hz", rigid[0].frequency_hz);
    assert!(modal.modes[1].frequency_hz > 1.0);
    // The rigid mode turns the whole train: modal inertia = total inertia.
    let total = lab_rig().total_inertia_kg_m2(false);
    assert!((rigid[0].modal_inertia_kg_m2 - total).abs() < 1e-9 * total);
}

#[test]
fn grounded_train_has_no_rigid_mode() {
    let m = model(&uniform_shaft(1.0, 0.03, 0.0, 0.01, true));
    let modal = analyze_modes(&m, &ModeOptions::default()).unwrap();
    assert!(modal.modes.iter().all(|m| !m.rigid));
    assert!(modal.modes[0].frequency_hz > 1.0);
}

/// The Sturm count itself (not the flag) sees one eigenvalue below 1 Hz for the free train
/// and none once a station is fixed.
#[test]
fn sturm_count_below_one_hertz_is_one_free_and_zero_grounded() {
    let sigma = (2.0 * std::f64::consts::PI).powi(2);
    for (text, expected) in [
        (uniform_shaft(1.0, 0.03, 0.01, 0.01, false), 1),
        (uniform_shaft(1.0, 0.03, 0.0, 0.01, true), 0),
    ] {
        let m = model(&text);
        let fem = FemModel::assemble(&m, &m.mesh, RingState::Free);
        let keep: Vec<bool> = fem.fixed.iter().map(|f| !f).collect();
        let count = sturm_count(
            &fem.stiffness.restrict(&keep),
            &fem.mass.restrict(&keep),
            sigma,
        );
        assert_eq!(count, expected);
    }
    let rig = lab_rig();
    let fem = FemModel::assemble(&rig, &rig.mesh, RingState::Free);
    assert_eq!(sturm_count(&fem.stiffness, &fem.mass, sigma), 1);
}

#[test]
fn mode_shapes_are_mass_orthogonal() {
    let rig = lab_rig();
    let modal = analyze_modes(
        &rig,
        &ModeOptions {
            count: 8,
            ..ModeOptions::default()
        },
    )
    .unwrap();
    let fem = FemModel::assemble(&rig, &rig.mesh, RingState::Free);
    for a in &modal.modes {
        for b in &modal.modes {
            if a.index < b.index {
                let mab = fem.mass.form(&a.shape, &b.shape);
                let scale = (a.modal_inertia_kg_m2 * b.modal_inertia_kg_m2).sqrt();
                assert!(
                    mab.abs() < 1e-9 * scale,
                    "modes {} and {}: {mab}",
                    a.index,
                    b.index
                );
            }
        }
    }
}

#[test]
fn damping_ratio_of_voigt_damping_is_tau_omega_over_two() {
    // Uniform Voigt damping (tau on every element, couplings too) is stiffness-proportional:
    // zeta_r = tau omega_r / 2 exactly, a closed form for the damped-mode solver.
    let rig = lab_rig();
    let modal = analyze_modes(
        &rig,
        &ModeOptions {
            count: 6,
            ..ModeOptions::default()
        },
    )
    .unwrap();
    let tau = 2.0e-5;
    for m in modal.modes.iter().filter(|m| !m.rigid) {
        let expected = tau * 2.0 * std::f64::consts::PI * m.frequency_hz / 2.0;
        let z = m.damping_ratio.expect("damped mode computed");
        assert!(
            (z - expected).abs() < 1e-9 * expected,
            "mode {}: {z} vs {expected}",
            m.index
        );
    }
}

/// The O(n) damped-mode solver must converge on long chains too: uniform Voigt damping on a
/// 20 000-element shaft gives zeta_r = tau omega_r / 2 exactly.
#[test]
fn damped_modes_converge_on_a_long_chain() {
    let text = uniform_shaft(2.0, 0.05, 0.0, 0.0, false).replace(
        "material = \"steel\"\n",
        "material = \"steel\"\nretardation_time_s = 1e-5\n",
    );
    let m = model(&text);
    let mesh = tordyn_core::model::MeshSettings {
        max_element_length_m: f64::INFINITY,
        elements_per_segment: 20_000,
        mass: tordyn_core::model::MassFormulation::Consistent,
    };
    let modal = analyze_modes(
        &m,
        &ModeOptions {
            count: 6,
            mesh: Some(mesh),
            ..ModeOptions::default()
        },
    )
    .unwrap();
    for mode in modal.modes.iter().filter(|m| !m.rigid) {
        let expected = 1e-5 * 2.0 * std::f64::consts::PI * mode.frequency_hz / 2.0;
        let z = mode
            .damping_ratio
            .unwrap_or_else(|| panic!("mode {} did not converge", mode.index));
        assert!(
            (z - expected).abs() < 1e-8 * expected,
            "mode {}: {z} vs {expected}",
            mode.index
        );
    }
}
