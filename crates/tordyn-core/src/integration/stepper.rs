//! The trapezoidal stepper with exact Bingham stick-slip events and energy accounting; the
//! smooth laws (tanh, Bouc-Wen) and the coil lag: [`super::laws`].

use std::sync::{Arc, Mutex};

use super::events::advance;
use super::laws::Coils;
use super::settling::Settling;
use super::structure::{Factored, LinearStructure};
use super::trapezoid::{Step, Work};
use super::types::*;
use crate::damper::TorqueLaw;
use crate::model::{Model, SensorKind};
use crate::motor::drive::States;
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
    /// Electrical states per drive (fixed size, unused entries 0).
    pub(super) e: Vec<States>,
    /// Per drive: station acceleration over the last step, rad/s^2 (for extrapolation).
    pub(super) trend: Vec<f64>,
    /// Per drive: rate of its torque over the last step, N m/s (the Newton iteration's first
    /// guess of the next end torque).
    pub(super) torque_trend: Vec<f64>,
    /// Bouc-Wen hysteretic state z per damper, rad (0 under the other laws; empty when no
    /// damper has a smooth law).
    pub(super) z: Vec<f64>,
    /// Actual coil current per damper, A (empty without a coil program).
    pub(super) i: Vec<f64>,
    /// Per damper: the amplifier's command, held over a step, A (empty without a coil
    /// program; a sampled-data loop changes it between steps).
    pub(super) command_a: Vec<f64>,
    /// Per damper: the amplifier's slew limit, A/s (infinite: none; empty without a coil
    /// program).
    pub(super) slew_a_per_s: Vec<f64>,
}

/// A sampled-data loop's access to a run ([`super::controlled`]).
pub(super) trait LoopHook {
    /// Called at t = 0 (`step_index` 0, after the initial state) and after every whole step,
    /// before the state is recorded: may change the amplifier commands and slew limits of `x`
    /// for the steps that follow, and the coil currents of coils without lag (nothing else);
    /// returns whether it changed a current. `dissipated_j`: the energy each damper took out
    /// of the shaft and its ring over the step just ended, J (0 at t = 0).
    fn after_step(
        &mut self,
        p: &Problem,
        x: &mut State,
        step_index: usize,
        dissipated_j: &[f64],
    ) -> Result<bool, SimError>;
}

/// Step matrices are reused while the step length and the ring terms (alpha bits) repeat.
struct FactorKey {
    a: u64,
    b: u64,
    alphas: Vec<u64>,
}

impl FactorKey {
    /// Whether this is the key of (a, b, alphas): compared bit for bit, without allocating.
    fn is(&self, a: f64, b: f64, alphas: &[f64]) -> bool {
        self.a == a.to_bits()
            && self.b == b.to_bits()
            && self.alphas.len() == alphas.len()
            && self
                .alphas
                .iter()
                .zip(alphas)
                .all(|(k, al)| *k == al.to_bits())
    }
}

/// A factored step matrix and its responses to a unit torque at each drive's station and at
/// each smooth-law damper's station.
pub(super) struct StepFactor<'a> {
    pub(super) factor: Box<dyn Factored + 'a>,
    pub(super) unit_responses: Vec<Vec<f64>>,
    pub(super) damper_responses: Vec<Vec<f64>>,
}

pub(super) struct Problem<'a> {
    /// The fixed step whose factors are cached, s.
    pub(super) nominal_h: f64,
    pub(super) s: &'a dyn LinearStructure,
    /// One factor per ring pattern met (stuck/slipping sets are few); the last used first.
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

/// Most step factors kept (ring patterns and the holding-torque matrices of a run).
const CACHED_FACTORS: usize = 16;

impl<'a> Problem<'a> {
    /// The cached factor of `M + a C + b K + sum alpha b b^T` with the drives' unit responses
    /// (the nominal step and the holding-torque matrix repeat): found without allocating,
    /// factored on a miss.
    pub(super) fn step_factor(
        &self,
        a: f64,
        b: f64,
        alphas: &[f64],
    ) -> Option<Arc<StepFactor<'a>>> {
        {
            let mut c = self.cache.lock().ok()?;
            if let Some(i) = c.iter().position(|(k, _)| k.is(a, b, alphas)) {
                // Keep the most recent first: the next lookup usually hits at once.
                if i > 0 {
                    c.swap(0, i);
                }
                return Some(c[0].1.clone());
            }
        }
        let f = Arc::new(self.new_step_factor(a, b, alphas)?);
        let mut c = self.cache.lock().ok()?;
        if c.len() >= CACHED_FACTORS {
            c.pop();
        }
        let key = FactorKey {
            a: a.to_bits(),
            b: b.to_bits(),
            alphas: alphas.iter().map(|al| al.to_bits()).collect(),
        };
        c.insert(0, (key, f.clone()));
        Some(f)
    }

    /// A new factor with its unit responses (allocates: cache misses and the first event).
    pub(super) fn new_step_factor(&self, a: f64, b: f64, alphas: &[f64]) -> Option<StepFactor<'a>> {
        let n = self.s.dofs();
        let mut f = StepFactor {
            factor: self.s.factor(a, b, alphas)?,
            unit_responses: vec![vec![0.0; n]; self.drives.len()],
            damper_responses: vec![vec![0.0; n]; self.smooth.len()],
        };
        let mut unit = vec![0.0; n];
        self.unit_responses(&mut f, &mut unit).then_some(f)
    }

    /// Station speed of drive j, rad/s.
    pub(super) fn drive_speed(&self, j: usize, v: &[f64]) -> f64 {
        self.s.at_station(self.drives[j].station, v)
    }

    /// External torques at `t` into `f`.
    pub(super) fn excitation_forces_into(&self, t: f64, f: &mut [f64]) {
        f.fill(0.0);
        for e in self.excitations {
            self.s.add_torque(e.station, e.torque.at(t), f);
        }
    }

    /// External and drive torques at a state into `f`.
    pub(super) fn forces_into(&self, t: f64, v: &[f64], e: &[States], f: &mut [f64]) {
        self.excitation_forces_into(t, f);
        for (j, d) in self.drives.iter().enumerate() {
            let torque = d.source.torque_nm(&e[j], self.drive_speed(j, v));
            self.s.add_torque(d.station, torque, f);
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
    let setup = super::laws::damper_setup(model, options, None)?;
    run(model, structure, excitations, drives, options, setup, None)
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
    let setup = super::laws::damper_setup(model, options, Some(coils))?;
    run(model, structure, excitations, drives, options, setup, None)
}

/// The run of [`simulate`], [`simulate_with_coils`] and the sampled-data loop (`hook`).
pub(super) fn run<'m>(
    model: &'m Model,
    structure: &dyn LinearStructure,
    excitations: &[Excitation],
    drives: &[Drive],
    options: &SimOptions,
    setup: super::laws::DamperSetup<'m>,
    mut hook: Option<&mut dyn LoopHook>,
) -> Result<TimeHistory, SimError> {
    let nd = model.dampers.len();
    if !(options.dt_s > 0.0 && options.duration_s > 0.0 && options.record_every > 0) {
        return Err(SimError::Settings(
            "dt, duration and record interval must be positive".into(),
        ));
    }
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
        e: vec![[0.0; 4]; drives.len()],
        trend: vec![0.0; drives.len()],
        torque_trend: vec![0.0; drives.len()],
        // Only smooth-law rings read z: without them it stays empty (no copy per step).
        z: if p.smooth.is_empty() {
            Vec::new()
        } else {
            vec![0.0; nd]
        },
        i: setup.initial_a,
        command_a: setup.command_a,
        slew_a_per_s: setup.slew_a_per_s,
    };
    let sensor_kinds: Vec<SensorKind> = model.sensors.iter().map(|s| s.kind).collect();
    super::start::initial_state(
        &p,
        &mut x,
        options.start,
        super::start::warping_bound(options.steady.as_ref()),
        options
            .steady
            .filter(|s| s.sensor_warping)
            .map(|_| sensor_kinds.as_slice()),
    )?;
    let mut ws = Work::new(&p);
    for k in 0..nd {
        let slip = structure.at_damper(k, &x.v) - x.w[k];
        if p.law[k].is_smooth() {
            x.rings[k] = Ring::Smooth;
        } else if slip != 0.0 {
            x.rings[k] = Ring::Slipping(slip.signum());
        } else if p.mf_d(&x.i, k).0 > 0.0 {
            p.settle(&mut x, k, &mut ws)
                .ok_or(SimError::Singular { t_s: 0.0 })?;
        }
    }
    let steps = (options.duration_s / options.dt_s).round() as usize;
    let e0 = p.energy(&x);
    // Every recorded series is reserved whole, so the stepping loop does not allocate, up to
    // 2^20 samples: a steady-state run usually stops long before its longest duration, and a
    // longer record grows amortized instead of claiming its whole memory up front.
    let samples = (steps / options.record_every + 1).min(1 << 20);
    let series = || Vec::with_capacity(samples);
    let mut history = TimeHistory {
        time_s: series(),
        sensors: model
            .sensors
            .iter()
            .map(|s| (s.name.clone(), series()))
            .collect(),
        slip_rad_s: (0..nd).map(|_| series()).collect(),
        damper_torque_nm: (0..nd).map(|_| series()).collect(),
        coil_current_a: (0..if p.coil.is_some() { nd } else { 0 })
            .map(|_| series())
            .collect(),
        // Room for an event per ring every 8 steps; more grow the list (amortized).
        events: Vec::with_capacity((nd * steps / 8).min(1 << 16) + 16),
        drives: drives
            .iter()
            .map(|d| DriveHistory {
                name: d.name.clone(),
                torque_nm: series(),
                speed_rad_s: series(),
                stator_current_a: series(),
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
        event_trial_steps: 0,
        coupling_evaluations: 0,
    };
    let mut dissipation_state = vec![0.0; structure.dissipation_state_len()];
    // (The holding torques at x come in `hold`, from [`Problem::holds_at`].)
    let record = |x: &State, history: &mut TimeHistory, hold: &[f64]| -> Result<(), SimError> {
        history.time_s.push(x.t);
        for (k, sensor) in model.sensors.iter().enumerate() {
            history.sensors[k]
                .1
                .push(structure.sensor(&sensor.kind, &x.q, &x.v));
        }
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
    p.holds_at(&x, &mut ws)
        .ok_or(SimError::Singular { t_s: x.t })?;
    // The energy each damper took out over the current whole step (for the loop hook).
    let mut step_dissipation_j = vec![0.0; nd];
    if let Some(h) = hook.as_deref_mut() {
        // A current that jumped changes the slipping rings' torques, so the holding torques.
        if h.after_step(&p, &mut x, 0, &step_dissipation_j)? {
            p.holds_at(&x, &mut ws)
                .ok_or(SimError::Singular { t_s: x.t })?;
        }
    }
    record(&x, &mut history, &ws.hold)?;
    let (mut trial, mut sub_step) = (Step::like(&x), Step::like(&x));
    let mut accumulate = |st: &Step, energy: &mut EnergyBalance, step_j: &mut [f64]| {
        energy.work_in_j += st.work;
        structure.accumulate_dissipation(&mut dissipation_state, &st.vbar, st.h);
        for ((acc, e), s) in energy
            .damper_dissipation_j
            .iter_mut()
            .zip(&st.damper)
            .zip(step_j.iter_mut())
        {
            *acc += e;
            *s += e;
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
    let mut settling = Settling::new(model.sensors.len());
    for step_index in 1..=steps {
        step_dissipation_j.fill(0.0);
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
                (&mut ws, &mut trial, &mut sub_step),
                &mut history.events,
                &mut |st| accumulate(st, &mut history.energy, &mut step_dissipation_j),
            )?;
            x.t = t_end;
        }
        x.t = step_index as f64 * options.dt_s;
        if let Some(h) = hook.as_deref_mut() {
            if h.after_step(&p, &mut x, step_index, &step_dissipation_j)? {
                ws.hold_valid = false;
            }
        }
        if step_index % options.record_every == 0 {
            if !(ws.hold_valid && sub == 1) {
                p.holds_at(&x, &mut ws)
                    .ok_or(SimError::Singular { t_s: x.t })?;
            }
            record(&x, &mut history, &ws.hold)?;
        }
        if let Some(st) = options.steady {
            if step_index % st.period_steps == 0 {
                let periods = step_index / st.period_steps;
                if settling.settled(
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
                    remaining_change: settling.remaining,
                    // Judged once, when the run is over (below).
                    amplitude_spread: f64::NAN,
                });
                if calm >= st.consecutive && periods >= st.min_periods {
                    history.steps = step_index;
                    break;
                }
            }
        }
    }
    // The phasors change only at a period's test: the spread of the last test, computed once
    // instead of at every period (it scans half the run's periods).
    if let Some(outcome) = history.steady_state.as_mut() {
        outcome.amplitude_spread = settling.spread();
    }
    history.event_trial_steps = ws.trial_substeps;
    history.coupling_evaluations = ws.couple.evaluations;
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
    // Reported on the verdict's own scale (the stored energies included): a train turning
    // steadily without load exchanges rounding noise, and its residual of 4e-13 J is not 27 %
    // of that noise but 1e-15 of the 1e2 J it stores.
    e.relative_residual = balance_verdict(e.residual_j, scale, e0, e1)?;
    Ok(history)
}

/// The verdict on a run's energy balance (the relative residual it judged): its residual `residual_j` against the largest of the
/// exchanged energies `exchanged_j` and the stored energies at the start and the end, J.
///
/// The trapezoidal rule's energy identity is exact, so the balance closes to rounding: a run
/// that misses it (a start at an undamped resonance, a diverging run whose energies are
/// rounding noise) is an error, not a result. Measured against the stored energies too: a
/// train turning steadily at its operating point stores 1e2 J and exchanges ~0, so the
/// rounding of the stored energy alone is no failure. NaN fails too.
fn balance_verdict(
    residual_j: f64,
    exchanged_j: f64,
    stored_start_j: f64,
    stored_end_j: f64,
) -> Result<f64, SimError> {
    let relative = residual_j.abs()
        / exchanged_j
            .max(stored_start_j.abs())
            .max(stored_end_j.abs());
    if relative.is_nan() || relative > ENERGY_RESIDUAL_BOUND {
        return Err(SimError::EnergyBalance {
            relative_residual: relative,
            bound: ENERGY_RESIDUAL_BOUND,
        });
    }
    Ok(relative)
}

/// Largest accepted relative energy-balance residual of a run (see [`EnergyBalance`]).
/// Monolithic runs close to ~1e-12, runs with stick-slip events or the extrapolated motor
/// coupling to ~1e-6; 1e-3 flags a broken run without refusing a sound one.
pub const ENERGY_RESIDUAL_BOUND: f64 = 1e-3;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_energy_verdict_is_relative_to_the_largest_energy_at_every_scale() {
        let refused = |r: f64, x: f64, e0: f64, e1: f64| balance_verdict(r, x, e0, e1).is_err();
        // The same balances at energies of 1e-12 J, 1 J and 1e6 J: the verdict is relative.
        for unit in [1e-12, 1.0, 1e6] {
            assert!(!refused(1e-4 * unit, unit, 0.0, 0.0), "{unit}: 1e-4 passes");
            assert!(
                !refused(ENERGY_RESIDUAL_BOUND * unit, unit, 0.0, 0.0),
                "{unit}: at the bound"
            );
            assert!(
                refused(1e-2 * unit, unit, 0.0, 0.0),
                "{unit}: 1e-2 is refused"
            );
            // A large stored energy (a turning train) scales the residual, either end.
            assert!(
                !refused(1e-2 * unit, unit, 100.0 * unit, 0.0),
                "{unit}: stored at start"
            );
            assert!(
                !refused(1e-2 * unit, unit, 0.0, -100.0 * unit),
                "{unit}: stored at end"
            );
            assert!(
                refused(1e-2 * unit, unit, 5.0 * unit, 5.0 * unit),
                "{unit}: 2e-3 of stored"
            );
        }
        assert!(refused(f64::NAN, 1.0, 0.0, 0.0), "NaN residual");
        assert!(refused(1.0, f64::NAN, f64::NAN, f64::NAN), "NaN energies");
        match balance_verdict(0.5, 1.0, 0.0, 0.0) {
            Err(SimError::EnergyBalance {
                relative_residual,
                bound,
            }) => {
                assert_eq!((relative_residual, bound), (0.5, ENERGY_RESIDUAL_BOUND))
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn the_reported_residual_is_relative_to_the_verdicts_scale() {
        // An unloaded train turning at its operating point: 1e2 J stored, 1.5e-12 J of
        // rounding exchanged, 4e-13 J residual: 4e-15 of its energy, not 0.27 of the noise.
        let r = balance_verdict(4e-13, 1.5e-12, 100.0, 100.0).unwrap();
        assert!((r - 4e-15).abs() <= 1e-30, "{r}");
        assert_eq!(balance_verdict(0.0, 1.0, 0.0, 0.0).unwrap(), 0.0);
    }
}
