//! Coupling torques of the exact and FEM paths against closed forms, as complex values: through
//! a near-rigid coupling (where a difference of the two end angles would lose the digits the
//! solve's own twist keeps) and in couplings to a fixed station at either end of the chain.
//! Rigid bodies on massless couplings: both paths are exact, so the tolerances are rounding.

mod common;

use common::model;
use num_complex::Complex64;
use std::f64::consts::PI;
use tordyn_core::frequency_response::{evaluator, Path};
use tordyn_core::model::{ElementId, Model, SensorKind};

fn torque_of(m: &Model, coupling: &str) -> SensorKind {
    let i = m.couplings.iter().position(|c| c.name == coupling).unwrap();
    SensorKind::Torque {
        element: ElementId::Coupling(i),
        position_m: 0.0,
    }
}

#[test]
fn torque_through_a_near_rigid_coupling_keeps_its_digits() {
    // ground -(k1, c1)- J1 -kc- J2, a unit torque at J2, kc 1e8 times k1. From J2's equation
    // the coupling torque is T = kc (theta2 - theta1) = 1 + w^2 J2 theta2, and theta2 =
    // (z1 + kc - w^2 J1) / (kc (z1 - w^2 (J1 + J2)) - w^2 J2 (z1 - w^2 J1)) (the determinant
    // expanded, so kc^2 cancels exactly): no difference of nearly equal angles.
    let (j1, j2, k1, c1, kc) = (0.02, 0.03, 1.0e4, 2.0, 1.0e12);
    let m = model(&format!(
        "[[station]]\nname = \"ground\"\nfixed = true\n[[station]]\nname = \"s1\"\n[[station]]\nname = \"s2\"\n\
         [[coupling]]\nname = \"k1\"\nfrom = \"ground\"\nto = \"s1\"\nstiffness_nm_per_rad = {k1:e}\ndamping_nms_per_rad = {c1:e}\n\
         [[coupling]]\nname = \"kc\"\nfrom = \"s1\"\nto = \"s2\"\nstiffness_nm_per_rad = {kc:e}\n\
         [[rigid_body]]\nname = \"j1\"\nstation = \"s1\"\ninertia_kg_m2 = {j1:e}\n\
         [[rigid_body]]\nname = \"j2\"\nstation = \"s2\"\ninertia_kg_m2 = {j2:e}\n"
    ));
    let input = m.station("s2").unwrap();
    let sensor = torque_of(&m, "kc");
    for path in [Path::Exact, Path::Fem] {
        let r = evaluator(&m, path, 200.0).unwrap();
        for f in [3.0, 50.0, 150.0] {
            let w = 2.0 * PI * f;
            let z1 = Complex64::new(k1, w * c1);
            let theta2 = (z1 + kc - w * w * j1)
                / (kc * (z1 - w * w * (j1 + j2)) - w * w * j2 * (z1 - w * w * j1));
            let want = 1.0 + w * w * j2 * theta2;
            let got = r.response(input, &sensor, &[], w).unwrap();
            let err = (got - want).norm() / want.norm();
            eprintln!("{path:?} {f} Hz: {got:.15} vs {want:.15}, relative {err:.2e}");
            // From the solve's twist: rounding (6e-16 observed), so 5e-14. (The difference of the
            // two angles, each ~1e8 times the twist, would err by ~eps kc / k1 ~ 1e-8.)
            assert!(err < 5e-14, "{path:?} {f} Hz: {err:e}");
        }
    }
}

#[test]
fn torques_in_couplings_to_fixed_stations_at_both_ends_have_the_closed_form_sign_and_phase() {
    // ground-a (fixed) -z1- J -z2- ground-b (fixed), a unit torque at J: theta = 1 / (z1 + z2 -
    // w^2 J); T = z (theta_to - theta_from): T1 = z1 theta, T2 = -z2 theta. One of the two fixed
    // ends lies on the right of the chain whichever way it is ordered.
    let (j, k1, c1, k2, c2) = (0.05, 2.0e4, 3.0, 5.0e3, 1.0);
    let m = model(&format!(
        "[[station]]\nname = \"ground-a\"\nfixed = true\n[[station]]\nname = \"p\"\n[[station]]\nname = \"ground-b\"\nfixed = true\n\
         [[coupling]]\nname = \"k1\"\nfrom = \"ground-a\"\nto = \"p\"\nstiffness_nm_per_rad = {k1:e}\ndamping_nms_per_rad = {c1:e}\n\
         [[coupling]]\nname = \"k2\"\nfrom = \"p\"\nto = \"ground-b\"\nstiffness_nm_per_rad = {k2:e}\ndamping_nms_per_rad = {c2:e}\n\
         [[rigid_body]]\nname = \"j\"\nstation = \"p\"\ninertia_kg_m2 = {j:e}\n"
    ));
    let input = m.station("p").unwrap();
    for path in [Path::Exact, Path::Fem] {
        let r = evaluator(&m, path, 200.0).unwrap();
        for f in [10.0, 100.0] {
            let w = 2.0 * PI * f;
            let (z1, z2) = (Complex64::new(k1, w * c1), Complex64::new(k2, w * c2));
            let theta = 1.0 / (z1 + z2 - w * w * j);
            for (name, want) in [("k1", z1 * theta), ("k2", -z2 * theta)] {
                let got = r.response(input, &torque_of(&m, name), &[], w).unwrap();
                let err = (got - want).norm() / want.norm();
                eprintln!("{path:?} {f} Hz {name}: {got:.15} vs {want:.15}, relative {err:.2e}");
                // One angle times the coupling's impedance: a few roundings (0 observed), 1e-14.
                assert!(err < 1e-14, "{path:?} {f} Hz {name}: {err:e}");
            }
        }
    }
}
