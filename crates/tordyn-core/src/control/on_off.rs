//! The `on-off` strategy: relative-speed switching, the skyhook analogue of Karnopp (1974) for
//! a rotary damper (physics-notes §6, §6.1). Damper k gets its high current while its torque
//! opposes the vibratory motion of the shaft at its station, its low current otherwise:
//!
//! `i_k = i_high if Omega_v,k dOmega_k > 0, else i_low`,
//!
//! since the damper torque on the shaft is `M_D = -M_F sgn(dOmega) - d dOmega` and opposes
//! Omega_v exactly when `Omega_v dOmega > 0`.
//!
//! **Vibratory speed.** Omega_v is the measured shaft speed at the damper minus its slowly
//! varying mean, the output of a first-order low-pass of corner `high_pass_corner_hz` (the
//! strategy's high-pass is its complement, `s / (s + omega_c)`): at the default 5 Hz it leads a
//! 54.4 Hz vibration by atan(5 / 54.4) = 5.3 deg and passes 99.6 % of its amplitude, while the
//! mean speed of a run-up (changing over seconds) is removed.
//!
//! **Ring observer.** The rig cannot measure the rings' speeds (the paper, sec. 2), so each is
//! estimated from the ring's own equation of motion, `J dOmega_r/dt = M_F(i) sgn(dOmega) +
//! d(i) dOmega` (the ring feels -M_D), driven by the measured shaft speed and the coil current
//! the amplifier reports. Per sampling period h it is advanced by a Moreau-type step: friction
//! implicit and set-valued (stick exactly when the torque that keeps the ring with the shaft is
//! within M_F, so the estimate does not chatter at zero slip), viscous part trapezoidal, the
//! shaft speed taken linear between samples, M_F and d at the current reported at the end of
//! the period: the current that acted over it when the coil has no lag (the current then
//! jumps at the samples; the mean of both ends would be off by half of every switch), the
//! period's end value under a lag. The estimate's error decays at least at the
//! viscous rate `d(i) / J` (the friction term is monotone in the ring speed, so it can only
//! speed the decay): from a wrong start (the ring assumed with the shaft) within
//! `J / d(0)` = 20 ms on the lab rig.

use super::sampled::{loop_sensor_index, FirstOrderLag, LoopSettings};
use super::strategy::{check_currents, Sample, Strategy, StrategyError};
use crate::damper::Characteristic;
use crate::model::{CurrentCharacteristic, Model, SensorKind};

/// Parameters of [`OnOff`].
#[derive(Debug, Clone, PartialEq)]
pub struct OnOffSettings {
    /// Per damper: the loop sensor that measures the shaft speed at the damper's station
    /// (a `speed` sensor at that station).
    pub speed_sensors: Vec<String>,
    /// Corner of the high-pass that separates the vibratory speed from the mean, Hz
    /// (default 5 Hz).
    pub high_pass_corner_hz: f64,
    /// The low current, A (default 0).
    pub low_current_a: f64,
    /// The high current, A (None: the damper's largest admissible current).
    pub high_current_a: Option<f64>,
}

impl Default for OnOffSettings {
    fn default() -> Self {
        OnOffSettings {
            speed_sensors: Vec::new(),
            high_pass_corner_hz: 5.0,
            low_current_a: 0.0,
            high_current_a: None,
        }
    }
}

/// Per-damper state of the observer and the high-pass.
#[derive(Debug, Clone, Copy, PartialEq)]
struct DamperState {
    /// Estimated ring speed, rad/s.
    ring_rad_s: f64,
    /// Measured shaft speed at the last sample, rad/s.
    shaft_rad_s: f64,
    mean: FirstOrderLag,
    vibratory_rad_s: f64,
    slip_rad_s: f64,
    started: bool,
}

/// The on-off (skyhook-analogue) strategy with a ring-speed observer (module doc).
#[derive(Debug, Clone, PartialEq)]
pub struct OnOff {
    speed_index: Vec<usize>,
    ring_inertia_kg_m2: Vec<f64>,
    tables: Vec<CurrentCharacteristic>,
    friction: bool,
    low_a: Vec<f64>,
    high_a: Vec<f64>,
    mean_time_constant_s: f64,
    names: Vec<String>,
    state: Vec<DamperState>,
}

impl OnOff {
    /// The strategy for the dampers of `model` in the loop `loop_settings` (its speed sensors
    /// must be loop sensors measuring speed at each damper's station).
    pub fn new(
        model: &Model,
        loop_settings: &LoopSettings,
        settings: OnOffSettings,
    ) -> Result<Self, StrategyError> {
        let nd = model.dampers.len();
        if settings.speed_sensors.len() != nd {
            return Err(StrategyError::new(format!(
                "on-off: {nd} dampers need {nd} speed sensors, found {}",
                settings.speed_sensors.len()
            )));
        }
        let mut speed_index = Vec::with_capacity(nd);
        for (name, damper) in settings.speed_sensors.iter().zip(&model.dampers) {
            let idx = loop_sensor_index(loop_settings, name)
                .map_err(|e| StrategyError::new(format!("on-off: {e}")))?;
            let kind = model
                .sensors
                .iter()
                .find(|s| &s.name == name)
                .map(|s| s.kind);
            if kind
                != Some(SensorKind::Speed {
                    station: damper.station,
                })
            {
                return Err(StrategyError::new(format!(
                    "on-off: sensor `{name}` must measure the speed at damper `{}`'s station `{}`",
                    damper.name, model.stations[damper.station].name
                )));
            }
            speed_index.push(idx);
        }
        let fc = settings.high_pass_corner_hz;
        if !(fc.is_finite() && fc > 0.0) {
            return Err(StrategyError::new(format!(
                "on-off: high_pass_corner_hz must be > 0, found {fc}"
            )));
        }
        let tables: Vec<CurrentCharacteristic> = model
            .dampers
            .iter()
            .map(|d| model.characteristics[d.characteristic].clone())
            .collect();
        let high_a: Vec<f64> = match settings.high_current_a {
            Some(i) => vec![i; nd],
            None => tables
                .iter()
                .map(|t| Characteristic::new(t).max_admissible_current_a())
                .collect(),
        };
        let low_a = vec![settings.low_current_a; nd];
        check_currents(model, &low_a)
            .map_err(|e| StrategyError::new(format!("on-off low current: {e}")))?;
        check_currents(model, &high_a)
            .map_err(|e| StrategyError::new(format!("on-off high current: {e}")))?;
        let names = model
            .dampers
            .iter()
            .flat_map(|d| {
                [
                    format!("{}: vibratory shaft speed, rad/s", d.name),
                    format!("{}: observed slip, rad/s", d.name),
                ]
            })
            .collect();
        let mean_time_constant_s = 1.0 / (2.0 * std::f64::consts::PI * fc);
        Ok(OnOff {
            speed_index,
            ring_inertia_kg_m2: model.dampers.iter().map(|d| d.ring_inertia_kg_m2).collect(),
            tables,
            friction: loop_settings.friction,
            low_a,
            high_a,
            mean_time_constant_s,
            names,
            state: vec![Self::fresh(mean_time_constant_s); nd],
        })
    }

    fn fresh(t: f64) -> DamperState {
        DamperState {
            ring_rad_s: 0.0,
            shaft_rad_s: 0.0,
            mean: FirstOrderLag::settled(t, 0.0),
            vibratory_rad_s: 0.0,
            slip_rad_s: 0.0,
            started: false,
        }
    }

    /// (M_F, d) of damper k at the reported current (within the characteristic: the loop
    /// clamps every current to it).
    fn mf_d(&self, k: usize, current_a: f64) -> (f64, f64) {
        let c = Characteristic::new(&self.tables[k]);
        let mf = if self.friction {
            c.friction_torque_nm(current_a).map_or(0.0, |v| v.value)
        } else {
            0.0
        };
        let d = c
            .viscous_damping_nms_per_rad(current_a)
            .map_or(0.0, |v| v.value);
        (mf, d)
    }
}

/// One observer step of the ring over `h` (module doc): end slip `r1` from the ring speed
/// `w0`, the shaft speeds `s0`, `s1`, friction `mf` (mean over the step) and the viscous
/// coefficients at both ends. Solves `J (w1 - w0) = h mf sigma + h/2 (d0 r0 + d1 r1)`,
/// `w1 = s1 - r1`, `sigma in Sgn(r1)` exactly.
pub fn observer_slip_step(
    j: f64,
    h: f64,
    w0: f64,
    (s0, s1): (f64, f64),
    mf: f64,
    (d0, d1): (f64, f64),
) -> f64 {
    let b = j * (s1 - w0) - 0.5 * h * d0 * (s0 - w0);
    if b.abs() <= h * mf {
        0.0
    } else {
        (b - h * mf * b.signum()) / (j + 0.5 * h * d1)
    }
}

impl Strategy for OnOff {
    fn name(&self) -> &'static str {
        "on-off"
    }

    fn reset(&mut self) {
        let t = self.mean_time_constant_s;
        self.state.iter_mut().for_each(|s| *s = Self::fresh(t));
    }

    // (k indexes five per-damper arrays in step.)
    #[allow(clippy::needless_range_loop)]
    fn update(&mut self, sample: &Sample<'_>, setpoints_a: &mut [f64]) {
        let h = sample.period_s;
        for k in 0..self.state.len() {
            let idx = self.speed_index[k];
            let (mf1, d1) = self.mf_d(k, sample.coil_current_a[k]);
            let st = &mut self.state[k];
            if !sample.valid[idx] {
                // No speed: the passive low current, and a fresh start once it is back.
                st.started = false;
                setpoints_a[k] = self.low_a[k];
                continue;
            }
            let s1 = sample.measured[idx];
            if st.started {
                let r1 = observer_slip_step(
                    self.ring_inertia_kg_m2[k],
                    h,
                    st.ring_rad_s,
                    (st.shaft_rad_s, s1),
                    mf1,
                    (d1, d1),
                );
                st.ring_rad_s = s1 - r1;
                st.slip_rad_s = r1;
                st.vibratory_rad_s = s1 - st.mean.step(s1, h);
            } else {
                // The ring assumed with the shaft, the mean at the present speed.
                st.ring_rad_s = s1;
                st.slip_rad_s = 0.0;
                st.mean = FirstOrderLag::settled(self.mean_time_constant_s, s1);
                st.vibratory_rad_s = 0.0;
                st.started = true;
            }
            st.shaft_rad_s = s1;
            setpoints_a[k] = if st.vibratory_rad_s * st.slip_rad_s > 0.0 {
                self.high_a[k]
            } else {
                self.low_a[k]
            };
        }
    }

    fn diagnostic_names(&self) -> Vec<String> {
        self.names.clone()
    }

    fn healthy(&self) -> bool {
        self.state.iter().all(|s| {
            [
                s.ring_rad_s,
                s.shaft_rad_s,
                s.mean.value,
                s.vibratory_rad_s,
                s.slip_rad_s,
            ]
            .iter()
            .all(|v| v.is_finite())
        })
    }

    fn diagnostics(&self, out: &mut [f64]) {
        for (k, st) in self.state.iter().enumerate() {
            out[2 * k] = st.vibratory_rad_s;
            out[2 * k + 1] = st.slip_rad_s;
        }
    }
}
