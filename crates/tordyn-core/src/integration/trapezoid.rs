//! One trapezoidal (sub-)step of the train with its rings, drives and smooth-law dampers, and
//! the holding torques of stuck rings. Every buffer a step needs lives in [`Work`] and the
//! result in a preallocated [`Step`]: the steady stepping loop allocates nothing (issue 12;
//! `tests/no_alloc_step.rs` proves it with a counting allocator).

use std::sync::Arc;

use super::coupling::CoupleWork;
use super::stepper::{Problem, Ring, State, StepFactor};
use super::structure::nan_unless_finite;

/// Result of one trapezoidal (sub-)step.
pub(super) struct Step {
    pub(super) next: State,
    pub(super) work: f64,
    pub(super) vbar: Vec<f64>,
    pub(super) h: f64,
    pub(super) damper: Vec<f64>,
}

impl Step {
    /// Storage for the steps from states shaped like `x`.
    pub(super) fn like(x: &State) -> Self {
        Step {
            next: x.clone(),
            work: 0.0,
            vbar: vec![0.0; x.v.len()],
            h: 0.0,
            damper: vec![0.0; x.w.len()],
        }
    }
}

/// Scratch storage of [`Problem::step`] and [`Problem::holding_torques`].
pub(super) struct Work<'a> {
    f0: Vec<f64>,
    f1: Vec<f64>,
    /// The holding torques' solution (station accelerations of the train with stuck rings).
    accel: Vec<f64>,
    rhs: Vec<f64>,
    unit: Vec<f64>,
    m0: Vec<f64>,
    alphas: Vec<f64>,
    /// Per ring: its station's speed at the start of the step, `b_k^T v0`.
    bv0: Vec<f64>,
    pub(super) couple: CoupleWork,
    /// The factor of the one-off sub-step lengths of event location, refactored in place.
    scratch: Option<StepFactor<'a>>,
    /// Holding torques of the last [`Problem::holding_torques`], N m (0 for free rings).
    pub(super) hold: Vec<f64>,
    /// The holding torques at the end of a whole step while its events are located.
    pub(super) hold_end: Vec<f64>,
    /// Whether `hold` belongs to the state the last [`super::events::advance`] ended at.
    pub(super) hold_valid: bool,
    /// Trial sub-steps [`super::events::locate`] has taken in the run so far.
    pub(super) trial_substeps: usize,
}

impl<'a> Work<'a> {
    pub(super) fn new(p: &Problem<'a>) -> Self {
        let (n, nd) = (p.s.dofs(), p.j.len());
        let z = || vec![0.0; n];
        Work {
            f0: z(),
            f1: z(),
            accel: z(),
            rhs: z(),
            unit: z(),
            m0: vec![0.0; p.smooth.len()],
            alphas: vec![0.0; nd],
            bv0: vec![0.0; nd],
            couple: CoupleWork::new(p.drives.len(), p.smooth.len()),
            scratch: None,
            hold: vec![0.0; nd],
            hold_end: vec![0.0; nd],
            hold_valid: false,
            trial_substeps: 0,
        }
    }
}

/// The factor a step uses: shared from the cache, or the work's scratch factor.
enum Using<'a> {
    Cached(Arc<StepFactor<'a>>),
    Scratch,
}

impl<'a> Problem<'a> {
    /// The step matrix `M + a C + b K + sum alpha b b^T` with its unit responses: from the
    /// cache for the nominal step (the key repeats), else refactored into the scratch factor.
    fn factor_for(
        &self,
        a: f64,
        b: f64,
        alphas: &[f64],
        cache: bool,
        scratch: &mut Option<StepFactor<'a>>,
        unit: &mut [f64],
    ) -> Option<Using<'a>> {
        if cache {
            return self.step_factor(a, b, alphas).map(Using::Cached);
        }
        match scratch {
            Some(f) => {
                if !f.factor.refactor(a, b, alphas) {
                    return None;
                }
                self.unit_responses(f, unit).then_some(Using::Scratch)
            }
            None => {
                *scratch = Some(self.new_step_factor(a, b, alphas)?);
                Some(Using::Scratch)
            }
        }
    }

    /// Recompute the responses to unit torques at the drives and smooth dampers of `f`.
    pub(super) fn unit_responses(&self, f: &mut StepFactor, unit: &mut [f64]) -> bool {
        let s = self.s;
        let ports = self.drives.len() + self.smooth.len();
        for p in 0..ports {
            unit.fill(0.0);
            let out = if p < self.drives.len() {
                s.add_torque(self.drives[p].station, 1.0, unit);
                &mut f.unit_responses[p]
            } else {
                s.add_at_damper(self.smooth[p - self.drives.len()], 1.0, unit);
                &mut f.damper_responses[p - self.drives.len()]
            };
            if !f.factor.solve_into(unit, out) {
                return false;
            }
        }
        true
    }

    /// Step `x` by `h` into `out`; None on a singular matrix or a non-finite result.
    ///
    /// Solved in the increment `dv = v1 - v0`: with the step matrix `S = M + h/2 C + h^2/4 K`
    /// (plus the rings' terms), `S dv = h (f_mean - C v0 - K (q0 + h/2 v0))`, which is the
    /// trapezoidal rule's `S v1 = (M - h/2 C - h^2/4 K) v0 - h K q0 + h f_mean` minus `S v0`:
    /// one fused product instead of four, and a train turning at speed gets its small
    /// increment directly instead of as the difference of two large speeds.
    pub(super) fn step(&self, x: &State, h: f64, ws: &mut Work<'a>, out: &mut Step) -> Option<()> {
        let s = self.s;
        let Work {
            f0,
            f1,
            rhs,
            unit,
            m0,
            alphas,
            bv0,
            couple,
            scratch,
            ..
        } = ws;
        let next = &mut out.next;
        for (j, d) in self.drives.iter().enumerate() {
            let omega0 = self.drive_speed(j, &x.v);
            couple.omega0[j] = omega0;
            couple.start_torques[j] = d.source.torque_nm(&x.e[j], omega0);
        }
        self.excitation_forces_into(x.t, f0);
        for (d, &torque) in self.drives.iter().zip(&couple.start_torques) {
            s.add_torque(d.station, torque, f0);
        }
        self.excitation_forces_into(x.t + h, f1);
        s.mul_restoring_into(&x.v, &x.q, 0.5 * h, rhs, unit);
        for ((r, a), b) in rhs.iter_mut().zip(f0.iter()).zip(f1.iter()) {
            *r = h * (0.5 * (a + b) - *r);
        }
        self.coil_step_into(x, h, next);
        let i1 = &next.i;
        // Smooth-law torques at the start; their end torques are solved with the drives'.
        for (m, &k) in m0.iter_mut().zip(&self.smooth) {
            *m = self.smooth_torque(x, k);
        }
        // A ring adds alpha_k b_k b_k^T to S; its right-hand side in increments is its part of
        // the trapezoidal ring equation minus alpha_k b_k b_k^T v0 (nothing for a stuck ring).
        alphas.fill(0.0);
        for (k, ring) in x.rings.iter().enumerate() {
            let jr = self.j[k];
            let b0 = s.at_damper(k, &x.v);
            bv0[k] = b0;
            let slip0 = b0 - x.w[k];
            match *ring {
                Ring::Stuck => alphas[k] = jr,
                Ring::Slipping(sign) if self.current_held(x, i1, k) => {
                    let (mf, d) = self.mf_d(&x.i, k);
                    let g = jr + 0.5 * h * d;
                    alphas[k] = jr * 0.5 * h * d / g;
                    s.add_at_damper(k, -jr * h * (mf * sign + d * slip0) / g, rhs);
                }
                Ring::Slipping(sign) => {
                    // Trapezoidal ring equation with M_F and d at both ends of the step.
                    let ((mf0, d0), (mf1, d1)) = (self.mf_d(&x.i, k), self.mf_d(i1, k));
                    let g = jr + 0.5 * h * d1;
                    alphas[k] = jr * 0.5 * h * d1 / g;
                    let known = 0.5 * (mf0 + mf1) * sign + 0.5 * (d0 + d1) * slip0;
                    s.add_at_damper(k, -jr * h * known / g, rhs);
                }
                Ring::Smooth => {}
            }
        }
        for (&k, m) in self.smooth.iter().zip(m0.iter()) {
            s.add_at_damper(k, 0.5 * h * m, rhs);
        }
        // Sub-steps that locate events have one-off lengths: those use the scratch factor.
        let cache = h.to_bits() == self.nominal_h.to_bits();
        let using = self.factor_for(0.5 * h, 0.25 * h * h, alphas, cache, scratch, unit)?;
        let factor: &StepFactor = match &using {
            Using::Cached(f) => f,
            Using::Scratch => scratch.as_ref()?,
        };
        // next.v holds the increment dv until the last pass.
        let dv = &mut next.v;
        if !factor.factor.solve_into(rhs, dv) {
            return None;
        }
        self.couple(x, h, dv, factor, m0, i1, couple)?;
        for (j, d) in self.drives.iter().enumerate() {
            let torque = couple.drive_torques[j];
            for (v, g) in dv.iter_mut().zip(&factor.unit_responses[j]) {
                *v += 0.5 * h * torque * g;
            }
            s.add_torque(d.station, torque, f1);
        }
        for (m, g) in couple.damper_torques.iter().zip(&factor.damper_responses) {
            for (v, g) in dv.iter_mut().zip(g) {
                *v += 0.5 * h * m * g;
            }
        }
        next.e.copy_from_slice(&couple.drive_states);
        next.z.copy_from_slice(&x.z);
        for (idx, &k) in self.smooth.iter().enumerate() {
            next.z[k] = couple.z[idx];
        }
        for j in 0..self.drives.len() {
            next.trend[j] = self.drive_speed(j, dv) / h;
            next.torque_trend[j] = (couple.drive_torques[j] - couple.start_torques[j]) / h;
        }
        // End speeds, mean speeds and end angles (a pass without reductions: it vectorizes),
        // then the loads' work with the finiteness check in four independent sums.
        for (((v1, q1), vbar), (v0, q0)) in next
            .v
            .iter_mut()
            .zip(next.q.iter_mut())
            .zip(out.vbar.iter_mut())
            .zip(x.v.iter().zip(&x.q))
        {
            let v = v0 + *v1;
            *v1 = v;
            *vbar = 0.5 * (v0 + v);
            *q1 = q0 + h * *vbar;
        }
        let (work, mut probe) = load_work(f0, f1, &out.vbar, &next.q);
        out.work = h * work;
        for (k, ring) in x.rings.iter().enumerate() {
            let jr = self.j[k];
            let (b0, b1) = (bv0[k], s.at_damper(k, &next.v));
            next.w[k] = match *ring {
                Ring::Stuck => b1,
                Ring::Slipping(sign) if self.current_held(x, &next.i, k) => {
                    let (mf, d) = self.mf_d(&x.i, k);
                    ((jr - 0.5 * h * d) * x.w[k] + h * mf * sign + 0.5 * h * d * (b0 + b1))
                        / (jr + 0.5 * h * d)
                }
                Ring::Slipping(sign) => {
                    let ((mf0, d0), (mf1, d1)) = (self.mf_d(&x.i, k), self.mf_d(&next.i, k));
                    ((jr - 0.5 * h * d0) * x.w[k]
                        + 0.5 * h * (mf0 + mf1) * sign
                        + 0.5 * h * (d0 * b0 + d1 * b1))
                        / (jr + 0.5 * h * d1)
                }
                Ring::Smooth => {
                    // J (w1 - w0) = -h/2 (M_D0 + M_D1): the trapezoidal ring equation.
                    let idx = self.smooth.iter().position(|&s| s == k)?;
                    x.w[k] - 0.5 * h / jr * (m0[idx] + couple.damper_torques[idx])
                }
            };
            // Mean damper torque on the shaft and the energy it took out.
            let t_mean = -jr * (next.w[k] - x.w[k]) / h;
            let slip_mean = 0.5 * (b0 + b1) - 0.5 * (x.w[k] + next.w[k]);
            out.damper[k] = -h * t_mean * slip_mean;
            probe += nan_unless_finite(next.w[k]);
        }
        if probe != 0.0 {
            return None;
        }
        next.t = x.t + h;
        next.rings.copy_from_slice(&x.rings);
        out.h = h;
        Some(())
    }

    /// Torque on the shaft needed to keep each stuck ring with its station, at the state, into
    /// `ws.hold` (0 for the other rings).
    pub(super) fn holding_torques(&self, x: &State, ws: &mut Work<'a>) -> Option<()> {
        let s = self.s;
        let Work {
            f0: f,
            unit,
            rhs,
            alphas,
            hold,
            accel: a,
            ..
        } = ws;
        self.forces_into(x.t, &x.v, &x.e, f);
        s.mul_restoring_into(&x.v, &x.q, 0.0, rhs, unit);
        for (r, f) in rhs.iter_mut().zip(f.iter()) {
            *r = f - *r;
        }
        alphas.fill(0.0);
        for (k, ring) in x.rings.iter().enumerate() {
            match *ring {
                Ring::Stuck => alphas[k] = self.j[k],
                Ring::Slipping(_) | Ring::Smooth => {
                    s.add_at_damper(k, self.damper_torque(x, k, 0.0), rhs);
                }
            }
        }
        let factor = self.step_factor(0.0, 0.0, alphas)?;
        if !factor.factor.solve_into(rhs, a) {
            return None;
        }
        for (k, r) in x.rings.iter().enumerate() {
            hold[k] = if *r == Ring::Stuck {
                -self.j[k] * s.at_damper(k, a)
            } else {
                0.0
            };
        }
        Some(())
    }
}

/// `sum_i (f0_i + f1_i) / 2 vbar_i` and a probe that is NaN iff an entry of `vbar` or `q` is not
/// finite ([`nan_unless_finite`]), summed in four lanes (independent
/// chains the compiler can keep in vector registers; one running sum would be a serial chain
/// of additions).
fn load_work(f0: &[f64], f1: &[f64], vbar: &[f64], q: &[f64]) -> (f64, f64) {
    let (mut work, mut probe) = ([0.0f64; 4], [0.0f64; 4]);
    let n = vbar.len();
    let split = n - n % 4;
    let chunks = f0[..split]
        .chunks_exact(4)
        .zip(f1[..split].chunks_exact(4))
        .zip(vbar[..split].chunks_exact(4))
        .zip(q[..split].chunks_exact(4));
    for (((a, b), v), q) in chunks {
        for l in 0..4 {
            work[l] += 0.5 * (a[l] + b[l]) * v[l];
            probe[l] += nan_unless_finite(v[l]) + nan_unless_finite(q[l]);
        }
    }
    let mut tail_work = 0.0;
    for i in split..n {
        tail_work += 0.5 * (f0[i] + f1[i]) * vbar[i];
        probe[0] += nan_unless_finite(vbar[i]) + nan_unless_finite(q[i]);
    }
    (
        (work[0] + work[1]) + (work[2] + work[3]) + tail_work,
        (probe[0] + probe[1]) + (probe[2] + probe[3]),
    )
}
