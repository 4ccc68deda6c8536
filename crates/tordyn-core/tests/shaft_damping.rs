//! The shafts' material (Voigt) and external damping in both structural models (paper eq.
//! 3.1-3.5): the FEM element's damping matrix converges at second order to the exact
//! continuous shaft's complex response, and external damping only ever dissipates.

mod common;

use common::{model, G_PA, RHO_KG_M3};
use num_complex::Complex64;
use tordyn_core::frequency_response::exact::ExactResponse;
use tordyn_core::frequency_response::{FemResponse, Response};
use tordyn_core::model::{MassFormulation, MeshSettings, Model};
use tordyn_core::units::hz_to_rad_s;

const LENGTH_M: f64 = 0.6;
const DIAMETER_M: f64 = 0.03;
const TIP_KG_M2: f64 = 0.004;

/// Cantilever steel shaft with a tip disk and an angle sensor at the tip, with the given
/// retardation time (s) and external damping (N m s/rad per m).
fn cantilever(retardation_s: f64, external_nms_per_rad_m: f64) -> Model {
    model(&format!(
        "[[material]]\nname = \"steel\"\nshear_modulus_pa = {G_PA:e}\ndensity_kg_m3 = {RHO_KG_M3}\n\
         [[station]]\nname = \"a\"\nfixed = true\n[[station]]\nname = \"b\"\n\
         [[shaft]]\nname = \"s\"\nfrom = \"a\"\nto = \"b\"\nlength_m = {LENGTH_M}\nouter_diameter_m = {DIAMETER_M}\n\
         material = \"steel\"\nretardation_time_s = {retardation_s:e}\nexternal_damping_nms_per_rad_m = {external_nms_per_rad_m:e}\n\
         [[rigid_body]]\nname = \"tip\"\nstation = \"b\"\ninertia_kg_m2 = {TIP_KG_M2:e}\n\
         [[sensor]]\nname = \"tip-angle\"\nkind = \"angle\"\nstation = \"b\"\n"
    ))
}

/// Tip receptance, rad per N m, at `omegas` by `r`.
fn tip_receptance(m: &Model, r: &dyn Response, omegas: &[f64]) -> Vec<Complex64> {
    let tip = m.station("b").unwrap();
    let sensor = m.sensor("tip-angle").unwrap().kind;
    omegas
        .iter()
        .map(|&w| r.response(tip, &sensor, &[], w).unwrap())
        .collect()
}

/// First natural frequency of the undamped cantilever with tip disk, rad/s:
/// `beta tan(beta) = J_shaft / J_tip`, `omega = beta c / L` (physics-notes §1).
fn first_mode_rad_s(m: &Model) -> f64 {
    let s = &m.shafts[0];
    let ratio = s.total_inertia_kg_m2() / TIP_KG_M2;
    let (mut lo, mut hi) = (1e-9, std::f64::consts::FRAC_PI_2 - 1e-12);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if mid * mid.tan() < ratio {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi) * s.wave_speed_m_s() / LENGTH_M
}

/// Frequencies across the first two modes, off the resonances so every point is well posed.
fn band(m: &Model) -> Vec<f64> {
    let w1 = first_mode_rad_s(m);
    (1..=40).map(|i| w1 * (0.1 * i as f64 - 0.037)).collect()
}

fn worst_relative(a: &[Complex64], reference: &[Complex64]) -> f64 {
    a.iter()
        .zip(reference)
        .map(|(x, y)| (x - y).norm() / y.norm())
        .fold(0.0, f64::max)
}

#[test]
fn fem_with_voigt_and_external_damping_converges_to_the_exact_complex_response() {
    // Retardation and external damping large enough that both move the response by far more
    // than the discretization error: tau w1 ~ 0.1 and c L / (2 J w1) ~ 0.1 at the first mode.
    let probe = cantilever(0.0, 0.0);
    let w1 = first_mode_rad_s(&probe);
    let tau = 0.1 / w1;
    let c = 0.2 * probe.shafts[0].total_inertia_kg_m2() * w1 / LENGTH_M;
    let m = cantilever(tau, c);
    let omegas = band(&m);
    let exact = tip_receptance(&m, &ExactResponse::new(&m, 4.0 * w1), &omegas);
    let undamped = tip_receptance(&probe, &ExactResponse::new(&probe, 4.0 * w1), &omegas);
    let effect = worst_relative(&undamped, &exact);
    let errors: Vec<f64> = [8, 16, 32]
        .iter()
        .map(|&n| {
            let mesh = MeshSettings {
                max_element_length_m: f64::INFINITY,
                elements_per_segment: n,
                mass: MassFormulation::Consistent,
            };
            worst_relative(
                &tip_receptance(&m, &FemResponse::new(&m, &mesh), &omegas),
                &exact,
            )
        })
        .collect();
    eprintln!("damping changes the response by {effect:.3}; FEM errors at 8/16/32: {errors:?}");
    assert!(effect > 0.05, "the damping must matter here: {effect}");
    // Reason: the consistent linear element is O(h^2) in the complex response as in the
    // undamped case (frf_paths.rs); a damping matrix of the wrong shape or sign converges to
    // a different response and the ratio collapses towards 1.
    for pair in errors.windows(2) {
        let order = (pair[0] / pair[1]).log2();
        assert!((1.8..=2.2).contains(&order), "order {order}: {errors:?}");
    }
    // Reason: observed ~1e-4 at 32 elements across two modes; 3x margin.
    assert!(errors[2] < 3e-4, "{errors:?}");
}

#[test]
fn the_driving_point_receptance_of_a_damped_shaft_dissipates_at_every_frequency() {
    // Passivity: for a torque T e^{iwt} at the tip the mean power the train absorbs is
    // -(w/2) |T|^2 Im H, so Im H < 0 at every w > 0 whichever damping acts. A sign slip in the
    // wavenumber's damping term or in the element's damping matrix gives Im H > 0 somewhere.
    for (tau, c) in [(0.0, 0.5), (1e-4, 0.0), (1e-4, 0.5)] {
        let m = cantilever(tau, c);
        let omegas: Vec<f64> = (1..=300).map(|i| hz_to_rad_s(i as f64 * 1.7)).collect();
        let w_max = omegas[omegas.len() - 1];
        let mesh = MeshSettings {
            max_element_length_m: f64::INFINITY,
            elements_per_segment: 16,
            mass: MassFormulation::Consistent,
        };
        let fem = FemResponse::new(&m, &mesh);
        let exact = ExactResponse::new(&m, w_max);
        for (path, h) in [
            ("fem", tip_receptance(&m, &fem, &omegas)),
            ("exact", tip_receptance(&m, &exact, &omegas)),
        ] {
            for (w, h) in omegas.iter().zip(&h) {
                assert!(
                    h.im < 0.0,
                    "{path}, tau = {tau}, c = {c}: Im H = {} at {w} rad/s",
                    h.im
                );
            }
        }
    }
}
