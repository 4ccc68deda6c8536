//! The hybrid model against closed forms (physics-notes §1), orthogonality of its analytic
//! eigenfunctions, and FEM convergence to it.

mod common;

use common::*;
use std::f64::consts::PI;
use tordyn_core::assembly::{HybridModel, RingState};
use tordyn_core::modal::exact::{exact_modes, modal_forms};
use tordyn_core::model::MassFormulation;

fn exact_hz(model: &tordyn_core::Model, rings: RingState, count: usize) -> Vec<f64> {
    let h = HybridModel::new(model, rings);
    exact_modes(&h, count)
        .unwrap()
        .modes
        .iter()
        .map(|m| m.omega_rad_s / (2.0 * PI))
        .collect()
}

#[test]
fn uniform_free_free_and_fixed_free_shafts_to_1e_9() {
    let c = steel_wave_speed();
    let m = model(&uniform_shaft(1.3, 0.03, 0.0, 0.0, false));
    let f = exact_hz(&m, RingState::Free, 8);
    assert_eq!(f[0], 0.0);
    for (n, fn_) in f.iter().enumerate().skip(1) {
        let exact = n as f64 * c / (2.0 * 1.3);
        assert!(
            ((fn_ - exact) / exact).abs() < 1e-9,
            "free-free {n}: {fn_} vs {exact}"
        );
    }
    let m = model(&uniform_shaft(0.7, 0.02, 0.0, 0.0, true));
    let f = exact_hz(&m, RingState::Free, 6);
    for (n, fn_) in f.iter().enumerate() {
        let exact = (2 * n + 1) as f64 * c / (4.0 * 0.7);
        assert!(
            ((fn_ - exact) / exact).abs() < 1e-9,
            "fixed-free {n}: {fn_} vs {exact}"
        );
    }
}

#[test]
fn shaft_with_end_disks_to_1e_9() {
    let (l, d): (f64, f64) = (0.9, 0.025);
    let js = RHO_KG_M3 * PI * d.powi(4) / 32.0 * l;
    let (j1, j2) = (0.8 * js, 2.5 * js);
    let (mu1, mu2) = (j1 / js, j2 / js);
    let eq = |lam: f64| (mu1 * mu2 * lam * lam - 1.0) * lam.sin() - (mu1 + mu2) * lam * lam.cos();
    let lambdas = roots(eq, 1e-6, 6.0 * PI, 60000);
    let f = exact_hz(
        &model(&uniform_shaft(l, d, j1, j2, false)),
        RingState::Free,
        lambdas.len() + 1,
    );
    let c = steel_wave_speed();
    for (i, lam) in lambdas.iter().enumerate() {
        let exact = lam * c / (2.0 * PI * l);
        assert!(
            ((f[i + 1] - exact) / exact).abs() < 1e-9,
            "mode {}: {} vs {exact}",
            i + 1,
            f[i + 1]
        );
    }
}

/// Two equal segments joined at a fixed middle station: every frequency is double, and each
/// segment's clamped-clamped frequencies are natural frequencies with zero station motion.
#[test]
fn coincident_roots_and_element_poles_are_counted_once_each() {
    let text = "[[material]]\nname = \"steel\"\nshear_modulus_pa = 80e9\ndensity_kg_m3 = 7850.0\n\
        [[station]]\nname = \"a\"\nfixed = true\n[[station]]\nname = \"m\"\n[[station]]\nname = \"b\"\nfixed = true\n\
        [[shaft]]\nname = \"s1\"\nfrom = \"a\"\nto = \"m\"\nlength_m = 0.5\nouter_diameter_m = 0.03\nmaterial = \"steel\"\n\
        [[shaft]]\nname = \"s2\"\nfrom = \"m\"\nto = \"b\"\nlength_m = 0.5\nouter_diameter_m = 0.03\nmaterial = \"steel\"\n";
    // Fixed-fixed shaft of length 1 with a free station in the middle: f_n = n c / 2.
    let m = model(text);
    let f = exact_hz(&m, RingState::Free, 8);
    let c = steel_wave_speed();
    for (i, fi) in f.iter().enumerate() {
        let exact = (i + 1) as f64 * c / 2.0;
        assert!(
            ((fi - exact) / exact).abs() < 1e-9,
            "mode {}: {fi} vs {exact}",
            i + 1
        );
    }
}

/// Two equal fixed-free shafts hanging off one fixed station: every frequency is double.
/// Each must be found twice (not once, not three times) with orthogonal eigenfunctions.
#[test]
fn coincident_roots_are_found_twice_with_orthogonal_shapes() {
    let text = "[[material]]\nname = \"steel\"\nshear_modulus_pa = 80e9\ndensity_kg_m3 = 7850.0\n\
        [[station]]\nname = \"a\"\n[[station]]\nname = \"m\"\nfixed = true\n[[station]]\nname = \"b\"\n\
        [[shaft]]\nname = \"s1\"\nfrom = \"a\"\nto = \"m\"\nlength_m = 0.5\nouter_diameter_m = 0.03\nmaterial = \"steel\"\n\
        [[shaft]]\nname = \"s2\"\nfrom = \"m\"\nto = \"b\"\nlength_m = 0.5\nouter_diameter_m = 0.03\nmaterial = \"steel\"\n";
    let m = model(text);
    let h = HybridModel::new(&m, RingState::Free);
    let modes = exact_modes(&h, 6).unwrap().modes;
    let c = steel_wave_speed();
    for (i, mode) in modes.iter().enumerate() {
        let exact = (2 * (i / 2) + 1) as f64 * c / (4.0 * 0.5);
        let f = mode.omega_rad_s / (2.0 * PI);
        assert!(
            ((f - exact) / exact).abs() < 1e-9,
            "mode {}: {f} vs {exact}",
            i + 1
        );
    }
    for pair in modes.chunks(2) {
        let forms = modal_forms(&h, &pair[0], &pair[1]);
        let scale = (pair[0].modal_inertia_kg_m2 * pair[1].modal_inertia_kg_m2).sqrt();
        assert!(
            forms.mass.abs() < 1e-9 * scale,
            "double root shapes not orthogonal: {}",
            forms.mass / scale
        );
    }
}

#[test]
fn eigenfunctions_with_rigid_bodies_are_orthogonal() {
    let rig = lab_rig();
    let h = HybridModel::new(&rig, RingState::Free);
    let modes = exact_modes(&h, 8).unwrap().modes;
    for a in &modes {
        for b in &modes {
            if a.omega_rad_s < b.omega_rad_s {
                let forms = modal_forms(&h, a, b);
                let scale = (a.modal_inertia_kg_m2 * b.modal_inertia_kg_m2).sqrt();
                assert!(
                    forms.mass.abs() < 1e-9 * scale,
                    "mass {} {}: {}",
                    a.omega_rad_s,
                    b.omega_rad_s,
                    forms.mass / scale
                );
                let kscale = scale * a.omega_rad_s.max(1.0) * b.omega_rad_s;
                assert!(
                    forms.stiffness.abs() < 1e-9 * kscale,
                    "stiffness: {}",
                    forms.stiffness / kscale
                );
            }
        }
        // Rayleigh: gamma^2 omega^2 = stiffness form.
        let f = modal_forms(&h, a, a);
        assert!(
            (f.stiffness - a.modal_inertia_kg_m2 * a.omega_rad_s.powi(2)).abs()
                <= 1e-9 * f.stiffness.max(1e-9)
        );
    }
}

/// FEM converges to the exact hybrid frequencies at the measured O(h^2) rate on the lab rig.
#[test]
fn fem_converges_to_hybrid_at_second_order_on_the_lab_rig() {
    let rig = lab_rig();
    let exact = exact_hz(&rig, RingState::Free, 6);
    let meshes = [2, 4, 8];
    let fem: Vec<Vec<f64>> = meshes
        .iter()
        .map(|&n| frequencies_hz(&rig, n, MassFormulation::Consistent, 6))
        .collect();
    for mode in 1..6 {
        let e: Vec<f64> = fem
            .iter()
            .map(|f| (f[mode] - exact[mode]) / exact[mode])
            .collect();
        let p1 = (e[0] / e[1]).log2();
        let p2 = (e[1] / e[2]).log2();
        eprintln!(
            "mode {mode}: exact {:.6} Hz, FEM errors {:.3e} {:.3e} {:.3e}, orders {p1:.3} {p2:.3}",
            exact[mode], e[0], e[1], e[2]
        );
        assert!(
            e.iter().all(|&x| x > 0.0),
            "consistent FEM converges from above"
        );
        assert!((1.9..=2.1).contains(&p2), "mode {mode}: order {p2}");
    }
}
