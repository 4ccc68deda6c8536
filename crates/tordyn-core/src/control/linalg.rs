//! Dense kernels for the control design that faer 0.24 does not offer: balancing before an
//! eigenvalue solve, the matrix exponential, the matrix sign function and the Lyapunov
//! equation by it. Sizes are those of a modal model (tens of states), so every routine is
//! O(n^3) on faer's LU and products; none runs in a per-step loop.

use faer::linalg::solvers::DenseSolveCore;
use faer::Mat;
use num_complex::Complex64;

/// Diagonal balancing (Parlett and Reinsch 1969, as LAPACK's gebal without permutations):
/// the powers of two `t_i` for which `T^-1 A T` (T = diag(t)) has each state's row and
/// column of comparable size. A modal state space mixes rows of size 1 (`xi' = v`) with rows
/// of size omega^2 (~1e7 on the lab rig); unbalanced, eigenvalues and Riccati solutions carry
/// errors of eps |A| (~1e-10 relative on its lowest root), balanced eps |lambda|. Powers of
/// two make the similarity exact in floating point. Returns the balanced matrix and t.
pub fn balance(a: &Mat<f64>) -> (Mat<f64>, Vec<f64>) {
    let n = a.nrows();
    let mut b = a.clone();
    let mut t = vec![1.0; n];
    let mut converged = false;
    let mut sweeps = 0;
    while !converged && sweeps < 100 {
        converged = true;
        sweeps += 1;
        for i in 0..n {
            let (mut c, mut r) = (0.0, 0.0);
            for k in (0..n).filter(|&k| k != i) {
                c += b[(k, i)].abs();
                r += b[(i, k)].abs();
            }
            if c == 0.0 || r == 0.0 || !(c + r).is_finite() {
                continue;
            }
            let mut f = 1.0;
            let mut cs = c;
            while cs < r / 2.0 {
                cs *= 4.0;
                f *= 2.0;
            }
            while cs >= r * 2.0 {
                cs /= 4.0;
                f /= 2.0;
            }
            // Accept only a scaling that reduces the row plus column norm noticeably.
            if (c * f + r / f) < 0.95 * (c + r) {
                converged = false;
                t[i] *= f;
                for k in 0..n {
                    b[(k, i)] *= f;
                    b[(i, k)] /= f;
                }
            }
        }
    }
    (b, t)
}

/// Eigenvalues of `a` after [`balance`]; None when the solver fails or the matrix is not
/// finite.
pub fn balanced_eigenvalues(a: &Mat<f64>) -> Option<Vec<Complex64>> {
    if !all_finite(a) {
        return None;
    }
    let values = balance(a).0.eigenvalues().ok()?;
    Some(
        values
            .into_iter()
            .map(|z| Complex64::new(z.re, z.im))
            .collect(),
    )
}

/// Frobenius norm.
pub fn frobenius(a: &Mat<f64>) -> f64 {
    a.norm_l2()
}

/// `(a + a') / 2`.
pub fn symmetrized(a: &Mat<f64>) -> Mat<f64> {
    Mat::from_fn(a.nrows(), a.ncols(), |i, j| 0.5 * (a[(i, j)] + a[(j, i)]))
}

/// Whether every entry is finite.
pub fn all_finite(a: &Mat<f64>) -> bool {
    (0..a.nrows()).all(|i| (0..a.ncols()).all(|j| a[(i, j)].is_finite()))
}

/// Inverse and `ln |det|` by one LU; None when singular or not finite.
pub fn inverse_and_log_det(a: &Mat<f64>) -> Option<(Mat<f64>, f64)> {
    let lu = a.partial_piv_lu();
    let u = lu.U();
    let mut log_det = 0.0;
    for i in 0..a.nrows() {
        let p = u[(i, i)].abs();
        if p == 0.0 || !p.is_finite() {
            return None;
        }
        log_det += p.ln();
    }
    let inv = lu.inverse();
    all_finite(&inv).then_some((inv, log_det))
}

/// Matrix exponential `e^A` by scaling and squaring with the diagonal [6/6] Padé
/// approximant (Golub and Van Loan, Matrix Computations, alg. 11.3.1): `A / 2^s` with
/// `||A / 2^s||_inf <= 1/2`, where the approximant's relative error is below
/// `2^-9 (6!)^2 / (12! 13!) = 3.4e-16`, then `s` squarings. Hand-written: faer 0.24 has no
/// matrix function. None when the result is not finite (overflow) or the denominator is
/// singular.
pub fn expm(a: &Mat<f64>) -> Option<Mat<f64>> {
    let n = a.nrows();
    let norm_inf = (0..n)
        .map(|i| (0..n).map(|j| a[(i, j)].abs()).sum::<f64>())
        .fold(0.0, f64::max);
    if !norm_inf.is_finite() {
        return None;
    }
    let s = if norm_inf > 0.5 {
        (norm_inf / 0.5).log2().ceil() as i32
    } else {
        0
    };
    let scaled = a * faer::Scale(0.5f64.powi(s));
    // Padé coefficients c_k = (2q - k)! q! / ((2q)! k! (q - k)!), q = 6.
    let q = 6;
    let mut c = vec![1.0f64; q + 1];
    for k in 1..=q {
        c[k] = c[k - 1] * (q + 1 - k) as f64 / (k * (2 * q + 1 - k)) as f64;
    }
    let mut x = Mat::<f64>::identity(n, n);
    let mut num = Mat::<f64>::identity(n, n);
    let mut den = Mat::<f64>::identity(n, n);
    for (k, ck) in c.iter().enumerate().skip(1) {
        x = &scaled * &x;
        let term = &x * faer::Scale(*ck);
        num += &term;
        if k % 2 == 0 {
            den += &term;
        } else {
            den -= &term;
        }
    }
    let (den_inv, _) = inverse_and_log_det(&den)?;
    let mut e = &den_inv * &num;
    for _ in 0..s {
        e = &e * &e;
    }
    all_finite(&e).then_some(e)
}

/// Matrix sign function by the Newton iteration `Z <- (c Z + (c Z)^-1) / 2` with the
/// determinant scaling `c = |det Z|^(-1/n)` (Byers 1987), to `||Z_k+1 - Z_k||_F <= tol
/// ||Z_k+1||_F`. Returns the sign and the iterations it took; None on a singular iterate
/// (an eigenvalue on the imaginary axis) or no convergence in 100 iterations.
pub fn matrix_sign(z0: &Mat<f64>, tol: f64) -> Option<(Mat<f64>, usize)> {
    let n = z0.nrows() as f64;
    let mut z = z0.clone();
    let mut scaling = true;
    let mut previous = f64::INFINITY;
    for k in 1..=100 {
        let (inv, log_det) = inverse_and_log_det(&z)?;
        // Scaling speeds the first steps; near convergence (c ~ 1) it only adds rounding.
        let c = if scaling { (-log_det / n).exp() } else { 1.0 };
        let next = (&z * faer::Scale(0.5 * c)) + (&inv * faer::Scale(0.5 / c));
        let change = frobenius(&(&next - &z)) / frobenius(&next);
        z = next;
        if change < 1e-2 {
            scaling = false;
        }
        // Converged at the tolerance, or at the rounding floor (no longer shrinking).
        if change <= tol || (change < 1e-8 && change >= previous) {
            return Some((z, k));
        }
        previous = change;
    }
    None
}

/// Solution X of the Lyapunov equation `F' X + X F + W = 0` for a stable F (every
/// eigenvalue in the open left half plane), by the sign-function iteration of Roberts
/// (1971): `F_k+1 = (c F_k + (c F_k)^-1) / 2`, `W_k+1 = (c W_k + F_k^-T W_k F_k^-1 / c) / 2`
/// keeps `F_k' X + X F_k + W_k = 0` at every step and ends at `F = -I`, so `X = W_inf / 2`.
/// None when F is not stable (the iteration then tends to another sign) or does not converge.
pub fn lyapunov(f: &Mat<f64>, w: &Mat<f64>) -> Option<Mat<f64>> {
    let n = f.nrows();
    let nf = n as f64;
    let mut fk = f.clone();
    let mut wk = w.clone();
    let mut scaling = true;
    let mut previous = f64::INFINITY;
    for _ in 0..100 {
        let (inv, log_det) = inverse_and_log_det(&fk)?;
        let c = if scaling { (-log_det / nf).exp() } else { 1.0 };
        let next = (&fk * faer::Scale(0.5 * c)) + (&inv * faer::Scale(0.5 / c));
        let w_next =
            (&wk * faer::Scale(0.5 * c)) + (inv.transpose() * &wk * &inv) * faer::Scale(0.5 / c);
        let change = frobenius(&(&next - &fk)) / frobenius(&next);
        fk = next;
        wk = symmetrized(&w_next);
        if change < 1e-2 {
            scaling = false;
        }
        if change <= 1e-14 || (change < 1e-8 && change >= previous) {
            // The limit must be -I: otherwise F had unstable eigenvalues.
            let minus_identity = (&fk + Mat::<f64>::identity(n, n)).norm_max() < 1e-8;
            return minus_identity.then(|| &wk * faer::Scale(0.5));
        }
        previous = change;
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn expm_of_a_harmonic_oscillator_is_its_rotation() {
        // x'' = -w^2 x: e^{A t} = [[cos, sin / w], [-w sin, cos]] (w t = 7.3: 11 squarings).
        let (w, t) = (340.0, 7.3 / 340.0);
        let a = Mat::<f64>::from_fn(2, 2, |i, j| match (i, j) {
            (0, 1) => t,
            (1, 0) => -w * w * t,
            _ => 0.0,
        });
        let e = expm(&a).unwrap();
        let (c, s) = ((w * t).cos(), (w * t).sin());
        let exact = [[c, s / w], [-w * s, c]];
        for i in 0..2 {
            for j in 0..2 {
                let scale = [[1.0, 1.0 / w], [w, 1.0]][i][j];
                // Each squaring doubles the relative error of the previous: 2^11 eps ~ 5e-13.
                assert!(
                    (e[(i, j)] - exact[i][j]).abs() < 1e-12 * scale,
                    "{i}{j}: {} vs {}",
                    e[(i, j)],
                    exact[i][j]
                );
            }
        }
    }

    #[test]
    fn expm_of_a_jordan_block_and_of_zero() {
        // e^{[[l, 1], [0, l]]} = e^l [[1, 1], [0, 1]].
        let l = -2.5;
        let a = Mat::<f64>::from_fn(2, 2, |i, j| match (i, j) {
            (0, 1) => 1.0,
            (1, 0) => 0.0,
            _ => l,
        });
        let e = expm(&a).unwrap();
        let el = f64::exp(l);
        assert!((e[(0, 0)] - el).abs() < 1e-15 && (e[(0, 1)] - el).abs() < 1e-15);
        assert!(e[(1, 0)] == 0.0 && (e[(1, 1)] - el).abs() < 1e-15);
        let z = expm(&Mat::<f64>::zeros(3, 3)).unwrap();
        assert_eq!(z, Mat::<f64>::identity(3, 3));
    }

    #[test]
    fn lyapunov_of_a_scalar_and_residual_of_a_damped_oscillator() {
        // 2 f x + w = 0: x = -w / (2 f).
        let x = lyapunov(
            &Mat::from_fn(1, 1, |_, _| -3.0),
            &Mat::from_fn(1, 1, |_, _| 2.0),
        );
        assert!((x.unwrap()[(0, 0)] - 1.0 / 3.0).abs() < 1e-15);
        let f = Mat::<f64>::from_fn(2, 2, |i, j| [[0.0, 1.0], [-1e4, -3.0]][i][j]);
        let w = Mat::<f64>::from_fn(2, 2, |i, j| [[1e4, 0.0], [0.0, 1.0]][i][j]);
        let x = lyapunov(&f, &w).unwrap();
        let r = f.transpose() * &x + &x * &f + &w;
        // Backward-stable steps: residual ~ eps times the size of the terms (|F| |X|).
        assert!(
            frobenius(&r) < 1e-12 * frobenius(&f) * frobenius(&x),
            "{r:?}"
        );
        // An unstable F has no such solution by this route.
        let unstable = Mat::<f64>::from_fn(2, 2, |i, j| [[0.0, 1.0], [-1e4, 3.0]][i][j]);
        assert!(lyapunov(&unstable, &w).is_none());
    }

    #[test]
    fn balancing_keeps_the_spectrum_of_a_badly_scaled_oscillator() {
        // x'' + 2 zeta w x' + w^2 x = 0 at w = 3e3: lambda = w (-zeta +- i sqrt(1 - zeta^2)).
        let (w, zeta) = (3e3, 0.01);
        let a = Mat::<f64>::from_fn(2, 2, |i, j| [[0.0, 1.0], [-w * w, -2.0 * zeta * w]][i][j]);
        let l = balanced_eigenvalues(&a).unwrap();
        let exact = Complex64::new(-zeta * w, w * (1.0 - zeta * zeta).sqrt());
        let err = l
            .iter()
            .map(|z| (z - exact).norm())
            .fold(f64::INFINITY, f64::min);
        assert!(err < 1e-13 * w, "{l:?}");
    }
}
