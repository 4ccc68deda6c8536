//! FEM natural frequencies against closed forms (physics-notes §1-2).
//!
//! Tolerances are the leading discretization error of linear elements, `(k h)^2 / 24`
//! relative, with a factor 1.2 for the next term: a defect larger than discretization fails.

mod common;

use common::*;
use std::f64::consts::PI;
use tordyn_core::model::MassFormulation;

#[test]
fn free_free_shaft_matches_n_c_over_2l() {
    let (l, n_el) = (1.2, 400);
    let m = model(&uniform_shaft(l, 0.03, 0.0, 0.0, false));
    let f = frequencies_hz(&m, n_el, MassFormulation::Consistent, 6);
    let c = steel_wave_speed();
    assert!(f[0].abs() < 1e-6, "rigid mode at {} Hz", f[0]);
    for (n, &f_n) in f.iter().enumerate().skip(1) {
        let exact = n as f64 * c / (2.0 * l);
        let rel = (f_n - exact) / exact;
        let bound = 1.2 * fem_error_bound(exact, c, l / n_el as f64);
        assert!(
            rel > 0.0 && rel < bound,
            "mode {n}: {f_n} vs {exact} Hz, rel {rel:e} bound {bound:e}"
        );
    }
}

#[test]
fn fixed_free_shaft_matches_odd_quarter_waves() {
    let (l, n_el) = (0.8, 400);
    let m = model(&uniform_shaft(l, 0.02, 0.0, 0.0, true));
    let f = frequencies_hz(&m, n_el, MassFormulation::Consistent, 5);
    let c = steel_wave_speed();
    for n in 1..=5 {
        let exact = (2 * n - 1) as f64 * c / (4.0 * l);
        let rel = (f[n - 1] - exact) / exact;
        let bound = 1.2 * fem_error_bound(exact, c, l / n_el as f64);
        assert!(
            rel > 0.0 && rel < bound,
            "mode {n}: {} vs {exact} Hz, rel {rel:e}",
            f[n - 1]
        );
    }
}

#[test]
fn shaft_with_end_disks_matches_transcendental_equation() {
    // (mu1 mu2 lambda^2 - 1) sin(lambda) - (mu1 + mu2) lambda cos(lambda) = 0, lambda = w L / c.
    let (l, d, n_el): (f64, f64, usize) = (0.9, 0.025, 600);
    let js = RHO_KG_M3 * PI * d.powi(4) / 32.0 * l;
    let (j1, j2) = (0.8 * js, 2.5 * js);
    let (mu1, mu2) = (j1 / js, j2 / js);
    let eq = |lam: f64| (mu1 * mu2 * lam * lam - 1.0) * lam.sin() - (mu1 + mu2) * lam * lam.cos();
    let lambdas = roots(eq, 1e-6, 3.0 * PI, 30000);
    assert!(lambdas.len() >= 3);
    let m = model(&uniform_shaft(l, d, j1, j2, false));
    let f = frequencies_hz(&m, n_el, MassFormulation::Consistent, 4);
    let c = steel_wave_speed();
    for (i, lam) in lambdas.iter().take(3).enumerate() {
        let exact = lam * c / (2.0 * PI * l);
        let rel = ((f[i + 1] - exact) / exact).abs();
        let bound = 1.2 * fem_error_bound(exact, c, l / n_el as f64);
        assert!(
            rel < bound,
            "mode {}: {} vs {exact} Hz, rel {rel:e}",
            i + 1,
            f[i + 1]
        );
    }
}

#[test]
fn two_inertia_chain_matches_closed_form() {
    let (j1, j2, k): (f64, f64, f64) = (0.03, 0.012, 4.0e4);
    let m = model(&inertia_chain(&[j1, j2], &[k]));
    let f = frequencies_hz(&m, 1, MassFormulation::Consistent, 2);
    let exact = (k * (j1 + j2) / (j1 * j2)).sqrt() / (2.0 * PI);
    assert!(f[0].abs() < 1e-6);
    assert!(
        ((f[1] - exact) / exact).abs() < 1e-12,
        "{} vs {exact}",
        f[1]
    );
}

#[test]
fn three_inertia_chain_matches_closed_form() {
    // J1 J2 J3 w^4 - [k1 J3 (J1 + J2) + k2 J1 (J2 + J3)] w^2 + k1 k2 (J1 + J2 + J3) = 0.
    let (j1, j2, j3, k1, k2): (f64, f64, f64, f64, f64) = (0.02, 0.005, 0.04, 3.0e4, 1.2e4);
    let a = j1 * j2 * j3;
    let b = -(k1 * j3 * (j1 + j2) + k2 * j1 * (j2 + j3));
    let c = k1 * k2 * (j1 + j2 + j3);
    let disc = (b * b - 4.0 * a * c).sqrt();
    let exact = [
        ((-b - disc) / (2.0 * a)).sqrt() / (2.0 * PI),
        ((-b + disc) / (2.0 * a)).sqrt() / (2.0 * PI),
    ];
    let m = model(&inertia_chain(&[j1, j2, j3], &[k1, k2]));
    let f = frequencies_hz(&m, 1, MassFormulation::Consistent, 3);
    for i in 0..2 {
        assert!(
            ((f[i + 1] - exact[i]) / exact[i]).abs() < 1e-12,
            "mode {}: {} vs {}",
            i + 2,
            f[i + 1],
            exact[i]
        );
    }
}

/// Observed order p = log2(e(h) / e(h/2)) of the FEM error against the closed form, for the
/// first three elastic modes of a free-free shaft.
fn convergence_orders(mass: MassFormulation) -> Vec<(f64, f64)> {
    let l = 1.0;
    let m = model(&uniform_shaft(l, 0.03, 0.0, 0.0, false));
    let c = steel_wave_speed();
    let meshes = [40, 80, 160];
    let f: Vec<Vec<f64>> = meshes
        .iter()
        .map(|&n| frequencies_hz(&m, n, mass, 4))
        .collect();
    (1..4)
        .map(|n| {
            let exact = n as f64 * c / (2.0 * l);
            let e: Vec<f64> = f.iter().map(|fs| (fs[n] - exact) / exact).collect();
            ((e[0] / e[1]).log2(), (e[1] / e[2]).log2().copysign(e[2]))
        })
        .collect()
}

#[test]
fn consistent_mass_converges_at_second_order_from_above() {
    for (n, (p1, p2)) in convergence_orders(MassFormulation::Consistent)
        .into_iter()
        .enumerate()
    {
        assert!(
            (1.9..=2.1).contains(&p1) && (1.9..=2.1).contains(&p2),
            "mode {}: orders {p1}, {p2}",
            n + 1
        );
    }
}

#[test]
fn lumped_mass_converges_at_second_order_from_below() {
    for (n, (p1, p2)) in convergence_orders(MassFormulation::Lumped)
        .into_iter()
        .enumerate()
    {
        // Negative error (from below) makes the signed second order negative.
        assert!(
            (1.9..=2.1).contains(&p1) && (-2.1..=-1.9).contains(&p2),
            "mode {}: orders {p1}, {p2}",
            n + 1
        );
    }
}

/// `pi (d_o^4 - d_i^4) / 32` by hand: solid 20 mm, pi 1.6e-7 / 32 = 1.570796e-8 m^4; tube
/// 40/20 mm, pi 2.4e-6 / 32 = 2.356194e-7 m^4.
const J_SOLID_20MM_M4: f64 = 1.570_796_326_794_896_6e-8;
const J_TUBE_40_20MM_M4: f64 = 2.356_194_490_192_344_8e-7;

#[test]
fn polar_moment_of_solid_and_hollow_sections_matches_hand_values() {
    use tordyn_core::element::tube_polar_moment_m4;
    for (d_o, d_i, hand) in [
        (0.02, 0.0, J_SOLID_20MM_M4),
        (0.04, 0.02, J_TUBE_40_20MM_M4),
    ] {
        let j = tube_polar_moment_m4(d_o, d_i);
        // Reason: one expression in f64, rounding only (observed <= 2e-16).
        assert!(
            ((j - hand) / hand).abs() < 1e-14,
            "{d_o}/{d_i}: {j:e} vs {hand:e}"
        );
    }
}

/// A hollow shaft between two disks, given by its diameters: the frequencies of the
/// transcendental equation (physics-notes §1) with `J_s = rho J_E L` from the hand value of J_E,
/// and the same train given by `polar_moment_m4` directly. The bare-shaft frequencies depend on
/// G / rho only; here J_E sets the shaft's stiffness against the disks.
#[test]
fn hollow_shaft_between_disks_matches_the_closed_form_with_the_hand_polar_moment() {
    let (l, n_el): (f64, usize) = (0.5, 400);
    let js = RHO_KG_M3 * J_TUBE_40_20MM_M4 * l;
    let (j1, j2) = (3.0 * js, 1.5 * js);
    let (mu1, mu2) = (j1 / js, j2 / js);
    let eq = |lam: f64| (mu1 * mu2 * lam * lam - 1.0) * lam.sin() - (mu1 + mu2) * lam * lam.cos();
    let lambdas = roots(eq, 1e-6, 3.0 * PI, 30000);
    let section = |by_diameter: bool| {
        if by_diameter {
            "outer_diameter_m = 0.04\ninner_diameter_m = 0.02\n".to_string()
        } else {
            format!("polar_moment_m4 = {J_TUBE_40_20MM_M4:e}\n")
        }
    };
    let c = steel_wave_speed();
    for by_diameter in [true, false] {
        let text = format!(
            "[[material]]\nname = \"steel\"\nshear_modulus_pa = {G_PA:e}\ndensity_kg_m3 = {RHO_KG_M3}\n\
             [[station]]\nname = \"a\"\n[[station]]\nname = \"b\"\n\
             [[shaft]]\nname = \"s\"\nfrom = \"a\"\nto = \"b\"\nlength_m = {l}\n{}material = \"steel\"\n\
             [[rigid_body]]\nname = \"disk-a\"\nstation = \"a\"\ninertia_kg_m2 = {j1:e}\n\
             [[rigid_body]]\nname = \"disk-b\"\nstation = \"b\"\ninertia_kg_m2 = {j2:e}\n",
            section(by_diameter)
        );
        let f = frequencies_hz(&model(&text), n_el, MassFormulation::Consistent, 4);
        for (i, lam) in lambdas.iter().take(3).enumerate() {
            let exact = lam * c / (2.0 * PI * l);
            let rel = ((f[i + 1] - exact) / exact).abs();
            // Reason: as the other shaft tests, the linear element's (k h)^2 / 24 with 1.2 for
            // the next term.
            let bound = 1.2 * fem_error_bound(exact, c, l / n_el as f64);
            eprintln!("by diameter {by_diameter}, mode {}: {} vs {exact} Hz, rel {rel:.2e} (bound {bound:.2e})", i + 1, f[i + 1]);
            assert!(
                rel < bound,
                "mode {}: {} vs {exact} Hz, rel {rel:e}",
                i + 1,
                f[i + 1]
            );
        }
    }
}
