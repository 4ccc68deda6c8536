//! Lowest eigenpairs of the tridiagonal pencil `K phi = lambda M phi`, in O(n) per
//! eigenvalue: Sturm-sequence bisection isolates each eigenvalue (none missed, none counted
//! twice, by Sylvester's law of inertia), a twisted factorization gives its vector.
//!
//! Both work on the matrices in element form ([`Laplacian`]): edge stiffnesses and row sums
//! instead of assembled entries, so that a fine mesh (`sigma m / k ~ 1e-24` at 1e6 elements
//! per segment) or a near-rigid coupling next to soft ones keeps every digit of the low
//! eigenvalues; the bisection stops at a relative width, not an absolute one set by the
//! largest eigenvalue. Each pair is checked by its residual before it is returned.

use rayon::prelude::*;

use crate::assembly::chain::SymTridiagonal;
use crate::assembly::series::{
    series_negative_pivots, series_negative_pivots_lanes, Laplacian, LANES,
};

/// Largest accepted relative residual of an eigenpair, `||K phi - lambda M phi|| /
/// (|| |K| |phi| || + lambda || |M| |phi| ||)` in element form ([`Laplacian::mul_abs`]): the
/// pair is exact for element stiffnesses and inertias perturbed by about this fraction.
/// Rounding the vector to f64 alone gives ~1e-16 / (phase per element), 3e-9 at 1e6 elements
/// per segment of the lab rig; 1e-6 leaves room for finer segments and flags any real failure.
pub const EIGEN_RESIDUAL_BOUND: f64 = 1e-6;

/// Bisection steps per eigenvalue at most: ~5 to get within a factor 1e3, ~4 geometric, 52
/// to full precision; the bound only turns a bug into an error instead of a hang.
const MAX_BISECTION_STEPS: usize = 1000;

/// Eigenvalues `lambda = omega^2` (rad^2/s^2) in ascending order with M-normalized vectors
/// (`phi^T M phi = 1`), and for each its check.
#[derive(Debug, Clone, PartialEq)]
pub struct Eigenpairs {
    pub values: Vec<f64>,
    pub vectors: Vec<Vec<f64>>,
    /// Rigid-body mode: lambda exactly 0, the uniform rotation of a connected piece of the
    /// chain that no fixed node or grounding spring holds (identified structurally, not by a
    /// frequency threshold).
    pub rigid: Vec<bool>,
    /// Relative residual of each pair (see [`pair_residual`]), at most
    /// [`EIGEN_RESIDUAL_BOUND`] or 64 times the pair's rounding floor.
    pub residuals: Vec<f64>,
}

/// Why an eigenproblem could not be solved.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EigenError {
    /// The problem has no degrees of freedom left after constraints.
    #[error("the model has no free degree of freedom (every node is fixed)")]
    NoFreedom,
    /// A non-finite or non-positive-definite mass matrix.
    #[error("the mass matrix is not positive definite (a node without inertia?): pivot {pivot} at row {row}")]
    MassNotPositive { row: usize, pivot: f64 },
    /// The eigenvector could not be computed.
    #[error("the mode shape for eigenvalue {lambda} (rad/s)^2 could not be computed")]
    InverseIteration { lambda: f64 },
    /// A stiffness or inertia so large that the Sturm sequence overflows.
    #[error("the Sturm sequence is not finite at {sigma} (rad/s)^2: stiffness or inertia values out of floating-point range")]
    NotFinite { sigma: f64 },
    /// No upper bound of the requested eigenvalues was found.
    #[error("no upper bound found for {count} eigenvalues (largest tried {sigma} (rad/s)^2)")]
    NoUpperBound { count: usize, sigma: f64 },
    /// The bisection did not narrow its bracket.
    #[error("the bisection for eigenvalue {index} did not converge")]
    NoConvergence { index: usize },
    /// A computed pair fails its residual check.
    #[error("the eigenpair at {frequency_hz} Hz fails its residual check ({residual:.1e} > {bound:.0e}): the mesh or the stiffness contrast is beyond what double precision resolves")]
    Residual {
        frequency_hz: f64,
        residual: f64,
        bound: f64,
    },
}

/// Check M > 0 by its LDL^T pivots.
fn check_mass(m: &SymTridiagonal) -> Result<(), EigenError> {
    let mut pivot = 1.0;
    for i in 0..m.len() {
        let d = if i == 0 {
            m.diag[0]
        } else {
            m.diag[i] - m.off[i - 1] * m.off[i - 1] / pivot
        };
        if !(d.is_finite() && d > 0.0) {
            return Err(EigenError::MassNotPositive { row: i, pivot: d });
        }
        pivot = d;
    }
    Ok(())
}

/// The `count` lowest eigenpairs (fewer if the problem is smaller) of assembled matrices,
/// through [`Laplacian::from_tridiagonal`] (row sums computed: for tests and small,
/// well-scaled problems; the FEM model passes its exact element form to
/// [`lowest_eigenpairs_chain`]).
pub fn lowest_eigenpairs(
    k: &SymTridiagonal,
    m: &SymTridiagonal,
    count: usize,
) -> Result<Eigenpairs, EigenError> {
    lowest_eigenpairs_chain(
        &Laplacian::from_tridiagonal(k),
        &Laplacian::from_tridiagonal(m),
        count,
    )
}

/// One connected piece of the chain: nodes `start..end`.
struct Piece<'a> {
    start: usize,
    kw: &'a [f64],
    kn: &'a [f64],
    mw: &'a [f64],
    mn: &'a [f64],
}

impl Piece<'_> {
    fn len(&self) -> usize {
        self.kn.len()
    }
    fn w(&self, sigma: f64, i: usize) -> f64 {
        self.kw[i] - sigma * self.mw[i]
    }
    fn nu(&self, sigma: f64, i: usize) -> f64 {
        self.kn[i] - sigma * self.mn[i]
    }
    fn count(&self, sigma: f64) -> Result<usize, EigenError> {
        count_piece(self, sigma).ok_or(EigenError::NotFinite { sigma })
    }
    /// Free to rotate: no row of K has a grounding part.
    fn rigid(&self) -> bool {
        self.kn.iter().all(|&g| g == 0.0)
    }
}

/// The Sturm count of a piece, without copying it.
fn count_piece(p: &Piece, sigma: f64) -> Option<usize> {
    series_negative_pivots(p.len(), |i| p.w(sigma, i), |i| p.nu(sigma, i))
}

/// The `count` lowest eigenpairs (fewer if the problem is smaller) of the pencil in element
/// form, ascending, each checked by its residual. Parallel over eigenvalues.
pub fn lowest_eigenpairs_chain(
    k: &Laplacian,
    m: &Laplacian,
    count: usize,
) -> Result<Eigenpairs, EigenError> {
    let n = k.len();
    if n == 0 {
        return Err(EigenError::NoFreedom);
    }
    check_mass(&m.to_tridiagonal())?;
    let count = count.min(n);
    // Pieces joined by neither K nor M are independent problems (a fixed node splits the
    // chain): their spectra merge, and equal eigenvalues of equal pieces get vectors with
    // disjoint support, orthogonal without deflation.
    let splits = k.splits(m);
    let mut pieces = Vec::new();
    let mut start = 0;
    for i in 0..=splits.len() {
        if i == splits.len() || splits[i] {
            let end = i + 1;
            pieces.push(Piece {
                start,
                kw: &k.weight[start..end - 1],
                kn: &k.row_sum[start..end],
                mw: &m.weight[start..end - 1],
                mn: &m.row_sum[start..end],
            });
            start = end;
        }
    }
    // (piece, local index) of every eigenvalue that can be among the `count` lowest.
    let jobs: Vec<(usize, usize)> = pieces
        .iter()
        .enumerate()
        .flat_map(|(p, piece)| (0..count.min(piece.len())).map(move |j| (p, j)))
        .collect();
    let bounds: Vec<f64> = pieces
        .iter()
        .map(|p| upper_bound(p, count.min(p.len())))
        .collect::<Result<_, _>>()?;
    // The bisections run up to LANES at a time per piece (one pass over the rows counts them
    // all), in groups of even size, at least one per thread (a pass costs
    // ~0.9 ms for 1 lane of 1e5 rows, ~1.1 ms for 4, ~1.3 ms for 8, ~3.3 ms for 16).
    let threads = rayon::current_num_threads().max(1);
    let groups: Vec<(usize, Vec<usize>)> = pieces
        .iter()
        .enumerate()
        .flat_map(|(p, piece)| {
            let first = usize::from(piece.rigid());
            let js: Vec<usize> = (first..count.min(piece.len())).collect();
            let g = js.len().div_ceil(LANES).max(threads.min(js.len())).max(1);
            let size = js.len().div_ceil(g).max(1);
            js.chunks(size).map(|c| (p, c.to_vec())).collect::<Vec<_>>()
        })
        .collect();
    let lambdas: Vec<Vec<f64>> = groups
        .par_iter()
        .map(|(p, js)| bisect_group(&pieces[*p], js, bounds[*p]))
        .collect::<Result<_, EigenError>>()?;
    let lambda_of = |p: usize, j: usize| {
        groups.iter().zip(&lambdas).find_map(|((q, js), ls)| {
            (*q == p).then(|| js.iter().position(|&x| x == j).map(|i| ls[i]))?
        })
    };
    let mut found: Vec<(f64, bool, usize, Vec<f64>)> = jobs
        .par_iter()
        .map(|&(p, j)| {
            let piece = &pieces[p];
            if j == 0 && piece.rigid() {
                let total: f64 = piece.mn.iter().sum();
                return Ok((0.0, true, p, vec![1.0 / total.sqrt(); piece.len()]));
            }
            let lambda = lambda_of(p, j).ok_or(EigenError::NoConvergence { index: j })?;
            let vector = twisted_vector(piece, lambda)
                .filter(|v| v.iter().all(|x| x.is_finite()))
                .ok_or(EigenError::InverseIteration { lambda })?;
            Ok((lambda, false, p, vector))
        })
        .collect::<Result<_, EigenError>>()?;
    // Sort stably by eigenvalue: pieces in chain order, rigid modes first on ties.
    found.sort_by(|a, b| a.0.total_cmp(&b.0));
    found.truncate(count);
    // Nearly equal eigenvalues inside one piece (weakly joined equal sub-trains) may share a
    // twisted vector: M-orthogonalize them in order.
    let mut vectors: Vec<Vec<f64>> = Vec::with_capacity(count);
    let mut out = Eigenpairs {
        values: Vec::with_capacity(count),
        vectors: Vec::new(),
        rigid: Vec::with_capacity(count),
        residuals: Vec::with_capacity(count),
    };
    for (idx, (lambda, rigid, p, local)) in found.into_iter().enumerate() {
        let piece = &pieces[p];
        let mut v = vec![0.0; n];
        v[piece.start..piece.start + piece.len()].copy_from_slice(&local);
        for (earlier, value) in vectors.iter().zip(&out.values).take(idx) {
            let close = (value - lambda).abs() <= 1e-9 * lambda.abs()
                && earlier[piece.start..piece.start + piece.len()]
                    .iter()
                    .any(|&x| x != 0.0);
            if close {
                let mv = m.mul_vec(earlier);
                let p: f64 = mv.iter().zip(&v).map(|(a, b)| a * b).sum();
                v.iter_mut().zip(earlier).for_each(|(x, d)| *x -= p * d);
                let norm = m.quadratic_form(&v).sqrt();
                v.iter_mut().for_each(|x| *x /= norm);
            }
        }
        let (residual, floor) = pair_residual(k, m, lambda, &v);
        let bound = EIGEN_RESIDUAL_BOUND.max(64.0 * floor);
        if residual.is_nan() || residual > bound {
            return Err(EigenError::Residual {
                frequency_hz: crate::units::rad_s_to_hz(lambda.max(0.0).sqrt()),
                residual,
                bound,
            });
        }
        out.values.push(lambda);
        out.rigid.push(rigid);
        out.residuals.push(residual);
        vectors.push(v);
    }
    out.vectors = vectors;
    Ok(out)
}

/// `||K v - lambda M v|| / (|| |K| |v| || + lambda || |M| |v| ||)`, products in element form,
/// and the floor that rounding `v` to f64 alone puts under it: `eps ||(sum |w| + |nu|) |v|||`
/// over the same scale. The floor matters where stiff elements twist far less than the angles
/// they turn through (a soft link between two stiff halves of a train): their torques are
/// differences of nearly equal angles, whatever the eigensolver did.
pub fn pair_residual(k: &Laplacian, m: &Laplacian, lambda: f64, v: &[f64]) -> (f64, f64) {
    let kv = k.mul_vec(v);
    let mv = m.mul_vec(v);
    let norm = |x: &[f64]| x.iter().map(|a| a * a).sum::<f64>().sqrt();
    let r: Vec<f64> = kv.iter().zip(&mv).map(|(a, b)| a - lambda * b).collect();
    let scale = norm(&k.mul_abs(v)) + lambda.abs() * norm(&m.mul_abs(v));
    let n = v.len();
    let entry = |a: &Laplacian, i: usize| {
        let w = |j: usize| a.weight.get(j).map_or(0.0, |w| w.abs());
        a.row_sum[i].abs() + w(i) + if i > 0 { w(i - 1) } else { 0.0 }
    };
    let rounding: Vec<f64> = (0..n)
        .map(|i| (entry(k, i) + lambda.abs() * entry(m, i)) * v[i].abs())
        .collect();
    let floor = f64::EPSILON * norm(&rounding);
    if scale > 0.0 {
        (norm(&r) / scale, floor / scale)
    } else {
        (norm(&r), 0.0)
    }
}

/// A sigma with at least `needed` eigenvalues of the piece below it.
fn upper_bound(p: &Piece, needed: usize) -> Result<f64, EigenError> {
    if needed == 0 || (needed == 1 && p.rigid()) {
        return Ok(0.0);
    }
    let n = p.len();
    // max K_ii / M_ii bounds lambda_max from below and is usually near it.
    let mut hi = (0..n)
        .map(|i| {
            let side = |j: Option<usize>| j.map_or((0.0, 0.0), |j| (p.kw[j], p.mw[j]));
            let (kl, ml) = side(i.checked_sub(1));
            let (kr, mr) = side((i + 1 < n).then_some(i));
            (p.kn[i] + kl + kr).abs() / (p.mn[i] + ml + mr)
        })
        .fold(0.0, f64::max)
        .max(f64::MIN_POSITIVE);
    for _ in 0..64 {
        if !hi.is_finite() {
            break;
        }
        if p.count(hi)? >= needed {
            return Ok(hi);
        }
        hi *= 4.0;
    }
    Err(EigenError::NoUpperBound {
        count: needed,
        sigma: hi,
    })
}

/// [`bisect_lanes`] with the fewest lanes (a power of two up to [`LANES`]) that hold `js`:
/// a pass costs little more for more lanes (the rows' divisions overlap), so the indices of
/// a piece are bisected in as few groups as the threads allow.
fn bisect_group(p: &Piece, js: &[usize], hi: f64) -> Result<Vec<f64>, EigenError> {
    match js.len() {
        0 => Ok(Vec::new()),
        1 => bisect_lanes::<1>(p, js, hi),
        2 => bisect_lanes::<2>(p, js, hi),
        3..=4 => bisect_lanes::<4>(p, js, hi),
        _ => bisect_lanes::<LANES>(p, js, hi),
    }
}

/// The eigenvalues with indices `js` (0-based, rigid mode counted; at most `L`) of the
/// piece by bisection on the Sturm count in `(0, hi)`, to relative precision 2 eps: geometric
/// steps while the bracket spans orders of magnitude, then halving. The indices are bisected
/// in lock step, each through exactly the steps it would take alone, their counts in one pass
/// ([`series_negative_pivots_lanes`]).
fn bisect_lanes<const L: usize>(p: &Piece, js: &[usize], hi: f64) -> Result<Vec<f64>, EigenError> {
    let k = js.len();
    debug_assert!(k <= L);
    // Invariant per lane: count(lo) <= j < count(hi); eigenvalues are >= 0 (K semi-definite).
    let mut lo = [0.0f64; L];
    let mut hi = [hi; L];
    let mut result: [Option<f64>; L] = [None; L];
    for _ in 0..MAX_BISECTION_STEPS {
        // Lanes without a shift this pass (finished or unused) count at 0, ignored.
        let mut sigma = [0.0; L];
        let mut pending = [false; L];
        for l in 0..k {
            if result[l].is_some() {
                continue;
            }
            let (a, b) = (lo[l], hi[l]);
            if a > 0.0 && b - a <= 2.0 * f64::EPSILON * b {
                result[l] = Some(0.5 * (a + b));
                continue;
            }
            let mid = if a == 0.0 {
                b * 1e-3
            } else if b > 4.0 * a {
                (a * b).sqrt()
            } else {
                0.5 * (a + b)
            };
            if mid <= a || mid >= b {
                result[l] = Some(0.5 * (a + b));
                continue;
            }
            sigma[l] = mid;
            pending[l] = true;
        }
        if !pending.contains(&true) {
            return Ok(result[..k].iter().map(|r| r.unwrap_or(f64::NAN)).collect());
        }
        let counts = series_negative_pivots_lanes(p.kw, p.kn, p.mw, p.mn, sigma);
        for l in (0..k).filter(|&l| pending[l]) {
            let c = counts[l].ok_or(EigenError::NotFinite { sigma: sigma[l] })?;
            if c > js[l] {
                hi[l] = sigma[l];
            } else {
                lo[l] = sigma[l];
            }
        }
    }
    let index = (0..k).find(|&l| result[l].is_none()).map_or(0, |l| js[l]);
    Err(EigenError::NoConvergence { index })
}

/// Eigenvector of an accurately known eigenvalue by a twisted factorization of `K - lambda M`
/// (Dhillon & Parlett 2004, "Multiple representations to compute orthogonal eigenvectors"):
/// the series-form LDL^T from the left and from the right meet at the node `r` where the
/// twisted pivot `gamma_r` is smallest; then `(K - lambda M) z = gamma_r e_r` with `z_r = 1`,
/// the rest by the two one-sided recurrences `z_i = z_{i+1} (1 - s_i / d_i)`. M-normalized.
fn twisted_vector(p: &Piece, lambda: f64) -> Option<Vec<f64>> {
    let n = p.len();
    let guard = |d: f64, w: f64| {
        if d == 0.0 {
            f64::MIN_POSITIVE.sqrt() * (1.0 + w.abs())
        } else {
            d
        }
    };
    // From the left: ratios s_i / d_i and w_i / d_i, and the left part of gamma,
    // w_{i-1} s_{i-1} / d_{i-1}.
    let mut ratio_left = vec![0.0; n];
    let mut carry_left = vec![0.0; n];
    let mut from_left = vec![0.0; n];
    let mut s = p.nu(lambda, 0);
    for i in 0..n - 1 {
        let w = p.w(lambda, i);
        let d = guard(w + s, w);
        let r = s / d;
        ratio_left[i] = r;
        carry_left[i] = w / d;
        from_left[i + 1] = if w == 0.0 { 0.0 } else { w * r };
        s = p.nu(lambda, i + 1) + from_left[i + 1];
    }
    // From the right, with gamma_i = nu_i + from_left_i + from_right_i.
    let mut ratio_right = vec![0.0; n];
    let mut carry_right = vec![0.0; n];
    let mut s = p.nu(lambda, n - 1);
    let mut from_right = 0.0;
    let mut best = (f64::INFINITY, n - 1);
    for i in (0..n).rev() {
        let gamma = p.nu(lambda, i) + from_left[i] + from_right;
        if gamma.abs() < best.0 {
            best = (gamma.abs(), i);
        }
        if i > 0 {
            let w = p.w(lambda, i - 1);
            let d = guard(w + s, w);
            let r = s / d;
            ratio_right[i] = r;
            carry_right[i] = w / d;
            from_right = if w == 0.0 { 0.0 } else { w * r };
            s = p.nu(lambda, i - 1) + from_right;
        }
    }
    let r = best.1;
    let mut z = vec![0.0; n];
    z[r] = 1.0;
    let rescale = |z: &mut [f64]| {
        z.iter_mut().for_each(|v| *v *= 1e-100);
    };
    // z_i = (w / d) z_next: as the increment z_next - (s / d) z_next where w / d is near 1
    // (the angle changes little over a stiff element), as the product where it is not (near a
    // node of the mode, where 1 - s / d would cancel).
    let step = |next: f64, ratio: f64, carry: f64| {
        if ratio.abs() < 0.5 {
            next - ratio * next
        } else {
            carry * next
        }
    };
    for i in (0..r).rev() {
        z[i] = step(z[i + 1], ratio_left[i], carry_left[i]);
        if z[i].abs() > 1e100 {
            rescale(&mut z);
        }
    }
    for i in r + 1..n {
        z[i] = step(z[i - 1], ratio_right[i], carry_right[i]);
        if z[i].abs() > 1e100 {
            rescale(&mut z);
        }
    }
    let mass = Laplacian {
        weight: p.mw.to_vec(),
        row_sum: p.mn.to_vec(),
    };
    let norm = mass.quadratic_form(&z).sqrt();
    if !(norm.is_finite() && norm > 0.0) {
        return None;
    }
    z.iter_mut().for_each(|v| *v /= norm);
    Some(z)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Spring-mass chain with a known spectrum: n unit masses, unit springs, fixed at the left
    /// end: lambda_j = 4 sin^2((2j - 1) pi / (2 (2n + 1))).
    #[test]
    fn fixed_free_spring_chain_spectrum() {
        let n = 50;
        let mut k = SymTridiagonal::zeros(n);
        let mut m = SymTridiagonal::zeros(n);
        for i in 0..n {
            m.diag[i] = 1.0;
            k.diag[i] = if i + 1 < n { 2.0 } else { 1.0 };
            if i + 1 < n {
                k.off[i] = -1.0;
            }
        }
        let e = lowest_eigenpairs(&k, &m, 8).unwrap();
        for (j, &l) in e.values.iter().enumerate() {
            let th = (2 * j + 1) as f64 * std::f64::consts::PI / (2.0 * (2 * n + 1) as f64);
            let exact = 4.0 * th.sin().powi(2);
            assert!((l - exact).abs() < 1e-13, "mode {j}: {l} vs {exact}");
            // Residual of the vector.
            let r: f64 = k
                .mul_vec(&e.vectors[j])
                .iter()
                .zip(m.mul_vec(&e.vectors[j]))
                .map(|(a, b)| (a - l * b).powi(2))
                .sum();
            assert!(r.sqrt() < 1e-10, "residual {r}");
        }
    }

    /// The lock-step counts are the one-shift counts, lane by lane, including an exact zero
    /// pivot (sigma at an eigenvalue of the leading 1x1 block) and a non-finite shift.
    #[test]
    fn lane_counts_equal_one_shift_counts() {
        let n = 40;
        let kw: Vec<f64> = (0..n - 1)
            .map(|i| 1.0 + (i as f64 * 0.3).sin().abs())
            .collect();
        let mut kn = vec![0.0; n];
        kn[0] = 0.5;
        let mw: Vec<f64> = kw.iter().map(|k| k / 6.0).collect();
        let mn: Vec<f64> = (0..n).map(|i| 0.2 + 0.01 * i as f64).collect();
        let (k, m) = (
            Laplacian {
                weight: kw.clone(),
                row_sum: kn.clone(),
            },
            Laplacian {
                weight: mw.clone(),
                row_sum: mn.clone(),
            },
        );
        // d_0 = w_0 + nu_0 - sigma (m_w0 + m_n0) vanishes at this sigma.
        let zero_pivot = (kw[0] + kn[0]) / (mw[0] + mn[0]);
        let sigma = [0.0, 0.3, zero_pivot, 2.0, 7.5, 40.0, f64::INFINITY, 1e3];
        let lanes = series_negative_pivots_lanes(&kw, &kn, &mw, &mn, sigma);
        for (l, &s) in sigma.iter().enumerate() {
            assert_eq!(
                lanes[l],
                crate::assembly::series::series_sturm_count(&k, &m, s),
                "sigma {s}"
            );
        }
    }

    #[test]
    fn coincident_eigenvalues_get_orthogonal_vectors() {
        // Two identical uncoupled 2-mass chains in one matrix: every eigenvalue is double.
        let mut k = SymTridiagonal::zeros(4);
        let m = SymTridiagonal {
            diag: vec![1.0; 4],
            off: vec![0.0; 3],
        };
        k.add_element(0, (1.0, -1.0));
        k.diag[0] += 1.0;
        k.add_element(2, (1.0, -1.0));
        k.diag[2] += 1.0;
        let e = lowest_eigenpairs(&k, &m, 4).unwrap();
        assert!((e.values[0] - e.values[1]).abs() < 1e-12);
        let dot: f64 = e.vectors[0]
            .iter()
            .zip(&e.vectors[1])
            .map(|(a, b)| a * b)
            .sum();
        assert!(dot.abs() < 1e-10, "dot {dot}");
    }
}
