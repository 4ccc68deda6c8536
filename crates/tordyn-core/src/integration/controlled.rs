//! The sampled-data control loop inside the time integrator (issue 13 items 1 and 5;
//! docs/closed-loop.md).
//!
//! Every `steps_per_sample` integration steps the loop samples its sensors through their
//! measurement models, asks the [`Strategy`] for per-damper set-points, clamps them to
//! `[0, max admissible current]` and sends them to the amplifier, where they arrive after the
//! delay (a fixed-capacity queue) and are held until the next one arrives (zero-order hold).
//! The amplifier and coil are the coil's first-order lag with the amplifier's slew limit,
//! solved exactly over each step ([`crate::damper::CoilLag::step_limited`]); M_F and d follow
//! the actual current through the characteristic at every step (module `laws`). The
//! anti-alias filters advance at every integration step. Nothing is allocated after the setup.

use super::stepper::{LoopHook, Problem, State};
use super::structure::LinearStructure;
use super::types::{Excitation, SimError, SimOptions, TimeHistory};
use crate::control::controller::{Answer, Controller, InProcess};
use crate::control::sampled::{
    FaultKind, LoopSettings, MeasurementChain, ResolvedFault, ResolvedLoop,
};
use crate::control::strategy::{Sample, Strategy};
use crate::model::Model;
use crate::motor::Drive;
use serde::Serialize;

/// A fault as it happened in a run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FaultRecord {
    /// When it took effect, s (the first integration step, or sample, at or after its time).
    pub time_s: f64,
    pub kind: FaultKind,
}

/// The result of [`simulate_controlled`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ControlledHistory {
    /// Everything a [`super::simulate`] run records; its `coil_current_a` holds every damper's
    /// actual coil current at the recorded times.
    pub history: TimeHistory,
    /// The strategy's name.
    pub strategy: String,
    /// Per damper: the amplifier's command (the set-point after delay, clamping and faults) at
    /// the recorded times, A.
    pub setpoint_a: Vec<Vec<f64>>,
    /// Sampling instants, s.
    pub sample_time_s: Vec<f64>,
    /// Per loop sensor: name and the value the controller read at each sample.
    pub measured: Vec<(String, Vec<f64>)>,
    /// Per diagnostic signal of the strategy: name and value after each sample.
    pub diagnostics: Vec<(String, Vec<f64>)>,
    /// Per damper: number of changes of the amplifier command larger than
    /// [`LoopSettings::switch_threshold_a`].
    pub switches: Vec<usize>,
    /// Per damper: coil energy `integral of R i^2 dt`, J (trapezoidal in i^2 over each step);
    /// None when the model gives no `coil_resistance_ohm` for the damper.
    pub coil_energy_j: Vec<Option<f64>>,
    /// Per damper and integration step: the mean shaft-ring power `M_D dOmega` over the step,
    /// W (the damper can only dissipate: never above 0 but for rounding; its integral is minus
    /// the damper's dissipation in the energy balance).
    pub damper_power_w: Vec<Vec<f64>>,
    /// The faults, in the order they took effect.
    pub faults: Vec<FaultRecord>,
}

/// Simulate `structure` under `excitations` and `drives` with the dampers' coil currents set by
/// `strategy` through the sampled-data loop of `settings`. `options.friction_nm` and
/// `options.viscous_nms_per_rad` must be empty (M_F and d come from the current). With
/// [`crate::control::strategy::Constant`] at current i (and the coils starting at i) the run is
/// bit for bit [`super::simulate`] at the M_F and d of i (for the exact Bingham law and the
/// Bouc-Wen law; a tanh law takes its substeps for the largest current the loop may reach).
pub fn simulate_controlled(
    model: &Model,
    structure: &dyn LinearStructure,
    excitations: &[Excitation],
    drives: &[Drive],
    options: &SimOptions,
    settings: &LoopSettings,
    strategy: &mut dyn Strategy,
) -> Result<ControlledHistory, SimError> {
    simulate_with_controller(
        model,
        structure,
        excitations,
        drives,
        options,
        settings,
        &mut InProcess(strategy),
    )
}

/// [`simulate_controlled`] with the set-points from any [`Controller`]: in process, or a
/// remote `tordyn serve` (the tordyn-rig crate's `RemoteController`). The same loop, so a
/// controller that answers every sample as [`InProcess`] does gives the same run bit for bit.
pub fn simulate_with_controller(
    model: &Model,
    structure: &dyn LinearStructure,
    excitations: &[Excitation],
    drives: &[Drive],
    options: &SimOptions,
    settings: &LoopSettings,
    strategy: &mut dyn Controller,
) -> Result<ControlledHistory, SimError> {
    if !options.friction_nm.is_empty() || !options.viscous_nms_per_rad.is_empty() {
        return Err(SimError::Settings(
            "in a controlled run M_F and d come from the coil currents: leave the friction \
             and viscous values empty"
                .into(),
        ));
    }
    if options.dt_s.is_nan() || options.dt_s <= 0.0 {
        return Err(SimError::Settings("dt must be positive".into()));
    }
    // A controller that decides the current before its first answer (a remote server's
    // strategy) starts the run there, so that lock-step over TCP is the in-process run.
    let own_start;
    let settings = match strategy.initial_current_a() {
        Some(i) => {
            own_start = LoopSettings {
                initial_current_a: i,
                ..settings.clone()
            };
            &own_start
        }
        None => settings,
    };
    let resolved = settings.resolve(model, options.dt_s)?;
    let setup = super::laws::controlled_setup(
        model,
        settings.friction,
        &resolved.initial_current_a,
        &resolved.max_current_a,
        settings.slew_rate_a_per_s,
    )?;
    strategy.reset();
    let steps = (options.duration_s / options.dt_s).round() as usize;
    let mut control = Loop::new(model, settings, resolved, strategy, options, steps);
    let history = super::stepper::run(
        model,
        structure,
        excitations,
        drives,
        options,
        setup,
        Some(&mut control),
    )?;
    Ok(control.finish(model, settings, history))
}

/// Set-points on their way to the amplifier: a ring buffer of fixed capacity.
struct DelayQueue {
    /// Per slot: the step it arrives at and whether the controller answered.
    slots: Vec<(usize, bool)>,
    values: Vec<f64>,
    nd: usize,
    head: usize,
    len: usize,
}

impl DelayQueue {
    fn new(capacity: usize, nd: usize) -> Self {
        DelayQueue {
            slots: vec![(0, false); capacity],
            values: vec![0.0; capacity * nd],
            nd,
            head: 0,
            len: 0,
        }
    }

    fn push(&mut self, arrives: usize, answer: Option<&[f64]>) {
        // Capacity: delay / period + 2 entries, more than are ever in flight.
        debug_assert!(self.len < self.slots.len());
        let slot = (self.head + self.len) % self.slots.len();
        self.slots[slot] = (arrives, answer.is_some());
        if let Some(a) = answer {
            self.values[slot * self.nd..(slot + 1) * self.nd].copy_from_slice(a);
        }
        self.len += 1;
    }

    /// The oldest entry if it arrives at `step`: (answered, values).
    fn pop_arriving(&mut self, step: usize) -> Option<(bool, &[f64])> {
        if self.len == 0 || self.slots[self.head].0 != step {
            return None;
        }
        let slot = self.head;
        self.head = (self.head + 1) % self.slots.len();
        self.len -= 1;
        Some((
            self.slots[slot].1,
            &self.values[slot * self.nd..(slot + 1) * self.nd],
        ))
    }
}

struct Loop<'s> {
    strategy: &'s mut dyn Controller,
    r: ResolvedLoop,
    settings_for_chain: LoopSettings,
    chain: Option<MeasurementChain>,
    dt_s: f64,
    record_every: usize,
    true_values: Vec<f64>,
    last_setpoint_a: Vec<f64>,
    setpoint_buf: Vec<f64>,
    diagnostic_buf: Vec<f64>,
    queue: DelayQueue,
    next_fault: usize,
    controller_dead: bool,
    powered: Vec<bool>,
    threshold_a: f64,
    previous_i: Vec<f64>,
    // Records.
    setpoint_a: Vec<Vec<f64>>,
    sample_time_s: Vec<f64>,
    measured: Vec<Vec<f64>>,
    diagnostic_names: Vec<String>,
    diagnostics: Vec<Vec<f64>>,
    switches: Vec<usize>,
    i2_dt: Vec<f64>,
    damper_power_w: Vec<Vec<f64>>,
    faults: Vec<FaultRecord>,
}

impl<'s> Loop<'s> {
    fn new(
        model: &Model,
        settings: &LoopSettings,
        r: ResolvedLoop,
        strategy: &'s mut dyn Controller,
        options: &SimOptions,
        steps: usize,
    ) -> Self {
        let nd = model.dampers.len();
        let ns = r.sensors.len();
        // Reserved whole up to 2^20 entries, like the history (grows amortized beyond).
        let samples = (steps / r.steps_per_sample + 1).min(1 << 20);
        let records = (steps / options.record_every + 1).min(1 << 20);
        let diagnostic_names = strategy.diagnostic_names();
        Loop {
            queue: DelayQueue::new(r.delay_steps / r.steps_per_sample + 2, nd),
            last_setpoint_a: r.initial_current_a.clone(),
            setpoint_buf: vec![0.0; nd],
            diagnostic_buf: vec![0.0; diagnostic_names.len()],
            diagnostics: (0..diagnostic_names.len())
                .map(|_| Vec::with_capacity(samples))
                .collect(),
            diagnostic_names,
            strategy,
            settings_for_chain: settings.clone(),
            chain: None,
            dt_s: options.dt_s,
            record_every: options.record_every,
            true_values: vec![0.0; ns],
            next_fault: 0,
            controller_dead: false,
            powered: vec![true; nd],
            threshold_a: settings.switch_threshold_a,
            previous_i: vec![0.0; nd],
            setpoint_a: (0..nd).map(|_| Vec::with_capacity(records)).collect(),
            sample_time_s: Vec::with_capacity(samples),
            measured: (0..ns).map(|_| Vec::with_capacity(samples)).collect(),
            switches: vec![0; nd],
            i2_dt: vec![0.0; nd],
            damper_power_w: (0..nd)
                .map(|_| Vec::with_capacity(steps.min(1 << 22)))
                .collect(),
            faults: Vec::with_capacity(settings.faults.len()),
            r,
        }
    }

    /// Set damper k's amplifier command; a coil without lag (and without slew limit) follows
    /// at once. Returns whether the current changed.
    fn command(p: &Problem, x: &mut State, k: usize, command_a: f64) -> bool {
        x.command_a[k] = command_a;
        let jumps = p.coil_jumps(k) && x.slew_a_per_s[k] == f64::INFINITY && x.i[k] != command_a;
        if jumps {
            x.i[k] = command_a;
        }
        jumps
    }

    /// Apply the faults that act from `step`; whether a current changed.
    fn apply_faults(&mut self, p: &Problem, x: &mut State, step: usize, t_s: f64) -> bool {
        let mut jumped = false;
        while let Some((at, fault, original)) = self.r.faults.get(self.next_fault) {
            if *at > step {
                break;
            }
            let chain = self.chain.as_mut();
            match *fault {
                ResolvedFault::Freeze(s) => chain.into_iter().for_each(|c| c.freeze(s)),
                ResolvedFault::Dropout(s) => chain.into_iter().for_each(|c| c.drop_out(s)),
                ResolvedFault::PowerLoss(which) => {
                    for k in 0..self.powered.len() {
                        if which.is_none_or(|w| w == k) {
                            self.powered[k] = false;
                            x.slew_a_per_s[k] = f64::INFINITY;
                            jumped |= Self::command(p, x, k, 0.0);
                        }
                    }
                }
                ResolvedFault::ControllerStops => self.controller_dead = true,
            }
            self.faults.push(FaultRecord {
                time_s: t_s,
                kind: original.kind.clone(),
            });
            self.next_fault += 1;
        }
        jumped
    }

    /// Sample, run the strategy (or note its silence) and send the answer.
    fn sample(&mut self, x: &State, step: usize) -> Result<(), SimError> {
        let Some(chain) = self.chain.as_mut() else {
            return Ok(());
        };
        chain.sample();
        self.sample_time_s.push(x.t);
        for (rec, v) in self.measured.iter_mut().zip(&chain.measured) {
            rec.push(*v);
        }
        let arrives = step + self.r.delay_steps;
        if self.controller_dead {
            self.queue.push(arrives, None);
        } else {
            self.setpoint_buf.copy_from_slice(&self.last_setpoint_a);
            let sample = Sample {
                time_s: x.t,
                period_s: self.r.steps_per_sample as f64 * self.dt_s,
                measured: &chain.measured,
                valid: &chain.valid,
                coil_current_a: &x.i,
                last_setpoint_a: &self.last_setpoint_a,
            };
            // A reading that is not finite (a quantizer that overflowed) or a strategy whose
            // estimate is not: the run stops here instead of commanding some fallback current.
            if let Some(k) = chain.measured.iter().position(|v| !v.is_finite()) {
                return Err(SimError::ControllerState {
                    t_s: x.t,
                    message: format!(
                        "loop sensor `{}` reads {}",
                        self.settings_for_chain.sensors[k], chain.measured[k]
                    ),
                });
            }
            let answer =
                self.strategy
                    .update(&sample, &mut self.setpoint_buf, &mut self.diagnostic_buf);
            if let Err(message) = self.strategy.check_state() {
                return Err(SimError::ControllerState {
                    t_s: x.t,
                    message: format!("strategy `{}`: {message}", self.strategy.name()),
                });
            }
            for (k, sp) in self.setpoint_buf.iter_mut().enumerate() {
                if sp.is_nan() {
                    return Err(SimError::Settings(format!(
                        "strategy `{}` returned a NaN set-point for damper {k} at t = {} s",
                        self.strategy.name(),
                        x.t
                    )));
                }
                *sp = sp.clamp(0.0, self.r.max_current_a[k]);
            }
            if answer == Answer::SetPoints {
                self.last_setpoint_a.copy_from_slice(&self.setpoint_buf);
            }
            self.queue.push(arrives, Some(&self.setpoint_buf));
        }
        for (rec, v) in self.diagnostics.iter_mut().zip(&self.diagnostic_buf) {
            rec.push(*v);
        }
        Ok(())
    }

    /// Give the amplifier what arrives at `step`: an answer, or 0 A from the watchdog; whether
    /// a current changed.
    // (k indexes the per-damper arrays of the loop and the state in step.)
    #[allow(clippy::needless_range_loop)]
    fn deliver(&mut self, p: &Problem, x: &mut State, step: usize) -> bool {
        let mut jumped = false;
        while let Some((answered, values)) = self.queue.pop_arriving(step) {
            for k in 0..self.powered.len() {
                if !self.powered[k] {
                    continue;
                }
                let command = if answered { values[k] } else { 0.0 };
                if (command - x.command_a[k]).abs() > self.threshold_a {
                    self.switches[k] += 1;
                }
                jumped |= Self::command(p, x, k, command);
            }
        }
        jumped
    }

    fn finish(
        self,
        model: &Model,
        settings: &LoopSettings,
        history: TimeHistory,
    ) -> ControlledHistory {
        ControlledHistory {
            history,
            strategy: self.strategy.name(),
            setpoint_a: self.setpoint_a,
            sample_time_s: self.sample_time_s,
            measured: settings
                .sensors
                .iter()
                .cloned()
                .zip(self.measured)
                .collect(),
            diagnostics: self
                .diagnostic_names
                .into_iter()
                .zip(self.diagnostics)
                .collect(),
            switches: self.switches,
            coil_energy_j: model
                .dampers
                .iter()
                .zip(&self.i2_dt)
                .map(|(d, e)| d.coil_resistance_ohm.map(|r| r * e))
                .collect(),
            damper_power_w: self.damper_power_w,
            faults: self.faults,
        }
    }
}

impl LoopHook for Loop<'_> {
    #[allow(clippy::needless_range_loop)]
    fn after_step(
        &mut self,
        p: &Problem,
        x: &mut State,
        step: usize,
        dissipated_j: &[f64],
    ) -> Result<bool, SimError> {
        for (v, kind) in self.true_values.iter_mut().zip(&self.r.sensors) {
            *v = p.s.sensor(kind, &x.q, &x.v);
        }
        if step == 0 {
            self.chain = Some(MeasurementChain::new(
                &self.settings_for_chain,
                &self.true_values,
            )?);
        } else {
            if let Some(c) = self.chain.as_mut() {
                c.advance(&self.true_values, self.dt_s);
            }
            for k in 0..self.i2_dt.len() {
                let (i0, i1) = (self.previous_i[k], x.i[k]);
                self.i2_dt[k] += 0.5 * self.dt_s * (i0 * i0 + i1 * i1);
                self.damper_power_w[k].push(-dissipated_j[k] / self.dt_s);
            }
        }
        let mut jumped = self.apply_faults(p, x, step, x.t);
        if step % self.r.steps_per_sample == 0 {
            self.sample(x, step)?;
        }
        jumped |= self.deliver(p, x, step);
        if step % self.record_every == 0 {
            for (rec, c) in self.setpoint_a.iter_mut().zip(&x.command_a) {
                rec.push(*c);
            }
        }
        // After a jump: the current over the next step is the new one.
        self.previous_i.copy_from_slice(&x.i);
        Ok(jumped)
    }
}
