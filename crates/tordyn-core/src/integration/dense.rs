//! Small dense kernels for the time integrator: an LU factorization with partial pivoting kept
//! in preallocated storage (the modal step matrix, N ~ 12) and an in-place solve of the tiny
//! systems of a step (the 4 x 4 electrical step, the Newton system of the drive torques).
//! Sequential and allocation-free by design: a step is far too small for parallelism or for a
//! general library's dispatch (issue 12: faer's LU of a 12 x 12 matrix went through rayon).

/// LU factors `P A = L U` of an n x n matrix, row-major, refilled in place.
#[derive(Debug, Clone)]
pub(super) struct Lu {
    n: usize,
    lu: Vec<f64>,
    piv: Vec<usize>,
}

impl Lu {
    pub(super) fn new(n: usize) -> Self {
        Lu {
            n,
            lu: vec![0.0; n * n],
            piv: vec![0; n],
        }
    }

    /// Factor the matrix with entries `entry(i, j)`; false if it is singular (a zero pivot,
    /// or one below 1e-300 of the largest entry) or not finite.
    pub(super) fn factor(&mut self, entry: impl Fn(usize, usize) -> f64) -> bool {
        let n = self.n;
        let mut scale = 0.0f64;
        let mut finite = true;
        for i in 0..n {
            for j in 0..n {
                let v = entry(i, j);
                self.lu[i * n + j] = v;
                // f64::max drops NaN, so finiteness is checked entry by entry.
                finite &= v.is_finite();
                scale = scale.max(v.abs());
            }
        }
        if !finite {
            return false;
        }
        lu_in_place(&mut self.lu, &mut self.piv, n, scale * 1e-300)
    }

    /// `out` with `A out = rhs`; false if the result is not finite.
    pub(super) fn solve_into(&self, rhs: &[f64], out: &mut [f64]) -> bool {
        out.copy_from_slice(rhs);
        lu_solve(&self.lu, &self.piv, self.n, out);
        out.iter().all(|v| v.is_finite())
    }

    /// The inverse, row-major, into `inv` (n x n): for a matrix solved against many times, one
    /// product per solve is cheaper than two dependent triangular sweeps.
    pub(super) fn inverse_into(&self, inv: &mut [f64]) -> bool {
        let n = self.n;
        let mut col = vec![0.0; n];
        for c in 0..n {
            col.fill(0.0);
            col[c] = 1.0;
            lu_solve(&self.lu, &self.piv, n, &mut col);
            for r in 0..n {
                inv[r * n + c] = col[r];
            }
        }
        inv.iter().all(|v| v.is_finite())
    }
}

/// Gaussian elimination with partial pivoting of the row-major n x n `a` in place (L below the
/// diagonal with unit diagonal, U on and above), row interchanges in `piv`; false if a pivot
/// is at most `tiny` in magnitude.
#[inline(always)]
fn lu_in_place(a: &mut [f64], piv: &mut [usize], n: usize, tiny: f64) -> bool {
    for c in 0..n {
        let mut p = c;
        for r in c + 1..n {
            if a[r * n + c].abs() > a[p * n + c].abs() {
                p = r;
            }
        }
        piv[c] = p;
        let pivot = a[p * n + c];
        if pivot == 0.0 || pivot.abs() <= tiny || !pivot.is_finite() {
            return false;
        }
        if p != c {
            for j in 0..n {
                a.swap(c * n + j, p * n + j);
            }
        }
        for r in c + 1..n {
            let f = a[r * n + c] / pivot;
            a[r * n + c] = f;
            if f != 0.0 {
                for j in c + 1..n {
                    a[r * n + j] -= f * a[c * n + j];
                }
            }
        }
    }
    true
}

/// Solve with the factors of [`lu_in_place`], `b` overwritten by the solution.
#[inline(always)]
fn lu_solve(a: &[f64], piv: &[usize], n: usize, b: &mut [f64]) {
    // The factorization swapped whole rows (L's multipliers too): P first, then L.
    for (c, &p) in piv.iter().enumerate().take(n) {
        b.swap(c, p);
    }
    for c in 0..n {
        let bc = b[c];
        for r in c + 1..n {
            b[r] -= a[r * n + c] * bc;
        }
    }
    for i in (0..n).rev() {
        let mut s = b[i];
        for j in i + 1..n {
            s -= a[i * n + j] * b[j];
        }
        b[i] = s / a[i * n + i];
    }
}

/// Solve the row-major n x n system `a x = b` in place (`a` destroyed, `b` becomes x), with
/// partial pivoting; false if singular or the result is not finite. `piv` needs n entries.
pub(super) fn solve_in_place(a: &mut [f64], b: &mut [f64], piv: &mut [usize]) -> bool {
    let n = b.len();
    let scale = a.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    if !scale.is_finite() || !lu_in_place(a, piv, n, scale * 1e-300) {
        return false;
    }
    lu_solve(a, piv, n, b);
    b.iter().all(|v| v.is_finite())
}

/// LU factors of a 4 x 4 matrix on the stack, for several right-hand sides.
pub(crate) struct Lu4 {
    a: [f64; 16],
    piv: [usize; 4],
}

impl Lu4 {
    pub(crate) fn new(m: &[[f64; 4]; 4]) -> Option<Self> {
        let mut a = [0.0; 16];
        for r in 0..4 {
            a[4 * r..4 * r + 4].copy_from_slice(&m[r]);
        }
        let scale = a.iter().fold(0.0f64, |s, v| s.max(v.abs()));
        let mut piv = [0usize; 4];
        (scale.is_finite() && lu_in_place(&mut a, &mut piv, 4, scale * 1e-300))
            .then_some(Lu4 { a, piv })
    }

    pub(crate) fn solve(&self, mut b: [f64; 4]) -> Option<[f64; 4]> {
        lu_solve(&self.a, &self.piv, 4, &mut b);
        b.iter().all(|v| v.is_finite()).then_some(b)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lu_solves_a_system_that_needs_pivoting_and_refuses_a_singular_one() {
        // [[0, 2, 1], [1, 1, 0], [4, 0, 2]] x = b for x = (1, -2, 3).
        let m = [[0.0, 2.0, 1.0], [1.0, 1.0, 0.0], [4.0, 0.0, 2.0]];
        let x = [1.0, -2.0, 3.0];
        let b: Vec<f64> = m
            .iter()
            .map(|r| r.iter().zip(&x).map(|(a, b)| a * b).sum())
            .collect();
        let mut lu = Lu::new(3);
        assert!(lu.factor(|i, j| m[i][j]));
        let mut out = [0.0; 3];
        assert!(lu.solve_into(&b, &mut out));
        for (o, e) in out.iter().zip(&x) {
            // Reason: a well-conditioned 3 x 3 system solves to rounding.
            assert!((o - e).abs() < 1e-14, "{out:?}");
        }
        assert!(!lu.factor(|i, j| [[1.0, 2.0, 3.0], [2.0, 4.0, 6.0], [0.0, 1.0, 1.0]][i][j]));
        let s = Lu4::new(&[
            [0.0, 1.0, 0.0, 0.0],
            [1.0, 0.0, 0.0, 0.0],
            [0.0, 0.0, 2.0, 0.0],
            [0.0, 0.0, 0.0, 4.0],
        ])
        .unwrap()
        .solve([1.0, 2.0, 3.0, 4.0])
        .unwrap();
        assert_eq!(s, [2.0, 1.0, 1.5, 1.0]);
    }
}
