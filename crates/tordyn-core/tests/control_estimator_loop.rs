//! The shared modal Kalman estimator inside the sampled loop (issue 13 item 7): on the linear
//! train (friction off, rings viscous at the design current 0 A, the modal structure with the
//! filter's own modes) under the resonant brake torque, which the filter does not know, its
//! error on the torques (the unmeasured mid-train one included) and the ring slips is the
//! steady response of its linear error recursion to that torque; with seeded measurement
//! noise the error's random part has the covariance of that recursion driven by the noise.

mod loop_rig;

use faer::linalg::solvers::Solve;
use faer::Mat;
use num_complex::Complex64;

use loop_rig::{case, options, rig_with_speeds, F1_HZ};
use tordyn_core::control::linalg::expm;
use tordyn_core::control::{
    EstimatorSettings, LoopSettings, MeanRemoval, Measurement, ModalEstimator, Sample, Strategy,
};
use tordyn_core::integration::modal::ModalStructure;
use tordyn_core::integration::simulate_controlled;
use tordyn_core::modal::reduced::ModalModel;

const MODES: usize = 4;
const AMPLITUDE_NM: f64 = 2.5;
/// Outputs compared: the measured torques, the unmeasured one, the slips.
const OUTPUTS: [&str; 5] = [
    "torque-meter-I",
    "torque-meter-II",
    "mid-train",
    "slip:MR-damper-1",
    "slip:MR-damper-2",
];

/// The estimator at 0 A: records its estimate of every compared output.
struct Probe {
    est: ModalEstimator,
    rows: Vec<Vec<f64>>,
}

impl Strategy for Probe {
    fn name(&self) -> &'static str {
        "probe"
    }
    fn reset(&mut self) {
        self.est.reset();
    }
    fn update(&mut self, sample: &Sample<'_>, out: &mut [f64]) {
        self.est.update(sample);
        out.fill(0.0);
    }
    fn diagnostic_names(&self) -> Vec<String> {
        OUTPUTS.iter().map(|s| s.to_string()).collect()
    }
    fn diagnostics(&self, out: &mut [f64]) {
        let x = self.est.estimate();
        for (o, row) in out.iter_mut().zip(&self.rows) {
            *o = row.iter().zip(x).map(|(a, b)| a * b).sum();
        }
    }
}

/// Amplitude and phase of `a cos(w t) + b sin(w t)` fitted by least squares, and the residual.
fn fit(t: &[f64], v: &[f64], w: f64) -> (Complex64, Vec<f64>) {
    let (mut cc, mut cs, mut ss, mut vc, mut vs) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for (&t, &v) in t.iter().zip(v) {
        let (c, s) = ((w * t).cos(), (w * t).sin());
        cc += c * c;
        cs += c * s;
        ss += s * s;
        vc += v * c;
        vs += v * s;
    }
    let det = cc * ss - cs * cs;
    let a = (vc * ss - vs * cs) / det;
    let b = (vs * cc - vc * cs) / det;
    let residual = t
        .iter()
        .zip(v)
        .map(|(&t, &v)| v - a * (w * t).cos() - b * (w * t).sin())
        .collect();
    // v = Re(z e^{i w t}) with z = a - i b.
    (Complex64::new(a, -b), residual)
}

struct Outcome {
    /// Per output: measured error phasor, predicted phasor, residual rms, predicted rms.
    rows: Vec<(Complex64, Complex64, f64, f64, f64, f64, f64)>,
}

fn run(noise_std: f64) -> Outcome {
    let rig = rig_with_speeds();
    let modal = ModalModel::with_modes(&rig, MODES).unwrap();
    let structure = ModalStructure::new(modal);
    let (e, drives, start) = case(&rig, &structure, false, AMPLITUDE_NM, F1_HZ);
    let sensors = vec!["torque-meter-I".to_string(), "torque-meter-II".to_string()];
    let settings = LoopSettings {
        sensors: sensors.clone(),
        friction: false,
        measurement: vec![
            Measurement {
                noise_std,
                ..Measurement::default()
            };
            2
        ],
        seed: 13,
        ..LoopSettings::default()
    };
    let est = ModalEstimator::new(
        &rig,
        &settings,
        &EstimatorSettings {
            modes: MODES,
            // The ideal drive's harmonic torque has no mean: the operating point is known.
            mean: MeanRemoval::Known {
                values: vec![0.0, 0.0],
            },
            ..EstimatorSettings::default()
        },
        "probe",
    )
    .unwrap();
    let sys = est.system().clone();
    let rows: Vec<Vec<f64>> = OUTPUTS
        .iter()
        .map(|o| {
            let k = sys.output(o).unwrap();
            (0..sys.order()).map(|i| sys.c[(k, i)]).collect()
        })
        .collect();
    let design = est.design().clone();
    let mut probe = Probe { est, rows };
    let duration = 3.0;
    let r = simulate_controlled(
        &rig,
        &structure,
        &e,
        &drives,
        &options(1e-4, duration, start),
        &settings,
        &mut probe,
    )
    .unwrap();
    let h = &r.history;
    // Samples every 10 steps; the filter's transient (spectral radius per sample) is gone
    // after the first second.
    let radius = design
        .error_eigenvalues
        .iter()
        .map(|z| z.norm())
        .fold(0.0, f64::max);
    let skip = 1000;
    assert!(radius.powi(skip as i32) < 1e-8, "radius {radius}");
    let truth_of = |name: &str| -> Vec<f64> {
        match name.strip_prefix("slip:") {
            Some(d) => h.slip_rad_s[rig.dampers.iter().position(|x| x.name == d).unwrap()].clone(),
            None => h.sensors.iter().find(|s| s.0 == name).unwrap().1.clone(),
        }
    };
    // Linear prediction: the brake torque a sin(w t) as an oscillator state o = (sin, cos)
    // appended to the model; over a period x+ = Phi x + G_o o, and the filter's error obeys
    // e+ = (I - L C)(Phi e + G_o o) - L v.
    let n = sys.order();
    let w = 2.0 * std::f64::consts::PI * F1_HZ;
    let ts = 1e-3;
    let brake = sys.input("torque:brake").unwrap();
    let aug = Mat::<f64>::from_fn(n + 2, n + 2, |i, j| match (i < n, j < n) {
        (true, true) => sys.a[(i, j)] * ts,
        (true, false) if j == n => sys.b[(i, brake)] * AMPLITUDE_NM * ts,
        (false, false) if i == n && j == n + 1 => w * ts,
        (false, false) if i == n + 1 && j == n => -w * ts,
        _ => 0.0,
    });
    let ex = expm(&aug).unwrap();
    let c = &design.discrete.c;
    let i_lc = Mat::<f64>::identity(n, n) - &design.gain * c;
    let f = &i_lc * &design.discrete.phi;
    // sin = Re(-i e^{i w t}), cos = Re(e^{i w t}).
    let o_hat = [Complex64::new(0.0, -1.0), Complex64::new(1.0, 0.0)];
    let drive: Vec<Complex64> = (0..n)
        .map(|i| {
            (0..n)
                .map(|k| i_lc[(i, k)] * (o_hat[0] * ex[(k, n)] + o_hat[1] * ex[(k, n + 1)]))
                .sum()
        })
        .collect();
    let z = Complex64::from_polar(1.0, w * ts);
    let lhs = Mat::<Complex64>::from_fn(n, n, |i, j| {
        if i == j {
            z - f[(i, j)]
        } else {
            Complex64::new(-f[(i, j)], 0.0)
        }
    });
    let e_hat = lhs
        .partial_piv_lu()
        .solve(Mat::<Complex64>::from_fn(n, 1, |i, _| drive[i]));
    // Noise part: Sigma = F Sigma F' + L R L', by its series.
    let l = &design.gain;
    let r_cov = Mat::<f64>::from_fn(
        2,
        2,
        |i, j| if i == j { noise_std * noise_std } else { 0.0 },
    );
    let mut term = l * &r_cov * l.transpose();
    let mut sigma = term.clone();
    for _ in 0..5000 {
        term = &f * &term * f.transpose();
        sigma += &term;
    }
    let mut rows = Vec::new();
    for (k, name) in OUTPUTS.iter().enumerate() {
        let truth = truth_of(name);
        let est = &r.diagnostics[k].1;
        let times: Vec<f64> = r.sample_time_s[skip..].to_vec();
        let err: Vec<f64> = (skip..est.len()).map(|j| truth[10 * j] - est[j]).collect();
        let (phasor, residual) = fit(&times, &err, w);
        let row = &probe.rows[k];
        let predicted: Complex64 = (0..n).map(|i| e_hat[(i, 0)] * row[i]).sum();
        let rms = (residual.iter().map(|v| v * v).sum::<f64>() / residual.len() as f64).sqrt();
        let predicted_rms = (0..n)
            .map(|a| row[a] * (0..n).map(|b| sigma[(a, b)] * row[b]).sum::<f64>())
            .sum::<f64>()
            .max(0.0)
            .sqrt();
        let signal = fit(
            &times,
            &truth[10 * skip..]
                .iter()
                .step_by(10)
                .copied()
                .collect::<Vec<_>>(),
            w,
        )
        .0
        .norm();
        // Monte Carlo spread of the residual's rms: var(mean e^2) = (2 / N) sum_tau
        // gamma(tau)^2 for a Gaussian stationary error of autocovariance c F^|tau| Sigma c'.
        let gamma = |m: &Mat<f64>| -> f64 {
            (0..n)
                .map(|a| row[a] * (0..n).map(|b| m[(a, b)] * row[b]).sum::<f64>())
                .sum()
        };
        let g0 = gamma(&sigma).max(f64::MIN_POSITIVE);
        let mut lagged = sigma.clone();
        let mut sum_rho2 = 1.0;
        // Spectral density at w (per sample): the least-squares phasor's noise.
        let mut density = g0;
        for tau in 1..2000 {
            lagged = &f * &lagged;
            let g = gamma(&lagged);
            sum_rho2 += 2.0 * (g / g0).powi(2);
            density += 2.0 * g * (w * ts * tau as f64).cos();
        }
        let count = residual.len() as f64;
        let rms_sigma = 0.5 * (2.0 * sum_rho2 / count).sqrt();
        // Each component of a fitted phasor of N samples has variance 2 S(w) / N.
        let phasor_sigma = (2.0 * density.max(0.0) / count).sqrt() * std::f64::consts::SQRT_2;
        rows.push((
            phasor,
            predicted,
            rms,
            predicted_rms,
            signal,
            rms_sigma,
            phasor_sigma,
        ));
    }
    Outcome { rows }
}

#[test]
fn estimator_in_the_loop_matches_its_linear_error_prediction() {
    for noise_std in [0.0, 0.05] {
        let out = run(noise_std);
        for (name, (got, want, rms, want_rms, signal, rms_sigma, phasor_sigma)) in
            OUTPUTS.iter().zip(&out.rows)
        {
            let mismatch = (got - want).norm() / signal;
            eprintln!(
                "noise {noise_std}: {name:>18}: error amplitude {:.4e} (predicted {:.4e}, signal {signal:.3e}); |measured - predicted| / signal {mismatch:.1e}; random part rms {rms:.3e} (predicted {want_rms:.3e}, MC sigma {:.1} %; phasor noise {phasor_sigma:.1e})",
                got.norm(),
                want.norm(),
                100.0 * rms_sigma
            );
            // Converged: the error left is the filter's response to the torque it does not
            // know, a small fraction of the signal (the design's property; measured <= 1.3 %).
            assert!(
                want.norm() < 0.02 * signal,
                "{name}: predicted error {want}"
            );
            if noise_std == 0.0 {
                // The plant is integrated by the trapezoidal rule at 1e-4 s, the prediction is
                // exact: the step's frequency warping (w h)^2 / 12 = 1e-4 at 54.4 Hz moves
                // the resonant response by ~1e-4 of itself (measured up to 1.6e-4).
                assert!(mismatch < 1e-3, "{name}: {got} vs {want}");
                // Nothing else: no random part without noise (rounding only).
                assert!(*rms < 1e-9 * signal, "{name}: residual {rms}");
            } else {
                // The random part is the noise driven through L and F: its rms within 5
                // Monte Carlo standard deviations of the prediction.
                let dev = (rms / want_rms - 1.0).abs();
                assert!(
                    dev < 5.0 * rms_sigma,
                    "{name}: rms {rms} vs {want_rms} ({dev:.3})"
                );
                assert!(5.0 * rms_sigma < 0.25, "{name}: too few samples");
                // The harmonic part is the noise-free one (the gain differs with R) plus the
                // fit's share of the noise: 5 of its standard deviations (of |z|, both parts).
                assert!(
                    (got - want).norm() < 1e-3 * signal + 5.0 * phasor_sigma,
                    "{name}: {got} vs {want}"
                );
            }
        }
    }
}
