//! Chain matrices in element form, and the factorizations that stay accurate when the element
//! stiffnesses of one chain differ by many orders of magnitude.
//!
//! Why: a chain matrix stored by its entries, `A[i][i] = k_left + k_right - omega^2 m_i`,
//! loses the small terms to rounding against the large ones. On a fine mesh (1e6 elements
//! per segment) `omega^2 m_i / k ~ 1e-24`, far below the 1e-16 resolution of the sum, and a
//! 1e12 N m/rad coupling next to 5e4 N m/rad ones buries the inertia of a whole train. Stored
//! as edge weights `w_i = -A[i][i+1]` and row sums `nu_i = sum_j A[i][j]` (grounding, inertia
//! and external damping: the part of the diagonal that is no edge), no large number is ever
//! added to a small one: the LDL^T pivot is `d_i = w_i + s_i` with
//! `s_i = nu_i + w_{i-1} s_{i-1} / d_{i-1}`, the series combination of the edge spring with the
//! chain to its left: `s_i` is that chain's dynamic stiffness to ground and has the size of
//! the small terms. Angle differences (twists) come out of the back substitution directly, so
//! the torque in a near-rigid coupling is not the difference of two nearly equal angles.

use num_complex::Complex64;

use super::chain::{solve_tridiagonal, Field, SymTridiagonal};

/// A symmetric tridiagonal matrix in element form: `A = L(w) + diag(nu)` with `L(w)` the
/// Laplacian of the chain with edge weights `w` (`(L x)_i = w_{i-1} (x_i - x_{i-1}) +
/// w_i (x_i - x_{i+1})`).
#[derive(Debug, Clone, PartialEq)]
pub struct Laplacian {
    /// Edge weights `w_i = -A[i][i+1]`, `n - 1` of them (0: nodes not joined).
    pub weight: Vec<f64>,
    /// Row sums `nu_i = sum_j A[i][j]`, `n` of them.
    pub row_sum: Vec<f64>,
}

impl Laplacian {
    /// Zero matrix of order `n`.
    pub fn zeros(n: usize) -> Self {
        Laplacian {
            weight: vec![0.0; n.saturating_sub(1)],
            row_sum: vec![0.0; n],
        }
    }

    /// Order of the matrix.
    pub fn len(&self) -> usize {
        self.row_sum.len()
    }

    /// True for the empty matrix.
    pub fn is_empty(&self) -> bool {
        self.row_sum.is_empty()
    }

    /// Add the element block `[[a, b], [b, a]]` at nodes `i, i+1` whose row sum `a + b` the
    /// caller knows exactly (0 for a spring, `rho J h / 2` for a mass block): `row_sum` is
    /// passed instead of computed because `a + b` cancels.
    pub fn add_element(&mut self, i: usize, b: f64, row_sum: f64) {
        self.weight[i] -= b;
        self.row_sum[i] += row_sum;
        self.row_sum[i + 1] += row_sum;
    }

    /// Keep the nodes where `keep` is true. A removed node's edges become grounding of its
    /// kept neighbours (the diagonal entry they carried stays, the coupling goes).
    pub fn restrict(&self, keep: &[bool]) -> Laplacian {
        let n = self.len();
        let mut row_sum = Vec::with_capacity(n);
        let mut weight = Vec::with_capacity(n);
        for i in (0..n).filter(|&i| keep[i]) {
            let mut nu = self.row_sum[i];
            if i > 0 && !keep[i - 1] {
                nu += self.weight[i - 1];
            }
            if i + 1 < n && !keep[i + 1] {
                nu += self.weight[i];
            }
            if !row_sum.is_empty() {
                // The previous kept node is i - 1 only if nothing was removed in between.
                weight.push(if keep.get(i.wrapping_sub(1)) == Some(&true) {
                    self.weight[i - 1]
                } else {
                    0.0
                });
            }
            row_sum.push(nu);
        }
        Laplacian { weight, row_sum }
    }

    /// Element form of an assembled matrix. The row sums are computed, so they carry the
    /// rounding of the assembly (a row sum within a few ulps of the diagonal is taken as the
    /// exact 0 of a spring chain's row): for tests and small, well-scaled matrices only.
    pub fn from_tridiagonal(a: &SymTridiagonal) -> Laplacian {
        let n = a.len();
        let row_sum = (0..n)
            .map(|i| {
                let left = if i > 0 { a.off[i - 1] } else { 0.0 };
                let right = if i + 1 < n { a.off[i] } else { 0.0 };
                let sum = a.diag[i] + left + right;
                if sum.abs() <= 8.0 * f64::EPSILON * a.diag[i].abs() {
                    0.0
                } else {
                    sum
                }
            })
            .collect();
        Laplacian {
            weight: a.off.iter().map(|b| -b).collect(),
            row_sum,
        }
    }

    /// The assembled matrix.
    pub fn to_tridiagonal(&self) -> SymTridiagonal {
        let n = self.len();
        let w = |i: usize| if i < n - 1 { self.weight[i] } else { 0.0 };
        SymTridiagonal {
            diag: (0..n)
                .map(|i| self.row_sum[i] + w(i) + if i > 0 { w(i - 1) } else { 0.0 })
                .collect(),
            off: self.weight.iter().map(|w| -w).collect(),
        }
    }

    /// `y = A x` from the differences of `x`: accurate where the entry form cancels.
    pub fn mul_vec<T: Field + From<f64>>(&self, x: &[T]) -> Vec<T> {
        let n = self.len();
        (0..n)
            .map(|i| {
                let mut y = T::from(self.row_sum[i]) * x[i];
                if i > 0 {
                    y = y + T::from(self.weight[i - 1]) * (x[i] - x[i - 1]);
                }
                if i + 1 < n {
                    y = y + T::from(self.weight[i]) * (x[i] - x[i + 1]);
                }
                y
            })
            .collect()
    }

    /// `(|A| |x|)_i` in element form, `|nu_i x_i| + |w_{i-1} dx| + |w_i dx|`: the size of the
    /// terms that make `(A x)_i`, the scale of a residual.
    pub fn mul_abs(&self, x: &[f64]) -> Vec<f64> {
        let n = self.len();
        (0..n)
            .map(|i| {
                let mut y = (self.row_sum[i] * x[i]).abs();
                if i > 0 {
                    y += (self.weight[i - 1] * (x[i] - x[i - 1])).abs();
                }
                if i + 1 < n {
                    y += (self.weight[i] * (x[i] - x[i + 1])).abs();
                }
                y
            })
            .collect()
    }

    /// `x^T A x = sum nu_i x_i^2 + sum w_i (x_{i+1} - x_i)^2`.
    pub fn quadratic_form(&self, x: &[f64]) -> f64 {
        let nodes: f64 = self.row_sum.iter().zip(x).map(|(nu, v)| nu * v * v).sum();
        let edges: f64 = self
            .weight
            .iter()
            .enumerate()
            .map(|(i, w)| w * (x[i + 1] - x[i]).powi(2))
            .sum();
        nodes + edges
    }

    /// Nodes where the chain splits: `true` at edge `i` when neither this matrix nor `other`
    /// joins nodes `i` and `i + 1`.
    pub fn splits(&self, other: &Laplacian) -> Vec<bool> {
        self.weight
            .iter()
            .zip(&other.weight)
            .map(|(a, b)| *a == 0.0 && *b == 0.0)
            .collect()
    }
}

/// Stiffness (N m/rad), inertia (kg m^2) and damping (N m s/rad) matrices of a chain in
/// element form.
#[derive(Debug, Clone, PartialEq)]
pub struct ChainMatrices {
    pub stiffness: Laplacian,
    pub mass: Laplacian,
    pub damping: Laplacian,
}

impl ChainMatrices {
    /// Keep the nodes where `keep` is true (see [`Laplacian::restrict`]).
    pub fn restrict(&self, keep: &[bool]) -> ChainMatrices {
        ChainMatrices {
            stiffness: self.stiffness.restrict(keep),
            mass: self.mass.restrict(keep),
            damping: self.damping.restrict(keep),
        }
    }

    /// Order of the matrices.
    pub fn len(&self) -> usize {
        self.stiffness.len()
    }

    /// True without nodes.
    pub fn is_empty(&self) -> bool {
        self.stiffness.is_empty()
    }

    /// Solve `(K + lambda^2 M + lambda C + diag(extra)) x = b` (`lambda = i omega` for the
    /// harmonic response) by [`solve_series`]; `extra` adds node terms (ring impedances) as
    /// `(node, value)`. The solution and twists are left in `work`.
    pub fn solve(
        &self,
        lambda: Complex64,
        extra: &[(usize, Complex64)],
        b: impl Fn(usize) -> Complex64,
        residual_bound: f64,
        work: &mut SeriesWork<Complex64>,
    ) -> Option<SolveCheck> {
        let (k, m, c) = (&self.stiffness, &self.mass, &self.damping);
        let l2 = lambda * lambda;
        solve_series(
            self.len(),
            |i| k.weight[i] + l2 * m.weight[i] + lambda * c.weight[i],
            |i| {
                let mut nu = k.row_sum[i] + l2 * m.row_sum[i] + lambda * c.row_sum[i];
                for &(node, z) in extra {
                    if node == i {
                        nu += z;
                    }
                }
                nu
            },
            b,
            residual_bound,
            work,
        )
    }
}

/// Number of eigenvalues below `sigma` of the pencil `(K, M)` in element form (M positive
/// definite): the negative pivots of the series-form LDL^T of `K - sigma M` (Sylvester's law
/// of inertia). None when a pivot is not finite.
pub fn series_sturm_count(k: &Laplacian, m: &Laplacian, sigma: f64) -> Option<usize> {
    series_negative_pivots(
        k.len(),
        |i| k.weight[i] - sigma * m.weight[i],
        |i| k.row_sum[i] - sigma * m.row_sum[i],
    )
}

/// Negative pivots of the series-form LDL^T of the real matrix with edge weights `w(i)`
/// (`i < n - 1`) and row sums `nu(i)`. An exactly zero pivot counts as positive, the usual
/// tie-breaking rule. None when a pivot is not finite.
pub fn series_negative_pivots(
    n: usize,
    w: impl Fn(usize) -> f64,
    nu: impl Fn(usize) -> f64,
) -> Option<usize> {
    let mut count = 0;
    let mut s = nu(0);
    for i in 0..n {
        let wi = if i + 1 < n { w(i) } else { 0.0 };
        let mut d = wi + s;
        if !d.is_finite() {
            return None;
        }
        if d == 0.0 {
            d = f64::MIN_POSITIVE.sqrt() * (1.0 + wi.abs());
        }
        count += usize::from(d < 0.0);
        if i + 1 < n {
            let nu_next = nu(i + 1);
            s = if wi == 0.0 {
                nu_next
            } else {
                nu_next + wi * (s / d)
            };
        }
    }
    Some(count)
}

/// Shifts evaluated together by [`series_negative_pivots_lanes`].
pub const LANES: usize = 8;

/// [`series_negative_pivots`] of the pencil `(K, M)` in element form (slices `kw`, `kn` of K's
/// edge weights and row sums, `mw`, `mn` of M's) at [`LANES`] shifts in one pass over the
/// rows, with exactly the arithmetic of the one-shift count, so each lane's count is the
/// same. Why: the one-shift recurrence waits on a division per row; independent shifts
/// overlap their divisions (several eigenvalues bisected in lock step).
pub fn series_negative_pivots_lanes<const L: usize>(
    kw: &[f64],
    kn: &[f64],
    mw: &[f64],
    mn: &[f64],
    sigma: [f64; L],
) -> [Option<usize>; L] {
    let n = kn.len();
    let mut count = [0usize; L];
    let mut finite = [true; L];
    if n == 0 {
        return [Some(0); L];
    }
    let tiny = f64::MIN_POSITIVE.sqrt();
    let mut s: [f64; L] = std::array::from_fn(|l| kn[0] - sigma[l] * mn[0]);
    for i in 0..n - 1 {
        let (kwi, mwi, kn1, mn1) = (kw[i], mw[i], kn[i + 1], mn[i + 1]);
        for l in 0..L {
            let wi = kwi - sigma[l] * mwi;
            let mut d = wi + s[l];
            finite[l] &= d.is_finite();
            if d == 0.0 {
                d = tiny * (1.0 + wi.abs());
            }
            count[l] += usize::from(d < 0.0);
            let nu_next = kn1 - sigma[l] * mn1;
            s[l] = if wi == 0.0 {
                nu_next
            } else {
                nu_next + wi * (s[l] / d)
            };
        }
    }
    for l in 0..L {
        let mut d = s[l];
        finite[l] &= d.is_finite();
        if d == 0.0 {
            d = tiny;
        }
        count[l] += usize::from(d < 0.0);
    }
    std::array::from_fn(|l| finite[l].then_some(count[l]))
}

/// Reusable buffers of [`solve_series`] (the FRF calls it once per grid point).
#[derive(Debug, Clone, Default)]
pub struct SeriesWork<T> {
    /// Solution `x`.
    pub x: Vec<T>,
    /// Twists `x[i + 1] - x[i]`, computed directly (not as differences of `x`).
    pub twist: Vec<T>,
    s: Vec<T>,
    d: Vec<T>,
}

/// The check a solved system carries.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolveCheck {
    /// `||b - A x|| / || |A| |x| + |b| ||` in element form (see [`Laplacian::mul_abs`]; complex
    /// magnitudes as `|re| + |im|`):
    /// the solution is exact for element weights and row sums perturbed by about this much.
    pub residual: f64,
    /// `|| |A| |x| || / ||b||`: how much the element torques exceed the applied ones; a lower
    /// bound of the condition number, so the forward error is at least `amplification`
    /// times the rounding. Infinite at an undamped resonance.
    pub amplification: f64,
}

/// Solve `A x = b` for a chain in element form given entrywise (`weight(i)` for
/// `i < n - 1`, `row_sum(i)`, `b(i)`): the series-form LDL^T, and if its residual exceeds
/// `residual_bound` (a tiny pivot: no pivoting) the pivoted elimination of the assembled
/// matrix. The solution and twists are left in `work`; the returned check is that of the
/// solution kept. None when neither produced a finite solution. O(n), no allocation once
/// `work` has grown to size.
pub fn solve_series<T: Field + From<f64>>(
    n: usize,
    weight: impl Fn(usize) -> T,
    row_sum: impl Fn(usize) -> T,
    b: impl Fn(usize) -> T,
    residual_bound: f64,
    work: &mut SeriesWork<T>,
) -> Option<SolveCheck> {
    let w = |i: usize| if i + 1 < n { weight(i) } else { T::zero() };
    for v in [&mut work.x, &mut work.twist, &mut work.s, &mut work.d] {
        v.clear();
        v.resize(n, T::zero());
    }
    let series = series_solve(n, &w, &row_sum, &b, work);
    let check = series.then(|| solve_check(n, &w, &row_sum, &b, work));
    if let Some(c) = check {
        if c.residual <= residual_bound {
            return Some(c);
        }
    }
    // Fallback: partial pivoting on the assembled entries (loses the small terms, but is
    // stable where the series form met a tiny pivot); kept only if its check is better.
    let diag: Vec<T> = (0..n)
        .map(|i| row_sum(i) + w(i) + if i > 0 { w(i - 1) } else { T::zero() })
        .collect();
    let off: Vec<T> = (0..n.saturating_sub(1)).map(|i| T::zero() - w(i)).collect();
    let rhs: Vec<T> = (0..n).map(&b).collect();
    let Some(x) = solve_tridiagonal(&off, &diag, &off, &rhs) else {
        return check;
    };
    let previous = (work.x.clone(), work.twist.clone());
    work.x.copy_from_slice(&x);
    for i in 0..n.saturating_sub(1) {
        work.twist[i] = x[i + 1] - x[i];
    }
    let pivoted = solve_check(n, &w, &row_sum, &b, work);
    match check {
        Some(c) if c.residual <= pivoted.residual => {
            (work.x, work.twist) = previous;
            Some(c)
        }
        _ => Some(pivoted),
    }
}

/// The series-form elimination; false when a pivot vanished or a value is not finite.
/// Leaves `1 / d_i` in `work.d`.
fn series_solve<T: Field>(
    n: usize,
    w: &impl Fn(usize) -> T,
    row_sum: &impl Fn(usize) -> T,
    b: &impl Fn(usize) -> T,
    work: &mut SeriesWork<T>,
) -> bool {
    if n == 0 {
        return true;
    }
    // Forward: pivots d_i = w_i + s_i and L y = b, with y kept in x; 1 / d_i kept.
    let mut s = row_sum(0);
    let mut y = b(0);
    for i in 0..n {
        let wi = w(i);
        let d = wi + s;
        // `size` (|re| + |im|) is 0 exactly when d is: no square root (libm hypot) per row.
        if d.size() == 0.0 || !d.is_finite() {
            return false;
        }
        let inv = d.recip();
        work.s[i] = s;
        work.d[i] = inv;
        work.x[i] = y;
        if i + 1 < n {
            let r = s * inv;
            // w / d = 1 - s / d: y_{i+1} = b_{i+1} + y_i - (s / d) y_i.
            y = b(i + 1) + y - r * y;
            s = if wi.size() == 0.0 {
                row_sum(i + 1)
            } else {
                row_sum(i + 1) + wi * r
            };
        }
    }
    // Back: d_i (x_i - x_{i+1}) = y_i - s_i x_{i+1}, the twist directly.
    work.x[n - 1] = work.x[n - 1] * work.d[n - 1];
    for i in (0..n - 1).rev() {
        let twist = (work.s[i] * work.x[i + 1] - work.x[i]) * work.d[i];
        work.twist[i] = twist;
        work.x[i] = work.x[i + 1] - twist;
    }
    work.x.iter().chain(&work.twist).all(|v| v.is_finite())
}

/// Residual and amplification of `work.x` and `work.twist` (see [`SolveCheck`]).
fn solve_check<T: Field>(
    n: usize,
    w: &impl Fn(usize) -> T,
    row_sum: &impl Fn(usize) -> T,
    b: &impl Fn(usize) -> T,
    work: &SeriesWork<T>,
) -> SolveCheck {
    let (mut r2, mut terms2, mut scale2, mut b2) = (0.0, 0.0, 0.0, 0.0);
    // Edge torque w_{i-1} (x_i - x_{i-1}) carried from the previous row: one product per edge.
    let mut left = T::zero();
    for i in 0..n {
        let nu_x = row_sum(i) * work.x[i];
        let right = if i + 1 < n {
            w(i) * work.twist[i]
        } else {
            T::zero()
        };
        let bi = b(i);
        // (A x)_i = nu_i x_i + w_{i-1} (x_i - x_{i-1}) - w_i (x_{i+1} - x_i).
        let r = bi - (nu_x + left - right);
        // |re| + |im| sizes: the check's bounds need magnitudes only to a factor sqrt(2).
        let terms = nu_x.size() + left.size() + right.size();
        r2 += r.size().powi(2);
        terms2 += terms * terms;
        scale2 += (terms + bi.size()).powi(2);
        b2 += bi.size().powi(2);
        left = right;
    }
    let residual = if scale2 > 0.0 {
        (r2 / scale2).sqrt()
    } else {
        0.0
    };
    let amplification = if b2 > 0.0 {
        (terms2 / b2).sqrt()
    } else {
        f64::INFINITY
    };
    SolveCheck {
        residual: if residual.is_finite() {
            residual
        } else {
            f64::INFINITY
        },
        amplification: if amplification.is_finite() {
            amplification
        } else {
            f64::INFINITY
        },
    }
}
