//! Electro-mechanical coupling inside a trapezoidal step (paper sec. 4).
//!
//! The structural step is linear in the drive torques at the end of the step: the end speeds
//! are `v1 = v_base + sum_j (h/2) T_j g_j` with `g_j` the step matrix's response to a unit
//! torque at drive j's station. Each drive's end torque in turn depends on its end speed through
//! its electrical step. Monolithic coupling solves this small system (one unknown per drive) by
//! Newton's method; the extrapolated (staggered) scheme takes the end speed from the last
//! step's acceleration instead and does not iterate.

use super::stepper::{Problem, State, StepFactor};
use super::types::Coupling;
use crate::numeric::solve_dense;

/// End-of-step torques solved with the structural step.
pub(super) struct Coupled {
    /// Per drive: end torque, N m, and electrical states.
    pub(super) drive_torques: Vec<f64>,
    pub(super) drive_states: Vec<Vec<f64>>,
    /// Per smooth-law damper (in [`Problem::smooth`] order): end torque on the shaft, N m, and
    /// end Bouc-Wen state z, rad.
    pub(super) damper_torques: Vec<f64>,
    pub(super) z: Vec<f64>,
}

impl Problem<'_> {
    /// End-of-step drive and smooth-damper torques given the structural solution `v_base`
    /// without them, the step factor's unit responses, the smooth dampers' start torques `m0`
    /// and the end coil currents `i1`.
    ///
    /// Every unknown u_p is a torque at a "port" whose end speed is linear in all of them,
    /// `w = base + C u`: a drive's station speed, or a smooth damper's end slip (its own ring
    /// adds `h / (2 J)` per N m to C's diagonal). Each port's torque is a function of its
    /// speed, `u_p = F_p(w_p)` (electrical step, or damper law); Newton's method solves the
    /// system with `J = I - diag(F') C`, with backtracking when a damper law takes part (tanh
    /// saturates: a full Newton step can overshoot).
    pub(super) fn couple(
        &self,
        x: &State,
        h: f64,
        v_base: &[f64],
        factor: &StepFactor,
        m0: &[f64],
        i1: &[f64],
    ) -> Option<Coupled> {
        let nd = self.drives.len();
        let ns = self.smooth.len();
        if nd == 0 && ns == 0 {
            return Some(Coupled {
                drive_torques: Vec::new(),
                drive_states: Vec::new(),
                damper_torques: Vec::new(),
                z: Vec::new(),
            });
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
        // The staggered scheme fixes the drive torques from the extrapolated speed.
        let fixed: Option<(Vec<Vec<f64>>, Vec<f64>)> = if self.coupling == Coupling::Extrapolated {
            let (states, torques): (Vec<Vec<f64>>, Vec<f64>) = (0..nd)
                .map(|j| electrical(j, omega0[j] + h * x.trend[j]))
                .collect::<Option<Vec<_>>>()?
                .into_iter()
                .unzip();
            if ns == 0 {
                return Some(Coupled {
                    drive_torques: torques,
                    drive_states: states,
                    damper_torques: Vec::new(),
                    z: Vec::new(),
                });
            }
            Some((states, torques))
        } else {
            None
        };
        let np = nd + ns;
        let unit = |p: usize| {
            if p < nd {
                &factor.unit_responses[p]
            } else {
                &factor.damper_responses[p - nd]
            }
        };
        let port_speed = |p: usize, v: &[f64]| {
            if p < nd {
                self.drive_speed(p, v)
            } else {
                self.s.at_damper(self.smooth[p - nd], v)
            }
        };
        // A smooth damper's end slip: station speed minus w1 = w0 - h/(2J) (m0 + u).
        let own = |p: usize| {
            if p < nd {
                0.0
            } else {
                0.5 * h / self.j[self.smooth[p - nd]]
            }
        };
        let base: Vec<f64> = (0..np)
            .map(|p| {
                if p < nd {
                    port_speed(p, v_base)
                } else {
                    let k = self.smooth[p - nd];
                    port_speed(p, v_base) - x.w[k] + own(p) * m0[p - nd]
                }
            })
            .collect();
        // compliance[i][k]: end speed of port i per N m of end torque at port k.
        let compliance: Vec<Vec<f64>> = (0..np)
            .map(|i| {
                (0..np)
                    .map(|k| {
                        let c = 0.5 * h * port_speed(i, unit(k));
                        if i == k && i >= nd {
                            c + own(i)
                        } else {
                            c
                        }
                    })
                    .collect()
            })
            .collect();
        let speeds = |torques: &[f64]| -> Vec<f64> {
            (0..np)
                .map(|i| base[i] + (0..np).map(|k| compliance[i][k] * torques[k]).sum::<f64>())
                .collect()
        };
        // Residuals u - F(w), slopes F'(w), drive states and z at torques u.
        type Evaluated = (Vec<f64>, Vec<f64>, Vec<Vec<f64>>, Vec<f64>);
        let evaluate = |torques: &[f64]| -> Option<Evaluated> {
            let w = speeds(torques);
            let mut states = Vec::with_capacity(nd);
            let mut residual = Vec::with_capacity(np);
            let mut slope = vec![0.0; np];
            let mut z = Vec::with_capacity(ns);
            for j in 0..nd {
                if let Some((st, tq)) = &fixed {
                    residual.push(torques[j] - tq[j]);
                    states.push(st[j].clone());
                    continue;
                }
                let (e1, torque) = electrical(j, w[j])?;
                residual.push(torques[j] - torque);
                if self.drives[j].source.speed_dependent() {
                    let dw = 1e-6 * (1.0 + w[j].abs());
                    slope[j] = (electrical(j, w[j] + dw)?.1 - torque) / dw;
                }
                states.push(e1);
            }
            for (idx, &k) in self.smooth.iter().enumerate() {
                let (torque, dm, z1) = self.smooth_end(x, k, h, w[nd + idx], i1)?;
                residual.push(torques[nd + idx] - torque);
                slope[nd + idx] = dm;
                z.push(z1);
            }
            Some((residual, slope, states, z))
        };
        let norm = |r: &[f64]| r.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let mut torques: Vec<f64> = (0..nd)
            .map(|j| match &fixed {
                Some((_, tq)) => tq[j],
                None => self.drives[j].source.torque_nm(&x.e[j], omega0[j]),
            })
            .chain(m0.iter().copied())
            .collect();
        let speed_dependent = self.drives.iter().any(|d| d.source.speed_dependent());
        let mut current = evaluate(&torques)?;
        for _ in 0..if ns == 0 { 30 } else { 100 } {
            let (residual, slope, states, z) = current;
            let scale = 1.0 + torques.iter().fold(0.0f64, |m, t| m.max(t.abs()));
            let converged = residual.iter().all(|r| r.abs() <= 1e-11 * scale);
            if converged {
                return Some(Coupled {
                    drive_torques: torques[..nd].to_vec(),
                    drive_states: states,
                    damper_torques: torques[nd..].to_vec(),
                    z,
                });
            }
            if !speed_dependent && ns == 0 {
                let torques = (0..nd).map(|j| torques[j] - residual[j]).collect();
                return Some(Coupled {
                    drive_torques: torques,
                    drive_states: states,
                    damper_torques: Vec::new(),
                    z: Vec::new(),
                });
            }
            // J = I - diag(dF/dw) compliance; J delta = -residual.
            let jacobian: Vec<Vec<f64>> = (0..np)
                .map(|i| {
                    (0..np)
                        .map(|k| f64::from(u8::from(i == k)) - slope[i] * compliance[i][k])
                        .collect()
                })
                .collect();
            let delta = solve_dense(jacobian, residual.iter().map(|r| -r).collect(), 0.0)?;
            if ns == 0 {
                for (t, d) in torques.iter_mut().zip(delta) {
                    *t += d;
                }
                current = evaluate(&torques)?;
                continue;
            }
            // Backtracking: halve the step until the largest residual decreases.
            let before = norm(&residual);
            let mut lambda = 1.0;
            loop {
                let trial: Vec<f64> = torques
                    .iter()
                    .zip(&delta)
                    .map(|(t, d)| t + lambda * d)
                    .collect();
                let next = evaluate(&trial)?;
                if norm(&next.0) < before || lambda < 1e-6 {
                    torques = trial;
                    current = next;
                    break;
                }
                lambda *= 0.5;
            }
        }
        None
    }
}
