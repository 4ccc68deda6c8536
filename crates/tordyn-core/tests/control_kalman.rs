//! The steady-state Kalman filter on the linear lab-rig train (friction off; issue 13 item
//! 7): the truth is the same discrete model driven by seeded process and measurement noise;
//! the filter converges to its modal states, its error covariance over a long run is the
//! DARE's, and without noise its error is `((I - L C) Phi)^k e0`.

mod common;

use faer::Mat;

use common::lab_rig;
use common::normal::Normal;
use tordyn_core::control::kalman::{
    design, friction_intensity, KalmanDesign, KalmanFilter, NoiseModel, DARE_RESIDUAL_BOUND,
};
use tordyn_core::control::state_space::StateSpace;
use tordyn_core::modal::reduced::ModalModel;

const MODES: usize = 4;
const PERIOD_S: f64 = 1e-3;

fn mul(a: &Mat<f64>, x: &[f64]) -> Vec<f64> {
    (0..a.nrows())
        .map(|i| (0..a.ncols()).map(|j| a[(i, j)] * x[j]).sum())
        .collect()
}

/// The vibratory lab-rig model at the 0 A viscous coefficient and its filter on both
/// torque-meters, with the dampers' friction and a brake-torque fluctuation as process noise.
fn rig_filter() -> (StateSpace, Vec<usize>, KalmanDesign) {
    let rig = lab_rig();
    let modal = ModalModel::with_modes(&rig, MODES)
        .unwrap()
        .without_static_correction();
    let d = vec![0.2; rig.dampers.len()];
    let full = StateSpace::from_modal(&modal, &d, &["brake"]).unwrap();
    let sys = full.vibratory().unwrap().system;
    let inputs = sys.damper_inputs();
    let outputs = vec![
        sys.output("torque-meter-I").unwrap(),
        sys.output("torque-meter-II").unwrap(),
    ];
    let mut process: Vec<(usize, f64)> = inputs
        .iter()
        .map(|&k| (k, friction_intensity(0.2, PERIOD_S)))
        .collect();
    process.push((
        sys.input("torque:brake").unwrap(),
        friction_intensity(1.0, PERIOD_S),
    ));
    let noise = NoiseModel {
        process,
        measurement_std: vec![0.05, 0.05],
    };
    let k = design(&sys, &inputs, &outputs, &noise, PERIOD_S).unwrap();
    (sys, inputs, k)
}

/// `S` with `S S' = Q` (symmetric eigen-decomposition; rounding-level negative eigenvalues
/// of a semidefinite Q set to 0).
fn square_root(q: &Mat<f64>) -> Mat<f64> {
    let e = q.self_adjoint_eigen(faer::Side::Lower).unwrap();
    let (u, s) = (e.U(), e.S());
    let n = q.nrows();
    Mat::from_fn(n, n, |i, j| u[(i, j)] * s[j].max(0.0).sqrt())
}

#[test]
fn filter_converges_and_its_error_covariance_is_the_dare_solution() {
    let (sys, _inputs, k) = rig_filter();
    assert!(k.dare.residual <= DARE_RESIDUAL_BOUND);
    let n = sys.order();
    let dsc = &k.discrete;
    let w_root = square_root(&k.process_covariance);
    let r_std: Vec<f64> = (0..dsc.c.nrows())
        .map(|i| k.measurement_covariance[(i, i)].sqrt())
        .collect();
    let radius = k
        .error_eigenvalues
        .iter()
        .map(|z| z.norm())
        .fold(0.0, f64::max);
    let mut rng = Normal::new(0x5EED_0013);
    // Truth starts far away (100 times the steady error in every state), the filter at 0.
    let mut x: Vec<f64> = (0..n).map(|i| 100.0 * k.posterior[(i, i)].sqrt()).collect();
    let mut filter = KalmanFilter::new(&k, &vec![0.0; n]).unwrap();
    let e0: f64 = x.iter().map(|v| v * v).sum::<f64>().sqrt();
    // Settled: the initial error decayed by 1e-6 at the filter's slowest eigenvalue.
    let settle = ((1e-6f64).ln() / radius.ln()).ceil() as usize;
    let samples = 400_000;
    let mut sum_sq = vec![0.0; n];
    let mut truth_sq = vec![0.0; n];
    let mut settled_error = 0.0;
    for step in 0..settle + samples {
        // A known, deterministic damper torque exercises the input path.
        let t = step as f64 * PERIOD_S;
        let u = [0.3 * (60.0 * t).sin(), -0.2 * (110.0 * t).cos()];
        let xi: Vec<f64> = (0..n).map(|_| rng.sample()).collect();
        let w = mul(&w_root, &xi);
        let next: Vec<f64> = (0..n)
            .map(|i| {
                (0..n).map(|j| dsc.phi[(i, j)] * x[j]).sum::<f64>()
                    + (0..2).map(|j| dsc.gamma[(i, j)] * u[j]).sum::<f64>()
                    + w[i]
            })
            .collect();
        x = next;
        let y: Vec<f64> = mul(&dsc.c, &x)
            .iter()
            .zip(&r_std)
            .map(|(v, s)| v + s * rng.sample())
            .collect();
        let est = filter.step(&y, &u).unwrap();
        if step == settle {
            settled_error = x
                .iter()
                .zip(est)
                .map(|(a, b)| (a - b).powi(2))
                .sum::<f64>()
                .sqrt();
        }
        if step >= settle {
            for i in 0..n {
                sum_sq[i] += (x[i] - est[i]).powi(2);
                truth_sq[i] += x[i] * x[i];
            }
        }
    }
    let steady: f64 = (0..n).map(|i| k.posterior[(i, i)]).sum::<f64>().sqrt();
    eprintln!(
        "error {e0:.2e} -> {settled_error:.2e} after {settle} steps (steady rms {steady:.2e}); spectral radius {radius:.4}; DARE residual {:.1e} in {} doublings",
        k.dare.residual, k.dare.iterations
    );
    // Converged: the transient is gone, what is left is the steady error (a chi-like
    // variable of n degrees of freedom: 4 times its rms is far in the tail).
    assert!(settled_error < 4.0 * steady);
    // Monte Carlo: var(mean of e_i^2) = (2 / N) sum_tau gamma_ii(tau)^2 for a Gaussian
    // stationary error with autocovariance gamma(tau) = F^|tau| P+, F = (I - L C) Phi.
    let f = {
        let lc = &k.gain * &dsc.c;
        (Mat::<f64>::identity(n, n) - lc) * &dsc.phi
    };
    let mut gamma = k.posterior.clone();
    let mut sum_rho2 = vec![1.0; n];
    for _ in 0..20_000 {
        gamma = &f * &gamma;
        for i in 0..n {
            sum_rho2[i] += 2.0 * (gamma[(i, i)] / k.posterior[(i, i)]).powi(2);
        }
    }
    let mut worst: f64 = 0.0;
    for i in 0..n {
        let estimate = sum_sq[i] / samples as f64;
        let exact = k.posterior[(i, i)];
        let sigma = (2.0 * sum_rho2[i] / samples as f64).sqrt();
        let dev = (estimate / exact - 1.0).abs();
        worst = worst.max(dev / sigma);
        eprintln!(
            "{:>22}: MC {estimate:.4e} vs P+ {exact:.4e} ({:+.2} %, sigma {:.2} %); error/truth rms {:.3}",
            sys.states[i],
            100.0 * (estimate / exact - 1.0),
            100.0 * sigma,
            (sum_sq[i] / truth_sq[i]).sqrt()
        );
        // 5 sigma: with n = 8 entries, a false alarm below 1e-5 (and the seed is fixed).
        assert!(
            5.0 * sigma < 0.1,
            "{}: too few samples for 10 %",
            sys.states[i]
        );
        assert!(
            dev < 5.0 * sigma,
            "{}: {estimate} vs {exact}",
            sys.states[i]
        );
        // The estimate follows the truth: its error is well below the state's own spread.
        assert!(sum_sq[i] < 0.5 * truth_sq[i], "{}", sys.states[i]);
    }
    eprintln!("worst deviation {worst:.2} sigma");
}

#[test]
fn without_noise_the_error_decays_at_the_filters_eigenvalues() {
    let (sys, _inputs, k) = rig_filter();
    let n = sys.order();
    let dsc = &k.discrete;
    let f = (Mat::<f64>::identity(n, n) - &k.gain * &dsc.c) * &dsc.phi;
    let radius = k
        .error_eigenvalues
        .iter()
        .map(|z| z.norm())
        .fold(0.0, f64::max);
    // Truth at a twisted state, the filter at 0: e0 = x0.
    let x0: Vec<f64> = (0..n)
        .map(|i| k.posterior[(i, i)].sqrt() * (1.0 + i as f64))
        .collect();
    let mut x = x0.clone();
    let mut e = x0.clone();
    let mut filter = KalmanFilter::new(&k, &vec![0.0; n]).unwrap();
    let e0 = x0.iter().map(|v| v * v).sum::<f64>().sqrt();
    let steps = ((1e-8f64).ln() / radius.ln()).ceil() as usize;
    let mut worst = 0.0f64;
    let mut log_norm = Vec::new();
    for _ in 0..steps {
        x = mul(&dsc.phi, &x);
        let y = mul(&dsc.c, &x);
        let est = filter.step(&y, &[0.0, 0.0]).unwrap();
        e = mul(&f, &e);
        let err: Vec<f64> = x.iter().zip(est).map(|(a, b)| a - b).collect();
        let dev = err
            .iter()
            .zip(&e)
            .map(|(a, b)| (a - b).powi(2))
            .sum::<f64>()
            .sqrt();
        worst = worst.max(dev / e0);
        log_norm.push(err.iter().map(|v| v * v).sum::<f64>().sqrt().ln());
    }
    // The same linear recursion evaluated two ways: rounding accumulates ~eps per step.
    assert!(worst < 1e-10, "filter error vs F^k e0: {worst:.1e}");
    // Rate: ln |e_k| over the last half against ln of the spectral radius per step.
    let late = &log_norm[steps / 2..];
    let nl = late.len() as f64;
    let slope = (late[late.len() - 1] - late[0]) / (nl - 1.0);
    let rate_error = (slope / radius.ln() - 1.0).abs();
    eprintln!(
        "error = F^k e0 to {worst:.1e}; decay per step {:.5} vs radius {radius:.5} ({rate_error:.1e}) over {steps} steps",
        slope.exp()
    );
    // A complex pair at the radius beats: its envelope sets the slope; over many periods
    // the endpoints' phase error is a few per cent of the total decay at most.
    assert!(rate_error < 0.05, "{slope} vs {}", radius.ln());
}
