//! The linear structure seen by the time integrator: `M v' + C v + K q = F + sum_j b_j T_j`,
//! with `b_j` mapping the coordinates to damper j's station. Implemented by the FEM model
//! (eq. 3.5, tridiagonal, O(n) per step) and by the modal model (eq. 3.4, N x N dense).

use num_complex::Complex64;

use crate::model::{SensorKind, StationId};

/// A factored step matrix.
pub trait Factored: Send + Sync {
    /// `out` with `A out = rhs`; false if the result is not finite. Allocation-free: the
    /// stepping loop calls it every step.
    fn solve_into(&self, rhs: &[f64], out: &mut [f64]) -> bool;
    /// `x` with `A x = rhs`; None if the result is not finite.
    fn solve(&self, rhs: &[f64]) -> Option<Vec<f64>> {
        let mut x = vec![0.0; rhs.len()];
        self.solve_into(rhs, &mut x).then_some(x)
    }
    /// Factor `M + a C + b K + sum_j alpha_j b_j b_j^T` of the same structure in place of
    /// this one (no allocation: event location factors a new sub-step length every trial);
    /// false if singular.
    fn refactor(&mut self, a: f64, b: f64, alphas: &[f64]) -> bool;
}

/// A linear structure in coordinates q (rad for FEM nodes, modal amplitudes for the modal model).
pub trait LinearStructure: Send + Sync {
    /// Number of coordinates.
    fn dofs(&self) -> usize;
    /// `out = M v` (allocation-free, as the other `_into` forms).
    fn mul_mass_into(&self, v: &[f64], out: &mut [f64]);
    /// `out = C v` (structural damping: Voigt, external, couplings, rigid bodies).
    fn mul_damping_into(&self, v: &[f64], out: &mut [f64]);
    /// `out = K q`.
    fn mul_stiffness_into(&self, q: &[f64], out: &mut [f64]);
    /// `out = C v + K (q + s v)`, the restoring torques of the trapezoidal step (`s = h/2`:
    /// its right-hand side in increments, [`super::trapezoid`]) and of the holding torques
    /// (`s = 0`). `scratch` (length [`Self::dofs`]) is only needed by this default, which goes
    /// through the single products; the structures fuse both products into one pass.
    fn mul_restoring_into(
        &self,
        v: &[f64],
        q: &[f64],
        s: f64,
        out: &mut [f64],
        scratch: &mut [f64],
    ) {
        for ((u, qi), vi) in scratch.iter_mut().zip(q).zip(v) {
            *u = qi + s * vi;
        }
        self.mul_stiffness_into(scratch, out);
        self.mul_damping_into(v, scratch);
        for (o, c) in out.iter_mut().zip(scratch.iter()) {
            *o += c;
        }
    }
    /// `M v`.
    fn mul_mass(&self, v: &[f64]) -> Vec<f64> {
        let mut out = vec![0.0; v.len()];
        self.mul_mass_into(v, &mut out);
        out
    }
    /// `C v`.
    fn mul_damping(&self, v: &[f64]) -> Vec<f64> {
        let mut out = vec![0.0; v.len()];
        self.mul_damping_into(v, &mut out);
        out
    }
    /// `K q`.
    fn mul_stiffness(&self, q: &[f64]) -> Vec<f64> {
        let mut out = vec![0.0; q.len()];
        self.mul_stiffness_into(q, &mut out);
        out
    }
    /// Solve `(M + a C + b K + sum_j alpha_j b_j b_j^T) x = rhs`; None if singular.
    fn solve(&self, a: f64, b: f64, alphas: &[f64], rhs: &[f64]) -> Option<Vec<f64>> {
        self.factor(a, b, alphas)?.solve(rhs)
    }
    /// Factor `M + a C + b K + sum_j alpha_j b_j b_j^T` for repeated solves.
    fn factor(&self, a: f64, b: f64, alphas: &[f64]) -> Option<Box<dyn Factored + '_>>;
    /// `b_j^T v`: the value at damper j's station.
    fn at_damper(&self, j: usize, v: &[f64]) -> f64;
    /// `rhs += scale b_j`.
    fn add_at_damper(&self, j: usize, scale: f64, rhs: &mut [f64]);
    /// `rhs += torque` applied at a station.
    fn add_torque(&self, station: StationId, torque_nm: f64, rhs: &mut [f64]);
    /// Coordinates of a uniform rotation of the whole train at 1 rad/s (the rigid-body mode),
    /// None if the train is held to ground somewhere.
    fn uniform_rotation(&self) -> Option<Vec<f64>>;
    /// Angle (from q) or speed (from v) of a station.
    fn at_station(&self, station: StationId, x: &[f64]) -> f64;
    /// Sensor reading: torque `k dq + c_internal dv` in an element, or station angle/speed.
    fn sensor(&self, sensor: &SensorKind, q: &[f64], v: &[f64]) -> f64;
    /// Names of the structural dissipation terms (elements, damped rigid bodies).
    fn dissipation_names(&self) -> Vec<String>;
    /// Length of the running sum [`Self::accumulate_dissipation`] keeps.
    fn dissipation_state_len(&self) -> usize;
    /// Add `weight * (v^T C_e v)` for every term to the running sum (or a sufficient statistic
    /// of it: the modal model sums the outer product `v v^T` and splits it at the end).
    /// Allocation-free (called every step).
    fn accumulate_dissipation(&self, state: &mut [f64], v: &[f64], weight: f64);
    /// Dissipated energy per term, J, from the running sum.
    fn dissipation_of(&self, state: &[f64]) -> Vec<f64>;
    /// Complex coordinate amplitudes of the harmonic steady state for station torques
    /// `loads` (complex amplitudes at `omega`), with viscous rings of coefficients `d`
    /// condensed; returns (coordinates, ring angle amplitudes).
    fn harmonic(
        &self,
        omega_rad_s: f64,
        loads: &[(StationId, Complex64)],
        d: &[f64],
    ) -> Option<(Vec<Complex64>, Vec<Complex64>)> {
        self.harmonic_with_stations(omega_rad_s, loads, d, &[])
    }
    /// [`Self::harmonic`] with dynamic stiffnesses `stations` (N m/rad, complex) added at
    /// stations: a machine answering a speed oscillation with `dT = Z dOmega` adds `-j w Z`
    /// ([`crate::motor::small_signal`]).
    fn harmonic_with_stations(
        &self,
        omega_rad_s: f64,
        loads: &[(StationId, Complex64)],
        d: &[f64],
        stations: &[(StationId, Complex64)],
    ) -> Option<(Vec<Complex64>, Vec<Complex64>)>;
}

/// 0 for a finite `x`, NaN for an infinite or NaN one (`x - x`): summed over a vector inside a
/// pass the kernel makes anyway, it folds the finiteness check into that pass (a sum of these
/// is 0 iff every entry is finite) instead of a separate short-circuiting one.
#[allow(clippy::eq_op)]
#[inline(always)]
pub(super) fn nan_unless_finite(x: f64) -> f64 {
    x - x
}
