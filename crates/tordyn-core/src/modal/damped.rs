//! Damped complex modes: eigenvalues of the quadratic problem
//! `(lambda^2 M + lambda C + K) x = 0`, equivalent to the first-order state-space problem of
//! paper eq. (3.5) with state `[s, s']`.
//!
//! Each eigenvalue is found by Newton's method on the nonlinear eigenproblem (Ruhe 1973,
//! "Algorithms for the nonlinear eigenvalue problem"), started at the undamped pair
//! `(i omega, phi)`; every step is one O(n) complex tridiagonal solve, so the cost is linear in
//! the mesh size instead of the O(n^3) of a dense state-space eigensolver. Tests check it
//! against the dense state-space eigenvalues from faer.

use num_complex::Complex64;

use crate::assembly::series::{ChainMatrices, SeriesWork};

/// A damped mode: `lambda = -zeta omega_n + i omega_n sqrt(1 - zeta^2)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ComplexMode {
    /// Eigenvalue, 1/s.
    pub lambda: Complex64,
}

impl ComplexMode {
    /// Undamped-equivalent natural frequency `|lambda|`, rad/s.
    pub fn natural_rad_s(&self) -> f64 {
        self.lambda.norm()
    }
    /// Damping ratio `-Re(lambda) / |lambda|`.
    pub fn damping_ratio(&self) -> f64 {
        -self.lambda.re / self.lambda.norm()
    }
    /// Damped frequency `|Im(lambda)|`, rad/s.
    pub fn damped_rad_s(&self) -> f64 {
        self.lambda.im.abs()
    }
}

/// Refine the undamped pair `(omega_rad_s, phi)` to the damped eigenvalue it continues into.
/// The matrices are in element form so that `Q(lambda)` keeps its small terms on fine meshes.
/// Returns None when Newton's method does not converge (heavily overdamped mode).
pub fn damped_mode(chain: &ChainMatrices, omega_rad_s: f64, phi: &[f64]) -> Option<ComplexMode> {
    let (m, c) = (&chain.mass, &chain.damping);
    let cx = |v: f64| Complex64::new(v, 0.0);
    // Left vector v = M phi fixes the normalization v^T x = 1.
    let v: Vec<f64> = m.mul_vec(phi);
    let vx = |x: &[Complex64]| -> Complex64 { v.iter().zip(x).map(|(a, b)| b * a).sum() };
    let mut x: Vec<Complex64> = phi.iter().map(|&p| cx(p)).collect();
    let s = vx(&x);
    x.iter_mut().for_each(|xi| *xi /= s);
    // Start at the first-order perturbation estimate lambda = -c_r/2 + i omega.
    let c_r = c.quadratic_form(phi) / m.quadratic_form(phi);
    let mut lambda = Complex64::new(-0.5 * c_r, omega_rad_s);
    let mut previous = f64::INFINITY;
    let mut work = SeriesWork::default();
    for _ in 0..60 {
        // Q'(lambda) x = (2 lambda M + C) x.
        let mx = m.mul_vec(&x);
        let cxv = c.mul_vec(&x);
        let rhs: Vec<Complex64> = mx
            .iter()
            .zip(&cxv)
            .map(|(a, b)| a * 2.0 * lambda + b)
            .collect();
        // Near convergence Q(lambda) is singular to rounding: that is the point of the
        // iteration, so the solve's check is not a verdict here (the result is, by the step).
        chain.solve(lambda, &[], |i| rhs[i], f64::INFINITY, &mut work)?;
        let u = &work.x;
        let vu = vx(u);
        if vu.norm() == 0.0 || !vu.norm().is_finite() {
            return None;
        }
        let step = 1.0 / vu;
        lambda -= step;
        x = u.iter().map(|ui| ui / vu).collect();
        if !lambda.re.is_finite() || !lambda.im.is_finite() {
            return None;
        }
        // Converged when the step is at the rounding level, or when it has become small and
        // stopped shrinking (a floor set by the conditioning of the pair).
        let size = step.norm() / lambda.norm();
        if size <= 1e-13 || (size <= 1e-6 && size >= 0.5 * previous) {
            return Some(ComplexMode { lambda });
        }
        previous = size;
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::assembly::series::Laplacian;
    use crate::assembly::SymTridiagonal;
    use crate::modal::eigen::lowest_eigenpairs;

    /// Dense state-space eigenvalues `A = [[0, I], [-M^-1 K, -M^-1 C]]` by faer.
    fn dense_state_space(
        k: &SymTridiagonal,
        m: &SymTridiagonal,
        c: &SymTridiagonal,
    ) -> Vec<Complex64> {
        let n = k.len();
        use faer::linalg::solvers::DenseSolveCore;
        let md = faer::Mat::from_fn(n, n, |i, j| m.to_dense()[i][j]);
        let minv = md.partial_piv_lu().inverse();
        let kd = faer::Mat::from_fn(n, n, |i, j| k.to_dense()[i][j]);
        let cd = faer::Mat::from_fn(n, n, |i, j| c.to_dense()[i][j]);
        let mk = &minv * &kd;
        let mc = &minv * &cd;
        let a = faer::Mat::from_fn(2 * n, 2 * n, |i, j| match (i < n, j < n) {
            (true, true) => 0.0,
            (true, false) => f64::from(i == j - n),
            (false, true) => -mk[(i - n, j)],
            (false, false) => -mc[(i - n, j - n)],
        });
        a.eigenvalues()
            .unwrap()
            .into_iter()
            .map(|z| Complex64::new(z.re, z.im))
            .collect()
    }

    #[test]
    fn newton_matches_dense_state_space_eigenvalues() {
        let n = 12;
        let mut k = SymTridiagonal::zeros(n);
        let mut m = SymTridiagonal::zeros(n);
        let mut c = SymTridiagonal::zeros(n);
        for i in 0..n - 1 {
            let s = 1000.0 * (1.0 + 0.3 * (i as f64).cos());
            k.add_element(i, (s, -s));
            m.add_element(i, (0.02 / 3.0, 0.02 / 6.0));
            c.add_element(i, (2e-3 * s, -2e-3 * s));
        }
        m.diag[0] += 0.05;
        c.diag[n - 1] += 0.4; // a concentrated absolute damper makes C non-proportional
        k.diag[0] += 500.0;
        let e = lowest_eigenpairs(&k, &m, 5).unwrap();
        let dense = dense_state_space(&k, &m, &c);
        let chain = ChainMatrices {
            stiffness: Laplacian::from_tridiagonal(&k),
            mass: Laplacian::from_tridiagonal(&m),
            damping: Laplacian::from_tridiagonal(&c),
        };
        for j in 0..5 {
            let mode = damped_mode(&chain, e.values[j].sqrt(), &e.vectors[j]).unwrap();
            let nearest = dense
                .iter()
                .map(|z| (z - mode.lambda).norm())
                .fold(f64::INFINITY, f64::min);
            assert!(
                nearest < 1e-9 * mode.lambda.norm(),
                "mode {j}: {} off by {nearest}",
                mode.lambda
            );
            assert!(mode.damping_ratio() > 0.0 && mode.lambda.im > 0.0);
        }
    }
}
