//! The three frequency-response paths agree: FEM converges to the exact hybrid response, and
//! the modal model (eq. 3.4) converges to it as modes are added.

mod common;

use common::lab_rig;
use tordyn_core::frequency_response::exact::ExactResponse;
use tordyn_core::frequency_response::{FemResponse, Response};
use tordyn_core::modal::reduced::ModalModel;
use tordyn_core::model::{MassFormulation, MeshSettings, Model};
use tordyn_core::units::hz_to_rad_s;

/// |H| at torque-meter I for a unit brake torque on 1..150 Hz (0.25 Hz steps).
fn curve(r: &dyn Response, model: &Model, d: f64) -> Vec<f64> {
    let input = model.station("brake").unwrap();
    let sensor = model.sensor("torque-meter-I").unwrap().kind;
    (4..=600)
        .map(|i| {
            r.response(input, &sensor, &[d, d], hz_to_rad_s(0.25 * i as f64))
                .unwrap()
                .norm()
        })
        .collect()
}

/// Largest difference relative to the largest value of the reference curve.
fn peak_relative_error(a: &[f64], reference: &[f64]) -> f64 {
    let peak = reference.iter().copied().fold(0.0, f64::max);
    a.iter()
        .zip(reference)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
        / peak
}

#[test]
fn fem_frf_converges_to_the_exact_frf_at_second_order() {
    let rig = lab_rig();
    let exact = curve(&ExactResponse::new(&rig, hz_to_rad_s(200.0)), &rig, 1.3);
    let errors: Vec<f64> = [1, 2, 4]
        .iter()
        .map(|&n| {
            let mesh = MeshSettings {
                max_element_length_m: f64::INFINITY,
                elements_per_segment: n,
                mass: MassFormulation::Consistent,
            };
            peak_relative_error(&curve(&FemResponse::new(&rig, &mesh), &rig, 1.3), &exact)
        })
        .collect();
    eprintln!("FEM FRF errors for 1, 2, 4 elements per segment: {errors:?}");
    // Reason: O(h^2) discretization of the shafts, observed 9.1e-8 at 4 elements, so 1e-6.
    assert!(errors[2] < 1e-6, "{errors:?}");
    let order = (errors[1] / errors[2]).log2();
    assert!((1.8..=2.2).contains(&order), "order {order}");
}

#[test]
fn modal_frf_converges_to_the_exact_frf_as_modes_are_added() {
    let rig = lab_rig();
    for d in [0.2, 1.3] {
        let exact = curve(&ExactResponse::new(&rig, hz_to_rad_s(200.0)), &rig, d);
        let mut first_within_1_percent = None;
        let mut last = f64::INFINITY;
        // Truncation error need not fall monotonically: it drops when a mode with strain energy
        // in the sensor element joins (coupling-I's own mode at 1147 Hz enters at N = 8).
        for n in [3, 4, 5, 6, 8, 10, 12, 16] {
            let modal = ModalModel::with_modes(&rig, n).unwrap();
            let e = peak_relative_error(&curve(&modal, &rig, d), &exact);
            eprintln!("d = {d} N m s/rad, N = {n:2} modes: peak-relative error {e:.2e}");
            last = e;
            if e < 0.01 && first_within_1_percent.is_none() {
                first_within_1_percent = Some(n);
            }
        }
        let n1 = first_within_1_percent.expect("1 % reached within 16 modes");
        eprintln!(
            "d = {d}: N = {n1} modes (rigid mode included) give 1 % at torque-meter I up to 150 Hz"
        );
        // Reason: with the static correction the modes above the band respond quasi-statically,
        // so the in-band modes (counted independently, below 1.5 x 150 Hz) suffice for 1 %.
        let in_band = tordyn_core::modal::analyze_modes(&rig, &Default::default())
            .unwrap()
            .modes
            .iter()
            .filter(|m| m.frequency_hz < 225.0)
            .count();
        assert!(n1 <= in_band, "needed {n1} modes, {in_band} in the band");
        // Reason: what the correction leaves is the truncated modes' dynamic part, ~ (f /
        // f_17)^2 of their static share: observed 3.8e-8 (d = 0.2), 1.2e-7 (d = 1.3), so 1e-6.
        assert!(
            last < 1e-6,
            "16 modes must reproduce the exact FRF, error {last}"
        );
    }
}
