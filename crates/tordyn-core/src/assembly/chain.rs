//! Banded numerics of a serial chain: symmetric tridiagonal matrices, their LDL^T inertia
//! (Sturm) count, and O(n) solves.
//!
//! Hand-written because a chain's matrices are tridiagonal and every operation here is a
//! three-term recurrence: a general banded or sparse factorization (faer) would add indexing
//! and allocation to a loop of a few flops per row.

use num_complex::Complex64;

/// Symmetric tridiagonal matrix: `diag[i] = A[i][i]`, `off[i] = A[i][i+1] = A[i+1][i]`.
#[derive(Debug, Clone, PartialEq)]
pub struct SymTridiagonal {
    pub diag: Vec<f64>,
    pub off: Vec<f64>,
}

impl SymTridiagonal {
    /// Zero matrix of order `n`.
    pub fn zeros(n: usize) -> Self {
        SymTridiagonal {
            diag: vec![0.0; n],
            off: vec![0.0; n.saturating_sub(1)],
        }
    }

    /// Order of the matrix.
    pub fn len(&self) -> usize {
        self.diag.len()
    }

    /// True for the empty matrix.
    pub fn is_empty(&self) -> bool {
        self.diag.is_empty()
    }

    /// Add the symmetric 2x2 block `[[a, b], [b, a]]` at rows/cols `i, i+1`.
    pub fn add_element(&mut self, i: usize, (a, b): (f64, f64)) {
        self.diag[i] += a;
        self.diag[i + 1] += a;
        self.off[i] += b;
    }

    /// `y = A x`.
    pub fn mul_vec(&self, x: &[f64]) -> Vec<f64> {
        let n = self.len();
        let mut y: Vec<f64> = (0..n).map(|i| self.diag[i] * x[i]).collect();
        for i in 0..n.saturating_sub(1) {
            y[i] += self.off[i] * x[i + 1];
            y[i + 1] += self.off[i] * x[i];
        }
        y
    }

    /// `x^T A y`.
    pub fn form(&self, x: &[f64], y: &[f64]) -> f64 {
        self.mul_vec(y).iter().zip(x).map(|(a, b)| a * b).sum()
    }

    /// Keep the rows and columns where `keep` is true. Dropping a node of a chain leaves a
    /// tridiagonal matrix whose neighbours are uncoupled (off-diagonal 0).
    pub fn restrict(&self, keep: &[bool]) -> SymTridiagonal {
        let idx: Vec<usize> = (0..self.len()).filter(|&i| keep[i]).collect();
        let diag = idx.iter().map(|&i| self.diag[i]).collect();
        let off = idx
            .windows(2)
            .map(|w| {
                if w[1] == w[0] + 1 {
                    self.off[w[0]]
                } else {
                    0.0
                }
            })
            .collect();
        SymTridiagonal { diag, off }
    }

    /// Diagonal and off-diagonal of the complex dynamic stiffness `K - omega^2 M + i omega C` of
    /// three matrices of the same order (`self` = K), omega in rad/s.
    pub fn dynamic_stiffness(
        &self,
        mass: &SymTridiagonal,
        damping: &SymTridiagonal,
        omega_rad_s: f64,
    ) -> (Vec<Complex64>, Vec<Complex64>) {
        let w = omega_rad_s;
        let entry = |k: f64, m: f64, c: f64| Complex64::new(k - w * w * m, w * c);
        let diag = (0..self.diag.len())
            .map(|i| entry(self.diag[i], mass.diag[i], damping.diag[i]))
            .collect();
        let off = (0..self.off.len())
            .map(|i| entry(self.off[i], mass.off[i], damping.off[i]))
            .collect();
        (diag, off)
    }

    /// Dense copy (for tests and small problems).
    pub fn to_dense(&self) -> Vec<Vec<f64>> {
        let n = self.len();
        let mut a = vec![vec![0.0; n]; n];
        for i in 0..n {
            a[i][i] = self.diag[i];
            if i + 1 < n {
                a[i][i + 1] = self.off[i];
                a[i + 1][i] = self.off[i];
            }
        }
        a
    }
}

/// Number of eigenvalues of the pencil `(K, M)` below `sigma` (M positive definite): the count
/// of negative pivots of the LDL^T factorization of `K - sigma M` (Sylvester's law of inertia).
/// An exactly zero pivot is replaced by a tiny positive one, the standard tie-breaking rule:
/// an eigenvalue equal to `sigma` then counts as not below it.
pub fn sturm_count(k: &SymTridiagonal, m: &SymTridiagonal, sigma: f64) -> usize {
    negative_pivots(
        k.len(),
        |i| k.diag[i] - sigma * m.diag[i],
        |i| k.off[i] - sigma * m.off[i],
    )
}

/// Number of negative pivots in the LDL^T factorization of the symmetric tridiagonal matrix
/// with diagonal `diag(i)` and off-diagonal `off(i)` (row i to i+1): its count of negative
/// eigenvalues. An exactly zero pivot is replaced by a tiny positive one.
pub fn negative_pivots(n: usize, diag: impl Fn(usize) -> f64, off: impl Fn(usize) -> f64) -> usize {
    let mut count = 0;
    let mut pivot = 1.0;
    for i in 0..n {
        let a = diag(i);
        let d = if i == 0 {
            a
        } else {
            let b = off(i - 1);
            a - b * b / pivot
        };
        pivot = if d == 0.0 {
            f64::MIN_POSITIVE.sqrt() * (1.0 + a.abs())
        } else {
            d
        };
        if pivot < 0.0 {
            count += 1;
        }
    }
    count
}

/// `sign(det A) |det A|^(1/n)` of a symmetric tridiagonal matrix, from its LDL^T pivots:
/// continuous, changes sign where det A does, and never overflows (the geometric mean of the
/// pivots instead of their product).
pub fn signed_det_root(a: &SymTridiagonal) -> f64 {
    let n = a.len();
    let mut negative = false;
    let mut log_sum = 0.0;
    let mut pivot = 1.0;
    for i in 0..n {
        let d = if i == 0 {
            a.diag[0]
        } else {
            a.diag[i] - a.off[i - 1] * a.off[i - 1] / pivot
        };
        if d == 0.0 {
            return 0.0;
        }
        negative ^= d < 0.0;
        log_sum += d.abs().ln();
        pivot = d;
    }
    let root = (log_sum / n.max(1) as f64).exp();
    if negative {
        -root
    } else {
        root
    }
}

/// Scalar field a tridiagonal solve works in (real for eigenvectors, complex for forced and
/// damped responses).
pub trait Field:
    Copy
    + std::ops::Add<Output = Self>
    + std::ops::Sub<Output = Self>
    + std::ops::Mul<Output = Self>
    + std::ops::Div<Output = Self>
{
    fn zero() -> Self;
    fn one() -> Self;
    fn magnitude(self) -> f64;
    /// `|re| + |im|`: within a factor sqrt(2) of [`Field::magnitude`], without its square
    /// root, for residual checks.
    fn size(self) -> f64;
    fn is_finite(self) -> bool;
    /// `1 / self`, without overflow or underflow of intermediate squares.
    fn recip(self) -> Self {
        Self::one() / self
    }
}

impl Field for f64 {
    fn zero() -> Self {
        0.0
    }
    fn one() -> Self {
        1.0
    }
    fn magnitude(self) -> f64 {
        self.abs()
    }
    fn size(self) -> f64 {
        self.abs()
    }
    fn is_finite(self) -> bool {
        f64::is_finite(self)
    }
}

impl Field for Complex64 {
    fn zero() -> Self {
        Complex64::new(0.0, 0.0)
    }
    fn one() -> Self {
        Complex64::new(1.0, 0.0)
    }
    fn magnitude(self) -> f64 {
        self.norm()
    }
    fn size(self) -> f64 {
        self.l1_norm()
    }
    fn is_finite(self) -> bool {
        self.re.is_finite() && self.im.is_finite()
    }
    /// Plain `conj / |z|^2` where `|z|^2` neither overflows nor underflows (|re|, |im| within
    /// 2^-500 .. 2^500), else scaled by a power of two first (exact): no libm call.
    fn recip(self) -> Self {
        complex_recip(self)
    }
}

/// `1 / z`: the plain formula within a safe range, scaled by an exact power of two outside it
/// (Smith-like safety without a division per component). Infinite or NaN for z = 0 or
/// non-finite z, as the plain formula.
#[inline]
pub fn complex_recip(z: Complex64) -> Complex64 {
    const LOW: f64 = 3.054936363499605e-151; // 2^-500
    const HIGH: f64 = 3.273390607896142e150; // 2^500
    let m = z.re.abs().max(z.im.abs());
    if m > LOW && m < HIGH {
        let q = 1.0 / (z.re * z.re + z.im * z.im);
        return Complex64::new(z.re * q, -z.im * q);
    }
    if m == 0.0 || !m.is_finite() {
        return Complex64::new(1.0, 0.0) / z;
    }
    // s = 2^-e brings the larger component near 1; 1/z = s / (s z).
    let e = m.log2().round();
    let s = (-e).exp2();
    let (a, b) = (z.re * s, z.im * s);
    let q = s / (a * a + b * b);
    Complex64::new(a * q, -b * q)
}

/// `|z|`: `sqrt(re^2 + im^2)` where the squares neither overflow nor underflow, libm `hypot`
/// only outside that range.
#[inline]
pub fn complex_abs(z: Complex64) -> f64 {
    const LOW: f64 = 3.054936363499605e-151; // 2^-500
    const HIGH: f64 = 3.273390607896142e150; // 2^500
    let m = z.re.abs().max(z.im.abs());
    if m > LOW && m < HIGH {
        (z.re * z.re + z.im * z.im).sqrt()
    } else {
        z.norm()
    }
}

/// Solve the general tridiagonal system `lower[i-1] x[i-1] + diag[i] x[i] + upper[i] x[i+1] = b[i]`
/// by Gaussian elimination with partial pivoting (LAPACK `gtsv`), O(n). Returns None when the
/// matrix is singular to working precision or the result is not finite.
pub fn solve_tridiagonal<T: Field>(
    lower: &[T],
    diag: &[T],
    upper: &[T],
    b: &[T],
) -> Option<Vec<T>> {
    let n = diag.len();
    if n == 0 {
        return Some(Vec::new());
    }
    let mut d = diag.to_vec();
    let mut du = upper.to_vec();
    // After elimination `dl[i]` holds the second superdiagonal created by row interchanges.
    let mut dl = lower.to_vec();
    let mut x = b.to_vec();
    let scale = diag
        .iter()
        .map(|v| v.magnitude())
        .fold(0.0, f64::max)
        .max(f64::MIN_POSITIVE);
    let tiny = scale * 1e-300;
    for i in 0..n - 1 {
        if d[i].magnitude() >= dl[i].magnitude() {
            if d[i].magnitude() <= tiny {
                return None;
            }
            let f = dl[i] / d[i];
            d[i + 1] = d[i + 1] - f * du[i];
            x[i + 1] = x[i + 1] - f * x[i];
            dl[i] = T::zero();
        } else {
            let f = d[i] / dl[i];
            d[i] = dl[i];
            let tmp = d[i + 1];
            d[i + 1] = du[i] - f * tmp;
            if i + 1 < n - 1 {
                dl[i] = du[i + 1];
                du[i + 1] = T::zero() - f * dl[i];
            } else {
                dl[i] = T::zero();
            }
            du[i] = tmp;
            let t = x[i];
            x[i] = x[i + 1];
            x[i + 1] = t - f * x[i + 1];
        }
    }
    if d[n - 1].magnitude() <= tiny {
        return None;
    }
    x[n - 1] = x[n - 1] / d[n - 1];
    if n > 1 {
        x[n - 2] = (x[n - 2] - du[n - 2] * x[n - 1]) / d[n - 2];
    }
    for i in (0..n.saturating_sub(2)).rev() {
        x[i] = (x[i] - du[i] * x[i + 1] - dl[i] * x[i + 2]) / d[i];
    }
    x.iter().all(|v| v.is_finite()).then_some(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn example(n: usize) -> (SymTridiagonal, SymTridiagonal) {
        let mut k = SymTridiagonal::zeros(n);
        let mut m = SymTridiagonal::zeros(n);
        for i in 0..n - 1 {
            let s = 1.0 + (i as f64 * 0.7).sin().abs();
            k.add_element(i, (s, -s));
            m.add_element(i, (s / 3.0, s / 6.0));
        }
        k.diag[0] += 2.0;
        (k, m)
    }

    #[test]
    fn sturm_count_matches_dense_eigenvalues() {
        let (k, m) = example(9);
        use faer::linalg::solvers::DenseSolveCore;
        let kd = faer::Mat::from_fn(9, 9, |i, j| k.to_dense()[i][j]);
        let md = faer::Mat::from_fn(9, 9, |i, j| m.to_dense()[i][j]);
        // M^{-1/2} K M^{-1/2} via Cholesky: L^{-1} K L^{-T}.
        let llt = md.llt(faer::Side::Lower).unwrap();
        let l = llt.L().to_owned();
        let linv = l.partial_piv_lu().inverse();
        let a = &linv * &kd * linv.transpose();
        let ev = a.self_adjoint_eigenvalues(faer::Side::Lower).unwrap();
        for sigma in [0.1, 0.5, 1.0, 3.0, 7.0, 20.0, 100.0] {
            let dense = ev.iter().filter(|&&l| l < sigma).count();
            assert_eq!(sturm_count(&k, &m, sigma), dense, "sigma {sigma}");
        }
    }

    #[test]
    fn tridiagonal_solve_with_pivoting_reproduces_rhs() {
        let n = 7;
        let lower: Vec<f64> = (0..n - 1).map(|i| 3.0 + i as f64).collect();
        let diag: Vec<f64> = (0..n)
            .map(|i| if i % 2 == 0 { 1e-3 } else { 2.0 })
            .collect();
        let upper: Vec<f64> = (0..n - 1).map(|i| -1.0 - 0.5 * i as f64).collect();
        let b: Vec<f64> = (0..n).map(|i| (i as f64).cos()).collect();
        let x = solve_tridiagonal(&lower, &diag, &upper, &b).unwrap();
        // Backward error: the residual is small relative to |A| |x| (partial pivoting is
        // backward stable; the system itself is ill-conditioned by the tiny pivots).
        for i in 0..n {
            let mut r = diag[i] * x[i];
            let mut size = (diag[i] * x[i]).abs();
            if i > 0 {
                r += lower[i - 1] * x[i - 1];
                size += (lower[i - 1] * x[i - 1]).abs();
            }
            if i + 1 < n {
                r += upper[i] * x[i + 1];
                size += (upper[i] * x[i + 1]).abs();
            }
            assert!((r - b[i]).abs() <= 1e-14 * size, "row {i}: {r} vs {}", b[i]);
        }
    }

    #[test]
    fn singular_tridiagonal_is_reported() {
        let x = solve_tridiagonal(&[1.0], &[1.0, 1.0], &[1.0], &[1.0, 2.0]);
        assert!(x.is_none());
    }
}
