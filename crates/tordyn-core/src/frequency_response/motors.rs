//! The frequency response with the motors in the loop: each asynchronous machine adds its
//! linearized impedance at its station (paper sec. 4: the motor answers the vibration with a
//! torque at the load frequency). The machines' torque `dT = Z(w) dOmega = j w Z Theta` moves to
//! the dynamic stiffness as `-j w Z` on the station's diagonal; any path's response is updated by
//! the Woodbury identity from responses between the input, the machines' stations and the
//! sensor, so one implementation serves the FEM, exact and modal paths.

use num_complex::Complex64;

use super::{FrfError, Response};
use crate::model::{SensorKind, StationId};
use crate::numeric::solve_dense;

/// The impedance `dT/dOmega` (N m s/rad) of one machine against frequency, rad/s.
pub type Impedance<'a> = Box<dyn Fn(f64) -> Complex64 + Send + Sync + 'a>;

/// A response with machines at stations.
pub struct WithMachines<'a> {
    inner: Box<dyn Response + 'a>,
    machines: Vec<(StationId, Impedance<'a>)>,
}

impl<'a> WithMachines<'a> {
    /// `inner` with the machines `(station, impedance)` added.
    pub fn new(inner: Box<dyn Response + 'a>, machines: Vec<(StationId, Impedance<'a>)>) -> Self {
        WithMachines { inner, machines }
    }
}

impl Response for WithMachines<'_> {
    fn response(
        &self,
        input: StationId,
        sensor: &SensorKind,
        damper_d: &[f64],
        omega_rad_s: f64,
    ) -> Result<Complex64, FrfError> {
        let base = self.inner.response(input, sensor, damper_d, omega_rad_s)?;
        let k = self.machines.len();
        if k == 0 {
            return Ok(base);
        }
        let angle = |from: StationId, at: StationId| {
            self.inner.response(
                from,
                &SensorKind::Angle { station: at },
                damper_d,
                omega_rad_s,
            )
        };
        // D' = D + U diag(delta) U^T with delta_j = -j w Z_j:
        // S' = S - s_M^T (I + diag(delta) H_MM)^{-1} diag(delta) theta_M.
        let delta: Vec<Complex64> = self
            .machines
            .iter()
            .map(|(_, z)| -Complex64::new(0.0, omega_rad_s) * z(omega_rad_s))
            .collect();
        let mut a = vec![vec![Complex64::new(0.0, 0.0); k]; k];
        let mut rhs = vec![Complex64::new(0.0, 0.0); k];
        let mut from_machine = Vec::with_capacity(k);
        for (i, (si, _)) in self.machines.iter().enumerate() {
            for (j, (sj, _)) in self.machines.iter().enumerate() {
                // H_MM is symmetric (reciprocity): the angle at i per unit torque at j.
                a[i][j] = delta[i] * angle(*sj, *si)?;
            }
            a[i][i] += 1.0;
            rhs[i] = delta[i] * angle(input, *si)?;
            from_machine.push(self.inner.response(*si, sensor, damper_d, omega_rad_s)?);
        }
        let y = solve_dense(a, rhs, 0.0).ok_or(FrfError::Singular {
            frequency_hz: crate::units::rad_s_to_hz(omega_rad_s),
        })?;
        Ok(base
            - from_machine
                .iter()
                .zip(&y)
                .map(|(s, y)| s * y)
                .sum::<Complex64>())
    }
}
