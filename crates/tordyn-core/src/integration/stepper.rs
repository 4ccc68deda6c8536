//! The trapezoidal stepper with exact Bingham stick-slip events and energy accounting.

use std::sync::{Arc, Mutex};

use super::events::{locate, periodic};
use super::structure::{Factored, LinearStructure};
use super::types::*;
use crate::model::{Model, SensorKind};
use crate::motor::Drive;

#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum Ring {
    Stuck,
    Slipping(f64),
}

#[derive(Clone, Debug)]
pub(super) struct State {
    pub(super) t: f64,
    pub(super) q: Vec<f64>,
    pub(super) v: Vec<f64>,
    /// Ring speeds, rad/s.
    pub(super) w: Vec<f64>,
    pub(super) rings: Vec<Ring>,
    /// Electrical states per drive.
    pub(super) e: Vec<Vec<f64>>,
    /// Per drive: station acceleration over the last step, rad/s^2 (for extrapolation).
    pub(super) trend: Vec<f64>,
}

/// Step matrices are reused while the step length and the ring modes repeat.
type FactorKey = (u64, u64, Vec<bool>);

/// A factored step matrix and its responses to a unit torque at each drive's station.
pub(super) struct StepFactor<'a> {
    factor: Box<dyn Factored + 'a>,
    pub(super) unit_responses: Vec<Vec<f64>>,
}

pub(super) struct Problem<'a> {
    /// The fixed step whose factors are cached, s.
    nominal_h: f64,
    pub(super) s: &'a dyn LinearStructure,
    cache: Mutex<Vec<(FactorKey, Arc<StepFactor<'a>>)>>,
    pub(super) excitations: &'a [Excitation],
    pub(super) drives: &'a [Drive],
    pub(super) coupling: Coupling,
    pub(super) j: Vec<f64>,
    pub(super) mf: Vec<f64>,
    pub(super) d: Vec<f64>,
}

/// Result of one trapezoidal (sub-)step.
pub(super) struct Step {
    pub(super) next: State,
    work: f64,
    vbar: Vec<f64>,
    h: f64,
    damper: Vec<f64>,
}

impl<'a> Problem<'a> {
    /// Factor `M + a C + b K + sum alpha b b^T` with the drives' unit responses; cached by key
    /// when `cache` is set (the nominal step and the holding-torque matrix repeat).
    fn step_factor(
        &self,
        a: f64,
        b: f64,
        alphas: &[f64],
        stuck: Vec<bool>,
        cache: bool,
    ) -> Option<Arc<StepFactor<'a>>> {
        let key: FactorKey = (a.to_bits(), b.to_bits(), stuck);
        if cache {
            let found = self
                .cache
                .lock()
                .ok()?
                .iter()
                .find(|(k, _)| *k == key)
                .map(|(_, f)| f.clone());
            if found.is_some() {
                return found;
            }
        }
        let factor = self.s.factor(a, b, alphas)?;
        let unit_responses = self
            .drives
            .iter()
            .map(|d| {
                let mut e = vec![0.0; self.s.dofs()];
                self.s.add_torque(d.station, 1.0, &mut e);
                factor.solve(&e)
            })
            .collect::<Option<Vec<_>>>()?;
        let f = Arc::new(StepFactor {
            factor,
            unit_responses,
        });
        if cache {
            let mut c = self.cache.lock().ok()?;
            if c.len() >= 16 {
                c.remove(0);
            }
            c.push((key, f.clone()));
        }
        Some(f)
    }

    /// Station speed of drive j, rad/s.
    pub(super) fn drive_speed(&self, j: usize, v: &[f64]) -> f64 {
        self.s.at_station(self.drives[j].station, v)
    }

    /// External torques at `t`.
    fn excitation_forces(&self, t: f64) -> Vec<f64> {
        let mut f = vec![0.0; self.s.dofs()];
        for e in self.excitations {
            self.s.add_torque(e.station, e.torque.at(t), &mut f);
        }
        f
    }

    /// External and drive torques at a state.
    fn forces(&self, t: f64, v: &[f64], e: &[Vec<f64>]) -> Vec<f64> {
        let mut f = self.excitation_forces(t);
        for (j, d) in self.drives.iter().enumerate() {
            let torque = d.source.torque_nm(&e[j], self.drive_speed(j, v));
            self.s.add_torque(d.station, torque, &mut f);
        }
        f
    }

    pub(super) fn step(&self, x: &State, h: f64) -> Option<Step> {
        let s = self.s;
        let n = s.dofs();
        let f0 = self.forces(x.t, &x.v, &x.e);
        let mut f1 = self.excitation_forces(x.t + h);
        let mv = s.mul_mass(&x.v);
        let cv = s.mul_damping(&x.v);
        let kv = s.mul_stiffness(&x.v);
        let kq = s.mul_stiffness(&x.q);
        let mut rhs: Vec<f64> = (0..n)
            .map(|i| {
                mv[i] - 0.5 * h * cv[i] - h * kq[i] - 0.25 * h * h * kv[i]
                    + 0.5 * h * (f0[i] + f1[i])
            })
            .collect();
        let mut alphas = vec![0.0; self.j.len()];
        for (k, ring) in x.rings.iter().enumerate() {
            let (jr, d) = (self.j[k], self.d[k]);
            let bv0 = s.at_damper(k, &x.v);
            match *ring {
                Ring::Stuck => {
                    alphas[k] = jr;
                    s.add_at_damper(k, jr * bv0, &mut rhs);
                }
                Ring::Slipping(sign) => {
                    let g = jr + 0.5 * h * d;
                    alphas[k] = jr * 0.5 * h * d / g;
                    s.add_at_damper(
                        k,
                        -jr * (-h * d * x.w[k] + h * self.mf[k] * sign + 0.5 * h * d * bv0) / g,
                        &mut rhs,
                    );
                }
            }
        }
        let stuck: Vec<bool> = x.rings.iter().map(|r| *r == Ring::Stuck).collect();
        // Sub-steps that locate events have one-off lengths: factor those without caching.
        let cache = h.to_bits() == self.nominal_h.to_bits();
        let factor = self.step_factor(0.5 * h, 0.25 * h * h, &alphas, stuck, cache)?;
        let mut v1 = factor.factor.solve(&rhs)?;
        let (torques, e1) = self.couple(x, h, &v1, &factor.unit_responses)?;
        for (j, (d, torque)) in self.drives.iter().zip(&torques).enumerate() {
            for (v, g) in v1.iter_mut().zip(&factor.unit_responses[j]) {
                *v += 0.5 * h * torque * g;
            }
            s.add_torque(d.station, *torque, &mut f1);
        }
        let trend: Vec<f64> = (0..self.drives.len())
            .map(|j| (self.drive_speed(j, &v1) - self.drive_speed(j, &x.v)) / h)
            .collect();
        let q1: Vec<f64> = (0..n)
            .map(|i| x.q[i] + 0.5 * h * (x.v[i] + v1[i]))
            .collect();
        let mut w1 = x.w.clone();
        let mut damper = vec![0.0; self.j.len()];
        for (k, ring) in x.rings.iter().enumerate() {
            let (jr, d) = (self.j[k], self.d[k]);
            let bv0 = s.at_damper(k, &x.v);
            let bv1 = s.at_damper(k, &v1);
            w1[k] = match *ring {
                Ring::Stuck => bv1,
                Ring::Slipping(sign) => {
                    ((jr - 0.5 * h * d) * x.w[k]
                        + h * self.mf[k] * sign
                        + 0.5 * h * d * (bv0 + bv1))
                        / (jr + 0.5 * h * d)
                }
            };
            // Mean damper torque on the shaft and the energy it took out.
            let t_mean = -jr * (w1[k] - x.w[k]) / h;
            let slip_mean = 0.5 * (bv0 + bv1) - 0.5 * (x.w[k] + w1[k]);
            damper[k] = -h * t_mean * slip_mean;
        }
        let vbar: Vec<f64> = (0..n).map(|i| 0.5 * (x.v[i] + v1[i])).collect();
        let work = h * (0..n).map(|i| 0.5 * (f0[i] + f1[i]) * vbar[i]).sum::<f64>();
        if !(v1.iter().chain(&q1).chain(&w1).all(|z| z.is_finite())) {
            return None;
        }
        Some(Step {
            next: State {
                t: x.t + h,
                q: q1,
                v: v1,
                w: w1,
                rings: x.rings.clone(),
                e: e1,
                trend,
            },
            work,
            vbar,
            h,
            damper,
        })
    }

    /// Torque on the shaft needed to keep each stuck ring with its station, at the state.
    pub(super) fn holding_torques(&self, x: &State) -> Option<Vec<f64>> {
        let s = self.s;
        let n = s.dofs();
        let f = self.forces(x.t, &x.v, &x.e);
        let cv = s.mul_damping(&x.v);
        let kq = s.mul_stiffness(&x.q);
        let mut rhs: Vec<f64> = (0..n).map(|i| f[i] - cv[i] - kq[i]).collect();
        let mut alphas = vec![0.0; self.j.len()];
        for (k, ring) in x.rings.iter().enumerate() {
            match *ring {
                Ring::Stuck => alphas[k] = self.j[k],
                Ring::Slipping(sign) => {
                    let slip = s.at_damper(k, &x.v) - x.w[k];
                    s.add_at_damper(k, -self.mf[k] * sign - self.d[k] * slip, &mut rhs);
                }
            }
        }
        let stuck: Vec<bool> = x.rings.iter().map(|r| *r == Ring::Stuck).collect();
        let a = self
            .step_factor(0.0, 0.0, &alphas, stuck, true)?
            .factor
            .solve(&rhs)?;
        Some(
            x.rings
                .iter()
                .enumerate()
                .map(|(k, r)| {
                    if *r == Ring::Stuck {
                        -self.j[k] * s.at_damper(k, &a)
                    } else {
                        0.0
                    }
                })
                .collect(),
        )
    }

    /// Event function of ring k at a state: crosses zero where the ring changes mode.
    pub(super) fn event_value(&self, x: &State, k: usize, hold: &Option<Vec<f64>>) -> f64 {
        match x.rings[k] {
            Ring::Slipping(sign) => sign * (self.s.at_damper(k, &x.v) - x.w[k]),
            Ring::Stuck => self.mf[k] - hold.as_ref().map_or(0.0, |h| h[k].abs()),
        }
    }

    fn energy(&self, x: &State) -> f64 {
        let s = self.s;
        let mv = s.mul_mass(&x.v);
        let kq = s.mul_stiffness(&x.q);
        0.5 * mv.iter().zip(&x.v).map(|(a, b)| a * b).sum::<f64>()
            + 0.5 * kq.iter().zip(&x.q).map(|(a, b)| a * b).sum::<f64>()
            + 0.5 * self.j.iter().zip(&x.w).map(|(j, w)| j * w * w).sum::<f64>()
    }

    /// Mode of a ring whose slip has just reached zero, or which starts from rest relative to
    /// its station: stuck if the holding torque stays within M_F, else slipping the way the
    /// holding torque pushes.
    fn settle(&self, x: &mut State, k: usize) -> Option<Option<EventKind>> {
        x.w[k] = self.s.at_damper(k, &x.v);
        x.rings[k] = Ring::Stuck;
        let hold = self.holding_torques(x)?[k];
        if hold.abs() <= self.mf[k] {
            Some(Some(EventKind::Stick))
        } else {
            x.rings[k] = Ring::Slipping(-hold.signum());
            Some(None)
        }
    }
}

/// Simulate `structure` under `excitations` and `drives` (constant coil currents: M_F and d per
/// damper in `options`).
pub fn simulate(
    model: &Model,
    structure: &dyn LinearStructure,
    excitations: &[Excitation],
    drives: &[Drive],
    options: &SimOptions,
) -> Result<TimeHistory, SimError> {
    let nd = model.dampers.len();
    if options.friction_nm.len() != nd || options.viscous_nms_per_rad.len() != nd {
        return Err(SimError::Settings(format!(
            "{nd} dampers need {nd} friction and viscous values"
        )));
    }
    if !(options.dt_s > 0.0 && options.duration_s > 0.0 && options.record_every > 0) {
        return Err(SimError::Settings(
            "dt, duration and record interval must be positive".into(),
        ));
    }
    let p = Problem {
        s: structure,
        cache: Mutex::new(Vec::new()),
        nominal_h: options.dt_s,
        excitations,
        drives,
        coupling: options.coupling,
        j: model.dampers.iter().map(|d| d.ring_inertia_kg_m2).collect(),
        mf: options.friction_nm.clone(),
        d: options.viscous_nms_per_rad.clone(),
    };
    let n = structure.dofs();
    let mut x = State {
        t: 0.0,
        q: vec![0.0; n],
        v: vec![0.0; n],
        w: vec![0.0; nd],
        rings: vec![Ring::Slipping(1.0); nd],
        e: drives
            .iter()
            .map(|d| vec![0.0; d.source.state_len()])
            .collect(),
        trend: vec![0.0; drives.len()],
    };
    super::start::initial_state(&p, &mut x, options.start)?;
    for k in 0..nd {
        let slip = structure.at_damper(k, &x.v) - x.w[k];
        if slip != 0.0 {
            x.rings[k] = Ring::Slipping(slip.signum());
        } else if p.mf[k] > 0.0 {
            p.settle(&mut x, k).ok_or(SimError::Singular { t_s: 0.0 })?;
        }
    }
    let steps = (options.duration_s / options.dt_s).round() as usize;
    let e0 = p.energy(&x);
    let mut history = TimeHistory {
        time_s: Vec::new(),
        sensors: model
            .sensors
            .iter()
            .map(|s| (s.name.clone(), Vec::new()))
            .collect(),
        slip_rad_s: vec![Vec::new(); nd],
        damper_torque_nm: vec![Vec::new(); nd],
        events: Vec::new(),
        drives: drives
            .iter()
            .map(|d| DriveHistory {
                name: d.name.clone(),
                torque_nm: Vec::new(),
                speed_rad_s: Vec::new(),
                stator_current_a: Vec::new(),
            })
            .collect(),
        steady_state: None,
        energy: EnergyBalance {
            work_in_j: 0.0,
            structural_dissipation_j: Vec::new(),
            damper_dissipation_j: vec![0.0; nd],
            stored_change_j: 0.0,
            residual_j: 0.0,
            relative_residual: 0.0,
        },
        steps,
    };
    let mut dissipation_state = vec![0.0; structure.dissipation_state_len()];
    let record = |x: &State, history: &mut TimeHistory| -> Result<(), SimError> {
        history.time_s.push(x.t);
        for (k, sensor) in model.sensors.iter().enumerate() {
            history.sensors[k]
                .1
                .push(structure.sensor(&sensor.kind, &x.q, &x.v));
        }
        let hold = if x.rings.contains(&Ring::Stuck) {
            p.holding_torques(x)
                .ok_or(SimError::Singular { t_s: x.t })?
        } else {
            vec![0.0; nd]
        };
        for (k, &held) in hold.iter().enumerate() {
            let slip = structure.at_damper(k, &x.v) - x.w[k];
            history.slip_rad_s[k].push(slip);
            history.damper_torque_nm[k].push(match x.rings[k] {
                Ring::Stuck => held,
                Ring::Slipping(sign) => -p.mf[k] * sign - p.d[k] * slip,
            });
        }
        for (j, (d, h)) in drives.iter().zip(&mut history.drives).enumerate() {
            let speed = p.drive_speed(j, &x.v);
            h.torque_nm.push(d.source.torque_nm(&x.e[j], speed));
            h.speed_rad_s.push(speed);
            h.stator_current_a.push(d.source.stator_current_a(&x.e[j]));
        }
        Ok(())
    };
    record(&x, &mut history)?;
    let mut accumulate = |st: &Step, history: &mut TimeHistory| {
        history.energy.work_in_j += st.work;
        structure.accumulate_dissipation(&mut dissipation_state, &st.vbar, st.h);
        for (acc, e) in history
            .energy
            .damper_dissipation_j
            .iter_mut()
            .zip(&st.damper)
        {
            *acc += e;
        }
    };
    if let Some(st) = options.steady {
        if st.period_steps == 0 || st.period_steps % options.record_every != 0 {
            return Err(SimError::Settings(
                "the steady-state period must be a whole number of recording intervals".into(),
            ));
        }
    }
    // Angles of a rotating train grow without bound: periodicity is judged on torques and
    // speeds (on everything when no sensor is of those kinds).
    let mut watched: Vec<bool> = model
        .sensors
        .iter()
        .map(|s| !matches!(s.kind, SensorKind::Angle { .. }))
        .collect();
    if !watched.contains(&true) {
        watched.fill(true);
    }
    let mut calm = 0;
    for step_index in 1..=steps {
        let t_end = step_index as f64 * options.dt_s;
        let mut guard = 0;
        while x.t < t_end - 1e-12 * options.dt_s {
            // A whole step is exactly the nominal one (t_end - t rounds differently far from
            // t = 0, and would defeat the cached factors); after an event, the remainder.
            let h = if guard == 0 {
                options.dt_s
            } else {
                t_end - x.t
            };
            let trial = p.step(&x, h).ok_or(SimError::NonFinite { t_s: x.t })?;
            let hold_end = if trial.next.rings.contains(&Ring::Stuck) {
                p.holding_torques(&trial.next)
            } else {
                None
            };
            // Earliest ring whose event function changes sign in this step.
            let mut earliest: Option<(usize, f64)> = None;
            for k in 0..nd {
                if p.mf[k] <= 0.0 && matches!(x.rings[k], Ring::Slipping(_)) {
                    continue; // no friction: a viscous ring never sticks
                }
                if p.event_value(&trial.next, k, &hold_end) < 0.0 {
                    let theta = locate(&p, &x, h, k).ok_or(SimError::NonFinite { t_s: x.t })?;
                    if earliest.is_none_or(|(_, t)| theta < t) {
                        earliest = Some((k, theta));
                    }
                }
            }
            guard += 1;
            match earliest {
                Some((k, theta)) if guard < 64 => {
                    let sub = p
                        .step(&x, theta * h)
                        .ok_or(SimError::NonFinite { t_s: x.t })?;
                    accumulate(&sub, &mut history);
                    x = sub.next;
                    let kind = match x.rings[k] {
                        Ring::Slipping(_) => {
                            p.settle(&mut x, k).ok_or(SimError::Singular { t_s: x.t })?
                        }
                        Ring::Stuck => {
                            let hold = p
                                .holding_torques(&x)
                                .ok_or(SimError::Singular { t_s: x.t })?[k];
                            x.rings[k] = Ring::Slipping(-hold.signum());
                            Some(EventKind::BreakAway)
                        }
                    };
                    if let Some(kind) = kind {
                        history.events.push(Event {
                            time_s: x.t,
                            damper: k,
                            kind,
                        });
                    }
                }
                _ => {
                    accumulate(&trial, &mut history);
                    x = trial.next;
                }
            }
        }
        x.t = t_end;
        if step_index % options.record_every == 0 {
            record(&x, &mut history)?;
        }
        if let Some(st) = options.steady {
            if step_index % st.period_steps == 0 {
                let periods = step_index / st.period_steps;
                if periodic(
                    &history,
                    &watched,
                    st.period_steps / options.record_every,
                    st.tolerance,
                ) {
                    calm += 1;
                } else {
                    calm = 0;
                }
                history.steady_state = Some(SteadyOutcome {
                    reached: calm >= st.consecutive && periods >= st.min_periods,
                    periods,
                });
                if calm >= st.consecutive && periods >= st.min_periods {
                    history.steps = step_index;
                    break;
                }
            }
        }
    }
    let e1 = p.energy(&x);
    let structural: Vec<(String, f64)> = structure
        .dissipation_names()
        .into_iter()
        .zip(structure.dissipation_of(&dissipation_state))
        .collect();
    let dissipated: f64 = structural.iter().map(|s| s.1).sum::<f64>()
        + history.energy.damper_dissipation_j.iter().sum::<f64>();
    let e = &mut history.energy;
    e.structural_dissipation_j = structural;
    e.stored_change_j = e1 - e0;
    e.residual_j = e.stored_change_j - (e.work_in_j - dissipated);
    let scale = e
        .work_in_j
        .abs()
        .max(dissipated)
        .max(e.stored_change_j.abs())
        .max(f64::MIN_POSITIVE);
    e.relative_residual = e.residual_j.abs() / scale;
    // The trapezoidal rule's energy identity is exact, so the balance closes to rounding: a
    // run that misses it (a start at an undamped resonance, a diverging run whose energies
    // are rounding noise) is an error, not a result. Measured against the stored energies
    // too: a train turning steadily at its operating point stores 1e2 J and exchanges ~0, so
    // the rounding of the stored energy alone is no failure. NaN fails too.
    let against_stored = e.residual_j.abs() / scale.max(e0.abs()).max(e1.abs());
    if against_stored.is_nan() || against_stored > ENERGY_RESIDUAL_BOUND {
        return Err(SimError::EnergyBalance {
            relative_residual: against_stored,
            bound: ENERGY_RESIDUAL_BOUND,
        });
    }
    Ok(history)
}

/// Largest accepted relative energy-balance residual of a run (see [`EnergyBalance`]).
/// Monolithic runs close to ~1e-12, runs with stick-slip events or the extrapolated motor
/// coupling to ~1e-6; 1e-3 flags a broken run without refusing a sound one.
pub const ENERGY_RESIDUAL_BOUND: f64 = 1e-3;
