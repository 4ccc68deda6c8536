//! The state space of the modal model (control/state_space.rs) against tordyn's own modal
//! frequency response and damped modes on the lab rig.

mod common;

use faer::linalg::solvers::Solve;
use faer::Mat;
use num_complex::Complex64;

use common::lab_rig;
use tordyn_core::control::root_locus::oscillatory_roots;
use tordyn_core::control::state_space::StateSpace;
use tordyn_core::frequency_response::Response;
use tordyn_core::modal::reduced::{ModalMatrices, ModalModel};

const MODES: usize = 6;
const D: f64 = 1.2;

/// Newton's method on the quadratic eigenproblem `(l^2 M + l C + K) x = 0` from `l0` (Ruhe
/// 1973, the method of modal/damped.rs, here on the dense modal matrices): independent of
/// the first-order form and of faer's eigensolver.
fn quadratic_eigenvalue(m: &ModalMatrices, l0: Complex64) -> Complex64 {
    let n = m.mass.len();
    let q = |l: Complex64| {
        Mat::<Complex64>::from_fn(n, n, |i, j| {
            l * l * m.mass[i][j] + l * m.damping[i][j] + m.stiffness[i][j]
        })
    };
    let dq = |l: Complex64| {
        Mat::<Complex64>::from_fn(n, n, |i, j| 2.0 * l * m.mass[i][j] + m.damping[i][j])
    };
    // Start vector: the inverse-iteration solve at l0 picks the nearby mode.
    let ones = Mat::<Complex64>::from_fn(n, 1, |_, _| Complex64::new(1.0, 0.0));
    let mut x = q(l0 * (1.0 + 1e-7)).partial_piv_lu().solve(&ones);
    let mut l = l0;
    for _ in 0..50 {
        let v = x.clone();
        let u = q(l).partial_piv_lu().solve(&(dq(l) * &x));
        let vu: Complex64 = (0..n).map(|i| v[(i, 0)].conj() * u[(i, 0)]).sum();
        let vx: Complex64 = (0..n).map(|i| v[(i, 0)].conj() * x[(i, 0)]).sum();
        let step = vx / vu;
        l -= step;
        let norm = (0..n).map(|i| u[(i, 0)].norm_sqr()).sum::<f64>().sqrt();
        x = Mat::from_fn(n, 1, |i, _| u[(i, 0)] / norm);
        if step.norm() <= 1e-15 * l.norm() {
            break;
        }
    }
    l
}

#[test]
fn frequency_response_equals_the_modal_frf_at_both_resonances() {
    let rig = lab_rig();
    let modal = ModalModel::with_modes(&rig, MODES)
        .unwrap()
        .without_static_correction();
    let d = vec![D; rig.dampers.len()];
    let ss = StateSpace::from_modal(&modal, &d, &["brake", "motor"]).unwrap();
    assert_eq!(ss.order(), 2 * MODES + 2);
    // The damped resonances of this system (both lowest oscillatory roots).
    let roots = oscillatory_roots(&modal.matrices(&d));
    let w1 = roots[0].im;
    let w2 = roots[1].im;
    let mut worst = (0.0f64, 0.0f64);
    for sensor in [
        "torque-meter-I",
        "torque-meter-II",
        "mid-train",
        "motor-speed",
    ] {
        let kind = rig.sensor(sensor).unwrap().kind;
        let out = ss.output(sensor).unwrap();
        for input in ["brake", "motor"] {
            let station = rig.station(input).unwrap();
            let col = ss.input(&format!("torque:{input}")).unwrap();
            for w in [
                0.3 * w1,
                w1,
                0.999 * w1,
                0.5 * (w1 + w2),
                w2,
                1.001 * w2,
                5.0 * w2,
            ] {
                let g = ss.frequency_response(w).unwrap()[(out, col)];
                let reference = modal.response(station, &kind, &d, w).unwrap();
                let ratio = g / reference;
                let (mag, phase) = (ratio.norm().ln().abs(), ratio.arg().abs());
                worst = (worst.0.max(mag), worst.1.max(phase));
                // Both evaluate eq. (3.4) exactly, by different algebra (a first-order
                // solve vs. the rings condensed into impedances): rounding times the
                // resonance amplification (~1/zeta ~ 1e2) stays far below 1e-9.
                assert!(
                    mag < 1e-9 && phase < 1e-9,
                    "{sensor} <- {input} at {w} rad/s: {g} vs {reference}"
                );
            }
        }
    }
    eprintln!(
        "state space vs modal FRF: worst |ln|ratio|| {:.1e}, |phase| {:.1e} rad",
        worst.0, worst.1
    );
}

#[test]
fn eigenvalues_are_the_damped_modes_and_the_free_train_has_a_double_zero() {
    let rig = lab_rig();
    let modal = ModalModel::with_modes(&rig, MODES).unwrap();
    let d = vec![D; rig.dampers.len()];
    let ss = StateSpace::from_modal(&modal, &d, &[]).unwrap();
    let mats = modal.matrices(&d);
    let scale = ss.a.norm_max();
    let lambdas = ss.eigenvalues().unwrap();
    // Rigid rotation: two roots at zero, split by rounding of the Jordan block to
    // ~sqrt(eps |A|) at most.
    let zeros = lambdas
        .iter()
        .filter(|l| l.norm() < 1e-6 * scale.sqrt())
        .count();
    assert_eq!(zeros, 2, "{lambdas:?}");
    let mut worst = 0.0f64;
    for l in lambdas.iter().filter(|l| l.norm() >= 1e-6 * scale.sqrt()) {
        let refined = quadratic_eigenvalue(&mats, *l);
        let err = (refined - l).norm() / l.norm();
        worst = worst.max(err);
        // A well-separated simple eigenvalue of the balanced A from a backward-stable QR:
        // error ~ eps times its condition number (lightly coupled modes: ~1e-15 measured);
        // unbalanced it was eps |A| / |lambda| ~ 2e-10, which 1e-9 would still admit.
        assert!(err < 1e-9, "{l} vs {refined}");
    }
    // The oscillatory ones are tordyn's damped modes of the modal model (root locus).
    let oscillatory = oscillatory_roots(&mats);
    for r in &oscillatory {
        let nearest = lambdas
            .iter()
            .map(|l| (l - r).norm())
            .fold(f64::INFINITY, f64::min);
        assert!(nearest < 1e-9 * r.norm(), "{r}: {nearest}");
    }
    eprintln!(
        "eigenvalues vs quadratic-problem Newton: worst relative {worst:.1e}; {} oscillatory roots matched",
        oscillatory.len()
    );
}

#[test]
fn vibratory_part_removes_exactly_the_rigid_motion() {
    let rig = lab_rig();
    let modal = ModalModel::with_modes(&rig, MODES)
        .unwrap()
        .without_static_correction();
    let d = vec![D; rig.dampers.len()];
    let ss = StateSpace::from_modal(&modal, &d, &["brake"]).unwrap();
    let vib = ss.vibratory().unwrap();
    let sys = &vib.system;
    assert_eq!(sys.order(), ss.order() - 2);
    // project * expand = I.
    let pe = &vib.project * &vib.expand;
    let id = Mat::<f64>::identity(sys.order(), sys.order());
    assert!((&pe - &id).norm_max() < 1e-14);
    // Spectrum: the full one without its two zeros.
    let full = ss.eigenvalues().unwrap();
    let reduced = sys.eigenvalues().unwrap();
    let scale = ss.a.norm_max().sqrt();
    assert!(reduced.iter().all(|l| l.norm() > 1.0), "{reduced:?}");
    for l in full.iter().filter(|l| l.norm() >= 1e-6 * scale) {
        let nearest = reduced
            .iter()
            .map(|r| (r - l).norm())
            .fold(f64::INFINITY, f64::min);
        assert!(nearest < 1e-9 * l.norm(), "{l}: {nearest}");
    }
    // Torques and slips see no rigid motion; a speed sensor reads the vibratory speed, the
    // mean speed T / (j omega J_total) being the rest.
    let j_total: f64 = rig
        .rigid_bodies
        .iter()
        .map(|b| b.inertia_kg_m2)
        .sum::<f64>()
        + rig
            .shafts
            .iter()
            .map(|s| s.inertia_per_length_kg_m() * s.length_m)
            .sum::<f64>()
        + rig
            .dampers
            .iter()
            .map(|d| d.ring_inertia_kg_m2)
            .sum::<f64>();
    let col = ss.input("torque:brake").unwrap();
    for w in [100.0, 342.0, 700.0, 2000.0] {
        let g_full = ss.frequency_response(w).unwrap();
        let g_vib = sys.frequency_response(w).unwrap();
        for (o, out) in ss.outputs.iter().enumerate() {
            let mean = if out.name == "motor-speed" {
                1.0 / Complex64::new(0.0, w * j_total)
            } else {
                Complex64::default()
            };
            let (a, b) = (g_vib[(o, col)] + mean, g_full[(o, col)]);
            // j_total sums the file's inertias: the modal inertia of the rigid mode agrees
            // with it to the hybrid model's quadrature (~1e-12).
            assert!(
                (a - b).norm() < 1e-9 * b.norm(),
                "{} at {w}: {a} vs {b}",
                out.name
            );
        }
    }
}

#[test]
fn damper_torque_fed_back_on_its_slip_is_more_viscous_damping() {
    // The damper input acts +M on the shaft and -M on the ring and the slip output reads
    // shaft minus ring speed: closing M = -dd * slip through them must give exactly the
    // system with d + dd in that damper (eq. 3.4's D_C = d u u').
    let rig = lab_rig();
    let modal = ModalModel::with_modes(&rig, MODES).unwrap();
    let (d, dd) = ([0.2, 0.7], [0.9, 0.35]);
    let base = StateSpace::from_modal(&modal, &d, &[]).unwrap();
    let more = StateSpace::from_modal(&modal, &[d[0] + dd[0], d[1] + dd[1]], &[]).unwrap();
    let mut closed = base.a.clone();
    for (j, damper) in rig.dampers.iter().enumerate() {
        let col = base.input(&format!("damper:{}", damper.name)).unwrap();
        let row = base.output(&format!("slip:{}", damper.name)).unwrap();
        for i in 0..base.order() {
            for k in 0..base.order() {
                closed[(i, k)] -= dd[j] * base.b[(i, col)] * base.c[(row, k)];
            }
        }
    }
    let err = (&closed - &more.a).norm_max() / more.a.norm_max();
    // Entries d u_a u_b / J summed in a different order: rounding only.
    assert!(err < 1e-14, "{err:.1e}");
}
