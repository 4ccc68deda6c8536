//! The trapezoidal stepper with exact Bingham stick-slip events and energy accounting; the
//! smooth laws (tanh, Bouc-Wen) and the coil lag: [`super::laws`].

use std::sync::{Arc, Mutex};

use super::events::{advance, periodic};
use super::laws::Coils;
use super::structure::{Factored, LinearStructure};
use super::types::*;
use crate::damper::TorqueLaw;
use crate::model::{Model, SensorKind};
use crate::motor::Drive;

#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum Ring {
    Stuck,
    Slipping(f64),
    /// Under a smooth law (tanh, Bouc-Wen): no stick phase, the ring equation is an ODE.
    Smooth,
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
    /// Bouc-Wen hysteretic state z per damper, rad (0 under the other laws; empty when no
    /// damper has a smooth law).
    pub(super) z: Vec<f64>,
    /// Actual coil current per damper, A (empty without a coil program).
    pub(super) i: Vec<f64>,
}

/// Step matrices are reused while the step length and the ring terms (alpha bits) repeat.
type FactorKey = (u64, u64, Vec<u64>);

/// A factored step matrix and its responses to a unit torque at each drive's station and at
/// each smooth-law damper's station.
pub(super) struct StepFactor<'a> {
    factor: Box<dyn Factored + 'a>,
    pub(super) unit_responses: Vec<Vec<f64>>,
    pub(super) damper_responses: Vec<Vec<f64>>,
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
    /// M_F and d per damper: held, or at t = 0 under a coil program (see [`Self::mf_d`]).
    pub(super) mf: Vec<f64>,
    pub(super) d: Vec<f64>,
    pub(super) law: Vec<TorqueLaw>,
    /// Indices of the dampers under a smooth law.
    pub(super) smooth: Vec<usize>,
    /// The coil program while any current is still changing (None: M_F and d held).
    pub(super) coil: Option<Coils<'a>>,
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
        cache: bool,
    ) -> Option<Arc<StepFactor<'a>>> {
        let key: FactorKey = (
            a.to_bits(),
            b.to_bits(),
            alphas.iter().map(|al| al.to_bits()).collect(),
        );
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
        let damper_responses = self
            .smooth
            .iter()
            .map(|&k| {
                let mut e = vec![0.0; self.s.dofs()];
                self.s.add_at_damper(k, 1.0, &mut e);
                factor.solve(&e)
            })
            .collect::<Option<Vec<_>>>()?;
        let f = Arc::new(StepFactor {
            factor,
            unit_responses,
            damper_responses,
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
        let i1 = self.coil_step(x, h);
        // Smooth-law torques at the start; their end torques are solved with the drives'.
        let m0: Vec<f64> = self
            .smooth
            .iter()
            .map(|&k| self.smooth_torque(x, k))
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
                Ring::Slipping(sign) if self.coil.is_none() => {
                    let g = jr + 0.5 * h * d;
                    alphas[k] = jr * 0.5 * h * d / g;
                    s.add_at_damper(
                        k,
                        -jr * (-h * d * x.w[k] + h * self.mf[k] * sign + 0.5 * h * d * bv0) / g,
                        &mut rhs,
                    );
                }
                Ring::Slipping(sign) => {
                    // Trapezoidal ring equation with M_F and d at both ends of the step.
                    let ((mf0, d0), (mf1, d1)) = (self.mf_d(&x.i, k), self.mf_d(&i1, k));
                    let g = jr + 0.5 * h * d1;
                    alphas[k] = jr * 0.5 * h * d1 / g;
                    let known = -0.5 * h * (d0 + d1) * x.w[k]
                        + 0.5 * h * (mf0 + mf1) * sign
                        + 0.5 * h * d0 * bv0;
                    s.add_at_damper(k, -jr * known / g, &mut rhs);
                }
                Ring::Smooth => {}
            }
        }
        for (&k, m) in self.smooth.iter().zip(&m0) {
            s.add_at_damper(k, 0.5 * h * m, &mut rhs);
        }
        // Sub-steps that locate events have one-off lengths: factor those without caching.
        let cache = h.to_bits() == self.nominal_h.to_bits();
        let factor = self.step_factor(0.5 * h, 0.25 * h * h, &alphas, cache)?;
        let mut v1 = factor.factor.solve(&rhs)?;
        let coupled = self.couple(x, h, &v1, &factor, &m0, &i1)?;
        let (torques, e1) = (coupled.drive_torques, coupled.drive_states);
        for (j, (d, torque)) in self.drives.iter().zip(&torques).enumerate() {
            for (v, g) in v1.iter_mut().zip(&factor.unit_responses[j]) {
                *v += 0.5 * h * torque * g;
            }
            s.add_torque(d.station, *torque, &mut f1);
        }
        for (m, g) in coupled.damper_torques.iter().zip(&factor.damper_responses) {
            for (v, g) in v1.iter_mut().zip(g) {
                *v += 0.5 * h * m * g;
            }
        }
        let mut z1 = x.z.clone();
        for (idx, &k) in self.smooth.iter().enumerate() {
            z1[k] = coupled.z[idx];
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
                Ring::Slipping(sign) if self.coil.is_none() => {
                    ((jr - 0.5 * h * d) * x.w[k]
                        + h * self.mf[k] * sign
                        + 0.5 * h * d * (bv0 + bv1))
                        / (jr + 0.5 * h * d)
                }
                Ring::Slipping(sign) => {
                    let ((mf0, d0), (mf1, d1)) = (self.mf_d(&x.i, k), self.mf_d(&i1, k));
                    ((jr - 0.5 * h * d0) * x.w[k]
                        + 0.5 * h * (mf0 + mf1) * sign
                        + 0.5 * h * (d0 * bv0 + d1 * bv1))
                        / (jr + 0.5 * h * d1)
                }
                Ring::Smooth => {
                    // J (w1 - w0) = -h/2 (M_D0 + M_D1): the trapezoidal ring equation.
                    let idx = self.smooth.iter().position(|&s| s == k)?;
                    x.w[k] - 0.5 * h / jr * (m0[idx] + coupled.damper_torques[idx])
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
                z: z1,
                i: i1,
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
                Ring::Slipping(_) | Ring::Smooth => {
                    s.add_at_damper(k, self.damper_torque(x, k, 0.0), &mut rhs);
                }
            }
        }
        let a = self
            .step_factor(0.0, 0.0, &alphas, true)?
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

    fn energy(&self, x: &State) -> f64 {
        let s = self.s;
        let mv = s.mul_mass(&x.v);
        let kq = s.mul_stiffness(&x.q);
        0.5 * mv.iter().zip(&x.v).map(|(a, b)| a * b).sum::<f64>()
            + 0.5 * kq.iter().zip(&x.q).map(|(a, b)| a * b).sum::<f64>()
            + 0.5 * self.j.iter().zip(&x.w).map(|(j, w)| j * w * w).sum::<f64>()
    }
}

/// Simulate `structure` under `excitations` and `drives` with constant coil currents: M_F and d
/// per damper in `options`, each damper under its model law (Bingham, tanh or Bouc-Wen).
pub fn simulate(
    model: &Model,
    structure: &dyn LinearStructure,
    excitations: &[Excitation],
    drives: &[Drive],
    options: &SimOptions,
) -> Result<TimeHistory, SimError> {
    run(model, structure, excitations, drives, options, None)
}

/// [`simulate`] with coil currents that follow a command through each damper's coil lag, M_F
/// and d following the actual current through the characteristic; `options.friction_nm` and
/// `options.viscous_nms_per_rad` must then be empty (they come from the current).
pub fn simulate_with_coils(
    model: &Model,
    structure: &dyn LinearStructure,
    excitations: &[Excitation],
    drives: &[Drive],
    options: &SimOptions,
    coils: &CoilCurrents,
) -> Result<TimeHistory, SimError> {
    run(model, structure, excitations, drives, options, Some(coils))
}

fn run(
    model: &Model,
    structure: &dyn LinearStructure,
    excitations: &[Excitation],
    drives: &[Drive],
    options: &SimOptions,
    coils: Option<&CoilCurrents>,
) -> Result<TimeHistory, SimError> {
    let nd = model.dampers.len();
    if !(options.dt_s > 0.0 && options.duration_s > 0.0 && options.record_every > 0) {
        return Err(SimError::Settings(
            "dt, duration and record interval must be positive".into(),
        ));
    }
    let setup = super::laws::damper_setup(model, options, coils)?;
    let law: Vec<TorqueLaw> = model.dampers.iter().map(|d| d.law).collect();
    let j: Vec<f64> = model.dampers.iter().map(|d| d.ring_inertia_kg_m2).collect();
    // Substeps per step that keep a regularized law's stick band resolved (1 otherwise).
    let sub = super::laws::substeps(&law, &j, &setup, options.dt_s);
    super::laws::check_substeps(sub, options)?;
    let h_nominal = options.dt_s / sub as f64;
    let p = Problem {
        s: structure,
        cache: Mutex::new(Vec::new()),
        nominal_h: h_nominal,
        excitations,
        drives,
        coupling: options.coupling,
        j,
        mf: setup.mf,
        d: setup.d,
        smooth: (0..nd).filter(|&k| law[k].is_smooth()).collect(),
        law,
        coil: setup.coils,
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
        // Only smooth-law rings read z: without them it stays empty (no copy per step).
        z: if p.smooth.is_empty() {
            Vec::new()
        } else {
            vec![0.0; nd]
        },
        i: setup.initial_a,
    };
    super::start::initial_state(&p, &mut x, options.start)?;
    for k in 0..nd {
        let slip = structure.at_damper(k, &x.v) - x.w[k];
        if p.law[k].is_smooth() {
            x.rings[k] = Ring::Smooth;
        } else if slip != 0.0 {
            x.rings[k] = Ring::Slipping(slip.signum());
        } else if p.mf_d(&x.i, k).0 > 0.0 {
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
        coil_current_a: vec![Vec::new(); if p.coil.is_some() { nd } else { 0 }],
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
            history.damper_torque_nm[k].push(p.damper_torque(x, k, held));
        }
        for (rec, i) in history.coil_current_a.iter_mut().zip(&x.i) {
            rec.push(*i);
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
    let mut accumulate = |st: &Step, energy: &mut EnergyBalance| {
        energy.work_in_j += st.work;
        structure.accumulate_dissipation(&mut dissipation_state, &st.vbar, st.h);
        for (acc, e) in energy.damper_dissipation_j.iter_mut().zip(&st.damper) {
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
        for part in 1..=sub {
            // The last part ends exactly where the whole step does (no drift of t).
            let t_end = if part == sub {
                step_index as f64 * options.dt_s
            } else {
                ((step_index - 1) as f64 + part as f64 / sub as f64) * options.dt_s
            };
            advance(
                &p,
                &mut x,
                t_end,
                h_nominal,
                &mut history.events,
                &mut |st| accumulate(st, &mut history.energy),
            )?;
            x.t = t_end;
        }
        x.t = step_index as f64 * options.dt_s;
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
