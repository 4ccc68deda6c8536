//! Small dense kernels for the time integrator: an LDL^T factorization kept in preallocated
//! storage (the modal step matrix, N ~ 12, symmetric positive definite) and an in-place LU
//! solve of the tiny unsymmetric systems of a step (the 4 x 4 electrical step, the Newton
//! system of the drive torques). Sequential and allocation-free by design: a step is far too
//! small for parallelism or for a general library's dispatch (issue 12: faer's LU of a 12 x 12
//! matrix went through rayon).

use super::structure::nan_unless_finite;

/// LDL^T factors of a symmetric positive definite n x n matrix, refilled in place: L unit lower
/// triangular (row-major, below the diagonal), D kept as reciprocals. Without pivoting, which is
/// stable for a definite matrix (the modal step matrix `M + a C + b K + sum alpha u u^T` with M
/// positive definite, C and K semi-definite, a, b, alpha >= 0), and half the work of a pivoted
/// LU (event location refactors it for every trial sub-step).
#[derive(Debug, Clone)]
pub(super) struct Ldlt {
    n: usize,
    l: Vec<f64>,
    d_inv: Vec<f64>,
    /// Row j of L scaled by D, for the elimination.
    w: Vec<f64>,
}

impl Ldlt {
    pub(super) fn new(n: usize) -> Self {
        Ldlt {
            n,
            l: vec![0.0; n * n],
            d_inv: vec![0.0; n],
            w: vec![0.0; n],
        }
    }

    /// Factor the symmetric matrix `fill` writes into the row-major n x n storage it is given
    /// (only its lower triangle is read); false if an entry is not finite or a pivot is not
    /// clearly positive (at most 1e-300 of the largest entry: singular or not definite to
    /// working precision).
    pub(super) fn factor_filled(&mut self, fill: impl FnOnce(&mut [f64])) -> bool {
        let n = self.n;
        fill(&mut self.l);
        let mut scale = 0.0f64;
        // `probe` is NaN iff an entry is not finite: f64::max drops NaN.
        let mut probe = 0.0;
        for v in &self.l {
            scale = scale.max(v.abs());
            probe += nan_unless_finite(*v);
        }
        if probe != 0.0 {
            return false;
        }
        let tiny = 1e-300 * scale;
        for j in 0..n {
            // d_j = a_jj - sum_k l_jk^2 d_k; w_k = l_jk d_k.
            let rest = &mut self.l[j * n..];
            let row_j = &rest[..n];
            let mut d = row_j[j];
            for ((w, l), di) in self.w[..j].iter_mut().zip(&row_j[..j]).zip(&self.d_inv) {
                *w = l / di;
                d -= *w * l;
            }
            if !(d > tiny && d.is_finite()) {
                return false;
            }
            let d_inv = 1.0 / d;
            self.d_inv[j] = d_inv;
            // l_ij = (a_ij - sum_k l_ik w_k) / d_j for the rows below.
            let w = &self.w[..j];
            for row in rest[n..].chunks_exact_mut(n) {
                let s: f64 = row[..j].iter().zip(w).map(|(l, w)| l * w).sum();
                row[j] = (row[j] - s) * d_inv;
            }
        }
        true
    }

    /// `out` with `A out = rhs`; false if the result is not finite.
    pub(super) fn solve_into(&self, rhs: &[f64], out: &mut [f64]) -> bool {
        let n = self.n;
        let out = &mut out[..n];
        out.copy_from_slice(&rhs[..n]);
        // L y = rhs by rows, then D, then L^T x = y by columns of L (the rows of L^T's
        // transpose): each a contiguous axpy.
        for (i, row) in self.l.chunks_exact(n).enumerate().skip(1) {
            let s: f64 = row[..i].iter().zip(&out[..i]).map(|(l, x)| l * x).sum();
            out[i] -= s;
        }
        for (x, d) in out.iter_mut().zip(&self.d_inv) {
            *x *= d;
        }
        let mut probe = 0.0;
        for (i, row) in self.l.chunks_exact(n).enumerate().rev() {
            let xi = out[i];
            probe += nan_unless_finite(xi);
            for (x, l) in out[..i].iter_mut().zip(&row[..i]) {
                *x -= l * xi;
            }
        }
        probe == 0.0
    }

    /// The inverse, row-major, into `inv` (n x n): for a matrix solved against many times, one
    /// product per solve is cheaper than two dependent triangular sweeps.
    pub(super) fn inverse_into(&self, inv: &mut [f64]) -> bool {
        let n = self.n;
        let (mut unit, mut col) = (vec![0.0; n], vec![0.0; n]);
        for c in 0..n {
            unit.fill(0.0);
            unit[c] = 1.0;
            if !self.solve_into(&unit, &mut col) {
                return false;
            }
            for r in 0..n {
                inv[r * n + c] = col[r];
            }
        }
        true
    }
}

/// Gaussian elimination with partial pivoting of the row-major n x n `a` in place (L below the
/// diagonal with unit diagonal, U on and above), row interchanges in `piv`; false if a pivot
/// is at most `tiny` in magnitude. The row updates run on row slices (no bounds checks, the
/// inner loop vectorizes): event location refactors the modal step matrix every trial.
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
            let (top, bottom) = a.split_at_mut(p * n);
            top[c * n..(c + 1) * n].swap_with_slice(&mut bottom[..n]);
        }
        let (upper, lower) = a.split_at_mut((c + 1) * n);
        let pivot_row = &upper[c * n + c + 1..(c + 1) * n];
        for row in lower.chunks_exact_mut(n) {
            let f = row[c] / pivot;
            row[c] = f;
            if f != 0.0 {
                for (x, u) in row[c + 1..].iter_mut().zip(pivot_row) {
                    *x -= f * u;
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
    let b = &mut b[..n];
    for (i, row) in a.chunks_exact(n).enumerate().skip(1) {
        let s: f64 = row[..i].iter().zip(&b[..i]).map(|(l, x)| l * x).sum();
        b[i] -= s;
    }
    for (i, row) in a.chunks_exact(n).enumerate().rev() {
        let s: f64 = row[i + 1..]
            .iter()
            .zip(&b[i + 1..])
            .map(|(u, x)| u * x)
            .sum();
        b[i] = (b[i] - s) / row[i];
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

/// Solve `m x = b` for a 4 x 4 `m` whose lower-left 2 x 2 block is zero (block upper
/// triangular: the last two unknowns do not depend on the first two), by two 2 x 2 solves;
/// None if a diagonal block is singular or the result is not finite.
///
/// Why: the field-oriented brake's trapezoidal step matrix has this shape (its current loops
/// drive the rotor flux, never the reverse) and is refactored at every step, because the
/// slip frequency follows the commanded torque; a general LU with pivoting was a tenth of a
/// FEM step with the machines.
pub(crate) fn solve_block_upper_4(m: &[[f64; 4]; 4], b: [f64; 4]) -> Option<[f64; 4]> {
    debug_assert!(m[2][..2].iter().chain(&m[3][..2]).all(|&v| v == 0.0));
    let solve2 = |a: [f64; 4], r: [f64; 2]| -> Option<[f64; 2]> {
        let det = a[0] * a[3] - a[1] * a[2];
        let scale = a.iter().fold(0.0f64, |s, v| s.max(v.abs()));
        // Singular to working precision: refuse rather than return 1e16-scaled noise.
        if det.abs() <= 1e-14 * scale * scale || !det.is_finite() {
            return None;
        }
        Some([
            (a[3] * r[0] - a[1] * r[1]) / det,
            (a[0] * r[1] - a[2] * r[0]) / det,
        ])
    };
    let [x2, x3] = solve2([m[2][2], m[2][3], m[3][2], m[3][3]], [b[2], b[3]])?;
    let r0 = b[0] - m[0][2] * x2 - m[0][3] * x3;
    let r1 = b[1] - m[1][2] * x2 - m[1][3] * x3;
    let [x0, x1] = solve2([m[0][0], m[0][1], m[1][0], m[1][1]], [r0, r1])?;
    let x = [x0, x1, x2, x3];
    x.iter().all(|v| v.is_finite()).then_some(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ldlt_solves_a_definite_system_and_refuses_a_semidefinite_or_indefinite_one() {
        // A = B B^T + I for B = [[1, 2, 0], [0, 1, 3], [2, 0, 1]]: definite; x = (1, -2, 3).
        let a = [[6.0, 2.0, 2.0], [2.0, 11.0, 3.0], [2.0, 3.0, 6.0]];
        let x = [1.0, -2.0, 3.0];
        let b: Vec<f64> = a
            .iter()
            .map(|r| r.iter().zip(&x).map(|(a, b)| a * b).sum())
            .collect();
        let mut f = Ldlt::new(3);
        assert!(f.factor_filled(|m| m.copy_from_slice(&a.concat())));
        let mut out = [0.0; 3];
        assert!(f.solve_into(&b, &mut out));
        let mut inv = [0.0; 9];
        assert!(f.inverse_into(&mut inv));
        for i in 0..3 {
            // Reason: a well-conditioned 3 x 3 system solves to rounding.
            assert!((out[i] - x[i]).abs() < 1e-14, "{out:?}");
            let via_inverse: f64 = (0..3).map(|j| inv[3 * i + j] * b[j]).sum();
            assert!((via_inverse - x[i]).abs() < 1e-13, "{inv:?}");
        }
        // u u^T (rank one: the second pivot is 0) and an indefinite matrix are refused.
        let semi = [1.0, 2.0, 3.0, 2.0, 4.0, 6.0, 3.0, 6.0, 9.0];
        assert!(!f.factor_filled(|m| m.copy_from_slice(&semi)));
        let indefinite = [1.0, 2.0, 0.0, 2.0, 1.0, 0.0, 0.0, 0.0, 1.0];
        assert!(!f.factor_filled(|m| m.copy_from_slice(&indefinite)));
        let nan = [1.0, 0.0, 0.0, 0.0, f64::NAN, 0.0, 0.0, 0.0, 1.0];
        assert!(!f.factor_filled(|m| m.copy_from_slice(&nan)));
    }

    /// The refusal is relative: a pivot at most 1e-300 of the largest entry is singular to
    /// working precision at any scale of the matrix (a step matrix in kg m^2 of a large
    /// machine or of a micro-drive), and the zero matrix has no pivot at all.
    #[test]
    fn ldlt_refuses_a_pivot_below_1e_300_of_the_largest_entry_at_any_scale() {
        let mut f = Ldlt::new(2);
        for big in [1e-10, 1.0, 1e200] {
            // Pivots 1e-290 and 1e-310 of the largest entry (subnormal at 1e-10).
            let clear = [big, 0.0, 0.0, big * 1e-290];
            assert!(f.factor_filled(|m| m.copy_from_slice(&clear)), "{clear:?}");
            let singular = [big, 0.0, 0.0, big * 1e-290 * 1e-20];
            assert!(
                !f.factor_filled(|m| m.copy_from_slice(&singular)),
                "{singular:?}"
            );
        }
        assert!(!f.factor_filled(|m| m.fill(0.0)));
        let mut one = Ldlt::new(1);
        assert!(!one.factor_filled(|m| m.fill(0.0)));
        assert!(one.factor_filled(|m| m.fill(2.0)));
        let mut x = [0.0];
        assert!(one.solve_into(&[3.0], &mut x));
        assert_eq!(x, [1.5]);
    }

    #[test]
    fn lu_solves_a_system_that_needs_pivoting_and_refuses_a_singular_one() {
        // [[0, 2, 1], [1, 1, 0], [4, 0, 2]] x = b for x = (1, -2, 3).
        let m = [[0.0, 2.0, 1.0], [1.0, 1.0, 0.0], [4.0, 0.0, 2.0]];
        let x = [1.0, -2.0, 3.0];
        let b: Vec<f64> = m
            .iter()
            .map(|r| r.iter().zip(&x).map(|(a, b)| a * b).sum())
            .collect();
        let mut scratch = m.concat();
        let mut out = b.clone();
        let mut piv = [0usize; 3];
        assert!(solve_in_place(&mut scratch, &mut out, &mut piv));
        for (o, e) in out.iter().zip(&x) {
            // Reason: a well-conditioned 3 x 3 system solves to rounding.
            assert!((o - e).abs() < 1e-14, "{out:?}");
        }
        // The interchange at every column, not only the first: after the first elimination
        // the second column holds 1e-13, 0 and 2 (a solve keeping the 1e-13 pivot errs by 1e-3;
        // the matrix is well conditioned, the error of a pivoted solve is rounding).
        let m4 = [
            [2.0, 1e-13, 1e-13, 2.0],
            [-1.0, 1e-13, 2.0, -1.0],
            [-1.0, 0.0, 0.0, 2.0],
            [-1.0, 2.0, -1.0, 1.0],
        ];
        let x4 = [1.0, -2.0, 3.0, 0.5];
        let mut out4: Vec<f64> = m4
            .iter()
            .map(|r| r.iter().zip(&x4).map(|(a, b)| a * b).sum())
            .collect();
        let mut piv4 = [0usize; 4];
        assert!(solve_in_place(&mut m4.concat(), &mut out4, &mut piv4));
        for (o, e) in out4.iter().zip(&x4) {
            // Reason: as above, a well-conditioned system solves to rounding.
            assert!((o - e).abs() < 1e-14, "{out4:?}");
        }
        // A pivot at most 1e-300 of the largest entry is refused, also when it is not zero.
        for (last, solvable) in [(1e-290, true), (1e-305, false)] {
            let mut tiny_pivot = [1.0, 0.0, 0.0, last];
            let found = solve_in_place(&mut tiny_pivot, &mut [1.0, 0.0], &mut piv[..2]);
            assert_eq!(found, solvable, "pivot {last:e}");
        }
        let mut singular = [1.0, 2.0, 3.0, 2.0, 4.0, 6.0, 0.0, 1.0, 1.0];
        assert!(!solve_in_place(
            &mut singular,
            &mut [1.0, 2.0, 3.0],
            &mut piv
        ));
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

    #[test]
    fn block_upper_solve_equals_pivoted_lu_and_refuses_a_singular_block() {
        // A field-oriented brake's step matrix shape with a coupling of every kind allowed.
        let m = [
            [1.3, -0.4, -0.2, 0.05],
            [0.4, 1.3, 0.03, -0.2],
            [0.0, 0.0, 2.5, 0.7],
            [0.0, 0.0, -0.1, 2.5],
        ];
        for b in [
            [1.0, -2.0, 3.0, 0.5],
            [0.0, 0.0, 1.0, 0.0],
            [1e3, 1e-3, -7.0, 2.0],
        ] {
            let block = solve_block_upper_4(&m, b).unwrap();
            let lu = Lu4::new(&m).unwrap().solve(b).unwrap();
            let scale = lu.iter().fold(0.0f64, |s, v| s.max(v.abs()));
            for (x, y) in block.iter().zip(&lu) {
                // Reason: two well-conditioned solves of one system: rounding only.
                assert!((x - y).abs() <= 1e-14 * scale, "{block:?} {lu:?}");
            }
        }
        let mut singular = m;
        singular[3] = [0.0, 0.0, 5.0, 1.4];
        singular[2] = [0.0, 0.0, 2.5, 0.7];
        assert!(solve_block_upper_4(&singular, [1.0; 4]).is_none());
        // Singular to working precision, not exactly: det 2^-50 of the block's scale squared
        // (a solve would return 1e15-scaled noise, finite).
        let mut nearly = m;
        nearly[2] = [0.0, 0.0, 1.0, 1.0];
        nearly[3] = [0.0, 0.0, 1.0, 1.0 + 2f64.powi(-50)];
        assert!(solve_block_upper_4(&nearly, [1.0, 1.0, 1.0, 0.0]).is_none());
        // Relative to the block's scale: the same at 1e-3 and 1e3 (a step matrix in other units).
        for scale in [1e-3, 1e3] {
            let mut clear = m;
            clear[2] = [0.0, 0.0, 2.0 * scale, scale];
            clear[3] = [0.0, 0.0, scale, 3.0 * scale];
            let x = solve_block_upper_4(&clear, [1.0; 4]).expect("det 5 scale^2");
            // Reason: the last two unknowns of a well-conditioned block solve to rounding.
            assert!((x[2] - 0.4 / scale).abs() <= 1e-15 / scale, "{x:?}");
            let mut singular = nearly;
            for r in 2..4 {
                singular[r] = nearly[r].map(|v| v * scale);
            }
            assert!(
                solve_block_upper_4(&singular, [1.0; 4]).is_none(),
                "{scale}"
            );
        }
    }
}
