//! The response at every damper coefficient of one frequency from one set of solves.
//!
//! The coefficients enter `D(omega, d) = D_0(omega) + E Z(d) E^T` only through the ring
//! impedances `z_p` on the diagonal at the damper stations ("ports", `E` their unit columns).
//! With the receptances of the uncoupled train (`d = 0`) between the excitation, the ports and
//! the sensor, the Woodbury identity gives the response at any `d` from a small system:
//! `(I + H_SS Z) Theta_S = H_S,in`, output `H_a,in - H_a,S Z Theta_S` (the same algebra the
//! modal path uses). One factorization-sized set of `1 + ports` solves per frequency then
//! serves every `d` of the surface, at the cost of a `ports x ports` solve per point.
//!
//! Each point carries a check equivalent to the per-point solve's ([`super::accept`]): the
//! solution the formula implies, `x(d) = x_0 - sum_q Y_q z_q Theta_q`, has the residual
//! `r = r_0 - sum_q R_q z_q Theta_q - E Z rho` (`r_0`, `R_q` the residuals of the solves,
//! `rho` that of the small system), bounded from the solves' own checks; its element torques
//! are bounded the same way. A point is accepted only when these bounds pass the per-point
//! limits (relative to `||b|| = 1`, a lower bound of the check's scale, so the test is
//! stricter); otherwise the caller solves the point directly, and its verdict stands. This
//! holds for the element-form (FEM, exact) solves, whose right-hand side is a unit torque. The
//! modal path's right-hand sides are mode-shape columns and its static correction lies outside
//! the solve, so there the block is a speed path only: its points are finite-checked, as the
//! modal per-point solve is, and equal that solve to rounding (tests/frf_surface.rs).

use num_complex::Complex64;

use super::{accept, ring_impedance, FrfError, AMPLIFICATION_BOUND, FRF_RESIDUAL_BOUND};
use crate::assembly::chain::Field;
use crate::assembly::series::SolveCheck;
use crate::model::{Model, StationId};

/// Ports at most for the block form (more dampers: point by point).
pub const MAX_PORTS: usize = 4;

/// Per damper: its port (None at a fixed station) and its ring inertia, kg m^2.
pub type DamperPorts = Vec<(Option<usize>, f64)>;

/// Receptances at one frequency of the train with every ring uncoupled (`d = 0`), between the
/// excitation, the damper stations and the sensor, with the sizes of their solves' residuals.
#[derive(Debug, Clone, PartialEq)]
pub struct PortBlock {
    /// Angular frequency, rad/s.
    pub omega_rad_s: f64,
    /// Per damper: its port (None when its station is fixed: the ring moves nothing) and its
    /// ring inertia, kg m^2.
    pub damper: DamperPorts,
    /// Number of ports.
    pub ports: usize,
    /// Sensor reading of solve `j`: `j = 0` a unit torque at the input, `j = 1 + p` at port p.
    pub sensor: Vec<Complex64>,
    /// Angle at port `p` of solve `j`: `angle[j * ports + p]`, rad/(N m).
    pub angle: Vec<Complex64>,
    /// Upper bound of each solve's residual norm `||b - D_0 x||` (see [`SolveCheck`]), N m.
    pub residual: Vec<f64>,
    /// Each solve's element-torque norm `|| |D_0| |x| ||` (its amplification), N m.
    pub terms: Vec<f64>,
}

/// The ports of `model`'s dampers: the distinct stations where `is_free`, and each damper's
/// port with its ring inertia. None when there are more than [`MAX_PORTS`].
pub(crate) fn ports(
    model: &Model,
    is_free: impl Fn(StationId) -> bool,
) -> Option<(Vec<StationId>, DamperPorts)> {
    let mut stations: Vec<StationId> = Vec::new();
    let mut damper = Vec::with_capacity(model.dampers.len());
    for dm in &model.dampers {
        let port = is_free(dm.station).then(|| {
            stations
                .iter()
                .position(|&s| s == dm.station)
                .unwrap_or_else(|| {
                    stations.push(dm.station);
                    stations.len() - 1
                })
        });
        damper.push((port, dm.ring_inertia_kg_m2));
    }
    (stations.len() <= MAX_PORTS).then_some((stations, damper))
}

/// Build the block from `1 + ports` solves: `solve(source, readings)` solves for a unit torque
/// at station `source` and fills `readings[0]` with the sensor reading and `readings[1 + p]`
/// with the angle at port `p`; each solve's check must pass [`accept`].
pub(crate) fn build(
    omega_rad_s: f64,
    input: StationId,
    stations: &[StationId],
    damper: DamperPorts,
    mut solve: impl FnMut(StationId, &mut [Complex64]) -> Result<SolveCheck, FrfError>,
) -> Result<PortBlock, FrfError> {
    let k = stations.len();
    let frequency_hz = crate::units::rad_s_to_hz(omega_rad_s);
    let mut block = PortBlock {
        omega_rad_s,
        damper,
        ports: k,
        sensor: Vec::with_capacity(k + 1),
        angle: Vec::with_capacity((k + 1) * k),
        residual: Vec::with_capacity(k + 1),
        terms: Vec::with_capacity(k + 1),
    };
    let mut readings = [Complex64::default(); MAX_PORTS + 1];
    for source in std::iter::once(input).chain(stations.iter().copied()) {
        let check = solve(source, &mut readings[..k + 1])?;
        accept(Some(check), frequency_hz)?;
        block.sensor.push(readings[0]);
        block.angle.extend_from_slice(&readings[1..k + 1]);
        // b is a unit torque (||b|| = 1): the check's scale || |A||x| + |b| || is at most
        // amplification + 1.
        block
            .residual
            .push(check.residual * (check.amplification + 1.0));
        block.terms.push(check.amplification);
    }
    Ok(block)
}

/// A point of a [`PortBlock`] before its verdict: the response with the small system's solution
/// and the bounds of its check.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CheckedPoint {
    /// The response: the sensor reading of the implied solution `x(d)`.
    pub value: Complex64,
    /// `Theta_S`, the small system's solution (the first `ports` entries; the rest 0).
    pub theta: [Complex64; MAX_PORTS],
    /// Upper bound of the residual norm `||b - D(d) x(d)||` (for `||b|| = 1`), N m.
    pub residual: f64,
    /// Upper bound of the element-torque norm `|| |D(d)| |x(d)| ||`, N m.
    pub terms: f64,
}

impl CheckedPoint {
    /// Whether the bounds prove the per-point limits ([`accept`]) and the response is finite.
    pub fn passes(&self) -> bool {
        self.value.is_finite()
            && self.residual <= FRF_RESIDUAL_BOUND
            && self.terms <= AMPLIFICATION_BOUND
    }
}

impl PortBlock {
    /// The response at the damper coefficients `damper_d` (N m s/rad, one per damper), or None
    /// when its check does not prove the per-point limits (the caller then solves the point).
    pub fn response(&self, damper_d: &[f64]) -> Option<Complex64> {
        self.checked(damper_d)
            .filter(CheckedPoint::passes)
            .map(|p| p.value)
    }

    /// The response at `damper_d` with the bounds of its check, before the verdict of
    /// [`CheckedPoint::passes`]; None when the coefficients are not one per damper or the
    /// small system is singular.
    pub fn checked(&self, damper_d: &[f64]) -> Option<CheckedPoint> {
        // One coefficient per damper, as the per-point solve demands (it reports the mismatch).
        if damper_d.len() != self.damper.len() {
            return None;
        }
        let k = self.ports;
        let w = self.omega_rad_s;
        let zero = Complex64::default();
        let mut z = [zero; MAX_PORTS];
        for (&(port, ring), &d) in self.damper.iter().zip(damper_d) {
            if let Some(p) = port {
                z[p] += ring_impedance(w, ring, d);
            }
        }
        // (I + H_SS Z) Theta = H_S,in; H_SS[p][q] is the angle at p of solve 1 + q.
        let mut m = [[zero; MAX_PORTS]; MAX_PORTS];
        let mut rhs = [zero; MAX_PORTS];
        for p in 0..k {
            for q in 0..k {
                m[p][q] = self.angle[(1 + q) * k + p] * z[q];
            }
            m[p][p] += 1.0;
            rhs[p] = self.angle[p];
        }
        let theta = solve_small(k, m, rhs)?;
        let (mut out, mut residual, mut terms) = (self.sensor[0], self.residual[0], self.terms[0]);
        for p in 0..k {
            // rho = H_S,in - (I + H_SS Z) Theta, the small system's own residual.
            let mut rho = rhs[p];
            for q in 0..k {
                rho -= m[p][q] * theta[q];
            }
            let u = z[p] * theta[p];
            out -= self.sensor[1 + p] * u;
            let (zs, us) = (z[p].size(), u.size());
            residual += us * self.residual[1 + p] + zs * rho.size();
            // |D(d)| |x(d)| <= |D_0| (|x_0| + sum |Y_q| |u_q|) + |Z| |x_S(d)|, x_S = Theta + rho.
            terms += us * self.terms[1 + p] + zs * (theta[p].size() + rho.size());
        }
        // The combination itself rounds like a perturbation of x(d) of relative size eps,
        // whose residual is at most eps times the element torques.
        residual += 4.0 * f64::EPSILON * terms;
        Some(CheckedPoint {
            value: out,
            theta,
            residual,
            terms,
        })
    }
}

/// Solve the `k x k` system (k <= [`MAX_PORTS`]) by Gaussian elimination with partial
/// pivoting; None at a zero pivot or a non-finite result.
fn solve_small(
    k: usize,
    mut a: [[Complex64; MAX_PORTS]; MAX_PORTS],
    mut b: [Complex64; MAX_PORTS],
) -> Option<[Complex64; MAX_PORTS]> {
    for c in 0..k {
        let p = (c..k).max_by(|&i, &j| a[i][c].size().total_cmp(&a[j][c].size()))?;
        if a[p][c].size() == 0.0 {
            return None;
        }
        a.swap(c, p);
        b.swap(c, p);
        let inv = a[c][c].recip();
        let pivot_row = a[c];
        for r in c + 1..k {
            let f = a[r][c] * inv;
            for (x, &y) in a[r][c + 1..k].iter_mut().zip(&pivot_row[c + 1..k]) {
                *x -= f * y;
            }
            b[r] -= f * b[c];
        }
    }
    let mut x = [Complex64::default(); MAX_PORTS];
    for c in (0..k).rev() {
        let mut s = b[c];
        for (&y, &xj) in a[c][c + 1..k].iter().zip(&x[c + 1..k]) {
            s -= y * xj;
        }
        x[c] = s * a[c][c].recip();
    }
    x[..k].iter().all(|v| v.is_finite()).then_some(x)
}

#[cfg(test)]
mod tests;
