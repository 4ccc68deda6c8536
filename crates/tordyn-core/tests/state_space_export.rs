//! The exported linearized train (control/state_space/linearized.rs) against tordyn's own
//! frequency responses and damped modes on the lab rig: the FEM system against the FEM FRF
//! (series-form solves, an independent computation of the same equations) and the FEM damped
//! modes (Newton on the quadratic eigenproblem), the modal system against the modal FRF.

mod common;

use num_complex::Complex64;

use common::lab_rig;
use tordyn_core::assembly::RingState;
use tordyn_core::control::state_space::{
    linearized_train, ExportError, ExportStructure, Linearization, StateSpace,
};
use tordyn_core::frequency_response::{FemResponse, Response};
use tordyn_core::modal::reduced::ModalModel;
use tordyn_core::modal::{analyze_modes, ModeOptions};
use tordyn_core::units::hz_to_rad_s;

/// Frequencies off the poles (Hz), from below the first to above the second mode.
const FREQUENCIES_HZ: [f64; 6] = [5.0, 23.3, 41.9, 63.1, 97.7, 148.0];

/// Largest relative difference over every sensor, both station inputs and `frequencies_hz`
/// between the system's `C (jwI - A)^-1 B + D` and `reference`.
fn worst_frf_error(
    rig: &tordyn_core::Model,
    ss: &StateSpace,
    reference: &dyn Response,
    d: &[f64],
    frequencies_hz: &[f64],
) -> f64 {
    let mut worst: f64 = 0.0;
    for &f in frequencies_hz {
        let w = hz_to_rad_s(f);
        let g = ss.frequency_response(w).unwrap();
        for input in ["brake", "motor"] {
            let col = ss.input(&format!("torque:{input}")).unwrap();
            let station = rig.station(input).unwrap();
            for (row, sensor) in rig.sensors.iter().enumerate() {
                let exact = reference.response(station, &sensor.kind, d, w).unwrap();
                let got: Complex64 = g[(row, col)];
                worst = worst.max((got - exact).norm() / exact.norm());
            }
        }
    }
    worst
}

fn fem_export(rig: &tordyn_core::Model, rings: RingState, d: f64) -> StateSpace {
    linearized_train(
        rig,
        &Linearization {
            structure: ExportStructure::Fem,
            rings,
            damper_d: vec![d; rig.dampers.len()],
            input_stations: vec!["brake".into(), "motor".into()],
        },
    )
    .unwrap()
}

#[test]
fn fem_system_reproduces_the_fem_frf_with_free_rings() {
    let rig = lab_rig();
    let reference = FemResponse::new(&rig, &rig.mesh);
    for d in [0.0, 1.2, 30.0] {
        let ss = fem_export(&rig, RingState::Free, d);
        let dampers = vec![d; rig.dampers.len()];
        let err = worst_frf_error(&rig, &ss, &reference, &dampers, &FREQUENCIES_HZ);
        println!("FEM export, free rings, d = {d}: worst relative FRF error {err:.3e}");
        // Reason: both solve the same FEM equations in double precision, the reference in
        // element (series) form and the export by dense LU on M^-1 K: 1e-9 leaves ~1e3 for
        // the condition of the rig's stiff couplings.
        assert!(err <= 1e-9, "d = {d}: relative FRF error {err:.3e}");
    }
}

#[test]
fn fem_system_of_the_free_train_keeps_its_digits_below_the_first_mode() {
    // The free train in twist coordinates (state_space/twist.rs): below the first mode f1 the
    // rigid rotation grows as (f1 / f)^2 over the twist the torque sensors read; in absolute
    // node angles the twist was rounded with the rotation's size (4.6e-9 at 0.7 Hz), here it
    // is solved on its own.
    let rig = lab_rig();
    let reference = FemResponse::new(&rig, &rig.mesh);
    for d in [0.0, 1.2] {
        let ss = fem_export(&rig, RingState::Free, d);
        assert_eq!(ss.states[0], "theta:motor");
        assert!(ss.states[2].starts_with("twist:"), "{}", ss.states[2]);
        let dampers = vec![d; rig.dampers.len()];
        for f in [0.05, 0.7, 2.0] {
            let err = worst_frf_error(&rig, &ss, &reference, &dampers, &[f]);
            println!("FEM export at {f} Hz, d = {d}: worst relative FRF error {err:.3e}");
            // Reason: as in the band (1e-9), now that the rotation no longer rounds the twist.
            assert!(err <= 1e-9, "{f} Hz, d = {d}: {err:.3e}");
        }
    }
}

#[test]
fn a_held_train_stays_in_absolute_coordinates() {
    // With a fixed station there is no rigid rotation: node angles as they are.
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../examples/lab-rig.toml"
    ))
    .unwrap()
    .replacen("name = \"brake\"\n", "name = \"brake\"\nfixed = true\n", 1);
    let held = tordyn_core::parse_model(&text, "held.toml").unwrap();
    let ss = fem_export(&held, RingState::Free, 1.2);
    assert!(
        ss.states.iter().all(|s| !s.starts_with("twist")),
        "{:?}",
        ss.states
    );
    let reference = FemResponse::new(&held, &held.mesh);
    let g = ss.frequency_response(hz_to_rad_s(41.9)).unwrap();
    let col = ss.input("torque:motor").unwrap();
    let station = held.station("motor").unwrap();
    let sensor = held.sensor("torque-meter-I").unwrap();
    let exact = reference
        .response(station, &sensor.kind, &[1.2, 1.2], hz_to_rad_s(41.9))
        .unwrap();
    let row = ss.output("torque-meter-I").unwrap();
    let err = (g[(row, col)] - exact).norm() / exact.norm();
    // Reason: the band's 1e-9 (the same FEM equations solved two ways).
    assert!(err <= 1e-9, "{err:.3e}");
}

#[test]
fn fem_system_eigenvalues_are_the_damped_modes() {
    let rig = lab_rig();
    for rings in [RingState::Free, RingState::Locked] {
        // d = 0 with free rings: the rings drop out (each a zero eigenvalue) and the train's
        // damped modes are those of `tordyn modes --rings free`.
        let ss = fem_export(&rig, rings, 0.0);
        let eig = ss.eigenvalues().unwrap();
        let modes = analyze_modes(
            &rig,
            &ModeOptions {
                count: 6,
                rings,
                ..ModeOptions::default()
            },
        )
        .unwrap();
        let mut checked = 0;
        for m in modes.modes.iter().filter(|m| !m.rigid) {
            let (Some(zeta), Some(fd)) = (m.damping_ratio, m.damped_frequency_hz) else {
                continue;
            };
            let wd = hz_to_rad_s(fd);
            let wn = wd / (1.0 - zeta * zeta).sqrt();
            let lambda = Complex64::new(-zeta * wn, wd);
            let nearest = eig
                .iter()
                .map(|e| (e - lambda).norm() / lambda.norm())
                .fold(f64::INFINITY, f64::min);
            println!(
                "rings {}: mode {} at {fd:.4} Hz, zeta {zeta:.3e}: eigenvalue error {nearest:.3e}",
                rings.as_str(),
                m.label()
            );
            // Reason: Newton on the quadratic problem converges to ~1e-13; faer's balanced
            // dense eigensolver errs by ~n eps |A| / |lambda|, below 1e-9 for these modes.
            assert!(nearest <= 1e-9, "mode {}: {nearest:.3e}", m.label());
            checked += 1;
        }
        assert!(checked >= 4, "only {checked} damped modes compared");
    }
}

#[test]
fn locked_rings_have_no_ring_states_and_no_damper_inputs() {
    let rig = lab_rig();
    let free = fem_export(&rig, RingState::Free, 1.0);
    let locked = fem_export(&rig, RingState::Locked, 1.0);
    assert_eq!(free.order(), locked.order() + rig.dampers.len());
    assert_eq!(locked.damper_inputs().len(), 0);
    assert_eq!(free.damper_inputs().len(), rig.dampers.len());
    assert_eq!(locked.outputs.len(), rig.sensors.len());
}

#[test]
fn modal_system_reproduces_the_modal_frf() {
    let rig = lab_rig();
    let d = vec![1.2; rig.dampers.len()];
    let ss = linearized_train(
        &rig,
        &Linearization {
            structure: ExportStructure::Modal {
                modes: 8,
                static_correction: false,
            },
            rings: RingState::Free,
            damper_d: d.clone(),
            input_stations: vec!["brake".into(), "motor".into()],
        },
    )
    .unwrap();
    let reference = ModalModel::with_modes(&rig, 8)
        .unwrap()
        .without_static_correction();
    let err = worst_frf_error(&rig, &ss, &reference, &d, &FREQUENCIES_HZ);
    println!("modal export, 8 modes: worst relative FRF error {err:.3e}");
    // Reason: the same modal equations, dense LU of order 2N + R against the modal
    // receptances with the rings condensed; round-off only.
    assert!(err <= 1e-9, "relative FRF error {err:.3e}");
}

#[test]
fn refuses_what_it_cannot_export() {
    let rig = lab_rig();
    let ask = |structure, rings, stations: Vec<String>| {
        linearized_train(
            &rig,
            &Linearization {
                structure,
                rings,
                damper_d: vec![1.0; rig.dampers.len()],
                input_stations: stations,
            },
        )
    };
    assert!(matches!(
        ask(
            ExportStructure::Modal {
                modes: 6,
                static_correction: false,
            },
            RingState::Locked,
            vec![]
        ),
        Err(ExportError::LockedModal)
    ));
    let unknown = ask(
        ExportStructure::Fem,
        RingState::Free,
        vec!["nowhere".into()],
    );
    let message = unknown.unwrap_err().to_string();
    assert!(
        message.contains("nowhere") && message.contains("brake"),
        "{message}"
    );
    let bad_d = linearized_train(
        &rig,
        &Linearization {
            structure: ExportStructure::Fem,
            rings: RingState::Free,
            damper_d: vec![-1.0; rig.dampers.len()],
            input_stations: vec![],
        },
    );
    assert!(bad_d.unwrap_err().to_string().contains("-1"));
}
