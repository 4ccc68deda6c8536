//! Electro-mechanical coupling inside a trapezoidal step (paper sec. 4).
//!
//! The structural step is linear in the drive torques at the end of the step: the end speeds
//! are `v1 = v_base + sum_j (h/2) T_j g_j` with `g_j` the step matrix's response to a unit
//! torque at drive j's station. Each drive's end torque in turn depends on its end speed through
//! its electrical step. Monolithic coupling solves this small system (one unknown per drive) by
//! Newton's method; the extrapolated (staggered) scheme takes the end speed from the last
//! step's acceleration instead and does not iterate.

use super::stepper::{Problem, State};
use super::types::Coupling;
use crate::numeric::solve_dense;

impl Problem<'_> {
    /// End-of-step drive torques, N m, and electrical states, given the structural solution
    /// `v_base` without the end torques and the unit responses.
    pub(super) fn couple(
        &self,
        x: &State,
        h: f64,
        v_base: &[f64],
        unit: &[Vec<f64>],
    ) -> Option<(Vec<f64>, Vec<Vec<f64>>)> {
        let nd = self.drives.len();
        if nd == 0 {
            return Some((Vec::new(), Vec::new()));
        }
        let (t0, t1) = (x.t, x.t + h);
        let omega0: Vec<f64> = (0..nd).map(|j| self.drive_speed(j, &x.v)).collect();
        // Electrical step of drive j to end speed w: (states, torque).
        let electrical = |j: usize, w: f64| -> Option<(Vec<f64>, f64)> {
            let source = &self.drives[j].source;
            let e1 = source.step(t0, &x.e[j], omega0[j], t1, w)?;
            let torque = source.torque_nm(&e1, w);
            torque.is_finite().then_some((e1, torque))
        };
        if self.coupling == Coupling::Extrapolated {
            let (states, torques) = (0..nd)
                .map(|j| electrical(j, omega0[j] + h * x.trend[j]))
                .collect::<Option<Vec<_>>>()?
                .into_iter()
                .unzip();
            return Some((torques, states));
        }
        let base: Vec<f64> = (0..nd).map(|j| self.drive_speed(j, v_base)).collect();
        // compliance[i][k]: end speed of drive i per N m of end torque of drive k.
        let compliance: Vec<Vec<f64>> = (0..nd)
            .map(|i| {
                (0..nd)
                    .map(|k| 0.5 * h * self.drive_speed(i, &unit[k]))
                    .collect()
            })
            .collect();
        let speeds = |torques: &[f64]| -> Vec<f64> {
            (0..nd)
                .map(|i| base[i] + (0..nd).map(|k| compliance[i][k] * torques[k]).sum::<f64>())
                .collect()
        };
        let mut torques: Vec<f64> = (0..nd)
            .map(|j| self.drives[j].source.torque_nm(&x.e[j], omega0[j]))
            .collect();
        let speed_dependent = self.drives.iter().any(|d| d.source.speed_dependent());
        for _ in 0..30 {
            let w = speeds(&torques);
            let mut states = Vec::with_capacity(nd);
            let mut residual = Vec::with_capacity(nd);
            let mut slope = vec![0.0; nd];
            for j in 0..nd {
                let (e1, torque) = electrical(j, w[j])?;
                residual.push(torques[j] - torque);
                if self.drives[j].source.speed_dependent() {
                    let dw = 1e-6 * (1.0 + w[j].abs());
                    slope[j] = (electrical(j, w[j] + dw)?.1 - torque) / dw;
                }
                states.push(e1);
            }
            let scale = 1.0 + torques.iter().fold(0.0f64, |m, t| m.max(t.abs()));
            let converged = residual.iter().all(|r| r.abs() <= 1e-11 * scale);
            if converged {
                return Some((torques, states));
            }
            if !speed_dependent {
                let torques = (0..nd).map(|j| torques[j] - residual[j]).collect();
                return Some((torques, states));
            }
            // J = I - diag(dT/dw) compliance; J delta = -residual.
            let jacobian: Vec<Vec<f64>> = (0..nd)
                .map(|i| {
                    (0..nd)
                        .map(|k| f64::from(u8::from(i == k)) - slope[i] * compliance[i][k])
                        .collect()
                })
                .collect();
            let delta = solve_dense(jacobian, residual.iter().map(|r| -r).collect(), 0.0)?;
            for (t, d) in torques.iter_mut().zip(delta) {
                *t += d;
            }
        }
        None
    }
}
