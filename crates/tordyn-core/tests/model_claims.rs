//! Model-file features against closed forms: external damping (rigid body and shaft),
//! inertia layers and `polar_moment_m4`.

mod common;

use common::{model, steel_wave_speed, G_PA, RHO_KG_M3};
use std::f64::consts::PI;
use tordyn_core::modal::{analyze_modes, ModeOptions, StructuralModel};
use tordyn_core::Model;

fn modes(m: &Model, structure: StructuralModel, count: usize) -> Vec<tordyn_core::modal::Mode> {
    let opts = ModeOptions {
        structure,
        count,
        damped: true,
        ..ModeOptions::default()
    };
    analyze_modes(m, &opts).unwrap().modes
}

/// Disk J on a grounded massless spring k with external damping c at the disk: one mode,
/// zeta = c / (2 sqrt(k J)), damped frequency f_n sqrt(1 - zeta^2).
#[test]
fn rigid_body_external_damping_gives_the_single_dof_damping_ratio() {
    let (j, k, c): (f64, f64, f64) = (0.05, 1000.0, 0.5);
    let m = model(&format!(
        "[[station]]\nname = \"g\"\nfixed = true\n[[station]]\nname = \"b\"\n\
         [[coupling]]\nname = \"k\"\nfrom = \"g\"\nto = \"b\"\nstiffness_nm_per_rad = {k}\n\
         [[rigid_body]]\nname = \"disk\"\nstation = \"b\"\ninertia_kg_m2 = {j}\nexternal_damping_nms_per_rad = {c}\n"
    ));
    let zeta = c / (2.0 * (k * j).sqrt());
    let fn_hz = (k / j).sqrt() / (2.0 * PI);
    for structure in [StructuralModel::Fem, StructuralModel::Hybrid] {
        let mode = &modes(&m, structure, 1)[0];
        let (z, fd) = (
            mode.damping_ratio.unwrap(),
            mode.damped_frequency_hz.unwrap(),
        );
        eprintln!("{structure:?}: zeta {z:.12} (closed form {zeta:.12}), f_d {fd:.9} Hz");
        // Reason: no shaft, so both models are exact: only the eigensolver's rounding remains.
        assert!((z - zeta).abs() < 1e-9 * zeta, "{z} vs {zeta}");
        let fd_exact = fn_hz * (1.0 - zeta * zeta).sqrt();
        assert!(
            (fd - fd_exact).abs() < 1e-9 * fd_exact,
            "{fd} vs {fd_exact}"
        );
    }
}

/// Shaft external damping distributed like the inertia, c' = alpha rho J_p, is mass-
/// proportional damping: every mode of the fixed-free shaft has zeta_n = alpha / (2 w_n),
/// w_n its own undamped frequency (exact for the FEM matrices, whose C has M's shape, and for
/// the continuous shaft).
#[test]
fn shaft_external_damping_is_mass_proportional_with_zeta_alpha_over_two_omega() {
    let (l, d, alpha): (f64, f64, f64) = (1.0, 0.03, 40.0);
    let jp = PI * d.powi(4) / 32.0;
    let cprime = alpha * RHO_KG_M3 * jp;
    let text = common::uniform_shaft(l, d, 0.0, 0.0, true).replace(
        "material = \"steel\"\n",
        &format!("material = \"steel\"\nexternal_damping_nms_per_rad_m = {cprime:e}\n"),
    );
    let m = model(&text);
    for structure in [StructuralModel::Fem, StructuralModel::Hybrid] {
        let ms = modes(&m, structure, 3);
        for mode in &ms {
            let w = 2.0 * PI * mode.frequency_hz;
            let zeta = alpha / (2.0 * w);
            let z = mode.damping_ratio.unwrap();
            eprintln!(
                "{structure:?} mode {} at {:.3} Hz: zeta {z:.10e} vs alpha/(2w) {zeta:.10e}",
                mode.index, mode.frequency_hz
            );
            // Reason: exact identity for both models (C = alpha M); rounding only (1e-8 leaves
            // room for the hybrid model's complex root search).
            assert!((z - zeta).abs() < 1e-8 * zeta, "{z} vs {zeta}");
        }
        // The fixed-free shaft's undamped frequencies stay (2n - 1) c / (4 L).
        // Reason: hybrid exact; FEM's (k h)^2 / 24 on the default mesh (observed 2.6e-4), so 1e-3.
        let f1 = steel_wave_speed() / (4.0 * l);
        assert!((ms[0].frequency_hz - f1).abs() < 1e-3 * f1);
    }
}

/// Free-free uniform shaft with an inertia layer: f_n = n c / (2 L),
/// c = sqrt(G J_E / (rho J_E + mu)), mu = rho J_I (inertia_layer_m4) or given per metre
/// (inertia_layer_kg_m2_per_m); the layer adds inertia and no stiffness.
#[test]
fn inertia_layers_lower_the_free_free_frequencies_by_the_closed_form() {
    let (l, d): (f64, f64) = (1.0, 0.04);
    let je = PI * d.powi(4) / 32.0;
    let ji = 0.6 * je;
    for key in [
        format!("inertia_layer_m4 = {ji:e}"),
        format!("inertia_layer_kg_m2_per_m = {:e}", RHO_KG_M3 * ji),
        // `polar_moment_m4` in place of the diameter: the same shaft.
        format!("inertia_layer_m4 = {ji:e}\npolar_moment_m4 = {je:e}"),
    ] {
        let mut text = common::uniform_shaft(l, d, 0.0, 0.0, false).replace(
            "material = \"steel\"\n",
            &format!("material = \"steel\"\n{key}\n"),
        );
        if key.contains("polar_moment_m4") {
            text = text.replace(&format!("outer_diameter_m = {d}\n"), "");
        }
        let m = model(&text);
        let c = (G_PA * je / (RHO_KG_M3 * (je + ji))).sqrt();
        let ms = modes(&m, StructuralModel::Hybrid, 4);
        assert!(ms[0].rigid);
        for (n, mode) in ms.iter().enumerate().skip(1) {
            let f = n as f64 * c / (2.0 * l);
            eprintln!("{key}: mode {n}: {:.6} Hz vs {f:.6} Hz", mode.frequency_hz);
            // Reason: the hybrid model is exact for a uniform shaft: root-finding rounding only.
            // Without the layer the frequency would be 26 % higher (sqrt(1.6)).
            assert!(
                (mode.frequency_hz - f).abs() < 1e-8 * f,
                "{} vs {f}",
                mode.frequency_hz
            );
        }
    }
}

/// Fixed-free uniform shaft (fixed at `a`, x = 0), torque T at the free end `b` (x = L):
/// theta(x) = A sin(k x), so the transmitted torque at x is T cos(k x) / cos(k L). A torque
/// sensor's `position_m` must pick that x; the exact (hybrid) path has no discretization error.
#[test]
fn torque_sensor_position_follows_the_eigenfunction_derivative() {
    use tordyn_core::frequency_response::{evaluator, Path};
    let (l, d): (f64, f64) = (1.0, 0.03);
    let k_l = 1.2; // k L: below the first resonance (pi / 2), cos(k x) varies by 2.8x on the shaft
    let w = k_l / l * steel_wave_speed();
    for x in [0.0, 0.3, 0.75, 1.0] {
        let text = common::uniform_shaft(l, d, 0.0, 0.0, true)
            + &format!(
                "[[sensor]]\nname = \"t\"\nkind = \"torque\"\nelement = \"s\"\nposition_m = {x}\n"
            );
        let m = model(&text);
        let kind = &m.sensor("t").unwrap().kind;
        let h = evaluator(&m, Path::Exact, 2000.0)
            .unwrap()
            .response(m.station("b").unwrap(), kind, &[], w)
            .unwrap();
        let want = (k_l * x / l).cos() / k_l.cos();
        eprintln!("x = {x} m: H = {h:.12} vs cos(kx)/cos(kL) = {want:.12}");
        // Reason: exact dynamic stiffness, undamped: rounding only (the phase must be 0).
        assert!(
            (h.re - want).abs() < 1e-9 * want && h.im.abs() < 1e-9,
            "{h} vs {want}"
        );
    }
}

/// The speed FRF is i w times the angle FRF at the same station (an exact identity), at and
/// away from a resonance, on every path.
#[test]
fn speed_frf_is_i_omega_times_the_angle_frf() {
    use num_complex::Complex64;
    use tordyn_core::frequency_response::{evaluator, Path};
    use tordyn_core::model::SensorKind;
    let m = common::lab_rig();
    let brake = m.station("brake").unwrap();
    for path in [Path::Fem, Path::Exact, Path::Modal] {
        let e = evaluator(&m, path, 150.0).unwrap();
        for station in [m.station("disk-1").unwrap(), brake] {
            for f in [20.0, 54.4, 112.7] {
                let w = 2.0 * PI * f;
                let r = |kind: SensorKind| e.response(brake, &kind, &[1.3, 1.3], w).unwrap();
                let angle = r(SensorKind::Angle { station });
                let speed = r(SensorKind::Speed { station });
                let err = (speed - Complex64::new(0.0, w) * angle).norm() / speed.norm();
                eprintln!("{path:?} station {station:?} {f} Hz: relative {err:.2e}");
                // Reason: one response multiplied by i w: rounding only (observed <= 8.5e-15), so 1e-13.
                assert!(
                    err < 1e-12,
                    "{path:?} {f} Hz: {speed} vs i w {angle} ({err:e})"
                );
            }
        }
    }
}
