//! Small scalar numerics: Brent's root finder, golden-section minimization, Gauss-Legendre
//! quadrature and small dense elimination. Hand-written because each is a few dozen lines and the crates that offer them
//! (argmin, roots, gauss-quad) would bring a framework or a dependency tree for one function.

/// Root of `f` in `[a, b]` where `f(a)` and `f(b)` have opposite signs, by Brent's method
/// (Brent 1973, "Algorithms for minimization without derivatives", ch. 4), to absolute
/// tolerance `tol`. Returns the root and the number of evaluations of `f`.
pub fn brent_root(f: impl Fn(f64) -> f64, mut a: f64, mut b: f64, tol: f64) -> (f64, usize) {
    let mut fa = f(a);
    let mut fb = f(b);
    let mut evaluations = 2;
    if fa == 0.0 {
        return (a, evaluations);
    }
    if fb == 0.0 {
        return (b, evaluations);
    }
    let (mut c, mut fc) = (a, fa);
    let mut d = b - a;
    let mut e = d;
    for _ in 0..200 {
        if fb.signum() == fc.signum() {
            (c, fc) = (a, fa);
            d = b - a;
            e = d;
        }
        if fc.abs() < fb.abs() {
            (a, fa) = (b, fb);
            (b, fb) = (c, fc);
            (c, fc) = (a, fa);
        }
        let tol1 = 2.0 * f64::EPSILON * b.abs() + 0.5 * tol;
        let m = 0.5 * (c - b);
        if m.abs() <= tol1 || fb == 0.0 {
            return (b, evaluations);
        }
        if e.abs() >= tol1 && fa.abs() > fb.abs() {
            // Inverse quadratic interpolation or secant.
            let s = fb / fa;
            let (mut p, mut q);
            if a == c {
                p = 2.0 * m * s;
                q = 1.0 - s;
            } else {
                let qa = fa / fc;
                let r = fb / fc;
                p = s * (2.0 * m * qa * (qa - r) - (b - a) * (r - 1.0));
                q = (qa - 1.0) * (r - 1.0) * (s - 1.0);
            }
            if p > 0.0 {
                q = -q;
            } else {
                p = -p;
            }
            if 2.0 * p < (3.0 * m * q - (tol1 * q).abs()).min((e * q).abs()) {
                e = d;
                d = p / q;
            } else {
                d = m;
                e = m;
            }
        } else {
            d = m;
            e = m;
        }
        a = b;
        fa = fb;
        b += if d.abs() > tol1 { d } else { tol1.copysign(m) };
        fb = f(b);
        evaluations += 1;
    }
    (b, evaluations)
}

/// Minimum of a unimodal `f` on `[a, b]` by golden-section search to width `tol`:
/// `(argmin, min)`.
pub fn golden_section_min(
    mut f: impl FnMut(f64) -> f64,
    mut a: f64,
    mut b: f64,
    tol: f64,
) -> (f64, f64) {
    let r = (5f64.sqrt() - 1.0) / 2.0;
    let (mut c, mut d) = (b - r * (b - a), a + r * (b - a));
    let (mut fc, mut fd) = (f(c), f(d));
    while b - a > tol {
        if fc < fd {
            (b, d, fd) = (d, c, fc);
            c = b - r * (b - a);
            fc = f(c);
        } else {
            (a, c, fc) = (c, d, fd);
            d = a + r * (b - a);
            fd = f(d);
        }
    }
    let x = 0.5 * (a + b);
    (x, f(x))
}

/// A real or complex entry of [`solve_dense`].
pub trait Scalar:
    Copy
    + PartialEq
    + std::ops::Sub<Output = Self>
    + std::ops::Mul<Output = Self>
    + std::ops::Div<Output = Self>
    + std::ops::SubAssign
    + std::iter::Sum
{
    const ZERO: Self;
    /// |x|, for pivoting.
    fn magnitude(self) -> f64;
    fn is_finite(self) -> bool;
}

impl Scalar for f64 {
    const ZERO: f64 = 0.0;
    fn magnitude(self) -> f64 {
        self.abs()
    }
    fn is_finite(self) -> bool {
        f64::is_finite(self)
    }
}

impl Scalar for num_complex::Complex64 {
    const ZERO: Self = num_complex::Complex64::new(0.0, 0.0);
    fn magnitude(self) -> f64 {
        self.norm()
    }
    fn is_finite(self) -> bool {
        self.re.is_finite() && self.im.is_finite()
    }
}

/// Solve the small dense system `a x = b` (rows of `a`, real or complex) by Gaussian
/// elimination with partial pivoting. Returns None when a pivot is at most `pivot_tolerance`
/// times the largest entry (0: only an exact zero), or the result is not finite. For the
/// few-unknown systems of the tuning Newton step, the modal time step, the motor's electrical
/// step and the Woodbury update of the FRF with motors, where a general LU's setup outweighs
/// the arithmetic and the caller wants a verdict on singularity.
pub fn solve_dense<T: Scalar>(
    mut a: Vec<Vec<T>>,
    mut b: Vec<T>,
    pivot_tolerance: f64,
) -> Option<Vec<T>> {
    let n = b.len();
    let scale = a.iter().flatten().fold(0.0f64, |m, v| m.max(v.magnitude()));
    for c in 0..n {
        let p = (c..n).max_by(|&i, &j| a[i][c].magnitude().total_cmp(&a[j][c].magnitude()))?;
        if a[p][c] == T::ZERO || a[p][c].magnitude() <= pivot_tolerance * scale {
            return None;
        }
        a.swap(c, p);
        b.swap(c, p);
        let pivot_row = a[c].clone();
        for i in c + 1..n {
            let f = a[i][c] / pivot_row[c];
            if f != T::ZERO {
                for (x, y) in a[i][c..].iter_mut().zip(&pivot_row[c..]) {
                    *x -= f * *y;
                }
                let bc = b[c];
                b[i] -= f * bc;
            }
        }
    }
    let mut x = vec![T::ZERO; n];
    for i in (0..n).rev() {
        x[i] = (b[i] - (i + 1..n).map(|j| a[i][j] * x[j]).sum::<T>()) / a[i][i];
    }
    x.iter().all(|v| v.is_finite()).then_some(x)
}

/// Nodes and weights of the n-point Gauss-Legendre rule on [-1, 1] (Newton on P_n).
pub fn gauss_legendre(n: usize) -> Vec<(f64, f64)> {
    let mut rule = Vec::with_capacity(n);
    for i in 0..n {
        let mut x = (std::f64::consts::PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
        let mut dp = 0.0;
        for _ in 0..100 {
            let (mut p0, mut p1) = (1.0, x);
            for k in 2..=n {
                let p2 = ((2 * k - 1) as f64 * x * p1 - (k - 1) as f64 * p0) / k as f64;
                p0 = p1;
                p1 = p2;
            }
            let pn = if n == 0 {
                1.0
            } else if n == 1 {
                x
            } else {
                p1
            };
            let pn1 = if n == 1 { 1.0 } else { p0 };
            dp = n as f64 * (x * pn - pn1) / (x * x - 1.0);
            let dx = pn / dp;
            x -= dx;
            if dx.abs() < 1e-16 {
                break;
            }
        }
        rule.push((x, 2.0 / ((1.0 - x * x) * dp * dp)));
    }
    rule
}

/// Makes faer's dense kernels run on the calling thread, once at program start.
///
/// tordyn's dense systems are small (the modal model's ~6-20 modes, a drive's 4 x 4): faer's
/// default rayon dispatch costs more than their arithmetic, and the parallel work of a
/// command (frequencies, currents, runs) already occupies every core through rayon, so
/// nesting another level only adds context switches.
pub fn use_sequential_dense_kernels() {
    faer::set_global_parallelism(faer::Par::Seq);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn brent_finds_a_cubic_root_quickly() {
        let (x, n) = brent_root(|x| x * x * x - 2.0 * x - 5.0, 2.0, 3.0, 1e-14);
        assert!((x - 2.0945514815423265).abs() < 1e-13);
        assert!(n < 15, "{n} evaluations");
    }

    #[test]
    fn gauss_legendre_integrates_polynomials_exactly() {
        let rule = gauss_legendre(8);
        let w: f64 = rule.iter().map(|(_, w)| w).sum();
        assert!((w - 2.0).abs() < 1e-14);
        // Degree 15 is exact for 8 points: int x^14 = 2/15.
        let i: f64 = rule.iter().map(|(x, w)| w * x.powi(14)).sum();
        assert!((i - 2.0 / 15.0).abs() < 1e-14);
    }

    #[test]
    fn solve_dense_pivots_and_reports_singular_systems() {
        // A zero leading entry needs the row interchange.
        let x = solve_dense(
            vec![
                vec![0.0, 2.0, 1.0],
                vec![1.0, 1.0, 0.0],
                vec![3.0, 0.0, 1.0],
            ],
            vec![6.0, 3.0, 5.0],
            0.0,
        )
        .unwrap();
        for (got, want) in x.iter().zip([1.0, 2.0, 2.0]) {
            assert!((got - want).abs() < 1e-14, "{x:?}");
        }
        assert!(solve_dense(vec![vec![1.0, 2.0], vec![2.0, 4.0]], vec![1.0, 2.0], 0.0).is_none());
        assert!(solve_dense(
            vec![vec![1.0, 2.0], vec![1.0, 2.0 + 1e-12]],
            vec![1.0, 2.0],
            1e-9
        )
        .is_none());
    }

    #[test]
    fn golden_section_finds_a_parabola_minimum() {
        let (x, v) = golden_section_min(|x| (x - 0.3).powi(2) + 1.0, -1.0, 2.0, 1e-9);
        // A minimum is resolved only to ~sqrt(eps) ~ 1.5e-8: below that f is flat in floats.
        assert!((x - 0.3).abs() < 3e-8 && (v - 1.0).abs() < 1e-15, "{x}");
    }
}
