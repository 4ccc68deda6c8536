//! Electro-mechanical coupling inside a trapezoidal step (paper sec. 4).
//!
//! The structural step is linear in the drive torques at the end of the step: the end speeds
//! are `v1 = v_base + sum_j (h/2) T_j g_j` with `g_j` the step matrix's response to a unit
//! torque at drive j's station. Each drive's end torque in turn depends on its end speed through
//! its electrical step. Monolithic coupling solves this small system (one unknown per drive) by
//! Newton's method; the extrapolated (staggered) scheme takes the end speed from the last
//! step's acceleration instead and does not iterate.

use super::dense::solve_in_place;
use super::stepper::{Problem, State, StepFactor};
use super::types::Coupling;
use crate::motor::drive::{PreparedStep, States, StepCache};

/// Port values at one set of trial torques: residuals `u - F(w)`, slopes `F'(w)`, the drives'
/// end states and the smooth dampers' end z.
#[derive(Clone)]
struct Evaluated {
    residual: Vec<f64>,
    slope: Vec<f64>,
    states: Vec<States>,
    z: Vec<f64>,
}

impl Evaluated {
    fn new(nd: usize, ns: usize) -> Self {
        Evaluated {
            residual: vec![0.0; nd + ns],
            slope: vec![0.0; nd + ns],
            states: vec![[0.0; 4]; nd],
            z: vec![0.0; ns],
        }
    }
}

/// End-of-step torques solved with the structural step, and the Newton iteration's storage
/// (allocated once per run).
pub(super) struct CoupleWork {
    /// Per drive: end torque, N m, and electrical states.
    pub(super) drive_torques: Vec<f64>,
    pub(super) drive_states: Vec<States>,
    /// Per smooth-law damper (in [`Problem::smooth`] order): end torque on the shaft, N m, and
    /// end Bouc-Wen state z, rad.
    pub(super) damper_torques: Vec<f64>,
    pub(super) z: Vec<f64>,
    /// Per drive: its station speed and torque at the start of the step (set by the step).
    pub(super) omega0: Vec<f64>,
    pub(super) start_torques: Vec<f64>,
    /// Per drive whose torque does not depend on the end speed (or is extrapolated): its end
    /// states and torque, computed once per step.
    fixed: Vec<Option<(States, f64)>>,
    /// Per speed-dependent drive: its electrical step with the end-speed-independent part
    /// solved once per step (each Newton iteration then costs O(1) per drive).
    prepared: Vec<PreparedStep>,
    /// Per drive: the step factors of a time-invariant source, for the last step length.
    step_caches: Vec<Option<StepCache>>,
    base: Vec<f64>,
    compliance: Vec<f64>,
    torques: Vec<f64>,
    trial: Vec<f64>,
    speeds: Vec<f64>,
    current: Evaluated,
    next: Evaluated,
    jacobian: Vec<f64>,
    delta: Vec<f64>,
    pivots: Vec<usize>,
    /// Evaluations of the ports' torque functions so far (each one the electrical step of every
    /// speed-dependent machine at trial end speeds, and every smooth law's ring step): the
    /// cost of the monolithic coupling.
    pub(super) evaluations: usize,
}

impl CoupleWork {
    pub(super) fn new(nd: usize, ns: usize) -> Self {
        let np = nd + ns;
        CoupleWork {
            drive_torques: vec![0.0; nd],
            drive_states: vec![[0.0; 4]; nd],
            damper_torques: vec![0.0; ns],
            z: vec![0.0; ns],
            omega0: vec![0.0; nd],
            start_torques: vec![0.0; nd],
            fixed: vec![None; nd],
            prepared: vec![PreparedStep::default(); nd],
            step_caches: vec![None; nd],
            base: vec![0.0; np],
            compliance: vec![0.0; np * np],
            torques: vec![0.0; np],
            trial: vec![0.0; np],
            speeds: vec![0.0; np],
            current: Evaluated::new(nd, ns),
            next: Evaluated::new(nd, ns),
            jacobian: vec![0.0; np * np],
            delta: vec![0.0; np],
            pivots: vec![0; np],
            evaluations: 0,
        }
    }
}

impl Problem<'_> {
    /// Drive j's electrical step of length h from `x`, its end-speed-independent part solved:
    /// the nominal step through the drive's cache (its factors repeat), one-off sub-step
    /// lengths of event location directly (they would only evict it).
    fn prepare_drive_step(
        &self,
        j: usize,
        x: &State,
        omega0: f64,
        h: f64,
        cache: &mut Option<StepCache>,
    ) -> Option<PreparedStep> {
        let source = &self.drives[j].source;
        if h.to_bits() == self.nominal_h.to_bits() {
            source.prepare_step_cached(x.t, &x.e[j], omega0, h, cache)
        } else {
            source.prepare_step(x.t, &x.e[j], omega0, x.t + h)
        }
    }

    /// End-of-step drive and smooth-damper torques given the structural increment `dv_base`
    /// without them (the end speeds without them are `x.v + dv_base`: its ports' speeds are
    /// taken from both, linear, instead of forming the sum), the step factor's unit responses, the smooth dampers' start torques `m0`
    /// and the end coil currents `i1`, into `cw`'s outputs.
    ///
    /// Every unknown u_p is a torque at a "port" whose end speed is linear in all of them,
    /// `w = base + C u`: a drive's station speed, or a smooth damper's end slip (its own ring
    /// adds `h / (2 J)` per N m to C's diagonal). Each port's torque is a function of its
    /// speed, `u_p = F_p(w_p)` (electrical step, or damper law); Newton's method solves the
    /// system with `J = I - diag(F') C` (F' of a machine exact, from the derivative of its
    /// electrical step), with backtracking when a damper law takes part (tanh saturates: a
    /// full Newton step can overshoot).
    #[allow(clippy::too_many_arguments)]
    pub(super) fn couple(
        &self,
        x: &State,
        h: f64,
        dv_base: &[f64],
        factor: &StepFactor,
        m0: &[f64],
        i1: &[f64],
        cw: &mut CoupleWork,
    ) -> Option<()> {
        let nd = self.drives.len();
        let ns = self.smooth.len();
        if nd == 0 && ns == 0 {
            return Some(());
        }
        let extrapolated = self.coupling == Coupling::Extrapolated;
        // Drives whose end torque does not depend on the end speed (the field-oriented brake,
        // constant sources) or is extrapolated (the staggered scheme): one electrical step.
        for j in 0..nd {
            let source = &self.drives[j].source;
            cw.fixed[j] = if extrapolated || !source.speed_dependent() {
                let w = cw.omega0[j] + if extrapolated { h * x.trend[j] } else { 0.0 };
                let (e1, _) = self
                    .prepare_drive_step(j, x, cw.omega0[j], h, &mut cw.step_caches[j])?
                    .solve(w, false)?;
                let torque = source.torque_nm(&e1, w);
                if !torque.is_finite() {
                    return None;
                }
                Some((e1, torque))
            } else {
                cw.prepared[j] =
                    self.prepare_drive_step(j, x, cw.omega0[j], h, &mut cw.step_caches[j])?;
                None
            };
        }
        if cw.fixed.iter().all(Option::is_some) && ns == 0 {
            for (j, f) in cw.fixed.iter().enumerate() {
                let (e1, torque) = f.as_ref()?;
                cw.drive_states[j] = *e1;
                cw.drive_torques[j] = *torque;
            }
            return Some(());
        }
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
        for p in 0..np {
            // A drive's start speed is the step's (omega0), a smooth damper's its station's.
            let start = if p < nd {
                cw.omega0[p]
            } else {
                port_speed(p, &x.v)
            };
            let speed = start + port_speed(p, dv_base);
            cw.base[p] = if p < nd {
                speed
            } else {
                let k = self.smooth[p - nd];
                speed - x.w[k] + own(p) * m0[p - nd]
            };
        }
        // compliance[i][k]: end speed of port i per N m of end torque at port k.
        for i in 0..np {
            for k in 0..np {
                let c = 0.5 * h * port_speed(i, unit(k));
                cw.compliance[i * np + k] = if i == k && i >= nd { c + own(i) } else { c };
            }
        }
        let CoupleWork {
            drive_torques,
            drive_states,
            damper_torques,
            z,
            omega0: _,
            start_torques,
            fixed,
            prepared,
            step_caches: _,
            base,
            compliance,
            torques,
            trial,
            speeds,
            current,
            next,
            jacobian,
            delta,
            pivots,
            evaluations,
        } = cw;
        let (fixed, prepared, base, compliance) = (&*fixed, &*prepared, &*base, &*compliance);
        // Residuals u - F(w), slopes F'(w), drive states and z at torques u, into `out`.
        let evaluate = |torques: &[f64], speeds: &mut [f64], out: &mut Evaluated| -> Option<()> {
            for i in 0..np {
                speeds[i] = base[i]
                    + (0..np)
                        .map(|k| compliance[i * np + k] * torques[k])
                        .sum::<f64>();
            }
            for j in 0..nd {
                if let Some((e1, torque)) = &fixed[j] {
                    out.residual[j] = torques[j] - torque;
                    out.slope[j] = 0.0;
                    out.states[j] = *e1;
                    continue;
                }
                let source = &self.drives[j].source;
                let w = speeds[j];
                let (e1, de) = prepared[j].solve(w, true)?;
                let torque = source.torque_nm(&e1, w);
                if !torque.is_finite() {
                    return None;
                }
                out.residual[j] = torques[j] - torque;
                out.slope[j] = source.torque_slope(&e1, &de);
                out.states[j] = e1;
            }
            for (idx, &k) in self.smooth.iter().enumerate() {
                let (torque, dm, z1) = self.smooth_end(x, k, h, speeds[nd + idx], i1)?;
                out.residual[nd + idx] = torques[nd + idx] - torque;
                out.slope[nd + idx] = dm;
                out.z[idx] = z1;
            }
            Some(())
        };
        let norm = |r: &[f64]| r.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for j in 0..nd {
            torques[j] = match &fixed[j] {
                Some((_, tq)) => *tq,
                // Extrapolated along the last step's torque rate: Newton starts O(h^2) off.
                None => start_torques[j] + h * x.torque_trend[j],
            };
        }
        torques[nd..].copy_from_slice(m0);
        *evaluations += 1;
        evaluate(torques, speeds, current)?;
        for _ in 0..if ns == 0 { 30 } else { 100 } {
            let scale = 1.0 + torques.iter().fold(0.0f64, |m, t| m.max(t.abs()));
            let converged = current.residual.iter().all(|r| r.abs() <= 1e-11 * scale);
            if converged {
                drive_torques.copy_from_slice(&torques[..nd]);
                drive_states.copy_from_slice(&current.states);
                damper_torques.copy_from_slice(&torques[nd..]);
                z.copy_from_slice(&current.z);
                return Some(());
            }
            // J = I - diag(dF/dw) compliance; J delta = -residual.
            for i in 0..np {
                for k in 0..np {
                    jacobian[i * np + k] =
                        f64::from(u8::from(i == k)) - current.slope[i] * compliance[i * np + k];
                }
                delta[i] = -current.residual[i];
            }
            if !solve_in_place(jacobian, delta, pivots) {
                return None;
            }
            if ns == 0 {
                for (t, d) in torques.iter_mut().zip(delta.iter()) {
                    *t += d;
                }
                *evaluations += 1;
                evaluate(torques, speeds, current)?;
                continue;
            }
            // Backtracking: halve the step until the largest residual decreases.
            let before = norm(&current.residual);
            let mut lambda = 1.0;
            loop {
                for i in 0..np {
                    trial[i] = torques[i] + lambda * delta[i];
                }
                *evaluations += 1;
                evaluate(trial, speeds, next)?;
                if norm(&next.residual) < before || lambda < 1e-6 {
                    std::mem::swap(torques, trial);
                    std::mem::swap(current, next);
                    break;
                }
                lambda *= 0.5;
            }
        }
        None
    }
}
