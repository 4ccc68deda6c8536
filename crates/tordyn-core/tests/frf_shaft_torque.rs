//! The exact (hybrid) path's readings inside a damped shaft against the closed form: a free-free
//! uniform shaft with end disks, Voigt and external damping, a unit torque at one end. The
//! torque at any position and the angles at both ends, as complex values (magnitude and
//! phase), at frequencies where the shaft is cut into several exact pieces, so every piece's
//! reading (its end angle and twist, the position inside it) is checked, not only the first.

mod common;

use common::{model, G_PA, RHO_KG_M3};
use num_complex::Complex64;
use std::f64::consts::PI;
use tordyn_core::frequency_response::{evaluator, Path};
use tordyn_core::model::{ElementId, SensorKind};

const LENGTH_M: f64 = 1.0;
const DIAMETER_M: f64 = 0.03;
const DISK_A: f64 = 0.01;
const DISK_B: f64 = 0.02;
const TAU_S: f64 = 2e-5;
const EXTERNAL_NMS_PER_RAD_M: f64 = 0.3;

fn shaft_model() -> tordyn_core::Model {
    model(&format!(
        "[[material]]\nname = \"steel\"\nshear_modulus_pa = {G_PA:e}\ndensity_kg_m3 = {RHO_KG_M3}\n\
         [[station]]\nname = \"a\"\n[[station]]\nname = \"b\"\n\
         [[shaft]]\nname = \"s\"\nfrom = \"a\"\nto = \"b\"\nlength_m = {LENGTH_M}\n\
         outer_diameter_m = {DIAMETER_M}\nmaterial = \"steel\"\nretardation_time_s = {TAU_S:e}\n\
         external_damping_nms_per_rad_m = {EXTERNAL_NMS_PER_RAD_M:e}\n\
         [[rigid_body]]\nname = \"disk-a\"\nstation = \"a\"\ninertia_kg_m2 = {DISK_A:e}\n\
         [[rigid_body]]\nname = \"disk-b\"\nstation = \"b\"\ninertia_kg_m2 = {DISK_B:e}\n"
    ))
}

/// Closed form for a unit torque at a (x = 0): `V(x) = A cos(kx) + B sin(kx)`, torque
/// `T(x) = G* J_p V'(x)` with `G* = G (1 + i w tau)`, `k^2 = (rho J_p w^2 - i w c) / (G* J_p)`
/// (physics-notes §1); the disks: `-w^2 J_a V(0) = 1 + T(0)`, `-w^2 J_b V(L) = -T(L)`.
/// Returns (A, B, k, G* J_p).
fn closed_form(w: f64) -> (Complex64, Complex64, Complex64, Complex64) {
    let jp = PI * DIAMETER_M.powi(4) / 32.0;
    let gj = Complex64::new(1.0, w * TAU_S) * G_PA * jp;
    let k = (Complex64::new(RHO_KG_M3 * jp * w * w, -w * EXTERNAL_NMS_PER_RAD_M) / gj).sqrt();
    let (c, s) = ((k * LENGTH_M).cos(), (k * LENGTH_M).sin());
    // [[-w^2 J_a, -G* J k], [-w^2 J_b c - G* J k s, -w^2 J_b s + G* J k c]] [A; B] = [1; 0].
    let (m11, m12) = (Complex64::from(-w * w * DISK_A), -gj * k);
    let (m21, m22) = (
        -w * w * DISK_B * c - gj * k * s,
        -w * w * DISK_B * s + gj * k * c,
    );
    let det = m11 * m22 - m12 * m21;
    (m22 / det, -m21 / det, k, gj)
}

#[test]
fn torque_inside_a_damped_free_free_shaft_has_the_closed_form_value_and_phase() {
    let m = shaft_model();
    let a = m.station("a").unwrap();
    let b = m.station("b").unwrap();
    // Up to 2 kHz: the 1 m shaft's clamped-clamped poles (1.6 kHz, ...) make the path cut it
    // into pieces; 700 Hz lies below the first free-free mode with these disks, 1.2 and
    // 1.9 kHz above it, the last with k L > pi.
    let exact = evaluator(&m, Path::Exact, 2000.0).unwrap();
    let mut worst: f64 = 0.0;
    for f in [40.0, 700.0, 1200.0, 1900.0] {
        let w = 2.0 * PI * f;
        let (ca, cb, k, gj) = closed_form(w);
        let v = |x: f64| ca * (k * x).cos() + cb * (k * x).sin();
        let torque = |x: f64| gj * k * (cb * (k * x).cos() - ca * (k * x).sin());
        let scale = torque(0.0).norm().max(1.0);
        let mut check = |kind: SensorKind, want: Complex64, unit: f64| {
            let got = exact.response(a, &kind, &[], w).unwrap();
            let err = (got - want).norm() / unit;
            worst = worst.max(err);
            // Both sides are exact: rounding only (3.6e-16 observed), so 3e-14.
            assert!(
                err < 3e-14,
                "{f} Hz {kind:?}: {got} vs closed form {want} ({err:.1e})"
            );
        };
        // The angles come from the solve's nodes: they validate the closed form itself.
        check(SensorKind::Angle { station: a }, v(0.0), v(0.0).norm());
        check(SensorKind::Angle { station: b }, v(LENGTH_M), v(0.0).norm());
        for x in [0.0, 0.13, 0.37, 0.5, 0.64, 0.88, 1.0] {
            check(
                SensorKind::Torque {
                    element: ElementId::Shaft(0),
                    position_m: x,
                },
                torque(x),
                scale,
            );
        }
    }
    eprintln!("largest error relative to the driving-point scale: {worst:.2e}");
}
