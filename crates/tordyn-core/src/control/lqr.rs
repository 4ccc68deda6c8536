//! Continuous-time linear-quadratic regulator for the clipped-optimal strategy
//! (physics-notes §6, §6.1; Dyke, Spencer, Sain and Carlson 1996): the input `u = -K x`
//! minimizing `J = int (x' Q x + u' R u) dt` on a [`StateSpace`], with `K = R^-1 B' P` and P
//! the stabilizing solution of the algebraic Riccati equation (CARE)
//!
//! `A' P + P A - P B R^-1 B' P + Q = 0`.
//!
//! Method (hand-written: no maintained Rust crate solves the CARE, and faer 0.24 exposes no
//! reordering of its real Schur form, which the Schur method of Laub 1979 needs): the matrix
//! sign function of the Hamiltonian `H = [[A, -G], [-Q, -A']]`, `G = B R^-1 B'`, by Newton's
//! iteration with determinant scaling (Byers 1987; Gardiner and Laub 1986). Its stable
//! invariant subspace `[I; P]` is the kernel of `sign(H) + I`, which gives P by one
//! least-squares solve. Newton-Kleinman steps (Kleinman 1968: each a Lyapunov equation for
//! the closed loop, [`super::linalg::lyapunov`]) then refine P to the rounding level. The
//! states are balanced first ([`super::linalg::balance`]): a modal model's rows differ by
//! omega^2.
//!
//! Weights from physical quantities ([`LqrWeights::from_energy`]): `x' Q x = E(x) / E_ref`
//! with E the vibration energy (modal strain plus kinetic, physics-notes §6.1) and
//! `u' R u = sum_j (u_j / M_ref)^2`: a vibration energy E_ref costs as much as a damper
//! torque M_ref held for the same time.

use faer::linalg::solvers::SolveLstsq;
use faer::Mat;
use num_complex::Complex64;

use super::linalg::{
    all_finite, balance, balanced_eigenvalues, frobenius, inverse_and_log_det, lyapunov,
    matrix_sign, symmetrized,
};
use super::state_space::StateSpace;

/// Largest accepted CARE residual `||A'P + PA - PGP + Q||_F / ||Q||_F`. The sign function
/// with Newton-Kleinman refinement reaches ~1e-13 on the lab rig's modal model; 1e-8 leaves
/// room for five orders of magnitude of worse conditioning before a result is refused as
/// not a Riccati solution.
pub const CARE_RESIDUAL_BOUND: f64 = 1e-8;
/// Margin over the rounding estimate of the residual (`n eps` times its terms' sizes over
/// `||Q||`) that a solution whose terms dwarf Q is held to instead of
/// [`CARE_RESIDUAL_BOUND`]: the estimate is of the order of the error, not a bound.
pub const CARE_RESIDUAL_MARGIN: f64 = 1e3;

/// Why a regulator could not be designed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LqrError {
    #[error("matrix sizes do not agree: {0}")]
    Dimensions(String),
    #[error("{what} is not symmetric positive {kind} (smallest eigenvalue {smallest:e})")]
    Weight {
        what: &'static str,
        kind: &'static str,
        smallest: f64,
    },
    #[error("the weight scales must be finite and positive (energy {energy_j} J, torque {torque_nm} N m)")]
    Scale { energy_j: f64, torque_nm: f64 },
    #[error("no input `{0}` in the state space")]
    UnknownInput(String),
    #[error("the Hamiltonian has eigenvalues on the imaginary axis: some mode with Re(lambda) >= 0 is not controllable by the chosen inputs or not seen by Q (e.g. a rigid-body mode: use the vibratory system)")]
    ImaginaryAxis,
    #[error("the CARE residual {residual:.1e} exceeds {bound:.1e}, what rounding of its terms allows: the Riccati solution is not accurate")]
    Residual { residual: f64, bound: f64 },
    #[error("the closed loop is not stable (eigenvalue with real part {max_real:e} 1/s >= 0): (A, B) is not stabilizable with these weights")]
    NotStabilizable { max_real: f64 },
    #[error("a numerical step failed (singular or non-finite matrix)")]
    Numerical,
}

/// Quadratic weights `Q` (n x n) and `R` (m x m).
#[derive(Debug, Clone)]
pub struct LqrWeights {
    pub q: Mat<f64>,
    pub r: Mat<f64>,
}

impl LqrWeights {
    /// `Q = (W + ring_weight W_r) / (2 E_ref)` from the system's vibration-energy matrices
    /// (`E = x' W x / 2`; the rings' kinetic energy `x' W_r x / 2` counted with `ring_weight`,
    /// 0 to leave the rings free), `R = I / M_ref^2` over `inputs` (N m).
    pub fn from_energy(
        sys: &StateSpace,
        inputs: usize,
        energy_scale_j: f64,
        torque_scale_nm: f64,
        ring_weight: f64,
    ) -> Result<LqrWeights, LqrError> {
        let positive = |v: f64| v.is_finite() && v > 0.0;
        let nonnegative = |v: f64| v.is_finite() && v >= 0.0;
        if !positive(energy_scale_j) || !positive(torque_scale_nm) || !nonnegative(ring_weight) {
            return Err(LqrError::Scale {
                energy_j: energy_scale_j,
                torque_nm: torque_scale_nm,
            });
        }
        let q = (&sys.energy + &sys.ring_energy * faer::Scale(ring_weight))
            * faer::Scale(0.5 / energy_scale_j);
        let r = Mat::<f64>::identity(inputs, inputs)
            * faer::Scale(1.0 / (torque_scale_nm * torque_scale_nm));
        Ok(LqrWeights {
            q: symmetrized(&q),
            r,
        })
    }
}

/// A Riccati solution with its checks.
#[derive(Debug, Clone)]
pub struct Care {
    /// Stabilizing solution P (n x n, symmetric positive semidefinite).
    pub p: Mat<f64>,
    /// `||A'P + PA - PGP + Q||_F / ||Q||_F`.
    pub residual: f64,
    /// Sign-function iterations and Newton-Kleinman steps taken.
    pub sign_iterations: usize,
    pub newton_steps: usize,
}

/// A designed regulator on a state space.
#[derive(Debug, Clone)]
pub struct Lqr {
    /// `K = R^-1 B' P`, m x n: `u = -K x` (N m per unit state).
    pub gain: Mat<f64>,
    /// Columns of the system's B that K drives (its inputs), in order.
    pub inputs: Vec<usize>,
    pub care: Care,
    /// Eigenvalues of `A - B K`, 1/s.
    pub closed_loop: Vec<Complex64>,
}

/// The regulator for the inputs (columns of B) `inputs` of `sys`, typically the damper
/// torques of a vibratory system ([`StateSpace::damper_inputs`]); refused unless the CARE
/// residual is within [`CARE_RESIDUAL_BOUND`] and every closed-loop eigenvalue has
/// Re < 0.
pub fn lqr(sys: &StateSpace, inputs: &[usize], weights: &LqrWeights) -> Result<Lqr, LqrError> {
    if let Some(&bad) = inputs.iter().find(|&&k| k >= sys.b.ncols()) {
        return Err(LqrError::UnknownInput(format!("column {bad}")));
    }
    let b = Mat::<f64>::from_fn(sys.order(), inputs.len(), |i, j| sys.b[(i, inputs[j])]);
    let care = solve_care(&sys.a, &b, &weights.q, &weights.r)?;
    let gain = gain(&b, &weights.r, &care.p)?;
    let closed = &sys.a - &b * &gain;
    let closed_loop = balanced_eigenvalues(&closed).ok_or(LqrError::Numerical)?;
    let max_real = closed_loop
        .iter()
        .map(|z| z.re)
        .fold(f64::NEG_INFINITY, f64::max);
    if max_real >= 0.0 {
        return Err(LqrError::NotStabilizable { max_real });
    }
    Ok(Lqr {
        gain,
        inputs: inputs.to_vec(),
        care,
        closed_loop,
    })
}

/// `K = R^-1 B' P`.
fn gain(b: &Mat<f64>, r: &Mat<f64>, p: &Mat<f64>) -> Result<Mat<f64>, LqrError> {
    let (r_inv, _) = inverse_and_log_det(r).ok_or(LqrError::Numerical)?;
    Ok(&r_inv * b.transpose() * p)
}

/// Smallest eigenvalue of a symmetric matrix.
fn smallest_eigenvalue(a: &Mat<f64>) -> Result<f64, LqrError> {
    let values = a
        .self_adjoint_eigenvalues(faer::Side::Lower)
        .map_err(|_| LqrError::Numerical)?;
    Ok(values.first().copied().unwrap_or(0.0))
}

/// Check that `a` is symmetric and its spectrum is `>= 0` (semidefinite) or `> 0` (definite),
/// to rounding: asymmetry or negative eigenvalues beyond 1e-12 of its size are refused.
fn check_weight(a: &Mat<f64>, what: &'static str, definite: bool) -> Result<(), LqrError> {
    let size = a.norm_max();
    let asym = (a - a.transpose()).norm_max();
    let smallest = smallest_eigenvalue(&symmetrized(a))?;
    let kind = if definite { "definite" } else { "semidefinite" };
    let bad = asym > 1e-12 * size
        || if definite {
            smallest <= 0.0
        } else {
            smallest < -1e-12 * size
        };
    if bad || !all_finite(a) {
        return Err(LqrError::Weight {
            what,
            kind,
            smallest,
        });
    }
    Ok(())
}

/// CARE residual matrix `A'P + PA - P G P + Q`.
fn residual_matrix(a: &Mat<f64>, g: &Mat<f64>, q: &Mat<f64>, p: &Mat<f64>) -> Mat<f64> {
    a.transpose() * p + p * a - p * g * p + q
}

/// Stabilizing solution of `A'P + PA - P B R^-1 B' P + Q = 0` (see the module doc for the
/// method). Errors: bad sizes or weights, a Hamiltonian with imaginary-axis eigenvalues
/// (not stabilizable or not detectable there), a residual above what rounding of its terms
/// allows (at least [`CARE_RESIDUAL_BOUND`]).
pub fn solve_care(
    a: &Mat<f64>,
    b: &Mat<f64>,
    q: &Mat<f64>,
    r: &Mat<f64>,
) -> Result<Care, LqrError> {
    let n = a.nrows();
    let m = b.ncols();
    if a.ncols() != n || b.nrows() != n || q.nrows() != n || q.ncols() != n {
        return Err(LqrError::Dimensions(format!(
            "A {}x{}, B {}x{}, Q {}x{}",
            a.nrows(),
            a.ncols(),
            b.nrows(),
            b.ncols(),
            q.nrows(),
            q.ncols()
        )));
    }
    if r.nrows() != m || r.ncols() != m {
        return Err(LqrError::Dimensions(format!(
            "R {}x{} for {m} inputs",
            r.nrows(),
            r.ncols()
        )));
    }
    if !all_finite(a) || !all_finite(b) {
        return Err(LqrError::Numerical);
    }
    check_weight(q, "Q", false)?;
    check_weight(r, "R", true)?;
    // Balanced coordinates x = T x~: A~ = T^-1 A T, B~ = T^-1 B, Q~ = T Q T, P = T^-1 P~ T^-1.
    let (ab, t) = balance(a);
    let bb = Mat::<f64>::from_fn(n, m, |i, j| b[(i, j)] / t[i]);
    let qb = Mat::<f64>::from_fn(n, n, |i, j| q[(i, j)] * t[i] * t[j]);
    let (r_inv, _) = inverse_and_log_det(r).ok_or(LqrError::Numerical)?;
    let g = symmetrized(&(&bb * &r_inv * bb.transpose()));
    let h = Mat::<f64>::from_fn(2 * n, 2 * n, |i, j| match (i < n, j < n) {
        (true, true) => ab[(i, j)],
        (true, false) => -g[(i, j - n)],
        (false, true) => -qb[(i - n, j)],
        (false, false) => -ab[(j - n, i - n)],
    });
    let (w, sign_iterations) = matrix_sign(&h, 1e-13).ok_or(LqrError::ImaginaryAxis)?;
    // (sign(H) + I) [I; P] = 0: [W12; W22 + I] P = -[W11 + I; W21].
    let lhs = Mat::<f64>::from_fn(2 * n, n, |i, j| w[(i, n + j)] + f64::from(i == n + j));
    let rhs = Mat::<f64>::from_fn(2 * n, n, |i, j| -(w[(i, j)] + f64::from(i == j)));
    let mut p = symmetrized(&lhs.qr().solve_lstsq(&rhs));
    if !all_finite(&p) {
        return Err(LqrError::ImaginaryAxis);
    }
    let q_norm = frobenius(&qb).max(f64::MIN_POSITIVE);
    let mut res = frobenius(&residual_matrix(&ab, &g, &qb, &p)) / q_norm;
    // Newton-Kleinman: (A - G P)' P+ + P+ (A - G P) + Q + P G P = 0, while it helps.
    let mut newton_steps = 0;
    for _ in 0..8 {
        let f = &ab - &g * &p;
        let rhs = &qb + &p * &g * &p;
        let Some(next) = lyapunov(&f, &rhs) else {
            break;
        };
        let next = symmetrized(&next);
        let next_res = frobenius(&residual_matrix(&ab, &g, &qb, &next)) / q_norm;
        if next_res.is_nan() || next_res >= res {
            break;
        }
        newton_steps += 1;
        let done = next_res > 0.5 * res;
        p = next;
        res = next_res;
        if done {
            break;
        }
    }
    // Back to the caller's coordinates; the residual reported there.
    let p = Mat::<f64>::from_fn(n, n, |i, j| p[(i, j)] / (t[i] * t[j]));
    let g_orig = symmetrized(&(b * &r_inv * b.transpose()));
    let q_orig = frobenius(q).max(f64::MIN_POSITIVE);
    let residual = frobenius(&residual_matrix(a, &g_orig, q, &p)) / q_orig;
    // What rounding alone leaves in the residual of this solution: its terms' sizes over
    // ||Q||, in n-term sums, with a margin (the Newton steps refine P down to it).
    let terms =
        2.0 * frobenius(&(a.transpose() * &p)) + frobenius(&(&p * &g_orig * &p)) + frobenius(q);
    let bound =
        (CARE_RESIDUAL_MARGIN * n as f64 * f64::EPSILON * terms / q_orig).max(CARE_RESIDUAL_BOUND);
    if residual.is_nan() || residual > bound {
        return Err(LqrError::Residual { residual, bound });
    }
    Ok(Care {
        p,
        residual,
        sign_iterations,
        newton_steps,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scalar(v: f64) -> Mat<f64> {
        Mat::from_fn(1, 1, |_, _| v)
    }

    #[test]
    fn scalar_care_is_its_closed_form() {
        for (a, b, q, r) in [
            (2.0, 0.5, 3.0, 0.7),
            (-3.0, 2.0, 1.0, 4.0),
            (0.0, 1.0, 1.0, 1.0),
        ] {
            let care = solve_care(&scalar(a), &scalar(b), &scalar(q), &scalar(r)).unwrap();
            let exact = r * (a + (a * a + b * b * q / r).sqrt()) / (b * b);
            let p = care.p[(0, 0)];
            // The sign iteration converges quadratically to the rounding level.
            assert!(
                (p - exact).abs() < 1e-14 * exact,
                "{a} {b} {q} {r}: {p} vs {exact}"
            );
            // Closed loop a - b^2 p / r = -sqrt(a^2 + b^2 q / r).
            let k = b * p / r;
            let cl = a - b * k;
            assert!((cl + (a * a + b * b * q / r).sqrt()).abs() < 1e-13 * cl.abs());
        }
    }

    #[test]
    fn two_mass_spring_poles_are_the_hamiltonians_stable_eigenvalues() {
        // m1 x1'' = -k (x1 - x2) - k x1 + u, m2 x2'' = -k (x2 - x1), a force on mass 1.
        let (m1, m2, k, c) = (2.0, 0.5, 800.0, 0.4);
        let a = Mat::<f64>::from_fn(4, 4, |i, j| {
            [
                [0.0, 0.0, 1.0, 0.0],
                [0.0, 0.0, 0.0, 1.0],
                [-2.0 * k / m1, k / m1, -c / m1, 0.0],
                [k / m2, -k / m2, 0.0, 0.0],
            ][i][j]
        });
        let b = Mat::<f64>::from_fn(4, 1, |i, _| if i == 2 { 1.0 / m1 } else { 0.0 });
        // Q = the system's energy: stiffness and mass matrices.
        let q = Mat::<f64>::from_fn(4, 4, |i, j| {
            [
                [2.0 * k, -k, 0.0, 0.0],
                [-k, k, 0.0, 0.0],
                [0.0, 0.0, m1, 0.0],
                [0.0, 0.0, 0.0, m2],
            ][i][j]
        });
        let r = scalar(0.01);
        let care = solve_care(&a, &b, &q, &r).unwrap();
        assert!(care.residual < 1e-12, "residual {:.1e}", care.residual);
        let gain = gain(&b, &r, &care.p).unwrap();
        let closed = balanced_eigenvalues(&(&a - &b * &gain)).unwrap();
        // Independent: the stable half of the Hamiltonian's spectrum (faer's QR on H).
        let g = &b * scalar(1.0 / 0.01) * b.transpose();
        let h = Mat::<f64>::from_fn(8, 8, |i, j| match (i < 4, j < 4) {
            (true, true) => a[(i, j)],
            (true, false) => -g[(i, j - 4)],
            (false, true) => -q[(i - 4, j)],
            (false, false) => -a[(j - 4, i - 4)],
        });
        let stable: Vec<Complex64> = balanced_eigenvalues(&h)
            .unwrap()
            .into_iter()
            .filter(|z| z.re < 0.0)
            .collect();
        assert_eq!(stable.len(), 4);
        for z in &stable {
            let nearest = closed
                .iter()
                .map(|c| (c - z).norm())
                .fold(f64::INFINITY, f64::min);
            // Both from QR on balanced matrices of norm ~1e3: eps |H| / |lambda| ~ 1e-12.
            assert!(nearest < 1e-9 * z.norm(), "{z}: {nearest}");
        }
        // P is symmetric positive definite (Q > 0).
        assert!(smallest_eigenvalue(&care.p).unwrap() > 0.0);
    }

    #[test]
    fn an_uncontrollable_rigid_mode_is_refused() {
        // x'' = 0 (free rotation) with no input that reaches it, weighted in Q.
        let a = Mat::<f64>::from_fn(2, 2, |i, j| f64::from(i == 0 && j == 1));
        let b = Mat::<f64>::zeros(2, 1);
        let q = Mat::<f64>::identity(2, 2);
        let err = solve_care(&a, &b, &q, &scalar(1.0)).unwrap_err();
        assert_eq!(err, LqrError::ImaginaryAxis);
        // An indefinite R is refused before any iteration.
        let bad = solve_care(&a, &b, &q, &scalar(-1.0)).unwrap_err();
        assert!(matches!(bad, LqrError::Weight { what: "R", .. }));
    }
}
