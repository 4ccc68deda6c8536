//! The smooth damper laws (tanh, Bouc-Wen) and the coil lag inside the trapezoidal step.
//!
//! **Smooth laws.** A ring under a smooth law has no stick phase: its equation
//! `J dOmega_r/dt = -M_D(dOmega, z)` is an ODE, discretized by the same trapezoidal rule as the
//! train, `J (w1 - w0) = -h/2 (M_D0 + M_D1)`, with the shaft taking `+h/2 (M_D0 + M_D1)`
//! (so the discrete energy identity stays exact). The end torque M_D1 is nonlinear in the end
//! slip; it is solved by Newton's method together with the drives' end torques
//! ([`super::coupling`]): the structural step is linear in them. Bouc-Wen's z advances by the
//! trapezoidal rule too ([`crate::damper::BoucWen::trapezoid_step`]): second order overall.
//!
//! **Stiffness of tanh.** Inside its band `|dOmega| < eps` the tanh law is a viscous coupling
//! of coefficient `M_F / eps`: the ring's relative motion there relaxes at
//! `lambda = (M_F / eps + d) / J`. The trapezoidal rule is A-stable but not L-stable: with
//! `h lambda >> 2` that relaxation alternates in sign from step to step instead of decaying, the
//! stuck phase chatters. Each step is therefore split into equal substeps with
//! `h_sub lambda <= 1` ([`substeps`]); a smaller eps costs proportionally more steps.
//!
//! **Coil lag.** `T di/dt = i_cmd - i` (with the amplifier's slew limit, if any) is advanced
//! exactly for the command held over the step ([`crate::damper::CoilLag::step_limited`]); the
//! command lives in the state, so a sampled-data loop can change it between steps. M_F and d
//! follow the actual current through the characteristic at both ends of every step
//! (trapezoidal in M_F, implicit in d); over a step in which a current does not change, the
//! held-current formulas are used, so a coil program that holds its current is the
//! constant-current run bit for bit.

use super::stepper::{Problem, Ring, State};
use super::types::{CoilCurrents, SimError, SimOptions};
use crate::damper::{Characteristic, CoilLag, TorqueLaw};
use crate::model::Model;

/// The coil program of a run while a current is still changing.
pub(super) struct Coils<'a> {
    lag: Vec<CoilLag>,
    tables: Vec<Characteristic<'a>>,
    friction: bool,
}

impl Coils<'_> {
    /// (M_F, d) of damper k at current `i_a`; NaN (caught as divergence) if the table refuses
    /// it, which cannot happen between two currents the setup accepted.
    fn at(&self, k: usize, i_a: f64) -> (f64, f64) {
        let c = &self.tables[k];
        let mf = if self.friction {
            c.friction_torque_nm(i_a).map_or(f64::NAN, |v| v.value)
        } else {
            0.0
        };
        let d = c
            .viscous_damping_nms_per_rad(i_a)
            .map_or(f64::NAN, |v| v.value);
        (mf, d)
    }
}

/// The dampers' M_F, d at t = 0, the coil program (None when every current is held) and the
/// currents at t = 0.
pub(super) struct DamperSetup<'a> {
    pub(super) mf: Vec<f64>,
    pub(super) d: Vec<f64>,
    pub(super) coils: Option<Coils<'a>>,
    pub(super) initial_a: Vec<f64>,
    /// The amplifier commands at t = 0, A, and their slew limits, A/s (empty without coils).
    pub(super) command_a: Vec<f64>,
    pub(super) slew_a_per_s: Vec<f64>,
    /// Largest M_F and d per damper over the run (for [`substeps`]).
    peak: Vec<(f64, f64)>,
}

/// Check the damper settings of a run and derive its [`DamperSetup`]. A coil program whose
/// currents never change (every lag 0 or every current at its command) becomes held M_F and
/// d: the constant-current path, bit for bit.
pub(super) fn damper_setup<'m>(
    model: &'m Model,
    options: &SimOptions,
    coils: Option<&CoilCurrents>,
) -> Result<DamperSetup<'m>, SimError> {
    let nd = model.dampers.len();
    let Some(c) = coils else {
        if options.friction_nm.len() != nd || options.viscous_nms_per_rad.len() != nd {
            return Err(SimError::Settings(format!(
                "{nd} dampers need {nd} friction and viscous values"
            )));
        }
        return Ok(DamperSetup {
            peak: (0..nd)
                .map(|k| (options.friction_nm[k], options.viscous_nms_per_rad[k]))
                .collect(),
            mf: options.friction_nm.clone(),
            d: options.viscous_nms_per_rad.clone(),
            coils: None,
            initial_a: Vec::new(),
            command_a: Vec::new(),
            slew_a_per_s: Vec::new(),
        });
    };
    if !options.friction_nm.is_empty() || !options.viscous_nms_per_rad.is_empty() {
        return Err(SimError::Settings(
            "with coil currents, M_F and d come from the current: leave the friction and \
             viscous values empty"
                .into(),
        ));
    }
    if c.initial_a.len() != nd || c.command_a.len() != nd {
        return Err(SimError::Settings(format!(
            "{nd} dampers need {nd} initial and commanded coil currents"
        )));
    }
    let program = Coils::of(model, c.friction);
    for (k, damper) in model.dampers.iter().enumerate() {
        for i in [c.initial_a[k], c.command_a[k]] {
            let table = &program.tables[k];
            table
                .friction_torque_nm(i)
                .and(table.viscous_damping_nms_per_rad(i))
                .map_err(|e| SimError::Settings(format!("damper `{}`: {e}", damper.name)))?;
        }
    }
    // A held command with no lag: the current is at its command from t = 0 on.
    let moving =
        |k: usize| program.lag[k].time_constant_s > 0.0 && c.initial_a[k] != c.command_a[k];
    let start: Vec<f64> = (0..nd)
        .map(|k| {
            if moving(k) {
                c.initial_a[k]
            } else {
                c.command_a[k]
            }
        })
        .collect();
    let (mf, d): (Vec<f64>, Vec<f64>) = (0..nd).map(|k| program.at(k, start[k])).unzip();
    // Characteristics are non-decreasing: the largest values are at the larger current.
    let peak = (0..nd)
        .map(|k| program.at(k, c.initial_a[k].max(c.command_a[k])))
        .collect();
    let any_moving = (0..nd).any(moving);
    Ok(DamperSetup {
        mf,
        d,
        coils: any_moving.then_some(program),
        initial_a: if any_moving { start } else { Vec::new() },
        command_a: if any_moving {
            c.command_a.clone()
        } else {
            Vec::new()
        },
        slew_a_per_s: vec![f64::INFINITY; if any_moving { nd } else { 0 }],
        peak,
    })
}

impl<'m> Coils<'m> {
    /// The coil program of every damper of `model` (commands in the state).
    fn of(model: &'m Model, friction: bool) -> Self {
        Coils {
            lag: model.dampers.iter().map(|d| d.coil).collect(),
            tables: model
                .dampers
                .iter()
                .map(|d| Characteristic::new(&model.characteristics[d.characteristic]))
                .collect(),
            friction,
        }
    }
}

/// The damper setup of a sampled-data loop: a coil program always (the commands change at
/// sample instants), the coils at `initial_a` and commanded to it at t = 0 with slew limit
/// `slew_a_per_s`; every current the loop can reach lies in `[0, max_a[k]]` (for
/// [`substeps`]). The currents must be admissible (the caller checked them).
pub(super) fn controlled_setup<'m>(
    model: &'m Model,
    friction: bool,
    initial_a: &[f64],
    max_a: &[f64],
    slew_a_per_s: f64,
) -> Result<DamperSetup<'m>, SimError> {
    let nd = model.dampers.len();
    if initial_a.len() != nd || max_a.len() != nd {
        return Err(SimError::Settings(format!(
            "{nd} dampers need {nd} initial and largest coil currents"
        )));
    }
    let program = Coils::of(model, friction);
    let (mf, d): (Vec<f64>, Vec<f64>) = (0..nd).map(|k| program.at(k, initial_a[k])).unzip();
    let peak = (0..nd).map(|k| program.at(k, max_a[k])).collect();
    if mf.iter().chain(&d).any(|v| v.is_nan()) {
        return Err(SimError::Settings(
            "an initial coil current lies outside its damper's characteristic".into(),
        ));
    }
    Ok(DamperSetup {
        mf,
        d,
        coils: Some(program),
        initial_a: initial_a.to_vec(),
        command_a: initial_a.to_vec(),
        slew_a_per_s: vec![slew_a_per_s; nd],
        peak,
    })
}

/// Equal substeps per step so that every tanh ring's stick-band relaxation rate lambda (module
/// doc) gives `h_sub lambda <= 1`; 1 when no damper uses the tanh law.
pub(super) fn substeps(law: &[TorqueLaw], j: &[f64], setup: &DamperSetup, dt_s: f64) -> usize {
    let rate = law
        .iter()
        .zip(j)
        .zip(&setup.peak)
        .filter_map(|((l, jr), (mf, d))| l.regularization_speed_rad_s().map(|e| (mf / e + d) / jr))
        .fold(0.0f64, f64::max);
    (dt_s * rate).ceil().clamp(1.0, 1e12) as usize
}

/// Refuse a run whose substeps would exceed [`crate::limits::MAX_TIME_STEPS`] before any step.
pub(super) fn check_substeps(sub: usize, options: &SimOptions) -> Result<(), SimError> {
    let total = (options.duration_s / options.dt_s).round() * sub as f64;
    if sub > 1 && total > crate::limits::MAX_TIME_STEPS as f64 {
        return Err(SimError::Settings(format!(
            "the tanh law's regularization_speed_rad_s needs {sub} substeps per step to resolve \
             its stick band ({} steps in all, more than the {} allowed): raise \
             regularization_speed_rad_s or use law = \"bingham\" (its exact limit)",
            crate::limits::readable(total),
            crate::limits::MAX_TIME_STEPS
        )));
    }
    Ok(())
}

impl Problem<'_> {
    /// (M_F, d) of damper k at the coil currents `i` of a state (held values without a coil
    /// program).
    pub(super) fn mf_d(&self, i: &[f64], k: usize) -> (f64, f64) {
        match &self.coil {
            None => (self.mf[k], self.d[k]),
            Some(c) => c.at(k, i[k]),
        }
    }

    /// Coil currents after `h` from the state's into `next`, its commands and slew limits
    /// carried over (nothing without a coil program).
    pub(super) fn coil_step_into(&self, x: &State, h: f64, next: &mut State) {
        if let Some(c) = &self.coil {
            for (k, o) in next.i.iter_mut().enumerate() {
                *o = c.lag[k].step_limited(x.i[k], x.command_a[k], x.slew_a_per_s[k], h);
            }
            next.command_a.copy_from_slice(&x.command_a);
            next.slew_a_per_s.copy_from_slice(&x.slew_a_per_s);
        }
    }

    /// Whether damper k's coil follows its command at once (a coil program without lag).
    pub(super) fn coil_jumps(&self, k: usize) -> bool {
        self.coil
            .as_ref()
            .is_some_and(|c| c.lag[k].time_constant_s <= 0.0)
    }

    /// Whether damper k's coil current is the same at both ends of a step (always without a
    /// coil program): the step then uses the held-current formulas, bit for bit those of a
    /// constant-current run.
    pub(super) fn current_held(&self, x: &State, i1: &[f64], k: usize) -> bool {
        self.coil.is_none() || x.i[k].to_bits() == i1[k].to_bits()
    }

    /// Torque of smooth-law damper k on the shaft at a state, N m.
    pub(super) fn smooth_torque(&self, x: &State, k: usize) -> f64 {
        let (mf, d) = self.mf_d(&x.i, k);
        let slip = self.s.at_damper(k, &x.v) - x.w[k];
        self.law[k].torque_nm(mf, d, slip, x.z[k])
    }

    /// Torque of damper k on the shaft at a state, N m: `held` when its ring is stuck (the
    /// holding torque), else the law's torque at the state's slip.
    pub(super) fn damper_torque(&self, x: &State, k: usize, held: f64) -> f64 {
        match x.rings[k] {
            Ring::Stuck => held,
            Ring::Slipping(sign) => {
                let (mf, d) = self.mf_d(&x.i, k);
                let slip = self.s.at_damper(k, &x.v) - x.w[k];
                -mf * sign - d * slip
            }
            Ring::Smooth => self.smooth_torque(x, k),
        }
    }

    /// End of a step of length `h` for smooth-law damper k at end slip `slip1` and end coil
    /// currents `i1`: (torque on the shaft, its derivative by the end slip, end z).
    pub(super) fn smooth_end(
        &self,
        x: &State,
        k: usize,
        h: f64,
        slip1: f64,
        i1: &[f64],
    ) -> Option<(f64, f64, f64)> {
        let (mf, d) = if self.coil.is_some() {
            self.mf_d(i1, k)
        } else {
            self.mf_d(&x.i, k)
        };
        let law = self.law[k];
        match law {
            TorqueLaw::Tanh {
                regularization_speed_rad_s: eps,
            } => {
                let t = (slip1 / eps).tanh();
                let torque = law.torque_nm(mf, d, slip1, 0.0);
                Some((torque, -mf / eps * (1.0 - t * t) - d, 0.0))
            }
            TorqueLaw::BoucWen(bw) => {
                let slip0 = self.s.at_damper(k, &x.v) - x.w[k];
                let (z1, dz) = bw.trapezoid_step(x.z[k], slip0, slip1, h)?;
                let torque = law.torque_nm(mf, d, slip1, z1);
                Some((torque, -(d + mf / bw.z_max() * dz), z1))
            }
            TorqueLaw::Bingham => None,
        }
    }
}
