//! The modal state space with the static correction of its truncated modes
//! (control/state_space/static_correction.rs) against the exact frequency response of the
//! hybrid model (dynamic stiffness of the continuous segments, no modal truncation): below
//! the first mode the corrected system is much closer than the plain truncation, its error
//! shrinks as modes are added, and with every mode of a discrete chain kept the correction is
//! rounding and the system equals the exact response.

mod common;

use num_complex::Complex64;

use common::{inertia_chain, lab_rig, model};
use tordyn_core::assembly::RingState;
use tordyn_core::control::state_space::{
    linearized_train, ExportStructure, Linearization, StateSpace,
};
use tordyn_core::frequency_response::exact::ExactResponse;
use tordyn_core::frequency_response::Response;
use tordyn_core::model::{Model, SensorKind};
use tordyn_core::units::hz_to_rad_s;

/// Below the lab rig's first elastic mode (54.4 Hz), where the truncated modes answer
/// statically.
const LOW_HZ: [f64; 6] = [0.5, 1.0, 2.0, 5.0, 10.0, 20.0];

fn modal_export(rig: &Model, modes: usize, static_correction: bool, d: f64) -> StateSpace {
    linearized_train(
        rig,
        &Linearization {
            structure: ExportStructure::Modal {
                modes,
                static_correction,
            },
            rings: RingState::Free,
            damper_d: vec![d; rig.dampers.len()],
            input_stations: rig.stations.iter().map(|s| s.name.clone()).collect(),
        },
    )
    .unwrap()
}

/// Largest relative difference between the system and `exact` over the torque and angle
/// sensors (the outputs the correction acts on), torque inputs at `inputs`, `frequencies_hz`.
fn worst_error(
    rig: &Model,
    ss: &StateSpace,
    exact: &dyn Response,
    d: f64,
    inputs: &[&str],
    frequencies_hz: &[f64],
) -> f64 {
    let dampers = vec![d; rig.dampers.len()];
    let mut worst: f64 = 0.0;
    for &f in frequencies_hz {
        let w = hz_to_rad_s(f);
        let g = ss.frequency_response(w).unwrap();
        for input in inputs {
            let col = ss.input(&format!("torque:{input}")).unwrap();
            let station = rig.station(input).unwrap();
            for (row, sensor) in rig.sensors.iter().enumerate() {
                if matches!(sensor.kind, SensorKind::Speed { .. }) {
                    continue;
                }
                let reference = exact.response(station, &sensor.kind, &dampers, w).unwrap();
                let got: Complex64 = g[(row, col)];
                worst = worst.max((got - reference).norm() / reference.norm());
            }
        }
    }
    worst
}

#[test]
fn below_the_first_mode_the_corrected_system_is_much_closer_and_converges_with_n() {
    let rig = lab_rig();
    let exact = ExactResponse::new(&rig, hz_to_rad_s(2000.0));
    let inputs = ["brake", "motor"];
    for d in [0.0, 1.2, 5.0] {
        let mut corrected_errors = Vec::new();
        for n in [2, 4, 6, 8] {
            let plain = worst_error(
                &rig,
                &modal_export(&rig, n, false, d),
                &exact,
                d,
                &inputs,
                &LOW_HZ,
            );
            let corrected = worst_error(
                &rig,
                &modal_export(&rig, n, true, d),
                &exact,
                d,
                &inputs,
                &LOW_HZ,
            );
            println!(
                "d = {d}, N = {n}: worst relative FRF error 0.5-20 Hz, torque sensors: plain \
                 {plain:.3e}, static correction {corrected:.3e} ({:.0}x)",
                plain / corrected
            );
            // Reason: the residual of the truncated modes is the whole quasi-static error of
            // the plain truncation; what stays is the truncated modes' dynamic share (f /
            // f_(N+1))^2 and the ring feedback omega d R, measured >= 40x smaller here.
            assert!(
                corrected * 20.0 <= plain,
                "d = {d}, N = {n}: corrected {corrected:.3e}, plain {plain:.3e}"
            );
            corrected_errors.push(corrected);
        }
        for pair in corrected_errors.windows(2) {
            // Each added pair of modes moves the first truncated one up: the error must fall.
            assert!(pair[1] < pair[0], "d = {d}: {corrected_errors:?}");
        }
    }
}

#[test]
fn every_mode_of_a_discrete_chain_kept_makes_the_correction_vanish() {
    // Three inertias on two couplings have three modes (rigid included): all of them kept,
    // the residual flexibility is rounding and the system is the exact one, rings included.
    let mut text = inertia_chain(&[0.01, 0.002, 0.03], &[4000.0, 9000.0]);
    text += "[[characteristic]]\nname = \"viscous\"\ncurrent_a = [0.0, 1.0]\n\
             friction_torque_nm = [0.0, 0.0]\nviscous_damping_nms_per_rad = [0.0, 10.0]\n\
             [[damper]]\nname = \"ring\"\nstation = \"s1\"\nring_inertia_kg_m2 = 0.004\n\
             characteristic = \"viscous\"\n\
             [[sensor]]\nname = \"twist\"\nkind = \"torque\"\nelement = \"k0\"\n\
             [[sensor]]\nname = \"end\"\nkind = \"angle\"\nstation = \"s0\"\n";
    let chain = model(&text);
    let exact = ExactResponse::new(&chain, hz_to_rad_s(500.0));
    let d = 0.8;
    let ss = modal_export(&chain, 3, true, d);
    let plain = modal_export(&chain, 3, false, d);
    // What the residual is measured against: a torque reading per unit torque is O(1); an
    // angle's scale is the softer coupling's flexibility 1 / k, rad/(N m).
    let largest = |row: usize| {
        (0..ss.d.ncols())
            .map(|j| ss.d[(row, j)].abs())
            .fold(0.0, f64::max)
    };
    let (torque, angle) = (largest(0), largest(1) * 4000.0);
    println!("every mode kept: largest D entry {torque:.3e} N m/(N m), {angle:.3e} / k");
    // Reason: G_el minus the three modes' static sum, O(1) terms that cancel to rounding
    // (modes exact to ~1e-13) times the chain's condition.
    assert!(
        torque <= 1e-12 && angle <= 1e-12,
        "D: {torque:.3e}, {angle:.3e}"
    );
    let frequencies = [0.5, 3.0, 37.0, 120.0, 211.0];
    let inputs = ["s0", "s2"];
    for (name, system) in [("corrected", &ss), ("plain", &plain)] {
        let err = worst_error(&chain, system, &exact, d, &inputs, &frequencies);
        println!("every mode kept, {name}: worst relative FRF error {err:.3e}");
        // Reason: the same equations (exact modes of a discrete chain), dense LU of order
        // 2 N + R against the dynamic-stiffness solve; rounding only.
        assert!(err <= 1e-9, "{name}: {err:.3e}");
    }
}

#[test]
fn speed_outputs_and_the_eigenvalues_are_those_of_the_plain_truncation() {
    let rig = lab_rig();
    let (plain, corrected) = (
        modal_export(&rig, 6, false, 1.2),
        modal_export(&rig, 6, true, 1.2),
    );
    // A and B are untouched: the same damped modes.
    assert_eq!(plain.a, corrected.a);
    assert_eq!(plain.b, corrected.b);
    let speed = corrected.output("motor-speed").unwrap();
    let slips: Vec<usize> = (0..corrected.outputs.len())
        .filter(|&i| corrected.outputs[i].name.starts_with("slip:"))
        .collect();
    assert_eq!(slips.len(), rig.dampers.len());
    for row in std::iter::once(speed).chain(slips) {
        for k in 0..corrected.order() {
            assert_eq!(corrected.c[(row, k)], plain.c[(row, k)]);
        }
        for k in 0..corrected.inputs.len() {
            assert_eq!(corrected.d[(row, k)], 0.0);
        }
    }
    // The torque sensors do get a feedthrough from the station torques.
    let torque_rows: Vec<usize> = (0..rig.sensors.len())
        .filter(|&i| matches!(rig.sensors[i].kind, SensorKind::Torque { .. }))
        .collect();
    let largest = torque_rows
        .iter()
        .flat_map(|&i| (0..corrected.inputs.len()).map(move |k| (i, k)))
        .map(|(i, k)| corrected.d[(i, k)].abs())
        .fold(0.0, f64::max);
    println!("6 modes: largest torque feedthrough {largest:.3e} N m/(N m)");
    assert!(largest > 1e-3, "{largest:.3e}");
}
