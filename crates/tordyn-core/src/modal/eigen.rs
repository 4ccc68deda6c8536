//! Lowest eigenpairs of the tridiagonal pencil `K phi = lambda M phi`, in O(n) per
//! factorization: Sturm-sequence bisection isolates each eigenvalue (none missed, none counted
//! twice, by Sylvester's law of inertia), inverse iteration gives its vector.

use rayon::prelude::*;

use crate::assembly::chain::{solve_tridiagonal, sturm_count, SymTridiagonal};

/// Eigenvalues `lambda = omega^2` (rad^2/s^2) with M-normalized vectors (`phi^T M phi = 1`).
#[derive(Debug, Clone, PartialEq)]
pub struct Eigenpairs {
    pub values: Vec<f64>,
    pub vectors: Vec<Vec<f64>>,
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
    /// Inverse iteration produced no finite vector.
    #[error("inverse iteration failed for eigenvalue {lambda} (rad/s)^2")]
    InverseIteration { lambda: f64 },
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

/// The `count` lowest eigenpairs (fewer if the problem is smaller). Parallel over modes.
pub fn lowest_eigenpairs(
    k: &SymTridiagonal,
    m: &SymTridiagonal,
    count: usize,
) -> Result<Eigenpairs, EigenError> {
    let n = k.len();
    if n == 0 {
        return Err(EigenError::NoFreedom);
    }
    check_mass(m)?;
    let count = count.min(n);
    // Scale of the spectrum: largest diagonal ratio bounds lambda_max from below.
    let scale = (0..n)
        .map(|i| k.diag[i].abs() / m.diag[i])
        .fold(0.0, f64::max)
        .max(f64::MIN_POSITIVE);
    let lo = -1e-10 * scale;
    let mut hi = scale;
    while sturm_count(k, m, hi) < count {
        hi *= 4.0;
    }
    let bisected: Vec<f64> = (0..count)
        .into_par_iter()
        .map(|j| bisect(k, m, j, lo, hi, scale))
        .collect();
    // Coincident eigenvalues (a chain split by fixed nodes into equal pieces) form clusters;
    // inside a cluster each vector is deflated against the ones before it.
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * scale.max(a.abs());
    let mut clusters: Vec<Vec<usize>> = Vec::new();
    for j in 0..count {
        match clusters.last_mut() {
            Some(c) if close(bisected[c[c.len() - 1]], bisected[j]) => c.push(j),
            _ => clusters.push(vec![j]),
        }
    }
    let per_cluster: Vec<Vec<Vec<f64>>> = clusters
        .par_iter()
        .map(|c| {
            let mut found: Vec<Vec<f64>> = Vec::with_capacity(c.len());
            for (seed, &j) in c.iter().enumerate() {
                found.push(inverse_iteration(k, m, bisected[j], scale, &found, seed)?);
            }
            Ok(found)
        })
        .collect::<Result<_, EigenError>>()?;
    let vectors: Vec<Vec<f64>> = per_cluster.into_iter().flatten().collect();
    // The Rayleigh quotient of the converged vector is accurate to O(|dx|^2): it recovers
    // eigenvalues far below the bisection's absolute resolution eps * scale, notably the
    // exact zero of a rigid-body mode.
    let values = vectors
        .iter()
        .map(|v| k.form(v, v) / m.form(v, v))
        .collect();
    Ok(Eigenpairs { values, vectors })
}

/// The eigenvalue with index `j` (0-based) by bisection on the Sturm count, to full precision.
fn bisect(
    k: &SymTridiagonal,
    m: &SymTridiagonal,
    j: usize,
    mut lo: f64,
    mut hi: f64,
    scale: f64,
) -> f64 {
    // Invariant: count(lo) <= j < count(hi).
    let atol = 4.0 * f64::EPSILON * scale;
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if hi - lo <= atol.max(4.0 * f64::EPSILON * mid.abs()) || mid <= lo || mid >= hi {
            break;
        }
        if sturm_count(k, m, mid) > j {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    0.5 * (lo + hi)
}

fn normalize_m(m: &SymTridiagonal, x: &mut [f64]) {
    let norm = m.form(x, x).sqrt();
    for v in x.iter_mut() {
        *v /= norm;
    }
}

/// Eigenvector of an accurately known eigenvalue: a few solves of `(K - sigma M) x = M x`,
/// M-orthogonal to `deflate` (vectors of the same eigenvalue found before).
fn inverse_iteration(
    k: &SymTridiagonal,
    m: &SymTridiagonal,
    lambda: f64,
    scale: f64,
    deflate: &[Vec<f64>],
    seed: usize,
) -> Result<Vec<f64>, EigenError> {
    let n = k.len();
    let sigma = lambda - 1e-13 * scale.max(lambda.abs());
    let lower: Vec<f64> = (0..n.saturating_sub(1))
        .map(|i| k.off[i] - sigma * m.off[i])
        .collect();
    let diag: Vec<f64> = (0..n).map(|i| k.diag[i] - sigma * m.diag[i]).collect();
    // A start vector with no special symmetry, different for each member of a cluster.
    let phase = 1.618 + seed as f64 * 0.913;
    let mut x: Vec<f64> = (0..n)
        .map(|i| 1.0 + 0.37 * ((i as f64) * phase).sin())
        .collect();
    for _ in 0..4 {
        for d in deflate {
            let p = m.form(d, &x);
            for (xi, di) in x.iter_mut().zip(d) {
                *xi -= p * di;
            }
        }
        let b = m.mul_vec(&x);
        x = solve_tridiagonal(&lower, &diag, &lower, &b)
            .ok_or(EigenError::InverseIteration { lambda })?;
        normalize_m(m, &mut x);
        if !x.iter().all(|v| v.is_finite()) {
            return Err(EigenError::InverseIteration { lambda });
        }
    }
    for d in deflate {
        let p = m.form(d, &x);
        for (xi, di) in x.iter_mut().zip(d) {
            *xi -= p * di;
        }
    }
    normalize_m(m, &mut x);
    Ok(x)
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
