//! Root locus of the train against the damper coefficient: frequency and damping ratio of the
//! lowest modes as d grows from the free-ring train to lock-up (paper Fig. 7: the peaks
//! migrate from 54.4 / 112.7 Hz to the locked-ring 49 / 85 Hz).
//!
//! The eigenvalues are those of the modal model (eq. 3.4) in first-order form,
//! `[[0, I], [-M^-1 K, -M^-1 D]]`, dense (faer) since it has only 2 (N + R) states.

use faer::linalg::solvers::DenseSolveCore;
use faer::Mat;
use serde::Serialize;

use crate::modal::reduced::{ModalMatrices, ModalModel};
use crate::units::rad_s_to_hz;

/// One mode's branch of the locus.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Branch {
    /// Undamped-equivalent natural frequency |lambda| / 2 pi at each d, Hz.
    pub frequency_hz: Vec<f64>,
    /// Damping ratio -Re(lambda) / |lambda| at each d.
    pub damping_ratio: Vec<f64>,
}

/// Root locus over `d_nms_per_rad` (common to all dampers) for the `modes` lowest oscillatory
/// roots (fewer branches when the train has fewer oscillatory modes).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RootLocus {
    pub d_nms_per_rad: Vec<f64>,
    pub branches: Vec<Branch>,
}

/// Eigenvalues with positive imaginary part (oscillatory roots), sorted by |lambda|.
///
/// Rigid-body modes and damper rings have no stiffness (their rows of the diagonal `K_0` are
/// zero); their angles never enter the equations, only their speeds. Their angles are left
/// out of the state, `[q_elastic, v]` with `q_elastic' = v_elastic`, which removes exactly
/// the zero roots of free rotation. Kept in, a rigid mode's double zero root splits under
/// rounding into a spurious oscillatory pair (~1e-5 Hz with negative damping on a free
/// three-disk model) that took the place of the first elastic mode.
pub fn oscillatory_roots(m: &ModalMatrices) -> Vec<num_complex::Complex64> {
    let n = m.mass.len();
    let elastic: Vec<usize> = (0..n)
        .filter(|&i| m.stiffness[i].iter().any(|&k| k != 0.0))
        .collect();
    let ne = elastic.len();
    let mass = Mat::<f64>::from_fn(n, n, |i, j| m.mass[i][j]);
    let minv = mass.partial_piv_lu().inverse();
    // M^-1 K restricted to the elastic columns, M^-1 D in full.
    let k = Mat::<f64>::from_fn(n, ne, |i, j| m.stiffness[i][elastic[j]]);
    let d = Mat::<f64>::from_fn(n, n, |i, j| m.damping[i][j]);
    let mk = &minv * &k;
    let md = &minv * &d;
    let size = ne + n;
    let a = Mat::<f64>::from_fn(size, size, |i, j| match (i < ne, j < ne) {
        (true, true) => 0.0,
        (true, false) => f64::from(elastic[i] + ne == j),
        (false, true) => -mk[(i - ne, j)],
        (false, false) => -md[(i - ne, j - ne)],
    });
    let mut roots: Vec<num_complex::Complex64> = a
        .eigenvalues()
        .map(|v| {
            v.into_iter()
                .filter(|z| z.im > 1e-9 * z.norm().max(1.0))
                .collect()
        })
        .unwrap_or_default();
    roots.sort_by(|a, b| a.norm().total_cmp(&b.norm()));
    roots
}

/// Follow the `modes` lowest oscillatory roots over the grid, matching each to the nearest
/// root of the previous grid point.
pub fn root_locus(modal: &ModalModel, d_nms_per_rad: &[f64], modes: usize) -> RootLocus {
    let dampers = modal.model.dampers.len();
    let mut branches: Vec<Branch> = (0..modes)
        .map(|_| Branch {
            frequency_hz: Vec::new(),
            damping_ratio: Vec::new(),
        })
        .collect();
    let mut previous: Vec<num_complex::Complex64> = Vec::new();
    for &d in d_nms_per_rad {
        let roots = oscillatory_roots(&modal.matrices(&vec![d; dampers]));
        let chosen: Vec<num_complex::Complex64> = if previous.is_empty() {
            // A train with fewer oscillatory modes than asked gets fewer branches.
            branches.truncate(roots.len().min(modes));
            roots.iter().take(modes).copied().collect()
        } else {
            let mut used = vec![false; roots.len()];
            previous
                .iter()
                .map(|p| {
                    let k = (0..roots.len())
                        .filter(|&k| !used[k])
                        .min_by(|&a, &b| (roots[a] - p).norm().total_cmp(&(roots[b] - p).norm()));
                    match k {
                        Some(k) => {
                            used[k] = true;
                            roots[k]
                        }
                        None => *p,
                    }
                })
                .collect()
        };
        for (b, z) in branches.iter_mut().zip(&chosen) {
            b.frequency_hz.push(rad_s_to_hz(z.norm()));
            b.damping_ratio.push(-z.re / z.norm());
        }
        previous = chosen;
    }
    RootLocus {
        d_nms_per_rad: d_nms_per_rad.to_vec(),
        branches,
    }
}
