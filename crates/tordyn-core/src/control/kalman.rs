//! Discrete-time steady-state Kalman filter at the controller's sampling period (physics-notes
//! §6.1: the modal states and ring speeds estimated from the torque-meters, which the rig
//! measures, since the rings' speed is not measured).
//!
//! - Model: the zero-order-hold discretization of a [`StateSpace`] at `Ts`:
//!   `x_k+1 = Phi x_k + Gamma u_k + w_k`, `y_k = C x_k + v_k`, with
//!   `[[Phi, Gamma], [0, I]] = expm([[A, B], [0, 0]] Ts)`.
//! - Process noise: white torques of continuous intensity `W_i` ((N m)^2 s) through chosen
//!   input columns `G` (the dampers' friction M_F sgn(slip), which the linear model leaves
//!   out, and load fluctuations), discretized exactly by Van Loan (1978):
//!   `Q_d = int_0^Ts e^{A t} G W G' e^{A' t} dt`. A friction torque of size M_F whose sign is
//!   unknown from one sample to the next has the low-frequency spectrum of a white noise of
//!   intensity `M_F^2 Ts` ([`friction_intensity`]).
//! - Measurement noise: independent per sensor, `R = diag(sigma_i^2)` per sample.
//! - Gain from the filter's discrete algebraic Riccati equation (DARE) for the a-priori
//!   covariance `P = Phi P Phi' - Phi P C' (C P C' + R)^-1 C P Phi' + Q_d`, solved by the
//!   structure-preserving doubling algorithm (Chu, Fan and Lin 2005): quadratic convergence,
//!   no eigenvector or Schur reordering (faer 0.24 has none), one n x n solve per step.
//!
//! The filter ([`KalmanFilter::step`]) is the current-estimate form: with the input `u_k`
//! held over the last period and the new measurement `y_k+1`,
//! `x- = Phi x + Gamma u`, `x = x- + L (y - C x- - D u)`, `L = P C' (C P C' + R)^-1`. Its
//! error obeys `e_k+1 = (I - L C) (Phi e_k + w_k) - L v_k+1`, of steady covariance
//! `P+ = (I - L C) P`. The step works on buffers made once: no allocation per call.
//!
//! A free train's mean speed is not observable from torques and would make the DARE
//! unsolvable: filter the vibratory system ([`StateSpace::vibratory`]); its speed outputs are
//! relative to the mean speed.

use faer::Mat;
use num_complex::Complex64;

use super::linalg::{
    all_finite, balance, balanced_eigenvalues, expm, frobenius, inverse_and_log_det, symmetrized,
};
use super::state_space::StateSpace;

/// The DARE residual, relative to `||P||_F`, every solution is held to however well
/// conditioned: the doubling iteration converges to ~1e-14 on the lab rig's modal model. An
/// ill-conditioned problem (a MW train's modal states) is held to what its conditioning allows
/// instead ([`attainable_residual`]), reported beside the residual.
pub const DARE_RESIDUAL_BOUND: f64 = 1e-9;
/// Margin of [`attainable_residual`] over the rounding estimate: the estimate is of the
/// order of the error, not a bound.
pub const DARE_RESIDUAL_MARGIN: f64 = 1e3;

/// Why a filter could not be designed or run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum KalmanError {
    #[error("the sampling period must be finite and positive, not {0} s")]
    Period(f64),
    #[error("no {what} column {index} in the state space ({available} available)")]
    Index {
        what: &'static str,
        index: usize,
        available: usize,
    },
    #[error("noise {what} {value} must be finite and {rule}")]
    Noise {
        what: &'static str,
        value: f64,
        rule: &'static str,
    },
    #[error("{found} measurement noise values for {expected} measured outputs")]
    NoiseCount { expected: usize, found: usize },
    #[error("the doubling iteration for the DARE did not converge in {0} steps: (Phi, C) not detectable or the noise does not reach an unstable mode")]
    NoConvergence(usize),
    #[error("the DARE residual {residual:.1e} exceeds {bound:.1e}, what the problem's conditioning allows")]
    Residual { residual: f64, bound: f64 },
    #[error("the filter's error dynamics are not stable (spectral radius {0})")]
    Unstable(f64),
    #[error("a numerical step failed (singular or non-finite matrix)")]
    Numerical,
    #[error("step with {found} {what} values, the filter has {expected}")]
    StepSize {
        what: &'static str,
        expected: usize,
        found: usize,
    },
}

/// The zero-order-hold discretization of chosen inputs and outputs of a state space.
#[derive(Debug, Clone)]
pub struct Discrete {
    pub phi: Mat<f64>,
    /// n x m over the chosen inputs.
    pub gamma: Mat<f64>,
    /// p x n over the chosen outputs.
    pub c: Mat<f64>,
    /// p x m.
    pub d: Mat<f64>,
    pub period_s: f64,
}

/// Zero-order hold of `sys` at `period_s` for the input columns `inputs` and output rows
/// `outputs` (one exponential of the augmented `[[A, B], [0, 0]] Ts`).
pub fn zero_order_hold(
    sys: &StateSpace,
    inputs: &[usize],
    outputs: &[usize],
    period_s: f64,
) -> Result<Discrete, KalmanError> {
    if !(period_s.is_finite() && period_s > 0.0) {
        return Err(KalmanError::Period(period_s));
    }
    check_indices("input", inputs, sys.b.ncols())?;
    check_indices("output", outputs, sys.c.nrows())?;
    let n = sys.order();
    let m = inputs.len();
    let aug = Mat::<f64>::from_fn(n + m, n + m, |i, j| match (i < n, j < n) {
        (true, true) => sys.a[(i, j)] * period_s,
        (true, false) => sys.b[(i, inputs[j - n])] * period_s,
        _ => 0.0,
    });
    let e = expm(&aug).ok_or(KalmanError::Numerical)?;
    Ok(Discrete {
        phi: Mat::from_fn(n, n, |i, j| e[(i, j)]),
        gamma: Mat::from_fn(n, m, |i, j| e[(i, n + j)]),
        c: Mat::from_fn(outputs.len(), n, |i, j| sys.c[(outputs[i], j)]),
        d: Mat::from_fn(outputs.len(), m, |i, j| sys.d[(outputs[i], inputs[j])]),
        period_s,
    })
}

fn check_indices(what: &'static str, idx: &[usize], available: usize) -> Result<(), KalmanError> {
    match idx.iter().find(|&&k| k >= available) {
        Some(&index) => Err(KalmanError::Index {
            what,
            index,
            available,
        }),
        None => Ok(()),
    }
}

/// White-noise intensity, (N m)^2 s, equivalent at low frequency to a torque of size
/// `torque_nm` with a random sign held over each period `period_s` (e.g. a damper's
/// friction M_F, whose sign follows the unmeasured slip).
pub fn friction_intensity(torque_nm: f64, period_s: f64) -> f64 {
    torque_nm * torque_nm * period_s
}

/// Discrete process covariance `Q_d = int_0^Ts e^{A t} G W G' e^{A' t} dt` for white torques
/// of intensities `intensity[i]` ((N m)^2 s) through the input columns `inputs[i]`, by Van
/// Loan's exponential of `[[-A, G W G'], [0, A']] Ts`: `Q_d = F22' F12`.
pub fn process_covariance(
    sys: &StateSpace,
    inputs: &[usize],
    intensity: &[f64],
    period_s: f64,
) -> Result<Mat<f64>, KalmanError> {
    if !(period_s.is_finite() && period_s > 0.0) {
        return Err(KalmanError::Period(period_s));
    }
    check_indices("input", inputs, sys.b.ncols())?;
    if inputs.len() != intensity.len() {
        return Err(KalmanError::NoiseCount {
            expected: inputs.len(),
            found: intensity.len(),
        });
    }
    if let Some(&value) = intensity.iter().find(|w| !(w.is_finite() && **w >= 0.0)) {
        return Err(KalmanError::Noise {
            what: "intensity",
            value,
            rule: ">= 0 (N m)^2 s",
        });
    }
    let n = sys.order();
    let gwg = Mat::<f64>::from_fn(n, n, |i, j| {
        inputs
            .iter()
            .zip(intensity)
            .map(|(&k, w)| sys.b[(i, k)] * w * sys.b[(j, k)])
            .sum()
    });
    let m = Mat::<f64>::from_fn(2 * n, 2 * n, |i, j| match (i < n, j < n) {
        (true, true) => -sys.a[(i, j)] * period_s,
        (true, false) => gwg[(i, j - n)] * period_s,
        (false, true) => 0.0,
        (false, false) => sys.a[(j - n, i - n)] * period_s,
    });
    let f = expm(&m).ok_or(KalmanError::Numerical)?;
    let f12 = Mat::<f64>::from_fn(n, n, |i, j| f[(i, n + j)]);
    let f22t = Mat::<f64>::from_fn(n, n, |i, j| f[(n + j, n + i)]);
    Ok(symmetrized(&(&f22t * &f12)))
}

/// A DARE solution with its check.
#[derive(Debug, Clone)]
pub struct Dare {
    /// A-priori steady error covariance P.
    pub p: Mat<f64>,
    /// `||Phi P Phi' - Phi P C' (C P C' + R)^-1 C P Phi' + Q - P||_F / ||P||_F`.
    pub residual: f64,
    /// The residual this problem's conditioning allows ([`attainable_residual`]), which
    /// `residual` is checked against.
    pub bound: f64,
    /// Largest condition number of the doubling's inverses.
    pub conditioning: f64,
    pub iterations: usize,
}

/// The filter DARE for `(phi, c, q, r)` by doubling (see the module doc), in balanced
/// coordinates ([`balance`] of `phi`), checked against the residual its conditioning allows
/// ([`attainable_residual`]).
pub fn solve_filter_dare(
    phi: &Mat<f64>,
    c: &Mat<f64>,
    q: &Mat<f64>,
    r: &Mat<f64>,
) -> Result<Dare, KalmanError> {
    let n = phi.nrows();
    let p_out = c.nrows();
    let (r_inv, _) = inverse_and_log_det(r).ok_or(KalmanError::Numerical)?;
    // x = T x~: Phi~ = T^-1 Phi T, C~ = C T, Q~ = T^-1 Q T^-1, P = T P~ T.
    let (phi_b, t) = balance(phi);
    let cb = Mat::<f64>::from_fn(p_out, n, |i, j| c[(i, j)] * t[j]);
    let qb = Mat::<f64>::from_fn(n, n, |i, j| q[(i, j)] / (t[i] * t[j]));
    // Dual of the control DARE: A = Phi', G = C' R^-1 C, H = Q.
    let mut a = phi_b.transpose().to_owned();
    let mut g = symmetrized(&(cb.transpose() * &r_inv * &cb));
    let mut h = qb.clone();
    let id = Mat::<f64>::identity(n, n);
    let max_iterations = 60;
    let mut iterations = 0;
    // The largest condition number of the doubling's inverses: it bounds the accuracy of P.
    let mut conditioning = 1.0f64;
    loop {
        iterations += 1;
        if iterations > max_iterations {
            return Err(KalmanError::NoConvergence(max_iterations));
        }
        let w = &id + &g * &h;
        let (w_inv, _) = inverse_and_log_det(&w).ok_or(KalmanError::Numerical)?;
        conditioning = conditioning.max(frobenius(&w) * frobenius(&w_inv) / n as f64);
        let a_w = &a * &w_inv;
        let g_next = symmetrized(&(&g + &a_w * &g * a.transpose()));
        let h_next = symmetrized(&(&h + a.transpose() * &h * &w_inv * &a));
        let a_next = &a_w * &a;
        let change = frobenius(&(&h_next - &h)) / frobenius(&h_next).max(f64::MIN_POSITIVE);
        a = a_next;
        g = g_next;
        h = h_next;
        if !all_finite(&h) {
            return Err(KalmanError::Numerical);
        }
        // H_k approaches P with the error squared each step: stop at the rounding level.
        if change <= 1e-15 || (frobenius(&a) <= 1e-14 * frobenius(&id) && change <= 1e-12) {
            break;
        }
    }
    let p = Mat::<f64>::from_fn(n, n, |i, j| h[(i, j)] * t[i] * t[j]);
    let (residual, term_scale) = dare_residual(phi, c, q, r, &p)?;
    let bound = attainable_residual(n, conditioning, term_scale);
    if residual.is_nan() || residual > bound {
        return Err(KalmanError::Residual { residual, bound });
    }
    Ok(Dare {
        p,
        residual,
        bound,
        conditioning,
        iterations,
    })
}

/// The residual `||Phi P Phi' - Phi P C' S^-1 C P Phi' + Q - P||_F / ||P||_F` and the size of
/// its terms relative to `||P||_F` (the sum of their norms: what rounding acts on).
fn dare_residual(
    phi: &Mat<f64>,
    c: &Mat<f64>,
    q: &Mat<f64>,
    r: &Mat<f64>,
    p: &Mat<f64>,
) -> Result<(f64, f64), KalmanError> {
    let s = c * p * c.transpose() + r;
    let (s_inv, _) = inverse_and_log_det(&s).ok_or(KalmanError::Numerical)?;
    let ppc = phi * p * c.transpose();
    let propagated = phi * p * phi.transpose();
    let gain_term = &ppc * &s_inv * ppc.transpose();
    let res = &propagated - &gain_term + q - p;
    let norm_p = frobenius(p).max(f64::MIN_POSITIVE);
    let terms = frobenius(&propagated) + frobenius(&gain_term) + frobenius(q) + frobenius(p);
    Ok((frobenius(&res) / norm_p, terms / norm_p))
}

/// The DARE residual a solution of this conditioning can attain, relative to `||P||_F`:
/// rounding of the terms (`term_scale`, their norms over `||P||`) in `n`-term sums, amplified
/// by the largest condition number of the doubling's inverses (each step's error carries
/// into the next), with a margin of [`DARE_RESIDUAL_MARGIN`]. Never below
/// [`DARE_RESIDUAL_BOUND`]: a well-conditioned problem is held to it.
pub fn attainable_residual(n: usize, conditioning: f64, term_scale: f64) -> f64 {
    (DARE_RESIDUAL_MARGIN * n as f64 * f64::EPSILON * conditioning * term_scale)
        .max(DARE_RESIDUAL_BOUND)
}

/// Noise of the filter's model.
#[derive(Debug, Clone, PartialEq)]
pub struct NoiseModel {
    /// White process torques: input column of the state space and intensity, (N m)^2 s.
    pub process: Vec<(usize, f64)>,
    /// Standard deviation of each measured output's noise per sample (its unit).
    pub measurement_std: Vec<f64>,
}

/// A designed steady-state filter.
#[derive(Debug, Clone)]
pub struct KalmanDesign {
    pub discrete: Discrete,
    /// Discrete process covariance Q_d.
    pub process_covariance: Mat<f64>,
    /// Measurement covariance R (diagonal).
    pub measurement_covariance: Mat<f64>,
    pub dare: Dare,
    /// `L = P C' (C P C' + R)^-1`, n x p.
    pub gain: Mat<f64>,
    /// Steady a-posteriori error covariance `P+ = (I - L C) P`.
    pub posterior: Mat<f64>,
    /// Eigenvalues of the error dynamics `(I - L C) Phi` (inside the unit circle).
    pub error_eigenvalues: Vec<Complex64>,
}

/// The steady-state filter of `sys` at `period_s`, known inputs `inputs` (e.g. the damper
/// torques it commands), measured outputs `outputs`.
pub fn design(
    sys: &StateSpace,
    inputs: &[usize],
    outputs: &[usize],
    noise: &NoiseModel,
    period_s: f64,
) -> Result<KalmanDesign, KalmanError> {
    let discrete = zero_order_hold(sys, inputs, outputs, period_s)?;
    if noise.measurement_std.len() != outputs.len() {
        return Err(KalmanError::NoiseCount {
            expected: outputs.len(),
            found: noise.measurement_std.len(),
        });
    }
    if let Some(&value) = noise
        .measurement_std
        .iter()
        .find(|s| !(s.is_finite() && **s > 0.0))
    {
        return Err(KalmanError::Noise {
            what: "measurement std",
            value,
            rule: "> 0 (a noiseless sensor makes C P C' + R singular)",
        });
    }
    let (cols, intensity): (Vec<usize>, Vec<f64>) = noise.process.iter().copied().unzip();
    let q = process_covariance(sys, &cols, &intensity, period_s)?;
    let p_out = outputs.len();
    let r = Mat::<f64>::from_fn(p_out, p_out, |i, j| {
        if i == j {
            noise.measurement_std[i].powi(2)
        } else {
            0.0
        }
    });
    let dare = solve_filter_dare(&discrete.phi, &discrete.c, &q, &r)?;
    let c = &discrete.c;
    let s = c * &dare.p * c.transpose() + &r;
    let (s_inv, _) = inverse_and_log_det(&s).ok_or(KalmanError::Numerical)?;
    let gain = &dare.p * c.transpose() * &s_inv;
    let n = sys.order();
    let i_lc = Mat::<f64>::identity(n, n) - &gain * c;
    let posterior = symmetrized(&(&i_lc * &dare.p));
    let error_eigenvalues =
        balanced_eigenvalues(&(&i_lc * &discrete.phi)).ok_or(KalmanError::Numerical)?;
    let radius = error_eigenvalues
        .iter()
        .map(|z| z.norm())
        .fold(0.0, f64::max);
    if radius.is_nan() || radius >= 1.0 {
        return Err(KalmanError::Unstable(radius));
    }
    Ok(KalmanDesign {
        discrete,
        process_covariance: q,
        measurement_covariance: r,
        dare,
        gain,
        posterior,
        error_eigenvalues,
    })
}

/// The running filter: row-major copies of `Phi, Gamma, C, D, L` and the work vectors, made
/// once; [`KalmanFilter::step`] allocates nothing.
#[derive(Debug, Clone)]
pub struct KalmanFilter {
    n: usize,
    m: usize,
    p: usize,
    phi: Vec<f64>,
    gamma: Vec<f64>,
    c: Vec<f64>,
    d: Vec<f64>,
    l: Vec<f64>,
    estimate: Vec<f64>,
    predicted: Vec<f64>,
    innovation: Vec<f64>,
}

fn row_major(a: &Mat<f64>) -> Vec<f64> {
    (0..a.nrows())
        .flat_map(|i| (0..a.ncols()).map(move |j| a[(i, j)]))
        .collect()
}

impl KalmanFilter {
    /// A filter started at the estimate `x0` (n values).
    pub fn new(design: &KalmanDesign, x0: &[f64]) -> Result<KalmanFilter, KalmanError> {
        let dsc = &design.discrete;
        let (n, m, p) = (dsc.phi.nrows(), dsc.gamma.ncols(), dsc.c.nrows());
        if x0.len() != n {
            return Err(KalmanError::StepSize {
                what: "initial state",
                expected: n,
                found: x0.len(),
            });
        }
        Ok(KalmanFilter {
            n,
            m,
            p,
            phi: row_major(&dsc.phi),
            gamma: row_major(&dsc.gamma),
            c: row_major(&dsc.c),
            d: row_major(&dsc.d),
            l: row_major(&design.gain),
            estimate: x0.to_vec(),
            predicted: vec![0.0; n],
            innovation: vec![0.0; p],
        })
    }

    /// One sample: `input` (m values) held over the last period, then the new
    /// `measurement` (p values); returns the updated estimate. A wrong length is an error
    /// (checked before anything changes); a non-finite measurement leaves the estimate at the
    /// prediction (no update) and reports it as an error, so a dropped sensor does not
    /// poison the state.
    pub fn step(&mut self, measurement: &[f64], input: &[f64]) -> Result<&[f64], KalmanError> {
        let (n, m, p) = (self.n, self.m, self.p);
        if measurement.len() != p {
            return Err(KalmanError::StepSize {
                what: "measurement",
                expected: p,
                found: measurement.len(),
            });
        }
        if input.len() != m {
            return Err(KalmanError::StepSize {
                what: "input",
                expected: m,
                found: input.len(),
            });
        }
        for i in 0..n {
            let row = &self.phi[i * n..(i + 1) * n];
            let mut v: f64 = row.iter().zip(&self.estimate).map(|(a, b)| a * b).sum();
            let g = &self.gamma[i * m..(i + 1) * m];
            v += g.iter().zip(input).map(|(a, b)| a * b).sum::<f64>();
            self.predicted[i] = v;
        }
        let mut finite = true;
        for (k, (inn, y)) in self.innovation.iter_mut().zip(measurement).enumerate() {
            let c = &self.c[k * n..(k + 1) * n];
            let d = &self.d[k * m..(k + 1) * m];
            let y_hat: f64 = c
                .iter()
                .zip(&self.predicted)
                .map(|(a, b)| a * b)
                .sum::<f64>()
                + d.iter().zip(input).map(|(a, b)| a * b).sum::<f64>();
            *inn = y - y_hat;
            finite &= inn.is_finite();
        }
        if !finite {
            self.estimate.copy_from_slice(&self.predicted);
            return Err(KalmanError::Numerical);
        }
        for i in 0..n {
            let l = &self.l[i * p..(i + 1) * p];
            self.estimate[i] = self.predicted[i]
                + l.iter()
                    .zip(&self.innovation)
                    .map(|(a, b)| a * b)
                    .sum::<f64>();
        }
        Ok(&self.estimate)
    }

    /// The present estimate.
    pub fn estimate(&self) -> &[f64] {
        &self.estimate
    }

    /// The last innovation `y - C x- - D u`.
    pub fn innovation(&self) -> &[f64] {
        &self.innovation
    }

    /// Restart at `x0` (n values; extra or missing values are an error).
    pub fn reset(&mut self, x0: &[f64]) -> Result<(), KalmanError> {
        if x0.len() != self.n {
            return Err(KalmanError::StepSize {
                what: "initial state",
                expected: self.n,
                found: x0.len(),
            });
        }
        self.estimate.copy_from_slice(x0);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scalar(v: f64) -> Mat<f64> {
        Mat::from_fn(1, 1, |_, _| v)
    }

    fn scalar_system(a: f64, b: f64, c: f64) -> StateSpace {
        StateSpace::from_matrices(scalar(a), scalar(b), scalar(c), scalar(0.0)).unwrap()
    }

    #[test]
    fn zoh_and_van_loan_of_a_scalar_are_their_integrals() {
        let (a, b, ts, w) = (-40.0, 3.0, 2e-3, 0.7);
        let sys = scalar_system(a, b, 1.0);
        let dsc = zero_order_hold(&sys, &[0], &[0], ts).unwrap();
        let phi = (a * ts).exp();
        assert!((dsc.phi[(0, 0)] - phi).abs() < 1e-15);
        // Gamma = int_0^Ts e^{a t} dt b = (e^{a Ts} - 1) b / a.
        let gamma = (phi - 1.0) * b / a;
        assert!((dsc.gamma[(0, 0)] - gamma).abs() < 1e-15 * gamma.abs());
        // Q_d = w b^2 (e^{2 a Ts} - 1) / (2 a).
        let q = process_covariance(&sys, &[0], &[w], ts).unwrap();
        let exact = w * b * b * ((2.0 * a * ts).exp() - 1.0) / (2.0 * a);
        // The (1,2) block of Van Loan's exponential: relative rounding of a few eps.
        assert!(
            (q[(0, 0)] - exact).abs() < 1e-14 * exact,
            "{} vs {exact}",
            q[(0, 0)]
        );
    }

    #[test]
    fn scalar_filter_dare_is_its_closed_form() {
        for (phi, c, q, r) in [
            (0.95, 2.0, 0.3, 0.5),
            (1.2, 1.0, 1.0, 4.0),
            (-0.5, 0.1, 2.0, 1e-3),
        ] {
            let dare = solve_filter_dare(&scalar(phi), &scalar(c), &scalar(q), &scalar(r)).unwrap();
            // c^2 p^2 + (r (1 - phi^2) - q c^2) p - q r = 0, positive root.
            let beta = r * (1.0 - phi * phi) - q * c * c;
            let exact = (-beta + (beta * beta + 4.0 * c * c * q * r).sqrt()) / (2.0 * c * c);
            let p = dare.p[(0, 0)];
            // Doubling converges quadratically to the rounding level.
            assert!((p - exact).abs() < 1e-13 * exact, "{phi}: {p} vs {exact}");
            assert!(dare.residual < 1e-14);
        }
    }

    #[test]
    fn bad_noise_and_step_sizes_are_errors() {
        let sys = scalar_system(-1.0, 1.0, 1.0);
        let noise = NoiseModel {
            process: vec![(0, 1.0)],
            measurement_std: vec![0.0],
        };
        assert!(matches!(
            design(&sys, &[0], &[0], &noise, 1e-3),
            Err(KalmanError::Noise { .. })
        ));
        assert!(matches!(
            design(&sys, &[0], &[0], &noise, -1.0),
            Err(KalmanError::Period(_))
        ));
        let ok = NoiseModel {
            measurement_std: vec![0.1],
            ..noise
        };
        let d = design(&sys, &[0], &[0], &ok, 1e-3).unwrap();
        let mut f = KalmanFilter::new(&d, &[0.0]).unwrap();
        assert!(matches!(
            f.step(&[1.0, 2.0], &[0.0]),
            Err(KalmanError::StepSize { .. })
        ));
        assert!(f.step(&[f64::NAN], &[0.0]).is_err());
        assert!(f.estimate()[0].is_finite());
    }
}
