//! The unclipped LQR on the linear lab-rig modal model with an ideal torque actuator
//! reproduces its closed-loop poles (issue 13 item 7): the full modal state space (rigid
//! motion included) integrated by classical RK4 under `u = -K z` (z the vibratory states of
//! the simulated state) against `expm((A - B K) t) z0`, and the vibration energy's decay rate
//! against the slowest closed-loop pole.

mod common;

use faer::Mat;

use common::lab_rig;
use tordyn_core::control::linalg::expm;
use tordyn_core::control::lqr::{lqr, LqrWeights, CARE_RESIDUAL_BOUND};
use tordyn_core::control::state_space::StateSpace;
use tordyn_core::modal::reduced::ModalModel;

const MODES: usize = 6;
/// The 0 A viscous coefficient of the RD-2087-01: the passive part always present.
const D_PASSIVE: f64 = 0.2;

fn mul(a: &Mat<f64>, x: &[f64]) -> Vec<f64> {
    (0..a.nrows())
        .map(|i| (0..a.ncols()).map(|j| a[(i, j)] * x[j]).sum())
        .collect()
}

#[test]
fn closed_loop_free_response_follows_the_lqr_poles() {
    let rig = lab_rig();
    let modal = ModalModel::with_modes(&rig, MODES)
        .unwrap()
        .without_static_correction();
    let d = vec![D_PASSIVE; rig.dampers.len()];
    let full = StateSpace::from_modal(&modal, &d, &[]).unwrap();
    let vib = full.vibratory().unwrap();
    let sys = &vib.system;
    let inputs = sys.damper_inputs();
    // 1 mJ of vibration energy weighs as much as 1 N m of damper torque.
    let weights = LqrWeights::from_energy(sys, inputs.len(), 1e-3, 1.0, 0.0).unwrap();
    let design = lqr(sys, &inputs, &weights).unwrap();
    assert!(design.care.residual <= CARE_RESIDUAL_BOUND);
    let open = sys.eigenvalues().unwrap();
    let slowest =
        |l: &[num_complex::Complex64]| l.iter().map(|z| z.re).fold(f64::NEG_INFINITY, f64::max);
    let (sigma_open, sigma_closed) = (slowest(&open), slowest(&design.closed_loop));
    eprintln!(
        "CARE residual {:.1e} ({} sign iterations, {} Newton steps); slowest decay rate open {sigma_open:.2} 1/s, closed {sigma_closed:.2} 1/s",
        design.care.residual, design.care.sign_iterations, design.care.newton_steps
    );
    // The optimal loop adds damping where the passive one is weakest.
    assert!(sigma_closed < sigma_open);

    // Initial state: the static twist under +-5 N m at motor and brake, released at rest.
    let n = full.order();
    let mut x = vec![0.0; n];
    for (m, mode) in modal.modes.iter().enumerate() {
        if !mode.rigid {
            let f = 5.0
                * (mode.station_angle[rig.station("motor").unwrap()]
                    - mode.station_angle[rig.station("brake").unwrap()]);
            x[m] = f / (mode.modal_inertia_kg_m2 * mode.omega_rad_s.powi(2));
        }
    }
    let z0 = mul(&vib.project, &x);
    // Closed loop in full states: x' = A x - B_d K P x.
    let b_d = Mat::<f64>::from_fn(n, inputs.len(), |i, j| full.b[(i, inputs[j])]);
    let a_cl_full = &full.a - &b_d * &design.gain * &vib.project;
    let a_cl = &sys.a
        - &Mat::<f64>::from_fn(sys.order(), inputs.len(), |i, j| sys.b[(i, inputs[j])])
            * &design.gain;
    let fastest = design
        .closed_loop
        .iter()
        .chain(&open)
        .map(|z| z.norm())
        .fold(0.0, f64::max);
    // RK4 at h |lambda|_max = 0.02: local error ~ (0.02)^5 / 120 ~ 3e-11 per step.
    let h = 0.02 / fastest;
    let duration = 6.0 / sigma_closed.abs();
    let steps = (duration / h).ceil() as usize;
    let torque_rows: Vec<usize> = (0..full.outputs.len())
        .filter(|&o| full.outputs[o].unit == "N m")
        .collect();
    let energy = |x: &[f64]| {
        0.5 * mul(&full.energy, x)
            .iter()
            .zip(x)
            .map(|(a, b)| a * b)
            .sum::<f64>()
    };
    let e0 = energy(&x);
    let peak = torque_rows
        .iter()
        .map(|&o| mul(&full.c, &x)[o].abs())
        .fold(0.0, f64::max);
    let mut worst = 0.0f64;
    let checks = 40;
    let mut log_energy = Vec::new();
    for k in 1..=steps {
        let f = |x: &[f64]| mul(&a_cl_full, x);
        let k1 = f(&x);
        let x2: Vec<f64> = x.iter().zip(&k1).map(|(a, b)| a + 0.5 * h * b).collect();
        let k2 = f(&x2);
        let x3: Vec<f64> = x.iter().zip(&k2).map(|(a, b)| a + 0.5 * h * b).collect();
        let k3 = f(&x3);
        let x4: Vec<f64> = x.iter().zip(&k3).map(|(a, b)| a + h * b).collect();
        let k4 = f(&x4);
        for i in 0..n {
            x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
        let t = k as f64 * h;
        log_energy.push((t, energy(&x).ln()));
        if k % (steps / checks) == 0 {
            let z = mul(&expm(&(&a_cl * faer::Scale(t))).unwrap(), &z0);
            let y_ref = mul(&sys.c, &z);
            let y = mul(&full.c, &x);
            for &o in &torque_rows {
                worst = worst.max((y[o] - y_ref[o]).abs() / peak);
            }
        }
    }
    // RK4's global error ~ steps x local ~ 1e-7 of the peak at most; expm's ~1e-13.
    assert!(worst < 1e-6, "RK4 vs expm: {worst:.1e} of the peak torque");
    // Decay: ln E(t) over the last half (the slowest pole dominates by then) has slope
    // 2 sigma_slowest; the ripple of the oscillation averages out over many periods.
    let late: Vec<(f64, f64)> = log_energy[log_energy.len() / 2..].to_vec();
    let nl = late.len() as f64;
    let (mt, me) = late
        .iter()
        .fold((0.0, 0.0), |(a, b), (t, e)| (a + t / nl, b + e / nl));
    let slope = late.iter().map(|(t, e)| (t - mt) * (e - me)).sum::<f64>()
        / late.iter().map(|(t, _)| (t - mt).powi(2)).sum::<f64>();
    let rate_error = (slope / (2.0 * sigma_closed) - 1.0).abs();
    eprintln!(
        "torques RK4 vs expm(A_cl t): worst {worst:.1e} of the peak; energy decay slope {slope:.3} vs 2 sigma {:.3} ({rate_error:.1e}); E drops {:.1e}",
        2.0 * sigma_closed,
        (log_energy.last().unwrap().1 - e0.ln()).exp()
    );
    // The second-slowest pole and the ripple bias the fit by a few per cent at most.
    assert!(
        rate_error < 0.05,
        "decay slope {slope} vs {}",
        2.0 * sigma_closed
    );
}
